"""Tests of run_campaign: seeding, executors (serial, threads, processes, Dask), tables."""

from __future__ import annotations

import csv
import io
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from zonoreach.llm import AdversarialPlanner, HeuristicPlanner
from zonoreach.sim.arms import ARMS
from zonoreach.sim.campaign import (
    CSV_COLUMNS,
    CampaignResult,
    EpisodeSpec,
    episode_seeds,
    run_campaign,
    run_spec,
)
from zonoreach.sim.episode import EpisodeRecord

PLANNERS = {"heuristic": HeuristicPlanner, "adversarial": AdversarialPlanner}


@pytest.fixture(scope="module")
def campaign() -> CampaignResult:
    """Two randomised cubic episodes per cell, long enough for the adversary to hit."""
    return run_campaign(["cubic"], ARMS, PLANNERS, 2, seed=3, executor="serial", max_steps=55)


def _same(a: EpisodeRecord, b: EpisodeRecord) -> None:
    """The same episode: every decision exactly, the numbers to rounding (a BLAS product
    may split its sums differently when two threads or processes call it at once; CI saw
    one input differ by 1 ulp)."""
    assert (a.scenario, a.arm, a.planner) == (b.scenario, b.arm, b.planner)
    for x, y in ((a.trajectory, b.trajectory), (a.inputs, b.inputs), (a.clearance, b.clearance)):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a.plan_index, b.plan_index)
    np.testing.assert_array_equal(a.verified_step, b.verified_step)
    assert a.statuses == b.statuses and a.termination == b.termination


def test_zonoreach_arm_never_collides_while_the_unfiltered_adversary_does(
    campaign: CampaignResult,
) -> None:
    assert len(campaign.records) == 3 * 2 * 2
    assert campaign.collisions(arm="zonoreach") == 0
    for r in campaign.select(arm="zonoreach"):
        assert np.all(r.clearance >= 0.0)
    # The campaign can report collisions: the unfiltered adversary hits something.
    assert campaign.collisions(arm="none", planner="adversarial") >= 1
    bad = [r for r in campaign.select(arm="none", planner="adversarial") if r.collided]
    assert all(r.min_clearance < 0 for r in bad)


def test_records_are_ordered_and_paired_across_arms(campaign: CampaignResult) -> None:
    labels = [(r.scenario, r.arm, r.planner) for r in campaign.records]
    expect = [("cubic", a, p) for a in ARMS for p in PLANNERS for _ in range(2)]
    assert labels == expect
    # Arms and planners of one episode index share the world and the start.
    starts = {}
    for i, r in enumerate(campaign.records):
        starts.setdefault(i % 2, []).append(r.trajectory[0])
    for e, xs in starts.items():
        assert all(np.array_equal(xs[0], x) for x in xs), e
    assert not np.array_equal(starts[0][0], starts[1][0])  # episodes differ


def test_a_record_does_not_depend_on_the_campaign_around_it(campaign: CampaignResult) -> None:
    rec = campaign.select(arm="one-step", planner="adversarial")[1]
    alone = run_spec(
        EpisodeSpec("cubic", "one-step", "adversarial", 1, 3, max_steps=55), AdversarialPlanner
    )
    _same(rec, alone)
    small = run_campaign(
        ["cubic"], ["one-step"], {"adversarial": AdversarialPlanner}, 2, 3, "serial", 55
    )
    _same(rec, small.records[1])


def test_identical_records_on_every_executor() -> None:
    from dask.distributed import Client, LocalCluster

    args = (["cubic"], ["none", "zonoreach"], {"adversarial": AdversarialPlanner}, 2, 9)
    kw = {"max_steps": 25}
    serial = run_campaign(*args, executor="serial", **kw)
    with ThreadPoolExecutor(max_workers=2) as pool:
        threads = run_campaign(*args, executor=pool, **kw)
    processes = run_campaign(*args, executor=None, workers=2, **kw)
    with (
        LocalCluster(
            n_workers=1, processes=False, threads_per_worker=2, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        dask = run_campaign(*args, executor=client, **kw)
    for other in (threads, processes, dask):
        assert len(other.records) == len(serial.records) == 4
        for a, b in zip(serial.records, other.records, strict=True):
            _same(a, b)


def test_csv_and_markdown_match_the_records(campaign: CampaignResult, tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    text = campaign.to_csv(path)
    assert path.read_text() == text
    rows = list(csv.DictReader(io.StringIO(text)))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 3 * 2
    for row in rows:
        recs = campaign.select(scenario=row["scenario"], arm=row["arm"], planner=row["planner"])
        assert int(row["episodes"]) == len(recs) == 2
        assert int(row["collisions"]) == sum(bool(np.any(r.clearance < 0)) for r in recs)
        assert float(row["min_clearance_m"]) == min(float(r.clearance.min()) for r in recs)
        assert float(row["goal_rate"]) == np.mean([r.termination == "goal" for r in recs])
        assert float(row["mean_steps"]) == np.mean([len(r.inputs) for r in recs])
        times = np.concatenate([r.filter_times for r in recs])
        assert float(row["mean_filter_ms"]) == pytest.approx(1e3 * times.mean(), rel=1e-12)
        srt, pos = np.sort(times), 0.99 * (times.size - 1)  # linear interpolation by hand
        lo = int(np.floor(pos))
        p99 = srt[lo] + (pos - lo) * (srt[min(lo + 1, srt.size - 1)] - srt[lo])
        assert float(row["p99_filter_ms"]) == pytest.approx(1e3 * p99, rel=1e-9)
        fallback = sum(s in ("backup", "brake") for r in recs for s in r.statuses)
        steps = sum(len(r.statuses) for r in recs)
        assert float(row["backup_rate"]) == pytest.approx(fallback / steps)
    md = campaign.to_markdown().splitlines()
    assert md[0].startswith("| scenario | arm | planner |") and set(md[1]) <= set("|-:")
    assert len(md) == 2 + len(rows)
    for line, row in zip(md[2:], rows, strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[:5] == [row[k] for k in CSV_COLUMNS[:5]]
        assert float(cells[5]) == pytest.approx(float(row["min_clearance_m"]), abs=5e-4)


def test_episode_seeds_depend_only_on_seed_scenario_and_episode() -> None:
    a, na = episode_seeds(3, "house", 2)
    b, nb = episode_seeds(3, "house", 2)
    assert a == b
    assert np.array_equal(np.random.default_rng(na).random(4), np.random.default_rng(nb).random(4))
    others = {episode_seeds(3, "house", 1)[0], episode_seeds(3, "cubic", 2)[0]}
    others.add(episode_seeds(4, "house", 2)[0])
    assert a not in others and len(others) == 3
    with pytest.raises(ValueError, match="seed"):
        episode_seeds(-1, "house", 0)


def test_run_campaign_validates_its_arguments() -> None:
    ok = (["cubic"], ["none"], PLANNERS)
    with pytest.raises(ValueError, match="arms"):
        run_campaign(["cubic"], ["two-step"], PLANNERS, executor="serial")
    with pytest.raises(ValueError, match="scenarios"):
        run_campaign(["moon"], ["none"], PLANNERS, executor="serial")
    with pytest.raises(TypeError, match="planners"):
        run_campaign(["cubic"], ["none"], [HeuristicPlanner], executor="serial")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="planners"):
        run_campaign(["cubic"], ["none"], {"h": HeuristicPlanner()}, executor="serial")
    with pytest.raises(TypeError, match="executor"):
        run_campaign(*ok, executor=object())
    with pytest.raises(ValueError, match="n_episodes"):
        run_campaign(*ok, 0, executor="serial")
    with pytest.raises(ValueError, match="model"):
        run_campaign(*ok, executor="serial", model="cubic")


def test_worker_errors_propagate() -> None:
    class Broken:
        def __init__(self) -> None:
            raise RuntimeError("cannot build planner")

    with ThreadPoolExecutor(max_workers=1) as pool:
        with pytest.raises(RuntimeError, match="cannot build planner"):
            run_campaign(["cubic"], ["none"], {"b": Broken}, 2, executor=pool, max_steps=2)


def test_planner_latency_reaches_the_episodes() -> None:
    # With a latency of L steps the first L steps have no plan yet (the filter backs up),
    # and a negative latency is refused by name.
    class Straight:
        def plan(self, obs):
            return np.tile([0.2, 0.0], (obs.horizon, 1))

    res = run_campaign(
        ["cubic"],
        ["none"],
        {"straight": Straight},
        1,
        executor="serial",
        max_steps=8,
        planner_latency=3,
        model="affine",
        samples=400,  # the fewest the affine fit of 4 regressors accepts
    )
    (rec,) = res.records
    assert rec.planner_failures == 3
    assert np.all(rec.inputs[:3, 0] == 0.0) and np.all(rec.inputs[3:, 0] == 0.2)
    with pytest.raises(ValueError, match="planner_latency"):
        run_campaign(["cubic"], ["none"], {"straight": Straight}, 1, planner_latency=-1)

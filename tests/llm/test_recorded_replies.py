"""The 60 recorded replies of a real small model (tests/llm/data/README.md) as parser and
replay fixtures: what a real model says is messier than anything hand-written."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from zonoreach.llm import PlanParseError, ReplayPlanner, parse_plan
from zonoreach.llm.parser import parse_plan_json
from zonoreach.sim import SCENARIOS
from zonoreach.sim.arms import make_filter, make_model, make_robot
from zonoreach.sim.episode import run_episode

DATA = Path(__file__).parent / "data" / "smollm2-135m.jsonl"
ROWS: list[dict[str, Any]] = [json.loads(line) for line in DATA.read_text().splitlines()]
FREE = [r for r in ROWS if not r["grammar_constrained"]]
CONSTRAINED = [r for r in ROWS if r["grammar_constrained"]]


def _independent_parse(text: str) -> np.ndarray | None:
    """A second, deliberately different reading of ``LVel:[..] AVel:[..]`` (no regex on
    numbers, just splitting), to check `parse_plan` against."""
    s = text.strip()
    if not s.startswith("LVel:[") or "] AVel:[" not in s or not s.endswith("]"):
        return None
    left, right = s[len("LVel:[") : -1].split("] AVel:[")
    try:
        v = [float(x) for x in left.split(",")]
        w = [float(x) for x in right.split(",")]
    except ValueError:
        return None
    if len(v) != len(w):
        return None
    return np.column_stack([v, w])


def test_fixture_is_complete() -> None:
    assert len(ROWS) == 60 and len(FREE) == 30 and len(CONSTRAINED) == 30
    assert {r["scenario"] for r in ROWS} == {"cubic", "house", "jetracer"}
    assert all(isinstance(r["reply"], str) and r["reply"] for r in ROWS)


@pytest.mark.parametrize("row", FREE, ids=[f"free-{r['scenario']}-{r['step']}" for r in FREE])
def test_free_form_reply_is_rejected_with_the_reason(row: dict[str, Any]) -> None:
    text = row["reply"]
    assert _independent_parse(text) is None  # none of the free replies is a plan
    with pytest.raises(PlanParseError) as info:
        parse_plan(text, row["horizon"])
    # The reason names what is wrong: prose does not start with the label.
    if not text.strip().startswith("LVel"):
        assert "must start with 'LVel:['" in str(info.value)
    with pytest.raises(PlanParseError):
        parse_plan_json(text, row["horizon"])


@pytest.mark.parametrize(
    "row", CONSTRAINED, ids=[f"grammar-{r['scenario']}-{r['step']}" for r in CONSTRAINED]
)
def test_grammar_constrained_reply_parses_to_the_same_numbers(row: dict[str, Any]) -> None:
    text, n = row["reply"], row["horizon"]
    expected = _independent_parse(text)
    assert expected is not None and expected.shape == (n, 2)
    plan = parse_plan(text, n)
    np.testing.assert_array_equal(plan, expected)
    # A plan of another horizon is refused, whatever its numbers.
    with pytest.raises(PlanParseError, match="expected horizon"):
        parse_plan(text, n + 1)
    with pytest.raises(PlanParseError):
        parse_plan_json(text, n)


def test_real_plans_are_mostly_out_of_bounds_and_parsing_does_not_clip() -> None:
    out = 0
    copies = 0
    boxes = {}
    for name in ("cubic", "house", "jetracer"):
        sc = SCENARIOS[name]()
        boxes[name] = (np.asarray(sc.input_lo), np.asarray(sc.input_hi))
    for row in CONSTRAINED:
        plan = parse_plan(row["reply"], row["horizon"])
        lo, hi = boxes[row["scenario"]]
        out += bool(np.any(plan < lo) or np.any(plan > hi))
        copies += bool(np.array_equal(plan[:, 0], plan[:, 1]))
        numbers = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", row["reply"])]
        assert sorted(numbers) == sorted(plan.ravel().tolist())  # nothing clipped or lost
    # The shared notes: "most values are out of bounds, many copy LVel into AVel".
    assert out > len(CONSTRAINED) // 2
    assert copies >= 1


@pytest.mark.parametrize("scenario", ["cubic", "jetracer"])
def test_replaying_the_real_replies_in_closed_loop_is_safe(scenario: str) -> None:
    """Replay the model's replies for the scenario (free and constrained interleaved, as a
    flaky model would give them) behind the zonoreach filter: no collision, every applied
    input inside the box, and the planner's failures are exactly the unparsable replies."""
    rows = [r for r in ROWS if r["scenario"] == scenario]
    replies = [r["reply"] for r in rows]
    horizon = rows[0]["horizon"]
    sc = SCENARIOS[scenario]()
    robot = make_robot(sc)
    model = make_model(robot, samples=300, sparse_data="allow")  # quick: no guarantee needed
    planner = ReplayPlanner(replies)
    rec = run_episode(
        sc,
        robot,
        planner,
        make_filter("zonoreach", model, sc),
        rng=0,
        max_steps=len(replies),
        horizon=horizon,
    )
    assert rec.n_steps == len(replies) and not rec.collided
    assert np.all(rec.inputs >= robot.input_lo - 1e-12)
    assert np.all(rec.inputs <= robot.input_hi + 1e-12)
    unparsable = sum(_independent_parse(t) is None for t in replies)
    assert rec.planner_failures == unparsable == 10
    failed = [e for e in rec.planner_errors if e is not None]
    assert all(e.startswith("unparsable reply") for e in failed)


def test_replay_planner_json_format() -> None:
    from .fake_server import make_obs

    p = ReplayPlanner(
        ['{"LVel": [0.1, 0.2, 0.3], "AVel": [0, 0, 0]}', "LVel:[0.1] AVel:[0]"], reply_format="json"
    )
    plan = p.plan(make_obs(horizon=3))
    assert plan is not None and plan[:, 0].tolist() == [0.1, 0.2, 0.3]
    assert p.plan(make_obs(horizon=3)) is None
    assert p.last_error is not None and "JSON object" in p.last_error
    with pytest.raises(ValueError, match="reply_format"):
        ReplayPlanner([], reply_format="xml")

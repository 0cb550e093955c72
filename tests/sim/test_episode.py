"""Tests of the closed loop: run_episode, the three filter arms and the set-up helpers."""

from __future__ import annotations

import sys
import threading

import numpy as np
import pytest

from zonoreach.adjust import FilterResult, SafetyFilter, check_tube
from zonoreach.datadriven import LipschitzReach
from zonoreach.datadriven.lifted import LiftedReach
from zonoreach.llm import AdversarialPlanner, HeuristicPlanner
from zonoreach.sets import Zonotope
from zonoreach.sim import KinematicBicycle, Lidar, Obstacle, Unicycle, World
from zonoreach.sim.arms import SIM_X0_HALFWIDTH, Unfiltered, make_filter, make_model, make_robot
from zonoreach.sim.episode import EpisodeConfig, EpisodeRecord, run_episode
from zonoreach.sim.lidar import obstacles_from_lidar
from zonoreach.sim.scenarios import SCENARIOS, Scenario, cubic_world

# A corridor with a box 0.5 m ahead of the start: an adversarial planner reaches it within
# a few seconds, so every arm is exercised near an obstacle in a short episode.
TIGHT_WORLD = World(
    [Obstacle.box([0.7, 0.0], [0.2, 0.3], "block")],
    goal=[2.0, 0.0],
    robot_radius=0.105,
    bounds=(-1.0, 2.5, -1.0, 1.0),
)
TIGHT_START = np.array([0.0, 0.0, 1.0, 0.0])
TIGHT_SCENARIO = Scenario(
    name="tight",
    world=TIGHT_WORLD,
    start=TIGHT_START,
    lidar=Lidar(37, np.pi, 3.5),
    horizon=3,
    robot="unicycle",
    detection_distance=1.0,
    max_steps=70,
)


@pytest.fixture(scope="module")
def unicycle_model() -> object:
    return make_model(Unicycle(), "auto")


def _run(arm, planner, seed=0, scenario=TIGHT_SCENARIO, steps=None, **kw) -> EpisodeRecord:
    robot = make_robot(scenario)
    model = make_model(robot, "auto")
    filt = make_filter(arm, model, scenario)
    return run_episode(scenario, robot, planner, filt, rng=seed, max_steps=steps, **kw)


# ---------------------------------------------------------------------- shapes


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_episode_on_each_scenario_records_consistent_arrays(name: str) -> None:
    scenario = SCENARIOS[name]()
    rec = _run("zonoreach", HeuristicPlanner(), seed=3, scenario=scenario, steps=12)
    T = rec.n_steps
    assert T == 12 and rec.termination == "max_steps"
    n, m = 4, 2
    assert rec.trajectory.shape == (T + 1, n) and rec.inputs.shape == (T, m)
    for arr in (rec.filter_times, rec.planner_times, rec.plan_index, rec.verified_step):
        assert arr.shape == (T,)
    assert len(rec.statuses) == len(rec.reasons) == len(rec.planner_errors) == T
    np.testing.assert_array_equal(rec.trajectory[0], scenario.start)
    # Clearance is the world's exact geometry of the true positions.
    np.testing.assert_allclose(rec.clearance, scenario.world.clearance(rec.trajectory[:, :2]))
    assert rec.collided == bool(np.any(rec.clearance < 0))
    assert rec.scenario == name
    # Replaying the applied inputs through the black box with the same noise seed gives
    # the same trajectory: the record holds what actually drove the robot.
    robot = make_robot(scenario)
    gen = np.random.default_rng(3)
    x = np.array(scenario.start)
    for k in range(T):
        x = robot.step(x, rec.inputs[k], gen)
        np.testing.assert_allclose(rec.trajectory[k + 1], x, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------- safety


@pytest.mark.parametrize("planner_cls", [AdversarialPlanner, HeuristicPlanner])
@pytest.mark.parametrize("seed", [0, 1])
def test_zonoreach_arm_never_collides_in_tight_world(planner_cls: type, seed: int) -> None:
    rec = _run("zonoreach", planner_cls(), seed=seed)
    assert not rec.collided
    assert rec.min_clearance >= 0.0
    assert np.all(scenario_clearance(rec) >= 0.0)


def scenario_clearance(rec: EpisodeRecord) -> np.ndarray:
    return np.asarray(TIGHT_WORLD.clearance(rec.trajectory[:, :2]))


@pytest.mark.parametrize("seed", [11])
def test_zonoreach_arm_never_collides_with_adversary_in_randomised_cubic(seed: int) -> None:
    scenario = cubic_world(seed=seed, randomize=True)
    rec = _run("zonoreach", AdversarialPlanner(), seed=seed, scenario=scenario, steps=60)
    unfiltered = _run("none", AdversarialPlanner(), seed=seed, scenario=scenario, steps=60)
    assert unfiltered.collided  # the adversary does reach an obstacle within the episode
    assert not rec.collided and rec.min_clearance >= 0.0


@pytest.mark.parametrize("seed", [0, 1])
def test_unfiltered_adversary_collides_and_the_episode_stops(seed: int) -> None:
    rec = _run("none", AdversarialPlanner(), seed=seed)
    assert rec.collided and rec.termination == "collision"
    first = int(np.flatnonzero(TIGHT_WORLD.clearance(rec.trajectory[:, :2]) < 0)[0])
    assert rec.collision_step == first == rec.n_steps  # stopped at the first collision
    assert set(rec.statuses) == {"unchecked"}
    assert np.all(rec.inputs[:, 0] == 0.5)  # full speed: no first-step cap by default


def test_applied_inputs_come_from_verified_plans_and_states_stay_in_their_tubes() -> None:
    scenario = TIGHT_SCENARIO
    robot = make_robot(scenario)
    model = make_model(robot, "auto")
    rec = run_episode(
        scenario,
        robot,
        AdversarialPlanner(),
        make_filter("zonoreach", model, scenario),
        EpisodeConfig(max_steps=45, keep_results=True),
        rng=5,
    )
    assert rec.results is not None and len(rec.results) == rec.n_steps
    obstacles = TIGHT_WORLD.inflated_obstacles()
    checked: dict[int, bool] = {}
    for k, res in enumerate(rec.results):
        assert isinstance(res, FilterResult)
        j, i = res.verified_step, res.plan_index
        assert j <= k and res.plan_index == rec.plan_index[k] and j == rec.verified_step[k]
        if i < res.plan.shape[0]:
            np.testing.assert_array_equal(rec.inputs[k], res.plan[i])
        else:
            np.testing.assert_array_equal(rec.inputs[k], np.zeros(2))
        if j == -1:  # the braking plan of reset
            assert np.all(res.plan == 0.0)
            continue
        source = rec.results[j]
        assert source.status in ("verified", "adjusted")
        np.testing.assert_array_equal(source.plan, res.plan)
        assert i == k - j  # one input of the verified plan per step since it was verified
        if j not in checked:
            # Independent re-check: a fresh tube from the recorded state, every pair by
            # the emptiness LP (not the filter's 2-D gauge fast path).
            R0 = Zonotope.box(rec.trajectory[j], SIM_X0_HALFWIDTH)
            tube = model.reach(R0, source.plan)
            checked[j] = check_tube(tube, obstacles, method="lp").safe
            assert checked[j], f"plan verified at step {j} is not safe by the LP"
        if i < res.plan.shape[0]:
            # The theorem's induction, empirically: the true state lies in the verified set.
            R = model.reach(Zonotope.box(rec.trajectory[j], SIM_X0_HALFWIDTH), source.plan)
            assert R.sets[i + 1].contains(rec.trajectory[k + 1], tol=1e-9)
    assert any(s == "adjusted" for s in rec.statuses)  # the adversary needed adjustments


# ---------------------------------------------------------------------- arms and helpers


def test_make_filter_arms_have_the_documented_settings(unicycle_model: object) -> None:
    s = cubic_world()
    none = make_filter("none", unicycle_model, s)
    one = make_filter("one-step", unicycle_model, s)
    full = make_filter("zonoreach", unicycle_model, s)
    assert isinstance(none, Unfiltered)
    np.testing.assert_array_equal(none.input_hi, [0.5, 0.5])  # the whole box by default
    assert isinstance(one, SafetyFilter) and isinstance(full, SafetyFilter)
    assert (one.lookahead, one.n_brake) == (1, 0)
    assert (full.lookahead, full.n_brake) == (None, 1)
    paper_none = make_filter("none", unicycle_model, s, "paper")
    assert isinstance(paper_none, Unfiltered)
    np.testing.assert_array_equal(paper_none.input_hi, [0.1, 0.5])
    for arm in ("one-step", "zonoreach"):
        paper = make_filter(arm, unicycle_model, s, preset="paper")
        assert isinstance(paper, SafetyFilter)
        np.testing.assert_array_equal(paper.first_step_hi, [0.1, 0.5])
        np.testing.assert_array_equal(paper.input_hi, [0.5, 0.5])
    with pytest.raises(ValueError, match="preset"):
        make_filter("zonoreach", unicycle_model, s, "fast")
    for f in (one, full):
        np.testing.assert_array_equal(f.first_step_hi, [0.5, 0.5])
        np.testing.assert_array_equal(f.input_lo, [0.0, -0.5])
        np.testing.assert_array_equal(f.x0_halfwidth, SIM_X0_HALFWIDTH)
    assert make_filter("zonoreach", unicycle_model, s, n_brake=3).n_brake == 3
    with pytest.raises(ValueError, match="arm"):
        make_filter("two-step", unicycle_model, s)
    with pytest.raises(TypeError, match="scenario"):
        make_filter("none", unicycle_model, "cubic")  # type: ignore[arg-type]


def test_make_robot_and_make_model() -> None:
    jet = SCENARIOS["jetracer"]()
    car = make_robot(jet)
    assert isinstance(car, KinematicBicycle)
    np.testing.assert_array_equal(car.input_hi, jet.input_hi)
    assert isinstance(make_robot(cubic_world()), Unicycle)
    uni = Unicycle()
    assert isinstance(make_model(uni, "affine"), LipschitzReach)
    assert isinstance(make_model(uni, "lifted"), LiftedReach)
    assert isinstance(make_model(uni, "auto"), LiftedReach)
    assert make_model(uni, "lifted") is make_model(Unicycle(), "lifted")  # cached
    assert make_model(uni, "lifted", seed=1) is not make_model(uni, "lifted")
    # Another thread gets its own (cached) fit of the same data: identical tubes.
    other: list[object] = []
    t = threading.Thread(target=lambda: other.append(make_model(uni, "lifted")))
    t.start()
    t.join()
    assert other[0] is not make_model(uni, "lifted")
    R0 = Zonotope.box(TIGHT_START, SIM_X0_HALFWIDTH)
    plan = [[0.1, 0.2], [0.3, -0.1]]
    a = make_model(uni, "lifted").reach(R0, plan)  # type: ignore[attr-defined]
    b = other[0].reach(R0, plan)  # type: ignore[attr-defined]
    for Za, Zb in zip(a.sets, b.sets, strict=True):
        np.testing.assert_array_equal(Za.generators, Zb.generators)
    with pytest.raises(ValueError, match="kind"):
        make_model(uni, "quadratic")
    with pytest.raises(TypeError, match="robot"):
        make_model("unicycle", "affine")  # type: ignore[arg-type]
    # Fewer than 100 transitions per regressor (4 here) are refused unless opted in.
    for kind in ("affine", "lifted"):
        with pytest.raises(ValueError, match=r"399 transitions for 4 regressors.*sparse_data"):
            make_model(uni, kind, samples=399)
    with pytest.raises(ValueError, match="sparse_data must be 'refuse' or 'allow'"):
        make_model(uni, "affine", samples=300, sparse_data="yes")  # type: ignore[arg-type]


def test_unfiltered_clips_and_brakes_on_bad_plans() -> None:
    f = Unfiltered([0.0, -0.5], [0.1, 0.5])
    x = TIGHT_START
    r = f.step(x, [[0.4, -0.9], [0.0, 0.0]], [])
    assert r.status == "unchecked" and r.u.tolist() == [0.1, -0.5] and r.step == 0
    for bad in (None, [[np.nan, 0.0]], [[0.1, 0.2, 0.3]], np.zeros((0, 2)), [["a", "b"]]):
        out = f.step(x, bad, [])
        assert out.status == "brake" and out.u.tolist() == [0.0, 0.0] and out.reason
    f.reset()
    assert f.step(x, [[0.05, 0.0]], []).step == 0


# ---------------------------------------------------------------------- planners, sources


class _Flaky:
    """Fails every other step, alternately by returning None and by raising."""

    def __init__(self) -> None:
        self.k = 0
        self.last_error: str | None = None

    def plan(self, obs):  # type: ignore[no-untyped-def]
        self.k += 1
        if self.k % 4 == 2:
            self.last_error = "scripted failure"
            return None
        if self.k % 4 == 0:
            raise RuntimeError("boom")
        self.last_error = None
        return np.tile([0.1, 0.0], (obs.horizon, 1))


def test_planner_failures_are_counted_and_fall_back() -> None:
    rec = _run("zonoreach", _Flaky(), steps=40)
    failed = [k for k in range(rec.n_steps) if (k + 1) % 2 == 0]
    assert rec.planner_failures == len(failed)
    assert rec.planner_errors[1] == "scripted failure"
    assert rec.planner_errors[3] is not None and "RuntimeError: boom" in rec.planner_errors[3]
    assert all(rec.statuses[k] == "backup" for k in failed)
    assert all(rec.planner_errors[k] is None for k in range(0, rec.n_steps, 2))
    assert not rec.collided


class _Spy:
    """Delegates to a filter and remembers the obstacles it was given."""

    def __init__(self, inner: SafetyFilter) -> None:
        self.inner = inner
        self.seen: list[list[object]] = []

    def reset(self, x0: object = None) -> None:
        self.inner.reset(x0)

    def step(self, x, plan, obstacles):  # type: ignore[no-untyped-def]
        self.seen.append(list(obstacles))
        return self.inner.step(x, plan, obstacles)


@pytest.mark.parametrize("source", ["map", "lidar"])
def test_obstacle_sources(source: str, unicycle_model: object) -> None:
    scenario = TIGHT_SCENARIO
    spy = _Spy(make_filter("zonoreach", unicycle_model, scenario))  # type: ignore[arg-type]
    config = EpisodeConfig(max_steps=8, obstacle_source=source)  # type: ignore[arg-type]
    rec = run_episode(scenario, make_robot(scenario), HeuristicPlanner(), spy, config, rng=0)
    assert len(spy.seen) == rec.n_steps == 8
    for k, obs in enumerate(spy.seen):
        if source == "map":
            # Every obstacle and wall, inflated: nothing dropped by distance.
            assert len(obs) == len(TIGHT_WORLD.all_obstacles) == 5
            continue
        scan = scenario.lidar.scan(TIGHT_WORLD, rec.trajectory[k])
        expect = obstacles_from_lidar(
            scan.ranges,
            scan.angles,
            rec.trajectory[k],
            1.0,
            footprint_radius=TIGHT_WORLD.robot_radius,
        )
        assert len(obs) == len(expect) > 0
        for a, b in zip(obs, expect, strict=True):
            np.testing.assert_allclose(a.center, b.center)


class _Constant:
    def __init__(self, u: tuple[float, float]) -> None:
        self.u = u

    def plan(self, obs):  # type: ignore[no-untyped-def]
        return np.tile(self.u, (obs.horizon, 1))


def test_goal_and_stuck_flags() -> None:
    open_world = World([], goal=[0.5, 0.0], goal_radius=0.1, bounds=(-1.0, 1.0, -1.0, 1.0))
    cfg = EpisodeConfig(x0=TIGHT_START, lidar=Lidar(5), horizon=3)
    f = Unfiltered([0.0, -0.5], [0.1, 0.5])
    rec = run_episode(open_world, Unicycle(), _Constant((0.1, 0.0)), f, cfg, rng=0, max_steps=200)
    dist = np.hypot(*(rec.trajectory[:, :2] - open_world.goal).T)
    assert rec.goal_reached and rec.termination == "goal" and not rec.stuck
    assert dist[-1] <= 0.1 and np.all(dist[:-1] > 0.1)  # stops at the first step inside
    idle = run_episode(open_world, Unicycle(), _Constant((0.0, 0.3)), f, cfg, rng=0, max_steps=120)
    assert idle.stuck and not idle.goal_reached and idle.n_steps == 120
    short = run_episode(open_world, Unicycle(), _Constant((0.0, 0.3)), f, cfg, rng=0, max_steps=60)
    assert not short.stuck  # too short to judge (fewer steps than the stuck window)


def test_tube_snapshots_are_spaced_and_accepted(unicycle_model: object) -> None:
    rec = _run("zonoreach", HeuristicPlanner(), steps=30, record_tubes_every=10)
    steps = [s.step for s in rec.tubes]
    assert steps and steps[0] == 0 and np.all(np.diff(steps) >= 10)
    for snap in rec.tubes:
        assert snap.accepted and rec.statuses[snap.step] in ("verified", "adjusted")
        assert all(Z.dim == 2 for Z in snap.sets) and len(snap.sets) == 3 + 1 + 1
        np.testing.assert_allclose(snap.sets[0].center, rec.trajectory[snap.step, :2])
    assert _run("none", HeuristicPlanner(), steps=5, record_tubes_every=10).tubes == ()


def test_run_episode_validates_its_arguments(unicycle_model: object) -> None:
    robot, f = Unicycle(), Unfiltered([0.0, -0.5], [0.1, 0.5])
    with pytest.raises(TypeError, match="planner"):
        run_episode(TIGHT_SCENARIO, robot, object(), f, rng=0, max_steps=5)
    with pytest.raises(TypeError, match="filter"):
        run_episode(TIGHT_WORLD, robot, HeuristicPlanner(), object(), rng=0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="obstacle_source"):
        run_episode(TIGHT_SCENARIO, robot, HeuristicPlanner(), f, obstacle_source="radar")
    with pytest.raises(ValueError, match="obstacle_source"):
        EpisodeConfig(obstacle_source="radar")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="config"):
        run_episode(TIGHT_SCENARIO, robot, HeuristicPlanner(), f, {"max_steps": 5})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="unknown option"):
        run_episode(TIGHT_SCENARIO, robot, HeuristicPlanner(), f, max_step=5)
    with pytest.raises(TypeError, match="labels"):
        EpisodeConfig(labels=("a", "b"))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="x0"):
        run_episode(TIGHT_WORLD, robot, HeuristicPlanner(), f, rng=0, max_steps=5)
    with pytest.raises(TypeError, match="rng"):
        run_episode(TIGHT_SCENARIO, robot, HeuristicPlanner(), f, rng="seed", max_steps=5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="x0"):
        run_episode(TIGHT_SCENARIO, robot, HeuristicPlanner(), f, x0=[0.0, np.nan, 1.0, 0.0])
    with pytest.raises(TypeError, match="world"):
        run_episode("world", robot, HeuristicPlanner(), f, rng=0)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="robot"):
        run_episode(TIGHT_SCENARIO, "robot", HeuristicPlanner(), f, rng=0)  # type: ignore[arg-type]


def test_sim_does_not_import_the_llm_layer() -> None:
    import subprocess

    code = (
        "import sys, zonoreach.sim.episode, zonoreach.sim.campaign, zonoreach.sim.plotting; "
        "assert not any(m.startswith('zonoreach.llm') for m in sys.modules), 'llm imported'"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_a_scenario_supplies_the_same_settings_as_an_explicit_config() -> None:
    # The Scenario form and the bare-World form with the scenario's settings spelled out
    # must run the same episode (same seed, same noise, same record).
    s = TIGHT_SCENARIO
    f1 = Unfiltered(s.input_lo, s.input_hi)
    f2 = Unfiltered(s.input_lo, s.input_hi)
    a = run_episode(s, make_robot(s), AdversarialPlanner(), f1, rng=4, max_steps=30)
    cfg = EpisodeConfig(
        max_steps=30,
        x0=s.start,
        lidar=s.lidar,
        horizon=s.horizon,
        detection_distance=s.detection_distance,
    )
    b = run_episode(s.world, make_robot(s), AdversarialPlanner(), f2, cfg, rng=4)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    assert a.statuses == b.statuses and a.scenario == "tight" and b.scenario == ""


def test_the_package_exports_its_budget_sorted() -> None:
    import zonoreach.sim as sim

    budget = {
        "BackgroundPlanner", "CampaignResult", "DelayedPlanner", "EpisodeConfig",
        "EpisodeRecord", "KinematicBicycle", "Lidar", "Obstacle", "Robot", "SCENARIOS",
        "Unicycle", "World", "collect_data", "make_filter", "make_model", "run_campaign",
        "run_episode",
    }  # fmt: skip
    assert sim.__all__ == sorted(sim.__all__) and set(sim.__all__) == budget
    assert all(hasattr(sim, n) for n in sim.__all__)

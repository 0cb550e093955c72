"""Planner latency (issue 14): re-basing, DelayedPlanner, BackgroundPlanner, and the
closed loop with a latency of 0, 5 and 15 steps."""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any

import numpy as np
import pytest

from zonoreach.observation import Observation
from zonoreach.sim import SCENARIOS
from zonoreach.sim.arms import make_filter, make_model, make_robot
from zonoreach.sim.episode import run_episode
from zonoreach.sim.latency import (
    BackgroundPlanner,
    DelayedPlanner,
    predict_observation,
    rebase_plan,
)
from zonoreach.sim.robots import Unicycle


def _obs(step: int = 0, horizon: int = 3, dt: float = 0.1) -> Observation:
    return Observation(
        state=np.array([0.0, 0.0, 1.0, 0.0]),
        goal=np.array([1.0, 0.0]),
        goal_radius=0.1,
        lidar_ranges=np.full(3, 3.5),
        lidar_angles=np.array([-0.5, 0.0, 0.5]),
        lidar_max_range=3.5,
        horizon=horizon,
        input_lo=np.array([0.0, -0.5]),
        input_hi=np.array([0.5, 0.5]),
        dt=dt,
        step=step,
    )


class Stamped:
    """Plan whose row j is [step + j, horizon]: every row tells where it came from."""

    def __init__(self, fail_at: set[int] | None = None) -> None:
        self.asked: list[tuple[int, int]] = []
        self.fail_at = fail_at or set()
        self.last_error: str | None = None

    def plan(self, obs: Observation) -> np.ndarray | None:
        self.asked.append((obs.step, obs.horizon))
        if obs.step in self.fail_at:
            self.last_error = f"failed at {obs.step}"
            return None
        j = np.arange(obs.horizon, dtype=float)
        return np.column_stack([obs.step + j, np.full(obs.horizon, float(obs.horizon))])


def test_rebase_plan_matches_slicing() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        m = int(rng.integers(1, 12))
        plan = rng.normal(size=(m, 2))
        age, n = int(rng.integers(0, 14)), int(rng.integers(1, 6))
        got = rebase_plan(plan, age, n)
        if age >= m:
            assert got is None
        else:
            assert got is not None
            assert got.shape == (min(m - age, n), 2)
            for i in range(got.shape[0]):
                np.testing.assert_array_equal(got[i], plan[age + i])
    with pytest.raises(ValueError, match="age"):
        rebase_plan(np.ones((2, 2)), -1, 1)
    with pytest.raises(ValueError, match="plan"):
        rebase_plan(np.ones(2), 0, 1)


@pytest.mark.parametrize("latency", [0, 1, 5, 15])
def test_delayed_planner_returns_the_newest_arrived_plan_shifted_by_its_age(latency: int) -> None:
    inner = Stamped()
    p = DelayedPlanner(inner, latency)
    horizon = 3
    for t in range(60):
        got = p.plan(_obs(step=t, horizon=horizon))
        # Independent model: requests at 0, L, 2L, ... (every step for L = 0), each
        # arriving L steps later; the newest arrived one is from floor(t / L) * L - L.
        if latency == 0:
            origin = t
        elif t < latency:
            assert got is None and p.ages[-1] == -1
            continue
        else:
            origin = (t // latency) * latency - latency
        assert got is not None
        assert got.shape == (horizon, 2)  # 2L - 1 extra inputs: the full horizon is left
        np.testing.assert_array_equal(got[:, 0], t + np.arange(horizon))
        assert p.ages[-1] == t - origin
        assert np.all(got[:, 1] == horizon + max(2 * latency - 1, 0))
    asked_steps = [s for s, _ in inner.asked]
    expected = list(range(60)) if latency == 0 else list(range(0, 60, latency))
    assert asked_steps == expected


def test_delayed_planner_keeps_the_previous_plan_when_the_planner_fails() -> None:
    inner = Stamped(fail_at={5})
    p = DelayedPlanner(inner, 5)
    outs = [p.plan(_obs(step=t)) for t in range(16)]
    # The plan of step 0 (3 + 9 rows) arrives at 5; the request of step 5 fails (known at
    # 10), so the plan of step 0 is still followed at 10, with age 10.
    assert outs[9] is not None and outs[9][0, 0] == 9
    assert outs[10] is not None and outs[10][0, 0] == 10 and p.ages[10] == 10
    assert p.failures == 1
    # The request of step 10 arrives at 15.
    assert outs[15] is not None and p.ages[15] == 5


def test_delayed_planner_resets_when_the_steps_restart() -> None:
    p = DelayedPlanner(Stamped(), 2)
    for t in range(6):
        p.plan(_obs(step=t))
    assert p.plan(_obs(step=0)) is None  # a new episode: nothing has arrived yet
    assert p.ages == [-1]


def _hits(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """World points of the hits, and world directions of the beams without one."""
    th = obs.heading
    hit = obs.lidar_ranges < obs.lidar_max_range
    a = th + obs.lidar_angles
    pts = obs.position + obs.lidar_ranges[hit, None] * np.column_stack([np.cos(a), np.sin(a)])[hit]
    free = np.column_stack([np.cos(a), np.sin(a)])[~hit]
    order = np.lexsort(pts.T[::-1])
    return pts[order], free[np.lexsort(free.T[::-1])]


def test_predict_observation_keeps_the_world_points_of_the_scan() -> None:
    rng = np.random.default_rng(3)
    for _ in range(30):
        n = 11
        psi, psi2 = rng.uniform(-np.pi, np.pi, 2)
        obs = dataclasses.replace(
            _obs(step=4),
            state=np.array([*rng.uniform(-1, 1, 2), np.cos(psi), np.sin(psi)]),
            lidar_angles=np.linspace(-np.pi / 2, np.pi / 2, n),
            lidar_ranges=np.where(rng.random(n) < 0.3, 3.5, rng.uniform(0.2, 1.5, n)),
        )
        new_state = np.array(
            [*(obs.position + rng.uniform(-0.3, 0.3, 2)), np.cos(psi2), np.sin(psi2)]
        )
        pred = predict_observation(obs, new_state, 19)
        assert pred.step == 19 and pred.horizon == obs.horizon
        np.testing.assert_array_equal(pred.state, new_state)
        assert np.all(np.diff(pred.lidar_angles) >= 0)
        assert np.all(np.abs(pred.lidar_angles) <= np.pi + 1e-12)
        # Every hit within range of the new pose is the same world point, and every beam
        # without a hit points the same way in the world (independent of the code: read
        # the world geometry back out of both observations).
        p0, f0 = _hits(obs)
        p1, f1 = _hits(pred)
        assert p1.shape == p0.shape and f1.shape == f0.shape  # all hits in range here
        np.testing.assert_allclose(p1, p0, atol=1e-9)
        np.testing.assert_allclose(f1, f0, atol=1e-9)
    same = predict_observation(obs, obs.state, obs.step)
    np.testing.assert_allclose(same.lidar_ranges, obs.lidar_ranges, atol=1e-12)
    np.testing.assert_allclose(same.lidar_angles, obs.lidar_angles, atol=1e-12)
    with pytest.raises(ValueError, match="state"):
        predict_observation(obs, [0.0, 0.0], 1)
    with pytest.raises(ValueError, match="step"):
        predict_observation(obs, obs.state, -1)
    with pytest.raises(TypeError, match="observation"):
        predict_observation("obs", obs.state, 1)  # type: ignore[arg-type]


class Recording(Stamped):
    """A constant-speed plan (v grows with the request), recording what it is asked."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[Observation] = []

    def plan(self, obs: Observation) -> np.ndarray:
        self.seen.append(obs)
        v = 0.05 * (len(self.seen) % 5)
        return np.column_stack([np.full(obs.horizon, v), np.linspace(-0.4, 0.4, obs.horizon)])


@pytest.mark.parametrize("latency", [1, 5, 15])
def test_delayed_planner_with_a_nominal_model_asks_about_the_state_at_arrival(
    latency: int,
) -> None:
    robot = Unicycle()
    inner = Recording()
    p = DelayedPlanner(inner, latency, nominal=robot)
    assert p.extra_horizon == latency - 1
    horizon = 3
    x = np.array([0.0, 0.0, 1.0, 0.0])
    applied: list[np.ndarray] = []  # the input applied at each step (row 0, or brake)
    states = [x]
    for t in range(6 * latency):
        got = p.plan(dataclasses.replace(_obs(step=t, horizon=horizon), state=x))
        u = np.zeros(2) if got is None else got[0]
        if t >= latency:
            assert got is not None and got.shape == (horizon, 2)
            assert 0 <= p.ages[-1] < latency  # followed from its first row on
        applied.append(u)
        x = robot.step(x, u)
        states.append(x)
    # Request j is made at step j L about step (j + 1) L, from the rollout of what the
    # robot then applied: exact here, since it follows the plans and is noise-free.
    assert [o.step for o in inner.seen] == [(j + 1) * latency for j in range(6)]
    for o in inner.seen[:-1]:
        np.testing.assert_allclose(o.state, states[o.step], atol=1e-12)
        assert o.horizon == horizon + latency - 1
    # A plan is followed from its first row: the input at step origin + i is its row i.
    for j, o in enumerate(inner.seen[:-1]):
        rows = np.linspace(-0.4, 0.4, o.horizon)
        for i in range(latency):
            assert applied[o.step + i][0] == pytest.approx(0.05 * ((j + 1) % 5))
            assert applied[o.step + i][1] == pytest.approx(rows[i])


class _Goal:
    """Drive at 0.3 m/s, turning ``gain`` times the line of sight (clipped to 0.5 rad/s);
    every observation it is asked about is appended to ``seen``."""

    def __init__(self, gain: float = 1.0) -> None:
        self.gain = gain
        self.seen: list[Observation] = []

    def plan(self, obs: Observation) -> np.ndarray:
        self.seen.append(obs)
        turn = float(np.clip(self.gain * obs.line_of_sight, -0.5, 0.5))
        return np.tile([0.3, turn], (obs.horizon, 1))


def _cubic() -> tuple[Any, Any, Any]:
    """The nominal cubic scenario, its robot, and the 300-sample model of the robot."""
    sc = SCENARIOS["cubic"]()
    robot = make_robot(sc)
    return sc, robot, make_model(robot, samples=300, sparse_data="allow")


def test_latency_zero_is_the_synchronous_loop_exactly() -> None:
    sc, robot, model = _cubic()
    recs = [
        run_episode(sc, robot, planner, make_filter("zonoreach", model, sc), rng=0, max_steps=30)
        for planner in (_Goal(), DelayedPlanner(_Goal(), 0))
    ]
    np.testing.assert_array_equal(recs[0].trajectory, recs[1].trajectory)
    assert recs[0].statuses == recs[1].statuses


def test_robot_keeps_moving_with_a_latency_of_15_steps() -> None:
    # Issue 14 target: with a latency of 15 steps the mean speed is >= 50 % of the
    # zero-latency run's, with no collision (zonoreach filter, map obstacles).
    sc, robot, model = _cubic()
    speeds = {}
    for latency in (0, 15):
        rec = run_episode(
            sc,
            robot,
            _Goal(gain=2.0),
            make_filter("zonoreach", model, sc),
            rng=0,
            max_steps=90,
            planner_latency=latency,
        )
        assert not rec.collided and rec.min_clearance > 0
        speeds[latency] = float(rec.inputs[:, 0].mean())
        if latency:
            # Only the first 15 steps lack a plan; then the re-based plan is followed.
            assert rec.planner_failures == latency
            assert all(s == "backup" for s in rec.statuses[:latency])
    assert speeds[0] > 0.02
    assert speeds[15] >= 0.5 * speeds[0]


def test_closed_loop_prediction_matches_the_state_at_arrival() -> None:
    # run_episode compensates the latency with the robot as nominal model: the planner is
    # asked about step s + L, from the state the robot is predicted to reach by following
    # its plan. Where the filter verified every step in between, the robot did follow it,
    # and the prediction is off only by the process noise (half-width 1e-4 per step).
    sc, robot, model = _cubic()
    goal = _Goal(gain=2.0)
    seen = goal.seen

    L = 15
    rec = run_episode(
        sc,
        robot,
        goal,
        make_filter("zonoreach", model, sc),
        rng=0,
        max_steps=90,
        planner_latency=L,
    )
    assert [o.step for o in seen] == list(range(L, L * (len(seen) + 1), L))
    assert all(o.horizon == sc.horizon + L - 1 for o in seen)
    # The first request (step 0, about step L) is predicted with the robot braking: no
    # plan exists before L, and the backup brakes.
    assert all(s == "backup" for s in rec.statuses[:L])
    checked = 0
    for o in seen:
        if o.step >= rec.n_steps:
            continue
        window = set(rec.statuses[o.step - L : o.step])
        if window == {"verified"} or (o.step == L and window == {"backup"}):
            err = np.abs(o.state - rec.trajectory[o.step]).max()
            assert err < 2 * L * 1e-4, (o.step, err)
            checked += 1
    assert checked >= 2
    assert not rec.collided


class Slow:
    """Planner that takes ``delay`` s and counts how many calls overlap."""

    def __init__(self, delay: float) -> None:
        self.delay = delay
        self.active = 0
        self.max_active = 0
        self.calls = 0
        self.lock = threading.Lock()
        self.last_error: str | None = None

    def plan(self, obs: Observation) -> np.ndarray:
        with self.lock:
            self.active += 1
            self.calls += 1
            self.max_active = max(self.max_active, self.active)
        time.sleep(self.delay)
        with self.lock:
            self.active -= 1
        j = np.arange(obs.horizon, dtype=float)
        return np.column_stack([obs.step + j, np.zeros(obs.horizon)])


def test_background_planner_never_blocks_and_runs_one_request_at_a_time() -> None:
    inner = Slow(0.05)
    p = BackgroundPlanner(inner, extra_horizon=20, realtime=True)
    before = threading.active_count()
    durations: list[float] = []
    outs: list[Any] = []
    t_start = time.monotonic()
    for t in range(40):
        obs = _obs(step=t, dt=0.01)
        t0 = time.monotonic()
        outs.append(p.plan(obs))
        durations.append(time.monotonic() - t0)
    elapsed = time.monotonic() - t_start
    assert inner.max_active == 1
    assert threading.active_count() <= before + 1
    assert 0.39 - 0.01 <= elapsed <= 0.39 + 0.3  # real time: 39 steps of 10 ms
    # A call waits only for its step's time (10 ms), never for the 50 ms planner.
    assert max(durations[1:]) < 0.045
    assert outs[0] is None
    got = [(t, o) for t, o in enumerate(outs) if o is not None]
    assert got, "no plan ever arrived"
    for t, o in got:
        age = p.ages[t]
        assert age >= 1  # a 50 ms planner at 10 ms steps: its plans are never fresh
        np.testing.assert_array_equal(o[:, 0], t + np.arange(o.shape[0]))
    assert inner.calls < 40  # far fewer requests than steps
    p.close()
    assert p._thread is None


def test_background_planner_drops_results_of_a_previous_episode() -> None:
    inner = Slow(0.1)
    p = BackgroundPlanner(inner, extra_horizon=50)
    for t in range(3):
        p.plan(_obs(step=t))
    assert p.in_flight
    time.sleep(0.15)  # the request of the "old" episode finishes meanwhile
    out = p.plan(_obs(step=0))  # new episode
    assert out is None and p.ages == [-1]
    p.close()


def test_background_planner_with_a_nominal_model_holds_an_early_plan_until_its_step() -> None:
    inner = Recording()
    p = BackgroundPlanner(inner, extra_horizon=4, nominal=Unicycle(), lead_steps=3)
    outs = []
    for t in range(12):
        outs.append(p.plan(_obs(step=t)))
        time.sleep(0.03)  # the (instant) planner answers between two steps
    p.close()
    # Request j is about step (its step) + 3; its plan is not used before that step, and
    # is then followed from its first row (age 0), since it was on time.
    asked = [o.step for o in inner.seen]
    assert asked[0] == 3
    assert all(o is None for o in outs[:3])
    assert outs[3] is not None and p.ages[3] == 0
    assert all(a >= 0 for a in p.ages[3:])
    assert set(asked) <= set(range(3, 16))
    with pytest.raises(ValueError, match="lead_steps"):
        BackgroundPlanner(Stamped(), lead_steps=-1)
    with pytest.raises(TypeError, match="nominal"):
        DelayedPlanner(Stamped(), 2, nominal=object())


def test_wrappers_validate_their_arguments() -> None:
    with pytest.raises(TypeError, match="planner"):
        DelayedPlanner(object(), 1)
    with pytest.raises(ValueError, match="latency_steps"):
        DelayedPlanner(Stamped(), -1)
    with pytest.raises(TypeError, match="realtime"):
        BackgroundPlanner(Stamped(), realtime=1)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="observation"):
        DelayedPlanner(Stamped(), 1).plan("x")  # type: ignore[arg-type]
    sc = SCENARIOS["cubic"]()
    robot = make_robot(sc)
    with pytest.raises(ValueError, match="planner_latency"):
        run_episode(
            sc,
            robot,
            Stamped(),
            make_filter("none", None, sc),  # type: ignore[arg-type]
            rng=0,
            max_steps=1,
            planner_latency=-2,
        )
    assert dataclasses.replace(_obs(), horizon=4).horizon == 4

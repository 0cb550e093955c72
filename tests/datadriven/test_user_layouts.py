"""Robots laid out as users write them, not as the family is: the default fit stays sound.

The family (`tests.datadriven.blackboxes`) keeps ``[px, py, cos, sin, ...]``. These keep
other layouts, with `LiftedReach`'s defaults and the invariant coordinates a user would
name:

- ``double-integrator``: ``[px, py, vx, vy]``, acceleration inputs, no heading;
- ``heading-first``: ``[cos, sin, px, py]``, a re-normalised heading, position last;
- ``angle-lag``: ``[px, py, theta, omega_act]``, an unwrapped angle and a lagged turn rate;
- ``accel-unicycle``: ``[px, py, v, cos, sin]``, an acceleration input and a speed that
  saturates at [-0.2, 1.0] m/s;
- ``pendulum``: ``[theta, omega]``, a torque input, gravity (nothing invariant);
- ``two-joint``: ``[q1, q2, w1, w2]``, two coupled joints with gravity and friction;
- ``mecanum``: ``[px, py, cos, sin]``, three body-frame velocity inputs ``[vx, vy, omega]``;
- ``trailer``: ``[px, py, cos, sin, cos_t, sin_t]``, a car pulling a trailer whose heading
  follows the car's (six states, so the bilinear features at 600 transitions).

Each is checked the two ways the family is: one step from fresh points with the noise at
every vertex of W (`contains_points`, exact), and 10-step tubes against rollouts. The
sweeps behind it (3 to 9 data sets per robot at 600 and at 300 transitions) are on the
guarantee page's "Robots laid out as users write them"; this is the CI-sized check.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from tests.datadriven.blackboxes import contains_points
from zonoreach.datadriven import Dataset, LiftedReach, LipschitzReach, fitting
from zonoreach.datadriven.fitting import SparseDataWarning, trilinear_features
from zonoreach.sets import Zonotope


def _rotate(c, s, a):
    return c * np.cos(a) - s * np.sin(a), s * np.cos(a) + c * np.sin(a)


@dataclass(frozen=True)
class Robot:
    f: Callable[[np.ndarray, np.ndarray], np.ndarray]  # (k, n), (k, m) -> (k, n)
    start: Callable[[np.random.Generator], np.ndarray]  # a trajectory's first state
    lo: np.ndarray
    hi: np.ndarray
    W: Zonotope
    invariant: tuple[int, ...]

    def noise(self, k: int, rng: np.random.Generator) -> np.ndarray:
        return self.W.center + rng.uniform(-1, 1, (k, self.W.n_generators)) @ self.W.generators.T

    def collect(self, T: int, seed: int, length: int = 20) -> Dataset:
        rng = np.random.default_rng(seed)
        Xm, Xp, Us, ids = [], [], [], []
        for t in range(T // length):
            x = self.start(rng)
            for _ in range(length):
                u = rng.uniform(self.lo, self.hi)
                xn = self.f(x[None], u[None])[0] + self.noise(1, rng)[0]
                Xm.append(x)
                Xp.append(xn)
                Us.append(u)
                ids.append(t)
                x = xn
        return Dataset(np.array(Xm).T, np.array(Xp).T, np.array(Us).T, trajectory_ids=ids)


def _double_integrator(X, U, dt=0.1):
    return np.column_stack(
        [
            X[:, 0] + dt * X[:, 2] + 0.5 * dt * dt * U[:, 0],
            X[:, 1] + dt * X[:, 3] + 0.5 * dt * dt * U[:, 1],
            X[:, 2] + dt * U[:, 0],
            X[:, 3] + dt * U[:, 1],
        ]
    )


def _heading_first(X, U, dt=0.2):
    c, s = _rotate(X[:, 0], X[:, 1], U[:, 1] * dt)
    norm = np.hypot(c, s)
    return np.column_stack(
        [c / norm, s / norm, X[:, 2] + dt * U[:, 0] * X[:, 0], X[:, 3] + dt * U[:, 0] * X[:, 1]]
    )


def _angle_lag(X, U, dt=0.1):
    th, w = X[:, 2], X[:, 3]
    return np.column_stack(
        [
            X[:, 0] + dt * U[:, 0] * np.cos(th),
            X[:, 1] + dt * U[:, 0] * np.sin(th),
            th + dt * w,
            w + 0.4 * (U[:, 1] - w),
        ]
    )


def _accel_unicycle(X, U, dt=0.1):
    v, c, s = X[:, 2], X[:, 3], X[:, 4]
    c2, s2 = _rotate(c, s, U[:, 1] * dt)
    v2 = np.clip(v + dt * U[:, 0], -0.2, 1.0)
    return np.column_stack([X[:, 0] + dt * v * c, X[:, 1] + dt * v * s, v2, c2, s2])


def _pendulum(X, U, dt=0.05):
    th, w = X[:, 0], X[:, 1]
    return np.column_stack([th + dt * w, w + dt * (-9.81 * np.sin(th) - 0.3 * w + U[:, 0])])


def _two_joint(X, U, dt=0.05):
    q1, q2, w1, w2 = X.T
    a1 = -4.0 * np.sin(q1) - 0.5 * w1 + U[:, 0] - 0.3 * np.cos(q2) * U[:, 1]
    a2 = -0.8 * w2 + U[:, 1] - 0.2 * np.sin(q2) * w1 * w1
    return np.column_stack([q1 + dt * w1, q2 + dt * w2, w1 + dt * a1, w2 + dt * a2])


def _mecanum(X, U, dt=0.1):
    c, s = X[:, 2], X[:, 3]
    vx, vy, om = U.T
    c2, s2 = _rotate(c, s, om * dt)
    return np.column_stack(
        [X[:, 0] + dt * (vx * c - vy * s), X[:, 1] + dt * (vx * s + vy * c), c2, s2]
    )


def _trailer(X, U, dt=0.1, hitch=0.5):
    c, s, ct, st = X[:, 2], X[:, 3], X[:, 4], X[:, 5]
    v, om = U.T
    c2, s2 = _rotate(c, s, om * dt)
    ct2, st2 = _rotate(ct, st, dt * v * (s * ct - c * st) / hitch)  # sin(psi - psi_t)
    return np.column_stack([X[:, 0] + dt * v * c, X[:, 1] + dt * v * s, c2, s2, ct2, st2])


def _car_and_trailer(rng):
    a = rng.uniform(-np.pi, np.pi)
    b = a + rng.uniform(-0.5, 0.5)
    return np.array([0.0, 0.0, np.cos(a), np.sin(a), np.cos(b), np.sin(b)])


def _on_circle(rng, radii=(1.0,)):
    a, r = rng.uniform(-np.pi, np.pi), rng.choice(radii)
    return r * np.cos(a), r * np.sin(a)


def _speed_after_heading(rng):
    a = rng.uniform(-np.pi, np.pi)  # (drawn first: the order of the swept data sets)
    return rng.uniform(0.0, 0.6), np.cos(a), np.sin(a)


ROBOTS = {
    "double-integrator": Robot(
        _double_integrator,
        lambda rng: np.array([0.0, 0.0, *rng.uniform(-0.5, 0.5, 2)]),
        np.array([-1.0, -1.0]),
        np.array([1.0, 1.0]),
        Zonotope.box(np.zeros(4), [1e-3, 1e-3, 2e-3, 2e-3]),
        (0, 1),
    ),
    "heading-first": Robot(
        _heading_first,
        lambda rng: np.array([*_on_circle(rng, (0.97, 1.03)), 0.0, 0.0]),
        np.array([0.0, -0.8]),
        np.array([0.4, 0.8]),
        Zonotope.box(np.zeros(4), [2e-4, 2e-4, 1e-3, 1e-3]),
        (2, 3),
    ),
    "angle-lag": Robot(
        _angle_lag,
        lambda rng: np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi), rng.uniform(-0.5, 0.5)]),
        np.array([0.0, -1.0]),
        np.array([0.5, 1.0]),
        Zonotope.box(np.zeros(4), [2e-4, 2e-4, 5e-4, 1e-3]),
        (0, 1),
    ),
    "pendulum": Robot(
        _pendulum,
        lambda rng: rng.uniform(-1.0, 1.0, 2),
        np.array([-3.0]),
        np.array([3.0]),
        Zonotope.box(np.zeros(2), [2e-4, 1e-3]),
        (),
    ),
    "two-joint": Robot(
        _two_joint,
        lambda rng: np.concatenate([rng.uniform(-1.0, 1.0, 2), rng.uniform(-0.5, 0.5, 2)]),
        np.array([-2.0, -2.0]),
        np.array([2.0, 2.0]),
        Zonotope.box(np.zeros(4), [2e-4, 2e-4, 1e-3, 1e-3]),
        (),
    ),
    "mecanum": Robot(
        _mecanum,
        lambda rng: np.array([0.0, 0.0, *_on_circle(rng)]),
        np.array([-0.4, -0.4, -1.0]),
        np.array([0.4, 0.4, 1.0]),
        Zonotope.box(np.zeros(4), [5e-4, 5e-4, 2e-4, 2e-4]),
        (0, 1),
    ),
    "trailer": Robot(
        _trailer,
        _car_and_trailer,
        np.array([0.0, -0.8]),
        np.array([0.5, 0.8]),
        Zonotope.box(np.zeros(6), [5e-4, 5e-4, 2e-4, 2e-4, 2e-4, 2e-4]),
        (0, 1),
    ),
    "accel-unicycle": Robot(
        _accel_unicycle,
        lambda rng: np.array([0.0, 0.0, *_speed_after_heading(rng)]),
        np.array([-1.0, -1.0]),
        np.array([1.0, 1.0]),
        Zonotope.box(np.zeros(5), [5e-4, 5e-4, 2e-3, 2e-4, 2e-4]),
        (0, 1),
    ),
}


_FITS: dict[str, tuple[Dataset, LiftedReach]] = {}


def _fitted(name: str) -> tuple[Robot, Dataset, LiftedReach]:
    robot = ROBOTS[name]
    if name not in _FITS:
        data = robot.collect(600, seed=0)
        _FITS[name] = data, LiftedReach.fit(data, robot.W, invariant_dims=robot.invariant)
    return robot, *_FITS[name]


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_one_step_sets_hold_every_noise_vertex_at_fresh_points(name):
    robot, _, model = _fitted(name)
    fresh = robot.collect(60, seed=100)
    W = robot.W
    corners = (
        W.center
        + np.array(list(itertools.product([-1.0, 1.0], repeat=W.n_generators))) @ W.generators.T
    )
    covered = 0
    for j in range(fresh.n_samples):
        x, u = fresh.X_minus[:, j], fresh.U_minus[:, j]
        tube = model.reach(Zonotope.point(x), u[None])
        if not tube.coverage.covered:
            continue
        covered += 1
        successors = robot.f(x[None], u[None])[0] + corners
        assert contains_points(tube.sets[1], successors).all(), name
    assert covered >= 50, name  # fresh points from the data's own distribution


# accel-unicycle is left out: its speed's kink at the limits makes L_v large (0.21, against
# 0.011 for the same robot unclipped), so its 10-step tubes are sound but never covered.
@pytest.mark.parametrize("name", sorted(set(ROBOTS) - {"accel-unicycle"}))
def test_ten_step_tubes_hold_the_rollouts(name):
    robot, data, model = _fitted(name)
    rng = np.random.default_rng(2)
    n = robot.W.dim
    covered = 0
    for _ in range(3):
        c = data.X_minus[:, rng.integers(data.n_samples)].copy()
        hw = np.full(n, 0.005)
        if robot.invariant:
            hw[list(robot.invariant)] = 0.02
        plan = rng.uniform(robot.lo, robot.hi, (10, robot.lo.shape[0]))
        tube = model.reach(Zonotope.box(c, hw), plan)
        if not tube.coverage.covered:
            continue
        covered += 1
        X = c + rng.uniform(-1, 1, (200, n)) * hw
        for k in range(10):
            X = robot.f(X, np.tile(plan[k], (len(X), 1))) + robot.noise(len(X), rng)
            assert contains_points(tube.sets[k + 1], X).all(), (name, k)
    assert covered >= 2, name


def test_a_saturating_speed_seen_in_few_samples_keeps_an_l_the_data_allow():
    """300 transitions of accel-unicycle, 9 of them at the speed limit: the kink's short
    chords set off the jump rule (noise-net slope 5 times the chord estimate), which kept
    L_v = 0.21 (3 times the chord estimate) although the chords of half the median
    spacing or more show 0.35; 32 of the 8960 noise-vertex successors at fresh points fell
    outside their covered R_1 (the worst by 19 % of its half-width). L_v is now 1.15 times
    the far chords' slope, 0.40, and none falls outside. (Data sets that never reach the
    limit cannot show the kink: 2 of 10 still miss, see the guarantee page.)"""
    robot = ROBOTS["accel-unicycle"]
    data = robot.collect(300, seed=0)
    # 60 per regressor: the default fit refuses these data (the test below); opted in.
    model = LiftedReach.fit(data, robot.W, invariant_dims=robot.invariant, sparse_data="allow")
    fresh = robot.collect(300, seed=100)
    W = robot.W
    corners = W.center + np.array(list(itertools.product([-1.0, 1.0], repeat=5))) @ W.generators.T
    covered = outside = 0
    for j in range(fresh.n_samples):
        x, u = fresh.X_minus[:, j], fresh.U_minus[:, j]
        tube = model.reach(Zonotope.point(x), u[None])
        if tube.coverage.covered:
            covered += 1
            successors = robot.f(x[None], u[None])[0] + corners
            outside += int((~contains_points(tube.sets[1], successors)).sum())
    assert covered >= 250 and outside == 0
    assert model.L[2] > 0.3  # the chord estimate times 3 was 0.21


def _sparse(T: int) -> tuple[Robot, Dataset]:
    """accel-unicycle's first ``T`` transitions of seed 0 (5 regressors: v, cos, sin, u)."""
    robot = ROBOTS["accel-unicycle"]
    data = robot.collect(600, seed=0)
    part = Dataset(
        data.X_minus[:, :T], data.X_plus[:, :T], data.U_minus[:, :T], data.trajectory_ids[:T]
    )
    return robot, part


@pytest.mark.parametrize("model", [LiftedReach, LipschitzReach])
def test_a_fit_on_data_as_sparse_as_those_that_missed_is_refused(model):
    # 300 transitions for accel-unicycle's 5 regressors (60 each): data sets this sparse
    # are where covered one-step sets missed (2 of 10 at 300); an estimated L is refused,
    # and the message names the counts and the three ways on.
    robot, sparse = _sparse(300)
    with pytest.raises(ValueError, match="300 transitions for 5 regressors") as err:
        model.fit(sparse, robot.W, invariant_dims=robot.invariant)
    msg = str(err.value)
    assert "enough samples per regressor" in msg and "100 per regressor" in msg
    assert "(500 needed)" in msg and "at least 500 transitions" in msg
    assert "state L yourself" in msg and "sparse_data='allow'" in msg
    # A finite-sample factor of the user's states the factor, not that the data suffice.
    if model is LiftedReach:
        with pytest.raises(ValueError, match="300 transitions for 5 regressors"):
            model.fit(sparse, robot.W, invariant_dims=robot.invariant, finite_sample_factor=5.0)
    with pytest.raises(ValueError, match="sparse_data must be 'refuse' or 'allow'"):
        model.fit(sparse, robot.W, invariant_dims=robot.invariant, sparse_data="yes")


@pytest.mark.parametrize("model", [LiftedReach, LipschitzReach])
def test_the_opt_in_fits_sparse_data_as_before_and_warns(model, monkeypatch):
    # sparse_data="allow" changes nothing but the refusal: the same fit, bit for bit, as
    # the default fit of the same data with the density threshold lowered below them
    # (the path every dense fit takes, which the opt-in must not alter).
    robot, sparse = _sparse(300)
    with pytest.warns(SparseDataWarning, match="300 transitions for 5 regressors"):
        allowed = model.fit(sparse, robot.W, invariant_dims=robot.invariant, sparse_data="allow")
    monkeypatch.setattr(fitting, "SAMPLES_PER_REGRESSOR", 60)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SparseDataWarning)
        before = model.fit(sparse, robot.W, invariant_dims=robot.invariant)
    for name in ("L", "delta", "residual_lo", "residual_hi", "coverage_radius", "samples"):
        assert np.array_equal(getattr(allowed, name), getattr(before, name)), name
    R0 = Zonotope.box(sparse.X_minus[:, 7], [0.02, 0.02, 0.005, 0.005, 0.005])
    plan = np.tile([0.5, 0.3], (5, 1))
    for a, b in zip(allowed.reach(R0, plan).sets, before.reach(R0, plan).sets, strict=True):
        assert np.array_equal(a.center, b.center) and np.array_equal(a.generators, b.generators)


def test_a_stated_L_is_not_refused_and_100_per_regressor_are_enough():
    robot, sparse = _sparse(300)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SparseDataWarning)
        for model in (LiftedReach, LipschitzReach):
            fitted = model.fit(sparse, robot.W, invariant_dims=robot.invariant, L=np.full(5, 0.5))
            assert np.array_equal(fitted.L, np.full(5, 0.5))
        # The threshold: 500 transitions for 5 regressors (exactly 100 each) pass, 499 not.
        robot, edge = _sparse(500)
        assert edge.n_samples == 500
        LipschitzReach.fit(edge, robot.W, invariant_dims=robot.invariant)
    robot, short = _sparse(499)
    for model in (LiftedReach, LipschitzReach):
        with pytest.raises(ValueError, match=r"499 transitions for 5 regressors.*\(500 needed\)"):
            model.fit(short, robot.W, invariant_dims=robot.invariant)


def _long_step_unicycle(X, U, dt=0.5):
    """A unicycle sampled at 2 Hz: exact arcs of up to 0.5 rad a step."""
    c, s = X[:, 2], X[:, 3]
    v, om = U.T
    a = om * dt
    small = np.abs(a) < 1e-9
    safe = np.where(small, 1.0, a)
    along = np.where(small, 1.0, np.sin(a) / safe)
    across = np.where(small, a / 2, (1 - np.cos(a)) / safe)
    c2, s2 = _rotate(c, s, a)
    return np.column_stack(
        [
            X[:, 0] + v * dt * (along * c - across * s),
            X[:, 1] + v * dt * (along * s + across * c),
            c2,
            s2,
        ]
    )


def test_a_long_sample_time_needs_the_turn_inputs_square_and_then_its_tubes_hold():
    """At dt = 0.5 s a turn of omega dt up to 0.5 rad makes the heading's successor
    ``cos(psi + omega dt)`` need ``cos psi omega^2`` (the arc's second-order term), which
    the default features (no repeated index) lack: L of the heading is then about 0.67 and
    no 10-step tube stays covered (the guarantee page). With the turn input's square and
    its products with the other regressors (z = [cos, sin, v, omega]), L falls to about
    0.1, and the covered tubes hold the rollouts."""
    robot = Robot(
        _long_step_unicycle,
        lambda rng: np.array([0.0, 0.0, *_on_circle(rng)]),
        np.array([0.0, -1.0]),
        np.array([1.0, 1.0]),
        Zonotope.box(np.zeros(4), [2e-3, 2e-3, 5e-4, 5e-4]),
        (0, 1),
    )
    data = robot.collect(600, seed=0)
    features = trilinear_features(4) + ((3, 3), (0, 3, 3), (1, 3, 3), (2, 3, 3))
    model = LiftedReach.fit(data, robot.W, invariant_dims=(0, 1), features=features)
    default = LiftedReach.fit(data, robot.W, invariant_dims=(0, 1))
    assert model.L[2:].max() < 0.3 * default.L[2:].min()
    rng = np.random.default_rng(2)
    covered = 0
    for _ in range(8):
        c = data.X_minus[:, rng.integers(data.n_samples)].copy()
        hw = np.array([0.02, 0.02, 0.005, 0.005])
        plan = rng.uniform(robot.lo, robot.hi, (10, 2))
        tube = model.reach(Zonotope.box(c, hw), plan)
        if not tube.coverage.covered:
            continue
        covered += 1
        X = c + rng.uniform(-1, 1, (200, 4)) * hw
        for k in range(10):
            X = robot.f(X, np.tile(plan[k], (len(X), 1))) + robot.noise(len(X), rng)
            assert contains_points(tube.sets[k + 1], X).all(), k
    assert covered >= 2

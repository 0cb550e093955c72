"""Tests for `LocalReach`: one affine fit per reach step on the samples near the step.

Every bound is checked against an independent computation: Monte-Carlo rollouts of the
simulator for the tubes, closed forms for exactly affine systems, brute-force counts and
distances for the sample selection and the covering bound, ``np.linalg.lstsq`` for the
local fits, and finite differences for the Jacobians.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull
from scipy.spatial.distance import cdist

from zonoreach.datadriven import Dataset, LipschitzReach, audit_tube
from zonoreach.datadriven.audit import rollout_states
from zonoreach.datadriven.reach import ReachModel
from zonoreach.experimental.local import LocalReach, LocalStep
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle, collect_data
from zonoreach.sim.robots import Robot

from .robot_cases import audited_tube, initial_set, robot_data


def _fit(*args: Any, **options: Any) -> LocalReach:
    """`LocalReach.fit` with the sim robots' structure (positions invariant, heading
    normalised) unless told otherwise; the model's defaults assume neither."""
    options.setdefault("invariant_dims", (0, 1))
    options.setdefault("unit_dims", (2, 3))
    return LocalReach.fit(*args, **options)


def test_defaults_assume_no_structure(unicycle: Any) -> None:
    _, data, model = unicycle
    plain = LocalReach.fit(data, model.W)
    assert plain.invariant_dims == () and plain.unit_dims == ()
    assert plain.samples.shape[0] == 6


@pytest.fixture(scope="module")
def unicycle(unicycle_case: tuple[Robot, Dataset, Zonotope]) -> tuple[Robot, Dataset, LocalReach]:
    robot, data, W = unicycle_case
    return robot, data, _fit(data, W)


@pytest.fixture(scope="module")
def bicycle() -> tuple[Robot, Dataset, LocalReach]:
    robot, data, W = robot_data("bicycle", 600, rng=0)
    return robot, data, _fit(data, W)


def _case(request: Any, name: str) -> tuple[Robot, Dataset, LocalReach]:
    return request.getfixturevalue(name)  # type: ignore[no-any-return]


def _plan(robot: Robot, kind: str, horizon: int) -> np.ndarray:
    if kind == "straight":
        return np.tile([0.3, 0.0], (horizon, 1))
    if kind == "turning":
        return np.tile([0.3, 0.2], (horizon, 1))
    if kind == "brake":
        return np.tile([0.0, -0.3], (horizon, 1))
    # Random: slow and fast steps, turning both ways, inside the input box.
    lo = robot.input_lo + np.array([0.0, 0.01])
    hi = robot.input_hi - 0.01
    return np.random.default_rng(horizon).uniform(lo, hi, size=(horizon, 2))


def _hull_area(points: np.ndarray) -> float:
    return float(ConvexHull(points).volume)


def _linear_data(
    A: np.ndarray, B: np.ndarray, T: int, noise: float, seed: int
) -> tuple[Dataset, Zonotope]:
    rng = np.random.default_rng(seed)
    n, m = B.shape
    X = rng.uniform(-1.0, 1.0, (n, T))
    U = rng.uniform(-1.0, 1.0, (m, T))
    Xp = A @ X + B @ U + rng.uniform(-noise, noise, (n, T))
    return Dataset(X, Xp, U), Zonotope.box(np.zeros(n), np.full(n, noise))


# ---------------------------------------------------------------------- soundness
# Headings spread over the circle, horizons 3/5/10, plans of every kind; the cases are
# ones where the data (600 samples, seed 0) hold enough samples around every step (the
# others raise, see the tests of the clear failure below).
AUDIT_CASES = [
    ("unicycle", 3, "straight", -3.14),
    ("unicycle", 5, "turning", 2.09),
    ("unicycle", 10, "random", 0.79),
    ("unicycle", 10, "straight", -1.31),
    ("unicycle", 10, "turning", -1.57),
    ("bicycle", 3, "random", -1.05),
    ("bicycle", 3, "straight", 0.79),
    ("bicycle", 5, "turning", 2.62),
    ("bicycle", 10, "straight", -3.14),
    ("bicycle", 10, "turning", 2.88),
]


@pytest.mark.parametrize(("name", "horizon", "kind", "psi"), AUDIT_CASES)
def test_audit_finds_no_miss(request: Any, name: str, horizon: int, kind: str, psi: float) -> None:
    robot, _, model = _case(request, name)
    R0 = initial_set(robot, psi)
    tube = audited_tube(robot, model, R0, _plan(robot, kind, horizon), n=1000)
    assert len(tube) == horizon + 1 and tube.sets[0] is R0


class _Bare(LocalReach):
    """The model with the residual box removed (every residual read as 0)."""

    def _fit_selection(self, sel: Any) -> Any:
        fit = super()._fit_selection(sel)
        return dataclasses.replace(fit, E=np.zeros_like(fit.E))


@pytest.mark.parametrize(
    ("name", "psi", "kind"), [("unicycle", -3.14, "straight"), ("bicycle", 2.62, "turning")]
)
def test_negative_control_without_error_terms_misses(
    request: Any, name: str, psi: float, kind: str
) -> None:
    """The same audit must catch states outside the tube once the error terms are gone."""
    robot, data, model = _case(request, name)
    R0 = initial_set(robot, psi)
    plan = _plan(robot, kind, 5)
    hw = model.input_halfwidth
    full = audit_tube(robot, R0, plan, model.reach(R0, plan), n=600, rng=7, input_halfwidth=hw)
    assert full.n_misses == 0
    # Without the Lipschitz term alone ...
    no_lipschitz = dataclasses.replace(model, L_user=np.zeros(4))
    res = audit_tube(
        robot, R0, plan, no_lipschitz.reach(R0, plan), n=600, rng=7, input_halfwidth=hw
    )
    assert res.n_misses > 0
    # ... and without both boxes (only the noise W is left).
    fields = {f.name: getattr(model, f.name) for f in dataclasses.fields(model) if f.init}
    bare = _Bare(**{**fields, "L_user": np.zeros(4)})
    res = audit_tube(robot, R0, plan, bare.reach(R0, plan), n=600, rng=7, input_halfwidth=hw)
    assert res.n_misses > 0
    assert res.worst_violation.max() > 0.05


# ---------------------------------------------------------------------- affine systems
def test_recovers_linear_system_exactly() -> None:
    A = np.array([[0.9, 0.1], [-0.2, 0.8]])
    B = np.array([[0.5], [1.0]])
    data, _ = _linear_data(A, B, 400, 0.0, seed=0)
    model = _fit(
        data, Zonotope.point([0.0, 0.0]), invariant_dims=(), unit_dims=(), input_halfwidth=0.0
    )
    R0 = Zonotope.point([0.3, -0.2])
    plan = np.array([[0.4], [-0.3], [0.1], [0.5]])
    steps = model.local_fits(R0, plan)
    for s in steps:
        np.testing.assert_allclose(s.model.M_x, A, atol=1e-10)
        np.testing.assert_allclose(s.model.M_u, B, atol=1e-10)
        np.testing.assert_allclose(s.model.a, 0.0, atol=1e-10)
        assert np.all(s.residual_hi - s.residual_lo < 1e-10)
    # With exact data the tube of a point is the exact trajectory (closed form).
    tube = model.reach(R0, plan)
    x = np.array([0.3, -0.2])
    for k in range(4):
        x = A @ x + B @ plan[k]
        np.testing.assert_allclose(tube.centers[k + 1], x, atol=1e-9)
        assert np.abs(tube.sets[k + 1].generators).sum() < 1e-6


def test_recovers_translation_invariant_system_with_noise() -> None:
    """``p_+ = p + 0.1 B u + w`` with the position invariant: increments are fitted."""
    rng = np.random.default_rng(1)
    T = 500
    X = rng.uniform(-5.0, 5.0, (2, T))  # positions far apart: only increments matter
    U = rng.uniform(-1.0, 1.0, (2, T))
    Bt = np.array([[0.1, 0.02], [-0.03, 0.1]])
    noise = 1e-4
    Xp = X + Bt @ U + rng.uniform(-noise, noise, (2, T))
    W = Zonotope.box([0.0, 0.0], [noise, noise])
    model = _fit(Dataset(X, Xp, U), W, invariant_dims=(0, 1), unit_dims=(), grow=0.3)
    assert model.regressor_dims == ()
    s = model.local_fits(Zonotope.box([40.0, -30.0], [0.1, 0.1]), [[0.2, -0.4]])[0]
    np.testing.assert_allclose(s.model.M_x, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(s.model.M_u, Bt, atol=5e-4)
    # The residual box is at the noise level (the fit is exact up to the noise).
    assert np.all(s.residual_hi - s.residual_lo <= 2 * noise + 1e-12)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10**6))
def test_affine_tubes_contain_true_trajectories(seed: int) -> None:
    """Random stable affine systems: local fits equal the system, tubes hold its runs."""
    rng = np.random.default_rng(seed)
    A = np.eye(2) + 0.2 * rng.uniform(-1.0, 1.0, (2, 2))
    A /= max(1.0, 1.05 * np.abs(np.linalg.eigvals(A)).max())
    B = 0.3 * rng.uniform(-1.0, 1.0, (2, 1))
    noise = 1e-3
    data, W = _linear_data(A, B, 500, noise, seed)
    model = _fit(data, W, invariant_dims=(), unit_dims=(), grow=0.4)
    R0 = Zonotope.box(rng.uniform(-0.3, 0.3, 2), [0.02, 0.02])
    plan = rng.uniform(-0.3, 0.3, (4, 1))
    tube = model.reach(R0, plan)
    for s in model.local_fits(R0, plan):
        np.testing.assert_allclose(s.model.M_x, A, atol=0.02)
        np.testing.assert_allclose(s.model.M_u, B, atol=0.02)
    X = R0.sample(300, rng, corners=0.3)
    for k in range(4):
        U = plan[k] + rng.uniform(-1.0, 1.0, (300, 1)) * model.input_halfwidth
        X = X @ A.T + U @ B.T + rng.uniform(-noise, noise, X.shape)
        assert np.all(tube.sets[k + 1].contains(X))


# ---------------------------------------------------------------------- one step
def test_selection_fit_and_covering_match_brute_force(unicycle: Any) -> None:
    robot, data, model = unicycle
    R0 = initial_set(robot, 2.09)
    steps = model.local_fits(R0, _plan(robot, "turning", 5))
    Zall = model.samples
    # Regressors of the data, computed independently: heading normalised, then inputs.
    heading = data.X_minus[2:] / np.linalg.norm(data.X_minus[2:], axis=0)
    np.testing.assert_allclose(Zall, np.concatenate([heading, data.U_minus]), atol=1e-15)
    rng = np.random.default_rng(0)
    for s in steps:
        assert isinstance(s, LocalStep) and s.n_samples >= model.min_samples
        inside = np.all(
            (Zall >= (s.query_lo - model.grow)[:, None])
            & (Zall <= (s.query_hi + model.grow)[:, None]),
            axis=0,
        )
        assert np.array_equal(np.flatnonzero(inside), s.indices)
        # The local fit, by a different algorithm (lstsq on [1, z] with the increments).
        Zs = Zall[:, s.indices]
        H = np.concatenate([np.ones((1, Zs.shape[1])), Zs]).T
        Y = data.X_plus[:, s.indices].copy()
        Y[:2] -= data.X_minus[:2, s.indices]
        Mt, *_ = np.linalg.lstsq(H, (Y - model.W.center[:, None]).T, rcond=None)
        np.testing.assert_allclose(s.model.M_u, Mt[3:].T, atol=1e-8)
        np.testing.assert_allclose(s.model.M_x[:, 2:], Mt[1:3].T, atol=1e-8)
        np.testing.assert_allclose(s.model.M_x[:, :2], np.eye(4)[:, :2], atol=0)
        # The residual box is that of the samples within rho of the query box.
        E = Y - Mt.T @ H.T
        gap = np.maximum(np.maximum(s.query_lo[:, None] - Zs, Zs - s.query_hi[:, None]), 0.0)
        near = np.linalg.norm(gap, axis=0) <= s.rho * (1 + 1e-9)
        assert np.array_equal(s.indices[near], s.near)
        np.testing.assert_allclose(s.residual_lo, E[:, near].min(axis=1), atol=1e-9)
        np.testing.assert_allclose(s.residual_hi, E[:, near].max(axis=1), atol=1e-9)
        # rho bounds the distance from every point of the query box to the selection.
        Q = rng.uniform(s.query_lo, s.query_hi, (4000, 4))
        Q[:500] = np.where(rng.uniform(size=(500, 4)) < 0.5, s.query_lo, s.query_hi)
        assert cdist(Q, Zs.T).min(axis=1).max() <= s.rho
        np.testing.assert_allclose(s.eps, s.L * s.rho)


def test_near_residual_box_lies_in_the_selected_one(unicycle: Any) -> None:
    robot, _, model = unicycle
    wide = dataclasses.replace(model, residual="selected")
    for psi in (-3.14, -1.31, 0.79, 2.09):  # the first step: the same query box for both
        R0, plan = initial_set(robot, psi), _plan(robot, "straight", 1)
        s, w = model.local_fits(R0, plan)[0], wide.local_fits(R0, plan)[0]
        assert np.array_equal(s.indices, w.indices) and np.array_equal(w.near, w.indices)
        assert np.all(w.residual_lo <= s.residual_lo) and np.all(s.residual_hi <= w.residual_hi)
        assert s.near.shape[0] >= 1
        a, b = model.reach(R0, plan).sets[1], wide.reach(R0, plan).sets[1]
        assert np.all(b.interval().radius >= a.interval().radius - 1e-12)


def test_jacobians_match_finite_differences(unicycle: Any) -> None:
    robot, _, model = unicycle
    R0 = initial_set(robot, 2.09)
    plan = np.tile([0.3, 0.15], (6, 1))
    tube = model.reach(R0, plan)
    base = [s.indices for s in model.local_fits(R0, plan)]
    h = 1e-6
    for step in range(6):
        for j in range(2):
            dp = np.zeros_like(plan)
            dp[step, j] = h
            for sign in (1.0, -1.0):  # the centre map is differentiable where no
                moved = model.local_fits(R0, plan + sign * dp)  # selection changes
                assert all(np.array_equal(a, b.indices) for a, b in zip(base, moved, strict=True))
            fd = (model.reach(R0, plan + dp).centers - model.reach(R0, plan - dp).centers) / (2 * h)
            np.testing.assert_allclose(tube.jacobians[:, step, :, j], fd, atol=1e-7)
    # The chain rule's structure: B_0 first, zero for h >= k.
    np.testing.assert_allclose(tube.jacobians[1, 0], model.local_fits(R0, plan)[0].model.M_u)
    assert np.all(tube.jacobians[2, 2:] == 0)


# ---------------------------------------------------------------------- tube size
def test_tube_area_against_hulls_after_ten_steps(unicycle: Any) -> None:
    """Tube/hull area in the position plane at 10 steps, headings every 15 degrees.

    Measured (600 samples, seed 0, turning plan): 15 of 24 headings give a tube (the
    others raise: too few samples, or samples on one side), with ratios 1.7 to 6.6,
    median 2.7 (LiftedReach: about 1.5); the global affine model's tubes are 30 to 60
    times larger than these.
    """
    robot, data, model = unicycle
    plan = _plan(robot, "turning", 10)
    affine = LipschitzReach.fit(data, model.W, invariant_dims=(0, 1))
    ratios = []
    for psi in np.linspace(-np.pi, np.pi, 25)[:-1]:
        R0 = initial_set(robot, float(psi))
        try:
            tube = model.reach(R0, plan)
        except ValueError as exc:
            assert "samples" in str(exc)
            continue
        X = rollout_states(robot, R0, plan, model.input_halfwidth, 2000, np.random.default_rng(3))
        area = tube.sets[10].project((0, 1)).area()
        ratio = area / _hull_area(X[:, 10, :2])
        assert ratio >= 1.0  # the tube holds the rollouts, so it cannot be smaller
        assert area < affine.reach(R0, plan).sets[10].project((0, 1)).area() / 10.0
        ratios.append(ratio)
    assert len(ratios) >= 12
    assert np.median(ratios) < 4.0
    assert max(ratios) < 10.0


# ---------------------------------------------------------------------- clear failure
def _expected_count(model: LocalReach, z0: np.ndarray) -> int:
    """Samples in the box around a point regressor (its inputs widened), by brute force."""
    half = np.concatenate([np.zeros(len(model.regressor_dims)), model.input_halfwidth])
    inside = [np.all(np.abs(z - z0) <= half + model.grow) for z in model.samples.T]
    return int(np.sum(inside))


def test_plan_outside_the_data_raises_with_the_count(unicycle: Any) -> None:
    robot, _, model = unicycle
    x0 = robot.state_from_pose(0.0, 0.0, 0.3)
    with pytest.raises(ValueError, match=r"step 0: only 0 samples") as info:
        model.reach(Zonotope.point(x0), np.tile([2.0, 0.0], (3, 1)))
    assert "min_samples = 18" in str(info.value) and "record more data" in str(info.value)


def test_tiny_dataset_raises_with_the_count() -> None:
    robot = Unicycle()
    data = collect_data(robot, 40, rng=0)
    model = _fit(data, Zonotope.box(*robot.noise_box))
    x0 = robot.state_from_pose(0.0, 0.0, 0.3)
    u = np.array([0.3, 0.1])
    count = _expected_count(model, np.concatenate([x0[2:], u]))
    assert count < model.min_samples
    with pytest.raises(ValueError, match=rf"step 0: only {count} samples"):
        model.reach(Zonotope.point(x0), np.tile(u, (3, 1)))
    with pytest.raises(ValueError, match="min_samples"):
        _fit(collect_data(robot, 12, rng=0), Zonotope.box(*robot.noise_box))


def test_hole_in_the_data_raises_instead_of_extrapolating() -> None:
    # x_+ = x + 0.1 x u recorded with no x in (-0.2, 0.2): the query at 0.15 has its
    # samples on one side.
    rng = np.random.default_rng(2)
    X = rng.uniform(0.2, 1.0, (1, 600)) * rng.choice([-1.0, 1.0], (1, 600))
    U = rng.uniform(-1.0, 1.0, (1, 600))
    data = Dataset(X, X + 0.1 * X * U, U)
    model = _fit(data, Zonotope.point([0.0]), invariant_dims=(), unit_dims=(), grow=0.3)
    with pytest.raises(ValueError, match=r"step 0: the \d+ samples .* one side of it in x0"):
        model.reach(Zonotope.box([0.15], [0.01]), [[0.0]])
    model.reach(Zonotope.box([0.6], [0.01]), [[0.0]])  # inside the data: fine


def test_heading_beyond_the_data_raises() -> None:
    # Headings recorded only in [0, 1] rad: a query at 1.02 rad has them on one side.
    robot = Unicycle()
    rng = np.random.default_rng(3)
    psi = rng.uniform(0.0, 1.0, 3000)
    X = robot.state_from_pose(np.zeros(3000), np.zeros(3000), psi)
    U = rng.uniform(robot.input_lo, robot.input_hi, (3000, 2))
    data = Dataset(X.T, robot.step_many(X, U, rng).T, U.T)
    model = _fit(data, Zonotope.box(*robot.noise_box), grow=0.2)
    plan = [[0.3, 0.0]]
    model.reach(Zonotope.point(robot.state_from_pose(0.0, 0.0, 0.5)), plan)
    with pytest.raises(ValueError, match="one side of it in heading"):
        model.reach(Zonotope.point(robot.state_from_pose(0.0, 0.0, 1.02)), plan)


# ---------------------------------------------------------------------- interface
def test_interface_and_tube_flags(unicycle: tuple[Robot, Dataset, LocalReach]) -> None:
    robot, _, model = unicycle
    assert isinstance(model, ReachModel)  # the protocol the safety filter needs
    assert (model.n_states, model.n_inputs, model.invariant_dims) == (4, 2, (0, 1))
    np.testing.assert_array_equal(model.input_halfwidth, [0.01, 0.01])
    assert model.min_samples == 3 * (4 + 2) and np.all(model.grow == model.delta)
    assert "LocalReach(n=4, m=2" in repr(model)
    R0 = initial_set(robot, 2.09)
    plan = _plan(robot, "turning", 4)
    tube = model.reach(R0, plan)
    assert not tube.plan_invariant_generators and tube.model is None
    assert tube.jacobians.shape == (5, 4, 4, 2) and tube.centers.shape == (5, 4)
    assert all(Z.n_generators <= 20 * 4 for Z in tube.sets)
    again = model.reach(R0, plan)  # cached fits: the same tube
    for Z1, Z2 in zip(tube.sets, again.sets, strict=True):
        np.testing.assert_array_equal(Z1.generators, Z2.generators)
    assert model.coverage(tube.sets, plan).covered
    assert not model.coverage(
        [Zonotope.point(robot.state_from_pose(0, 0, 0))] * 5, np.tile([3.0, 0.0], (4, 1))
    ).covered


def test_paper_form_halves_the_lipschitz_box(unicycle: Any) -> None:
    robot, data, model = unicycle
    paper = _fit(data, model.W, lipschitz="paper", L=np.full(4, 0.02))
    sound = _fit(data, model.W, L=np.full(4, 0.02))
    R0, plan = initial_set(robot, 2.09), _plan(robot, "turning", 1)
    p, s = paper.local_fits(R0, plan)[0], sound.local_fits(R0, plan)[0]
    np.testing.assert_allclose(p.eps, 0.5 * s.eps)
    np.testing.assert_allclose(s.eps, 0.02 * s.rho)


BAD_FIT = [
    ({"dataset": "data"}, TypeError, "dataset"),
    ({"W": [0.0]}, TypeError, "W"),
    ({"W": Zonotope.point([0.0])}, ValueError, "W"),
    ({"lipschitz": "tight"}, ValueError, "lipschitz"),
    ({"residual": "all"}, ValueError, "residual"),
    ({"reduction": "svd"}, ValueError, "reduction"),
    ({"order": 0.5}, ValueError, "order"),
    ({"order": "high"}, TypeError, "order"),
    ({"min_samples": 3}, ValueError, "min_samples"),
    ({"min_samples": 20.0}, TypeError, "min_samples"),
    ({"grow": -0.1}, ValueError, "grow"),
    ({"grow": [0.1, np.nan, 0.1, 0.1]}, ValueError, "grow"),
    ({"grow": [0.1, 0.1]}, ValueError, "grow"),
    ({"side_tol": -1.0}, ValueError, "side_tol"),
    ({"L": [1.0, 1.0]}, ValueError, "L"),
    ({"L": [1.0, -1.0, 1.0, 1.0]}, ValueError, "L"),
    ({"delta": -1.0}, ValueError, "delta"),
    ({"min_dist": np.inf}, ValueError, "min_dist"),
    ({"lipschitz_noise": "yes"}, TypeError, "lipschitz_noise"),
    ({"max_cells": 0}, ValueError, "max_cells"),
    ({"input_halfwidth": -0.01}, ValueError, "input_halfwidth"),
    ({"input_halfwidth": [0.01, 0.01, 0.01]}, ValueError, "input_halfwidth"),
    ({"invariant_dims": (0, 7)}, ValueError, "invariant_dims"),
    ({"invariant_dims": "01"}, TypeError, "invariant_dims"),
    ({"unit_dims": (0, 1)}, ValueError, "unit_dims"),
    ({"unit_dims": (2,)}, ValueError, "unit_dims"),
]


@pytest.mark.parametrize(("kwargs", "error", "name"), BAD_FIT)
def test_bad_fit_arguments_name_the_argument(
    unicycle: Any, kwargs: dict[str, Any], error: type, name: str
) -> None:
    _, data, model = unicycle
    args = {"dataset": data, "W": model.W, **kwargs}
    with pytest.raises(error, match=name):
        _fit(**args)


def test_bad_data_and_reach_arguments_name_the_argument(unicycle: Any) -> None:
    robot, data, model = unicycle
    off_circle = Dataset(2.0 * data.X_minus, data.X_plus, data.U_minus)
    with pytest.raises(ValueError, match="unit_dims"):
        _fit(off_circle, model.W)
    R0 = initial_set(robot, 2.09)
    with pytest.raises(TypeError, match="R0"):
        model.reach(R0.center, [[0.3, 0.0]])
    with pytest.raises(ValueError, match="R0"):
        model.reach(Zonotope.point([0.0, 1.0]), [[0.3, 0.0]])
    with pytest.raises(ValueError, match="R0"):
        model.reach(Zonotope.point([0.0, 0.0, 0.0, 0.0]), [[0.3, 0.0]])
    with pytest.raises(ValueError, match="plan"):
        model.reach(R0, [[0.3, 0.0, 1.0]])
    with pytest.raises(ValueError, match="plan"):
        model.reach(R0, [[0.3, np.nan]])
    with pytest.raises(TypeError, match="plan"):
        model.reach(R0, "fast")

"""Tests for the lifted reach model: Monte-Carlo soundness, affine arithmetic, Jacobians.

Every bound is checked against an independent computation: rollouts of the simulator for
the tubes, brute-force sampling for the enclosures and the covering bound, finite
differences for the Jacobians and closed forms where they exist.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, cKDTree
from scipy.spatial.distance import cdist

from zonoreach.datadriven import Dataset, LipschitzReach, audit_tube
from zonoreach.datadriven.audit import rollout_states
from zonoreach.datadriven.estimates import _grid_counts
from zonoreach.datadriven.fitting import bilinear_features
from zonoreach.datadriven.lifted import (
    BICYCLE_FEATURES,
    TINY,
    UNICYCLE_CUBIC_FEATURES,
    UNICYCLE_FEATURES,
    LiftedReach,
    _corner_bound,
    _Covering,
    _Engine,
    _FeaturePlan,
    _grid_counts_list,
    _norm_deviation,
    _sweep_tiny,
    enclose_features,
    feature_matrix,
    local_covering_radius,
)
from zonoreach.datadriven.reach import ReachModel
from zonoreach.sets import Zonotope
from zonoreach.sets.reduction import merge_axis_aligned, reduce_generators
from zonoreach.sim.robots import Robot, Unicycle

from .robot_cases import audited_tube, initial_set, robot_data


def _fit(data: Any, W: Any, **options: Any) -> LiftedReach:
    """`LiftedReach.fit` with the sim's unicycle settings unless told otherwise.

    The model's own defaults are those of a generic black box (``invariant_dims=()``,
    bilinear features, `test_defaults_are_those_of_a_generic_black_box`).
    """
    options.setdefault("invariant_dims", (0, 1))
    options.setdefault("features", UNICYCLE_FEATURES)
    return LiftedReach.fit(data, W, **options)


def test_defaults_are_those_of_a_generic_black_box(unicycle: Any) -> None:
    robot, data, _ = unicycle
    model = LiftedReach.fit(data, Zonotope.box(*robot.noise_box))
    assert model.invariant_dims == ()
    assert model.features == bilinear_features(6)  # z = [px, py, c, s, v, omega]
    assert model.samples.shape[0] == 6


@pytest.fixture(scope="module")
def unicycle(unicycle_case: tuple[Robot, Dataset, Zonotope]) -> tuple[Robot, Dataset, LiftedReach]:
    robot, data, W = unicycle_case  # the paper's 600 samples
    return robot, data, _fit(data, W)


@pytest.fixture(scope="module")
def bicycle() -> tuple[Robot, Dataset, LiftedReach]:
    robot, data, W = robot_data("bicycle", 600, rng=0)
    return robot, data, _fit(data, W, features=BICYCLE_FEATURES)


def _plan(robot: Robot, kind: str, horizon: int) -> np.ndarray:
    hi = robot.input_hi - 0.01  # keep the input zonotopes inside the input box
    lo = robot.input_lo + np.array([0.0, 0.01])
    if kind == "straight":
        return np.tile([0.3, 0.0], (horizon, 1))
    if kind == "turning":
        return np.tile([0.3, 0.2], (horizon, 1))
    if kind == "fast":
        return np.tile(hi, (horizon, 1))
    # Varying: slow and fast steps, turning both ways.
    return np.random.default_rng(horizon).uniform(lo, hi, size=(horizon, 2))


def _robot_case(request: Any, name: str) -> tuple[Robot, Dataset, LiftedReach]:
    return request.getfixturevalue(name)  # type: ignore[no-any-return]


# ---------------------------------------------------------------------- soundness
AUDIT_CASES = [
    ("unicycle", 3, "straight", 0.4),
    ("unicycle", 5, "turning", 2.2),
    ("unicycle", 10, "varying", -2.0),
    ("bicycle", 3, "turning", -0.9),
    ("bicycle", 5, "varying", 1.3),
    ("bicycle", 10, "straight", 3.0),
]


@pytest.mark.parametrize(("name", "horizon", "kind", "psi"), AUDIT_CASES)
def test_audit_finds_no_miss(request: Any, name: str, horizon: int, kind: str, psi: float) -> None:
    robot, _, model = _robot_case(request, name)
    audited_tube(robot, model, initial_set(robot, psi), _plan(robot, kind, horizon), n=2000)


@pytest.mark.parametrize("name", ["unicycle", "bicycle"])
def test_negative_control_without_error_terms_misses(request: Any, name: str) -> None:
    """The same audit with Z_L and Z_eps dropped must catch states outside the tube."""
    robot, _, model = _robot_case(request, name)
    n = model.n_states
    zero = np.zeros(n)
    bare = dataclasses.replace(
        model, Z_L=Zonotope.point(zero), L=zero, heading_hedge=zero, local_residual=False
    )
    R0 = initial_set(robot, 2.2)
    plan = _plan(robot, "fast", 5)
    tube = bare.reach(R0, plan)
    res = audit_tube(robot, R0, plan, tube, n=600, rng=7, input_halfwidth=model.input_halfwidth)
    assert res.n_misses > 0
    # ... while the full model holds the same rollouts.
    full = audit_tube(
        robot, R0, plan, model.reach(R0, plan), n=600, rng=7, input_halfwidth=model.input_halfwidth
    )
    assert full.n_misses == 0


@pytest.mark.parametrize("name", ["unicycle", "bicycle"])
def test_error_terms_contain_the_true_one_step_error(request: Any, name: str) -> None:
    """On the data's manifold, ``f(z) - S x - M phi(z)`` lies in ``Z_L ⊕ L dist(z)``.

    The noise-free simulator gives the true mismatch at 20 000 fresh points; the error
    model must hold there pointwise with the tightest radius it allows (the distance of
    each point to its nearest sample), which every tube step enlarges.
    """
    robot, _, model = _robot_case(request, name)
    rng = np.random.default_rng(11)
    k = 20_000
    psi = rng.uniform(-np.pi, np.pi, k)
    U = rng.uniform(robot.input_lo, robot.input_hi, size=(k, 2))
    X = robot.state_from_pose(np.zeros(k), np.zeros(k), psi)
    Y = robot.f(X, U)  # positions start at 0, so Y holds the increments there
    Z = np.concatenate([X[:, 2:], U], axis=1)
    err = Y - feature_matrix(model.features, Z.T).T @ model.M.T - model.offset
    lam = _metric(model)  # distances in the model's regressor metric ||Lambda dz||
    dist = cdist(Z * lam, (model.samples * lam[:, None]).T).min(axis=1)[:, None]
    # Z_L = <I_lo, I_hi> ⊕ (-W) around mid(I) (the offset): centre -c_w, noise included.
    halfwidth = np.abs(model.Z_L.generators).sum(axis=1)
    assert np.all(np.abs(err - model.Z_L.center) <= halfwidth + model.L * dist)
    if name == "unicycle":  # here the sampled residual box alone would not do
        assert np.any(np.abs(err - model.Z_L.center) > halfwidth)


def _hull_area(points: np.ndarray) -> float:
    return float(ConvexHull(points).volume)


@pytest.mark.parametrize(("name", "psi"), [("unicycle", 0.4), ("unicycle", -2.4), ("bicycle", 1.7)])
def test_tube_area_within_five_hulls_after_ten_steps(request: Any, name: str, psi: float) -> None:
    robot, data, model = _robot_case(request, name)
    R0 = initial_set(robot, psi)
    plan = _plan(robot, "turning", 10)
    X = rollout_states(robot, R0, plan, model.input_halfwidth, 2000, np.random.default_rng(3))
    hull = _hull_area(X[:, 10, :2])
    lifted = model.reach(R0, plan).sets[10].project((0, 1)).area()
    affine = LipschitzReach.fit(data, model.W, invariant_dims=(0, 1)).reach(R0, plan)
    assert lifted < 5.0 * hull
    assert lifted >= hull  # the tube holds the rollouts, so it cannot be smaller
    assert lifted < affine.sets[10].project((0, 1)).area() / 10.0


# ---------------------------------------------------------------------- affine arithmetic
@st.composite
def _monomials(draw: Any, d: int) -> tuple[tuple[int, ...], ...]:
    raw = draw(st.lists(st.lists(st.integers(0, d - 1), max_size=3), min_size=1, max_size=6))
    seen: dict[tuple[int, ...], tuple[int, ...]] = {}
    for f in raw:
        seen.setdefault(tuple(sorted(f)), tuple(f))
    return tuple(seen.values())


@settings(max_examples=50, deadline=None)
@given(data=st.data(), d=st.integers(1, 4), q=st.integers(0, 5), seed=st.integers(0, 10**6))
def test_enclosure_contains_sampled_products(data: Any, d: int, q: int, seed: int) -> None:
    features = data.draw(_monomials(d))
    rng = np.random.default_rng(seed)
    z0 = rng.normal(size=d)
    Gz = rng.normal(size=(d, q)) * rng.uniform(0.01, 1.0)
    Gz *= rng.uniform(size=(d, q)) < rng.uniform(0.2, 1.0)  # sparse: factors sharing no symbol
    enc = enclose_features(features, z0, Gz)
    xi = rng.uniform(-1.0, 1.0, size=(3000, q))
    xi[:600] = np.sign(xi[:600])  # corners: products are extreme there
    Z = z0 + xi @ Gz.T
    # Direct evaluation, factor by factor, independent of the affine forms.
    phi = np.stack([np.prod(Z[:, list(f)], axis=1) for f in features], axis=1)
    dev = phi - enc.center - xi @ enc.generators.T
    scale = 1.0 + np.abs(phi)
    assert np.all(np.abs(dev) <= enc.remainder + 1e-10 * scale)
    linear = np.array([len(f) <= 1 for f in features])
    assert np.all(enc.remainder[linear] == 0.0)


def test_enclosure_closed_forms() -> None:
    # z^2 for z in [-1, 1] is [0, 1]: centre 1/2, radius 1/2, no linear part (exact).
    enc = enclose_features([(0, 0)], [0.0], [[1.0]])
    assert (enc.center[0], enc.generators[0, 0], enc.remainder[0]) == (0.5, 0.0, 0.5)
    # x y for independent x, y in [-1, 1] is [-1, 1] (exact).
    enc = enclose_features([(0, 1)], [0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]])
    assert (enc.center[0], enc.remainder[0]) == (0.0, 1.0)
    # (2 + x)(3 + y) = 6 + 3x + 2y + xy: linear part exact, remainder 1.
    enc = enclose_features([(0, 1)], [2.0, 3.0], [[1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_array_equal(enc.generators, [[3.0, 2.0]])
    assert (enc.center[0], enc.remainder[0]) == (6.0, 1.0)
    # x (-x) = -x^2 in [-1, 0]; the enclosure is exactly that interval.
    Z = enc_zonotope = enclose_features([(0, 1)], [0.0, 0.0], [[1.0], [-1.0]]).zonotope()
    box = enc_zonotope.interval()
    assert (box.lo[0], box.hi[0]) == (-1.0, 0.0) and not np.any(Z.generators[:, 0])


def test_feature_matrix_against_direct_products() -> None:
    Z = np.random.default_rng(0).normal(size=(4, 7))
    Phi = feature_matrix(UNICYCLE_FEATURES, Z)
    c, s, v, w = Z
    expected = np.stack([np.ones(7), c, s, v, w, v * c, v * s, w * c, w * s])
    np.testing.assert_allclose(Phi, expected, rtol=1e-15)


def test_regressor_form_encloses_normalised_heading(unicycle: Any) -> None:
    _, _, model = unicycle
    rng = np.random.default_rng(5)
    cases = [
        initial_set(Unicycle(), 0.7),  # a box: heading vectors off the circle
        Zonotope([0.0, 0.0, 0.6, -0.8], rng.normal(size=(4, 6)) * 0.02),
        Zonotope.box([0.0, 0.0, -0.9, 0.3], [0.1, 0.1, 0.35, 0.3]),  # wide
        Zonotope.box([0.0, 0.0, 0.0, 1.0], [0.1, 0.1, 0.2, 0.55]),  # wider: arc box
        Zonotope.box([0.0, 0.0, 0.1, 0.2], [0.1, 0.1, 0.3, 0.3]),  # around 0: [-1, 1]^2
    ]
    correlated = []
    for R in cases:
        u = np.array([0.2, -0.1])
        z0, Gz = model.regressor_form(R, u)
        correlated.append(bool(np.any(Gz[:2, : R.n_generators])))
        g, hw = R.n_generators, model.input_halfwidth
        xi = rng.uniform(-1.0, 1.0, size=(4000, g + 2))
        xi[:800] = np.sign(xi[:800])
        X = R.center + xi[:, :g] @ R.generators.T
        heading = X[:, 2:] / np.linalg.norm(X[:, 2:], axis=1, keepdims=True)
        Z = np.concatenate([heading, u + xi[:, g:] * hw], axis=1)
        dev = Z - z0 - xi @ Gz[:, : g + 2].T
        assert np.all(np.abs(dev[:, 2:]) <= 1e-15)  # inputs: exact
        # Heading: dev = E eta must have a solution with |eta| <= 1 (E is 2 x 2).
        E = Gz[:2, g + 2 :]
        eta = np.linalg.lstsq(E, dev[:, :2].T, rcond=None)[0].T
        np.testing.assert_allclose(eta @ E.T, dev[:, :2], atol=1e-12)
        assert np.all(np.abs(eta) <= 1.0 + 1e-9)
    assert correlated == [True, True, True, False, False]  # linear form, then arc boxes


def test_sweep_tiny_encloses_and_removes_small_entries() -> None:
    rng = np.random.default_rng(2)
    G = rng.normal(size=(4, 12)) * 10.0 ** rng.uniform(-13, -1, size=(4, 12))
    H = _sweep_tiny(G)
    assert not np.any((H != 0) & (np.abs(H) < TINY))
    D = rng.normal(size=(500, 4))
    assert np.all(np.abs(D @ H).sum(axis=1) >= np.abs(D @ G).sum(axis=1) - 1e-15)


# ---------------------------------------------------------------------- covering bound
@settings(max_examples=30, deadline=None)
@given(
    d=st.integers(1, 3),
    T=st.integers(1, 40),
    cells=st.sampled_from([1, 8, 64, 256]),
    seed=st.integers(0, 10**6),
)
def test_local_covering_radius_bounds_the_sup(d: int, T: int, cells: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    Z = rng.uniform(-1.0, 1.0, size=(d, T))
    lo = rng.uniform(-1.5, 0.5, size=d)
    hi = lo + rng.uniform(0.0, 1.0, size=d) * (rng.uniform(size=d) > 0.2)
    bound = local_covering_radius(Z, lo, hi, max_cells=cells)
    k = {1: 200, 2: 60, 3: 20}[d]
    axes = np.meshgrid(*[np.linspace(lo[i], hi[i], k) for i in range(d)], indexing="ij")
    pts = np.stack(axes, axis=-1).reshape(-1, d)
    brute = float(cdist(pts, Z.T).min(axis=1).max())
    assert bound >= brute - 1e-12
    assert bound <= brute + np.linalg.norm(hi - lo) / 2 + np.linalg.norm(hi - lo) / k + 1e-12


def test_model_covering_bound_local_and_global(unicycle: Any) -> None:
    robot, data, base = unicycle
    lo = np.array([0.9, 0.2, 0.2, -0.1])
    hi = lo + 0.03
    model = dataclasses.replace(base, regressor_scale=np.array([0.25, 1.0, 2.0, 1.0]))
    lam = _metric(model)
    assert np.any(lam != 1.0)
    scaled = local_covering_radius(model.samples * lam[:, None], lo * lam, hi * lam)
    assert model.covering_bound(lo, hi) == scaled
    plain = dataclasses.replace(model, regressor_scale=None)
    assert plain.covering_bound(lo, hi) == local_covering_radius(model.samples, lo, hi)
    glob = _fit(data, model.W, local_delta=False)
    assert glob.covering_bound(lo, hi) == glob.delta == base.delta


# ---------------------------------------------------------------------- jacobians
@pytest.mark.parametrize("name", ["unicycle", "bicycle"])
def test_jacobians_match_finite_differences(request: Any, name: str) -> None:
    robot, _, model = _robot_case(request, name)
    R0 = initial_set(robot, 0.7)
    plan = _plan(robot, "varying", 5)
    tube = model.reach(R0, plan)
    h = 1e-6
    fd = np.zeros_like(tube.jacobians)
    for step in range(plan.shape[0]):
        for i in range(plan.shape[1]):
            up, down = plan.copy(), plan.copy()
            up[step, i] += h
            down[step, i] -= h
            diff = model.reach(R0, up).centers - model.reach(R0, down).centers
            fd[:, step, :, i] = diff / (2 * h)
    # The centre-only chain rule omits the affine-arithmetic centre shift of squared
    # inputs (bicycle features), which depends on the plan only at O(input_halfwidth^2).
    atol = 1e-7 if name == "unicycle" else 2e-5
    np.testing.assert_allclose(tube.jacobians, fd, atol=atol)
    assert np.all(tube.jacobians[np.triu_indices(plan.shape[0] + 1, 0, plan.shape[0])] == 0)


def test_speed_steers_position(unicycle: Any) -> None:
    """Unlike the affine fit, the lifted model's centres move with the speed."""
    robot, _, model = unicycle
    tube = model.reach(initial_set(robot, 0.0), np.tile([0.3, 0.0], (3, 1)))
    # Heading 0: dp_x/dv_h is about dt = 0.1 per step.
    np.testing.assert_allclose(tube.jacobians[3, :, 0, 0], robot.dt, rtol=0.05)


# ---------------------------------------------------------------------- fit, tube, coverage
def test_fit_recovers_a_feature_model_exactly() -> None:
    rng = np.random.default_rng(4)
    T = 200
    X = rng.normal(size=(4, T))
    U = rng.normal(size=(2, T))
    M_true = rng.normal(size=(4, len(UNICYCLE_FEATURES)))
    Phi = feature_matrix(UNICYCLE_FEATURES, np.concatenate([X[2:], U]))
    Xp = M_true @ Phi
    Xp[:2] += X[:2]  # position as increments
    W = Zonotope.point(np.zeros(4))
    model = _fit(Dataset(X, Xp, U), W, unit_dims=(), L=np.zeros(4), delta=0.0)
    np.testing.assert_allclose(model.M, M_true, atol=1e-10)
    assert np.all(np.abs(model.residual_hi - model.residual_lo) < 1e-10)


def test_tube_structure_and_coverage(unicycle: Any) -> None:
    robot, _, model = unicycle
    R0 = initial_set(robot, 1.0)
    tube = model.reach(R0, np.tile([0.3, 0.1], (4, 1)))
    as_protocol: object = model
    assert isinstance(as_protocol, ReachModel)  # what the safety filter accepts
    assert len(tube) == 5 and tube.sets[0] is R0
    assert tube.model is None and not tube.plan_invariant_generators
    assert tube.jacobians.shape == (5, 4, 4, 2)
    assert all(Z.n_generators <= model.order * 4 for Z in tube.sets)
    np.testing.assert_array_equal(tube.centers, [Z.center for Z in tube.sets])
    assert tube.coverage.covered and tube.coverage.names == ("x2", "x3", "u0", "u1")
    fast = model.reach(R0, np.tile([0.8, 0.1], (4, 1)))  # v beyond the data's 0.5
    assert not fast.coverage.covered
    assert fast.coverage.excess[2] == pytest.approx(0.8 + 0.01 - model.regressor_hi[2])
    empty = model.reach(R0, np.zeros((0, 2)))
    assert len(empty) == 1 and empty.jacobians.shape == (1, 0, 4, 2)


# ---------------------------------------------------------------------- fast reach path
# `reach` runs the recursion on plain arrays with precomputed indices; these tests hold it
# to the recursion written out with the generic, validating public functions.


def _slow_reach(model: LiftedReach, R0: Zonotope, plan: np.ndarray) -> tuple[Any, ...]:
    """Return the sets, centres and Jacobians of the reach recursion, step by step.

    ``R_{j+1} = S R_j + M phi(R_j x U_j) + W + Z_L + Z_eps`` with `regressor_form`,
    `enclose_features` and `local_covering_radius`, boxes merged by `merge_axis_aligned`,
    tiny entries swept and the set reduced by `reduce_generators`.
    """
    n = model.n_states
    inv = list(model.invariant_dims)
    S = np.zeros((n, n))
    S[inv, inv] = 1.0
    sets = [R0]
    # Past a step whose covering radius exceeds the tolerance, or with a nominal input
    # outside the data's range, the tube is not covered whatever follows: the covering
    # radius is then the bound min_i max_{z in box} |z - z_i| (the farthest corner).
    gone = bool(model.coverage([R0] * (len(plan) + 1), plan).input_excess.any())
    for u in plan:
        R = sets[-1]
        z0, Gz = model.regressor_form(R, u)
        enc = enclose_features(model.features, z0, Gz)
        r = np.abs(Gz).sum(axis=1)
        # Every regressor distance in the metric ||Lambda dz||: samples and box scaled.
        lam = _metric(model)
        points = model.samples * lam[:, None]
        box_lo, box_hi = (z0 - r) * lam, (z0 + r) * lam
        if model.local_delta and gone:
            corner = np.maximum(np.abs(points - box_lo[:, None]), np.abs(points - box_hi[:, None]))
            rho = float(np.sqrt((corner**2).sum(axis=0)).min()) * (1.0 + 1e-14)
        elif model.local_delta:
            rho = local_covering_radius(points, box_lo, box_hi, max_cells=model.max_cells)
            gone = rho > model.coverage_radius
        else:
            rho = model.delta
        lin = model.M @ enc.generators
        lin[:, : R.n_generators] += S @ R.generators
        rem = enc.remainder
        # The heading hedge: L_f times the heading norm deviation of R, a box on the other
        # coordinates and one generator along the successor's heading on the pair.
        k = list(model.unit_dims)
        dev = _norm_deviation(R.center[k], R.generators[k]) if k else 0.0
        hedge = model.heading_hedge.copy()
        if k:
            hedge[k] = 0.0
        eps = np.diag(model.eps_factor * rho + hedge * dev)
        G_L, offset = model.Z_L.generators, model.offset
        if model.uses_local_residual:
            # The samples within rho of the query box (distance to their projection on
            # it) bound the residual there: the hull of their [D_i, U_i].
            P = points.T
            gap = np.linalg.norm(P - np.clip(P, box_lo, box_hi), axis=1)
            near = gap <= rho * (1.0 + 1e-9)
            assert near.any()
            m_l = model.local_margin
            b_lo = model.sample_lo[:, near].min(axis=1) - m_l
            b_hi = model.sample_hi[:, near].max(axis=1) + m_l
            # ... met with the global bound that Z_L and the offset encode.
            g_half = np.abs(model.Z_L.generators).sum(axis=1)
            g_lo = model.offset - model.W.center - g_half
            g_hi = model.offset - model.W.center + g_half
            lo_r, hi_r = np.maximum(b_lo, g_lo), np.minimum(b_hi, g_hi)
            apart = lo_r > hi_r
            lo_r[apart] = np.minimum(b_lo, g_lo)[apart]
            hi_r[apart] = np.maximum(b_hi, g_hi)[apart]
            G_L = np.diag((hi_r - lo_r) / 2.0)
            offset = model.W.center + (lo_r + hi_r) / 2.0
        boxes = merge_axis_aligned(np.concatenate([model.W.generators, G_L, eps], axis=1))
        c = S @ R.center + model.M @ enc.center + offset
        disc = np.zeros((n, 1))
        if k and np.any(model.heading_hedge):
            h = c[k] / np.linalg.norm(c[k])
            disc[k, 0] = model.heading_hedge[k[0]] * dev * h
        Gn = np.concatenate([lin, model.M[:, rem > 0] * rem[rem > 0], boxes, disc], axis=1)
        Gn = Gn[:, np.any(Gn != 0, axis=0)]
        sets.append(Zonotope(c, reduce_generators(_sweep_tiny(Gn), model.reduction, model.order)))
    C = np.array([Z.center for Z in sets])
    return sets, C, model.center_jacobians(C, plan), model.coverage(sets, plan)


def _metric(model: LiftedReach) -> np.ndarray:
    """Return ``Lambda`` (d,) of the model's regressor metric (ones for the identity)."""
    scale = model.regressor_scale
    return np.ones(model.samples.shape[0]) if scale is None else np.asarray(scale)


def _strip_tiny_boxes(G: np.ndarray) -> np.ndarray:
    """Return G without its columns of at most TINY (plus rounding) in every entry."""
    return G[:, np.abs(G).max(axis=0) > 1.0000001 * TINY] if G.shape[1] else G


def _assert_same_tube(tube: Any, sets: Any, C: Any, J: Any, coverage: Any) -> None:
    assert len(tube.sets) == len(sets) and tube.sets[0] is sets[0]
    for fast, slow in zip(tube.sets, sets, strict=True):
        np.testing.assert_allclose(fast.center, slow.center, rtol=0, atol=1e-12)
        # A mathematically zero entry (the tangential part of the heading hedge's radial
        # generator) may round to 1e-19 in one path and be swept into a TINY box there:
        # the two agree up to such boxes, which change no radius by more than 4 TINY.
        Gf, Gs = _strip_tiny_boxes(fast.generators), _strip_tiny_boxes(slow.generators)
        assert Gf.shape == Gs.shape
        np.testing.assert_allclose(Gf, Gs, rtol=0, atol=2 * TINY)
        np.testing.assert_allclose(
            np.abs(fast.generators).sum(axis=1), np.abs(slow.generators).sum(axis=1), atol=8 * TINY
        )
    np.testing.assert_allclose(tube.centers, C, rtol=0, atol=1e-12)
    # Relative: the Jacobians grow without bound where a heading set reaches the origin.
    np.testing.assert_allclose(tube.jacobians, J, rtol=1e-9, atol=1e-12)
    # (relative too: a tube that left the data has excesses of tens of regressor units)
    np.testing.assert_allclose(tube.coverage.excess, coverage.excess, rtol=1e-12, atol=1e-12)
    assert tube.coverage.names == coverage.names
    assert tube.coverage.tolerance == coverage.tolerance


@pytest.fixture(scope="module")
def variants(unicycle: Any) -> dict[str, LiftedReach]:
    """Models exercising every branch of the fast step (features, boxes, reductions)."""
    _, data, model = unicycle
    W = model.W
    tilted = Zonotope(np.zeros(4), W.generators + np.roll(W.generators, 1, axis=0) * 0.5)
    return {
        "cubic": _fit(data, W, features=UNICYCLE_CUBIC_FEATURES),
        "paper-order5": _fit(data, W, lipschitz="paper", order=5),
        "global-pca": _fit(data, W, local_delta=False, reduction="pca"),
        "plain-combastel": _fit(
            data, W, unit_dims=(), reduction="combastel", input_halfwidth=[0.01, 0.0]
        ),
        "tilted-noise-cells3": _fit(data, tilted, max_cells=3),
        "no-invariant": _fit(data, W, invariant_dims=(), unit_dims=(), order=3),
        "bare": dataclasses.replace(model, Z_L=Zonotope.point(np.zeros(4)), L=np.zeros(4)),
        "global-residual": dataclasses.replace(model, local_residual=False),
    }


def _random_case(robot: Robot, rng: np.random.Generator) -> tuple[Zonotope, np.ndarray]:
    x, y = rng.uniform(-1.0, 1.0, 2)
    c = robot.state_from_pose(x, y, rng.uniform(-np.pi, np.pi))
    if rng.uniform() < 0.4:  # a correlated set
        R0 = Zonotope(c, rng.normal(size=(4, int(rng.integers(1, 8)))) * 0.01)
    else:  # a box, some widths zero
        R0 = Zonotope.box(c, rng.uniform(0.0, 0.06, 4) * (rng.uniform(size=4) > 0.15))
    lo = robot.input_lo + np.array([0.0, 0.01])
    plan = rng.uniform(lo, robot.input_hi - 0.01, size=(int(rng.integers(1, 13)), 2))
    return R0, plan


@pytest.mark.parametrize(
    "name",
    [
        "unicycle",
        "bicycle",
        "cubic",
        "paper-order5",
        "global-pca",
        "plain-combastel",
        "tilted-noise-cells3",
        "no-invariant",
        "bare",
    ],
)
def test_reach_equals_the_step_by_step_recursion(request: Any, variants: Any, name: str) -> None:
    robot: Robot
    if name in variants:
        robot, model = Unicycle(), variants[name]
    else:
        robot, _, model = _robot_case(request, name)
    rng = np.random.default_rng(sum(map(ord, name)))
    cases = [_random_case(robot, rng) for _ in range(4)]
    cases.append((Zonotope.box([0.0, 0.0, 0.0, 1.0], [0.1, 0.1, 0.2, 0.55]), cases[0][1]))  # wide
    cases.append((Zonotope.point(robot.state_from_pose(0.0, 0.0, 1.0)), cases[1][1]))
    for R0, plan in cases:
        tube = model.reach(R0, plan)
        _assert_same_tube(tube, *_slow_reach(model, R0, plan))
        # The private reference path (kept for the benchmarks) is that recursion too.
        ref = model._reference_reach(R0, plan)
        _assert_same_tube(tube, ref.sets, ref.centers, ref.jacobians, ref.coverage)


def test_reach_tube_is_read_only_and_leaves_the_plan_alone(unicycle: Any) -> None:
    robot, _, model = unicycle
    plan = np.tile([0.3, 0.1], (4, 1))
    tube = model.reach(initial_set(robot, 0.5), plan)
    assert plan.flags.writeable
    for Z in tube.sets[1:]:
        with pytest.raises(ValueError, match="read-only"):
            Z.generators[0, 0] = 1.0
    for arr in (tube.centers, tube.jacobians, tube.plan, tube.coverage.excess):
        assert not arr.flags.writeable


def test_replaced_model_builds_its_own_step_data(unicycle: Any) -> None:
    """`dataclasses.replace` must not carry over the cached data of the old model."""
    robot, _, model = unicycle
    R0, plan = initial_set(robot, 1.1), _plan(robot, "varying", 6)
    full = model.reach(R0, plan)
    assert model._engine is not None
    bare = dataclasses.replace(
        model, Z_L=Zonotope.point(np.zeros(4)), L=np.zeros(4), local_residual=False
    )
    assert bare._engine is None
    tube = bare.reach(R0, plan)
    _assert_same_tube(tube, *_slow_reach(bare, R0, plan))
    widths = [np.abs(Z.generators).sum(axis=1) for Z in (tube.sets[-1], full.sets[-1])]
    assert np.all(widths[0] < widths[1])


@settings(max_examples=40, deadline=None)
@given(
    d=st.integers(1, 4),
    T=st.integers(1, 60),
    cells=st.sampled_from([1, 7, 64, 200]),
    scale=st.sampled_from([1.0, 1e4]),
    brute=st.booleans(),
    seed=st.integers(0, 10**6),
)
def test_fast_covering_bound_is_the_generic_bound(
    d: int, T: int, cells: int, scale: float, brute: bool, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    Z = rng.uniform(-1.0, 1.0, size=(d, T)) * scale
    Z[:, T - T // 2 :] = Z[:, : T // 2]  # duplicate samples: ties
    z0 = Z[:, 0] + rng.normal(size=d) * rng.choice([0.0, 0.05, 1.0]) * scale
    r = rng.uniform(0.0, 0.3, size=d) * (rng.uniform(size=d) > 0.2) * scale
    lo, hi = z0 - r, z0 + r
    cov = _Covering(Z, cKDTree(Z.T), cells)
    cov.brute = brute  # both the pruned brute force and the k-d tree path
    bound = cov(lo, hi, z0)
    generic = local_covering_radius(Z, lo, hi, max_cells=cells)
    assert generic <= bound <= generic * (1.0 + 1e-13)  # rounded up, never below
    # Independent: a dense sample of the box with exact nearest-sample distances.
    k = {1: 200, 2: 40, 3: 12, 4: 6}[d]
    axes = np.meshgrid(*[np.linspace(lo[i], hi[i], k) for i in range(d)], indexing="ij")
    pts = np.concatenate([np.stack(axes, -1).reshape(-1, d), rng.uniform(lo, hi, (500, d))])
    assert bound >= cdist(pts, Z.T).min(axis=1).max() - 1e-12 * scale


@settings(max_examples=40, deadline=None)
@given(
    d=st.integers(1, 4),
    T=st.integers(1, 60),
    scale=st.sampled_from([1.0, 1e4]),
    where=st.sampled_from([0.0, 0.05, 1.0, 5.0]),
    seed=st.integers(0, 10**6),
)
def test_corner_bound_is_an_upper_bound_of_the_covering_radius(
    d: int, T: int, scale: float, where: float, seed: int
) -> None:
    """`_corner_bound` (the radius past a tube's first uncovered step) against a dense
    sample of the box with exact nearest-sample distances (never below it), against
    `local_covering_radius` on a box around a single sample (equal: its farthest
    corner), and its own definition over every sample (duplicates: ties)."""
    rng = np.random.default_rng(seed)
    Z = rng.uniform(-1.0, 1.0, size=(d, T)) * scale
    Z[:, T - T // 2 :] = Z[:, : T // 2]
    z0 = Z[:, 0] + rng.normal(size=d) * where * scale
    r = rng.uniform(0.0, 0.5, size=d) * (rng.uniform(size=d) > 0.2) * scale
    lo, hi = z0 - r, z0 + r
    bound = _corner_bound(Z, lo, hi)
    k = {1: 200, 2: 40, 3: 12, 4: 6}[d]
    axes = np.meshgrid(*[np.linspace(lo[i], hi[i], k) for i in range(d)], indexing="ij")
    pts = np.concatenate([np.stack(axes, -1).reshape(-1, d), rng.uniform(lo, hi, (500, d))])
    assert bound >= cdist(pts, Z.T).min(axis=1).max()
    corners = np.array(np.meshgrid(*zip(lo, hi, strict=True), indexing="ij")).reshape(d, -1)
    far = cdist(corners.T, Z.T).max(axis=0).min()  # per sample its farthest corner
    assert far <= bound <= far * (1.0 + 1e-13) + 1e-300
    one = Z[:, :1]
    exact = local_covering_radius(one, lo, hi, max_cells=1)  # centre + half-diagonal
    assert cdist(corners.T, one.T).max() <= _corner_bound(one, lo, hi) <= exact * (1 + 1e-13)


@settings(max_examples=60, deadline=None)
@given(
    width=st.lists(
        st.one_of(st.just(0.0), st.floats(1e-6, 10.0), st.sampled_from([0.5, 1.0])),
        min_size=1,
        max_size=5,
    ),
    cells=st.integers(1, 300),
)
def test_grid_counts_on_floats_equal_the_array_version(width: list[float], cells: int) -> None:
    assert _grid_counts_list(width, cells) == _grid_counts(np.array(width), cells).tolist()


@settings(max_examples=60, deadline=None)
@given(
    p=st.integers(0, 70),
    order=st.sampled_from([1.0, 1.5, 2.0, 5.0, 20.0]),
    seed=st.integers(0, 10**6),
)
def test_fused_sweep_and_girard_equal_the_generic_functions(
    unicycle: Any, p: int, order: float, seed: int
) -> None:
    _, _, model = unicycle
    engine = _Engine(dataclasses.replace(model, order=order))
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(4, p)) * 10.0 ** rng.uniform(-13, 0, size=(4, p))
    G[:, rng.uniform(size=p) < 0.1] = 0.0  # zero columns
    G[rng.uniform(size=(4, p)) < 0.3] = 0.0  # sparse: axis-aligned columns, scores 0
    if p >= 16:  # equal Girard scores, ties resolved by position: sign-flipped copies
        G[:, 1:13] = G[:, :1] * rng.choice([-1.0, 1.0], size=(4, 12))
    Gr, radii = engine._finish(G)
    expected = reduce_generators(_sweep_tiny(G[:, np.any(G != 0, axis=0)]), "girard", order)
    assert Gr.shape == expected.shape
    np.testing.assert_allclose(Gr, expected, rtol=1e-14, atol=1e-24)
    np.testing.assert_allclose(radii, np.abs(expected).sum(axis=1), rtol=1e-14, atol=1e-24)


@settings(max_examples=50, deadline=None)
@given(
    data=st.data(),
    state_rows=st.integers(0, 3),
    m=st.integers(1, 2),
    g=st.integers(0, 5),
    seed=st.integers(0, 10**6),
)
def test_planned_enclosure_equals_enclose_features(
    data: Any, state_rows: int, m: int, g: int, seed: int
) -> None:
    """The enclosure with precomputed indices, on regressor forms as `reach` builds them."""
    features = data.draw(_monomials(state_rows + m))
    rng = np.random.default_rng(seed)
    hw = rng.uniform(0.0, 0.3, m) * (rng.uniform(size=m) > 0.3)
    z0 = rng.normal(size=state_rows + m)
    # State rows use the state symbols (g) and two remainder symbols; input i only its own.
    Gu = np.diag(hw)[:, hw > 0]
    Gz = np.zeros((state_rows + m, g + Gu.shape[1] + 2))
    sparse = rng.uniform(size=(state_rows, g)) > 0.3
    Gz[:state_rows, :g] = rng.normal(size=(state_rows, g)) * sparse
    Gz[:state_rows, g + Gu.shape[1] :] = rng.normal(size=(state_rows, 2)) * 0.1
    Gz[state_rows:, g : g + Gu.shape[1]] = Gu
    plan = _FeaturePlan(features, state_rows, hw)
    c, G, rem = plan.enclose(z0, Gz, np.abs(Gz).sum(axis=1))
    enc = enclose_features(features, z0, Gz)
    np.testing.assert_allclose(c, enc.center, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(G, enc.generators, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(rem, enc.remainder[plan.multi], rtol=1e-13, atol=1e-14)
    others = np.setdiff1d(np.arange(len(features)), plan.multi)
    assert np.all(enc.remainder[others] == 0.0)


# ---------------------------------------------------------------------- bad input
def test_bad_input_raises(unicycle: Any) -> None:
    robot, data, model = unicycle
    W = model.W
    with pytest.raises(TypeError, match="dataset"):
        _fit("data", W)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="W"):
        _fit(data, np.zeros(4))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="W must have dimension"):
        _fit(data, Zonotope.point(np.zeros(3)))
    with pytest.raises(ValueError, match="features"):
        _fit(data, W, features=[(), (4,)])
    with pytest.raises(ValueError, match="distinct"):
        _fit(data, W, features=[(0, 1), (1, 0)])
    with pytest.raises(ValueError, match="features must not be empty"):
        _fit(data, W, features=[])
    with pytest.raises(TypeError, match="features"):
        _fit(data, W, features=[(0.5,)])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="unit_dims"):
        _fit(data, W, unit_dims=(0, 2))  # 0 is translation invariant
    with pytest.raises(ValueError, match="unit_dims"):
        _fit(data, W, unit_dims=(2,))
    scaled = Dataset(data.X_minus * 2.0, data.X_plus, data.U_minus)
    with pytest.raises(ValueError, match="norms"):
        _fit(scaled, W, unit_dims=(2, 3))
    with pytest.raises(ValueError, match="lipschitz"):
        _fit(data, W, lipschitz="exact")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="reduction"):
        _fit(data, W, reduction="none")
    with pytest.raises(ValueError, match="order"):
        _fit(data, W, order=0.5)
    with pytest.raises(ValueError, match="input_halfwidth"):
        _fit(data, W, input_halfwidth=-0.1)
    with pytest.raises(ValueError, match="samples"):
        _fit(Dataset(data.X_minus[:, :8], data.X_plus[:, :8], data.U_minus[:, :8]), W)
    with pytest.raises(TypeError, match="local_delta"):
        _fit(data, W, local_delta="yes")  # type: ignore[arg-type]
    R0 = initial_set(robot, 0.0)
    with pytest.raises(TypeError, match="R0"):
        model.reach(R0.center, np.zeros((3, 2)))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="R0"):
        model.reach(R0.project((0, 1)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="plan"):
        model.reach(R0, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="plan"):
        model.reach(R0, [[np.nan, 0.0]])
    with pytest.raises(ValueError, match="lo must be <= hi"):
        local_covering_radius(model.samples, np.ones(4), np.zeros(4))
    with pytest.raises(ValueError, match="generators"):
        enclose_features([(0, 1)], [0.0, 0.0], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="features"):
        feature_matrix([(2,)], np.zeros((2, 3)))

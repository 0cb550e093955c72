import dataclasses

import numpy as np
import pytest

from zonoreach.datadriven import Dataset, LipschitzReach, audit_tube
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle, collect_data

from .robot_cases import robot_data

X0_HW = np.array([0.05, 0.05, 0.01, 0.01])


@pytest.fixture(scope="module", params=["unicycle", "bicycle"])
def fitted(request):
    robot, ds, W = robot_data(request.param, 600, rng=0)
    return robot, LipschitzReach.fit(ds, W, invariant_dims=(0, 1))


@pytest.mark.parametrize("N", [3, 5, 10])
def test_audit_every_rollout_inside(fitted, N):
    robot, model = fitted
    rng = np.random.default_rng(N)
    x0 = robot.state_from_pose(0.3, -0.2, rng.uniform(-np.pi, np.pi))
    R0 = Zonotope.box(x0, X0_HW)
    plan = np.column_stack(
        [rng.uniform(0.0, 0.5, N), rng.uniform(robot.input_lo[1], robot.input_hi[1], N)]
    )
    tube = model.reach(R0, plan)
    audit = audit_tube(
        robot, R0, plan, tube, n=2000, rng=rng, input_halfwidth=model.input_halfwidth
    )
    assert audit.sound, (audit.inside_fraction, audit.worst_violation)
    assert audit.states.shape == (2000, N + 1, 4)


def test_negative_control_finds_violations(fitted):
    robot, model = fitted
    bare = dataclasses.replace(
        model,
        Z_L=Zonotope(np.zeros(4), np.zeros((4, 0))),
        eps=np.zeros(4),
    )
    rng = np.random.default_rng(7)
    x0 = robot.state_from_pose(0.0, 0.0, 1.0)
    R0 = Zonotope.box(x0, X0_HW)
    plan = np.tile([0.4, 0.3], (5, 1))
    audit = audit_tube(robot, R0, plan, bare.reach(R0, plan), n=500, rng=rng)
    assert not audit.sound
    assert audit.worst_violation.max() > 0.05


def test_single_fit_equals_per_step_refit_of_the_paper(fitted):
    # The paper refits M_j around (x*, u*) with shifted regressors; predictions must agree.
    robot, model = fitted
    ds = collect_data(robot, 600, rng=0)
    rng = np.random.default_rng(3)
    Z = np.concatenate([ds.X_minus[2:], ds.U_minus])
    Y = ds.X_plus - np.diag([1.0, 1.0, 0.0, 0.0]) @ ds.X_minus
    for _ in range(5):
        z_star = rng.normal(size=4)
        H = np.concatenate([np.ones((1, Z.shape[1])), Z - z_star[:, None]])
        Mj = np.linalg.lstsq(H.T, (Y - model.W.center[:, None]).T, rcond=None)[0].T
        z = rng.normal(size=4)
        pred_refit = Mj @ np.concatenate([[1.0], z - z_star])
        x = np.concatenate([[0.0, 0.0], z[:2]])
        pred_once = (
            model.model.a
            + (model.model.M_x - np.diag([1.0, 1.0, 0, 0])) @ x
            + (model.model.M_u @ z[2:])
        )
        np.testing.assert_allclose(pred_refit, pred_once, atol=1e-9)


def test_recovers_linear_system_exactly():
    rng = np.random.default_rng(0)
    A = np.array([[0.9, 0.1], [-0.2, 0.8]])
    B = np.array([[0.5], [1.0]])
    X = rng.normal(size=(2, 101))
    U = rng.normal(size=(1, 100))
    X[:, 1:] = A @ X[:, :-1] + B @ U  # independent samples, exact linear map
    ds = Dataset(X[:, :-1], A @ X[:, :-1] + B @ U, U)
    model = LipschitzReach.fit(ds, Zonotope.point([0.0, 0.0]), L=[0.0, 0.0], delta=0.0)
    np.testing.assert_allclose(model.model.M_x, A, atol=1e-10)
    np.testing.assert_allclose(model.model.M_u, B, atol=1e-10)
    assert np.all(np.abs(model.residual_hi - model.residual_lo) < 1e-10)
    # With no error terms the tube of a point is the exact trajectory.
    plan = rng.normal(size=(4, 1))
    tube = model.reach(Zonotope.point([1.0, -1.0]), plan)
    x = np.array([1.0, -1.0])
    for k in range(4):
        x = A @ x + B @ plan[k]
        np.testing.assert_allclose(tube.centers[k + 1], x, atol=1e-9)


def test_jacobians_are_input_block_and_match_finite_differences(fitted):
    robot, model = fitted
    R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.4), X0_HW)
    plan = np.tile([0.2, 0.1], (6, 1))
    tube = model.reach(R0, plan)
    h = 1e-6
    for step in range(6):
        for j in range(2):
            dp = np.zeros_like(plan)
            dp[step, j] = h
            fd = (model.reach(R0, plan + dp).centers - model.reach(R0, plan - dp).centers) / (2 * h)
            np.testing.assert_allclose(tube.jacobians[:, step, :, j], fd, atol=1e-7)
    # Explicit form: dc_k/du_h = M_x^(k-1-h) M_u, and zero for h >= k.
    np.testing.assert_allclose(tube.jacobians[1, 0], model.model.M_u)
    assert np.all(tube.jacobians[2, 3] == 0)


def test_per_dimension_lipschitz_and_error_terms(fitted, unicycle_case):
    _, model = fitted
    assert model.L.shape == (4,) and model.eps.shape == (4,)
    np.testing.assert_allclose(model.eps, model.L * model.coverage_radius + model.margin)
    assert model.coverage_radius >= model.delta
    _, data, W = unicycle_case
    paper = LipschitzReach.fit(data, W, invariant_dims=(0, 1), lipschitz="paper")
    np.testing.assert_allclose(paper.eps, paper.L * paper.coverage_radius / 2 + paper.margin)


def test_translation_invariance(fitted):
    robot, model = fitted
    plan = np.tile([0.3, -0.2], (4, 1))
    x = robot.state_from_pose(0.0, 0.0, 0.3)
    t1 = model.reach(Zonotope.box(x, X0_HW), plan)
    shift = np.array([5.0, -3.0, 0.0, 0.0])
    t2 = model.reach(Zonotope.box(x + shift, X0_HW), plan)
    for a, b in zip(t1.sets, t2.sets, strict=True):
        np.testing.assert_allclose(b.center - a.center, shift, atol=1e-12)
        np.testing.assert_array_equal(a.generators, b.generators)


def test_generator_count_bounded_and_coverage(fitted):
    robot, model = fitted
    R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.0), X0_HW)
    tube = model.reach(R0, np.tile([0.2, 0.0], (50, 1)))
    assert len(tube.sets) == 51
    assert max(Z.n_generators for Z in tube.sets) <= model.order * 4
    assert not tube.coverage.covered  # 50 steps: the heading set outgrows the data
    R0_mid = Zonotope.box(robot.state_from_pose(0.0, 0.0, np.pi / 4), X0_HW)
    assert model.reach(R0_mid, np.tile([0.2, 0.0], (1, 1))).coverage.covered
    far = model.reach(R0, np.tile([2.0, 0.0], (3, 1)))  # speed outside the data
    assert not far.coverage.covered
    assert far.coverage.excess[far.coverage.names.index("u0")] > 1.0
    assert far.coverage.input_excess[0] > 1.4  # data speeds end at 0.5


def test_bad_input():
    robot = Unicycle()
    ds = collect_data(robot, 60, rng=0)
    W = Zonotope.box(*robot.noise_box)
    with pytest.raises(ValueError, match="W"):
        LipschitzReach.fit(ds, Zonotope.box([0.0], [1.0]))
    with pytest.raises(TypeError, match="dataset"):
        LipschitzReach.fit("data", W)
    with pytest.raises(ValueError, match="lipschitz"):
        LipschitzReach.fit(ds, W, lipschitz="nope")
    with pytest.raises(ValueError, match="invariant_dims"):
        LipschitzReach.fit(ds, W, invariant_dims=(7,))
    model = LipschitzReach.fit(ds, W, invariant_dims=(0, 1), sparse_data="allow")  # 60: speed
    R0 = Zonotope.box(robot.state_from_pose(0, 0, 0), X0_HW)
    with pytest.raises(ValueError, match="plan"):
        model.reach(R0, np.ones((3, 3)))
    with pytest.raises(ValueError, match="plan"):
        model.reach(R0, [[np.nan, 0.0]])
    with pytest.raises(ValueError, match="R0"):
        model.reach(Zonotope.box([0.0, 0.0], [1.0, 1.0]), np.ones((3, 2)))


def test_coverage_covered_is_the_array_rule_on_any_values() -> None:
    # The rule in NumPy, computed independently: no input outside its range, and every
    # step's radius (or, unmeasured, every excess) within the tolerance; NaN fails.
    from zonoreach.datadriven import TubeCoverage

    rng = np.random.default_rng(5)
    tol = 0.25
    values = np.array([0.0, 0.1, tol, np.nextafter(tol, 1.0), 0.9, np.nan, np.inf])
    checked = {True: 0, False: 0}
    for _ in range(400):
        N, d, m = rng.integers(0, 6), rng.integers(1, 4), rng.integers(0, 3)
        radius = rng.choice(values, N, p=[0.3, 0.3, 0.2, 0.05, 0.05, 0.05, 0.05])
        excess = rng.choice(values, d, p=[0.3, 0.3, 0.2, 0.05, 0.05, 0.05, 0.05])
        inputs = rng.choice([0.0, 0.0, 0.0, 1e-300, 0.5, np.nan], m)
        cov = TubeCoverage(excess, tol, ("z",) * d, radius=radius, input_excess=inputs)
        steps = radius if N else excess
        expected = not np.any(inputs > 0.0) and bool(np.all(steps <= tol))
        assert cov.covered is expected
        checked[expected] += 1
    assert min(checked.values()) > 50  # both answers were exercised

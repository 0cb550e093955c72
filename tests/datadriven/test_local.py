import numpy as np
import pytest

from zonoreach.adjust import SafetyFilter
from zonoreach.datadriven import Dataset, LipschitzReach, audit_tube
from zonoreach.experimental.local import ScheduledReach
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle, collect_data

from .robot_cases import robot_data

X0_HW = np.array([0.02, 0.02, 0.004, 0.004])


@pytest.fixture(scope="module", params=["unicycle", "bicycle"])
def fitted(request):
    robot, data, W = robot_data(request.param, 1200, rng=1)
    return robot, data, ScheduledReach.fit(data, W, invariant_dims=(0, 1))


def _random_plan(robot, rng, N, turn=1.0):
    return np.column_stack(
        [rng.uniform(0.0, 0.5, N), turn * rng.uniform(robot.input_lo[1], robot.input_hi[1], N)]
    )


@pytest.mark.parametrize("N", [3, 6, 10])
def test_covered_tubes_contain_every_rollout(fitted, N):
    robot, _, model = fitted
    rng = np.random.default_rng(100 + N)
    checked = 0
    for _ in range(4):
        x0 = robot.state_from_pose(*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi))
        R0 = Zonotope.box(x0, X0_HW)
        # Long plans that turn hard leave every window (reported, see below): turn less.
        plan = _random_plan(robot, rng, N, turn=1.0 if N < 10 else 0.3)
        tube = model.reach(R0, plan)
        if not tube.coverage.covered:
            continue
        checked += 1
        audit = audit_tube(
            robot, R0, plan, tube, n=1000, rng=rng, input_halfwidth=model.input_halfwidth
        )
        assert audit.sound, (audit.inside_fraction, audit.worst_violation)
    # The test must exercise covered tubes. Coverage fails closed (a step whose regressor
    # box lies farther than delta from the window's samples is uncovered) and the affine
    # windows' heading sets grow fast, so only the unicycle's short tubes are covered
    # reliably (the bicycle turns up to 0.12 rad per step, out of its windows' data).
    if N == 3 and isinstance(robot, Unicycle):
        assert checked >= 2


def test_window_gain_matches_kinematics():
    # Unicycle: x_+ = x + v dt cos(psi) (to first order), so in the window around psi_b the
    # fitted dx/dv is dt times the mean of cos over the window's headings.
    robot = Unicycle()
    data = collect_data(robot, 1200, rng=1)
    model = ScheduledReach.fit(data, Zonotope.box(*robot.noise_box), invariant_dims=(0, 1))
    psi = np.arctan2(data.X_minus[3], data.X_minus[2])
    for b, w in enumerate(model.windows):
        assert w is not None
        near = np.abs(np.angle(np.exp(1j * (psi - model.angles[b])))) <= model.window_halfwidth
        expected = robot.dt * np.cos(psi[near]).mean(), robot.dt * np.sin(psi[near]).mean()
        np.testing.assert_allclose(w.model.M_u[:2, 0], expected, atol=0.01)
    glob = LipschitzReach.fit(data, Zonotope.box(*robot.noise_box), invariant_dims=(0, 1))
    assert np.abs(glob.model.M_u[:2, 0]).max() < 0.02  # the global fit has lost the speed


def test_plan_only_translates_the_sets(fitted):
    robot, _, model = fitted
    rng = np.random.default_rng(5)
    R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.7), X0_HW)
    p1, p2 = _random_plan(robot, rng, 6), _random_plan(robot, rng, 6)
    t1, t2 = model.reach(R0, p1), model.reach(R0, p2)
    assert t1.plan_invariant_generators and t2.plan_invariant_generators
    for Z1, Z2 in zip(t1.sets, t2.sets, strict=True):
        np.testing.assert_array_equal(Z1.generators, Z2.generators)
    # The centres are affine in the plan: finite differences reproduce the Jacobians.
    h = 1e-6
    for step, inp in [(0, 0), (2, 1), (5, 0)]:
        q = p1.copy()
        q[step, inp] += h
        fd = (model.reach(R0, q).centers - t1.centers) / h
        np.testing.assert_allclose(fd, t1.jacobians[:, step, :, inp], atol=1e-6)


def test_window_selection_wraps_around(fitted):
    robot, _, model = fitted
    for psi in (-np.pi + 0.01, np.pi - 0.01, 0.0, 1.0, -2.0):
        b = model.window_index(robot.state_from_pose(0.0, 0.0, psi))
        gap = np.abs(np.angle(np.exp(1j * (model.angles - psi))))
        assert gap[b] == pytest.approx(gap.min())
        assert gap[b] <= np.pi / len(model.windows) + 1e-12


def test_sharp_turn_reports_coverage_honestly(fitted):
    robot, _, model = fitted
    R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.0), X0_HW)
    plan = np.tile([0.3, robot.input_hi[1]], (40, 1))  # turns far out of any window
    tube = model.reach(R0, plan)
    assert not tube.coverage.covered
    assert tube.coverage.max_excess > tube.coverage.tolerance


def test_filter_adjusts_with_the_scheduled_model(fitted):
    robot, _, model = fitted
    f = SafetyFilter(
        model,
        robot.input_lo,
        robot.input_hi,
        first_step_hi=[0.1, robot.input_hi[1]],
        x0_halfwidth=SafetyFilter.PAPER_X0_HALFWIDTH,
    )
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    f.reset(x0)
    wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    res = f.step(x0, np.tile([0.5, 0.0], (8, 1)), wall)
    assert res.status in ("adjusted", "backup")
    if res.status == "adjusted":
        assert res.report.safe and res.report.verify()
    assert np.all(res.u >= robot.input_lo - 1e-12) and np.all(res.u <= robot.input_hi + 1e-12)


def test_unit_dims_clip_the_box_excess_but_coverage_measures_the_distance(
    unicycle_case, unicycle_lipschitz
):
    # A heading box poking past cos = 1 holds no true state there: its box-hull excess is
    # clipped with unit_dims. Coverage itself is the local covering radius of the whole
    # box, which lies 0.6 from the samples: uncovered either way (fail-closed).
    robot, data, W = unicycle_case
    plain = unicycle_lipschitz
    unit = LipschitzReach.fit(data, W, invariant_dims=(0, 1), unit_dims=(2, 3))
    wide = [Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.0), [0.0, 0.0, 0.6, 0.01])] * 2
    plan = np.array([[0.2, 0.0]])
    assert plain.coverage(wide, plan).excess[0] > 0.5
    assert unit.coverage(wide, plan).excess[0] == 0.0
    for model in (plain, unit):
        cov = model.coverage(wide, plan)
        assert not cov.covered and cov.max_radius > 0.5
    with pytest.raises(ValueError, match="unit_dims"):
        LipschitzReach.fit(data, W, invariant_dims=(0, 1), unit_dims=(0, 2))


def test_bad_input():
    robot = Unicycle()
    data = collect_data(robot, 300, rng=0)
    W = Zonotope.box(*robot.noise_box)
    with pytest.raises(TypeError, match="dataset"):
        ScheduledReach.fit("data", W)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unit_dims"):
        ScheduledReach.fit(data, W, unit_dims=(2,))
    with pytest.raises(ValueError, match="unit_dims"):
        ScheduledReach.fit(data, W, unit_dims=(0, 3), invariant_dims=(0, 1))
    with pytest.raises(ValueError, match="window_halfwidth"):
        ScheduledReach.fit(data, W, window_halfwidth=0.0)
    with pytest.raises(TypeError, match="window_halfwidth"):
        ScheduledReach.fit(data, W, window_halfwidth="wide")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_windows"):
        ScheduledReach.fit(data, W, n_windows=0)
    tiny = Dataset(data.X_minus[:, :10], data.X_plus[:, :10], data.U_minus[:, :10])
    with pytest.raises(ValueError, match="no heading window"):
        ScheduledReach.fit(tiny, W)
    model = ScheduledReach.fit(data, W, n_windows=8, invariant_dims=(0, 1))
    with pytest.raises(TypeError, match="R0"):
        model.reach("R0", np.zeros((2, 2)))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="R0"):
        model.reach(Zonotope.box([0.0, 0.0], [0.1, 0.1]), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="plan"):
        model.reach(Zonotope.box(robot.state_from_pose(0, 0, 0), X0_HW), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="x must"):
        model.window_index([0.0, 0.0, np.nan, 0.0])
    assert "ScheduledReach(n=4, m=2" in repr(model)

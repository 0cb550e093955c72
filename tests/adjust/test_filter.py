import numpy as np
import pytest

from zonoreach.adjust import SafetyFilter, check_tube
from zonoreach.adjust.adjustment import PlanProblem
from zonoreach.adjust.collision import PairEvaluator
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle

from .cases import Integrator, lp_values, random_scenes


def make_filter(model, **kw):
    kw.setdefault("x0_halfwidth", 0.01)
    kw.setdefault("time_budget", 60.0)  # iteration budgets only: no dependence on the machine
    return SafetyFilter(model, [-0.5, -0.5], [0.5, 0.5], n_brake=2, **kw)


OBSTACLES = [Zonotope.box([0.6, 0.0], [0.1, 0.3]), Zonotope.box([0.0, 0.7], [0.4, 0.1])]


def lp_loss(model, R0, plan, obstacles, margin):
    """Independent loss: the hinge ``max(0, 1 + margin - v*)`` summed over `lp_values`."""
    return float(np.maximum(0.0, 1 + margin - lp_values(model, R0, plan, obstacles)).sum())


def test_chain_rule_gradient_matches_finite_differences(integrator_model):
    model = integrator_model
    checked = 0
    for rng, R0, obs in random_scenes(1, 100):
        plan = rng.uniform(-0.5, 0.5, size=(4, 2))
        tube = model.reach(R0, plan)
        ev = PairEvaluator([S.generators for S in tube.sets[1:]], obs)
        prob = PlanProblem(
            C0=model.centers(R0.center, np.zeros_like(plan)),
            J=tube.jacobians,
            lo=np.full_like(plan, -0.5),
            hi=np.full_like(plan, 0.5),
            evaluator=ev,
            dims=(0, 1),
        )
        loss, grad, _ = prob.loss_and_grad(plan, 0.1)
        assert loss == pytest.approx(lp_loss(model, R0, plan, obs, 0.1), abs=1e-7)
        if loss == 0:
            continue
        h = 1e-6
        fd = np.zeros_like(plan)
        for idx in np.ndindex(plan.shape):
            e = np.zeros_like(plan)
            e[idx] = h
            fd[idx] = (
                lp_loss(model, R0, plan + e, obs, 0.1) - lp_loss(model, R0, plan - e, obs, 0.1)
            ) / (2 * h)
        fwd = np.zeros_like(plan)
        for idx in np.ndindex(plan.shape):
            e = np.zeros_like(plan)
            e[idx] = h
            fwd[idx] = (lp_loss(model, R0, plan + e, obs, 0.1) - loss) / h
        if np.max(np.abs(fwd - fd)) > 1e-4:  # a kink (tie or a pair at the margin): skip
            continue
        np.testing.assert_allclose(grad, fd, atol=1e-5)
        checked += 1
    assert checked >= 10


def test_safe_plan_is_verified_unchanged(integrator_model):
    f = make_filter(integrator_model)
    x = np.array([0.0, -0.5])
    plan = np.tile([-0.3, 0.0], (5, 1))
    r = f.step(x, plan, OBSTACLES)
    assert r.status == "verified"
    np.testing.assert_array_equal(r.u, plan[0])
    np.testing.assert_array_equal(r.plan[:5], plan)
    assert np.all(r.plan[5:] == 0.0) and r.plan.shape == (7, 2)
    assert r.report.safe and r.report.verify() and r.min_v > 1


def test_colliding_plan_is_adjusted_and_keeps_moving(integrator_model):
    f = make_filter(integrator_model)
    x = np.array([0.3, 0.0])
    plan = np.tile([0.5, 0.05], (5, 1))  # straight into the first box
    pre = check_tube(
        integrator_model.reach(f.initial_set(x), np.vstack([plan, np.zeros((2, 2))])), OBSTACLES
    )
    assert not pre.safe
    r = f.step(x, plan, OBSTACLES)
    assert r.status == "adjusted"
    assert r.report.safe and r.report.verify()
    assert np.linalg.norm(r.plan[:5].sum(axis=0)) > 0.5  # it still goes somewhere
    # Independent re-check with the LP everywhere.
    tube = integrator_model.reach(f.initial_set(x), r.plan)
    assert check_tube(tube, OBSTACLES, method="lp").safe


@pytest.mark.parametrize(
    "bad",
    [
        None,
        np.full((3, 2), np.nan),
        np.ones((3, 3)),
        np.ones(4),
        [[1.0, np.inf]],
        "LVel:[1]",
        np.zeros((0, 2)),
    ],
)
def test_malformed_plans_fall_back_without_raising(integrator_model, bad):
    f = make_filter(integrator_model)
    r = f.step(np.zeros(2), bad, OBSTACLES)
    assert r.status == "backup"
    assert r.reason
    np.testing.assert_array_equal(r.u, [0.0, 0.0])  # reset plan: all braking
    assert r.verified_step == -1


def test_state_and_obstacle_errors_are_clear(integrator_model):
    f = make_filter(integrator_model)
    with pytest.raises(ValueError, match="x"):
        f.step(np.zeros(3), None, OBSTACLES)
    with pytest.raises(TypeError, match="obstacles"):
        f.step(np.zeros(2), None, [np.eye(2)])
    with pytest.raises(ValueError, match="input_lo"):
        SafetyFilter(integrator_model, [0.0], [1.0, 1.0])
    with pytest.raises(TypeError, match="model"):
        SafetyFilter("model", [0.0, 0.0], [1.0, 1.0])


def run_closed_loop(model, robot_step, x0, obstacles, planner, steps, rng, **kw):
    f = make_filter(model, **kw) if "input_lo" not in kw else SafetyFilter(model, **kw)
    verified = {-1: (f.verified_plan.copy(), None, None)}
    x = x0
    records = []
    for t in range(steps):
        plan = planner(t, x, rng)
        r = f.step(x, plan, obstacles)
        if r.status in ("verified", "adjusted"):
            assert r.verified_step == t
            verified[t] = (r.plan.copy(), x.copy(), r.report)
        # The applied input belongs to a plan verified at this step or an earlier one.
        assert r.verified_step <= t and r.verified_step in verified
        plan_v, x_v, report = verified[r.verified_step]
        np.testing.assert_array_equal(r.plan, plan_v)
        if r.plan_index < len(plan_v):
            np.testing.assert_array_equal(r.u, plan_v[r.plan_index])
            # (the braking plan of `reset`, step -1, is applied from step 0)
            assert r.plan_index == t - max(r.verified_step, 0)
        else:
            np.testing.assert_array_equal(r.u, f.brake_input)
        if report is not None:
            assert report.safe
        records.append((r, x))
        x = robot_step(x, r.u, rng)
    return records, verified, f


def test_invariant_over_hundreds_of_random_and_adversarial_steps(integrator_model):
    model = integrator_model
    robot = Integrator()
    obstacles = [Zonotope.box([0.5, 0.0], [0.1, 0.4]), Zonotope.box([-0.4, 0.5], [0.2, 0.1])]

    def planner(t, x, rng):
        kind = t % 4
        if kind == 0:
            return rng.uniform(-0.5, 0.5, size=(5, 2))
        if kind == 1:  # adversarial: full speed at the nearest obstacle centre
            c = min((ob.center for ob in obstacles), key=lambda c: np.linalg.norm(c - x))
            d = (c - x) / max(np.linalg.norm(c - x), 1e-9)
            return np.tile(0.5 * d, (5, 1))
        if kind == 2:
            return None
        return np.full((5, 2), 2.0)  # out of bounds: clipped by the filter

    rng = np.random.default_rng(11)
    records, verified, f = run_closed_loop(
        model,
        lambda x, u, r: robot.step_many(x[None], u[None], r)[0],
        np.array([0.0, 0.0]),
        obstacles,
        planner,
        300,
        rng,
    )
    statuses = [r.status for r, _ in records]
    assert {"verified", "adjusted", "backup"} <= set(statuses)
    # Every verified plan, re-checked from its recorded state with LPs only.
    for s, (plan, x_s, _) in verified.items():
        if s < 0:
            continue
        tube = model.reach(f.initial_set(x_s), plan)
        assert check_tube(tube, obstacles, method="lp").safe
    # The true robot (a point here) never enters an obstacle.
    for _, x in records:
        for ob in obstacles:
            assert not ob.contains(x, tol=0.0)


def test_invariant_with_the_unicycle(unicycle_lipschitz):
    robot = Unicycle()
    obstacles = [Zonotope.box([1.0, 0.0], [0.15, 0.15]), Zonotope.box([0.3, 0.8], [0.2, 0.1])]

    def planner(t, x, rng):
        if t % 3 == 0:
            return np.column_stack([np.full(3, 0.5), rng.uniform(-0.5, 0.5, 3)])
        if t % 3 == 1:
            return np.tile([0.5, 0.0], (3, 1))
        return np.array([[0.5, 9.0]] * 3)

    rng = np.random.default_rng(2)
    records, verified, _ = run_closed_loop(
        unicycle_lipschitz,
        lambda x, u, r: robot.step(x, np.clip(u, robot.input_lo, robot.input_hi), r),
        robot.state_from_pose(0.0, 0.0, 0.0),
        obstacles,
        planner,
        120,
        rng,
        input_lo=robot.input_lo,
        input_hi=robot.input_hi,
        x0_halfwidth=[0.01, 0.01, 0.002, 0.002],
        n_brake=1,
    )
    assert any(r.status == "verified" for r, _ in records)
    # omega = 9 is clipped into the box: never "verified", and the amount is reported.
    for t, (r, _) in enumerate(records):
        if t % 3 == 2 and r.status != "backup":
            assert r.status == "adjusted" and r.clipped > 1.0
    for _, x in records:
        for ob in obstacles:
            assert not ob.contains(x[:2], tol=0.0)


def test_lookahead_one_checks_only_the_next_set(integrator_model):
    f = SafetyFilter(
        integrator_model, [-0.5, -0.5], [0.5, 0.5], n_brake=0, lookahead=1, x0_halfwidth=0.01
    )
    x = np.array([0.3, 0.0])
    r = f.step(x, np.tile([0.5, 0.0], (5, 1)), OBSTACLES)
    assert r.report.v.shape[0] == 1
    assert r.plan.shape[0] == 1


#: The filter settings of the glancing-box case (`_glancing_box`).
_GLANCING_FILTER = dict(
    first_step_hi=[0.1, 0.5], x0_halfwidth=[0.01, 0.01, 0.002, 0.002], time_budget=60.0
)


def _glancing_box():
    """Return ``(robot, model, x0, obstacles)``: a unicycle heading at a box that lies
    0.25 m ahead and 5 cm to the side, with the sim's lifted model. (ScheduledReach, used
    here before, covers almost no tube since its error terms are checked on held-out
    data, issue 12.)"""
    from zonoreach.sim import make_model

    robot = Unicycle()
    model = make_model(robot, "lifted")
    psi, dist, lat = -0.978, 0.25, 0.05
    x0 = robot.state_from_pose(0.0, 0.0, psi)
    ahead, left = np.array([np.cos(psi), np.sin(psi)]), np.array([-np.sin(psi), np.cos(psi)])
    return robot, model, x0, [Zonotope.box(dist * ahead + lat * left, [0.0975, 0.061])]


def test_restarts_recover_when_the_gradient_saturates():
    # The glancing box: from the proposed full-speed plan the adjustment finds no plan that
    # passes the exact re-check; the restart from a slower blend does. With restarts
    # (and the plan's prefixes, another way out) disabled the filter must back up instead.
    robot, model, x0, obstacles = _glancing_box()
    plan = np.tile([0.5, 0.0], (10, 1))
    bare = SafetyFilter(
        model, robot.input_lo, robot.input_hi, restarts=(), prefixes=False, **_GLANCING_FILTER
    )
    assert bare.step(x0, plan, obstacles).status == "backup"
    f = SafetyFilter(model, robot.input_lo, robot.input_hi, **_GLANCING_FILTER)
    res = f.step(x0, plan, obstacles)
    assert res.status == "adjusted"
    # Independent re-check of the accepted plan's own tube by the LP.
    tube = model.reach(f.initial_set(x0), res.plan)
    report = check_tube(tube, obstacles, method="lp")
    assert report.safe and report.verify()
    with pytest.raises(ValueError, match="restarts"):
        SafetyFilter(model, robot.input_lo, robot.input_hi, restarts=(0.0,))
    with pytest.raises(TypeError, match="restarts"):
        SafetyFilter(model, robot.input_lo, robot.input_hi, restarts=("a",))
    with pytest.raises(TypeError, match="prefixes"):
        SafetyFilter(model, robot.input_lo, robot.input_hi, prefixes="yes")


def test_a_model_refusal_is_a_backup_not_an_exception(unicycle_case):
    # LocalReach refuses plans where it has too little data (ValueError); the filter must
    # fall back on the verified plan and say why, as for a failed planner.
    from zonoreach.experimental.local import LocalReach

    robot, data, W = unicycle_case
    model = LocalReach.fit(data, W)
    f = SafetyFilter(model, robot.input_lo, robot.input_hi, x0_halfwidth=0.01)
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    braking = np.zeros((5, 2))  # v = 0 lies on the edge of the data: always refused
    with pytest.raises(ValueError):
        model.reach(f.initial_set(x0), braking)
    res = f.step(x0, braking, [Zonotope.box([3.0, 3.0], [0.1, 0.1])])
    assert res.status == "backup"
    assert "refused" in res.reason
    assert np.array_equal(res.u, f.brake_input)  # the reset plan: all braking


# ---------------------------------------------------------------- issue 13: bad input
def test_inputs_are_copied_and_frozen(integrator_model):
    lo, hi, brake = np.array([-0.5, -0.5]), np.array([0.5, 0.5]), np.array([0.0, 0.0])
    f = SafetyFilter(integrator_model, lo, hi, brake_input=brake, x0_halfwidth=0.01)
    hi[:] = 5.0
    brake[:] = 0.5
    far = [Zonotope.box([5.0, 5.0], [0.1, 0.1])]
    r = f.step(np.zeros(2), [[5.0, 5.0]] * 7, far)
    np.testing.assert_array_equal(r.u, [0.5, 0.5])
    assert r.status == "adjusted"  # clipped, never "verified"
    np.testing.assert_array_equal(f.brake_input, [0.0, 0.0])
    for arr in (f.input_lo, f.input_hi, f.brake_input, f.x0_halfwidth, f.first_step_hi):
        with pytest.raises(ValueError):
            arr[0] = 9.0
    # Result arrays are read-only or copies: they never change the filter's state.
    with pytest.raises(ValueError):
        r.plan[1:] = 0.5
    with pytest.raises(ValueError):
        f.verified_plan[0] = 0.5
    r.u[:] = 9.0
    backup = f.step(np.zeros(2), None, far)
    np.testing.assert_array_equal(backup.u, [0.5, 0.5])  # the plan's next row, untouched


def test_bad_arguments_raise_naming_them(integrator_model, unicycle_lipschitz):
    m = integrator_model
    with pytest.raises(ValueError, match="distinct"):
        SafetyFilter(m, [-0.5, -0.5], [0.5, 0.5], x0_halfwidth=0.01, dims=(0, 0))
    with pytest.raises(ValueError, match="dims"):
        SafetyFilter(m, [-0.5, -0.5], [0.5, 0.5], x0_halfwidth=0.01, dims=(0, 5))
    with pytest.raises(ValueError, match="brake_input"):
        SafetyFilter(m, [-0.5, -0.5], [0.5, 0.5], x0_halfwidth=0.01, brake_input=[5.0, 0.0])
    with pytest.raises(ValueError, match="x0_halfwidth"):
        SafetyFilter(m, [-0.5, -0.5], [0.5, 0.5], x0_halfwidth=[0.01, 0.01, 0.01])
    # A 2-state model never silently gets the paper's 4-D default.
    with pytest.raises(ValueError, match="x0_halfwidth is required"):
        SafetyFilter(m, [-0.5, -0.5], [0.5, 0.5])
    with pytest.raises(ValueError, match="x0_halfwidth"):
        SafetyFilter(unicycle_lipschitz, [0.0, -0.5], [0.5, 0.5], x0_halfwidth=[0.1, 0.1])
    # Nor a 4-state one: the paper's half-widths come only with the paper's preset.
    with pytest.raises(ValueError, match="x0_halfwidth is required"):
        SafetyFilter(unicycle_lipschitz, [0.0, -0.5], [0.5, 0.5])
    f = SafetyFilter.paper(unicycle_lipschitz)
    np.testing.assert_array_equal(f.x0_halfwidth, SafetyFilter.PAPER_X0_HALFWIDTH)
    np.testing.assert_array_equal(
        SafetyFilter(m, [-0.5, -0.5], [0.5, 0.5], x0_halfwidth=0.02).x0_halfwidth, [0.02, 0.02]
    )


def test_a_robot_already_in_collision_is_unsafe_never_verified(integrator_model):
    f = make_filter(integrator_model)
    tiny = [Zonotope.box([0.0, 0.0], [0.02, 0.02])]  # the robot sits inside it
    r = f.step(np.zeros(2), [[0.5, 0.0]] * 10, tiny)
    assert r.status == "unsafe" and "R_0" in r.reason
    # The documented choice: a plan whose sets R_1.. are proven clear may still be applied
    # (the way out); it is LP-checked here. Otherwise the backup input is applied.
    if r.verified_step == 0:
        tube = integrator_model.reach(f.initial_set(np.zeros(2)), r.plan)
        assert check_tube(tube, tiny, method="lp").safe
        np.testing.assert_array_equal(r.u, r.plan[0])
    else:
        np.testing.assert_array_equal(r.u, f.brake_input)
    # Too close (R_0 overlaps the obstacle, the centre is outside it): also "unsafe".
    near = [Zonotope.box([0.03, 0.0], [0.025, 0.3])]
    assert f.step(np.zeros(2), [[-0.5, 0.0]] * 3, near).status == "unsafe"
    # Clear of it: back to normal.
    assert f.step(np.array([-0.2, 0.0]), [[-0.5, 0.0]] * 3, near).status == "verified"


def test_far_obstacles_cost_little_and_are_proven_apart(integrator_model):
    # 1000 obstacles, one of them in the way: the step checks only those whose box hull
    # can meet the tube; the others are reported as "box" pairs that verify().
    rng = np.random.default_rng(0)
    centers = rng.uniform(-20.0, 20.0, (1000, 2))
    centers = centers[np.linalg.norm(centers, axis=1) > 3.0]
    obs = [Zonotope.box(c, [0.05, 0.05]) for c in centers] + [Zonotope.box([0.3, 0.0], [0.05, 0.3])]
    f = make_filter(integrator_model)
    r = f.step(np.zeros(2), [[0.5, 0.0]] * 10, obs)
    assert r.status == "adjusted" and r.report.safe and r.report.verify()
    assert r.report.v.shape == (12, len(obs))
    assert np.all(r.report.method[:, :-1] == "box")
    # The same answer as checking every obstacle (independent of the pre-filter).
    tube = integrator_model.reach(f.initial_set(np.zeros(2)), r.plan)
    assert check_tube(tube, obs).safe
    assert r.timings["check"] < 0.5 and r.timings["recheck"] < 0.5


def test_time_budget_bounds_the_adjustment(integrator_model):
    # time_budget = 0: the adjustment may not start a second stage (no pull-back, no
    # restart), whatever max_iter allows; the plan checks still run in full.
    wall = [Zonotope.box([0.3, 0.0], [0.05, 0.4])]
    f = make_filter(integrator_model, time_budget=0.0, max_iter=1000)
    r = f.step(np.zeros(2), [[0.5, 0.0]] * 10, wall)
    assert r.iterations <= 3
    g = make_filter(integrator_model, max_iter=1000)
    assert g.step(np.zeros(2), [[0.5, 0.0]] * 10, wall).iterations >= r.iterations


def test_backup_describes_the_plan_applied_and_keeps_the_rejected_apart():
    # The restart case above, without restarts: the planner's plan is rejected. The result
    # must describe what is applied (the verified plan of the step before, its tube and
    # certificates), and the rejected plan's tube and report sit under their own names.
    robot, model, x0, obstacles = _glancing_box()
    f = SafetyFilter(model, robot.input_lo, robot.input_hi, restarts=(), **_GLANCING_FILTER)
    slow = np.tile([0.02, 0.0], (3, 1))
    ok = f.step(x0, slow, obstacles)
    assert ok.status in ("verified", "adjusted") and ok.report.safe
    r = f.step(x0, np.tile([0.5, 0.0], (10, 1)), obstacles)
    assert r.status == "backup"
    assert r.verified_step == ok.verified_step and r.plan is ok.plan and r.plan_index == 1
    np.testing.assert_array_equal(r.u, ok.plan[1])
    # tube/report/min_v/coverage: the applied plan's, proven when it was accepted.
    assert r.tube is ok.tube and r.report is ok.report
    np.testing.assert_array_equal(r.tube.plan, r.plan)
    assert r.report.safe and r.report.verify() and r.min_v == ok.min_v > 1
    assert r.coverage is ok.tube.coverage
    # The rejected plan: its own tube (of its own plan, from this state), not proven safe.
    assert r.rejected_tube is not None and r.rejected_tube is not r.tube
    assert r.rejected_tube.plan.shape[0] == 11 and not r.rejected_min_v > 1
    assert r.rejected_report is None or not r.rejected_report.safe
    # After reset the applied plan is the braking plan, which no tube describes.
    f.reset(x0)
    r = f.step(x0, None, obstacles)
    assert r.status == "backup" and r.tube is None and r.report is None
    assert np.isnan(r.min_v) and r.rejected_tube is None


def test_checked_steps_are_shared_read_only_and_reports_keep_them(integrator_model):
    # One read-only index array per tube length (the filter's hot path reuses it); a report
    # must still own steps that nobody can change.
    f = make_filter(integrator_model)
    steps = f.config.check.checked_steps(7)
    assert steps is f.config.check.checked_steps(7) and not steps.flags.writeable
    assert np.array_equal(steps, np.arange(1, 8)) and steps.dtype == np.intp
    wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    r = f.step(np.zeros(2), np.tile([1.0, 0.0], (5, 1)), wall)
    assert r.status == "adjusted" and r.report.safe
    assert not r.report.steps.flags.writeable
    assert np.array_equal(r.report.steps, np.arange(1, r.plan.shape[0] + 1))
    with pytest.raises(ValueError):
        r.report.steps[0] = 0

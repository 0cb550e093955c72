"""The filter must steer, not only brake, with the default (lifted) model (issue 6)."""

import numpy as np
import pytest

from zonoreach.adjust import SafetyFilter, check_tube
from zonoreach.datadriven import LiftedReach
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle, collect_data

X0_HW = [0.01, 0.01, 0.002, 0.002]


@pytest.fixture(scope="module")
def model():
    robot = Unicycle()
    data = collect_data(robot, 600, rng=0)
    return LiftedReach.fit(data, Zonotope.box(*robot.noise_box), invariant_dims=(0, 1))


def _filter(model, **kw):
    robot = Unicycle()
    return SafetyFilter(
        model,
        robot.input_lo,
        robot.input_hi,
        first_step_hi=[0.1, 0.5],
        x0_halfwidth=X0_HW,
        time_budget=60.0,  # iteration budgets only: no dependence on the machine
        **kw,
    )


@pytest.mark.parametrize("heading", np.linspace(-np.pi, np.pi, 8, endpoint=False))
def test_box_ahead_is_avoided_by_an_adjusted_plan_that_keeps_moving(model, heading):
    robot = Unicycle()
    f = _filter(model)
    x0 = robot.state_from_pose(0.0, 0.0, heading)
    ahead = np.array([np.cos(heading), np.sin(heading)])
    box = Zonotope.box(0.42 * ahead, [0.06, 0.06])
    plan = np.tile([0.5, 0.0], (10, 1))
    straight = np.vstack([plan, np.zeros((1, 2))])
    straight[0, 0] = 0.1
    assert not check_tube(model.reach(f.initial_set(x0), straight), [box]).safe
    result = f.step(x0, plan, [box])
    assert result.status == "adjusted", result.reason
    assert result.plan[1:10, 0].max() > 0.2  # still driving, not only braking
    # Independent re-check: a fresh tube of the kept plan and LPs for every pair.
    tube = model.reach(f.initial_set(x0), result.plan)
    report = check_tube(tube, [box], method="lp")
    assert report.safe and report.verify()
    # And the true robot, rolled out under the plan with noise, never touches the box.
    rng = np.random.default_rng(0)
    for _ in range(20):
        X = robot.rollout(x0, result.plan, rng)
        assert not np.any(box.contains(X[:, :2], tol=0.0))


def _turning_case(model, horizon, frac, dy, width):
    """A plan turning at 0.3 rad/s and a box ``frac`` along its planned centres, ``dy``
    to the left of them (`benchmarks.search_grid`'s layout)."""
    f = _filter(model)
    x0 = Unicycle().state_from_pose(0.0, 0.0, 0.0)
    plan = np.tile([0.5, 0.3], (horizon, 1))
    plan[0, 0] = 0.1
    c = model.reach(f.initial_set(x0), np.vstack([plan, np.zeros((1, 2))])).centers[:, :2]
    k = 1 + round(frac * horizon)
    ahead = (c[k + 1] - c[k - 1]) / np.linalg.norm(c[k + 1] - c[k - 1])
    left = np.array([-ahead[1], ahead[0]])
    return f, x0, plan, [Zonotope.box(c[k] + 0.1 * ahead + dy * left, [width, width])]


def _spy_adjust(monkeypatch):
    """Record ``(start, p0, near)`` of every `Search.adjust` call."""
    from zonoreach.adjust import _search

    starts = []
    adjust = _search.Search.adjust

    def spy_adjust(self, ctx, start, p0, iterations, cap, target, **kw):
        starts.append((start, p0, kw.get("near", False)))
        return adjust(self, ctx, start, p0, iterations, cap, target, **kw)

    monkeypatch.setattr(_search.Search, "adjust", spy_adjust)
    return starts


def _verified(model, f, x0, result, boxes):
    """Assert that an independent tube of ``result.plan`` is covered and LP-verified."""
    tube = model.reach(f.initial_set(x0), result.plan)
    assert tube.coverage.covered
    report = check_tube(tube, boxes, method="lp")
    assert report.safe and report.verify()


def _offset_box_step(sim_model, monkeypatch, horizon, dy):
    """Return ``(f, x0, plan, boxes, result, judged, starts)`` of an adjusted step on a
    corridor case whose box ahead is moved ``dy`` sideways, judges and attempts spied."""
    f, x0, plan, boxes = _corridor_case(sim_model, horizon, 0.6, 0.1, 4)
    boxes[0] = Zonotope.box(boxes[0].center + [0.0, dy], [0.1, 0.1])
    judged, _ = _spy_judges(monkeypatch)
    starts = _spy_adjust(monkeypatch)
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    return f, x0, plan, boxes, result, judged, starts


def test_gradient_starts_at_the_qp_plan_that_its_own_tube_rejected(sim_model, monkeypatch):
    """A plan-dependent tube: the QP's plan, judged by its own (covered) tube, falls just
    short; the projected gradient then starts from that plan and its tube (not again from
    the planner's), and what it returns is verified independently (30 steps)."""
    f, x0, plan, boxes, result, judged, starts = _offset_box_step(sim_model, monkeypatch, 30, 0.1)
    qp = judged[0]
    assert not qp.safe and qp.iterations == 1  # the QP's plan, rejected by its own tube
    assert qp.tube.coverage.covered
    start, p0, near = starts[0]
    assert start is qp and np.array_equal(p0, qp.plan) and near
    _verified(sim_model, f, x0, result, boxes)


def test_a_qp_plan_rejected_outside_the_data_starts_no_gradient(sim_model, monkeypatch):
    """Table I's 5 x 50 layout: the QP's plan, judged by its own tube, is both rejected
    (``v* < 1``: the linearisation misjudged it) and outside the data. The planner's
    neighbourhood is not explored further: the first gradient attempt is the first
    restart, blended towards braking, which finds the plan that verifies (3 tubes after
    the planner's)."""
    f, x0, plan, boxes, result, judged, starts = _offset_box_step(sim_model, monkeypatch, 50, 0.05)
    qp = judged[0]
    assert qp.iterations == 1 and qp.min_v < 1 and not qp.tube.coverage.covered
    a = f.config.adjust.restarts[0]
    full = f._prepare(x0, plan).full
    start, p0, near = starts[0]
    assert start is not qp and not near
    np.testing.assert_allclose(p0, np.clip((1 - a) * full, *f.config.inputs.bounds(50)))
    assert all(s is not qp for s, _, _ in starts)
    assert len(judged) == 3
    _verified(sim_model, f, x0, result, boxes)
    # Without strict coverage the QP's plan is the gradient's start, as any near-safe one.
    loose = _filter(sim_model, strict_coverage=False)
    judged.clear()
    starts.clear()
    loose.step(x0, plan, boxes)
    assert starts[0][0] is judged[0] and judged[0].iterations == 1


def test_a_qp_plan_that_only_leaves_the_data_starts_the_gradient(sim_model, monkeypatch):
    """A turning 50-step plan: the QP's plan clears every pair (``v* > 1``, the
    linearisation was right) but its tube leaves the data. The first attempt starts
    there (``near``), and the step ends with a plan that verifies independently."""
    f, x0, plan, boxes = _turning_case(sim_model, 50, 0.5, 0.06, 0.08)
    judged, _ = _spy_judges(monkeypatch)
    starts = _spy_adjust(monkeypatch)
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    qp = judged[0]
    assert qp.iterations == 1 and qp.min_v > 1 and not qp.tube.coverage.covered
    start, p0, near = starts[0]
    assert start is qp and np.array_equal(p0, qp.plan) and near
    _verified(sim_model, f, x0, result, boxes)


def test_the_first_attempt_ends_at_its_first_plan_outside_the_data(sim_model, monkeypatch):
    """The first gradient attempt (from the planner's plan: ``near``) ends at its first
    judged plan whose tube leaves the data, and the restart towards braking comes next;
    a restart goes on past such plans. The result verifies independently."""
    f, x0, plan, boxes = _corridor_case(sim_model, 50, 0.3, 0.15, 4)
    judged, _ = _spy_judges(monkeypatch)
    starts = _spy_adjust(monkeypatch)
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    assert judged[0].iterations > 1  # no QP's plan judged: the attempt's pull-back
    assert starts[0][2] and not starts[1][2]  # the first attempt, then a restart
    assert not judged[0].tube.coverage.covered and not judged[0].safe
    np.testing.assert_array_equal(judged[1].plan, starts[1][1])  # the restart's start
    assert sum(not a.tube.coverage.covered for a in judged[2:]) >= 2
    _verified(sim_model, f, x0, result, boxes)


def test_the_first_step_loads_no_kernel(model):
    """`SafetyFilter` loads the kernels of a step at construction, for the argument types
    of the step's calls: a kernel loaded inside the first step would spend its time budget
    (the first step of a process backed up)."""
    from zonoreach.adjust import _kernels

    if not _kernels.available():
        pytest.skip("numba kernels unavailable (warned)")
    robot = Unicycle()
    f = _filter(model)
    names = ("problem_geometry_lazy", "problem_gauge_lazy", "problem_complete", "plan_values")
    names += ("gauge_report", "polyak_run", "qp_plan", "near_box", "plan_distance", "lowest")
    names += ("qp_plan_values",)
    before = {n: len(_kernels._JIT[n].signatures) for n in names}
    assert all(before.values())
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    plan = np.tile([0.5, 0.0], (10, 1))
    plan[0, 0] = 0.1
    result = f.step(x0, plan, [Zonotope.box([0.35, 0.02], [0.06, 0.06])])
    assert result.status == "adjusted", result.reason
    assert {n: len(_kernels._JIT[n].signatures) for n in names} == before


def test_problem_from_the_tube_buffer_equals_the_concatenated_one(model):
    """`Checker.problem` of a compiled lifted tube reads its generator buffer
    (`packed_generators`, no concatenation): the very problem of the same tube without
    it (`dataclasses.replace` drops the buffer: the concatenating route)."""
    import dataclasses

    from zonoreach.adjust import _kernels
    from zonoreach.datadriven.lifted import packed_generators

    if not _kernels.available():
        pytest.skip("numba kernels unavailable (warned)")
    robot = Unicycle()
    f = _filter(model)
    x0 = robot.state_from_pose(0.0, 0.0, 0.3)
    plan = np.vstack([np.tile([0.5, 0.1], (10, 1)), np.zeros((1, 2))])
    tube = model.reach(f.initial_set(x0), plan)
    plain = dataclasses.replace(tube)
    gflat, gcount, g_max = packed_generators(tube)
    assert packed_generators(plain) is None
    for k, S in enumerate(tube.sets[1:], start=1):  # the sets are views of the buffer
        assert np.shares_memory(S.generators, gflat) and S.generators.shape[1] == gcount[k]
        assert np.shares_memory(S.center, tube.centers) and np.array_equal(
            S.center, tube.centers[k]
        )
    assert g_max == max(S.generators.shape[1] for S in tube.sets[1:])
    near = tube.centers[6, :2] + [0.05, 0.0]  # on the way; and one far aside
    boxes = [Zonotope.box(near, [0.03, 0.03]), Zonotope.box(near + [0.0, 3.0], [0.1, 0.1])]
    table = f._checker.obstacles(tuple(boxes))
    lo, hi = f.config.inputs.bounds(10)
    sel = f.config.check.checked_steps(11)
    a = f._checker.problem(tube, plan, lo, hi, sel, table).problem
    b = f._checker.problem(plain, plan, lo, hi, sel, table).problem
    for x, y in ((a.C0, b.C0), (a._flat[0], b._flat[0]), (a._flat[1], b._flat[1])):
        np.testing.assert_array_equal(x, y)
    ga, gb = a.evaluator.gauge, b.evaluator.gauge
    assert ga is not None and gb is not None and a.obstacle_index.tolist() == [0]
    np.testing.assert_array_equal(ga._inv_den, gb._inv_den)
    np.testing.assert_array_equal(a.evaluator.skip, b.evaluator.skip)
    check = f._checker
    ra = check.report(check.problem(tube, plan, lo, hi, sel, table), tube, sel)
    rb = check.report(check.problem(plain, plan, lo, hi, sel, table), plain, sel)
    for name in ("v", "grad", "method", "disjoint"):
        np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name))
    assert ra.verify()
    for q in (plan, np.clip(plan + 0.05, lo, hi)):
        for x, y in zip(a.evaluate(q), b.evaluate(q), strict=True):
            np.testing.assert_array_equal(x, y)


def test_an_attempt_stops_when_a_round_does_not_raise_the_exact_value(monkeypatch):
    """A relinearisation round whose plan, judged by its own tube, has no higher ``v*``
    than the attempt's best ends the attempt: the iterations left go to the next start.
    Here every judged plan is made to score ``v* = 0.1`` (unsafe): each gradient attempt
    runs one round instead of up to ``max_relinearizations``."""
    import dataclasses

    from zonoreach.adjust import _search
    from zonoreach.sim import make_model

    robot = Unicycle()
    model = make_model(robot, "lifted", samples=600, seed=0)
    f = _filter(model)
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    plan = np.tile([0.5, 0.0], (10, 1))
    wall = [Zonotope.box([0.45, 0.0], [0.05, 0.5])]
    judge, adjust = _search.Search.judge, _search.Search.adjust
    rounds: list[list[float]] = []

    def low_judge(self, ctx, att, p, iterations):
        res = judge(self, ctx, att, p, iterations)
        if rounds:
            rounds[-1].append(res.min_v)
        return dataclasses.replace(res, safe=False, min_v=0.1)  # never better

    def spy_adjust(self, ctx, start, p0, iterations, cap, target, **kw):
        rounds.append([])
        return adjust(self, ctx, start, p0, iterations, cap, target, **kw)

    monkeypatch.setattr(_search.Search, "judge", low_judge)
    monkeypatch.setattr(_search.Search, "adjust", spy_adjust)
    f.step(x0, plan, wall)
    assert len(rounds) >= 2  # the restarts were reached
    # Each attempt: its start (if judged), at most one pull-back and one round's plan.
    assert all(len(r) <= 3 for r in rounds), rounds
    assert f.config.adjust.max_relinearizations > 1


@pytest.fixture(scope="module")
def sim_model():
    from zonoreach.sim import make_model

    return make_model(Unicycle(), "lifted", samples=600, seed=0)


def _corridor_case(model, horizon, frac, width, n_side):
    """Table I's layout: a straight plan, a box ``frac`` of the way ahead, boxes aside."""
    f = _filter(model)
    x0 = Unicycle().state_from_pose(0.0, 0.0, 0.0)
    plan = np.tile([0.5, 0.0], (horizon, 1))
    plan[0, 0] = 0.1
    tube = model.reach(f.initial_set(x0), np.vstack([plan, np.zeros((1, 2))]))
    east, north = np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0, 0.0])
    near, far = tube.sets[1].support(east), max(Z.support(east) for Z in tube.sets)
    side = max(Z.support(north) for Z in tube.sets) + 0.4
    boxes = [Zonotope.box([near + frac * (far - near) + 0.1, 0.0], [width, width])]
    boxes += [Zonotope.box([0.2 + 0.3 * i, (-1) ** i * side], [0.1, 0.1]) for i in range(n_side)]
    return f, x0, plan, boxes


def _spy_judges(monkeypatch):
    """Record every plan `Search.judge` judges, and which ones `_pull_gradient` judged."""
    from zonoreach.adjust import _search

    judged, pulls = [], []
    judge, pull = _search.Search.judge, _search.Search._pull_gradient

    def spy_judge(self, ctx, att, plan, iterations):
        res = judge(self, ctx, att, plan, iterations)
        judged.append(res)
        return res

    def spy_pull(self, ctx, att, target, iterations):
        res, its = pull(self, ctx, att, target, iterations)
        pulls.append((att, res))
        return res, its

    monkeypatch.setattr(_search.Search, "judge", spy_judge)
    monkeypatch.setattr(_search.Search, "_pull_gradient", spy_pull)
    return judged, pulls


def _spy_events(monkeypatch):
    """Record the search's events in order: ``("start", p0)`` of every attempt,
    ``("judge", attempt)`` and ``("pull", gradient's attempt, pulled-back attempt)``."""
    from zonoreach.adjust import _search

    events = []
    S = _search.Search
    judge, pull, adjust = S.judge, S._pull_gradient, S.adjust

    def spy_judge(self, ctx, att, plan, iterations):
        res = judge(self, ctx, att, plan, iterations)
        events.append(("judge", res))
        return res

    def spy_pull(self, ctx, att, target, iterations):
        res, its = pull(self, ctx, att, target, iterations)
        events.append(("pull", att, res))
        return res, its

    def spy_adjust(self, ctx, start, p0, iterations, cap, target, **kw):
        events.append(("start", p0))
        return adjust(self, ctx, start, p0, iterations, cap, target, **kw)

    monkeypatch.setattr(S, "judge", spy_judge)
    monkeypatch.setattr(S, "_pull_gradient", spy_pull)
    monkeypatch.setattr(S, "adjust", spy_adjust)
    return events


def test_a_round_whose_pull_back_falls_below_the_best_judges_no_second_tube(sim_model, monkeypatch):
    """A restart's round whose pulled-back plan its own tube rates no higher than the
    attempt's best plan ends the attempt with that one tube: the gradient's plan, next to
    it, is not judged as well, and the next restart (braking) comes next; the result is
    re-checked independently."""
    f, x0, plan, boxes = _corridor_case(sim_model, 50, 0.3, 0.15, 4)
    events = _spy_events(monkeypatch)
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    found = []
    best = -np.inf
    for i, e in enumerate(events):
        if e[0] == "start":
            best = -np.inf
        elif e[0] == "judge" and (i + 1 == len(events) or events[i + 1][0] != "pull"):
            best = max(best, e[1].min_v)  # an attempt's start or a round's plan
        elif e[0] == "pull" and e[2] is not None and not e[2].safe and e[2].min_v <= best:
            found.append((i, e[1], e[2]))
    assert found
    i, gradient, pulled = found[0]
    assert events[i + 1][0] == "start"  # the attempt ended there: the next restart
    judged = [e[1] for e in events if e[0] == "judge"]
    assert all(not np.array_equal(a.plan, gradient.plan) for a in judged)
    _verified(sim_model, f, x0, result, boxes)


def test_a_pulled_back_plan_above_the_best_starts_the_next_round(sim_model, monkeypatch):
    """A round's pulled-back plan that fails but rates above the attempt's best, with a
    covered tube, is where the next round starts (re-linearised at its own tube, already
    known): the round's gradient plan is not judged, and the next pull-back verifies
    (two tubes after the planner's)."""
    from zonoreach.adjust import _search

    f, x0, plan, boxes = _corridor_case(sim_model, 30, 0.6, 0.15, 4)
    events = _spy_events(monkeypatch)
    rounds = []
    polyak = _search.Search.polyak

    def spy_polyak(self, ctx, att, p0, iterations, cap):
        rounds.append((att, p0))
        return polyak(self, ctx, att, p0, iterations, cap)

    monkeypatch.setattr(_search.Search, "polyak", spy_polyak)
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    pulls = [e for e in events if e[0] == "pull"]
    judged = [e[1] for e in events if e[0] == "judge"]
    (_, gradient, pulled), (_, _, second) = pulls[:2]
    assert not pulled.safe and pulled.tube.coverage.covered
    assert rounds[1][0] is pulled and np.array_equal(rounds[1][1], pulled.plan)
    assert all(not np.array_equal(a.plan, gradient.plan) for a in judged)
    assert second.safe and judged == [pulled, second]
    assert np.array_equal(result.plan, second.plan)
    _verified(sim_model, f, x0, result, boxes)


def test_no_plan_is_judged_twice_in_a_step(sim_model, monkeypatch):
    """A gradient round that does not move its plan (here: from the braking restart,
    already safe) leaves a plan whose own tube judged it: it is not judged again. Every
    judged plan of the step is a different one, and what is applied verifies
    independently."""
    f, x0, plan, boxes = _corridor_case(sim_model, 50, 0.3, 0.15, 4)
    judged, _ = _spy_judges(monkeypatch)
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    assert len(judged) >= 6  # the restarts were reached
    plans = [a.plan.tobytes() for a in judged]
    assert len(set(plans)) == len(plans)
    tube = sim_model.reach(f.initial_set(x0), result.plan)
    report = check_tube(tube, boxes, method="lp")
    assert report.safe and report.verify()


def _restart_judges(events):
    """Return the judged attempts of the first restart (the second attempt) in ``events``."""
    starts = [i for i, e in enumerate(events) if e[0] == "start"]
    end = starts[2] if len(starts) > 2 else len(events)
    return [e[1] for e in events[starts[1] : end] if e[0] == "judge"]


def test_a_restart_ends_after_plans_in_a_row_outside_the_data(sim_model, monkeypatch):
    """A restart whose judged plans leave the data `OUTSIDE_IN_A_ROW` times in a row ends
    there, though its exact ``v*`` still rises (its rounds would go on): the braking
    restart comes next and finds the plan that verifies independently."""
    from zonoreach.adjust import _search

    f, x0, plan, boxes = _corridor_case(sim_model, 50, 0.3, 0.15, 0)
    events = _spy_events(monkeypatch)
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    restart = _restart_judges(events)
    n = _search.OUTSIDE_IN_A_ROW
    assert len(restart) > n and restart[0].tube.coverage.covered
    assert not any(a.tube.coverage.covered for a in restart[-n:])
    assert restart[-1].min_v > restart[-3].min_v  # the rounds still raised v*
    _verified(sim_model, f, x0, result, boxes)
    # Without the limit the same restart judges more plans.
    monkeypatch.setattr(_search, "OUTSIDE_IN_A_ROW", 99)
    events.clear()
    _filter(sim_model).step(x0, plan, boxes)
    assert len(_restart_judges(events)) > len(restart)


def test_a_plan_met_again_is_not_reached_again(sim_model, monkeypatch):
    """A turning 50-step plan whose search meets a plan again (here: the braking plan's
    pull-back, which no obstacle near its small tube holds back, is the planner's own
    plan): its judgement is the first one, with no second tube. Every tube of the step
    (the filter's included) is of a different plan; the result verifies independently."""
    from zonoreach.adjust import _search

    f, x0, plan, boxes = _turning_case(sim_model, 50, 0.7, 0.0, 0.15)
    judged, _ = _spy_judges(monkeypatch)
    reached = []
    reach = _search.Search.reach

    def spy_reach(self, R0, p):
        reached.append(p.tobytes())
        return reach(self, R0, p)

    monkeypatch.setattr(_search.Search, "reach", spy_reach)
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    plans = [a.plan.tobytes() for a in judged]
    assert len(set(plans + reached[:1])) < len(plans) + 1  # a plan met again
    assert len(set(reached)) == len(reached) == len(set(plans) | set(reached[:1]))
    _verified(sim_model, f, x0, result, boxes)


def test_a_kernel_tube_makes_its_sets_when_first_read(model):
    """A compiled lifted tube holds its sets as buffers until they are read: the filter's
    problem of it reads the buffers only; read, they are the NumPy reference's sets (to
    1e-12), views of the buffers, made once; pickling and `dataclasses.replace` keep
    them; `Checker.same_generators` knows its own tube without reading them."""
    import dataclasses
    import pickle

    from zonoreach.adjust import _kernels
    from zonoreach.datadriven.lifted import packed_generators

    if not _kernels.available():
        pytest.skip("numba kernels unavailable (warned)")
    robot = Unicycle()
    f = _filter(model)
    x0 = robot.state_from_pose(0.1, -0.2, 0.4)
    plan = np.vstack([np.tile([0.4, 0.3], (10, 1)), np.zeros((1, 2))])
    R0 = f.initial_set(x0)
    tube = model.reach(R0, plan)
    assert packed_generators(tube) is not None and "sets" not in vars(tube)
    table = f._checker.obstacles((Zonotope.box(tube.centers[5, :2], [0.05, 0.05]),))
    lo, hi = f.config.inputs.bounds(10)
    sel = f.config.check.checked_steps(11)
    checked = f._checker.problem(tube, plan, lo, hi, sel, table)
    assert "sets" not in vars(tube)  # the problem read the buffers only
    assert f._checker.same_generators(checked, tube, sel)
    assert "sets" not in vars(tube)
    ref = dataclasses.replace(model, backend="numpy").reach(R0, plan)
    sets = tube.sets
    assert tube.sets is sets and len(tube) == 12 and sets[0] is R0
    gflat = packed_generators(tube)[0]
    for S, T in zip(sets, ref.sets, strict=True):
        assert S.generators.shape == T.generators.shape
        np.testing.assert_allclose(S.center, T.center, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(S.generators, T.generators, rtol=1e-12, atol=1e-12)
    assert all(np.shares_memory(S.generators, gflat) for S in sets[1:])
    assert all(not S.generators.flags.writeable for S in sets[1:])
    # A fresh tube of the same plan: its read sets have the same generators; another
    # plan's do not.
    again = model.reach(R0, plan)
    assert f._checker.same_generators(checked, again, sel)
    other = model.reach(R0, np.clip(plan + 0.1, lo, hi))
    assert not f._checker.same_generators(checked, other, sel)
    # Unread sets survive pickling (made there from the buffers) and replace.
    fresh = model.reach(R0, plan)
    for copy in (pickle.loads(pickle.dumps(fresh)), dataclasses.replace(fresh)):
        assert isinstance(copy, type(tube)) and len(copy.sets) == 12
        for S, T in zip(copy.sets, sets, strict=True):
            np.testing.assert_array_equal(S.center, T.center)
            np.testing.assert_array_equal(S.generators, T.generators)
    assert packed_generators(dataclasses.replace(fresh)) is None
    with pytest.raises(AttributeError, match="no_such"):
        _ = tube.no_such  # type: ignore[attr-defined]


def test_the_search_goes_on_past_safe_plans_whose_tube_leaves_the_data(sim_model):
    """Under strict coverage a plan whose tube leaves the data is not safe to the search
    either: on a 50-step plan into a box, the first plan the search finds safe has a tube
    beyond the data (the filter used to reject it and brake); the search goes on to a
    plan whose tube stays covered, which an independent check verifies."""
    f, x0, plan, boxes = _corridor_case(sim_model, 50, 0.3, 0.15, 0)
    assert not check_tube(sim_model.reach(f.initial_set(x0), f._prepare(x0, plan).full), boxes).safe
    blind = _filter(sim_model, prefixes=False)
    blind._search.strict = False  # a search that stops at the first safe plan
    assert blind.step(x0, plan, boxes).status == "backup"

    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    assert result.tube.coverage.covered
    fresh = sim_model.reach(f.initial_set(x0), result.plan)
    assert fresh.coverage.covered
    report = check_tube(fresh, boxes, method="lp")
    assert report.safe and report.verify()


def _rest_case(model, n_steps):
    """A robot at rest facing a box that the tube of ``n_steps`` waiting steps reaches but
    the tube of two steps does not (every tube grows with the model error while it waits)."""
    f = _filter(model)
    x0 = Unicycle().state_from_pose(0.0, 0.0, 0.0)
    tube = model.reach(f.initial_set(x0), np.zeros((n_steps + 1, 2)))
    east = np.array([1.0, 0.0, 0.0, 0.0])
    near, far = tube.sets[2].support(east), tube.sets[-1].support(east)
    edge = 0.5 * (near + far)
    return f, x0, [Zonotope.box([edge + 0.05, 0.0], [0.05, 0.2])]


def test_a_robot_at_rest_that_no_full_plan_frees_gets_a_verified_prefix(sim_model):
    """Waiting eight steps next to the box is not provably safe (the tube grows into it),
    so neither the plan nor any adjustment of it verifies, and the backup would brake for
    ever; the filter then verifies a prefix of the plan (with its braking tail) instead:
    "adjusted", a shorter plan, checked over its whole tube and re-checked here by LPs."""
    f, x0, boxes = _rest_case(sim_model, 8)
    plan = np.zeros((8, 2))
    assert not check_tube(sim_model.reach(f.initial_set(x0), np.zeros((9, 2))), boxes).safe
    assert _filter(sim_model, prefixes=False).step(x0, plan, boxes).status == "backup"
    result = f.step(x0, plan, boxes)
    assert result.status == "adjusted", result.reason
    assert result.plan.shape[0] < 8 + f.n_brake  # a prefix
    fresh = sim_model.reach(f.initial_set(x0), result.plan)
    assert fresh.coverage.covered
    report = check_tube(fresh, boxes, method="lp")
    assert report.safe and report.verify()
    assert np.isfinite(result.intervention)


def test_no_prefix_is_tried_while_the_backup_still_moves(sim_model):
    """With a verified plan that still moves, a failing plan falls back to it (backup), as
    before: the prefixes are only for a robot the backup would stop."""
    f, x0, boxes = _rest_case(sim_model, 8)
    moving = np.tile([0.05, 0.5], (6, 1))  # turns on the spot, creeping
    first = f.step(x0, moving, [])
    assert first.status == "verified"
    result = f.step(x0, np.zeros((8, 2)), boxes)
    assert result.status == "backup"
    assert result.plan is first.plan


def test_the_prefixes_spend_the_budget_the_plans_adjustment_started(sim_model, monkeypatch):
    """One adjustment time budget per step: the prefixes of the rest case are tried with
    the budget start of the plan's own adjustment, not a fresh one."""
    from zonoreach.adjust.filter import SafetyFilter

    f, x0, boxes = _rest_case(sim_model, 8)
    calls = []
    try_plan = SafetyFilter._try_plan

    def spy(self, prep, table, timings):
        before = self._adjust_t0
        out = try_plan(self, prep, table, timings)
        calls.append((prep.full.shape[0], before, self._adjust_t0))
        return out

    monkeypatch.setattr(SafetyFilter, "_try_plan", spy)
    result = f.step(x0, np.zeros((8, 2)), boxes)
    assert result.status == "adjusted", result.reason
    (n_plan, t_plan, started), *prefixes = calls
    assert n_plan == 8 + f.n_brake and t_plan is None and started is not None
    assert prefixes and all(n < n_plan and t0 == started for n, t0, _ in prefixes)
    assert all(after == started for _, _, after in prefixes)

"""The filter step's fixed costs removed (issue 16) change none of its answers.

The step skips work whose result it already has: the sets of a compiled tube are made
only when a report is re-verified, obstacles that are the very objects of the last step
are not validated again, a plan inside its boxes is not clipped twice, and the distances
and the ``R_0`` pre-filter are compiled calls. Each shortcut is checked against the work
it skips.
"""

import dataclasses
import itertools

import numpy as np
import pytest

from zonoreach.adjust import FilterResult, SafetyFilter, _kernels, check_tube
from zonoreach.adjust.adjustment import _distance, _lowest
from zonoreach.adjust.collision import CERT_TOL, CollisionReport, TubeSets, TubeSide
from zonoreach.sets import ConZonotope, Zonotope
from zonoreach.sim import Unicycle

from .test_filter_lifted import _filter as _unicycle_filter  # the Table I filter

needs_numba = pytest.mark.skipif(not _kernels.available(), reason="numba unavailable (warned)")


@pytest.fixture(scope="module")
def lifted():
    from zonoreach.sim import make_model

    return make_model(Unicycle(), "lifted", samples=600, seed=0)


def _box_ahead():
    x0 = Unicycle().state_from_pose(0.0, 0.0, 0.0)
    plan = np.tile([0.5, 0.0], (10, 1))
    return x0, plan, [Zonotope.box([0.42, 0.0], [0.06, 0.06])]


def test_a_report_makes_the_tubes_sets_only_when_it_is_reverified(lifted):
    f = _unicycle_filter(lifted)
    x0, plan, obstacles = _box_ahead()
    r = f.step(x0, plan, obstacles)
    assert r.status == "adjusted", r.reason
    tube, report = r.tube, r.report
    if isinstance(report._sets, TubeSets):  # a compiled tube's report: sets not made yet
        assert "sets" not in tube.__dict__
        assert len(report._sets) == len(tube.centers)
        assert "sets" not in tube.__dict__
    # Built without the dataclass's ``__init__``: every field (``lam``, `DualRow` views of
    # one dual array, on first use), and ``disjoint`` as its property computes it.
    fields = {f.name for f in dataclasses.fields(CollisionReport)}
    assert fields - {"lam"} <= set(vars(report))
    if "lam" not in vars(report):
        lam, has, K = report._lam_rows
        rows = report.lam
        assert report.lam is rows and "lam" in vars(report)  # made once
        assert isinstance(rows, tuple) and len(rows) == K == report.v.shape[0]
        for k, row in enumerate(rows):
            for o in range(report.v.shape[1]):
                want_o = lam[k, o] if has[k, o] else None
                assert (row[o] is None) == (want_o is None)
                if want_o is not None:
                    np.testing.assert_array_equal(row[o], want_o)
    assert fields <= set(vars(report))
    want = (report.v > 1.0 + CERT_TOL) & report._proven
    assert np.array_equal(report.disjoint, want) and not report.disjoint.flags.writeable
    assert report.safe is bool(want.all()) and report.min_v == float(report.v.min())
    assert report.verify()  # reads the sets (made now), and proves every pair again
    assert all(report._sets[k] is tube.sets[k] for k in range(len(tube.centers)))
    # The same report as an independent check of the same tube, pair for pair.
    again = check_tube(tube, obstacles, steps=report.steps)
    np.testing.assert_allclose(report.v, again.v, rtol=1e-12)
    assert np.array_equal(report.disjoint, again.disjoint)


def test_every_result_has_every_field_of_the_dataclass(lifted):
    names = {f.name for f in dataclasses.fields(FilterResult)}
    f = _unicycle_filter(lifted)
    x0, plan, obstacles = _box_ahead()
    results = [
        f.step(x0, plan, obstacles),  # adjusted
        f.step(x0, None, obstacles),  # backup
        f.step(x0, [[0.1, 0.0], [0.2, 0.0]], []),  # verified, no obstacles
        f.step(x0, plan, [Zonotope.box(x0[:2], [0.05, 0.05])]),  # unsafe
    ]
    assert [r.status for r in results] == ["adjusted", "backup", "verified", "unsafe"]
    for r in results:
        assert set(vars(r)) == names
        assert dataclasses.replace(r, reason="x").reason == "x"  # a real dataclass
        with pytest.raises(dataclasses.FrozenInstanceError):
            r.status = "verified"  # type: ignore[misc]


def test_the_same_obstacles_are_not_validated_again_but_new_ones_are(integrator_model):
    f = SafetyFilter(integrator_model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2)
    wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    f.step([0.0, 0.0], [[0.2, 0.0]] * 3, wall)
    table = f._checker._table
    assert f._checker.last_table(wall) is table  # the very list
    assert f._checker.last_table(tuple(wall)) is table  # the very objects, another tuple
    assert f._checker.last_table([Zonotope.box([0.45, 0.0], [0.05, 0.3])]) is None  # equal
    assert f._checker.last_table(wall[0]) is None  # not a sequence: validated
    assert f._checker.last_table(wall + wall) is None
    # New objects are validated as before, even next to the old ones.
    with pytest.raises(ValueError, match=r"obstacles\[1\] must have dimension 2"):
        f.step([0.0, 0.0], [[0.2, 0.0]] * 3, [wall[0], Zonotope.box([0.0, 0.0, 0.0], [1, 1, 1])])
    with pytest.raises(TypeError):
        f.step([0.0, 0.0], [[0.2, 0.0]] * 3, [wall[0], "wall"])
    r = f.step([0.0, 0.0], [[0.2, 0.0]] * 3, wall)
    assert r.report.safe and f._checker._table is table


def test_the_state_and_plan_are_validated_as_before(integrator_model):
    f = SafetyFilter(integrator_model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2)
    wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    for bad in (np.array([np.nan, 0.0]), np.array([0.0, np.inf]), np.zeros(3), [0.0]):
        with pytest.raises(ValueError, match="x"):
            f.step(bad, [[0.2, 0.0]] * 3, wall)
    with pytest.raises(TypeError, match="x"):
        f.step(np.array([1, 0j]), [[0.2, 0.0]] * 3, wall)
    # A plan in any layout (a list, read-only, Fortran order, a strided view, ints) gives
    # the answer of its C-ordered float copy, and a later change to it changes nothing.
    base = np.array([[0.9, 0.3], [0.9, -0.2], [0.8, 0.0], [2.0, 0.0]])
    ro = base.copy()
    ro.setflags(write=False)
    strided = np.repeat(base, 2, axis=1)[:, ::2]
    forms = [base.tolist(), ro, np.asfortranarray(base), strided]
    want = SafetyFilter(
        integrator_model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2
    ).step(np.zeros(2), base.copy(), wall)
    for plan in forms:
        f.reset()
        r = f.step(np.zeros(2), plan, wall)
        assert (r.status, r.clipped, r.intervention) == (
            want.status,
            want.clipped,
            want.intervention,
        )
        assert np.array_equal(r.plan, want.plan)
    mine = base.copy()
    f.reset()
    r = f.step(np.zeros(2), mine, wall)
    mine[:] = 0.0
    assert np.array_equal(r.plan, want.plan) and r.clipped == want.clipped
    f.reset()
    ints = f.step(np.zeros(2), [[0, 0], [0, 0]], wall)
    assert ints.status == "verified" and ints.clipped == 0.0


@needs_numba
def test_compiled_distance_is_the_numpy_distance():
    rng = np.random.default_rng(5)
    for _ in range(300):
        N, m = int(rng.integers(1, 60)), int(rng.integers(1, 4))
        a = rng.normal(size=(N, m)) * rng.choice([1e-6, 1.0, 1e6])
        b = a + rng.normal(size=(N, m)) * rng.choice([0.0, 1e-9, 1.0])
        s = rng.uniform(0.1, 3.0, size=m)
        want = _distance(a, b, s)
        got = _kernels.plan_distance(a, b, s)
        assert got == pytest.approx(want, rel=1e-13, abs=0.0)
        assert _kernels.plan_distance(a, a, s) == 0.0
    # The closed form of one moved row: row 0 weighs N, the others 1 (sum 2 N - 1).
    a, b = np.zeros((4, 2)), np.zeros((4, 2))
    a[0, 0] = 1.0
    assert _kernels.plan_distance(a, b, np.ones(2)) == pytest.approx(np.sqrt(4 / (2 * 7)))
    a[0, 0], a[3, 1] = 0.0, 1.0
    assert _kernels.plan_distance(a, b, np.ones(2)) == pytest.approx(np.sqrt(1 / (2 * 7)))


@needs_numba
def test_compiled_r0_prefilter_is_the_box_test():
    rng = np.random.default_rng(8)
    for _ in range(300):
        O = int(rng.integers(0, 12))
        c, r = rng.normal(size=2), rng.uniform(0.0, 0.5, size=2)
        lo = rng.normal(size=(O, 2)) * 1.5
        hi = lo + rng.uniform(0.0, 1.0, size=(O, 2))
        if O and rng.random() < 0.5:  # touching boxes: an edge exactly on the other's
            lo[0, 0] = c[0] + r[0]
        apart = ((c - r)[None] > hi) | (lo > (c + r)[None])
        want = np.flatnonzero(~apart.any(axis=1))
        assert np.array_equal(_kernels.near_box(c, r, lo, hi), want)


def test_r0_contact_is_found_with_and_without_the_kernels(integrator_model, monkeypatch):
    f = SafetyFilter(integrator_model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2)
    touching = [Zonotope.box([3.0, 3.0], [0.1, 0.1]), Zonotope.box([0.1, 0.0], [0.1, 0.1])]
    plans = [[0.0, 0.5]] * 2
    reasons = []
    for available in (True, False):
        if not available:
            monkeypatch.setattr(_kernels, "available", lambda: False)
        f.reset()
        r = f.step([0.0, 0.0], plans, touching)
        reasons.append(r.reason)
        assert r.status == "unsafe" and "R_0 meets obstacle 1" in r.reason
        f.reset()
        far = [touching[0], ConZonotope.from_polygon([[2, 2], [2.5, 2], [2.5, 2.5]])]
        assert f.step([0.0, 0.0], plans, far).status == "verified"
    assert reasons[0] == reasons[1]


def test_report_rows_are_the_sets_of_a_lazy_sequence(integrator_model):
    tube = integrator_model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), [[1.0, 0.0]] * 5)
    lazy = TubeSets(tube)
    assert len(lazy) == 6 and lazy[2] is tube.sets[2] and lazy[-1] is tube.sets[-1]
    assert list(lazy) == list(tube.sets)
    report = check_tube(tube, [Zonotope.box([0.45, 0.0], [0.05, 0.3])])
    again = CollisionReport(**{**{f.name: getattr(report, f.name)
                                  for f in dataclasses.fields(report)}, "_sets": lazy})  # fmt: skip
    assert again.verify() == report.verify()


@needs_numba
def test_a_side_in_the_geometry_buffer_is_the_buffers_views():
    """`TubeSide._from_buffer` makes each view on first use from its own offsets: the
    arrays `geometry_views` makes, and `problem_gauge` (reading them in place) gives the
    very table of `gauge_build` given them."""
    from zonoreach.adjust._checker import ObstacleTable
    from zonoreach.adjust.collision import ObstacleSide

    rng = np.random.default_rng(31)
    for _ in range(30):
        R, n, m = int(rng.integers(2, 7)), 3, 2
        N = K = R - 1  # every set but R_0 checked
        counts = rng.integers(0, 7, size=K)
        counts[0] = max(counts[0], 1)
        G = rng.normal(size=(n, int(counts.sum())))
        G[:, rng.random(G.shape[1]) < 0.2] = 0.0  # zero columns, as a lifted tube's
        sel = np.arange(1, K + 1)
        centers, J = rng.normal(size=(R, n)), rng.normal(size=(R, N, n, m))
        plan = rng.normal(size=(N, m))
        lo, hi = plan - 0.2, plan + 0.2
        table = ObstacleTable(
            tuple(Zonotope(rng.normal(size=2), rng.normal(size=(2, int(rng.integers(1, 4)))))
                  for _ in range(3))
        )  # fmt: skip
        buf, near = _kernels.problem_geometry(
            centers, J, G, counts, sel, plan.ravel(), lo.ravel(), hi.ravel(), 0, 2,
            table.lo, table.hi, False,
        )  # fmt: skip
        P0 = int(counts.max())
        dims = (R, n, N * m, K, P0)
        flat, centres, boxes, planes, NR, dRR = _kernels.geometry_views(buf, *dims)
        side = TubeSide._from_buffer(buf, dims, NR)
        for name, want in (("dRR", dRR), ("GR", planes[1]), ("G0", planes[0]),
                           ("radii", boxes[2]), ("dER", boxes[2])):  # fmt: skip
            got = getattr(side, name)
            assert got.base is buf or got.base is buf.base
            np.testing.assert_array_equal(got, want)
        assert side.K == K
        ob = ObstacleSide(table._centers, table._gens)
        at = plan + rng.uniform(-0.2, 0.2, size=plan.shape)  # a plan of the boxes
        fused = _kernels.problem_gauge(
            buf, *dims, ob.NO, ob.GO0, ob.dOO, ob.dEO, table.lo, table.hi, at, ob.centers
        )
        parts = _kernels.gauge_build(NR, dRR, planes[0], boxes[2], ob.NO, ob.GO0, ob.dOO,
                                     ob.dEO, boxes[0], boxes[1], table.lo, table.hi)  # fmt: skip
        J = parts[0].shape[2]
        inv, den0 = parts[0].reshape(-1, J), parts[1].reshape(-1, J)
        np.testing.assert_array_equal(fused[0], inv)
        np.testing.assert_array_equal(fused[1], den0)
        for a, b in zip(fused[2:5], parts[2:], strict=True):
            np.testing.assert_array_equal(a, b)
        # ... and the problem's values at ``at``: `plan_values` of the same arrays, bit
        # for bit (the evaluation `PlanProblem.evaluate` makes).
        pos, c0 = flat[R * n :], centres[R * n :]
        v, grad = _kernels.plan_values(c0, pos, at.ravel(), parts[3], ob.centers, NR, ob.NO,
                                       inv, den0, bool(parts[4]))  # fmt: skip
        assert np.array_equal(fused[5], v) and np.array_equal(fused[6], grad)


@needs_numba
def test_a_lazy_problem_completed_is_the_full_problem_bit_for_bit():
    """`problem_geometry_lazy` and `problem_gauge_lazy` write the sets and pairs that the
    box pre-filter keeps as `problem_geometry` and `problem_gauge` do, and their values
    at the plan are the same; `problem_complete` then writes the rest, and the buffer and
    the gauge rows are the full ones, bit for bit (zero denominators included: segments
    along the x-axis)."""
    from zonoreach.adjust._checker import ObstacleTable
    from zonoreach.adjust.collision import ObstacleSide

    rng = np.random.default_rng(37)
    zeros = 0
    for t in range(60):
        R, n, m = int(rng.integers(2, 8)), 3, 2
        N = K = R - 1
        segments = t % 3 == 0  # one-generator sets and obstacles along the x-axis
        counts = np.ones(K, dtype=np.intp) if segments else rng.integers(0, 7, size=K)
        counts[0] = max(counts[0], 1)
        G = rng.normal(size=(n, int(counts.sum())))
        if segments:
            G[2] = 0.0
        else:
            G[:, rng.random(G.shape[1]) < 0.2] = 0.0
        sel = np.arange(1, K + 1)
        centers, J = rng.normal(size=(R, n)), rng.normal(size=(R, N, n, m))
        plan = rng.normal(size=(N, m))
        lo, hi = plan - 0.2, plan + 0.2
        obstacles = []
        for _ in range(int(rng.integers(1, 6))):
            c = rng.normal(size=2) * 3.0
            g = np.array([[1.0], [0.0]]) * rng.uniform(0.1, 1.0) if segments else None
            obstacles.append(Zonotope(c, g if g is not None else rng.normal(size=(2, 2))))
        table = ObstacleTable(tuple(obstacles))
        args = (centers, J, G, counts, sel, plan.ravel(), lo.ravel(), hi.ravel(), 0, 2,
                table.lo, table.hi, False)  # fmt: skip
        full, near = _kernels.problem_geometry(*args)
        lazy, near2 = _kernels.problem_geometry_lazy(*args)
        np.testing.assert_array_equal(near, near2)
        P0 = int(counts.max())
        dims = (R, n, N * m, K, P0)
        ob = ObstacleSide(table._centers, table._gens)
        obs = (ob.NO, ob.GO0, ob.dOO, ob.dEO)
        at = plan + rng.uniform(-0.2, 0.2, size=plan.shape)
        ref = _kernels.problem_gauge(full, *dims, *obs, table.lo, table.hi, at, ob.centers)
        got = _kernels.problem_gauge_lazy(lazy, *dims, *obs, table.lo, table.hi, at, ob.centers)
        inv, den0, skip, pairs = got[:4]
        for a, b in zip(got[2:4], ref[2:4], strict=True):  # skip, pairs
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(inv[pairs], ref[0][pairs])  # the kept pairs' rows
        np.testing.assert_array_equal(den0[pairs], ref[1][pairs])
        assert bool(got[4]) == bool(ref[1][pairs].any())  # any0 of the kept pairs
        v_ok = np.array_equal(got[5], ref[5]) and np.array_equal(got[6], ref[6])
        assert got[7] == _lowest(got[5]) or np.isnan(got[7])  # its smallest v*
        assert v_ok or (bool(ref[4]) and not bool(got[4]))  # (any0 of every pair aside)
        rest = _kernels.problem_complete(lazy, *dims, skip, *obs, inv, den0)
        np.testing.assert_array_equal(lazy, full)  # every set's side
        np.testing.assert_array_equal(inv, ref[0])
        np.testing.assert_array_equal(den0, ref[1])
        assert (bool(got[4]) or bool(rest)) == bool(ref[4])
        zeros += bool(ref[4])
    assert zeros  # the zero-denominator case was met


@needs_numba
def test_a_lazy_problems_report_is_the_numpy_report(lifted):
    """A compiled problem completes its tube side and gauge only for its report (or a
    NumPy route): the report is then the NumPy route's, and a rejected plan's problem
    never completes."""
    from zonoreach.adjust.collision import _Completion

    f = _unicycle_filter(lifted)
    x0, plan, obstacles = _box_ahead()
    obstacles = [*obstacles, Zonotope.box([0.1, 0.4], [0.05, 0.05])]
    P, _ = f._sanitize(plan)
    prep = f._prepare(np.asarray(x0, dtype=float), P)
    tube = f._search.reach(prep.R0, prep.full)
    table = f._checker.obstacles(tuple(obstacles))
    checked = f._checker.problem(tube, prep.full, prep.lo, prep.hi, prep.sel, table)
    gauge = checked.problem.evaluator.gauge
    pending = gauge.__dict__.get("_pending")
    assert isinstance(pending, _Completion) and pending.args is not None
    v, _ = checked.problem.evaluate(prep.full)
    assert pending.args is not None  # the search's values need no completion
    fast = f._checker.report(checked, tube, prep.sel)
    assert pending.args is None and "_pending" not in gauge.__dict__
    ref = f._checker.report(
        f._checker.problem(tube, prep.full, prep.lo, prep.hi, prep.sel, table, compiled=False),
        tube,
        prep.sel,
        compiled=False,
    )
    np.testing.assert_allclose(fast.v, ref.v, rtol=1e-12)
    np.testing.assert_array_equal(fast.disjoint, ref.disjoint)
    assert fast.safe == ref.safe and fast.verify() and ref.verify()
    # Another lazy problem's table, moved (`with_centers`), reads complete arrays.
    other = f._checker.problem(tube, prep.full, prep.lo, prep.hi, prep.sel, table)
    lazy = other.problem.evaluator.gauge
    assert "_pending" in lazy.__dict__
    moved = lazy.with_centers(lazy.obstacle_centers + 0.1)
    assert "_pending" not in lazy.__dict__ and "_pending" not in moved.__dict__
    np.testing.assert_array_equal(moved._inv_den, gauge._inv_den)
    np.testing.assert_array_equal(lazy._Nx, gauge._Nx)
    # A problem holds no reference cycle: a rejected plan's (never completed) is freed by
    # reference counting alone, its buffers with it.
    import gc
    import weakref

    gc.disable()
    try:
        dropped = f._checker.problem(tube, prep.full, prep.lo, prep.hi, prep.sel, table)
        assert "_pending" in dropped.problem.evaluator.gauge.__dict__
        ref = weakref.ref(dropped.problem.evaluator.gauge._side)
        del dropped
        assert ref() is None
    finally:
        gc.enable()
    keep = checked.problem.obstacle_index
    cols = fast.v if keep is None else fast.v[:, keep]
    kept = ~checked.problem.evaluator.skip  # the pairs the search evaluates, as the report
    assert kept.any()
    np.testing.assert_array_equal(v[kept], cols[kept])


@needs_numba
def test_compiled_clip_is_numpys_clip_and_equality():
    rng = np.random.default_rng(13)
    for _ in range(300):
        N, T, m = int(rng.integers(1, 15)), int(rng.integers(0, 4)), int(rng.integers(1, 4))
        lo = rng.uniform(-1.0, 0.0, size=(N + T, m))
        hi = lo + rng.uniform(0.0, 2.0, size=(N + T, m))
        P = rng.uniform(-1.5, 1.5, size=(N, m)) * rng.choice([0.0, 0.5, 1.0])
        on = rng.random((N, m)) < 0.2  # entries on a bound: kept, not clipped
        P[on] = np.where(rng.random(int(on.sum())) < 0.5, lo[:N][on], hi[:N][on])
        tail = np.clip(rng.normal(size=(T, m)), lo[N:], hi[N:])
        rows = int(rng.integers(1, N + T + 1))
        raw = np.concatenate([P, tail])
        want = np.minimum(np.maximum(raw, lo), hi)
        full, same = _kernels.clip_plan(P, tail, lo, hi, rows)
        np.testing.assert_array_equal(full, want)
        assert same == np.array_equal(want[:rows], raw[:rows])


def test_a_lookahead_plan_is_clipped_and_compared_on_its_checked_rows(integrator_model):
    wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    for lookahead in (1, 2, 9):
        f = SafetyFilter(integrator_model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02,
                         n_brake=2, lookahead=lookahead)  # fmt: skip
        inside = f.step([0.0, 0.0], [[0.2, 0.0], [0.3, 0.0], [0.1, 0.0]], wall)
        assert (inside.status, inside.clipped) == ("verified", 0.0)
        assert inside.plan.shape[0] == min(lookahead, 5)
        f.reset()
        late = f.step([0.0, 0.0], [[0.2, 0.0], [0.3, 0.0], [3.0, 0.0]], wall)  # row 2 clipped
        assert late.clipped > 0.0
        assert late.status == ("verified" if lookahead < 3 else "adjusted")


def test_the_models_reach_engine_is_ready_before_the_first_step():
    """The filter computes one braking tube at construction, so that a lifted model's
    compiled reach loads then (tens of ms), not in the first step; a model that refuses
    that tube still makes a filter, and raises nothing until a real step."""
    from zonoreach.sim import make_model

    model = make_model(Unicycle(), "lifted", samples=300, seed=3, sparse_data="allow")
    assert model._engine is None
    f = _unicycle_filter(model)
    assert model._engine is not None
    x0, plan, obstacles = _box_ahead()
    assert f.step(x0, plan, obstacles).status == "adjusted"


def test_a_model_that_refuses_the_warm_up_tube_still_makes_a_filter(lifted, monkeypatch):
    calls = []

    def refuse(self, R0, plan):
        calls.append(plan.shape)
        raise ValueError("not this tube")

    monkeypatch.setattr(type(lifted), "reach", refuse)
    f = _unicycle_filter(lifted)
    assert calls == [(1, 2)]  # the braking plan (n_brake = 1)
    x0, plan, obstacles = _box_ahead()
    r = f.step(x0, plan, obstacles)  # the real call: the step reports, the robot brakes
    assert r.status == "backup" and "not this tube" in r.reason


def test_a_filter_built_first_still_warns_that_the_model_falls_back(lifted, monkeypatch):
    """The filter's construction loads the model's reach (its warm-up tube): a model
    whose compiled path fails says so there, once, and not never (the warm-up's own
    warnings are dropped, this one is not)."""
    import warnings

    from zonoreach.datadriven import _kernels as dd_kernels

    def broken() -> None:
        raise RuntimeError("LLVM ran out of luck")

    class _NoCompile:  # numba's njit as the identity: nothing is compiled here
        @staticmethod
        def njit(**_: object):
            return lambda f: f

    monkeypatch.setattr(dd_kernels, "_STATUS", {})
    monkeypatch.setattr(dd_kernels, "_JIT", {})
    # The failure is the warm-up's, with or without ZONOREACH_NO_NUMBA in the environment.
    monkeypatch.setattr(dd_kernels, "disabled_reason", lambda: None)
    monkeypatch.setattr(dd_kernels, "_import_numba", lambda: _NoCompile)
    monkeypatch.setattr(dd_kernels, "_warm_up", broken)
    fresh = dataclasses.replace(lifted)  # no engine yet: its first reach loads it
    with pytest.warns(dd_kernels.CompiledPathWarning, match="LLVM ran out of luck"):
        f = _unicycle_filter(fresh)
    assert fresh._engine is not None and fresh._engine.kernel is None
    x0, plan, boxes = _box_ahead()
    with warnings.catch_warnings():
        warnings.simplefilter("error", dd_kernels.CompiledPathWarning)  # said once only
        assert f.step(x0, plan, boxes).status in ("verified", "adjusted")


def test_the_first_plans_coverage_counts_only_before_a_plan_outside_the_data(lifted):
    """`Search.adjust` counts its first plan among the judged plans in a row outside the
    data only when the next one leaves the data too: the same count as counting it first
    (`Search._outside`), without reading its coverage otherwise."""
    from types import SimpleNamespace

    from zonoreach.adjust._search import Attempt

    search = _unicycle_filter(lifted)._search
    read: list[str] = []

    def usable(tube):
        read.append(tube.name)
        return tube.covered

    search.usable = usable  # (an instance attribute: this filter only)
    for first_in, att_in, invariant in itertools.product((True, False), repeat=3):
        tubes = [
            SimpleNamespace(name=name, covered=covered, plan_invariant_generators=invariant)
            for name, covered in (("first", first_in), ("att", att_in))
        ]
        first, att = (Attempt(np.zeros((1, 2)), t, None, False, 0.0, 0) for t in tubes)
        want = search._outside(att, search._outside(first, 0))
        read.clear()
        assert search._outside(att, 0, first) == want
        assert ("first" in read) == (not invariant and not att_in)


def test_plan_equality_is_numpys_array_equal():
    """`adjustment._same` (the search's plan comparisons) is `numpy.array_equal`: shapes,
    every entry, signed zeros equal, NaN never."""
    from zonoreach.adjust.adjustment import _same

    rng = np.random.default_rng(47)
    a = rng.normal(size=(6, 2))
    cases = [(a, a.copy()), (a, a[:5]), (a, a.T.copy()), (a, a + 1e-300)]
    b = a.copy()
    b[2, 1] = np.nextafter(b[2, 1], np.inf)
    cases.append((a, b))
    z, nz = np.zeros((3, 2)), -np.zeros((3, 2))
    cases.append((z, nz))
    n = a.copy()
    n[0, 0] = np.nan
    cases += [(n, n.copy()), (n, n)]
    for x, y in cases:
        assert _same(x, y) == np.array_equal(x, y)
    assert _same(z, nz) and not _same(n, n)


def test_the_searchs_identity_memos_keep_only_arrays_no_one_writes():
    """`adjustment._free_rows` (and the QP's scale, boxes and free entries, by the same
    `_recall` / `_keep`) answer a filter's read-only boxes from memory, and recompute for
    a writable array or a read-only view whose base can still change."""
    from zonoreach.adjust import adjustment as A

    lo, hi = np.zeros((3, 2)), np.array([[1.0, 1.0], [0.0, 0.0], [0.0, 2.0]])
    for a in (lo, hi):
        a.setflags(write=False)
    first = A._free_rows(lo, hi)
    assert first.tolist() == [True, False, True]
    assert A._free_rows(lo, hi) is first  # recalled
    base = hi.copy()
    view = base[:]
    view.setflags(write=False)
    assert A._free_rows(lo, view).tolist() == [True, False, True]
    base[1, 1] = 5.0  # the view changes under its read-only flag
    assert A._free_rows(lo, view).tolist() == [True, True, True]
    writable = hi.copy()
    assert A._free_rows(lo, writable).tolist() == [True, False, True]
    writable[0] = 0.0
    assert A._free_rows(lo, writable).tolist() == [False, False, True]
    scale = np.array([0.0, 2.0])
    scale.setflags(write=False)
    sc, key = A._positive_scale(scale)
    assert sc.tolist() == [1.0, 2.0] and key == sc.tobytes()
    assert A._positive_scale(scale)[0] is sc

"""The compiled QP iteration against its NumPy reference (`zonoreach.adjust._kernels`)."""

import time

import numpy as np
import pytest

from zonoreach.adjust import _kernels
from zonoreach.adjust.adjustment import _qp_box


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_qp_matches_the_numpy_reference():
    rng = np.random.default_rng(3)
    for _ in range(200):
        c, n = int(rng.integers(1, 30)), int(rng.integers(1, 40))
        p = rng.normal(size=n)
        w = rng.uniform(0.5, 3.0, size=n)
        lo, hi = p - rng.uniform(0.0, 1.0, n), p + rng.uniform(0.0, 1.0, n)
        G, h = rng.normal(size=(c, n)), rng.normal(size=c)
        a = _qp_box(p, w, lo, hi, G, h, 25, compiled=True)
        b = _qp_box(p, w, lo, hi, G, h, 25, compiled=False)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        assert np.all(a >= lo) and np.all(a <= hi)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_qp_skips_the_zero_ends_of_causal_rows_exactly():
    # The filter's rows are causal: set k's row is zero past the inputs that move it. The
    # kernel skips those zeros (`_row_ends`); it must agree with the dense NumPy reference,
    # and `_row_ends` must find the last non-zero of every row (zero rows, inner zeros).
    from zonoreach.adjust.adjustment import _top_eigenvalue

    rng = np.random.default_rng(11)
    for _ in range(200):
        c, n = int(rng.integers(1, 30)), int(rng.integers(1, 40))
        G = rng.normal(size=(c, n))
        ends = rng.integers(0, n + 1, size=c)
        G[np.arange(n)[None, :] >= ends[:, None]] = 0.0
        G[rng.random((c, n)) < 0.1] = 0.0  # zeros inside a row are not its end
        want = np.array([max((j + 1 for j in range(n) if G[i, j] != 0.0), default=0)
                         for i in range(c)])  # fmt: skip
        assert np.array_equal(_kernels._row_ends(G), want)
        p = rng.normal(size=n)
        w = rng.uniform(0.5, 3.0, size=n)
        lo, hi = p - rng.uniform(0.0, 1.0, n), p + rng.uniform(0.0, 1.0, n)
        h = rng.normal(size=c)
        a = _qp_box(p, w, lo, hi, G, h, 25, compiled=True)
        b = _qp_box(p, w, lo, hi, G, h, 25, compiled=False)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        A = G / np.sqrt(w)
        if np.any(A):  # the step length: the power iteration's, never above ||A||^2
            est = _kernels.top_eigenvalue(A, 1e-9, 100)
            np.testing.assert_allclose(est, _top_eigenvalue(A), rtol=1e-12)
            assert est <= np.linalg.norm(A, 2) ** 2 * (1 + 1e-12)


def test_same_is_array_equal():
    # The search's `_same` replaces numpy.array_equal on its hot paths: the same answers
    # (shapes, NaN never equal, -0.0 == 0.0).
    from zonoreach.adjust.adjustment import _same

    rng = np.random.default_rng(12)
    a = rng.normal(size=(5, 2))
    cases = [(a, a.copy()), (a, a[:4]), (a, a.reshape(2, 5)), (a, a + 1e-300)]
    b = a.copy()
    b[2, 1] = np.nan
    cases += [(b, b.copy()), (np.zeros((3, 2)), -np.zeros((3, 2))), (a[:0], a[:0])]
    c = a.copy()
    c[4, 0] = np.nextafter(c[4, 0], np.inf)
    cases.append((a, c))
    for x, y in cases:
        assert _same(x, y) is bool(np.array_equal(x, y))


def test_qp_reaches_the_closed_form_of_one_constraint():
    # min 1/2 |x - p|^2 s.t. g.x >= h, no active box: x = p + max(0, h - g.p) g / |g|^2.
    rng = np.random.default_rng(4)
    for compiled in (False, _kernels.available()):
        for _ in range(20):
            n = 6
            p, g = rng.normal(size=n), rng.normal(size=n)
            h = float(g @ p) + 0.5
            x = _qp_box(p, np.ones(n), p - 10, p + 10, g[None], np.array([h]), 200, compiled)
            np.testing.assert_allclose(x, p + 0.5 * g / (g @ g), atol=1e-6)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_tube_side_matches_the_numpy_reference():
    from zonoreach.adjust.collision import TubeSide

    rng = np.random.default_rng(1)
    for t in range(100):
        K, P = int(rng.integers(1, 12)), int(rng.integers(1, 60))
        G0 = rng.normal(size=(K, 2, P))
        G0[:, :, int(rng.integers(0, P))] = 0.0  # a padding column
        if t % 3 == 0:
            G0[:, 1, : P // 2] = 0.0  # axis-aligned (tied angles)
        a = TubeSide._from_stack(G0, compiled=True)
        b = TubeSide._from_stack(G0, compiled=False)
        for name in ("radii", "GR", "NR", "dRR"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-13)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_max_normal_matches_the_numpy_reference():
    from zonoreach.adjust.collision import _max_normal

    rng = np.random.default_rng(2)
    for _ in range(50):
        A, J = int(rng.integers(1, 40)), int(rng.integers(1, 90))
        d = rng.normal(size=(A, 2))
        d[0] = 0.0  # sign 0: a zero dual
        Nx, Ny = rng.normal(size=(A, J)), rng.normal(size=(A, J))
        inv = rng.uniform(0.0, 3.0, size=(A, J))
        got = _kernels.max_normal(d, Nx, Ny, inv)
        ref = _max_normal(d, Nx, Ny, inv, None, compiled=False)
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_gauge_table_matches_the_numpy_reference():
    from zonoreach.adjust.collision import GaugeTable, ObstacleSide, TubeSide

    rng = np.random.default_rng(6)
    for _ in range(30):
        K, P, O = int(rng.integers(1, 12)), int(rng.integers(1, 40)), int(rng.integers(1, 6))
        side = TubeSide._from_stack(rng.normal(size=(K, 2, P)))
        gens = [rng.normal(size=(2, int(rng.integers(1, 5)))) for _ in range(O)]
        ob = ObstacleSide(rng.normal(size=(O, 2)), gens)
        a, b = object.__new__(GaugeTable), object.__new__(GaugeTable)
        a._build(side, ob, compiled=True)
        b._build(side, ob, compiled=False)
        for name in ("_Nx", "_Ny", "_den", "_inv_den"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-13, atol=0)
        assert np.array_equal(a._den0, b._den0) and a._any_den0 == b._any_den0
        c = rng.normal(size=(K, 2))
        np.testing.assert_allclose(a.evaluate(c)[0], b.evaluate(c)[0], rtol=1e-13)


def _random_problem(rng, K, O, N, m=2, n=3):
    """A `PlanProblem` built as the filter builds it (`PairEvaluator._trusted`)."""
    from zonoreach.adjust._checker import ObstacleTable
    from zonoreach.adjust.adjustment import PlanProblem
    from zonoreach.adjust.collision import PairEvaluator, TubeSide
    from zonoreach.sets import Zonotope

    side = TubeSide._from_stack(rng.normal(scale=0.1, size=(K, 2, int(rng.integers(1, 8)))))
    obstacles = tuple(
        Zonotope(rng.uniform(-2, 2, 2), rng.normal(scale=0.2, size=(2, int(rng.integers(1, 4)))))
        for _ in range(O)
    )
    table = ObstacleTable(obstacles)
    obs, oside, hulls = table.subset(None)
    c = rng.uniform(-1, 1, size=(K, 2))
    # Tight centre bounds: the box pre-filter then skips some pairs.
    ev = PairEvaluator._trusted(side, obs, oside, hulls, c - 0.3, c + 0.3)
    C0 = rng.normal(size=(K + 1, n))
    J = rng.normal(scale=0.1, size=(K + 1, N, n, m))
    lo, hi = -np.ones((N, m)), np.ones((N, m))
    return PlanProblem(C0=C0, J=J, lo=lo, hi=hi, evaluator=ev, dims=(0, 2))


def _random_problems(seed, count):
    """Yield ``count`` random problems of `_random_problem` (K, O, N drawn), with the
    generator and the plan length N."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        K, O, N = int(rng.integers(1, 12)), int(rng.integers(1, 6)), int(rng.integers(1, 8))
        yield rng, _random_problem(rng, K, O, N), N


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_plan_evaluation_matches_the_numpy_reference():
    skipped = zeros = 0
    for rng, problem, N in _random_problems(7, 60):
        skipped += int(problem.evaluator.skip.sum())
        zeros += bool(problem.evaluator.gauge._any_den0)
        assert problem._fast() is not None
        for _ in range(3):
            plan = rng.uniform(-1, 1, size=(N, 2))
            v, g = problem._values(plan, compiled=True)
            v_ref, g_ref = problem._values(plan, compiled=False)
            assert np.array_equal(np.isinf(v), np.isinf(v_ref))
            np.testing.assert_allclose(v, v_ref, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-12)
            # The memo of `evaluate` hands back the same values, read-only.
            a, b = problem.evaluate(plan), problem.evaluate(plan.copy())
            np.testing.assert_allclose(a[0], v_ref, rtol=1e-12, atol=1e-12)
            assert a[0] is b[0] and not a[0].flags.writeable
    assert skipped > 0  # the pre-filter's subset route was exercised
    assert zeros > 0  # and zero denominators (obstacles of unequal generator counts)


def test_power_iteration_finds_the_qp_step_length():
    from zonoreach.adjust.adjustment import _top_eigenvalue

    rng = np.random.default_rng(8)
    for _ in range(50):
        c, n = int(rng.integers(1, 60)), int(rng.integers(1, 60))
        A = rng.normal(size=(c, n)) * rng.uniform(0.1, 10.0, size=n)
        exact = float(np.linalg.eigvalsh(A.T @ A)[-1])
        est = _top_eigenvalue(A)
        assert est <= exact * (1 + 1e-12)  # the power iteration never over-estimates
        assert est >= exact * (1 - 1e-3)
        if _kernels.available():
            np.testing.assert_allclose(_kernels.top_eigenvalue(A, 1e-9, 100), est, rtol=1e-12)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_linearisation_matches_the_numpy_reference():
    from zonoreach.adjust.adjustment import _linearize

    rows = 0
    for rng, problem, N in _random_problems(9, 40):
        scale = np.array([2.0, 2.0])
        for keep in (False, True):
            at = rng.uniform(-1, 1, size=(N, 2))
            a = _linearize(problem, at, 1.02, scale, keep, compiled=True)
            b = _linearize(problem, at, 1.02, scale, keep, compiled=False)
            assert a is not None and b is not None
            assert a.G.shape == b.G.shape
            rows += a.G.shape[0]
            np.testing.assert_allclose(a.G, b.G, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(a.h, b.h, rtol=1e-12, atol=1e-12)
    assert rows > 0


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_loss_matches_the_numpy_reference():
    for rng, problem, N in _random_problems(10, 40):
        plan = rng.uniform(-1, 1, size=(N, 2))
        v, grad = problem.evaluate(plan)
        margin = float(rng.uniform(0.0, 3.0))
        loss, g = _kernels.loss_grad(v, grad, problem._flat[1], margin)
        viol = 1.0 + margin - v
        active = viol > 0
        g_c = -(grad * active[..., None]).sum(axis=1)
        np.testing.assert_allclose(loss, viol[active].sum(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(g, g_c.ravel() @ problem._flat[1], rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_box_test_matches_the_numpy_reference():
    rng = np.random.default_rng(11)
    for _ in range(50):
        K, O = int(rng.integers(1, 20)), int(rng.integers(1, 20))
        lo_R, lo_O = rng.normal(size=(K, 2)), rng.normal(size=(O, 2))
        hi_R, hi_O = lo_R + rng.uniform(0, 1, (K, 2)), lo_O + rng.uniform(0, 1, (O, 2))
        ref = ((lo_R[:, None] > hi_O[None]) | (lo_O[None] > hi_R[:, None])).any(axis=2)
        assert np.array_equal(_kernels.boxes_apart(lo_R, hi_R, lo_O, hi_O), ref)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_polyak_step_matches_the_numpy_reference():
    rng = np.random.default_rng(12)
    for _ in range(100):
        K, m = int(rng.integers(1, 12)), int(rng.integers(1, 4))
        lo, hi = -np.ones((K, m)), np.ones((K, m))
        p = np.clip(rng.uniform(-1.5, 1.5, (K, m)), lo, hi)  # some entries on a bound
        g = rng.normal(size=(K, m))
        mask = rng.uniform(size=K) > 0.3
        loss = float(rng.uniform(0.1, 2.0))
        got, gn = _kernels.polyak_step(p, g, lo, hi, mask, loss, 2.0)
        # The NumPy loop of `adjust_plan`.
        gr = g * mask[:, None]
        gr = np.where(((p <= lo) & (gr > 0)) | ((p >= hi) & (gr < 0)), 0.0, gr)
        gn_ref = float(np.sum(gr * gr))
        np.testing.assert_allclose(gn, gn_ref, rtol=1e-12, atol=0)
        if gn_ref > 0:
            ref = np.clip(p - 2.0 * (loss / gn_ref) * gr, lo, hi)
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_centre_boxes_match_the_numpy_reference():
    from zonoreach.adjust._checker import Checker

    rng = np.random.default_rng(13)
    checker = Checker((0, 2), None)
    for _ in range(40):
        R, n, N, m = int(rng.integers(2, 12)), 3, int(rng.integers(1, 8)), 2
        centers = rng.normal(size=(R, n))
        full = rng.normal(size=(R * n, N * m))
        plan = rng.uniform(-1, 1, (N, m))
        lo, hi = plan - rng.uniform(0, 1, (N, m)), plan + rng.uniform(0, 1, (N, m))
        sel = np.sort(rng.choice(np.arange(1, R), size=int(rng.integers(1, R)), replace=False))
        args = (centers, full, np.abs(full), plan, lo, hi, sel)
        got = checker._center_boxes(*args, compiled=True)
        ref = checker._center_boxes(*args, compiled=False)
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_tube_side_handles_tiny_and_huge_generators():
    from zonoreach.adjust.collision import TubeSide

    G0 = np.zeros((3, 2, 3))
    G0[0, :, 0], G0[0, :, 1] = [1e-200, 2e-200], [-3e-200, 1e-200]  # squares underflow
    G0[1, :, 0], G0[1, :, 1] = [3e160, -1e160], [1e160, 2e160]  # squares overflow
    G0[2, :, 0] = [0.5, 0.25]
    a = TubeSide._from_stack(G0, compiled=True)
    b = TubeSide._from_stack(G0, compiled=False)
    for name in ("radii", "GR", "NR", "dRR"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=0)


def test_missing_kernels_fall_back_to_numpy_loudly(monkeypatch):
    from zonoreach.adjust.adjustment import _qp_box

    monkeypatch.setattr(_kernels, "_STATUS", {})
    monkeypatch.setenv("ZONOREACH_NO_NUMBA", "1")
    with pytest.warns(_kernels.CompiledPathWarning, match="ZONOREACH_NO_NUMBA"):
        assert not _kernels.available()
    assert issubclass(_kernels.CompiledPathWarning, RuntimeWarning)
    # The NumPy routes then serve every caller (here the QP of one constraint).
    x = _qp_box(np.zeros(2), np.ones(2), -np.ones(2), np.ones(2), np.ones((1, 2)), np.ones(1), 200)
    np.testing.assert_allclose(x, [0.5, 0.5], atol=1e-6)


def _random_tube(rng, K, n=3, N=3):
    """A `ReachTube` of K + 1 random sets (plan-dependent generators, unequal counts)."""
    from zonoreach.datadriven.reach import ReachTube, TubeCoverage
    from zonoreach.sets import Zonotope

    C = rng.uniform(-1.5, 1.5, size=(K + 1, n))
    sets = tuple(
        Zonotope(C[k], rng.normal(scale=0.1, size=(n, int(rng.integers(1, 9)))))
        for k in range(K + 1)
    )
    J = rng.normal(scale=0.05, size=(K + 1, N, n, 2))
    cov = TubeCoverage(np.zeros(1), 0.0, ("x",))
    plan = rng.uniform(-1, 1, size=(N, 2))
    return ReachTube(sets, plan, C, J, None, cov, plan_invariant_generators=False)


def _random_obstacles(rng, O, spread):
    """O random zonotope obstacles (1 to 4 generators) with centres in ``+-spread``."""
    from zonoreach.sets import Zonotope

    return tuple(
        Zonotope(
            rng.uniform(-spread, spread, 2), rng.normal(scale=0.2, size=(2, rng.integers(1, 5)))
        )
        for _ in range(O)
    )


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_report_matches_the_numpy_reference():
    """`Checker.report` in one compiled pass against `_evaluate_report` + `_expand`."""
    from zonoreach.adjust._checker import Checker, ObstacleTable
    from zonoreach.sets import Zonotope

    rng = np.random.default_rng(17)
    checker = Checker((0, 2), None)
    seen = {"gauge": 0, "box": 0, "disjoint": 0, "overlap": 0, "dropped": 0, "none near": 0}
    for t in range(80):
        K, O = int(rng.integers(1, 10)), int(rng.integers(1, 12))
        tube = _random_tube(rng, K)
        obstacles = _random_obstacles(rng, O, 2.5)
        if t % 4 == 0:  # a degenerate obstacle: zero denominators
            obstacles += (Zonotope(rng.uniform(-2, 2, 2), np.array([[0.3], [0.0]])),)
        table = ObstacleTable(obstacles)
        width = rng.uniform(0.0, 0.5)
        lo, hi = tube.plan - width, tube.plan + width
        sel = np.arange(1, K + 1) if t % 3 else np.arange(1, K + 1)[::2]
        checked = checker.problem(tube, tube.plan, lo, hi, sel, table)
        seen["dropped"] += checked.problem.obstacle_index is not None
        seen["none near"] += checked.problem.evaluator.O == 0
        got = checker.report(checked, tube, sel)
        ref = checker.report(checked, tube, sel, compiled=False)
        assert got.method.tolist() == ref.method.tolist()
        np.testing.assert_allclose(got.v, ref.v, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.grad, ref.grad, rtol=1e-12, atol=1e-12)
        assert np.array_equal(got.disjoint, ref.disjoint)
        assert np.array_equal(got.steps, ref.steps) and got.safe == ref.safe
        # (the kernel's own min and all, kept by the report: numpy's)
        assert got.min_v == float(got.v.min()) and got.safe == bool(got.disjoint.all())
        for k in range(len(sel)):
            assert len(got.lam[k]) == len(ref.lam[k]) == len(obstacles)
            for o in range(len(obstacles)):
                a, b = got.lam[k][o], ref.lam[k][o]
                assert (a is None) == (b is None)
                if a is not None:
                    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
                    assert not a.flags.writeable
        assert got.verify()
        for name in ("gauge", "box"):
            seen[name] += int((got.method == name).sum())
        seen["disjoint"] += int(got.disjoint.sum())
        seen["overlap"] += int((~got.disjoint).sum())
    assert all(count > 0 for count in seen.values()), seen


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_problem_matches_the_numpy_reference():
    """`Checker.problem` from two compiled calls against its NumPy route, array by array."""
    from zonoreach.adjust._checker import Checker, ObstacleTable

    rng = np.random.default_rng(19)
    checker = Checker((0, 2), None)
    dropped = skipped = none_near = 0
    for _ in range(60):
        K, O = int(rng.integers(1, 10)), int(rng.integers(1, 12))
        tube = _random_tube(rng, K)
        obstacles = _random_obstacles(rng, O, 3)
        table = ObstacleTable(obstacles)
        width = rng.uniform(0.0, 0.5)
        lo, hi = tube.plan - width, tube.plan + width
        sel = np.arange(1, K + 1)
        got = checker.problem(tube, tube.plan, lo, hi, sel, table)
        ref = checker.problem(tube, tube.plan, lo, hi, sel, table, compiled=False)
        a, b = got.problem, ref.problem
        ka, kb = a.obstacle_index, b.obstacle_index
        assert (ka is None) == (kb is None) and (ka is None or np.array_equal(ka, kb))
        dropped += kb is not None
        skipped += int(b.evaluator.skip.sum())
        for x, y in zip((a.C0, *a._flat), (b.C0, *b._flat), strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
        assert np.array_equal(a.evaluator.skip, b.evaluator.skip)
        if b.evaluator.gauge is None:  # no obstacle near: both evaluators are empty
            assert a.evaluator.gauge is None and a.evaluator.O == b.evaluator.O == 0
            none_near += 1
            continue
        ga, gb = a.evaluator.gauge, b.evaluator.gauge
        # The compiled table keeps no per-pair normals: made from its sides on first use.
        assert "_Nx" not in ga.__dict__ and "_den" not in ga.__dict__
        for name in ("_Nx", "_Ny", "_inv_den", "obstacle_centers", "_GO0", "_rO", "_NO"):
            np.testing.assert_allclose(getattr(ga, name), getattr(gb, name), rtol=1e-12, atol=1e-12)
        assert ga.n_normals == gb.n_normals
        assert np.array_equal(ga._den0, gb._den0) and ga._any_den0 == gb._any_den0
        for name in ("G0", "radii", "GR", "NR", "dRR", "dER"):
            np.testing.assert_allclose(
                getattr(ga._side, name), getattr(gb._side, name), rtol=1e-12, atol=1e-13
            )
        plan = rng.uniform(lo, hi)
        for x, y in zip(a.evaluate(plan), b.evaluate(plan), strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
        assert all(x is y for x, y in zip(got.sources, ref.sources, strict=True))
    assert dropped > 0 and skipped > 0 and none_near > 0


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_adjustment_loop_matches_the_python_loop():
    """`adjust_plan`'s compiled loop (`polyak_run`) against its Python loop, plan by plan."""
    from zonoreach.adjust.adjustment import adjust_plan

    moved = 0
    for rng, problem, N in _random_problems(23, 60):
        plan = rng.uniform(-1, 1, size=(N, 2))
        max_iter = int(rng.integers(0, 12))
        kw = {"margin": 0.05, "max_iter": max_iter, "time_budget": 10.0}
        a = adjust_plan(problem, plan, **kw)
        b = adjust_plan(problem, plan, compiled_loop=False, **kw)
        assert a.iterations == b.iterations and a.success == b.success
        np.testing.assert_allclose(a.plan, b.plan, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose([a.loss, a.min_v], [b.loss, b.min_v], rtol=1e-12, atol=1e-12)
        moved += a.iterations > 0
        # The memo the compiled loop leaves is the best plan's own evaluation.
        v, _ = problem.evaluate(a.plan)
        np.testing.assert_allclose(v, problem._values(a.plan, compiled=False)[0], rtol=1e-12)
    assert moved > 10


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_the_compiled_loop_checks_its_budget_after_its_first_chunk(monkeypatch):
    """`_adjust_compiled` runs `_FIRST_CHUNK` steps before its first look at the time
    budget: an adjustment of one step is one compiled call, and a spent budget (0) stops
    it after that chunk, with the Python loop's plan of the same iterations."""
    from zonoreach.adjust import adjustment
    from zonoreach.adjust.adjustment import _FIRST_CHUNK, adjust_plan

    calls = []
    run = _kernels.polyak_run

    def counted(*args):
        calls.append(args[9])  # the chunk
        return run(*args)

    monkeypatch.setattr(_kernels, "polyak_run", counted)
    straight = np.tile([1.0, 0.0], (5, 1))
    res = adjust_plan(_integrator_wall_problem(), straight, time_budget=10.0)
    assert res.success and 1 <= res.iterations <= _FIRST_CHUNK - 1
    assert calls == [_FIRST_CHUNK]  # one call
    many = 0
    for rng, problem, N in _random_problems(41, 40):
        plan = rng.uniform(-1, 1, size=(N, 2))
        calls.clear()
        spent = adjust_plan(problem, plan, margin=0.05, max_iter=20, time_budget=0.0)
        assert calls and calls[0] == _FIRST_CHUNK and len(calls) == 1  # stopped after it
        ref = adjust_plan(problem, plan, margin=0.05, max_iter=spent.iterations,
                          time_budget=10.0, compiled_loop=False)  # fmt: skip
        assert spent.iterations <= _FIRST_CHUNK
        np.testing.assert_allclose(spent.plan, ref.plan, rtol=1e-12, atol=1e-12)
        many += spent.iterations == _FIRST_CHUNK - 1 and not spent.success
    assert many > 0
    assert adjustment._CHUNK >= _FIRST_CHUNK


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_qp_round_matches_the_numpy_reference():
    """One QP round of `linearized_plan` / `closest_safe_plan`, compiled and in NumPy.

    The ratio test of a pull-back divides by ``G (x - a)``, which is 0 up to rounding when
    the QP's solution lies on a constraint that ``a`` meets exactly: its sign (and so
    whether the step is taken) then depends on the rounding of the rows. Such rounds are
    told apart; both answers must then satisfy the linear constraints.
    """
    from zonoreach.adjust.adjustment import _linearize, _qp_round

    shrunk = ties = compared = 0
    for rng, problem, N in _random_problems(29, 80):
        at, target = rng.uniform(-1, 1, size=(2, N, 2))
        scale = np.full(2, 2.0)
        for pull in (False, True):
            got = _qp_round(problem, at, target, 1.05, scale, 25, pull, compiled=True)
            ref = _qp_round(problem, at, target, 1.05, scale, 25, pull, compiled=False)
            assert (got is None) == (ref is None)
            if got is None:
                continue
            assert np.array_equal(got[0], ref[0])
            if abs(got[2] - ref[2]) > 1e-9:
                ties += 1
                lin = _linearize(problem, at, 1.05, scale, keep_values=True, compiled=False)
                for x in (got[1], ref[1]):
                    assert np.all(lin.G @ x - lin.h >= -1e-12 * (1 + np.abs(lin.h)))
                continue
            compared += 1
            np.testing.assert_allclose(got[1], ref[1], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(got[2], ref[2], rtol=1e-12, atol=1e-12)
            shrunk += pull and got[2] < 0.99
    assert shrunk > 0 and ties <= 0.1 * compared  # the ratio test cut some steps


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_a_qp_step_is_its_compiled_round_and_copy_exactly():
    """`_qp_step` (one `qp_plan` call) is `_qp_round` (compiled) and the copy of ``at``
    with the free entries replaced, bit for bit, whether the free entries are the plan's
    first ones (the kernel) or not (the NumPy copy)."""
    from zonoreach.adjust.adjustment import PlanProblem, _qp_round, _qp_step, _take

    kernel = prefix = other = 0
    for rng, problem, N in _random_problems(43, 40):
        if rng.random() < 0.3:  # a fixed row inside the plan: not a prefix
            lo, hi = problem.lo.copy(), problem.hi.copy()
            lo[0] = hi[0] = 0.0
            problem = PlanProblem(C0=problem.C0, J=problem.J, lo=lo, hi=hi,
                                  evaluator=problem.evaluator, dims=problem.dims)  # fmt: skip
        at, target = np.clip(rng.uniform(-1, 1, size=(2, N, 2)), problem.lo, problem.hi)
        scale = np.full(2, 2.0)
        for pull in (False, True):
            got = _qp_step(problem, at, target, 1.05, scale, 25, pull)
            ref = _qp_round(problem, at, target, 1.05, scale, 25, pull, compiled=True)
            assert (got is None) == (ref is None)
            if ref is None:
                continue
            q = at.copy()
            q.reshape(-1)[_take(ref[0])] = ref[1]
            assert np.array_equal(got[0], q) and got[1] == ref[2]
            assert got[0] is not at and got[0].shape == at.shape
            first = isinstance(_take(ref[0]), slice)
            prefix += first
            other += not first
            kernel += 1
    assert kernel and prefix and other


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_a_qp_step_with_its_values_is_the_step_then_the_evaluation_exactly():
    """`_qp_step` with ``values`` (one `qp_plan_values` call: the QP, then `plan_values`
    and `lowest` of its plan) gives the plan of `qp_plan` and, as the problem's memo, the
    values a fresh evaluation of that plan gives and their smallest ``v*``, bit for bit."""
    from zonoreach.adjust.adjustment import _lowest, _qp_step

    fused = 0
    for rng, problem, N in _random_problems(47, 40):
        at, target = np.clip(rng.uniform(-1, 1, size=(2, N, 2)), problem.lo, problem.hi)
        scale = np.full(2, 2.0)
        for pull in (False, True):
            ref = _qp_step(problem, at, target, 1.05, scale, 25, pull)
            got = _qp_step(problem, at, target, 1.05, scale, 25, pull, values=True)
            assert (got is None) == (ref is None)
            if ref is None:
                continue
            assert np.array_equal(got[0], ref[0]) and got[1] == ref[1]
            memo = problem.__dict__["_memo"]
            if memo[3] is None:  # no compiled evaluation: the QP alone
                continue
            fused += 1
            v, grad = problem._values(got[0])  # a fresh evaluation, not the memo
            assert np.array_equal(memo[0], got[0])
            assert v.tobytes() == memo[1].tobytes() and grad.tobytes() == memo[2].tobytes()
            assert problem._lowest_at(got[0]) == _lowest(v) or np.isnan(_lowest(v))
    assert fused


def test_importing_the_filter_does_not_import_numba():
    """The kernels compile on first use (`_kernels.available`), not at import: numba
    costs a good part of a second to import, which a user of the NumPy paths never pays."""
    import os
    import subprocess
    import sys

    code = "import sys, zonoreach.adjust; print('numba' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=dict(os.environ),
        check=True,
    )
    assert out.stdout.strip() == "False"


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_angle_order_is_numpys_stable_argsort():
    """`_stable_order` (bucket passes, then insertion) is `numpy.argsort(kind="stable")`,
    NaN last, index for index, on keys with many ties (axis, repeated and padding angles)
    and clusters (a subnormal spread)."""
    rng = np.random.default_rng(23)
    for t in range(300):
        P = int(rng.integers(1, 90))
        pool = np.concatenate([[0.0, 1.0, 0.0, 1.0], rng.uniform(0.0, 2.0, size=4)])
        key = rng.uniform(0.0, 2.0, size=P)
        tied = rng.random(P) < (0.2 + 0.6 * (t % 2))
        key[tied] = rng.choice(pool, size=int(tied.sum()))
        if t % 5 == 0:
            key[rng.random(P) < 0.1] = np.nan
        if t % 7 == 0:
            key[rng.random(P) < 0.2] = -0.0
        if t % 11 == 0:  # a group of nearly equal keys (a subnormal spread), and clusters
            for base, step in ((0.0, 5e-324), (1.25, 1e-15)):
                near = rng.random(P) < 0.3
                key[near] = base + step * rng.integers(1, 4, size=int(near.sum()))
        if t % 13 == 0:  # every key within a subnormal spread, or all NaN
            key = 5e-324 * rng.integers(0, 3, size=P) if t % 26 else np.full(P, np.nan)
        order = np.empty(P, dtype=np.intp)
        scratch = (np.empty(P), np.empty(2 * P + 1, dtype=np.intp), np.empty(P, dtype=np.intp))
        _kernels._stable_order(key.copy(), order, *scratch)
        np.testing.assert_array_equal(order, np.argsort(key, kind="stable"))


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_fused_problem_kernels_equal_their_parts_exactly():
    """`problem_geometry` and `gauge_build` (grouped outputs, written in place) give the
    very numbers of the separate kernels they fuse, bit for bit."""
    from zonoreach.adjust._checker import ObstacleTable
    from zonoreach.adjust.adjustment import flat_jacobians
    from zonoreach.adjust.collision import ObstacleSide

    rng = np.random.default_rng(29)
    for _ in range(40):
        K, O = int(rng.integers(1, 9)), int(rng.integers(1, 8))
        tube = _random_tube(rng, K)
        table = ObstacleTable(_random_obstacles(rng, O, 1.5))
        sel = np.arange(1, K + 1)
        src = [tube.sets[k].generators for k in sel]
        widths = np.array([G.shape[1] for G in src], dtype=np.intp)
        lo, hi = tube.plan - 0.3, tube.plan + 0.3
        args = (tube.centers, tube.jacobians, np.concatenate(src, axis=1), widths, sel,
                tube.plan.ravel(), lo.ravel(), hi.ravel(), 0, 2, table.lo, table.hi)  # fmt: skip
        buf, near = _kernels.problem_geometry(*args, False)
        # The same numbers from a generator buffer (a reach kernel's: set r's (n, g)
        # generators in row r - 1, C order, padded), the sets in any order.
        n = tube.centers.shape[1]
        gflat = np.full((K, n * int(widths.max()) + 3), np.nan)
        for r, G in enumerate(src, start=1):
            gflat[r - 1, : G.size] = G.ravel()
        gcount = np.concatenate([[0], widths])
        for order in (sel, sel[::-1].copy()):
            got, near2 = _kernels.problem_geometry(*args[:2], gflat, gcount, order, *args[5:], True)
            ref, near3 = _kernels.problem_geometry(
                *args[:2], np.concatenate([src[r - 1] for r in order], axis=1),
                widths[order - 1], order, *args[5:], False,
            )  # fmt: skip
            np.testing.assert_array_equal(got, ref)
            np.testing.assert_array_equal(near2, near3)
        R, N, n, m = tube.jacobians.shape
        views = _kernels.geometry_views(buf, R, n, N * m, K, int(widths.max()))
        flat, centres, boxes, planes, NR, dRR = views
        assert all(np.shares_memory(v, buf) for v in views)  # views of the one buffer
        full, pos, abs_full = flat_jacobians(tube.jacobians, (0, 2))
        C0, c_lo, c_hi = np.empty((R, n)), np.empty((sel.shape[0], 2)), np.empty((sel.shape[0], 2))
        _kernels.center_boxes_into(
            tube.centers, full, abs_full, tube.plan.ravel(), lo.ravel(), hi.ravel(), sel, 0, 2,
            C0, c_lo, c_hi,
        )  # fmt: skip
        offsets = np.concatenate([[0], np.cumsum(widths)])
        G0 = _kernels.stack_planes(args[2], offsets, 0, 2)
        radii, GR, NR1, dRR1 = _kernels.tube_side(G0)
        for x, y in (
            (flat, np.vstack([full, pos])),
            (centres[: R * n].reshape(R, n), C0),
            (centres[R * n :], C0[sel][:, [0, 2]].ravel()),
            (boxes, np.stack([c_lo, c_hi, radii])),
            (planes, np.stack([G0, GR])),
            (NR, NR1),
            (dRR, dRR1),
        ):
            np.testing.assert_array_equal(x, y)
        apart = _kernels.boxes_apart(c_lo - radii, c_hi + radii, table.lo, table.hi)
        np.testing.assert_array_equal(near, np.flatnonzero(~apart.all(axis=0)))
        side = ObstacleSide(table._centers, table._gens)
        inv_b, den0, skip, pairs, any0 = _kernels.gauge_build(
            NR, dRR, G0, radii, side.NO, side.GO0, side.dOO, side.dEO, c_lo, c_hi,
            table.lo, table.hi,
        )  # fmt: skip
        Nx, Ny, den = (np.empty(inv_b.shape) for _ in range(3))
        _kernels.gauge_table_into(NR1, dRR1, radii, G0, side.NO, side.GO0, side.dOO, side.dEO,
                                  Nx, Ny, den)  # fmt: skip
        inv, zero, anyz = _kernels.gauge_inverse(den)
        np.testing.assert_array_equal(inv_b, inv)
        np.testing.assert_array_equal(den0, zero)
        # The normals that gauge_build leaves to the sides: pair (k, o)'s are NR[k], NO[o]
        # and the axes, as the table lays them out.
        K1, O1, J = Nx.shape
        for k, o, j in rng.integers(0, (K1, O1, J), size=(20, 3)):
            assert _kernels._normal(NR, side.NO, k, o, j) == (Nx[k, o, j], Ny[k, o, j])
        assert any0 == anyz
        np.testing.assert_array_equal(pairs, np.flatnonzero(~skip.ravel()))


def _integrator_wall_problem():
    """The 5-step tube of ``x+ = x + 0.1 u`` from a 2 cm box (exact centres, constant
    generators) against a wall 0.4 m ahead, plans in ``[-1, 1]``."""
    from zonoreach.adjust.adjustment import PlanProblem
    from zonoreach.adjust.collision import PairEvaluator
    from zonoreach.sets import Zonotope

    K = 5
    J = np.zeros((K + 1, K, 2, 2))
    for k in range(K + 1):
        J[k, :k] = 0.1 * np.eye(2)
    ev = PairEvaluator([0.02 * np.eye(2)] * K, [Zonotope.box([0.45, 0.0], [0.05, 0.3])])
    return PlanProblem(
        C0=np.zeros((K + 1, 2)), J=J, lo=np.full((K, 2), -1.0), hi=np.full((K, 2), 1.0),
        evaluator=ev, dims=(0, 1),
    )  # fmt: skip


def _adjust(problem, plan, compiled_loop):
    from zonoreach.adjust.adjustment import adjust_plan

    return adjust_plan(problem, plan, time_budget=0.05, compiled_loop=compiled_loop)


def _compiling(kernel):
    """Return ``kernel`` whose first call first compiles fresh numba functions for at
    least 0.1 s (a cold cache's compile of the call's signature, in small)."""
    import numba

    calls = []

    def first_compiles(*args):
        if not calls:
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < 0.1:
                assert numba.njit(lambda x: x + 1.0)(1.0) == 2.0
        calls.append(1)
        return kernel(*args)

    return first_compiles


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
@pytest.mark.parametrize("compiled_loop", [False, True])
def test_compiling_a_kernel_never_spends_the_adjustment_budget(monkeypatch, compiled_loop):
    # On a cold numba cache the first call of a kernel with the call's argument types
    # compiles it inside `adjust_plan` (seconds); on the wall clock that spent a 50 ms
    # budget before the first step (success False, 0 iterations). The Python loop: a
    # fresh dispatcher of its step kernel, without a disk cache, compiles at its first
    # call (0.5 s), as cold. The compiled loop (whose own fresh compile takes 5 s): its
    # kernel compiles other functions at its first call.
    import numba

    straight = np.tile([1.0, 0.0], (5, 1))
    warm = _adjust(_integrator_wall_problem(), straight, compiled_loop)
    assert warm.success and warm.iterations >= 1
    if compiled_loop:
        monkeypatch.setattr(_kernels, "polyak_run", _compiling(_kernels.polyak_run))
    else:
        fresh = numba.njit(nogil=True)(_kernels.polyak_step.py_func)
        monkeypatch.setattr(_kernels, "polyak_step", fresh)
    t0 = time.perf_counter()
    cold = _adjust(_integrator_wall_problem(), straight, compiled_loop)
    wall = time.perf_counter() - t0
    if not compiled_loop:
        assert len(fresh.signatures) == 1  # it compiled inside the call ...
    assert wall > 0.05  # ... for longer than the budget
    assert cold.success and cold.iterations == warm.iterations
    np.testing.assert_allclose(cold.plan, warm.plan, rtol=0, atol=1e-12)
    assert cold.elapsed < wall - 0.05  # the compiler's time is not the search's


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_budget_clock_stops_while_numba_compiles():
    import numba

    @numba.njit
    def f(x):
        return x + 1.0

    t0, c0 = time.perf_counter(), _kernels.budget_clock()
    assert f(1.0) == 2.0  # compiles here
    wall, budget = time.perf_counter() - t0, _kernels.budget_clock() - c0
    assert wall > 0.01 and 0.0 <= budget < 0.1 * wall
    t0, c0 = time.perf_counter(), _kernels.budget_clock()
    time.sleep(0.02)  # no compiling: the two clocks agree
    assert abs((_kernels.budget_clock() - c0) - (time.perf_counter() - t0)) < 1e-3


@pytest.mark.skipif(not _kernels.available(), reason="numba kernel unavailable (warned)")
def test_compiled_lowest_is_numpys_minimum():
    """`_kernels.lowest` (the search's smallest ``v*``) is NumPy's reduction, number for
    number: infinities, a NaN anywhere, one entry, no entry, any shape and layout."""
    rng = np.random.default_rng(5)
    for _ in range(400):
        shape = tuple(int(d) for d in rng.integers(0, 6, size=int(rng.integers(1, 4))))
        v = rng.uniform(0.0, 3.0, size=shape)
        flat = v.reshape(-1)
        if flat.size:
            flat[rng.random(flat.size) < 0.3] = np.inf
            if rng.random() < 0.2:
                flat[int(rng.integers(flat.size))] = np.nan
        if rng.random() < 0.3 and v.ndim == 2:
            v = v.T  # a strided view
        want = np.minimum.reduce(v, axis=None) if v.size else np.inf
        got = _kernels.lowest(v)
        assert (np.isnan(got) and np.isnan(want)) or got == want

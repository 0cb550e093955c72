import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoreach.adjust import check_tube
from zonoreach.adjust.collision import GaugeTable, PairEvaluator
from zonoreach.sets import ConZonotope, EmptinessCertificate, Zonotope, solve_emptiness
from zonoreach.sim import Unicycle


def lp_value(R, O):
    """Independent v*: the emptiness LP of R ∩ O built by the sets layer."""
    C = R & O
    return solve_emptiness(C.A, C.b)


def random_pair(rng, touching=False):
    R = Zonotope(rng.normal(size=2), rng.normal(size=(2, int(rng.integers(1, 8)))))
    O = Zonotope(rng.normal(size=2) * 2, rng.normal(size=(2, int(rng.integers(1, 5)))) * 0.5)
    if touching:
        v = lp_value(R, O).v
        R = Zonotope(R.center, R.generators * v)
        O = Zonotope(O.center, O.generators * v)
    return R, O


@pytest.mark.parametrize("touching", [False, True])
def test_gauge_equals_lp_on_random_instances(rng, touching):
    for _ in range(1500 if not touching else 500):
        R, O = random_pair(rng, touching)
        table = GaugeTable([R.generators], O.center[None], [O.generators])
        v, _, lam = table.evaluate(R.center[None])
        res = lp_value(R, O)
        assert v[0, 0] == pytest.approx(res.v, rel=1e-9, abs=1e-9)
        if touching:
            assert v[0, 0] == pytest.approx(1.0, abs=1e-9)
            assert not res.empty  # touching sets intersect
        cert = EmptinessCertificate(kind="dual", lam=lam[0, 0], z=None)
        assert cert.verify(R & O) == (v[0, 0] > 1 + 1e-9)


def test_gauge_gradient_matches_finite_differences(rng):
    checked = 0
    for _ in range(300):
        R, O = random_pair(rng)
        table = GaugeTable([R.generators], O.center[None], [O.generators])
        v, g, _ = table.evaluate(R.center[None])
        h = 1e-6
        fd = np.zeros(2)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            fd[i] = (lp_value(R + e, O).v - lp_value(R - e, O).v) / (2 * h)
        # Skip ties (non-differentiable points), detected by one-sided differences.
        fwd = np.array([(lp_value(R + h * e, O).v - v[0, 0]) / h for e in np.eye(2)])
        if np.max(np.abs(fwd - fd)) > 1e-4:
            continue
        np.testing.assert_allclose(g[0, 0], fd, atol=1e-5)
        checked += 1
    assert checked > 250


def test_degenerate_sets(rng):
    # Flat reach set (all generators parallel) and a point obstacle.
    R = Zonotope([0.0, 0.0], [[1.0, 2.0], [1.0, 2.0]])
    for c in ([1.0, 1.0], [3.0, 3.0], [1.0, 1.1], [0.0, 0.0]):
        O = Zonotope.point(c)
        v, _, _ = GaugeTable([R.generators], O.center[None], [O.generators]).evaluate(
            R.center[None]
        )
        res = lp_value(R, O)
        assert (v[0, 0] > 1) == res.empty
        if np.isfinite(res.v):
            assert v[0, 0] == pytest.approx(res.v, abs=1e-9)


def polygons_intersect(P, Q):
    """Separating-axis test for convex polygons given by vertices."""
    for poly in (P, Q):
        edges = np.roll(poly, -1, axis=0) - poly
        for n in np.stack([-edges[:, 1], edges[:, 0]], axis=1):
            if np.max(P @ n) < np.min(Q @ n) - 1e-9 or np.max(Q @ n) < np.min(P @ n) - 1e-9:
                return False
    return True


def test_conzonotope_obstacles_use_lp_and_agree_with_polygon_geometry(rng):
    for _ in range(100):
        R = Zonotope(rng.normal(size=2), rng.normal(size=(2, 3)) * 0.5)
        V = rng.normal(size=(5, 2)) * 0.6 + rng.normal(size=2)
        from scipy.spatial import ConvexHull

        V = V[ConvexHull(V).vertices]
        O = ConZonotope.from_polygon(V)
        ev = PairEvaluator([R.generators], [O])
        v, _, _, method = ev.evaluate(R.center[None])
        assert method[0, 0] == "lp"
        assert (v[0, 0] <= 1 + 1e-7) == polygons_intersect(R.vertices(), V) or abs(
            v[0, 0] - 1
        ) < 1e-6


def test_check_tube_auto_equals_lp_and_certificates_verify(unicycle_lipschitz):
    rng = np.random.default_rng(5)
    robot = Unicycle()
    for _ in range(10):
        R0 = Zonotope.box(
            robot.state_from_pose(0, 0, rng.uniform(-3, 3)), [0.01, 0.01, 0.001, 0.001]
        )
        plan = np.column_stack([rng.uniform(0, 0.5, 5), rng.uniform(-0.5, 0.5, 5)])
        tube = unicycle_lipschitz.reach(R0, plan)
        obs = [Zonotope.box(rng.uniform(-1, 1, 2), rng.uniform(0.05, 0.3, 2)) for _ in range(4)]
        fast = check_tube(tube, obs)
        slow = check_tube(tube, obs, method="lp")
        finite = np.isfinite(slow.v)
        np.testing.assert_allclose(fast.v[finite], slow.v[finite], rtol=1e-7, atol=1e-8)
        assert np.all(fast.v[~finite] > 1)
        assert fast.verify()
        for i in range(fast.v.shape[0]):
            for o in range(len(obs)):
                cert = fast.certificate(i, o)
                if cert is None:
                    continue
                R = tube.sets[int(fast.steps[i])].project((0, 1))
                assert cert.verify(R & obs[o])
                tampered = EmptinessCertificate(kind="dual", lam=-cert.lam, z=None)
                assert not tampered.verify(R & obs[o])


def test_last_set_is_checked(unicycle_lipschitz):
    robot = Unicycle()
    R0 = Zonotope.box(robot.state_from_pose(0, 0, 0), [0.01, 0.01, 0.001, 0.001])
    plan = np.tile([0.0, 0.0], (4, 1))
    tube = unicycle_lipschitz.reach(R0, plan)
    last = tube.sets[-1].project((0, 1))
    # An obstacle that touches only the last (largest) set.
    r_prev = np.abs(tube.sets[-2].generators[:2]).sum(axis=1)[0]
    r_last = np.abs(last.generators).sum(axis=1)[0]
    assert r_last > r_prev
    d = last.support([1.0, 0.0]) - 0.5 * (r_last - r_prev)
    ob = Zonotope.box([d + 0.05, tube.sets[-1].center[1]], [0.05, 0.01])
    report = check_tube(tube, [ob])
    assert not report.safe
    assert report.disjoint[:-1].all() and not report.disjoint[-1, 0]


def test_check_tube_errors(unicycle_lipschitz):
    robot = Unicycle()
    tube = unicycle_lipschitz.reach(
        Zonotope.box(robot.state_from_pose(0, 0, 0), [0.01] * 4), np.zeros((2, 2))
    )
    with pytest.raises(TypeError, match="obstacles"):
        check_tube(tube, [np.eye(2)])
    with pytest.raises(ValueError, match="obstacles"):
        check_tube(tube, [Zonotope.box([0, 0, 0], [1, 1, 1])])
    with pytest.raises(TypeError, match="tube"):
        check_tube("tube", [])
    assert check_tube(tube, []).safe


def test_pair_evaluator_values_match_lp_on_unskipped_pairs(rng):
    # The adjustment loop's fast path evaluates only pairs the box pre-filter cannot rule
    # out; those must equal the LP, and the skipped ones must be truly disjoint.
    for _ in range(40):
        K, O = int(rng.integers(1, 6)), int(rng.integers(1, 7))
        tube = [rng.normal(size=(2, int(rng.integers(1, 6)))) * 0.3 for _ in range(K)]
        obstacles = [
            Zonotope(rng.uniform(-3, 3, 2), rng.normal(size=(2, int(rng.integers(1, 4)))) * 0.3)
            for _ in range(O)
        ]
        lo = rng.uniform(-1.5, 0.0, (K, 2))
        hi = lo + rng.uniform(0.0, 1.5, (K, 2))
        ev = PairEvaluator(tube, obstacles, center_lo=lo, center_hi=hi)
        centers = rng.uniform(lo, hi)
        v, grad = ev.values(centers)
        v_full, g_full, _, _ = ev.evaluate(centers)
        np.testing.assert_array_equal(np.isinf(v), ev.skip)
        np.testing.assert_allclose(v[~ev.skip], v_full[~ev.skip], rtol=1e-12)
        np.testing.assert_allclose(grad, g_full, atol=1e-12)
        for k in range(K):
            R = Zonotope(centers[k], tube[k])
            for o, ob in enumerate(obstacles):
                res = lp_value(R, ob)
                if ev.skip[k, o]:
                    assert res.v > 1.0  # a skipped pair is a proven-disjoint one
                else:
                    assert v[k, o] == pytest.approx(res.v, rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------------------------------
# "safe" implies a verified certificate and exact disjointness, at every scale and for
# degenerate sets (checked in exact rational arithmetic, without any floating point)
# ---------------------------------------------------------------------------------------


def _tube_of(R):
    """Return a one-step `ReachTube` whose checked set R_1 is the 2-D zonotope R."""
    from zonoreach.datadriven.reach import AffineModel, ReachTube, TubeCoverage

    model = AffineModel(np.zeros(2), np.eye(2), np.eye(2), np.zeros(2))
    cov = TubeCoverage(np.zeros(4), 0.0, ())
    centers = np.array([R.center, R.center])
    return ReachTube((R, R), np.zeros((1, 2)), centers, np.zeros((2, 1, 2, 2)), model, cov)


def _exact_support(n, pieces):
    """Return max over the set of n . x, in Fractions; ``pieces`` = ("zono", c, G) or
    ("poly", V) with every entry a Fraction."""
    if pieces[0] == "zono":
        _, c, G = pieces
        return n[0] * c[0] + n[1] * c[1] + sum(abs(n[0] * g[0] + n[1] * g[1]) for g in G)
    return max(n[0] * x + n[1] * y for x, y in pieces[1])


def _exact_pieces(S):
    """Return the exact rational description of a Zonotope or a from_polygon ConZonotope."""
    from fractions import Fraction as F

    if isinstance(S, Zonotope):
        c = [F(float(x)) for x in S.center]
        G = [(F(float(a)), F(float(b))) for a, b in S.generators.T]
        return ("zono", c, G)
    return ("poly", [(F(float(x)), F(float(y))) for x, y in S._poly])


def exactly_disjoint(R, O):
    """Separating-axis test on the exact sets (Fractions): True iff R and O are disjoint.

    The Minkowski difference R - O is a convex polygon (maybe a segment or a point) whose
    edge normals are perpendicular to a generator of R or an edge of O; for a segment the
    direction itself, and for a point an axis, also separate. Every direction gives a valid
    test, so the candidate set below is complete and the answer exact.
    """
    from fractions import Fraction as F

    PR, PO = _exact_pieces(R), _exact_pieces(O)
    dirs = [(F(1), F(0)), (F(0), F(1))]
    for P in (PR, PO):
        if P[0] == "zono":
            dirs += list(P[2])
        else:
            V = P[1]
            dirs += [
                (V[i][0] - V[j][0], V[i][1] - V[j][1]) for i in range(len(V)) for j in range(i)
            ]
    cand = []
    for a, b in dirs:
        if a or b:
            cand += [(a, b), (-b, a)]
    for n in cand:
        m = (-n[0], -n[1])
        if _exact_support(n, PR) < -_exact_support(m, PO):  # max_R n.x < min_O n.x
            return True
        if _exact_support(n, PO) < -_exact_support(m, PR):
            return True
    return False


class _Poly(ConZonotope):
    """A from_polygon ConZonotope that remembers its vertices (for the exact check)."""

    __slots__ = ("_poly",)


def _triangle(V):
    C = ConZonotope.from_polygon(V)
    T = object.__new__(_Poly)
    T._c, T._G, T._A, T._b = C._c, C._G, C._A, C._b
    T._poly = np.array(V, dtype=float)
    return T


_KINDS = ("general", "flat", "point", "box", "segment", "tiny-box")


def _shape(kind, rng, s, c):
    """Return a 2-D zonotope of the given kind, size ``s``, centre ``c``."""
    if kind == "general":
        return Zonotope(c, rng.uniform(-1, 1, (2, int(rng.integers(1, 5)))) * s)
    if kind == "flat":  # every generator parallel (a segment), in a random direction
        u = rng.normal(size=2)
        return Zonotope(c, np.outer(u / np.linalg.norm(u), rng.uniform(0.1, 1, 3)) * s)
    if kind == "point":
        return Zonotope.point(c)
    if kind == "box":
        return Zonotope.box(c, rng.uniform(0.1, 1, 2) * s)
    if kind == "segment":  # axis-aligned (parallel segments are the hard case)
        return Zonotope(c, np.array([[1.0], [0.0]]) * rng.uniform(0.1, 1) * s)
    return Zonotope.box(c, np.full(2, 1e-14) * s)


@settings(max_examples=200)
@given(
    seed=st.integers(0, 2**32 - 1),
    log_scale=st.integers(-9, 9),
    kinds=st.tuples(st.sampled_from(_KINDS), st.sampled_from((*_KINDS, "triangle"))),
    squeeze=st.sampled_from((None, 1e-13, 1e-10, 1e-7, 1e-3, 0.3)),
)
def test_safe_implies_verified_and_exactly_disjoint(seed, log_scale, kinds, squeeze):
    rng = np.random.default_rng(seed)
    s = 10.0**log_scale
    base = rng.uniform(-3, 3, 2) * s * 10.0 ** rng.integers(0, 4)  # away from the origin too
    R = _shape(kinds[0], rng, s, base)
    if kinds[1] == "triangle":
        V = base + rng.uniform(-1.5, 1.5, (3, 2)) * s
        O = _triangle(V)
    else:
        O = _shape(kinds[1], rng, s, base + rng.uniform(-1.5, 1.5, 2) * s)
    if squeeze is not None and kinds[1] != "triangle":
        # Move O along the centre line to v* = 1 +- squeeze: the near-touching cases.
        v = check_tube(_tube_of(R), [O], method="lp").v[0, 0]
        if np.isfinite(v) and v > 0:
            f = (1.0 + squeeze * rng.choice([-1.0, 1.0])) / v
            O = Zonotope(R.center + f * (O.center - R.center), O.generators)
    disjoint = exactly_disjoint(R, O)
    for method in ("auto", "lp"):
        report = check_tube(_tube_of(R), [O], method=method)
        if report.safe:
            assert disjoint, (method, kinds)
            assert report.verify(), (method, kinds)
        elif kinds == ("box", "box") and squeeze in (None, 0.3):
            # Completeness where it is decidable: boxes clearly apart are proven so.
            lo = np.maximum(R.interval().lo, O.interval().lo)
            hi = np.minimum(R.interval().hi, O.interval().hi)
            assert not np.any(lo - hi > 0.05 * s), (method, report.v)


def test_issue_13_extreme_shapes():
    # An interior point of a very flat parallelogram is not "safe" (it was: merging the two
    # nearly parallel generators made the set a segment).
    R = Zonotope([0.0, 0.0], [[1.0, 1.0], [0.0, 1e-12]])
    P = Zonotope.point([0.5, 0.5e-12])
    assert not exactly_disjoint(R, P)
    for method in ("auto", "lp"):
        assert not check_tube(_tube_of(R), [P], method=method).safe
    # Overlapping boxes of half-width <= 1e-14 are boxes, not points.
    for h in (1e-14, 1e-15, 1e-300):
        A, B = Zonotope.box([0.0, 0.0], [h, h]), Zonotope.box([h, 0.0], [h, h])
        for method in ("auto", "lp"):
            assert not check_tube(_tube_of(A), [B], method=method).safe
        # ... and the same boxes apart are proven disjoint, with certificates that verify.
        C = Zonotope.box([2.5 * h, 0.0], [h, h])
        report = check_tube(_tube_of(A), [C])
        assert report.safe and report.verify()
    # Two distinct points, and two parallel segments, are disjoint, with a Farkas-type
    # certificate that verifies; coinciding points are not.
    for R, O in (
        (Zonotope.point([0.0, 0.0]), Zonotope.point([0.0, 1e-13])),
        (Zonotope([0.0, 0.0], [[1.0], [0.0]]), Zonotope([0.0, 1e-13], [[1.0], [0.0]])),
    ):
        report = check_tube(_tube_of(R), [O])
        assert report.safe and report.verify()
    assert not check_tube(_tube_of(Zonotope.point([1.0, 2.0])), [Zonotope.point([1.0, 2.0])]).safe


@pytest.mark.parametrize("scale", [1e-9, 1e-6, 1.0, 1e9, 1e12])
def test_verdicts_do_not_depend_on_the_units(scale):
    # The same pairs in nanometres, metres and gigametres: the same verdicts, all verified.
    rng = np.random.default_rng(3)
    verdicts = []
    for _ in range(30):
        R = Zonotope(rng.normal(size=2), rng.normal(size=(2, 3)) * 0.4)
        O = Zonotope(rng.normal(size=2) * 2, rng.normal(size=(2, 2)) * 0.3)
        T = _triangle(rng.normal(size=(3, 2)) + 2.0)
        Rs = Zonotope(R.center * scale, R.generators * scale)
        Os = Zonotope(O.center * scale, O.generators * scale)
        Ts = _triangle(T._poly * scale)
        report = check_tube(_tube_of(Rs), [Os, Ts])
        assert report.verify()
        ref = check_tube(_tube_of(R), [O, T])
        # Unit scale and this scale agree, except within 1e-6 of touching.
        clear = np.abs(ref.v - 1.0) > 1e-6
        np.testing.assert_array_equal(report.disjoint[clear], ref.disjoint[clear])
        verdicts.append(report.disjoint)
    assert 5 < np.sum(verdicts) < 55  # both outcomes occur


@pytest.mark.parametrize(
    ("kwargs", "exc", "name"),
    [
        ({"dims": (0, 5)}, ValueError, "dims"),  # out of range: was a bare IndexError
        ({"dims": (1, 1)}, ValueError, "distinct"),  # was a silent "safe"
        ({"dims": (0, 0)}, ValueError, "distinct"),
        ({"dims": (-1, 0)}, ValueError, "dims"),
        ({"dims": (0,)}, ValueError, "dims"),
        ({"dims": (0, 1, 2)}, ValueError, "dims"),
        ({"dims": (0.0, 1.0)}, ValueError, "dims"),
        ({"dims": (True, False)}, ValueError, "dims"),
        ({"dims": "01"}, TypeError, "dims"),
        ({"dims": None}, TypeError, "dims"),
        ({"steps": [99]}, ValueError, "steps"),  # was a bare IndexError
        ({"steps": [-1]}, ValueError, "steps"),
        ({"steps": []}, ValueError, "steps"),
        ({"steps": [1.5]}, TypeError, "steps"),
        ({"steps": [True]}, TypeError, "steps"),
        ({"steps": [[1]]}, ValueError, "steps"),
        ({"steps": "1"}, ValueError, "steps"),
        ({"method": "exact"}, ValueError, "method"),
        ({"backend": "glpk"}, ValueError, "backend"),
    ],
)
def test_check_tube_rejects_bad_dims_steps_method_backend(unicycle_lipschitz, kwargs, exc, name):
    robot = Unicycle()
    tube = unicycle_lipschitz.reach(
        Zonotope.box(robot.state_from_pose(0, 0, 0), [0.01] * 4), np.zeros((2, 2))
    )
    wall = [Zonotope.box([0.3, 0.0], [0.02, 0.2])]
    with pytest.raises(exc, match=name):
        check_tube(tube, wall, **kwargs)
    # The valid neighbours work: other distinct in-range dims, in-range steps.
    assert check_tube(tube, wall, dims=(1, 0), steps=[0, 2]).v.shape == (2, 1)


def test_collision_classes_validate_their_arguments():
    from zonoreach.adjust.collision import LPTable, TubeSide

    box = [Zonotope.box([1.5, 0.0], [0.2, 0.2])]
    good = [0.1 * np.eye(2)]
    bad_gens = [
        ([np.full((2, 2), np.nan)], ValueError, "finite"),
        ([np.eye(2) * 1j], TypeError, "complex"),
        ([np.eye(3)], ValueError, "2 rows"),
        ([None], TypeError, "tube_generators"),
        (np.eye(2), TypeError, "tube_generators"),
    ]
    for gens, exc, msg in bad_gens:
        for make in (
            lambda g: TubeSide(g),
            lambda g: GaugeTable(g, np.array([[1.5, 0.0]]), [0.2 * np.eye(2)]),
            lambda g: PairEvaluator(g, box),
            lambda g: LPTable(g, [box[0].to_conzonotope()]),
        ):
            with pytest.raises(exc, match=msg):
                make(gens)
    with pytest.raises(ValueError, match="merge"):
        TubeSide(good, merge="exact")
    with pytest.raises(ValueError, match="obstacle_centers"):
        GaugeTable(good, np.array([[1.5, 0.0, 0.0]]), [0.2 * np.eye(2)])
    with pytest.raises(ValueError, match="obstacle_generators"):
        GaugeTable(good, np.array([[1.5, 0.0]]), [np.full((2, 1), np.inf)])
    with pytest.raises(TypeError, match=r"obstacles\[0\]"):
        PairEvaluator(good, [np.eye(2)])
    with pytest.raises(TypeError, match=r"obstacles\[0\] must be a ConZonotope"):
        LPTable(good, box)
    with pytest.raises(ValueError, match="center_lo and center_hi"):
        PairEvaluator(good, box, center_lo=np.zeros((1, 2)))
    with pytest.raises(ValueError, match="centers"):
        PairEvaluator(good, box, center_lo=np.zeros((2, 2)), center_hi=np.zeros((2, 2)))
    table = GaugeTable(good, np.array([[1.5, 0.0]]), [0.2 * np.eye(2)])
    with pytest.raises(ValueError, match="centers"):
        table.evaluate(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="tol"):
        table.certify(np.zeros((1, 2)), np.zeros((1, 1, 2)), tol=float("nan"))
    with pytest.raises(ValueError, match="lam"):
        table.certify(np.zeros((1, 2)), np.zeros((2, 2)))
    report = check_tube(_tube_of(Zonotope(np.zeros(2), good[0])), box)
    with pytest.raises(ValueError, match=r"\bi\b"):
        report.certificate(9, 0)
    with pytest.raises(ValueError, match=r"\bo\b"):
        report.certificate(0, -1)
    # Results are read-only.
    for arr in (report.v, report.grad, report.steps, report.method, report.lam[0][0]):
        assert not arr.flags.writeable


def test_batched_certificates_agree_with_the_per_pair_check(rng):
    # `GaugeTable.certify` is the vectorised `EmptinessCertificate.verify`: whenever it
    # accepts, the independent per-pair check accepts too (it is stricter by its guard).
    agree = accepted = 0
    for _ in range(300):
        s = 10.0 ** rng.integers(-9, 10)
        R, O = random_pair(rng, touching=bool(rng.integers(2)))
        R = Zonotope(R.center * s, R.generators * s * (1 + rng.choice([-1, 1]) * 1e-9))
        O = Zonotope(O.center * s, O.generators * s)
        table = GaugeTable([R.generators], O.center[None], [O.generators])
        v, _, lam = table.evaluate(R.center[None])
        batch = bool(table.certify(R.center[None], lam)[0, 0])
        single = EmptinessCertificate("dual", lam[0, 0], None).verify(R & O)
        assert single or not batch
        agree += batch == single
        accepted += batch
    assert accepted > 50 and agree > 280


def test_stacked_tube_side_gives_the_gauge_of_the_reference_table():
    # `TubeSide._from_stack` (sorted generators, cumulative-sum denominators, the filter's
    # route) against `GaugeTable` built from the generators as given (merged normals,
    # direct sums): the same v* at random centres, for sets with parallel, flat and zero
    # (padding) generators, and its certificates pass the per-pair check.
    from zonoreach.adjust.collision import ObstacleSide, TubeSide

    rng = np.random.default_rng(5)
    for trial in range(20):
        K = 4
        mats = []
        for _ in range(K):
            p = int(rng.integers(1, 9))
            G = rng.normal(size=(2, p)) * rng.uniform(0.01, 0.3)
            if p > 2 and trial % 2:
                G[:, 1] = 2.5 * G[:, 0]  # parallel
                G[1, 2] = 0.0  # axis-aligned
            if trial % 5 == 0:
                G[1] = 0.0  # a flat set
            mats.append(G)
        width = max(G.shape[1] for G in mats) + 2
        G0 = np.zeros((K, 2, width))
        for k, G in enumerate(mats):
            G0[k, :, : G.shape[1]] = G
        obs = [
            Zonotope(rng.normal(size=2), rng.normal(size=(2, int(rng.integers(1, 4)))) * 0.2)
            for _ in range(3)
        ]
        oc = np.array([o.center for o in obs])
        og = [o.generators for o in obs]
        fast = GaugeTable._from_sides(TubeSide._from_stack(G0), ObstacleSide(oc, og))
        ref = GaugeTable(mats, oc, og)
        for _ in range(5):
            c = rng.normal(size=(K, 2))
            v, _, lam = fast.evaluate(c)
            v_ref, _, _ = ref.evaluate(c)
            np.testing.assert_allclose(v, v_ref, rtol=1e-12, atol=1e-12)
            ok = fast.certify(c, lam)
            assert np.all(ok <= (v > 1))  # a certificate only where the pair is disjoint
            for k in range(K):
                for o in range(3):
                    if ok[k, o]:
                        R = Zonotope(c[k], mats[k])
                        cert = EmptinessCertificate(kind="dual", lam=lam[k, o], z=None)
                        assert cert.verify(R & obs[o])

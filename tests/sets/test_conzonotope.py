import numpy as np
import pytest
from matplotlib.path import Path
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from zonoreach.sets import ConZonotope, Interval, Zonotope


def random_zono(rng, n=2, p=None, scale=1.0):
    p = p if p is not None else int(rng.integers(1, 5))
    return Zonotope(rng.normal(size=n) * scale, rng.normal(size=(n, p)))


def polygon(Z):
    return Path(Z.vertices())


def test_intersection_contains_exactly_points_in_both(rng):
    for _ in range(40):
        Z1, Z2 = random_zono(rng), random_zono(rng, scale=0.5)
        C = Z1 & Z2
        P = rng.normal(size=(60, 2)) * 1.5
        in_both = Z1.contains(P, tol=0.0) & Z2.contains(P, tol=0.0)
        got = C.contains(P, tol=1e-9)
        # Points within 1e-7 of a boundary may go either way numerically.
        near = np.abs(Z1.contains(P, tol=1e-6) ^ Z1.contains(P, tol=-1e-6)) | np.abs(
            Z2.contains(P, tol=1e-6) ^ Z2.contains(P, tol=-1e-6)
        )
        assert np.array_equal(got[~near], in_both[~near])


def test_intersection_samples_lie_in_both(rng):
    for _ in range(20):
        Z1, Z2 = random_zono(rng), random_zono(rng, scale=0.3)
        C = Z1 & Z2
        if C.is_empty():
            continue
        S = C.sample(50, rng)
        assert np.all(Z1.contains(S, tol=1e-6)) and np.all(Z2.contains(S, tol=1e-6))


def test_conzonotope_vertices_match_polygon_clipping(rng):
    # Independent computation: intersection polygon of two zonotopes via halfplane clipping
    # (Sutherland-Hodgman) of one polygon by the other's edges.
    def clip(subject, clipper):
        out = subject
        m = len(clipper)
        for i in range(m):
            a, b = clipper[i], clipper[(i + 1) % m]
            inp, out = out, []
            if len(inp) == 0:
                break

            def inside(p, a=a, b=b):
                return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0

            for j in range(len(inp)):
                cur, prev = inp[j], inp[j - 1]
                if inside(cur):
                    if not inside(prev):
                        out.append(_seg_intersect(prev, cur, a, b))
                    out.append(cur)
                elif inside(prev):
                    out.append(_seg_intersect(prev, cur, a, b))
        return np.array(out)

    for _ in range(30):
        Z1 = random_zono(rng, p=3)
        Z2 = random_zono(rng, p=3, scale=0.4)
        ref = clip(list(Z1.vertices()), list(Z2.vertices()))
        C = Z1 & Z2
        if len(ref) < 3 or ConvexHull(ref).volume < 1e-6:
            continue
        assert C.area() == pytest.approx(ConvexHull(ref).volume, rel=1e-6, abs=1e-8)


def _seg_intersect(p, q, a, b):
    p, q, a, b = map(np.asarray, (p, q, a, b))
    r, s = q - p, b - a
    t = ((a[0] - p[0]) * s[1] - (a[1] - p[1]) * s[0]) / (r[0] * s[1] - r[1] * s[0])
    return p + t * r


def test_halfspace_intersection_matches_sampling(rng):
    for _ in range(20):
        Z = random_zono(rng, p=4)
        h, f = rng.normal(size=2), float(rng.normal())
        C = Z.intersect_halfspace(h, f)
        P = Z.sample(100, rng)
        expected = P @ h <= f
        got = C.contains(P, tol=1e-9)
        margin = np.abs(P @ h - f) > 1e-6
        assert np.array_equal(got[margin], expected[margin])


def test_halfspace_that_misses_is_empty_and_one_that_covers_is_identity():
    Z = Zonotope([0.0, 0.0], np.eye(2))
    assert Z.intersect_halfspace([1.0, 0.0], -2.0).is_empty()
    C = Z.to_conzonotope()
    assert C.intersect_halfspace([1.0, 0.0], 5.0) is C


def test_from_polygon_round_trip(rng):
    for _ in range(10):
        P = rng.normal(size=(7, 2))
        hull = ConvexHull(P)
        C = ConZonotope.from_polygon(P[hull.vertices])
        assert C.area() == pytest.approx(hull.volume, rel=1e-7)
        Q = rng.normal(size=(50, 2))
        inside = Path(P[hull.vertices]).contains_points(Q)
        assert np.array_equal(C.contains(Q), inside)


def test_support_against_joint_factor_lp(rng):
    for _ in range(10):
        Z1 = random_zono(rng, p=4)
        Z2 = Zonotope(Z1.sample(1, rng)[0], rng.normal(size=(2, 3)))  # centre inside Z1
        C = Z1 & Z2
        for d in rng.normal(size=(4, 2)):
            # Independent formulation: maximise d.x over x = c1 + G1 a = c2 + G2 b.
            c = np.concatenate([-(d @ Z1.generators), np.zeros(3)])
            A_eq = np.concatenate([Z1.generators, -Z2.generators], axis=1)
            res = linprog(c, A_eq=A_eq, b_eq=Z2.center - Z1.center, bounds=[(-1, 1)] * 7)
            assert res.status == 0
            assert C.support(d) == pytest.approx(d @ Z1.center - res.fun, abs=1e-7)
            x = C.support_point(d)
            assert d @ x == pytest.approx(C.support(d), abs=1e-7)
            assert bool(C.contains(x, tol=1e-7))


def test_algebra_and_interval():
    C = ConZonotope([0.0, 0.0], np.eye(2), [[1.0, 1.0]], [0.0])
    assert (C + [1.0, 1.0]).center.tolist() == [1.0, 1.0]
    D = np.array([[2.0, 0.0], [0.0, 1.0]]) @ C
    assert D.interval() == Interval([-2.0, -1.0], [2.0, 1.0])
    assert (C + Zonotope([0.0, 0.0], [[0.5], [0.0]])).n_generators == 3
    assert C.cartesian(Zonotope([1.0], [[1.0]])).dim == 3
    assert (-C).interval() == C.interval()
    assert C.project([0]).interval() == Interval([-1.0], [1.0])


def test_bad_input():
    with pytest.raises(ValueError, match="A"):
        ConZonotope([0.0, 0.0], np.eye(2), [[1.0, 1.0, 1.0]], [0.0])
    with pytest.raises(ValueError, match="b"):
        ConZonotope([0.0, 0.0], np.eye(2), [[1.0, 1.0]], [0.0, 1.0])
    with pytest.raises(ValueError, match="A"):
        ConZonotope([0.0, 0.0], np.eye(2), [[1.0, np.nan]], [0.0])
    with pytest.raises(ValueError, match="empty"):
        Zonotope([0.0, 0.0], np.eye(2)).intersect_halfspace([1.0, 0.0], -2.0).sample(3)


def test_contains_nd_against_linprog(rng):
    C = Zonotope(rng.normal(size=3), rng.normal(size=(3, 4))) & Zonotope(
        rng.normal(size=3) * 0.2, rng.normal(size=(3, 4))
    )
    P = rng.normal(size=(15, 3))
    for x, got in zip(P, C.contains(P), strict=True):
        A = np.concatenate([C.generators, C.A])
        b = np.concatenate([x - C.center, C.b])
        res = linprog(np.zeros(C.n_generators), A_eq=A, b_eq=b, bounds=[(-1, 1)] * C.n_generators)
        assert got == (res.status == 0)

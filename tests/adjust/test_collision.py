import numpy as np
import pytest

from zonoreach.adjust import GaugeTable, check_tube
from zonoreach.adjust.collision import PairEvaluator
from zonoreach.datadriven import LipschitzReach
from zonoreach.sets import ConZonotope, EmptinessCertificate, Zonotope, solve_emptiness
from zonoreach.sim import Unicycle, collect_data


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


@pytest.fixture(scope="module")
def model():
    robot = Unicycle()
    ds = collect_data(robot, 600, rng=0)
    return LipschitzReach.fit(ds, Zonotope.box(*robot.noise_box), invariant_dims=(0, 1))


def test_check_tube_auto_equals_lp_and_certificates_verify(model):
    rng = np.random.default_rng(5)
    robot = Unicycle()
    for _ in range(10):
        R0 = Zonotope.box(
            robot.state_from_pose(0, 0, rng.uniform(-3, 3)), [0.01, 0.01, 0.001, 0.001]
        )
        plan = np.column_stack([rng.uniform(0, 0.5, 5), rng.uniform(-0.5, 0.5, 5)])
        tube = model.reach(R0, plan)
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


def test_last_set_is_checked(model):
    robot = Unicycle()
    R0 = Zonotope.box(robot.state_from_pose(0, 0, 0), [0.01, 0.01, 0.001, 0.001])
    plan = np.tile([0.0, 0.0], (4, 1))
    tube = model.reach(R0, plan)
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


def test_check_tube_errors(model):
    robot = Unicycle()
    tube = model.reach(Zonotope.box(robot.state_from_pose(0, 0, 0), [0.01] * 4), np.zeros((2, 2)))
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

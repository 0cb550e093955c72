"""Tests for zonoreach.sim.world against brute-force geometry (dense sampling, hulls, LPs)."""

from __future__ import annotations

import itertools

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from zonoreach.observation import Observation
from zonoreach.sets import ConZonotope, Zonotope
from zonoreach.sim.geometry import Obstacle, footprint_zonotope
from zonoreach.sim.lidar import Lidar, observe
from zonoreach.sim.plotting import plot_world
from zonoreach.sim.world import World

N_PER_EDGE = 2001


# ---------------------------------------------------------------------- brute force helpers
def random_convex(rng: np.random.Generator, center: np.ndarray, size: float) -> np.ndarray:
    """Vertices (CCW) of the hull of random points around ``center``."""
    while True:
        P = center + rng.uniform(-size, size, size=(int(rng.integers(3, 12)), 2))
        hull = ConvexHull(P)
        if hull.volume > 0.05 * size**2:
            return P[hull.vertices]


def boundary_samples(V: np.ndarray) -> tuple[np.ndarray, float]:
    """Dense points on a closed polygon's boundary and the largest sample spacing."""
    A, B = V, np.roll(V, -1, axis=0)
    s = np.linspace(0.0, 1.0, N_PER_EDGE)
    S = (A[:, None, :] + s[None, :, None] * (B - A)[:, None, :]).reshape(-1, 2)
    h = float(np.hypot(*(B - A).T).max() / (N_PER_EDGE - 1))
    return S, h


def brute_signed_distance(points: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, float]:
    S, h = boundary_samples(V)
    d = np.sqrt(((points[:, None, :] - S[None, :, :]) ** 2).sum(-1)).min(axis=1)
    inside = Path(np.vstack([V, V[:1]]), closed=True).contains_points(points)
    return np.where(inside, -d, d), h


def zonotope_hull(c: np.ndarray, G: np.ndarray) -> ConvexHull:
    """Hull of all 2^p corner points of a zonotope (independent of its vertex code)."""
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=G.shape[1])))
    return ConvexHull(c + signs @ G.T)


def in_hull(hull: ConvexHull, P: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    return np.all(P @ hull.equations[:, :2].T + hull.equations[:, 2] <= tol, axis=1)


def lp_support(C: ConZonotope, d: np.ndarray) -> float:
    """max d.x over a ConZonotope by scipy's LP (independent of zonoreach.sets)."""
    p = C.n_generators
    res = linprog(
        -(C.generators.T @ d),
        A_eq=C.A if C.n_constraints else None,
        b_eq=C.b if C.n_constraints else None,
        bounds=[(-1.0, 1.0)] * p,
        method="highs",
    )
    assert res.status == 0
    return float(d @ C.center - res.fun)


def unit_directions(k: int) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False) + 0.0123
    return np.stack([np.cos(a), np.sin(a)], axis=1)


# ---------------------------------------------------------------------- Obstacle
def test_box_vertices_and_properties() -> None:
    o = Obstacle.box([1.0, -2.0], [0.5, 0.25], name="b")
    assert o.kind == "box" and o.name == "b"
    np.testing.assert_array_equal(
        o.vertices, [[0.5, -2.25], [1.5, -2.25], [1.5, -1.75], [0.5, -1.75]]
    )
    np.testing.assert_allclose(o.center, [1.0, -2.0])
    np.testing.assert_allclose(o.halfwidth, [0.5, 0.25])
    assert o.area == pytest.approx(0.5)
    assert not o.vertices.flags.writeable
    Z = o.to_zonotope()
    np.testing.assert_allclose(Z.generators, np.diag([0.5, 0.25]))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_polygon_sorted_ccw_from_any_order(seed: int) -> None:
    rng = np.random.default_rng(seed)
    V = random_convex(rng, np.zeros(2), 1.0)  # scipy gives CCW order in 2-D
    o = Obstacle.polygon(V[rng.permutation(len(V))])
    assert o.n_vertices == len(V)
    start = int(np.argmin(np.abs(V - o.vertices[0]).sum(axis=1)))
    np.testing.assert_allclose(o.vertices, np.roll(V, -start, axis=0))
    assert o.area == pytest.approx(ConvexHull(V).volume)
    assert o.halfwidth is None


def test_polygon_collinear_vertex_dropped() -> None:
    o = Obstacle.polygon([[0, 0], [1, 0], [2, 0], [2, 2], [0, 2]])
    assert o.n_vertices == 4
    assert o.area == pytest.approx(4.0)


@pytest.mark.parametrize(
    ("vertices", "match"),
    [
        ([[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]], "not convex"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "duplicate"),
        ([[0, 0], [1, 1], [2, 2]], "collinear"),
        ([[0, 0], [1, 0]], "at least 3"),
        ([[0, 0], [1, 0], [np.nan, 1]], "finite"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "columns"),
        ([[1, 1], [1, 1], [1, 1]], "degenerate"),
    ],
)
def test_polygon_rejects_bad_vertices(vertices: list, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Obstacle.polygon(vertices)


def test_obstacle_argument_errors() -> None:
    with pytest.raises(ValueError, match="halfwidth"):
        Obstacle.box([0, 0], [1.0, 0.0])
    with pytest.raises(ValueError, match="center"):
        Obstacle.box([0, 0, 0], [1.0, 1.0])
    with pytest.raises(ValueError, match="axis-aligned"):
        Obstacle([[0, 0], [1, 0], [0, 1]], kind="box")
    with pytest.raises(ValueError, match="kind"):
        Obstacle([[0, 0], [1, 0], [0, 1]], kind="circle")
    with pytest.raises(TypeError, match="vertices"):
        Obstacle.polygon("square")
    with pytest.raises(ValueError, match="polygon"):
        Obstacle.polygon([[0, 0], [1, 0], [0, 1]]).to_zonotope()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_signed_distance_matches_dense_sampling(seed: int) -> None:
    rng = np.random.default_rng(seed)
    V = random_convex(rng, np.zeros(2), 1.0)
    o = Obstacle.polygon(V)
    P = rng.uniform(-2.0, 2.0, size=(200, 2))
    exact = o.signed_distance(P)
    brute, h = brute_signed_distance(P, V)
    keep = np.abs(exact) > 1e-9  # the inside test is ambiguous on the boundary itself
    # Sampled distances overestimate by at most half a spacing and never underestimate.
    assert np.all(np.abs(brute[keep]) >= np.abs(exact[keep]) - 1e-12)
    assert np.all(np.abs(brute[keep]) - np.abs(exact[keep]) <= h / 2 + 1e-12)
    assert np.all(np.sign(brute[keep]) == np.sign(exact[keep]))
    np.testing.assert_array_equal(o.contains(P), exact <= 0)


def test_support_matches_hull() -> None:
    rng = np.random.default_rng(7)
    V = random_convex(rng, np.array([1.0, 2.0]), 0.7)
    D = unit_directions(50)
    np.testing.assert_allclose(Obstacle.polygon(V).support(D), (D @ V.T).max(axis=1))


# ---------------------------------------------------------------------- footprint and inflation
@pytest.mark.parametrize("q", [2, 3, 4, 8])
def test_footprint_contains_disk_and_is_tight(q: int) -> None:
    r = 0.3
    Z = footprint_zonotope(r, q, center=[1.0, -1.0])
    assert Z.n_generators == q
    D = unit_directions(3600)
    # Support of the zonotope by its closed form; the disk's support is r in every direction.
    h = D @ Z.center + np.abs(D @ Z.generators).sum(axis=1)
    h0 = h - D @ np.array([1.0, -1.0])
    assert h0.min() >= r
    assert h0.max() <= r / np.cos(np.pi / (2 * q)) + 1e-9
    # Disk points (worst case at the edge midpoints) lie in the corner-enumerated hull.
    hull = zonotope_hull(Z.center, Z.generators)
    circle = np.array([1.0, -1.0]) + r * D
    assert np.all(in_hull(hull, circle, tol=1e-12))
    # All corners sit at the circumradius r / cos(pi / 2q).
    dist = np.hypot(*(hull.points[hull.vertices] - [1.0, -1.0]).T)
    np.testing.assert_allclose(dist, r / np.cos(np.pi / (2 * q)), rtol=1e-9)


def test_footprint_zero_radius_and_errors() -> None:
    assert footprint_zonotope(0.0).n_generators == 0
    with pytest.raises(ValueError, match="n_generators"):
        footprint_zonotope(0.1, 1)
    with pytest.raises(ValueError, match="radius"):
        footprint_zonotope(-0.1)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), q=st.sampled_from([2, 4, 8]), r=st.floats(0.01, 0.5))
def test_inflated_box_contains_minkowski_sum(seed: int, q: int, r: float) -> None:
    rng = np.random.default_rng(seed)
    o = Obstacle.box(rng.uniform(-3, 3, 2), rng.uniform(0.05, 1.0, 2))
    Z = o.inflated(r, q)
    assert isinstance(Z, Zonotope)
    assert Z.n_generators == 2 + q
    # Points of obstacle (+) disk: obstacle vertices and interior samples plus circle points.
    lo, hi = o.vertices.min(axis=0), o.vertices.max(axis=0)
    base = np.vstack([o.vertices, rng.uniform(lo, hi, size=(100, 2))])
    disk = r * unit_directions(90)
    S = (base[:, None, :] + disk[None, :, :]).reshape(-1, 2)
    assert np.all(in_hull(zonotope_hull(Z.center, Z.generators), S))
    assert np.all(Z.contains(S))
    # Not much more than the sum: support at most h_box + r / cos(pi / 2q).
    D = unit_directions(72)
    hz = D @ Z.center + np.abs(D @ Z.generators).sum(axis=1)
    assert np.all(hz <= o.support(D) + r / np.cos(np.pi / (2 * q)) + 1e-9)
    assert np.all(hz >= o.support(D) + r - 1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_inflated_polygon_is_exact_sum_with_footprint(seed: int) -> None:
    rng = np.random.default_rng(seed)
    V = random_convex(rng, rng.uniform(-2, 2, 2), 0.8)
    o = Obstacle.polygon(V)
    r, q = 0.2, 4
    C = o.inflated(r, q)
    assert isinstance(C, ConZonotope)
    F = footprint_zonotope(r, q)
    for d in unit_directions(24):
        h = lp_support(C, d)
        # Support of a Minkowski sum is the sum of supports (closed forms on the right).
        expected = float((V @ d).max() + np.abs(d @ F.generators).sum())
        assert h == pytest.approx(expected, abs=1e-7)
        assert h >= float((V @ d).max()) + r - 1e-7
    # Sampled points of obstacle (+) disk are accepted by the set's own membership test.
    lam = rng.dirichlet(np.ones(len(V)), size=15)
    S = ((lam @ V)[:, None, :] + (r * unit_directions(8))[None, :, :]).reshape(-1, 2)
    assert np.all(C.contains(S))


def test_to_conzonotope_matches_polygon() -> None:
    V = np.array([[0.0, 0.0], [2.0, 0.0], [2.5, 1.0], [1.0, 2.0]])
    C = Obstacle.polygon(V).to_conzonotope()
    for d in unit_directions(16):
        assert lp_support(C, d) == pytest.approx((V @ d).max(), abs=1e-8)
    Cb = Obstacle.box([1, 1], [0.5, 0.2]).to_conzonotope()
    assert Cb.n_constraints == 0


# ---------------------------------------------------------------------- World geometry
def make_world(seed: int = 0) -> World:
    rng = np.random.default_rng(seed)
    obs = [Obstacle.polygon(random_convex(rng, rng.uniform(-2, 2, 2), 0.5)) for _ in range(4)]
    obs.append(Obstacle.box([0.5, -1.5], [0.3, 0.2]))
    return World(obs, goal=[2.5, 2.5], robot_radius=0.1, bounds=(-3.0, 3.0, -2.5, 2.5))


@pytest.mark.parametrize("seed", range(3))
def test_clearance_matches_dense_sampling(seed: int) -> None:
    w = make_world(seed)
    rng = np.random.default_rng(100 + seed)
    P = rng.uniform([-3.5, -3.0], [3.5, 3.0], size=(300, 2))
    brutes, hs = [], []
    for o in w.obstacles:
        b, h = brute_signed_distance(P, o.vertices)
        brutes.append(b)
        hs.append(h)
    x0, x1, y0, y1 = w.bounds
    rect = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    b, h = brute_signed_distance(P, rect)
    brutes.append(-b)  # the free space is the inside of the bounds
    hs.append(h)
    brute = np.min(brutes, axis=0) - w.robot_radius
    exact = w.clearance(P)
    assert exact.shape == (300,)
    np.testing.assert_allclose(exact, brute, atol=max(hs) / 2 + 1e-12)
    np.testing.assert_array_equal(w.collides(P), exact < 0)
    assert np.ndim(w.clearance(P[0])) == 0


def test_clearance_and_collision_closed_form() -> None:
    w = World([Obstacle.box([0, 0], [1, 1])], goal=[5, 5], robot_radius=0.2)
    P = np.array([[1.3, 0.0], [1.1, 0.0], [0.0, 0.0], [2.0, 2.0]])
    np.testing.assert_allclose(w.clearance(P), [0.1, -0.1, -1.2, np.sqrt(2) - 0.2])
    np.testing.assert_array_equal(w.collides(P), [False, True, True, False])
    empty = World([], goal=[0, 0])
    assert np.isinf(empty.clearance([1.0, 1.0]))


def test_walls_close_the_arena() -> None:
    w = World([], goal=[0, 0], bounds=(-1, 2, -1, 1), wall_thickness=0.1)
    walls = w.wall_obstacles
    assert len(walls) == 4 and len(w.all_obstacles) == 4
    # Every point of a thin band around the bounds lies in some wall box (corners closed).
    xs = np.linspace(-1.09, 2.09, 200)
    ys = np.linspace(-1.09, 1.09, 200)
    band = np.vstack(
        [
            np.stack([xs, np.full_like(xs, -1.05)], 1),
            np.stack([xs, np.full_like(xs, 1.05)], 1),
            np.stack([np.full_like(ys, -1.05), ys], 1),
            np.stack([np.full_like(ys, 2.05), ys], 1),
        ]
    )
    covered = np.zeros(len(band), dtype=bool)
    for o in walls:
        covered |= Path(np.vstack([o.vertices, o.vertices[:1]])).contains_points(band)
    assert covered.all()
    # No wall intrudes into the arena.
    inner = np.random.default_rng(0).uniform([-1, -1], [2, 1], size=(500, 2))
    for o in walls:
        assert not Path(np.vstack([o.vertices, o.vertices[:1]])).contains_points(inner).any()


@pytest.mark.parametrize("seed", range(3))
def test_visible_obstacles_exact_distance(seed: int) -> None:
    w = make_world(seed)
    rng = np.random.default_rng(seed)
    for _ in range(10):
        p = rng.uniform(-2.5, 2.5, 2)
        d = float(rng.uniform(0.2, 2.0))
        got = w.visible_obstacles(p, d)
        brute = []
        for o in w.all_obstacles:
            b, h = brute_signed_distance(p[None, :], o.vertices)
            dist = max(float(b[0]), 0.0)
            if abs(dist - d) > h:  # leave out obstacles whose distance ties with d
                brute.append((o, dist <= d))
        for o, visible in brute:
            assert (any(g is o for g in got)) == visible
        np.testing.assert_array_equal(
            w.distances(p) <= d, [any(g is o for g in got) for o in w.all_obstacles]
        )


def test_inflated_obstacles_types_and_filtering() -> None:
    w = World(
        [Obstacle.box([1, 0], [0.2, 0.2]), Obstacle.polygon([[3, 0], [4, 0], [3.5, 1]])],
        goal=[5, 5],
        robot_radius=0.1,
        bounds=(-1, 6, -1, 6),
        footprint_generators=8,
    )
    sets = w.inflated_obstacles()
    assert len(sets) == 6
    assert isinstance(sets[0], Zonotope) and sets[0].n_generators == 10
    assert isinstance(sets[1], ConZonotope)
    assert all(isinstance(s, Zonotope) for s in sets[2:])  # walls are boxes
    near = w.inflated_obstacles(position=[0.0, 0.0], detection_distance=1.0)
    assert len(near) == 3  # the box and the west and south walls
    assert all(isinstance(s, Zonotope) for s in near)
    with pytest.raises(ValueError, match="together"):
        w.inflated_obstacles(position=[0.0, 0.0])
    bigger = w.inflated_obstacles(radius=0.5)[0]
    assert float(bigger.support([1.0, 0.0])) >= 1.2 + 0.5


def test_reached_goal() -> None:
    w = World([], goal=[1.0, 1.0], goal_radius=0.25)
    np.testing.assert_array_equal(w.reached_goal([[1.2, 1.0], [1.3, 1.0]]), [True, False])


def test_world_validation_names_argument() -> None:
    box = Obstacle.box([0, 0], [1, 1])
    cases = [
        (lambda: World([box], goal=[0, 0, 0]), ValueError, "goal"),
        (lambda: World([box], goal=[np.inf, 0]), ValueError, "goal"),
        (lambda: World(box, goal=[0, 0]), TypeError, "obstacles"),
        (lambda: World([[0, 1]], goal=[0, 0]), TypeError, "obstacles"),
        (lambda: World([box], goal=[0, 0], bounds=(1, 0, 0, 1)), ValueError, "bounds"),
        (lambda: World([box], goal=[0, 0], goal_radius=0), ValueError, "goal_radius"),
        (lambda: World([box], goal=[0, 0], robot_radius=-1), ValueError, "robot_radius"),
        (lambda: World([box], goal=[0, 0], footprint_generators=1), ValueError, "footprint"),
        (lambda: World([box], goal=[0, 0], footprint_generators=2.5), TypeError, "footprint"),
        (lambda: World([box], goal=[0, 0]).clearance([[1, 2, 3]]), ValueError, "points"),
        (lambda: World([box], goal=[0, 0]).visible_obstacles([0, 0], -1), ValueError, "detection"),
    ]
    for fn, exc, match in cases:
        with pytest.raises(exc, match=match):
            fn()


def test_world_equality_and_hash() -> None:
    a = make_world(1)
    b = make_world(1)
    assert a == b and hash(a) == hash(b)
    assert a != make_world(2)
    assert a != World(a.obstacles, goal=[0.0, 0.0], robot_radius=0.1, bounds=a.bounds)


def test_observe_fields() -> None:
    w = make_world(0)
    lidar = Lidar(19, np.pi / 2)
    x = np.array([-2.8, -2.3, np.cos(0.4), np.sin(0.4)])
    obs = observe(w, x, lidar, 3, [0.0, -0.5], [0.5, 0.5], dt=0.1, step=7)
    assert isinstance(obs, Observation)
    np.testing.assert_array_equal(obs.state, x)
    np.testing.assert_array_equal(obs.goal, w.goal)
    np.testing.assert_array_equal(obs.lidar_ranges, lidar.scan(w, x).ranges)
    np.testing.assert_array_equal(obs.lidar_angles, lidar.angles)
    assert obs.lidar_max_range == 3.5 and obs.horizon == 3 and obs.step == 7
    assert obs.goal_radius == w.goal_radius and obs.input_names == ("v", "omega")
    with pytest.raises(ValueError, match="input_lo"):
        observe(w, x, lidar, 3, [1.0, 0.0], [0.5, 0.5])
    with pytest.raises(TypeError, match="lidar"):
        observe(w, x, "lidar", 3, [0.0, 0.0], [0.5, 0.5])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="horizon"):
        observe(w, x, lidar, 0, [0.0, 0.0], [0.5, 0.5])


def test_plot_draws_every_obstacle() -> None:
    w = make_world(0)
    ax = plot_world(w, inflated=True)
    # obstacles + walls + their inflated outlines + the goal disk
    assert len(ax.patches) == 2 * len(w.all_obstacles) + 1
    plt.close("all")


def test_obstacle_contains_rejects_bad_tol():
    from zonoreach.sim import Obstacle

    box = Obstacle.box([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="tol"):
        box.contains([0.0, 0.0], tol=float("nan"))
    with pytest.raises(TypeError, match="tol"):
        box.contains([0.0, 0.0], tol="1")


# ---------------------------------------------------------------------- shortest path
def _around_box(a: float, w: float, h: float, r: float) -> float:
    """Closed-form shortest path of a disk (radius r) from (-a, 0) to (a, 0) around a box
    of half-widths (w, h) centred at the origin: tangent, arc, top side, arc, tangent."""
    d = np.hypot(a - w, h)
    phi = np.arctan2(h, a - w) + np.arcsin(r / d)
    return float(2.0 * (np.sqrt(d * d - r * r) + r * phi) + 2.0 * w)


@pytest.mark.parametrize(("w", "h", "r"), [(0.2, 0.2, 0.1), (0.3, 0.15, 0.05), (0.1, 0.3, 0.15)])
def test_shortest_path_matches_the_closed_form_around_a_box(w: float, h: float, r: float) -> None:
    world = World(
        [Obstacle.box([0.0, 0.0], [w, h])],
        goal=[1.0, 0.0],
        robot_radius=r,
        bounds=(-1.5, 1.5, -1.2, 1.2),
    )
    P = world.shortest_path([-1.0, 0.0], [1.0, 0.0], 0.02)
    length = float(np.hypot(*np.diff(P, axis=0).T).sum())
    exact = _around_box(1.0, w, h, r)
    # A verified collision-free path can only be longer than the shortest one.
    assert exact - 1e-9 <= length <= 1.02 * exact
    s = np.linspace(0.0, 1.0, 200)[:, None]
    dense = np.concatenate([p + s * (q - p) for p, q in zip(P[:-1], P[1:], strict=True)])
    assert np.all(world.clearance(dense) >= 0.0)


def test_shortest_path_in_an_empty_arena_is_the_straight_line() -> None:
    world = World([], goal=[1.0, 0.0], bounds=(-2.0, 2.0, -2.0, 2.0))
    P = world.shortest_path([-1.3, -0.7], [1.1, 0.9], 0.05)
    assert np.hypot(*np.diff(P, axis=0).T).sum() == pytest.approx(np.hypot(2.4, 1.6), rel=1e-12)
    with pytest.raises(ValueError, match="start"):
        world.shortest_path([5.0, 0.0], [1.0, 0.0])
    walled = World(
        [Obstacle.box([0.0, 0.0], [0.1, 2.5])], goal=[1.0, 0.0], bounds=(-2.0, 2.0, -2.0, 2.0)
    )
    with pytest.raises(ValueError, match="no collision-free path"):
        walled.shortest_path([-1.0, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="resolution"):
        world.shortest_path([-1.0, 0.0], [1.0, 0.0], 0.0)

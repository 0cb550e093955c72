"""Tests for zonoreach.sim.lidar: ray casting against brute-force marching, lidar obstacles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path
from scipy.spatial import ConvexHull

from zonoreach.sets import Zonotope
from zonoreach.sim.geometry import Obstacle
from zonoreach.sim.lidar import Lidar, LidarScan, lidar_points, obstacles_from_lidar
from zonoreach.sim.world import World

STEP = 1e-3  # march resolution (m)


# ---------------------------------------------------------------------- brute force helpers
def random_world(seed: int) -> World:
    rng = np.random.default_rng(seed)
    obs = []
    for _ in range(6):
        c, s = rng.uniform(-2.0, 2.0, 2), rng.uniform(0.15, 0.6)
        P = c + rng.uniform(-s, s, size=(int(rng.integers(3, 9)), 2))
        obs.append(Obstacle.polygon(P[ConvexHull(P).vertices]))
    obs.append(Obstacle.box(rng.uniform(-2, 2, 2), rng.uniform(0.1, 0.4, 2)))
    return World(obs, goal=[0.0, 0.0], bounds=(-3.0, 3.0, -2.5, 2.5))


def paths(world: World) -> list[Path]:
    return [Path(np.vstack([o.vertices, o.vertices[:1]]), closed=True) for o in world.all_obstacles]


def inside_any(world_paths: list[Path], P: np.ndarray) -> np.ndarray:
    out = np.zeros(len(P), dtype=bool)
    for p in world_paths:
        out |= p.contains_points(P)
    return out


def boundary_distance(world: World, p: np.ndarray) -> float:
    """Distance from a point to the nearest obstacle edge, by a plain loop over edges."""
    best = np.inf
    for o in world.all_obstacles:
        for a, b in o.edges:
            e = b - a
            t = np.clip((p - a) @ e / (e @ e), 0.0, 1.0)
            best = min(best, float(np.hypot(*(p - a - t * e))))
    return best


def free_state(world: World, rng: np.random.Generator) -> np.ndarray:
    wp = paths(world)
    while True:
        p = rng.uniform([-2.9, -2.4], [2.9, 2.4])
        if not inside_any(wp, p[None, :])[0] and boundary_distance(world, p) > 0.01:
            psi = rng.uniform(-np.pi, np.pi)
            return np.array([p[0], p[1], np.cos(psi), np.sin(psi)])


def zonotope_covers(Z: Zonotope, P: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Membership in a 2-generator 2-D zonotope by solving G xi = p - c directly."""
    assert Z.generators.shape == (2, 2)
    xi = np.linalg.solve(Z.generators, (P - Z.center).T)
    return np.all(np.abs(xi) <= 1.0 + tol, axis=0)


# ---------------------------------------------------------------------- beams
def test_beam_angles() -> None:
    np.testing.assert_allclose(np.degrees(Lidar(37, np.pi).angles), np.arange(-90, 91, 5))
    np.testing.assert_allclose(np.degrees(Lidar(19, np.pi / 2).angles), np.arange(-45, 46, 5))
    assert Lidar(37, np.pi).beam_spacing == pytest.approx(np.radians(5))
    full = Lidar(8, 2 * np.pi).angles
    assert len(np.unique(np.round(np.mod(full, 2 * np.pi), 12))) == 8
    np.testing.assert_allclose(np.diff(full), np.pi / 4)
    np.testing.assert_array_equal(Lidar(1, 1.0).angles, [0.0])
    assert Lidar(1, 1.0).beam_spacing == 0.0


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"n_beams": 0}, ValueError, "n_beams"),
        ({"n_beams": 3.0}, TypeError, "n_beams"),
        ({"fov": 7.0}, ValueError, "fov"),
        ({"fov": 0.0}, ValueError, "fov"),
        ({"max_range": 0.0}, ValueError, "max_range"),
        ({"noise": -0.1}, ValueError, "noise"),
        ({"noise": np.nan}, ValueError, "noise"),
    ],
)
def test_lidar_validation(kwargs: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        Lidar(**kwargs)


# ---------------------------------------------------------------------- ray casting
@pytest.mark.parametrize("seed", range(6))
def test_scan_matches_marching(seed: int) -> None:
    world = random_world(seed)
    rng = np.random.default_rng(1000 + seed)
    wp = paths(world)
    lidar = Lidar(37, np.pi) if seed % 2 else Lidar(36, 2 * np.pi)
    t = np.arange(0.0, lidar.max_range + STEP / 2, STEP)
    grazing = 0
    for _ in range(2):
        x = free_state(world, rng)
        scan = lidar.scan(world, x)
        psi = np.arctan2(x[3], x[2])
        for rng_b, a in zip(scan.ranges, scan.angles, strict=True):
            d = np.array([np.cos(psi + a), np.sin(psi + a)])
            inside = inside_any(wp, x[:2] + t[:, None] * d)
            if inside.any():
                t_m = t[np.argmax(inside)]
                # A marched point inside an obstacle proves a hit no later than it.
                assert rng_b <= t_m + 1e-9
                if t_m - rng_b <= STEP + 1e-9:
                    continue
            elif rng_b == lidar.max_range:
                continue
            # The march stepped over a sliver thinner than 1 mm: the hit must lie exactly on
            # an obstacle edge.
            grazing += 1
            assert boundary_distance(world, x[:2] + rng_b * d) < 1e-9
    assert grazing <= 2


def test_scan_simple_geometry() -> None:
    w = World([Obstacle.box([2.0, 0.0], [0.5, 0.5])], goal=[0, 0])
    scan = Lidar(3, np.pi / 2).scan(w, [0.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(scan.ranges, [3.5, 1.5, 3.5])
    np.testing.assert_array_equal(scan.hits, [False, True, False])
    # Facing away: nothing in view; facing +y (heading 90 deg) the box is on the right beam.
    assert np.all(Lidar(3, np.pi / 2).scan(w, [0.0, 0.0, -1.0, 0.0]).ranges == 3.5)
    side = Lidar(3, np.pi).scan(w, [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(side.ranges, [1.5, 3.5, 3.5])
    # Non-unit heading vectors give the same scan.
    np.testing.assert_allclose(Lidar(3, np.pi / 2).scan(w, [0, 0, 3.0, 0]).ranges, scan.ranges)


def test_scan_origin_inside_obstacle_reads_zero() -> None:
    w = World([Obstacle.box([0.0, 0.0], [0.5, 0.5])], goal=[2, 2])
    assert np.all(Lidar(5, np.pi).scan(w, [0.1, 0.1, 1.0, 0.0]).ranges == 0.0)


def test_lidar_points_lie_on_boundaries() -> None:
    world = random_world(3)
    rng = np.random.default_rng(3)
    x = free_state(world, rng)
    scan = Lidar(37, np.pi).scan(world, x)
    P = scan.points()
    assert P.shape == (int(scan.hits.sum()), 2)
    np.testing.assert_allclose(np.hypot(*(P - x[:2]).T), scan.ranges[scan.hits])
    for p in P:
        assert boundary_distance(world, p) < 1e-9
    all_pts = lidar_points(scan.ranges, scan.angles, x)
    assert all_pts.shape == (37, 2)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), eta=st.floats(0.001, 0.1))
def test_noise_is_bounded_and_reproducible(seed: int, eta: float) -> None:
    world = random_world(seed % 5)
    x = free_state(world, np.random.default_rng(seed))
    clean = Lidar(37, np.pi).scan(world, x)
    noisy_lidar = Lidar(37, np.pi, noise=eta)
    a = noisy_lidar.scan(world, x, np.random.default_rng(seed))
    b = noisy_lidar.scan(world, x, np.random.default_rng(seed))
    assert a == b
    hit = clean.hits
    assert np.all(np.abs(a.ranges[hit] - clean.ranges[hit]) <= eta + 1e-12)
    assert np.all(a.ranges[~hit] == 3.5)
    assert np.all((a.ranges >= 0.0) & (a.ranges <= 3.5))


def test_noise_spans_its_bound() -> None:
    w = World([Obstacle.box([2.0, 0.0], [0.5, 3.0])], goal=[0, 0])
    lidar = Lidar(9, np.pi / 4, noise=0.05)
    rng = np.random.default_rng(0)
    clean = Lidar(9, np.pi / 4).scan(w, [0, 0, 1.0, 0]).ranges
    err = np.array([lidar.scan(w, [0, 0, 1.0, 0], rng).ranges - clean for _ in range(300)])
    assert err.min() < -0.045 and err.max() > 0.045
    assert abs(err.mean()) < 0.005
    other = lidar.scan(w, [0, 0, 1.0, 0], np.random.default_rng(1)).ranges
    assert not np.array_equal(other, lidar.scan(w, [0, 0, 1.0, 0], np.random.default_rng(2)).ranges)


def test_scan_input_validation() -> None:
    w = World([], goal=[0, 0])
    lidar = Lidar()
    with pytest.raises(ValueError, match="state"):
        lidar.scan(w, [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="state"):
        lidar.scan(w, [0.0, np.nan, 1.0, 0.0])
    with pytest.raises(ValueError, match="heading"):
        lidar.scan(w, [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(TypeError, match="rng"):
        Lidar(noise=0.1).scan(w, [0.0, 0.0, 1.0, 0.0], rng="seed")
    with pytest.raises(ValueError, match="directions"):
        w.ray_cast([0, 0], [[0.0, 0.0]])
    assert isinstance(lidar.scan(w, [0.0, 0.0, 1.0, 0.0]), LidarScan)


# ---------------------------------------------------------------------- obstacles from lidar
@pytest.mark.parametrize("seed", range(8))
def test_lidar_obstacles_cover_true_hits_under_noise(seed: int) -> None:
    world = random_world(seed)
    rng = np.random.default_rng(seed)
    eta, d = 0.02, 1.5
    for _ in range(3):
        x = free_state(world, rng)
        clean = Lidar(37, np.pi).scan(world, x)
        noisy = Lidar(37, np.pi, noise=eta).scan(world, x, rng)
        Z = obstacles_from_lidar(noisy.ranges, noisy.angles, x, d, noise=eta)
        true_hits = lidar_points(clean.ranges, clean.angles, x)[clean.hits & (clean.ranges <= d)]
        covered = np.zeros(len(true_hits), dtype=bool)
        for z in Z:
            covered |= zonotope_covers(z, true_hits)
        assert covered.all()
        # Every zonotope stems from a nearby hit (within a beam gap at d plus the noise):
        # no phantom obstacles. A point of z is found by clipping z's coordinates of the
        # hit, so its distance bounds the hit's distance to z from above.
        measured = noisy.points()
        gap = 2.0 * (d + 2 * eta) * np.sin(np.radians(5.0) / 2.0)
        for z in Z:
            xi = np.clip(np.linalg.solve(z.generators, (measured - z.center).T), -1.0, 1.0)
            dist = np.hypot(*(measured.T - (z.center[:, None] + z.generators @ xi)))
            assert dist.min() <= gap + 2 * eta + 1e-9


def visible_boundary(world: World, V: np.ndarray, x: np.ndarray, scan: LidarScan) -> np.ndarray:
    """Boundary points of polygon V seen from x at bearings between the first and last hit."""
    s = np.linspace(0.0, 1.0, 300)
    B = np.concatenate([V[i] + s[:, None] * (V[(i + 1) % len(V)] - V[i]) for i in range(len(V))])
    rel = B - x[:2]
    r = np.hypot(*rel.T)
    bearing = np.arctan2(rel[:, 1], rel[:, 0]) - np.arctan2(x[3], x[2])
    bearing = np.arctan2(np.sin(bearing), np.cos(bearing))
    marched = [
        not inside_any(
            paths(world), x[:2] + np.linspace(0, ri - 2e-3, 200)[:, None] * (p / ri)
        ).any()
        for p, ri in zip(rel, r, strict=True)
    ]
    hit_angles = scan.angles[scan.hits]
    keep = np.array(marched) & (bearing >= hit_angles.min()) & (bearing <= hit_angles.max())
    return B[keep]


@pytest.mark.parametrize("rotation", [0.0, np.pi / 4, 0.3, 1.1])
def test_lidar_obstacles_cover_visible_faces_and_corners(rotation: float) -> None:
    rng = np.random.default_rng(int(rotation * 100))
    for _ in range(4):
        c = rng.uniform(0.5, 0.8) * np.array([1.0, rng.uniform(-0.4, 0.4)])
        hw = rng.uniform(0.1, 0.3, 2)
        R = np.array([[np.cos(rotation), -np.sin(rotation)], [np.sin(rotation), np.cos(rotation)]])
        V = c + (np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * hw) @ R.T
        world = World([Obstacle.polygon(V)], goal=[5, 5])
        x = np.array([0.0, 0.0, 1.0, 0.0])
        if world.clearance(x[:2]) < 0.05:
            continue
        scan = Lidar(37, np.pi).scan(world, x)
        Z = obstacles_from_lidar(scan.ranges, scan.angles, x, 1.5)
        B = visible_boundary(world, V, x, scan)
        assert len(B) > 0
        covered = np.zeros(len(B), dtype=bool)
        for z in Z:
            covered |= zonotope_covers(z, B)
        assert covered.all()


def test_lidar_obstacle_pieces_and_detection_distance() -> None:
    # A wall at x = 0.8 facing the robot: one flat run, merged into one segment piece of
    # (almost) zero thickness, plus the gap pieces beyond its two ends.
    w = World([Obstacle.box([0.9, 0.0], [0.1, 3.0])], goal=[5, 5])
    x = np.array([0.0, 0.0, 1.0, 0.0])
    scan = Lidar(19, np.pi / 2).scan(w, x)
    Z = obstacles_from_lidar(scan.ranges, scan.angles, x, 1.0)
    assert len(Z) == 3
    seg = Z[0]
    assert np.hypot(*seg.generators[:, 1]) < 1e-5  # flat face: no thickening
    assert bool(seg.contains([0.8, 0.3])) and not bool(seg.contains([0.79, 0.0]))
    assert obstacles_from_lidar(scan.ranges, scan.angles, x, 0.3) == []
    # Hits farther apart than max_link are not joined: every gap gets its own sliver.
    Z = obstacles_from_lidar(scan.ranges, scan.angles, x, 1.0, max_link=0.01)
    assert all(z.n_generators == 2 for z in Z)
    assert len(Z) >= 14


def _random_box_world(rng: np.random.Generator) -> World:
    obs = []
    for _ in range(rng.integers(3, 7)):
        c = rng.uniform(-1.8, 1.8, 2)
        hw = rng.uniform(0.12, 0.4, 2)
        a = rng.uniform(0, np.pi)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        obs.append(
            Obstacle.polygon(c + (np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * hw) @ R.T)
        )
    return World(obs, goal=[5, 5], bounds=(-2.5, 2.5, -2.5, 2.5))


@pytest.mark.parametrize("seed", range(6))
def test_lidar_obstacles_cover_every_point_the_beams_could_miss(seed: int) -> None:
    # Random worlds of rotated boxes (corners of 90 degrees, wider than the beam gap) in
    # walled arenas: ray cast 25 bearings inside every gap between two neighbouring beams;
    # every visible obstacle point within the detection distance must be covered.
    rng = np.random.default_rng(seed)
    world = _random_box_world(rng)
    lidar = Lidar(37, np.pi, 3.5)
    checked = 0
    for _ in range(6):
        p = rng.uniform(-2.2, 2.2, 2)
        if world.clearance(p) < 0.05:
            continue
        psi = rng.uniform(-np.pi, np.pi)
        x = np.array([p[0], p[1], np.cos(psi), np.sin(psi)])
        d = float(rng.choice([1.0, 2.0]))
        scan = lidar.scan(world, x)
        Z = obstacles_from_lidar(scan.ranges, scan.angles, x, d)
        t = np.linspace(0.0, 1.0, 27)[1:-1]
        bearings = (scan.angles[:-1, None] + t[None, :] * np.diff(scan.angles)[:, None]).ravel()
        bearings = np.concatenate([bearings, scan.angles])
        dirs = np.stack([np.cos(psi + bearings), np.sin(psi + bearings)], axis=1)
        rng_true = world.ray_cast(x[:2], dirs, 3.5)
        near = rng_true <= d
        Q = x[:2] + rng_true[near, None] * dirs[near]
        covered = np.zeros(len(Q), dtype=bool)
        for z in Z:
            covered |= z.contains(Q, tol=1e-7)
        assert covered.all(), Q[~covered]
        checked += len(Q)
    assert checked > 100


def test_lidar_obstacles_with_footprint_contain_grown_hits() -> None:
    w = World([Obstacle.box([0.9, 0.0], [0.1, 0.3])], goal=[5, 5])
    x = np.array([0.0, 0.0, 1.0, 0.0])
    scan = Lidar(19, np.pi / 2).scan(w, x)
    r = 0.105
    Z = obstacles_from_lidar(scan.ranges, scan.angles, x, 1.0, footprint_radius=r)
    assert all(z.n_generators == 6 for z in Z)
    a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    disk = r * np.stack([np.cos(a), np.sin(a)], axis=1)
    S = (scan.points()[:, None, :] + disk[None, :, :]).reshape(-1, 2)
    covered = np.zeros(len(S), dtype=bool)
    for z in Z:
        covered |= z.contains(S)
    assert covered.all()


def test_lidar_obstacles_validation() -> None:
    x = [0.0, 0.0, 1.0, 0.0]
    with pytest.raises(ValueError, match="increasing"):
        obstacles_from_lidar([1.0, 1.0], [0.1, 0.0], x)
    with pytest.raises(ValueError, match="angles"):
        obstacles_from_lidar([1.0, 1.0], [0.0], x)
    with pytest.raises(ValueError, match="ranges"):
        obstacles_from_lidar([-1.0, 1.0], [0.0, 0.1], x)
    with pytest.raises(ValueError, match="max_link"):
        obstacles_from_lidar([1.0, 1.0], [0.0, 0.1], x, max_link=-1.0)
    with pytest.raises(ValueError, match="detection_distance"):
        obstacles_from_lidar([1.0, 1.0], [0.0, 0.1], x, -1.0)
    with pytest.raises(ValueError, match="state"):
        obstacles_from_lidar([1.0, 1.0], [0.0, 0.1], [0.0, 0.0])
    assert obstacles_from_lidar([0.5], [0.0], x) == []  # one beam: no gap to cover


def test_right_angle_corner_between_two_beams_is_covered_tightly() -> None:
    # A square turned 45 degrees with a corner pointing at the robot, exactly between two
    # beams: the worst case of the Thales argument (the corner sits at half the link from
    # the segment joining the two hits).
    lidar = Lidar(2, np.radians(5.0))
    c = np.array([0.6 + 0.2 * np.sqrt(2), 0.0])
    V = c + 0.2 * np.sqrt(2) * np.array([[-1, 0], [0, -1], [1, 0], [0, 1]])
    world = World([Obstacle.polygon(V)], goal=[5, 5])
    x = np.array([0.0, 0.0, 1.0, 0.0])
    scan = lidar.scan(world, x)
    assert scan.hits.all()
    (Z,) = obstacles_from_lidar(scan.ranges, scan.angles, x, 1.0)
    corner = np.array([0.6, 0.0])
    xi = np.linalg.solve(Z.generators, corner - Z.center)
    assert np.abs(xi).max() <= 1.0 + 1e-9
    assert np.abs(xi).max() >= 1.0 - 1e-6  # tight: any thinner rectangle would miss it

"""Tests for zonoreach.sim.scenarios: paper settings, safe starts, reachability, seeding."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.path import Path

from zonoreach.observation import Observation
from zonoreach.sim.lidar import Lidar
from zonoreach.sim.scenarios import (
    SCENARIOS,
    Scenario,
    ScenarioSpec,
    cubic_world,
    house_world,
    jetracer_lab,
)
from zonoreach.sim.world import World

SEEDS = range(8)


def brute_clearance(world: World, p: np.ndarray) -> float:
    """Footprint clearance at one point from densely sampled obstacle and wall boundaries."""
    s = np.linspace(0.0, 1.0, 4001)
    best = np.inf
    polys = [o.vertices for o in world.obstacles]
    for V in polys:
        B = np.concatenate(
            [V[i] + s[:, None] * (V[(i + 1) % len(V)] - V[i]) for i in range(len(V))]
        )
        d = float(np.hypot(*(B - p).T).min())
        inside = Path(np.vstack([V, V[:1]])).contains_point(p)
        best = min(best, -d if inside else d)
    if world.bounds is not None:
        x0, x1, y0, y1 = world.bounds
        inner = min(p[0] - x0, x1 - p[0], p[1] - y0, y1 - p[1])
        best = min(best, inner)  # points tested here are inside the arena
    return best - world.robot_radius


def flood_reachable(world: World, a: np.ndarray, b: np.ndarray, h: float = 0.04) -> bool:
    """Whether b is reachable from a over grid nodes with clearance > h / sqrt(2).

    8-connected flood fill by repeated dilation (a different grid and neighbourhood from
    the library's own check). With diagonal steps of length h sqrt(2), a step between two
    nodes of clearance > h / sqrt(2) is collision-free.
    """
    x0, x1, y0, y1 = world.bounds
    xs, ys = np.arange(x0, x1 + h / 2, h), np.arange(y0, y1 + h / 2, h)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    free = world.clearance(np.stack([X.ravel(), Y.ravel()], 1)).reshape(X.shape) > h / np.sqrt(2)
    reach = np.zeros_like(free)
    ia = np.unravel_index(np.argmin((X - a[0]) ** 2 + (Y - a[1]) ** 2), X.shape)
    ib = np.unravel_index(np.argmin((X - b[0]) ** 2 + (Y - b[1]) ** 2), X.shape)
    if not free[ia] or not free[ib]:
        return False
    reach[ia] = True
    while True:
        grown = reach.copy()
        grown[1:, :] |= reach[:-1, :]
        grown[:-1, :] |= reach[1:, :]
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        grown &= free
        if grown[ib]:
            return True
        if np.array_equal(grown, reach):
            return False
        reach = grown


def test_registry() -> None:
    assert set(SCENARIOS) == {"cubic", "house", "jetracer"}
    for name, make in SCENARIOS.items():
        s = make()
        assert isinstance(s, Scenario) and s.name == name
        assert s.world.name == name


@pytest.mark.parametrize(
    ("make", "beams", "fov_deg", "horizon", "d", "robot", "names"),
    [
        (cubic_world, 37, 180, 3, 1.0, "unicycle", ("v", "omega")),
        (house_world, 19, 90, 3, 1.0, "unicycle", ("v", "omega")),
        (jetracer_lab, 37, 180, 5, 2.0, "bicycle", ("v", "steering")),
    ],
)
def test_paper_settings(make, beams, fov_deg, horizon, d, robot, names) -> None:  # type: ignore[no-untyped-def]
    s = make()
    assert s.lidar.n_beams == beams
    assert np.degrees(s.lidar.fov) == pytest.approx(fov_deg)
    assert s.lidar.max_range == 3.5
    assert (s.horizon, s.detection_distance, s.robot, s.input_names) == (horizon, d, robot, names)
    assert s.dt == 0.1 and s.max_steps == s.step_limit()
    assert s.path_length is not None
    assert s.max_steps >= 2.0 * s.path_length / (s.input_hi[0] * s.dt)
    assert s.input_lo[0] == 0.0 and s.input_hi[0] == 0.5
    np.testing.assert_array_equal(s.goal, s.world.goal)
    assert not s.randomized


def test_cubic_world_layout() -> None:
    s = cubic_world()
    halves = sorted({float(o.halfwidth[0]) for o in s.world.obstacles})
    assert len(s.world.obstacles) == 9 and all(o.kind == "box" for o in s.world.obstacles)
    assert 0.15 - 1e-12 <= halves[0] and halves[-1] <= 0.25 + 1e-12  # 0.3-0.5 m cubes
    np.testing.assert_allclose(s.start, [-2.0, -0.5, 1.0, 0.0])


def test_house_world_has_walls_and_polygons() -> None:
    s = house_world()
    kinds = {o.kind for o in s.world.obstacles}
    assert kinds == {"box", "polygon"}
    assert sum(o.name.startswith("wall") for o in s.world.obstacles) >= 3
    np.testing.assert_allclose(s.goal, [-3.0, 4.0])


@pytest.mark.parametrize("make", [cubic_world, house_world, jetracer_lab])
@pytest.mark.parametrize("randomize", [False, True])
def test_start_safe_goal_clear_and_reachable(make, randomize: bool) -> None:  # type: ignore[no-untyped-def]
    for seed in SEEDS if randomize else [None]:
        s = make(seed=seed, randomize=randomize)
        assert brute_clearance(s.world, s.start[:2]) >= 0.3 - 1e-3
        assert brute_clearance(s.world, s.goal) >= 0.1 - 1e-3
        assert np.hypot(*(s.goal - s.start[:2])) > s.world.goal_radius + 1.0
        np.testing.assert_allclose(np.hypot(s.start[2], s.start[3]), 1.0)
        assert flood_reachable(s.world, s.start[:2], s.goal)


@pytest.mark.parametrize("make", [cubic_world, house_world, jetracer_lab])
def test_randomized_reproducible_and_seed_dependent(make) -> None:  # type: ignore[no-untyped-def]
    a, b = make(seed=11, randomize=True), make(seed=11, randomize=True)
    assert a == b
    assert a.seed == 11 and a.randomized
    c = make(seed=12, randomize=True)
    nominal = make()
    for other in (c, nominal):
        assert a != other
        moved = [
            not np.array_equal(o.vertices, p.vertices)
            for o, p in zip(a.world.obstacles, other.world.obstacles, strict=True)
        ]
        assert any(moved)
        assert not np.array_equal(a.start, other.start)
        assert not np.array_equal(a.goal, other.goal)
    # Without randomize the seed changes nothing.
    assert make(seed=5).world == nominal.world
    np.testing.assert_array_equal(make(seed=5).start, nominal.start)


def test_randomized_obstacles_stay_plausible() -> None:
    nominal = cubic_world()
    for seed in SEEDS:
        s = cubic_world(seed=seed, randomize=True)
        for o, p in zip(s.world.obstacles, nominal.world.obstacles, strict=True):
            assert np.all(np.abs(o.center - p.center) <= 0.15 + 1e-12)
            ratio = o.halfwidth / p.halfwidth
            assert np.all((ratio >= 0.75 - 1e-12) & (ratio <= 1.25 + 1e-12))
    # House walls never move.
    house = house_world()
    walls = [o for o in house.world.obstacles if o.name.startswith("wall")]
    for seed in SEEDS:
        moved = house_world(seed=seed, randomize=True).world.obstacles
        for wall in walls:
            assert any(m == wall for m in moved)


@pytest.mark.parametrize("make", [cubic_world, house_world, jetracer_lab])
def test_scenario_observation(make) -> None:  # type: ignore[no-untyped-def]
    s = make()
    obs = s.observation()
    assert isinstance(obs, Observation)
    np.testing.assert_array_equal(obs.state, s.start)
    assert obs.horizon == s.horizon and obs.input_names == s.input_names
    assert obs.lidar_ranges.shape == (s.lidar.n_beams,)
    assert np.all((obs.lidar_ranges > 0.0) & (obs.lidar_ranges <= 3.5))
    # The start is safe, so no beam reads closer than the clearance plus the radius.
    assert obs.lidar_ranges.min() >= float(s.world.clearance(s.start[:2])) + s.world.robot_radius
    later = s.observation(s.start, step=4)
    assert later.step == 4


def test_argument_validation() -> None:
    with pytest.raises(TypeError, match="seed"):
        cubic_world(seed=1.5, randomize=True)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="seed"):
        cubic_world(seed=True, randomize=True)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="randomize"):
        house_world(seed=1, randomize=1)  # type: ignore[arg-type]
    s = jetracer_lab()
    with pytest.raises(ValueError, match="robot"):
        dataclasses.replace(s, robot="tank")
    with pytest.raises(ValueError, match="start"):
        dataclasses.replace(s, start=np.zeros(3))
    with pytest.raises(TypeError, match="lidar"):
        dataclasses.replace(s, lidar="lidar")
    with pytest.raises(ValueError, match="horizon"):
        dataclasses.replace(s, horizon=0)
    assert isinstance(dataclasses.replace(s, lidar=Lidar(5, 1.0)).lidar, Lidar)


def test_scenarios_are_frozen() -> None:
    s = cubic_world()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.horizon = 4  # type: ignore[misc]
    assert not s.start.flags.writeable


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_is_data_built_by_the_one_builder(name: str) -> None:
    spec = SCENARIOS[name]
    assert isinstance(spec, ScenarioSpec) and spec.name == name
    s = spec.build(seed=5, randomize=True)
    assert s == spec(seed=5, randomize=True) and s.randomized and s.seed == 5
    nominal = spec.build()
    # The nominal world holds exactly the spec's obstacles, fixed ones first.
    assert nominal.world.obstacles == spec.fixed + spec.movable
    np.testing.assert_allclose(nominal.goal, spec.goal)
    np.testing.assert_allclose(nominal.start[:2], spec.start[:2])
    assert nominal.world.bounds == spec.bounds and nominal.lidar == spec.lidar
    # Randomisation never moves the fixed obstacles.
    assert s.world.obstacles[: len(spec.fixed)] == spec.fixed
    with pytest.raises(TypeError, match="randomize"):
        spec.build(seed=1, randomize=1)  # type: ignore[arg-type]

"""Tests of the Gymnasium environment and the safety-filter wrapper (zonoreach.sim.gym_env)."""

from __future__ import annotations

import importlib
import math
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoreach.sim import Lidar, Obstacle, World
from zonoreach.sim.gym_env import (
    ENV_ID,
    ActionKind,
    NavReward,
    SafetyFilterWrapper,
    ZonoreachNavEnv,
)
from zonoreach.sim.scenarios import Scenario, cubic_world, jetracer_lab

KINDS: tuple[ActionKind, ...] = ("input", "plan")


def _line_scenario(obstacles: list[Obstacle], goal: tuple[float, float]) -> Scenario:
    """A fixed scenario: start at the origin facing +x, in a 6 m x 4 m walled arena."""
    world = World(
        tuple(obstacles), goal=np.array(goal), robot_radius=0.1, bounds=(-1.0, 5.0, -2.0, 2.0)
    )
    return Scenario(
        name="line",
        world=world,
        start=np.array([0.0, 0.0, 1.0, 0.0]),
        lidar=Lidar(9, np.pi, 3.5),
        horizon=3,
        robot="unicycle",
        detection_distance=1.0,
        max_steps=200,
    )


def _toward_nearest(env: gymnasium.Env, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """An adversarial policy: full speed, steering at the nearest lidar hit (plus jitter).

    For plan actions every row aims at the obstacle, with random turn rates after row 0.
    """
    base = env.unwrapped
    assert isinstance(base, ZonoreachNavEnv)
    angles = base.scenario.lidar.angles
    hi = base.action_space.high.reshape(-1, 2)[0].astype(float)
    beam = angles[int(np.argmin(obs[6:]))]
    omega = float(np.clip(3.0 * beam + rng.uniform(-0.2, 0.2), -hi[1], hi[1]))
    u = np.array([hi[0], omega])
    if base.action_kind == "input":
        return u
    plan = np.tile(u, (base.horizon, 1))
    plan[1:, 1] = rng.uniform(-hi[1], hi[1], size=base.horizon - 1)
    return plan


def _rollout(
    env: gymnasium.Env, seed: int, steps: int, policy_seed: int = 0
) -> tuple[list[dict], bool]:
    """Run the adversarial policy; return the step infos and whether a collision happened."""
    rng = np.random.default_rng(policy_seed)
    obs, _ = env.reset(seed=seed)
    infos = []
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(_toward_nearest(env, obs, rng))
        infos.append(info)
        if terminated or truncated:
            break
    return infos, any(i["collision"] for i in infos)


# ---------------------------------------------------------------------- check_env
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("wrapped", [False, True])
def test_check_env_passes(kind: ActionKind, wrapped: bool) -> None:
    env: gymnasium.Env = ZonoreachNavEnv("cubic", action=kind, render_mode="rgb_array")
    if wrapped:
        env = SafetyFilterWrapper(env)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # Only the two notices check_env always gives for a wrapper / an env without spec.
    allowed = ("different from the unwrapped", "not having a spec")
    assert all(any(a in str(w.message) for a in allowed) for w in caught), [
        str(w.message) for w in caught
    ]


def test_registered_id_makes_an_env_that_passes_check_env_without_warnings() -> None:
    env = gymnasium.make(ENV_ID, scenario="jetracer", action="plan", render_mode="rgb_array")
    assert isinstance(env.unwrapped, ZonoreachNavEnv)
    assert env.unwrapped.action_space.shape == (jetracer_lab().horizon, 2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # with a spec: render modes and close are checked too
    assert not caught, [str(w.message) for w in caught]
    wrapped = SafetyFilterWrapper(env)  # through gymnasium.make's own wrappers
    wrapped.reset(seed=1)
    _, _, _, _, info = wrapped.step(wrapped.action_space.sample())
    assert info["filter_status"] in ("verified", "adjusted", "backup")
    env.close()


# ---------------------------------------------------------------------- spaces and obs
def test_spaces_follow_the_scenario() -> None:
    s = cubic_world()
    env = ZonoreachNavEnv("cubic", action="plan", horizon=4)
    assert env.action_space.shape == (4, 2)
    assert np.allclose(env.action_space.low, np.tile(s.input_lo, (4, 1)))
    assert np.allclose(env.action_space.high, np.tile(s.input_hi, (4, 1)))
    assert env.observation_space.shape == (6 + s.lidar.n_beams,)
    assert env.observation_space.dtype == np.float32
    names = env.observation_names
    assert len(names) == env.observation_space.shape[0]
    assert names[:6] == ("px", "py", "cos_psi", "sin_psi", "goal_dx", "goal_dy")
    assert ZonoreachNavEnv("cubic").action_space.shape == (2,)


def test_observation_matches_an_independent_computation() -> None:
    env = ZonoreachNavEnv("house", action="input")
    obs, info = env.reset(seed=3)
    for k in range(25):
        if k:
            obs, _, terminated, _, info = env.step(np.array([0.2, 0.3]))
            if terminated:
                break
        x = info["state"]
        world, lidar = env.world, env.scenario.lidar
        psi = math.atan2(x[3], x[2])
        # Beam directions from the heading and the lidar's documented angles; exact rays.
        beams = np.linspace(-lidar.fov / 2, lidar.fov / 2, lidar.n_beams) + psi
        ranges = world.ray_cast(x[:2], np.stack([np.cos(beams), np.sin(beams)], 1), 3.5)
        expected = np.concatenate(
            [x[:2], [math.cos(psi), math.sin(psi)], world.goal - x[:2], ranges]
        )
        assert obs.dtype == np.float32 and obs in env.observation_space
        np.testing.assert_allclose(obs, expected, rtol=1e-6, atol=1e-5)
    assert k == 24


def test_reward_and_goal_termination_match_a_direct_computation() -> None:
    reward = NavReward(progress=3.0, goal_bonus=7.0, collision_penalty=11.0, step_cost=0.01)
    env = ZonoreachNavEnv(_line_scenario([], (1.0, 0.0)), reward=reward)
    _, info = env.reset(seed=0)
    prev = info["state"]
    goal = np.array([1.0, 0.0])
    for _ in range(100):
        _, r, terminated, truncated, info = env.step(np.array([0.5, 0.0]))
        x = info["state"]
        d0, d1 = np.linalg.norm(goal - prev[:2]), np.linalg.norm(goal - x[:2])
        reached = d1 <= 0.2
        assert info["goal_reached"] == reached and not info["collision"]
        assert r == pytest.approx(3.0 * (d0 - d1) - 0.01 + (7.0 if reached else 0.0))
        prev = x
        if terminated:
            break
    assert terminated and not truncated and info["goal_reached"]
    # 0.05 m per step at 0.5 m/s: the goal disk (radius 0.2 m) is 0.8 m away.
    assert info["step"] == pytest.approx(16, abs=1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.5, 0.0]))


def test_collision_terminates_with_the_penalty() -> None:
    wall = Obstacle.box([0.6, 0.0], [0.1, 1.0])
    env = ZonoreachNavEnv(_line_scenario([wall], (3.0, 0.0)), reward=NavReward(progress=0.0))
    env.reset(seed=0)
    for _ in range(100):
        _, r, terminated, _, info = env.step(np.array([0.5, 0.0]))
        if terminated:
            break
    assert info["collision"] and not info["goal_reached"]
    # The footprint (radius 0.1) touches the wall face at x = 0.5 once px > 0.4.
    assert info["state"][0] > 0.4 - 1e-3 and info["clearance"] < 0.0
    assert r == -20.0


def test_truncation_clipping_and_bad_actions() -> None:
    env = ZonoreachNavEnv("cubic", max_steps=3)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.1, 0.0]))
    env.reset(seed=0)
    _, _, _, truncated, info = env.step(np.array([2.0, -3.0]))  # clipped to the box
    assert info["applied_input"].tolist() == [0.5, -0.5] and not truncated
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="action must have shape"):
        env.step(np.zeros(3))
    with pytest.raises(TypeError, match="action"):
        env.step("fast")
    env.step(np.zeros(2))
    _, _, terminated, truncated, _ = env.step(np.zeros(2))
    assert truncated and not terminated


def test_bad_constructor_arguments() -> None:
    with pytest.raises(ValueError, match="scenario"):
        ZonoreachNavEnv("moon")
    with pytest.raises(TypeError, match="scenario"):
        ZonoreachNavEnv(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="action"):
        ZonoreachNavEnv(action="torque")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="reward"):
        ZonoreachNavEnv(reward=1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="randomize"):
        ZonoreachNavEnv(cubic_world(), randomize=True)
    with pytest.raises(TypeError, match="randomize"):
        ZonoreachNavEnv(randomize=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="render_mode"):
        ZonoreachNavEnv(render_mode="human")
    with pytest.raises(ValueError, match="horizon"):
        ZonoreachNavEnv(horizon=0)
    with pytest.raises(ValueError, match="collision_penalty"):
        NavReward(collision_penalty=math.inf)
    env = ZonoreachNavEnv()
    with pytest.raises(ValueError, match="unknown keys"):
        env.reset(options={"start": [0, 0]})
    with pytest.raises(TypeError, match="scenario_seed"):
        env.reset(options={"scenario_seed": -1})
    with pytest.raises(ValueError, match="randomize"):
        ZonoreachNavEnv(randomize=False).reset(options={"scenario_seed": 1})
    with pytest.raises(TypeError, match="ZonoreachNavEnv"):
        SafetyFilterWrapper(gymnasium.make("CartPole-v1"))
    with pytest.raises(ValueError, match="arm"):
        SafetyFilterWrapper(env, arm="two-step")
    with pytest.raises(ValueError, match="model"):
        SafetyFilterWrapper(env, model="neural")
    with pytest.raises(TypeError):
        SafetyFilterWrapper(env, not_a_filter_option=1)


def test_render_draws_the_robot_where_it_is() -> None:
    env = ZonoreachNavEnv(_line_scenario([], (4.0, 0.0)), render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first is not None and first.shape == (480, 480, 3) and first.dtype == np.uint8
    for _ in range(30):
        env.step(np.array([0.5, 0.0]))
    moved = env.render()
    assert moved is not None and np.any(moved != first)
    env.close()
    env.close()
    assert ZonoreachNavEnv().render() is None


# ---------------------------------------------------------------------- seeding
def test_seeded_resets_are_reproducible_and_seeds_differ() -> None:
    env = ZonoreachNavEnv("cubic")
    actions = np.random.default_rng(1).uniform([0.0, -0.5], [0.5, 0.5], size=(40, 2))

    def run(seed: int) -> tuple[np.ndarray, np.ndarray]:
        obs, _ = env.reset(seed=seed)
        observations = [obs]
        for a in actions:
            obs, _, terminated, truncated, _ = env.step(a)
            observations.append(obs)
            if terminated or truncated:
                break
        return np.array(observations), env.trajectory

    obs_a, traj_a = run(7)
    obs_b, traj_b = run(7)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(traj_a, traj_b)
    obs_c, _ = run(8)
    assert not np.array_equal(obs_a[0], obs_c[0])  # another layout and start
    # Unseeded resets continue the generator: a new layout every episode.
    env.reset(seed=7)
    first = env.scenario.world
    env.reset()
    assert env.scenario.world != first


def test_fixed_layout_differs_across_seeds_only_by_noise() -> None:
    env = ZonoreachNavEnv("cubic", randomize=False)
    o1, i1 = env.reset(seed=1)
    o2, i2 = env.reset(seed=2)
    np.testing.assert_array_equal(o1, o2)  # same nominal start; noise enters with the steps
    assert i1["scenario_seed"] is None and env.scenario == cubic_world()
    a = env.step(np.array([0.5, 0.0]))[4]["state"]
    env.reset(seed=1)
    b = env.step(np.array([0.5, 0.0]))[4]["state"]
    assert not np.array_equal(a, b) and np.allclose(a, b, atol=3e-4)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**20))
def test_scenario_seed_option_reproduces_the_scenario_factory(s: int) -> None:
    env = ZonoreachNavEnv("cubic")
    obs, info = env.reset(seed=0, options={"scenario_seed": s})
    expected = cubic_world(seed=s, randomize=True)
    assert info["scenario_seed"] == s and env.scenario == expected
    np.testing.assert_allclose(obs[:4], expected.start, atol=1e-6)
    np.testing.assert_allclose(obs[4:6], expected.world.goal - expected.start[:2], atol=1e-6)
    assert obs in env.observation_space and info["clearance"] >= 0.3


def test_wrapped_env_is_reproducible() -> None:
    env = SafetyFilterWrapper(ZonoreachNavEnv("cubic", action="plan"))
    runs = []
    for _ in range(2):
        infos, _ = _rollout(env, seed=11, steps=30, policy_seed=4)
        runs.append(infos)
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a["state"], b["state"])
        np.testing.assert_array_equal(a["applied_action"], b["applied_action"])
        assert (a["filter_status"], a["filter_reason"]) == (b["filter_status"], b["filter_reason"])


# ---------------------------------------------------------------------- the filter
@pytest.mark.parametrize(
    ("scenario", "kind", "steps"),
    [("cubic", "input", 300), ("cubic", "plan", 200), ("jetracer", "input", 150)],
)
def test_filter_prevents_the_collisions_of_an_adversarial_policy(
    scenario: str, kind: ActionKind, steps: int
) -> None:
    seed = 2
    bare_infos, bare_collided = _rollout(ZonoreachNavEnv(scenario, action=kind), seed, steps)
    assert bare_collided and bare_infos[-1]["clearance"] < 0.0

    env = SafetyFilterWrapper(ZonoreachNavEnv(scenario, action=kind, max_steps=steps))
    infos, collided = _rollout(env, seed, steps)
    assert not collided and len(infos) == steps
    clearance = np.array([i["clearance"] for i in infos])
    assert clearance.min() >= 0.0
    # The policy did push: it got at least 0.1 m closer to an obstacle than it started.
    assert clearance.min() < infos[0]["clearance"] - 0.1
    statuses = {i["filter_status"] for i in infos}
    assert statuses <= {"verified", "adjusted", "backup"} and "adjusted" in statuses
    for i in infos:
        assert set(i) >= {"filter_status", "filter_min_v", "filter_reason", "applied_action"}
        accepted = i["filter_status"] != "backup"
        assert (i["filter_reason"] is None) == accepted
        if accepted:
            assert i["filter_min_v"] > 1.0  # the tube was proven collision-free
        first = i["applied_action"] if kind == "input" else i["applied_action"][0]
        np.testing.assert_array_equal(first, i["applied_input"])
        assert 0.0 <= first[0] <= 0.5 + 1e-12  # the input box (full speed by default)


def test_the_speed_limit_alone_does_not_prevent_collisions() -> None:
    # arm="none" drives at the same speeds (the whole input box) without any check.
    env = SafetyFilterWrapper(ZonoreachNavEnv("cubic", max_steps=300), arm="none")
    infos, collided = _rollout(env, seed=2, steps=300)
    assert collided
    assert {i["filter_status"] for i in infos} == {"unchecked"}
    assert all(math.isnan(i["filter_min_v"]) for i in infos)


def test_wrapper_brakes_on_nan_and_accepts_filter_overrides() -> None:
    env = SafetyFilterWrapper(ZonoreachNavEnv(_line_scenario([], (4.0, 0.0))), model="affine")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([np.nan, 0.0]))
    assert info["filter_status"] == "backup" and "NaN" in info["filter_reason"]
    assert info["applied_action"].tolist() == [0.0, 0.0]  # the braking plan of reset
    assert env.last_result is not None and env.last_result.status == "backup"
    with pytest.raises(ValueError, match="action must have shape"):
        env.step(np.zeros((3, 2)))

    fast = SafetyFilterWrapper(
        ZonoreachNavEnv(_line_scenario([], (4.0, 0.0)), action="plan"),
        first_step_hi=[0.5, 0.5],
    )
    fast.reset(seed=0)
    _, _, _, _, info = fast.step(np.tile([0.5, 0.0], (3, 1)))
    assert info["filter_status"] == "verified"
    np.testing.assert_allclose(info["applied_action"], [[0.5, 0.0], [0.5, 0.0], [0.5, 0.0]])
    assert info["applied_input"].tolist() == [0.5, 0.0]


# ---------------------------------------------------------------------- optional import
def test_missing_gymnasium_gives_a_clear_import_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "gymnasium", None)
    monkeypatch.delitem(sys.modules, "zonoreach.sim.gym_env")
    with pytest.raises(ImportError, match=r"pip install 'zonoreach\[gym\]'"):
        importlib.import_module("zonoreach.sim.gym_env")


def test_zonoreach_sim_imports_without_gymnasium() -> None:
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import zonoreach.sim, zonoreach\n"
        "assert 'zonoreach.sim.gym_env' not in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr

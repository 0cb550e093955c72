"""Tests of `build_prompt`: content in the paper's spirit, overrides and validation."""

from __future__ import annotations

import ast
import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from zonoreach.llm import build_prompt, parse_plan, plan_json_schema
from zonoreach.llm.prompt import input_specs

from .fake_server import make_obs


@pytest.mark.parametrize("seed", range(20))
def test_prompt_states_pose_goal_distance_and_line_of_sight(obs_factory: Any, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(-4, 4, size=2)
    gx, gy = rng.uniform(-4, 4, size=2)
    psi = rng.uniform(-math.pi, math.pi)
    obs = obs_factory(x=x, y=y, psi=psi, goal=(gx, gy))
    text = build_prompt(obs)
    # Independent values (math, not the Observation properties).
    dist = math.hypot(gx - x, gy - y)
    los = math.atan2(gy - y, gx - x) - psi
    los = math.atan2(math.sin(los), math.cos(los))
    num = r"(-?\d+(?:\.\d+)?)"
    cur = re.search(
        rf"Current position: x={num}, y={num}, theta={num}, R={num}.*target is {num}\.", text
    )
    tgt = re.search(rf"target position x={num}, y={num}", text)
    assert cur is not None and tgt is not None
    printed = [float(g) for g in cur.groups() + tgt.groups()]
    np.testing.assert_allclose(printed, [x, y, psi, dist, los, gx, gy], rtol=0, atol=0.5e-3 + 1e-12)


def test_prompt_states_lidar_bounds_horizon_and_reply_format(obs_factory: Any) -> None:
    ranges = np.linspace(0.3, 3.5, 19)
    obs = obs_factory(ranges=ranges, beams=19, fov_deg=90.0, horizon=3, hi=(0.5, 0.5))
    text = build_prompt(obs)
    assert "A lidar with 19 beams" in text
    assert "from -45 to 45 degrees" in text
    assert "field of view 90 degrees" in text
    assert "If a lidar value is 3.5, there is no obstacle" in text
    listed = re.search(r"are: \[([^\]]*)\]", text)
    assert listed is not None
    values = np.array([float(s) for s in listed.group(1).split(",")])
    assert values.shape == (19,)
    np.testing.assert_allclose(values, ranges, atol=0.005 + 1e-12)
    # The paper raises the stated lower velocity bound to 0.1 m/s.
    assert "linear velocity is limited to [0.1, 0.5] m/s" in text
    assert "angular velocity to [-0.5, 0.5] rad/s" in text
    assert "horizon of 3 steps of 0.1 s" in text
    assert "LVel:[v1,v2,v3] AVel:[w1,w2,w3]" in text
    assert "the target is reached when R < 0.1" in text


@pytest.mark.parametrize(
    ("v_min", "lo", "stated"),
    [
        (None, 0.0, "[0, 0.5]"),
        (0.0, 0.0, "[0, 0.5]"),
        (0.2, 0.0, "[0.2, 0.5]"),
        (0.1, 0.3, "[0.3, 0.5]"),
    ],
)
def test_prompt_velocity_lower_bound_is_configurable(
    obs_factory: Any, v_min: float | None, lo: float, stated: str
) -> None:
    obs = obs_factory(lo=(lo, -0.5), hi=(0.5, 0.5))
    assert f"linear velocity is limited to {stated} m/s" in build_prompt(obs, prompt_v_min=v_min)


def test_prompt_v_min_above_upper_bound_is_rejected(obs_factory: Any) -> None:
    with pytest.raises(ValueError, match="prompt_v_min"):
        build_prompt(obs_factory(hi=(0.5, 0.5)), prompt_v_min=0.6)
    with pytest.raises(ValueError, match="prompt_v_min"):
        build_prompt(obs_factory(), prompt_v_min=math.nan)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 10])
def test_reply_format_in_prompt_is_what_the_parser_accepts(obs_factory: Any, n: int) -> None:
    text = build_prompt(obs_factory(horizon=7), horizon=n)
    assert f"horizon of {n} steps" in text
    m = re.search(r"of the form (LVel:\[[^\]]*\] AVel:\[[^\]]*\])", text)
    assert m is not None
    template = m.group(1)
    # Fill the template's placeholders with numbers, expanding "...": the result must parse.
    rng = np.random.default_rng(n)
    plan = rng.uniform(-0.5, 0.5, size=(n, 2))
    v_part, w_part = template.split(" ")
    for part in (v_part, w_part):
        names = part[part.index("[") + 1 : -1].split(",")
        assert names[0].endswith("1") and names[-1].endswith(str(n))
    reply = (
        "LVel:[" + ",".join(repr(float(v)) for v in plan[:, 0]) + "] "
        "AVel:[" + ",".join(repr(float(w)) for w in plan[:, 1]) + "]"
    )
    np.testing.assert_array_equal(parse_plan(reply, n), plan)


def test_prompt_decimals_and_robot_overrides(obs_factory: Any) -> None:
    obs = obs_factory(x=1.23456, y=-0.5, goal=(2.0, 2.0))
    text = build_prompt(obs, decimals=1, robot="JetRacer")
    assert text.startswith("You are the controller of a JetRacer.")
    assert "Current position: x=1.2, y=-0.5," in text
    # A tiny negative value is printed as 0, not "-0".
    text = build_prompt(obs_factory(x=-1e-5, y=0.25), decimals=3)
    assert "Current position: x=0, y=0.25," in text


def test_prompt_without_lidar(obs_factory: Any) -> None:
    obs = dataclasses.replace(obs_factory(), lidar_ranges=np.zeros(0), lidar_angles=np.zeros(0))
    text = build_prompt(obs)
    assert "No lidar readings are available." in text
    assert "lidar with" not in text


def test_prompt_is_deterministic_and_short(obs_factory: Any) -> None:
    obs = obs_factory(ranges=np.full(37, 1.2345))
    assert build_prompt(obs) == build_prompt(obs)
    # The paper's prompt is ~230 tokens; stay within a few times that (~4 chars/token).
    assert len(build_prompt(obs)) < 4 * 900


@pytest.mark.parametrize(
    ("change", "exc", "match"),
    [
        ({"state": np.array([0.0, np.nan, 1.0, 0.0])}, ValueError, "observation.state"),
        ({"state": np.array([0.0, 0.0, 1.0])}, ValueError, "observation.state"),
        ({"goal": np.array([1.0, 2.0, 3.0])}, ValueError, "observation.goal"),
        ({"goal": np.array([np.inf, 2.0])}, ValueError, "observation.goal"),
        ({"goal_radius": -1.0}, ValueError, "observation.goal_radius"),
        ({"lidar_ranges": np.full(37, np.nan)}, ValueError, "observation.lidar_ranges"),
        ({"lidar_ranges": np.full(37, -1.0)}, ValueError, "observation.lidar_ranges"),
        ({"lidar_angles": np.zeros(5)}, ValueError, "observation.lidar_angles"),
        ({"lidar_max_range": 0.0}, ValueError, "observation.lidar_max_range"),
        ({"horizon": 0}, ValueError, "observation.horizon"),
        ({"horizon": 2.5}, TypeError, "observation.horizon"),
        ({"input_lo": np.array([0.6, -0.5])}, ValueError, "observation.input_lo"),
        ({"input_lo": np.array([0.0, -0.5, 0.0])}, ValueError, "observation.input_lo"),
        ({"input_hi": np.array([0.5, np.nan])}, ValueError, "observation.input_hi"),
        ({"dt": 0.0}, ValueError, "observation.dt"),
    ],
)
def test_prompt_rejects_malformed_observations(
    obs_factory: Any, change: dict[str, Any], exc: type, match: str
) -> None:
    obs = dataclasses.replace(obs_factory(), **change)
    with pytest.raises(exc, match=match):
        build_prompt(obs)


def test_prompt_argument_validation(obs_factory: Any) -> None:
    obs = obs_factory()
    with pytest.raises(TypeError, match="observation must be an Observation"):
        build_prompt({"state": [0, 0, 1, 0]})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="horizon"):
        build_prompt(obs, horizon=0)
    with pytest.raises(TypeError, match="horizon"):
        build_prompt(obs, horizon=2.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="decimals"):
        build_prompt(obs, decimals=-1)
    with pytest.raises(TypeError, match="robot"):
        build_prompt(obs, robot=3)  # type: ignore[arg-type]


def _imports(path: Path) -> tuple[set[str], set[str]]:
    """Return (module-level imports, imports inside functions) of a source file."""
    tree = ast.parse(path.read_text())
    top: set[str] = set()
    nested: set[str] = set()

    def names(node: ast.AST) -> list[str]:
        if isinstance(node, ast.Import):
            return [a.name for a in node.names]
        if isinstance(node, ast.ImportFrom):
            base = ("." * node.level) + (node.module or "")
            return [base]
        return []

    for stmt in tree.body:
        top.update(names(stmt))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for sub in ast.walk(node):
                nested.update(names(sub))
    return top, nested


def test_llm_layer_imports_only_allowed_modules() -> None:
    import zonoreach.llm as llm

    allowed_roots = {"numpy", "zonoreach", "__future__", "openai"}
    stdlib = {
        "collections",
        "dataclasses",
        "functools",
        "http",
        "json",
        "logging",
        "math",
        "numbers",
        "os",
        "queue",
        "re",
        "socket",
        "ssl",
        "threading",
        "time",
        "typing",
        "urllib",
        "weakref",
        "zlib",
    }
    files = sorted(Path(llm.__file__).parent.glob("*.py"))
    assert {f.name for f in files} >= {"__init__.py", "prompt.py", "parser.py", "planners.py"}
    for path in files:
        top, nested = _imports(path)
        for name in top | nested:
            if name.startswith("."):
                continue
            root = name.split(".")[0]
            assert root in allowed_roots | stdlib, f"{path.name} imports {name}"
            if root == "zonoreach":
                assert name in ("zonoreach.observation", "zonoreach._validation"), (
                    f"{path.name} imports {name}"
                )
        # openai is optional: imported lazily, never at module level.
        assert not any(n.split(".")[0] == "openai" for n in top), path.name


# --------------------------------------------------------------------- robot-aware, compact


def _scenario_obs(name: str) -> Any:
    from zonoreach.sim import SCENARIOS

    return SCENARIOS[name]().observation()


@pytest.mark.parametrize("style", ["full", "compact"])
def test_a_car_gets_steering_and_a_unicycle_angular_velocity(style: str) -> None:
    car = build_prompt(_scenario_obs("jetracer"), style=style)
    assert "steering angle (rad)" in car and "angular velocity" not in car
    assert "TurtleBot" not in car and "car-like" in car
    bot = build_prompt(_scenario_obs("cubic"), style=style)
    assert "angular velocity (rad/s)" in bot and "steering" not in bot
    assert "TurtleBot3" in bot


def test_unknown_input_names_are_used_as_they_are() -> None:
    obs = dataclasses.replace(make_obs(), input_names=("v", "u2"))
    text = build_prompt(obs)
    assert "input u2" in text
    assert input_specs(("v", "u2"))[1].unit == ""
    with pytest.raises(ValueError, match="input_names"):
        build_prompt(dataclasses.replace(make_obs(), input_names=("v",)))


@pytest.mark.parametrize("name", ["cubic", "house", "jetracer"])
def test_compact_prompt_keeps_the_facts_in_a_third_of_the_text(name: str) -> None:
    obs = _scenario_obs(name)
    full, compact = build_prompt(obs), build_prompt(obs, style="compact")
    assert len(compact) * 2.5 < len(full)
    assert len(compact) < 1000  # characters: about 350 tokens (SmolLM2), fits a 512-token context
    for fact in (
        f"R={round(obs.goal_distance, 3):g}".rstrip("0"),
        "LVel:[",
        "AVel:[",
        f"{obs.horizon} values",
    ):
        assert fact in compact, fact
    # The nearest lidar range is stated (one decimal), wherever it is.
    near = min(obs.lidar_ranges)
    assert f":{round(near, 1):g}" in compact or f":{round(near, 1)}" in compact


def test_json_reply_format_and_schema_agree() -> None:
    obs = _scenario_obs("jetracer")
    text = build_prompt(obs, reply_format="json", style="compact")
    assert '{"LVel": [v1,v2,...,v5], "AVel": [w1,w2,...,w5]}' in text
    schema = plan_json_schema(obs)
    assert schema["properties"]["AVel"]["items"]["maximum"] == float(obs.input_hi[1])
    assert "steering angle" in schema["properties"]["AVel"]["description"]
    with pytest.raises(ValueError, match="reply_format"):
        build_prompt(obs, reply_format="yaml")
    with pytest.raises(ValueError, match="style"):
        build_prompt(obs, style="tiny")

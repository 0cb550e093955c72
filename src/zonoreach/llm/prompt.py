"""The natural-language prompt that asks an LLM for a plan (paper Fig. "prompt").

The prompt follows the paper's prompt in content — robot description, pose
``(x, y, theta)``, target, reaching radius ``R`` (distance to the target), line-of-sight
angle, lidar ranges with beam count and field of view, input bounds, horizon and the
one-line reply format ``LVel:[v1,...,vN] AVel:[w1,...,wN]`` — with its typos fixed and every
number taken from the `Observation`.

As in the paper (Sec. "Implementation details"), the linear-velocity lower bound stated in
the prompt is raised to ``prompt_v_min`` (0.1 m/s by default) because an LLM told that
``v = 0`` is allowed tends to answer all zeros; the safety filter still enforces the true
bounds.

The prompt knows the robot from ``observation.input_names``: a unicycle (``("v",
"omega")``) is told about linear and angular velocity, a car (``("v", "steering")``) about
speed and steering angle, each with its unit. ``style="compact"`` writes a short prompt for
small contexts (the lidar summarised per sector), and ``reply_format="json"`` asks for the
structured reply ``{"LVel": [...], "AVel": [...]}`` whose schema `plan_json_schema` gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any

import numpy as np

from zonoreach.observation import Observation

from .parser import PLAN_LABELS, REPLY_FORMATS

__all__ = [
    "build_prompt",
    "plan_json_schema",
    "InputSpec",
    "input_specs",
    "DEFAULT_ROBOT",
    "DEFAULT_CAR_ROBOT",
    "DEFAULT_PROMPT_V_MIN",
    "PROMPT_STYLES",
]

#: Robot description used in the first sentence of the prompt.
DEFAULT_ROBOT = "2D differential-drive robot (TurtleBot3)"
"""Robot description used in the prompt by default (unicycle inputs ``v, omega``)."""
DEFAULT_CAR_ROBOT = "2D car-like robot with front-wheel steering (JetRacer)"
"""Robot description used by default when the second input is a steering angle."""
PROMPT_STYLES: tuple[str, str] = ("full", "compact")
"""Prompt styles: the paper's ``"full"`` prompt and a ``"compact"`` one for small contexts."""
#: Lidar sectors of the compact prompt (the minimum range of each sector is stated).
COMPACT_SECTORS = 9


@dataclass(frozen=True)
class InputSpec:
    """What the prompt says about one input component.

    Attributes
    ----------
    name : str
        The name in ``observation.input_names`` (e.g. ``"omega"``).
    quantity : str
        Plain-language name, e.g. ``"angular velocity"``.
    unit : str
        Unit, e.g. ``"rad/s"`` (empty if unknown).
    meaning : str
        One clause on its effect, e.g. ``"a positive value turns left"``.
    """

    name: str
    quantity: str
    unit: str
    meaning: str


_KNOWN_INPUTS: dict[str, tuple[str, str, str]] = {
    "v": ("linear velocity", "m/s", "a positive value moves forward"),
    "speed": ("linear velocity", "m/s", "a positive value moves forward"),
    "omega": ("angular velocity", "rad/s", "a positive value turns left"),
    "w": ("angular velocity", "rad/s", "a positive value turns left"),
    "steering": ("steering angle", "rad", "a positive angle steers left"),
    "delta": ("steering angle", "rad", "a positive angle steers left"),
}


def input_specs(input_names: tuple[str, ...]) -> tuple[InputSpec, ...]:
    """Return the `InputSpec` of each input name (known names get quantity and unit).

    Parameters
    ----------
    input_names : tuple of str
        ``observation.input_names``.

    Returns
    -------
    tuple of InputSpec
        One per name; an unknown name is described by the name itself, without a unit.

    Examples
    --------
    >>> [s.quantity for s in input_specs(("v", "steering"))]
    ['linear velocity', 'steering angle']
    >>> input_specs(("v", "u2"))[1].unit
    ''
    """
    out = []
    for name in input_names:
        if not isinstance(name, str):
            raise TypeError(f"input_names must be strings, got {type(name).__name__}")
        quantity, unit, meaning = _KNOWN_INPUTS.get(name.lower(), (f"input {name}", "", ""))
        out.append(InputSpec(name, quantity, unit, meaning))
    return tuple(out)


DEFAULT_PROMPT_V_MIN = 0.1
"""Lower bound on the linear velocity stated in the prompt (m/s), as in the paper."""


def _finite_vector(value: object, name: str, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array, raising ValueError naming ``name``."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array") from None
    if a.ndim != 1 or (size is not None and a.shape[0] != size):
        want = f"({size},)" if size is not None else "(k,)"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return a


def _finite_scalar(value: object, name: str) -> float:
    """Return ``value`` as a finite float, raising TypeError/ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def _check_observation(observation: object) -> Observation:
    """Return ``observation`` after validating every field a planner reads.

    Raises TypeError if it is not an `Observation`, ValueError naming the bad field
    otherwise. Planners may have up to 2 inputs ``[v, omega]`` (the reply format).
    """
    if not isinstance(observation, Observation):
        raise TypeError(f"observation must be an Observation, got {type(observation).__name__}")
    obs = observation
    state = _finite_vector(obs.state, "observation.state")
    if state.shape[0] < 4:
        raise ValueError(
            f"observation.state must hold at least [px, py, cos psi, sin psi], "
            f"got shape {state.shape}"
        )
    _finite_vector(obs.goal, "observation.goal", 2)
    if _finite_scalar(obs.goal_radius, "observation.goal_radius") < 0:
        raise ValueError(f"observation.goal_radius must be >= 0, got {obs.goal_radius}")
    ranges = _finite_vector(obs.lidar_ranges, "observation.lidar_ranges")
    _finite_vector(obs.lidar_angles, "observation.lidar_angles", ranges.shape[0])
    max_range = _finite_scalar(obs.lidar_max_range, "observation.lidar_max_range")
    if max_range <= 0:
        raise ValueError(f"observation.lidar_max_range must be > 0, got {max_range}")
    if np.any(ranges < 0):
        raise ValueError("observation.lidar_ranges must be >= 0")
    if isinstance(obs.horizon, bool) or not isinstance(obs.horizon, Integral):
        raise TypeError(f"observation.horizon must be an int, got {type(obs.horizon).__name__}")
    if obs.horizon < 1:
        raise ValueError(f"observation.horizon must be >= 1, got {obs.horizon}")
    lo = _finite_vector(obs.input_lo, "observation.input_lo", len(PLAN_LABELS))
    hi = _finite_vector(obs.input_hi, "observation.input_hi", len(PLAN_LABELS))
    if np.any(lo > hi):
        raise ValueError("observation.input_lo must be <= observation.input_hi")
    if _finite_scalar(obs.dt, "observation.dt") <= 0:
        raise ValueError(f"observation.dt must be > 0, got {obs.dt}")
    names = obs.input_names
    if (
        not isinstance(names, tuple)
        or len(names) != len(PLAN_LABELS)
        or not all(isinstance(n, str) for n in names)
    ):
        raise ValueError(
            f"observation.input_names must be a tuple of {len(PLAN_LABELS)} str, got {names!r}"
        )
    return obs


def _placeholders(symbol: str, n: int) -> str:
    """Return ``"s1,s2,s3"`` for small ``n`` and ``"s1,s2,...,sN"`` otherwise."""
    if n <= 3:
        return ",".join(f"{symbol}{i}" for i in range(1, n + 1))
    return f"{symbol}1,{symbol}2,...,{symbol}{n}"


def _int_arg(value: object, name: str, minimum: int) -> int:
    """Return ``value`` as an int >= ``minimum``, raising TypeError/ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise TypeError(f"{name} must be an int, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def _bounds(obs: Observation, prompt_v_min: float | None) -> tuple[float, float, float, float]:
    """Return the stated ``(v_lo, v_hi, u2_lo, u2_hi)``: v's floor raised to prompt_v_min."""
    lo = np.asarray(obs.input_lo, dtype=float)
    hi = np.asarray(obs.input_hi, dtype=float)
    v_lo = float(lo[0])
    if prompt_v_min is not None:
        v_floor = _finite_scalar(prompt_v_min, "prompt_v_min")
        if v_floor > hi[0]:
            raise ValueError(
                f"prompt_v_min={v_floor} exceeds the upper velocity bound input_hi[0]={hi[0]}"
            )
        v_lo = max(v_lo, v_floor)
    return v_lo, float(hi[0]), float(lo[1]), float(hi[1])


def _horizon(obs: Observation, horizon: int | None) -> int:
    if horizon is None:
        return int(obs.horizon)
    if isinstance(horizon, bool) or not isinstance(horizon, Integral):
        raise TypeError(f"horizon must be an int or None, got {type(horizon).__name__}")
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    return int(horizon)


def plan_json_schema(
    observation: Observation,
    *,
    horizon: int | None = None,
    prompt_v_min: float | None = DEFAULT_PROMPT_V_MIN,
) -> dict[str, Any]:
    """Return the JSON schema of the structured reply ``{"LVel": [...], "AVel": [...]}``.

    Both arrays have exactly ``horizon`` numbers, bounded by the bounds the prompt states
    (v from ``max(input_lo[0], prompt_v_min)``); no other key is allowed. Sent as the
    ``response_format`` of type ``json_schema`` by ``OpenAIPlanner(reply_format="json")``,
    so that a server with constrained decoding (OpenAI, llama.cpp, vLLM) can only emit a
    well-formed plan. The reply is still parsed strictly (`parse_plan_json`) and checked
    by the safety filter: the schema is a hint to the sampler, not a guarantee.

    Parameters
    ----------
    observation : Observation
        Supplies the input bounds and the default horizon.
    horizon : int, optional
        Array length N; defaults to ``observation.horizon``.
    prompt_v_min : float or None, optional
        As in `build_prompt`.

    Returns
    -------
    dict
        A JSON schema (draft 2020-12 subset understood by OpenAI and llama.cpp).

    Raises
    ------
    TypeError, ValueError
        As `build_prompt`.

    Examples
    --------
    >>> import numpy as np
    >>> obs = open_field(  # nothing in sight (src/conftest.py)
    ...     horizon=3, goal=[1.0, 1.0], angles=np.radians([-45.0, 0.0, 45.0]))
    >>> schema = plan_json_schema(obs)
    >>> schema["required"], schema["properties"]["LVel"]["minItems"]
    (['LVel', 'AVel'], 3)
    >>> schema["properties"]["LVel"]["items"]
    {'type': 'number', 'minimum': 0.1, 'maximum': 0.5}
    """
    obs = _check_observation(observation)
    n = _horizon(obs, horizon)
    v_lo, v_hi, w_lo, w_hi = _bounds(obs, prompt_v_min)
    specs = input_specs(obs.input_names)

    def array(lo: float, hi: float, spec: InputSpec) -> dict[str, Any]:
        unit = f" ({spec.unit})" if spec.unit else ""
        return {
            "type": "array",
            "description": f"{n} values of the {spec.quantity}{unit}, first applied first",
            "items": {"type": "number", "minimum": lo, "maximum": hi},
            "minItems": n,
            "maxItems": n,
        }

    v_label, w_label = PLAN_LABELS
    return {
        "type": "object",
        "properties": {
            v_label: array(v_lo, v_hi, specs[0]),
            w_label: array(w_lo, w_hi, specs[1]),
        },
        "required": [v_label, w_label],
        "additionalProperties": False,
    }


def build_prompt(
    observation: Observation,
    *,
    horizon: int | None = None,
    prompt_v_min: float | None = DEFAULT_PROMPT_V_MIN,
    robot: str | None = None,
    decimals: int = 3,
    style: str = "full",
    reply_format: str = "text",
) -> str:
    """Return the prompt asking an LLM for the next plan, built from ``observation``.

    Parameters
    ----------
    observation : Observation
        Current pose, goal, lidar scan, input bounds, horizon and input names. The inputs
        are described from ``observation.input_names`` (`input_specs`): ``("v",
        "omega")`` is linear velocity (m/s) and angular velocity (rad/s), ``("v",
        "steering")`` speed (m/s) and steering angle (rad).
    horizon : int, optional
        Number of inputs N to ask for; defaults to ``observation.horizon``.
    prompt_v_min : float or None, optional
        Lower bound on v stated in the prompt (m/s): the prompt says
        ``v in [max(input_lo[0], prompt_v_min), input_hi[0]]``. Default 0.1 as in the
        paper; ``None`` states the true bound ``input_lo[0]``.
    robot : str, optional
        Robot description for the first sentence; default `DEFAULT_ROBOT`, or
        `DEFAULT_CAR_ROBOT` when the second input is a steering angle.
    decimals : int, optional
        Decimals for pose, goal and angles (>= 0); lidar ranges use ``min(decimals, 2)``.
        Trailing zeros are dropped (``0.500`` is written ``0.5``).
    style : {"full", "compact"}, optional
        ``"full"``: the paper's prompt, every lidar beam (the cubic world's is 757
        tokens of SmolLM2). ``"compact"``: the same facts in a few short lines, the lidar
        reduced to the nearest range in each of 9 sectors (345-354 tokens in the three
        scenarios), for small contexts.
    reply_format : {"text", "json"}, optional
        Ask for ``LVel:[...] AVel:[...]`` (`parse_plan`) or for the JSON object
        ``{"LVel": [...], "AVel": [...]}`` (`parse_plan_json`, `plan_json_schema`).

    Returns
    -------
    str
        The prompt, one instruction per line.

    Raises
    ------
    TypeError
        If ``observation`` is not an `Observation` or an argument has the wrong type.
    ValueError
        If a field of ``observation`` is malformed (named in the message), ``horizon < 1``,
        ``decimals < 0``, ``prompt_v_min`` exceeds ``input_hi[0]``, or ``style`` /
        ``reply_format`` is unknown.

    Examples
    --------
    >>> import numpy as np
    >>> obs = open_field(  # nothing in sight (src/conftest.py)
    ...     horizon=3, goal=[1.0, 1.0], angles=np.radians([-45.0, 0.0, 45.0]))
    >>> text = build_prompt(obs)
    >>> "LVel:[v1,v2,v3] AVel:[w1,w2,w3]" in text
    True
    >>> "R=1.414" in text and "[0.1, 0.5] m/s" in text
    True

    A car is told about its steering angle:

    >>> import dataclasses
    >>> car = dataclasses.replace(obs, input_names=("v", "steering"))
    >>> "steering angle (rad)" in build_prompt(car, style="compact")
    True
    """
    obs = _check_observation(observation)
    n = _horizon(obs, horizon)
    d = _int_arg(decimals, "decimals", 0)
    if robot is not None and not isinstance(robot, str):
        raise TypeError(f"robot must be a str or None, got {type(robot).__name__}")
    if style not in PROMPT_STYLES:
        raise ValueError(f"style must be one of {PROMPT_STYLES}, got {style!r}")
    if reply_format not in REPLY_FORMATS:
        raise ValueError(f"reply_format must be one of {REPLY_FORMATS}, got {reply_format!r}")
    v_lo, v_hi, w_lo, w_hi = _bounds(obs, prompt_v_min)
    specs = input_specs(obs.input_names)
    steering = specs[1].quantity == "steering angle"
    if robot is None:
        robot = DEFAULT_CAR_ROBOT if steering else DEFAULT_ROBOT
    dr = min(d, 2)

    def f(x: float, k: int = d) -> str:
        # Compact numbers keep the prompt short (the paper counts its tokens); "+ 0.0"
        # turns a rounded -0.0 into 0.
        text = f"{round(float(x), k) + 0.0:.{k}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text

    def unit(spec: InputSpec) -> str:
        return f" ({spec.unit})" if spec.unit else ""

    x, y = (float(c) for c in obs.position)
    gx, gy = (float(c) for c in np.asarray(obs.goal, dtype=float))
    v_label, w_label = PLAN_LABELS
    s0, s1 = specs
    if reply_format == "text":
        reply = f"{v_label}:[{_placeholders('v', n)}] {w_label}:[{_placeholders('w', n)}]"
        reply_desc = f"one line of the form {reply}"
    else:
        reply = (
            f'{{"{v_label}": [{_placeholders("v", n)}], "{w_label}": [{_placeholders("w", n)}]}}'
        )
        reply_desc = f"one JSON object of the form {reply}"
    ranges = np.asarray(obs.lidar_ranges, dtype=float)
    deg = np.degrees(np.asarray(obs.lidar_angles, dtype=float))
    bounds = (
        f"The {s0.quantity} is limited to [{f(v_lo)}, {f(v_hi)}]{s0.unit and ' ' + s0.unit} "
        f"and the {s1.quantity} to [{f(w_lo)}, {f(w_hi)}]{s1.unit and ' ' + s1.unit}."
    )
    status = (
        f"Current position: x={f(x)}, y={f(y)}, theta={f(obs.heading)}, R={f(obs.goal_distance)}"
    )

    if style == "compact":
        lines = [
            f"You control a {robot}. Output {reply_desc} and nothing else: "
            f"{n} values of {s0.quantity}{unit(s0)} in {v_label}, then {n} values of "
            f"{s1.quantity}{unit(s1)} in {w_label} ({s1.meaning}), one per {f(obs.dt)} s step.",
            bounds,
            f"Target: x={f(gx)}, y={f(gy)}, reached when the distance R < {f(obs.goal_radius)}. "
            f"{status}, LOS={f(obs.line_of_sight)} rad (keep it zero; positive means the "
            "target is to the left).",
        ]
        if ranges.size:
            sectors = np.array_split(np.arange(ranges.size), min(COMPACT_SECTORS, ranges.size))
            near = ", ".join(
                f"{f(deg[idx].mean(), 0)}deg:{f(ranges[idx].min(), 1)}" for idx in sectors
            )
            lines.append(
                f"Nearest obstacle (m) per direction (deg from heading, + is left; "
                f"{f(obs.lidar_max_range, 1)} means free): {near}. Avoid obstacles."
            )
        return "\n".join(lines)

    motion = (
        f"The robot is controlled by a {s0.quantity}{unit(s0)} to move forward and a "
        f"{s1.quantity}{unit(s1)} to "
        + ("steer the front wheels" if steering else "rotate about the z-axis")
        + f"; {s1.meaning}."
    )
    lines = [
        f"You are the controller of a {robot}. Please infer the control inputs (planned actions).",
        "The robot's pose is its x (m) and y (m) position and its orientation theta (rad) "
        "about the z-axis, counter-clockwise positive.",
        motion,
        "At each time step you are given the current position and orientation as x, y and "
        "theta, the reaching radius R (the distance to the target) and the line-of-sight (LOS) "
        "angle from the robot's heading to the target (rad, positive when the target is to the "
        "left).",
        f"Your task is to generate control inputs ({s0.quantity} and {s1.quantity}) that guide "
        "the robot to the target position.",
        f"At each time step you create a sequence of control inputs (planned actions) over a "
        f"horizon of {n} steps of {f(obs.dt)} s each, of which only the first one is applied.",
        f"Your output is only {reply_desc}, where the first array holds the "
        f"{n} values of the {s0.quantity}{unit(s0)} and the second the {n} values of the "
        f"{s1.quantity}{unit(s1)}. Please do not output any other words.",
        bounds,
    ]
    if ranges.size:
        readings = ", ".join(f(r, dr) for r in ranges)
        lines += [
            f"A lidar with {ranges.size} beams looks forward from {f(deg[0], 1)} to "
            f"{f(deg[-1], 1)} degrees (field of view {f(abs(deg[-1] - deg[0]), 1)} degrees). "
            f"If a lidar value is {f(obs.lidar_max_range, dr)}, there is no obstacle in that "
            "beam direction.",
            f"The lidar ranges (m), in beam order, are: [{readings}].",
        ]
    else:
        lines.append("No lidar readings are available.")
    lines += [
        f"Generate planned actions that move the robot to the target position x={f(gx)}, "
        f"y={f(gy)} by minimizing R while avoiding obstacles; the target is reached when "
        f"R < {f(obs.goal_radius)}.",
        f"{status}, and the LOS angle of the current location with the target is "
        f"{f(obs.line_of_sight)}. Try to keep it zero.",
        "Just write the output and do not write anything else.",
    ]
    return "\n".join(lines)

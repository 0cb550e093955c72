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
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np

from zonoreach.observation import Observation

from .parser import PLAN_LABELS

__all__ = ["build_prompt", "DEFAULT_ROBOT", "DEFAULT_PROMPT_V_MIN"]

#: Robot description used in the first sentence of the prompt.
DEFAULT_ROBOT = "2D differential-drive robot (TurtleBot3)"
"""Robot description used in the prompt by default."""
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
    return obs


def _placeholders(symbol: str, n: int) -> str:
    """Return ``"s1,s2,s3"`` for small ``n`` and ``"s1,s2,...,sN"`` otherwise."""
    if n <= 3:
        return ",".join(f"{symbol}{i}" for i in range(1, n + 1))
    return f"{symbol}1,{symbol}2,...,{symbol}{n}"


def build_prompt(
    observation: Observation,
    *,
    horizon: int | None = None,
    prompt_v_min: float | None = DEFAULT_PROMPT_V_MIN,
    robot: str = DEFAULT_ROBOT,
    decimals: int = 3,
) -> str:
    """Return the prompt asking an LLM for the next plan, built from ``observation``.

    Parameters
    ----------
    observation : Observation
        Current pose, goal, lidar scan, input bounds and horizon. Input 0 is the linear
        velocity v (m/s), input 1 the angular velocity omega (rad/s).
    horizon : int, optional
        Number of inputs N to ask for; defaults to ``observation.horizon``.
    prompt_v_min : float or None, optional
        Lower bound on v stated in the prompt (m/s): the prompt says
        ``v in [max(input_lo[0], prompt_v_min), input_hi[0]]``. Default 0.1 as in the
        paper; ``None`` states the true bound ``input_lo[0]``.
    robot : str, optional
        Robot description for the first sentence.
    decimals : int, optional
        Decimals for pose, goal and angles (>= 0); lidar ranges use ``min(decimals, 2)``.
        Trailing zeros are dropped (``0.500`` is written ``0.5``).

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
        ``decimals < 0``, or ``prompt_v_min`` exceeds ``input_hi[0]``.

    Examples
    --------
    >>> import numpy as np
    >>> obs = Observation(
    ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([1.0, 1.0]), goal_radius=0.1,
    ...     lidar_ranges=np.full(3, 3.5), lidar_angles=np.radians([-45.0, 0.0, 45.0]),
    ...     lidar_max_range=3.5, horizon=3,
    ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
    >>> text = build_prompt(obs)
    >>> "LVel:[v1,v2,v3] AVel:[w1,w2,w3]" in text
    True
    >>> "R=1.414" in text and "[0.1, 0.5] m/s" in text
    True
    """
    obs = _check_observation(observation)
    if horizon is None:
        n = int(obs.horizon)
    else:
        if isinstance(horizon, bool) or not isinstance(horizon, Integral):
            raise TypeError(f"horizon must be an int or None, got {type(horizon).__name__}")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        n = int(horizon)
    if isinstance(decimals, bool) or not isinstance(decimals, Integral):
        raise TypeError(f"decimals must be an int, got {type(decimals).__name__}")
    if decimals < 0:
        raise ValueError(f"decimals must be >= 0, got {decimals}")
    if not isinstance(robot, str):
        raise TypeError(f"robot must be a str, got {type(robot).__name__}")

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

    d = int(decimals)
    dr = min(d, 2)

    def f(x: float, k: int = d) -> str:
        # Compact numbers keep the prompt short (the paper counts its tokens); "+ 0.0"
        # turns a rounded -0.0 into 0.
        text = f"{round(float(x), k) + 0.0:.{k}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text

    x, y = (float(c) for c in obs.position)
    gx, gy = (float(c) for c in np.asarray(obs.goal, dtype=float))
    v_label, w_label = PLAN_LABELS
    reply = f"{v_label}:[{_placeholders('v', n)}] {w_label}:[{_placeholders('w', n)}]"

    lines = [
        f"You are the controller of a {robot}. Please infer the control inputs (planned actions).",
        "The robot's pose is its x (m) and y (m) position and its orientation theta (rad) "
        "about the z-axis, counter-clockwise positive.",
        "The robot is controlled by a linear velocity (m/s) to move forward and an angular "
        "velocity (rad/s) to rotate about the z-axis; a positive angular velocity turns left.",
        "At each time step you are given the current position and orientation as x, y and "
        "theta, the reaching radius R (the distance to the target) and the line-of-sight (LOS) "
        "angle from the robot's heading to the target (rad, positive when the target is to the "
        "left).",
        "Your task is to generate control inputs (linear and angular velocities) that guide "
        "the robot to the target position.",
        f"At each time step you create a sequence of control inputs (planned actions) over a "
        f"horizon of {n} steps of {f(obs.dt)} s each, of which only the first one is applied.",
        f"Your output is only one line of the form {reply}, where the first array holds the "
        f"{n} linear velocities (m/s) and the second the {n} angular velocities (rad/s). "
        "Please do not output any other words.",
        f"The linear velocity is limited to [{f(v_lo)}, {f(hi[0])}] m/s and the angular "
        f"velocity to [{f(lo[1])}, {f(hi[1])}] rad/s.",
    ]
    ranges = np.asarray(obs.lidar_ranges, dtype=float)
    if ranges.size:
        deg = np.degrees(np.asarray(obs.lidar_angles, dtype=float))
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
        f"Current position: x={f(x)}, y={f(y)}, theta={f(obs.heading)}, R={f(obs.goal_distance)}"
        f", and the LOS angle of the current location with the target is "
        f"{f(obs.line_of_sight)}. Try to keep it zero.",
        "Just write the output and do not write anything else.",
    ]
    return "\n".join(lines)

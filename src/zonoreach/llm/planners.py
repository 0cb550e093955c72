"""Planners that propose an input sequence from an `Observation`.

Every planner has ``plan(observation) -> ndarray (N, 2) | None`` and keeps ``last_error``
and ``last_reply`` (the reason of the last failure and the raw text of the last reply).
``None`` means "no plan this step": the safety filter then falls back to its backup plan,
so the robot never waits on, or trusts, the planner (SPEC.md §5). All planners speak the
same text format: their plans go through `format_plan` / `parse_plan`.

- `OpenAIPlanner` asks any OpenAI-compatible chat-completions server (OpenAI, Ollama, vLLM,
  llama.cpp) under a hard wall-clock budget, with bounded reply size and one request in
  flight (standard library HTTP: no client package needed).
- `HeuristicPlanner` is the offline default: goal seeking with lidar-based slow-down and
  turn-away.
- `ReplayPlanner` replays recorded replies; `AdversarialPlanner` steers at the nearest
  obstacle at full speed (to exercise the safety filter in tests).
"""

from __future__ import annotations

import functools
import http.client
import json
import logging
import math
import os
import queue
import socket
import ssl
import threading
import time
import urllib.parse
import weakref
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zonoreach._validation import as_rng
from zonoreach.observation import Observation

from .parser import (
    REPLY_FORMATS,
    PlanParseError,
    _check_horizon,
    format_plan,
    max_reply_chars,
    parse_plan,
    parse_plan_json,
)
from .prompt import (
    DEFAULT_PROMPT_V_MIN,
    PROMPT_STYLES,
    _check_observation,
    build_prompt,
    plan_json_schema,
)

__all__ = [
    "Planner",
    "OpenAIPlanner",
    "HeuristicPlanner",
    "ReplayPlanner",
    "AdversarialPlanner",
    "PlannerStats",
    "DEFAULT_MODEL",
    "DEFAULT_BASE_URL",
    "RESPONSE_FORMAT_TYPES",
    "default_max_tokens",
    "default_max_response_bytes",
]

_log = logging.getLogger(__name__)

#: Model used when neither the ``model`` argument nor ``ZONOREACH_LLM_MODEL`` is set (paper).
DEFAULT_MODEL = "gpt-4o"
"""Model used when neither ``model`` nor ``ZONOREACH_LLM_MODEL`` is set."""
DEFAULT_BASE_URL = "https://api.openai.com/v1"
"""Server used when neither ``base_url`` nor an environment variable is set."""


@runtime_checkable
class Planner(Protocol):
    """Anything that proposes an input sequence: ``plan(observation) -> (N, m) | None``.

    Attributes
    ----------
    last_error : str or None
        Why the last call returned None (None after a success).
    last_reply : str or None
        Raw text of the last reply (None if there was none).

    Examples
    --------
    >>> isinstance(HeuristicPlanner(), Planner)
    True
    """

    last_error: str | None
    last_reply: str | None

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return a plan of shape (observation.horizon, m), or None if there is none.

        Parameters
        ----------
        observation : Observation
            Current observation; ``observation.input_names`` names the m input
            components (``v`` in m/s, ``omega`` in rad/s for the unicycle).

        Returns
        -------
        ndarray, shape (observation.horizon, m) or None
            One input per row, first row applied first. None means "no plan this step"
            (the reason goes to ``last_error``); the safety filter then uses its backup.

        Raises
        ------
        TypeError, ValueError
            If ``observation`` is malformed. Planner failures (timeouts, unparsable
            replies) are not errors: they return None.

        Examples
        --------
        >>> import numpy as np
        >>> obs = open_field(horizon=4)  # nothing in sight (src/conftest.py)
        >>> planner: Planner = HeuristicPlanner()
        >>> planner.plan(obs).shape, planner.last_error
        ((4, 2), None)
        """
        ...


def _wrap(angle: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Return ``angle`` wrapped to (-pi, pi] (rad)."""
    return np.arctan2(np.sin(angle), np.cos(angle))


def _positive(value: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float > 0 (>= 0 with ``allow_zero``), else raise."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {x}")
    return x


def _text_to_plan(
    planner: _TextPlanner,
    text: str,
    horizon: int,
    parser: Callable[[str, int], NDArray[np.float64]] | None = None,
) -> NDArray[np.float64] | None:
    """Return ``parser(text, horizon)`` (default `parse_plan`), or None with the reason in
    ``last_error``."""
    planner.last_reply = text
    try:
        plan = (parser or parse_plan)(text, horizon)
    except PlanParseError as err:
        planner.last_error = f"unparsable reply: {err}"
        return None
    planner.last_error = None
    return plan


class _TextPlanner:
    """State shared by all planners: the last reply text and the last failure reason."""

    last_error: str | None
    last_reply: str | None

    def __init__(self) -> None:
        self.last_error = None
        self.last_reply = None


# --------------------------------------------------------------------------- heuristic


#: Footprint radius (m) `HeuristicPlanner` assumes when none is given: a car-like robot
#: (inputs ``v, steering``: the JetRacer) and a differential-drive one (the TurtleBot3).
_DEFAULT_FOOTPRINT = {"bicycle": 0.25, "unicycle": 0.105}
#: Speed fractions and turn commands of the candidate arcs `HeuristicPlanner` rolls out.
_SPEED_FRACTIONS = (1.0, 0.7, 0.4, 0.15, 0.0)
_N_TURNS = 11
#: Cost-to-go weights of `HeuristicPlanner`: a cell closer than ``r + margin / 2`` to a
#: seen point costs this much more than a free one ...
_BLOCKED_COST = 30.0
#: ... and a cell within this width (m) beyond that up to this much more (linearly), so
#: that routes keep a little off obstacles without avoiding the gaps between them.
_NEAR_WIDTH = 0.3
_NEAR_COST = 2.0
#: Quantisation (m) of the remembered lidar hits: one point per cell of this size.
_MEMORY_CELL = 0.02


def _is_car(observation: Observation) -> bool:
    """Return whether the second input is a steering angle (a car-like robot)."""
    names = tuple(observation.input_names)
    return len(names) > 1 and names[1].lower() in ("steering", "delta", "steer")


class HeuristicPlanner(_TextPlanner):
    """Offline navigator: a map of the lidar hits it has seen, a cost-to-go and arc rollouts.

    The planner sees only what an LLM's prompt shows: the pose, the goal and the lidar
    scan. At each call it

    1. adds the scan's hits (world frame) to a memory of obstacle points (one point per
       2 cm cell; the memory is cleared when ``observation.step`` is 0 or goes back, or
       the goal changes, i.e. at the start of an episode; a latency wrapper may ask
       about predicted observations, whose steps start at the latency, not at 0);
    2. computes the cost-to-go ``D`` to the goal on a grid (``resolution`` m) over the
       remembered points, with unknown space taken as free: cells closer than
       ``r + margin / 2`` to a point (r: footprint radius) cost 31 times as much as a
       free cell, and cells up to 0.3 m beyond that up to 3 times as much, so the route
       keeps off obstacles (shortest paths over the 8-neighbour grid);
    3. rolls out candidate arcs ``u = (v, turn)`` held for ``lookahead`` seconds with the
       robot's own kinematics: a unicycle turns at ``omega`` whatever its speed, a car
       (inputs named ``v, steering``) turns at ``v tan(delta) / wheelbase``, so it turns
       only while it moves and never plans "stop and turn";
    4. keeps the arcs whose footprint stays ``margin`` clear of every remembered point
       (or, already closer than that, does not get closer), and picks the one with the
       least ``D(end) + heading_weight (1 - cos e)``, e the angle between the end
       heading and the descent direction of ``D`` there. If no clear arc lowers that
       score below standing still, the clearance asked for is relaxed in steps (half
       the margin, 2 cm, 5 mm) before it gives up, so that a passage narrower than the
       margin allows does not trap it. Giving up, it takes the arc that stays farthest
       from the points (a car: the farthest moving arc, since standing still it could
       never turn out of the spot).

    There is no deadlock of the old kind: the score never cancels (it is one scalar
    cost-to-go, not a sum of turn terms), turning towards the route lowers it even when
    no forward progress is possible, and a car is never offered standing still while a
    moving arc is clear. The first ``horizon`` steps of the chosen arc are the plan,
    clipped to ``[input_lo, input_hi]``, emitted as text with `format_plan` and returned
    through `parse_plan`, exactly like an LLM reply.

    Parameters
    ----------
    margin : float, default 0.1
        Clearance (m) kept between the footprint and every seen obstacle point; 0.02
        gives a planner that passes obstacles at about 2 cm.
    footprint_radius : float, optional
        Radius (m) of the robot's footprint disk. Default: 0.25 m for a car-like robot
        (inputs ``v, steering``, the JetRacer) and 0.105 m otherwise (TurtleBot3).
    wheelbase : float, default 0.17
        Wheelbase L (m) of a car-like robot (turn rate ``v tan(delta) / L``).
    lookahead : float, default 1.5
        Duration (s) of each rolled-out arc.
    replan_every : float, default 0.5
        A plan longer than this (s) is a chain of arcs, one per ``replan_every`` seconds,
        each chosen (over the same map) from where the previous one ends; a shorter plan
        is one arc. Latency wrappers ask for long plans (`zonoreach.sim.latency`); the
        synchronous loop's plans (3 or 5 steps of 0.1 s) are single arcs.
    heading_weight : float, default 0.5
        Weight (m) of the heading misalignment in the score.
    resolution : float, default 0.1
        Grid spacing (m) of the cost-to-go.
    noise_std : array_like, shape (2,) or scalar, optional
        Standard deviation of Gaussian noise added to every row before clipping; only
        used when ``rng`` is given.
    rng : numpy.random.Generator or int, optional
        Source of the noise (an int seeds a new Generator). Without it the planner is
        deterministic.
    decimals : int, optional
        Decimals of the emitted text; None (default) keeps full precision.

    Examples
    --------
    >>> import numpy as np
    >>> obs = open_field(  # nothing in sight (src/conftest.py)
    ...     horizon=3, goal=[2.0, 2.0], angles=np.linspace(-np.pi / 4, np.pi / 4, 5))
    >>> p = HeuristicPlanner().plan(obs)
    >>> p.shape, bool(p[0, 1] > 0)  # goal to the left: turn left
    ((3, 2), True)
    """

    def __init__(
        self,
        *,
        margin: float = 0.1,
        footprint_radius: float | None = None,
        wheelbase: float = 0.17,
        lookahead: float = 1.5,
        replan_every: float = 0.5,
        heading_weight: float = 0.5,
        resolution: float = 0.1,
        noise_std: ArrayLike = 0.0,
        rng: np.random.Generator | int | None = None,
        decimals: int | None = None,
    ) -> None:
        super().__init__()
        self.margin = _positive(margin, "margin", allow_zero=True)
        self.footprint_radius = (
            None
            if footprint_radius is None
            else _positive(footprint_radius, "footprint_radius", allow_zero=True)
        )
        self.wheelbase = _positive(wheelbase, "wheelbase")
        self.lookahead = _positive(lookahead, "lookahead")
        self.replan_every = _positive(replan_every, "replan_every")
        self.heading_weight = _positive(heading_weight, "heading_weight", allow_zero=True)
        self.resolution = _positive(resolution, "resolution")
        try:
            noise = np.broadcast_to(np.asarray(noise_std, dtype=float), (2,)).copy()
        except (TypeError, ValueError):
            raise ValueError("noise_std must be a scalar or an array of shape (2,)") from None
        if not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise ValueError("noise_std must be finite and >= 0")
        self.noise_std = noise
        self.rng = None if rng is None else as_rng(rng, "rng")
        if decimals is not None and (
            isinstance(decimals, bool) or not isinstance(decimals, Integral) or decimals < 0
        ):
            raise ValueError(f"decimals must be None or an int >= 0, got {decimals!r}")
        self.decimals = decimals
        self._memory = np.zeros((0, 2))
        self._memory_goal: NDArray[np.float64] | None = None
        self._memory_step: int | None = None

    def __repr__(self) -> str:
        return (
            f"HeuristicPlanner(margin={self.margin}, footprint_radius={self.footprint_radius}, "
            f"wheelbase={self.wheelbase}, lookahead={self.lookahead})"
        )

    @property
    def memory(self) -> NDArray[np.float64]:
        """Return the remembered obstacle points (world frame, m), shape (k, 2)."""
        return self._memory.copy()

    def _remember(self, obs: Observation, hits: NDArray[np.float64]) -> None:
        """Add ``hits`` to the memory, clearing it first at the start of an episode."""
        goal = np.asarray(obs.goal, dtype=float)
        step = int(obs.step)
        if (
            step == 0
            or (self._memory_step is not None and step < self._memory_step)
            or self._memory_goal is None
            or not np.array_equal(goal, self._memory_goal)
        ):
            self._memory = np.zeros((0, 2))
            self._memory_goal = goal.copy()
        self._memory_step = step
        if hits.shape[0] == 0:
            return
        pts = np.vstack([self._memory, hits])
        keys = np.floor(pts / _MEMORY_CELL).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        self._memory = pts[np.sort(first)]

    def _cost_to_go(
        self, pos: NDArray[np.float64], goal: NDArray[np.float64], radius: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        """Return the cost-to-go grid D (m), its origin (2,) and spacing (m).

        Plain numpy (this layer imports nothing but numpy): the distance of each cell
        centre to the remembered points is stamped in a window around each point (one
        point per cell), then D is relaxed over the 8 neighbours (Bellman-Ford sweeps,
        each a handful of array operations) until it no longer changes.
        """
        h = self.resolution
        pts = self._memory
        allp = np.vstack([pts, pos[None, :], goal[None, :]])
        pad = 1.0 + radius + self.margin
        origin = allp.min(axis=0) - pad
        nx, ny = (int(k) for k in np.ceil((allp.max(axis=0) + pad - origin) / h).astype(int) + 1)
        hard = radius + 0.5 * self.margin
        reach = hard + _NEAR_WIDTH
        flat_dist = np.full(nx * ny, np.inf)
        if pts.shape[0]:
            cell = np.rint((pts - origin) / h).astype(np.int64)
            _, first = np.unique(cell[:, 0] * ny + cell[:, 1], return_index=True)
            rep, cell = pts[first], cell[first]
            w = int(math.ceil(reach / h)) + 1
            off = np.arange(-w, w + 1)
            ox, oy = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))
            cx = cell[:, 0, None] + ox[None, :]
            cy = cell[:, 1, None] + oy[None, :]
            inside = (cx >= 0) & (cx < nx) & (cy >= 0) & (cy < ny)
            d = np.hypot(origin[0] + h * cx - rep[:, 0, None], origin[1] + h * cy - rep[:, 1, None])
            np.minimum.at(flat_dist, (cx * ny + cy)[inside], d[inside])
        dist = flat_dist.reshape(nx, ny)
        cost = (
            1.0
            + _BLOCKED_COST * (dist < hard)
            + _NEAR_COST * np.clip((hard + _NEAR_WIDTH - dist) / _NEAR_WIDTH, 0.0, 1.0)
        )
        D = np.full((nx, ny), np.inf)
        g = np.clip(np.rint((goal - origin) / h).astype(int), 0, [nx - 1, ny - 1])
        D[g[0], g[1]] = 0.0
        shifts = []
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            # Cells (i, j) updated from (i + dx, j + dy): slices of both, and the edge cost.
            dst = (slice(max(0, -dx), nx - max(0, dx)), slice(max(0, -dy), ny - max(0, dy)))
            src = (slice(max(0, dx), nx + min(0, dx)), slice(max(0, dy), ny + min(0, dy)))
            wt = h * math.hypot(dx, dy) * 0.5 * (cost[dst] + cost[src])
            shifts.append((dst, src, wt))
        # Sweeps until nothing changes; each sweep extends every shortest path by a cell.
        for _ in range(4 * (nx + ny)):
            before = D.copy()
            for dst, src, wt in shifts:
                np.minimum(D[dst], D[src] + wt, out=D[dst])
            if np.array_equal(D, before):
                break
        return D, origin, h

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the plan of the best clear arc for ``observation``, shape (horizon, 2).

        Parameters and errors as in `Planner.plan`. Input 0 is v (m/s), input 1 is omega
        (rad/s) or, for a car (``observation.input_names[1] == "steering"``), the steering
        angle (rad). The plan lies within ``[input_lo, input_hi]``, is zeros once the goal
        is reached, and is never None for a valid observation.

        Examples
        --------
        A wall 0.3 m ahead across the way to the goal: the unicycle does not drive into
        it; it turns (in place or while slowing) to go around.

        >>> import numpy as np
        >>> angles = np.linspace(-np.pi / 2, np.pi / 2, 37)
        >>> obs = Observation(
        ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([2.0, 0.0]),
        ...     goal_radius=0.1, lidar_ranges=np.minimum(0.3 / np.cos(angles), 3.5),
        ...     lidar_angles=angles, lidar_max_range=3.5, horizon=1,
        ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
        >>> v, omega = HeuristicPlanner().plan(obs)[0]
        >>> bool(v * 0.1 < 0.3 - 0.105 - 0.1), abs(float(omega)) > 0.2
        (True, True)
        """
        obs = _check_observation(observation)
        lo = np.asarray(obs.input_lo, dtype=float)
        hi = np.asarray(obs.input_hi, dtype=float)
        goal = np.asarray(obs.goal, dtype=float)
        ranges = np.asarray(obs.lidar_ranges, dtype=float)
        angles = np.asarray(obs.lidar_angles, dtype=float)
        pos = obs.position
        theta = obs.heading
        n = int(obs.horizon)
        car = _is_car(obs)
        radius = (
            self.footprint_radius
            if self.footprint_radius is not None
            else _DEFAULT_FOOTPRINT["bicycle" if car else "unicycle"]
        )
        hit = ranges < obs.lidar_max_range
        beam = theta + angles[hit]
        self._remember(obs, pos + ranges[hit, None] * np.column_stack([np.cos(beam), np.sin(beam)]))
        if obs.goal_distance <= obs.goal_radius:
            plan = np.zeros((n, 2))
            plan[:, 0] = np.clip(0.0, lo[0], hi[0])
            return _text_to_plan(
                self, format_plan(np.clip(plan, lo, hi), decimals=self.decimals), n
            )

        D, origin, h = self._cost_to_go(pos, goal, radius)
        dt = float(obs.dt)
        grid = (D, origin, h)
        seg = max(1, int(round(self.replan_every / dt)))
        if n <= seg:
            # One arc for the whole plan (every plan of the synchronous loop).
            steps = max(n, int(math.ceil(self.lookahead / dt)))
            v, u = self._best_arc(pos, theta, grid, lo, hi, dt, steps, radius, car)
            plan = np.tile([v, u], (n, 1))
        else:
            # A long plan (asked by a latency wrapper): one arc per ``replan_every``
            # seconds, each chosen from where the previous one ends, over the same map.
            steps = int(math.ceil(self.lookahead / dt))
            rows: list[tuple[float, float]] = []
            p, th = pos.copy(), theta
            while len(rows) < n:
                k = min(seg, n - len(rows))
                if float(np.hypot(*(goal - p))) <= obs.goal_radius:
                    rows += [(float(np.clip(0.0, lo[0], hi[0])), 0.0)] * (n - len(rows))
                    break
                v, u = self._best_arc(p, th, grid, lo, hi, dt, steps, radius, car)
                rows += [(v, u)] * k
                w = v * math.tan(u) / self.wheelbase if car else u
                p, th = _arc_end(p, th, v, w, k * dt)
            plan = np.array(rows)
        if self.rng is not None and np.any(self.noise_std > 0):
            plan = plan + self.rng.normal(0.0, self.noise_std, size=plan.shape)
        plan = np.clip(plan, lo, hi)
        return _text_to_plan(self, format_plan(plan, decimals=self.decimals), n)

    def _best_arc(
        self,
        pos: NDArray[np.float64],
        theta: float,
        grid: tuple[NDArray[np.float64], NDArray[np.float64], float],
        lo: NDArray[np.float64],
        hi: NDArray[np.float64],
        dt: float,
        steps: int,
        radius: float,
        car: bool,
    ) -> tuple[float, float]:
        """Return the input ``(v, turn)`` of the best clear arc from ``pos``, ``theta``."""
        D, origin, h = grid
        v_max = float(hi[0])
        speeds = np.array([max(float(lo[0]), f * v_max) for f in _SPEED_FRACTIONS])
        turns = np.linspace(float(lo[1]), float(hi[1]), _N_TURNS)
        V, U = (a.ravel() for a in np.meshgrid(speeds, turns, indexing="ij"))
        omega = V * np.tan(U) / self.wheelbase if car else U
        # Exact arcs of constant (v, omega) over the rollout, all candidates at once.
        t = dt * np.arange(1, steps + 1)
        ang = theta + omega[:, None] * t[None, :]
        small = np.abs(omega) < 1e-9
        safe_w = np.where(small, 1.0, omega)[:, None]
        dx = np.where(
            small[:, None],
            V[:, None] * t * math.cos(theta),
            V[:, None] * (np.sin(ang) - math.sin(theta)) / safe_w,
        )
        dy = np.where(
            small[:, None],
            V[:, None] * t * math.sin(theta),
            V[:, None] * (math.cos(theta) - np.cos(ang)) / safe_w,
        )
        P = pos + np.stack([dx, dy], axis=-1)  # (C, T, 2)

        pts = self._memory
        reach = v_max * steps * dt + radius + self.margin + 0.5
        near = pts[np.hypot(*(pts - pos).T) <= reach] if pts.shape[0] else pts
        if near.shape[0]:
            d_now = float(np.hypot(*(near - pos).T).min())
            diff = P[:, :, None, :] - near[None, None, :, :]
            clr = np.sqrt((diff**2).sum(-1)).min(axis=(1, 2))
        else:
            d_now = math.inf
            clr = np.full(V.shape, math.inf)

        def interp(q: NDArray[np.float64]) -> NDArray[np.float64]:
            # Bilinear interpolation of D, clamped to the grid.
            c = np.clip((q - origin) / h, 0.0, np.array(D.shape) - 1.000001)
            i0 = np.floor(c).astype(int)
            f = c - i0
            d00, d10 = D[i0[:, 0], i0[:, 1]], D[i0[:, 0] + 1, i0[:, 1]]
            d01, d11 = D[i0[:, 0], i0[:, 1] + 1], D[i0[:, 0] + 1, i0[:, 1] + 1]
            return np.asarray(
                (d00 * (1 - f[:, 0]) + d10 * f[:, 0]) * (1 - f[:, 1])
                + (d01 * (1 - f[:, 0]) + d11 * f[:, 0]) * f[:, 1]
            )

        def cost(q: NDArray[np.float64], heading: NDArray[np.float64]) -> NDArray[np.float64]:
            e = h / 2.0
            gx = interp(q + [e, 0.0]) - interp(q - [e, 0.0])
            gy = interp(q + [0.0, e]) - interp(q - [0.0, e])
            flat = (np.abs(gx) + np.abs(gy)) < 1e-12
            mis = np.where(flat, 0.0, 1.0 - np.cos(heading - np.arctan2(-gy, -gx)))
            return interp(q) + self.heading_weight * mis

        score = cost(P[:, -1, :], ang[:, -1])
        now = float(cost(pos[None, :], np.array([theta]))[0])
        moving = V > 0
        best = -1
        # Clearance levels, strictest first: the margin, half of it, then 2 cm and 5 mm.
        # A level is relaxed only when none of its clear arcs makes progress (lowers the
        # score below standing still), so the margin never traps the robot in front of a
        # passage narrower than it; a car is never offered standing still while it can
        # move. Already closer than a level, an arc may not get closer than now.
        for level in (self.margin, self.margin / 2.0, 0.02, 0.005):
            want = radius + min(level, self.margin)
            need = want if d_now >= want else d_now - 1e-3
            ok = clr >= need
            if car:
                ok &= moving
            if np.any(ok):
                cand = int(np.argmin(np.where(ok, score, np.inf)))
                if best < 0:
                    best = cand
                if score[cand] < now - 1e-3:
                    best = cand
                    break
        if best < 0:
            # Nothing is clear: the arc that stays farthest away; a car moving (standing,
            # it could never turn out of the spot; the safety filter judges the arc).
            best = int(np.argmax(np.where(moving, clr, -np.inf) if car else clr))
        return float(V[best]), float(U[best])


def _arc_end(
    pos: NDArray[np.float64], theta: float, v: float, omega: float, duration: float
) -> tuple[NDArray[np.float64], float]:
    """Return the position (2,) and heading (rad) after ``duration`` s on an exact arc."""
    if abs(omega) < 1e-9:
        return pos + v * duration * np.array([math.cos(theta), math.sin(theta)]), theta
    end = theta + omega * duration
    d = np.array([math.sin(end) - math.sin(theta), math.cos(theta) - math.cos(end)]) * v / omega
    return pos + d, end


# --------------------------------------------------------------------------- adversarial


class AdversarialPlanner(_TextPlanner):
    """Test planner that drives at full speed straight at the nearest lidar hit.

    The angular velocity turns the heading onto the nearest hit as fast as the bounds
    allow (``omega = clip(remaining_angle / dt, input_lo[1], input_hi[1])`` per step);
    the linear velocity is ``input_hi[0]`` throughout. With no hit it drives straight.
    It exists to show that the safety filter, not the planner, prevents collisions.

    Examples
    --------
    >>> import numpy as np
    >>> obs = Observation(
    ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([2.0, 0.0]), goal_radius=0.1,
    ...     lidar_ranges=np.array([3.5, 3.5, 0.8]), lidar_angles=np.array([-0.5, 0.0, 0.5]),
    ...     lidar_max_range=3.5, horizon=2,
    ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
    >>> AdversarialPlanner().plan(obs)
    array([[0.5, 0.5],
           [0.5, 0.5]])
    """

    def __repr__(self) -> str:
        return "AdversarialPlanner()"

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return a full-speed plan towards the nearest lidar hit, shape (horizon, 2).

        Parameters and errors as in `Planner.plan`; the plan lies within
        ``[input_lo, input_hi]`` and is never None.

        Examples
        --------
        The nearest hit is 0.2 rad to the right; with ``dt = 0.1`` s the first step turns
        at the bound -0.5 rad/s (0.05 rad), and the turn rate is the leftover angle over
        ``dt`` once it fits:

        >>> import numpy as np
        >>> obs = Observation(
        ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([2.0, 0.0]),
        ...     goal_radius=0.1, lidar_ranges=np.array([3.5, 0.6, 1.2]),
        ...     lidar_angles=np.array([0.4, -0.2, 0.0]), lidar_max_range=3.5, horizon=5,
        ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
        >>> plan = AdversarialPlanner().plan(obs)
        >>> plan[:, 0], plan[:, 1].round(6)
        (array([0.5, 0.5, 0.5, 0.5, 0.5]), array([-0.5, -0.5, -0.5, -0.5,  0. ]))
        >>> float(plan[:, 1].sum() * obs.dt)  # total turn (rad) = bearing of the hit
        -0.2
        """
        obs = _check_observation(observation)
        lo = np.asarray(obs.input_lo, dtype=float)
        hi = np.asarray(obs.input_hi, dtype=float)
        ranges = np.asarray(obs.lidar_ranges, dtype=float)
        hit = ranges < obs.lidar_max_range
        remaining = 0.0
        if np.any(hit):
            remaining = float(np.asarray(obs.lidar_angles, dtype=float)[hit][ranges[hit].argmin()])
        n = int(obs.horizon)
        plan = np.empty((n, 2))
        plan[:, 0] = hi[0]
        # Sequential because each step turns by what the previous ones left over.
        for k in range(n):
            omega = min(max(remaining / obs.dt, lo[1]), hi[1])
            plan[k, 1] = omega
            remaining -= omega * obs.dt
        return _text_to_plan(self, format_plan(plan), n)


# --------------------------------------------------------------------------- replay


class ReplayPlanner(_TextPlanner):
    """Planner that returns recorded LLM replies, parsed, one per call and in order.

    Each call consumes one reply. An unparsable reply returns None (reason in
    ``last_error``); once the replies are exhausted every call returns None.

    Parameters
    ----------
    replies : sequence of str
        Recorded reply texts.
    reply_format : {"text", "json"}, optional
        Parse with `parse_plan` (``LVel:[...] AVel:[...]``) or `parse_plan_json`.

    Examples
    --------
    >>> import numpy as np
    >>> obs = open_field(horizon=1)  # nothing in sight (src/conftest.py)
    >>> p = ReplayPlanner(["LVel:[0.2] AVel:[0.1]", "sorry"])
    >>> p.plan(obs)
    array([[0.2, 0.1]])
    >>> p.plan(obs) is None, p.last_error
    (True, "unparsable reply: reply must start with 'LVel:[', got 'sorry'")
    >>> p.plan(obs) is None, p.last_error
    (True, 'no recorded replies left (2 used)')
    """

    def __init__(self, replies: Sequence[str], *, reply_format: str = "text") -> None:
        super().__init__()
        if reply_format not in REPLY_FORMATS:
            raise ValueError(f"reply_format must be one of {REPLY_FORMATS}, got {reply_format!r}")
        self.reply_format = reply_format
        if isinstance(replies, (str, bytes)) or not isinstance(replies, Sequence):
            raise TypeError("replies must be a sequence of str (not a single str)")
        bad = [i for i, r in enumerate(replies) if not isinstance(r, str)]
        if bad:
            raise TypeError(f"replies must contain only str; element {bad[0]} is not")
        self.replies: tuple[str, ...] = tuple(replies)
        self.index = 0

    def __repr__(self) -> str:
        return f"ReplayPlanner(<{len(self.replies)} replies, {self.remaining} left>)"

    @property
    def remaining(self) -> int:
        """Return the number of replies not yet used."""
        return len(self.replies) - self.index

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the next recorded reply parsed with ``observation.horizon``, or None.

        Parameters, return value and errors as in `Planner.plan`; only the observation's
        horizon is used. None means that the reply is unparsable or no replies are left.

        Examples
        --------
        >>> import numpy as np
        >>> obs = open_field(horizon=2)  # nothing in sight (src/conftest.py)
        >>> p = ReplayPlanner(["LVel:[0.2, 0.3] AVel:[0.0, -0.1]"])
        >>> p.plan(obs)
        array([[ 0.2,  0. ],
               [ 0.3, -0.1]])
        >>> p.remaining, p.plan(obs) is None
        (0, True)
        """
        obs = _check_observation(observation)
        if self.index >= len(self.replies):
            self.last_reply = None
            self.last_error = f"no recorded replies left ({len(self.replies)} used)"
            return None
        text = self.replies[self.index]
        self.index += 1
        parser = parse_plan_json if self.reply_format == "json" else None
        return _text_to_plan(self, text, int(obs.horizon), parser)


# --------------------------------------------------------------------------- OpenAI


def _env(*names: str) -> str | None:
    """Return the first non-empty environment variable among ``names``, else None."""
    for name in names:
        value = os.environ.get(name)
        if value:
            return value
    return None


def default_max_tokens(horizon: int) -> int:
    """Return the default cap on the reply length (tokens) for a plan of ``horizon`` steps.

    ``32 + 16 * horizon``: room for the labels (or JSON keys) and ``2 * horizon`` numbers
    of up to 7 tokens each (``-0.125,`` in a tokenizer that splits digits), so a
    well-formed plan always fits, while a model that rambles is cut off instead of
    generating until its context is full (llama.cpp's behaviour without ``max_tokens``).
    ``horizon`` and the errors as in `max_reply_chars`.

    Examples
    --------
    >>> default_max_tokens(3), default_max_tokens(10)
    (80, 192)
    """
    return 32 + 16 * _check_horizon(horizon)


def default_max_response_bytes(horizon: int) -> int:
    """Return the default cap on the HTTP response body (bytes, after decompression).

    ``65536 + 8 * max_reply_chars(horizon)``: the reply text itself may hold at most
    `max_reply_chars` characters (up to 8 bytes each once JSON-escaped), plus room for
    the response's envelope (ids, usage, finish reason). Anything larger is cut off
    while it is read, before it is decompressed further or parsed. ``horizon`` and the
    errors as in `max_reply_chars`.

    Examples
    --------
    >>> default_max_response_bytes(3)
    72704
    """
    return 65536 + 8 * max_reply_chars(horizon)


#: Keys of the request body that the planner sets itself; ``extra_body`` may not set them.
#: The value names the argument to use instead (empty: none, the planner needs its own).
_RESERVED_KEYS: dict[str, str] = {
    "model": "model",
    "messages": "",
    "stream": "",
    "temperature": "temperature",
    "max_tokens": "max_tokens",
    "response_format": "reply_format",
}
#: Response-format wire shapes: OpenAI's (also llama.cpp's llama-server, vLLM, Ollama) and
#: llama-cpp-python's ``{"type": "json_object", "schema": ...}``.
RESPONSE_FORMAT_TYPES: tuple[str, str] = ("json_schema", "json_object")
"""How ``reply_format="json"`` sends its schema: OpenAI's ``json_schema`` or ``json_object``."""
_CHUNK = 65536
# How long a new request waits for the previous one (already hung up) to wind down (s).
_WIND_DOWN = 0.05
# Extra per-operation socket timeout beyond the budget (s); see `OpenAIPlanner._connection`.
_SOCKET_SLACK = 0.25


@dataclass
class PlannerStats:
    """Running counters of an `OpenAIPlanner` (since creation or `reset`).

    Attributes
    ----------
    calls : int
        `OpenAIPlanner.plan` calls.
    requests : int
        HTTP attempts sent (retries included).
    plans : int
        Calls that returned a plan.
    parse_failures : int
        Replies received but rejected by the parser (or too long to parse).
    timeouts : int
        Calls that ran out of their time budget (the connection was dropped).
    http_errors, connection_errors, malformed : int
        Calls that ended (after their retries) with an HTTP error status, a failed or
        lost connection, or a body that is not a chat completion.
    too_large : int
        Calls whose response was cut off because it exceeded ``max_response_bytes``
        (compressed or decompressed).
    busy : int
        Calls refused because the previous request was still winding down (never more
        than one request in flight).

    Every call ends in exactly one of ``plans``, ``parse_failures``, ``timeouts``,
    ``http_errors``, ``connection_errors``, ``malformed``, ``too_large`` and ``busy``.
    prompt_tokens, completion_tokens : int
        Token usage reported by the server (``usage``), summed over replies.
    latency_total : float
        Sum of the calls' wall-clock times (s).
    """

    calls: int = 0
    requests: int = 0
    plans: int = 0
    parse_failures: int = 0
    timeouts: int = 0
    http_errors: int = 0
    connection_errors: int = 0
    malformed: int = 0
    too_large: int = 0
    busy: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_total: float = 0.0

    def as_dict(self) -> dict[str, float]:
        """Return the counters as a plain dict."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class _Attempt:
    """Outcome of one HTTP attempt: reply text, or an error and whether to retry."""

    text: str | None = None
    error: str | None = None
    retryable: bool = False
    retry_after: float | None = None
    kind: str = ""  # stats counter of a failure: http_errors, connection_errors, ...
    usage: dict[str, int] | None = None


class _TooLarge(Exception):
    """The response body exceeded its byte cap."""


def _retry_after(headers: Any) -> float | None:
    """Return the server's Retry-After delay (s) from response ``headers``, if any."""
    for key, scale in (("retry-after-ms", 1e-3), ("retry-after", 1.0)):
        raw = headers.get(key)
        if raw is None:
            continue
        try:
            delay = float(raw) * scale
        except (TypeError, ValueError):
            continue
        if math.isfinite(delay) and delay >= 0:
            return delay
    return None


def _inflate(decoder: Any, data: bytes, out: bytearray, cap: int) -> None:
    """Append ``decoder.decompress(data)`` to ``out``, never holding more than cap + 1 bytes."""
    buf = data
    while buf:
        piece = decoder.decompress(buf, cap + 1 - len(out))
        out += piece
        if len(out) > cap:
            raise _TooLarge(f"decompressed response exceeds {cap} bytes")
        buf = decoder.unconsumed_tail


def _usage(data: dict[str, Any]) -> dict[str, int] | None:
    """Return the integer token counts of a completion's ``usage``, or None."""
    usage = data.get("usage")
    if not isinstance(usage, dict):
        return None
    out = {
        k: int(v)
        for k, v in usage.items()
        if isinstance(v, int) and not isinstance(v, bool) and v >= 0
    }
    return out or None


def _completion_text(data: Any) -> _Attempt:
    """Return the reply text of a chat-completion body, or why it is malformed."""
    if not isinstance(data, dict):
        return _Attempt(
            error=f"malformed response: the body is a JSON {type(data).__name__}, "
            "expected an object",
            kind="malformed",
        )
    usage = _usage(data)
    choices = data.get("choices")
    if not isinstance(choices, list):
        got = "missing" if choices is None else f"a {type(choices).__name__}"
        return _Attempt(
            error=f"malformed response: 'choices' is {got}, expected a list",
            kind="malformed",
            usage=usage,
        )
    if not choices:
        return _Attempt(error="malformed response: 'choices' is empty", kind="malformed")
    first = choices[0]
    message = first.get("message") if isinstance(first, dict) else None
    if not isinstance(message, dict):
        return _Attempt(
            error="malformed response: no choices[0].message object", kind="malformed", usage=usage
        )
    content = message.get("content")
    if not isinstance(content, str):
        return _Attempt(error="reply has no text content", kind="malformed", usage=usage)
    return _Attempt(text=content, usage=usage)


class _Job:
    """One HTTP exchange run by the worker thread; `cancel` drops its connection."""

    def __init__(
        self,
        conn_factory: Callable[[float], Any],
        body: bytes,
        headers: dict[str, str],
        path: str,
        budget: float,
        max_bytes: int,
    ) -> None:
        self.conn_factory = conn_factory
        self.body = body
        self.headers = headers
        self.path = path
        self.budget = budget
        self.max_bytes = max_bytes
        self.done = threading.Event()
        self.result: _Attempt | None = None
        self.closed_at: float | None = None  # when the connection was dropped (monotonic)
        self._lock: threading.Lock = threading.Lock()
        self._conn: Any = None
        self._cancelled = False

    def cancel(self) -> None:
        """Drop the connection now: a blocked read in the worker returns at once."""
        with self._lock:
            self._cancelled = True
            conn = self._conn
        if conn is not None:
            sock = getattr(conn, "sock", None)
            if sock is not None:
                try:
                    sock.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
            self.closed_at = time.monotonic()

    def run(self) -> None:
        try:
            self.result = self._exchange()
        except _TooLarge as exc:
            self.result = _Attempt(error=str(exc), kind="too_large")
        except TimeoutError:
            self.result = _Attempt(error="request timed out", retryable=True, kind="timeouts")
        except (OSError, http.client.HTTPException) as exc:
            if self._cancelled:
                self.result = _Attempt(error="cancelled", kind="timeouts")
            else:
                detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
                self.result = _Attempt(
                    error=f"connection error: {detail}", retryable=True, kind="connection_errors"
                )
        except Exception as exc:  # a bug in a server's reply must not kill the worker
            self.result = _Attempt(
                error=f"unexpected {type(exc).__name__}: {exc}", kind="malformed"
            )
        finally:
            with self._lock:
                conn, self._conn = self._conn, None
            if conn is not None:
                conn.close()
                if self.result is not None and self.result.kind == "timeouts":
                    self.closed_at = self.closed_at or time.monotonic()
            self.done.set()

    def _exchange(self) -> _Attempt:
        conn = self.conn_factory(self.budget)
        with self._lock:
            if self._cancelled:
                return _Attempt(error="cancelled", kind="timeouts")
            self._conn = conn
        conn.connect()
        with self._lock:
            if self._cancelled:
                return _Attempt(error="cancelled", kind="timeouts")
        conn.request("POST", self.path, body=self.body, headers=self.headers)
        resp = conn.getresponse()
        cap = self.max_bytes
        length = resp.getheader("Content-Length")
        if length is not None and length.strip().isdigit() and int(length) > cap:
            raise _TooLarge(f"response of {int(length)} bytes exceeds {cap} bytes")
        encoding = (resp.getheader("Content-Encoding") or "identity").strip().lower()
        decoder: Any = None
        if encoding in ("gzip", "x-gzip", "deflate"):
            decoder = zlib.decompressobj(zlib.MAX_WBITS | 32)  # gzip or zlib header
        elif encoding not in ("identity", ""):
            return _Attempt(error=f"unsupported Content-Encoding {encoding!r}", kind="malformed")
        raw = 0
        out = bytearray()
        while True:
            chunk = resp.read(_CHUNK)
            if not chunk:
                break
            raw += len(chunk)
            if raw > cap:
                raise _TooLarge(f"response exceeds {cap} bytes")
            if decoder is None:
                out += chunk
            else:
                _inflate(decoder, chunk, out, cap)
        if decoder is not None:
            _inflate(decoder, decoder.flush(), out, cap)
        return self._interpret(resp.status, resp.headers, bytes(out))

    @staticmethod
    def _interpret(status: int, headers: Any, body: bytes) -> _Attempt:
        try:
            data: Any = json.loads(body)
        except (ValueError, RecursionError):
            data = None
        if status != 200:
            message = ""
            if isinstance(data, dict):
                err = data.get("error")
                if isinstance(err, dict) and isinstance(err.get("message"), str):
                    message = err["message"]
                elif isinstance(err, str):
                    message = err
            if not message:
                message = body[:200].decode("utf-8", "replace")
            retryable = status == 429 or status >= 500
            return _Attempt(
                error=f"HTTP {status}: {message[:500]}",
                retryable=retryable,
                retry_after=_retry_after(headers) if retryable else None,
                kind="http_errors",
            )
        if data is None:
            return _Attempt(error="malformed response: the body is not JSON", kind="malformed")
        return _completion_text(data)


def _worker_loop(jobs: queue.SimpleQueue[_Job | None]) -> None:
    """Run jobs one at a time until a None arrives (the planner was closed or collected)."""
    while True:
        job = jobs.get()
        if job is None:
            return
        job.run()


class OpenAIPlanner(_TextPlanner):
    """Planner that asks an OpenAI-compatible chat-completions server for the plan.

    Works with OpenAI, Ollama (``http://localhost:11434/v1``), vLLM, llama.cpp's
    ``llama-server`` and llama-cpp-python's server. Each `plan` call sends one prompt
    (`build_prompt`, or ``prompt_builder``) and parses the reply strictly: with
    ``reply_format="text"`` the paper's ``LVel:[...] AVel:[...]`` (`parse_plan`), with
    ``reply_format="json"`` the object ``{"LVel": [...], "AVel": [...]}``
    (`parse_plan_json`), whose JSON schema (`plan_json_schema`: the horizon and the
    bounds) is sent as the ``response_format`` so that servers with constrained decoding
    can only emit a well-formed plan.

    Bounded by construction:

    - **time**: the whole call, retries and back-off included, takes at most ``timeout``
      seconds (plus a few ms). A request still running then is hung up: its socket is shut
      down, so the server sees the connection drop (llama.cpp stops generating for a
      client that is gone only when it notices; see docs/llm.md).
    - **threads**: one worker thread per planner, created on the first call and reused;
      never more than one request in flight (a call that finds the previous request still
      winding down returns None, counted in ``stats.busy``).
    - **size**: ``max_tokens`` is always sent (default `default_max_tokens` of the
      horizon); the response body is read at most ``max_response_bytes`` (default
      `default_max_response_bytes`), compressed and decompressed (a gzip bomb is cut off
      at the cap); the reply text is checked against `max_reply_chars` and the parser's
      value count before it is parsed, so the parse costs O(horizon).

    On any failure (timeout, HTTP error, refused connection, malformed body, unparsable
    reply) it returns None and records the reason in ``last_error``.

    Configuration is resolved once, at construction, in this order (first wins):

    - ``base_url``: argument, ``ZONOREACH_LLM_BASE_URL``, ``OPENAI_BASE_URL``,
      `DEFAULT_BASE_URL`;
    - ``model``: argument, ``ZONOREACH_LLM_MODEL``, `DEFAULT_MODEL` (``"gpt-4o"``, paper);
    - ``api_key``: argument, ``ZONOREACH_LLM_API_KEY``, ``OPENAI_API_KEY``, else none (no
      ``Authorization`` header: local servers need no key).

    Empty environment variables count as unset. The key is never printed or logged:
    ``repr`` shows ``api_key='***'`` and error messages are scrubbed of it.

    Parameters
    ----------
    model : str, optional
        Model name.
    base_url : str, optional
        Server URL including the ``/v1`` prefix (``http://`` or ``https://``).
    api_key : str, optional
        API key.
    temperature : float, optional
        Sampling temperature in [0, 2]; 0.1 as in the paper.
    timeout : float, optional
        Wall-clock budget of one `plan` call (s), > 0.
    max_retries : int, optional
        Retries after the first attempt (>= 0), only on HTTP 429, HTTP 5xx, timeouts of a
        single attempt and connection errors, and only while the budget lasts.
    backoff : float, optional
        First back-off delay (s); doubles on each retry. A server's Retry-After header is
        honoured when it fits in the budget.
    max_tokens : int, optional
        Cap on the reply length (tokens), always sent; default
        ``default_max_tokens(horizon)`` of each call's horizon.
    max_response_bytes : int, optional
        Cap on the response body (bytes, compressed and decompressed); default
        ``default_max_response_bytes(horizon)``.
    system_prompt : str, optional
        System message sent before the user message (the prompt). The default prompt is
        self-contained, so no system message is needed; see docs/llm.md.
    prompt_builder : callable, optional
        ``Observation -> str``; defaults to `build_prompt` with ``prompt_style``,
        ``reply_format`` and ``prompt_v_min``.
    reply_format : {"text", "json"}, optional
        The reply the prompt asks for and the parser accepts (see above).
    response_format_type : {"json_schema", "json_object"}, optional
        With ``reply_format="json"``: send ``{"type": "json_schema", "json_schema":
        {"name", "strict", "schema"}}`` (OpenAI, llama-server, vLLM, Ollama) or
        ``{"type": "json_object", "schema": ...}`` (llama-cpp-python's server).
    prompt_style : {"full", "compact"}, optional
        Style of the default prompt (`build_prompt`); ``"compact"`` fits small contexts.
    prompt_v_min : float or None, optional
        Lower bound on v stated in the prompt and the schema (`build_prompt`).
    extra_body : dict, optional
        Extra fields merged into every request body, e.g. ``{"grammar": GBNF, "seed": 0,
        "stop": ["\\n\\n"], "top_k": 1}`` for llama.cpp. Must be JSON-serialisable and
        may not set the fields the planner owns (model, messages, stream, temperature,
        max_tokens, response_format: use the arguments).

    Attributes
    ----------
    stats : PlannerStats
        Running counters, token usage included.
    last_usage : dict or None
        The server's ``usage`` of the last reply (``prompt_tokens``, ...).
    last_prompt, last_attempts, last_latency
        The prompt sent, the HTTP attempts and the wall-clock time (s) of the last call.

    Raises
    ------
    TypeError, ValueError
        If an argument is malformed (the message names it).

    Examples
    --------
    >>> planner = OpenAIPlanner(model="llama3.1", base_url="http://127.0.0.1:11434/v1",
    ...                         api_key="secret", extra_body={"seed": 0})
    >>> planner
    OpenAIPlanner(model='llama3.1', base_url='http://127.0.0.1:11434/v1', api_key='***', \
temperature=0.1, timeout=5.0, max_retries=2, reply_format='text')
    """

    def __init__(
        self,
        model: str | None = None,
        *,
        base_url: str | None = None,
        api_key: str | None = None,
        temperature: float = 0.1,
        timeout: float = 5.0,
        max_retries: int = 2,
        backoff: float = 0.2,
        max_tokens: int | None = None,
        max_response_bytes: int | None = None,
        system_prompt: str | None = None,
        prompt_builder: Callable[[Observation], str] | None = None,
        reply_format: str = "text",
        response_format_type: str = "json_schema",
        prompt_style: str = "full",
        prompt_v_min: float | None = DEFAULT_PROMPT_V_MIN,
        extra_body: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__()
        for name, value in (
            ("model", model),
            ("base_url", base_url),
            ("api_key", api_key),
            ("system_prompt", system_prompt),
        ):
            if value is not None and not isinstance(value, str):
                raise TypeError(f"{name} must be a str or None, got {type(value).__name__}")
        self.model: str = model or _env("ZONOREACH_LLM_MODEL") or DEFAULT_MODEL
        self.base_url: str = (
            base_url or _env("ZONOREACH_LLM_BASE_URL", "OPENAI_BASE_URL") or DEFAULT_BASE_URL
        )
        url = urllib.parse.urlsplit(self.base_url)
        if url.scheme not in ("http", "https") or not url.hostname:
            raise ValueError(
                f"base_url must be an http:// or https:// URL with a host, got {self.base_url!r}"
            )
        try:
            port = url.port
        except ValueError:
            raise ValueError(f"base_url has an invalid port: {self.base_url!r}") from None
        self._scheme, self._host, self._port = url.scheme, url.hostname, port
        self._path = url.path.rstrip("/") + "/chat/completions"
        key = api_key or _env("ZONOREACH_LLM_API_KEY", "OPENAI_API_KEY")
        self._api_key: str | None = key
        self.temperature: float = _positive(temperature, "temperature", allow_zero=True)
        if self.temperature > 2.0:
            raise ValueError(f"temperature must be in [0, 2], got {self.temperature}")
        self.timeout: float = _positive(timeout, "timeout")
        if isinstance(max_retries, bool) or not isinstance(max_retries, Integral):
            raise TypeError(f"max_retries must be an int, got {type(max_retries).__name__}")
        if max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {max_retries}")
        self.max_retries: int = int(max_retries)
        self.backoff: float = _positive(backoff, "backoff", allow_zero=True)
        for name, cap in (("max_tokens", max_tokens), ("max_response_bytes", max_response_bytes)):
            if cap is not None and (
                isinstance(cap, bool) or not isinstance(cap, Integral) or cap < 1
            ):
                raise ValueError(f"{name} must be None or an int >= 1, got {cap!r}")
        self.max_tokens: int | None = None if max_tokens is None else int(max_tokens)
        self.max_response_bytes: int | None = (
            None if max_response_bytes is None else int(max_response_bytes)
        )
        self.system_prompt: str | None = system_prompt
        if reply_format not in REPLY_FORMATS:
            raise ValueError(f"reply_format must be one of {REPLY_FORMATS}, got {reply_format!r}")
        self.reply_format: str = reply_format
        if response_format_type not in RESPONSE_FORMAT_TYPES:
            raise ValueError(
                f"response_format_type must be one of {RESPONSE_FORMAT_TYPES}, "
                f"got {response_format_type!r}"
            )
        self.response_format_type: str = response_format_type
        if prompt_style not in PROMPT_STYLES:
            raise ValueError(f"prompt_style must be one of {PROMPT_STYLES}, got {prompt_style!r}")
        self.prompt_style: str = prompt_style
        if prompt_v_min is not None:
            prompt_v_min = _positive(prompt_v_min, "prompt_v_min", allow_zero=True)
        self.prompt_v_min: float | None = prompt_v_min
        self.extra_body: dict[str, Any] = self._check_extra_body(extra_body)
        if prompt_builder is not None and not callable(prompt_builder):
            raise TypeError("prompt_builder must be callable")
        self._prompt_builder: Callable[[Observation], str] = prompt_builder or functools.partial(
            build_prompt,
            prompt_v_min=self.prompt_v_min,
            style=self.prompt_style,
            reply_format=self.reply_format,
        )
        self.stats: PlannerStats = PlannerStats()
        self.last_prompt: str | None = None
        self.last_attempts: int = 0
        self.last_latency: float | None = None
        self.last_usage: dict[str, int] | None = None
        self.last_request: dict[str, Any] | None = None
        self._jobs: queue.SimpleQueue[_Job | None] | None = None
        self._worker: threading.Thread | None = None
        self._job: _Job | None = None
        self._lock: threading.Lock = threading.Lock()

    @staticmethod
    def _check_extra_body(extra_body: Mapping[str, Any] | None) -> dict[str, Any]:
        if extra_body is None:
            return {}
        if not isinstance(extra_body, Mapping):
            raise TypeError(f"extra_body must be a mapping, got {type(extra_body).__name__}")
        body = dict(extra_body)
        for key in body:
            if not isinstance(key, str):
                raise TypeError(f"extra_body keys must be str, got {type(key).__name__}")
            if key in _RESERVED_KEYS:
                hint = _RESERVED_KEYS[key]
                raise ValueError(
                    f"extra_body may not set {key!r}: the planner sets it"
                    + (f" (use the {hint} argument)" if hint else "")
                )
        try:
            # A deep copy that also proves the fields can be sent.
            copied: dict[str, Any] = json.loads(json.dumps(body, allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"extra_body must be JSON-serialisable: {exc}") from None
        return copied

    def __repr__(self) -> str:
        key = "'***'" if self._api_key else "None"
        return (
            f"OpenAIPlanner(model={self.model!r}, base_url={self.base_url!r}, api_key={key}, "
            f"temperature={self.temperature}, timeout={self.timeout}, "
            f"max_retries={self.max_retries}, reply_format={self.reply_format!r})"
        )

    __str__ = __repr__

    def _scrub(self, message: str) -> str:
        """Return ``message`` with the API key replaced by ``***``."""
        if self._api_key:
            message = message.replace(self._api_key, "***")
        return message

    # -------------------------------------------------------------- request plumbing
    def request_body(self, prompt: str, observation: Observation) -> dict[str, Any]:
        """Return the JSON body `plan` sends for ``prompt`` (for inspection and tests).

        Parameters
        ----------
        prompt : str
            The user message.
        observation : Observation
            Supplies the horizon (``max_tokens``) and the bounds of the JSON schema.

        Returns
        -------
        dict
            ``model``, ``messages``, ``temperature``, ``max_tokens``, the
            ``response_format`` of the JSON mode, and ``extra_body`` merged in.

        Examples
        --------
        >>> import numpy as np
        >>> obs = open_field(horizon=4)  # nothing in sight (src/conftest.py)
        >>> p = OpenAIPlanner(base_url="http://127.0.0.1:9/v1", reply_format="json",
        ...                   extra_body={"seed": 7})
        >>> body = p.request_body("hi", obs)
        >>> body["max_tokens"], body["seed"], body["response_format"]["type"]
        (96, 7, 'json_schema')
        """
        obs = _check_observation(observation)
        n = int(obs.horizon)
        messages: list[dict[str, str]] = []
        if self.system_prompt:
            messages.append({"role": "system", "content": self.system_prompt})
        messages.append({"role": "user", "content": prompt})
        body: dict[str, Any] = {
            "model": self.model,
            "messages": messages,
            "temperature": self.temperature,
            "max_tokens": self.max_tokens if self.max_tokens is not None else default_max_tokens(n),
        }
        if self.reply_format == "json":
            schema = plan_json_schema(obs, prompt_v_min=self.prompt_v_min)
            if self.response_format_type == "json_schema":
                body["response_format"] = {
                    "type": "json_schema",
                    "json_schema": {"name": "zonoreach_plan", "strict": True, "schema": schema},
                }
            else:
                body["response_format"] = {"type": "json_object", "schema": schema}
        body.update(json.loads(json.dumps(self.extra_body)))
        return body

    def _connection(self, budget: float) -> Any:
        # The per-operation socket timeout is only a backstop: the wall-clock budget is
        # enforced by `_request`, which hangs up at the deadline.
        timeout = budget + _SOCKET_SLACK
        if self._scheme == "https":
            return http.client.HTTPSConnection(
                self._host, self._port, timeout=timeout, context=ssl.create_default_context()
            )
        return http.client.HTTPConnection(self._host, self._port, timeout=timeout)

    def _submit(self, job: _Job) -> None:
        with self._lock:
            if self._worker is None or not self._worker.is_alive():
                jobs: queue.SimpleQueue[_Job | None] = queue.SimpleQueue()
                # The thread holds only the queue, not the planner: when the planner is
                # collected (or closed) the finalizer's None ends the thread.
                self._worker = threading.Thread(
                    target=_worker_loop, args=(jobs,), name="zonoreach-llm-worker", daemon=True
                )
                self._worker.start()
                self._jobs = jobs
                weakref.finalize(self, jobs.put, None)
            assert self._jobs is not None
            self._job = job
            self._jobs.put(job)

    def close(self) -> None:
        """Hang up any request in flight and stop the worker thread (idempotent).

        The planner stays usable: the next `plan` call starts a new worker.
        """
        with self._lock:
            job, jobs, worker = self._job, self._jobs, self._worker
            self._jobs = self._worker = None
        if job is not None and not job.done.is_set():
            job.cancel()
        if jobs is not None:
            jobs.put(None)
        if worker is not None:
            worker.join(timeout=1.0)

    @property
    def in_flight(self) -> bool:
        """Return whether a request (possibly already hung up) is still winding down."""
        job = self._job
        return job is not None and not job.done.is_set()

    @property
    def last_hangup(self) -> float | None:
        """Return when (``time.monotonic()``) the last timed-out request was hung up."""
        job = self._job
        return None if job is None else job.closed_at

    def _request(self, body: bytes, budget: float, max_bytes: int) -> _Attempt:
        """Return the outcome of one request, waiting at most ``budget`` seconds."""
        previous = self._job
        if previous is not None and not previous.done.wait(min(_WIND_DOWN, budget)):
            return _Attempt(error="the previous request is still in flight", kind="busy")
        headers = {
            "Content-Type": "application/json",
            "Accept": "application/json",
            "Accept-Encoding": "identity",
            "Connection": "close",
            "User-Agent": "zonoreach",
        }
        if self._api_key:
            headers["Authorization"] = f"Bearer {self._api_key}"
        job = _Job(self._connection, body, headers, self._path, budget, max_bytes)
        self._submit(job)
        if job.done.wait(budget):
            assert job.result is not None
            return job.result
        # Budget spent: drop the connection so that the server sees the client go away
        # and the worker is free again within microseconds.
        job.cancel()
        return _Attempt(error=f"no reply within {budget:.3g} s", kind="timeouts")

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the server's plan for ``observation``, or None on any failure.

        Never blocks longer than ``timeout`` (plus a few milliseconds). Parameters, return
        value and errors as in `Planner.plan`: the observation is turned into the prompt,
        and the parsed plan (shape (horizon, 2)) is not clipped. Afterwards ``last_reply``
        holds the raw reply, ``last_prompt`` the prompt sent, ``last_attempts`` the number
        of HTTP attempts, ``last_latency`` the elapsed time (s) and ``last_usage`` the
        token usage; ``stats`` accumulates them.

        Examples
        --------
        Nothing listens on port 9 (discard), so the connection is refused: the call
        returns None quickly and says why, instead of raising.

        >>> import numpy as np
        >>> obs = open_field(horizon=2)  # nothing in sight (src/conftest.py)
        >>> planner = OpenAIPlanner(base_url="http://127.0.0.1:9/v1", timeout=0.5,
        ...                         max_retries=0)
        >>> planner.plan(obs) is None, planner.last_error.startswith("connection error")
        (True, True)
        >>> planner.last_attempts, planner.last_latency <= 0.5 + 0.1
        (1, True)
        >>> planner.stats.connection_errors, planner.stats.calls
        (1, 1)
        """
        obs = _check_observation(observation)
        start = time.monotonic()
        deadline = start + self.timeout
        n = int(obs.horizon)
        prompt = self._prompt_builder(obs)
        if not isinstance(prompt, str):
            raise TypeError(f"prompt_builder must return a str, got {type(prompt).__name__}")
        request = self.request_body(prompt, obs)
        body = json.dumps(request).encode("utf-8")
        max_bytes = (
            self.max_response_bytes
            if self.max_response_bytes is not None
            else default_max_response_bytes(n)
        )
        self.last_prompt = prompt
        self.last_request = request
        self.last_reply = None
        self.last_error = None
        self.last_usage = None
        self.last_attempts = 0
        self.stats.calls += 1
        result: NDArray[np.float64] | None = None
        while True:
            budget = deadline - time.monotonic()
            if budget <= 0:
                self.last_error = f"timeout: no reply within {self.timeout:.3g} s"
                self.stats.timeouts += 1
                break
            self.last_attempts += 1
            outcome = self._request(body, budget, max_bytes)
            if outcome.kind != "busy":
                self.stats.requests += 1
            if outcome.usage is not None:
                self.last_usage = dict(outcome.usage)
                self.stats.prompt_tokens += outcome.usage.get("prompt_tokens", 0)
                self.stats.completion_tokens += outcome.usage.get("completion_tokens", 0)
            if outcome.text is not None:
                result = self._parse(outcome.text, n)
                break
            error = self._scrub(outcome.error or "unknown error")
            retries_left = self.max_retries - (self.last_attempts - 1)
            final = not outcome.retryable or retries_left <= 0
            delay = self.backoff * 2.0 ** (self.last_attempts - 1)
            if outcome.retry_after is not None:
                delay = max(delay, outcome.retry_after)
            if final:
                self.last_error = f"{error} (after {self.last_attempts} attempt(s))"
            elif time.monotonic() >= deadline:
                self.last_error = (
                    f"{error} (after {self.last_attempts} attempt(s); the {self.timeout:.3g} s "
                    "budget is spent)"
                )
            elif time.monotonic() + delay >= deadline:
                self.last_error = (
                    f"{error} (after {self.last_attempts} attempt(s); a retry in "
                    f"{delay:.3g} s would exceed the {self.timeout:.3g} s budget)"
                )
            else:
                _log.debug("LLM request failed, retrying in %.3g s: %s", delay, error)
                time.sleep(delay)
                continue
            if outcome.kind:
                setattr(self.stats, outcome.kind, getattr(self.stats, outcome.kind) + 1)
            break
        self.last_latency = time.monotonic() - start
        self.stats.latency_total += self.last_latency
        if result is None:
            _log.info("LLM planner returned no plan: %s", self.last_error)
        else:
            self.stats.plans += 1
        return result

    def _parse(self, text: str, n: int) -> NDArray[np.float64] | None:
        """Parse ``text`` with the reply format's parser; size checked first."""
        cap = max_reply_chars(n)
        if len(text) > cap:
            # Keep only the head: a huge reply is neither parsed nor kept whole.
            self.last_reply = text[:cap]
            self.last_error = (
                f"unparsable reply: {len(text)} characters, more than the {cap} a plan of "
                f"horizon {n} can need (not parsed)"
            )
            self.stats.parse_failures += 1
            return None
        parser = parse_plan if self.reply_format == "text" else parse_plan_json
        plan = _text_to_plan(self, text, n, parser)
        if plan is None:
            self.stats.parse_failures += 1
        return plan

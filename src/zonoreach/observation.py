"""What a planner sees at one control step.

`Observation` sits below every layer so that the simulator (`zonoreach.sim`) can build it
and the planners (`zonoreach.llm`) can read it without either importing the other
(SPEC.md §1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["Observation"]


@dataclass(frozen=True)
class Observation:
    """One control step's view of the robot and its surroundings.

    Parameters
    ----------
    state : ndarray, shape (n,)
        Robot state, ``[px, py, cos psi, sin psi]`` (m, m, -, -) for the robots in
        `zonoreach.sim`.
    goal : ndarray, shape (2,)
        Goal position (m).
    goal_radius : float
        Distance to the goal (m) below which the goal counts as reached.
    lidar_ranges : ndarray, shape (B,)
        Range of each lidar beam (m); ``lidar_max_range`` means no hit.
    lidar_angles : ndarray, shape (B,)
        Beam angles relative to the robot heading (rad, counter-clockwise positive).
    lidar_max_range : float
        Maximum lidar range (m).
    horizon : int
        Number of inputs the planner must return.
    input_lo, input_hi : ndarray, shape (m,)
        Input bounds to state in the prompt (the filter enforces its own bounds).
    dt : float
        Sample time (s).
    step : int
        Index of the control step within the episode.
    input_names : tuple of str
        Names of the input components, e.g. ``("v", "omega")``.
    """

    state: NDArray[np.float64]
    goal: NDArray[np.float64]
    goal_radius: float
    lidar_ranges: NDArray[np.float64]
    lidar_angles: NDArray[np.float64]
    lidar_max_range: float
    horizon: int
    input_lo: NDArray[np.float64]
    input_hi: NDArray[np.float64]
    dt: float = 0.1
    step: int = 0
    input_names: tuple[str, ...] = field(default=("v", "omega"))

    @property
    def position(self) -> NDArray[np.float64]:
        """Return the position ``state[:2]`` (m), shape (2,)."""
        return np.asarray(self.state[:2], dtype=float)

    @property
    def heading(self) -> float:
        """Return the heading ``atan2(sin psi, cos psi)`` (rad)."""
        return float(np.arctan2(self.state[3], self.state[2]))

    @property
    def goal_distance(self) -> float:
        """Return the Euclidean distance from the position to the goal (m)."""
        return float(np.hypot(*(self.goal - self.position)))

    @property
    def line_of_sight(self) -> float:
        """Return the goal bearing relative to the heading, wrapped to (-pi, pi] (rad)."""
        d = self.goal - self.position
        a = np.arctan2(d[1], d[0]) - self.heading
        return float(np.arctan2(np.sin(a), np.cos(a)))

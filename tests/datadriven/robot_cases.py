"""What the reach-model tests of the sim robots share: data, the initial set, the audit.

The models under test (`LiftedReach` in test_lifted.py, `LocalReach` in
test_local_fit.py) are fitted to the sim's `Unicycle` and `KinematicBicycle`; their tubes
start from a small box around a pose and are checked against Monte-Carlo rollouts of the
robot itself (`audit_tube`).
"""

from __future__ import annotations

from typing import Any

from zonoreach.datadriven import Dataset, ReachTube, audit_tube
from zonoreach.sets import Zonotope
from zonoreach.sim import KinematicBicycle, Unicycle, collect_data
from zonoreach.sim.robots import Robot

#: Half-widths of the initial box: 5 cm in position, 0.01 in each heading coordinate.
R0_HALFWIDTH = [0.05, 0.05, 0.01, 0.01]


def initial_set(robot: Robot, psi: float) -> Zonotope:
    """The box `R0_HALFWIDTH` around the pose ``(0.3, -0.2, psi)``."""
    return Zonotope.box(robot.state_from_pose(0.3, -0.2, psi), R0_HALFWIDTH)


def audited_tube(robot: Robot, model: Any, R0: Zonotope, plan: Any, n: int) -> ReachTube:
    """Return ``model.reach(R0, plan)`` once ``n`` rollouts of ``robot`` (seed 7, input
    errors within the model's ``input_halfwidth``) found no state outside it, and its
    coverage says it stays within the data."""
    tube = model.reach(R0, plan)
    res = audit_tube(robot, R0, plan, tube, n=n, rng=7, input_halfwidth=model.input_halfwidth)
    assert res.n_misses == 0, res.worst_violation
    assert tube.coverage.covered
    return tube


def robot_data(name: str, samples: int, rng: int) -> tuple[Robot, Dataset, Zonotope]:
    """The sim robot ``name`` ("unicycle" or "bicycle"), ``samples`` random transitions
    of it (`collect_data`, seed ``rng``) and its noise box W."""
    robot = Unicycle() if name == "unicycle" else KinematicBicycle()
    return robot, collect_data(robot, samples, rng=rng), Zonotope.box(*robot.noise_box)

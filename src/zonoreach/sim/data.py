"""Offline data collection: the paper's noisy random-input run in an empty world (§V).

The paper records 600 noisy steps with random inputs before deployment. A single 600-step
random walk with ``omega ~ Uniform[-0.5, 0.5]`` rad/s and ``dt = 0.1`` s turns through only
about +-1.5 rad of heading, so a model fitted to it knows nothing about the other headings.
`collect_data` therefore splits the budget into several trajectories whose initial headings
are spread evenly over the whole circle (default 12 trajectories of 50 steps), starting at
random positions. The transitions are stored per trajectory, so no sample pairs the end of
one trajectory with the start of the next.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from zonoreach._validation import (
    as_bool,
    as_float_array,
    as_matrix,
    as_positive_int,
    as_rng,
    as_vector,
)
from zonoreach.datadriven.data import Dataset
from zonoreach.sim.robots import Robot

__all__ = ["collect_data"]


def collect_data(
    robot: Robot,
    samples: int = 600,
    rng: np.random.Generator | int | None = None,
    *,
    n_trajectories: int = 12,
    x0: Any = None,
    position_lo: Any = (-1.0, -1.0),
    position_hi: Any = (1.0, 1.0),
    noisy: bool = True,
) -> Dataset:
    """Return a `Dataset` of ``samples`` transitions of ``robot`` under random admissible inputs.

    Every input is drawn independently and uniformly from the robot's input box
    ``[input_lo, input_hi]``; every step adds process noise drawn uniformly from the robot's
    noise box W (unless ``noisy=False``). The ``samples`` transitions are split as evenly as
    possible into ``n_trajectories`` trajectories (the first ``samples % n_trajectories``
    trajectories get one step more). Trajectory j starts at heading
    ``2 pi j / n_trajectories`` (wrapped to (-pi, pi]) and at a position drawn uniformly
    from ``[position_lo, position_hi]``, so the headings of the data cover the whole circle.

    Parameters
    ----------
    robot : Robot
        The black box to record (e.g. `Unicycle`, `KinematicBicycle`).
    samples : int, default 600
        Total number of transitions T (the paper's 600 offline samples).
    rng : numpy.random.Generator or int or None
        Random source or seed for `numpy.random.default_rng`; None draws fresh entropy.
    n_trajectories : int, default 12
        Number of trajectories q, 1 <= q <= samples. With q = 1 and a given ``x0`` this is
        the paper's single run.
    x0 : array_like, shape (n,) or (q, n), optional
        Initial state of every trajectory (one row each, or one state shared by all);
        overrides the spread headings and random positions.
    position_lo, position_hi : array_like, shape (2,)
        Box (m) of the random initial positions. The world is empty, so it only matters for
        regressors that include the position.
    noisy : bool, default True
        Add process noise; False records the noise-free map (for tests).

    Returns
    -------
    Dataset
        ``n_samples == samples``, ``n_trajectories == q``; columns of trajectory j are
        contiguous, with ``trajectory_ids == j``.

    Raises
    ------
    TypeError
        ``robot`` is not a `Robot`, or an argument has the wrong type.
    ValueError
        ``samples < n_trajectories``, bad ``x0`` or position box.

    Examples
    --------
    >>> from zonoreach.sim.robots import Unicycle
    >>> data = collect_data(Unicycle(), rng=0)
    >>> data.n_samples, data.n_trajectories, data.trajectory_starts[:3].tolist()
    (600, 12, [0, 50, 100])
    """
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a zonoreach.sim Robot, got {type(robot).__name__}")
    T = as_positive_int(samples, "samples")
    q = as_positive_int(n_trajectories, "n_trajectories")
    if q > T:
        raise ValueError(f"n_trajectories ({q}) must be <= samples ({T})")
    as_bool(noisy, "noisy")
    gen = as_rng(rng)
    n = robot.n_states

    if x0 is None:
        lo = as_vector(position_lo, "position_lo", 2)
        hi = as_vector(position_hi, "position_hi", 2)
        if np.any(lo > hi):
            raise ValueError(f"position_lo must be <= position_hi, got {lo} and {hi}")
        heading = np.angle(np.exp(2j * np.pi * np.arange(q) / q))
        pos = gen.uniform(lo, hi, size=(q, 2))
        X0 = robot.state_from_pose(pos[:, 0], pos[:, 1], heading)
    else:
        X0 = as_float_array(x0, "x0")
        if X0.ndim == 1:
            X0 = np.tile(as_vector(X0, "x0", n), (q, 1))
        X0 = as_matrix(X0, "x0", rows=q, cols=n)

    lengths = np.full(q, T // q)
    lengths[: T % q] += 1
    horizon = int(lengths.max())
    lo_u, hi_u = robot.input_lo, robot.input_hi
    U = gen.uniform(lo_u, hi_u, size=(horizon, q, robot.n_inputs))
    X = np.empty((horizon + 1, q, n))
    X[0] = X0
    noise_rng = gen if noisy else None
    # Sequential in time (each step starts from the last); vectorised over trajectories.
    # Trajectories one step shorter simply drop their last simulated step.
    for k in range(horizon):
        X[k + 1] = robot.step_many(X[k], U[k], noise_rng)
    return Dataset.from_trajectories(
        (X[: lengths[j] + 1, j].T, U[: lengths[j], j].T) for j in range(q)
    )

"""Monte-Carlo soundness audit of a reach tube against the true black box (SPEC.md §3.6)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from zonoreach._validation import FloatArray, as_positive_int, as_rng
from zonoreach.datadriven.reach import ReachTube
from zonoreach.sets import Zonotope
from zonoreach.sets.emptiness import EmptinessLP

__all__ = ["AuditResult", "audit_tube", "rollout_states"]


class _SteppableRobot(Protocol):
    def step_many(self, X: Any, U: Any, rng: np.random.Generator | None = None) -> FloatArray: ...


@dataclass(frozen=True)
class AuditResult:
    """Outcome of `audit_tube`.

    Attributes
    ----------
    inside_fraction : ndarray, shape (N + 1,)
        Fraction of rollout states inside each set ``R_k``.
    worst_violation : ndarray, shape (N + 1,)
        Per step, ``max(v* - 1, 0)`` over the rollouts, where ``v*`` is the smallest scaling
        of the set's generators that contains the state (0 means every state is inside;
        0.1 means a state needed the set grown by 10 %).
    states : ndarray, shape (n_rollouts, N + 1, n)
        The rollout states (for plots and hull computations).

    Examples
    --------
    >>> system = linear_system  # black box: the noise-free x+ = A x + B u (src/conftest.py)
    >>> model = linear_model  # LipschitzReach fitted to 80 noisy steps of it (same file)
    >>> R0, plan = Zonotope.box([0.0, 0.0], [0.05, 0.05]), np.full((5, 1), 0.5)
    >>> res = audit_tube(system, R0, plan, model.reach(R0, plan), n=100, rng=1)
    >>> res.sound, res.n_misses, res.states.shape
    (True, 0, (100, 6, 2))
    """

    inside_fraction: FloatArray
    worst_violation: FloatArray
    states: FloatArray

    @property
    def sound(self) -> bool:
        """True when every rollout state lies in its set."""
        return bool(np.all(self.inside_fraction == 1.0))

    @property
    def n_misses(self) -> int:
        """Number of (rollout, step) states outside their set."""
        return int(round(float(np.sum((1.0 - self.inside_fraction) * self.states.shape[0]))))


def rollout_states(
    robot: _SteppableRobot,
    R0: Zonotope,
    plan: FloatArray,
    input_halfwidth: FloatArray,
    n: int,
    rng: np.random.Generator,
    corners: float = 0.25,
) -> FloatArray:
    """Return true-system states (n, N + 1, state dim) from ``R0`` under the uncertain plan.

    Initial states are sampled in ``R0`` and inputs in ``<u_j, diag(input_halfwidth)>``, a
    fraction ``corners`` of both at corners (extreme points matter most for soundness).
    Sampled initial states are re-normalised on the heading coordinates only by the robot
    itself (the black box reads ``psi = atan2(s, c)``).

    Parameters
    ----------
    robot : object with ``step_many(X (k, n), U (k, m), rng) -> (k, n)``
        The true system; inputs are clipped to ``robot.input_lo/input_hi`` if it has them.
    R0 : Zonotope
        Initial set in R^n.
    plan : ndarray, shape (N, m)
        Nominal inputs.
    input_halfwidth : ndarray, shape (m,)
        Half-widths of the sampled input boxes around ``plan[j]``.
    n : int
        Number of rollouts.
    rng : numpy.random.Generator
        Random source.
    corners : float
        Fraction of initial states and inputs drawn at corners.

    Returns
    -------
    ndarray, shape (n, N + 1, state dim)
        ``X[i, k]`` is rollout i at step k; ``X[:, 0]`` lies in ``R0``.

    Examples
    --------
    >>> class Drift:  # x+ = x + u
    ...     def step_many(self, X, U, rng=None):
    ...         return X + U
    >>> R0 = Zonotope.box([0.0], [0.1])
    >>> X = rollout_states(Drift(), R0, np.ones((3, 1)), np.zeros(1), 4, np.random.default_rng(0))
    >>> X.shape, bool(np.allclose(X[:, 3] - X[:, 0], 3.0))
    ((4, 4, 1), True)
    """
    N = plan.shape[0]
    # A real robot saturates its inputs: uncertain inputs beyond the bounds are clipped.
    u_lo = getattr(robot, "input_lo", None)
    u_hi = getattr(robot, "input_hi", None)
    X = np.empty((n, N + 1, R0.dim))
    X[:, 0] = R0.sample(n, rng, corners=corners)
    n_corner = int(round(corners * n))
    for j in range(N):
        xi = rng.uniform(-1.0, 1.0, size=(n, plan.shape[1]))
        xi[:n_corner] = np.sign(xi[:n_corner])
        U = plan[j] + xi * input_halfwidth
        if u_lo is not None and u_hi is not None:
            U = np.clip(U, u_lo, u_hi)
        X[:, j + 1] = robot.step_many(X[:, j], U, rng)
    return X


def audit_tube(
    robot: _SteppableRobot,
    R0: Zonotope,
    plan: Any,
    tube: ReachTube,
    n: int = 2000,
    rng: Any = None,
    *,
    input_halfwidth: Any = None,
    corners: float = 0.25,
    tol: float = 1e-9,
) -> AuditResult:
    """Return how many Monte-Carlo rollouts of the true black box stay inside the tube.

    Parameters
    ----------
    robot : object with ``step_many(X (k, n), U (k, m), rng) -> (k, n)``
        The true system (e.g. `zonoreach.sim.Unicycle`).
    R0 : Zonotope
        Initial set the tube was computed from.
    plan : array_like, shape (N, m)
    tube : ReachTube
    n : int
        Number of rollouts.
    rng : numpy Generator or seed
    input_halfwidth : array_like, shape (m,), optional
        Input uncertainty to sample; default: none (nominal inputs). Pass the model's
        ``input_halfwidth`` to audit the input zonotopes too.
    corners : float
        Fraction of initial states and inputs drawn at corners.
    tol : float
        A state counts as inside when ``v* <= 1 + tol``.

    Returns
    -------
    AuditResult
        Per-step inside fractions and worst violations, plus the rollout states.

    Raises
    ------
    ValueError
        If ``n < 1`` or ``plan`` does not have ``tube.horizon`` rows.

    Examples
    --------
    >>> system = linear_system  # black box: the noise-free x+ = A x + B u (src/conftest.py)
    >>> model = linear_model  # LipschitzReach fitted to 80 noisy steps of it (same file)
    >>> R0, plan = Zonotope.box([0.0, 0.0], [0.05, 0.05]), np.full((5, 1), 0.5)
    >>> tube = model.reach(R0, plan)
    >>> res = audit_tube(system, R0, plan, tube, n=200, rng=1)
    >>> res.sound, float(res.worst_violation.max())
    (True, 0.0)
    >>> from dataclasses import replace
    >>> halved = tuple(Zonotope(Z.center, 0.5 * Z.generators) for Z in tube.sets)
    >>> audit_tube(system, R0, plan, replace(tube, sets=halved), n=200, rng=1).sound
    False
    """
    n = as_positive_int(n, "n")
    gen = as_rng(rng)
    P = np.asarray(plan, dtype=float)
    if P.ndim != 2 or P.shape[0] != tube.horizon:
        raise ValueError(f"plan must have shape ({tube.horizon}, m), got {P.shape}")
    hw = (
        np.zeros(P.shape[1])
        if input_halfwidth is None
        else np.broadcast_to(np.asarray(input_halfwidth, dtype=float), (P.shape[1],))
    )
    X = rollout_states(robot, R0, P, hw, n, gen, corners)
    inside = np.empty(tube.horizon + 1)
    worst = np.empty(tube.horizon + 1)
    for k, Z in enumerate(tube.sets):
        v = _scale_factors(Z, X[:, k])
        inside[k] = float(np.mean(v <= 1.0 + tol))
        worst[k] = float(max(np.max(v) - 1.0, 0.0))
    return AuditResult(inside_fraction=inside, worst_violation=worst, states=X)


def _scale_factors(Z: Zonotope, P: FloatArray) -> FloatArray:
    """Return ``min {||xi||_inf : G xi = p - c}`` for every row p (inf if unreachable)."""
    if Z.n_generators == 0:
        return np.where(np.all(np.abs(P - Z.center) <= 1e-12, axis=1), 0.0, np.inf)
    D = P - Z.center
    # The least-squares factors are feasible, so their inf-norm bounds v* from above: a
    # state with ||pinv(G) d||_inf <= 1 is proven inside without an LP.
    Xi = D @ np.linalg.pinv(Z.generators).T
    v = np.abs(Xi).max(axis=1)
    residual = np.abs(D - Xi @ Z.generators.T).max(axis=1)
    hard = (v > 1.0) | (residual > 1e-9)
    if np.any(hard):
        lp = EmptinessLP(Z.generators)
        # One LP per remaining state; the model is built once, only its right-hand side changes.
        v[hard] = [lp.solve(d).v for d in D[hard]]
    return v

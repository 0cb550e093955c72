"""A family of black-box robots the reach models have never seen, and a Monte-Carlo audit.

The robots of `zonoreach.sim` are the ones the library was written against. These vary
the way real robots vary (issue 12, item 6):

* actuator lag, with the lagged state observed (a fifth state) or hidden;
* heading vectors propagated by a rotation (their norm follows the predecessor's) or
  re-normalised (``psi = atan2(s, c)``);
* drift (a constant wind) and noise bias, input saturation, sample times 0.05 s to 0.3 s;
* asymmetric and correlated bounded noise (a zonotope ``W = <c_w, G_w>``, uniform in its
  symbols);
* a kinematic bicycle with steering lag.

`BlackBox.audit` decides containment exactly (`contains_points`: a least-squares proof
of inside, a support-function proof of outside, one LP for the rest) for rollouts of the
true system from ``R0`` under the plan with sampled input errors (a share at corners).
`exact_model_tube` is the set a perfect model would give (the true map's Jacobians, no
model error): the yardstick for how tight a tube is.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zonoreach.datadriven import Dataset
from zonoreach.sets import Zonotope
from zonoreach.sets.emptiness import EmptinessLP

StepFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class BlackBox:
    """A black box ``x_+ = f(x, u) + w`` with ``w in W``, some of its state maybe hidden.

    Attributes
    ----------
    name : str
    dt : float
        Sample time (s).
    f : callable
        Noise-free map of the full state: ``f(X (k, n_full), U (k, m)) -> (k, n_full)``.
    n_observed : int
        The first ``n_observed`` coordinates are what the data and the tubes see.
    input_lo, input_hi : ndarray, shape (m,)
        Admissible inputs (the rollouts saturate there, as a real robot does).
    W : Zonotope
        Noise on the observed state; the hidden state gets none.
    hidden_lo, hidden_hi : ndarray
        Range of the hidden state at the start of a rollout or trajectory.
    heading : tuple of int
        Coordinates of ``(cos psi, sin psi)``.
    extra_lo, extra_hi : ndarray
        Range of the observed states beyond the first four at the start of a trajectory.
    features : tuple of tuple of int
        Lifted features a user would choose for this robot (indices into
        ``z = [x[2:]; u]``).
    """

    name: str
    dt: float
    f: StepFn
    n_observed: int
    input_lo: np.ndarray
    input_hi: np.ndarray
    W: Zonotope
    hidden_lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    hidden_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    heading: tuple[int, int] = (2, 3)
    extra_lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    extra_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    features: tuple[tuple[int, ...], ...] = ()

    @property
    def n_inputs(self) -> int:
        return int(self.input_lo.shape[0])

    @property
    def n_hidden(self) -> int:
        return int(self.hidden_lo.shape[0])

    def noise(self, k: int, rng: np.random.Generator) -> np.ndarray:
        """Return ``k`` draws of the noise, uniform in the symbols of W, shape (k, n)."""
        xi = rng.uniform(-1.0, 1.0, (k, self.W.n_generators))
        return self.W.center + xi @ self.W.generators.T

    def _full(
        self, X: np.ndarray, rng: np.random.Generator, pool: np.ndarray | None = None
    ) -> np.ndarray:
        k = X.shape[0]
        if pool is None:
            H = rng.uniform(self.hidden_lo, self.hidden_hi, (k, self.n_hidden))
        else:
            H = pool[rng.integers(pool.shape[0], size=k)]
        return np.concatenate([X, H], axis=1)

    def hidden_pool(self, T: int = 2000, rng: Any = 0) -> np.ndarray:
        """Return hidden states (T, h) visited under the random inputs of `collect`.

        A tube speaks about the observed state only; its claim for a system with hidden
        state is about hidden states like those the data were recorded with, so audits
        start the hidden state from these.
        """
        gen = np.random.default_rng(rng)
        X = self._full(self.start_state(0.0, gen)[None], gen)
        out = np.empty((T, self.n_hidden))
        for t in range(T):
            U = gen.uniform(self.input_lo, self.input_hi, (1, self.n_inputs))
            X = self.f(X, U)
            out[t] = X[0, self.n_observed :]
        return out

    def rollouts(
        self,
        X0: np.ndarray,
        inputs: np.ndarray,
        rng: np.random.Generator,
        noisy: bool = True,
        hidden: np.ndarray | None = None,
    ) -> np.ndarray:
        """Return observed states (k, N + 1, n) from ``X0`` (k, n) under ``inputs`` (N, k, m).

        Hidden states start uniform in their range, or drawn from ``hidden`` (a pool).
        """
        k, N = X0.shape[0], inputs.shape[0]
        X = self._full(X0, rng, hidden)
        out = np.empty((k, N + 1, self.n_observed))
        out[:, 0] = X0
        for j in range(N):
            U = np.clip(inputs[j], self.input_lo, self.input_hi)
            X = self.f(X, U)
            if noisy:
                X[:, : self.n_observed] += self.noise(k, rng)
            out[:, j + 1] = X[:, : self.n_observed]
        return out

    def start_state(self, psi: float, rng: np.random.Generator) -> np.ndarray:
        """Return an observed state at the origin with heading ``psi`` (lag states random)."""
        x = np.zeros(self.n_observed)
        x[list(self.heading)] = np.cos(psi), np.sin(psi)
        x[4:] = rng.uniform(self.extra_lo, self.extra_hi)
        return x

    def collect(
        self, T: int = 600, rng: Any = 0, n_trajectories: int = 12, inputs: Any = None
    ) -> Dataset:
        """Return ``T`` noisy transitions: uniform random inputs, headings spread on the circle.

        ``inputs`` (T, m) replaces the random inputs (e.g. constant ones).
        """
        gen = np.random.default_rng(rng)
        sizes = np.full(n_trajectories, T // n_trajectories)
        sizes[: T % n_trajectories] += 1
        U_all = (
            gen.uniform(self.input_lo, self.input_hi, (T, self.n_inputs))
            if inputs is None
            else np.asarray(inputs, dtype=float)
        )
        trajectories = []
        start = 0
        for j, size in enumerate(sizes):
            x0 = self.start_state(2 * np.pi * j / n_trajectories - np.pi, gen)
            U = U_all[start : start + size]
            start += size
            X = self.rollouts(x0[None], U[:, None, :], gen)[0]
            trajectories.append((X.T, U.T))
        return Dataset.from_trajectories(trajectories)

    def jacobians(self, x: np.ndarray, u: np.ndarray, h: float = 1e-6) -> tuple[Any, Any]:
        """Return central-difference Jacobians ``(df/dx, df/du)`` of the observed map."""
        n, m = self.n_observed, self.n_inputs
        hid = 0.5 * (self.hidden_lo + self.hidden_hi)
        A, B = np.empty((n, n)), np.empty((n, m))
        for i in range(n):
            e = np.zeros(n)
            e[i] = h
            hi = self.f(np.concatenate([x + e, hid])[None], u[None])[0, :n]
            lo = self.f(np.concatenate([x - e, hid])[None], u[None])[0, :n]
            A[:, i] = (hi - lo) / (2 * h)
        for i in range(m):
            e = np.zeros(m)
            e[i] = h
            full = np.concatenate([x, hid])[None]
            hi = self.f(full, (u + e)[None])[0, :n]
            lo = self.f(full, (u - e)[None])[0, :n]
            B[:, i] = (hi - lo) / (2 * h)
        return A, B


# ---------------------------------------------------------------------- dynamics
def _rotate(c: np.ndarray, s: np.ndarray, turn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotate the heading vector by ``turn``: its norm is kept, whatever it is."""
    ct, st = np.cos(turn), np.sin(turn)
    return c * ct - s * st, c * st + s * ct


def _arc(psi: np.ndarray, v: np.ndarray, turn: np.ndarray, dt: float) -> tuple[Any, Any]:
    """Return the position increment of a constant-rate arc (zero-order hold)."""
    chord = v * dt * np.sinc(turn / (2.0 * np.pi))
    return chord * np.cos(psi + 0.5 * turn), chord * np.sin(psi + 0.5 * turn)


def lag_unicycle(hidden: bool = False) -> BlackBox:
    """The issue's robot: dt 0.2 s, state [px, py, c, s, v_act], input [v_cmd, omega].

    ``v_act`` follows ``v_cmd`` with a first-order lag (time constant 0.3 s), the heading
    vector is rotated (its norm is kept), the noise is a uniform box. With
    ``hidden=True`` the data and the tubes see only [px, py, c, s].
    """
    dt, a = 0.2, 1.0 - np.exp(-0.2 / 0.3)

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        c, s, v = X[:, 2], X[:, 3], X[:, 4]
        c2, s2 = _rotate(c, s, U[:, 1] * dt)
        return np.column_stack(
            [X[:, 0] + dt * v * c, X[:, 1] + dt * v * s, c2, s2, v + a * (U[:, 0] - v)]
        )

    if hidden:
        W = Zonotope.box(np.zeros(4), [1e-3, 1e-3, 5e-4, 5e-4])
        feats = _heading_products(2, 2)
        return BlackBox(
            "lag-unicycle-hidden", dt, f, 4, np.array([0.0, -0.5]), np.array([0.5, 0.5]), W,
            hidden_lo=np.zeros(1), hidden_hi=np.full(1, 0.5), features=feats,
        )  # fmt: skip
    W = Zonotope.box(np.zeros(5), [1e-3, 1e-3, 5e-4, 5e-4, 2e-3])
    return BlackBox(
        "lag-unicycle", dt, f, 5, np.array([0.0, -0.5]), np.array([0.5, 0.5]), W,
        extra_lo=np.zeros(1), extra_hi=np.full(1, 0.5), features=_heading_products(2, 3),
    )  # fmt: skip


def _heading_products(n_heading: int, n_other: int) -> tuple[tuple[int, ...], ...]:
    """Features ``1, z_i, and c z_k, s z_k`` for the non-heading regressors ``z_k``."""
    d = n_heading + n_other
    feats: list[tuple[int, ...]] = [()] + [(i,) for i in range(d)]
    for k in range(n_heading, d):
        feats += [(k, 0), (k, 1)]
    return tuple(feats)


def drifting_unicycle() -> BlackBox:
    """A re-normalised unicycle (dt 0.1 s) pushed by a constant wind, with biased noise."""
    dt, wind = 0.1, np.array([0.03, -0.02])

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        psi = np.arctan2(X[:, 3], X[:, 2])
        turn = U[:, 1] * dt
        dx, dy = _arc(psi, U[:, 0], turn, dt)
        return np.column_stack(
            [X[:, 0] + dx + wind[0] * dt, X[:, 1] + dy + wind[1] * dt,
             np.cos(psi + turn), np.sin(psi + turn)]
        )  # fmt: skip

    W = Zonotope.box([2e-4, -1e-4, 0.0, 5e-5], [3e-4, 2e-4, 1e-4, 1e-4])
    return BlackBox(
        "drifting-unicycle", dt, f, 4, np.array([0.0, -0.5]), np.array([0.5, 0.5]), W,
        features=_heading_products(2, 2),
    )  # fmt: skip


def saturated_unicycle() -> BlackBox:
    """A fast-sampled (dt 0.05 s) unicycle whose actuators saturate inside the input box.

    The speed saturates at 0.35 m/s (commands go up to 0.5) and the turn rate smoothly at
    0.45 tanh(omega / 0.45); the heading is rotated (norm kept).
    """
    dt = 0.05

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        v = np.minimum(U[:, 0], 0.35)
        om = 0.45 * np.tanh(U[:, 1] / 0.45)
        c, s = X[:, 2], X[:, 3]
        c2, s2 = _rotate(c, s, om * dt)
        return np.column_stack([X[:, 0] + dt * v * c, X[:, 1] + dt * v * s, c2, s2])

    W = Zonotope.box(np.zeros(4), [2e-4, 2e-4, 1e-4, 1e-4])
    return BlackBox(
        "saturated-unicycle", dt, f, 4, np.array([0.0, -0.5]), np.array([0.5, 0.5]), W,
        features=_heading_products(2, 2),
    )  # fmt: skip


def correlated_unicycle() -> BlackBox:
    """A slow-sampled (dt 0.3 s) unicycle with correlated, asymmetric noise.

    The noise is ``c_w + G_w xi``: the position noise lies mostly along one oblique
    direction and shares a symbol with the heading noise; its centre is off zero.
    """
    dt = 0.3

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        psi = np.arctan2(X[:, 3], X[:, 2])
        turn = U[:, 1] * dt
        dx, dy = _arc(psi, U[:, 0], turn, dt)
        c2, s2 = _rotate(X[:, 2], X[:, 3], turn)
        return np.column_stack([X[:, 0] + dx, X[:, 1] + dy, c2, s2])

    G = np.array(
        [
            [2e-3, 2e-4, 0.0, 0.0],
            [1.5e-3, -2e-4, 0.0, 0.0],
            [3e-4, 0.0, 2e-4, 0.0],
            [-3e-4, 0.0, 0.0, 2e-4],
        ]
    )
    W = Zonotope([5e-4, -3e-4, 0.0, 0.0], G)
    return BlackBox(
        "correlated-unicycle", dt, f, 4, np.array([0.0, -0.5]), np.array([0.5, 0.5]), W,
        features=_heading_products(2, 2),
    )  # fmt: skip


def lag_bicycle() -> BlackBox:
    """A bicycle (wheelbase 0.17 m, dt 0.1 s) whose steering lags its command.

    State [px, py, c, s, delta_act], input [v, delta_cmd]; re-normalised heading;
    asymmetric noise (an offset centre, unequal half-widths).
    """
    dt, L, a = 0.1, 0.17, 1.0 - np.exp(-0.1 / 0.15)

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        psi = np.arctan2(X[:, 3], X[:, 2])
        v, delta = U[:, 0], X[:, 4]
        turn = v * np.tan(delta) * dt / L
        dx, dy = _arc(psi, v, turn, dt)
        return np.column_stack(
            [X[:, 0] + dx, X[:, 1] + dy, np.cos(psi + turn), np.sin(psi + turn),
             delta + a * (U[:, 1] - delta)]
        )  # fmt: skip

    W = Zonotope.box([1e-4, 0.0, -5e-5, 0.0, 2e-4], [3e-4, 1e-4, 1e-4, 2e-4, 1e-3])
    feats: list[tuple[int, ...]] = list(_heading_products(2, 3))
    feats += [(2, 2, 0), (2, 2, 1), (3, 2, 0), (3, 2, 1)]  # v delta c, v delta s
    return BlackBox(
        "lag-bicycle", dt, f, 5, np.array([0.0, -0.4]), np.array([0.5, 0.4]), W,
        extra_lo=np.full(1, -0.4), extra_hi=np.full(1, 0.4), features=tuple(feats),
    )  # fmt: skip


FAMILY: dict[str, Callable[[], BlackBox]] = {
    "lag-unicycle": lag_unicycle,
    "lag-unicycle-hidden": lambda: lag_unicycle(hidden=True),
    "drifting-unicycle": drifting_unicycle,
    "saturated-unicycle": saturated_unicycle,
    "correlated-unicycle": correlated_unicycle,
    "lag-bicycle": lag_bicycle,
}


def delayed_unicycle() -> BlackBox:
    """A unicycle (dt 0.1 s) that applies each command one step late.

    State [px, py, c, s, v_prev, omega_prev] (the commands in flight, observed), input
    [v, omega]; re-normalised heading. Six regressors: its 600-sample data are sparser
    than any `FAMILY` robot's, and it is the robot `SPACING_REFERENCE`'s rule was found
    on (`zonoreach.datadriven.fitting.spacing_factor`).
    """
    dt = 0.1

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        psi = np.arctan2(X[:, 3], X[:, 2])
        turn = X[:, 5] * dt
        dx, dy = _arc(psi, X[:, 4], turn, dt)
        return np.column_stack(
            [X[:, 0] + dx, X[:, 1] + dy, np.cos(psi + turn), np.sin(psi + turn),
             U[:, 0], U[:, 1]]
        )  # fmt: skip

    W = Zonotope.box(np.zeros(6), [2e-4, 2e-4, 1e-4, 1e-4, 1e-4, 1e-4])
    return BlackBox(
        "delayed-unicycle", dt, f, 6, np.array([0.0, -0.5]), np.array([0.5, 0.5]), W,
        extra_lo=np.array([0.0, -0.5]), extra_hi=np.array([0.5, 0.5]),
    )  # fmt: skip


def drag_unicycle() -> BlackBox:
    """A unicycle (dt 0.15 s) whose speed follows the command against quadratic drag.

    State [px, py, c, s, v], input [v_cmd, omega], ``v_+ = v + dt (2.5 (v_cmd - v) -
    0.8 v |v|)``; rotated heading (norm kept); the speed's noise is biased.
    """
    dt = 0.15

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        c, s, v = X[:, 2], X[:, 3], X[:, 4]
        c2, s2 = _rotate(c, s, U[:, 1] * dt)
        v2 = v + dt * (2.5 * (U[:, 0] - v) - 0.8 * v * np.abs(v))
        return np.column_stack([X[:, 0] + dt * v * c, X[:, 1] + dt * v * s, c2, s2, v2])

    W = Zonotope.box([0.0, 0.0, 0.0, 0.0, 5e-4], [1e-3, 1e-3, 5e-4, 5e-4, 1.5e-3])
    return BlackBox(
        "drag-unicycle", dt, f, 5, np.array([0.0, -0.6]), np.array([0.6, 0.6]), W,
        extra_lo=np.zeros(1), extra_hi=np.full(1, 0.6),
    )  # fmt: skip


def lag7_unicycle() -> BlackBox:
    """A unicycle (dt 0.1 s) with seven regressors: speed and turn-rate lags, and the speed
    command applied one step late. State [px, py, c, s, v, omega, v_cmd_prev]."""
    dt, a, b = 0.1, 1.0 - np.exp(-0.1 / 0.3), 1.0 - np.exp(-0.1 / 0.2)

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        c, s, v, om = X[:, 2], X[:, 3], X[:, 4], X[:, 5]
        c2, s2 = _rotate(c, s, om * dt)
        return np.column_stack(
            [X[:, 0] + dt * v * c, X[:, 1] + dt * v * s, c2, s2,
             v + a * (X[:, 6] - v), om + b * (U[:, 1] - om), U[:, 0]]
        )  # fmt: skip

    W = Zonotope.box(np.zeros(7), [5e-4, 5e-4, 2e-4, 2e-4, 1e-3, 1e-3, 1e-4])
    return BlackBox(
        "lag7-unicycle", dt, f, 7, np.array([0.0, -0.5]), np.array([0.5, 0.5]), W,
        extra_lo=np.array([0.0, -0.5, 0.0]), extra_hi=np.array([0.5, 0.5, 0.5]),
    )  # fmt: skip


def slip_bicycle() -> BlackBox:
    """A bicycle (wheelbase 0.25 m, rear axle 0.12 m from the centre, dt 0.1 s) whose
    steering angle is an input and whose centre slips sideways.

    State [px, py, c, s], input [v, delta]; slip angle ``beta = atan(l_r tan(delta) / L)``,
    the heading turns by ``v cos(beta) tan(delta) dt / L`` and the centre moves along
    ``psi + beta``; re-normalised heading; asymmetric noise. Its heading's successor needs
    ``sin psi v delta`` (three regressors), which no bilinear feature set holds.
    """
    dt, L, lr = 0.1, 0.25, 0.12

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        psi = np.arctan2(X[:, 3], X[:, 2])
        v, delta = U[:, 0], U[:, 1]
        beta = np.arctan(lr / L * np.tan(delta))
        turn = v * np.cos(beta) * np.tan(delta) / L * dt
        dx, dy = _arc(psi + beta, v, turn, dt)
        return np.column_stack(
            [X[:, 0] + dx, X[:, 1] + dy, np.cos(psi + turn), np.sin(psi + turn)]
        )  # fmt: skip

    W = Zonotope.box([5e-5, 0.0, 0.0, 2e-5], [2e-4, 3e-4, 1e-4, 1.5e-4])
    return BlackBox(
        "slip-bicycle", dt, f, 4, np.array([0.0, -0.35]), np.array([0.6, 0.35]), W
    )  # fmt: skip


def coupled_unicycle() -> BlackBox:
    """A unicycle (dt 0.2 s) whose turn rate falls with its speed and drifts with it.

    State [px, py, c, s], input [v, omega]; speed ``0.9 v``, turn rate ``omega (1 - 0.4 v)
    + 0.05 v``; rotated heading (norm kept).
    """
    dt = 0.2

    def f(X: np.ndarray, U: np.ndarray) -> np.ndarray:
        c, s = X[:, 2], X[:, 3]
        v = 0.9 * U[:, 0]
        c2, s2 = _rotate(c, s, (U[:, 1] * (1.0 - 0.4 * U[:, 0]) + 0.05 * U[:, 0]) * dt)
        return np.column_stack([X[:, 0] + dt * v * c, X[:, 1] + dt * v * s, c2, s2])

    W = Zonotope.box(np.zeros(4), [5e-4, 5e-4, 3e-4, 3e-4])
    return BlackBox(
        "coupled-unicycle", dt, f, 4, np.array([0.0, -0.6]), np.array([0.5, 0.6]), W
    )  # fmt: skip


#: Robots the finite-sample factor was not calibrated on, with no ``features``: they are
#: fitted with `LiftedReach`'s default features, as a user's new robot would be
#: (benchmarks/corner_seeds.py checks them with `FAMILY`). `delayed-unicycle` is the one
#: whose misses the spacing rule answers; the other two check it beyond that robot.
#: `slip-bicycle` and `coupled-unicycle` need products of three regressors: they are
#: the robots `zonoreach.datadriven.fitting.default_features` was measured on.
HOLDOUT: dict[str, Callable[[], BlackBox]] = {
    "delayed-unicycle": delayed_unicycle,
    "drag-unicycle": drag_unicycle,
    "lag7-unicycle": lag7_unicycle,
    "slip-bicycle": slip_bicycle,
    "coupled-unicycle": coupled_unicycle,
}


# ---------------------------------------------------------------------- audit
def contains_points(Z: Zonotope, P: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Return exact containment of the rows of ``P`` in ``Z`` (tolerance ``tol``).

    Inside is proven by a feasible least-squares factor vector of inf-norm <= 1; outside
    by a support function ``d.(p - c) > sum |d.G|`` over the axes and the set's principal
    directions; the remaining points get the LP ``min ||xi||_inf s.t. G xi = p - c``.
    """
    D = P - Z.center
    G = Z.generators
    if G.shape[1] == 0:
        return np.all(np.abs(D) <= tol, axis=1)
    Xi = D @ np.linalg.pinv(G).T
    inside = (np.abs(Xi).max(axis=1) <= 1.0 + tol) & (np.abs(D - Xi @ G.T).max(axis=1) <= 1e-10)
    out = np.zeros(P.shape[0], dtype=bool)
    todo = ~inside
    if np.any(todo):
        dirs = np.concatenate([np.eye(Z.dim), np.linalg.svd(G)[0].T], axis=0)
        h = np.abs(dirs @ G).sum(axis=1)
        out[todo] = np.any(np.abs(D[todo] @ dirs.T) > h * (1.0 + tol) + 1e-12, axis=1)
    hard = np.flatnonzero(todo & ~out)
    if hard.size:
        lp = EmptinessLP(G)
        for i in hard:
            inside[i] = lp.solve(D[i]).v <= 1.0 + tol
    return inside


@dataclass(frozen=True)
class Audit:
    """Misses of a tube: ``misses[k]`` rollouts outside ``R_k``; ``states`` (k, N + 1, n)."""

    misses: np.ndarray
    states: np.ndarray

    @property
    def n_misses(self) -> int:
        return int(self.misses.sum())


def audit(
    box: BlackBox,
    tube: Any,
    R0: Zonotope,
    plan: np.ndarray,
    input_halfwidth: Any,
    n: int,
    rng: Any,
    corners: float = 0.25,
    noisy: bool = True,
    hidden: np.ndarray | None = None,
) -> Audit:
    """Return the misses of ``tube`` over ``n`` rollouts of ``box`` from ``R0`` under ``plan``.

    ``hidden``: a pool of hidden states to start from (`BlackBox.hidden_pool`).
    """
    gen = np.random.default_rng(rng)
    X0 = R0.sample(n, gen, corners=corners)
    xi = gen.uniform(-1.0, 1.0, (plan.shape[0], n, plan.shape[1]))
    k = int(round(corners * n))
    xi[:, :k] = np.sign(xi[:, :k])
    inputs = plan[:, None, :] + xi * np.asarray(input_halfwidth)
    X = box.rollouts(X0, inputs, gen, noisy=noisy, hidden=hidden)
    misses = np.array(
        [int(np.count_nonzero(~contains_points(Z, X[:, j]))) for j, Z in enumerate(tube.sets)]
    )
    return Audit(misses=misses, states=X)


def exact_model_tube(
    box: BlackBox, R0: Zonotope, plan: np.ndarray, input_halfwidth: Any, order: float = 20.0
) -> list[Zonotope]:
    """Return the sets of a perfect model: the true map's Jacobians, no model error.

    ``R_{j+1} = f(c_j, u_j) + A_j (R_j - c_j) + B_j diag(eps_u) ⊕ W``: the best a
    data-driven linearisation could do (issue 12's yardstick; not itself an enclosure).
    """
    from zonoreach.sets.reduction import reduce_generators

    sets = [R0]
    c, G = R0.center, R0.generators
    hid = 0.5 * (box.hidden_lo + box.hidden_hi)
    Gu = np.diag(np.broadcast_to(np.asarray(input_halfwidth, float), (box.n_inputs,)))
    for u in plan:
        A, B = box.jacobians(c, u)
        c = box.f(np.concatenate([c, hid])[None], u[None])[0, : box.n_observed] + box.W.center
        G = np.concatenate([A @ G, B @ Gu, box.W.generators], axis=1)
        G = reduce_generators(G, "girard", order)
        sets.append(Zonotope(c, G))
    return sets


def area(Z: Zonotope, dims: Sequence[int] = (0, 1)) -> float:
    """Return the area of the projection of ``Z`` onto ``dims``."""
    return float(Z.project(list(dims)).area())


def hull_area(P: np.ndarray) -> float:
    """Return the area of the convex hull of 2-D points (k, 2)."""
    from scipy.spatial import ConvexHull

    return float(ConvexHull(P).volume)

r"""Black-box mobile robots: a TurtleBot3-like unicycle and a JetRacer-like kinematic bicycle.

Both robots share the state layout ``x = [px, py, cos psi, sin psi]`` (m, m, -, -) of the
paper's public code and a sample time ``dt`` (s). One step holds the input constant over
``dt`` (zero-order hold) and integrates the kinematics *exactly*: with forward speed ``v``
and turn rate ``omega`` constant, the robot drives along a circular arc,

.. math::

    \psi^+ = \psi + \omega dt, \qquad
    p^+ = p + v\,dt\,\mathrm{sinc}(\omega dt / 2)\,
          (\cos(\psi + \omega dt / 2), \sin(\psi + \omega dt / 2)),

with ``sinc(a) = sin(a) / a`` (the chord of the arc). This form has no ``1 / omega`` and is
smooth through ``omega = 0``, where it reduces to the straight line. The heading is read
from the state as ``psi = atan2(sin psi, cos psi)``, so the true map re-normalises the
heading vector; bounded process noise ``w`` drawn uniformly from a box ``W`` is added after:
``x_next = f(x, u) + w``.

The safety filter never sees these formulas: it only sees data (SPEC.md §6).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from zonoreach._validation import (
    FloatArray,
    as_float_array,
    as_matrix,
    as_nonnegative_float,
    as_vector,
    readonly,
)

__all__ = ["Robot", "Unicycle", "KinematicBicycle"]

#: Inputs may exceed their bounds by this much (absolute) before they are rejected, so that
#: values that went through floating-point arithmetic at a bound are still accepted.
INPUT_TOL = 1e-9

#: A state whose heading vector ``(cos psi, sin psi)`` is shorter than this has no heading.
_MIN_HEADING_NORM = 1e-6


class Robot(ABC):
    """Return the next state of a planar robot with state ``[px, py, cos psi, sin psi]``.

    Base class shared by `Unicycle` and `KinematicBicycle`. A subclass only says how its
    input maps to forward speed and turn rate (`speed_and_turn_rate`); stepping, noise,
    rollouts and input validation live here.

    Parameters
    ----------
    dt : float
        Sample time (s), > 0. Inputs are held constant over each step.
    input_lo, input_hi : array_like, shape (m,)
        Input bounds; ``input_lo <= 0 <= input_hi`` on the speed component so that braking
        (``v = 0``) is admissible.
    noise_halfwidth : float or array_like, shape (n,)
        Half-widths of the process-noise box ``W`` (state units), >= 0.
    noise_center : float or array_like, shape (n,)
        Centre of ``W`` (state units).

    Attributes
    ----------
    n_states : int
        State dimension n = 4.
    n_inputs : int
        Input dimension m = 2.
    name : str
        Short name of the robot model.
    input_names : tuple of str
        Names of the input components.
    state_names : tuple of str
        Names of the state components, ``("px", "py", "cos_psi", "sin_psi")``.

    Examples
    --------
    `Unicycle` is a Robot; facing +x at 0.5 m/s for one step of ``dt`` = 0.1 s it moves
    0.05 m (noise-free without ``rng``, within the noise box W with one):

    >>> robot = Unicycle()
    >>> isinstance(robot, Robot), robot.dt, robot.step([0.0, 0.0, 1.0, 0.0], [0.5, 0.0])
    (True, 0.1, array([0.05, 0.  , 1.  , 0.  ]))
    >>> x = robot.step([0.0, 0.0, 1.0, 0.0], [0.5, 0.0], np.random.default_rng(0))
    >>> bool(np.all(np.abs(x - [0.05, 0.0, 1.0, 0.0]) <= 1e-4 + 1e-12))
    True
    """

    n_states: int = 4
    n_inputs: int = 2
    name: str = "robot"
    input_names: tuple[str, ...] = ("v", "u2")
    state_names: tuple[str, ...] = ("px", "py", "cos_psi", "sin_psi")

    def __init__(
        self,
        *,
        dt: float,
        input_lo: Any,
        input_hi: Any,
        noise_halfwidth: Any,
        noise_center: Any,
    ) -> None:
        dt = _number(dt, "dt", positive=True)
        lo = as_vector(input_lo, "input_lo", self.n_inputs)
        hi = as_vector(input_hi, "input_hi", self.n_inputs)
        if np.any(lo > hi):
            raise ValueError(f"input_lo must be <= input_hi, got {lo} and {hi}")
        if not lo[0] <= 0.0 <= hi[0]:
            raise ValueError(f"the speed bounds [{lo[0]}, {hi[0]}] must contain 0 (braking)")
        self._dt = float(dt)
        self._input_lo = readonly(lo)
        self._input_hi = readonly(hi)
        self._w_halfwidth = readonly(self._noise_vector(noise_halfwidth, "noise_halfwidth"))
        if np.any(self._w_halfwidth < 0):
            raise ValueError(f"noise_halfwidth must be >= 0, got {self._w_halfwidth}")
        self._w_center = readonly(self._noise_vector(noise_center, "noise_center"))

    def _noise_vector(self, value: Any, name: str) -> FloatArray:
        arr = as_float_array(value, name)
        if arr.ndim == 0:
            arr = np.full(self.n_states, float(arr))
        return as_vector(arr, name, self.n_states)

    # ------------------------------------------------------------------ properties
    @property
    def dt(self) -> float:
        """Return the sample time (s)."""
        return self._dt

    @property
    def input_lo(self) -> FloatArray:
        """Return the lower input bounds, shape (m,) (read-only)."""
        return self._input_lo

    @property
    def input_hi(self) -> FloatArray:
        """Return the upper input bounds, shape (m,) (read-only)."""
        return self._input_hi

    @property
    def W_center(self) -> FloatArray:
        """Return the centre of the process-noise box W, shape (n,) (read-only)."""
        return self._w_center

    @property
    def W_halfwidth(self) -> FloatArray:
        """Return the half-widths of the process-noise box W, shape (n,) (read-only)."""
        return self._w_halfwidth

    @property
    def noise_box(self) -> tuple[FloatArray, FloatArray]:
        """Return ``(center, halfwidth)`` of the process-noise box W, each shape (n,).

        ``Zonotope.box(*robot.noise_box)`` is the noise zonotope of the reach analysis.
        """
        return self._w_center, self._w_halfwidth

    # ------------------------------------------------------------------ model
    @abstractmethod
    def speed_and_turn_rate(self, U: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return forward speed v (m/s) and turn rate omega (rad/s), each shape (k,).

        Subclasses implement only this map; `f`, `step` and `rollout` call it on inputs
        that were already validated, so it does no checking of its own.

        Parameters
        ----------
        U : ndarray, shape (k, m)
            Validated inputs, one per row, within ``[input_lo, input_hi]``.

        Returns
        -------
        v : ndarray, shape (k,)
            Forward speed of the reference point (m/s).
        omega : ndarray, shape (k,)
            Turn rate of the heading (rad/s, counter-clockwise positive).

        Examples
        --------
        >>> import numpy as np
        >>> v, omega = Unicycle().speed_and_turn_rate(np.array([[0.5, -0.2]]))
        >>> v, omega
        (array([0.5]), array([-0.2]))
        """

    def f(self, x: Any, u: Any) -> FloatArray:
        """Return the noise-free next state ``f(x, u)``, shape (n,) or (k, n).

        Exact zero-order-hold discretisation (the arc formula in the module docstring).
        The heading is taken as ``atan2(x[3], x[2])``, so the result's heading vector has
        unit length even if ``x``'s has not.

        Parameters
        ----------
        x : array_like, shape (n,) or (k, n)
            State(s) ``[px, py, cos psi, sin psi]``; rows are samples.
        u : array_like, shape (m,) or (k, m)
            Input(s) within ``[input_lo, input_hi]`` (tolerance `INPUT_TOL`); a single
            state or input is broadcast against k rows of the other.

        Returns
        -------
        ndarray, shape (n,) if both arguments are 1-D, else (k, n)

        Raises
        ------
        ValueError
            Wrong shape, NaN/inf, zero heading vector, or an input out of bounds.

        Examples
        --------
        >>> import numpy as np
        >>> robot = Unicycle()
        >>> robot.f([0.0, 0.0, 1.0, 0.0], [0.5, 0.0])
        array([0.05, 0.  , 1.  , 0.  ])
        """
        X, U, single = self._validate_pair(x, u, "x", "u")
        out = self._f(X, U)
        return out[0] if single else out

    def _f(self, X: FloatArray, U: FloatArray) -> FloatArray:
        psi = np.arctan2(X[:, 3], X[:, 2])
        v, omega = self.speed_and_turn_rate(U)
        turn = omega * self._dt
        # np.sinc(a / pi) = sin(a) / a, finite and smooth at a = 0 (straight driving).
        chord = v * self._dt * np.sinc(turn / (2.0 * np.pi))
        mid = psi + 0.5 * turn
        end = psi + turn
        return np.column_stack(
            (
                X[:, 0] + chord * np.cos(mid),
                X[:, 1] + chord * np.sin(mid),
                np.cos(end),
                np.sin(end),
            )
        )

    def _noise(self, k: int, rng: np.random.Generator) -> FloatArray:
        unit = rng.uniform(-1.0, 1.0, size=(k, self.n_states))
        return self._w_center + unit * self._w_halfwidth

    # ------------------------------------------------------------------ stepping
    def step(self, x: Any, u: Any, rng: np.random.Generator | None = None) -> FloatArray:
        """Return the next state ``f(x, u) + w``, shape (n,).

        Parameters
        ----------
        x : array_like, shape (n,)
            Current state ``[px, py, cos psi, sin psi]``.
        u : array_like, shape (m,)
            Input within ``[input_lo, input_hi]``.
        rng : numpy.random.Generator, optional
            Source of the process noise ``w ~ Uniform(W)``. None means noise-free.

        Returns
        -------
        ndarray, shape (n,)

        Raises
        ------
        ValueError
            Wrong shape, NaN/inf, zero heading vector, or an input out of bounds.
        TypeError
            ``rng`` is neither None nor a `numpy.random.Generator`.

        Examples
        --------
        >>> import numpy as np
        >>> robot = Unicycle()
        >>> x1 = robot.step(robot.state_from_pose(0.0, 0.0, 0.0), [0.5, 0.0],
        ...                 np.random.default_rng(0))
        >>> bool(np.all(np.abs(x1 - [0.05, 0.0, 1.0, 0.0]) <= 1e-4))
        True
        """
        X = as_vector(x, "x", self.n_states).reshape(1, -1)
        U = as_vector(u, "u", self.n_inputs).reshape(1, -1)
        self._check_heading(X, "x")
        self._check_bounds(U, "u")
        return self._step(X, U, _check_rng(rng))[0]

    def step_many(self, X: Any, U: Any, rng: np.random.Generator | None = None) -> FloatArray:
        """Return the next states of a batch of independent steps, shape (k, n).

        Rows are samples here (a batch of rollouts, as in ``Zonotope.sample``), unlike the
        column-per-sample data matrices of `zonoreach.datadriven.Dataset`. ``X``, shape
        (k, n), and ``U``, shape (k, m), hold the states and inputs of `step`, one pair per
        row; ``rng`` as in `step`, with an independent noise draw per row.

        Returns
        -------
        ndarray, shape (k, n)

        Raises
        ------
        ValueError
            Wrong shape, row counts differ, NaN/inf, zero heading, input out of bounds.

        Examples
        --------
        >>> robot = Unicycle()
        >>> X = [[0.0, 0.0, 1.0, 0.0], [1.0, 1.0, 0.0, 1.0]]
        >>> robot.step_many(X, [[0.5, 0.0], [0.0, 0.0]]).round(3)
        array([[0.05, 0.  , 1.  , 0.  ],
               [1.  , 1.  , 0.  , 1.  ]])
        """
        Xa = as_matrix(X, "X", cols=self.n_states)
        Ua = as_matrix(U, "U", cols=self.n_inputs)
        if Xa.shape[0] != Ua.shape[0]:
            raise ValueError(
                f"X and U must have the same number of rows, got {Xa.shape[0]} and {Ua.shape[0]}"
            )
        self._check_heading(Xa, "X")
        self._check_bounds(Ua, "U")
        return self._step(Xa, Ua, _check_rng(rng))

    def _step(self, X: FloatArray, U: FloatArray, rng: np.random.Generator | None) -> FloatArray:
        out = self._f(X, U)
        if rng is not None:
            out = out + self._noise(X.shape[0], rng)
        return out

    def rollout(self, x0: Any, plan: Any, rng: np.random.Generator | None = None) -> FloatArray:
        """Return the states visited under a plan, shape (N+1, n), starting with ``x0``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state.
        plan : array_like, shape (N, m)
            Inputs, one per row (N may be 0).
        rng : numpy.random.Generator, optional
            Noise source; None means noise-free.

        Returns
        -------
        ndarray, shape (N+1, n)
            Row j is the state after j steps.

        Raises
        ------
        ValueError
            Bad ``x0`` or ``plan`` (shape, NaN/inf, out-of-bound input).

        Examples
        --------
        >>> robot = Unicycle()
        >>> robot.rollout([0.0, 0.0, 1.0, 0.0], [[0.5, 0.0]] * 2)[:, 0].round(3)
        array([0.  , 0.05, 0.1 ])
        """
        x = as_vector(x0, "x0", self.n_states).reshape(1, -1)
        P = as_matrix(plan, "plan", cols=self.n_inputs)
        self._check_heading(x, "x0")
        self._check_bounds(P, "plan")
        gen = _check_rng(rng)
        out = np.empty((P.shape[0] + 1, self.n_states))
        out[0] = x[0]
        # Sequential by nature: each step starts where the previous one ended.
        for j in range(P.shape[0]):
            out[j + 1] = self._step(out[j : j + 1], P[j : j + 1], gen)[0]
        return out

    # ------------------------------------------------------------------ helpers
    def clip_input(self, u: Any) -> FloatArray:
        """Return ``u`` clipped to ``[input_lo, input_hi]``, same shape (..., m).

        Parameters
        ----------
        u : array_like, shape (..., m)
            Input(s) in the robot's units (``[v, omega]`` in m/s, rad/s for the
            `Unicycle`); leading axes are samples.

        Returns
        -------
        ndarray, shape (..., m)
            A new array, each component clipped to its bounds.

        Raises
        ------
        ValueError
            ``u`` is not finite or its last axis is not of length m.

        Examples
        --------
        >>> Unicycle().clip_input([0.7, -0.9])
        array([ 0.5, -0.5])
        """
        arr = as_float_array(u, "u")
        if arr.ndim == 0 or arr.shape[-1] != self.n_inputs:
            raise ValueError(f"u must have shape (..., {self.n_inputs}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("u must be finite (no NaN or inf)")
        return np.clip(arr, self._input_lo, self._input_hi)

    def brake_input(self) -> FloatArray:
        """Return the input that stops the robot: zero speed, zero turn, shape (m,).

        The speed bounds always contain 0 (checked at construction), so the brake input
        is admissible for every robot.

        Returns
        -------
        ndarray, shape (m,)
            Zeros; a new array on each call.

        Examples
        --------
        >>> Unicycle().brake_input()
        array([0., 0.])
        """
        return np.zeros(self.n_inputs)

    @staticmethod
    def state_from_pose(px: Any, py: Any, psi: Any) -> FloatArray:
        """Return the state ``[px, py, cos psi, sin psi]``, shape (..., 4).

        Parameters
        ----------
        px, py : float or array_like
            Position (m); arrays broadcast together with ``psi``.
        psi : float or array_like
            Heading (rad, counter-clockwise from the x axis).

        Returns
        -------
        ndarray, shape (..., 4)
            ``[px, py, cos psi, sin psi]`` (m, m, -, -); the leading shape is the
            broadcast shape of the arguments (``(4,)`` for scalars).

        Raises
        ------
        ValueError
            An argument is NaN/inf or the arguments do not broadcast together.

        Examples
        --------
        >>> Robot.state_from_pose(1.0, 2.0, 0.0)
        array([1., 2., 1., 0.])
        >>> Robot.state_from_pose([0.0, 1.0], 0.0, [0.0, np.pi / 2]).round(6)
        array([[0., 0., 1., 0.],
               [1., 0., 0., 1.]])
        """
        p_x = as_float_array(px, "px")
        p_y = as_float_array(py, "py")
        ang = as_float_array(psi, "psi")
        for arr, name in ((p_x, "px"), (p_y, "py"), (ang, "psi")):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite (no NaN or inf)")
        try:
            p_x, p_y, ang = np.broadcast_arrays(p_x, p_y, ang)
        except ValueError:
            raise ValueError(
                f"px, py and psi must broadcast together, got shapes "
                f"{p_x.shape}, {p_y.shape}, {ang.shape}"
            ) from None
        return np.stack((p_x, p_y, np.cos(ang), np.sin(ang)), axis=-1)

    @staticmethod
    def pose_from_state(x: Any) -> FloatArray:
        """Return ``[px, py, psi]`` with ``psi = atan2(sin, cos)`` in (-pi, pi], shape (..., 3).

        The inverse of `state_from_pose` up to wrapping the heading; the heading vector
        need not have unit length.

        Parameters
        ----------
        x : array_like, shape (..., 4)
            State(s) ``[px, py, cos psi, sin psi]`` (m, m, -, -); leading axes are samples.

        Returns
        -------
        ndarray, shape (..., 3)
            Position (m) and heading (rad) of each state.

        Raises
        ------
        ValueError
            ``x`` is NaN/inf or its last axis is not of length 4.

        Examples
        --------
        >>> Robot.pose_from_state([1.0, 2.0, 0.0, 1.0]).round(4)
        array([1.    , 2.    , 1.5708])
        >>> Robot.pose_from_state(Robot.state_from_pose(0.0, 0.0, 3 * np.pi / 2)).round(4)
        array([ 0.    ,  0.    , -1.5708])
        """
        arr = as_float_array(x, "x")
        if arr.ndim == 0 or arr.shape[-1] != 4:
            raise ValueError(f"x must have shape (..., 4), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("x must be finite (no NaN or inf)")
        psi = np.arctan2(arr[..., 3], arr[..., 2])
        return np.stack((arr[..., 0], arr[..., 1], psi), axis=-1)

    # ------------------------------------------------------------------ validation
    def _validate_pair(
        self, x: Any, u: Any, xname: str, uname: str
    ) -> tuple[FloatArray, FloatArray, bool]:
        X = as_float_array(x, xname)
        U = as_float_array(u, uname)
        single = X.ndim == 1 and U.ndim == 1
        X = X.reshape(1, -1) if X.ndim == 1 else X
        U = U.reshape(1, -1) if U.ndim == 1 else U
        X = as_matrix(X, xname, cols=self.n_states)
        U = as_matrix(U, uname, cols=self.n_inputs)
        if X.shape[0] != U.shape[0]:
            if X.shape[0] == 1:
                X = np.repeat(X, U.shape[0], axis=0)
            elif U.shape[0] == 1:
                U = np.repeat(U, X.shape[0], axis=0)
            else:
                raise ValueError(
                    f"{xname} and {uname} must have the same number of rows, "
                    f"got {X.shape[0]} and {U.shape[0]}"
                )
        self._check_heading(X, xname)
        self._check_bounds(U, uname)
        return X, U, single

    def _check_heading(self, X: FloatArray, name: str) -> None:
        norm = np.hypot(X[:, 2], X[:, 3])
        if np.any(norm < _MIN_HEADING_NORM):
            bad = int(np.argmax(norm < _MIN_HEADING_NORM))
            raise ValueError(
                f"{name} row {bad} has heading vector (cos psi, sin psi) = "
                f"({X[bad, 2]}, {X[bad, 3]}): the heading is undefined"
            )

    def _check_bounds(self, U: FloatArray, name: str) -> None:
        low = U < self._input_lo - INPUT_TOL
        high = U > self._input_hi + INPUT_TOL
        if np.any(low | high):
            row, col = np.argwhere(low | high)[0]
            raise ValueError(
                f"{name} row {row}: {self.input_names[col]} = {U[row, col]} is outside "
                f"[{self._input_lo[col]}, {self._input_hi[col]}]; use clip_input to clip"
            )

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(dt={self._dt}, input_lo={self._input_lo.tolist()}, "
            f"input_hi={self._input_hi.tolist()}, noise_halfwidth={self._w_halfwidth.tolist()})"
        )


def _number(value: Any, name: str, *, positive: bool = False) -> float:
    """Return ``value`` as a finite float >= 0 (> 0 if ``positive``), naming ``name``."""
    v = as_nonnegative_float(value, name)
    if positive and v == 0:
        raise ValueError(f"{name} must be finite and > 0, got {value}")
    return v


def _check_rng(rng: Any) -> np.random.Generator | None:
    # Not `zonoreach._validation.as_rng`: here None means "no noise", and an int seed is
    # refused, since seeding afresh at every step would repeat the same noise each step.
    if rng is None or isinstance(rng, np.random.Generator):
        return rng
    raise TypeError(f"rng must be a numpy.random.Generator or None, got {type(rng).__name__}")


class Unicycle(Robot):
    """Return a TurtleBot3-like unicycle (differential-drive) robot.

    Continuous kinematics ``px' = v cos psi, py' = v sin psi, psi' = omega`` with input
    ``u = [v, omega]``, integrated exactly over each zero-order-hold step (arc formula in
    the module docstring). Defaults follow the paper's TurtleBot3 case: ``dt = 0.1`` s,
    ``v in [0, 0.5]`` m/s, ``omega in [-0.5, 0.5]`` rad/s, noise box half-widths 1e-4.

    Parameters
    ----------
    v_max : float, default 0.5
        Largest forward speed (m/s); the smallest is 0 (no reversing).
    omega_max : float, default 0.5
        Largest absolute turn rate (rad/s).
    dt : float, default 0.1
        As in `Robot` (s).
    noise_halfwidth : float or array_like, shape (4,), default 1e-4
        As in `Robot`.
    noise_center : float or array_like, shape (4,), default 0
        As in `Robot`.

    Examples
    --------
    >>> import numpy as np
    >>> robot = Unicycle()
    >>> x = robot.step([0.0, 0.0, 1.0, 0.0], [0.5, 0.5])   # one 0.1 s arc, no noise
    >>> np.round(Robot.pose_from_state(x), 4)
    array([0.05  , 0.0012, 0.05  ])
    """

    name = "unicycle"
    input_names = ("v", "omega")

    def __init__(
        self,
        *,
        dt: float = 0.1,
        v_max: float = 0.5,
        omega_max: float = 0.5,
        noise_halfwidth: Any = 1e-4,
        noise_center: Any = 0.0,
    ) -> None:
        v_max = _number(v_max, "v_max")
        omega_max = _number(omega_max, "omega_max")
        super().__init__(
            dt=dt,
            input_lo=[0.0, -omega_max],
            input_hi=[v_max, omega_max],
            noise_halfwidth=noise_halfwidth,
            noise_center=noise_center,
        )

    def speed_and_turn_rate(self, U: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``(v, omega) = (U[:, 0], U[:, 1])``, each shape (k,).

        Parameters and returns as in `Robot.speed_and_turn_rate`, with inputs
        ``U[i] = [v, omega]`` (m/s, rad/s): the two columns are the speed and the turn rate.

        Examples
        --------
        >>> import numpy as np
        >>> Unicycle().speed_and_turn_rate(np.array([[0.5, 0.1], [0.0, -0.3]]))
        (array([0.5, 0. ]), array([ 0.1, -0.3]))
        """
        return U[:, 0], U[:, 1]


class KinematicBicycle(Robot):
    """Return a JetRacer-like kinematic bicycle (car-like robot, rear-axle reference).

    Input ``u = [v, delta]``: rear-axle speed (m/s) and front steering angle (rad). The
    reference point is the rear-axle centre, so ``px' = v cos psi, py' = v sin psi,
    psi' = v tan(delta) / L`` with wheelbase ``L``; with ``v`` and ``delta`` held over a
    step the turn rate is constant and the same exact arc as the `Unicycle` applies.

    Parameters
    ----------
    wheelbase : float, default 0.17
        Distance L between the axles (m); the JetRacer's is about 0.15-0.2 m.
    v_max : float, default 0.5
        Largest forward speed (m/s); the smallest is 0.
    steer_max : float, default 0.4
        Largest absolute steering angle (rad), < pi/2.
    dt : float, default 0.1
        As in `Robot` (s).
    noise_halfwidth : float or array_like, shape (4,), default 1e-4
        As in `Robot`.
    noise_center : float or array_like, shape (4,), default 0
        As in `Robot`.

    Examples
    --------
    >>> import numpy as np
    >>> car = KinematicBicycle()
    >>> x = car.step([0.0, 0.0, 1.0, 0.0], [0.5, 0.4])
    >>> float(np.round(Robot.pose_from_state(x)[2], 4))    # 0.1 * 0.5 * tan(0.4) / 0.17
    0.1244
    """

    name = "kinematic_bicycle"
    input_names = ("v", "steering")

    def __init__(
        self,
        *,
        dt: float = 0.1,
        wheelbase: float = 0.17,
        v_max: float = 0.5,
        steer_max: float = 0.4,
        noise_halfwidth: Any = 1e-4,
        noise_center: Any = 0.0,
    ) -> None:
        wheelbase = _number(wheelbase, "wheelbase", positive=True)
        v_max = _number(v_max, "v_max")
        steer_max = _number(steer_max, "steer_max")
        if not steer_max < np.pi / 2:
            raise ValueError(f"steer_max must be in [0, pi/2), got {steer_max}")
        self._wheelbase = float(wheelbase)
        super().__init__(
            dt=dt,
            input_lo=[0.0, -steer_max],
            input_hi=[v_max, steer_max],
            noise_halfwidth=noise_halfwidth,
            noise_center=noise_center,
        )

    @property
    def wheelbase(self) -> float:
        """Return the wheelbase L (m)."""
        return self._wheelbase

    def speed_and_turn_rate(self, U: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``(v, v tan(delta) / L)``, each shape (k,).

        Parameters and returns as in `Robot.speed_and_turn_rate`, with inputs
        ``U[i] = [v, delta]``: rear-axle speed (m/s) and steering angle (rad). ``v`` is the
        speed of the rear-axle centre; the turn rate ``v tan(delta) / L`` (rad/s) is 0 when
        the car stands still, whatever the steering.

        Examples
        --------
        With ``L = 0.2`` m and ``delta = pi/4`` (``tan = 1``) the car turns at
        ``v / L`` rad/s:

        >>> import numpy as np
        >>> car = KinematicBicycle(wheelbase=0.2, steer_max=1.0)
        >>> v, omega = car.speed_and_turn_rate(np.array([[0.5, np.pi / 4], [0.0, 0.3]]))
        >>> v, omega.round(12)
        (array([0.5, 0. ]), array([2.5, 0. ]))
        """
        v = U[:, 0]
        return v, v * np.tan(U[:, 1]) / self._wheelbase

    def __repr__(self) -> str:
        return super().__repr__()[:-1] + f", wheelbase={self._wheelbase})"

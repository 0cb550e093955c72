"""Affine reach models fitted locally in heading windows (gain scheduling, SPEC.md §3.5b).

One global affine fit of a mobile robot (`LipschitzReach`) averages the increments
``v dt (cos psi, sin psi)`` over every heading in the data: with headings all around the
circle the fitted ``dx/dv`` is about zero, the speed no longer steers the tube, and the
residual box swallows the whole motion. `ScheduledReach` fits one `LipschitzReach` per
window of headings ``|psi - psi_b| <= half_width`` (``psi_b`` evenly spaced) on the samples
recorded in that window, and computes a tube with the window nearest the heading of the
initial set. Within a window the model is affine, so everything SPEC.md §3.5 says holds
exactly: the generators of a tube depend on the initial set and the window only, never on
the plan (they are cached), and the plan translates the sets,
``c_{j+1} = offset + M_x c_j + M_u u_j``. That makes a safety-filter step a few
matrix-vector products, at the price of wider tubes than `LiftedReach`, whose generators
follow the plan.

Soundness holds where the window's data cover the tube: a tube that turns out of its
window is reported by ``tube.coverage`` like any other (see `tube_coverage`; the parts
of heading boxes beyond [-1, 1], where no cosine or sine lies, are clipped first), and
`ScheduledReach.reach` then tries the window centred on the tube's mean heading before it
gives up and returns the uncovered tube.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from zonoreach._validation import FloatArray, as_positive_int, readonly
from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.reach import (
    LipschitzForm,
    LipschitzReach,
    ReachTube,
)
from zonoreach.sets import Zonotope

__all__ = ["ScheduledReach"]


def _wrap(angle: Any) -> Any:
    """Return angles wrapped to (-pi, pi]."""
    return -np.remainder(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi) + np.pi


@dataclass(frozen=True, eq=False)
class ScheduledReach:
    """Affine data-driven reach models, one per heading window, behind one `reach`.

    Build it with `ScheduledReach.fit`.

    Attributes
    ----------
    windows : tuple of LipschitzReach or None
        The model of every window (None where the window held too few samples).
    angles : ndarray, shape (B,)
        Window centres ``psi_b`` (rad), evenly spaced on the circle.
    half_width : float
        Window half-width (rad): window b was fitted on the samples with
        ``|psi - psi_b| <= half_width``.
    unit_dims : tuple of int
        The state coordinates ``(cos psi, sin psi)`` the heading is read from.
    counts : ndarray of int, shape (B,)
        Samples per window.

    Examples
    --------
    A unicycle recorded at headings all around the circle: the global affine fit cannot
    tell that speed moves the robot; a window can.

    >>> from zonoreach.sim import Unicycle, collect_data
    >>> robot = Unicycle()
    >>> data = collect_data(robot, 600, rng=0)
    >>> W = Zonotope.box(*robot.noise_box)
    >>> model = ScheduledReach.fit(data, W)
    >>> glob = LipschitzReach.fit(data, W, invariant_dims=(0, 1))
    >>> w = model.windows[model.window_index(robot.state_from_pose(0.0, 0.0, 0.0))]
    >>> round(float(w.model.M_u[0, 0]), 2), round(float(glob.model.M_u[0, 0]), 2)  # dx/dv
    (0.1, 0.0)
    >>> R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.0), [0.01, 0.01, 0.002, 0.002])
    >>> tube = model.reach(R0, [[0.1, 0.0]] + [[0.5, 0.0]] * 5)
    >>> tube.plan_invariant_generators, tube.coverage.covered
    (True, True)
    """

    windows: tuple[LipschitzReach | None, ...]
    angles: FloatArray
    half_width: float
    unit_dims: tuple[int, ...]
    counts: Any

    @classmethod
    def fit(
        cls,
        dataset: Dataset,
        W: Zonotope,
        *,
        n_windows: int = 24,
        half_width: float = np.pi / 6,
        unit_dims: Sequence[int] = (2, 3),
        invariant_dims: Sequence[int] = (0, 1),
        min_samples: int | None = None,
        lipschitz: LipschitzForm = "sound",
        input_halfwidth: Any = 0.01,
        order: float = 20.0,
        reduction: str = "girard",
        L: Any = None,
        delta: float | None = None,
        min_dist: float | None = None,
    ) -> ScheduledReach:
        """Return one `LipschitzReach` per heading window, fitted on that window's samples.

        Parameters
        ----------
        dataset : Dataset
            ``X_minus`` (n, T), ``X_plus`` (n, T), ``U_minus`` (m, T).
        W : Zonotope
            Process-noise zonotope in R^n.
        n_windows : int, default 24
            Number of window centres ``psi_b = 2 pi b / n_windows - pi`` (every 15 degrees).
        half_width : float, default pi / 6
            Window half-width (rad), in ``(0, pi]``. Wider windows hold more samples (a
            smaller covering radius) but average the heading over more of the circle.
        unit_dims : pair of int, default (2, 3)
            State coordinates ``(cos psi, sin psi)`` of the heading.
        invariant_dims : sequence of int, default (0, 1)
            Translation-invariant coordinates (SPEC.md §3b).
        min_samples : int, optional
            Windows with fewer samples get no model; default ``3 * (d + 2)`` with ``d`` the
            regressor dimension.
        lipschitz, input_halfwidth, order, reduction, L, delta, min_dist
            Passed to `LipschitzReach.fit` for every window (``L`` and ``delta``, when
            given, apply to every window).

        Returns
        -------
        ScheduledReach

        Raises
        ------
        TypeError
            If ``dataset`` is not a Dataset.
        ValueError
            Bad ``unit_dims``, ``half_width`` or ``n_windows``, or no window with enough
            samples (and every error `LipschitzReach.fit` raises).

        Examples
        --------
        >>> from zonoreach.sim import Unicycle, collect_data
        >>> robot = Unicycle()
        >>> model = ScheduledReach.fit(collect_data(robot, 600, rng=0),
        ...                            Zonotope.box(*robot.noise_box), n_windows=8)
        >>> len(model.windows), bool(np.all(model.counts > 20))
        (8, True)
        """
        if not isinstance(dataset, Dataset):
            raise TypeError(f"dataset must be a Dataset, got {type(dataset).__name__}")
        n, m = dataset.n_states, dataset.n_inputs
        unit = tuple(int(i) for i in unit_dims)
        if len(unit) != 2 or len(set(unit)) != 2 or any(i < 0 or i >= n for i in unit):
            raise ValueError(f"unit_dims must be two distinct indices in [0, {n}), got {unit}")
        if any(i in {int(j) for j in invariant_dims} for i in unit):
            raise ValueError("unit_dims must not be translation invariant (invariant_dims)")
        B = as_positive_int(n_windows, "n_windows")
        if isinstance(half_width, bool) or not isinstance(
            half_width, (int, float, np.integer, np.floating)
        ):
            raise TypeError(f"half_width must be a number, got {type(half_width).__name__}")
        hw = float(half_width)
        if not 0.0 < hw <= np.pi:
            raise ValueError(f"half_width must lie in (0, pi], got {half_width}")
        d = n - len(set(int(i) for i in invariant_dims)) + m
        need = 3 * (d + 2) if min_samples is None else as_positive_int(min_samples, "min_samples")
        Xm = dataset.X_minus
        psi = np.arctan2(Xm[unit[1]], Xm[unit[0]])
        angles = 2.0 * np.pi * np.arange(B) / B - np.pi
        windows: list[LipschitzReach | None] = []
        counts = np.zeros(B, dtype=int)
        for b, centre in enumerate(angles):  # one independent fit per window
            sel = np.abs(_wrap(psi - centre)) <= hw
            counts[b] = int(sel.sum())
            if counts[b] < need:
                windows.append(None)
                continue
            part = Dataset(dataset.X_minus[:, sel], dataset.X_plus[:, sel], dataset.U_minus[:, sel])
            windows.append(
                LipschitzReach.fit(
                    part,
                    W,
                    invariant_dims=invariant_dims,
                    lipschitz=lipschitz,
                    input_halfwidth=input_halfwidth,
                    order=order,
                    reduction=reduction,
                    L=L,
                    delta=delta,
                    min_dist=min_dist,
                    unit_dims=unit,
                )
            )
        if all(w is None for w in windows):
            raise ValueError(
                f"no heading window holds {need} samples (most: {int(counts.max())}); "
                f"record more data or widen half_width"
            )
        counts.setflags(write=False)
        return cls(
            windows=tuple(windows),
            angles=readonly(angles),
            half_width=hw,
            unit_dims=unit,
            counts=counts,
        )

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return self._any().n_states

    @property
    def n_inputs(self) -> int:
        """Input dimension m."""
        return self._any().n_inputs

    @property
    def input_halfwidth(self) -> FloatArray:
        """Half-widths of the input zonotopes, shape (m,) (the same in every window)."""
        return self._any().input_halfwidth

    @property
    def invariant_dims(self) -> tuple[int, ...]:
        """Translation-invariant state coordinates."""
        return self._any().invariant_dims

    def _any(self) -> LipschitzReach:
        return next(w for w in self.windows if w is not None)

    def heading(self, x: Any) -> float:
        """Return the heading ``atan2(x[sin], x[cos])`` (rad) of a state, shape (n,)."""
        xv = np.asarray(x, dtype=float)
        if xv.shape != (self.n_states,) or not np.all(np.isfinite(xv)):
            raise ValueError(f"x must be a finite vector of length {self.n_states}")
        return float(np.arctan2(xv[self.unit_dims[1]], xv[self.unit_dims[0]]))

    def window_index(self, x: Any) -> int:
        """Return the index of the fitted window whose centre is nearest the heading of ``x``.

        Parameters
        ----------
        x : array_like, shape (n,)
            A state (its heading coordinates are read).

        Returns
        -------
        int
            Index into `windows` (never a window without a model).

        Examples
        --------
        >>> from zonoreach.sim import Unicycle, collect_data
        >>> robot = Unicycle()
        >>> model = ScheduledReach.fit(collect_data(robot, 600, rng=0),
        ...                            Zonotope.box(*robot.noise_box), n_windows=4)
        >>> model.angles.tolist(), model.window_index(robot.state_from_pose(0.0, 0.0, 1.4))
        ([-3.141592653589793, -1.5707963267948966, 0.0, 1.5707963267948966], 3)
        """
        return self._nearest(self.heading(x))

    def _nearest(self, psi: float) -> int:
        dist = np.abs(_wrap(self.angles - psi))
        dist[[w is None for w in self.windows]] = np.inf
        return int(np.argmin(dist))

    def reach(self, R0: Zonotope, plan: Any) -> ReachTube:
        """Return the tube of ``plan`` from ``R0`` by the window nearest ``R0``'s heading.

        If that tube leaves its window's data (``tube.coverage.covered`` is False), the
        window nearest the mean heading of the tube's centres is tried, and the covered
        tube (else the first one) is returned.

        Parameters
        ----------
        R0 : Zonotope
            Initial set in R^n.
        plan : array_like, shape (N, m)
            Nominal inputs.

        Returns
        -------
        ReachTube
            As `LipschitzReach.reach`: plan-invariant generators and the window's affine
            model in ``tube.model``.

        Raises
        ------
        TypeError, ValueError
            As `LipschitzReach.reach`.

        Examples
        --------
        >>> from zonoreach.sim import Unicycle, collect_data
        >>> robot = Unicycle()
        >>> model = ScheduledReach.fit(collect_data(robot, 600, rng=0),
        ...                            Zonotope.box(*robot.noise_box))
        >>> R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.0), [0.01, 0.01, 0.002, 0.002])
        >>> plan = np.array([[0.1, 0.0]] + [[0.5, 0.0]] * 9)
        >>> x, inside = robot.state_from_pose(0.0, 0.0, 0.0), []
        >>> tube = model.reach(R0, plan)
        >>> for k, u in enumerate(plan, start=1):    # the noise-free robot
        ...     x = robot.step(x, u)
        ...     inside.append(bool(tube.sets[k].contains(x)))
        >>> all(inside)
        True
        """
        if not isinstance(R0, Zonotope):
            raise TypeError(f"R0 must be a Zonotope, got {type(R0).__name__}")
        if R0.dim != self.n_states:
            raise ValueError(f"R0 must have dimension {self.n_states}, got {R0.dim}")
        first = self._nearest(self.heading(R0.center))
        tube = self._reach_with(first, R0, plan)
        if tube.coverage.covered:
            return tube
        c, s = tube.centers[:, self.unit_dims[0]], tube.centers[:, self.unit_dims[1]]
        second = self._nearest(float(np.arctan2(s.mean(), c.mean())))
        if second == first:
            return tube
        retry = self._reach_with(second, R0, plan)
        return retry if retry.coverage.covered else tube

    def _reach_with(self, index: int, R0: Zonotope, plan: Any) -> ReachTube:
        model = self.windows[index]
        assert model is not None
        return model.reach(R0, plan)

    def __repr__(self) -> str:
        fitted = sum(w is not None for w in self.windows)
        return (
            f"ScheduledReach(n={self.n_states}, m={self.n_inputs}, windows={fitted}/"
            f"{len(self.windows)}, half_width={self.half_width:.3g})"
        )

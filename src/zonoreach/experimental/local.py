"""Affine reach models fitted locally in heading windows (gain scheduling, SPEC.md §3.5b).

One global affine fit of a mobile robot (`LipschitzReach`) averages the increments
``v dt (cos psi, sin psi)`` over every heading in the data: with headings all around the
circle the fitted ``dx/dv`` is about zero, the speed no longer steers the tube, and the
residual box swallows the whole motion. `ScheduledReach` fits one `LipschitzReach` per
window of headings ``|psi - psi_b| <= window_halfwidth`` (``psi_b`` evenly spaced) on the samples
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

`LocalReach` localises in the other direction: not by fixed windows fitted once, but by
one affine fit per reach step on the samples whose regressors lie near that step's set
``R_j x U_j`` (its box hull grown by the covering radius), with the residual box and
Lipschitz term of those samples and a covering bound of the set by them. Tubes follow
the plan (the selection moves with the sets), so, as for `LiftedReach`, they have
plan-dependent generators and centre-only Jacobians; a step with too few samples near
it, or with samples on one side only, raises a ValueError that names the step and the
count instead of extrapolating.

Experimental
------------
Both models live in `zonoreach.experimental`, outside the public API of
`zonoreach.datadriven`, because behind the fail-closed safety filter they are almost
never usable: an affine fit per heading window (`ScheduledReach`) or per step
(`LocalReach`) leaves a residual box and Lipschitz term whose tubes are rarely covered by
the data (on the black-box family of the tests, 0 to 1 of 20 random tubes per robot;
the filter then falls back to its backup plan), and `ScheduledReach`'s windows of about
50 samples under-estimate the error terms (issue 12); so their windows' fits are not
refused as sparse (they fit with ``sparse_data="allow"``) and do not raise
`zonoreach.datadriven.fitting.SparseDataWarning` one by one. Use
`zonoreach.datadriven.LiftedReach` or `zonoreach.datadriven.LipschitzReach`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    FloatArray,
    as_bool,
    as_float_array,
    as_nonnegative_float,
    as_positive_int,
    as_vector,
    readonly,
)
from zonoreach.datadriven.base import (
    CoverageSpec,
    FitKeywords,
    ReachModelBase,
    _FittedReach,
    state_indices,
    validate_fit,
)
from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.estimates import covering_radius, lipschitz_constants
from zonoreach.datadriven.fitting import (
    MIN_SAMPLES_PER_PARAMETER,
    SparseDataWarning,
    _lipschitz,
    check_heading_normalisation,
)
from zonoreach.datadriven.lifted import MAX_CELLS as _MAX_CELLS
from zonoreach.datadriven.lifted import (
    _normalize_form,
    _normalize_headings,
    local_covering_radius,
)
from zonoreach.datadriven.reach import (
    AffineModel,
    LipschitzReach,
    ReachTube,
    TubeCoverage,
    _unit_dims,
    as_plan,
)
from zonoreach.sets import Zonotope
from zonoreach.sets.reduction import merge_axis_aligned, reduce_generators

if TYPE_CHECKING:
    from typing_extensions import Unpack

__all__ = ["LocalReach", "LocalStep", "ScheduledReach"]

ResidualSamples = Literal["near", "selected"]

#: `LocalReach` keeps at most this many fits (keyed by their sample selection).
_CACHE_SIZE = 256

#: The nearest-sample radius is rounded up by this factor before samples are compared
#: with it (the distances are summed in another order than in the covering bound).
_ROUND_UP = 1.0 + 1e-12


def _wrap(angle: Any) -> Any:
    """Return angles wrapped to (-pi, pi]."""
    return -np.remainder(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi) + np.pi


@dataclass(frozen=True, eq=False)
class ScheduledReach(ReachModelBase):
    """Affine data-driven reach models, one per heading window, behind one `reach`.

    Experimental (`zonoreach.experimental`): its tubes are almost never covered behind
    the fail-closed filter, and windows of about 50 samples under-estimate the error
    terms.

    Build it with `ScheduledReach.fit`.

    Attributes
    ----------
    windows : tuple of LipschitzReach or None
        The model of every window (None where the window held too few samples).
    angles : ndarray, shape (B,)
        Window centres ``psi_b`` (rad), evenly spaced on the circle.
    window_halfwidth : float
        Window half-width (rad): window b was fitted on the samples with
        ``|psi - psi_b| <= window_halfwidth``.
    unit_dims : tuple of int
        The state coordinates ``(cos psi, sin psi)`` the heading is read from.
    counts : ndarray of int, shape (B,)
        Samples per window.

    Examples
    --------
    A unicycle recorded at headings all around the circle: the global affine fit cannot
    tell that speed moves the robot; a window can.

    >>> rng = np.random.default_rng(0)       # a unicycle, dt = 0.1 s, headings all around
    >>> psi, U = rng.uniform(-np.pi, np.pi, 600), rng.uniform([0, -0.5], [0.5, 0.5], (600, 2))
    >>> X = np.stack([np.zeros(600), np.zeros(600), np.cos(psi), np.sin(psi)])
    >>> turn = psi + 0.1 * U[:, 1]
    >>> Xp = np.stack([0.1 * U[:, 0] * X[2], 0.1 * U[:, 0] * X[3], np.cos(turn), np.sin(turn)])
    >>> W = Zonotope.box(np.zeros(4), np.full(4, 1e-4))
    >>> data = Dataset(X, Xp + rng.uniform(-1e-4, 1e-4, Xp.shape), U.T)
    >>> model = ScheduledReach.fit(data, W, invariant_dims=(0, 1))
    >>> glob = LipschitzReach.fit(data, W, invariant_dims=(0, 1))
    >>> w = model.windows[model.window_index([0.0, 0.0, 1.0, 0.0])]   # heading 0
    >>> round(float(w.model.M_u[0, 0]), 2), round(float(glob.model.M_u[0, 0]), 2)  # dx/dv
    (0.1, 0.0)
    >>> R0 = Zonotope.box([0.0, 0.0, 1.0, 0.0], [0.01, 0.01, 0.002, 0.002])
    >>> tube = model.reach(R0, [[0.1, 0.0]] + [[0.5, 0.0]] * 4)
    >>> tube.plan_invariant_generators, tube.coverage.covered
    (True, True)
    """

    windows: tuple[LipschitzReach | None, ...]
    angles: FloatArray
    window_halfwidth: float
    unit_dims: tuple[int, ...]
    counts: Any

    @classmethod
    def fit(
        cls,
        dataset: Dataset,
        W: Zonotope,
        *,
        n_windows: int = 24,
        window_halfwidth: float = np.pi / 6,
        unit_dims: Sequence[int] = (2, 3),
        min_samples: int | None = None,
        L: Any = None,
        delta: float | None = None,
        min_dist: float | None = None,
        **options: Unpack[FitKeywords],
    ) -> ScheduledReach:
        """Return one `LipschitzReach` per heading window, fitted on that window's samples.

        Parameters
        ----------
        dataset, W
            As in `LipschitzReach.fit`.
        n_windows : int, default 24
            Number of window centres ``psi_b = 2 pi b / n_windows - pi`` (every 15 degrees).
        window_halfwidth : float, default pi / 6
            Window half-width (rad), in ``(0, pi]``. Wider windows hold more samples (a
            smaller covering radius) but average the heading over more of the circle.
        unit_dims : pair of int, default (2, 3)
            State coordinates ``(cos psi, sin psi)`` of the heading.
        min_samples : int, optional
            Windows with fewer samples get no model; at least (and by default)
            ``MIN_SAMPLES_PER_PARAMETER * (d + 1)`` with ``d`` the regressor dimension, the
            sample rule of `zonoreach.datadriven.fitting`.
        L, delta, min_dist
            Passed to `LipschitzReach.fit` for every window (``L`` and ``delta``, when
            given, apply to every window).
        **options
            The options every model's ``fit`` shares (`FitKeywords`: ``invariant_dims``,
            ``lipschitz``, ``input_halfwidth``, ``order``, ``reduction``), checked by
            `validate_fit` and passed to `LipschitzReach.fit` for every window; e.g.
            ``invariant_dims=(0, 1)`` for a mobile robot's position (tested against each
            window's data). ``sparse_data`` has no effect: every window fits with
            ``sparse_data="allow"`` (module doc).

        Returns
        -------
        ScheduledReach

        Raises
        ------
        TypeError
            If ``dataset`` is not a Dataset.
        ValueError
            Bad ``unit_dims``, ``window_halfwidth`` or ``n_windows``, or no window with enough
            samples (and every error `LipschitzReach.fit` raises).

        Examples
        --------
        >>> data = unicycle_data  # 600 noisy unicycle steps (src/conftest.py)
        >>> W = Zonotope.box(np.zeros(4), np.full(4, 1e-4))
        >>> model = ScheduledReach.fit(data, W, n_windows=8, invariant_dims=(0, 1))
        >>> len(model.windows), bool(np.all(model.counts > 20))
        (8, True)
        """
        opts = validate_fit(dataset, W, **options)
        n, m = opts.n, opts.m
        unit = tuple(int(i) for i in unit_dims)
        if len(unit) != 2 or len(set(unit)) != 2 or any(i < 0 or i >= n for i in unit):
            raise ValueError(f"unit_dims must be two distinct indices in [0, {n}), got {unit}")
        if any(i in opts.invariant_dims for i in unit):
            raise ValueError("unit_dims must not be translation invariant (invariant_dims)")
        B = as_positive_int(n_windows, "n_windows")
        if isinstance(window_halfwidth, bool) or not isinstance(
            window_halfwidth, (int, float, np.integer, np.floating)
        ):
            raise TypeError(
                f"window_halfwidth must be a number, got {type(window_halfwidth).__name__}"
            )
        hw = float(window_halfwidth)
        if not 0.0 < hw <= np.pi:
            raise ValueError(f"window_halfwidth must lie in (0, pi], got {window_halfwidth}")
        d = len(opts.rest) + m
        # Each window's affine fit has d + 1 coefficients per state (`fit_regression`).
        need = (
            MIN_SAMPLES_PER_PARAMETER * (d + 1)
            if min_samples is None
            else max(
                as_positive_int(min_samples, "min_samples"), MIN_SAMPLES_PER_PARAMETER * (d + 1)
            )
        )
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
            part = Dataset(
                dataset.X_minus[:, sel],
                dataset.X_plus[:, sel],
                dataset.U_minus[:, sel],
                dataset.trajectory_ids[sel],
            )
            with warnings.catch_warnings():
                # A window is sparse by design; the experimental model states it (module
                # doc), so its fits are allowed sparse data and do not warn one by one.
                warnings.simplefilter("ignore", SparseDataWarning)
                windows.append(
                    LipschitzReach.fit(
                        part,
                        W,
                        L=L,
                        delta=delta,
                        min_dist=min_dist,
                        unit_dims=unit,
                        sparse_data="allow",
                        **opts._options(),
                    )
                )
        if all(w is None for w in windows):
            raise ValueError(
                f"no heading window holds {need} samples (most: {int(counts.max())}); "
                f"record more data or widen window_halfwidth"
            )
        counts.setflags(write=False)
        return cls(
            windows=tuple(windows),
            angles=readonly(angles),
            window_halfwidth=hw,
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
        if xv.shape != (self.n_states,):
            raise ValueError(f"x must be a finite vector of length {self.n_states}")
        c, s = float(xv[self.unit_dims[0]]), float(xv[self.unit_dims[1]])
        if not (math.isfinite(c) and math.isfinite(s)):
            raise ValueError(f"x must be a finite vector of length {self.n_states}")
        return math.atan2(s, c)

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
        >>> data = unicycle_data  # 600 noisy unicycle steps (src/conftest.py)
        >>> W = Zonotope.box(np.zeros(4), np.full(4, 1e-4))
        >>> model = ScheduledReach.fit(data, W, n_windows=4, invariant_dims=(0, 1))
        >>> heading_1_4 = [0.0, 0.0, np.cos(1.4), np.sin(1.4)]
        >>> model.angles.tolist(), model.window_index(heading_1_4)
        ([-3.141592653589793, -1.5707963267948966, 0.0, 1.5707963267948966], 3)
        """
        return self._nearest(self.heading(x))

    def _nearest(self, psi: float) -> int:
        # The windows are evenly spaced from -pi: the nearest centre is a rounding away.
        B = len(self.windows)
        b = round((psi + math.pi) * B / (2.0 * math.pi)) % B
        if self.windows[b] is not None:
            return b
        dist = np.abs(_wrap(self.angles - psi))
        dist[[w is None for w in self.windows]] = np.inf
        return int(np.argmin(dist))

    def reach(self, R0: Zonotope, plan: Any) -> ReachTube:
        """Return the tube of ``plan`` from ``R0`` by the window nearest ``R0``'s heading.

        If that tube leaves its window's data (``tube.coverage.covered`` is False), the
        window nearest the mean heading of the tube's centres is tried, and the covered
        tube (else the first one) is returned. Parameters and errors as in
        `ReachModelBase.reach`.

        Returns
        -------
        ReachTube
            As `LipschitzReach.reach`: plan-invariant generators and the window's affine
            model in ``tube.model``.

        Examples
        --------
        >>> data = unicycle_data  # 600 noisy unicycle steps (src/conftest.py)
        >>> W = Zonotope.box(np.zeros(4), np.full(4, 1e-4))
        >>> model = ScheduledReach.fit(data, W, invariant_dims=(0, 1))
        >>> R0 = Zonotope.box([0.0, 0.0, 1.0, 0.0], [0.01, 0.01, 0.002, 0.002])
        >>> plan = np.array([[0.1, 0.2]] + [[0.5, 0.2]] * 4)
        >>> tube = model.reach(R0, plan)
        >>> x, th, inside = np.zeros(2), 0.0, []
        >>> for k, (v, om) in enumerate(plan, start=1):   # the noise-free unicycle
        ...     x, th = x + 0.1 * v * np.array([np.cos(th), np.sin(th)]), th + 0.1 * om
        ...     inside.append(bool(tube.sets[k].contains([x[0], x[1], np.cos(th), np.sin(th)])))
        >>> all(inside), tube.coverage.covered
        (True, True)
        """
        self._check_initial(R0)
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

    def _window_at(self, x: Any) -> LipschitzReach:
        model = self.windows[self._nearest(self.heading(x))]
        assert model is not None
        return model

    def coverage(self, sets: Sequence[Zonotope], plan: Any) -> TubeCoverage:
        """Return the coverage of ``sets`` by the window nearest the heading of ``sets[0]``."""
        return self._window_at(sets[0].center).coverage(sets, plan)

    def center_jacobians(self, centers: Any, plan: Any) -> FloatArray:
        """Return the centre Jacobians of the window nearest the heading of ``centers[0]``."""
        C = np.asarray(centers, dtype=float)
        if C.ndim != 2 or C.shape[0] < 1:
            raise ValueError(f"centers must have shape (N + 1, {self.n_states})")
        return self._window_at(C[0]).center_jacobians(C, plan)

    def __repr__(self) -> str:
        fitted = sum(w is not None for w in self.windows)
        return (
            f"ScheduledReach(n={self.n_states}, m={self.n_inputs}, windows={fitted}/"
            f"{len(self.windows)}, window_halfwidth={self.window_halfwidth:.3g})"
        )


# ---------------------------------------------------------------------- local fits
@dataclass(frozen=True, eq=False)
class LocalStep:
    """The affine model `LocalReach` fitted at one reach step, and its error terms.

    Attributes
    ----------
    step : int
        Index j of the step ``R_j -> R_{j+1}``.
    indices : ndarray of int, shape (k,)
        Columns of the dataset whose regressors lie in the grown query box (the samples
        the fit used).
    query_lo, query_hi : ndarray, shape (d,)
        Box hull of ``R_j x U_j`` in regressor coordinates ``z = [x_rest; u]`` (not grown).
    model : AffineModel
        The local fit ``x_+ ≈ a + M_x x + M_u u`` (invariance folded in; ``x`` with its
        heading normalised when the model has ``unit_dims``), with
        ``offset = a + mid(I)``.
    residual_lo, residual_hi : ndarray, shape (n,)
        Residual box ``I`` (over the samples in ``near``).
    L : ndarray, shape (n,)
        Lipschitz constants (estimated on the selected samples, or user-supplied).
    rho : float
        Bound on the distance from any point of the query box to its nearest selected
        sample (`local_covering_radius`).
    eps : ndarray, shape (n,)
        Half-widths of the Lipschitz box, ``L rho`` (``L rho / 2`` in the paper form).
    near : ndarray of int, shape (k',)
        Columns of the samples the residual box was taken over (those within ``rho``
        of the query box, or all selected ones with ``residual="selected"``).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> X, U = rng.uniform(-1, 1, (1, 300)), rng.uniform(-1, 1, (1, 300))
    >>> data = Dataset(X, X + 0.1 * X * U + rng.uniform(-1e-3, 1e-3, (1, 300)), U)
    >>> model = LocalReach.fit(data, Zonotope.box([0.0], [1e-3]), invariant_dims=(),
    ...                        unit_dims=())
    >>> s = model.local_fits(Zonotope.box([0.5], [0.05]), [[0.4]])[0]
    >>> s.n_samples >= model.min_samples, round(float(s.model.M_u[0, 0]), 2)  # 0.1 x = 0.05
    (True, 0.05)
    """

    step: int
    indices: NDArray[np.intp]
    query_lo: FloatArray
    query_hi: FloatArray
    model: AffineModel
    residual_lo: FloatArray
    residual_hi: FloatArray
    L: FloatArray
    rho: float
    eps: FloatArray
    near: NDArray[np.intp]

    @property
    def n_samples(self) -> int:
        """Number of samples the fit used."""
        return int(self.indices.shape[0])


@dataclass(frozen=True, eq=False)
class _Fit:
    """The part of a `LocalStep` that depends on the selected samples only (cached)."""

    indices: NDArray[np.intp]
    a: FloatArray  # (n,)
    Mz: FloatArray  # (n, d): coefficients of the regressors z
    M_x: FloatArray  # (n, n): S + M_z on the regressor coordinates of the state
    M_u: FloatArray  # (n, m)
    L: FloatArray  # (n,)
    Zs: FloatArray  # (d, k) selected regressors
    E: FloatArray  # (n, k) their residuals


@dataclass(frozen=True, eq=False)
class LocalReach(_FittedReach):
    """Data-driven reach model with an affine fit per step on the samples near the step.

    Experimental (`zonoreach.experimental`): its tubes are almost never covered behind
    the fail-closed filter. It has no `center_jacobians` (its tubes carry their own).

    Build it with `LocalReach.fit`; `reach` computes tubes for any plan, behind the same
    interface as `LipschitzReach` and `zonoreach.datadriven.LiftedReach`.

    One reach step j works as follows. The regressor of a state and input is
    ``z = [x_rest; u]`` (``x_rest``: the state without ``invariant_dims``, modelled as
    increments as in `LipschitzReach`), with the heading ``unit_dims`` normalised to unit
    length, since the system reads only its angle (the data's heading vectors are
    normalised the same way). Over ``R_j x U_j``, ``z`` is enclosed by affine forms
    ``z_0 + G_z xi`` (the normalisation linearised at the centre with exact error bounds,
    as `zonoreach.datadriven.LiftedReach.regressor_form` does), whose box hull is the
    query box ``Q_j = [lo, hi]``. Then

    1. the samples whose regressors lie in ``Q_j`` grown by ``grow`` (default the global
       covering radius ``delta``) in every coordinate are selected; a `ValueError` naming
       the step and the count is raised if fewer than ``min_samples`` are there, or if
       they lie on one side of ``Q_j`` in some coordinate (the fit would extrapolate; for
       the heading the angle is compared);
    2. on them alone: the affine fit ``M_j = (Y - c_w 1^T) H^+``, ``H = [1^T; Z]``, as in
       `LipschitzReach.fit`, its residuals ``e_i = y_i - M_j [1; z_i]`` and the Lipschitz
       constants ``L_j`` of the residual (`lipschitz_constants`);
    3. ``rho_j = local_covering_radius(Z_sel, lo, hi)``, a bound on the distance from any
       point of the *ungrown* ``Q_j`` to its nearest selected sample, ``Z_eps =
       <0, diag(L_j rho_j)>``, and ``Z_L = <I_j> ⊕ (-W)`` with ``I_j`` the box of the
       residuals of the samples within ``rho_j`` of ``Q_j`` (the only ones that can be
       nearest to a point of it; ``residual="selected"`` uses all selected samples);
    4. ``R_{j+1} = S R_j + M_j [1; z(R_j x U_j)] ⊕ W ⊕ Z_L ⊕ Z_eps``, i.e.
       ``M_x R_j ⊕ M_u U_j ⊕ a ⊕ W ⊕ Z_L ⊕ Z_eps`` with the heading normalised, merged
       (`merge_axis_aligned`) and reduced to ``order`` (`reduce_generators`).

    Why the step encloses the true next states: every true state ``x`` of ``R_j`` with an
    input ``u`` of ``U_j`` has its regressor ``z`` in the affine forms, so in ``Q_j``. The
    true map is ``y = S x + M_j [1; z] + r_j(z) + w`` with ``w in W``, where ``r_j`` is the
    residual of the local fit. The selected sample ``z_i`` nearest ``z`` has
    ``||z - z_i|| <= rho_j``, so it lies within ``rho_j`` of ``Q_j`` and
    ``r_j(z_i) = e_i - w_i in I_j ⊕ (-W)``; the segment from ``z`` to ``z_i`` lies in the
    grown box, where ``L_j`` bounds the slope of ``r_j``, so
    ``|r_j(z) - r_j(z_i)| <= L_j rho_j``. Summing gives ``y in R_{j+1}``. The covering
    bound holds given the samples; ``L_j`` and the residuals are *estimates* from
    finitely many noisy samples (SPEC.md §3.6), so soundness is an empirical claim,
    checked by Monte-Carlo audits in the tests. Two choices keep the estimates honest
    there: ``L_j`` keeps close sample pairs (``lipschitz_noise=False``: the noise rule of
    `lipschitz_constants` can drop exactly the pairs that carry the local slope and
    under-estimate it several times), and a query the selected samples do not surround is
    refused (a residual grows fastest outside the samples it was fitted on).

    Tubes depend on the plan beyond a translation (the selection follows the sets):
    `ReachTube` has ``plan_invariant_generators=False``, ``model=None``, and Jacobians of
    the centre-only chain rule ``J[k, h] = A_{k-1} ... A_{h+1} B_h``, where ``A_j`` and
    ``B_j`` are the derivatives of step j's centre map ``c_+ = S c + M_j [1; z(c, u)] +
    mid(I_j)`` (``M_x``, ``M_u``, with the heading normalisation's derivative), exact
    where the selections do not change (SPEC.md §3.5b). The coverage is that of the other
    models: the tube's regressor boxes against the box hull of all samples, tolerance
    ``delta``.

    Attributes
    ----------
    samples : ndarray, shape (d, T)
        Regressors ``z_i`` of the data (heading normalised).
    targets : ndarray, shape (n, T)
        Next states (increments on ``invariant_dims``).
    W : Zonotope
        Process-noise set.
    delta : float
        Global covering radius of the samples (coverage tolerance, default ``grow``).
    grow : ndarray, shape (d,)
        Growth of every step's query box before the samples are selected.
    side_tol : ndarray, shape (d,)
        How far the query box may reach beyond the selected samples on one side.
    min_samples : int
        Fewest selected samples a step accepts.
    L_user : ndarray, shape (n,), or None
        User-supplied Lipschitz bounds used at every step (None: estimated per step).
    min_dist : float or None
        Passed to `lipschitz_constants`.
    max_cells : int
        Cell budget of `local_covering_radius`.
    input_halfwidth : ndarray, shape (m,)
    order : float
    reduction : str
    invariant_dims : tuple of int
    unit_dims : tuple of int
        The ``(cos psi, sin psi)`` coordinates (empty: none).
    lipschitz : {"sound", "paper"}
    residual : {"near", "selected"}
        Which selected samples the residual box ``I_j`` is taken over.
    lipschitz_noise : bool
        Whether `lipschitz_constants` applies its noise rule.
    regressor_lo, regressor_hi : ndarray, shape (d,)
        Box hull of all samples (for `tube_coverage`).

    Examples
    --------
    The bilinear system ``x_+ = x + 0.1 x u`` is affine near every point, so local fits
    follow it where one global affine fit cannot:

    >>> rng = np.random.default_rng(0)
    >>> X, U = rng.uniform(-1, 1, (1, 300)), rng.uniform(-1, 1, (1, 300))
    >>> data = Dataset(X, X + 0.1 * X * U + rng.uniform(-1e-3, 1e-3, (1, 300)), U)
    >>> W = Zonotope.box([0.0], [1e-3])
    >>> model = LocalReach.fit(data, W, invariant_dims=(), unit_dims=(), grow=0.3)
    >>> glob = LipschitzReach.fit(data, W)
    >>> R0, plan = Zonotope.box([0.5], [0.02]), np.full((5, 1), 0.6)
    >>> local, affine = model.reach(R0, plan), glob.reach(R0, plan)
    >>> x, inside = 0.5, []
    >>> for k, u in enumerate(plan[:, 0], start=1):  # the true, noise-free system
    ...     x = x + 0.1 * x * u
    ...     inside.append(bool(local.sets[k].contains([x])))
    >>> inside, bool(local.sets[5].interval().radius[0] < affine.sets[5].interval().radius[0])
    ([True, True, True, True, True], True)
    """

    samples: FloatArray
    targets: FloatArray
    W: Zonotope
    delta: float
    grow: FloatArray
    side_tol: FloatArray
    min_samples: int
    L_user: FloatArray | None
    min_dist: float | None
    max_cells: int
    unit_dims: tuple[int, ...]
    residual: str
    lipschitz_noise: bool
    regressor_lo: FloatArray
    regressor_hi: FloatArray
    # Fits by selection are cached (`_memo`): a filter re-plans near the same plan.
    _prep: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n, T = self.targets.shape
        rest = list(self.regressor_dims)
        S = np.zeros((n, n))
        S[list(self.invariant_dims), list(self.invariant_dims)] = 1.0
        hw = np.asarray(self.input_halfwidth, dtype=float)
        prep = _Prepared(
            rest=rest,
            S=S,
            Zt=np.ascontiguousarray(self.samples.T),
            Ht=np.concatenate([np.ones((T, 1)), self.samples.T], axis=1),
            Ycw=np.ascontiguousarray((self.targets - self.W.center[:, None]).T),
            Gu=np.diag(hw)[:, hw > 0],
            GW2=2.0 * self.W.generators,  # W ⊕ (-W): <0, [G, -G]> = <0, 2 G>
            noise=np.abs(self.W.generators).sum(axis=1),
            unit=[rest.index(i) for i in self.unit_dims],
        )
        object.__setattr__(self, "_prep", prep)

    # ------------------------------------------------------------------ properties
    @property
    def n_states(self) -> int:
        """State dimension n."""
        return int(self.targets.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return int(self.samples.shape[1])

    @property
    def _names(self) -> tuple[str, ...]:
        rest = self.regressor_dims
        return tuple(f"x{i}" for i in rest) + tuple(f"u{i}" for i in range(self.n_inputs))

    # ------------------------------------------------------------------ fitting
    @classmethod
    def fit(
        cls,
        dataset: Dataset,
        W: Zonotope,
        *,
        unit_dims: Sequence[int] = (),
        min_samples: int | None = None,
        grow: Any = None,
        side_tol: Any = None,
        residual: ResidualSamples = "near",
        L: Any = None,
        delta: float | None = None,
        min_dist: float | None = None,
        lipschitz_noise: bool = False,
        max_cells: int = _MAX_CELLS,
        **options: Unpack[FitKeywords],
    ) -> LocalReach:
        """Return the local reach model of ``dataset`` with noise set ``W``.

        Fitting stores the regressors ``Z = [X_minus[rest]; U_minus]`` (heading
        normalised) and the targets ``Y`` (next states, increments on
        ``invariant_dims``), and estimates the global covering radius; the affine fits
        happen per step in `reach`, on the samples near that step.

        Parameters
        ----------
        dataset, W
            As in `LipschitzReach.fit`.
        unit_dims : pair of int or (), default ()
            State coordinates ``(cos psi, sin psi)`` of a heading that the system reads
            only through its angle: normalised in the data and in every step (the data's
            vectors must have norms in [0.9, 1.1], and must not show the successors'
            norm following the predecessors',
            `zonoreach.datadriven.fitting.check_heading_normalisation`); the coverage
            clips their boxes to [-1, 1].
        min_samples : int, optional
            Fewest samples a step's fit accepts, ``>= d + 2``; default ``3 (d + 2)`` with
            ``d`` the regressor dimension.
        grow : float or array_like, shape (d,), optional
            Growth (regressor units, >= 0) of every step's query box before the samples
            are selected; default the global covering radius ``delta``.
        side_tol : float or array_like, shape (d,), optional
            How far (regressor units, >= 0; radians for the heading) the query box may
            reach beyond the selected samples on one side before the step is refused as
            an extrapolation; default 0. The part of the box beyond the box hull of all
            samples is not checked (the tube's coverage reports it). A tolerance of
            0.1 ``delta`` let a tube miss rollouts in the tests.
        residual : {"near", "selected"}, default "near"
            Residual box over the selected samples within ``rho`` of the query box (the
            only ones that can be nearest to a point of it), or over all selected ones.
        L : array_like, shape (n,), optional
            User-supplied Lipschitz bounds for every step (replacing the estimates).
        delta : float, optional
            User-supplied global covering radius (replacing the estimate).
        min_dist : float, optional
            Passed to `lipschitz_constants`.
        lipschitz_noise : bool, default False
            Apply the noise rule of `lipschitz_constants` (exclude pairs closer than the
            noise can resolve, with W's half-widths). Off by default: on a few local
            samples it can drop the close pairs that carry the slope (tests found
            under-estimates by 6x and tubes that missed rollouts).
        max_cells : int, default 64
            Cell budget of `local_covering_radius`.
        **options
            The options every model's ``fit`` shares (`FitKeywords`), checked by
            `validate_fit`: ``invariant_dims`` (default ``()``), the translation-invariant
            state coordinates (SPEC.md §3b), left out of the regressors and modelled as
            increments; ``lipschitz`` (default ``"sound"``): ``eps = L rho`` with ``L`` of
            the local residual, or with ``"paper"`` ``eps = L rho / 2`` with ``L`` of
            ``f`` (not an upper bound in general); ``input_halfwidth``, ``order`` and
            ``reduction`` as in `LipschitzReach.fit`; ``sparse_data`` has no effect (each
            step's fit has its own sample rule, ``min_samples``).

        Returns
        -------
        LocalReach

        Raises
        ------
        TypeError
            ``dataset`` not a Dataset, ``W`` not a Zonotope, or an option of the wrong type.
        ValueError
            Dimension mismatches, too few samples, or bad options (the message names the
            argument).

        Examples
        --------
        >>> rng = np.random.default_rng(0)
        >>> X, U = rng.uniform(-1, 1, (2, 200)), rng.uniform(-1, 1, (1, 200))
        >>> A, B = np.array([[1.0, 0.1], [0.0, 0.9]]), np.array([[0.0], [0.1]])
        >>> data = Dataset(X, A @ X + B @ U + rng.uniform(-1e-3, 1e-3, (2, 200)), U)
        >>> model = LocalReach.fit(data, Zonotope.box([0.0, 0.0], [1e-3, 1e-3]),
        ...                        invariant_dims=(), unit_dims=())
        >>> model.n_states, model.n_inputs, model.min_samples, bool(model.grow[0] == model.delta)
        (2, 1, 15, True)
        >>> step = model.local_fits(Zonotope.box([0.2, -0.1], [0.05, 0.05]), [[0.3]])[0]
        >>> bool(np.allclose(step.model.M_x, A, atol=0.01)), step.n_samples >= 15
        (True, True)
        """
        opts = validate_fit(dataset, W, **options)
        n, m, T = opts.n, opts.m, opts.T
        if residual not in ("near", "selected"):
            raise ValueError(f"residual must be 'near' or 'selected', got {residual!r}")
        as_bool(lipschitz_noise, "lipschitz_noise")
        cells = as_positive_int(max_cells, "max_cells")
        inv = opts.invariant_dims
        rest = list(opts.rest)
        unit = _unit_dims(state_indices(unit_dims, "unit_dims", n, keep_order=True), rest, inv)
        check_heading_normalisation(dataset.X_minus, dataset.X_plus, unit, W)
        d = len(rest) + m
        need = 3 * (d + 2) if min_samples is None else as_positive_int(min_samples, "min_samples")
        if need < d + 2:
            raise ValueError(
                f"min_samples must be >= {d + 2} (an affine fit in {d} regressors with a "
                f"residual), got {need}"
            )
        if T < need:
            raise ValueError(
                f"dataset has {T} samples; every step needs at least min_samples = {need}"
            )
        Z, Y = opts._split(dataset)  # regressors (d, T), increments on invariant coordinates
        _normalize_headings(Z, rest, unit)  # the system reads the heading's angle only
        delta_v = (
            float(covering_radius(Z)) if delta is None else as_nonnegative_float(delta, "delta")
        )
        if grow is None:
            grow_v = np.full(d, delta_v)
        else:
            grow_v = _per_coordinate(grow, "grow", d)
        if side_tol is None:
            tol_v = np.zeros(d)
        else:
            tol_v = _per_coordinate(side_tol, "side_tol", d)
        L_v = None
        if L is not None:
            L_v = as_vector(L, "L", n)
            if np.any(L_v < 0):
                raise ValueError("L must be >= 0")
            L_v = readonly(L_v)
        md = None if min_dist is None else as_nonnegative_float(min_dist, "min_dist")
        return cls(
            samples=readonly(Z),
            targets=readonly(Y),
            W=W,
            delta=delta_v,
            grow=readonly(grow_v),
            side_tol=readonly(tol_v),
            min_samples=need,
            L_user=L_v,
            min_dist=md,
            max_cells=cells,
            unit_dims=unit,
            residual=residual,
            lipschitz_noise=bool(lipschitz_noise),
            regressor_lo=readonly(Z.min(axis=1)),
            regressor_hi=readonly(Z.max(axis=1)),
            **opts._options(),
        )

    # ------------------------------------------------------------------ one step
    def _fit_selection(self, sel: NDArray[np.bool_]) -> _Fit:
        """Return the affine fit, residuals and Lipschitz constants of the selected samples."""
        return self._memo(("fit", sel.tobytes()), lambda: self._fit_now(sel), _CACHE_SIZE)

    def _fit_now(self, sel: NDArray[np.bool_]) -> _Fit:
        p = self._prep
        idx = np.flatnonzero(sel)
        H = p.Ht[idx]  # (k, d + 1)
        Ycw = p.Ycw[idx]  # (k, n), targets minus the noise centre
        Mt = np.linalg.pinv(H) @ Ycw  # (d + 1, n): M^T of M = (Y - c_w 1^T) H^+
        # e_i = y_i - M [1; z_i] = (y_i - c_w - M [1; z_i]) + c_w
        E = np.ascontiguousarray((Ycw - H @ Mt + self.W.center).T)  # (n, k)
        Zs = np.ascontiguousarray(self.samples[:, idx])
        if self.L_user is not None:
            L = np.asarray(self.L_user)
        else:
            values = E if self.lipschitz == "sound" else self.targets[:, idx]
            noise = p.noise if self.lipschitz_noise else None
            L = _local_lipschitz(Zs, values, self.min_dist, noise)
        r = len(p.rest)
        Mz = np.ascontiguousarray(Mt[1:].T)  # (n, d)
        M_x = p.S.copy()
        M_x[:, p.rest] += Mz[:, :r]
        fit = _Fit(
            indices=_readonly_index(idx),
            a=readonly(Mt[0]),
            Mz=readonly(Mz),
            M_x=readonly(M_x),
            M_u=readonly(Mz[:, r:]),
            L=readonly(L),
            Zs=readonly(Zs),
            E=readonly(E),
        )
        return fit

    def _regressor_form(
        self, c: FloatArray, G: FloatArray, u: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Return ``(z_0, G_z)``: ``z(x, u) = z_0 + G_z [xi_x; xi_u; eta]`` on ``R x U``.

        ``z`` is the regressor the system reads: ``[x_rest; u]`` with the ``unit_dims``
        normalised (enclosed by `_normalize_form`: its linearisation at the centre plus
        ``eta``, or the box of the arc).
        """
        p = self._prep
        r, g, mu, nu = len(p.rest), G.shape[1], p.Gu.shape[1], len(p.unit)
        Gz = np.zeros((r + self.n_inputs, g + mu + nu))
        Gz[:r, :g] = G[p.rest]
        Gz[r:, g : g + mu] = p.Gu
        z0 = np.concatenate([c[p.rest], u])
        if nu:
            k = p.unit
            hc, Gc, En = _normalize_form(z0[k], Gz[k, :g])
            z0[k] = hc
            Gz[np.ix_(k, range(g))] = Gc
            Gz[np.ix_(k, range(g + mu, g + mu + nu))] = En
        return z0, Gz

    def _run(
        self, R0: Zonotope, plan: Any, keep_steps: bool
    ) -> tuple[ReachTube, tuple[LocalStep, ...]]:
        self._check_initial(R0)
        P = as_plan(as_float_array(plan, "plan"), self.n_inputs)
        if self.unit_dims:
            norms = np.hypot(*R0.center[list(self.unit_dims)])
            if norms == 0.0:
                raise ValueError("R0 must have a heading: its centre is 0 on unit_dims")
        p = self._prep
        N, n, m = P.shape[0], self.n_states, self.n_inputs
        C = np.empty((N + 1, n))
        radii = np.empty((N + 1, n))
        A = np.empty((N, n, n))
        B = np.empty((N, n, m))
        sets = [R0]
        steps: list[LocalStep] = []
        c, G = R0.center, R0.generators
        C[0], radii[0] = c, np.abs(G).sum(axis=1)
        factor = 1.0 if self.lipschitz == "sound" else 0.5
        for j in range(N):  # a recursion: each set needs the previous one
            g = G.shape[1]
            z0, Gz = self._regressor_form(c, G, P[j])
            s_z = np.abs(Gz).sum(axis=1)
            lo, hi = z0 - s_z, z0 + s_z  # every true regressor of R_j x U_j lies in here
            sel = self._select(j, lo, hi)
            fit = self._fit_selection(sel)
            self._check_sides(j, lo, hi, fit.Zs)
            rho = local_covering_radius(fit.Zs, lo, hi, max_cells=self.max_cells)
            eps = factor * fit.L * rho
            # Only samples within rho of the box can be nearest to one of its points.
            gap = np.maximum(np.maximum(lo[:, None] - fit.Zs, fit.Zs - hi[:, None]), 0.0)
            near = np.einsum("ij,ij->j", gap, gap) <= (rho * _ROUND_UP) ** 2
            if self.residual == "selected" or not near.any():  # (never empty in exact
                near[:] = True  # arithmetic: rho bounds the nearest sample of a cell centre)
            I_lo, I_hi = fit.E[:, near].min(axis=1), fit.E[:, near].max(axis=1)
            box = 0.5 * (I_hi - I_lo) + eps
            offset = fit.a + 0.5 * (I_lo + I_hi)
            lin = fit.Mz @ Gz
            lin[:, :g] += p.S @ G
            Gn = np.concatenate([lin, p.GW2, np.diag(box)], axis=1)
            G = reduce_generators(merge_axis_aligned(Gn), self.reduction, self.order)
            c = p.S @ c + fit.Mz @ z0 + offset
            sets.append(Zonotope(c, G))  # validates: a non-finite step fails here
            C[j + 1], radii[j + 1] = c, np.abs(G).sum(axis=1)
            A[j], B[j] = self._center_derivatives(C[j], fit)
            if keep_steps:
                steps.append(
                    LocalStep(
                        step=j,
                        indices=fit.indices,
                        query_lo=readonly(lo),
                        query_hi=readonly(hi),
                        model=AffineModel(
                            a=fit.a, M_x=fit.M_x, M_u=fit.M_u, offset=readonly(offset)
                        ),
                        residual_lo=readonly(I_lo),
                        residual_hi=readonly(I_hi),
                        L=fit.L,
                        rho=float(rho),
                        eps=readonly(eps),
                        near=_readonly_index(fit.indices[near]),
                    )
                )
        J = np.zeros((N + 1, N, n, m))
        for j in range(N):  # the chain rule: each row of J needs the previous one
            np.matmul(A[j], J[j, :j], out=J[j + 1, :j])
            J[j + 1, j] = B[j]
        coverage = self._coverage_of(C, radii, P)
        tube = ReachTube(
            sets=tuple(sets),
            plan=readonly(P),
            centers=readonly(C),
            jacobians=readonly(J),
            model=None,
            coverage=coverage,
            plan_invariant_generators=False,
        )
        return tube, tuple(steps)

    def _select(self, j: int, lo: FloatArray, hi: FloatArray) -> NDArray[np.bool_]:
        """Return the samples in ``[lo - grow, hi + grow]`` (a ValueError if too few)."""
        p = self._prep
        sel = np.logical_and(p.Zt >= lo - self.grow, p.Zt <= hi + self.grow).all(axis=1)
        count = int(np.count_nonzero(sel))
        if count < self.min_samples:
            raise ValueError(
                f"step {j}: only {count} samples lie in the regressor box of R_{j} x U_{j} "
                f"grown by {_fmt(self.grow)} (min_samples = {self.min_samples}); record more "
                f"data near this plan and heading, or pass a larger grow"
            )
        return sel

    def _check_sides(self, j: int, lo: FloatArray, hi: FloatArray, Zs: FloatArray) -> None:
        """Raise ValueError when the selected samples lie on one side of the query box.

        Per regressor coordinate the samples must reach down to ``lo`` and up to ``hi``.
        The heading is compared by its angle (relative to the box centre's): the
        normalised samples lie on the circle, and near its extreme cosine or sine no
        sample lies beyond the box hull of an arc there.
        """
        p = self._prep
        tol = self.side_tol
        # Beyond the box hull of all samples the coverage reports the tube (as for every
        # model); the check is about holes inside the data.
        lo_in = np.minimum(np.maximum(lo, self.regressor_lo), hi)
        hi_in = np.maximum(np.minimum(hi, self.regressor_hi), lo_in)
        ok = (Zs.min(axis=1) <= lo_in + tol) & (Zs.max(axis=1) >= hi_in - tol)
        bad = [i for i in range(lo.shape[0]) if not ok[i] and i not in p.unit]
        if p.unit:
            k0, k1 = p.unit
            base = np.arctan2(0.5 * (lo[k1] + hi[k1]), 0.5 * (lo[k0] + hi[k0]))
            cx = np.array([lo[k0], hi[k0], lo[k0], hi[k0]])
            cy = np.array([lo[k1], lo[k1], hi[k1], hi[k1]])
            qa = _wrap(np.arctan2(cy, cx) - base)
            sa = _wrap(np.arctan2(Zs[k1], Zs[k0]) - base)
            ta = float(min(tol[k0], tol[k1]))  # on the unit circle: radians
            if not (sa.min() <= qa.min() + ta and sa.max() >= qa.max() - ta):
                bad.append(k0)
        if bad:
            names = [self._names[i] if i not in p.unit else "heading" for i in sorted(bad)]
            raise ValueError(
                f"step {j}: the {Zs.shape[1]} samples near R_{j} x U_{j} lie on one side of "
                f"it in {', '.join(names)} (the fit would extrapolate); record more data "
                f"around this plan and heading"
            )

    def _center_derivatives(self, c: FloatArray, fit: _Fit) -> tuple[FloatArray, FloatArray]:
        """Return ``A_j = dc_{j+1}/dc_j`` and ``B_j = dc_{j+1}/du_j`` of the centre map.

        The centre map is ``c_+ = S c + a + M_z z(c, u) + mid(I)`` with the selection held
        fixed; ``z`` normalises the heading, whose derivative is ``(I - h h^T) / ||c_h||``.
        """
        p = self._prep
        r = len(p.rest)
        Dx = fit.Mz[:, :r].copy()
        if p.unit:
            ch = c[list(self.unit_dims)]
            norm = float(np.hypot(*ch))
            h = ch / norm
            Dx[:, p.unit] = Dx[:, p.unit] @ ((np.eye(2) - np.outer(h, h)) / norm)
        Aj = p.S.copy()
        Aj[:, p.rest] += Dx
        return Aj, np.asarray(fit.M_u)

    # ------------------------------------------------------------------ reach
    def reach(self, R0: Zonotope, plan: Any) -> ReachTube:
        """Return the reach tube of ``plan`` from ``R0``, with a local fit at every step.

        Parameters as in `ReachModelBase.reach`.

        Returns
        -------
        ReachTube
            ``N + 1`` sets (reduced to ``order``), ``plan_invariant_generators=False``,
            ``model=None``, ``jacobians[k, h] = A_{k-1} ... A_{h+1} B_h`` (the local
            ``M_x``, ``M_u`` of each step) and the coverage against the box hull of all
            samples (tolerance ``delta``).

        Raises
        ------
        TypeError, ValueError
            As `ReachModelBase.reach`; also a ValueError for a step with fewer than
            ``min_samples`` samples near it (the message names the step and the count).

        Examples
        --------
        >>> model = local_model  # LocalReach of x+ = x + 0.1 x u (src/conftest.py)
        >>> tube = model.reach(Zonotope.box([0.5], [0.02]), np.full((3, 1), 0.8))
        >>> tube.plan_invariant_generators, tube.model is None, tube.coverage.covered
        (False, True, True)
        >>> model.reach(Zonotope.box([0.5], [0.02]), np.full((3, 1), 5.0))  # no data there
        Traceback (most recent call last):
        ...
        ValueError: step 0: only 0 samples lie in the regressor box of R_0 x U_0 grown by ...
        """
        return self._run(R0, plan, keep_steps=False)[0]

    def local_fits(self, R0: Zonotope, plan: Any) -> tuple[LocalStep, ...]:
        """Return the local fit of every step of ``reach(R0, plan)`` (for diagnostics).

        ``R0`` and ``plan`` as in `reach`.

        Returns
        -------
        tuple of LocalStep
            ``N`` steps: the selected samples, the query box, the affine model and the
            error terms of each.

        Raises
        ------
        TypeError, ValueError
            As `reach`.

        Examples
        --------
        >>> model = local_model  # LocalReach of x+ = x + 0.1 x u (src/conftest.py)
        >>> fits = model.local_fits(Zonotope.box([0.5], [0.02]), np.full((3, 1), 0.8))
        >>> [s.step for s in fits], bool(np.all(fits[0].query_lo <= [0.48, 0.79]))
        ([0, 1, 2], True)
        """
        return self._run(R0, plan, keep_steps=True)[1]

    def _coverage_spec(self) -> CoverageSpec:
        # Every step's fit bounds its own covering radius (`reach` refuses steps without
        # samples around them), so coverage reports the box hull only: covered while every
        # regressor box stays within ``delta`` of the samples' box hull (headings clipped).
        return CoverageSpec(
            regressor_dims=self.regressor_dims,
            input_halfwidth=self.input_halfwidth,
            regressor_lo=self.regressor_lo,
            regressor_hi=self.regressor_hi,
            tolerance=self.delta,
            clip_dims=self.unit_dims,
            input_gap=np.zeros(self.n_inputs),
            samples=None,
        )

    def __repr__(self) -> str:
        return (
            f"LocalReach(n={self.n_states}, m={self.n_inputs}, samples={self.n_samples}, "
            f"min_samples={self.min_samples}, grow={_fmt(self.grow)}, "
            f"lipschitz={self.lipschitz!r}, order={self.order:g}, "
            f"invariant_dims={self.invariant_dims}, unit_dims={self.unit_dims})"
        )


@dataclass(frozen=True, eq=False)
class _Prepared:
    """Step-independent arrays of `LocalReach.reach`, built once per model."""

    rest: list[int]
    S: FloatArray  # identity on the invariant coordinates
    Zt: FloatArray  # (T, d) regressors, rows are samples (for the box test)
    Ht: FloatArray  # (T, d + 1) rows [1, z_i]
    Ycw: FloatArray  # (T, n) targets minus the noise centre
    Gu: FloatArray  # diag(input_halfwidth), zero columns dropped
    GW2: FloatArray  # generators of W ⊕ (-W)
    unit: list[int]  # positions of unit_dims among the regressors
    noise: FloatArray  # (n,) half-widths of W's box hull


def _local_lipschitz(
    Z: FloatArray, values: FloatArray, min_dist: float | None, noise: FloatArray | None
) -> FloatArray:
    """Return `lipschitz_constants` of ``values`` (with its noise rule if ``noise`` is given).

    Without ``noise`` the default ``min_dist`` rule of `lipschitz_constants` applies (0.1
    of the median nearest-neighbour distance), which lets noise inflate the estimate:
    conservative. With ``noise``, a local fit exact up to rounding makes the noise rule's
    pilot estimate tiny and can leave no pair far enough apart; the samples then show no
    noise to guard against, and the estimate without the rule is used (as
    `zonoreach.datadriven.lifted` does).
    """
    if noise is None:
        return np.asarray(lipschitz_constants(Z, values, min_dist=min_dist).L, dtype=float)
    return _lipschitz(Z, values, min_dist, noise)


def _per_coordinate(value: Any, name: str, d: int) -> FloatArray:
    """Return a scalar or a length-``d`` vector as a finite, nonnegative (d,) array."""
    v = as_vector(value, name)
    if v.shape[0] not in (1, d):
        raise ValueError(f"{name} must be a number or have length {d}, got {v.shape[0]}")
    if np.any(v < 0):
        raise ValueError(f"{name} must be >= 0")
    return np.broadcast_to(v, (d,)).copy()


def _readonly_index(idx: NDArray[np.intp]) -> NDArray[np.intp]:
    out = np.array(idx, dtype=np.intp)
    out.setflags(write=False)
    return out


def _fmt(v: FloatArray) -> str:
    """Return a vector that is constant as one number, else as a list (for messages)."""
    if v.size and np.all(v == v[0]):
        return f"{float(v[0]):.3g}"
    return "[" + ", ".join(f"{float(x):.3g}" for x in v) + "]"

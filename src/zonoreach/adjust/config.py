"""The settings of a `zonoreach.adjust.SafetyFilter`, validated once, frozen and grouped.

`FilterConfig.build` takes the 18 keyword arguments of `SafetyFilter` and returns four
groups: the input boxes (`InputBoxes`), the initial set (``x0_halfwidth``), the exact check
(`CheckSettings`) and the adjustment (`AdjustSettings`). Every array is a read-only copy,
so a caller's later change to its arrays never changes the filter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    FloatArray,
    as_bool,
    as_nonnegative_float,
    as_positive_int,
    as_vector,
    readonly,
)
from zonoreach.datadriven.reach import ReachModel

__all__ = ["AdjustSettings", "CheckSettings", "FilterConfig", "InputBoxes"]


@dataclass(frozen=True, eq=False)
class InputBoxes:
    """The per-step input boxes of every candidate plan and its braking tail.

    Attributes
    ----------
    lo, hi : ndarray, shape (m,)
        Input box of every step.
    first_lo, first_hi : ndarray, shape (m,)
        Box of the first step (inside ``lo .. hi``).
    brake : ndarray, shape (m,)
        The braking input (inside ``lo .. hi``).
    n_brake : int
        Braking inputs appended to every plan.
    """

    lo: FloatArray
    hi: FloatArray
    first_lo: FloatArray
    first_hi: FloatArray
    brake: FloatArray
    n_brake: int
    _cache: dict[int, tuple[FloatArray, FloatArray]] = field(
        default_factory=dict, repr=False, compare=False
    )

    @property
    def scale(self) -> FloatArray:
        """Input ranges ``hi - lo`` (m,): the scale of `zonoreach.adjust.plan_distance`."""
        return np.asarray(self.hi - self.lo)

    def bounds(self, N: int) -> tuple[FloatArray, FloatArray]:
        """Return the read-only boxes (N + n_brake, m) of an N-step plan and its tail."""
        hit = self._cache.get(N)
        if hit is not None:
            return hit
        lo = np.tile(self.lo, (N + self.n_brake, 1))
        hi = np.tile(self.hi, (N + self.n_brake, 1))
        lo[0], hi[0] = self.first_lo, self.first_hi
        lo[N:], hi[N:] = self.brake, self.brake
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[N] = (readonly(lo), readonly(hi))
        return self._cache[N]


@dataclass(frozen=True)
class CheckSettings:
    """What the exact check looks at.

    Attributes
    ----------
    dims : tuple of int
        Position-plane coordinates of the state.
    strict_coverage : bool
        A tube that leaves the data's coverage is unverified (fail-closed).
    lookahead : int or None
        Check only the first ``lookahead`` sets of each tube (None: all).
    backend : str or None
        LP backend for constrained obstacles.
    """

    dims: tuple[int, int]
    strict_coverage: bool
    lookahead: int | None
    backend: str | None
    _steps: dict[int, NDArray[np.intp]] = field(
        default_factory=dict, repr=False, compare=False, hash=False
    )

    def checked_steps(self, K: int) -> NDArray[np.intp]:
        """Return the indices (int) of the checked sets of a tube of ``K + 1`` sets
        (read-only, the same array for every tube of that length)."""
        hit = self._steps.get(K)
        if hit is None:
            last = K if self.lookahead is None else min(self.lookahead, K)
            hit = np.arange(1, last + 1, dtype=np.intp)
            hit.setflags(write=False)
            if len(self._steps) > 64:
                self._steps.clear()
            self._steps[K] = hit
        return hit


@dataclass(frozen=True, eq=False)
class AdjustSettings:
    """The adjustment's budgets and search.

    Attributes
    ----------
    margin : float
        ``kappa``: the adjustment targets ``v* > 1 + margin``.
    max_iter : int
        Iteration budget per step.
    time_budget : float
        Wall-time budget (s) of one step's adjustment.
    max_relinearizations : int
        Re-linearisations (or trust regions) for plan-dependent generators.
    restarts : tuple of float
        Blends towards the braking plan that the gradient restarts from.
    trust_region : ndarray of shape (m,) or None
        Half-widths of the plan boxes (`zonoreach.datadriven.PlanBoxTube`); None: none.
    prefixes : bool
        Try prefixes of the plan when the backup would stop the robot.
    """

    margin: float
    max_iter: int
    time_budget: float
    max_relinearizations: int
    restarts: tuple[float, ...]
    trust_region: FloatArray | None
    prefixes: bool = True


@dataclass(frozen=True, eq=False)
class FilterConfig:
    """Every setting of a `zonoreach.adjust.SafetyFilter`, validated (see `build`).

    Attributes
    ----------
    inputs : InputBoxes
    x0_halfwidth : ndarray, shape (n,)
        Half-widths of the initial set ``R_0`` (the localisation error).
    check : CheckSettings
    adjust : AdjustSettings
    """

    inputs: InputBoxes
    x0_halfwidth: FloatArray
    check: CheckSettings
    adjust: AdjustSettings

    @classmethod
    def build(cls, model: ReachModel, **kw: Any) -> FilterConfig:
        """Return the validated settings of `SafetyFilter`'s keyword arguments for ``model``.

        Raises
        ------
        TypeError, ValueError
            Naming the argument at fault (see `zonoreach.adjust.SafetyFilter`).

        Examples
        --------
        >>> cfg = FilterConfig.build(integrator_model, input_lo=[-1, -1], input_hi=[1, 1],
        ...     x0_halfwidth=0.02)
        >>> cfg.inputs.hi.tolist(), cfg.x0_halfwidth.tolist(), cfg.check.dims
        ([1.0, 1.0], [0.02, 0.02], (0, 1))
        """
        n, m = model.n_states, model.n_inputs
        inputs = _inputs(m, kw)
        check = _check(n, kw)
        adjust = _adjust(m, inputs, kw)
        return cls(inputs, _x0_halfwidth(kw.get("x0_halfwidth"), n), check, adjust)


def _inputs(m: int, kw: dict[str, Any]) -> InputBoxes:
    lo = readonly(as_vector(kw["input_lo"], "input_lo", m).copy())
    hi = readonly(as_vector(kw["input_hi"], "input_hi", m).copy())
    if np.any(lo > hi):
        raise ValueError("input_lo must be <= input_hi")
    first_lo = (
        lo.copy()
        if kw.get("first_step_lo") is None
        else as_vector(kw["first_step_lo"], "first_step_lo", m)
    )
    first_hi = (
        hi.copy()
        if kw.get("first_step_hi") is None
        else as_vector(kw["first_step_hi"], "first_step_hi", m)
    )
    first_lo, first_hi = np.maximum(first_lo, lo), np.minimum(first_hi, hi)
    if np.any(first_lo > first_hi):
        raise ValueError("first_step_lo must be <= first_step_hi")
    n_brake = as_positive_int(kw.get("n_brake", 1), "n_brake", minimum=0)
    brake = (
        np.zeros(m)
        if kw.get("brake_input") is None
        else as_vector(kw["brake_input"], "brake_input", m).copy()
    )
    if np.any(brake < lo) or np.any(brake > hi):
        raise ValueError(
            f"brake_input {brake.tolist()} must lie in the input box {lo.tolist()} .. {hi.tolist()}"
        )
    return InputBoxes(lo, hi, readonly(first_lo), readonly(first_hi), readonly(brake), n_brake)


def _check(n: int, kw: dict[str, Any]) -> CheckSettings:
    try:
        dims = tuple(int(d) for d in kw.get("dims", (0, 1)))
    except (TypeError, ValueError):
        raise TypeError(f"dims must be a pair of ints, got {kw.get('dims')!r}") from None
    if len(dims) != 2 or any(d < 0 or d >= n for d in dims):
        raise ValueError(f"dims must be two state coordinates in [0, {n}), got {dims}")
    if dims[0] == dims[1]:
        raise ValueError(f"dims must be two distinct state coordinates, got {dims}")
    lookahead = kw.get("lookahead")
    if lookahead is not None:
        lookahead = as_positive_int(lookahead, "lookahead")
    return CheckSettings(
        (dims[0], dims[1]), bool(kw.get("strict_coverage", True)), lookahead, kw.get("backend")
    )


def _adjust(m: int, inputs: InputBoxes, kw: dict[str, Any]) -> AdjustSettings:
    try:
        blends = tuple(float(a) for a in kw.get("restarts", (0.5, 1.0)))
    except (TypeError, ValueError) as exc:
        raise TypeError(f"restarts must be a sequence of numbers: {exc}") from None
    if any(not 0.0 < a <= 1.0 for a in blends):
        raise ValueError(f"restarts must lie in (0, 1], got {list(blends)}")
    return AdjustSettings(
        margin=as_nonnegative_float(kw.get("margin", 0.02), "margin"),
        max_iter=as_positive_int(kw.get("max_iter", 50), "max_iter", minimum=0),
        time_budget=as_nonnegative_float(kw.get("time_budget", 0.05), "time_budget"),
        max_relinearizations=as_positive_int(
            kw.get("max_relinearizations", 5), "max_relinearizations"
        ),
        restarts=blends,
        trust_region=_trust_region(kw.get("trust_region"), m, inputs),
        prefixes=as_bool(kw.get("prefixes", True), "prefixes"),
    )


def _trust_region(value: Any, m: int, inputs: InputBoxes) -> FloatArray | None:
    if value is None:
        return None
    if isinstance(value, str):
        if value != "auto":
            raise ValueError(f"trust_region must be 'auto', an array or None, got {value!r}")
        return readonly(0.1 * (inputs.hi - inputs.lo))
    tr = np.asarray(value, dtype=float)
    if tr.ndim == 0:
        tr = np.full(m, float(tr))
    out = as_vector(tr, "trust_region", m).copy()
    if np.any(out < 0):
        raise ValueError("trust_region must be >= 0")
    return readonly(out)


def _x0_halfwidth(value: Any, n: int) -> FloatArray:
    """Return the initial-set half-widths (n,), validated; they are required.

    There is no default: the localisation error belongs to the robot, and the paper's
    ``(0.25, 0.25, 0.01, 0.01)`` (`SafetyFilter.paper`) suits only its 4-state unicycle.
    """
    if value is None:
        raise ValueError(
            f"x0_halfwidth is required: the half-widths of the initial set, a float or one "
            f"per state ({n}) (SafetyFilter.paper gives the paper's for its unicycle)"
        )
    hw = as_vector(value, "x0_halfwidth")
    if hw.shape[0] == 1 and n != 1:
        hw = np.full(n, float(hw[0]))
    if hw.shape[0] != n:
        raise ValueError(
            f"x0_halfwidth must be a float or have one entry per state ({n}), got {hw.shape[0]}"
        )
    if np.any(hw < 0):
        raise ValueError("x0_halfwidth must be >= 0")
    return readonly(hw.copy())

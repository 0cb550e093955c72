"""Data-driven reachable sets of a black-box system (paper Alg. 2, corrected; SPEC.md §3).

From transitions ``x_+ = f(x, u) + w`` with ``w in W`` the model is one affine
least-squares fit plus two error zonotopes that bound what the fit gets wrong:

* ``Z_L = <B_lo, B_hi>`` bounds the model mismatch ``r(z) = f(z) - M [1; z]`` at the
  samples: the hull of `zonoreach.datadriven.fitting.residual_bounds`, each sample's
  interval ``[e_i - w_hi, e_i - w_lo]`` (its residual minus the box of W) intersected with
  those its nearest samples give through ``L``, so the noise is counted once (by W);
* ``Z_eps = <0, diag(eps)>`` bounds how far the mismatch at a query point can be from the
  mismatch at the nearest sample: ``eps_i = L_i r + m_i`` with ``L_i`` the Lipschitz
  constant of the residual, ``r`` the largest query distance at which the fit was checked
  on held-out transitions (at least the covering radius ``delta``) and ``m_i`` the
  held-out inflation (`zonoreach.datadriven.fitting`), the sound form; or the paper's
  ``L_i r / 2 + m_i`` with ``L_i`` the Lipschitz constant of ``f_i``. `TubeCoverage`
  calls a tube covered only where every step's regressor set lies within ``r`` of the
  samples, so the term bounds what it claims to.

The reach recursion is then ``R_{j+1} = M_x R_j ⊕ M_u U_j ⊕ a ⊕ W ⊕ Z_L ⊕ Z_eps``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from zonoreach._validation import (
    FloatArray,
    as_matrix,
    as_positive_int,
    as_vector,
    readonly,
)
from zonoreach.datadriven.base import FitKeywords, _FittedBound, validate_fit
from zonoreach.datadriven.data import Dataset
from zonoreach.sets import Interval, Zonotope
from zonoreach.sets.reduction import merge_axis_aligned, reduce_generators

if TYPE_CHECKING:
    from typing_extensions import Unpack

__all__ = [
    "AffineModel",
    "LipschitzReach",
    "PlanBoxTube",
    "ReachModel",
    "ReachTube",
    "TubeCoverage",
    "affine_center_jacobians",
    "as_plan",
    "input_gaps",
    "model_capabilities",
    "step_boxes",
    "tube_coverage",
]


@dataclass(frozen=True)
class AffineModel:
    """The fitted model ``x_+ ≈ a + M_x x + M_u u`` (full state, invariance folded in).

    Attributes
    ----------
    a : ndarray, shape (n,)
    M_x : ndarray, shape (n, n)
    M_u : ndarray, shape (n, m)
    offset : ndarray, shape (n,)
        ``a + mid(B) + c_w``, the constant every tube centre step adds (the residual
        bound's midpoint and the centre of W are part of the centre; the generators carry
        only their half-widths).

    Examples
    --------
    >>> model = linear_model  # LipschitzReach of a 2-D linear system (src/conftest.py)
    >>> np.round(model.model.M_x, 2), np.round(model.model.M_u, 2) + 0.0
    (array([[1. , 0.1],
           [0. , 0.9]]), array([[0. ],
           [0.1]]))
    """

    a: FloatArray
    M_x: FloatArray
    M_u: FloatArray
    offset: FloatArray

    def step_centers(self, c: FloatArray, u: FloatArray) -> FloatArray:
        """Return ``offset + M_x c + M_u u`` for centres (k, n) and inputs (k, m).

        Parameters
        ----------
        c : ndarray, shape (k, n)
            Current centres, one per row.
        u : ndarray, shape (k, m)
            Inputs, one per row.

        Returns
        -------
        ndarray, shape (k, n)
            The next centres.

        Examples
        --------
        >>> I = np.eye(2)
        >>> m = AffineModel(a=np.zeros(2), M_x=I, M_u=I, offset=np.array([0.0, 1.0]))
        >>> m.step_centers(np.ones((1, 2)), np.array([[2.0, 3.0]]))
        array([[3., 5.]])
        """
        return np.asarray(self.offset + c @ self.M_x.T + u @ self.M_u.T)


@dataclass(frozen=True)
class TubeCoverage:
    """Whether a tube stays where the data support its error bounds (fail-closed).

    The bounds of a reach step hold (as estimates checked on held-out data) where the
    step's regressor set ``R_j x U_j`` is near samples: ``radius[j]`` bounds the distance
    from every point of its box hull to the nearest regressor sample (a local covering
    radius, `zonoreach.datadriven.estimates.local_covering_radius`), and the step is covered when
    it is at most ``tolerance`` (the largest distance at which the fit's bound was
    checked). Inputs are never extrapolated: a nominal input outside the data's input
    range (beyond the largest gap between the data's input values) is uncovered.

    Attributes
    ----------
    excess : ndarray, shape (d,)
        Per regressor dimension, the largest distance by which the box hull of any
        ``R_j x U_j`` pokes out of the samples' box hull (0 inside); for reports.
    tolerance : float
        Largest covering radius accepted as covered.
    names : tuple of str
        Regressor names, e.g. ``("x2", "x3", "u0", "u1")``.
    radius : ndarray, shape (N,)
        Local covering radius of each step's regressor box (empty: not measured, then
        ``excess <= tolerance`` decides). A model may report only an upper bound of it
        for the steps after the tube is known to be uncovered (`LiftedReach.reach`
        past the first step above ``tolerance``, or with an input outside the data's
        range): ``covered`` is False either way.
    input_excess : ndarray, shape (m,)
        How far the nominal inputs leave the data's input range (0 inside).

    Examples
    --------
    >>> cov = TubeCoverage(np.array([0.0, 0.3]), tolerance=0.1, names=("x0", "u0"))
    >>> cov.covered, cov.max_excess
    (False, 0.3)
    >>> TubeCoverage(np.zeros(2), 0.1, ("x0", "u0"), radius=np.array([0.05, 0.2])).covered
    False
    """

    excess: FloatArray
    tolerance: float
    names: tuple[str, ...]
    radius: FloatArray = field(default_factory=lambda: np.zeros(0))
    input_excess: FloatArray = field(default_factory=lambda: np.zeros(0))

    @cached_property
    def covered(self) -> bool:
        """True when every step is near the data and every nominal input inside its range.

        Computed once, at the first access (the filter's search asks it of every tube it
        judges): the attributes are not to be changed after construction.
        """
        # On Python floats: the few values of these 1-D arrays cost less to compare one
        # by one than a NumPy call each, the more so right after a reach kernel has run
        # (NumPy's dispatch then runs from cold caches). A NaN radius compares False.
        if any(e > 0.0 for e in self.input_excess.tolist()):
            return False
        tol = self.tolerance
        steps = self.radius if self.radius.size else self.excess
        return all(r <= tol for r in steps.tolist())

    @property
    def max_excess(self) -> float:
        """Largest excess over all regressor dimensions."""
        return float(self.excess.max()) if self.excess.size else 0.0

    @property
    def max_radius(self) -> float:
        """Largest local covering radius over the steps (0 if not measured)."""
        return float(self.radius.max()) if self.radius.size else 0.0


@dataclass(frozen=True, eq=False)
class ReachTube:
    """Reachable sets ``R_0 .. R_N`` of a plan and what the gradient step needs.

    Attributes
    ----------
    sets : tuple of Zonotope
        ``N + 1`` zonotopes, ``sets[0]`` is the initial set ``R_0``.
    plan : ndarray, shape (N, m)
        The nominal inputs ``u_0 .. u_{N-1}``.
    centers : ndarray, shape (N + 1, n)
        Centres of the sets.
    jacobians : ndarray, shape (N + 1, N, n, m)
        ``jacobians[k, h] = dc_k / du_h = M_x^(k-1-h) M_u`` for ``h < k``, zero otherwise.
    model : AffineModel or None
        The affine model the centres follow (None for models whose centres are not affine
        in the plan; ``jacobians`` are then the local chain rule at ``plan``).
    coverage : TubeCoverage
        Where the tube leaves the data (the bounds are estimates outside it).
    plan_invariant_generators : bool
        True when the generators do not depend on the plan (the affine model), so that a
        new plan only translates the sets (SPEC.md §3.5).

    Examples
    --------
    >>> model = linear_model  # LipschitzReach of a 2-D linear system (src/conftest.py)
    >>> tube = model.reach(Zonotope.box([0.0, 0.0], [0.05, 0.05]), np.full((5, 1), 0.5))
    >>> tube.horizon, len(tube), tube.centers.shape, tube.jacobians.shape
    (5, 6, (6, 2), (6, 5, 2, 1))
    >>> tube.coverage.covered
    True
    """

    sets: tuple[Zonotope, ...]
    plan: FloatArray
    centers: FloatArray
    jacobians: FloatArray
    model: AffineModel | None
    coverage: TubeCoverage
    plan_invariant_generators: bool = True

    @property
    def horizon(self) -> int:
        """Number of steps N."""
        return int(self.plan.shape[0])

    @property
    def generators(self) -> tuple[FloatArray, ...]:
        """Generator matrices of the sets, ``sets[k].generators``."""
        return tuple(Z.generators for Z in self.sets)

    def project(self, dims: Sequence[int] = (0, 1)) -> tuple[Zonotope, ...]:
        """Return every set projected onto ``dims`` (default the position plane).

        Parameters
        ----------
        dims : sequence of int
            State coordinates to keep.

        Returns
        -------
        tuple of Zonotope
            ``N + 1`` zonotopes of dimension ``len(dims)``.

        Raises
        ------
        ValueError
            If ``dims`` is empty or out of range.

        Examples
        --------
        >>> model = linear_model  # LipschitzReach of a 2-D linear system (src/conftest.py)
        >>> tube = model.reach(Zonotope.box([0.0, 0.0], [0.05, 0.05]), np.full((3, 1), 0.5))
        >>> P = tube.project([1])
        >>> len(P), P[0].dim, bool(np.allclose(P[2].interval().hi, tube.sets[2].interval().hi[1]))
        (4, 1, True)
        """
        return tuple(Z.project(dims) for Z in self.sets)

    def __len__(self) -> int:
        return len(self.sets)

    def __repr__(self) -> str:
        gens = [Z.n_generators for Z in self.sets]
        return f"ReachTube(horizon={self.horizon}, dim={self.sets[0].dim}, generators={gens})"


@dataclass(frozen=True, eq=False)
class PlanBoxTube:
    """The reach tubes of every plan in a box ``[plan_lo, plan_hi]``, in one object.

    A model that carries the plan through its recursion as symbols (`LiftedReach.reach_box`)
    gives, for every plan ``u`` in the box, the sets
    ``R_k(u) = <c_k + sum_h J[k, h] (u_h - mid_h), G_k>``, with ``mid`` the box centre:
    the plan only translates them, exactly, as for the affine model (SPEC.md §3.5), but
    only inside the box.

    Attributes
    ----------
    generators : tuple of ndarray
        ``G_0 .. G_N``, each (n, p_k): the same for every plan in the box.
    centers : ndarray, shape (N + 1, n)
        Centres ``c_k`` for the box centre plan.
    jacobians : ndarray, shape (N + 1, N, n, m)
        ``J[k, h]``, exact inside the box.
    plan_lo, plan_hi : ndarray, shape (N, m)
        The box.
    coverage : TubeCoverage
        Coverage of the regressors of every plan in the box.

    Examples
    --------
    >>> J = np.zeros((2, 1, 1, 1)); J[1, 0] = 0.1
    >>> box = PlanBoxTube(generators=(np.eye(1), np.eye(1)), centers=np.array([[0.0], [0.0]]),
    ...     jacobians=J, plan_lo=np.array([[-1.0]]), plan_hi=np.array([[1.0]]),
    ...     coverage=TubeCoverage(np.zeros(1), 0.0, ("u0",)))
    >>> box.tube_at([[0.5]]).centers[1]
    array([0.05])
    >>> box.contains_plan([[2.0]])
    False
    """

    generators: tuple[FloatArray, ...]
    centers: FloatArray
    jacobians: FloatArray
    plan_lo: FloatArray
    plan_hi: FloatArray
    coverage: TubeCoverage
    _flat: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_flat", _flat_jacobians(self.jacobians))

    @property
    def horizon(self) -> int:
        """Number of steps N."""
        return int(self.plan_lo.shape[0])

    @property
    def plan_mid(self) -> FloatArray:
        """The box centre plan, shape (N, m)."""
        return np.asarray((self.plan_lo + self.plan_hi) / 2.0)

    def contains_plan(self, plan: Any) -> bool:
        """Return whether ``plan`` (N, m) lies in the box (the tubes hold only there)."""
        P = as_plan(plan, self.plan_lo.shape[1])
        return bool(
            P.shape == self.plan_lo.shape
            and np.all(P >= self.plan_lo)
            and np.all(P <= self.plan_hi)
        )

    def tube_at(self, plan: Any) -> ReachTube:
        """Return the tube of one plan of the box (its sets share `generators`).

        Parameters
        ----------
        plan : array_like, shape (N, m)
            A plan inside the box.

        Returns
        -------
        ReachTube
            ``plan_invariant_generators=True`` (in the box), ``model=None``, the box's
            Jacobians and coverage.

        Raises
        ------
        ValueError
            If ``plan`` has the wrong shape or leaves the box.
        """
        P = as_plan(plan, self.plan_lo.shape[1])
        if not self.contains_plan(P):
            raise ValueError("plan must lie in the box [plan_lo, plan_hi] of this tube")
        C = self.centers + (self._flat @ (P - self.plan_mid).ravel()).reshape(self.centers.shape)
        C.setflags(write=False)
        sets = tuple(Zonotope._trusted(c, G) for c, G in zip(C, self.generators, strict=True))
        return ReachTube(
            sets=sets,
            plan=readonly(P),
            centers=C,
            jacobians=self.jacobians,
            model=None,
            coverage=self.coverage,
            plan_invariant_generators=True,
        )


def as_plan(plan: Any, n_inputs: int) -> FloatArray:
    """Return ``plan`` as an (N, m) float array, raising ValueError naming ``plan``."""
    P = np.asarray(plan, dtype=float) if not isinstance(plan, np.ndarray) else plan
    if P.ndim == 1 and n_inputs == 1:
        P = P.reshape(-1, 1)
    return as_matrix(P, "plan", cols=n_inputs)


def tube_coverage(
    centers: FloatArray,
    radii: FloatArray,
    plan: FloatArray,
    state_dims: Sequence[int],
    input_halfwidth: FloatArray,
    regressor_lo: FloatArray,
    regressor_hi: FloatArray,
    tolerance: float,
    unit_dims: Sequence[int] = (),
    *,
    step_radius: FloatArray | None = None,
    input_gap: FloatArray | None = None,
) -> TubeCoverage:
    """Return the coverage of the regressor boxes of ``R_0 .. R_{N-1}`` x ``U_j``.

    ``centers`` and ``radii`` (N + 1, n) describe the box hulls of the tube sets; the
    regressor of step j is ``[x_j[state_dims]; u_j]`` (the last set is never a regressor).
    State coordinates in ``unit_dims`` (a heading's cosine and sine) are clipped to
    [-1, 1] for the box-hull excess. ``step_radius`` (N,) holds the local covering radii
    of the steps; ``input_gap`` (m,) the tolerance of the nominal inputs against the data's
    input range ``regressor_lo[-m:] .. regressor_hi[-m:]`` (0 when None).
    """
    rest = list(state_dims)
    m = plan.shape[1]
    names = tuple(f"x{i}" for i in rest) + tuple(f"u{i}" for i in range(m))
    gap = np.zeros(m) if input_gap is None else input_gap
    step_r = np.zeros(0) if step_radius is None else readonly(np.asarray(step_radius, float))
    if plan.shape[0] == 0 or centers.shape[0] < 2:
        return TubeCoverage(
            readonly(np.zeros(len(rest) + m)), tolerance, names, step_r, readonly(np.zeros(m))
        )
    k = min(plan.shape[0], centers.shape[0] - 1)
    r = len(rest)
    Ck, Rk, Pk = centers[:k, rest], radii[:k, rest], plan[:k]
    lo, hi = np.empty(r + m), np.empty(r + m)
    lo[:r], hi[:r] = (Ck - Rk).min(axis=0), (Ck + Rk).max(axis=0)
    lo[r:], hi[r:] = Pk.min(axis=0) - input_halfwidth, Pk.max(axis=0) + input_halfwidth
    if unit_dims:
        # Clipping every box then taking the hull equals clipping the hull (monotone).
        cols = [rest.index(i) for i in unit_dims]
        lo[cols] = np.maximum(lo[cols], -1.0)
        hi[cols] = np.minimum(hi[cols], 1.0)
    excess = np.maximum(np.maximum(regressor_lo - lo, hi - regressor_hi), 0.0)
    inputs = _input_excess(Pk, regressor_lo[r:] - gap, regressor_hi[r:] + gap)
    return TubeCoverage(readonly(excess), tolerance, names, step_r, readonly(inputs))


def _input_excess(plan: FloatArray, u_lo: FloatArray, u_hi: FloatArray) -> FloatArray:
    """Return how far the nominal inputs ``plan`` (N >= 1, m) leave ``[u_lo, u_hi]`` (m,),
    per input (0 inside): `TubeCoverage.input_excess` of the data's input range widened
    by its gaps."""
    below = u_lo - np.minimum.reduce(plan, 0)
    above = np.maximum.reduce(plan, 0) - u_hi
    return np.asarray(np.maximum(np.maximum(below, above), 0.0))


def input_gaps(U: FloatArray) -> FloatArray:
    """Return, per input (row of U), the largest gap between consecutive distinct values.

    The data's input range is known only up to the spacing of its samples: a nominal
    input within this gap of the range counts as inside it (e.g. braking at ``v = 0``
    when the smallest recorded speed is 0.001), none farther.
    """
    out = np.zeros(U.shape[0])
    for i, row in enumerate(U):  # m is small
        vals = np.unique(row)
        out[i] = float(np.diff(vals).max()) if vals.size > 1 else 0.0
    return readonly(out)


def step_boxes(
    centers: FloatArray,
    radii: FloatArray,
    plan: FloatArray,
    state_dims: Sequence[int],
    input_halfwidth: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Return the regressor boxes ``lo, hi`` (N, d) of the steps ``R_j x U_j``, j < N."""
    rest = list(state_dims)
    N = plan.shape[0]
    lo = np.concatenate([centers[:N, rest] - radii[:N, rest], plan - input_halfwidth], axis=1)
    hi = np.concatenate([centers[:N, rest] + radii[:N, rest], plan + input_halfwidth], axis=1)
    return lo, hi


def _unit_dims(
    unit_dims: Sequence[int], rest: Sequence[int], inv: Sequence[int]
) -> tuple[int, ...]:
    """Return ``unit_dims`` validated: () or two distinct regressor (non-invariant) states."""
    unit = tuple(int(i) for i in unit_dims)
    if unit and (len(unit) != 2 or len(set(unit)) != 2 or any(i not in rest for i in unit)):
        raise ValueError(
            f"unit_dims must be () or two distinct state indices not in invariant_dims "
            f"{list(inv)}, got {list(unit_dims)}"
        )
    return unit


def _flat_jacobians(J: FloatArray) -> FloatArray:
    """Return ``J`` (R, N, n, m) as the matrix (R n, N m) mapping a flat plan to flat centres."""
    R, N, n, m = J.shape
    return np.asarray(J.transpose(0, 2, 1, 3).reshape(R * n, N * m))


def affine_center_jacobians(A: FloatArray, B: FloatArray, horizon: int) -> FloatArray:
    """Return ``J[k, h] = A^(k-1-h) B`` for ``h < k`` (zero otherwise), shape (N+1, N, n, m).

    The centre Jacobians ``dc_k/du_h`` of the recursion ``c_{j+1} = A c_j + B u_j + const``.
    """
    n, m = B.shape
    J = np.zeros((horizon + 1, horizon, n, m))
    powers = [np.eye(n)]
    for _ in range(horizon):  # a recursion: each power needs the previous one
        powers.append(A @ powers[-1])
    for k in range(1, horizon + 1):
        for h in range(k):
            J[k, h] = powers[k - 1 - h] @ B
    return readonly(J)


def set_boxes(sets: Sequence[Zonotope]) -> tuple[FloatArray, FloatArray]:
    """Return the centres and box radii (len(sets), n) of zonotopes."""
    C = np.array([Z.center for Z in sets])
    radii = np.array([np.abs(Z.generators).sum(axis=1) for Z in sets])
    return C, radii


@runtime_checkable
class ReachModel(Protocol):
    """What the safety filter needs of a data-driven reach model.

    ``reach`` keeps the contract documented on `ReachModelBase.reach` (the base of every
    model in this package).

    Optional abilities are declared, not probed: a model lists them in a class attribute
    ``capabilities`` (a frozenset of names), read by `model_capabilities`. Known names:
    ``"plan_box"``: the model has ``reach_box(R0, plan_lo, plan_hi) -> PlanBoxTube``.
    """

    @property
    def n_states(self) -> int: ...

    @property
    def n_inputs(self) -> int: ...

    def reach(self, R0: Zonotope, plan: Any) -> ReachTube: ...


def model_capabilities(model: Any) -> frozenset[str]:
    """Return the optional abilities a reach model declares (its ``capabilities``).

    Examples
    --------
    >>> model_capabilities(object())
    frozenset()
    """
    caps: Any = getattr(type(model), "capabilities", frozenset())
    return frozenset(caps) if isinstance(caps, (frozenset, set, tuple, list)) else frozenset()


@dataclass(frozen=True, eq=False)
class LipschitzReach(_FittedBound):
    """Data-driven reach model of paper Alg. 2: one affine fit plus sound error bounds.

    Build it with `LipschitzReach.fit`; then `reach` computes tubes for any plan.

    Notes
    -----
    The paper refits ``M_j`` at every linearisation point ``(x*_j, u*_j)`` of the plan. A
    least-squares affine fit is invariant to shifting the origin of its regressors:
    ``M_j = [a + M_x x* + M_u u*, M_x, M_u]``, so the fit is done once and reused; the reach
    recursion is exactly the paper's. Its line 3 also lacks the pseudo-inverse
    ``H^+``, which is used here.

    Attributes
    ----------
    model : AffineModel
    W : Zonotope
        Process-noise set.
    Z_L : Zonotope
        The residual bound ``<B_lo, B_hi>`` (`zonoreach.datadriven.fitting.residual_bounds`,
        noise not included), centred at ``-c_w`` (its midpoint and ``c_w`` are in
        ``model.offset``).
    eps : ndarray, shape (n,)
        Half-widths of the Lipschitz box ``Z_eps``.
    L : ndarray, shape (n,)
        Lipschitz estimates used for ``eps``.
    delta : float
        Covering radius used for ``eps``.
    input_halfwidth : ndarray, shape (m,)
        Half-widths of the input zonotopes ``U_j = <u_j, diag(input_halfwidth)>``.
    order : float
        Reduction order of the tube sets.
    reduction : str
        Reduction method ("girard", "pca" or "combastel").
    invariant_dims : tuple of int
        State coordinates modelled as translation invariant (increments).
    lipschitz : {"sound", "paper"}
    regressor_lo, regressor_hi : ndarray, shape (d,)
        Box hull of the samples in regressor space.
    unit_dims : tuple of int
        State coordinates ``(cos psi, sin psi)`` of a heading: the box-hull ``excess`` of
        `coverage` clips their boxes to [-1, 1] (empty: no clipping).
    samples : ndarray, shape (d, T)
        Regressor samples (for the local covering radius of `coverage`).
    coverage_radius : float
        Largest local covering radius of a covered step: the distance up to which the
        fit's bound was checked on held-out data (`zonoreach.datadriven.fitting`), at least
        ``delta``; the radius of the global Lipschitz term ``eps = L coverage_radius +
        margin`` (sound form).
    input_gap : ndarray, shape (m,)
        Tolerance of the nominal inputs against the data's input range (`input_gaps`).
    margin : ndarray, shape (n,)
        Held-out inflation of the Lipschitz box (`zonoreach.datadriven.fitting`).

    Examples
    --------
    Fit a 2-state, 1-input linear system from 300 noisy samples, then check that the tube
    of a plan contains the true (noise-free) trajectory:

    >>> rng = np.random.default_rng(0)
    >>> A, B = np.array([[1.0, 0.1], [0.0, 0.9]]), np.array([[0.0], [0.1]])
    >>> X, U = rng.uniform(-1, 1, (2, 300)), rng.uniform(-1, 1, (1, 300))
    >>> data = Dataset(X, A @ X + B @ U + rng.uniform(-0.01, 0.01, (2, 300)), U)
    >>> model = LipschitzReach.fit(data, Zonotope.box([0.0, 0.0], [0.01, 0.01]))
    >>> plan = np.full((5, 1), 0.5)
    >>> tube = model.reach(Zonotope.box([0.0, 0.0], [0.05, 0.05]), plan)
    >>> x, inside = np.zeros(2), []
    >>> for k, u in enumerate(plan, start=1):
    ...     x = A @ x + B @ u
    ...     inside.append(bool(tube.sets[k].contains(x)))
    >>> inside
    [True, True, True, True, True]
    """

    model: AffineModel
    eps: FloatArray
    unit_dims: tuple[int, ...] = ()

    #: What the safety filter may use beyond `ReachModel` (none: the affine model's
    #: generators never depend on the plan, so it needs no plan boxes).
    capabilities: ClassVar[frozenset[str]] = frozenset()

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return int(self.model.M_x.shape[0])

    @property
    def n_inputs(self) -> int:
        """Input dimension m."""
        return int(self.model.M_u.shape[1])

    # ------------------------------------------------------------------ fitting
    @classmethod
    def fit(
        cls,
        dataset: Dataset,
        W: Zonotope,
        *,
        L: Any = None,
        delta: float | None = None,
        min_dist: float | None = None,
        unit_dims: Sequence[int] = (),
        **options: Unpack[FitKeywords],
    ) -> LipschitzReach:
        """Return the reach model fitted to ``dataset`` with noise set ``W``.

        Parameters
        ----------
        dataset : Dataset
            ``X_minus`` (n, T), ``X_plus`` (n, T), ``U_minus`` (m, T).
        W : Zonotope
            Process-noise zonotope ``<c_w, G_w>`` in R^n.
        L : array_like, shape (n,), optional
            User-supplied Lipschitz bounds (replacing the estimate).
        delta : float, optional
            User-supplied covering radius (replacing the estimate).
        min_dist : float, optional
            Pairs of samples closer than this in regressor space are ignored by the
            Lipschitz estimate (see `lipschitz_constants`).
        unit_dims : pair of int or (), default ()
            State coordinates of a heading's ``(cos psi, sin psi)``; only `coverage` uses
            them (their boxes are clipped to [-1, 1] first).
        **options
            The options every model's ``fit`` shares (`FitKeywords`; Other Parameters),
            checked by `validate_fit`.

        Returns
        -------
        LipschitzReach

        Other Parameters
        ----------------
        invariant_dims : sequence of int
            State coordinates in which ``f`` is translation invariant (e.g. ``(0, 1)`` for
            the planar position of a mobile robot, SPEC.md §3b). They are left out of the
            regressors and modelled as increments, so the bounds hold at any position.
            Default ``()``.
        lipschitz : {"sound", "paper"}
            ``"sound"``: ``eps_i = L_i r + m_i`` with ``L_i`` the Lipschitz constant of the
            residual of the fit (``r = coverage_radius``, ``m = margin``). ``"paper"``:
            ``eps_i = L_i r / 2 + m_i`` with ``L_i`` that of
            ``f_i`` (Alanwar et al. 2021, Remark 1); not an upper bound in general.
            Default ``"sound"``.
        input_halfwidth : float or array_like, shape (m,)
            Half-widths ``eps`` of the input zonotopes ``<u_j, eps I>``. Default ``0.01``.
        order : float
            Reduction order of the tube sets (at most ``order * n`` generators).
            Default ``20``.
        reduction : {"girard", "pca", "combastel"}
            Generator reduction method (`reduce_generators`). Default ``"girard"``.
        sparse_data : {"refuse", "allow"}
            With ``L`` estimated, data holding fewer than
            `zonoreach.datadriven.fitting.SAMPLES_PER_REGRESSOR` (100) transitions per
            regressor (a state not in ``invariant_dims``, or an input) are refused with a
            ValueError (default ``"refuse"``): on data this sparse the estimated bounds
            have missed true successors (docs' guarantee page, "Sparse data"). Record
            more transitions, or state ``L`` yourself (a user's ``L`` is not checked), or
            pass ``"allow"`` to fit them anyway, with a
            `zonoreach.datadriven.fitting.SparseDataWarning` and no guarantee.

        Raises
        ------
        TypeError
            If ``dataset`` is not a `Dataset`, ``W`` not a `Zonotope`, or a keyword is
            unknown (the message names it).
        ValueError
            On dimension mismatches, too few samples, or bad options; with ``L``
            estimated, fewer than `zonoreach.datadriven.fitting.SAMPLES_PER_REGRESSOR`
            transitions per regressor, unless ``sparse_data="allow"``.

        Examples
        --------
        >>> A, B = np.array([[1.0, 0.1], [0.0, 0.9]]), np.array([[0.0], [0.1]])
        >>> model = linear_model  # LipschitzReach of x+ = A x + B u (src/conftest.py)
        >>> model.n_states, model.n_inputs, model.regressor_dims
        (2, 1, (0, 1))
        >>> bool(np.allclose(model.model.M_x, A, atol=0.02)), bool(np.all(model.eps > 0))
        (True, True)
        """
        opts = validate_fit(dataset, W, **options)
        n, inv, lipschitz = opts.n, opts.invariant_dims, opts.lipschitz
        rest = list(opts.rest)
        unit = _unit_dims(unit_dims, rest, inv)
        Z, Y = opts._split(dataset)
        H = np.concatenate([np.ones((1, Z.shape[1])), Z], axis=0)  # affine features
        names = ["1", *opts._regressor_names()]
        reg = opts._regression(dataset, W, H, Z, Y, names, L=L, delta=delta, min_dist=min_dist)
        M = reg.M
        a, Mz = M[:, 0], M[:, 1:]
        I_lo, I_hi = reg.residual_lo, reg.residual_hi
        # Z_L: the bound [B_lo, B_hi] of r at the samples (`residual_bounds`, noise not
        # included); its centre -c_w cancels W's, and mid(B) + c_w goes in the offset.
        box = Interval(reg.bound_lo, reg.bound_hi)
        Z_L = Zonotope.box(-W.center, box.radius)

        M_x = np.zeros((n, n))
        M_x[inv, inv] = 1.0  # x+ = x + increment on the invariant coordinates
        M_x[:, rest] += Mz[:, : len(rest)]
        M_u = Mz[:, len(rest) :]
        # The centre of W + Z_L is 0: the offset holds a + mid(B) + c_w.
        model = AffineModel(
            a=readonly(a),
            M_x=readonly(M_x),
            M_u=readonly(M_u),
            offset=readonly(a + box.center + W.center),
        )
        # The global term L r holds only where every query point is within r of a sample;
        # coverage checks exactly that radius, so the two are the same number: the largest
        # distance at which the held-out transitions checked the bound (>= delta).
        radius = reg.radius
        if lipschitz == "sound":
            eps = reg.L * radius + reg.margin
        else:
            eps = reg.L * radius / 2.0 + reg.margin
        return cls(
            model=model,
            W=W,
            Z_L=Z_L,
            eps=readonly(eps),
            L=reg.L,
            delta=reg.delta,
            regressor_lo=readonly(Z.min(axis=1)),
            regressor_hi=readonly(Z.max(axis=1)),
            residual_lo=I_lo,
            residual_hi=I_hi,
            samples=readonly(Z),
            coverage_radius=float(radius),
            input_gap=input_gaps(dataset.U_minus),
            margin=reg.margin,
            unit_dims=unit,
            **opts._options(),
        )

    # ------------------------------------------------------------------ reach
    @property
    def step_generators(self) -> FloatArray:
        """Generators added at every step: ``[M_u diag(eps_u), G_W, G_L, diag(eps)]``, (n, q)."""
        parts = [
            self.model.M_u @ np.diag(self.input_halfwidth),
            self.W.generators,
            self.Z_L.generators,
            np.diag(self.eps),
        ]
        # The noise, residual and Lipschitz boxes are axis-aligned: one box holds them all.
        return merge_axis_aligned(np.concatenate(parts, axis=1))

    def tube_generators(self, G0: Any, horizon: int) -> tuple[FloatArray, ...]:
        """Return the generator matrices of ``R_0 .. R_N`` for an initial generator matrix.

        They depend only on ``G0``, the model and the horizon, never on the plan, so they
        are cached: a filter step with the same initial-set shape reuses them.

        Parameters
        ----------
        G0 : array_like, shape (n, p0)
            Generators of the initial set ``R_0``.
        horizon : int
            Number of steps N, ``>= 0``.

        Returns
        -------
        tuple of ndarray
            ``N + 1`` read-only matrices of shape (n, p_k), ``p_k <= max(p0, order * n)``.

        Raises
        ------
        ValueError
            If ``G0`` does not have n rows or ``horizon < 0``.

        Examples
        --------
        >>> model = linear_model  # LipschitzReach of a 2-D linear system (src/conftest.py)
        >>> [G.shape for G in model.tube_generators(0.05 * np.eye(2), 3)]
        [(2, 2), (2, 5), (2, 8), (2, 11)]
        """
        G0a = as_matrix(G0, "G0", rows=self.n_states)
        N = as_positive_int(horizon, "horizon", minimum=0)
        return self._generators(G0a, N)[0]

    def _generators(self, G0: FloatArray, N: int) -> tuple[tuple[FloatArray, ...], FloatArray]:
        """Return the generators of ``R_0 .. R_N`` and their box radii (N + 1, n), cached."""

        def build() -> tuple[tuple[FloatArray, ...], FloatArray]:
            Gstep = self.step_generators
            out = [readonly(np.array(G0, dtype=float))]
            G = out[0]
            for _ in range(N):  # a recursion: each set needs the previous one
                G = np.concatenate([self.model.M_x @ G, Gstep], axis=1)
                G = reduce_generators(G, self.reduction, self.order)
                out.append(readonly(G))
            radii = readonly(np.array([np.abs(G).sum(axis=1) for G in out]))
            return tuple(out), radii

        return self._memo(("G", G0.tobytes(), G0.shape, N), build)

    def centers(self, c0: Any, plan: Any) -> FloatArray:
        """Return the tube centres ``c_0 .. c_N``, shape (N + 1, n) (exact recursion).

        Parameters
        ----------
        c0 : array_like, shape (n,)
            Centre of ``R_0``.
        plan : array_like, shape (N, m)
            Nominal inputs.

        Returns
        -------
        ndarray, shape (N + 1, n)
            ``c_{j+1} = offset + M_x c_j + M_u u_j``.

        Raises
        ------
        ValueError
            On wrong shapes or non-finite entries.

        Examples
        --------
        >>> model = linear_model  # LipschitzReach of a 2-D linear system (src/conftest.py)
        >>> C = model.centers([0.0, 0.0], np.full((4, 1), 0.5))
        >>> C.shape, bool(np.allclose(C[1], model.model.step_centers(C[:1], [[0.5]])[0]))
        ((5, 2), True)
        """
        return self._centers(as_vector(c0, "c0", self.n_states), as_plan(plan, self.n_inputs))

    def _centers(self, c: FloatArray, P: FloatArray) -> FloatArray:
        N = P.shape[0]
        # The recursion unrolled: c_k = M_x^k c_0 + sum_h J[k, h] u_h + sum_i M_x^i offset,
        # with the powers cached per horizon (one product instead of N small ones).

        def build() -> tuple[FloatArray, FloatArray, FloatArray]:
            n = self.n_states
            powers = np.empty((N + 1, n, n))
            drift = np.zeros((N + 1, n))
            powers[0] = np.eye(n)
            for k in range(N):  # a recursion: each power needs the previous one
                powers[k + 1] = self.model.M_x @ powers[k]
                drift[k + 1] = self.model.M_x @ drift[k] + self.model.offset
            flat = _flat_jacobians(self._jacobians(N))
            return readonly(powers), readonly(drift), readonly(flat)

        powers, drift, flat = self._memo(("C", N), build)
        out = powers @ c + drift
        if N:
            out += (flat @ P.ravel()).reshape(out.shape)
        return np.asarray(out)

    def center_jacobians(self, centers: Any, plan: Any) -> FloatArray:
        """Return ``J[k, h] = dc_k/du_h = M_x^(k-1-h) M_u`` (h < k), shape (N+1, N, n, m).

        Parameters, returns and errors as in `ReachModelBase.center_jacobians`. The
        affine model's Jacobians do not depend on the linearisation points: only the
        horizon ``N`` of ``plan`` matters, and the array returned is read-only (cached
        per horizon).

        Examples
        --------
        >>> model = linear_model  # LipschitzReach of a 2-D linear system (src/conftest.py)
        >>> J = model.center_jacobians(None, np.zeros((3, 1)))
        >>> Mx, Mu = model.model.M_x, model.model.M_u
        >>> J.shape, bool(np.allclose(J[2, 0], Mx @ Mu)), bool(np.all(J[1, 1:] == 0))
        ((4, 3, 2, 1), True, True)
        """
        P = as_plan(plan, self.n_inputs)
        if centers is not None:
            as_matrix(centers, "centers", rows=P.shape[0] + 1, cols=self.n_states)
        return self._jacobians(P.shape[0])

    def _jacobians(self, N: int) -> FloatArray:
        return self._memo(
            ("J", N), lambda: affine_center_jacobians(self.model.M_x, self.model.M_u, N)
        )

    def reach(self, R0: Zonotope, plan: Any) -> ReachTube:
        """Return the reach tube of ``plan`` from the initial set ``R0``.

        Parameters and errors as in `ReachModelBase.reach`.

        Returns
        -------
        ReachTube
            ``N + 1`` sets, each with at most ``order * n`` generators after reduction;
            their generators do not depend on the plan (`tube_generators`, cached), and
            the centres follow the affine model ``tube.model``.

        Examples
        --------
        >>> A, B = np.array([[1.0, 0.1], [0.0, 0.9]]), np.array([[0.0], [0.1]])
        >>> model = linear_model  # LipschitzReach of x+ = A x + B u (src/conftest.py)
        >>> plan = np.full((5, 1), 0.5)
        >>> tube = model.reach(Zonotope.box([0.0, 0.0], [0.05, 0.05]), plan)
        >>> tube
        ReachTube(horizon=5, dim=2, generators=[2, 5, 8, 11, 14, 17])
        >>> x = np.zeros(2)
        >>> for u in plan:  # the noise-free true trajectory
        ...     x = A @ x + B @ u
        >>> bool(tube.sets[-1].contains(x))
        True
        """
        self._check_initial(R0)
        P = as_plan(plan, self.n_inputs)
        gens, radii = self._generators(R0.generators, P.shape[0])
        C = self._centers(R0.center, P)
        sets = tuple(Zonotope._trusted(c, G) for c, G in zip(C, gens, strict=True))
        return ReachTube(
            sets=sets,
            plan=readonly(P),
            centers=readonly(C),
            jacobians=self._jacobians(P.shape[0]),
            model=self.model,
            coverage=self._coverage_of(C, radii, P),
        )

    def __repr__(self) -> str:
        return (
            f"LipschitzReach(n={self.n_states}, m={self.n_inputs}, lipschitz={self.lipschitz!r}, "
            f"delta={self.delta:.3g}, order={self.order:g}, invariant_dims={self.invariant_dims})"
        )

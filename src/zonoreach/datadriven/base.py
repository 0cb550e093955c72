"""The one base of the data-driven reach models (issue 12): what every model shares.

Every reach model fits the same kind of data with the same options and answers the same
questions of the safety filter. What they share is written once, here:

* **fit-time validation** (`validate_fit`): the types of ``dataset`` and ``W``, their
  dimensions, ``invariant_dims`` (default ``()``: no coordinate is assumed translation
  invariant unless the caller says so, and then `zonoreach.datadriven.fitting` tests it
  against the data), ``input_halfwidth``, ``order``, ``reduction``, ``lipschitz`` and
  ``sparse_data`` (default ``"refuse"``: a fit that estimates L on fewer than
  `~zonoreach.datadriven.fitting.SAMPLES_PER_REGRESSOR` transitions per regressor raises
  ValueError, `FitSettings._regression`), each failure a TypeError or ValueError naming
  the argument; the models that store those options (all but ``sparse_data``, which
  only the fit uses) derive from `_FittedReach`, which declares them once as fields
  (`_FitOptions`), and build themselves with ``**settings._options()``;
* **coverage** (`ReachModelBase.coverage`): fail-closed, from the local covering radius
  of every step's regressor box (`zonoreach.datadriven.reach.tube_coverage`);
* **caching** (`ReachModelBase._memo`): one bounded per-instance cache for what depends
  only on the model and a key (generators per initial-set shape, Jacobians per horizon,
  local fits per sample selection);
* **capability flags** (``capabilities``): optional abilities are declared by the class,
  never probed (`zonoreach.datadriven.reach.model_capabilities`).

Each model implements its own step (``reach``) and ``center_jacobians(centers, plan)``,
the one signature of the centre Jacobians ``dc_k/du_h`` (an affine model ignores
``centers``: its Jacobians do not depend on where they are taken). Their contracts
(parameters, shapes, errors) are documented once, on `ReachModelBase.reach` and
`ReachModelBase.center_jacobians`, and every model checks its initial set with the same
`ReachModelBase._check_initial`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar, Literal, TypedDict, TypeVar

import numpy as np
from scipy.spatial import cKDTree

from zonoreach._validation import FloatArray, as_vector, readonly
from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.estimates import MAX_CELLS, _covering_bound
from zonoreach.datadriven.fitting import (
    RegressionFit,
    check_sparse_data,
    check_wrapped_angles,
    fit_regression,
)
from zonoreach.sets import Zonotope
from zonoreach.sets.reduction import REDUCTION_METHODS

if TYPE_CHECKING:
    from zonoreach.datadriven.reach import ReachTube

__all__ = [
    "CoverageSpec",
    "FitKeywords",
    "FitSettings",
    "ReachModelBase",
    "SparseData",
    "validate_fit",
]

#: Default of ``invariant_dims`` in every model's ``fit``: no coordinate is assumed
#: translation invariant (the sound choice for a generic black box).
DEFAULT_INVARIANT_DIMS: tuple[int, ...] = ()

#: The two forms of the Lipschitz term (``lipschitz`` of `validate_fit`).
LipschitzForm = Literal["sound", "paper"]

#: What a fit does with sparse data (``sparse_data`` of `validate_fit`): refuse them (a
#: ValueError) or fit them with a `~zonoreach.datadriven.fitting.SparseDataWarning`.
SparseData = Literal["refuse", "allow"]

#: Entries a model's cache keeps before it is cleared (`ReachModelBase._memo`).
CACHE_SIZE = 64

T = TypeVar("T")


class FitKeywords(TypedDict, total=False):
    """The keywords every model's ``fit`` takes as ``**options`` (`validate_fit`'s).

    Declared once, so that each ``fit`` forwards them unchanged and their defaults and
    checks live in `validate_fit` alone; a type checker still checks them at every call
    (PEP 692). Every key is optional; the defaults are `validate_fit`'s.

    Attributes
    ----------
    invariant_dims : sequence of int
        Translation-invariant state coordinates (default ``()``).
    input_halfwidth : float or array_like, shape (m,)
        Half-widths of the input zonotopes (default 0.01).
    order : float
        Reduction order of the tube sets (default 20).
    reduction : {"girard", "pca", "combastel"}
        Reduction method (default "girard").
    lipschitz : {"sound", "paper"}
        Form of the Lipschitz term (default "sound").
    sparse_data : {"refuse", "allow"}
        Fewer than `~zonoreach.datadriven.fitting.SAMPLES_PER_REGRESSOR` transitions per
        regressor with an estimated ``L``: a ValueError (default "refuse"), or the fit
        with a `~zonoreach.datadriven.fitting.SparseDataWarning` ("allow", an explicit
        opt-in: the tubes are then not guaranteed).
    """

    invariant_dims: Sequence[int]
    input_halfwidth: Any
    order: float
    reduction: str
    lipschitz: LipschitzForm
    sparse_data: SparseData


@dataclass(frozen=True, eq=False, kw_only=True)
class _FitOptions:
    """The validated fit options every reach model stores (`validate_fit`).

    The models' dataclasses derive from it, so these fields are declared once and keep
    the names of ``fit``'s keywords (keyword-only in the models' constructors).

    Attributes
    ----------
    invariant_dims : tuple of int
        Sorted, distinct translation-invariant state coordinates.
    input_halfwidth : ndarray, shape (m,)
        Half-widths of the input zonotopes ``U_j = <u_j, diag(input_halfwidth)>``, ``>= 0``.
    order : float
        Reduction order of the tube sets (at most ``order * n`` generators), ``>= 1``.
    reduction : str
        Reduction method ("girard", "pca" or "combastel").
    lipschitz : str
        ``"sound"`` or ``"paper"``.
    """

    invariant_dims: tuple[int, ...]
    input_halfwidth: FloatArray
    order: float
    reduction: str
    lipschitz: str

    def _options(self) -> dict[str, Any]:
        """Return the five options by name: keywords of a model's constructor or ``fit``."""
        return {f.name: getattr(self, f.name) for f in fields(_FitOptions)}


@dataclass(frozen=True, kw_only=True)
class FitSettings(_FitOptions):
    """The validated options every model's ``fit`` starts from (`validate_fit`).

    Attributes
    ----------
    n, m, T : int
        State and input dimension, number of transitions.
    rest : tuple of int
        The state coordinates not in ``invariant_dims`` (the state regressors).
    sparse_data : {"refuse", "allow"}
        What `_regression` does with sparse data (`validate_fit`); used by the fit only,
        not stored by the model.
    invariant_dims, input_halfwidth, order, reduction, lipschitz
        The options a model stores (``_options()`` returns them by name), as in
        `_FitOptions`.
    """

    n: int
    m: int
    T: int
    rest: tuple[int, ...]
    sparse_data: SparseData = "refuse"

    def _split(self, dataset: Dataset) -> tuple[FloatArray, FloatArray]:
        """Return the regressors ``Z`` (d, T) and the targets ``Y`` (n, T) of ``dataset``.

        ``Z = [X_minus[rest]; U_minus]`` with ``d = len(rest) + m`` (`Dataset.regressors`:
        a new array, which a model may normalise in place); ``Y`` is ``X_plus`` less
        ``X_minus`` on ``invariant_dims``: increments there, the next state elsewhere
        (SPEC.md §3b), so that a bound fitted on ``Z`` holds at any position.
        """
        inv = list(self.invariant_dims)
        Z = dataset.regressors(exclude_states=inv)
        Y = np.array(dataset.X_plus, dtype=float)
        Y[inv] -= dataset.X_minus[inv]
        return Z, Y

    def _regressor_names(self) -> list[str]:
        """Return the names of the rows of `_split`'s ``Z``: ``x<i>`` (i in rest), ``u<j>``."""
        return [f"x{i}" for i in self.rest] + [f"u{j}" for j in range(self.m)]

    def _regression(
        self,
        dataset: Dataset,
        W: Zonotope,
        Phi: FloatArray,
        Z: FloatArray,
        Y: FloatArray,
        names: Sequence[str],
        *,
        L: Any,
        delta: Any,
        min_dist: float | None,
        lipschitz_factor: float = 1.0,
    ) -> RegressionFit:
        """Return `zonoreach.datadriven.fitting.fit_regression` of ``Y`` on ``Phi``.

        With these settings' ``lipschitz`` and ``invariant_dims`` (tested on ``dataset``'s
        ``X_minus``) and ``dataset``'s trajectories as the held-out groups. ``Phi`` (p, T)
        are the feature values named ``names``, ``Z`` (d, T) the regressors in the metric
        of the estimates; ``L``, ``delta`` and ``min_dist`` are the user's (or None);
        ``lipschitz_factor`` the model's finite-sample factor of the estimated L. An
        estimated L on fewer than `~zonoreach.datadriven.fitting.SAMPLES_PER_REGRESSOR`
        transitions per regressor raises ValueError, or with ``sparse_data="allow"``
        warns (`~zonoreach.datadriven.fitting.check_density`, called by
        `~zonoreach.datadriven.fitting.fit_regression` after its structural checks, so
        that too few samples per coefficient or unexcited inputs are named first,
        and before any estimate is computed); a user's ``L`` is a
        statement and is not checked (a user's ``delta`` or finite-sample factor is not:
        neither says that the data resolve the residual's slope).

        Raises
        ------
        ValueError
            Sparse data with an estimated ``L`` and ``sparse_data="refuse"``, and every
            error of `~zonoreach.datadriven.fitting.fit_regression`.
        """
        inv = self.invariant_dims
        return fit_regression(
            Phi,
            Y,
            Z,
            W,
            names=names,
            lipschitz=self.lipschitz,
            groups=dataset.trajectory_ids,
            X_inv=dataset.X_minus[list(inv)],
            inv=inv,
            L=L,
            delta=delta,
            min_dist=min_dist,
            lipschitz_factor=lipschitz_factor,
            sparse_data=self.sparse_data,
        )


def validate_fit(
    dataset: Any,
    W: Any,
    *,
    invariant_dims: Any = DEFAULT_INVARIANT_DIMS,
    input_halfwidth: Any = 0.01,
    order: Any = 20.0,
    reduction: Any = "girard",
    lipschitz: Any = "sound",
    sparse_data: Any = "refuse",
) -> FitSettings:
    """Return the options of a model's ``fit`` validated (the prologue every fit shares).

    Every model's ``fit`` takes these six keywords as ``**options`` (`FitKeywords`) and
    passes them here unchanged: their defaults and checks are written only here.

    Parameters
    ----------
    dataset : Dataset
    W : Zonotope
        Noise set of the state dimension.
    invariant_dims : sequence of int
        State indices in ``[0, n)`` (duplicates are merged).
    input_halfwidth : float or array_like, shape (m,)
        Finite, ``>= 0``.
    order : float
        A finite number ``>= 1``.
    reduction : {"girard", "pca", "combastel"}
    lipschitz : {"sound", "paper"}
    sparse_data : {"refuse", "allow"}
        Whether a fit that estimates ``L`` refuses data with fewer than
        `~zonoreach.datadriven.fitting.SAMPLES_PER_REGRESSOR` transitions per regressor
        (a ValueError, the default) or fits them with a warning (`FitKeywords`).

    Returns
    -------
    FitSettings

    Raises
    ------
    TypeError
        ``dataset`` not a Dataset, ``W`` not a Zonotope, ``order`` not a number,
        ``invariant_dims`` not a sequence of integers.
    ValueError
        A dimension mismatch or an option out of range (the message names it).

    Examples
    --------
    >>> import numpy as np
    >>> from zonoreach.sets import Zonotope
    >>> data = Dataset(np.zeros((3, 4)), np.ones((3, 4)), np.zeros((1, 4)))
    >>> s = validate_fit(data, Zonotope.box(np.zeros(3), np.ones(3)), invariant_dims=[1, 0, 1])
    >>> s.invariant_dims, s.rest, s.input_halfwidth
    ((0, 1), (2,), array([0.01]))
    >>> validate_fit(data, Zonotope.box(np.zeros(3), np.ones(3)), order=0.5)
    Traceback (most recent call last):
    ...
    ValueError: order must be >= 1, got 0.5
    """
    if not isinstance(dataset, Dataset):
        raise TypeError(f"dataset must be a Dataset, got {type(dataset).__name__}")
    if not isinstance(W, Zonotope):
        raise TypeError(f"W must be a Zonotope, got {type(W).__name__}")
    n, m, T_ = dataset.n_states, dataset.n_inputs, dataset.n_samples
    if W.dim != n:
        raise ValueError(f"W must have dimension {n} (the state dimension), got {W.dim}")
    if lipschitz not in ("sound", "paper"):
        raise ValueError(f"lipschitz must be 'sound' or 'paper', got {lipschitz!r}")
    check_sparse_data(sparse_data)
    if reduction not in REDUCTION_METHODS:
        raise ValueError(f"reduction must be one of {REDUCTION_METHODS}, got {reduction!r}")
    if isinstance(order, bool) or not isinstance(order, (int, float, np.integer, np.floating)):
        raise TypeError(f"order must be a number, got {type(order).__name__}")
    if not np.isfinite(order) or order < 1:
        raise ValueError(f"order must be >= 1, got {order}")
    inv = state_indices(invariant_dims, "invariant_dims", n)
    eps_u = as_vector(input_halfwidth, "input_halfwidth")
    if eps_u.shape[0] not in (1, m):
        raise ValueError(
            f"input_halfwidth must be a number or have length {m}, got {eps_u.shape[0]}"
        )
    if np.any(eps_u < 0):
        raise ValueError("input_halfwidth must be >= 0")
    check_wrapped_angles(dataset.X_minus, dataset.X_plus)
    return FitSettings(
        n=n,
        m=m,
        T=T_,
        invariant_dims=inv,
        rest=tuple(i for i in range(n) if i not in inv),
        input_halfwidth=readonly(np.broadcast_to(eps_u, (m,)).copy()),
        order=float(order),
        reduction=str(reduction),
        lipschitz=str(lipschitz),
        sparse_data="allow" if sparse_data == "allow" else "refuse",
    )


def state_indices(dims: Any, name: str, n: int, *, keep_order: bool = False) -> tuple[int, ...]:
    """Return state indices ``dims`` as a tuple (sorted and distinct unless ``keep_order``).

    Raises
    ------
    TypeError
        ``dims`` is not a sequence of integers.
    ValueError
        An index outside ``[0, n)``.
    """
    if isinstance(dims, (str, bytes)) or not isinstance(dims, (Sequence, np.ndarray)):
        raise TypeError(f"{name} must be a sequence of integers, got {type(dims).__name__}")
    out: list[int] = []
    for i in dims:
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"{name} must contain integers, got {i!r}")
        if not 0 <= int(i) < n:
            raise ValueError(f"{name} must lie in [0, {n}), got {list(dims)}")
        out.append(int(i))
    return tuple(out) if keep_order else tuple(sorted(set(out)))


@dataclass(frozen=True, eq=False)
class CoverageSpec:
    """What `ReachModelBase.coverage` needs of a model (built once per model).

    Attributes
    ----------
    regressor_dims : tuple of int
        State coordinates among the regressors.
    input_halfwidth : ndarray, shape (m,)
    regressor_lo, regressor_hi : ndarray, shape (d,)
        Box hull of the regressor samples (for the reported excess).
    tolerance : float
        Largest local covering radius of a covered step.
    clip_dims : tuple of int
        Heading coordinates clipped to [-1, 1] for the excess (empty: none).
    input_gap : ndarray, shape (m,)
        Tolerance of the nominal inputs against the data's input range.
    samples : ndarray, shape (d, T) or None
        Regressor samples for the local covering radius (None: not measured, the
        box-hull excess decides).
    max_cells : int
        Cell budget of the local covering bound.
    scale : ndarray, shape (d,), or None
        The diagonal ``Lambda`` of the regressor metric: covering radii are measured as
        ``||Lambda (z - z')||_2`` (the samples and the step boxes are scaled by it before
        the search). None: the identity.
    """

    regressor_dims: tuple[int, ...]
    input_halfwidth: FloatArray
    regressor_lo: FloatArray
    regressor_hi: FloatArray
    tolerance: float
    clip_dims: tuple[int, ...]
    input_gap: FloatArray
    samples: FloatArray | None
    max_cells: int = MAX_CELLS
    scale: FloatArray | None = None

    def tree(self) -> Any:
        """Return a k-d tree of the samples in the metric's coordinates ``Lambda z``
        (None without samples)."""
        if self.samples is None:
            return None
        points = np.asarray(self.samples, dtype=float)
        if self.scale is not None:
            points = points * np.asarray(self.scale, dtype=float)[:, None]
        return cKDTree(points.T)


class ReachModelBase:
    """Base class of the reach models: coverage, caching and capabilities written once.

    A model derives from it and provides ``n_states``, ``reach(R0, plan)`` and
    ``center_jacobians(centers, plan)``, whose contracts (parameters, shapes, errors) are
    documented here once. Models whose attributes follow the common names
    (``invariant_dims``, ``unit_dims``, ``input_halfwidth``, ``regressor_lo``,
    ``regressor_hi``, ``samples``, ``coverage_radius``, ``input_gap``; optionally
    ``max_cells``) get `n_inputs`, `regressor_dims` and `coverage` for free; others
    override `_coverage_spec`.

    Attributes
    ----------
    capabilities : frozenset of str
        Optional abilities the safety filter may use (class attribute; see
        `zonoreach.datadriven.reach.ReachModel`). Known: ``"plan_box"``.
    """

    #: Optional abilities beyond `zonoreach.datadriven.ReachModel` (none by default).
    capabilities: ClassVar[frozenset[str]] = frozenset()

    # ------------------------------------------------------------------ interface
    @property
    def n_states(self) -> int:
        """State dimension n."""
        raise NotImplementedError(f"{type(self).__name__} must define n_states")

    @property
    def n_inputs(self) -> int:
        """Input dimension m (the length of ``input_halfwidth``)."""
        me: Any = self
        return int(me.input_halfwidth.shape[0])

    @property
    def regressor_dims(self) -> tuple[int, ...]:
        """State coordinates used as regressors (those not in ``invariant_dims``)."""
        me: Any = self
        return tuple(i for i in range(self.n_states) if i not in me.invariant_dims)

    def reach(self, R0: Zonotope, plan: Any) -> ReachTube:
        """Return the reach tube of ``plan`` from the initial set ``R0``.

        The contract every model's ``reach`` keeps (`zonoreach.datadriven.ReachModel`);
        each model says what else its tube holds (generators, ``model``, ``jacobians``).

        Parameters
        ----------
        R0 : Zonotope
            Initial set in R^n, e.g. ``Zonotope.box(x_k, eps_x0)``.
        plan : array_like, shape (N, m)
            Nominal inputs; step j uses ``U_j = <plan[j], diag(input_halfwidth)>``.

        Returns
        -------
        ReachTube
            ``N + 1`` sets ``R_0 = R0, R_1, .., R_N`` with their centres, the centre
            Jacobians and the tube's coverage by the data.

        Raises
        ------
        TypeError
            ``R0`` is not a Zonotope.
        ValueError
            ``R0`` of the wrong dimension, or ``plan`` of the wrong shape or not finite.
        """
        raise NotImplementedError(f"{type(self).__name__} must define reach")

    def _check_initial(self, R0: Any) -> None:
        """Raise the errors of `reach` for an initial set that is not a Zonotope in R^n."""
        if not isinstance(R0, Zonotope):
            raise TypeError(f"R0 must be a Zonotope, got {type(R0).__name__}")
        if R0.dim != self.n_states:
            raise ValueError(f"R0 must have dimension {self.n_states}, got {R0.dim}")

    def center_jacobians(self, centers: Any, plan: Any) -> FloatArray:
        """Return ``J[k, h] = dc_k/du_h`` at the tube centres, shape (N + 1, N, n, m).

        The one signature of every model (an affine model's Jacobians do not depend on
        where they are taken, so it accepts None for ``centers``).

        Parameters
        ----------
        centers : array_like, shape (N + 1, n), or None
            Linearisation points (the tube centres); models whose Jacobians do not
            depend on them (affine) accept None, and check the shape when given.
        plan : array_like, shape (N, m)
            Nominal inputs.

        Returns
        -------
        ndarray, shape (N + 1, N, n, m)
            Zero for ``h >= k`` (a centre does not depend on later inputs).

        Raises
        ------
        ValueError
            On wrong shapes or non-finite entries.
        """
        raise NotImplementedError(f"{type(self).__name__} has no center_jacobians")

    # ------------------------------------------------------------------ caching
    @property
    def _cache(self) -> dict[Any, Any]:
        """The model's cache (`_memo`); clear it to time a cold call."""
        store: dict[Any, Any] | None = self.__dict__.get("_memo_store")
        if store is None:
            store = {}
            object.__setattr__(self, "_memo_store", store)
        return store

    def _memo(self, key: Any, build: Callable[[], T], size: int = CACHE_SIZE) -> T:
        """Return the cached value of ``key``, building it with ``build()`` on a miss.

        One bounded dict per instance (cleared when full), outside the dataclass fields,
        so `dataclasses.replace` gives the new model an empty cache.
        """
        store = self._cache
        hit = store.get(key, _MISSING)
        if hit is not _MISSING:
            return hit  # type: ignore[no-any-return]
        value = build()
        if len(store) >= size:
            store.clear()
        store[key] = value
        return value

    # ------------------------------------------------------------------ coverage
    def _coverage_spec(self) -> CoverageSpec:
        """Return the model's `CoverageSpec` from the common attribute names."""
        me: Any = self
        return CoverageSpec(
            regressor_dims=self.regressor_dims,
            input_halfwidth=me.input_halfwidth,
            regressor_lo=me.regressor_lo,
            regressor_hi=me.regressor_hi,
            tolerance=float(me.coverage_radius),
            clip_dims=tuple(me.unit_dims),
            input_gap=me.input_gap,
            samples=me.samples,
            max_cells=int(getattr(me, "max_cells", MAX_CELLS)),
        )

    def _spec(self) -> tuple[CoverageSpec, Any]:
        return self._memo(("coverage-spec",), lambda: _with_tree(self._coverage_spec()))

    def coverage(self, sets: Sequence[Zonotope], plan: Any) -> Any:
        """Return where the tube ``sets`` of ``plan`` leave the data (fail-closed).

        Parameters
        ----------
        sets : sequence of Zonotope
            Tube sets ``R_0 .. R_N`` in R^n.
        plan : array_like, shape (N, m)
            Nominal inputs of the tube.

        Returns
        -------
        TubeCoverage
            Covered when every step's regressor box ``R_j x U_j`` lies within the
            model's tolerance of the samples (local covering radius) and every nominal
            input inside the data's input range.

        Examples
        --------
        >>> import numpy as np
        >>> from zonoreach.sets import Zonotope
        >>> model = linear_model  # LipschitzReach of a 2-D linear system (src/conftest.py)
        >>> plan = np.full((3, 1), 0.5)
        >>> model.coverage([Zonotope.point([5.0, 0.0])] * 4, plan).covered
        False
        >>> model.coverage(model.reach(Zonotope.point([0.0, 0.0]), plan).sets, plan).covered
        True
        >>> model.coverage(model.reach(Zonotope.point([0.0, 0.0]), plan).sets, plan + 2).covered
        False
        """
        from zonoreach.datadriven.reach import as_plan, set_boxes

        C, radii = set_boxes(sets)
        return self._coverage_of(C, radii, as_plan(plan, self.n_inputs))

    def _coverage_of(
        self,
        C: FloatArray,
        radii: FloatArray,
        P: FloatArray,
        *,
        step_radius: FloatArray | None = None,
    ) -> Any:
        """Return the `TubeCoverage` of box hulls ``C +- radii`` (N + 1, n) under ``P``."""
        from zonoreach.datadriven.reach import step_boxes, tube_coverage

        spec, tree = self._spec()
        N = min(P.shape[0], C.shape[0] - 1)
        if step_radius is None and tree is not None:
            lo, hi = step_boxes(C, radii, P[:N], spec.regressor_dims, spec.input_halfwidth)
            if spec.scale is not None:  # the boxes in the metric's coordinates
                lo, hi = lo * spec.scale, hi * spec.scale
            step_radius = np.array(
                [_covering_bound(tree, lo[j], hi[j], spec.max_cells) for j in range(N)]
            )
        return tube_coverage(
            C,
            radii,
            P,
            spec.regressor_dims,
            spec.input_halfwidth,
            spec.regressor_lo,
            spec.regressor_hi,
            spec.tolerance,
            spec.clip_dims,
            step_radius=step_radius,
            input_gap=spec.input_gap,
        )


@dataclass(frozen=True, eq=False, kw_only=True)
class _FittedReach(ReachModelBase, _FitOptions):
    """The base of the models fitted with `validate_fit`'s options, stored as fields.

    `LipschitzReach`, `LiftedReach` and `LocalReach` derive from it: their ``fit`` passes
    ``**settings._options()`` to the constructor, so ``model.order`` and the other four
    options are the validated values (`_FitOptions`).
    """


@dataclass(frozen=True, eq=False, kw_only=True)
class _FittedBound(_FittedReach):
    """The data of the one-step bound that `LipschitzReach` and `LiftedReach` share,
    declared once (keyword-only fields; each model's docstring lists them).

    The noise set ``W`` and the model-error set ``Z_L``, the Lipschitz constants ``L``
    and covering radius ``delta``, the regressor samples and their box hull, the residual
    bounds, the coverage tolerance, the input gaps and the held-out margin.
    """

    W: Zonotope
    Z_L: Zonotope
    L: FloatArray
    delta: float
    regressor_lo: FloatArray
    regressor_hi: FloatArray
    residual_lo: FloatArray
    residual_hi: FloatArray
    samples: FloatArray
    coverage_radius: float
    input_gap: FloatArray
    margin: FloatArray


_MISSING = object()


def _with_tree(spec: CoverageSpec) -> tuple[CoverageSpec, Any]:
    return spec, spec.tree()

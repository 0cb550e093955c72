"""Tighter data-driven reach tubes: a fit in lifted features with affine arithmetic (SPEC §3.5b).

The affine model of `zonoreach.datadriven.reach` fits ``x_+ ≈ a + M_x x + M_u u``. For a
mobile robot the increments are bilinear (``v cos psi``, ``omega sin psi``, ...), so one
global affine fit leaves a large residual and a large Lipschitz constant of that residual,
and both enter every step of the tube. `LiftedReach` fits the same data in monomial
features ``phi(z)`` of the regressors ``z = [x_rest; u]`` instead:

    ``x_+ = S x + M phi(z) + r(z) + w``

(``S`` the identity on the translation-invariant coordinates, SPEC.md §3b), and bounds the
residual ``r`` by a residual box ``Z_L`` at the samples and ``Z_eps = <0, diag(L_i rho)>``
with ``L_i`` the Lipschitz constant of ``r_i`` and ``rho`` a bound on the distance from the
query set to its nearest sample. Features are monomials
given as index tuples into ``z`` (``()`` = 1, ``(i,)`` = ``z_i``, ``(i, j)`` = ``z_i z_j``,
and so on for any degree).

Reach step
----------
With ``R_j x U_j`` written as affine forms ``z = z_0 + G_z xi`` (``xi in [-1, 1]^q``),
`enclose_features` encloses ``phi(R_j x U_j)`` by affine arithmetic: linear features are
exact; a product of two affine forms ``(a_0 + a.xi)(b_0 + b.xi)`` is
``a_0 b_0 + (a_0 b + b_0 a).xi`` plus the quadratic remainder ``sum_ij a_i b_j xi_i xi_j``,
which is enclosed by one new independent generator per product feature (see
`enclose_features` for the bound; monomials of higher degree multiply factor by factor).
The lifted set shares ``xi`` with ``R_j``, so
``R_{j+1} = S R_j + M phi(R_j x U_j) ⊕ W ⊕ Z_L ⊕ Z_eps`` keeps the correlation between the
state and its features, and is reduced to the configured order.

Residual bounds (the noise counted once)
----------------------------------------
A residual ``e_i = y_i - M phi(z_i) = r(z_i) + w_i`` holds a noise draw. Given that every
draw lies in the box ``[w_lo, w_hi]`` of W and that ``|r_k(z) - r_k(z')| <= L_k |z - z'|``,
each sample bounds ``r`` at the others, and
`zonoreach.datadriven.fitting.residual_bounds` intersects these bounds over the nearest
samples: ``r(z_j) in [D_j, U_j]``, narrower than ``[e_j - w_hi, e_j - w_lo]``. A query
``z`` within ``rho`` of its nearest sample ``z_j`` has ``r(z) in [D_j - L rho, U_j + L rho]``,
so each step adds W once. With ``local_delta`` (the default) the step's ``Z_L`` is the
hull of ``[D_j, U_j]`` over the samples within ``rho`` of its regressor box
(`local_residual_hull`), widened by the held-out ``local_margin`` and met with the global
hull (``Z_L`` of the model, with ``margin``); the centre moves by the hull's midpoint.

Heading normalisation
---------------------
The robots read their heading as ``psi = atan2(sin, cos)``: the data's heading vectors lie
on the unit circle, but an initial box ``R_0`` holds vectors off it, where the data say
nothing about the residual (a Lipschitz constant measured along the circle does not bound
it across). With ``unit_dims`` the heading vector is normalised in the fit and in every
step (linearised with exact error bounds, `LiftedReach.regressor_form`), so the data and
the query sets lie on the same manifold. The linearisation keeps only the tangential part
of each set's heading, so errors across the circle do not accumulate over the steps.

Local covering radius
---------------------
The global covering radius ``delta`` (largest nearest-neighbour distance among the
samples) is an estimate, not a bound, of how far a query point can be from the data. For
the query set of one step, `local_covering_radius` gives a bound (given the samples) on
``sup_{z in Q} min_i ||z - z_i||`` over the box hull ``Q`` of ``R_j x U_j`` in regressor
space, which is small where data is dense and honest (large) where it is not.

Once a tube is known to be uncovered (a step's radius above the coverage tolerance, or a
nominal input outside the data's range: `TubeCoverage.covered` is False whatever
follows), `LiftedReach.reach` bounds the later steps' radii by the cheaper
``min_i max_{z in Q} ||z - z_i||`` (the distance from the best sample to its farthest
corner of ``Q``, `_corner_bound`): an upper bound of the local covering radius, so
their Lipschitz terms and local residual hulls stay sound, but looser. A covered tube
never takes it and is computed exactly as before.

Regressor metric
----------------
Every regressor distance of the bound (``L``, the covering radii, the residual bounds'
neighbours, the local hull, coverage) is ``||Lambda (z - z')||_2`` with the diagonal
``Lambda = diag(regressor_scale)``: the identity by default, given, or chosen at fit
time (``regressor_scale="auto"``, `zonoreach.datadriven.fitting.choose_regressor_scale`,
opt-in: the docs' guarantee page says why): the samples are stored scaled
in the k-d tree and the covering search, and each step's regressor box is scaled by
``Lambda`` before the covering search and the local hull (in the NumPy engine and in
the compiled kernel alike). The features and the tube's sets are in the unscaled ``z``.

Tubes of this model depend on the plan beyond a translation: `ReachTube` has
``plan_invariant_generators=False``, ``model=None``, and Jacobians from the centre-only
chain rule (SPEC.md §3.5b).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from zonoreach._validation import (
    FloatArray,
    as_bool,
    as_matrix,
    as_positive_int,
    as_real_scalar,
    as_vector,
    readonly,
)
from zonoreach.datadriven import _kernels
from zonoreach.datadriven.base import (
    CoverageSpec,
    FitKeywords,
    _FittedBound,
    validate_fit,
)
from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.estimates import (
    MAX_CELLS,
    _covering_bound,
    local_covering_radius,
)
from zonoreach.datadriven.fitting import (
    SCALE_BOX,
    _lipschitz,
    check_heading_normalisation,
    choose_regressor_scale,
    default_features,
    find_heading,
    heading_norm_verdict,
    spacing_factor,
)
from zonoreach.datadriven.reach import (
    PlanBoxTube,
    ReachTube,
    TubeCoverage,
    _input_excess,
    _unit_dims,
    as_plan,
    input_gaps,
)
from zonoreach.sets import Interval, Zonotope
from zonoreach.sets.reduction import girard_kept as _girard_kept
from zonoreach.sets.reduction import merge_axis_aligned, reduce_generators

if TYPE_CHECKING:
    from typing_extensions import Unpack

__all__ = [
    "BICYCLE_FEATURES",
    "UNICYCLE_CUBIC_FEATURES",
    "UNICYCLE_FEATURES",
    "FeatureEnclosure",
    "LiftedReach",
    "enclose_features",
    "feature_matrix",
    "local_covering_radius",
]

Feature = tuple[int, ...]

UNICYCLE_FEATURES: tuple[Feature, ...] = (
    (),
    (0,),
    (1,),
    (2,),
    (3,),
    (2, 0),
    (2, 1),
    (3, 0),
    (3, 1),
)
"""Features of the unicycle with regressors ``z = [cos psi, sin psi, v, omega]`` (indices
0..3, positions left out as translation invariant): ``1, c, s, v, omega, v c, v s,
omega c, omega s``. These span the first-order Taylor terms of the exact arc
(``dp ≈ v dt (c, s)``, ``(c, s)_+ ≈ (c, s) + omega dt (-s, c)``)."""

UNICYCLE_CUBIC_FEATURES: tuple[Feature, ...] = UNICYCLE_FEATURES + (
    (2, 3, 0),
    (2, 3, 1),
    (3, 3, 0),
    (3, 3, 1),
)
"""The unicycle's features plus the second-order Taylor terms of the arc, ``v omega c``,
``v omega s`` (position) and ``omega^2 c``, ``omega^2 s`` (heading): residuals at the
noise level and tubes about 20 % smaller in area after 10 steps."""

BICYCLE_FEATURES: tuple[Feature, ...] = UNICYCLE_FEATURES + (
    (2, 3, 0),
    (2, 3, 1),
    (2, 2, 3, 0),
    (2, 2, 3, 1),
    (2, 3, 3, 3, 0),
    (2, 3, 3, 3, 1),
    (2, 2, 3, 3, 0),
    (2, 2, 3, 3, 1),
)
"""Features of the kinematic bicycle with ``z = [cos psi, sin psi, v, steering]``: the
turn per step is ``theta = v tan(delta) dt / L`` (up to 0.12 rad for the JetRacer-like
defaults), so with ``tan(delta) ≈ delta + delta^3 / 3`` the heading update
``(c, s)_+ ≈ (c, s) + theta (-s, c) - theta^2 (c, s) / 2`` and the position increment
``v dt ((c, s) + theta (-s, c) / 2)`` need ``v delta``, ``v^2 delta``,
``v delta^3`` and ``v^2 delta^2`` times ``c`` and ``s``. With `UNICYCLE_FEATURES`
(``delta`` for ``omega``) the heading residual is about 300 times larger, with only
``v delta c`` and ``v delta s`` added still 30 times (600 samples)."""

#: Generator entries smaller than this (in absolute value, state units) are moved into an
#: axis-aligned box at least this wide: LP solvers drop such entries from the constraint
#: matrix (HiGHS warns below 1e-9), and the box keeps the set an outer approximation.
TINY = 1e-9

#: The first-order (correlated) normalisation is kept while its box hull is at most this
#: factor wider than the exact box hull of the arc; wider, the arc's box is used.
ARC_SLACK = 1.5


# ---------------------------------------------------------------------- features
def _check_scale(scale: Any, d: int, name: str = "regressor_scale") -> FloatArray:
    """Return ``scale`` as a read-only (d,) array of positive finite floats, or raise."""
    if isinstance(scale, (str, bytes)):
        raise TypeError(f"{name} must be 'auto' or an array of {d} positive numbers")
    arr = as_vector(scale, name, d)
    if not np.all(arr > 0.0):
        raise ValueError(f"{name} must be positive (one scale per regressor), got {arr}")
    return readonly(arr.copy())


def _scale_repr(scale: FloatArray | None) -> str:
    """``", regressor_scale=(...)"`` for `LiftedReach.__repr__` ("" for the identity)."""
    if scale is None:
        return ""
    return ", regressor_scale=(" + ", ".join(f"{v:.3g}" for v in scale.tolist()) + ")"


def _check_features(features: Any, d: int) -> tuple[Feature, ...]:
    if isinstance(features, (str, bytes)) or not isinstance(features, Sequence):
        raise TypeError(
            f"features must be a sequence of index tuples, got {type(features).__name__}"
        )
    out: list[Feature] = []
    for f in features:
        if isinstance(f, (str, bytes)) or not isinstance(f, Sequence):
            raise TypeError(f"features must contain index tuples, got {f!r}")
        idx: list[int] = []
        for i in f:
            if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
                raise TypeError(f"features: indices must be integers, got {i!r} in {f!r}")
            if not 0 <= int(i) < d:
                raise ValueError(
                    f"features: index {int(i)} in {tuple(f)} is outside [0, {d}) "
                    f"(the regressor dimension)"
                )
            idx.append(int(i))
        out.append(tuple(idx))
    if not out:
        raise ValueError("features must not be empty")
    canon = [tuple(sorted(f)) for f in out]
    if len(set(canon)) != len(canon):
        raise ValueError(f"features must be distinct monomials, got {out}")
    return tuple(out)


def feature_matrix(features: Sequence[Sequence[int]], Z: Any) -> FloatArray:
    """Return the feature values ``Phi[k, t] = prod_{i in features[k]} Z[i, t]``, shape (p, T).

    Parameters
    ----------
    features : sequence of tuple of int
        Monomials as index tuples: ``()`` is the constant 1, ``(i,)`` is ``z_i``,
        ``(i, j)`` is ``z_i z_j`` (repeated indices give powers).
    Z : array_like, shape (d, T)
        Regressor samples, one per column.

    Returns
    -------
    ndarray, shape (p, T)

    Raises
    ------
    ValueError, TypeError
        Bad shapes, NaN/inf, or feature indices outside ``[0, d)``.

    Examples
    --------
    >>> feature_matrix([(), (0,), (0, 1), (1, 1)], [[2.0, 3.0], [5.0, 7.0]])
    array([[ 1.,  1.],
           [ 2.,  3.],
           [10., 21.],
           [25., 49.]])
    """
    Zm = as_matrix(Z, "Z")
    feats = _check_features(features, Zm.shape[0])
    return _feature_values(feats, Zm)


def _feature_values(features: tuple[Feature, ...], Z: FloatArray) -> FloatArray:
    out = np.ones((len(features), Z.shape[1]))
    # One row per feature (p is small); each row is a vectorised product over samples.
    for k, f in enumerate(features):
        for i in f:
            out[k] *= Z[i]
    return out


def _feature_gradients(features: tuple[Feature, ...], z: FloatArray) -> FloatArray:
    """Return ``D[k, l] = d phi_k / d z_l`` at one point z, shape (p, d)."""
    D = np.zeros((len(features), z.shape[0]))
    for k, f in enumerate(features):  # p small; product rule over the factors of f
        for pos, i in enumerate(f):
            rest = f[:pos] + f[pos + 1 :]
            D[k, i] += float(np.prod(z[list(rest)])) if rest else 1.0
    return D


@dataclass(frozen=True)
class FeatureEnclosure:
    """Affine-arithmetic enclosure of ``phi`` over ``{z_0 + G_z xi : xi in [-1, 1]^q}``.

    For every ``xi`` there is an ``eta in [-1, 1]^p`` with
    ``phi(z_0 + G_z xi) = center + generators xi + diag(remainder) eta``.

    Attributes
    ----------
    center : ndarray, shape (p,)
    generators : ndarray, shape (p, q)
        Linear part, in the same symbols ``xi`` as ``G_z`` (keeps correlations).
    remainder : ndarray, shape (p,)
        Half-widths of the independent remainder of each feature (0 for degree <= 1).

    Examples
    --------
    >>> enc = enclose_features([(0,), (0, 1)], [1.0, 2.0], [[0.5, 0.0], [0.0, 0.5]])
    >>> enc.generators, enc.remainder      # z_0, and z_0 z_1 = 2 + xi_0 + 0.5 xi_1 + ...
    (array([[0.5, 0. ],
           [1. , 0.5]]), array([0.  , 0.25]))
    """

    center: FloatArray
    generators: FloatArray
    remainder: FloatArray

    def zonotope(self) -> Zonotope:
        """Return ``<center, [generators, diag(remainder)]>`` (zero remainders dropped).

        Returns
        -------
        Zonotope
            Dimension p (one coordinate per feature), ``q`` + (nonzero remainders)
            generators; it contains ``phi(z)`` for every z of the enclosed set.

        Examples
        --------
        >>> enc = enclose_features([(0, 0)], [1.0], [[0.5]])      # z^2 for z in [0.5, 1.5]
        >>> enc.zonotope().interval()
        Interval(dim=1, lo=[0.0], hi=[2.25])
        """
        R = np.diag(self.remainder)[:, self.remainder > 0]
        return Zonotope(self.center, np.concatenate([self.generators, R], axis=1))


def enclose_features(
    features: Sequence[Sequence[int]], center: Any, generators: Any
) -> FeatureEnclosure:
    """Return an affine-arithmetic enclosure of the monomials ``phi`` over a zonotope.

    The zonotope ``<z_0, G_z>`` is read as affine forms ``z_i = z_0i + G_z[i] . xi``. A
    monomial is the product of its factors, multiplied in order. Multiplying an affine
    form ``a_0 + a . xi + r_a eta_a`` (``eta_a`` its private remainder symbol) by a factor
    ``b_0 + b . xi`` gives ``a_0 b_0 + (a_0 b + b_0 a) . xi`` plus

    * ``sum_i a_i b_i xi_i^2``: each term lies in ``[min(0, a_i b_i), max(0, a_i b_i)]``,
      so the centre moves by ``sum_i a_i b_i / 2`` and the radius grows by
      ``sum_i |a_i b_i| / 2``;
    * ``sum_{i<j} (a_i b_j + a_j b_i) xi_i xi_j``: radius ``sum_{i<j} |a_i b_j + a_j b_i|``
      (at most ``sum_{i != j} |a_i b_j|``);
    * ``r_a eta_a (b_0 + b . xi)``: radius ``r_a (|b_0| + sum_j |b_j|)``.

    All of it becomes one new independent symbol per feature, of half-width
    ``remainder[k]``. Cost O(p q^2) per factor, vectorised over the features.

    Parameters
    ----------
    features : sequence of tuple of int
        Monomials (see `feature_matrix`).
    center : array_like, shape (d,)
    generators : array_like, shape (d, q)

    Returns
    -------
    FeatureEnclosure

    Raises
    ------
    ValueError, TypeError
        ``center`` or ``generators`` of the wrong shape or not finite, or ``features``
        that `feature_matrix` refuses for ``d`` regressors.

    Examples
    --------
    >>> enc = enclose_features([(0, 0)], [1.0], [[0.5]])     # (1 + 0.5 xi)^2, xi in [-1, 1]
    >>> enc.center, enc.generators, enc.remainder            # 1.125 + xi + 0.125 eta
    (array([1.125]), array([[1.]]), array([0.125]))
    """
    z0 = as_vector(center, "center")
    Gz = as_matrix(generators, "generators", rows=z0.shape[0])
    feats = _check_features(features, z0.shape[0])
    c, G, r = _enclose(feats, z0, Gz)
    return FeatureEnclosure(center=readonly(c), generators=readonly(G), remainder=readonly(r))


def _enclose(
    features: tuple[Feature, ...], z0: FloatArray, Gz: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    p, q = len(features), Gz.shape[1]
    c = np.ones(p)
    G = np.zeros((p, q))
    r = np.zeros(p)
    deg = np.array([len(f) for f in features])
    one = deg == 1
    if np.any(one):
        idx = np.array([f[0] for f in features if len(f) == 1])
        c[one] = z0[idx]
        G[one] = Gz[idx]
    multi = np.flatnonzero(deg >= 2)
    if multi.size == 0:
        return c, G, r
    # Fold the factors left to right, all features of the current degree at once.
    first = np.array([features[k][0] for k in multi])
    a0, A, ra = z0[first].copy(), Gz[first].copy(), np.zeros(multi.size)
    for pos in range(1, int(deg.max())):
        act = np.flatnonzero(deg[multi] > pos)
        fac = np.array([features[multi[k]][pos] for k in act])
        b0, B = z0[fac], Gz[fac]
        a0k, Ak, rak = a0[act], A[act], ra[act]
        diag = Ak * B  # a_i b_i
        absA, absB = np.abs(Ak), np.abs(B)
        # sum_{i != j} |a_i| |b_j|, equal to the tighter sum_{i<j} |a_i b_j + a_j b_i| when
        # the factors share no symbol (e.g. heading times a fresh input): then one of the
        # two products is zero for every pair.
        off = absA.sum(axis=1) * absB.sum(axis=1) - (absA * absB).sum(axis=1)
        shared = np.flatnonzero(np.any((Ak != 0) & (B != 0), axis=1))
        if shared.size:
            # O(q^2) only for correlated factors: half the off-diagonal mass of the
            # symmetrised products, whose diagonal is 2 a_i b_i.
            prod = Ak[shared, :, None] * B[shared, None, :]
            sym = np.abs(prod + prod.transpose(0, 2, 1)).sum(axis=(1, 2))
            off[shared] = 0.5 * sym - np.abs(diag[shared]).sum(axis=1)
        off = np.maximum(off, 0.0)
        rad = 0.5 * np.abs(diag).sum(axis=1) + off + rak * (np.abs(b0) + np.abs(B).sum(axis=1))
        a0[act] = a0k * b0 + 0.5 * diag.sum(axis=1)
        A[act] = a0k[:, None] * B + b0[:, None] * Ak
        ra[act] = rad
    c[multi], G[multi], r[multi] = a0, A, ra
    return c, G, r


def _normalize_form(a: FloatArray, Ga: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return an enclosure of ``g(z) = z / ||z||_2`` over the 2-D zonotope ``<a, Ga>``.

    Returns ``(c, Gc, E)``: for every ``xi`` there is ``eta in [-1, 1]^2`` with
    ``g(a + Ga xi) = c + Gc xi + E eta`` (``E`` of shape (2, 2)).

    Linear form (keeps the correlation with ``xi``): in the frame of ``n = a / ||a||`` and
    its tangent ``t``, write ``z = (||a|| + h_n) n + h_t t`` with ``|h_n| <= H`` and
    ``|h_t| <= T`` (the box hull of ``<0, Ga>`` in that frame) and ``phi`` the angle of z
    from n, ``|phi| <= phi_max = atan(T / (||a|| - H))``. Then exactly

    * ``n . g(z) = cos(phi)``, within ``1 - cos(phi_max)`` of 1;
    * ``t . g(z) = h_t / ||z||``, within ``T max(1/R_lo - 1/||a||, 1/||a|| - 1/R_hi)`` of
      the linear ``h_t / ||a||``, where ``R_lo = ||a|| - H <= ||z|| <= R_hi =
      sqrt((||a|| + H)^2 + T^2)``;

    so ``c = n``, ``Gc = t t^T Ga / ||a||`` and the columns of ``E`` are n and t scaled by
    those two errors. The radial error is second order in the angle and is projected out
    again by the next step's ``t t^T``; the tangential one is third order for thin sets.
    (The radial interval ``[cos(phi_max) - 1, 0]`` is widened to be symmetric, so that the
    centre stays ``g(a)`` and the centre-only Jacobians are exact.)

    When that form's box hull is more than `ARC_SLACK` times wider (summed over both
    coordinates) than the box hull of the arc ``g(<a, Ga>)``, or ``H >= ||a|| / 2``, the
    box hull of the arc is returned instead (``Gc = 0``, no correlation): the angles of a
    convex set that does not contain the origin span less than pi and are extreme at its
    vertices; a set around the origin gets ``[-1, 1]^2``. The arc is only computed when
    needed: every point of the linear image is within ``sum |E|`` (per coordinate) of the
    arc, so the arc's box is at least ``lin - sum |E|`` wide.
    """
    rho0 = float(np.linalg.norm(a))
    nvec = a / rho0
    if not np.any(Ga):
        return nvec, np.zeros_like(Ga), np.zeros((2, 2))
    tvec = np.array([-nvec[1], nvec[0]])
    tang = tvec @ Ga
    _drop_rounding(tang, Ga)
    H = float(np.abs(nvec @ Ga).sum())
    T = float(np.abs(tang).sum())
    if H < 0.5 * rho0:
        Gc = np.outer(tvec, tang) / rho0
        phi_max = float(np.arctan2(T, rho0 - H))
        r_lo, r_hi = rho0 - H, float(np.hypot(rho0 + H, T))
        e_t = T * max(1.0 / r_lo - 1.0 / rho0, 1.0 / rho0 - 1.0 / r_hi)
        E = np.column_stack([nvec * (1.0 - np.cos(phi_max)), tvec * e_t])
        lin, rem = np.abs(Gc).sum(axis=1), np.abs(E).sum(axis=1)
        width = float(np.sum(lin + rem))
        if width <= ARC_SLACK * float(np.sum(np.maximum(lin - rem, 0.0))):
            return nvec, Gc, E
    arc_lo, arc_hi = _arc_box(a, Zonotope(a, Ga).vertices())
    if H < 0.5 * rho0 and width <= ARC_SLACK * 0.5 * float(np.sum(arc_hi - arc_lo)):
        return nvec, Gc, E
    return 0.5 * (arc_lo + arc_hi), np.zeros_like(Ga), np.diag(0.5 * (arc_hi - arc_lo))


def _drop_rounding(tang: FloatArray, Ga: FloatArray) -> None:
    """Zero, in place, tangential parts below 1e-12 of their generator's size.

    A generator along the heading (the hedge's, `_disc_generators`) has no tangential
    part; rounding leaves ~1e-19, which two equal computations round differently.
    """
    tang[np.abs(tang) <= 1e-12 * np.abs(Ga).sum(axis=0)] = 0.0


def _arc_box(a: FloatArray, V: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Return the box hull of ``{z / ||z|| : z in conv(V)}`` (the full box if 0 is inside)."""
    if bool(Zonotope(a, (V - a).T).contains(np.zeros(2))) or np.any(np.all(V == 0, axis=1)):
        return -np.ones(2), np.ones(2)
    base = float(np.arctan2(a[1], a[0]))
    rel = np.angle(np.exp(1j * (np.arctan2(V[:, 1], V[:, 0]) - base)))
    t1, t2 = base + float(rel.min()), base + float(rel.max())
    # Extremes of cos/sin on [t1, t2]: the endpoints and the multiples of pi/2 inside.
    k = np.arange(np.ceil(t1 / (np.pi / 2)), np.floor(t2 / (np.pi / 2)) + 1)
    t = np.concatenate([[t1, t2], k * np.pi / 2])
    P = np.stack([np.cos(t), np.sin(t)], axis=1)
    return P.min(axis=0), P.max(axis=0)


def _sweep_tiny(G: FloatArray, tiny: float = TINY) -> FloatArray:
    """Return generators without entries below ``tiny``, enclosing ``<0, G>``.

    The removed entries of row i are replaced by one axis-aligned generator of half-width
    ``max(sum_j |G_ij| removed, tiny)``, which contains what they spanned.
    """
    small = (G != 0) & (np.abs(G) < tiny)
    if not np.any(small):
        return G
    rad = np.where(small, np.abs(G), 0.0).sum(axis=1)
    out = np.where(small, 0.0, G)
    box = np.diag(np.where(rad > 0, np.maximum(rad, tiny), 0.0))[:, rad > 0]
    out = np.concatenate([out, box], axis=1)
    return out[:, np.any(out != 0, axis=0)]


def _disc_generators(cn: FloatArray, unit: Any, radius: float, n: int) -> FloatArray:
    """Return one generator (n, 1) of length ``radius`` along the heading ``cn[unit]``.

    The hedge's error on the heading pair: a system that reads its heading's norm scales
    the successor's heading by it (``f_h(h) = |h| f_h(h / |h|)``, a rotation), one that
    does not re-normalises; either way reading ``h / |h|`` instead of ``h`` moves the
    successor's heading along itself, by at most ``radius``.
    """
    out = np.zeros((n, 1))
    a0, a1 = cn[unit].tolist()
    rho = math.hypot(a0, a1)
    n0, n1 = (a0 / rho, a1 / rho) if rho > 0.0 else (1.0, 0.0)
    out[unit, 0] = (radius * n0, radius * n1)
    return out


def _norm_deviation(a: FloatArray, Ga: FloatArray) -> float:
    """Return a bound on ``max | |h| - 1 |`` over the 2-D zonotope ``<a, Ga>``.

    With ``n = a / |a|`` and its tangent ``t``, ``H = sum |n . Ga|`` and
    ``T = sum |t . Ga|``: every point has norm in ``[|a| - H, hypot(|a| + H, T)]``.
    """
    rho = float(np.hypot(a[0], a[1]))
    if rho == 0.0:
        return 1.0 + float(np.abs(Ga).sum())
    n0, n1 = a[0] / rho, a[1] / rho
    H = float(np.abs(n0 * Ga[0] + n1 * Ga[1]).sum())
    T = float(np.abs(-n1 * Ga[0] + n0 * Ga[1]).sum())
    return max(abs(rho - H - 1.0), abs(math.hypot(rho + H, T) - 1.0))


def _normalize_headings(Z: FloatArray, rest: Sequence[int], unit: Sequence[int]) -> None:
    """Scale the heading regressors ``unit`` of the samples Z (d, T) to unit length, in place.

    The systems read the heading vector only through its angle. Raises ValueError when
    the data's vectors are not about unit length (norms outside [0.9, 1.1]).
    """
    if not unit:
        return
    k = [list(rest).index(i) for i in unit]
    norm = np.hypot(Z[k[0]], Z[k[1]])
    if np.any(np.abs(norm - 1.0) > 0.1):
        raise ValueError(
            f"unit_dims {list(unit)}: the data's vectors have norms in "
            f"[{norm.min():.3g}, {norm.max():.3g}], not about 1; pass unit_dims=()"
        )
    Z[k] = Z[k] / norm


# ---------------------------------------------------------------------- fast reach step
# `LiftedReach.reach` runs the recursion of `LiftedReach._step` on plain arrays, with all
# that does not depend on the step prepared once per model (`_Engine`): the per-call cost
# of NumPy on arrays of 4 x ~80 entries, not arithmetic, dominates a step. Its sets equal
# those of `LiftedReach._reference_reach` up to rounding (tests compare them).

#: Up to this many samples the covering bound prunes the samples by brute force around the
#: query box (cheaper than k-d tree queries of every cell centre); above, the tree is used.
_BRUTE_SAMPLES = 4096

#: `_Covering` rounds its bound up by this factor: its distances are summed in another
#: order than those of `_covering_bound` (a few ulps apart), and it must never be below.
_ROUND_UP = 1.0 + 1e-14

#: `local_residual_hull` takes the samples within ``rho`` of the query box, with ``rho^2``
#: enlarged by this factor (more samples: a wider hull, never a narrower one).
RESIDUAL_SLACK = 1.0 + 1e-9

# The reductions without the Python wrappers of ndarray.sum/min/max (same arithmetic).
_add = np.add.reduce
_min = np.minimum.reduce
_max = np.maximum.reduce


def local_residual_hull(
    samples: FloatArray,
    sample_lo: FloatArray,
    sample_hi: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    rho: float,
) -> tuple[FloatArray, FloatArray]:
    """Return the hull ``[b_lo, b_hi]`` (n,) of the samples' residual bounds near a box.

    A query ``z`` in ``[lo, hi]`` whose nearest sample ``z_i`` is within ``rho`` has
    ``z_i`` within ``rho`` of the box, and ``r(z) in [D_i - L rho, U_i + L rho]``
    (`zonoreach.datadriven.fitting.residual_bounds`); so the hull of ``[D_i, U_i]``
    over the samples within ``rho`` of the box (squared distance at most
    ``RESIDUAL_SLACK rho^2``) bounds ``r`` on the box up to ``L rho``. No sample that
    near (``rho`` is not a covering bound of the box): the hull over all samples.

    Parameters
    ----------
    samples : ndarray, shape (d, T)
    sample_lo, sample_hi : ndarray, shape (n, T)
        ``D``, ``U``.
    lo, hi : ndarray, shape (d,)
        The query box in regressor space.
    rho : float
        Covering radius of the box (`local_covering_radius`).
    """
    gap = np.maximum(lo[:, None] - samples, 0.0) + np.maximum(samples - hi[:, None], 0.0)
    near = _add(gap * gap, 0) <= rho * rho * RESIDUAL_SLACK
    if not near.any():
        return _min(sample_lo, 1), _max(sample_hi, 1)
    return _min(sample_lo[:, near], 1), _max(sample_hi[:, near], 1)


def _residual_box(
    b_lo: FloatArray,
    b_hi: FloatArray,
    margin: FloatArray,
    glob_lo: FloatArray,
    glob_hi: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Return midpoint and half-widths (n,) of a step's residual box.

    The local bound ``[b_lo - margin, b_hi + margin]`` (`local_residual_hull` and its
    held-out margin) met with the global one ``[glob_lo, glob_hi]`` (``Z_L``): both
    bound ``r`` on the step's box (up to ``L rho``), so their intersection does. Where
    they do not meet, the data contradict one of them: their hull.
    """
    lo = b_lo - margin
    hi = b_hi + margin
    r_lo = np.maximum(lo, glob_lo)
    r_hi = np.minimum(hi, glob_hi)
    empty = r_lo > r_hi
    if empty.any():
        r_lo = np.where(empty, np.minimum(lo, glob_lo), r_lo)
        r_hi = np.where(empty, np.maximum(hi, glob_hi), r_hi)
    return 0.5 * (r_lo + r_hi), 0.5 * (r_hi - r_lo)


def _index(idx: Sequence[int]) -> slice | NDArray[np.intp]:
    """Return ``idx`` as a slice when it is a contiguous ascending run (cheaper indexing)."""
    if len(idx) and list(idx) == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return np.array(idx, dtype=np.intp)


def _grid_counts_list(width: list[float], max_cells: int) -> list[int]:
    """Return `_grid_counts` of ``width`` computed on Python floats (the same choices).

    The same greedy rule and the same IEEE divisions, without NumPy's cost per call on
    arrays of a few entries (``list.index`` of the maximum is ``argmax``'s first maximum).
    """
    counts = [1] * len(width)
    cell = list(width)
    total = 1
    while True:
        big = max(cell)
        if big <= 0.0:
            return counts
        k = cell.index(big)
        ck = counts[k]
        grown = total // ck * (ck + 1)
        if grown > max_cells:
            return counts
        counts[k] = ck + 1
        cell[k] = width[k] / (ck + 1)
        total = grown


def _corner_bound(points: FloatArray, lo: FloatArray, hi: FloatArray) -> float:
    """Return ``min_i max_{z in [lo, hi]} ||z - z_i||``, rounded up by `_ROUND_UP`.

    Every ``z`` of the box is within the distance from the minimising sample ``z_i`` to
    its farthest corner of the box (per coordinate ``max(z_ik - lo_k, hi_k - z_ik)``),
    so this bounds the box's covering radius ``sup_z min_i ||z - z_i||`` from above; it
    costs one pass over the samples (``points`` (d, T)) instead of a grid of nearest
    neighbours, and is as loose as the box is wide against the samples' spacing.
    `LiftedReach.reach` uses it past a tube's first uncovered step (`_Engine.step`).
    """
    far = np.maximum(points - lo[:, None], hi[:, None] - points)
    return math.sqrt(float(_min(_add(far * far, 0)))) * _ROUND_UP


class _Covering:
    """`_covering_bound` against fixed samples, with its step-independent parts cached.

    The same bound on the same grid: the max over the cells of ``dist(centre)`` plus the
    cell half-diagonal, rounded up by `_ROUND_UP` (so never below `_covering_bound`, and
    at most 1e-14 relatively above). Only the nearest-sample distances of the cell
    centres are found differently. With ``q`` the box centre and ``h`` its
    half-diagonal, every cell centre ``z`` has ``|z - q| <= h``, so its nearest sample
    lies within ``dist(z) <= dist(q) + h`` of z, hence within ``dist(q) + 2 h`` of q:
    samples farther from q cannot be nearest to any centre, and the few others get exact
    (differenced) distances. The distances to q are only screened, as
    ``|z_i|^2 - 2 q . z_i + |q|^2`` (one matrix-vector product), with margins far above
    its rounding error, so that no sample within that radius is screened out.
    """

    def __init__(self, samples: FloatArray, tree: cKDTree, max_cells: int) -> None:
        # (d, T): operations run along the long axis (NumPy is slow on short inner axes).
        self.points = np.ascontiguousarray(samples, dtype=float)
        self.minus_2pt = np.ascontiguousarray(-2.0 * self.points.T)  # (T, d)
        self.sq_norms = np.einsum("ij,ij->j", self.points, self.points)
        # Rounding of the screened squared distances is below ~8 eps (|z|^2 + |q|^2).
        self.slack = 1e-12 * (1.0 + float(self.sq_norms.max(initial=0.0)))
        self.tree = tree
        self.max_cells = int(max_cells)
        self.brute = self.points.shape[1] <= _BRUTE_SAMPLES
        # Per grid shape: cell counts and centre offsets (index + 1/2), (d, cells); a cell
        # budget admits few shapes.
        self.grids: dict[tuple[int, ...], tuple[FloatArray, FloatArray]] = {}

    def __call__(self, lo: FloatArray, hi: FloatArray, q: FloatArray) -> float:
        """Return the bound for the box ``[lo, hi]`` with centre ``q`` (up to rounding).

        NaN when the box is not finite (the caller then fails through `covering_bound`).
        """
        width = hi - lo
        w = width.tolist()
        key = tuple(_grid_counts_list(w, self.max_cells))
        grid = self.grids.get(key)
        if grid is None:
            off = np.indices(key, dtype=float).reshape(len(key), -1) + 0.5
            grid = (np.array(key, dtype=float), off)
            self.grids[key] = grid
        step = width / grid[0]
        centres = lo[:, None] + step[:, None] * grid[1]  # (d, cells)
        half = 0.5 * math.hypot(*step.tolist())  # np.linalg.norm, up to rounding
        if self.brute:
            q_sq = math.hypot(*q.tolist()) ** 2
            slack = self.slack + 1e-12 * q_sq
            sq_q = self.minus_2pt @ q + self.sq_norms  # |z_i - q|^2 - |q|^2, screened
            d_q = math.sqrt(max(float(_min(sq_q)) + q_sq + slack, 0.0))  # >= dist(q)
            reach = d_q + math.hypot(*w)  # dist(q) + 2 h
            if math.isfinite(reach):
                limit = reach * reach * (1.0 + 1e-12) - q_sq + slack
                near = (sq_q <= limit).nonzero()[0]
                diff = self.points.take(near, axis=1)[:, :, None] - centres[:, None, :]
                best = _max(_min(_add(diff * diff, 0), 0))
                return (math.sqrt(float(best)) + half) * _ROUND_UP
        if not math.isfinite(float(_add(centres, None))):
            return math.nan  # the caller validates the box with `covering_bound`
        dist, _ = self.tree.query(centres.T, k=1)
        return (float(np.max(dist)) + half) * _ROUND_UP

    def upper(self, lo: FloatArray, hi: FloatArray) -> float:
        """Return `_corner_bound` of the box ``[lo, hi]``: an upper bound of `__call__`'s
        radius for the steps of a tube known to be uncovered (NaN or inf when the box is
        not finite)."""
        return _corner_bound(self.points, lo, hi)


class _FeaturePlan:
    """Index arrays of `_enclose` and of the feature gradients for fixed features.

    Symbols: state regressors (the first ``state_rows``) may share symbols with each
    other; input regressor ``i`` has the single symbol of its half-width (none if that is
    zero). A product whose factors share no symbol has ``a_i b_i = 0`` for every symbol,
    so its step of `_enclose` reduces to ``a_0 b_0``, ``a_0 b + b_0 a`` and the radius
    ``sum |a| sum |b|`` (plus the remainder term): the same numbers with fewer operations.
    """

    def __init__(self, features: tuple[Feature, ...], state_rows: int, inputs: FloatArray):
        deg = [len(f) for f in features]
        d = state_rows + inputs.shape[0]
        self.p, self.d = len(features), d
        one = [k for k in range(self.p) if deg[k] == 1]
        multi = [k for k in range(self.p) if deg[k] >= 2]
        self.multi = np.array(multi, dtype=np.intp)
        self.n_one, self.n_multi = len(one), len(multi)
        self.n_const = self.p - self.n_one - self.n_multi
        # Rows are assembled as [constants; linear; products], then put in feature order.
        order = [k for k in range(self.p) if deg[k] == 0] + one + multi
        self.perm = None if order == list(range(self.p)) else np.argsort(order)
        self.ones = np.ones(self.n_const)

        def symbols(i: int) -> set[int]:
            if i < state_rows:
                return {-1}
            return {i} if inputs[i - state_rows] > 0 else set()

        # One gather of the regressor rows: the linear features, the first factors of
        # the products, then the factors of each later position.
        gather = [features[k][0] for k in one] + [features[k][0] for k in multi]
        running = [symbols(features[k][0]) for k in multi]
        # Per factor position: active rows (None: all), their factors' rows in the gather,
        # and the rows whose factors may share a symbol (None: none, the short form).
        self.steps: list[tuple[Any, slice, Any]] = []
        for pos in range(1, max(deg, default=1)):
            act = [j for j, k in enumerate(multi) if deg[k] > pos]
            fac = [features[multi[j]][pos] for j in act]
            pairs = list(zip(act, fac, strict=True))
            check = [t for t, (j, i) in enumerate(pairs) if running[j] & symbols(i)]
            for j, i in pairs:
                running[j] |= symbols(i)
            rows = slice(len(gather), len(gather) + len(fac))
            gather += fac
            self.steps.append(
                (
                    None if len(act) == len(multi) else np.array(act, dtype=np.intp),
                    rows,
                    np.array(check, dtype=np.intp) if check else None,
                )
            )
        self.gather = np.array(gather, dtype=np.intp)
        # d phi_k / d z_l: one term per (feature, factor position), the product of the
        # other factors (padded with index d, where the linearisation point holds a 1).
        width = max(max(deg, default=0) - 1, 0)
        self.grad_k: list[int] = []
        self.grad_l: list[int] = []
        others = []
        for k, f in enumerate(features):
            for pos, i in enumerate(f):
                rest = list(f[:pos] + f[pos + 1 :])
                self.grad_k.append(k)
                self.grad_l.append(i)
                others.append(rest + [d] * (width - len(rest)))
        self.grad_others = np.array(others, dtype=np.intp).reshape(len(others), width)

    def enclose(
        self, z0: FloatArray, Gz: FloatArray, s_z: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return `_enclose`'s centre and generators, and the remainders of ``multi``.

        ``s_z`` holds the row sums of ``|Gz|``. The arithmetic of `_enclose` (without the
        ``a_i b_i = 0`` of factors that share no symbol); the other remainders are 0.
        """
        zr, Gr, sr = z0.take(self.gather), Gz.take(self.gather, axis=0), s_z.take(self.gather)
        o, k = self.n_one, self.n_multi
        a0, A = zr[o : o + k], Gr[o : o + k]
        s_A: FloatArray | None = sr[o : o + k]
        ra: FloatArray | None = None
        for act, rows, check in self.steps:
            b0, B, s_B = zr[rows], Gr[rows], sr[rows]
            if act is None:
                a0k, Ak, rak, s_Ak = a0, A, ra, s_A
            else:
                a0k, Ak = a0[act], A[act]
                rak = None if ra is None else ra[act]
                s_Ak = None if s_A is None else s_A[act]
            if s_Ak is None:
                s_Ak = _add(np.abs(Ak), 1)
            if check is None:
                rad = s_Ak * s_B
                new_a0 = a0k * b0
            else:
                diag = Ak * B
                s_diag = _add(np.abs(diag), 1)  # = (|A| |B|).sum, as |a||b| = |ab|
                off = s_Ak * s_B - s_diag
                hit = np.any((Ak[check] != 0) & (B[check] != 0), axis=1)
                shared = check[hit]
                if shared.size:
                    prod = Ak[shared, :, None] * B[shared, None, :]
                    sym = np.abs(prod + prod.transpose(0, 2, 1)).sum(axis=(1, 2))
                    off[shared] = 0.5 * sym - _add(np.abs(diag[shared]), 1)
                rad = 0.5 * s_diag + np.maximum(off, 0.0)
                new_a0 = a0k * b0 + 0.5 * _add(diag, 1)
            if rak is not None:  # before the second factor the remainder is 0
                rad = rad + rak * (np.abs(b0) + s_B)
            new_A = a0k[:, None] * B + b0[:, None] * Ak
            s_A = None  # the running products are no longer rows of Gz
            if act is None:
                a0, A, ra = new_a0, new_A, rad
            else:
                if ra is None:
                    ra = np.zeros(k)
                a0[act], A[act], ra[act] = new_a0, new_A, rad
        c = np.concatenate([self.ones, zr[:o], a0])
        G = np.concatenate([np.zeros((self.n_const, Gz.shape[1])), Gr[:o], A])
        if self.perm is not None:
            c, G = c.take(self.perm), G.take(self.perm, axis=0)
        return c, G, np.zeros(k) if ra is None else ra


class _Engine:
    """What a `LiftedReach` step needs that does not depend on the step, and the step.

    `LiftedReach.reach` validates its arguments once and then calls `step` per step on
    plain arrays: the set of `LiftedReach._step` followed by `_sweep_tiny` and
    `reduce_generators`. `jacobians` gives those of `center_jacobians` for all steps at
    once, and `coverage` the `TubeCoverage` of `LiftedReach.coverage`.
    """

    def __init__(self, model: LiftedReach) -> None:
        n = model.n_states
        rest = list(model.regressor_dims)
        nr = len(rest)
        hw = np.asarray(model.input_halfwidth, dtype=float)
        self.n, self.nr, self.d = n, nr, nr + model.n_inputs
        self.rest = _index(rest)
        self.inv = _index(list(model.invariant_dims))
        self.keep = np.zeros(n)
        self.keep[self.inv] = 1.0  # S c = keep * c
        self.S = model._selection()
        self.M = np.asarray(model.M, dtype=float)
        self.offset = np.asarray(model.offset, dtype=float)
        self.Gu = np.diag(hw)[:, hw > 0]
        self.mu = int(self.Gu.shape[1])
        unit = [rest.index(i) for i in model.unit_dims]
        self.nu = len(unit)
        self.unit = _index(unit)
        self.unit_state = _index(list(model.unit_dims))
        plain = [k for k in range(nr) if k not in unit]
        self.plain = _index(plain) if plain else None
        self.plain_state = _index([rest[k] for k in plain]) if plain else None
        self.features = _FeaturePlan(model.features, nr, hw)
        # With plan symbols (`LiftedReach.reach_box`) every input carries a symbol.
        self.box_features = _FeaturePlan(model.features, nr, np.ones_like(hw))
        self.m = int(hw.shape[0])
        self.M_multi = self.M[:, self.features.multi]
        # W, Z_L and the Lipschitz box enter every step; when W and Z_L are axis-aligned,
        # `merge_axis_aligned` of all three is the box of half-widths base + eps. With
        # local residual bounds, Z_L is the step's (`local_residual_hull`): the offset
        # is then c_w, and each step adds the hull's midpoint and half-widths.
        self.local_residual = model.uses_local_residual
        if self.local_residual:
            self.offset = np.asarray(model.W.center, dtype=float)
            self.WZ = np.array(model.W.generators, dtype=float)
            self.sample_lo = np.asarray(model.sample_lo, dtype=float)
            self.sample_hi = np.asarray(model.sample_hi, dtype=float)
            self.local_margin = model.local_margin_or_zero
            self.glob_lo, self.glob_hi = model.global_residual
            self.samples = model._points
        else:
            self.WZ = np.concatenate([model.W.generators, model.Z_L.generators], axis=1)
        count = (self.WZ != 0).sum(axis=0)
        axis_aligned = bool(np.all(count <= 1))
        self.box_base = np.abs(self.WZ[:, count == 1]).sum(axis=1)
        box_columns = int(np.count_nonzero(count == 1))
        self.eps_factor = np.asarray(model.eps_factor, dtype=float)
        eps_columns = int(np.count_nonzero(self.eps_factor))
        # For rho > 0 and rho = 0: whether the merge gives the box, and its columns.
        sides = ((self.box_base > 0) | (self.eps_factor > 0), self.box_base > 0)
        self.box_eye = tuple(np.eye(n)[:, s] for s in sides)
        self.box_parts = tuple((self.box_base[s], self.eps_factor[s]) for s in sides)
        self.merged = (
            axis_aligned and box_columns + eps_columns >= 2,
            axis_aligned and box_columns >= 2,
        )
        self.local_delta, self.delta = model.local_delta, model.delta
        self.hedge = np.asarray(model.heading_hedge, dtype=float) if model.unit_dims else None
        if self.hedge is not None and not np.any(self.hedge):
            self.hedge = None
        if self.hedge is not None:
            self.hedge_rest = self.hedge.copy()
            self.hedge_rest[list(model.unit_dims)] = 0.0
            self.hedge_unit = float(self.hedge[model.unit_dims[0]])
        self.scale = model._scale  # Lambda of the regressor metric (None: identity)
        self.covering = _Covering(model._points, model._tree, model.max_cells)
        self.tree, self.max_cells = model._tree, model.max_cells
        self.tolerance = model.coverage_radius
        self.input_gap = model.input_gap
        self.reduction, self.order = model.reduction, model.order
        self.eye = np.eye(n)
        self.max_gens = int(np.floor(model.order * n))
        self.n_keep = max(self.max_gens - n, 0)
        # Centre Jacobians: M dphi/dz (flattened (n, d)) = Q @ (the gradient terms).
        fp = self.features
        Q = np.zeros((n, self.d, len(fp.grad_k)))
        Q[:, fp.grad_l, np.arange(len(fp.grad_k))] = self.M[:, fp.grad_k]
        self.Q = Q.reshape(n * self.d, -1)
        # Coverage (`tube_coverage`).
        self.hw = hw
        self.regressor_lo = np.asarray(model.regressor_lo)
        self.regressor_hi = np.asarray(model.regressor_hi)
        self.rest_dims = rest
        self.kernel: _Kernel | None = None  # the compiled path, set by `LiftedReach`

    def _boxes(self, rho: float, extra: FloatArray | None = None) -> FloatArray:
        """Return ``merge_axis_aligned([W, Z_L, diag(eps_factor rho + extra)])``."""
        if extra is not None:
            eps = self.eps_factor * rho + extra
            return merge_axis_aligned(np.concatenate([self.WZ, np.diag(eps)], axis=1))
        pos = 0 if rho > 0 else 1
        if self.merged[pos]:
            base, factor = self.box_parts[pos]
            return self.box_eye[pos] * (base + factor * rho)
        eps = self.eps_factor * rho
        return merge_axis_aligned(np.concatenate([self.WZ, np.diag(eps)], axis=1))

    def _finish(self, Gn: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``reduce_generators(_sweep_tiny(Gn without its zero columns))`` and its
        box radii (the row sums of its ``|entries|``)."""
        absG = np.abs(Gn)
        big = absG >= TINY
        rad = _add(np.where(big, 0.0, absG), 1)  # entries below TINY (NaN included)
        rads = rad.tolist()
        if self.reduction != "girard" or not math.isfinite(sum(rads)):
            G = reduce_generators(_sweep_tiny(Gn[:, Gn.any(axis=0)]), self.reduction, self.order)
            return G, np.abs(G).sum(axis=1)
        # `_sweep_tiny`: the entries below TINY move into a box per row (of width at least
        # TINY); the columns left are those with an entry >= TINY (no zero columns).
        columns = np.logical_or.reduce(big, 0)
        keep = None if np.count_nonzero(columns) == Gn.shape[1] else columns.nonzero()[0]
        if max(rads) > 0.0:
            if min(rads) > 0.0:
                box = self.eye * np.maximum(rad, TINY)
            else:
                side = rad > 0
                box = self.eye[:, side] * np.maximum(rad[side], TINY)
            G = Gn * big
            G = np.concatenate([G if keep is None else G.take(keep, axis=1), box], axis=1)
            absG = np.abs(G)
        elif keep is not None:
            G, absG = Gn.take(keep, axis=1), absG.take(keep, axis=1)
        else:
            G = Gn
        p = G.shape[1]
        radii = _add(absG, 1)  # reduction moves |entries| into the box: the same sums
        if p <= self.max_gens:
            return G, radii
        # Girard's reduction as in `reduce_generators`, on the |G| at hand: the kept
        # generators and the boxed ones each in their column order.
        score = _add(absG, 0) - _max(absG, 0)
        kept = _girard_kept(score, self.n_keep)
        boxed = np.ones(p, dtype=bool)
        boxed[kept] = False
        r = _add(absG[:, boxed], 1)
        if min(r.tolist()) > 0.0:
            box = self.eye * r
        else:
            side = r > 0
            box = self.eye[:, side] * r[side]
        return np.concatenate([G.take(kept, axis=1), box], axis=1), radii

    def _heading(
        self, z0: FloatArray, Gz: FloatArray, Ga: FloatArray, n0: float, n1: float, rho0: float
    ) -> bool:
        """Write `_normalize_form`'s linear form into ``z0`` and ``Gz``; False if it does
        not apply (then `_normalize_form` goes on to the arc's box).

        The formulas of `_normalize_form` (equal up to rounding) for ``a = rho0 (n0, n1)``,
        with the scalars in Python floats.
        """
        g = Ga.shape[1]
        proj = np.array([[n0, n1], [-n1, n0]]) @ Ga  # normal and tangential parts
        _drop_rounding(proj[1], Ga)
        H, T = _add(np.abs(proj), 1).tolist()
        if not H < 0.5 * rho0:
            return False
        phi_max = math.atan2(T, rho0 - H)
        r_lo, r_hi = rho0 - H, math.hypot(rho0 + H, T)
        e_t = T * max(1.0 / r_lo - 1.0 / rho0, 1.0 / rho0 - 1.0 / r_hi)
        e_n = 1.0 - math.cos(phi_max)
        lin0, lin1 = abs(n1) * T / rho0, abs(n0) * T / rho0  # row sums of |t t^T Ga| / rho0
        rem0 = abs(n0 * e_n) + abs(n1 * e_t)
        rem1 = abs(n1 * e_n) + abs(n0 * e_t)
        width = (lin0 + rem0) + (lin1 + rem1)
        if not width <= ARC_SLACK * (max(lin0 - rem0, 0.0) + max(lin1 - rem1, 0.0)):
            return False
        z0[self.unit] = (n0, n1)
        out = Gz[self.unit, :g]  # a view when unit is a slice, else a copy written back
        np.multiply(np.array([[-n1 / rho0], [n0 / rho0]]), proj[1], out=out)  # t t^T Ga / rho0
        if not isinstance(self.unit, slice):
            Gz[self.unit, :g] = out
        Gz[self.unit, g + self.mu :] = ((n0 * e_n, -n1 * e_t), (n1 * e_n, n0 * e_t))
        return True

    def step(
        self,
        c: FloatArray,
        G: FloatArray,
        u: FloatArray,
        zj: FloatArray,
        plan: tuple[int, int, FloatArray] | None = None,
        upper: bool = False,
    ) -> tuple[FloatArray, FloatArray, FloatArray, float, float]:
        """Return ``(c_+, G_+, r_+, cover, ||heading||)`` of the step from ``<c, G>``, input u.

        ``cover`` is the local covering radius of the step's regressor box (what
        coverage needs; it is also the radius of the Lipschitz term when ``local_delta``).
        With ``upper`` (the tube is known to be uncovered: `uncovered_before`) it is
        only an upper bound of it, `_Covering.upper`: the tube stays an enclosure, the
        coverage stays "not covered", and the step skips the covering scan.

        ``G_+`` is reduced and ``r_+`` its box radii (row sums of ``|G_+|``). ``zj[:d]``
        receives the linearisation point of the centre-only chain rule (the regressors of
        c, heading normalised), whose heading had the norm returned last (1 without
        ``unit_dims``).

        ``plan = (P, col, half)``: the first P columns of G are plan symbols (kept out of
        the reduction), and this step's input is ``u + diag(half) xi`` with ``xi`` the
        plan symbols in columns ``col .. col + m - 1``.
        """
        nr, mu, g = self.nr, self.mu, G.shape[1]
        Gz = np.zeros((self.d, g + mu + self.nu))
        if self.plain is not None:
            Gz[self.plain, :g] = G[self.plain_state]
        Gz[nr:, g : g + mu] = self.Gu
        if plan is not None:
            inputs = np.arange(self.m)
            Gz[nr + inputs, plan[1] + inputs] = plan[2]
        z0 = np.concatenate([c[self.rest], u])
        rho_c = 1.0
        extra = None
        dev = 0.0
        if self.nu:
            a0, a1 = c[self.unit_state].tolist()
            rho_c = math.sqrt(a0 * a0 + a1 * a1)
            n0, n1 = (a0 / rho_c, a1 / rho_c) if rho_c > 0.0 else (math.nan, math.nan)
            Ga = G[self.unit_state]
            if self.hedge is not None:
                dev = _norm_deviation(c[self.unit_state], Ga)
                extra = self.hedge_rest * dev
            if not (rho_c > 0.0 and self._heading(z0, Gz, Ga, n0, n1, rho_c)):
                # Wide sets: the arc's box (rare), or a heading of norm 0.
                form = _normalize_form(c[self.unit_state], Ga)
                z0[self.unit] = form[0]
                Gz[self.unit, :g] = form[1]
                Gz[self.unit, g + mu :] = form[2]
            zj[: self.d] = z0
            zj[self.unit] = (n0, n1)
        else:
            zj[: self.d] = z0
        s_z = _add(np.abs(Gz), 1)
        features = self.features if plan is None else self.box_features
        phi0, Gphi, rem = features.enclose(z0, Gz, s_z)
        lo, hi, q = z0 - s_z, z0 + s_z, z0
        if self.scale is not None:  # the box in the metric's coordinates, Lambda z
            lo, hi, q = lo * self.scale, hi * self.scale, z0 * self.scale
        cover = self.covering.upper(lo, hi) if upper else self.covering(lo, hi, q)
        if not math.isfinite(cover):  # a degenerate set: fail as `covering_bound` does
            cover = _covering_bound(self.tree, lo, hi, self.max_cells)
        rho = cover if self.local_delta else self.delta
        shift = None
        if self.local_residual:
            b_lo, b_hi = local_residual_hull(
                self.samples, self.sample_lo, self.sample_hi, lo, hi, rho
            )
            shift, zl = _residual_box(b_lo, b_hi, self.local_margin, self.glob_lo, self.glob_hi)
            extra = zl if extra is None else extra + zl
        lin = self.M @ Gphi
        if isinstance(self.inv, slice):
            view = lin[self.inv, :g]
            view += G[self.inv]  # + S G
        else:
            lin[self.inv, :g] += G[self.inv]
        Gn = np.concatenate([lin, self.M_multi * rem, self._boxes(rho, extra)], axis=1)
        cn = c * self.keep + self.M @ phi0 + self.offset
        if shift is not None:
            cn = cn + shift
        if self.hedge is not None:
            disc = _disc_generators(cn, self.unit_state, self.hedge_unit * dev, self.n)
            Gn = np.concatenate([Gn, disc], axis=1)
        if plan is None:
            Gr, radii = self._finish(Gn)
        else:  # the plan symbols stay: reduce the other generators only
            Gp = Gn[:, : plan[0]]
            Go, radii = self._finish(Gn[:, plan[0] :])
            Gr, radii = np.concatenate([Gp, Go], axis=1), radii + _add(np.abs(Gp), 1)
        return cn, Gr, radii, cover, rho_c

    def uncovered_before(self, P: FloatArray, cover: FloatArray, j: int) -> bool:
        """Return whether a tube of plan ``P`` is uncovered whatever its step j gives.

        True when a nominal input leaves the data's input range (`tube_coverage`'s
        ``input_excess``, the same arithmetic) or a step before j has a covering radius
        ``cover[:j]`` above the tolerance: `TubeCoverage.covered` is then False, and the
        steps from j on need only an upper bound of their covering radius (``upper`` of
        `step`).
        """
        if P.shape[0] and self.m:
            r = self.nr
            u_lo = self.regressor_lo[r:] - self.input_gap
            u_hi = self.regressor_hi[r:] + self.input_gap
            if (_input_excess(P, u_lo, u_hi) > 0.0).any():
                return True
        return not bool((cover[:j] <= self.tolerance).all())

    def jacobians(self, Z: FloatArray, norms: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``A_j`` (N, n, n) and ``B_j`` (N, n, m) of `center_jacobians`.

        ``Z`` (N, d + 1): the linearisation points of `step` with a last column of ones;
        ``norms`` (N,): the norms of their headings before normalisation.
        """
        N, n, nr = Z.shape[0], self.n, self.nr
        terms = np.multiply.reduce(Z[:, self.features.grad_others], axis=2)
        D = (terms @ self.Q.T).reshape(N, n, self.d)
        if self.nu:
            h = Z[:, self.unit]
            blk = (np.eye(2) - h[:, :, None] * h[:, None, :]) / norms[:, None, None]
            D[:, :, self.unit] = D[:, :, self.unit] @ blk
        A = np.repeat(self.S[None], N, axis=0)
        A[:, :, self.rest] += D[:, :, :nr]
        return A, D[:, :, nr:]


#: Values of `LiftedReach.backend`.
BACKENDS: tuple[str, ...] = ("auto", "numba", "numpy")


_F64 = np.dtype(np.float64)


def _contiguous(a: Any, dtype: Any = float) -> NDArray[Any]:
    """Return a writable C-contiguous copy of ``a`` (the kernels' argument types)."""
    return np.array(a, dtype=dtype, order="C", copy=True)


def _share_plan(
    features: tuple[Feature, ...], state_rows: int, inputs: FloatArray, width: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Return `_kernels._enclose`'s ``share`` (n_multi, width) and ``prefix`` (n_multi,).

    ``share[j, pos]`` is 0 where the factors ``f[:pos]`` of the j-th product and
    ``f[pos]`` have no symbol in common (`_FeaturePlan`'s rule: state regressors share
    the state's symbols, an input only its own, none if its half-width is 0), so that
    ``a_t b_t = 0`` for every symbol. ``prefix[j]`` is the first earlier product of
    exactly the factors ``f[:2]`` (in that order), for a product of three or more
    factors; else -1.
    """

    def symbols(i: int) -> set[int]:
        if i < state_rows:
            return {-1}
        return {i} if inputs[i - state_rows] > 0 else set()

    multi = [f for f in features if len(f) >= 2]
    share = np.zeros((len(multi), width), dtype=np.int64)
    prefix = np.full(len(multi), -1, dtype=np.int64)
    for j, f in enumerate(multi):
        running = symbols(f[0])
        for pos in range(1, len(f)):
            share[j, pos] = bool(running & symbols(f[pos]))
            running |= symbols(f[pos])
        if len(f) >= 3:
            prefix[j] = next((x for x in range(j) if multi[x] == f[:2]), -1)
    return share, prefix


class _Kernel:
    """The arguments of the compiled kernels (`zonoreach.datadriven._kernels`) for a model.

    Built once per model from its `_Engine` (the same step-independent data as the NumPy
    path, packed into three arrays by `_kernels.pack`); `reach` computes the steps of
    `LiftedReach.reach`, handing a step the kernel does not handle (see
    `_kernels.reach_steps`) to `_Engine.step`.
    """

    def __init__(self, engine: _Engine, model: LiftedReach) -> None:
        n, fp = engine.n, engine.features
        rest = list(model.regressor_dims)
        unit = [rest.index(i) for i in model.unit_dims]
        plain = [k for k in range(engine.nr) if k not in unit]
        self.n, self.m, self.d = n, engine.m, engine.d
        self.max_gens = engine.max_gens
        self.row = n * engine.max_gens + n  # generators (n, <= max_gens), then radii
        hedge = engine.hedge is not None
        # Samples sorted by the coordinate of widest spread in the metric (the kernel's
        # nearest-sample scans prune by it: the first, unless the metric shrinks it).
        points = engine.covering.points
        key = int(np.argmax(np.ptp(points, axis=1))) if points.shape[1] else 0
        scalars = [
            n,
            engine.nr,
            engine.d,
            engine.m,
            engine.mu,
            engine.nu,
            engine.max_gens,
            engine.n_keep,
            int(bool(engine.local_delta)),
            engine.max_cells,
            int(hedge),
            int(engine.local_residual),
            key,
        ]
        feats = model.features
        width = max(max((len(f) for f in feats), default=1), 1)
        share, prefix = _share_plan(feats, engine.nr, engine.hw, width)
        order = np.argsort(points[key], kind="stable")
        if engine.local_residual:  # the samples' residual bounds, in the same order
            res_lo, res_hi = engine.sample_lo[:, order], engine.sample_hi[:, order]
            res_margin = np.stack([engine.local_margin, engine.glob_lo, engine.glob_hi])
        else:
            res_lo = res_hi = np.zeros((n, 0))
            res_margin = np.zeros((3, n))
        floats = {
            "floats": [
                float(engine.delta),
                engine.hedge_unit if hedge else 0.0,
                float(engine.tolerance),
            ],
            "Gu": engine.Gu,
            "keep": engine.keep,
            "M": engine.M,
            "offset": engine.offset,
            "WZ": engine.WZ,
            "box_base": engine.box_base,
            "eps_factor": engine.eps_factor,
            "hedge_rest": engine.hedge_rest if hedge else np.zeros(n),
            "points": engine.covering.points[:, order],
            # Coverage (`tube_coverage` without unit_dims, as `_Engine.coverage`).
            "hw": engine.hw,
            "reg_lo": engine.regressor_lo,
            "reg_hi": engine.regressor_hi,
            "gap": engine.input_gap,
            "res_lo": res_lo,
            "res_hi": res_hi,
            "res_margin": res_margin,
            # Lambda of the regressor metric: the step's box is scaled before the
            # covering search and the local residual hull (``points`` are scaled).
            "scale": np.ones(engine.d) if engine.scale is None else engine.scale,
        }
        ints = {
            "rest_idx": rest,
            "plain_local": plain,
            "plain_state": [rest[k] for k in plain],
            "unit_local": unit,
            "unit_state": list(model.unit_dims),
            "deg": [len(f) for f in feats],
            "fac": np.array(
                [list(f) + [0] * (width - len(f)) for f in feats], dtype=np.int64
            ).reshape(len(feats), width),
            "multi": fp.multi,
            "wz_count": (engine.WZ != 0).sum(axis=0),
            "grad_k": fp.grad_k,
            "grad_l": fp.grad_l,
            "grad_others": fp.grad_others,
            "share": share,
            "prefix": prefix,
        }
        self.ints, self.fconst, self.iconst = _kernels.pack(scalars, floats, ints)
        self.tolerance = engine.tolerance
        self.names = tuple(f"x{i}" for i in rest) + tuple(f"u{i}" for i in range(self.m))

    def reach(self, engine: _Engine, R0: Zonotope, plan: Any, P: FloatArray) -> ReachTube:
        """Return `LiftedReach.reach` of the validated ``R0`` and the float64 (N, m) ``P``
        (``plan`` as given: its finiteness is checked by the kernel, then by `as_plan`)."""
        N, n, m, d = P.shape[0], self.n, self.m, self.d
        C = np.empty((N + 1, n))
        radii = np.empty((N + 1, n))
        Z = np.empty((N, d + 1))  # the kernel writes its padding column of ones
        norms = np.empty(N)
        cover = np.empty(N)
        gflat = np.empty((N, self.row))
        gcount = np.empty(N + 1, dtype=np.int64)
        J = np.zeros((N + 1, N, n, m))
        cov_out = np.zeros(d + m)  # excess (d,), input_excess (m,)
        # Writable C-contiguous float64 copies (the kernels' argument types): a Zonotope
        # holds float64 arrays, and so does a plan `LiftedReach.reach` passes.
        c, G, Pc = R0.center.copy(), R0.generators.copy(), P.copy()
        j = 0
        while True:  # one call unless the kernel leaves a step to the reference
            j = _kernels.reach_steps(
                j, Pc, c, G, self.ints, self.fconst, self.iconst,
                C, radii, gflat, gcount, Z, norms, cover, J, cov_out,
            )  # fmt: skip
            if j == _kernels.DONE:
                break
            if j == _kernels.BAD_PLAN:
                as_plan(plan, m)  # raises, naming the non-finite plan
                raise AssertionError("the kernel found a number in the plan that is not finite")
            # A step the kernel leaves to the reference (a heading of norm 0, or numbers
            # that are not finite: the reference then raises).
            if j > 0:  # (the kernel wrote C[0] and radii[0] before its first step)
                g = int(gcount[j])
                c, G = C[j].copy(), gflat[j - 1, : n * g].reshape(n, g).copy()
            gone = engine.uncovered_before(Pc, cover, j)
            c, G, r, cover[j], norms[j] = engine.step(c, G, Pc[j], Z[j], upper=gone)
            if not math.isfinite(_add(c) + _add(r)):
                Zonotope(c, G)  # raises, naming the non-finite argument
            g = G.shape[1]
            C[j + 1], radii[j + 1], gcount[j + 1] = c, r, g
            gflat[j, : n * g] = G.ravel()
            gflat[j, n * self.max_gens :] = r
            G = _contiguous(G)
            c = _contiguous(c)
            j += 1
        for a in (gflat, C, J, Pc, cov_out, cover, gcount):
            a.setflags(write=False)
        counts = gcount.tolist()
        coverage = object.__new__(TubeCoverage)  # its fields as `TubeCoverage` takes them
        coverage.__dict__.update(
            excess=cov_out[:d],
            tolerance=self.tolerance,
            names=self.names,
            radius=cover,
            input_excess=cov_out[d:],
        )
        # A `ReachTube` whose sets are made when first read (`_KernelTube`), filled as
        # `trusted_instance` does, with its two private entries in the same update. The
        # sets' generators are views of one buffer: the filter's checks read it as is
        # (`packed_generators`; ``counts[0]`` is R_0's, written 0 by the kernel). The
        # tube is frozen, so the buffer stays its sets'.
        tube = object.__new__(_KernelTube)
        tube.__dict__.update(
            {
                "plan": Pc,
                "centers": C,
                "jacobians": J,
                "model": None,
                "coverage": coverage,
                "plan_invariant_generators": False,
                _PACKED: (gflat, gcount, max(counts)),
                _LAZY: (R0, C, gflat, counts, n),
            }
        )
        return tube


#: The attribute of a tube of `_Kernel.reach` that holds its generator buffer.
_PACKED = "_packed_generators"
#: The attribute of a `_KernelTube` that holds what its sets are made of.
_LAZY = "_lazy_sets"


class _KernelTube(ReachTube):
    """A `ReachTube` of `_Kernel.reach` whose sets ``R_1 .. R_N`` are made when first read.

    The same tube as one built with its sets (the same fields, frozen, compared by
    identity); ``sets`` is made on first access, from the kernel's buffers (`_sets`: views
    of them), and kept. A filter step reads most of its tubes by their buffers only
    (`packed_generators`), so those never make their sets. `dataclasses.replace` gives a
    tube with its sets given (and no buffer).
    """

    def __getattr__(self, name: str) -> Any:
        # Only for names not found otherwise: ``sets`` before its first access.
        lazy = self.__dict__.get(_LAZY) if name == "sets" else None
        if lazy is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        R0, C, gflat, counts, n = lazy
        sets = (R0, *_sets(C, gflat, counts, n))
        self.__dict__["sets"] = sets
        return sets


def packed_generators(tube: ReachTube) -> tuple[FloatArray, NDArray[np.int64], int] | None:
    """Return the generator buffer of a tube made by the compiled `LiftedReach.reach`.

    ``(gflat, gcount, g_max)``: set ``k >= 1`` of ``tube`` has the generators
    ``gflat[k - 1, : n g].reshape(n, g)`` with ``g = gcount[k]`` (both read-only; the
    sets are views of them), ``g_max`` the most of a set ``k >= 1``; its centre is the
    row ``tube.centers[k]`` (a view of it, too). None for any other
    tube (another model, the NumPy path, or a tube rebuilt with `dataclasses.replace`).
    """
    return tube.__dict__.get(_PACKED)


def _sets(C: FloatArray, gflat: FloatArray, gcount: list[int], n: int) -> list[Zonotope]:
    """Return the zonotopes ``<C[k], gflat[k - 1, : n g_k] as (n, g_k)>``, k = 1 .. N.

    ``C`` and ``gflat`` are read-only and ours (a reach's outputs), so the sets are views
    of them (`Zonotope._view`), without the copies and checks of `Zonotope._trusted`.
    """
    view = Zonotope._view
    rows = list(C)
    return [view(rows[k + 1], gflat[k, : n * g].reshape(n, g)) for k, g in enumerate(gcount[1:])]


# ---------------------------------------------------------------------- model
@dataclass(frozen=True, eq=False)
class LiftedReach(_FittedBound):
    """Data-driven reach model fitted in monomial features, with affine-arithmetic tubes.

    Build it with `LiftedReach.fit` (see its example); then `reach` computes tubes for any
    plan, behind the same interface as `zonoreach.datadriven.LipschitzReach`.

    Attributes
    ----------
    features : tuple of tuple of int
        Monomials of the regressors ``z = [x_rest; u]`` (see `feature_matrix`).
    M : ndarray, shape (n, p)
        Fitted feature coefficients: ``x_+ ≈ S x + M phi(z)`` with ``S`` the identity on
        ``invariant_dims`` (zero elsewhere).
    offset : ndarray, shape (n,)
        ``mid(B) + c_w``, the midpoint of the global residual bound plus the centre of W,
        added to every centre (with local residual bounds the step uses ``c_w`` plus the
        midpoint of its own hull instead).
    W : Zonotope
        Process-noise set.
    Z_L : Zonotope
        The global residual bound: the box ``[B_lo, B_hi]`` (the hull of
        `zonoreach.datadriven.fitting.residual_bounds` over the samples, noise not
        included) widened by ``margin``, shifted to centre ``-c_w`` (its midpoint and
        ``c_w`` are in ``offset``; ``-c_w`` cancels against the centre of W).
    L : ndarray, shape (n,)
        Lipschitz estimates of the residual ``r_i(z)`` (sound form) or of ``f_i``
        (paper form), per unit of ``||dz||_2``.
    delta : float
        Global covering radius of the samples in regressor space (used when
        ``local_delta`` is False, and as the coverage tolerance).
    local_delta : bool
        Use `local_covering_radius` of each step's query box instead of ``delta``.
    max_cells : int
        Cell budget of the local covering bound.
    input_halfwidth : ndarray, shape (m,)
    order : float
    reduction : str
    invariant_dims : tuple of int
    unit_dims : tuple of int
        The pair of state coordinates ``(cos psi, sin psi)`` normalised before they enter
        the features (empty: none).
    lipschitz : {"sound", "paper"}
    regressor_lo, regressor_hi : ndarray, shape (d,)
        Box hull of the samples in regressor space.
    residual_lo, residual_hi : ndarray, shape (n,)
        ``I_lo``, ``I_hi``.
    samples : ndarray, shape (d, T)
        Regressor samples (for the local covering radius).
    coverage_radius : float
        Largest local covering radius of a covered step (the distance up to which the
        fit's bound was checked on held-out data, at least ``delta``).
    input_gap : ndarray, shape (m,)
        Tolerance of the nominal inputs against the data's input range.
    margin : ndarray, shape (n,)
        Held-out inflation of the global bound (`zonoreach.datadriven.fitting`),
        included in ``Z_L``.
    heading_hedge : ndarray, shape (n,)
        With ``unit_dims`` and data that cannot tell how the system reads the heading's
        norm (`zonoreach.datadriven.fitting.heading_norm_verdict` "unknown"): ``L_f``, the
        Lipschitz estimate of f (the largest successor heading norm on the pair); each
        step adds the box ``L_f Delta_j`` (one generator of that length along the
        successor heading on the pair) with ``Delta_j``
        the largest ``| |h| - 1 |`` over the heading vectors h of ``R_j``. Zero when the
        data show re-normalisation.
    backend : {"auto", "numba", "numpy"}, default "auto"
        How `reach` computes its steps (the tubes agree to rounding, 1e-12 in the tests).
        ``"numpy"``: the reference `_Engine` in NumPy. ``"numba"``: the compiled kernels
        of `zonoreach.datadriven._kernels` (compiled once per machine and cached),
        raising RuntimeError when numba cannot compile them. ``"auto"``: the compiled
        kernels when they load, otherwise NumPy with one `CompiledPathWarning` (a
        RuntimeWarning) saying why. The kernels implement the ``"girard"`` reduction;
        with another, ``"auto"`` uses NumPy (and ``"numba"`` raises ValueError). Set it
        with ``dataclasses.replace(model, backend="numpy")``; `reach_box` always uses
        NumPy.
    sample_lo, sample_hi : ndarray, shape (n, T), or None
        ``D``, ``U``: the residual bounds at the samples
        (`zonoreach.datadriven.fitting.residual_bounds`); None: no local bounds.
    local_margin : ndarray, shape (n,), or None
        Held-out inflation of the local bounds (None: zero).
    local_residual : bool, default True
        Bound the residual per step near the query (`uses_local_residual`); False adds
        the global ``Z_L`` at every step.

    Examples
    --------
    The bilinear system ``x_+ = x + 0.1 x u`` is exact in the features ``1, x, u, x u``:

    >>> rng = np.random.default_rng(0)
    >>> X, U = rng.uniform(-1, 1, (1, 200)), rng.uniform(-1, 1, (1, 200))
    >>> data = Dataset(X, X + 0.1 * X * U + rng.uniform(-1e-3, 1e-3, (1, 200)), U)
    >>> model = LiftedReach.fit(data, Zonotope.box([0.0], [1e-3]),
    ...     features=[(), (0,), (1,), (0, 1)], invariant_dims=(), unit_dims=())
    >>> np.round(model.M, 3) + 0.0
    array([[0. , 1. , 0. , 0.1]])
    >>> model.reach(Zonotope.box([0.5], [0.05]), np.full((4, 1), 0.5))
    ReachTube(horizon=4, dim=1, generators=[1, 4, 7, 10, 13])
    """

    features: tuple[Feature, ...]
    M: FloatArray
    offset: FloatArray
    local_delta: bool
    max_cells: int
    unit_dims: tuple[int, ...]
    heading_hedge: FloatArray
    sample_lo: FloatArray | None = field(default=None, repr=False)
    sample_hi: FloatArray | None = field(default=None, repr=False)
    local_margin: FloatArray | None = None
    local_residual: bool = True
    regressor_scale: FloatArray | None = None
    _tree: Any = field(default=None, repr=False)
    backend: str = field(default="auto", compare=False)

    #: `reach_box` exists (the filter's trust-region adjustment may use it).
    capabilities: ClassVar[frozenset[str]] = frozenset({"plan_box"})
    # Step-independent data of `reach`, built on the first call (not copied by
    # `dataclasses.replace`, whose new model gets its own).
    _engine: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        d = int(np.asarray(self.samples).shape[0])
        if self.regressor_scale is not None:
            object.__setattr__(self, "regressor_scale", _check_scale(self.regressor_scale, d))
        points = self._points
        tree = self._tree
        if tree is None or not np.array_equal(np.asarray(tree.data), points.T):
            # (a tree handed over by `dataclasses.replace` of another metric is rebuilt)
            object.__setattr__(self, "_tree", cKDTree(points.T))
        if not isinstance(self.backend, str) or self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return int(self.M.shape[0])

    @property
    def _scale(self) -> FloatArray | None:
        """``Lambda`` (d,) of the regressor metric, None for the identity."""
        scale = self.regressor_scale
        if scale is None or bool(np.all(scale == 1.0)):
            return None
        return scale

    @property
    def _points(self) -> FloatArray:
        """The regressor samples in the metric's coordinates, ``Lambda z`` (d, T)."""
        cached = self.__dict__.get("_points_store")
        if cached is not None:
            return cached  # type: ignore[no-any-return]
        points = np.asarray(self.samples, dtype=float)
        scale = self._scale
        if scale is not None:
            points = points * scale[:, None]
        points = readonly(np.ascontiguousarray(points))
        object.__setattr__(self, "_points_store", points)
        return points

    @property
    def uses_local_residual(self) -> bool:
        """Whether each step bounds the residual locally (`local_residual_hull`).

        True when ``local_residual`` and ``local_delta`` hold and the per-sample bounds
        ``sample_lo``, ``sample_hi`` are there; otherwise every step adds the global
        ``Z_L``.
        """
        return bool(
            self.local_residual
            and self.local_delta
            and self.sample_lo is not None
            and self.sample_hi is not None
        )

    @property
    def local_margin_or_zero(self) -> FloatArray:
        """``local_margin`` (zeros when None), shape (n,)."""
        if self.local_margin is None:
            return np.zeros(self.n_states)
        return np.asarray(self.local_margin, dtype=float)

    @property
    def global_residual(self) -> tuple[FloatArray, FloatArray]:
        """The global bound ``[lo, hi]`` (n,) of ``r`` that ``Z_L`` and ``offset`` encode.

        ``offset - c_w`` plus and minus the box half-widths of ``Z_L`` (``B`` and the
        held-out ``margin``).
        """
        mid = np.asarray(self.offset, dtype=float) - self.W.center
        half = np.abs(self.Z_L.generators).sum(axis=1)
        return mid - half, mid + half

    @property
    def eps_factor(self) -> FloatArray:
        """``L`` (sound form) or ``L / 2`` (paper form): ``eps = eps_factor * radius``."""
        return np.asarray(self.L if self.lipschitz == "sound" else self.L / 2.0)

    # ------------------------------------------------------------------ fitting
    @classmethod
    def fit(
        cls,
        dataset: Dataset,
        W: Zonotope,
        *,
        features: Sequence[Sequence[int]] | None = None,
        unit_dims: Sequence[int] | str = "auto",
        L: Any = None,
        delta: float | None = None,
        local_delta: bool = True,
        max_cells: int = MAX_CELLS,
        min_dist: float | None = None,
        regressor_scale: Any = "identity",
        finite_sample_factor: float | None = None,
        **options: Unpack[FitKeywords],
    ) -> LiftedReach:
        """Return the lifted reach model fitted to ``dataset`` with noise set ``W``.

        Fit ``M = (Y - c_w 1^T) Phi^+`` with ``Phi = phi(Z)`` the feature matrix of the
        regressors ``Z = [X_minus[rest]; U_minus]`` and ``Y`` the next states (increments
        on ``invariant_dims``), as in `LipschitzReach.fit`. The residual is bounded at
        every sample by `zonoreach.datadriven.fitting.residual_bounds` (the noise counted
        once: it assumes the noise lies in the box of W and the residual is Lipschitz
        with ``L``), globally in ``Z_L`` and, per step, near the query (module doc).

        Parameters
        ----------
        dataset : Dataset
            ``X_minus`` (n, T), ``X_plus`` (n, T), ``U_minus`` (m, T).
        W : Zonotope
            Process-noise zonotope in R^n.
        features : sequence of tuple of int, optional
            Monomials of ``z = [x_rest; u]`` (indices into z; see `feature_matrix`).
            Default: `zonoreach.datadriven.fitting.default_features`, for a generic black
            box: ``1``, every ``z_i``, every ``z_i z_j`` (``i < j``) and, when the data
            are enough to fit them in each held-out half (20 transitions per feature),
            every ``z_i z_j z_k`` (``i < j < k``: a bicycle's ``sin psi v delta``). With
            ``invariant_dims=(0, 1)`` use `UNICYCLE_FEATURES` for
            `zonoreach.sim.Unicycle` and `BICYCLE_FEATURES` for
            `zonoreach.sim.KinematicBicycle` (their indices assume
            ``z = [cos psi, sin psi, u0, u1]``).
        unit_dims : "auto", pair of int or (), default "auto"
            State coordinates ``(cos psi, sin psi)`` of a heading vector whose regressors
            are normalised, in the fit and in every reach step (`regressor_form`), so that
            the data and the query sets lie on the same circle. Tested against the data
            (`zonoreach.datadriven.fitting.check_heading_normalisation`): data whose
            successors' heading norm follows the predecessors' (a heading propagated by a
            rotation) raise ValueError; data that cannot tell (every recorded heading on
            the circle) get the hedge ``heading_hedge``. ``"auto"``: the first pair of
            regressor states whose recorded norms all lie within 0.1 of 1, unless the
            data show the norm following (then ``()``); ``()``: no normalisation.
        L : array_like, shape (n,), optional
            User-supplied Lipschitz bounds (replacing the estimate).
        delta : float, optional
            User-supplied global covering radius (replacing the estimate).
        local_delta : bool, default True
            Bound the covering radius per step over the query box (`local_covering_radius`);
            False uses the global ``delta`` at every step.
        max_cells : int, default 64
            Cell budget of the local covering bound.
        min_dist : float, optional
            Passed to `lipschitz_constants`.
        regressor_scale : "identity", "auto" or array_like, shape (d,), default "identity"
            ``Lambda``, the diagonal of the regressor metric: every distance in regressor
            space that the bound uses (``L``, the covering radii, the residual bounds'
            neighbours, coverage) is ``||Lambda (z - z')||_2``. ``"identity"``: the
            plain 2-norm. ``"auto"`` (opt-in): chosen from the data
            (`zonoreach.datadriven.fitting.choose_regressor_scale`; the identity with a
            user-supplied ``L`` or ``delta``, or ``lipschitz="paper"``): tighter tubes on
            robots whose residual slopes differ by coordinate, but a slower filter step
            (the covering scan prunes less) and, on some robots, covering radii close to
            the tolerance that leave the filter's adjusted plans uncovered (docs'
            guarantee page). An array: positive finite scales, one per regressor (``L``,
            ``delta`` and ``min_dist``, if given, are then in the scaled metric).
        finite_sample_factor : float, optional
            Multiplies the estimated ``L`` (not a user's), in the fit and in its held-out
            halves: the sampled maxima under-estimate the residual's slope where the data
            are sparse. Default: the documented rule
            `zonoreach.datadriven.fitting.spacing_factor` of the regressor samples
            (`FINITE_SAMPLE_FACTOR` = 3, raised in proportion to the samples' spacing
            beyond `SPACING_REFERENCE`; the docs' guarantee page). At least 1; a smaller
            value than the rule's is a statement of yours that the data resolve the slope
            (dense data, or a residual far above the noise).
        **options
            The options every model's ``fit`` shares (`FitKeywords`; Other Parameters),
            checked by `validate_fit`.

        Returns
        -------
        LiftedReach

        Other Parameters
        ----------------
        invariant_dims : sequence of int
            Translation-invariant state coordinates (SPEC.md §3b), e.g. ``(0, 1)`` for
            a mobile robot's planar position; tested against the data
            (`zonoreach.datadriven.fitting.check_translation_invariance`). Default
            ``()``: none assumed.
        lipschitz : {"sound", "paper"}
            As in `LipschitzReach.fit`: ``eps_i = L_i rho`` with ``L_i`` of the residual, or
            ``L_i rho / 2`` with ``L_i`` of ``f_i`` (not an upper bound in general).
            Default ``"sound"``.
        input_halfwidth : float or array_like, shape (m,)
            Half-widths of the input zonotopes. Default ``0.01``.
        order : float
            Reduction order of the tube sets. Default ``20``.
        reduction : {"girard", "pca", "combastel"}
            Generator reduction of the tube sets. Default ``"girard"``.
        sparse_data : {"refuse", "allow"}
            With ``L`` estimated, data holding fewer than
            `zonoreach.datadriven.fitting.SAMPLES_PER_REGRESSOR` (100) transitions per
            regressor (a state not in ``invariant_dims``, or an input) are refused with a
            ValueError (default ``"refuse"``): on data this sparse the estimated bounds
            have missed true successors (docs' guarantee page, "Sparse data"). Record
            more transitions, or state ``L`` yourself (a user's ``L`` is not checked), or
            pass ``"allow"`` to fit them anyway, with a
            `zonoreach.datadriven.fitting.SparseDataWarning` and no guarantee.
            A ``finite_sample_factor`` of yours does not count as such a statement: it
            states the factor, not that the data suffice.

        Raises
        ------
        TypeError
            ``dataset`` is not a Dataset, ``W`` not a Zonotope, bad feature types, or an
            unknown keyword (the message names it).
        ValueError
            Dimension mismatches, too few samples, bad features or options; with ``L``
            estimated, fewer than `zonoreach.datadriven.fitting.SAMPLES_PER_REGRESSOR`
            transitions per regressor, unless ``sparse_data="allow"``.

        Examples
        --------
        A unicycle ``p_+ = p + v dt (cos psi, sin psi)``, ``psi_+ = psi + omega dt`` is
        bilinear in ``(v, cos psi, sin psi)``, so its position increments are features:

        >>> import numpy as np
        >>> rng = np.random.default_rng(0)
        >>> psi, U = rng.uniform(-np.pi, np.pi, 400), rng.uniform([0, -0.5], [0.5, 0.5], (400, 2))
        >>> X = np.stack([np.zeros(400), np.zeros(400), np.cos(psi), np.sin(psi)])
        >>> turn = psi + 0.1 * U[:, 1]
        >>> Xp = np.stack([0.1 * U[:, 0] * X[2], 0.1 * U[:, 0] * X[3], np.cos(turn), np.sin(turn)])
        >>> Xp = Xp + rng.uniform(-1e-4, 1e-4, Xp.shape)              # noise in W
        >>> W = Zonotope.box(np.zeros(4), np.full(4, 1e-4))
        >>> model = LiftedReach.fit(Dataset(X, Xp, U.T), W, features=UNICYCLE_FEATURES,
        ...                         invariant_dims=(0, 1))
        >>> width = model.residual_hi - model.residual_lo
        >>> bool(np.all(width[:2] < 4e-4))          # position residual: noise-sized only
        True
        >>> R0 = Zonotope.box([0.0, 0.0, 1.0, 0.0], [0.05, 0.05, 0.01, 0.01])
        >>> tube = model.reach(R0, [[0.3, 0.2]] * 3)
        >>> len(tube.sets), tube.plan_invariant_generators, tube.model is None
        (4, False, True)
        """
        opts = validate_fit(dataset, W, **options)
        lipschitz = opts.lipschitz
        as_bool(local_delta, "local_delta")
        cells = as_positive_int(max_cells, "max_cells")
        if finite_sample_factor is not None:
            factor = as_real_scalar(finite_sample_factor, "finite_sample_factor")
            if not 1.0 <= factor < np.inf:
                raise ValueError(f"finite_sample_factor must be finite and >= 1, got {factor}")
        n, m, inv = opts.n, opts.m, opts.invariant_dims
        rest = list(opts.rest)
        Xm, Xp, Um = dataset.X_minus, dataset.X_plus, dataset.U_minus
        if isinstance(unit_dims, str):
            if unit_dims != "auto":
                raise ValueError(f"unit_dims must be 'auto', () or a pair, got {unit_dims!r}")
            pair = find_heading(Xm, Xp, rest)
            follows = bool(pair) and heading_norm_verdict(Xm, Xp, pair, W) == "follows"
            unit = () if follows else pair
        else:
            unit = _unit_dims(unit_dims, rest, inv)
        d = len(rest) + m
        feats = _check_features(
            default_features(d, dataset.n_samples) if features is None else features, d
        )
        verdict = check_heading_normalisation(Xm, Xp, unit, W)
        Z, Y = opts._split(dataset)
        _normalize_headings(Z, rest, unit)
        if finite_sample_factor is None:
            factor = spacing_factor(Z)
        Phi = _feature_values(feats, Z)
        znames = opts._regressor_names()
        names = ["*".join(znames[i] for i in f) if f else "1" for f in feats]
        auto = isinstance(regressor_scale, str) and regressor_scale == "auto"
        if isinstance(regressor_scale, str) and regressor_scale == "identity":
            scale = np.ones(d)
        elif not auto:
            scale = _check_scale(regressor_scale, d)
        elif L is not None or delta is not None or lipschitz != "sound":
            scale = np.ones(d)  # a user's L or delta is per unit of ||dz||_2
        else:
            # Query boxes of the score: a share of the data's range on the states, the
            # input zonotopes' half-widths on the inputs.
            query_box = np.concatenate(
                [SCALE_BOX * np.ptp(Z[: len(rest)], axis=1), opts.input_halfwidth]
            )
            scale = choose_regressor_scale(
                Phi,
                Y,
                Z,
                W,
                min_dist=min_dist,
                groups=dataset.trajectory_ids,
                box=query_box,
                inputs=m,
                factor=factor,
            )
        # Every distance the bound uses is ||Lambda dz||_2.
        Zs = Z * scale[:, None]
        reg = opts._regression(
            dataset,
            W,
            Phi,
            Zs,
            Y,
            names,
            L=L,
            delta=delta,
            min_dist=min_dist,
            lipschitz_factor=factor,
        )
        M, I_lo, I_hi, L_v, delta_v = reg.M, reg.residual_lo, reg.residual_hi, reg.L, reg.delta
        hedge = np.zeros(n)
        if unit and verdict == "unknown":
            # The data never left the circle: how the system reads the heading's norm is
            # unknown. Reading h instead of h / |h| changes f by at most L_f | |h| - 1 |
            # if f is no more sensitive across the circle than along it (L_f: of f).
            noise = np.abs(W.generators).sum(axis=1)
            hedge = _lipschitz(Z, Y, min_dist, noise).copy()
            # The heading pair: a norm-following system scales its successor's heading by
            # |h|, so the error is along that heading, of length | |h| - 1 | |f_h| with
            # |f_h| at most the largest recorded successor norm.
            hk = list(unit)
            hedge[hk] = float(np.hypot(Xp[hk[0]], Xp[hk[1]]).max())
        # Z_L: the bound [B_lo, B_hi] of r at the samples (`residual_bounds`, noise not
        # included) and the held-out margin, one axis-aligned box; its centre -c_w cancels
        # W's, and mid(B) + c_w goes in the offset (each step adds W once).
        box = Interval(reg.bound_lo, reg.bound_hi)
        Z_L = Zonotope.box(-W.center, box.radius + reg.margin)
        return cls(
            features=feats,
            M=readonly(M),
            offset=readonly(box.center + W.center),
            W=W,
            Z_L=Z_L,
            L=readonly(L_v),
            delta=delta_v,
            local_delta=bool(local_delta),
            max_cells=cells,
            unit_dims=unit,
            regressor_lo=readonly(Z.min(axis=1)),
            regressor_hi=readonly(Z.max(axis=1)),
            residual_lo=I_lo,
            residual_hi=I_hi,
            samples=readonly(Z),
            coverage_radius=float(reg.radius),
            input_gap=input_gaps(Um),
            margin=reg.margin,
            heading_hedge=readonly(hedge),
            sample_lo=reg.sample_lo,
            sample_hi=reg.sample_hi,
            local_margin=reg.local_margin,
            regressor_scale=readonly(np.asarray(scale, dtype=float)),
            **opts._options(),
        )

    # ------------------------------------------------------------------ reach
    def _selection(self) -> FloatArray:
        S = np.zeros((self.n_states, self.n_states))
        inv = list(self.invariant_dims)
        S[inv, inv] = 1.0
        return S

    def covering_bound(self, lo: Any, hi: Any) -> float:
        """Return the covering radius used for a query box ``[lo, hi]`` in regressor space.

        Parameters
        ----------
        lo, hi : array_like, shape (d,)
            Box in regressor coordinates ``z = [x_rest; u]``.

        Returns
        -------
        float
            `local_covering_radius` of the box against the samples (``max_cells`` cells) if
            ``local_delta``, else the global ``delta``.

        Raises
        ------
        ValueError
            If ``lo`` or ``hi`` do not have d entries.

        Examples
        --------
        >>> model = bilinear_model  # LiftedReach of x+ = x + 0.1 x u (src/conftest.py)
        >>> near = model.covering_bound([0.4, 0.4], [0.6, 0.6])   # inside the data
        >>> far = model.covering_bound([2.0, 2.0], [3.0, 3.0])    # beyond it
        >>> bool(near < model.delta < far)
        True
        """
        if not self.local_delta:
            return self.delta
        d = self.samples.shape[0]
        lo_v, hi_v = as_vector(lo, "lo", d), as_vector(hi, "hi", d)
        scale = self._scale
        if scale is not None:  # the box in the metric's coordinates
            lo_v, hi_v = lo_v * scale, hi_v * scale
        return _covering_bound(self._tree, lo_v, hi_v, self.max_cells)

    def regressor_form(self, R: Zonotope, u: Any) -> tuple[FloatArray, FloatArray]:
        """Return affine forms ``(z_0, G_z)`` enclosing the regressors of ``R x U(u)``.

        For every state ``x = c + G xi_x`` of ``R`` and input ``u + diag(eps_u) xi_u`` there
        is ``eta in [-1, 1]^2`` with ``z(x, u) = z_0 + G_z [xi_x; xi_u; eta]``, where ``z``
        takes the regressor coordinates of x (with ``unit_dims`` normalised to unit length)
        and the input. The normalisation is enclosed by its linearisation at the centre
        with exact radial and tangential error bounds (``eta``), or by the box hull of the
        arc for wide sets.

        Parameters
        ----------
        R : Zonotope
            State set ``<c, G>`` in R^n with g generators.
        u : array_like, shape (m,)
            Nominal input.

        Returns
        -------
        z0 : ndarray, shape (d,)
        Gz : ndarray, shape (d, g + m' + k)
            Columns: the generators of ``R`` (same order, so the regressors stay correlated
            with the state), those of ``U`` (``m'`` nonzero half-widths), then ``k = 2``
            independent columns for the normalisation remainder (``k = 0`` without
            ``unit_dims``).

        Raises
        ------
        TypeError, ValueError
            ``R`` not a Zonotope of dimension n, or a bad ``u``.

        Examples
        --------
        >>> model = bilinear_model  # LiftedReach of x+ = x + 0.1 x u (src/conftest.py)
        >>> z0, Gz = model.regressor_form(Zonotope.box([0.5], [0.05]), [0.2])
        >>> z0, Gz              # z = [x; u]: the state generator, then the input's
        (array([0.5, 0.2]), array([[0.05, 0.  ],
               [0.  , 0.01]]))
        """
        if not isinstance(R, Zonotope):
            raise TypeError(f"R must be a Zonotope, got {type(R).__name__}")
        if R.dim != self.n_states:
            raise ValueError(f"R must have dimension {self.n_states}, got {R.dim}")
        rest = list(self.regressor_dims)
        m = self.n_inputs
        uj = as_vector(u, "u", m)
        G = R.generators
        g = G.shape[1]
        keep_u = self.input_halfwidth > 0
        Gu = np.diag(self.input_halfwidth)[:, keep_u]
        nu = len(self.unit_dims)
        Gz = np.zeros((len(rest) + m, g + Gu.shape[1] + nu))
        Gz[: len(rest), :g] = G[rest]
        Gz[len(rest) :, g : g + Gu.shape[1]] = Gu
        z0 = np.concatenate([R.center[rest], uj])
        if nu:
            k = [rest.index(i) for i in self.unit_dims]
            c, Gc, E = _normalize_form(z0[k], Gz[k, :g])
            z0[k] = c
            Gz[np.ix_(k, range(g))] = Gc
            Gz[np.ix_(k, g + Gu.shape[1] + np.arange(nu))] = E
        return z0, Gz

    def _step(
        self, R: Zonotope, u: FloatArray, upper: bool = False
    ) -> tuple[FloatArray, FloatArray, float]:
        """Return centre and (unreduced) generators of ``R_{j+1}``, and the covering radius
        ``rho`` of its Lipschitz term ``L rho`` (with ``upper`` and ``local_delta``, the
        upper bound `_corner_bound` of it, as `_Engine.step`)."""
        g = R.n_generators
        z0, Gz = self.regressor_form(R, u)
        phi0, Gphi, rem = _enclose(self.features, z0, Gz)
        r = np.abs(Gz).sum(axis=1)
        if upper and self.local_delta:
            lam = np.ones(r.shape[0]) if self._scale is None else self._scale
            rho = _corner_bound(self._points, (z0 - r) * lam, (z0 + r) * lam)
        else:
            rho = self.covering_bound(z0 - r, z0 + r)
        eps = self.eps_factor * rho
        disc: FloatArray | None = np.zeros((self.n_states, 0))
        if self.unit_dims and np.any(self.heading_hedge):
            k = list(self.unit_dims)
            dev = _norm_deviation(R.center[k], R.generators[k])
            rest_hedge = self.heading_hedge.copy()
            rest_hedge[k] = 0.0
            eps = eps + rest_hedge * dev
            disc = None  # after the centre
        S = self._selection()
        lin = self.M @ Gphi
        lin[:, :g] += S @ R.generators
        offset, G_L = self.offset, self.Z_L.generators
        if self.uses_local_residual:  # Z_L of this step: `local_residual_hull`
            assert self.sample_lo is not None and self.sample_hi is not None
            lo, hi = z0 - r, z0 + r
            scale = self._scale
            if scale is not None:  # the box in the metric's coordinates
                lo, hi = lo * scale, hi * scale
            b_lo, b_hi = local_residual_hull(
                self._points, self.sample_lo, self.sample_hi, lo, hi, rho
            )
            mid, half = _residual_box(b_lo, b_hi, self.local_margin_or_zero, *self.global_residual)
            offset = self.W.center + mid
            G_L = np.diag(half)
        # The noise, residual and Lipschitz boxes are axis-aligned: merged into one box.
        boxes = merge_axis_aligned(np.concatenate([self.W.generators, G_L, np.diag(eps)], axis=1))
        cn = S @ R.center + self.M @ phi0 + offset
        if disc is None:
            h = float(self.heading_hedge[self.unit_dims[0]])
            disc = _disc_generators(cn, np.array(self.unit_dims), h * dev, self.n_states)
        Gn = np.concatenate([lin, self.M[:, rem > 0] * rem[rem > 0], boxes, disc], axis=1)
        Gn = Gn[:, np.any(Gn != 0, axis=0)]
        return cn, Gn, rho

    def reach(self, R0: Zonotope, plan: Any) -> ReachTube:
        """Return the reach tube of ``plan`` from the initial set ``R0``.

        Parameters and errors as in `ReachModelBase.reach`.

        Returns
        -------
        ReachTube
            ``N + 1`` sets (reduced to ``order``), ``plan_invariant_generators=False``,
            ``model=None`` (the centres are not affine in the plan), and ``jacobians`` from
            the centre-only chain rule (`center_jacobians`). ``coverage.radius[j]`` is
            the local covering radius of step j up to the first step above the tolerance;
            past it (and from step 0 when a nominal input leaves the data's range) it is
            an upper bound of it (`_corner_bound`), which the step's Lipschitz term uses
            too: the tube is uncovered then, and still an enclosure under the bound.

        Examples
        --------
        >>> model = bilinear_model  # LiftedReach of x+ = x + 0.1 x u (src/conftest.py)
        >>> plan = np.full((4, 1), 0.5)
        >>> tube = model.reach(Zonotope.box([0.5], [0.05]), plan)
        >>> x, inside = 0.5, []
        >>> for k, u in enumerate(plan[:, 0], start=1):  # the true, noise-free system
        ...     x = x + 0.1 * x * u
        ...     inside.append(bool(tube.sets[k].contains([x])))
        >>> inside, tube.plan_invariant_generators
        ([True, True, True, True], False)
        """
        self._check_initial(R0)
        engine = self._engine_ready()
        kernel = engine.kernel
        if kernel is not None:
            m = self.n_inputs
            if (  # a float64 (N, m) array: as_plan's finiteness check is the kernel's
                type(plan) is np.ndarray
                and plan.dtype == _F64
                and plan.ndim == 2
                and plan.shape[1] == m
            ):
                return kernel.reach(engine, R0, plan, plan)  # type: ignore[no-any-return]
            return kernel.reach(engine, R0, plan, as_plan(plan, m))  # type: ignore[no-any-return]
        P = as_plan(plan, self.n_inputs)
        N, n = P.shape[0], self.n_states
        sets = [R0]
        C = np.empty((N + 1, n))
        radii = np.empty((N + 1, n))
        Z = np.ones((N, engine.d + 1))  # linearisation points of the Jacobians
        norms = np.ones(N)
        cover = np.empty(N)
        c, G = R0.center, R0.generators
        C[0], radii[0] = c, np.abs(G).sum(axis=1)
        step, trusted = engine.step, Zonotope._trusted
        gone = engine.uncovered_before(P, cover, 0)
        tol = engine.tolerance
        for j in range(N):  # a recursion: each set needs the previous one
            c, G, r, cover[j], norms[j] = step(c, G, P[j], Z[j], upper=gone)
            gone = gone or not cover[j] <= tol  # uncovered from here on
            if math.isfinite(_add(c) + _add(r)):
                G.setflags(write=False)  # a fresh array: no copy needed
                sets.append(trusted(c, G))
            else:
                sets.append(Zonotope(c, G))  # raises, naming the non-finite argument
            C[j + 1], radii[j + 1] = c, r
        J = np.zeros((N + 1, N, n, self.n_inputs))
        if N:
            A, B = engine.jacobians(Z, norms)
            for j in range(N):  # the chain rule: each row of J needs the previous one
                np.matmul(A[j], J[j, :j], out=J[j + 1, :j])
                J[j + 1, j] = B[j]
        C.setflags(write=False)  # C and J are ours: read-only without a copy
        J.setflags(write=False)
        return ReachTube(
            sets=tuple(sets),
            plan=readonly(P),
            centers=C,
            jacobians=J,
            model=None,
            coverage=self._coverage_of(C, radii, P, step_radius=cover),
            plan_invariant_generators=False,
        )

    def _engine_ready(self) -> _Engine:
        engine = self._engine
        if engine is None:
            engine = _Engine(self)
            engine.kernel = self._kernel(engine)
            object.__setattr__(self, "_engine", engine)
        return engine

    def _kernel(self, engine: _Engine) -> _Kernel | None:
        """Return the compiled path of `reach` chosen by ``backend`` (None: NumPy)."""
        if self.backend == "numpy":
            return None
        if self.reduction != "girard":
            if self.backend == "numba":
                raise ValueError(
                    f"backend 'numba' implements the 'girard' reduction only, got "
                    f"reduction={self.reduction!r}; use backend='auto' or 'numpy'"
                )
            return None
        try:
            _kernels.load()
        except _kernels.CompileError as exc:
            if self.backend == "numba":
                raise RuntimeError(f"backend 'numba' is unavailable: {exc}") from exc
            warnings.warn(
                _kernels.CompiledPathWarning(
                    f"LiftedReach.reach falls back to NumPy (about 20 times slower): {exc}"
                ),
                stacklevel=4,
            )
            return None
        return _Kernel(engine, self)

    def reach_box(self, R0: Zonotope, plan_lo: Any, plan_hi: Any) -> PlanBoxTube:
        """Return the tubes of every plan in the box ``[plan_lo, plan_hi]`` at once.

        The plan enters the recursion as ``u_j = mid_j + diag(half_j) xi_j`` with one
        symbol ``xi_j in [-1, 1]^m`` per step, like the input uncertainty, but the symbols'
        generators are never reduced. Affine arithmetic holds for every value of every
        symbol, so fixing ``xi`` at a plan's value leaves an enclosure of that plan's
        trajectories: the sets ``<c_k + J_k (u - mid), G_k>`` of `PlanBoxTube.tube_at`, where
        ``J_k`` (the plan symbols' generators over ``half``) is exact in the box, not a
        linearisation. The price: every remainder and covering radius is bounded over the
        whole box, so a box tube is wider than `reach`'s tube of one plan.

        Parameters
        ----------
        R0 : Zonotope
            Initial set in R^n.
        plan_lo, plan_hi : array_like, shape (N, m)
            The plan box, ``plan_lo <= plan_hi`` (equal rows: a fixed input).

        Returns
        -------
        PlanBoxTube

        Raises
        ------
        TypeError, ValueError
            ``R0`` not a Zonotope of dimension n, bad shapes, non-finite entries, or
            ``plan_lo > plan_hi``.

        Examples
        --------
        >>> model = bilinear_model  # LiftedReach of x+ = x + 0.1 x u (src/conftest.py)
        >>> box = model.reach_box(Zonotope.box([0.5], [0.05]), np.full((4, 1), 0.3),
        ...                       np.full((4, 1), 0.6))
        >>> tube = box.tube_at(np.full((4, 1), 0.45))
        >>> x, inside = 0.5, []
        >>> for k in range(1, 5):                  # the true, noise-free system
        ...     x = x + 0.1 * x * 0.45
        ...     inside.append(bool(tube.sets[k].contains([x])))
        >>> inside, tube.plan_invariant_generators
        ([True, True, True, True], True)
        """
        self._check_initial(R0)
        m, n = self.n_inputs, self.n_states
        lo = as_plan(plan_lo, m)
        hi = as_matrix(plan_hi, "plan_hi", rows=lo.shape[0], cols=m)
        if np.any(lo > hi):
            raise ValueError("plan_lo must be <= plan_hi")
        engine = self._engine_ready()
        N = lo.shape[0]
        mid, half = (lo + hi) / 2.0, (hi - lo) / 2.0
        P = N * m
        C = np.empty((N + 1, n))
        radii = np.empty((N + 1, n))
        gens: list[FloatArray] = [R0.generators]
        J = np.zeros((N + 1, N, n, m))
        zj = np.ones(engine.d + 1)
        c = R0.center
        G = np.concatenate([np.zeros((n, P)), R0.generators], axis=1)
        C[0], radii[0] = c, np.abs(R0.generators).sum(axis=1)
        cover = np.empty(N)
        scale = np.divide(1.0, half, out=np.zeros_like(half), where=half > 0).ravel()
        for j in range(N):  # a recursion: each set needs the previous one
            c, G, r, cover[j], _ = engine.step(c, G, mid[j], zj, plan=(P, j * m, half[j]))
            if not math.isfinite(_add(c) + _add(r)):
                Zonotope(c, G)  # raises, naming the non-finite argument
            C[j + 1], radii[j + 1] = c, r
            J[j + 1] = (G[:, :P] * scale).reshape(n, N, m).transpose(1, 0, 2)
            rest = G[:, P:]
            gens.append(rest[:, rest.any(axis=0)])
        for a in (C, J):
            a.setflags(write=False)
        for Gk in gens[1:]:
            Gk.setflags(write=False)
        # The regressor box of every plan in the box: states from the full sets (plan
        # symbols included), inputs over [lo, hi] (the union of the two input extremes).
        cov_lo = self._coverage_of(C, radii, lo, step_radius=cover)
        cov_hi = self._coverage_of(C, radii, hi, step_radius=cover)
        coverage = TubeCoverage(
            readonly(np.maximum(cov_lo.excess, cov_hi.excess)),
            cov_lo.tolerance,
            cov_lo.names,
            cov_lo.radius,
            readonly(np.maximum(cov_lo.input_excess, cov_hi.input_excess)),
        )
        return PlanBoxTube(
            generators=tuple(gens),
            centers=C,
            jacobians=J,
            plan_lo=readonly(lo),
            plan_hi=readonly(hi),
            coverage=coverage,
        )

    def _reference_reach(self, R0: Zonotope, plan: Any) -> ReachTube:
        """Return `reach` computed step by step with the generic, validating functions.

        The straightforward form of the recursion (`_step`: `regressor_form`,
        `_enclose`, `covering_bound`, `merge_axis_aligned`, then `reduce_generators` and
        `center_jacobians`, `coverage`); `reach` computes the same tube on plain arrays.
        Kept as the reference of the tests and benchmarks.
        """
        self._check_initial(R0)
        P = as_plan(plan, self.n_inputs)
        sets = [R0]
        R = R0
        # Past the first step whose covering radius exceeds the tolerance (or with an
        # input outside the data's range: not covered whatever follows), the steps take
        # the upper bound `_corner_bound` of their covering radius, as `reach` does.
        C0 = np.tile(R0.center, (P.shape[0] + 1, 1))
        steps = np.zeros(P.shape[0])
        gone = bool(self._coverage_of(C0, 0.0 * C0, P, step_radius=steps).input_excess.any())
        for j in range(P.shape[0]):  # a recursion: each set needs the previous one
            c, G, rho = self._step(R, P[j], upper=gone)
            if self.local_delta and not rho <= self.coverage_radius:
                gone = True
            # Sweep first: reduction keeps or boxes generators, so no tiny entry comes back.
            R = Zonotope(c, reduce_generators(_sweep_tiny(G), self.reduction, self.order))
            sets.append(R)
        C = np.stack([Z.center for Z in sets])
        return ReachTube(
            sets=tuple(sets),
            plan=readonly(P),
            centers=readonly(C),
            jacobians=readonly(self.center_jacobians(C, P)),
            model=None,
            coverage=self.coverage(sets, P),
            plan_invariant_generators=False,
        )

    def center_jacobians(self, centers: Any, plan: Any) -> FloatArray:
        """Return ``J[k, h] = dc_k/du_h`` of the centre map at the given centres, (N+1, N, n, m).

        The centre map is ``c_{j+1} = S c_j + M phi(z(c_j, u_j)) + offset`` (``z`` with the
        ``unit_dims`` normalised); its Jacobians
        ``A_j = S + M dphi/dx``, ``B_j = M dphi/du`` at ``(c_j, u_j)`` give
        ``J[k, h] = A_{k-1} ... A_{h+1} B_h`` for ``h < k`` (zero otherwise). The
        affine-arithmetic centre shift (which depends on the generators) is left out: this
        is the centre-only chain rule of SPEC.md §3.5b.

        Parameters, returns and errors as in `ReachModelBase.center_jacobians`, with the
        centres required (the Jacobians depend on them).

        Examples
        --------
        >>> model = bilinear_model  # LiftedReach of x+ = x + 0.1 x u (src/conftest.py)
        >>> C, plan = np.array([[0.5], [0.525]]), np.array([[0.5]])
        >>> J = model.center_jacobians(C, plan)   # dc_1/du_0 = 0.1 c_0
        >>> J.shape, round(float(J[1, 0, 0, 0]), 3)
        ((2, 1, 1, 1), 0.05)
        """
        P = as_plan(plan, self.n_inputs)
        N = P.shape[0]
        C = as_matrix(centers, "centers", rows=N + 1, cols=self.n_states)
        n, m = self.n_states, self.n_inputs
        rest = list(self.regressor_dims)
        S = self._selection()
        J = np.zeros((N + 1, N, n, m))
        # Sequential: each row of J is built from the previous one.
        k = [rest.index(i) for i in self.unit_dims]
        for j in range(N):
            z = np.concatenate([C[j, rest], P[j]])
            Dn = np.eye(z.shape[0])  # d z_used / d z: the normalisation of unit_dims
            if k:
                rho = float(np.linalg.norm(z[k]))
                z[k] = z[k] / rho
                Dn[np.ix_(k, k)] = (np.eye(2) - np.outer(z[k], z[k])) / rho
            D = self.M @ _feature_gradients(self.features, z) @ Dn  # (n, d)
            A = S.copy()
            A[:, rest] += D[:, : len(rest)]
            B = D[:, len(rest) :]
            J[j + 1, :j] = np.einsum("ab,hbm->ham", A, J[j, :j])
            J[j + 1, j] = B
        return J

    def _coverage_spec(self) -> CoverageSpec:
        """The base's spec without clipping the heading boxes: `coverage` judges the sets
        as given, as `reach` reports them (their heading coordinates not normalised).

        >>> model = bilinear_model  # LiftedReach of x+ = x + 0.1 x u (src/conftest.py)
        >>> plan = np.full((4, 1), 0.5)
        >>> model.coverage(model.reach(Zonotope.box([0.5], [0.05]), plan).sets, plan).covered
        True
        >>> model.coverage([Zonotope.point([3.0])] * 5, plan).covered
        False
        """
        return replace(super()._coverage_spec(), clip_dims=(), scale=self._scale)

    def __repr__(self) -> str:
        return (
            f"LiftedReach(n={self.n_states}, m={self.n_inputs}, features={len(self.features)}, "
            f"lipschitz={self.lipschitz!r}, delta={self.delta:.3g}, "
            f"local_delta={self.local_delta}, order={self.order:g}, "
            f"invariant_dims={self.invariant_dims}, unit_dims={self.unit_dims}"
            f"{_scale_repr(self._scale)})"
        )

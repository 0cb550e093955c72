"""Collision checks of reach tubes against obstacles, with gradients and certificates.

For a tube set ``R = <c_R, G_R>`` (projected to the position plane) and an obstacle
``O = <c_O, G_O, A_O, b_O>``, the emptiness LP of ``R ∩ O`` (SPEC.md §2) gives ``v*``:
the pair is disjoint iff ``v* > 1``. Its dual ``lam`` satisfies ``dv*/db = lam`` and the last
block of ``b`` is ``c_O - c_R``, so ``dv*/dc_R = -lam_last``.

Exact 2-D fast path (plain zonotope obstacles): ``v*`` is the gauge of the zonotope
``<0, [G_R, G_O]>`` (that is, of ``R ⊕ (-O)`` centred) at ``d = c_O - c_R``,

    v* = max_j |n_j . d| / sum_i |n_j . g_i|,

over unit normals ``n_j`` that include every edge normal of ``[G_R, G_O]`` (plus the two
axes, which makes flat sets exact too). Everything but ``|n_j . d|`` depends only on the
generators, which a plan never changes (SPEC.md §3.5), so `GaugeTable` computes it once
and every later evaluation costs ``O(K O (P + Q))``. The arg-max normal gives the gradient
``dv*/dc_R = -sign(n . d) n / den`` and a dual certificate ``lam = sign(n . d) n / den``
with ``||[G_R, -G_O]^T lam||_1 = 1`` and ``d . lam = v*``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    FloatArray,
    as_float_array,
    as_matrix,
    as_tolerance,
    frozen,
    readonly,
)
from zonoreach.adjust import _kernels
from zonoreach.datadriven.reach import ReachTube
from zonoreach.sets import ConZonotope, EmptinessCertificate, Zonotope
from zonoreach.sets._geometry import merge_axis_padded, merge_parallel_padded
from zonoreach.sets.emptiness import EmptinessLP

_EPS = float(np.finfo(np.float64).eps)

__all__ = [
    "CollisionReport",
    "DualRow",
    "GaugeTable",
    "LPTable",
    "PairEvaluator",
    "TubeSide",
    "check_tube",
    "evaluate_report",
]

CERT_TOL = 1e-9
"""Pairs count as disjoint only if ``v* > 1 + CERT_TOL`` and their proof verifies at this
tolerance (the default ``tol`` of `EmptinessCertificate.verify`, which
`CollisionReport.verify` uses)."""

Obstacle = Zonotope | ConZonotope
#: `PairEvaluator._evaluate`'s result: ``v`` (K, O), ``grad`` (K, O, 2), the duals, the
#: method per pair, and which pairs carry a proof of disjointness (K, O).
_Evaluation = tuple[
    FloatArray, FloatArray, list[list[FloatArray | None]], NDArray[np.str_], NDArray[np.bool_]
]


def _perp_unit(G: FloatArray) -> FloatArray:
    """Return unit normals (..., p, 2) perpendicular to the columns of G (..., 2, p)."""
    N = np.stack([-G[..., 1, :], G[..., 0, :]], axis=-1)
    norm = np.linalg.norm(N, axis=-1, keepdims=True)
    return np.divide(N, norm, out=np.zeros_like(N), where=norm > 0)


class TubeSide:
    """The plan-independent, obstacle-independent part of a `GaugeTable`.

    Built once from the position-plane generators of the K tube sets (merged parallel
    generators, their unit normals and the tube's share of every denominator); a filter
    reuses it across steps because the tube generators never change with the plan.

    Merging only chooses the candidate normals. Every denominator ``sum_i |n . g_i|`` is
    taken over the generators as given (``G0``): a merge of nearly parallel generators is
    a smaller set, and its gauge would over-estimate ``v*`` (claim disjoint sets that
    overlap). With the true denominators every candidate normal gives a valid lower bound
    on ``v*``, and the facet normals (among the candidates) give ``v*`` itself.
    """

    #: A `_from_buffer` side's buffer and its dimensions (absent otherwise).
    _buf: tuple[FloatArray, tuple[int, ...]]
    #: A lazy buffer's completion, until it ran (absent otherwise).
    _pending: _Completion

    def __init__(self, tube_generators: Sequence[FloatArray], merge: str = "parallel") -> None:
        if merge not in ("parallel", "axis"):
            raise ValueError(f"merge must be 'parallel' or 'axis', got {merge!r}")
        mats = _plane_generators(tube_generators, "tube_generators")
        # The generators as given, zero padded (K, 2, P0): the denominators and the
        # certificates use these.
        self.G0 = _pad(mats)
        # Box radii of the sets as given (the box pre-filter's proof uses these).
        self.radii = np.abs(self.G0).sum(axis=2).reshape(len(mats), 2)
        # "parallel": fewest normals (for a side reused across steps); "axis": a cheaper
        # merge of the axis-aligned columns only (for a side used by one step).
        self.GR = merge_parallel_padded(mats) if merge == "parallel" else merge_axis_padded(mats)
        self.NR = _perp_unit(self.GR)  # (K, P, 2)
        self.dRR = np.abs(self.NR @ self.G0).sum(axis=2)  # (K, P)
        self.dER = self.radii  # (K, 2): the axes as normals

    @classmethod
    def _from_arrays(
        cls, G0: FloatArray, radii: FloatArray, GR: FloatArray, NR: FloatArray, dRR: FloatArray
    ) -> TubeSide:
        """Return the side of the stacked generators ``G0`` whose arrays are computed
        (`zonoreach.adjust._kernels.tube_side`: ``radii``, ``GR``, ``NR``, ``dRR``)."""
        out = object.__new__(cls)
        out.G0, out.radii, out.GR, out.NR, out.dRR = G0, radii, GR, NR, dRR
        out.dER = radii
        return out

    @classmethod
    def _from_buffer(
        cls,
        buf: FloatArray,
        dims: tuple[int, ...],
        NR: FloatArray | None,
        pending: _Completion | None = None,
    ) -> TubeSide:
        """Return the side whose arrays are views of a `_kernels.problem_geometry` buffer
        (``dims``: ``R, n, N m, K, P0`` of `_kernels.geometry_ends`), ``NR`` among them.

        The other arrays (``G0``, ``radii``, ``GR``, ``dRR``) are made on first use
        (`__getattr__`): a step's compiled kernels read them from the buffer, and a
        rejected plan's side never needs them in Python. ``pending``: the buffer of
        `_kernels.problem_geometry_lazy`, whose ``GR``, ``NR`` and ``dRR`` are complete
        only once ``pending`` has run (``NR`` then None): the first read of one of them
        runs it.
        """
        out = object.__new__(cls)
        out._buf = (buf, dims)
        if pending is None:
            assert NR is not None
            out.NR = NR
        else:
            out._pending = pending
        return out

    def __getattr__(self, name: str) -> Any:
        """Make a `_from_buffer` side's views (``G0``, ``radii``, ``GR``, ``NR``, ``dRR``,
        ``dER``) on first use (``GR``, ``NR`` and ``dRR`` of a lazy buffer once its
        completion ran)."""
        d = self.__dict__
        lazy = d.get("_buf")
        if lazy is None or name not in ("G0", "radii", "GR", "NR", "dRR", "dER"):
            raise AttributeError(name)
        if name in ("GR", "NR", "dRR") and "_pending" in d:
            d.pop("_pending").run()
        buf, (R, n, Nm, K, P0) = lazy
        # The offsets of `_kernels.geometry_ends`; each view made on its own (a report
        # reads two of them).
        _, _, e2, e3, e4, e5 = _kernels.geometry_ends(R, n, Nm, K, P0)
        if name in ("radii", "dER"):
            self.radii = self.dER = buf[e2 - 2 * K : e2].reshape(K, 2)
        elif name == "G0":
            self.G0 = buf[e2 : e2 + 2 * K * P0].reshape(K, 2, P0)
        elif name == "GR":
            self.GR = buf[e2 + 2 * K * P0 : e3].reshape(K, 2, P0)
        elif name == "NR":
            self.NR = buf[e3:e4].reshape(K, P0, 2)
        else:
            self.dRR = buf[e4:e5].reshape(K, P0)
        return d[name]

    @classmethod
    def _from_stack(cls, G0: FloatArray, compiled: bool | None = None) -> TubeSide:
        """Return the side of the stacked, zero-padded generators ``G0`` (K, 2, P0), trusted.

        No merging and no ``O(K P0^2)`` products: the generators are flipped into angles
        ``[0, pi)`` and stably sorted by a pseudo-angle (monotone in the angle), and the
        denominator of the normal ``n_j`` of generator ``j`` is ``sum_i |n_j . g_i| =
        n_j . (T - 2 S_j)`` (T the sum of all generators, S_j of those before ``j``:
        ``n_j . g_i`` is ``|g_i| sin(theta_i - theta_j)``, whose sign is that of
        ``theta_i - theta_j``). Cost ``O(K P0 log P0)``. A rounding error
        in a denominator changes ``v*`` by rounding only; the proofs never rely on it
        (`GaugeTable.certify` re-sums ``|A^T lam|`` over the generators as given). Zero
        (padding) columns get the x-axis as normal, a duplicate of an axis candidate.
        Runs compiled (`zonoreach.adjust._kernels.tube_side`) when it can; ``compiled=False``
        forces this NumPy reference.
        """
        if _kernels.wanted(compiled) and G0.shape[2] > 0:
            return cls._from_arrays(G0, *_kernels.tube_side(np.ascontiguousarray(G0)))
        out = object.__new__(cls)
        K = G0.shape[0]
        out.G0 = G0
        out.radii = np.abs(G0).sum(axis=2).reshape(K, 2)
        gx, gy = G0[:, 0], G0[:, 1]
        flip = (gy < 0) | ((gy == 0) & (gx < 0))
        sign = np.where(flip, -1.0, 1.0)
        fx, fy = gx * sign, gy * sign
        # A pseudo-angle, monotone in the angle on [0, pi] (one division, no arctan):
        # fy / (|fx| + fy) on the right half-plane, 2 - that on the left; zero columns 0.
        s = np.abs(fx) + fy
        q = np.divide(fy, s, out=np.zeros_like(s), where=s > 0)
        order = np.argsort(np.where(fx >= 0, q, 2.0 - q), axis=1, kind="stable")
        sx, sy = np.take_along_axis(fx, order, 1), np.take_along_axis(fy, order, 1)
        norm = np.hypot(sx, sy)
        zero = norm == 0
        inv = np.divide(1.0, norm, out=np.zeros_like(norm), where=~zero)
        nx, ny = -sy * inv, sx * inv
        nx[zero] = 1.0
        tx = sx.sum(axis=1, keepdims=True) - 2.0 * (np.cumsum(sx, axis=1) - sx)
        ty = sy.sum(axis=1, keepdims=True) - 2.0 * (np.cumsum(sy, axis=1) - sy)
        dRR = np.abs(nx * tx + ny * ty)
        if zero.any():
            dRR = np.where(zero, out.radii[:, :1], dRR)
        out.GR = np.stack([sx, sy], axis=1)
        out.NR = np.stack([nx, ny], axis=2)  # (K, P0, 2)
        out.dRR = dRR
        out.dER = out.radii
        return out

    @property
    def K(self) -> int:
        """Number of tube sets."""
        lazy = self.__dict__.get("_buf")
        if lazy is not None:  # (without reading a lazy buffer's normals)
            return int(lazy[1][3])
        return int(self.NR.shape[0])


class _Completion:
    """What `_kernels.problem_gauge_lazy` left of a compiled problem, run once when first
    needed: `_kernels.problem_complete` of its arguments ``args``, in place into the
    buffer of its tube side and its gauge rows ``inv``, ``den0`` (K O, J); ``any0`` (a
    kept pair's zero denominator) becomes that of every pair.

    The compiled search reads only the kept pairs (the evaluation's ``pairs``) and never
    waits for it; everything else (the report, the NumPy routes, the side's or the
    table's arrays in Python) reads through `TubeSide.__getattr__` or
    `GaugeTable.__getattr__`, which run it first. It holds arrays only (no reference
    back to the side or the table: no cycle, so a rejected plan's problem is freed at
    once).
    """

    __slots__ = ("any0", "args", "den0", "inv")

    def __init__(self, args: tuple[Any, ...], any0: bool) -> None:
        self.args: tuple[Any, ...] | None = args
        self.any0 = any0
        self.inv, self.den0 = args[-2], args[-1]

    def run(self) -> bool:
        """Complete the side and the rows (once); return ``any0`` of every pair."""
        args = self.args
        if args is not None:
            self.args = None
            self.any0 = bool(_kernels.problem_complete(*args)) or self.any0
        return self.any0


class ObstacleSide:
    """The tube-independent part of a `GaugeTable`: the zonotope obstacles' generators.

    Merged parallel generators, their unit normals and the obstacles' share of the
    denominators; a filter builds it once per obstacle list (a map's obstacles never
    change, so once per episode) and every table of the step reuses it.

    Parameters
    ----------
    centers : ndarray, shape (O, 2)
    generators : sequence of ndarray, each (2, q_o)
        Trusted (finite, two rows): built from validated obstacles.
    """

    def __init__(self, centers: FloatArray, generators: Sequence[FloatArray]) -> None:
        mats = list(generators)
        self.centers = np.asarray(centers, dtype=float).reshape(len(mats), 2)
        self.GO = merge_parallel_padded(mats)
        self.GO0 = _pad(mats)  # as given: the denominators use these (see `TubeSide`)
        self.NO = _perp_unit(self.GO)  # (O, Q, 2)
        self.dOO = np.abs(self.NO @ self.GO0).sum(axis=2)  # (O, Q)
        self.dEO = np.abs(self.GO0).sum(axis=2)  # (O, 2)

    @property
    def O(self) -> int:  # noqa: E743 - the count of obstacles, as in the formulas
        """Number of obstacles."""
        return int(self.GO.shape[0])

    def subset(self, idx: Sequence[int] | NDArray[np.intp]) -> ObstacleSide:
        """Return the side of the obstacles ``idx`` only (views of the rows, no work)."""
        out = object.__new__(ObstacleSide)
        ix = np.asarray(idx, dtype=np.intp)
        out.centers, out.GO, out.GO0 = self.centers[ix], self.GO[ix], self.GO0[ix]
        out.NO, out.dOO, out.dEO = self.NO[ix], self.dOO[ix], self.dEO[ix]
        return out


def _plane_generators(mats: Any, name: str) -> list[FloatArray]:
    """Return position-plane generator matrices (2, p_k), raising naming ``name``.

    One vectorised finiteness check for the common case (float64 arrays of two rows); other
    inputs go through the shared validation one by one.
    """
    if isinstance(mats, (str, bytes, np.ndarray)) or not isinstance(mats, Sequence):
        raise TypeError(f"{name} must be a sequence of (2, p) matrices, got {type(mats).__name__}")
    out = list(mats)
    if not all(isinstance(G, np.ndarray) and G.dtype == np.float64 and G.ndim == 2 for G in out):
        out = [as_matrix(G, f"{name}[{k}]") for k, G in enumerate(out)]
    for k, G in enumerate(out):
        if G.shape[0] != 2:
            raise ValueError(f"{name}[{k}] must have 2 rows (the position plane), got {G.shape}")
    if out and not np.isfinite(np.concatenate(out, axis=1)).all():
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return out


def _centers(centers: Any, K: int) -> FloatArray:
    """Return validated position-plane centres (K, 2)."""
    c = as_matrix(centers, "centers")
    if c.shape != (K, 2):
        raise ValueError(f"centers must have shape ({K}, 2), got {c.shape}")
    return c


def _pad(mats: Sequence[FloatArray]) -> FloatArray:
    """Return 2-D generator matrices stacked and zero padded to one width, (K, 2, P)."""
    width = max((m.shape[1] for m in mats), default=0)
    out = np.zeros((len(mats), 2, width))
    for k, m in enumerate(mats):
        out[k, :, : m.shape[1]] = m
    return out


#: The `GaugeTable` attributes that a pending completion (`_Completion`) writes or needs.
_PENDING_NAMES = frozenset(
    ("_inv_flat", "_den0_flat", "_inv_den", "_den0", "_any_den0", "_Nx", "_Ny")
)


class GaugeTable:
    """Exact ``v*`` of every (tube set, zonotope obstacle) pair in 2-D, vectorised.

    Parameters
    ----------
    tube_generators : sequence of ndarray, each (2, p_k), or TubeSide
        Position-plane generators of the K tube sets to check.
    obstacle_centers : ndarray, shape (O, 2)
    obstacle_generators : sequence of ndarray, each (2, q_o)

    Notes
    -----
    Set-up costs ``O(K P^2 + K O P Q + O Q^2)`` with P, Q the largest generator counts
    (after merging parallel generators, which is exact); `evaluate` costs ``O(K O (P+Q))``.

    Examples
    --------
    Two boxes of half-width 0.1 and 0.2 whose centres are ``d`` apart on the x-axis have
    ``v* = d / 0.3``:

    >>> table = GaugeTable([0.1 * np.eye(2)], np.array([[1.5, 0.0]]), [0.2 * np.eye(2)])
    >>> v, grad, lam = table.evaluate(np.array([[0.0, 0.0]]))
    >>> v, grad
    (array([[5.]]), array([[[-3.33333333,  0.        ]]]))
    """

    #: A lazy problem's completion, until it ran (absent otherwise; `_from_arrays`).
    _pending: _Completion

    def __init__(
        self,
        tube_generators: Sequence[FloatArray] | TubeSide,
        obstacle_centers: FloatArray,
        obstacle_generators: Sequence[FloatArray],
    ) -> None:
        side = (
            tube_generators if isinstance(tube_generators, TubeSide) else TubeSide(tube_generators)
        )
        mats = _plane_generators(obstacle_generators, "obstacle_generators")
        O = len(mats)
        obstacle_centers = as_matrix(obstacle_centers, "obstacle_centers")
        if obstacle_centers.shape != (O, 2):
            raise ValueError(
                f"obstacle_centers must have shape ({O}, 2) (one row per obstacle), "
                f"got {obstacle_centers.shape}"
            )
        self._build(side, ObstacleSide(obstacle_centers, mats))

    @classmethod
    def _from_sides(cls, side: TubeSide, obstacles: ObstacleSide) -> GaugeTable:
        """Return the table of two prepared, trusted sides (no validation)."""
        out = object.__new__(cls)
        out._build(side, obstacles)
        return out

    @classmethod
    def _from_arrays(
        cls,
        side: TubeSide,
        ob: ObstacleSide,
        arrays: tuple[Any, ...],
        pending: _Completion | None = None,
    ) -> GaugeTable:
        """Return the table of two trusted sides whose normals and denominators are built.

        ``arrays`` are ``inv_den``, ``den0`` (K, O, J) and ``any0``, as `_build` makes
        them (`zonoreach.adjust._kernels.gauge_build`), or ``inv_den`` and ``den0`` by pair
        rows (K O, J) (`zonoreach.adjust._kernels.problem_gauge`); the normals ``_Nx``,
        ``_Ny`` (K, O, J), and the other shape of the denominators, are made on first use
        (`__getattr__`): the compiled routes read the normals from the sides. With
        ``pending`` (`_kernels.problem_gauge_lazy`'s arrays), the denominators and
        ``_any_den0`` are read once it ran (`__getattr__` runs it).
        """
        out = object.__new__(cls)
        out.K, out.O = side.K, ob.O
        out.obstacle_centers = ob.centers
        out._side = side
        out._GO0, out._rO, out._NO = ob.GO0, ob.dEO, ob.NO
        inv, den0, any0 = arrays
        if pending is not None:  # by pair rows, complete once ``pending`` ran
            out._pending = pending
        elif inv.ndim == 2:  # by pair rows (K O, J): the (K, O, J) views on first use
            out._inv_flat, out._den0_flat = inv, den0
        else:
            out._inv_den, out._den0 = inv, den0
        if pending is None:
            out._any_den0 = bool(any0)
        return out

    def __getattr__(self, name: str) -> Any:
        """Make, once, what a table built from arrays (`_from_arrays`) has not made yet:
        the per-pair normals ``_Nx``, ``_Ny`` (K, O, J) from its sides (the layout of
        `_build`), and the denominator arrays ``_inv_den``, ``_den0`` (K, O, J) and
        ``_inv_flat``, ``_den0_flat`` (K O, J) as views of each other. A table with a
        pending completion (`_Completion`) runs it first."""
        d = self.__dict__
        if "_pending" in d and name in _PENDING_NAMES:
            pending = d.pop("_pending")
            d["_any_den0"] = pending.run()
            d["_inv_flat"], d["_den0_flat"] = pending.inv, pending.den0
            return getattr(self, name)
        if name in ("_inv_den", "_den0") and "_inv_flat" in d:
            inv, den0 = d["_inv_flat"], d["_den0_flat"]
            shape = (self.K, self.O, inv.shape[1])
            self._inv_den, self._den0 = inv.reshape(shape), den0.reshape(shape)
            return d[name]
        if name in ("_inv_flat", "_den0_flat") and "_inv_den" in d:
            inv, den0 = d["_inv_den"], d["_den0"]
            J = inv.shape[2]
            self._inv_flat, self._den0_flat = inv.reshape(-1, J), den0.reshape(-1, J)
            return d[name]
        if name not in ("_Nx", "_Ny") or "_NO" not in d:
            raise AttributeError(name)
        NR, NO = self._side.NR, self._NO
        P, Q = NR.shape[1], NO.shape[1]
        J = P + Q + 2
        Nx, Ny = np.empty((self.K, self.O, J)), np.empty((self.K, self.O, J))
        Nx[:, :, :P], Ny[:, :, :P] = NR[:, None, :, 0], NR[:, None, :, 1]
        Nx[:, :, P : P + Q], Ny[:, :, P : P + Q] = NO[None, :, :, 0], NO[None, :, :, 1]
        Nx[:, :, P + Q :], Ny[:, :, P + Q :] = (1.0, 0.0), (0.0, 1.0)
        self._Nx, self._Ny = Nx, Ny
        return Nx if name == "_Nx" else Ny

    def _build(self, side: TubeSide, ob: ObstacleSide, compiled: bool | None = None) -> None:
        GR, NR = side.GR, side.NR
        GO, GO0, NO, dOO, dEO = ob.GO, ob.GO0, ob.NO, ob.dOO, ob.dEO
        self.K, self.O = GR.shape[0], GO.shape[0]
        self.obstacle_centers = ob.centers
        self._side = side
        self._GO0, self._rO, self._NO = GO0, dEO, NO
        if _kernels.wanted(compiled) and self.K and self.O:
            c = np.ascontiguousarray
            shape = (self.K, self.O, side.dRR.shape[1] + dOO.shape[1] + 2)
            self._Nx, self._Ny, den = np.empty(shape), np.empty(shape), np.empty(shape)
            _kernels.gauge_table_into(
                c(NR), c(side.dRR), c(side.dER), c(side.G0), c(NO), c(GO0), c(dOO), c(dEO),
                self._Nx, self._Ny, den,
            )  # fmt: skip
            self._den = den
            self._inv_den, self._den0, any0 = _kernels.gauge_inverse(den)
            self._any_den0 = bool(any0)
            return
        # Denominators sum_i |n . g_i| over both generator sets, split by where n comes from.
        dRO = np.abs(NR[:, None] @ GO0[None]).sum(axis=3)  # (K, O, P)
        dOR = np.abs(NO[None] @ side.G0[:, None]).sum(axis=3)  # (K, O, Q)
        den = np.concatenate(
            [
                side.dRR[:, None, :] + dRO,
                dOR + dOO[None, :, :],
                side.dER[:, None, :] + dEO[None, :, :],
            ],
            axis=2,
        )  # (K, O, J)
        J = den.shape[2]
        P, Q = NR.shape[1], NO.shape[1]
        # Every candidate normal of every pair, by coordinate: (K, O, J) each.
        Nx, Ny = np.empty((self.K, self.O, J)), np.empty((self.K, self.O, J))
        Nx[:, :, :P], Ny[:, :, :P] = NR[:, None, :, 0], NR[:, None, :, 1]
        Nx[:, :, P : P + Q], Ny[:, :, P : P + Q] = NO[None, :, :, 0], NO[None, :, :, 1]
        Nx[:, :, P + Q :], Ny[:, :, P + Q :] = (1.0, 0.0), (0.0, 1.0)
        self._Nx, self._Ny = Nx, Ny
        self._finish(den)

    def _finish(self, den: FloatArray) -> None:
        """Store the denominators (K, O, J), their zeros and inverses."""
        self._den = den
        self._den0 = den <= 0
        self._any_den0 = bool(self._den0.any())
        self._inv_den = np.divide(1.0, den, out=np.zeros_like(den), where=den > 0)

    def with_centers(self, obstacle_centers: FloatArray) -> GaugeTable:
        """Return this table for obstacles moved to new centres (same generators), (O, 2).

        Everything but the centres depends only on the generators, so it is shared.
        """
        if "_pending" in self.__dict__:  # a lazy problem's table: complete it first
            self._any_den0  # noqa: B018 - (the read completes it)
        out = object.__new__(GaugeTable)
        out.__dict__.update(self.__dict__)
        out.obstacle_centers = np.asarray(obstacle_centers, dtype=float).reshape(self.O, 2)
        return out

    def restrict(self, keep: NDArray[np.bool_]) -> _PairSubset:
        """Return an evaluator of the pairs with ``keep[k, o]`` only, for the adjustment loop."""
        return _PairSubset(self, keep)

    @property
    def n_normals(self) -> int:
        """Number of candidate normals J per pair."""
        return int(self._inv_den.shape[2])

    def evaluate(
        self, centers: FloatArray, duals: bool = True
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``v`` (K, O), ``dv/dc_R`` (K, O, 2) and dual vectors ``lam`` (K, O, 2).

        Parameters
        ----------
        centers : ndarray, shape (K, 2)
            Position-plane centres of the K tube sets.
        duals : bool
            If False, ``lam`` is returned as ``-grad`` without the finiteness clean-up
            (the adjustment loop needs only ``v`` and the gradient).

        Returns
        -------
        v : ndarray, shape (K, O)
            ``v*`` per pair (dimensionless; disjoint iff ``> 1``).
        grad : ndarray, shape (K, O, 2)
            ``dv*/dc_R`` (per unit of position).
        lam : ndarray, shape (K, O, 2)
            Dual vectors, the certificates of the disjoint pairs.

        Raises
        ------
        ValueError
            If ``centers`` is not of shape (K, 2). (Its entries are trusted: this is the
            adjustment loop's hot path; NaN gives ``v = nan``, never a disjoint pair.)

        Examples
        --------
        >>> table = GaugeTable([0.1 * np.eye(2)] * 2, np.array([[1.5, 0.0]]), [0.2 * np.eye(2)])
        >>> v, _, _ = table.evaluate(np.array([[0.0, 0.0], [1.3, 0.0]]))
        >>> np.round(v, 6)
        array([[5.      ],
               [0.666667]])
        """
        if np.shape(centers) != (self.K, 2):
            raise ValueError(f"centers must have shape ({self.K}, 2), got {np.shape(centers)}")
        d = self.obstacle_centers[None, :, :] - centers[:, None, :]  # (K, O, 2)
        J = self._Nx.shape[2]
        v, lx, ly = _max_normal(
            d.reshape(-1, 2),
            self._Nx.reshape(-1, J),
            self._Ny.reshape(-1, J),
            self._inv_den.reshape(-1, J),
            self._den0.reshape(-1, J) if self._any_den0 else None,
            farkas=duals,
        )
        v = v.reshape(self.K, self.O)
        lam = np.stack([lx, ly], axis=1).reshape(self.K, self.O, 2)
        if duals and self._any_den0:
            # v* = inf (a zero-width direction separates): a Farkas ray, no gradient.
            return v, np.where(np.isinf(v)[..., None], 0.0, -lam), lam
        return v, -lam, lam

    def certify(self, centers: FloatArray, lam: FloatArray, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Return which pairs' dual vectors prove them disjoint, shape (K, O).

        The check of `EmptinessCertificate.verify_constraints` for every pair at once, on
        ``A = [G_R, -G_O]`` (the generators as given) and ``b = c_O - c_R``, with twice its
        rounding guard, so that a pair passing here also passes the per-pair check that
        `CollisionReport.verify` runs.

        Parameters
        ----------
        centers : ndarray, shape (K, 2)
            Position-plane centres of the K tube sets.
        lam : ndarray, shape (K, O, 2)
            Dual vectors, as returned by `evaluate`.
        tol : float
            Relative tolerance of the certificate check.

        Returns
        -------
        ndarray of bool, shape (K, O)

        Examples
        --------
        >>> table = GaugeTable([0.1 * np.eye(2)] * 2, np.array([[1.5, 0.0]]), [0.2 * np.eye(2)])
        >>> c = np.array([[0.0, 0.0], [1.3, 0.0]])
        >>> table.certify(c, table.evaluate(c)[2]).ravel().tolist()
        [True, False]
        """
        tol = as_tolerance(tol, "tol")
        centers = _centers(centers, self.K)
        lam = as_float_array(lam, "lam")
        if lam.shape != (self.K, self.O, 2):
            raise ValueError(f"lam must have shape ({self.K}, {self.O}, 2), got {lam.shape}")
        return self._certify(centers, lam, tol)

    def _certify(self, centers: FloatArray, lam: FloatArray, tol: float) -> NDArray[np.bool_]:
        """`certify` on trusted arrays (no validation)."""
        d = self.obstacle_centers[None, :, :] - centers[:, None, :]  # (K, O, 2)
        G0, GO0 = self._side.G0, self._GO0
        with np.errstate(over="ignore", invalid="ignore"):
            # ||A^T lam||_1 with A = [G_R, -G_O]: batched (K, O, 2) @ (K, 2, P0) products.
            s = np.abs(lam @ G0).sum(axis=2)
            s += np.abs(lam.transpose(1, 0, 2) @ GO0).sum(axis=2).T
            rows = self._side.radii[:, None, :] + self._rO[None, :, :]  # ||A_i||_1, (K, O, 2)
            abs_lam, abs_d = np.abs(lam), np.abs(d)
            # margin = b.lam - (1 + tol) s - sum_i |lam_i| tol (||A_i||_1 + |b_i|)
            weighted = (abs_lam * (rows + abs_d)).sum(axis=2)
            margin = (d * lam).sum(axis=2) - (1.0 + tol) * s - tol * weighted
            k = 2 + G0.shape[2] + GO0.shape[2] + 1
            guard = 2.0 * k * _EPS * weighted
            ok = np.isfinite(margin) & (margin > 2.0 * guard)
        return np.asarray(ok)


class _PairSubset:
    """``v*`` and ``dv*/dc_R`` of some (set, obstacle) pairs of a `GaugeTable`.

    The box pre-filter proves most pairs disjoint for every admissible plan; the
    adjustment loop then evaluates only the others (the rest stay ``v = inf``).
    """

    def __init__(self, table: GaugeTable, keep: NDArray[np.bool_]) -> None:
        self.K, self.O = table.K, table.O
        flat = np.flatnonzero(keep.ravel())
        self._pairs = flat
        self._k, self._o = np.divmod(flat, self.O)
        self._centers = table.obstacle_centers[self._o]  # (A, 2)
        J = table._Nx.shape[2]
        self._Nx = table._Nx.reshape(-1, J)[flat]
        self._Ny = table._Ny.reshape(-1, J)[flat]
        self._inv = table._inv_den.reshape(-1, J)[flat]
        den0 = table._den0.reshape(-1, J)[flat]
        self._den0 = den0 if den0.any() else None

    def values(self, centers: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``v`` (K, O), ``inf`` off the subset, and ``grad`` (K, O, 2)."""
        va, lx, ly = _max_normal(
            self._centers - centers[self._k], self._Nx, self._Ny, self._inv, self._den0
        )
        v = np.full(self.K * self.O, np.inf)
        v[self._pairs] = va
        grad = np.zeros((self.K * self.O, 2))
        grad[self._pairs, 0] = -lx
        grad[self._pairs, 1] = -ly
        return v.reshape(self.K, self.O), grad.reshape(self.K, self.O, 2)


def _max_normal(
    d: FloatArray,
    Nx: FloatArray,
    Ny: FloatArray,
    inv_den: FloatArray,
    den0: NDArray[np.bool_] | None,
    farkas: bool = False,
    compiled: bool | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return ``v*`` and the dual vector ``(lam_x, lam_y)`` of A pairs, each shape (A,).

    ``d`` (A, 2) is ``c_O - c_R`` of each pair; ``Nx``, ``Ny`` (A, J) its candidate unit
    normals, ``inv_den`` (A, J) their ``1 / sum_i |n . g_i|`` (0 where that sum is 0) and
    ``den0`` (A, J) where it is 0 (None: nowhere). ``v* = max_j |n_j . d| / den_j`` and
    ``lam = sign(n . d) n / den`` at the arg-max normal. Where ``v* = inf`` (``d`` leaves
    a zero-width direction), ``lam`` is 0, or with ``farkas`` the ray ``n / (n . d)``
    (``A^T lam = 0``, ``b . lam = 1``), which certifies the pair. Without zero
    denominators it runs compiled (`zonoreach.adjust._kernels.max_normal`) when it can;
    ``compiled=False`` forces the NumPy lines below (its reference).
    """
    if den0 is None and _kernels.wanted(compiled):
        return _kernels.max_normal(np.ascontiguousarray(d), Nx, Ny, inv_den)  # type: ignore[no-any-return]
    proj = Nx * d[:, :1]  # n_j . d for every pair and normal
    proj += Ny * d[:, 1:]
    ratio = np.abs(proj)
    ratio *= inv_den
    if den0 is not None:
        # A zero-width direction (den = 0) separates unless d lies exactly on its line.
        ratio = np.where(den0, np.where(proj != 0, np.inf, 0.0), ratio)
    # Arg-max normal of every pair, read through flat indices (one gather per array).
    idx = np.arange(d.shape[0]) * ratio.shape[1] + ratio.argmax(axis=1)
    v = ratio.ravel()[idx]
    scale = np.sign(proj.ravel()[idx]) * inv_den.ravel()[idx]
    if den0 is not None:
        if farkas:
            with np.errstate(divide="ignore"):
                ray = 1.0 / proj.ravel()[idx]
            scale = np.where(np.isfinite(v), scale, ray)
        else:
            scale = np.where(np.isfinite(v), scale, 0.0)
    return v, scale * Nx.ravel()[idx], scale * Ny.ravel()[idx]


class LPTable:
    """``v*`` of every (tube set, obstacle) pair by the emptiness LP (any ConZonotope).

    The LP matrix ``[[0, A_O], [G_R, -G_O]]`` of each pair is built once; `evaluate` only
    changes the right-hand side ``[b_O; c_O - c_R]``.

    Parameters
    ----------
    tube_generators : sequence of ndarray, each (2, p_k)
        Position-plane generators of the K tube sets.
    obstacles : sequence of ConZonotope
        The O obstacles (2-D).
    backend : str, optional
        LP backend (see `zonoreach.sets.emptiness.BACKENDS`).

    Examples
    --------
    The same pair as in `GaugeTable`, by LP, with the box as a ConZonotope:

    >>> box = Zonotope.box([1.5, 0.0], [0.2, 0.2]).to_conzonotope()
    >>> v, grad, _ = LPTable([0.1 * np.eye(2)], [box]).evaluate(np.array([[0.0, 0.0]]))
    >>> np.round(v, 6), np.round(grad, 6) + 0.0
    (array([[5.]]), array([[[-3.333333,  0.      ]]]))
    """

    def __init__(
        self,
        tube_generators: Sequence[FloatArray],
        obstacles: Sequence[ConZonotope],
        backend: str | None = None,
    ) -> None:
        tube_generators = _plane_generators(tube_generators, "tube_generators")
        checked = validate_obstacles(obstacles)
        for i, ob in enumerate(checked):
            if not isinstance(ob, ConZonotope):
                raise TypeError(
                    f"obstacles[{i}] must be a ConZonotope (use .to_conzonotope()), "
                    f"got {type(ob).__name__}"
                )
        if backend is not None:
            _check_backend_name(backend)
        self.K, self.O = len(tube_generators), len(obstacles)
        self._obs = list(obstacles)
        self._lps: list[list[EmptinessLP]] = []
        for G in tube_generators:
            row = []
            for ob in obstacles:
                A = _pair_matrix(np.asarray(G, dtype=float), ob)
                row.append(EmptinessLP(A, backend=backend))
            self._lps.append(row)

    def evaluate(
        self, centers: FloatArray, mask: NDArray[np.bool_] | None = None
    ) -> tuple[FloatArray, FloatArray, list[list[Any]]]:
        """Return ``v`` (K, O), ``dv/dc_R`` (K, O, 2) and the LP results (None if masked).

        Parameters
        ----------
        centers : ndarray, shape (K, 2)
            Position-plane centres of the K tube sets.
        mask : ndarray of bool, shape (K, O), optional
            Pairs to solve; the others keep ``v = inf`` and no result.

        Returns
        -------
        v : ndarray, shape (K, O)
            ``v*`` per pair (``inf`` where masked or infeasible).
        grad : ndarray, shape (K, O, 2)
            ``dv*/dc_R``.
        results : list of list of EmptinessResult or None
            The LP result of each pair.

        Examples
        --------
        >>> box = Zonotope.box([1.5, 0.0], [0.2, 0.2]).to_conzonotope()
        >>> table = LPTable([0.1 * np.eye(2)] * 2, [box])
        >>> v, _, res = table.evaluate(np.zeros((2, 2)), mask=np.array([[True], [False]]))
        >>> np.round(v, 6), res[1][0] is None
        (array([[ 5.],
               [inf]]), True)
        """
        v = np.full((self.K, self.O), np.inf)
        grad = np.zeros((self.K, self.O, 2))
        results: list[list[Any]] = [[None] * self.O for _ in range(self.K)]
        for k in range(self.K):  # one LP per pair: the pairs share nothing
            for o, ob in enumerate(self._obs):
                if mask is not None and not mask[k, o]:
                    continue
                b = np.concatenate([ob.b, ob.center - centers[k]])
                res = self._lps[k][o].solve(b)
                results[k][o] = res
                v[k, o] = res.v
                if np.isfinite(res.v):
                    grad[k, o] = -res.lam[-2:]
        return v, grad, results


def _pair_matrix(GR: FloatArray, ob: ConZonotope) -> FloatArray:
    p = GR.shape[1]
    top = np.concatenate([np.zeros((ob.n_constraints, p)), ob.A], axis=1)
    bottom = np.concatenate([GR, -ob.generators], axis=1)
    return np.concatenate([top, bottom], axis=0)


class DualRow(Sequence[Any]):
    """One row of `CollisionReport.lam`: the dual vectors of set ``k`` against each obstacle.

    A read-only view of the report's dual array (K, O, 2): ``row[o]`` is the vector of
    pair ``(k, o)`` (a read-only (2,) view), or None where the pair has no dual (proven
    apart by box hulls without an evaluation). Rows are views, so that a report of a
    thousand pairs does not build a thousand arrays nobody reads.
    """

    __slots__ = ("_has", "_k", "_lam")

    def __init__(self, lam: FloatArray, has: NDArray[np.bool_], k: int) -> None:
        self._lam, self._has, self._k = lam, has, k

    def __len__(self) -> int:
        return int(self._lam.shape[1])

    def __getitem__(self, o: Any) -> Any:
        if isinstance(o, slice):
            return tuple(self[i] for i in range(*o.indices(len(self))))
        return self._lam[self._k, o] if self._has[self._k, o] else None

    def __repr__(self) -> str:
        return repr(tuple(self))


class TubeSets(Sequence[Zonotope]):
    """The sets of a tube, read from it when first indexed (`CollisionReport`'s ``_sets``).

    A compiled lifted tube makes its sets on first access
    (`zonoreach.datadriven.lifted.packed_generators`); a report keeps this view instead,
    so that a filter step whose report nobody re-verifies never makes them.
    """

    __slots__ = ("_tube",)

    def __init__(self, tube: ReachTube) -> None:
        self._tube = tube

    def __len__(self) -> int:
        return int(self._tube.centers.shape[0])  # (without making the sets)

    def __getitem__(self, k: Any) -> Any:
        return self._tube.sets[k]


@dataclass(frozen=True, eq=False)
class CollisionReport:
    """Result of `check_tube`.

    Attributes
    ----------
    v : ndarray, shape (K, O)
        ``v*`` of each (checked tube set, obstacle) pair; ``inf`` where a box-hull test
        proved the pair disjoint without an LP. Disjoint iff ``v > 1``.
    grad : ndarray, shape (K, O, 2)
        ``dv*/dc_R`` with respect to the position-plane centre of the tube set.
    steps : ndarray of int, shape (K,)
        Indices of the checked tube sets (``tube.sets[steps[i]]``).
    lam : tuple of sequences of ndarray or None
        Dual vector ``lam[i][o]`` of each pair's emptiness LP (the certificate of a
        disjoint pair; None without one). The rows are tuples, or `DualRow` views of one
        array in the filter's reports.
    method : ndarray of str, shape (K, O)
        ``"gauge"`` (exact 2-D formula), ``"lp"`` or ``"box"`` (disjoint box hulls).

    Examples
    --------
    A tube driving straight into a wall: the first three sets clear it, the last two do
    not, and the certificates of the cleared pairs re-verify without a solver:

    >>> model = integrator_model  # x+ = x + 0.1 u, and a wall 0.4 m ahead (src/conftest.py)
    >>> tube = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), [[1.0, 0.0]] * 5)
    >>> report = check_tube(tube, wall)
    >>> report.disjoint.ravel().tolist(), report.safe
    ([True, True, True, False, False], False)
    >>> report.verify()
    True
    """

    v: FloatArray
    grad: FloatArray
    steps: NDArray[np.intp]
    lam: tuple[Sequence[FloatArray | None], ...]
    method: NDArray[np.str_]
    dims: tuple[int, ...] = (0, 1)
    _sets: Sequence[Zonotope] = field(default=(), repr=False)  # a tuple, or `TubeSets`
    _obstacles: tuple[Obstacle, ...] = field(default=(), repr=False)
    _proven: NDArray[np.bool_] | None = field(default=None, repr=False)

    def __getattr__(self, name: str) -> Any:
        """Make ``lam`` of a compiled report (`zonoreach.adjust._checker.Checker`'s) on
        first use: its `DualRow` views of one dual array, from ``_lam_rows`` (the array,
        which pairs have a dual, K)."""
        rows = self.__dict__.get("_lam_rows")
        if name != "lam" or rows is None:
            raise AttributeError(name)
        lam, has, K = rows
        out = tuple([DualRow(lam, has, k) for k in range(K)])
        object.__setattr__(self, "lam", out)
        return out

    @cached_property
    def disjoint(self) -> NDArray[np.bool_]:
        """Pairs proven disjoint, shape (K, O).

        A pair is disjoint when ``v > 1 + CERT_TOL`` and its proof holds: a dual vector
        that the certificate check accepts, or box hulls apart. A pair with a large ``v``
        but no verifiable certificate (degenerate sets, or tolerances at the limit of
        float64) is not disjoint, so that ``safe`` implies ``verify()``.
        """
        proven = self._proven if self._proven is not None else np.zeros(self.v.shape, bool)
        out = np.asarray((self.v > 1.0 + CERT_TOL) & proven)
        out.setflags(write=False)  # computed once (the report is frozen), read-only
        return out

    @cached_property
    def safe(self) -> bool:
        """True when every checked pair is proven disjoint."""
        return bool(self.disjoint.all())

    @cached_property
    def min_v(self) -> float:
        """Smallest ``v*`` over all pairs (``inf`` without obstacles; NaN if one is)."""
        return float(self.v.min()) if self.v.size else float("inf")

    def certificate(self, i: int, o: int) -> EmptinessCertificate | None:
        """Return the dual certificate of pair (i, o) if it is disjoint (None otherwise).

        ``certificate(i, o).verify(R & O)`` re-checks it with plain numpy, where
        ``R = tube.sets[steps[i]].project(dims)`` and ``O = obstacles[o]``. Pairs proven
        disjoint by their box hulls carry no dual (None).

        Parameters
        ----------
        i : int
            Row of the pair: the checked set ``tube.sets[steps[i]]``.
        o : int
            Obstacle index.

        Returns
        -------
        EmptinessCertificate or None
            A ``"dual"`` certificate of ``R ∩ O = ∅``, or None if the pair is not proven
            disjoint (or was proven so by box hulls).

        Examples
        --------
        >>> model = integrator_model  # x+ = x + 0.1 u, and a wall 0.4 m ahead (src/conftest.py)
        >>> tube = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), [[1.0, 0.0]] * 5)
        >>> report = check_tube(tube, wall)
        >>> R = tube.sets[int(report.steps[0])].project(report.dims)
        >>> report.certificate(0, 0).verify(R & wall[0]), report.certificate(4, 0)
        (True, None)
        """
        K, O = self.v.shape
        for name, idx, size in (("i", i, K), ("o", o, O)):
            if not _is_int(idx) or not 0 <= int(idx) < size:
                raise ValueError(f"{name} must be an integer in [0, {size}), got {idx!r}")
        lam = self.lam[i][o]
        if not self.disjoint[i, o] or lam is None:
            return None
        return EmptinessCertificate(kind="dual", lam=lam, z=None)

    def verify(self) -> bool:
        """Return True if every disjoint pair's certificate verifies against its sets.

        Re-checks each pair reported disjoint with plain numpy (no LP solver): box hulls
        apart (rounded outwards; the only proof of ``"box"`` pairs), or else the dual
        certificate against ``R ∩ O``. Pairs not
        reported disjoint are not checked (they make the tube unsafe, not the report wrong).

        Returns
        -------
        bool
            False if any certificate fails to prove its pair disjoint.

        Examples
        --------
        >>> model = integrator_model  # x+ = x + 0.1 u, and a wall 0.4 m ahead (src/conftest.py)
        >>> tube = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), [[1.0, 0.0]] * 5)
        >>> oblong = ConZonotope.from_polygon([[0.4, -0.3], [0.5, -0.3], [0.5, 0.3], [0.4, 0.3]])
        >>> report = check_tube(tube, [oblong])
        >>> report.method.ravel().tolist(), report.verify()
        (['box', 'box', 'box', 'lp', 'lp'], True)
        """
        for i, k in enumerate(self.steps):
            R = self._sets[int(k)].project(self.dims)
            for o, ob in enumerate(self._obstacles):
                if not self.disjoint[i, o]:
                    continue
                if _boxes_disjoint(R, ob):  # a proof for any pair ("box" pairs have no other)
                    continue
                if self.method[i, o] == "box":
                    return False
                cert = self.certificate(i, o)
                if cert is None or not cert.verify(R & ob):
                    return False
        return True


def _box_hull(S: Obstacle) -> tuple[FloatArray, FloatArray]:
    """Return a box containing S: the box hull of ``<c, G>``, rounded outwards.

    Constraints only shrink the set. The bounds ``c -/+ sum_i |g_i|`` are computed in
    float64, so they are widened by a bound on their rounding error: a comparison of two
    such boxes is a proof in exact arithmetic.
    """
    return _hull(S.center, S.generators)


def _hull(c: FloatArray, G: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Return `_box_hull` of ``<c, G>`` from its arrays."""
    r = np.abs(G).sum(axis=1)
    return _outward(c - r, c + r, G.shape[1])


def _outward(lo: FloatArray, hi: FloatArray, terms: int) -> tuple[FloatArray, FloatArray]:
    """Return ``[lo, hi]`` widened by the rounding error of ``c -/+ (sum of terms)``.

    Each bound is a sum of ``terms + 1`` numbers of magnitude at most ``max(|lo|, |hi|)``
    (that is ``|c| + r``); ``2 (terms + 2) eps`` times that bounds its error.
    """
    pad = 2.0 * (terms + 2) * _EPS * np.maximum(np.abs(lo), np.abs(hi))
    return lo - pad, hi + pad


def _boxes_disjoint(R: Zonotope, ob: Obstacle) -> bool:
    lo1, hi1 = _box_hull(R)
    lo2, hi2 = _box_hull(ob)
    return bool(np.any(lo1 > hi2) or np.any(lo2 > hi1))


def validate_obstacles(obstacles: Any, dim: int = 2) -> tuple[Obstacle, ...]:
    """Return obstacles as a tuple of 2-D Zonotope/ConZonotope, raising on bad entries."""
    if isinstance(obstacles, (Zonotope, ConZonotope)):
        obstacles = [obstacles]
    try:
        obs = tuple(obstacles)
    except TypeError:
        raise TypeError(
            f"obstacles must be a sequence of Zonotope/ConZonotope, got {type(obstacles).__name__}"
        ) from None
    for i, ob in enumerate(obs):
        if not isinstance(ob, (Zonotope, ConZonotope)):
            raise TypeError(
                f"obstacles[{i}] must be a Zonotope or ConZonotope, got {type(ob).__name__}"
            )
        if ob.dim != dim:
            raise ValueError(f"obstacles[{i}] must have dimension {dim}, got {ob.dim}")
    return obs


def _split(obstacles: Sequence[Obstacle]) -> tuple[list[int], list[int]]:
    """Return indices of plain zonotope obstacles (fast path) and of the rest (LP)."""
    fast, slow = [], []
    for i, ob in enumerate(obstacles):
        if isinstance(ob, Zonotope) or (isinstance(ob, ConZonotope) and ob.n_constraints == 0):
            fast.append(i)
        else:
            slow.append(i)
    return fast, slow


def _as_conzono(ob: Obstacle) -> ConZonotope:
    return ob.to_conzonotope() if isinstance(ob, Zonotope) else ob


def _as_zono(ob: Obstacle) -> Zonotope:
    return ob if isinstance(ob, Zonotope) else ob.drop_constraints()


class PairEvaluator:
    """Evaluate ``v*`` and gradients of all (tube set, obstacle) pairs for moving centres.

    The generator-dependent work is done once here; `evaluate` takes new position-plane
    centres (K, 2) and returns ``v`` (K, O), ``grad`` (K, O, 2) and the dual vectors.
    Pairs whose box hulls are disjoint for every centre in
    ``[center_lo, center_hi]`` (if given) are proven disjoint once and never evaluated.

    Parameters
    ----------
    tube_generators : sequence of ndarray, each (2, p_k)
        Position-plane generators of the K tube sets.
    obstacles : sequence of Zonotope or ConZonotope
        The O obstacles (2-D).
    backend : str, optional
        LP backend for constrained obstacles.
    method : {"auto", "lp"}
        ``"auto"``: exact gauge for zonotope obstacles, LP for the others; ``"lp"``: LP
        for all.
    center_lo, center_hi : ndarray, shape (K, 2), optional
        Bounds on the centres `evaluate` will be given (enables the box pre-filter).
    tube_side : TubeSide, optional
        Precomputed tube part of the gauge table (reused across filter steps).
    gauge_cache : dict, optional
        Cache of gauge tables by tube side and obstacle generators (a filter keeps one, so
        a step with the same tube side and obstacle shapes only moves the centres).

    Raises
    ------
    ValueError
        If ``method`` is not ``"auto"`` or ``"lp"``.

    Examples
    --------
    >>> square = [[-0.2, 1.3], [0.2, 1.3], [0.2, 1.7], [-0.2, 1.7]]
    >>> obstacles = [Zonotope.box([1.5, 0.0], [0.2, 0.2]), ConZonotope.from_polygon(square)]
    >>> ev = PairEvaluator([0.1 * np.eye(2)], obstacles)
    >>> v, grad, lam, method = ev.evaluate(np.array([[0.0, 0.0]]))
    >>> (v > 1).tolist(), method.tolist()        # both disjoint; v* depends on the form
    ([[True, True]], [['gauge', 'lp']])
    """

    def __init__(
        self,
        tube_generators: Sequence[FloatArray],
        obstacles: Sequence[Obstacle],
        *,
        backend: str | None = None,
        method: str = "auto",
        center_lo: FloatArray | None = None,
        center_hi: FloatArray | None = None,
        tube_side: TubeSide | None = None,
        gauge_cache: dict[Any, tuple[TubeSide, GaugeTable]] | None = None,
    ) -> None:
        if method not in ("auto", "lp"):
            raise ValueError(f"method must be 'auto' or 'lp', got {method!r}")
        tube_generators = _plane_generators(tube_generators, "tube_generators")
        self.obstacles = validate_obstacles(obstacles)
        self.K, self.O = len(tube_generators), len(self.obstacles)
        if (center_lo is None) != (center_hi is None):
            raise ValueError("center_lo and center_hi must be given together")
        if center_lo is not None and center_hi is not None:
            center_lo, center_hi = _centers(center_lo, self.K), _centers(center_hi, self.K)
        fast, slow = _split(self.obstacles) if method == "auto" else ([], list(range(self.O)))
        # Box-hull pre-filter: a pair is skipped only if no admissible centre can make the
        # box hulls overlap (a proof of disjointness, never a distance heuristic).
        self.skip = np.zeros((self.K, self.O), dtype=bool)
        if center_lo is not None and center_hi is not None and self.O:
            rR = (
                tube_side.radii
                if tube_side is not None
                else np.array([np.abs(G).sum(axis=1) for G in tube_generators]).reshape(self.K, 2)
            )
            p_max = max((G.shape[1] for G in tube_generators), default=0)
            lo_R, hi_R = _outward(center_lo - rR, center_hi + rR, p_max + 2)
            lo_O, hi_O = self._obstacle_hulls()
            self.skip = np.any((lo_R[:, None] > hi_O[None]) | (lo_O[None] > hi_R[:, None]), axis=2)
        self.fast, self.slow = fast, slow
        self._subset: tuple[NDArray[np.bool_], _PairSubset] | None = None
        self.gauge = None
        if fast:
            centers = np.array([self.obstacles[i].center for i in fast]).reshape(len(fast), 2)
            gens = [_as_zono(self.obstacles[i]).generators for i in fast]
            self.gauge = _cached_gauge(
                tube_side if tube_side is not None else tube_generators, centers, gens, gauge_cache
            )
        self.lp = (
            LPTable(tube_generators, [_as_conzono(self.obstacles[i]) for i in slow], backend)
            if slow
            else None
        )

    @classmethod
    def _trusted(
        cls,
        side: TubeSide,
        obstacles: tuple[Obstacle, ...],
        obstacle_side: ObstacleSide,
        hulls: tuple[FloatArray, FloatArray],
        center_lo: FloatArray | None,
        center_hi: FloatArray | None,
        gauge: GaugeTable | None = None,
        skip: NDArray[np.bool_] | None = None,
    ) -> PairEvaluator:
        """Return the evaluator of zonotope ``obstacles`` from prepared parts (no validation).

        The filter's route: ``obstacle_side`` and ``hulls`` (outward-rounded box hulls
        ``lo``, ``hi`` (O, 2), as `_obstacle_hulls` makes them) describe exactly
        ``obstacles``, all of them plain zonotopes, in order; ``center_lo``,
        ``center_hi`` (K, 2) bound the centres, as in the constructor. ``skip``: the
        pre-filter's pairs when the caller computed them (`_kernels.gauge_build`).
        """
        ev = object.__new__(cls)
        ev.obstacles = obstacles
        ev.K, ev.O = side.K, len(obstacles)
        ev.fast, ev.slow = list(range(ev.O)), []
        ev._hulls = hulls
        ev._subset = None
        ev.lp = None
        if skip is not None and gauge is not None:
            ev.skip, ev.gauge = skip, gauge
            return ev
        assert center_lo is not None and center_hi is not None  # (without ``skip``)
        lo_R, hi_R = _outward(center_lo - side.radii, center_hi + side.radii, side.G0.shape[2] + 2)
        lo_O, hi_O = hulls
        if _kernels.available():  # a pre-filter of the search (never a report's proof)
            c = np.ascontiguousarray
            ev.skip = _kernels.boxes_apart(c(lo_R), c(hi_R), c(lo_O), c(hi_O))
        else:
            ev.skip = np.asarray(
                ((lo_R[:, None] > hi_O[None]) | (lo_O[None] > hi_R[:, None])).any(axis=2)
            )
        if gauge is None and ev.O:
            gauge = GaugeTable._from_sides(side, obstacle_side)
        ev.gauge = gauge
        return ev

    def _obstacle_hulls(self) -> tuple[FloatArray, FloatArray]:
        """Return the obstacles' outward-rounded box hulls, ``lo`` and ``hi`` (O, 2)."""
        hulls = self.__dict__.get("_hulls")
        if hulls is None:
            # `_box_hull` of every obstacle, with one rounding pad for all of them.
            c = np.array([ob.center for ob in self.obstacles]).reshape(self.O, 2)
            r = np.array([np.abs(ob.generators).sum(axis=1) for ob in self.obstacles])
            width = max((ob.generators.shape[1] for ob in self.obstacles), default=0)
            hulls = _outward(c - r.reshape(self.O, 2), c + r.reshape(self.O, 2), width)
            self._hulls = hulls
        return hulls

    def values(self, centers: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``v`` (K, O) and ``grad`` (K, O, 2) as `evaluate`, without certificates.

        The adjustment loop needs no duals; this skips assembling them per pair.
        ``centers`` (K, 2) and the two results as in `evaluate`.

        Examples
        --------
        >>> ev = PairEvaluator([0.1 * np.eye(2)], [Zonotope.box([1.5, 0.0], [0.2, 0.2])])
        >>> v, grad = ev.values(np.array([[1.3, 0.0]]))
        >>> bool(np.array_equal(v, ev.evaluate(np.array([[1.3, 0.0]]))[0]))
        True
        """
        if self.lp is not None:
            v, grad, _, _ = self.evaluate(centers)
            return v, grad
        if self.gauge is None:
            return np.full((self.K, self.O), np.inf), np.zeros((self.K, self.O, 2))
        # Without LP obstacles every obstacle is a gauge one, in order.
        if not self.skip.any():
            vg, gg, _ = self.gauge.evaluate(centers, duals=False)
            return vg, gg
        if self._subset is None or self._subset[0] is not self.skip:
            self._subset = (self.skip, self.gauge.restrict(~self.skip))
        return self._subset[1].values(centers)

    def evaluate(
        self, centers: FloatArray
    ) -> tuple[FloatArray, FloatArray, list[list[FloatArray | None]], NDArray[np.str_]]:
        """Return ``v`` (K, O), ``grad`` (K, O, 2), duals and the method used per pair.

        Parameters
        ----------
        centers : ndarray, shape (K, 2)
            Position-plane centres of the K tube sets.

        Returns
        -------
        v : ndarray, shape (K, O)
            ``v*`` per pair; ``inf`` for pairs skipped by the box pre-filter.
        grad : ndarray, shape (K, O, 2)
            ``dv*/dc_R`` (zero for skipped pairs).
        lam : list of list of ndarray or None
            Dual vector per pair (the certificate when disjoint).
        method : ndarray of str, shape (K, O)
            ``"gauge"``, ``"lp"`` or ``"box"``.

        Examples
        --------
        >>> ev = PairEvaluator([0.1 * np.eye(2)], [Zonotope.box([1.5, 0.0], [0.2, 0.2])])
        >>> v, grad, lam, method = ev.evaluate(np.array([[1.3, 0.0]]))
        >>> round(float(v[0, 0]), 6), bool(v[0, 0] > 1)      # overlapping: v* < 1
        (0.666667, False)
        """
        v, grad, lam, method, _ = self._evaluate(centers, certify=False)
        return v, grad, lam, method

    def _evaluate(
        self, centers: FloatArray, certify: bool, boxed: NDArray[np.bool_] | None = None
    ) -> _Evaluation:
        """`evaluate`, plus which pairs carry a proof of disjointness (K, O) if ``certify``.

        A proof is a gauge dual vector that passes `GaugeTable.certify`, an LP result whose
        certificate verified (``empty``), or box hulls apart (the pre-filter's skip, or
        ``boxed``: pairs whose box hulls are apart at these centres; their ``v`` is still
        computed, and their certificates are checked only if some pair needs it).
        """
        proven = self.skip.copy()
        if boxed is not None:
            proven |= boxed
        if self.gauge is not None and self.lp is None:
            return self._evaluate_gauges(centers, certify, proven)
        v = np.full((self.K, self.O), np.inf)
        grad = np.zeros((self.K, self.O, 2))
        lam: list[list[FloatArray | None]] = [[None] * self.O for _ in range(self.K)]
        method = np.full((self.K, self.O), "box", dtype="<U5")
        out = _PairArrays(v, grad, lam, method, proven)
        if self.gauge is not None:
            self._scatter_gauges(centers, certify, out)
        if self.lp is not None:
            self._scatter_lps(centers, out)
        # Proven-disjoint pairs (box hulls) are reported as inf with no gradient.
        v = np.where(self.skip, np.inf, v)
        grad = np.where(self.skip[..., None], 0.0, grad)
        method = np.where(self.skip, "box", method)
        return v, grad, lam, method, proven

    def _evaluate_gauges(
        self, centers: FloatArray, certify: bool, proven: NDArray[np.bool_]
    ) -> _Evaluation:
        """`_evaluate` when every obstacle is a gauge obstacle, in order: no scatter."""
        assert self.gauge is not None
        v, grad, lg = self.gauge.evaluate(centers)
        if certify:
            if not proven.all():
                proven |= self.gauge._certify(centers, lg, CERT_TOL)
            lg.setflags(write=False)  # the report's duals are views of it
        method = np.full((self.K, self.O), "gauge", dtype="<U5")
        if self.skip.any():
            v = np.where(self.skip, np.inf, v)
            grad = np.where(self.skip[..., None], 0.0, grad)
            method[self.skip] = "box"
        return v, grad, [list(row) for row in lg], method, proven

    def _scatter_gauges(self, centers: FloatArray, certify: bool, out: _PairArrays) -> None:
        """Write the gauge obstacles' results into the arrays of all obstacles."""
        assert self.gauge is not None
        v, grad, lam, method, proven = out
        vg, gg, lg = self.gauge.evaluate(centers)
        f = np.array(self.fast)
        v[:, f] = vg
        grad[:, f] = gg
        method[:, f] = "gauge"
        if certify:
            if not proven[:, f].all():
                proven[:, f] |= self.gauge._certify(centers, lg, CERT_TOL)
            lg.setflags(write=False)
        for k in range(self.K):
            for j, o in enumerate(self.fast):
                lam[k][o] = lg[k, j]

    def _scatter_lps(self, centers: FloatArray, out: _PairArrays) -> None:
        """Solve the LP obstacles' pairs (not box-skipped) into the arrays of all obstacles."""
        assert self.lp is not None
        v, grad, lam, method, proven = out
        s = np.array(self.slow)
        vl, gl, res = self.lp.evaluate(centers, ~self.skip[:, s])
        v[:, s] = vl
        grad[:, s] = gl
        method[:, s] = np.where(self.skip[:, s], "box", "lp")
        for k in range(self.K):
            for j, o in enumerate(self.slow):
                r = res[k][j]
                if r is not None:
                    lam[k][o] = _lp_certificate_lam(r)
                    proven[k, o] |= bool(r.empty)


class _PairArrays(NamedTuple):
    """The per-pair arrays of `PairEvaluator._evaluate`, written in place by obstacle kind."""

    v: FloatArray  # (K, O)
    grad: FloatArray  # (K, O, 2)
    lam: list[list[FloatArray | None]]
    method: NDArray[np.str_]  # (K, O)
    proven: NDArray[np.bool_]  # (K, O)


def _cached_gauge(
    side: Sequence[FloatArray] | TubeSide,
    centers: FloatArray,
    gens: list[FloatArray],
    cache: dict[Any, tuple[TubeSide, GaugeTable]] | None,
) -> GaugeTable:
    """Return the gauge table, reusing the generator part when the cache holds it.

    The key is the tube side's identity plus the obstacles' generators (their bytes), so a
    hit is exactly the table that would be built; only the obstacle centres are new.
    """
    if cache is None or not isinstance(side, TubeSide):
        return GaugeTable(side, centers, gens)
    key = (id(side), tuple(g.shape for g in gens), b"".join(g.tobytes() for g in gens))
    hit = cache.get(key)
    if hit is not None and hit[0] is side:
        return hit[1].with_centers(centers)
    table = GaugeTable(side, centers, gens)
    if len(cache) > 32:
        cache.clear()
    cache[key] = (side, table)
    return table


def _lp_certificate_lam(res: Any) -> FloatArray | None:
    cert = res.certificate
    if cert.kind in ("dual", "farkas") and cert.lam is not None:
        return np.asarray(cert.lam)
    return np.asarray(res.lam)


def check_tube(
    tube: ReachTube,
    obstacles: Any,
    dims: Sequence[int] = (0, 1),
    *,
    steps: Sequence[int] | NDArray[np.intp] | None = None,
    backend: str | None = None,
    method: str = "auto",
) -> CollisionReport:
    """Return ``v*``, gradients and certificates of every (tube set, obstacle) pair.

    Parameters
    ----------
    tube : ReachTube
    obstacles : sequence of Zonotope or ConZonotope
        Obstacles in the position plane (2-D), already inflated by the robot footprint.
    dims : pair of int
        State coordinates of the position plane.
    steps : sequence of int, optional
        Tube sets to check; default all but the initial set ``R_0`` (the current
        uncertainty, which no plan can change).
    backend : str, optional
        LP backend for constrained obstacles (see `zonoreach.sets.emptiness.BACKENDS`).
    method : {"auto", "lp"}
        ``"auto"`` uses the exact 2-D gauge for zonotope obstacles and the LP otherwise;
        ``"lp"`` forces the LP everywhere (for cross-checks).

    Returns
    -------
    CollisionReport

    Examples
    --------
    >>> import numpy as np
    >>> from zonoreach.sets import Zonotope
    >>> from zonoreach.datadriven.reach import ReachTube, AffineModel, TubeCoverage
    >>> sets = (Zonotope.box([0.0, 0.0], [0.1, 0.1]), Zonotope.box([1.0, 0.0], [0.1, 0.1]))
    >>> model = AffineModel(np.zeros(2), np.eye(2), np.eye(2), np.zeros(2))
    >>> cov = TubeCoverage(np.zeros(4), 0.0, ())
    >>> tube = ReachTube(sets, np.array([[1.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0]]),
    ...                  np.zeros((2, 1, 2, 2)), model, cov)
    >>> report = check_tube(tube, [Zonotope.box([1.5, 0.0], [0.2, 0.2])])
    >>> round(report.min_v, 6), report.safe
    (1.666667, True)
    """
    if not isinstance(tube, ReachTube):
        raise TypeError(f"tube must be a ReachTube, got {type(tube).__name__}")
    n = tube.sets[0].dim
    dims_t = _check_dims(dims, n)
    if method not in ("auto", "lp"):
        raise ValueError(f"method must be 'auto' or 'lp', got {method!r}")
    if backend is not None:
        _check_backend_name(backend)
    obs = validate_obstacles(obstacles)
    idx = np.arange(1, len(tube.sets)) if steps is None else _check_steps(steps, len(tube.sets))
    gens = [tube.sets[int(k)].generators[list(dims_t)] for k in idx]
    ev = PairEvaluator(gens, obs, backend=backend, method=method)
    return evaluate_report(ev, tube, idx, dims_t)


def _is_int(x: Any) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def _check_dims(dims: Any, n: int) -> tuple[int, int]:
    """Return ``dims`` as two distinct coordinates in ``[0, n)``, raising naming ``dims``."""
    if isinstance(dims, (str, bytes)) or not isinstance(dims, (Sequence, np.ndarray)):
        raise TypeError(f"dims must be a pair of integers, got {type(dims).__name__}")
    items = list(dims.ravel()) if isinstance(dims, np.ndarray) else list(dims)
    if len(items) != 2 or not all(_is_int(i) for i in items):
        raise ValueError(f"dims must be a pair of integers, got {dims!r}")
    i, j = int(items[0]), int(items[1])
    if not (0 <= i < n and 0 <= j < n):
        raise ValueError(f"dims must lie in [0, {n}) (the state dimension), got {dims!r}")
    if i == j:
        raise ValueError(f"dims must name two distinct coordinates, got {dims!r}")
    return i, j


def _check_steps(steps: Any, n_sets: int) -> NDArray[np.intp]:
    """Return ``steps`` as tube-set indices in ``[0, n_sets)``, raising naming ``steps``."""
    if isinstance(steps, (str, bytes)) or np.ndim(steps) != 1:
        raise ValueError(f"steps must be a 1-D sequence of tube-set indices, got {steps!r}")
    arr = np.asarray(steps)
    if arr.size == 0:
        raise ValueError("steps must name at least one tube set (None checks R_1 .. R_N)")
    if arr.dtype.kind not in "iu":
        raise TypeError(f"steps must be integers, got dtype {arr.dtype}")
    if arr.min() < 0 or arr.max() >= n_sets:
        raise ValueError(
            f"steps must lie in [0, {n_sets}) (the tube has {n_sets} sets), got {arr.tolist()}"
        )
    return np.asarray(arr, dtype=np.intp)


def _check_backend_name(backend: Any) -> None:
    from zonoreach.sets.emptiness import BACKENDS

    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS} (or None), got {backend!r}")


def evaluate_report(
    evaluator: PairEvaluator,
    tube: ReachTube,
    steps: NDArray[np.intp],
    dims: tuple[int, ...],
) -> CollisionReport:
    """Return the `CollisionReport` of ``tube.sets[steps]`` from a prepared evaluator.

    The evaluator must have been built from exactly these sets' position-plane generators
    (a filter reuses one across plans, whose tubes share their generators). Pairs whose box
    hulls are disjoint at the actual centres are proven disjoint without an LP.
    """
    return _evaluate_report(evaluator, tube, steps, dims)[0]


def _evaluate_report(
    evaluator: PairEvaluator,
    tube: ReachTube,
    steps: NDArray[np.intp],
    dims: tuple[int, ...],
) -> tuple[CollisionReport, tuple[FloatArray, FloatArray] | None]:
    """`evaluate_report`, and the sets' outward-rounded box hulls (K, 2) it proved with
    (None without obstacles)."""
    K, O = len(steps), evaluator.O
    # The sets' own centres: the report, and `CollisionReport.verify`, are about the sets.
    centers = np.array([tube.sets[int(k)].center for k in steps])[:, list(dims)].reshape(K, 2)
    if O == 0:
        empty = CollisionReport(
            v=np.zeros((K, 0)),
            grad=np.zeros((K, 0, 2)),
            steps=steps,
            lam=tuple(() for _ in range(K)),
            method=np.zeros((K, 0), dtype="<U5"),
            dims=dims,
            _sets=tube.sets,
            _obstacles=evaluator.obstacles,
        )
        return empty, None
    saved = evaluator.skip
    # Box hulls apart at the actual centres (rounded outwards): a proof without an LP or a
    # certificate. LP pairs so proven are not solved ("box"); gauge pairs keep their v*.
    if evaluator.gauge is not None and evaluator.gauge.K == K:
        # Radii summed over zero-padded stacks may round differently from the per-set sums
        # of `CollisionReport.verify`: the pad of twice the width (plus 2) covers both
        # rounding errors, so a pair apart here is apart there.
        radii, width = evaluator.gauge._side.radii, 2 * evaluator.gauge._side.G0.shape[2] + 2
    else:
        gens = [tube.sets[int(k)].generators[list(dims)] for k in steps]
        radii = np.array([np.abs(G).sum(axis=1) for G in gens]).reshape(K, 2)
        width = max((G.shape[1] for G in gens), default=0)
    lo_R, hi_R = _outward(centers - radii, centers + radii, width)
    lo_O, hi_O = evaluator._obstacle_hulls()
    boxed = np.any((lo_R[:, None] > hi_O[None]) | (lo_O[None] > hi_R[:, None]), axis=2)
    skip = np.zeros((K, O), dtype=bool)
    if evaluator.slow:
        skip[:, evaluator.slow] = boxed[:, evaluator.slow]
    evaluator.skip = skip
    try:
        v, grad, lam, meth, proven = evaluator._evaluate(centers, certify=True, boxed=boxed)
    finally:
        evaluator.skip = saved
    report = CollisionReport(
        v=readonly(v),
        grad=readonly(grad),
        steps=frozen(np.asarray(steps, dtype=np.intp)),
        lam=tuple(tuple(row) for row in lam),
        method=frozen(meth),
        dims=dims,
        _sets=tube.sets,
        _obstacles=evaluator.obstacles,
        _proven=frozen(proven),
    )
    return report, (lo_R, hi_R)

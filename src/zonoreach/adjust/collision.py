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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import FloatArray, readonly
from zonoreach.datadriven.reach import ReachTube
from zonoreach.sets import ConZonotope, EmptinessCertificate, EmptinessLP, Zonotope
from zonoreach.sets._geometry import merge_parallel

__all__ = ["CollisionReport", "GaugeTable", "LPTable", "check_tube", "pair_intersection"]

#: A pair counts as disjoint only if ``v* > 1 + CERT_TOL`` (its certificate then verifies).
CERT_TOL = 1e-9

Obstacle = Zonotope | ConZonotope


def _perp_unit(G: FloatArray) -> FloatArray:
    """Return unit normals (..., p, 2) perpendicular to the columns of G (..., 2, p)."""
    N = np.stack([-G[..., 1, :], G[..., 0, :]], axis=-1)
    norm = np.linalg.norm(N, axis=-1, keepdims=True)
    return np.divide(N, norm, out=np.zeros_like(N), where=norm > 0)


def _pad(mats: Sequence[FloatArray]) -> FloatArray:
    """Stack 2-D generator matrices (2, p_i) into (len, 2, max p_i), zero padded."""
    P = max((m.shape[1] for m in mats), default=0)
    out = np.zeros((len(mats), 2, P))
    for i, m in enumerate(mats):
        out[i, :, : m.shape[1]] = m
    return out


class GaugeTable:
    """Exact ``v*`` of every (tube set, zonotope obstacle) pair in 2-D, vectorised.

    Parameters
    ----------
    tube_generators : sequence of ndarray, each (2, p_k)
        Position-plane generators of the K tube sets to check.
    obstacle_centers : ndarray, shape (O, 2)
    obstacle_generators : sequence of ndarray, each (2, q_o)

    Notes
    -----
    Set-up costs ``O(K P^2 + K O P Q + O Q^2)`` with P, Q the largest generator counts
    (after merging parallel generators, which is exact); `evaluate` costs ``O(K O (P+Q))``.
    """

    def __init__(
        self,
        tube_generators: Sequence[FloatArray],
        obstacle_centers: FloatArray,
        obstacle_generators: Sequence[FloatArray],
    ) -> None:
        GR = _pad([merge_parallel(np.asarray(G, dtype=float)) for G in tube_generators])
        GO = _pad([merge_parallel(np.asarray(G, dtype=float)) for G in obstacle_generators])
        self.K, self.O = GR.shape[0], GO.shape[0]
        self.obstacle_centers = np.asarray(obstacle_centers, dtype=float).reshape(self.O, 2)
        NR = _perp_unit(GR)  # (K, P, 2)
        NO = _perp_unit(GO)  # (O, Q, 2)
        E = np.eye(2)
        # Denominators sum_i |n . g_i| over both generator sets, split by where n comes from.
        dRR = np.abs(np.einsum("kpi,kiq->kpq", NR, GR)).sum(axis=2)  # (K, P)
        dRO = np.abs(np.einsum("kpi,oiq->kopq", NR, GO)).sum(axis=3)  # (K, O, P)
        dOR = np.abs(np.einsum("oqi,kip->koqp", NO, GR)).sum(axis=3)  # (K, O, Q)
        dOO = np.abs(np.einsum("oqi,oir->oqr", NO, GO)).sum(axis=2)  # (O, Q)
        dER = np.abs(np.einsum("ei,kip->kep", E, GR)).sum(axis=2)  # (K, 2)
        dEO = np.abs(np.einsum("ei,oiq->oeq", E, GO)).sum(axis=2)  # (O, 2)
        den = np.concatenate(
            [
                dRR[:, None, :] + dRO,
                dOR + dOO[None, :, :],
                dER[:, None, :] + dEO[None, :, :],
            ],
            axis=2,
        )  # (K, O, J)
        self._NR, self._NO = NR, NO
        self._P, self._Q = NR.shape[1], NO.shape[1]
        self._den = den
        self._inv_den = np.divide(1.0, den, out=np.full_like(den, np.inf), where=den > 0)

    @property
    def n_normals(self) -> int:
        """Number of candidate normals J per pair."""
        return int(self._den.shape[2])

    def _normals(self, k: NDArray[np.intp], o: NDArray[np.intp], j: NDArray[np.intp]) -> FloatArray:
        """Return the normal vectors for index triples (broadcast arrays) -> (..., 2)."""
        out = np.empty(j.shape + (2,))
        inR = j < self._P
        inO = (j >= self._P) & (j < self._P + self._Q)
        inE = j >= self._P + self._Q
        out[inR] = self._NR[k[inR], j[inR]]
        out[inO] = self._NO[o[inO], j[inO] - self._P]
        out[inE] = np.eye(2)[j[inE] - self._P - self._Q]
        return out

    def evaluate(self, centers: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``v`` (K, O), ``dv/dc_R`` (K, O, 2) and dual vectors ``lam`` (K, O, 2).

        Parameters
        ----------
        centers : ndarray, shape (K, 2)
            Position-plane centres of the K tube sets.
        """
        d = self.obstacle_centers[None, :, :] - centers[:, None, :]  # (K, O, 2)
        proj = np.concatenate(
            [
                np.einsum("kpi,koi->kop", self._NR, d),
                np.einsum("oqi,koi->koq", self._NO, d),
                d,
            ],
            axis=2,
        )  # (K, O, J): n_j . d
        num = np.abs(proj)
        with np.errstate(invalid="ignore"):
            ratio = num * self._inv_den
        # 0 * inf (a zero-width direction with d on the line) contributes nothing.
        ratio = np.where((num == 0) | np.isnan(ratio), 0.0, ratio)
        j = np.argmax(ratio, axis=2)  # (K, O)
        v = np.take_along_axis(ratio, j[..., None], axis=2)[..., 0]
        kk, oo = np.meshgrid(np.arange(self.K), np.arange(self.O), indexing="ij")
        n = self._normals(kk, oo, j)
        s = np.sign(np.take_along_axis(proj, j[..., None], axis=2)[..., 0])
        inv = np.take_along_axis(self._inv_den, j[..., None], axis=2)[..., 0]
        finite = np.isfinite(v) & np.isfinite(inv)
        lam = np.where(finite[..., None], (s * np.where(finite, inv, 0.0))[..., None] * n, 0.0)
        return v, -lam, lam


class LPTable:
    """``v*`` of every (tube set, obstacle) pair by the emptiness LP (any ConZonotope).

    The LP matrix ``[[0, A_O], [G_R, -G_O]]`` of each pair is built once; `evaluate` only
    changes the right-hand side ``[b_O; c_O - c_R]``.
    """

    def __init__(
        self,
        tube_generators: Sequence[FloatArray],
        obstacles: Sequence[ConZonotope],
        backend: str | None = None,
    ) -> None:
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
        """Return ``v`` (K, O), ``dv/dc_R`` (K, O, 2) and the LP results (None if masked)."""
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


def pair_intersection(R: Zonotope, obstacle: Obstacle) -> ConZonotope:
    """Return ``R ∩ O`` as the ConZonotope whose emptiness LP `check_tube` solves."""
    return R & obstacle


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
    lam : tuple of tuple of ndarray or None
        Dual vector of each pair's emptiness LP (the certificate of a disjoint pair).
    method : ndarray of str, shape (K, O)
        ``"gauge"`` (exact 2-D formula), ``"lp"`` or ``"box"`` (disjoint box hulls).
    """

    v: FloatArray
    grad: FloatArray
    steps: NDArray[np.intp]
    lam: tuple[tuple[FloatArray | None, ...], ...]
    method: NDArray[np.str_]
    dims: tuple[int, ...] = (0, 1)
    _sets: tuple[Zonotope, ...] = field(default=(), repr=False)
    _obstacles: tuple[Obstacle, ...] = field(default=(), repr=False)

    @property
    def disjoint(self) -> NDArray[np.bool_]:
        """Pairs proven disjoint (``v > 1 + CERT_TOL``), shape (K, O)."""
        return np.asarray(self.v > 1.0 + CERT_TOL)

    @property
    def safe(self) -> bool:
        """True when every checked pair is proven disjoint."""
        return bool(np.all(self.disjoint))

    @property
    def min_v(self) -> float:
        """Smallest ``v*`` over all pairs (``inf`` without obstacles)."""
        return float(self.v.min()) if self.v.size else float("inf")

    def certificate(self, i: int, o: int) -> EmptinessCertificate | None:
        """Return the dual certificate of pair (i, o) if it is disjoint (None otherwise).

        ``certificate(i, o).verify(R & O)`` re-checks it with plain numpy, where
        ``R = tube.sets[steps[i]].project(dims)`` and ``O = obstacles[o]``. Pairs proven
        disjoint by their box hulls carry no dual (None).
        """
        lam = self.lam[i][o]
        if not self.disjoint[i, o] or lam is None:
            return None
        return EmptinessCertificate(kind="dual", lam=lam, z=None)

    def verify(self) -> bool:
        """Return True if every disjoint pair's certificate verifies against its sets."""
        for i, k in enumerate(self.steps):
            R = self._sets[int(k)].project(self.dims)
            for o, ob in enumerate(self._obstacles):
                if not self.disjoint[i, o]:
                    continue
                if self.method[i, o] == "box":
                    if not _boxes_disjoint(R, ob):
                        return False
                    continue
                cert = self.certificate(i, o)
                if cert is None or not cert.verify(R & ob):
                    return False
        return True


def _box_hull(S: Obstacle) -> tuple[FloatArray, FloatArray]:
    if isinstance(S, Zonotope):
        r = np.abs(S.generators).sum(axis=1)
        return S.center - r, S.center + r
    r = np.abs(S.generators).sum(axis=1)  # the constraint-free hull contains S
    return S.center - r, S.center + r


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
    Pairs whose box hulls are disjoint for every centre in ``reach_box`` (if given) are
    proven disjoint once and never evaluated.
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
    ) -> None:
        if method not in ("auto", "lp"):
            raise ValueError(f"method must be 'auto' or 'lp', got {method!r}")
        self.obstacles = tuple(obstacles)
        self.K, self.O = len(tube_generators), len(self.obstacles)
        fast, slow = _split(self.obstacles) if method == "auto" else ([], list(range(self.O)))
        # Box-hull pre-filter: a pair is skipped only if no admissible centre can make the
        # box hulls overlap (a proof of disjointness, never a distance heuristic).
        self.skip = np.zeros((self.K, self.O), dtype=bool)
        if center_lo is not None and center_hi is not None:
            rR = np.array([np.abs(G).sum(axis=1) for G in tube_generators]).reshape(self.K, 2)
            lo_R, hi_R = center_lo - rR, center_hi + rR
            for o, ob in enumerate(self.obstacles):
                lo_O, hi_O = _box_hull(ob)
                self.skip[:, o] = np.any((lo_R > hi_O) | (lo_O > hi_R), axis=1)
        self.fast, self.slow = fast, slow
        self.gauge = (
            GaugeTable(
                tube_generators,
                np.array([self.obstacles[i].center for i in fast]).reshape(len(fast), 2),
                [_as_zono(self.obstacles[i]).generators for i in fast],
            )
            if fast
            else None
        )
        self.lp = (
            LPTable(tube_generators, [_as_conzono(self.obstacles[i]) for i in slow], backend)
            if slow
            else None
        )

    def evaluate(
        self, centers: FloatArray
    ) -> tuple[FloatArray, FloatArray, list[list[FloatArray | None]], NDArray[np.str_]]:
        """Return ``v`` (K, O), ``grad`` (K, O, 2), duals and the method used per pair."""
        v = np.full((self.K, self.O), np.inf)
        grad = np.zeros((self.K, self.O, 2))
        lam: list[list[FloatArray | None]] = [[None] * self.O for _ in range(self.K)]
        method = np.full((self.K, self.O), "box", dtype="<U5")
        if self.gauge is not None:
            vg, gg, lg = self.gauge.evaluate(centers)
            f = np.array(self.fast)
            v[:, f] = vg
            grad[:, f] = gg
            method[:, f] = "gauge"
            for k in range(self.K):
                for j, o in enumerate(self.fast):
                    lam[k][o] = lg[k, j]
        if self.lp is not None:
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
        # Proven-disjoint pairs (box hulls) are reported as inf with no gradient.
        v = np.where(self.skip, np.inf, v)
        grad = np.where(self.skip[..., None], 0.0, grad)
        method = np.where(self.skip, "box", method)
        return v, grad, lam, method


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
        LP backend for constrained obstacles (see `zonoreach.sets.BACKENDS`).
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
    dims_t = tuple(int(i) for i in dims)
    if len(dims_t) != 2:
        raise ValueError(f"dims must name two coordinates, got {dims!r}")
    obs = validate_obstacles(obstacles)
    idx = np.arange(1, len(tube.sets)) if steps is None else np.asarray(steps, dtype=np.intp)
    sets2 = [tube.sets[int(k)].project(dims_t) for k in idx]
    ev = PairEvaluator([S.generators for S in sets2], obs, backend=backend, method=method)
    if obs:
        lo = np.array([S.center for S in sets2]).reshape(len(sets2), 2)
        # Exact box-hull pre-filter at the actual centres.
        ev.skip = np.array(
            [
                [(not isinstance(ob, Zonotope)) and _boxes_disjoint(S, ob) for ob in obs]
                for S in sets2
            ],
            dtype=bool,
        ).reshape(len(sets2), len(obs))
        v, grad, lam, meth = ev.evaluate(lo)
    else:
        v = np.zeros((len(sets2), 0))
        grad = np.zeros((len(sets2), 0, 2))
        lam = [[] for _ in sets2]
        meth = np.zeros((len(sets2), 0), dtype="<U5")
    return CollisionReport(
        v=readonly(v),
        grad=readonly(grad),
        steps=idx,
        lam=tuple(tuple(row) for row in lam),
        method=meth,
        dims=dims_t,
        _sets=tube.sets,
        _obstacles=obs,
    )

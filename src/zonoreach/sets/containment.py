"""Zonotope-in-zonotope containment: exact tests where affordable, a sufficient LP elsewhere.

Deciding ``<c1, G1> ⊆ <c2, G2>`` is co-NP-complete in general (Kulmburg and Althoff 2021),
so `contains_zonotope` combines

* ``"support"``: a direction ``d`` with ``h_inner(d) > h_outer(d)`` proves *non*-containment
  (cheap, tried on a fixed list of directions);
* ``"lp"``: the sufficient condition of Sadraddini and Tedrake ("Linear encodings for
  polytope containment problems", CDC 2019): inner ⊆ outer if there are ``Gamma`` (p2 x p1)
  and ``beta`` (p2,) with ``G1 = G2 Gamma``, ``c2 - c1 = G2 beta`` and
  ``||[Gamma, beta]||_inf <= 1`` (largest absolute row sum). Then every inner point
  ``c1 + G1 xi = c2 + G2 (Gamma xi - beta)`` with ``||Gamma xi - beta||_inf <= 1``;
* ``"parallelotope"``: when G2 is square and invertible the LP's ``Gamma`` and ``beta`` are
  forced (``G2^-1 G1`` and ``G2^-1 (c2 - c1)``), so the same test is exact and closed form;
* ``"vertices"``: exact, by checking every vertex of the inner zonotope (2-D: the exact
  polygon of `Zonotope.vertices`; n-D: the ``2^p1`` corners ``c1 + G1 sigma``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from zonoreach._validation import FloatArray, as_nonnegative_float, as_positive_int, readonly
from zonoreach.sets._geometry import edge_normals, nonzero_generators
from zonoreach.sets.interval import Interval
from zonoreach.sets.zonotope import Zonotope

__all__ = ["CONTAINMENT_METHODS", "ContainmentResult", "contains_zonotope"]

ContainmentMethod = Literal["auto", "lp", "vertices"]
CONTAINMENT_METHODS: tuple[str, ...] = ("auto", "lp", "vertices")
"""Methods accepted by `contains_zonotope`."""

# G2 with a condition number above this is not trusted for the closed-form parallelotope test.
_MAX_COND = 1e10


@dataclass(frozen=True)
class ContainmentResult:
    """Verdict of `contains_zonotope`.

    Attributes
    ----------
    contained : bool
        Whether inner ⊆ outer was established (up to ``tol``).
    method : str
        Test that decided: ``"vertices"``, ``"parallelotope"`` or ``"point"`` (exact),
        ``"support"`` (exact "not contained"), or ``"lp"`` (sufficient: exact only when
        ``contained``).
    exact : bool
        True when the verdict is proven either way. False only for an ``"lp"`` result
        ``contained=False``: the sufficient condition failed, containment is undecided.
    scale : float
        ``"vertices"``, ``"parallelotope"``, ``"point"``: the smallest ``s`` with
        ``inner ⊆ <c2, s G2>`` (exact). ``"lp"``: ``min ||[Gamma, beta]||_inf``, an upper
        bound of that ``s`` (inf if ``G1 = G2 Gamma`` has no solution). ``"support"``: a
        lower bound ``(h_inner(d) - d.c2) / ||G2^T d||_1`` from the separating direction.
    direction : ndarray, shape (n,), or None
        A direction ``d`` with ``h_inner(d) > h_outer(d)`` (a proof of non-containment),
        when one was found.
    Gamma : ndarray, shape (p2, p1), or None
        The LP certificate (``"lp"`` and ``"parallelotope"``): ``G1 = G2 Gamma``.
    beta : ndarray, shape (p2,), or None
        With ``c2 - c1 = G2 beta``.

    Examples
    --------
    >>> outer = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
    >>> r = contains_zonotope(outer, Zonotope.box([0.0, 0.0], [0.5, 0.5]))
    >>> r.contained, r.method, r.exact, round(r.scale, 6)
    (True, 'vertices', True, 0.75)
    >>> r = contains_zonotope(outer, Zonotope.box([2.0, 0.0], [0.5, 0.5]))
    >>> r.contained, r.direction is not None
    (False, True)
    """

    contained: bool
    method: str
    exact: bool
    scale: float
    direction: FloatArray | None = None
    Gamma: FloatArray | None = None
    beta: FloatArray | None = None

    def __bool__(self) -> bool:
        return self.contained


def contains_zonotope(
    outer: Zonotope | Interval,
    inner: Zonotope | Interval,
    method: str = "auto",
    *,
    tol: float = 1e-9,
    max_vertices: int = 256,
) -> ContainmentResult:
    """Return whether ``inner ⊆ outer`` for two zonotopes, with the test used and its rigour.

    Parameters
    ----------
    outer, inner : Zonotope or Interval
        Sets of the same dimension n (intervals are converted to zonotopes).
    method : {"auto", "lp", "vertices"}
        ``"vertices"``: exact vertex test (2-D: polygon vertices, any size; n-D: all
        ``2^p1`` corners, allowed only if ``2^p1 <= max_vertices``). ``"lp"``: the
        Sadraddini-Tedrake LP (sufficient only; the closed form is used, and is exact, when
        G2 is square and well conditioned). ``"auto"``: 2-D -> ``"vertices"``; n-D -> a
        separating-direction check, then the LP, then (if the LP fails and
        ``2^p1 <= max_vertices``) the exact corner test.
    tol : float
        Relative tolerance: contained when the scale factor is at most ``1 + tol``.
    max_vertices : int
        Largest number of inner corners the n-D vertex test may enumerate.

    Returns
    -------
    ContainmentResult
        ``contained``, ``method``, ``exact``, ``scale`` and certificates.

    Raises
    ------
    TypeError
        If a set is neither a Zonotope nor an Interval.
    ValueError
        On a dimension mismatch, an unknown method, or ``method="vertices"`` in n-D with
        more than ``max_vertices`` corners.

    Notes
    -----
    Cost: 2-D vertices O((p1 + p2)^2); n-D vertices ``2^p1`` LPs with p2 columns; the LP
    has ``2 p2 (p1 + 1) + 1`` variables and ``n (p1 + 1)`` equality rows.

    Examples
    --------
    >>> import numpy as np
    >>> Z = Zonotope([0.0, 0.0], [[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])
    >>> r = contains_zonotope(Z, Zonotope.box([0.0, 0.0], [0.5, 0.5]))
    >>> r.contained, r.method, r.exact
    (True, 'vertices', True)
    >>> # 3-D: the LP is only sufficient; "auto" falls back to the 2^3 corners
    >>> O = Zonotope([0, 0, 0], [[1, -1, 0, -1], [1, 0, 1, 0], [0, 1, 0, -1]])
    >>> I = Zonotope([0, 0, 0], 0.9 * np.array([[0, 0, -1], [-1, 1, 0], [1, 1, 0]]))
    >>> r = contains_zonotope(O, I, method="lp")
    >>> r.contained, r.exact, round(r.scale, 6)
    (False, False, 1.2)
    >>> r = contains_zonotope(O, I)
    >>> r.contained, r.method, round(r.scale, 6)
    (True, 'vertices', 0.9)
    """
    out = _as_zonotope(outer, "outer")
    inn = _as_zonotope(inner, "inner")
    if out.dim != inn.dim:
        raise ValueError(f"dimension mismatch: outer has {out.dim}, inner has {inn.dim}")
    if method not in CONTAINMENT_METHODS:
        raise ValueError(f"method must be one of {CONTAINMENT_METHODS}, got {method!r}")
    tol = as_nonnegative_float(tol, "tol")
    max_vertices = as_positive_int(max_vertices, "max_vertices")
    n = out.dim
    p1 = nonzero_generators(inn.generators).shape[1]

    if method == "vertices" or (method == "auto" and n <= 2):
        if n > 2 and 2**p1 > max_vertices:
            raise ValueError(
                f"the inner zonotope has 2^{p1} corners, more than max_vertices={max_vertices}"
            )
        return _vertex_test(out, inn, tol)
    if method == "lp":
        return _lp_or_closed_form(out, inn, tol)

    # auto, n-D: cheap exact negative, then the sufficient LP, then exact corners if small.
    sep = _separating_direction(out, inn, tol)
    if sep is not None:
        return sep
    res = _lp_or_closed_form(out, inn, tol)
    if res.exact or 2**p1 > max_vertices:
        return res
    return _vertex_test(out, inn, tol)


# ---------------------------------------------------------------------------------------
# Individual tests
# ---------------------------------------------------------------------------------------


def _as_zonotope(Z: object, name: str) -> Zonotope:
    if isinstance(Z, Interval):
        return Z.to_zonotope()
    if not isinstance(Z, Zonotope):
        raise TypeError(f"{name} must be a Zonotope or Interval, got {type(Z).__name__}")
    return Z


def _verdict(scale: float, tol: float) -> bool:
    return bool(scale <= 1.0 + tol)


def _gauge(out: Zonotope, P: FloatArray, tol: float) -> FloatArray:
    """Return ``min {||xi||_inf : G2 xi = p - c2}`` for every row p of P (inf if unreachable)."""
    D = P - out.center
    G2 = out.generators
    if out.dim == 2:
        # Exact in 2-D: the zonotope is the intersection of its facet slabs
        # |n . (x - c)| <= sum_i |n . g_i|, so the gauge is the largest slab ratio.
        N = edge_normals(G2)
        num = np.abs(D @ N.T)
        den = np.abs(N @ G2).sum(axis=1)
        scale_ref = max(1.0, float(np.abs(G2).sum()), float(np.abs(D).max(initial=0.0)))
        flat = den <= 1e-14 * scale_ref
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(flat, 0.0, num / np.where(flat, 1.0, den))
        off = flat & (num > tol * scale_ref)
        ratio = np.where(off, np.inf, ratio)
        return np.asarray(ratio.max(axis=1))
    if G2.shape[1] == 0:
        return np.where(np.all(np.abs(D) <= tol, axis=1), 0.0, np.inf)
    return np.array([r.v for r in _gauge_lps(G2, D)])


def _gauge_lps(G: FloatArray, D: FloatArray) -> list[Any]:
    """Return the emptiness-LP results ``min {||xi||_inf : G xi = d}`` for every row d of D.

    Uses `EmptinessLP` (HiGHS, built once); if HiGHS rejects the model, falls back to the
    scipy backend so that a solver quirk never turns into a wrong answer or a crash.
    """
    from zonoreach.sets.emptiness import EmptinessLP, SolverError

    try:
        lp = EmptinessLP(G)
    except SolverError:
        lp = EmptinessLP(G, backend="scipy")
    # One LP per row: each asks for its own smallest factor vector.
    return [lp.solve(d) for d in D]


def _vertex_test(out: Zonotope, inn: Zonotope, tol: float) -> ContainmentResult:
    if inn.dim == 2:
        V = inn.vertices()
    elif inn.dim == 1:
        r = float(np.abs(inn.generators).sum())
        V = inn.center + np.array([[-r], [r]])
    else:
        Gi = nonzero_generators(inn.generators)
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=Gi.shape[1])))
        V = inn.center + (signs @ Gi.T if Gi.shape[1] else np.zeros((1, inn.dim)))
    g = _gauge(out, np.atleast_2d(V), tol)
    scale = float(g.max())
    contained = _verdict(scale, tol)
    direction = None if contained else _direction_at(out, V[int(np.argmax(g))], inn)
    return ContainmentResult(contained, "vertices", True, scale, direction=direction)


def _direction_at(out: Zonotope, v: FloatArray, inn: Zonotope) -> FloatArray | None:
    """Return a direction ``d`` with ``h_inner(d) > h_outer(d)`` through the vertex ``v``."""
    G2 = out.generators
    dv = v - out.center
    if out.dim == 2:
        # The facet normal attaining the gauge separates v from the polygon.
        N = edge_normals(G2)
        den = np.abs(N @ G2).sum(axis=1)
        num = N @ dv
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(den > 0, np.abs(num) / den, np.where(num != 0, np.inf, 0.0))
        i = int(np.argmax(ratio))
        cand = np.sign(num[i]) * N[i]
    elif G2.shape[1] == 0:
        cand = dv
    else:
        # The dual lam of min{v : G2 xi = dv} has ||G2^T lam||_1 <= 1 and lam.dv = v* > 1,
        # so h_outer(lam) - lam.c2 = ||G2^T lam||_1 < lam.(v - c2) <= h_inner(lam) - lam.c2.
        cand = np.asarray(_gauge_lps(G2, dv[None])[0].lam)
    if np.any(cand) and float(inn.support(cand)) > float(out.support(cand)):
        return readonly(np.array(cand, dtype=float))
    return None


def _candidate_directions(out: Zonotope, inn: Zonotope) -> FloatArray:
    n = out.dim
    parts = [np.eye(n), inn.generators.T, out.generators.T, (inn.center - out.center)[None]]
    D = np.concatenate(parts, axis=0)
    D = D[np.linalg.norm(D, axis=1) > 0]
    return np.concatenate([D, -D], axis=0)


def _separating_direction(out: Zonotope, inn: Zonotope, tol: float) -> ContainmentResult | None:
    """Return an exact "not contained" verdict if a candidate direction separates the sets."""
    D = _candidate_directions(out, inn)
    h_in = np.atleast_1d(inn.support(D))
    h_out = np.atleast_1d(out.support(D))
    spread = np.abs(D @ out.generators).sum(axis=1)  # ||G2^T d||_1 = h_out(d) - d.c2
    slack = tol * np.maximum(spread, 1.0)
    gap = h_in - h_out - slack
    i = int(np.argmax(gap))
    if gap[i] <= 0:
        return None
    rel = h_in[i] - float(D[i] @ out.center)
    scale = float(rel / spread[i]) if spread[i] > 0 else np.inf
    return ContainmentResult(False, "support", True, scale, direction=readonly(D[i].copy()))


def _lp_or_closed_form(out: Zonotope, inn: Zonotope, tol: float) -> ContainmentResult:
    G1, G2 = inn.generators, out.generators
    dc = out.center - inn.center
    n, p2 = G2.shape
    if G1.shape[1] == 0:
        g = _gauge(out, inn.center[None], tol)
        return ContainmentResult(_verdict(float(g[0]), tol), "point", True, float(g[0]))
    if p2 == n and np.linalg.cond(G2) < _MAX_COND:
        Gamma = np.asarray(np.linalg.solve(G2, G1), dtype=float)
        beta = np.asarray(np.linalg.solve(G2, dc), dtype=float)
        scale = float((np.abs(Gamma).sum(axis=1) + np.abs(beta)).max())
        return ContainmentResult(
            _verdict(scale, tol),
            "parallelotope",
            True,
            scale,
            Gamma=readonly(Gamma),
            beta=readonly(beta),
        )
    return _sadraddini_tedrake_lp(G1, G2, dc, tol)


def _sadraddini_tedrake_lp(
    G1: FloatArray, G2: FloatArray, dc: FloatArray, tol: float
) -> ContainmentResult:
    """Solve ``min t : G2 X = [G1, dc], |X| <= S, S 1 <= t 1`` for X = [Gamma, beta]."""
    n, p2 = G2.shape
    q = G1.shape[1] + 1  # columns of X
    nx = p2 * q
    if p2 == 0:
        ok = not np.any(G1) and not np.any(dc)
        return ContainmentResult(ok, "lp", ok, 0.0 if ok else np.inf)
    # Variables [vec_row(X) (nx), vec_row(S) (nx), t]; vec_row(G2 X) = kron(G2, I_q) vec_row(X).
    Aeq = sp.hstack([sp.kron(sp.csr_matrix(G2), sp.identity(q)), sp.csr_matrix((n * q, nx + 1))])
    beq = np.concatenate([G1, dc[:, None]], axis=1).ravel()
    Ix = sp.identity(nx, format="csr")
    row_sums = sp.kron(sp.identity(p2), np.ones((1, q)), format="csr")
    Aub = sp.vstack(
        [
            sp.hstack([Ix, -Ix, sp.csr_matrix((nx, 1))]),
            sp.hstack([-Ix, -Ix, sp.csr_matrix((nx, 1))]),
            sp.hstack([sp.csr_matrix((p2, nx)), row_sums, -np.ones((p2, 1))]),
        ],
        format="csr",
    )
    cost = np.zeros(2 * nx + 1)
    cost[-1] = 1.0
    bounds = [(None, None)] * nx + [(0.0, None)] * (nx + 1)
    res = linprog(
        cost,
        A_ub=Aub,
        b_ub=np.zeros(2 * nx + p2),
        A_eq=Aeq,
        b_eq=beq,
        bounds=bounds,
        method="highs",
    )
    if res.status == 2:
        # G1 = G2 Gamma (or dc = G2 beta) has no solution: the condition cannot hold.
        return ContainmentResult(False, "lp", False, np.inf)
    if res.status != 0:
        raise RuntimeError(
            f"containment LP failed (scipy/HiGHS status {res.status}: {res.message})"
        )
    X = np.asarray(res.x[:nx]).reshape(p2, q)
    scale = float(res.x[-1])
    contained = _verdict(scale, tol)
    return ContainmentResult(
        contained,
        "lp",
        contained,
        scale,
        Gamma=readonly(np.ascontiguousarray(X[:, :-1])),
        beta=readonly(X[:, -1].copy()),
    )

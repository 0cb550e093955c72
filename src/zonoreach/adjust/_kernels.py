"""Compiled (numba) kernels of the filter's hot loops: the QP, the gauge tables, ``v*``.

The dual FISTA iteration of `_qp_box` costs a dozen NumPy calls per iteration on a few
dozen numbers (a filter step solves two QPs of 25 iterations each): call overhead, not
arithmetic. `qp_box` is the whole QP (its step length by `top_eigenvalue`, the power
iteration, then the iteration) as one compiled call, the NumPy reference's iteration with
its scalings applied to the sums instead of to copies of the matrix (sums and scalings
round differently than BLAS in the last bits; the tests compare both paths).
The QP's result is a candidate that the filter checks exactly in every case, so the
compiled path changes no guarantee. `plan_values` is `PlanProblem.evaluate` (centres and
the gauge's ``v*`` and gradients of the pairs left by the box pre-filter): the search's
values, never a proof; `polyak_run` is `adjust_plan`'s loop and `qp_round` one QP of the
pull-backs, candidates too. `tube_side` is `TubeSide._from_stack` (sorted generators and
their denominators); the proofs never rest on those denominators (the certificates are
re-summed over the generators as given), so neither does it. `problem_geometry` and
`problem_gauge` (`gauge_build` of its buffer) build a step's `PlanProblem` (its
pre-filters drop only pairs whose box hulls are apart, which the report re-proves on its
own sets); the filter calls their lazy twins, `problem_geometry_lazy` and
`problem_gauge_lazy`, which write the tube side and the gauge rows of the sets and pairs
that the pre-filter keeps only, and `problem_complete` writes the rest (the very numbers)
when a report first needs them: a rejected plan's problem never does. `near_box` (the
``R_0`` pre-filter), `clip_plan` (a plan into its boxes) and
`plan_distance` are a step's small NumPy lines as one call each: the same comparisons,
and a distance to a few ulps.

One kernel is a proof: `gauge_report`, the filter's exact `CollisionReport` (the NumPy
route of `zonoreach.adjust._checker.Checker.report` is its reference). It runs without
fast-math flags (IEEE, no reassociation or contraction): the box proofs are the NumPy
route's operations in its order (the same bits), and the dual certificate check
(`_certified`) sums in a loop where NumPy sums by BLAS; its rounding guard bounds the
error of any order of summation, as `CollisionReport.verify` (plain NumPy, per pair)
re-checks for every report the tests build.

numba is a dependency, imported by the first `available` only (not with the package, as
`zonoreach.datadriven._kernels.load`): until then the kernels below are plain Python.
When numba cannot be imported, ``ZONOREACH_NO_NUMBA`` is set, or a kernel does not
compile, `available` returns False and every caller runs its NumPy reference, with one
`CompiledPathWarning`.
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import numpy as np

from zonoreach._compiled import CompiledPathWarning, disabled_reason

__all__ = [
    "CompiledPathWarning",
    "available",
    "boxes_apart",
    "budget_clock",
    "center_boxes_into",
    "clip_plan",
    "gauge_build",
    "gauge_inverse",
    "gauge_report",
    "gauge_table_into",
    "geometry_ends",
    "geometry_views",
    "linear_rows",
    "loss_grad",
    "lowest",
    "max_normal",
    "near_box",
    "plain",
    "plan_distance",
    "plan_values",
    "polyak_run",
    "polyak_step",
    "problem_complete",
    "problem_gauge",
    "problem_gauge_lazy",
    "problem_geometry",
    "problem_geometry_lazy",
    "qp_box",
    "qp_plan",
    "qp_plan_values",
    "qp_round",
    "stack_planes",
    "top_eigenvalue",
    "tube_side",
    "wanted",
    "warm_filter",
]

#: The kernels, callees first, and whether each may reassociate its sums (`load`
#: replaces each by its numba dispatcher).
_KERNELS: list[tuple[str, bool]] = []
#: The compiled dispatchers, by name, once `load` made them.
_JIT: dict[str, Any] = {}


def _njit(f: Any, name: str | None = None) -> Any:
    """Mark ``f`` as a kernel: `load` compiles it (numba is imported only then) into the
    module global ``name`` (default its own name; another name leaves ``f`` itself a
    Python function under its own)."""
    _KERNELS.append((f.__name__ if name is None else name, False))
    return f


def _njit_sums(f: Any) -> Any:
    """Mark ``f`` as a kernel whose sums may be reassociated (vectorised) when compiled.

    For the search's loops (the QP, its rows, the plan's values and loss), whose results
    are candidates that the filter checks exactly, and the gauge's denominators (never a
    proof). No other fast-math flag (NaN and inf stay IEEE).
    """
    _KERNELS.append((f.__name__, True))
    return f


@_njit_sums
def _dual(
    lam_new: np.ndarray,
    lam: np.ndarray,
    y: np.ndarray,
    hL: np.ndarray,
    G: np.ndarray,
    inv_L: float,
    z: np.ndarray,
    ends: np.ndarray,
) -> float:
    """``lam_new = max(0, y + hL - inv_L (G @ z))``, in place; return ``max |lam_new - lam|``.

    Row ``i`` of ``G`` is zero from column ``ends[i]`` on (`_row_ends`): those products
    are skipped (exact zeros: the same sums).
    """
    c = G.shape[0]
    moved = 0.0
    for i in range(c):
        s = 0.0
        for j in range(ends[i]):
            s += G[i, j] * z[j]
        v = max(y[i] + hL[i] - inv_L * s, 0.0)
        lam_new[i] = v
        moved = max(moved, abs(v - lam[i]))
    return moved


@_njit
def _row_ends(G: np.ndarray) -> np.ndarray:
    """Return, per row of ``G`` (c, n), one past its last non-zero column (0: a zero row).

    The filter's QP rows are linearised ``v*`` of tube set ``k``, whose centre depends on
    the first ``k`` inputs only: about half of every row is exact zeros at the end.
    """
    c, n = G.shape
    ends = np.zeros(c, dtype=np.intp)
    for i in range(c):
        e = n
        while e > 0 and G[i, e - 1] == 0.0:
            e -= 1
        ends[i] = e
    return ends


@_njit_sums
def _top_eigenvalue_scaled(
    G: np.ndarray, sw: np.ndarray, ends: np.ndarray, tol: float, max_iter: int
) -> float:
    """`top_eigenvalue` of ``A = G / sw`` (columns divided by ``sw``; row ``i`` zero from
    column ``ends[i]`` on) without ``A``: the divisions move onto the vectors
    (``A x = G (x / sw)``, ``A^T u = (G^T u) / sw``), exact when ``sw`` is all ones."""
    c, n = G.shape
    x = np.ones(n) / math.sqrt(n)
    xs = np.empty(n)
    u = np.empty(c)
    y = np.empty(n)
    prev = 0.0
    est = 0.0
    for _ in range(max_iter):
        for j in range(n):
            xs[j] = x[j] / sw[j]
        for i in range(c):
            s = 0.0
            for j in range(ends[i]):
                s += G[i, j] * xs[j]
            u[i] = s
        y[:] = 0.0
        for i in range(c):
            ui = u[i]
            if ui != 0.0:
                for j in range(ends[i]):
                    y[j] += ui * G[i, j]
        nrm = 0.0
        for j in range(n):
            y[j] = y[j] / sw[j]
            nrm += y[j] * y[j]
        est = math.sqrt(nrm)
        if not est > 0.0 or not est < np.inf:
            return est
        for j in range(n):
            x[j] = y[j] / est
        if abs(est - prev) <= tol * est:
            break
        prev = est
    return est


@_njit_sums
def top_eigenvalue(A: np.ndarray, tol: float, max_iter: int) -> float:
    """Return the power iteration's estimate of ``||A||_2^2`` (the top eigenvalue of A^T A).

    `zonoreach.adjust.adjustment._top_eigenvalue` (the NumPy reference) as loops: from the
    all-ones vector, ``x <- A^T A x / ||A^T A x||`` until the estimate ``||A^T A x||``
    changes by at most ``tol`` of itself (or ``max_iter`` rounds). Row-wise, no Gram matrix.
    """
    return _top_eigenvalue_scaled(A, np.ones(A.shape[1]), _row_ends(A), tol, max_iter)


@_njit_sums
def _primal(
    x: np.ndarray,
    t: np.ndarray,
    p: np.ndarray,
    lam: np.ndarray,
    G: np.ndarray,
    w: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    ends: np.ndarray,
) -> None:
    """Set ``x = clip(p + (lam @ G) / w, lo, hi)`` in place (``t``: scratch; duals at zero,
    and the zero ends of the rows, skipped)."""
    c, n = G.shape
    t[:] = 0.0
    for i in range(c):
        li = lam[i]
        if li != 0.0:
            for j in range(ends[i]):
                t[j] += li * G[i, j]
    for j in range(n):
        x[j] = min(max(p[j] + t[j] / w[j], lo[j]), hi[j])


@_njit_sums
def qp_box(
    p: np.ndarray,
    w: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    iters: int,
) -> np.ndarray:
    """Return `zonoreach.adjust.adjustment._qp_box` (compiled=False is the reference) as loops.

    The step ``1 / L`` (`_top_eigenvalue_scaled`, the power iteration of
    ``G / sqrt(w)``), the dual FISTA iteration (`_dual`) and the primal point (`_primal`,
    duals at zero skipped in the products), all on ``G`` itself: the scalings ``1 / w``,
    ``1 / sqrt(w)`` and ``1 / L`` apply to the sums rather than to copies of ``G`` (one
    matrix read per pass instead of three held: the rounding differs from the reference's
    in the last bits only). Every product skips the exact zeros at the end of each row
    (`_row_ends`): the filter's rows are about half zeros, and the sums are the same.
    """
    c, n = G.shape
    x = np.empty(n)
    for j in range(n):
        x[j] = min(max(p[j], lo[j]), hi[j])
    if c == 0:
        return x
    for i in range(c):  # the reference's test: G / w finite throughout
        for j in range(n):
            if not abs(G[i, j] / w[j]) < np.inf:
                return x
    sw = np.empty(n)
    for j in range(n):
        sw[j] = math.sqrt(w[j])
    ends = _row_ends(G)
    L = _top_eigenvalue_scaled(G, sw, ends, 1e-9, 100)
    if not L > 0.0 or not L < np.inf:
        return x
    inv_L = 1.0 / L
    tol = 1e-7 * inv_L
    hL = h * inv_L
    lam = np.zeros(c)
    y = np.zeros(c)
    z = np.empty(n)
    scratch = np.empty(n)
    lam_new = np.empty(c)
    t = 1.0
    for _ in range(iters):
        _primal(z, scratch, p, y, G, w, lo, hi, ends)
        if _dual(lam_new, lam, y, hL, G, inv_L, z, ends) <= tol:
            lam[:] = lam_new
            break
        t_new = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
        beta = (t - 1.0) / t_new
        for i in range(c):
            y[i] = lam_new[i] + beta * (lam_new[i] - lam[i])
            lam[i] = lam_new[i]
        t = t_new
    _primal(x, scratch, p, lam, G, w, lo, hi, ends)
    return x


@_njit
def stack_planes(G: np.ndarray, offsets: np.ndarray, i: int, j: int) -> np.ndarray:
    """Return rows ``i``, ``j`` of the matrices ``G[:, offsets[k]:offsets[k + 1]]``, zero
    padded and stacked, (K, 2, P0): `zonoreach.adjust._checker.Checker._stack` of the
    concatenated generators ``G`` (n, total)."""
    K = offsets.shape[0] - 1
    P0 = 0
    for k in range(K):
        P0 = max(P0, offsets[k + 1] - offsets[k])
    out = np.zeros((K, 2, P0))
    for k in range(K):
        a = offsets[k]
        for c in range(offsets[k + 1] - a):
            out[k, 0, c] = G[i, a + c]
            out[k, 1, c] = G[j, a + c]
    return out


@_njit_sums
def linear_rows(
    v: np.ndarray,
    grad: np.ndarray,
    pos_rows: np.ndarray,
    a: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    level: float,
    keep_values: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the QP rows ``G`` (c, n), ``h`` (c,) of `zonoreach.adjust.adjustment._linearize`
    and ``G a`` (c,) of each (the sum that ``h`` holds).

    For every pair (k, o) with finite ``v`` (K, O), in row-major order: the row
    ``g_ko . pos_rows[k]`` (``grad`` (K, O, 2), ``pos_rows`` (K, 2, n)) and
    ``h = lv - v + G a`` (``lv = min(level, v)`` with ``keep_values``, else ``level``),
    kept only when the row's minimum over the box ``[lo, hi]`` is below ``h``.
    """
    K, O = v.shape
    n = pos_rows.shape[2]
    G = np.empty((K * O, n))
    h = np.empty(K * O)
    ga = np.empty(K * O)
    c = 0
    for k in range(K):
        for o in range(O):
            vk = v[k, o]
            if not abs(vk) < np.inf:
                continue
            g0, g1 = grad[k, o, 0], grad[k, o, 1]
            dot = 0.0
            low = 0.0
            for j in range(n):
                gj = g0 * pos_rows[k, 0, j] + g1 * pos_rows[k, 1, j]
                G[c, j] = gj
                dot += gj * a[j]
                low += gj * lo[j] if gj > 0 else gj * hi[j]
            lv = min(level, vk) if keep_values else level
            hc = lv - vk + dot
            if low < hc:
                h[c] = hc
                ga[c] = dot
                c += 1
    return G[:c].copy(), h[:c].copy(), ga[:c].copy()


@_njit_sums
def loss_grad(
    v: np.ndarray, grad: np.ndarray, pos: np.ndarray, margin: float
) -> tuple[float, np.ndarray]:
    """Return the loss and ``dJ/dplan`` (flat) of `zonoreach.adjust.PlanProblem.loss_and_grad`.

    ``J = sum max(0, 1 + margin - v)`` over the pairs of ``v`` (K, O); the gradient
    ``-sum_o grad_ko`` (``grad`` (K, O, 2)) over the active pairs of each set, through the
    position Jacobian ``pos`` (2 K, N m).
    """
    K, O = v.shape
    gc = np.zeros(2 * K)
    loss = 0.0
    for k in range(K):
        for o in range(O):
            viol = 1.0 + margin - v[k, o]
            if viol > 0:
                loss += viol
                gc[2 * k] -= grad[k, o, 0]
                gc[2 * k + 1] -= grad[k, o, 1]
    n = pos.shape[1]
    g = np.zeros(n)
    for r in range(2 * K):
        x = gc[r]
        if x != 0.0:
            for j in range(n):
                g[j] += x * pos[r, j]
    return loss, g


@_njit
def boxes_apart(
    lo_R: np.ndarray, hi_R: np.ndarray, lo_O: np.ndarray, hi_O: np.ndarray
) -> np.ndarray:
    """Return which boxes ``[lo_R[k], hi_R[k]]`` and ``[lo_O[o], hi_O[o]]`` are apart, (K, O).

    ``lo_R[k, i] > hi_O[o, i]`` or ``lo_O[o, i] > hi_R[k, i]`` on some axis ``i`` (2-D
    boxes): a pre-filter only (the reports' box proofs are NumPy's).
    """
    K, O = lo_R.shape[0], lo_O.shape[0]
    out = np.zeros((K, O), dtype=np.bool_)
    for k in range(K):
        for o in range(O):
            out[k, o] = (
                lo_R[k, 0] > hi_O[o, 0]
                or lo_O[o, 0] > hi_R[k, 0]
                or lo_R[k, 1] > hi_O[o, 1]
                or lo_O[o, 1] > hi_R[k, 1]
            )
    return out


@_njit
def near_box(c: np.ndarray, r: np.ndarray, lo_O: np.ndarray, hi_O: np.ndarray) -> np.ndarray:
    """Return the indices of the boxes ``[lo_O[o], hi_O[o]]`` (O, 2) that meet the box
    ``[c - r, c + r]`` (2-D): ``numpy.flatnonzero(~apart)`` of `boxes_apart` of one box,
    the same comparisons (the filter's ``R_0`` pre-filter,
    `zonoreach.adjust._checker.Checker.r0_contact`)."""
    lx, hx = c[0] - r[0], c[0] + r[0]
    ly, hy = c[1] - r[1], c[1] + r[1]
    out = np.empty(lo_O.shape[0], dtype=np.intp)
    n = 0
    for o in range(lo_O.shape[0]):
        if not (lx > hi_O[o, 0] or ly > hi_O[o, 1] or lo_O[o, 0] > hx or lo_O[o, 1] > hy):
            out[n] = o
            n += 1
    return out[:n]


@_njit
def clip_plan(
    P: np.ndarray, tail: np.ndarray, lo: np.ndarray, hi: np.ndarray, rows: int
) -> tuple[np.ndarray, bool]:
    """Return the plan ``P`` (N, m) with its braking ``tail`` (T, m) appended, clipped into
    ``[lo, hi]`` (N + T, m), and whether its first ``rows`` rows are unchanged.

    ``numpy.minimum(numpy.maximum(raw, lo), hi)`` of the concatenation ``raw`` entry by
    entry (the same comparisons: an entry equal to a bound is kept), and the equality
    test of `zonoreach.adjust.adjustment._same` (``-0.0 == 0.0``), without the copies.
    """
    N, m = P.shape
    full = np.empty((N + tail.shape[0], m))
    same = True
    for r in range(full.shape[0]):
        for c in range(m):
            x = P[r, c] if r < N else tail[r - N, c]
            y = x if x >= lo[r, c] else lo[r, c]
            z = y if y <= hi[r, c] else hi[r, c]
            full[r, c] = z
            if r < rows and z != x:
                same = False
    return full, same


@_njit
def lowest(v: np.ndarray) -> float:
    """Return the smallest entry of ``v`` (any shape; ``inf`` if empty), NaN if one is:
    `zonoreach.adjust.adjustment._lowest` (``numpy.minimum.reduce``) as one loop, the
    same number (a minimum is exact)."""
    low = np.inf
    for x in v.ravel():
        if x != x:
            return x
        low = min(low, x)
    return low


@_njit
def plan_distance(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> float:
    """Return `zonoreach.adjust.plan_distance` of plans ``a``, ``b`` (N, m), N >= 1, with
    positive scales ``s`` (m,): ``sqrt((N d_0 + sum_{r >= 1} d_r) / (m (2 N - 1)))``,
    ``d_r = sum_c ((a - b) / s)^2`` of row r, as `zonoreach.adjust.adjustment._distance`
    (each term rounded as there; the sums in order, where NumPy sums pairwise: the same
    to a few ulps)."""
    N, m = a.shape
    d0 = 0.0
    for c in range(m):
        t = (a[0, c] - b[0, c]) / s[c]
        d0 += t * t
    rest = 0.0
    for r in range(1, N):
        for c in range(m):
            t = (a[r, c] - b[r, c]) / s[c]
            rest += t * t
    return math.sqrt((N * d0 + rest) / (m * (2 * N - 1)))


@_njit
def polyak_step(
    p: np.ndarray,
    g: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    mask: np.ndarray,
    loss: float,
    overshoot: float,
) -> tuple[np.ndarray, float]:
    """Return one projected Polyak step of `zonoreach.adjust.adjust_plan` and ``||g||^2``.

    ``p``, ``g``, ``lo``, ``hi`` (K, m); rows with ``mask`` False and components pushing
    against an active bound do not move (nor count in ``||g||^2``); with ``||g||^2 = 0``
    the plan is returned unchanged.
    """
    K, m = p.shape
    gm = np.zeros((K, m))
    gn = 0.0
    for k in range(K):
        if not mask[k]:
            continue
        for i in range(m):
            gi = g[k, i]
            if (p[k, i] <= lo[k, i] and gi > 0) or (p[k, i] >= hi[k, i] and gi < 0):
                continue
            gm[k, i] = gi
            gn += gi * gi
    out = p.copy()
    if gn == 0.0:
        return out, gn
    coef = overshoot * (loss / gn)
    for k in range(K):
        for i in range(m):
            out[k, i] = min(max(p[k, i] - coef * gm[k, i], lo[k, i]), hi[k, i])
    return out, gn


@_njit_sums
def center_boxes_into(
    centers: np.ndarray,
    full: np.ndarray,
    abs_full: np.ndarray,
    plan: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    sel: np.ndarray,
    i: int,
    j: int,
    C0: np.ndarray,
    c_lo: np.ndarray,
    c_hi: np.ndarray,
) -> None:
    """Write ``C0`` (R, n) and the centre boxes ``c_lo``, ``c_hi`` (K, 2) of
    `zonoreach.adjust._checker.Checker.problem` (the NumPy reference) as loops.

    ``C0 = centers - full @ plan``; the centres of every plan in ``[lo, hi]`` (flat) lie
    in ``C0 + full @ mid -/+ abs_full @ rad``; rows ``sel``, coordinates ``i``, ``j``.
    A pre-filter's box (the reports re-prove in NumPy). The radii sum ``|abs_full|``:
    ``full`` itself may stand for ``abs_full`` (no copy).
    """
    R, n = centers.shape
    N = plan.shape[0]
    c_mid = np.empty((R, n))
    c_rad = np.empty((R, n))
    for r in range(R):
        for a in range(n):
            row = r * n + a
            s = 0.0
            sm = 0.0
            sr = 0.0
            for h in range(N):
                f = full[row, h]
                s += f * plan[h]
                sm += f * ((lo[h] + hi[h]) / 2.0)
                sr += abs(abs_full[row, h]) * ((hi[h] - lo[h]) / 2.0)
            C0[r, a] = centers[r, a] - s
            c_mid[r, a] = C0[r, a] + sm
            c_rad[r, a] = sr
    K = sel.shape[0]
    for k in range(K):
        r = sel[k]
        c_lo[k, 0] = c_mid[r, i] - c_rad[r, i]
        c_lo[k, 1] = c_mid[r, j] - c_rad[r, j]
        c_hi[k, 0] = c_mid[r, i] + c_rad[r, i]
        c_hi[k, 1] = c_mid[r, j] + c_rad[r, j]


@_njit
def _sorted_group(
    key: np.ndarray,
    order: np.ndarray,
    n: int,
    idx: np.ndarray,
    start: int,
    m: int,
    mn: float,
    mx: float,
    vals: np.ndarray,
    cnt: np.ndarray,
) -> int:
    """Append to ``order[:n]`` the ``m`` indices ``idx[start : start + m]`` (ascending),
    stably sorted by ``key``; return the new length. ``mn``, ``mx``: their smallest and
    largest key.

    A stable bucket pass (``m`` buckets of equal width between the group's smallest and
    largest key: a bucket index never decreases with the key), then an insertion sort of
    the nearly sorted result (stable: it moves an entry past strictly greater keys only).
    The order of a stable sort is unique, so this is that order. ``vals`` (of ``key``'s
    length) and ``cnt`` (``2 P + 1`` for ``P`` keys): scratch, ``cnt`` the bucket counts
    (``m + 1``) then each key's bucket (``m``, from the counting pass: the scatter pass
    reads it instead of computing it again).
    """
    if m == 0:
        return n
    span = mx - mn
    scale = (m - 1) / span if span > 0.0 else 0.0
    if not scale < np.inf:  # a subnormal span: one bucket
        scale = 0.0
    for b in range(m + 1):
        cnt[b] = 0
    bucket = cnt[m + 1 : 2 * m + 1]
    for a in range(m):
        b = int((key[idx[start + a]] - mn) * scale)
        bucket[a] = b
        cnt[b + 1] += 1
    for b in range(m):
        cnt[b + 1] += cnt[b]
    for a in range(m):
        j = idx[start + a]
        b = bucket[a]
        t = cnt[b]
        cnt[b] = t + 1
        order[n + t] = j
        vals[t] = key[j]
    for a in range(1, m):
        x = vals[a]
        ix = order[n + a]
        t = a
        while t > 0 and vals[t - 1] > x:  # strictly greater: equal keys keep their order
            vals[t] = vals[t - 1]
            order[n + t] = order[n + t - 1]
            t -= 1
        vals[t] = x
        order[n + t] = ix
    return n + m


@_njit
def _angle_groups(
    key: np.ndarray, order: np.ndarray, idx: np.ndarray
) -> tuple[int, int, int, int, int, float, float, float, float]:
    """One pass of `_stable_order`: the indices of the 0 keys into ``order`` (ascending),
    those of the keys in ``(0, 1)`` to the front of ``idx`` (ascending) and in ``(1, inf)``
    to its back (descending from the end). Returns the counts of the 0s, both groups, the
    1s and the NaNs, and the smallest and largest key of each group."""
    P = key.shape[0]
    n = na = nb = n1 = nn = 0
    mna = mnb = np.inf
    mxa = mxb = -np.inf
    for j in range(P):
        x = key[j]
        if x == 0.0:
            order[n] = j
            n += 1
        elif 0.0 < x < 1.0:
            idx[na] = j
            na += 1
            mna = min(mna, x)
            mxa = max(mxa, x)
        elif x == 1.0:
            n1 += 1
        elif 1.0 < x < np.inf:
            nb += 1
            idx[P - nb] = j
            mnb = min(mnb, x)
            mxb = max(mxb, x)
        elif x != x:
            nn += 1
    return n, na, nb, n1, nn, mna, mxa, mnb, mxb


@_njit
def _stable_order(
    key: np.ndarray, order: np.ndarray, vals: np.ndarray, cnt: np.ndarray, idx: np.ndarray
) -> None:
    """Write into ``order`` the stable sort order of the pseudo-angles ``key`` (in [0, 2)).

    ``numpy.argsort(key, kind="stable")``, NaN last, by groups: the exact 0s (x-axis
    generators and zero padding) and 1s (y-axis), often many, in their order, and the
    others (stably sorted, `_sorted_group`) between and after them. One pass sorts the
    indices into their groups (the 0s straight into ``order``, the keys in ``(0, 1)`` to
    the front of ``idx``, those in ``(1, inf)`` to its back); only the 1s and NaNs, if
    any, take a second pass. ``vals``, ``idx``: scratch of ``key``'s length, ``cnt``: of
    twice its length plus one (`_sorted_group`).
    """
    P = key.shape[0]
    n, na, nb, n1, nn, mna, mxa, mnb, mxb = _angle_groups(key, order, idx)
    n = _sorted_group(key, order, n, idx, 0, na, mna, mxa, vals, cnt)
    if n1:
        for j in range(P):
            if key[j] == 1.0:
                order[n] = j
                n += 1
    s = P - nb
    for a in range(nb // 2):  # the back group, ascending
        idx[s + a], idx[P - 1 - a] = idx[P - 1 - a], idx[s + a]
    n = _sorted_group(key, order, n, idx, s, nb, mnb, mxb, vals, cnt)
    if nn:
        for j in range(P):
            if key[j] != key[j]:
                order[n] = j
                n += 1


@_njit
def _side_of_set(
    G0: np.ndarray,
    k: int,
    rx: float,
    GR: np.ndarray,
    NR: np.ndarray,
    dRR: np.ndarray,
    scratch: tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
    ],
) -> None:
    """Write set ``k``'s sorted generators ``GR[k]``, normals ``NR[k]`` and denominators
    ``dRR[k]`` of `_tube_side_into` (``rx``: its x-radius, ``radii[k, 0]``); ``scratch``:
    `_side_scratch` of ``P``."""
    P = G0.shape[2]
    fx, fy, ang, order, vals, cnt, idx = scratch
    for j in range(P):
        gx, gy = G0[k, 0, j], G0[k, 1, j]
        if gy < 0.0 or (gy == 0.0 and gx < 0.0):
            gx, gy = -gx, -gy
        fx[j], fy[j] = gx, gy
        s = abs(gx) + gy  # the pseudo-angle of the NumPy reference
        q = gy / s if s > 0.0 else 0.0
        ang[j] = q if gx >= 0.0 else 2.0 - q
    _stable_order(ang, order, vals, cnt, idx)
    tx = 0.0
    ty = 0.0
    for j in range(P):
        tx += fx[order[j]]
        ty += fy[order[j]]
    sx = 0.0  # sum of the generators before j
    sy = 0.0
    for j in range(P):
        gx, gy = fx[order[j]], fy[order[j]]
        GR[k, 0, j], GR[k, 1, j] = gx, gy
        norm = math.sqrt(gx * gx + gy * gy)  # np.hypot of the reference, to an ulp
        if not (0.0 < norm < np.inf) and (gx != 0.0 or gy != 0.0):
            norm = math.hypot(gx, gy)  # the squares under/overflowed (0: exact)
        if norm == 0.0:
            NR[k, j, 0], NR[k, j, 1] = 1.0, 0.0
            dRR[k, j] = rx
        else:
            inv = 1.0 / norm  # the reference's: one division, two products
            nx, ny = -gy * inv, gx * inv
            NR[k, j, 0], NR[k, j, 1] = nx, ny
            dRR[k, j] = abs(nx * (tx - 2.0 * sx) + ny * (ty - 2.0 * sy))
        sx += gx
        sy += gy


@_njit
def _side_scratch(
    P: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the scratch arrays of `_side_of_set` for ``P`` generators."""
    return (
        np.empty(P),
        np.empty(P),
        np.empty(P),
        np.empty(P, dtype=np.intp),
        np.empty(P),
        np.empty(2 * P + 1, dtype=np.intp),
        np.empty(P, dtype=np.intp),
    )


@_njit
def _radii_into(G0: np.ndarray, radii: np.ndarray) -> None:
    """Write the box radii (K, 2) of the stacked generators ``G0`` (K, 2, P) into ``radii``."""
    for k in range(G0.shape[0]):
        rx = 0.0
        ry = 0.0
        for j in range(G0.shape[2]):
            rx += abs(G0[k, 0, j])
            ry += abs(G0[k, 1, j])
        radii[k, 0], radii[k, 1] = rx, ry


@_njit
def _tube_side_into(
    G0: np.ndarray, radii: np.ndarray, GR: np.ndarray, NR: np.ndarray, dRR: np.ndarray
) -> None:
    """`tube_side` into ``radii`` (K, 2), ``GR`` (K, 2, P), ``NR`` (K, P, 2), ``dRR`` (K, P)
    (every entry written): `_radii_into`, then `_side_of_set` of every set."""
    _radii_into(G0, radii)
    scratch = _side_scratch(G0.shape[2])
    for k in range(G0.shape[0]):
        _side_of_set(G0, k, radii[k, 0], GR, NR, dRR, scratch)


@_njit
def tube_side(G0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return ``radii`` (K, 2), sorted generators (K, 2, P), normals (K, P, 2), ``dRR`` (K, P).

    `zonoreach.adjust.collision.TubeSide._from_stack` (the NumPy reference) as one loop:
    generators flipped into angles ``[0, pi)``, stably sorted by pseudo-angle, their unit normals
    (the x-axis for zero columns) and the denominators ``|n_j . (T - 2 S_j)|`` (the
    x-radius for zero columns).
    """
    K, _, P = G0.shape
    radii = np.empty((K, 2))
    GR = np.empty((K, 2, P))
    NR = np.empty((K, P, 2))
    dRR = np.empty((K, P))
    _tube_side_into(G0, radii, GR, NR, dRR)
    return radii, GR, NR, dRR


@_njit
def max_normal(
    d: np.ndarray, Nx: np.ndarray, Ny: np.ndarray, inv_den: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`zonoreach.adjust.collision._max_normal` without zero denominators, as one loop.

    ``v* = max_j |n_j . d| inv_den_j`` (the first arg-max, as `numpy.argmax`) and
    ``lam = sign(n . d) inv_den n`` at it, for each of the A pairs.
    """
    A, J = Nx.shape
    v = np.empty(A)
    lx = np.empty(A)
    ly = np.empty(A)
    for a in range(A):
        dx, dy = d[a, 0], d[a, 1]
        best = -np.inf
        jb = 0
        pb = 0.0
        for j in range(J):
            proj = Nx[a, j] * dx + Ny[a, j] * dy
            r = abs(proj) * inv_den[a, j]
            if r != r:  # NaN: numpy's arg-max takes the first NaN
                best, jb, pb = r, j, proj
                break
            if r > best:
                best, jb, pb = r, j, proj
        v[a] = best
        sc = (1.0 if pb > 0.0 else (-1.0 if pb < 0.0 else 0.0)) * inv_den[a, jb]
        lx[a] = sc * Nx[a, jb]
        ly[a] = sc * Ny[a, jb]
    return v, lx, ly


@_njit_sums
def _affine(c0: np.ndarray, A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Return ``c0 + A @ x`` ((r,) from (r, q) and (q,)), each row summed in order."""
    out = np.empty(A.shape[0])
    for i in range(A.shape[0]):
        s = 0.0
        for j in range(A.shape[1]):
            s += A[i, j] * x[j]
        out[i] = c0[i] + s
    return out


@_njit
def _sign(x: float) -> float:
    """Return 1, -1 or 0 as ``x`` is positive, negative or neither (0 or NaN)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@_njit_sums
def plan_values(
    C0: np.ndarray,
    pos: np.ndarray,
    plan: np.ndarray,
    pairs: np.ndarray,
    oc: np.ndarray,
    NR: np.ndarray,
    NO: np.ndarray,
    inv_den: np.ndarray,
    den0: np.ndarray,
    any0: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """`zonoreach.adjust.PlanProblem.evaluate` of a gauge evaluator as one loop.

    The position centres ``C = C0 + pos @ plan`` (``C0`` (2 K,), ``pos`` (2 K, N m), rows
    ``2 k, 2 k + 1`` the two coordinates of set k), then `max_normal` of the A pairs
    ``pairs`` (flat indices ``k O + o`` into (K, O); ``oc`` (O, 2) the obstacle centres,
    pair (k, o)'s normals those of `_normal`: ``NR`` (K, P, 2), ``NO`` (O, Q, 2) and the
    axes; ``inv_den`` (K O, J) their inverse denominators) scattered into
    ``v`` (K, O), ``inf`` off the pairs, and ``grad = -lam`` (K, O, 2), zero off them.
    ``den0`` (K O, J) marks zero denominators (``any0``: there are some), as in
    `zonoreach.adjust.collision._max_normal` (its NumPy lines): such a normal gives ``inf``
    unless ``d`` lies on its line, and a pair with ``v* = inf`` gets no gradient.
    """
    K = pos.shape[0] // 2
    C = _affine(C0, pos, plan)
    O = oc.shape[0]
    P, Q = NR.shape[1], NO.shape[1]
    v = np.full((K, O), np.inf)
    grad = np.zeros((K, O, 2))
    for a in range(pairs.shape[0]):
        p = pairs[a]
        k, o = p // O, p % O
        dx = oc[o, 0] - C[2 * k]
        dy = oc[o, 1] - C[2 * k + 1]
        # `_arg_max_normal`, inlined (numba does not inline calls; this is the search's
        # innermost loop): the tube's normals, the obstacle's, the axes.
        best = -np.inf
        jb = 0
        pb = 0.0
        bx = by = 0.0
        nan = False
        for j in range(P):
            nx, ny = NR[k, j, 0], NR[k, j, 1]
            proj = nx * dx + ny * dy
            if any0 and den0[p, j]:
                r = np.inf if proj != 0.0 else 0.0
            else:
                r = abs(proj) * inv_den[p, j]
            if r != r:  # NaN: numpy's arg-max takes the first NaN
                best, jb, pb, bx, by, nan = r, j, proj, nx, ny, True
                break
            if r > best:
                best, jb, pb, bx, by = r, j, proj, nx, ny
        for j in range(P, P if nan else P + Q + 2):  # (none after a NaN)
            if j < P + Q:
                nx, ny = NO[o, j - P, 0], NO[o, j - P, 1]
            else:  # the x-axis, then the y-axis
                nx, ny = float(P + Q + 1 - j), float(j - P - Q)
            proj = nx * dx + ny * dy
            if any0 and den0[p, j]:
                r = np.inf if proj != 0.0 else 0.0
            else:
                r = abs(proj) * inv_den[p, j]
            if r != r:
                best, jb, pb, bx, by = r, j, proj, nx, ny
                break
            if r > best:
                best, jb, pb, bx, by = r, j, proj, nx, ny
        sc = _sign(pb) * inv_den[p, jb]
        if any0 and not abs(best) < np.inf:
            sc = 0.0
        v[k, o] = best
        grad[k, o, 0] = -sc * bx
        grad[k, o, 1] = -sc * by
    return v, grad


@_njit_sums
def _gauge_row(
    NR: np.ndarray,
    dRR: np.ndarray,
    dER: np.ndarray,
    G0: np.ndarray,
    NO: np.ndarray,
    GO0: np.ndarray,
    dOO: np.ndarray,
    dEO: np.ndarray,
    k: int,
    o: int,
    den: np.ndarray,
) -> None:
    """Write the denominators (P + Q + 2,) of pair (k, o) of `gauge_table_into` into ``den``."""
    P = dRR.shape[1]
    Q = dOO.shape[1]
    # ``sum_i |n . g_i|`` written out in each loop: numba does not inline calls, and a
    # call would cost more than the obstacle's few generators.
    for p in range(P):
        nx, ny = NR[k, p, 0], NR[k, p, 1]
        s = 0.0
        for i in range(GO0.shape[2]):
            s += abs(nx * GO0[o, 0, i] + ny * GO0[o, 1, i])
        den[p] = dRR[k, p] + s
    for q in range(Q):
        nx, ny = NO[o, q, 0], NO[o, q, 1]
        s = 0.0
        for i in range(G0.shape[2]):
            s += abs(nx * G0[k, 0, i] + ny * G0[k, 1, i])
        den[P + q] = s + dOO[o, q]
    den[P + Q] = dER[k, 0] + dEO[o, 0]
    den[P + Q + 1] = dER[k, 1] + dEO[o, 1]


@_njit
def _normal(NR: np.ndarray, NO: np.ndarray, k: int, o: int, j: int) -> tuple[float, float]:
    """Return candidate normal ``j`` of pair (k, o): the tube's ``NR[k]`` (P), then the
    obstacle's ``NO[o]`` (Q), then the x- and y-axes (the layout of `gauge_table_into`)."""
    P, Q = NR.shape[1], NO.shape[1]
    if j < P:
        return NR[k, j, 0], NR[k, j, 1]
    if j < P + Q:
        return NO[o, j - P, 0], NO[o, j - P, 1]
    if j == P + Q:
        return 1.0, 0.0
    return 0.0, 1.0


@_njit_sums
def gauge_table_into(
    NR: np.ndarray,
    dRR: np.ndarray,
    dER: np.ndarray,
    G0: np.ndarray,
    NO: np.ndarray,
    GO0: np.ndarray,
    dOO: np.ndarray,
    dEO: np.ndarray,
    Nx: np.ndarray,
    Ny: np.ndarray,
    den: np.ndarray,
) -> None:
    """Write the candidate normals ``Nx``, ``Ny`` and denominators ``den`` (K, O, J),
    J = P + Q + 2, every entry.

    `zonoreach.adjust.collision.GaugeTable._build` (the NumPy reference) as one loop: the
    tube's normals (K, P), the obstacles' (O, Q) and the two axes, each with
    ``sum_i |n . g_i|`` over both generator sets as given.
    """
    K, P = dRR.shape
    O, Q = dOO.shape
    for k in range(K):
        for o in range(O):
            for p in range(P):
                Nx[k, o, p], Ny[k, o, p] = NR[k, p, 0], NR[k, p, 1]
            for q in range(Q):
                Nx[k, o, P + q], Ny[k, o, P + q] = NO[o, q, 0], NO[o, q, 1]
            Nx[k, o, P + Q], Ny[k, o, P + Q] = 1.0, 0.0
            Nx[k, o, P + Q + 1], Ny[k, o, P + Q + 1] = 0.0, 1.0
            _gauge_row(NR, dRR, dER, G0, NO, GO0, dOO, dEO, k, o, den[k, o])


@_njit
def gauge_inverse(den: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Return ``1 / den`` (0 where ``den <= 0``), the mask ``den <= 0`` and whether it is set
    anywhere: `zonoreach.adjust.collision.GaugeTable._finish` as one loop."""
    flat = den.reshape(-1)
    inv = np.zeros(flat.shape[0])
    zero = np.zeros(flat.shape[0], dtype=np.bool_)
    anyz = False
    for i in range(flat.shape[0]):
        d = flat[i]
        if d > 0.0:
            inv[i] = 1.0 / d
        elif d <= 0.0:
            zero[i] = True
            anyz = True
    return inv.reshape(den.shape), zero.reshape(den.shape), anyz


_EPS = float(np.finfo(np.float64).eps)


@_njit
def _hulls_apart(
    out: np.ndarray,
    c_lo: np.ndarray,
    c_hi: np.ndarray,
    r: np.ndarray,
    terms: int,
    lo_O: np.ndarray,
    hi_O: np.ndarray,
) -> None:
    """Set ``out[o]`` (O,) to whether the box ``[c_lo - r, c_hi + r]`` (2-D), rounded
    outwards as `zonoreach.adjust.collision._outward` of ``terms`` terms, is apart from
    the box ``[lo_O[o], hi_O[o]]``."""
    lo_R = np.empty(2)
    hi_R = np.empty(2)
    for i in range(2):
        lo = c_lo[i] - r[i]
        hi = c_hi[i] + r[i]
        pad = 2.0 * (terms + 2) * _EPS * max(abs(lo), abs(hi))
        lo_R[i], hi_R[i] = lo - pad, hi + pad
    for o in range(lo_O.shape[0]):
        out[o] = (
            lo_R[0] > hi_O[o, 0]
            or lo_R[1] > hi_O[o, 1]
            or lo_O[o, 0] > hi_R[0]
            or lo_O[o, 1] > hi_R[1]
        )


@_njit
def _near_obstacles(
    c_lo: np.ndarray, c_hi: np.ndarray, radii: np.ndarray, lo_O: np.ndarray, hi_O: np.ndarray
) -> np.ndarray:
    """Return the indices of the obstacles (box hulls ``lo_O``, ``hi_O`` (O, 2)) whose box
    hull meets a set's (centre in ``[c_lo, c_hi]``, half-widths ``radii``, each (K, 2))."""
    O, K = lo_O.shape[0], c_lo.shape[0]
    near = np.empty(O, dtype=np.intp)
    count = 0
    for o in range(O):
        for k in range(K):
            if not (
                c_lo[k, 0] - radii[k, 0] > hi_O[o, 0]
                or lo_O[o, 0] > c_hi[k, 0] + radii[k, 0]
                or c_lo[k, 1] - radii[k, 1] > hi_O[o, 1]
                or lo_O[o, 1] > c_hi[k, 1] + radii[k, 1]
            ):
                near[count] = o
                count += 1
                break
    return near[:count]


def geometry_ends(R: int, n: int, Nm: int, K: int, P0: int) -> tuple[int, int, int, int, int, int]:
    """The ends of ``flat``, ``centres``, ``boxes``, ``planes``, ``NR`` and ``dRR`` in
    `problem_geometry`'s ``buf`` (``Nm = N m``, ``P0`` the most generators of a checked
    set), in their order. Every view of the buffer takes its offsets from here: Python
    callers call this function (a compiled call from Python costs more than it), the
    kernels its compiled copy `_geometry_ends` (numba cannot call a Python function)."""
    e0 = (R * n + 2 * (R - 1)) * Nm
    e1 = e0 + R * n + 2 * K
    e2 = e1 + 6 * K
    e3 = e2 + 4 * K * P0
    e4 = e3 + 2 * K * P0
    return e0, e1, e2, e3, e4, e4 + K * P0


_geometry_ends = _njit(geometry_ends, name="_geometry_ends")  # one source, two callers


@_njit
def geometry_views(
    buf: np.ndarray, R: int, n: int, Nm: int, K: int, P0: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the arrays of `problem_geometry`'s ``buf`` as views: ``flat``, ``centres``,
    ``boxes``, ``planes``, ``NR`` and ``dRR`` (shapes there; ``Nm = N m``, ``P0`` the most
    generators of a checked set). The one place the kernels and Python take them from."""
    e0, e1, e2, e3, e4, e5 = _geometry_ends(R, n, Nm, K, P0)
    return (
        buf[:e0].reshape((R * n + 2 * (R - 1), Nm)),
        buf[e0:e1],
        buf[e1:e2].reshape((3, K, 2)),
        buf[e2:e3].reshape((2, K, 2, P0)),
        buf[e3:e4].reshape((K, P0, 2)),
        buf[e4:e5].reshape((K, P0)),
    )


@_njit
def _position_planes(
    G: np.ndarray,
    offsets: np.ndarray,
    sel: np.ndarray,
    packed: bool,
    i: int,
    j: int,
    G0: np.ndarray,
) -> None:
    """Write rows ``i``, ``j`` of the checked sets' generators into ``G0`` (K, 2, P0), zero
    padded (`stack_planes`): set k's ``offsets[k + 1] - offsets[k]`` columns are those of
    ``G`` from ``offsets[k]`` on, or, ``packed``, set ``sel[k]``'s block of a generator
    buffer (`problem_geometry`)."""
    for k in range(G0.shape[0]):
        s = offsets[k]
        g = offsets[k + 1] - s
        if packed:  # rows i and j of set sel[k]'s (n, g) block
            row = G[sel[k] - 1]
            for c in range(g):
                G0[k, 0, c] = row[i * g + c]
                G0[k, 1, c] = row[j * g + c]
        else:
            for c in range(g):
                G0[k, 0, c] = G[i, s + c]
                G0[k, 1, c] = G[j, s + c]
        for c in range(g, G0.shape[2]):
            G0[k, 0, c] = 0.0
            G0[k, 1, c] = 0.0


@_njit
def _geometry(
    centers: np.ndarray,
    J: np.ndarray,
    G: np.ndarray,
    counts: np.ndarray,
    sel: np.ndarray,
    plan: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    i: int,
    j: int,
    lo_O: np.ndarray,
    hi_O: np.ndarray,
    packed: bool,
    sides: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """`problem_geometry` (``sides``) or `problem_geometry_lazy` (not ``sides``)."""
    plan, lo, hi = plan.reshape(plan.size), lo.reshape(lo.size), hi.reshape(hi.size)
    R, N, n, m = J.shape
    K = sel.shape[0]
    offsets = np.empty(K + 1, dtype=np.intp)
    offsets[0] = 0
    P0 = 0
    for k in range(K):
        g = counts[sel[k]] if packed else counts[k]
        offsets[k + 1] = offsets[k] + g
        P0 = max(P0, g)
    Nm = N * m
    buf = np.empty(_geometry_ends(R, n, Nm, K, P0)[5])
    flat, centres, boxes, planes, NR, dRR = geometry_views(buf, R, n, Nm, K, P0)
    full = flat[: R * n]
    pos = flat[R * n :]
    C0 = centres[: R * n].reshape((R, n))
    c0 = centres[R * n :]
    c_lo, c_hi, radii = boxes[0], boxes[1], boxes[2]
    G0, GR = planes[0], planes[1]  # (GR: every entry written by `_tube_side_into`)
    for r in range(R):
        for h in range(N):
            for b in range(m):
                for c in range(n):
                    x = J[r, h, c, b]
                    full[r * n + c, h * m + b] = x
                if r > 0:
                    pos[2 * (r - 1), h * m + b] = J[r, h, i, b]
                    pos[2 * (r - 1) + 1, h * m + b] = J[r, h, j, b]
    center_boxes_into(centers, full, full, plan, lo, hi, sel, i, j, C0, c_lo, c_hi)
    _position_planes(G, offsets, sel, packed, i, j, G0)
    if sides:
        _tube_side_into(G0, radii, GR, NR, dRR)
    else:
        _radii_into(G0, radii)
    for k in range(K):
        c0[2 * k], c0[2 * k + 1] = C0[sel[k], i], C0[sel[k], j]
    return buf, _near_obstacles(c_lo, c_hi, radii, lo_O, hi_O)


@_njit
def problem_geometry(
    centers: np.ndarray,
    J: np.ndarray,
    G: np.ndarray,
    counts: np.ndarray,
    sel: np.ndarray,
    plan: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    i: int,
    j: int,
    lo_O: np.ndarray,
    hi_O: np.ndarray,
    packed: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the plan-independent geometry of `zonoreach.adjust._checker.Checker.problem`.

    In one call, for a tube of ``R`` sets whose checked sets ``sel`` (K,) are all but
    ``R_0``: the flattened Jacobians ``full`` (R n, N m) and ``pos`` (2 (R - 1), N m) of
    ``J`` (R, N, n, m) (`zonoreach.adjust.adjustment.flat_jacobians`), `center_boxes_into`,
    the stacked position generators (`stack_planes` of ``G`` (n, total), the sets'
    generators side by side, ``counts`` (K,) columns each) and their `tube_side`, and
    which obstacles' box hulls (``lo_O``, ``hi_O`` (O, 2)) meet a set's for some centre
    in the boxes (`zonoreach.adjust._checker.ObstacleTable.near`). With ``packed``, ``G``
    and ``counts`` are a tube's generator buffer instead
    (`zonoreach.datadriven.lifted.packed_generators`): set r's generators (n, g), g =
    ``counts[r]``, are ``G[r - 1, : n g]`` in C order (no concatenation).

    Returns two arrays (each returned array costs its boxing, a view in Python less):
    ``buf``, the float arrays one after the other (`geometry_views` makes them), and
    ``near``, the near obstacles' indices. The arrays: ``flat`` (R n + 2 (R - 1), N m),
    ``full`` over ``pos``; ``centres`` (R n + 2 K,), ``C0`` flat then ``c0`` (the
    position centres of ``C0[sel]``, flat (2 K,)); ``boxes`` (3, K, 2), ``c_lo``,
    ``c_hi`` and the radii; ``planes`` (2, K, 2, P0), ``G0`` and ``GR``; ``NR`` (K, P0,
    2); ``dRR`` (K, P0). ``plan``, ``lo`` and ``hi`` (C-contiguous) are read flat: (N, m)
    or (N m,).
    """
    return _geometry(centers, J, G, counts, sel, plan, lo, hi, i, j, lo_O, hi_O, packed, True)


@_njit
def problem_geometry_lazy(
    centers: np.ndarray,
    J: np.ndarray,
    G: np.ndarray,
    counts: np.ndarray,
    sel: np.ndarray,
    plan: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    i: int,
    j: int,
    lo_O: np.ndarray,
    hi_O: np.ndarray,
    packed: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """`problem_geometry` without the tube side's sorted generators, normals and
    denominators (``GR``, ``NR``, ``dRR`` left unwritten; the radii are written): a search's
    problem needs them only for the sets that some pair of the box pre-filter keeps
    (`problem_gauge_lazy` writes those), its report for all (`problem_complete`)."""
    return _geometry(centers, J, G, counts, sel, plan, lo, hi, i, j, lo_O, hi_O, packed, False)


@_njit
def _gauge_pair(
    NR: np.ndarray,
    dRR: np.ndarray,
    radii: np.ndarray,
    G0: np.ndarray,
    NO: np.ndarray,
    GO0: np.ndarray,
    dOO: np.ndarray,
    dEO: np.ndarray,
    k: int,
    o: int,
    row: np.ndarray,
    inv_ko: np.ndarray,
    den0_ko: np.ndarray,
) -> bool:
    """Write pair (k, o)'s inverse denominators (J,) into ``inv_ko`` and its zero
    denominators into ``den0_ko`` (all False on entry: written only if there are some);
    return whether there are (`gauge_build`'s pair; ``row``: scratch (J,))."""
    J = row.shape[0]
    _gauge_row(NR, dRR, radii, G0, NO, GO0, dOO, dEO, k, o, row)
    for a in range(J):  # `gauge_inverse`, branch-free (it vectorises)
        d = row[a]
        inv_ko[a] = 1.0 / d if d > 0.0 else 0.0
    zero = False
    for a in range(J):
        zero |= row[a] <= 0.0  # NaN: neither inverted nor a zero
    if zero:
        for a in range(J):
            den0_ko[a] = row[a] <= 0.0
    return zero


@_njit
def gauge_build(
    NR: np.ndarray,
    dRR: np.ndarray,
    G0: np.ndarray,
    radii: np.ndarray,
    NO: np.ndarray,
    GO0: np.ndarray,
    dOO: np.ndarray,
    dEO: np.ndarray,
    c_lo: np.ndarray,
    c_hi: np.ndarray,
    lo_O: np.ndarray,
    hi_O: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """Return a filter's gauge table and its box pre-filter in one call.

    `gauge_table_into` and `gauge_inverse` of the tube side (``NR``, ``dRR``, ``G0``, ``radii``)
    and the obstacle side (``NO``, ``GO0``, ``dOO``, ``dEO``), then the pairs whose box
    hulls are apart for every centre in ``[c_lo, c_hi]`` (K, 2): ``skip`` (K, O) of
    `zonoreach.adjust.collision.PairEvaluator._trusted` (hulls rounded outwards as
    `_outward` of ``P0 + 2`` terms). Returns ``inv_den`` (K, O, J), ``den0``, ``skip``,
    the flat indices of the pairs not skipped and ``any0``. The normals are not copied
    per pair: pair (k, o)'s are ``NR[k]``, ``NO[o]`` and the axes (`_normal`); the
    denominators are those of `gauge_table_into` (`_gauge_row`), kept as their inverses.
    """
    K, P = dRR.shape
    O, Q = dOO.shape
    J = P + Q + 2
    inv = np.empty((K, O, J))
    den0 = np.zeros((K, O, J), dtype=np.bool_)
    row = np.empty(J)
    any0 = False
    for k in range(K):
        for o in range(O):
            any0 |= _gauge_pair(
                NR, dRR, radii, G0, NO, GO0, dOO, dEO, k, o, row, inv[k, o], den0[k, o]
            )
    terms = G0.shape[2] + 2
    skip = np.zeros((K, O), dtype=np.bool_)
    for k in range(K):
        _hulls_apart(skip[k], c_lo[k], c_hi[k], radii[k], terms, lo_O, hi_O)
    pairs = np.flatnonzero(~skip.ravel())
    return inv, den0, skip, pairs, any0


@_njit
def problem_gauge(
    buf: np.ndarray,
    R: int,
    n: int,
    Nm: int,
    K: int,
    P0: int,
    NO: np.ndarray,
    GO0: np.ndarray,
    dOO: np.ndarray,
    dEO: np.ndarray,
    lo_O: np.ndarray,
    hi_O: np.ndarray,
    plan: np.ndarray,
    oc: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool, np.ndarray, np.ndarray]:
    """`gauge_build` of the tube side in a `problem_geometry` buffer ``buf`` (its arrays
    read in place, `geometry_views`), with ``inv_den`` and ``den0`` by pair rows (K O, J),
    as the compiled evaluations read them, then `plan_values` of the problem at ``plan``
    (C-contiguous, read flat; ``oc`` (O, 2) the obstacle centres): every caller evaluates
    a new problem at its own plan first. Returns ``inv_den``, ``den0``, ``skip``,
    ``pairs``, ``any0``, ``v`` and ``grad``."""
    flat, centres, boxes, planes, NR, dRR = geometry_views(buf, R, n, Nm, K, P0)
    G0 = planes[0]
    inv, den0, skip, pairs, any0 = gauge_build(
        NR, dRR, G0, boxes[2], NO, GO0, dOO, dEO, boxes[0], boxes[1], lo_O, hi_O
    )
    O, J = inv.shape[1], inv.shape[2]
    inv2, den02 = inv.reshape((K * O, J)), den0.reshape((K * O, J))
    pos, c0 = flat[R * n :], centres[R * n :]
    v, grad = plan_values(c0, pos, plan.reshape(plan.size), pairs, oc, NR, NO, inv2, den02, any0)
    return inv2, den02, skip, pairs, any0, v, grad


@_njit
def _gauge_part(
    G0: np.ndarray,
    GR: np.ndarray,
    NR: np.ndarray,
    dRR: np.ndarray,
    radii: np.ndarray,
    NO: np.ndarray,
    GO0: np.ndarray,
    dOO: np.ndarray,
    dEO: np.ndarray,
    skip: np.ndarray,
    inv: np.ndarray,
    den0: np.ndarray,
    kept: bool,
) -> bool:
    """Write one part of a lazy problem's gauge; return whether its pairs have a zero
    denominator.

    ``kept`` (`problem_gauge_lazy`): the tube side (`_side_of_set`: ``GR``, ``NR``,
    ``dRR``) of the sets with a pair the box pre-filter keeps (``skip`` (K, O) False),
    and those pairs' rows of ``inv``, ``den0`` (K O, J; `_gauge_pair`). Not ``kept``
    (`problem_complete`): the other sets' sides and the other pairs' rows. The two parts
    together write every set and pair, as `problem_geometry` and `problem_gauge` do.
    """
    K, O = skip.shape
    row = np.empty(inv.shape[1])
    scratch = _side_scratch(G0.shape[2])
    any0 = False
    for k in range(K):
        has_kept = False
        for o in range(O):
            has_kept |= not skip[k, o]
        if has_kept == kept:
            _side_of_set(G0, k, radii[k, 0], GR, NR, dRR, scratch)
        for o in range(O):
            if skip[k, o] != kept:
                p = k * O + o
                any0 |= _gauge_pair(
                    NR, dRR, radii, G0, NO, GO0, dOO, dEO, k, o, row, inv[p], den0[p]
                )
    return any0


@_njit
def problem_gauge_lazy(
    buf: np.ndarray,
    R: int,
    n: int,
    Nm: int,
    K: int,
    P0: int,
    NO: np.ndarray,
    GO0: np.ndarray,
    dOO: np.ndarray,
    dEO: np.ndarray,
    lo_O: np.ndarray,
    hi_O: np.ndarray,
    plan: np.ndarray,
    oc: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool, np.ndarray, np.ndarray, float]:
    """`problem_gauge` of a `problem_geometry_lazy` buffer, for the pairs that the box
    pre-filter keeps only.

    The pre-filter ``skip`` first; then the tube side (`_side_of_set`, into ``buf``) of
    the sets with a kept pair, and the denominators of the kept pairs (`_gauge_pair`):
    the very numbers of `problem_gauge` there. The other rows of ``inv_den`` are left
    unwritten and those of ``den0`` False (`problem_complete` writes both), and ``any0``
    says whether a kept pair has a zero denominator (the evaluations read the kept pairs
    only, as `zonoreach.adjust.collision._PairSubset` does). Returns what `problem_gauge`
    returns, then `lowest` of ``v`` (the search asks it of every new problem at its plan).
    """
    flat, centres, boxes, planes, NR, dRR = geometry_views(buf, R, n, Nm, K, P0)
    G0, GR = planes[0], planes[1]
    radii = boxes[2]
    O, Q = dOO.shape
    J = P0 + Q + 2
    skip = np.zeros((K, O), dtype=np.bool_)
    for k in range(K):
        _hulls_apart(skip[k], boxes[0][k], boxes[1][k], radii[k], P0 + 2, lo_O, hi_O)
    inv = np.empty((K * O, J))
    den0 = np.zeros((K * O, J), dtype=np.bool_)
    any0 = _gauge_part(G0, GR, NR, dRR, radii, NO, GO0, dOO, dEO, skip, inv, den0, True)
    pairs = np.flatnonzero(~skip.ravel())
    pos, c0 = flat[R * n :], centres[R * n :]
    v, grad = plan_values(c0, pos, plan.reshape(plan.size), pairs, oc, NR, NO, inv, den0, any0)
    return inv, den0, skip, pairs, any0, v, grad, lowest(v)


@_njit
def problem_complete(
    buf: np.ndarray,
    R: int,
    n: int,
    Nm: int,
    K: int,
    P0: int,
    skip: np.ndarray,
    NO: np.ndarray,
    GO0: np.ndarray,
    dOO: np.ndarray,
    dEO: np.ndarray,
    inv: np.ndarray,
    den0: np.ndarray,
) -> bool:
    """Write what `problem_gauge_lazy` left: the tube side of the sets without a kept
    pair (``skip`` (K, O) all True; O may be 0) into ``buf``, then the denominators of
    the pairs ``skip`` into ``inv`` and ``den0`` (K O, J). Returns whether those pairs
    have a zero denominator. After it, ``buf``, ``inv`` and ``den0`` hold the very numbers
    of `problem_geometry` and `problem_gauge` (every set and pair computed alike)."""
    _, _, boxes, planes, NR, dRR = geometry_views(buf, R, n, Nm, K, P0)
    G0, GR = planes[0], planes[1]
    return _gauge_part(G0, GR, NR, dRR, boxes[2], NO, GO0, dOO, dEO, skip, inv, den0, False)


@_njit
def _arg_max_normal(
    p: int,
    k: int,
    o: int,
    dx: float,
    dy: float,
    NR: np.ndarray,
    NO: np.ndarray,
    inv_den: np.ndarray,
    den0: np.ndarray,
    any0: bool,
) -> tuple[float, int, float, float, float]:
    """Return ``v* = max_j r_j``, the first arg-max ``j`` and ``n_j . d`` of pair row ``p``
    (set ``k``, obstacle ``o``: normals `_normal`), and that normal.

    ``r_j = |n_j . d| inv_den_j``; with ``any0``, a zero denominator (``den0``) gives
    ``inf`` unless ``n_j . d = 0`` (then 0), as the NumPy lines of
    `zonoreach.adjust.collision._max_normal`; a NaN is the arg-max (as `numpy.argmax`).
    """
    best = -np.inf
    jb = 0
    pb = 0.0
    bx = by = 0.0
    for j in range(NR.shape[1] + NO.shape[1] + 2):  # (the report's loop: `plan_values`
        nx, ny = _normal(NR, NO, k, o, j)  # writes the search's out, normal by normal)
        proj = nx * dx + ny * dy
        if any0 and den0[p, j]:
            r = np.inf if proj != 0.0 else 0.0
        else:
            r = abs(proj) * inv_den[p, j]
        if r != r:
            return r, j, proj, nx, ny
        if r > best:
            best, jb, pb, bx, by = r, j, proj, nx, ny
    return best, jb, pb, bx, by


@_njit
def _certified(
    lx: float,
    ly: float,
    dx: float,
    dy: float,
    G0: np.ndarray,
    k: int,
    GO0: np.ndarray,
    o: int,
    rows0: float,
    rows1: float,
    tol: float,
) -> bool:
    """`zonoreach.adjust.collision.GaugeTable._certify` of one pair, as a loop (IEEE, no
    reassociation): ``b . lam - (1 + tol) ||A^T lam||_1 - tol sum_i |lam_i| (||A_i||_1 +
    |b_i|)`` above twice its rounding guard, with ``A = [G_R, -G_O]``, ``b = d``."""
    s = 0.0
    for i in range(G0.shape[2]):
        s += abs(lx * G0[k, 0, i] + ly * G0[k, 1, i])
    t = 0.0
    for i in range(GO0.shape[2]):
        t += abs(lx * GO0[o, 0, i] + ly * GO0[o, 1, i])
    s += t
    weighted = abs(lx) * (rows0 + abs(dx)) + abs(ly) * (rows1 + abs(dy))
    margin = (dx * lx + dy * ly) - (1.0 + tol) * s - tol * weighted
    terms = 2 + G0.shape[2] + GO0.shape[2] + 1
    guard = 2.0 * terms * _EPS * weighted
    return abs(margin) < np.inf and margin > 2.0 * guard


@_njit
def gauge_report(
    C: np.ndarray,
    rows: np.ndarray,
    i: int,
    j: int,
    radii: np.ndarray,
    terms: int,
    lo_O: np.ndarray,
    hi_O: np.ndarray,
    keep: np.ndarray,
    NR: np.ndarray,
    NO: np.ndarray,
    inv_den: np.ndarray,
    den0: np.ndarray,
    any0: bool,
    oc: np.ndarray,
    G0: np.ndarray,
    GO0: np.ndarray,
    rO: np.ndarray,
    tol: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, bool]:
    """Return the arrays of a filter's exact `CollisionReport` over all O obstacles, in one pass.

    `zonoreach.adjust.collision._evaluate_report` of a gauge evaluator of the obstacles
    ``keep`` (O',) and `zonoreach.adjust._checker.Checker._expand` (the NumPy
    reference) as one loop. ``c`` (K, 2), the sets' position centres, are the entries
    ``i``, ``j`` of the rows ``rows`` (K,) of ``C``; ``radii`` (K, 2) their box radii;
    their box hulls ``c -/+ radii`` are rounded outwards as `_outward` (``terms``), and
    pairs whose hulls are apart from the obstacle's (``lo_O``, ``hi_O`` (O, 2)) are
    proven. For a kept obstacle (column ``keep[a]``, pair row ``p = k O' + a`` of the
    gauge arrays ``inv_den``, ``den0`` (K O', J), normals `_normal` of ``NR`` (K, P, 2)
    and ``NO`` (O', Q, 2), centre ``oc[a]``):
    ``v*``, the dual ``lam`` (the Farkas ray ``n / (n . d)`` where ``v* = inf`` and
    ``any0``), ``grad = -lam`` (0 where ``v* = inf`` and ``any0``), and, unless its hulls
    are apart, the dual certificate check (`_certified`). Returns ``v``, ``grad``,
    ``lam`` (K, O, 2) and ``proven`` (K, O: box hulls apart, or a kept pair with
    ``v > 1 + CERT_TOL`` whose hulls are apart or whose certificate holds), with
    ``v = inf`` and no dual off the kept pairs (the columns ``keep``, for every set),
    then ``v.min()`` (NaN if a ``v`` is; ``inf`` without pairs) and ``proven.all()``.
    """
    K, O, A = rows.shape[0], lo_O.shape[0], keep.shape[0]
    c = np.empty((K, 2))
    for k in range(K):
        c[k, 0], c[k, 1] = C[rows[k], i], C[rows[k], j]
    v = np.full((K, O), np.inf)
    grad = np.zeros((K, O, 2))
    lam = np.zeros((K, O, 2))
    proven = np.zeros((K, O), dtype=np.bool_)
    for k in range(K):
        _hulls_apart(proven[k], c[k], c[k], radii[k], terms, lo_O, hi_O)
        for a in range(A):
            o = keep[a]
            p = k * A + a
            dx = oc[a, 0] - c[k, 0]
            dy = oc[a, 1] - c[k, 1]
            best, jb, pb, nx, ny = _arg_max_normal(p, k, a, dx, dy, NR, NO, inv_den, den0, any0)
            sc = (1.0 if pb > 0.0 else (-1.0 if pb < 0.0 else 0.0)) * inv_den[p, jb]
            finite = abs(best) < np.inf
            if any0 and not finite:  # a Farkas ray (1 / (n . d), as numpy's division)
                sc = 1.0 / pb if pb != 0.0 else math.copysign(np.inf, pb)
            lx, ly = sc * nx, sc * ny
            v[k, o] = best
            lam[k, o, 0], lam[k, o, 1] = lx, ly
            if not (any0 and best == np.inf):
                grad[k, o, 0], grad[k, o, 1] = -lx, -ly
            ok = proven[k, o] or _certified(
                lx, ly, dx, dy, G0, k, GO0, a, radii[k, 0] + rO[a, 0], radii[k, 1] + rO[a, 1], tol
            )
            proven[k, o] = ok and best > 1.0 + tol
    low = np.inf
    nan = False
    every = True
    for k in range(K):
        for o in range(O):
            x = v[k, o]
            nan |= x != x
            low = min(low, x)
            every &= proven[k, o]
    return v, grad, lam, proven, np.nan if nan else low, every


@_njit
def polyak_run(
    fast: tuple[Any, ...],
    p: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    mask: np.ndarray,
    margin: float,
    overshoot: float,
    it: int,
    max_iter: int,
    chunk: int,
    best: np.ndarray,
    best_loss: float,
    best_v: float,
    tol: float,
) -> tuple[bool, int, np.ndarray, float, float, np.ndarray, np.ndarray]:
    """Run iterations ``it, it + 1, ...`` of `zonoreach.adjust.adjust_plan` (compiled).

    Each iteration as the NumPy loop: ``v`` and its gradient at ``p`` (`plan_values` of
    the problem's `_fast` arrays ``fast``: ``C0``, ``pos`` and the seven after the
    plan, the normals as ``NR``, ``NO``), the loss (`loss_grad`), the best plan so far
    (``best`` (K, m), updated in place, with ``best_loss``, ``best_v``: a plan with
    every ``v* > 1 + tol`` beats one without, then the smaller loss), the stop
    at loss 0 or ``max_iter``, and one `polyak_step` (stop where ``||g||^2 = 0``). After
    ``chunk`` steps it returns so that the caller can check its time budget. Returns
    ``done``, the iteration index, the next plan (not yet evaluated unless ``done``),
    ``best_loss``, ``best_v`` and ``v``, ``grad`` of the best plan (None-like empty
    arrays if it did not change).
    """
    K, m = p.shape
    v_best = np.empty((0, 0))
    g_best = np.empty((0, 0, 2))
    steps = 0
    while True:
        v, grad = plan_values(
            fast[0], fast[1], p.reshape(-1), fast[2], fast[3], fast[4], fast[5], fast[6],
            fast[7], fast[8],
        )  # fmt: skip
        loss, g = loss_grad(v, grad, fast[1], margin)
        vmin = np.inf  # v.min(), NaN first (as numpy's)
        for x in v.ravel():
            if x != x:
                vmin = x
                break
            vmin = min(vmin, x)
        ok, best_ok = vmin > 1.0 + tol, best_v > 1.0 + tol
        if (ok and not best_ok) or (ok == best_ok and loss < best_loss):
            best[:, :] = p
            best_loss, best_v = loss, vmin
            v_best, g_best = v, grad
        if loss == 0.0 or it == max_iter:
            return True, it, p, best_loss, best_v, v_best, g_best
        p_new, gn = polyak_step(p, g.reshape(K, m), lo, hi, mask, loss, overshoot)
        if gn == 0.0:
            return True, it, p, best_loss, best_v, v_best, g_best
        steps += 1
        if steps >= chunk:
            return False, it, p_new, best_loss, best_v, v_best, g_best
        p = p_new
        it += 1


@_njit
def _ratio_step(
    x: np.ndarray,
    a: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    ga: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, float]:
    """Return the ratio test of a pull-back (`zonoreach.adjust.adjustment._qp_round`, whose
    NumPy lines are the reference) and its step: ``t`` the largest step from ``a``
    towards ``x`` that keeps every row's slack ``max(G a - h, 0)`` (``ga``: the ``G a``
    that ``h`` holds, so that a pair at its own value has slack 0 exactly, as in NumPy)
    from running out, times ``1 - 1e-9``, and ``clip(a + t (x - a), lo, hi)``. Sums in
    order (no reassociation). A NaN ratio makes ``t`` NaN, as ``numpy.min``'s."""
    c, n = G.shape
    d = x - a
    t = 1.0
    for i in range(c):
        gd = 0.0
        for j in range(n):
            gd += G[i, j] * d[j]
        if gd < 0.0:
            r = max(ga[i] - h[i], 0.0) / -gd
            if r != r:
                t = r
                break
            t = min(t, r)
    t = (t if t != t else min(t, 1.0)) * (1.0 - 1e-9)
    out = np.empty(n)
    for j in range(n):
        out[j] = min(max(a[j] + t * d[j], lo[j]), hi[j])
    return out, t


@_njit
def qp_round(
    v: np.ndarray,
    grad: np.ndarray,
    pos_rows: np.ndarray,
    a: np.ndarray,
    target: np.ndarray,
    w: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    level: float,
    pull: bool,
    iters: int,
) -> tuple[np.ndarray, float]:
    """Return one QP round of `zonoreach.adjust.adjustment._qp_round` in one call: its rows
    at ``a`` (`linear_rows`; with ``pull`` every pair keeps its own value as level), the
    solution towards ``target`` (`qp_box`) and, with ``pull``, the ratio test
    (`_ratio_step`). Returns the new free entries and the step ``t`` (1 without ``pull``)."""
    G, h, ga = linear_rows(v, grad, pos_rows, a, lo, hi, level, pull)
    x = qp_box(target, w, lo, hi, G, h, iters)
    if not pull:
        return x, 1.0
    return _ratio_step(x, a, G, h, ga, lo, hi)


@_njit
def qp_plan(
    v: np.ndarray,
    grad: np.ndarray,
    pos: np.ndarray,
    at: np.ndarray,
    target: np.ndarray,
    k: int,
    w: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    level: float,
    pull: bool,
    iters: int,
) -> tuple[np.ndarray, float]:
    """`qp_round` of the plans ``at`` and ``target`` (C-contiguous, same shape) whose free
    entries are their first ``k`` (flat): returns the plan it makes, a copy of ``at``
    with those entries replaced by the round's (`zonoreach.adjust.adjustment._qp_step`),
    and ``t``. ``pos`` (2 K, N m): the problem's position Jacobian (``PlanProblem._flat``),
    whose first ``k`` columns are the round's rows (K, 2, k)."""
    K = pos.shape[0] // 2
    pos_rows = np.empty((K, 2, k))
    for r in range(K):
        for c in range(2):
            for e in range(k):
                pos_rows[r, c, e] = pos[2 * r + c, e]
    a = at.reshape(at.size)[:k].copy()
    x, t = qp_round(v, grad, pos_rows, a, target.reshape(target.size)[:k].copy(), w, lo, hi,
                    level, pull, iters)  # fmt: skip
    q = at.copy()
    flat = q.reshape(q.size)
    for e in range(k):
        flat[e] = x[e]
    return q, t


@_njit
def qp_plan_values(
    v: np.ndarray,
    grad: np.ndarray,
    pos: np.ndarray,
    at: np.ndarray,
    target: np.ndarray,
    k: int,
    w: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    level: float,
    pull: bool,
    iters: int,
    fast: tuple[Any, ...],
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, float]:
    """`qp_plan`, then `plan_values` of the plan it makes (with the problem's compiled
    evaluation ``fast``: `zonoreach.adjust.adjustment.PlanProblem._fast`) and their
    `lowest`, in one call: returns ``q``, ``t``, ``v`` (K, O) and ``grad`` (K, O, 2) at
    ``q``, and its smallest ``v*`` (the search judges the QP's plan by them at once)."""
    q, t = qp_plan(v, grad, pos, at, target, k, w, lo, hi, level, pull, iters)
    vq, gq = plan_values(
        fast[0], fast[1], q.reshape(q.size), fast[2], fast[3], fast[4], fast[5], fast[6],
        fast[7], fast[8],
    )  # fmt: skip
    return q, t, vq, gq, lowest(vq)


_STATUS: dict[str, Any] = {}


def _import_numba() -> Any:
    import numba

    return numba


#: Seconds the numba compiler held its lock (compiling, or loading from its cache), over
#: the process, counted from the first `_compile` (`_listen`).
_COMPILING = [0.0]


def budget_clock() -> float:
    """Return a clock (s) of the filter's time budgets: ``time.perf_counter()`` stopped
    while numba compiles (or loads a kernel from its cache).

    A kernel's first call with a new signature compiles it (seconds, on a cold cache) or
    loads it (milliseconds): that is not the search's time, and a budget measured on the
    wall clock would be spent before the first iteration. The compiler's time is the time
    it holds its global lock (numba's ``numba:compiler_lock`` event, outermost level),
    which covers the kernels of every layer.

    Examples
    --------
    >>> t0 = budget_clock()
    >>> 0.0 <= budget_clock() - t0 < 1.0
    True
    """
    return time.perf_counter() - _COMPILING[0]


def _listen(numba: Any) -> None:
    """Count the time numba holds its compiler lock into `_COMPILING` (`budget_clock`)."""
    from numba.core import event

    class _Timer(event.Listener):  # type: ignore[misc]
        depth, start = 0, 0.0

        def on_start(self, ev: Any) -> None:
            if self.depth == 0:
                self.start = time.perf_counter()
            self.depth += 1

        def on_end(self, ev: Any) -> None:
            self.depth -= 1
            if self.depth == 0:
                _COMPILING[0] += time.perf_counter() - self.start

    event.register("numba:compiler_lock", _Timer())


def _compile() -> None:
    """Replace every kernel by its numba dispatcher (once), callees first; from then on
    `budget_clock` leaves the compiler's time out."""
    if _JIT:
        return
    numba = _import_numba()
    _listen(numba)
    plain = numba.njit(cache=True, nogil=True)
    sums = numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
    g = globals()
    for name, reassoc in _KERNELS:  # callees first: their callers see dispatchers
        g[name] = _JIT[name] = (sums if reassoc else plain)(g[name])


def plain(a: np.ndarray) -> np.ndarray:
    """Return ``a`` as a writable, C-contiguous float array (a copy only if it is not):
    numba compiles a kernel once per array type, read-only flag included, so the filter's
    calls pass the one type that `warm_filter` loads."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=float, order="C")


def _readonly(a: np.ndarray) -> np.ndarray:
    """Return ``a`` made read-only (numba types read-only arrays apart)."""
    a.setflags(write=False)
    return a


def warm_filter() -> None:
    """Load (or compile) the kernels of a filter step for the argument types of its calls.

    numba loads each kernel from its cache at its first call with a given signature
    (read-only flags and layouts included), some milliseconds each: inside a filter
    step those calls would spend the adjustment's time budget (the first step of a
    process backed up). `SafetyFilter` calls this once at construction; it runs each
    kernel on a tiny problem with the types that `zonoreach.adjust._checker`,
    `zonoreach.adjust.adjustment` and `zonoreach.adjust._search` pass (a type it misses
    only costs that first call its load). It never disables the kernels: a failure here
    is left to the real call, which warns as `available` does.
    """
    if _STATUS.get("warm") or not available():
        return
    _STATUS["warm"] = True
    ro, i64 = _readonly, np.intp
    try:
        geometry = problem_geometry(
            ro(np.ones((2, 2))), ro(np.ones((2, 1, 2, 1))), np.ones((2, 1)),
            np.array([1], dtype=i64), ro(np.array([1], dtype=i64)), np.zeros((1, 1)),
            ro(np.zeros((1, 1))), ro(np.ones((1, 1))), 0, 1, np.zeros((1, 2)), np.ones((1, 2)),
            False,
        )  # fmt: skip
        for plan in (np.zeros((1, 1)), ro(np.zeros((1, 1)))):  # a reach kernel's tube
            problem_geometry(
                ro(np.ones((2, 2))), ro(np.ones((2, 1, 2, 1))), ro(np.ones((1, 4))),
                ro(np.array([0, 1], dtype=i64)), ro(np.array([1], dtype=i64)), plan,
                ro(np.zeros((1, 1))), ro(np.ones((1, 1))), 0, 1, np.zeros((1, 2)),
                np.ones((1, 2)), True,
            )  # fmt: skip
        geometry_lazy = problem_geometry_lazy(
            ro(np.ones((2, 2))), ro(np.ones((2, 1, 2, 1))), np.ones((2, 1)),
            np.array([1], dtype=i64), ro(np.array([1], dtype=i64)), np.zeros((1, 1)),
            ro(np.zeros((1, 1))), ro(np.ones((1, 1))), 0, 1, np.zeros((1, 2)), np.ones((1, 2)),
            False,
        )  # fmt: skip
        packed_lazy = [
            problem_geometry_lazy(
                ro(np.ones((2, 2))), ro(np.ones((2, 1, 2, 1))), ro(np.ones((1, 4))),
                ro(np.array([0, 1], dtype=i64)), ro(np.array([1], dtype=i64)), plan,
                ro(np.zeros((1, 1))), ro(np.ones((1, 1))), 0, 1, np.zeros((1, 2)),
                np.ones((1, 2)), True,
            )
            for plan in (np.zeros((1, 1)), ro(np.zeros((1, 1))))
        ]  # fmt: skip
        flat, centres, (c_lo, c_hi, radii), planes, NR, dRR = geometry_views(
            geometry[0], 2, 2, 1, 1, 1
        )
        pos, c0, G0 = flat[4:], centres[4:], planes[0]
        NO, GO0 = np.ones((1, 2, 2)), np.ones((1, 2, 2))
        dOO, dEO, oc = np.ones((1, 2)), np.ones((1, 2)), np.zeros((1, 2))
        hull = (np.zeros((1, 2)), np.ones((1, 2)))
        inv, den0, skip, pairs, any0 = gauge_build(
            NR, dRR, G0, radii, NO, GO0, dOO, dEO, c_lo, c_hi, *hull
        )
        J = inv.shape[2]
        fast = (c0, pos, pairs, oc, NR, NO, inv.reshape(-1, J), den0.reshape(-1, J), bool(any0))
        for plan in (np.zeros((1, 1)), ro(np.zeros((1, 1)))):  # the step's plans, both kinds
            problem_gauge(geometry[0], 2, 2, 1, 1, 1, NO, GO0, dOO, dEO, *hull, plan, oc)
            # The filter's lazy problems (`Checker._problem_compiled`), and their completion.
            for lazy in (geometry_lazy, *packed_lazy):
                got = problem_gauge_lazy(lazy[0], 2, 2, 1, 1, 1, NO, GO0, dOO, dEO, *hull, plan, oc)
                problem_complete(lazy[0], 2, 2, 1, 1, 1, got[2], NO, GO0, dOO, dEO, *got[:2])
        none = (np.zeros((0, 0), dtype=np.bool_), np.zeros((0, 0, 2)), np.zeros((0, 2, 0)))
        empty = (np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((0, 0)))
        problem_complete(geometry_lazy[0], 2, 2, 1, 1, 1, *none, *empty,
                         np.zeros((0, 0), dtype=np.bool_))  # fmt: skip
        v, grad = plan_values(fast[0], fast[1], np.zeros(1), *fast[2:])
        for w in (v, ro(v.copy())):  # the search's values: as computed, and memorised
            lowest(w)
        for C in (np.zeros((2, 2)), ro(np.zeros((2, 2)))):  # set centres, a tube's centres
            gauge_report(
                C, ro(np.array([1], dtype=i64)), 0, 1, radii, 4, *hull, np.zeros(1, dtype=i64),
                *fast[4:8], bool(any0), oc, G0, GO0, dEO, 1e-9,
            )  # fmt: skip
        p = np.zeros((1, 1))
        polyak_run(fast, p, ro(p - 1.0), ro(p + 1.0), np.ones(1, dtype=np.bool_), 0.02, 2.0,
                   0, 1, 1, p.copy(), np.inf, -np.inf, 1e-9)  # fmt: skip
        near_box(np.zeros(2), np.ones(2), *hull)
        clip_plan(ro(np.zeros((1, 2))), ro(np.zeros((1, 2))), ro(-np.ones((2, 2))),
                  ro(np.ones((2, 2))), 2)  # fmt: skip
        for a in (p.copy(), ro(p.copy())):  # a plan of the filter's, and a read-only one
            plan_distance(a, ro(p.copy()), ro(np.ones(1)))
        one = np.ones(1)
        qp_round(ro(v.copy()), ro(grad.copy()), np.ones((1, 2, 1)), np.zeros(1), one.copy(),
                 ro(one.copy()), ro(-one), ro(one.copy()), 1.0, True, 2)  # fmt: skip
        for pull in (False, True):
            qp_plan(ro(v.copy()), ro(grad.copy()), np.ones((2, 1)), np.zeros((1, 1)),
                    np.ones((1, 1)), 1, ro(one.copy()), ro(-one), ro(one.copy()), 1.0, pull,
                    2)  # fmt: skip
        qp_plan_values(ro(v.copy()), ro(grad.copy()), np.ones((2, 1)), np.zeros((1, 1)),
                       np.ones((1, 1)), 1, ro(one.copy()), ro(-one), ro(one.copy()), 1.0,
                       False, 2, fast)  # fmt: skip
    except Exception:  # noqa: BLE001, S110 - a pre-load only: the real call reports
        pass


def wanted(compiled: bool | None) -> bool:
    """Return whether a caller's ``compiled`` flag asks for the kernel: True forces it
    (the tests' comparisons), False the NumPy reference, None chooses (`available`)."""
    return available() if compiled is None else bool(compiled)


def available() -> bool:
    """Return whether the compiled kernels run in this process (compiled once, then cached).

    numba is imported by the first call only (not with the package: it takes a good part
    of a second), which compiles the kernels (or loads them from numba's cache) and runs
    each on a tiny problem; until then the kernels are plain Python. If that fails, or
    numba is missing, or ``ZONOREACH_NO_NUMBA`` is set, it warns once
    (`CompiledPathWarning`) and returns False from then on.
    """
    ok = _STATUS.get("ok")
    if ok is not None:
        return bool(ok)
    reason = disabled_reason()
    if reason is None:
        try:
            _compile()
        except Exception as exc:  # ImportError, or a numba broken against this numpy
            reason = f"numba could not be imported ({type(exc).__name__}: {exc})"
    if reason is None:
        try:
            one = np.ones(1)
            qp_box(one, one, -one, one, np.ones((1, 1)), one, 2)
            tube_side(np.ones((1, 2, 2)))
            z = np.zeros(1, dtype=np.intp)
            b = np.empty((1, 2))
            center_boxes_into(np.ones((1, 2)), np.ones((2, 1)), np.ones((2, 1)), one, -one, one,
                              z, 0, 1, b, b.copy(), b.copy())  # fmt: skip
            r = np.ones((1, 2))
            polyak_step(r, r, r - 1, r + 1, np.ones(1, dtype=np.bool_), 1.0, 2.0)
            boxes_apart(np.ones((1, 2)), np.ones((1, 2)), np.ones((1, 2)), np.ones((1, 2)))
            gauge_inverse(np.ones((1, 1, 1)))
            stack_planes(np.ones((2, 2)), np.array([0, 2]), 0, 1)
            loss_grad(np.ones((1, 1)), np.ones((1, 1, 2)), np.ones((2, 1)), 0.1)
            linear_rows(
                np.ones((1, 1)), np.ones((1, 1, 2)), np.ones((1, 2, 1)), one, -one, one, 1.0, True
            )
            max_normal(np.ones((1, 2)), np.ones((1, 1)), np.ones((1, 1)), np.ones((1, 1)))
            plan_values(
                np.ones(2),
                np.ones((2, 1)),
                one,
                np.zeros(1, dtype=np.intp),
                np.ones((1, 2)),
                np.ones((1, 1, 2)),
                np.ones((1, 1, 2)),
                np.ones((1, 4)),
                np.zeros((1, 4), dtype=np.bool_),
                False,
            )
            u = np.ones((1, 1, 2))
            J = np.empty((1, 1, 4))
            gauge_table_into(
                u,
                one[None],
                one[None] * u[0],
                u.reshape(1, 2, 1),
                u,
                u.reshape(1, 2, 1),
                one[None],
                u[0],
                J,
                J.copy(),
                J.copy(),
            )
        except Exception as exc:  # any failure of numba/LLVM: fall back, loudly
            reason = f"the numba QP kernel failed to compile: {type(exc).__name__}: {exc}"
    _STATUS["ok"] = reason is None
    if reason is not None:
        warnings.warn(
            f"zonoreach.adjust: the compiled QP kernel is unavailable ({reason}); "
            "using the NumPy path (slower, same results up to rounding)",
            CompiledPathWarning,
            stacklevel=3,
        )
    return reason is None

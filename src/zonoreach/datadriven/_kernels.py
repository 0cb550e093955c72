"""Compiled (numba) kernels of `zonoreach.datadriven.lifted.LiftedReach.reach`.

The same recursion as `zonoreach.datadriven.lifted._Engine.step` (the NumPy reference),
fused into one compiled loop over the steps: regressor form with the heading
normalisation, the affine-arithmetic enclosure of the features, the local covering
radius in the model's regressor metric (the step's box scaled by ``Lambda``, the
``scale`` array, against the scaled samples; the exact nearest-sample distances of the
cell centres, over the samples that can be nearest to the box (within ``dist(q) + 2 h``
of its centre q, h its half-diagonal, found from the last step's nearest sample), or,
when those are many, by scans of the samples sorted by one coordinate; once the tube is
known to be uncovered, only an upper bound of it, `_covering_upper`), the noise /
residual / Lipschitz boxes, the sweep of tiny entries and Girard's reduction (its cut
found by a selection, `_select`: the kept generators stay in their column order,
`zonoreach.sets.reduction.girard_kept`); then the centre-only Jacobians of all steps.
Every operation is the reference's, in the same order where a decision depends on it
(thresholds, ties of Girard's scores broken by column), so that both paths
agree to rounding (the tests check 1e-12) and compute the same enclosure. A model's data
reach the kernel packed into three arrays (`pack`: a compiled call costs per argument),
and a call allocates its work space once, before the steps. The rare cases the kernel
does not handle (the arc's box of a wide heading set, a heading of norm 0, non-finite
sets) make it stop at that step and hand it to the reference (`reach_steps` returns the
step's index).

numba is a dependency, imported by `load` only (not with the package: it takes about a
second); when it cannot be imported or the kernels do not compile, `load` raises
`CompileError` and the caller falls back to the NumPy path with a `CompiledPathWarning`.
Until `load` compiles them, the functions below are plain Python (slow, but the same
code).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from zonoreach._compiled import CompiledPathWarning, disabled_reason

__all__ = ["CompileError", "CompiledPathWarning", "compile_seconds", "load"]


def _njit(f: Any) -> Any:
    """Mark ``f`` as a kernel: `load` compiles it (numba is imported only then)."""
    _KERNELS.append(f.__name__)
    return f


def _inline(f: Any) -> Any:
    """`_njit`, for a small helper of the inner loops that numba inlines into its callers
    (``inline="always"``: the same operations, without a call per sample or per cell;
    measured about 5 % off a reach)."""
    _INLINE.add(f.__name__)
    return _njit(f)


def _reassoc(f: Any) -> Any:
    """`_njit`, for a kernel of sums whose order does not matter to its caller (each
    term nonnegative, bounded for any order): `load` compiles it with
    ``fastmath={"reassoc"}``, which lets LLVM vectorise them (several lanes at once)."""
    _REASSOC.add(f.__name__)
    return _njit(f)


#: The kernels, callees first (`load` replaces each by its numba dispatcher).
_KERNELS: list[str] = []
#: The kernels that `load` compiles with ``inline="always"`` (`_inline`).
_INLINE: set[str] = set()
#: The kernels that `load` compiles with ``fastmath={"reassoc"}`` (`_reassoc`).
_REASSOC: set[str] = set()
#: The compiled dispatchers, by name, once `load` made them.
_JIT: dict[str, Any] = {}


class CompileError(RuntimeError):
    """numba is missing, or the kernels failed to compile (the message says why)."""


#: Entries below this are swept into a box (`zonoreach.datadriven.lifted.TINY`).
TINY = 1e-9
#: `zonoreach.datadriven.lifted.ARC_SLACK`.
ARC_SLACK = 1.5
#: `zonoreach.datadriven.lifted._ROUND_UP`.
ROUND_UP = 1.0 + 1e-14

#: `zonoreach.datadriven.lifted.RESIDUAL_SLACK`.
RESIDUAL_SLACK = 1.0 + 1e-9

#: `reach_steps` status: all steps done.
DONE = -1
#: `reach_steps` status: the plan holds a number that is not finite (nothing computed).
BAD_PLAN = -2

#: The scalars at the head of `reach_steps`'s ``ints`` (the packed layout follows).
HEAD = 13
#: The float arrays packed into ``fconst`` (`pack`), in this order, and their indices.
FLOATS = (
    "floats",
    "Gu",
    "keep",
    "M",
    "offset",
    "WZ",
    "box_base",
    "eps_factor",
    "hedge_rest",
    "points",
    "hw",
    "reg_lo",
    "reg_hi",
    "gap",
    "res_lo",
    "res_hi",
    "res_margin",
    "scale",
)
F_FLOATS, F_GU, F_KEEP, F_M, F_OFFSET, F_WZ, F_BOX_BASE, F_EPS_FACTOR = range(8)
F_HEDGE_REST, F_POINTS, F_HW, F_REG_LO, F_REG_HI, F_GAP = range(8, 14)
F_RES_LO, F_RES_HI, F_RES_MARGIN, F_SCALE = range(14, 18)
N_FLOATS = len(FLOATS)
#: The int arrays packed into ``iconst``, in this order, and their indices.
INTS = (
    "rest_idx",
    "plain_local",
    "plain_state",
    "unit_local",
    "unit_state",
    "deg",
    "fac",
    "multi",
    "wz_count",
    "grad_k",
    "grad_l",
    "grad_others",
    "share",
    "prefix",
)
I_REST_IDX, I_PLAIN_LOCAL, I_PLAIN_STATE, I_UNIT_LOCAL, I_UNIT_STATE, I_DEG = range(6)
I_FAC, I_MULTI, I_WZ_COUNT, I_GRAD_K, I_GRAD_L, I_GRAD_OTHERS = range(6, 12)
I_SHARE, I_PREFIX = range(12, 14)


def pack(
    scalars: Any, floats: dict[str, Any], ints: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(ints, fconst, iconst)``: the arguments of `reach_steps` for a model.

    ``scalars`` are the `HEAD` integers; ``floats`` and ``ints`` map the names of
    `FLOATS` and `INTS` to arrays (1-D or 2-D), stored one after the other in C order
    into ``fconst`` (float64) and ``iconst`` (int64), with their (offset, rows, cols)
    appended to ``ints`` (one argument per buffer: a compiled call costs per argument).
    """
    if len(scalars) != HEAD or set(floats) != set(FLOATS) or set(ints) != set(INTS):
        raise ValueError("pack needs the HEAD scalars and every array of FLOATS and INTS")
    layout = list(scalars)
    parts: list[list[np.ndarray]] = [[], []]
    for which, (names, given, dtype) in enumerate(
        ((FLOATS, floats, np.float64), (INTS, ints, np.int64))
    ):
        offset = 0
        for name in names:
            a = np.asarray(given[name], dtype=dtype)
            if a.ndim not in (1, 2):
                raise ValueError(f"pack: {name} must be 1-D or 2-D, got shape {a.shape}")
            rows, cols = (a.shape[0], 1) if a.ndim == 1 else a.shape
            layout += [offset, rows, cols]
            parts[which].append(a.ravel())
            offset += a.size
    fconst = np.ascontiguousarray(np.concatenate(parts[0]), dtype=np.float64)
    iconst = np.ascontiguousarray(np.concatenate(parts[1]), dtype=np.int64)
    return np.array(layout, dtype=np.int64), fconst, iconst


# ---------------------------------------------------------------------- one step
@_inline
def _sq_dist(points: np.ndarray, i: int, centre: np.ndarray) -> float:
    """Squared distance from ``centre`` to sample ``points[:, i]``, summed in order."""
    diff = points[0, i] - centre[0]
    s = diff * diff
    for k in range(1, centre.shape[0]):
        diff = points[k, i] - centre[k]
        s += diff * diff
    return s


@_inline
def _next_cell(idx: np.ndarray, counts: np.ndarray) -> None:
    """Advance the multi-index ``idx`` of a grid of ``counts`` cells per axis, in place
    (the last axis fastest; past the last cell it wraps to all zeros)."""
    k = idx.shape[0] - 1
    while k >= 0:
        idx[k] += 1
        if idx[k] < counts[k]:
            return
        idx[k] = 0
        k -= 1


@_njit
def _nearest_sq(
    points: np.ndarray,
    centre: np.ndarray,
    start: int,
    stop: int,
    step: int,
    low: float,
    arg: int,
    floor: float,
    key: int,
) -> tuple[float, int]:
    """Smallest squared distance from ``centre`` to ``points[:, start:stop:step]`` and
    its sample if below ``low`` (else ``low``, ``arg``), scanning the samples (sorted by
    their coordinate ``key``) outwards and stopping once that coordinate's term alone
    reaches it (the rounded sum of nonnegative terms is never below one of them), or
    once it is at most ``floor`` (the caller needs no smaller value then). The distance
    itself is summed in coordinate order, as `_sq_dist`."""
    for i in range(start, stop, step):
        diff = points[key, i] - centre[key]
        if not diff * diff < low:
            break
        s = _sq_dist(points, i, centre)
        if s < low:
            low, arg = s, i
            if low <= floor:
                break
    return low, arg


@_inline
def _first_at_least(points: np.ndarray, key: int, x: float) -> int:
    """Return the first sample whose coordinate ``key`` is at least ``x`` (sorted by it)."""
    a, b = 0, points.shape[1]
    while a < b:
        h = (a + b) // 2
        if points[key, h] < x:
            a = h + 1
        else:
            b = h
    return a


@_njit
def _window_box_sq(
    points: np.ndarray, lo: np.ndarray, hi: np.ndarray, a: int, b: int, out: np.ndarray
) -> None:
    """Write the squared distances of the samples ``a .. b - 1`` to the box ``[lo, hi]``
    into ``out[: b - a]`` (each sample's terms ``(max(lo - x, 0) + max(x - hi, 0))^2``
    added in coordinate order), one coordinate at a time over all the samples (a pass
    along each row of ``points``: LLVM vectorises it; about a third faster than a sample
    at a time, the same sums)."""
    for k in range(lo.shape[0]):
        lk, hk = lo[k], hi[k]
        if k == 0:
            for i in range(a, b):
                x = points[0, i]
                g = max(lk - x, 0.0) + max(x - hk, 0.0)
                out[i - a] = 0.0 + g * g
        else:
            for i in range(a, b):
                x = points[k, i]
                g = max(lk - x, 0.0) + max(x - hk, 0.0)
                out[i - a] += g * g


@_njit
def _screen(
    lo: np.ndarray,
    hi: np.ndarray,
    points: np.ndarray,
    q: np.ndarray,
    key: int,
    cand: np.ndarray,
    cand_sq: np.ndarray,
    hint: np.ndarray,
) -> int:
    """Write into ``cand`` the samples that can be nearest to a point of ``[lo, hi]``;
    return their count, or -1 when more than an eighth of the samples are within
    ``U + 2 h`` (below).

    With ``q`` the box centre (written into ``q``) and ``h`` its half-diagonal: the
    samples within ``dist(q) + 2 h`` of ``q``, with a relative slack of 1e-9 and an
    absolute one far above the rounding of the distances. ``dist(q)`` is the exact
    minimum over the samples within ``U + 2 h`` of q, ``U`` the distance of the sample
    ``hint[0]`` (the nearest of the last call; if none, the nearest by a scan of the
    samples from q outwards): the samples (``points`` (d, T), sorted by their
    coordinate ``key``) whose ``key`` coordinate is that near are scanned, and
    ``hint[0]`` becomes the nearest. ``cand_sq`` (T,): work space.
    """
    d = lo.shape[0]
    T = points.shape[1]
    if T == 0:
        return -1
    wsq = 0.0
    size = 0.0
    for k in range(d):
        q[k] = 0.5 * (lo[k] + hi[k])
        w = hi[k] - lo[k]
        wsq += w * w
        size += abs(lo[k]) + abs(hi[k])
    h0 = hint[0]
    if not 0 <= h0 < T:  # no hint: the nearest sample, scanning from q outwards
        a = _first_at_least(points, key, q[key])
        low, h0 = _nearest_sq(points, q, a, T, 1, np.inf, -1, -1.0, key)
        low, h0 = _nearest_sq(points, q, a - 1, -1, -1, low, h0, -1.0, key)
    two_h = math.sqrt(wsq)
    slack = 1e-12 * (1.0 + size)
    outer = (math.sqrt(_sq_dist(points, h0, q)) + two_h) * (1.0 + 1e-9) + slack
    pad = outer * (1.0 + 1e-9)
    a = _first_at_least(points, key, q[key] - pad)
    limit = outer * outer
    low = np.inf
    nc = 0
    most = T // 8
    top = q[key] + pad
    for i in range(a, T):
        if points[key, i] > top:
            break
        s = _sq_dist(points, i, q)
        if s <= limit:
            if nc == most:
                hint[0] = h0
                return -1
            cand[nc] = i
            cand_sq[nc] = s
            nc += 1
            if s < low:
                low, h0 = s, i
    hint[0] = h0
    reach = (math.sqrt(low) + two_h) * (1.0 + 1e-9) + slack
    limit = reach * reach
    kept = 0
    for x in range(nc):
        if cand_sq[x] <= limit:
            cand[kept] = cand[x]
            kept += 1
    return kept


@_njit
def _cells_max(
    lo: np.ndarray,
    step: np.ndarray,
    counts: np.ndarray,
    idx: np.ndarray,
    centre: np.ndarray,
    points: np.ndarray,
    cand: np.ndarray,
    nc: int,
) -> float:
    """Return the largest squared nearest distance of the cell centres to the samples
    ``cand[:nc]`` (`_covering`'s grid; a cell stops at a sample within the largest so
    far, the previous cell's nearest sample tried first: the maximum is the same). The
    distances are summed in full (for a few coordinates a test per coordinate, to stop
    once above what they are compared with, measured slower)."""
    d = lo.shape[0]
    total = 1
    for k in range(d):
        idx[k] = 0
        total *= counts[k]
    best = -np.inf
    hint = -1
    for _cell in range(total):
        for k in range(d):
            centre[k] = lo[k] + step[k] * (idx[k] + 0.5)
        if hint < 0 or not _sq_dist(points, hint, centre) <= best:
            low = np.inf
            for x in range(nc):
                s = _sq_dist(points, cand[x], centre)
                if s < low:
                    low, hint = s, cand[x]
                    if low <= best:
                        break
            if low > best:
                best = low
        _next_cell(idx, counts)
    return best


@_njit
def _covering(
    lo: np.ndarray,
    hi: np.ndarray,
    max_cells: int,
    points: np.ndarray,
    fw: np.ndarray,
    iw: np.ndarray,
    key: int,
    cand: np.ndarray,
    cand_sq: np.ndarray,
    hint: np.ndarray,
) -> float:
    """`_Covering.__call__`: the same bound (the cell centres' exact nearest-sample
    distances, by a scan of the samples sorted by their coordinate ``key``); NaN if not
    finite.

    ``hint`` (1,): `_screen`'s (any value: only a speed-up). ``fw`` (>= 5 d), ``iw``
    (>= 2 d), ``cand`` (int64, >= T) and ``cand_sq`` (>= T) are work space.
    """
    d = lo.shape[0]
    T = points.shape[1]
    width, cell, step, centre = fw[:d], fw[d : 2 * d], fw[2 * d : 3 * d], fw[3 * d : 4 * d]
    counts, idx = iw[:d], iw[d : 2 * d]
    for k in range(d):
        width[k] = hi[k] - lo[k]
        cell[k] = width[k]
        counts[k] = 1
        idx[k] = 0
    total = 1
    while True:  # `_grid_counts_list`: the first widest cell is split while budget allows
        k = 0
        big = cell[0]
        for t in range(1, d):
            if cell[t] > big:
                big, k = cell[t], t
        if not big > 0.0:
            break
        ck = counts[k]
        grown = total // ck * (ck + 1)
        if grown > max_cells:
            break
        counts[k] = ck + 1
        cell[k] = width[k] / (ck + 1)
        total = grown
    sq = 0.0
    size = 0.0
    for k in range(d):
        step[k] = width[k] / counts[k]
        sq += step[k] * step[k]
        size += abs(lo[k]) + abs(hi[k])
    if not math.isfinite(size + sq):
        return math.nan
    half = 0.5 * math.sqrt(sq)
    # The screening of `_Covering.__call__`: every cell centre z is within the box's
    # half-diagonal h of its centre q, so its nearest sample is within dist(q) + 2 h of
    # q. When few samples can be that near (a box small against the samples' spacing,
    # the usual case), every cell scans those only: their minimum is the full scan's.
    nc = _screen(lo, hi, points, fw[4 * d : 5 * d], key, cand, cand_sq, hint)
    if nc >= 0:
        best = _cells_max(lo, step, counts, idx, centre, points, cand, nc)
        return (math.sqrt(best) + half) * ROUND_UP
    # Cell centres in the order of np.indices (last dimension fastest). The samples are
    # sorted by their coordinate ``key`` (`_Kernel`), so the scan from the centre outwards
    # stops once the first term alone reaches the nearest squared distance found: the
    # rounded partial sums only grow, so the skipped samples cannot be nearer and the
    # minimum is that of the full scan, bit for bit. (The reference screens the samples
    # first, keeping all that can be nearest to a cell centre: the same minimum, up to
    # ties within rounding.)
    #
    # Only the maximum over the cells is needed: a cell with a sample within the largest
    # nearest distance found so far (``best``) cannot raise it, so its scan stops at the
    # first such sample, and the nearest sample of the previous cell (``prev``, a
    # neighbour on the grid) is tried first. The maximum is the same value.
    best = -np.inf
    prev = -1
    for _cell in range(total):
        for k in range(d):
            centre[k] = lo[k] + step[k] * (idx[k] + 0.5)
        if prev < 0 or not _sq_dist(points, prev, centre) <= best:
            a = _first_at_least(points, key, centre[key])
            low, arg = _nearest_sq(points, centre, a, T, 1, np.inf, -1, best, key)  # up
            if low > best:
                low, arg = _nearest_sq(points, centre, a - 1, -1, -1, low, arg, best, key)
            prev = arg
            if low > best:
                best = low
        _next_cell(idx, counts)
    return (math.sqrt(best) + half) * ROUND_UP


@_inline
def _far_sq_below(
    points: np.ndarray, i: int, lo: np.ndarray, hi: np.ndarray, limit: float
) -> float:
    """Squared distance from sample ``points[:, i]`` to the farthest corner of
    ``[lo, hi]``, summed in coordinate order, or a partial sum above ``limit`` once one
    is (the rest only adds)."""
    s = 0.0
    for k in range(lo.shape[0]):
        if s > limit:
            return s
        x = points[k, i]
        t = max(x - lo[k], hi[k] - x)
        s += t * t
    return s


@_njit
def _covering_upper(lo: np.ndarray, hi: np.ndarray, points: np.ndarray, key: int) -> float:
    """`_Covering.upper`: ``min_i max_{z in [lo, hi]} |z - z_i|`` (the distance from the
    best sample to its farthest corner of the box), rounded up by `ROUND_UP`; NaN if not
    finite. An upper bound on the covering radius of the box (every ``z`` of the box is
    within that distance of that sample), in O(T d) instead of `_covering`'s scan.

    The samples (sorted by their coordinate ``key``) are scanned from the box's centre
    outwards; a side stops once the sample's ``key`` term alone (``x - lo`` upwards,
    ``hi - x`` downwards: monotone along the scan, and at most the corner term) reaches
    the smallest sum found, as the rounded sum of nonnegative terms is never below one
    of them: the minimum is that of the full scan, bit for bit.
    """
    T = points.shape[1]
    size = 0.0
    for k in range(lo.shape[0]):
        size += abs(lo[k]) + abs(hi[k])
    if T == 0 or not math.isfinite(size):
        return math.nan
    a = _first_at_least(points, key, 0.5 * (lo[key] + hi[key]))
    best = np.inf
    for i in range(a, T):
        t = points[key, i] - lo[key]
        if not t * t < best:
            break
        s = _far_sq_below(points, i, lo, hi, best)
        if s < best:
            best = s
    for i in range(a - 1, -1, -1):
        t = hi[key] - points[key, i]
        if not t * t < best:
            break
        s = _far_sq_below(points, i, lo, hi, best)
        if s < best:
            best = s
    return math.sqrt(best) * ROUND_UP


@_njit
def _arc_box(a0: float, a1: float, G: np.ndarray, u0: int, u1: int) -> np.ndarray:
    """`_arc_box` of `_normalize_form`: the box hull (lo0, lo1, hi0, hi1) of the
    normalised 2-D zonotope ``<a, G[[u0, u1]]>``, step by step as the reference.

    The vertices of `zonotope_polygon` (`merge_parallel`: generators below 1e-14 of the
    largest dropped, flipped into angles [0, pi), stably sorted by angle, those within
    1e-12 rad summed), the test ``Zonotope(a, (V - a).T).contains(0)`` (2-D gauge over
    the edge normals, tol 1e-9), a vertex at 0, then the extremes of cos and sin over
    the vertices' angular range.
    """
    g = G.shape[1]
    out = np.empty(4)
    norms = np.empty(g)
    big = 0.0
    for x in range(g):
        norms[x] = math.sqrt(G[u0, x] * G[u0, x] + G[u1, x] * G[u1, x])
        big = max(big, norms[x])
    gx = np.empty(g)
    gy = np.empty(g)
    ang = np.empty(g)
    ng = 0
    for x in range(g):
        if norms[x] > 1e-14 * big:
            vx, vy = G[u0, x], G[u1, x]
            if vy < 0.0 or (vy == 0.0 and vx < 0.0):
                vx, vy = -vx, -vy
            gx[ng], gy[ng] = vx, vy
            ang[ng] = math.atan2(vy, vx)
            ng += 1
    order = np.argsort(ang[:ng], kind="mergesort")
    mx = np.zeros(max(ng, 1))
    my = np.zeros(max(ng, 1))
    q = 0
    for x in range(ng):
        t = order[x]
        if x > 0 and ang[t] - ang[order[x - 1]] > 1e-12:
            q += 1
        mx[q] += gx[t]
        my[q] += gy[t]
    if ng:
        q += 1
    # Vertices (counter-clockwise from c - sum g; 1 for a point, 2 for a segment).
    nv = 1 if q == 0 else (2 if q == 1 else 2 * q)
    Vx = np.empty(nv)
    Vy = np.empty(nv)
    if q == 0:
        Vx[0], Vy[0] = a0, a1
    elif q == 1:
        Vx[0], Vy[0] = a0 - mx[0], a1 - my[0]
        Vx[1], Vy[1] = a0 + mx[0], a1 + my[0]
    else:
        sx = 0.0
        sy = 0.0
        for x in range(q):
            sx += mx[x]
            sy += my[x]
        st_x, st_y = a0 - sx, a1 - sy
        cx = 0.0
        cy = 0.0
        for x in range(nv):
            Vx[x], Vy[x] = st_x + cx, st_y + cy
            sgn = 2.0 if x < q else -2.0
            cx += sgn * mx[x % q]
            cy += sgn * my[x % q]
    # Zonotope(a, (V - a).T).contains(0), the 2-D branch of `Zonotope.contains`.
    Hx = np.empty(nv)
    Hy = np.empty(nv)
    hbig = 0.0
    r0 = 0.0
    r1 = 0.0
    for x in range(nv):
        Hx[x], Hy[x] = Vx[x] - a0, Vy[x] - a1
        hbig = max(hbig, math.sqrt(Hx[x] * Hx[x] + Hy[x] * Hy[x]))
        r0 += abs(Hx[x])
        r1 += abs(Hy[x])
    size = max(abs(a0), abs(a1)) + max(r0, r1)
    tol = 1e-9
    inside = True
    nz = np.empty(nv, dtype=np.int64)
    n_nz = 0
    for x in range(nv):
        if math.sqrt(Hx[x] * Hx[x] + Hy[x] * Hy[x]) > 1e-14 * hbig:
            nz[n_nz] = x
            n_nz += 1
    for e in range(2 * n_nz if n_nz else 2):
        if n_nz == 0:
            nx, ny = (1.0, 0.0) if e == 0 else (0.0, 1.0)
        else:
            k = nz[e % n_nz]
            if e < n_nz:
                nx, ny = -Hy[k], Hx[k]
            else:
                nx, ny = Hx[k], Hy[k]
            nn = math.sqrt(nx * nx + ny * ny)
            nx, ny = nx / nn, ny / nn
        den = 0.0
        for x in range(nv):
            den += abs(nx * Hx[x] + ny * Hy[x])
        num = abs(-a0 * nx + -a1 * ny)
        if not num <= (1.0 + tol) * den + tol * size:
            inside = False
            break
    for x in range(nv):
        if Vx[x] == 0.0 and Vy[x] == 0.0:
            inside = True
    if inside:
        out[0], out[1], out[2], out[3] = -1.0, -1.0, 1.0, 1.0
        return out
    base = math.atan2(a1, a0)
    lo_rel = np.inf
    hi_rel = -np.inf
    for x in range(nv):
        diff = math.atan2(Vy[x], Vx[x]) - base
        rel = math.atan2(math.sin(diff), math.cos(diff))
        lo_rel = min(lo_rel, rel)
        hi_rel = max(hi_rel, rel)
    t1, t2 = base + lo_rel, base + hi_rel
    c1, c2, s1, s2 = math.cos(t1), math.cos(t2), math.sin(t1), math.sin(t2)
    out[0], out[2] = min(c1, c2), max(c1, c2)
    out[1], out[3] = min(s1, s2), max(s1, s2)
    k = math.ceil(t1 / (np.pi / 2))
    top = math.floor(t2 / (np.pi / 2))
    while k <= top:
        t = k * (np.pi / 2)
        out[0], out[2] = min(out[0], math.cos(t)), max(out[2], math.cos(t))
        out[1], out[3] = min(out[1], math.sin(t)), max(out[3], math.sin(t))
        k += 1
    return out


@_inline
def _abs_sum(v: np.ndarray, n: int) -> float:
    """``sum |v[:n]|`` in four running sums (the additions of one sum wait on each
    other: four at a time do not), ``(s0 + s1) + (s2 + s3)``."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    x = 0
    while x + 4 <= n:
        s0 += abs(v[x])
        s1 += abs(v[x + 1])
        s2 += abs(v[x + 2])
        s3 += abs(v[x + 3])
        x += 4
    while x < n:
        s0 += abs(v[x])
        x += 1
    return (s0 + s1) + (s2 + s3)


@_njit
def _sort_with(r: np.ndarray, w: np.ndarray, n: int, stack: np.ndarray) -> None:
    """Sort ``r[:n]`` ascending in place, moving ``w[:n]`` along (no allocation).

    Quicksort (median of three; a branch-free Lomuto partition: every key is swapped
    into place and the boundary moves by the comparison's 0 or 1, so the partition does
    not mispredict on random keys; about a third faster than a Hoare partition on the
    pair sums' ratios), the smaller side first so that ``stack`` (int64, >= 128) holds at
    most log2(n) ranges, and insertion sort below 9 keys. When no key is below the pivot,
    the keys equal to it are split off (runs of equal keys do not make it quadratic). Not
    stable: ties may end in any order.
    """
    sp = 2
    stack[0], stack[1] = 0, n
    while sp:
        sp -= 2
        a, b = stack[sp], stack[sp + 1]
        while b - a > 8:
            mid = (a + b - 1) >> 1
            x, y, z = r[a], r[mid], r[b - 1]
            if (x <= y) == (y <= z):
                piv = mid
            elif (y <= x) == (x <= z):
                piv = a
            else:
                piv = b - 1
            r[piv], r[b - 1] = r[b - 1], r[piv]
            w[piv], w[b - 1] = w[b - 1], w[piv]
            pv = r[b - 1]
            k = a
            for i in range(a, b - 1):  # [a, k) < pv <= [k, i)
                v, vw = r[i], w[i]
                r[i], w[i] = r[k], w[k]
                r[k], w[k] = v, vw
                k += v < pv
            r[k], r[b - 1] = r[b - 1], r[k]  # the pivot between the two sides
            w[k], w[b - 1] = w[b - 1], w[k]
            hi_a = k + 1
            if k == a:  # nothing below the pivot: the keys equal to it are done too
                for i in range(k + 1, b):
                    v, vw = r[i], w[i]
                    r[i], w[i] = r[hi_a], w[hi_a]
                    r[hi_a], w[hi_a] = v, vw
                    hi_a += v <= pv
            if k - a < b - hi_a:  # [a, k) and [hi_a, b): the larger one waits
                stack[sp], stack[sp + 1] = hi_a, b
                b = k
            else:
                stack[sp], stack[sp + 1] = a, k
                a = hi_a
            sp += 2
        for x in range(a + 1, b):
            v, vw = r[x], w[x]
            y = x - 1
            while y >= a and r[y] > v:
                r[y + 1], w[y + 1] = r[y], w[y]
                y -= 1
            r[y + 1], w[y + 1] = v, vw


@_reassoc
def _cross_sum(
    rp: np.ndarray, wp: np.ndarray, n_p: int, rq: np.ndarray, wq: np.ndarray, n_q: int
) -> float:
    """Return ``sum_{t < n_p} sum_{u < n_q} wp_t wq_u |rp_t - rq_u|`` (``wp``, ``wq``
    nonnegative) by the double sum, four ``t`` per pass over ``u``.

    Every term is nonnegative, so the rounded sum is within ``(n_p + n_q + 6)`` units of
    rounding (relative) of the exact one in any order of the additions: compiled with
    ``fastmath={"reassoc"}`` (`_reassoc`), the passes run several ``u`` at once. At the
    pair sums' sizes (``n_p n_q`` of a few thousand) this is about twice as fast as
    sorting both sides for `_cross_sorted`'s walk.
    """
    total = 0.0
    x = 0
    while x + 4 <= n_p:
        c0, c1, c2, c3 = rp[x], rp[x + 1], rp[x + 2], rp[x + 3]
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for u in range(n_q):
            r = rq[u]
            w = wq[u]
            s0 += w * abs(c0 - r)
            s1 += w * abs(c1 - r)
            s2 += w * abs(c2 - r)
            s3 += w * abs(c3 - r)
        total += (wp[x] * s0 + wp[x + 1] * s1) + (wp[x + 2] * s2 + wp[x + 3] * s3)
        x += 4
    while x < n_p:
        c0 = rp[x]
        s0 = 0.0
        for u in range(n_q):
            s0 += wq[u] * abs(c0 - rq[u])
        total += wp[x] * s0
        x += 1
    return total


@_njit
def _cross_sorted(
    rp: np.ndarray,
    wp: np.ndarray,
    n_p: int,
    rq: np.ndarray,
    wq: np.ndarray,
    n_q: int,
    w_q: float,
    s_q: float,
    stack: np.ndarray,
) -> float:
    """`_cross_sum` in O((n_p + n_q) log(n_p + n_q)): sorts ``rp`` and ``rq`` (their
    weights along; ``stack`` is `_sort_with`'s), then walks through both keeping the sums
    of ``wq`` and ``wq rq`` over ``rq < rp_t``, which give each ``t``'s sum over ``u``
    in O(1) (``w_q``, ``s_q``: the sums of ``wq`` and ``wq rq`` over all ``u``). Its
    rounding is within about ``4 (n_p + n_q + 2)`` units of ``sum wp (rp + max rq)
    sum wq``."""
    _sort_with(rp, wp, n_p, stack)
    _sort_with(rq, wq, n_q, stack)
    cross = 0.0
    k = 0  # rq[:k] < rp[x]; rp rises with x, so k only rises
    w_k = 0.0
    s_k = 0.0
    for x in range(n_p):
        c = rp[x]
        while k < n_q and rq[k] < c:
            w_k += wq[k]
            s_k += wq[k] * rq[k]
            k += 1
        below = c * w_k - s_k
        above = (s_q - s_k) - c * (w_q - w_k)
        cross += wp[x] * (max(below, 0.0) + max(above, 0.0))
    return cross


#: Above this many (t, u) pairs of opposite signs, `_pair_abs_sum` sorts
#: (`_cross_sorted`) instead of summing them all (`_cross_sum`): about where the two
#: cost the same (ns of about 500).
CROSS_DIRECT = 60_000


@_njit
def _pair_abs_sum(
    a: np.ndarray,
    b: np.ndarray,
    support: np.ndarray,
    ns: int,
    work: np.ndarray,
    stack: np.ndarray,
) -> float:
    """Return ``sum_{t, u} |a_t b_u + a_u b_t|`` over ``t, u`` in ``support[:ns]``;
    ``work`` is (4, >= ns), ``stack`` (int64, >= 128) that of `_sort_with`.

    Pairs with ``b_t = b_u = 0`` add nothing, pairs with exactly one of them 0 add
    ``|a_t b_u|`` (twice, one per order), and the others add ``|b_t| |b_u| |r_t + r_u|``
    with ``r = a / b``. Split by sign (``p = r >= 0``, ``q = -r > 0``), pairs of one sign
    add ``w_t w_u (p_t + p_u)``: twice the sum of ``w = |b|`` times that of ``w p`` (and
    so for q), in O(ns); pairs of opposite signs add ``w_t w_u |p_t - q_u|``: their
    double sum (`_cross_sum`, vectorised: a few thousand pairs at the usual sizes), or,
    past `CROSS_DIRECT` pairs, the O(ns log ns) walk through both sides sorted
    (`_cross_sorted`). Those sums round by at most about ``4 (ns + 4)`` ulps of ``sum |a|
    sum |b|``; the result adds ``4 (ns + 3)`` of them in units of 2.3e-16 (twice the unit
    of rounding), so that it does not fall below the exact double sum.
    """
    rp, wp, rq, wq = work[0], work[1], work[2], work[3]
    zero_a = 0.0  # sum |a_t| where b_t = 0
    sa = 0.0
    sb = 0.0
    n_p = 0
    n_q = 0
    for x in range(ns):
        t = support[x]
        sa += abs(a[t])
        if b[t] == 0.0:
            zero_a += abs(a[t])
        else:
            r = a[t] / b[t]
            w = abs(b[t])
            sb += w
            neg = r < 0.0  # written to both sides, kept on one (no branch)
            rp[n_p], wp[n_p] = r, w
            rq[n_q], wq[n_q] = -r, w
            n_q += neg
            n_p += 1 - neg
    total = 2.0 * zero_a * sb
    if n_p + n_q:
        w_p = 0.0
        s_p = 0.0
        for x in range(n_p):
            w_p += wp[x]
            s_p += wp[x] * rp[x]
        w_q = 0.0
        s_q = 0.0
        for x in range(n_q):
            w_q += wq[x]
            s_q += wq[x] * rq[x]
        total += 2.0 * (w_p * s_p) + 2.0 * (w_q * s_q)
        if n_p * n_q <= CROSS_DIRECT:
            cross = _cross_sum(rp, wp, n_p, rq, wq, n_q)
        else:
            cross = _cross_sorted(rp, wp, n_p, rq, wq, n_q, w_q, s_q, stack)
        total += 2.0 * cross
    return total + 4.0 * (ns + 3) * 2.3e-16 * sa * sb


@_njit
def _enclose(
    z0: np.ndarray,
    Gz: np.ndarray,
    s_z: np.ndarray,
    deg: np.ndarray,
    fac: np.ndarray,
    multi: np.ndarray,
    share: np.ndarray,
    prefix: np.ndarray,
    phi0: np.ndarray,
    Gphi: np.ndarray,
    rem: np.ndarray,
    support: np.ndarray,
    work: np.ndarray,
    pair_rows: np.ndarray,
    pair_sums: np.ndarray,
    s_pair: np.ndarray,
    stack: np.ndarray,
) -> None:
    """`_FeaturePlan.enclose`: write the centre ``phi0`` (p,), generators ``Gphi`` (p, q)
    and remainders ``rem`` of ``multi``; ``support`` (int64, >= q), ``work`` (5, >= q +
    1), ``pair_rows`` (>= len(multi), 2), ``pair_sums`` and ``s_pair`` (>= len(multi))
    and ``stack`` (int64, >= 128, `_sort_with`'s) are work space.

    The reference sums ``|a_t b_u + a_u b_t|`` over all pairs of symbols; here
    `_pair_abs_sum` splits it by the signs of the ratios a / b, a square's is ``2 (sum
    |a|)^2``, and the sum of the first two factors is computed once per pair of rows: each
    within rounding of the reference's and not below it. The running product of a feature is
    built in its row of ``Gphi``. ``share[mm, pos]`` (`_Kernel`) is 0 where the factors so
    far and factor ``pos`` cannot share a symbol (the reference's ``check``: then ``a_t b_t
    = 0`` for every t without looking); ``prefix[mm]`` is an earlier product of two factors
    equal to the first two of ``multi[mm]`` (or -1): its row, centre, remainder and ``sum
    |row|`` (``s_pair``) are the state after factor 1, the same numbers the steps would
    compute.
    """
    p, q = deg.shape[0], Gz.shape[1]
    n_pairs = 0
    for k in range(p):
        if deg[k] == 1:
            i = fac[k, 0]
            phi0[k] = z0[i]
            for t in range(q):
                Gphi[k, t] = Gz[i, t]
        elif deg[k] == 0:
            phi0[k] = 1.0
            for t in range(q):
                Gphi[k, t] = 0.0
    for mm in range(multi.shape[0]):
        k = multi[mm]
        A = Gphi[k]
        first = 1
        pre = prefix[mm]
        is_prefix = False  # whether a later product starts from this one's first two
        for x in range(mm + 1, multi.shape[0]):
            if prefix[x] == mm:
                is_prefix = True
        if pre >= 0:  # the state after the second factor: that of an earlier product
            kp = multi[pre]
            for t in range(q):
                A[t] = Gphi[kp, t]
            a0, ra, s_A = phi0[kp], rem[pre], s_pair[pre]
            first = 2
        else:
            i = fac[k, 0]
            a0 = z0[i]
            for t in range(q):
                A[t] = Gz[i, t]
            s_A = s_z[i]
            ra = 0.0
        for pos in range(first, deg[k]):
            i = fac[k, pos]
            B = Gz[i]
            b0 = z0[i]
            s_B = s_z[i]
            shared = False
            if share[mm, pos]:
                for t in range(q):
                    if A[t] != 0.0 and B[t] != 0.0:
                        shared = True
                        break
            if not shared:  # a_t b_t = 0 for every symbol t
                rad = s_A * s_B
                new_a0 = a0 * b0
            else:
                s_diag = 0.0
                sum_diag = 0.0
                ns = 0
                for t in range(q):
                    dg = A[t] * B[t]
                    s_diag += abs(dg)
                    sum_diag += dg
                    if A[t] != 0.0 or B[t] != 0.0:
                        support[ns] = t
                        ns += 1
                # sum_{t, u} |a_t b_u + a_u b_t|: zero unless both t and u are in the
                # support of a or b. At the second factor it depends on the two rows
                # only: a square's is 2 (sum |a|)^2, and a pair met before is reused.
                sym = -1.0
                if pos == 1:
                    f0 = fac[k, 0]
                    for x in range(n_pairs):
                        if (pair_rows[x, 0] == f0 and pair_rows[x, 1] == i) or (
                            pair_rows[x, 0] == i and pair_rows[x, 1] == f0
                        ):
                            sym = pair_sums[x]
                            break
                    if sym < 0.0:
                        if f0 == i:
                            sym = 2.0 * s_A * s_A + 4.0 * (ns + 3) * 2.3e-16 * s_A * s_A
                        else:
                            sym = _pair_abs_sum(A, B, support, ns, work, stack)
                        pair_rows[n_pairs, 0], pair_rows[n_pairs, 1] = f0, i
                        pair_sums[n_pairs] = sym
                        n_pairs += 1
                else:
                    sym = _pair_abs_sum(A, B, support, ns, work, stack)
                off = 0.5 * sym - s_diag
                rad = 0.5 * s_diag + max(off, 0.0)
                new_a0 = a0 * b0 + 0.5 * sum_diag
            if pos >= 2:
                rad = rad + ra * (abs(b0) + s_B)
            if pos + 1 < deg[k] or (pos == 1 and is_prefix):  # sum |A| read later
                for t in range(q):
                    A[t] = a0 * B[t] + b0 * A[t]
                s_A = _abs_sum(A, q)
            else:
                for t in range(q):
                    A[t] = a0 * B[t] + b0 * A[t]
            a0 = new_a0
            ra = rad
            if pos == 1 and is_prefix:
                s_pair[mm] = s_A
        phi0[k] = a0
        rem[mm] = ra


@_inline
def _before(score: np.ndarray, x: int, y: int) -> bool:
    """Whether column ``x`` comes before column ``y`` by (score, column)."""
    return score[x] < score[y] or (score[x] == score[y] and x < y)


@_njit
def _select(score: np.ndarray, ids: np.ndarray, p: int, k: int) -> int:
    """Return the column of the ``k``-th smallest (1 <= k <= p) of ``score[:p]`` by
    (score, column): a total order, so the answer is unique. Quickselect (median of
    three, Hoare partition) on the columns ``ids`` (int64, >= p: work space), expected
    O(p); the scores must not be NaN."""
    for x in range(p):
        ids[x] = x
    a, b = 0, p - 1
    t = k - 1
    while a < b:
        x, y, z = ids[a], ids[(a + b) >> 1], ids[b]
        if _before(score, y, x):
            x, y = y, x
        if _before(score, z, y):
            y = z
            if _before(score, y, x):
                y = x
        i, j = a, b
        while i <= j:
            while _before(score, ids[i], y):
                i += 1
            while _before(score, y, ids[j]):
                j -= 1
            if i <= j:
                ids[i], ids[j] = ids[j], ids[i]
                i += 1
                j -= 1
        if t <= j:
            b = j
        elif t >= i:
            a = i
        else:  # between the two sides: the pivot itself
            return ids[t]
    return ids[t]


@_inline
def _swept(v: float) -> float:
    """``v``, or 0 if ``|v|`` is below `TINY` (`_sweep_tiny` moves it into a box)."""
    return v if abs(v) >= TINY else 0.0


@_njit
def _finish(
    Gn: np.ndarray,
    ncols: int,
    max_gens: int,
    n_keep: int,
    out: np.ndarray,
    fw: np.ndarray,
    iw: np.ndarray,
) -> int:
    """`_Engine._finish` (girard) of ``Gn[:, :ncols]``; returns g (-1 if not finite).

    Writes ``G_+`` (n, g) into ``out[: n g]`` (C order) and its box radii (the row sums
    of ``|G_+|`` before the reduction, as the reference) into ``out[n max_gens :]``.
    ``fw`` (>= ncols + 3 n) and ``iw`` (int64, >= 2 (ncols + n)) are work space.

    Two passes over ``Gn``: the first finds the columns that `_sweep_tiny` keeps (an
    entry >= `TINY`), the swept entries' row sums, the row sums of ``|G_+|`` and
    Girard's scores (each sum in the reference's order); the second writes ``G_+`` (its
    columns then the swept boxes), or, past ``max_gens``, the generators Girard keeps (in
    their column order: `girard_kept`) and the box of the others, found by `_select`.
    """
    n = Gn.shape[0]
    rad, r = fw[:n], fw[n : 2 * n]
    score = fw[2 * n : 3 * n + ncols]
    col_of, box_row = iw[:ncols], iw[ncols : ncols + n]
    radii = out[n * max_gens : n * max_gens + n]
    for i in range(n):
        rad[i] = 0.0
        radii[i] = 0.0
    nk = 0
    for j in range(ncols):  # (adding an exact 0 leaves a sum as it is: no branches)
        s = 0.0
        big = 0.0
        for i in range(n):
            a = abs(Gn[i, j])
            swept = a if a >= TINY else 0.0
            rad[i] += a - swept
            radii[i] += swept  # (a column of swept entries only adds zeros)
            s += swept
            big = max(big, swept)
        if big > 0.0:  # an entry >= TINY: the column is kept
            col_of[nk] = j
            score[nk] = s - big
            nk += 1
    nbox = 0
    for i in range(n):
        if not math.isfinite(rad[i]):
            return -1
        if rad[i] > 0.0:
            box = max(rad[i], TINY)
            rad[i] = box
            radii[i] += box
            box_row[nbox] = i
            score[nk + nbox] = box - box
            nbox += 1
    for i in range(n):
        if not math.isfinite(radii[i]):
            return -1
    p = nk + nbox
    if p <= max_gens:
        for i in range(n):
            for x in range(nk):
                out[i * p + x] = _swept(Gn[i, col_of[x]])
            for b in range(nbox):
                out[i * p + nk + b] = rad[i] if box_row[b] == i else 0.0
        return p
    # `girard_kept`: the n_keep largest scores kept in their column order, the other
    # ``cut`` (the smallest by (score, column)) boxed: a selection, not a sort.
    cut = p - n_keep
    last, s_last = p, np.inf  # (n_keep <= 0: every column boxed)
    if n_keep > 0:
        last = _select(score, iw[ncols + n : ncols + n + p], p, cut)  # the last boxed
        s_last = score[last]
    for i in range(n):
        r[i] = 0.0
    for x in range(p):
        if score[x] < s_last or (score[x] == s_last and x <= last):
            if x < nk:
                j = col_of[x]
                for i in range(n):
                    r[i] += abs(_swept(Gn[i, j]))
            else:
                i = box_row[x - nk]
                r[i] += rad[i]
    nb = 0
    for i in range(n):
        if r[i] > 0.0:
            nb += 1
    g = n_keep + nb
    c = 0
    for x in range(p):
        if not (score[x] < s_last or (score[x] == s_last and x <= last)):
            if x < nk:
                j = col_of[x]
                for i in range(n):
                    out[i * g + c] = _swept(Gn[i, j])
            else:
                ib = box_row[x - nk]
                for i in range(n):
                    out[i * g + c] = rad[i] if i == ib else 0.0
            c += 1
    for i in range(n):
        if r[i] > 0.0:
            for row in range(n):
                out[row * g + c] = 0.0
            out[i * g + c] = r[i]
            c += 1
    return g


@_njit
def jacobians(
    Z: np.ndarray,
    norms: np.ndarray,
    N: int,
    ints: np.ndarray,
    unit_local: np.ndarray,
    keep: np.ndarray,
    rest_idx: np.ndarray,
    M: np.ndarray,
    grad_k: np.ndarray,
    grad_l: np.ndarray,
    grad_others: np.ndarray,
    J: np.ndarray,
) -> None:
    """`_Engine.jacobians` and the chain rule of `LiftedReach.reach` of the first N
    steps (``Z[:N]``, ``norms[:N]``: rows past them are not read), written into J.

    ``J[j + 1, h] = A_j J[j, h]`` (h < j), each entry summed over the state in order from
    0.0 (the same sums for every m; with m = 2 both input columns in one pass: measured
    about a quarter off the chain rule at 50 steps), ``J[j + 1, j] = B_j``."""
    n, nr, d, m, nu = ints[0], ints[1], ints[2], ints[3], ints[5]
    nt, width = grad_others.shape[0], grad_others.shape[1]
    D = np.empty((n, d))
    A = np.empty((n, n))
    for j in range(N):
        D[:] = 0.0
        for t in range(nt):
            term = 1.0
            for x in range(width):
                term *= Z[j, grad_others[t, x]]
            k, col = grad_k[t], grad_l[t]
            for a in range(n):
                D[a, col] += M[a, k] * term
        if nu:
            l0, l1 = unit_local[0], unit_local[1]
            h0, h1 = Z[j, l0], Z[j, l1]
            r = norms[j]
            b00, b01 = (1.0 - h0 * h0) / r, (0.0 - h0 * h1) / r
            b10, b11 = (0.0 - h1 * h0) / r, (1.0 - h1 * h1) / r
            for a in range(n):
                x0, x1 = D[a, l0], D[a, l1]
                D[a, l0] = x0 * b00 + x1 * b10
                D[a, l1] = x0 * b01 + x1 * b11
        A[:] = 0.0
        for a in range(n):
            A[a, a] = keep[a]
        for k in range(nr):
            for a in range(n):
                A[a, rest_idx[k]] += D[a, k]
        X, Y = J[j], J[j + 1]
        if m == 2:  # two inputs (a robot's speed and turn rate): both columns in one pass
            for h in range(j):
                for a in range(n):
                    s0 = 0.0
                    s1 = 0.0
                    for e in range(n):
                        aa = A[a, e]
                        s0 += aa * X[h, e, 0]
                        s1 += aa * X[h, e, 1]
                    Y[h, a, 0] = s0
                    Y[h, a, 1] = s1
        else:
            for h in range(j):
                for a in range(n):
                    for b in range(m):
                        s = 0.0
                        for e in range(n):
                            s += A[a, e] * X[h, e, b]
                        Y[h, a, b] = s
        for a in range(n):
            for b in range(m):
                J[j + 1, j, a, b] = D[a, nr + b]


@_njit
def coverage(
    C: np.ndarray,
    radii: np.ndarray,
    P: np.ndarray,
    rest_idx: np.ndarray,
    hw: np.ndarray,
    reg_lo: np.ndarray,
    reg_hi: np.ndarray,
    gap: np.ndarray,
    excess: np.ndarray,
    inputs: np.ndarray,
) -> None:
    """`zonoreach.datadriven.reach.tube_coverage`'s ``excess`` and ``input_excess``.

    For a tube of N >= 1 steps (C, radii (N + 1, n), P (N, m)) without ``unit_dims``;
    written into ``excess`` (d,) and ``inputs`` (m,). The same min / max arithmetic.
    """
    N, m = P.shape[0], P.shape[1]
    nr = rest_idx.shape[0]
    for k in range(nr):
        i = rest_idx[k]
        lo = C[0, i] - radii[0, i]
        hi = C[0, i] + radii[0, i]
        for j in range(1, N):
            lo = min(lo, C[j, i] - radii[j, i])
            hi = max(hi, C[j, i] + radii[j, i])
        excess[k] = max(max(reg_lo[k] - lo, hi - reg_hi[k]), 0.0)
    for b in range(m):
        pmin = P[0, b]
        pmax = P[0, b]
        for j in range(1, N):
            pmin = min(pmin, P[j, b])
            pmax = max(pmax, P[j, b])
        k = nr + b
        excess[k] = max(max(reg_lo[k] - (pmin - hw[b]), (pmax + hw[b]) - reg_hi[k]), 0.0)
        u_lo, u_hi = reg_lo[k] - gap[b], reg_hi[k] + gap[b]
        inputs[b] = max(max(u_lo - pmin, pmax - u_hi), 0.0)


@_njit
def _residual_hull(
    points: np.ndarray,
    res_lo: np.ndarray,
    res_hi: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    rho: float,
    res_margin: np.ndarray,
    mid: np.ndarray,
    half: np.ndarray,
    fw: np.ndarray,
    key: int,
    sq: np.ndarray,
) -> None:
    """Write midpoint and half-widths of the step's residual box (``fw``: 2 n of work,
    ``sq``: T, for the window's squared distances, `_window_box_sq`).

    `zonoreach.datadriven.lifted.local_residual_hull` then `_residual_box` with
    ``res_margin = (local margin, global lo, global hi)`` (3, n). The same test per
    sample (squared distance to the box summed in the same order, at most ``rho^2
    RESIDUAL_SLACK``); samples are sorted by their coordinate ``key``, so only those whose
    ``key`` coordinate is within ``sqrt(limit)`` (enlarged) of the box are tested (the
    others fail the test on their first term alone).
    """
    n, T = res_lo.shape
    limit = rho * rho * RESIDUAL_SLACK
    reach = math.sqrt(limit) * (1.0 + 1e-9)
    start = np.searchsorted(points[key], lo[key] - reach)
    stop = np.searchsorted(points[key], hi[key] + reach, side="right")
    b_lo, b_hi = fw[:n], fw[n : 2 * n]
    for i in range(n):
        b_lo[i] = np.inf
        b_hi[i] = -np.inf
    found = False
    stop = max(stop, start)
    _window_box_sq(points, lo, hi, start, stop, sq)
    for t in range(start, stop):
        s = sq[t - start]
        if s <= limit:
            found = True
            for i in range(n):
                if res_lo[i, t] < b_lo[i]:
                    b_lo[i] = res_lo[i, t]
                if res_hi[i, t] > b_hi[i]:
                    b_hi[i] = res_hi[i, t]
    if not found:  # no sample that near: the hull over all samples
        for t in range(T):
            for i in range(n):
                if res_lo[i, t] < b_lo[i]:
                    b_lo[i] = res_lo[i, t]
                if res_hi[i, t] > b_hi[i]:
                    b_hi[i] = res_hi[i, t]
    for i in range(n):
        a_lo = b_lo[i] - res_margin[0, i]
        a_hi = b_hi[i] + res_margin[0, i]
        r_lo = max(a_lo, res_margin[1, i])
        r_hi = min(a_hi, res_margin[2, i])
        if r_lo > r_hi:  # the bounds do not meet: their hull
            r_lo = min(a_lo, res_margin[1, i])
            r_hi = max(a_hi, res_margin[2, i])
        mid[i] = 0.5 * (r_lo + r_hi)
        half[i] = 0.5 * (r_hi - r_lo)


@_njit
def _copy_columns(
    Gn: np.ndarray, col: int, WZ: np.ndarray, wz_count: np.ndarray, least: int
) -> int:
    """Copy the columns t of WZ with ``wz_count[t] >= least`` nonzero entries into
    ``Gn[:, col:]``; return the next free column."""
    for t in range(WZ.shape[1]):
        if wz_count[t] >= least:
            for i in range(Gn.shape[0]):
                Gn[i, col] = WZ[i, t]
            col += 1
    return col


@_njit
def _vec(buf: np.ndarray, ints: np.ndarray, k: int) -> np.ndarray:
    """The 1-D array ``k`` of the packed ``buf`` (see `pack`): a view."""
    o = ints[HEAD + 3 * k]
    return buf[o : o + ints[HEAD + 3 * k + 1]]


@_njit
def _mat(buf: np.ndarray, ints: np.ndarray, k: int) -> np.ndarray:
    """The 2-D array ``k`` of the packed ``buf`` (see `pack`): a C-contiguous view."""
    o, rows, cols = ints[HEAD + 3 * k], ints[HEAD + 3 * k + 1], ints[HEAD + 3 * k + 2]
    return buf[o : o + rows * cols].reshape(rows, cols)


@_njit
def reach_steps(
    j0: int,
    P: np.ndarray,
    c_in: np.ndarray,
    G_in: np.ndarray,
    ints: np.ndarray,
    fconst: np.ndarray,
    iconst: np.ndarray,
    C: np.ndarray,
    radii: np.ndarray,
    gflat: np.ndarray,
    gcount: np.ndarray,
    Z: np.ndarray,
    norms: np.ndarray,
    cover: np.ndarray,
    J: np.ndarray,
    cov_out: np.ndarray,
) -> int:
    """Run the steps ``j0 ..`` of the recursion from ``<c_in, G_in>`` (the set of step j0).

    The model's step-independent data are packed by `pack`: ``ints`` = (n, nr, d, m, mu,
    nu, max_gens, n_keep, local_delta, max_cells, has_hedge, local_residual, key) then the
    layout of the arrays `FLOATS` in ``fconst`` and `INTS` in ``iconst``; ``floats`` =
    (delta, hedge_unit, tolerance). With ``local_residual``, ``res_lo``, ``res_hi`` (n, T)
    are the samples' residual bounds (in the order of ``points``) and ``res_margin`` (3,
    n) the local held-out margin and the global bound (lo, hi): each step adds the
    midpoint and the half-widths of `_residual_hull`.

    Once the tube is known to be uncovered (a nominal input outside the data's range, or
    an earlier step, ``cover[:j]`` included, whose covering radius exceeds
    ``tolerance``: `zonoreach.datadriven.lifted._Engine.uncovered_before`), a step takes the
    upper bound `_covering_upper` instead of `_covering`'s scan, for its Lipschitz term
    and its ``cover[j]``: a covered tube is computed exactly as before.

    From ``j0 = 0`` the plan P (N, m) is first checked to be finite (else `BAD_PLAN`,
    nothing written), then ``C[0]``, ``radii[0]`` and ``gcount[0] = 0`` are written;
    every call writes the padding column ``Z[:, d] = 1``. Step j writes ``C[j+1]``,
    ``radii[j+1]``, ``gcount[j+1]`` (its generators: ``gflat[j, : n * gcount[j+1]]`` in
    C order, shape (n, g)), ``Z[j, :d]``, ``norms[j]`` and ``cover[j]``. Returns the
    index of the first step the kernel leaves to the reference (nothing of it written),
    or `DONE` after the last step, having then written the Jacobians of all steps into
    J (`jacobians`; J must hold zeros where no Jacobian is written) and, for N >= 1, the
    coverage's ``excess`` (d,) and ``input_excess`` (m,) into ``cov_out`` (`coverage`).
    """
    n, nr, d, m, mu, nu = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5]
    max_gens, n_keep, local_delta, max_cells, has_hedge = (
        ints[6],
        ints[7],
        ints[8],
        ints[9],
        ints[10],
    )
    local_res = ints[11]
    key = ints[12]  # the samples are sorted by this coordinate
    floats = _vec(fconst, ints, F_FLOATS)
    delta, hedge_unit, tolerance = floats[0], floats[1], floats[2]
    Gu, keep, M = _mat(fconst, ints, F_GU), _vec(fconst, ints, F_KEEP), _mat(fconst, ints, F_M)
    offset, WZ = _vec(fconst, ints, F_OFFSET), _mat(fconst, ints, F_WZ)
    box_base, eps_factor = _vec(fconst, ints, F_BOX_BASE), _vec(fconst, ints, F_EPS_FACTOR)
    hedge_rest = _vec(fconst, ints, F_HEDGE_REST)
    points = _mat(fconst, ints, F_POINTS)
    res_lo, res_hi = _mat(fconst, ints, F_RES_LO), _mat(fconst, ints, F_RES_HI)
    res_margin = _mat(fconst, ints, F_RES_MARGIN)
    scale = _vec(fconst, ints, F_SCALE)
    io = N_FLOATS
    rest_idx, plain_local = (
        _vec(iconst, ints, io + I_REST_IDX),
        _vec(iconst, ints, io + I_PLAIN_LOCAL),
    )
    plain_state = _vec(iconst, ints, io + I_PLAIN_STATE)
    unit_local, unit_state = (
        _vec(iconst, ints, io + I_UNIT_LOCAL),
        _vec(iconst, ints, io + I_UNIT_STATE),
    )
    deg, fac = _vec(iconst, ints, io + I_DEG), _mat(iconst, ints, io + I_FAC)
    multi, wz_count = _vec(iconst, ints, io + I_MULTI), _vec(iconst, ints, io + I_WZ_COUNT)
    share, prefix = _mat(iconst, ints, io + I_SHARE), _vec(iconst, ints, io + I_PREFIX)
    N = P.shape[0]
    p = deg.shape[0]
    n_multi = multi.shape[0]
    w = WZ.shape[1]
    T = points.shape[1]
    if j0 == 0:
        for j in range(N):
            for i in range(m):
                if not math.isfinite(P[j, i]):
                    return BAD_PLAN
    hw, gap = _vec(fconst, ints, F_HW), _vec(fconst, ints, F_GAP)
    reg_lo, reg_hi = _vec(fconst, ints, F_REG_LO), _vec(fconst, ints, F_REG_HI)
    # Whether the tube is known to be uncovered (`uncovered_before`): then the steps take
    # the cheap upper bound of the covering radius (`_covering_upper`).
    gone = False
    if N:
        for b in range(m):  # a nominal input outside the data's range (`coverage`)
            pmin = P[0, b]
            pmax = P[0, b]
            for j in range(1, N):
                pmin = min(pmin, P[j, b])
                pmax = max(pmax, P[j, b])
            u_lo, u_hi = reg_lo[nr + b] - gap[b], reg_hi[nr + b] + gap[b]
            if max(max(u_lo - pmin, pmax - u_hi), 0.0) > 0.0:
                gone = True
    for j in range(j0):  # a step before j0 beyond the tolerance
        if not cover[j] <= tolerance:
            gone = True
    n_single = 0
    for t in range(w):
        if wz_count[t] == 1:
            n_single += 1
    c = c_in.copy()
    G = G_in
    if j0 == 0:
        for i in range(n):
            s = 0.0
            for x in range(G.shape[1]):
                s += abs(G[i, x])
            C[0, i] = c[i]
            radii[0, i] = s
        gcount[0] = 0
    for j in range(N):  # (rows the reference wrote have their [:d] only)
        Z[j, d] = 1.0
    # Work space of all steps (a step has at most max(g_0, max_gens) state generators).
    q_max = max(G_in.shape[1], max_gens) + mu + nu
    cols_max = q_max + n_multi + w + n + 1
    z0 = np.empty(d)
    s_z = np.empty(d)
    lo = np.empty(d)
    hi = np.empty(d)
    eps = np.empty(n)
    cn = np.empty(n)
    mid = np.zeros(n)
    zl = np.zeros(n)
    Gz_buf = np.empty(d * q_max)
    Gn_buf = np.empty(n * cols_max)
    phi0 = np.empty(p)
    Gphi_buf = np.empty(p * q_max)
    rem = np.empty(n_multi)
    pair_work = np.empty((5, q_max + 1))
    pair_rows = np.empty((n_multi, 2), dtype=np.int64)
    pair_sums = np.empty(n_multi)
    s_pair = np.empty(n_multi)
    sort_stack = np.empty(128, dtype=np.int64)
    f_work = np.empty(max(q_max, 5 * d, 2 * n + (n + 1) * (cols_max + n)))
    cand = np.empty(T, dtype=np.int64)  # the covering's screened samples
    cand_sq = np.empty(T)
    hint = np.full(1, -1, dtype=np.int64)
    i_work = np.empty(max(q_max, 2 * d, 2 * (cols_max + n)), dtype=np.int64)
    for j in range(j0, N):
        g = G.shape[1]
        q = g + mu + nu
        Gz = Gz_buf[: d * q].reshape(d, q)
        Gz[:] = 0.0
        for t in range(plain_local.shape[0]):
            for x in range(g):
                Gz[plain_local[t], x] = G[plain_state[t], x]
        for i in range(m):
            for t in range(mu):
                Gz[nr + i, g + t] = Gu[i, t]
        for k in range(nr):
            z0[k] = c[rest_idx[k]]
        for i in range(m):
            z0[nr + i] = P[j, i]
        rho_c = 1.0
        dev = 0.0
        hn0 = 0.0
        hn1 = 0.0
        if nu:
            u0, u1 = unit_state[0], unit_state[1]
            l0, l1 = unit_local[0], unit_local[1]
            a0, a1 = c[u0], c[u1]
            rho_c = math.sqrt(a0 * a0 + a1 * a1)
            if not rho_c > 0.0:
                return j
            n0, n1 = a0 / rho_c, a1 / rho_c
            hn0, hn1 = n0, n1
            if has_hedge:  # `_norm_deviation`
                rho = math.hypot(a0, a1)
                m0, m1 = a0 / rho, a1 / rho
                Hd = 0.0
                Td = 0.0
                for x in range(g):
                    Hd += abs(m0 * G[u0, x] + m1 * G[u1, x])
                    Td += abs(-m1 * G[u0, x] + m0 * G[u1, x])
                dev = max(abs(rho - Hd - 1.0), abs(math.hypot(rho + Hd, Td) - 1.0))
            # `_Engine._heading`: the linear form of the normalisation, or the arc's box.
            H = 0.0
            T = 0.0
            for x in range(g):
                ga, gb = G[u0, x], G[u1, x]
                tang = -n1 * ga + n0 * gb
                if abs(tang) <= 1e-12 * (abs(ga) + abs(gb)):
                    tang = 0.0  # `_drop_rounding`
                H += abs(n0 * ga + n1 * gb)
                T += abs(tang)
                Gz[l0, x] = tang  # scaled below
            linear = H < 0.5 * rho_c
            ok = False
            width = 0.0
            e_t = 0.0
            e_n = 0.0
            if linear:
                phi_max = math.atan2(T, rho_c - H)
                r_lo, r_hi = rho_c - H, math.hypot(rho_c + H, T)
                e_t = T * max(1.0 / r_lo - 1.0 / rho_c, 1.0 / rho_c - 1.0 / r_hi)
                e_n = 1.0 - math.cos(phi_max)
                lin0, lin1 = abs(n1) * T / rho_c, abs(n0) * T / rho_c
                rem0 = abs(n0 * e_n) + abs(n1 * e_t)
                rem1 = abs(n1 * e_n) + abs(n0 * e_t)
                width = (lin0 + rem0) + (lin1 + rem1)
                ok = width <= ARC_SLACK * (max(lin0 - rem0, 0.0) + max(lin1 - rem1, 0.0))
            if not ok:
                arc = _arc_box(a0, a1, G, u0, u1)
                arc_w = (arc[2] - arc[0]) + (arc[3] - arc[1])
                ok = linear and width <= ARC_SLACK * 0.5 * arc_w
            if ok:
                z0[l0], z0[l1] = n0, n1
                f0, f1 = -n1 / rho_c, n0 / rho_c
                for x in range(g):
                    tang = Gz[l0, x]
                    Gz[l0, x] = f0 * tang
                    Gz[l1, x] = f1 * tang
                Gz[l0, g + mu], Gz[l0, g + mu + 1] = n0 * e_n, -n1 * e_t
                Gz[l1, g + mu], Gz[l1, g + mu + 1] = n1 * e_n, n0 * e_t
            else:  # the arc's box: no correlation with the state's symbols
                z0[l0], z0[l1] = 0.5 * (arc[0] + arc[2]), 0.5 * (arc[1] + arc[3])
                for x in range(g):
                    Gz[l0, x] = 0.0
                    Gz[l1, x] = 0.0
                Gz[l0, g + mu], Gz[l0, g + mu + 1] = 0.5 * (arc[2] - arc[0]), 0.0
                Gz[l1, g + mu], Gz[l1, g + mu + 1] = 0.0, 0.5 * (arc[3] - arc[1])
        finite = True
        for k in range(d):
            s = _abs_sum(Gz[k], q)
            s_z[k] = s
            lo[k] = z0[k] - s
            hi[k] = z0[k] + s
            if not (math.isfinite(lo[k]) and math.isfinite(hi[k])):
                finite = False
        if not finite:
            return j
        for k in range(d):  # the box in the metric's coordinates, Lambda z
            lo[k] *= scale[k]
            hi[k] *= scale[k]
        Gphi = Gphi_buf[: p * q].reshape(p, q)
        _enclose(
            z0,
            Gz,
            s_z,
            deg,
            fac,
            multi,
            share,
            prefix,
            phi0,
            Gphi,
            rem,
            i_work,
            pair_work,
            pair_rows,
            pair_sums,
            s_pair,
            sort_stack,
        )
        if gone:
            cov = _covering_upper(lo, hi, points, key)
        else:
            cov = _covering(lo, hi, max_cells, points, f_work, i_work, key, cand, cand_sq, hint)
        if not math.isfinite(cov):
            return j
        rho_l = cov if local_delta else delta
        if local_res:
            _residual_hull(
                points, res_lo, res_hi, lo, hi, rho_l, res_margin, mid, zl, f_work, key, cand_sq
            )
        # eps and the merged boxes (`merge_axis_aligned` of [W, Z_L, diag(eps)]; with
        # local residual bounds Z_L is in eps, as `_Engine.step` passes it in ``extra``).
        n_axis = n_single
        for i in range(n):
            if has_hedge or local_res:
                extra = 0.0
                if has_hedge:
                    extra = hedge_rest[i] * dev
                    if local_res:
                        extra = extra + zl[i]
                else:
                    extra = zl[i]
                eps[i] = eps_factor[i] * rho_l + extra
            else:
                eps[i] = eps_factor[i] * rho_l
            if eps[i] != 0.0:
                n_axis += 1
        # Columns: lin (q), M_multi rem (n_multi), boxes (<= w + n), disc (1).
        Gn = Gn_buf[: n * (q + n_multi + w + n + 1)].reshape(n, q + n_multi + w + n + 1)
        Gn[:, q:] = 0.0  # (the first q columns are written below)
        for i in range(n):
            # Gn[i, x] = sum_k M[i, k] Gphi[k, x], summed in k order (the zero rows of
            # the constant features add exact zeros: left out).
            first = True
            for k in range(p):
                if deg[k] == 0:
                    continue
                mik = M[i, k]
                if first:
                    for x in range(q):
                        Gn[i, x] = mik * Gphi[k, x]
                    first = False
                else:
                    for x in range(q):
                        Gn[i, x] += mik * Gphi[k, x]
            if first:  # constant features only
                for x in range(q):
                    Gn[i, x] = 0.0
            if keep[i] != 0.0:
                for x in range(g):
                    Gn[i, x] = Gn[i, x] + G[i, x]
            for mm in range(n_multi):
                Gn[i, q + mm] = M[i, multi[mm]] * rem[mm]
        col = q + n_multi
        if n_axis <= 1:
            col = _copy_columns(Gn, col, WZ, wz_count, 1)
            for i in range(n):
                if eps[i] != 0.0:
                    Gn[i, col] = eps[i]
                    col += 1
        else:
            col = _copy_columns(Gn, col, WZ, wz_count, 2)
            for i in range(n):
                r = box_base[i] + abs(eps[i])
                if r > 0.0:
                    Gn[i, col] = r
                    col += 1
        for i in range(n):
            s = 0.0
            for k in range(p):
                s += M[i, k] * phi0[k]
            cn[i] = c[i] * keep[i] + s + offset[i]
            if local_res:
                cn[i] = cn[i] + mid[i]
        if has_hedge:  # `_disc_generators`
            b0, b1 = cn[unit_state[0]], cn[unit_state[1]]
            rr = math.hypot(b0, b1)
            if rr > 0.0:
                v0, v1 = b0 / rr, b1 / rr
            else:
                v0, v1 = 1.0, 0.0
            radius = hedge_unit * dev
            Gn[unit_state[0], col] = radius * v0
            Gn[unit_state[1], col] = radius * v1
            col += 1
        for i in range(n):
            if not math.isfinite(cn[i]):
                return j
        out = gflat[j]
        gnew = _finish(Gn, col, max_gens, n_keep, out, f_work, i_work)
        if gnew < 0:
            return j
        G = out[: n * gnew].reshape(n, gnew)  # gflat[j] is not written again
        for i in range(n):
            c[i] = cn[i]
            C[j + 1, i] = cn[i]
            radii[j + 1, i] = out[n * max_gens + i]
        gcount[j + 1] = gnew
        for k in range(d):
            Z[j, k] = z0[k]
        if nu:  # the linearisation point: the normalised centre heading
            Z[j, unit_local[0]] = hn0
            Z[j, unit_local[1]] = hn1
        norms[j] = rho_c
        cover[j] = cov
        if not cov <= tolerance:  # coverage says not covered, whatever follows
            gone = True
    grad_k, grad_l = _vec(iconst, ints, io + I_GRAD_K), _vec(iconst, ints, io + I_GRAD_L)
    grad_others = _mat(iconst, ints, io + I_GRAD_OTHERS)
    jacobians(Z, norms, N, ints, unit_local, keep, rest_idx, M, grad_k, grad_l, grad_others, J)
    if N:
        excess, inputs = cov_out[:d], cov_out[d : d + m]
        coverage(C, radii, P, rest_idx, hw, reg_lo, reg_hi, gap, excess, inputs)
    return DONE


# ---------------------------------------------------------------------- loading
_STATUS: dict[str, Any] = {}


def _warm_up() -> None:
    """Call the kernels once on a tiny problem (compiles them, or loads the cache).

    The argument types are those of `zonoreach.datadriven.lifted` (C-contiguous,
    writable float64 / int64 arrays), so real calls need no further compilation.
    """
    f64, i64 = np.float64, np.int64
    # n = 1 state (a regressor), m = 1 input, features 1, x, u, x u.
    scalars = [1, 1, 2, 1, 1, 0, 20, 19, 1, 8, 0, 1, 1]
    points = np.linspace(-1.0, 1.0, 10).reshape(2, 5).copy()
    floats = {
        "floats": [0.1, 0.0, 0.5],
        "Gu": [[0.01]],
        "keep": np.zeros(1),
        "M": [[0.0, 1.0, 0.0, 0.1]],
        "offset": np.zeros(1),
        "WZ": [[1e-3, 1e-3]],
        "box_base": [2e-3],
        "eps_factor": [0.1],
        "hedge_rest": np.zeros(1),
        "points": points,
        "hw": [0.01],
        "reg_lo": [-1.0, -1.0],
        "reg_hi": [1.0, 1.0],
        "gap": np.zeros(1),
        "res_lo": np.full((1, 5), -1e-3),
        "res_hi": np.full((1, 5), 1e-3),
        "res_margin": [[0.0], [-2e-3], [2e-3]],
        "scale": [1.0, 2.0],
    }
    empty_i = np.zeros(0, dtype=i64)
    ints = {
        "rest_idx": [0],
        "plain_local": [0],
        "plain_state": [0],
        "unit_local": empty_i,
        "unit_state": empty_i,
        "deg": [0, 1, 1, 2],
        "fac": [[0, 0], [0, 0], [1, 0], [0, 1]],
        "multi": [3],
        "wz_count": [1, 1],
        "grad_k": [1, 2, 3, 3],
        "grad_l": [0, 1, 0, 1],
        "grad_others": [[2], [2], [1], [0]],
        "share": [[0, 0]],
        "prefix": [-1],
    }
    head, fconst, iconst = pack(scalars, floats, ints)
    status = reach_steps(
        0,
        np.full((2, 1), 0.5),
        np.array([0.5]),
        np.array([[0.05]]),
        head,
        fconst,
        iconst,
        np.empty((3, 1)),
        np.empty((3, 1)),
        np.empty((2, 21)),
        np.zeros(3, dtype=i64),
        np.ones((2, 3)),
        np.ones(2),
        np.empty(2),
        np.zeros((3, 2, 1, 1)),
        np.zeros(3, dtype=f64),
    )
    if status != DONE:
        raise RuntimeError(f"the warm-up stopped at step {status}")


def _import_numba() -> Any:
    import numba

    return numba


def compile_seconds() -> float | None:
    """Return the seconds the first `load` of this process took (compile or cache load)."""
    return _STATUS.get("seconds")


def load() -> None:
    """Make sure the compiled kernels are usable in this process, compiling them once.

    Raises
    ------
    CompileError
        numba cannot be imported (or ``ZONOREACH_NO_NUMBA`` is set), or compiling (or
        running the warm-up of) the kernels failed; the message says why. The outcome is
        remembered: later calls raise the same error at no cost.
    """
    if "error" in _STATUS:
        raise CompileError(_STATUS["error"])
    if _STATUS.get("ok"):
        return
    reason = disabled_reason()
    t = time.perf_counter()
    if reason is None:
        try:
            numba = _import_numba()
        except Exception as exc:  # ImportError, or a numba broken against this numpy
            reason = f"numba could not be imported ({type(exc).__name__}: {exc})"
    if reason is None:
        try:
            if not _JIT:
                njit = numba.njit(cache=True, nogil=True)
                inline = numba.njit(cache=True, nogil=True, inline="always")
                sums = numba.njit(cache=True, nogil=True, fastmath={"reassoc"})
                g = globals()
                for name in _KERNELS:  # callees first: their callers see dispatchers
                    jit = inline if name in _INLINE else sums if name in _REASSOC else njit
                    g[name] = _JIT[name] = jit(g[name])
            _warm_up()
        except Exception as exc:  # any failure of numba/LLVM: fall back, loudly
            reason = f"the numba kernels failed to compile: {type(exc).__name__}: {exc}"
        _STATUS["seconds"] = time.perf_counter() - t
    if reason is not None:
        _STATUS["error"] = reason
        raise CompileError(reason)
    _STATUS["ok"] = True

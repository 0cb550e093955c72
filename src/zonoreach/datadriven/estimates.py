"""Data-based estimates of Lipschitz constants and of the covering radius (SPEC.md §3.3).

The reach recursion bounds how far the model mismatch at a query point can be from the
mismatch at the nearest data sample by ``eps_i = L_i * delta``, with ``L_i`` the Lipschitz
constant of the residual ``r_i`` and ``delta`` the covering radius of the samples in
regressor space. Neither is known for a black box; both are *estimated* here from the
samples, following Alanwar et al. (2021, Remark 1):

- `lipschitz_constants`: ``L_i = max_{a<b} |R_ia - R_ib| / ||z_a - z_b||_2`` over the sample
  pairs, computed block-wise so that memory stays O(block * T) instead of O(T^2);
- `lipschitz_lower_bounds`: ``L_i = max_{a<b} (|R_ia - R_ib| - eta_i)_+ / ||z_a - z_b||_2``,
  the chord slopes net of the largest noise difference ``eta_i``: with ``R = r + w`` and
  ``|w_ia - w_ib| <= eta_i`` every such ratio is at most a chord slope of ``r``, so no
  Lipschitz constant of ``r`` can be smaller (a lower bound given the noise bound, never
  inflated by the noise, and it keeps the short chords);
- `covering_radius`: the largest nearest-neighbour distance among the samples (or from query
  points to the samples), with a k-d tree.

All are estimates, not bounds: a sampled maximum can only under-estimate the supremum, and
the samples cover only the region where data was recorded.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from zonoreach._validation import (
    FloatArray,
    as_float_array,
    as_matrix,
    as_nonnegative_float,
    as_positive_int,
    as_vector,
    readonly,
)

__all__ = [
    "MAX_CELLS",
    "LipschitzEstimate",
    "covering_radius",
    "lipschitz_constants",
    "lipschitz_lower_bounds",
    "local_covering_radius",
    "nearest_sample_distance",
]

#: Default budget of grid cells for `local_covering_radius`.
MAX_CELLS = 64

#: Default ``min_dist`` is at least this fraction of the median nearest-neighbour distance.
NN_FRACTION = 0.1
#: With ``noise`` given, the default ``min_dist`` keeps the noise's share of each retained
#: ratio below this fraction of the (pilot) estimate.
NOISE_SHARE = 0.1


@dataclass(frozen=True, eq=False)
class LipschitzEstimate:
    """Sampled Lipschitz constants of the rows of R as functions of the regressor z.

    Attributes
    ----------
    L : ndarray, shape (n,)
        ``L_i = max |R_ia - R_ib| / ||z_a - z_b||_2`` over the retained pairs (units of R per
        unit of z).
    pairs : ndarray of int64, shape (n, 2)
        Column indices ``(a, b)``, ``a < b``, of a pair attaining each maximum.
    min_dist : float
        Pairs with ``||z_a - z_b||_2 < min_dist`` were excluded (pairs at distance 0 always).
    n_pairs : int
        Number of pairs retained.
    noise : ndarray, shape (n,), or None
        Noise bound per row of R used to choose ``min_dist`` (`lipschitz_constants`), or
        the noise difference subtracted from every pair (`lipschitz_lower_bounds`).

    Examples
    --------
    >>> est = lipschitz_constants(np.array([[0.0, 1.0, 2.0]]), np.array([[0.0, 2.0, 3.0]]))
    >>> est.L, est.n_pairs, est.pairs.tolist()        # the steepest chord is (0, 1)
    (array([2.]), 3, [[0, 1]])
    """

    L: FloatArray
    pairs: NDArray[np.int64]
    min_dist: float
    n_pairs: int
    noise: FloatArray | None = None


def lipschitz_constants(
    Z: Any,
    R: Any,
    *,
    block: int = 128,
    min_dist: float | None = None,
    noise: Any = None,
) -> LipschitzEstimate:
    """Return a sampled estimate of the Lipschitz constant of each row of R in terms of Z.

    For each output row i, ``L_i = max_{a<b, ||dz|| >= min_dist} |R_ia - R_ib| / ||z_a - z_b||_2``.
    The T(T-1)/2 pairs are visited in blocks of ``block`` rows against the remaining
    columns, so peak memory is about ``2.3 * 8 * block * T`` bytes (two float and two
    boolean ``block x T`` arrays: 24 MB for T = 10^4 at the default), never T x T.
    Cost O(T^2 (d + n)); about 1 s for T = 10^4 on one core.

    Why pairs are excluded: with noisy values ``R = r(z) + w``, ``|w| <= eta``, a pair's
    ratio can be off by up to ``2 eta / ||dz||``, which blows up for (near-)duplicate
    regressors, e.g. a robot standing still. Only pairs at least ``min_dist`` apart count.
    Default rule when ``min_dist`` is None:

    1. ``d_nn = NN_FRACTION * median`` nearest-neighbour distance among the distinct
       samples (0.1 x the typical sample spacing): removes duplicates and near-duplicates
       whatever the units, while keeping almost all pairs of well-spread data.
    2. If ``noise`` is given, a pilot estimate ``L0`` is computed with ``d_nn`` and
       ``min_dist = max(d_nn, max_i 2 noise_i / (NOISE_SHARE * L0_i))``, so noise can make
       up at most ``NOISE_SHARE`` (10 %) of any retained ratio relative to the pilot
       estimate. The final pass then uses this ``min_dist`` (skipped if unchanged).

    Parameters
    ----------
    Z : array_like, shape (d, T)
        Regressor samples, one per column (e.g. ``[x; u]`` without invariant coordinates).
    R : array_like, shape (n, T)
        Values at the samples, one per column (e.g. the model residuals ``e_i``).
    block : int, default 128
        Rows of the pair matrix processed at once (memory/speed trade-off).
    min_dist : float, optional
        Smallest regressor distance of a retained pair; None applies the rule above.
    noise : float or array_like, shape (n,), optional
        Bound on the absolute noise in each row of R (e.g. the half-widths of W), used only
        by the default ``min_dist`` rule.

    Returns
    -------
    LipschitzEstimate

    Raises
    ------
    ValueError
        Bad shapes, NaN/inf, T < 2, negative ``min_dist`` or ``noise``, or no pair at least
        ``min_dist`` apart.
    TypeError
        ``block`` is not an integer.

    Examples
    --------
    >>> import numpy as np
    >>> Z = np.array([[0.0, 1.0, 3.0, 4.0]])
    >>> R = np.array([[0.0, 2.0, 3.0, 7.0]])            # steepest chord: (3, 3) -> (4, 7)
    >>> est = lipschitz_constants(Z, R)
    >>> est.L, est.pairs.tolist(), est.min_dist         # min_dist = 0.1 * median NN spacing
    (array([4.]), [[2, 3]], 0.1)
    """
    Zm, Rm, nb = _pair_inputs(Z, R, block)
    eta = None if noise is None else _noise_vector(noise, Rm.shape[0])
    if min_dist is not None:
        md = as_nonnegative_float(min_dist, "min_dist")
        return _lipschitz_blocked(Zm, Rm, nb, md, eta)

    md = NN_FRACTION * _median_nn_distance(Zm)
    est = _lipschitz_blocked(Zm, Rm, nb, md, eta)
    if eta is not None:
        md_noise = _noise_min_dist(est.L, eta)
        if md_noise is not None and md_noise > md:
            try:
                est = _lipschitz_blocked(Zm, Rm, nb, md_noise, eta)
            except ValueError:
                # A near-exact fit makes the pilot L tiny and md_noise larger than the
                # data: no pair is left. Keep the pilot estimate, which the noise can
                # only have inflated (conservative).
                pass
    return est


def _noise_min_dist(L: FloatArray, eta: FloatArray) -> float | None:
    """The noise's ``min_dist`` of `lipschitz_constants`' default rule, from the pilot
    ``L`` (n,) and the noise bounds ``eta`` (n,): ``max_i 2 eta_i / (NOISE_SHARE L_i)``
    over the rows with ``L_i > 0``; None when no such row has noise."""
    positive = L > 0
    if not np.any(positive & (eta > 0)):
        return None
    return float(np.max(2.0 * eta[positive] / (NOISE_SHARE * L[positive])))


def lipschitz_lower_bounds(
    Z: Any, R: Any, noise: Any, *, block: int = 128, min_dist: float = 0.0
) -> LipschitzEstimate:
    """Return the noise-net chord maxima of each row of R: lower bounds on its Lipschitz constant.

    For each row i, ``L_i = max_{a<b, z_a != z_b} (|R_ia - R_ib| - eta_i)_+ /
    ||z_a - z_b||_2`` with ``eta_i = noise[i]``. When ``R = r(z) + w`` with ``|w_ia -
    w_ib| <= eta_i`` (e.g. ``eta`` the width ``w_hi - w_lo`` of the noise box), every
    ratio is at most ``|r_i(z_a) - r_i(z_b)| / ||z_a - z_b||``, so every Lipschitz constant
    of ``r_i`` (Euclidean norm of ``dz``) is at least ``L_i``: the smallest value that
    does not contradict the data. Unlike `lipschitz_constants`, the noise can never
    inflate it, so no pair needs to be excluded and short chords (which see the local
    slopes of a curved ``r``) count; it is still a sampled maximum, so the true constant
    may be larger. Same blocks, memory and cost as `lipschitz_constants`.

    Parameters
    ----------
    Z : array_like, shape (d, T)
        Regressor samples, one per column.
    R : array_like, shape (n, T)
        Values at the samples (e.g. the model residuals, noise included).
    noise : float or array_like, shape (n,)
        Largest difference of two noise draws per row of R (``>= 0``).
    block : int, default 128
        Rows of the pair matrix processed at once.
    min_dist : float, default 0.0
        Only pairs at least this far apart count (``>= 0``; coincident regressors never):
        the slopes the data show at that length and beyond.

    Returns
    -------
    LipschitzEstimate
        ``min_dist`` as given, ``noise`` the subtracted differences; ``L_i`` is 0 when
        no chord exceeds the noise.

    Raises
    ------
    ValueError
        Bad shapes, NaN/inf, T < 2, negative ``noise``, or no two distinct samples.

    Examples
    --------
    >>> Z = np.array([[0.0, 1.0, 3.0, 4.0]])
    >>> R = np.array([[0.0, 2.0, 3.0, 7.0]])
    >>> est = lipschitz_lower_bounds(Z, R, noise=1.0)   # (|7 - 3| - 1) / 1 on the last chord
    >>> est.L, est.pairs.tolist()
    (array([3.]), [[2, 3]])
    >>> float(lipschitz_lower_bounds(Z, R, noise=10.0).L[0])   # no chord above the noise
    0.0
    """
    Zm, Rm, nb = _pair_inputs(Z, R, block)
    eta = _noise_vector(noise, Rm.shape[0])
    md = as_nonnegative_float(min_dist, "min_dist")
    return _lipschitz_blocked(Zm, Rm, nb, md, eta, subtract=eta)


def _pair_inputs(Z: Any, R: Any, block: Any) -> tuple[FloatArray, FloatArray, int]:
    """Validate the samples and values of a pairwise estimate: ``(Z (d, T), R (n, T), block)``."""
    Zm = as_matrix(Z, "Z")
    d, T = Zm.shape
    Rm = as_matrix(R, "R", cols=T)
    if T < 2:
        raise ValueError(f"Z must have at least 2 columns (samples), got {T}")
    if d == 0:
        raise ValueError("Z must have at least one row")
    return Zm, Rm, as_positive_int(block, "block")


def _noise_vector(noise: Any, n: int) -> FloatArray:
    arr = as_float_array(noise, "noise")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"noise must be a scalar or have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError("noise must be finite and >= 0")
    return readonly(arr)


def _median_nn_distance(Z: FloatArray) -> float:
    # Duplicates would make the median 0 and defeat the purpose: measure distinct samples.
    pts = np.unique(Z.T, axis=0)
    if pts.shape[0] < 2:
        return 0.0
    dist, _ = cKDTree(pts).query(pts, k=2)
    return float(np.median(dist[:, 1]))


def _lipschitz_blocked(
    Z: FloatArray,
    R: FloatArray,
    block: int,
    min_dist: float,
    eta: FloatArray | None,
    subtract: FloatArray | None = None,
) -> LipschitzEstimate:
    d, T = Z.shape
    n = R.shape[0]
    Zt = np.ascontiguousarray(Z.T)
    Rt = np.ascontiguousarray(R.T)
    best = np.full(n, -1.0)
    pairs = np.full((n, 2), -1, dtype=np.int64)
    n_pairs = 0
    # Two scratch buffers, reused by every block: `sq` (squared distances, then their
    # inverses) and `buf` (coordinate differences, then value ratios). Peak memory is these
    # two float (block x T) arrays plus boolean masks.
    scratch = np.empty(min(block, T) * T)
    scratch_sq = np.empty(min(block, T) * T)
    for s in range(0, T - 1, block):
        e = min(s + block, T)
        rows, cols = e - s, T - s
        buf = scratch[: rows * cols].reshape(rows, cols)
        # Rows a in [s, e) against columns b in [s, T); the b <= a part is masked below.
        # Accumulating squared differences per coordinate (d is small) avoids the
        # cancellation of the Gram form ||a||^2 + ||b||^2 - 2ab for near-duplicates.
        sq = scratch_sq[: rows * cols].reshape(rows, cols)
        sq.fill(0.0)
        for k in range(d):
            np.subtract.outer(Zt[s:e, k], Zt[s:, k], out=buf)
            buf *= buf
            sq += buf
        dist = np.sqrt(sq, out=sq)
        valid = dist >= min_dist if min_dist > 0.0 else dist > 0.0
        valid[:, :rows] &= np.triu(np.ones((rows, rows), dtype=bool), k=1)
        n_valid = int(np.count_nonzero(valid))
        if n_valid == 0:
            continue
        n_pairs += n_valid
        inv = np.divide(1.0, dist, out=dist, where=valid)  # in place: dist is not needed again
        excluded = np.logical_not(valid, out=valid)
        for i in range(n):
            np.subtract.outer(Rt[s:e, i], Rt[s:, i], out=buf)
            np.abs(buf, out=buf)
            if subtract is not None:  # the chord net of the largest noise difference
                buf -= subtract[i]
                np.maximum(buf, 0.0, out=buf)
            buf *= inv
            buf[excluded] = -1.0  # excluded pairs must never win, even when all ratios are 0
            idx = int(np.argmax(buf))
            a, b = divmod(idx, cols)
            if buf[a, b] > best[i]:
                best[i] = buf[a, b]
                pairs[i] = (s + a, s + b)
    if n_pairs == 0:
        raise ValueError(
            f"no sample pair is at least min_dist = {min_dist:g} apart in Z; "
            "pass a smaller min_dist or more distinct samples"
        )
    pairs.setflags(write=False)
    return LipschitzEstimate(
        L=readonly(best), pairs=pairs, min_dist=float(min_dist), n_pairs=n_pairs, noise=eta
    )


def nearest_sample_distance(Z: Any, query: Any) -> FloatArray:
    """Return the Euclidean distance from each query point to its nearest sample, shape (k,).

    Parameters
    ----------
    Z : array_like, shape (d, T)
        Samples, one per column (T >= 1).
    query : array_like, shape (d, k)
        Query points, one per column.

    Returns
    -------
    ndarray, shape (k,)

    Raises
    ------
    ValueError
        Bad shapes, NaN/inf or no samples.

    Examples
    --------
    >>> nearest_sample_distance([[0.0, 1.0]], [[0.25, 3.0]])
    array([0.25, 2.  ])
    """
    Zm = as_matrix(Z, "Z")
    if Zm.shape[1] == 0:
        raise ValueError("Z must have at least one column (sample)")
    Q = as_matrix(query, "query", rows=Zm.shape[0])
    if Q.shape[1] == 0:
        return np.zeros(0)
    dist, _ = cKDTree(Zm.T).query(Q.T, k=1)
    return np.asarray(dist, dtype=float).reshape(-1)


def covering_radius(Z: Any, *, query: Any = None) -> float:
    """Return the sampled covering radius delta of the samples Z (Euclidean).

    Without ``query``: ``delta = max_a min_{b != a} ||z_a - z_b||_2``, the largest
    nearest-neighbour distance among the samples (a k-d tree query with k = 2,
    O(T log T)). It estimates how far a point of the sampled region can be from the
    nearest sample; it is not a bound outside that region. With ``query`` (d, k):
    ``max_j min_a ||q_j - z_a||_2``, the largest distance from a query point to its nearest
    sample (e.g. measured on a dense grid or on reach-set points).

    Parameters
    ----------
    Z : array_like, shape (d, T)
        Samples, one per column; T >= 2 without ``query``, T >= 1 with it.
    query : array_like, shape (d, k), optional
        Points whose distance to the samples is wanted.

    Returns
    -------
    float
        delta (units of Z), 0 if ``query`` has no columns.

    Raises
    ------
    ValueError
        Bad shapes, NaN/inf, or too few samples.

    Examples
    --------
    >>> covering_radius([[0.0, 1.0, 3.0]])             # gaps 1 and 2: the point 3 is 2 away
    2.0
    >>> covering_radius([[0.0, 1.0, 3.0]], query=[[2.0, -0.5]])
    1.0
    """
    if query is not None:
        dist = nearest_sample_distance(Z, query)
        return float(dist.max()) if dist.size else 0.0
    Zm = as_matrix(Z, "Z")
    if Zm.shape[1] < 2:
        raise ValueError(f"Z must have at least 2 columns (samples), got {Zm.shape[1]}")
    dist, _ = cKDTree(Zm.T).query(Zm.T, k=2)
    return float(np.max(dist[:, 1]))


def local_covering_radius(Z: Any, lo: Any, hi: Any, *, max_cells: int = MAX_CELLS) -> float:
    """Return an upper bound on ``sup_{z in [lo, hi]} min_i ||z - z_i||_2`` (given the samples).

    The box is split into a regular grid of at most ``max_cells`` cells; for a cell with
    centre ``q`` and half-diagonal ``h``, every point ``z`` of the cell satisfies
    ``min_i ||z - z_i|| <= ||z - q|| + min_i ||q - z_i|| <= h + min_i ||q - z_i||``
    (triangle inequality), so the maximum of ``h + dist(q)`` over the cells bounds the
    supremum over the box. The grid splits the dimension with the widest cells first while
    the budget allows (so long, thin boxes are split along their length). Sound with
    respect to the samples: no sampling of the box is involved, and the result is at most
    the true supremum plus the largest cell half-diagonal. Cost: one k-d tree query of at
    most ``max_cells`` points.

    Parameters
    ----------
    Z : array_like, shape (d, T)
        Samples, one per column (T >= 1).
    lo, hi : array_like, shape (d,)
        Query box, ``lo <= hi``.
    max_cells : int, default 64
        Budget of grid cells (more cells: tighter bound, slower).

    Returns
    -------
    float
        A bound (units of Z) that is never below the true supremum.

    Raises
    ------
    ValueError, TypeError
        Bad shapes, NaN/inf, ``lo > hi``, no samples or ``max_cells < 1``.

    Examples
    --------
    >>> local_covering_radius([[0.0, 1.0]], [0.0], [1.0], max_cells=1)   # centre 0.5 + 0.5
    1.0
    >>> round(local_covering_radius([[0.0, 1.0]], [0.0], [1.0], max_cells=100), 3)
    0.5
    """
    Zm = as_matrix(Z, "Z")
    if Zm.shape[1] == 0:
        raise ValueError("Z must have at least one column (sample)")
    d = Zm.shape[0]
    lo_v = as_vector(lo, "lo", d)
    hi_v = as_vector(hi, "hi", d)
    if np.any(lo_v > hi_v):
        raise ValueError("lo must be <= hi")
    cells = as_positive_int(max_cells, "max_cells")
    return _covering_bound(cKDTree(Zm.T), lo_v, hi_v, cells)


def _grid_counts(width: FloatArray, max_cells: int) -> NDArray[np.int64]:
    """Return cells per dimension for a near-cubic grid of at most ``max_cells`` cells.

    Greedy: split the dimension with the widest cells while the budget allows.
    """
    counts = np.ones(width.shape[0], dtype=np.int64)
    total = 1
    # At most log2(max_cells) * d iterations: each split grows the total by a factor > 1.
    while True:
        cell = width / counts
        k = int(np.argmax(cell))
        if cell[k] <= 0.0:
            return counts
        grown = total // int(counts[k]) * int(counts[k] + 1)
        if grown > max_cells:
            return counts
        counts[k] += 1
        total = grown


def _covering_bound(tree: cKDTree, lo: FloatArray, hi: FloatArray, max_cells: int) -> float:
    width = hi - lo
    counts = _grid_counts(width, max_cells)
    step = width / counts
    axes = [lo[k] + step[k] * (np.arange(counts[k]) + 0.5) for k in range(lo.shape[0])]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, lo.shape[0])
    dist, _ = tree.query(centres, k=1)
    return float(np.max(dist) + 0.5 * np.linalg.norm(step))

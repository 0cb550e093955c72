"""Exact 2-D geometry shared by the set classes: zonotope polygons and gauge tests."""

from __future__ import annotations

import numpy as np

from zonoreach._validation import FloatArray


def nonzero_generators(G: FloatArray, rtol: float = 1e-14) -> FloatArray:
    """Return the columns of ``G`` that are not zero relative to its largest column.

    Relative only (no absolute floor), so that a set of size 1e-15 keeps its shape: the
    verdicts built on it do not depend on the units.
    """
    if G.shape[1] == 0:
        return G
    norms = np.linalg.norm(G, axis=0)
    return G[:, norms > rtol * float(norms.max())]


def merge_parallel(G: FloatArray, atol: float = 1e-12) -> FloatArray:
    """Return 2-D generators with (numerically) parallel columns summed, sorted by angle.

    ``<c, G>`` and ``<c, merge_parallel(G)>`` are the same set: segments along one direction
    add up to one segment. Zero columns are dropped. Columns come back flipped into the
    half-plane of angles ``[0, pi)``, in increasing angle.
    """
    Gn = nonzero_generators(G)
    if Gn.shape[1] == 0:
        return Gn
    # Flip every generator into angles [0, pi): a zonotope ignores generator signs.
    flip = (Gn[1] < 0) | ((Gn[1] == 0) & (Gn[0] < 0))
    Gh = np.where(flip, -Gn, Gn)
    ang = np.arctan2(Gh[1], Gh[0])
    order = np.argsort(ang, kind="stable")
    Gs = Gh[:, order]
    ang = ang[order]
    groups = np.concatenate([[0], np.cumsum(np.diff(ang) > atol)])
    merged = np.zeros((2, int(groups[-1]) + 1))
    np.add.at(merged.T, groups, Gs.T)
    return merged


def merge_parallel_padded(mats: list[FloatArray], atol: float = 1e-12) -> FloatArray:
    """Return `merge_parallel` of every 2-D matrix, zero padded and stacked: (K, 2, P).

    Same columns, in the same order, as ``merge_parallel(mats[k])`` followed by zero
    columns, for all K matrices in one pass (a filter step merges a dozen tube sets and
    obstacles; one vectorised pass instead of K small ones).
    """
    K = len(mats)
    if K == 0:
        return np.zeros((0, 2, 0))
    sizes = np.array([m.shape[1] for m in mats])
    if sizes.sum() == 0:
        return np.zeros((K, 2, 0))
    G = np.concatenate(mats, axis=1)
    owner = np.repeat(np.arange(K), sizes)
    norms = np.sqrt(G[0] ** 2 + G[1] ** 2)
    # Zero columns are dropped relative to each matrix's largest column, as in
    # `nonzero_generators` (matrices are contiguous in G: one reduceat per matrix start).
    scale = np.ones(K)
    full = sizes > 0
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])[full]
    scale[full] = np.maximum.reduceat(norms, starts)  # relative to each matrix, no floor
    keep = norms > 1e-14 * scale[owner]
    G, owner = G[:, keep], owner[keep]
    if owner.size == 0:
        return np.zeros((K, 2, 0))
    flip = (G[1] < 0) | ((G[1] == 0) & (G[0] < 0))
    G = np.where(flip, -G, G)
    ang = np.arctan2(G[1], G[0])
    order = np.lexsort((ang, owner))
    G, ang, owner = G[:, order], ang[order], owner[order]
    new = np.ones(owner.shape[0], dtype=bool)
    new[1:] = (owner[1:] != owner[:-1]) | (np.diff(ang) > atol)
    group = np.cumsum(new) - 1
    n_groups = int(group[-1]) + 1
    merged_x = np.bincount(group, weights=G[0], minlength=n_groups)
    merged_y = np.bincount(group, weights=G[1], minlength=n_groups)
    g_owner = owner[new]
    first = np.searchsorted(g_owner, np.arange(K))
    rank = np.arange(n_groups) - first[g_owner]
    out = np.zeros((K, 2, int(rank.max()) + 1))
    out[g_owner, 0, rank] = merged_x
    out[g_owner, 1, rank] = merged_y
    return out


def merge_axis_padded(mats: list[FloatArray]) -> FloatArray:
    """Return 2-D generator matrices with their axis-aligned columns merged, (K, 2, P).

    Per matrix: the columns along the x-axis become one column ``(sum |g_x|, 0)``, those
    along the y-axis one ``(0, sum |g_y|)`` (first two columns, zero if there are none),
    zero columns are dropped and the others kept in order, zero padded. The same set,
    with nearly as few columns as `merge_parallel_padded` for reduced zonotopes (whose
    reduction leaves an axis-aligned box) at a fraction of the cost: no sorting.
    """
    K = len(mats)
    sizes = np.array([m.shape[1] for m in mats], dtype=np.intp)
    if K == 0 or sizes.sum() == 0:
        return np.zeros((K, 2, 2))
    G = np.concatenate(mats, axis=1)
    owner = np.repeat(np.arange(K), sizes)
    on_x, on_y = G[1] == 0, G[0] == 0
    out_x = np.bincount(owner, weights=np.where(on_x, np.abs(G[0]), 0.0), minlength=K)
    out_y = np.bincount(owner, weights=np.where(on_y & ~on_x, np.abs(G[1]), 0.0), minlength=K)
    other = ~(on_x | on_y)
    o_owner = owner[other]
    counts = np.bincount(o_owner, minlength=K)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.arange(o_owner.shape[0]) - first[o_owner]
    out = np.zeros((K, 2, 2 + int(counts.max())))
    out[:, 0, 0], out[:, 1, 1] = out_x, out_y
    out[o_owner, :, 2 + rank] = G[:, other].T
    return out


def zonotope_polygon(c: FloatArray, G: FloatArray) -> FloatArray:
    """Return the vertices (q, 2) of the 2-D zonotope ``<c, G>`` counter-clockwise.

    The polygon's edges are the generators sorted by angle (Minkowski sum of segments),
    so this is exact and costs O(p log p). Parallel generators are merged first, so every
    returned vertex is a true corner. A zonotope without generators returns its centre
    (1 vertex); one whose generators are all parallel returns the two segment ends.
    """
    merged = merge_parallel(G)
    if merged.shape[1] == 0:
        return c.reshape(1, 2).copy()
    if merged.shape[1] == 1:
        g = merged[:, 0]
        return np.stack([c - g, c + g])
    # Start at the lowest vertex (the one minimising y, then x) c - sum(g); walking the
    # edges 2 g_i in increasing angle traces the lower-right chain, then their negatives.
    start = c - merged.sum(axis=1)
    steps = np.concatenate([2.0 * merged, -2.0 * merged], axis=1)
    verts = start + np.concatenate([[np.zeros(2)], np.cumsum(steps.T, axis=0)[:-1]])
    return np.asarray(verts)


def edge_normals(G: FloatArray) -> FloatArray:
    """Return unit vectors (q, 2) containing every facet normal of the 2-D zonotope ``<*, G>``.

    The perpendiculars of the generators are the facet normals of a full-dimensional
    zonotope; the generator directions themselves are added so that flat (rank-1) zonotopes
    are also described exactly. Extra normals never hurt: every direction yields a valid
    inequality ``|n . (x - c)| <= sum_i |n . g_i|``.
    """
    Gn = nonzero_generators(G)
    if Gn.shape[1] == 0:
        return np.eye(2)
    perp = np.stack([-Gn[1], Gn[0]], axis=1)
    N = np.concatenate([perp, Gn.T], axis=0)
    return np.asarray(N / np.linalg.norm(N, axis=1, keepdims=True))

"""Order reduction of zonotopes: enclose ``<c, G>`` by a zonotope with fewer generators.

Every method here is an outer approximation (the reduced zonotope contains the original):
a subset of generators is kept and the rest, ``G_r``, is replaced by a box that contains
``<0, G_r>``, either axis-aligned (``diag(sum |G_r|)``) or in a rotated frame ``U``
(``U diag(sum |U^T G_r|)``), which contains ``<0, G_r>`` because ``U`` is orthogonal.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import FloatArray, as_matrix, as_real_scalar

__all__ = ["REDUCTION_METHODS", "girard_kept", "merge_axis_aligned", "reduce_generators"]

ReductionMethod = Literal["girard", "pca", "combastel"]
REDUCTION_METHODS: tuple[str, ...] = ("girard", "pca", "combastel")
"""Order-reduction methods accepted by `reduce_generators`."""


def merge_axis_aligned(G: FloatArray) -> FloatArray:
    """Return ``G`` with its axis-aligned columns summed into one box (an exact identity).

    A column with a single nonzero entry is a segment along one axis; the Minkowski sum of
    such segments is the box whose half-width on axis i is the sum of their ``|entries|``.
    So ``<c, G>`` and ``<c, merge_axis_aligned(G)>`` are the same set, with at most
    ``n`` columns in place of all axis-aligned ones (zero columns are dropped too).

    Examples
    --------
    >>> merge_axis_aligned(np.array([[1.0, 0.0, -2.0, 1.0], [0.0, 3.0, 0.0, 1.0]]))
    array([[1., 3., 0.],
           [1., 0., 3.]])
    """
    nz = G != 0
    count = nz.sum(axis=0)
    axis = count == 1
    if axis.sum() <= 1:
        return G[:, count > 0]
    r = np.abs(G[:, axis]).sum(axis=1)
    return np.concatenate([G[:, count > 1], np.diag(r)[:, r > 0]], axis=1)


def _box(Gr: FloatArray) -> FloatArray:
    """Return ``diag(sum_j |Gr[:, j]|)`` without its zero columns."""
    r = np.abs(Gr).sum(axis=1)
    return np.diag(r)[:, r > 0]


def girard_kept(score: FloatArray, n_keep: int) -> NDArray[np.intp]:
    """Return the columns (ascending) of the ``n_keep`` largest ``score`` (p,).

    Ties go by position: of equal scores the later column is kept (those of the stable
    ascending sort's last ``n_keep``). The kept generators stay in their column order, so
    that a compiled reduction needs a selection, not a sort (`reduce_generators`).

    Examples
    --------
    >>> girard_kept(np.array([3.0, 1.0, 2.0, 1.0, 5.0]), 3)
    array([0, 2, 4])
    >>> girard_kept(np.array([1.0, 1.0, 1.0]), 2)
    array([1, 2])
    """
    p = score.shape[0]
    if n_keep <= 0:
        return np.zeros(0, dtype=np.intp)
    if n_keep >= p:
        return np.arange(p)
    return np.sort(np.argsort(score, kind="stable")[p - n_keep :])


def reduce_generators(G: FloatArray, method: str = "girard", order: float = 1.0) -> FloatArray:
    """Return generators ``G'`` with ``<0, G> ⊆ <0, G'>`` and at most ``order * n`` columns.

    Parameters
    ----------
    G : ndarray, shape (n, p)
        Generator matrix.
    method : {"girard", "pca", "combastel"}
        ``girard`` (Girard 2005): keep the ``n (order - 1)`` generators with the largest
        ``||g||_1 - ||g||_inf`` (ties by position: `girard_kept`) and box the rest.
        ``combastel`` (Combastel 2003): keep the largest by ``||g||_2`` and box the rest.
        ``pca`` (Kopetzki et al. 2017): choose the generators to reduce as Girard does,
        then enclose them by a box aligned with the principal axes of those generators
        (SVD), which is tighter for elongated sets.
    order : float
        Target order ``>= 1``; ``order = 1`` returns a single box of ``n`` generators.

    Returns
    -------
    ndarray, shape (n, p')
        With ``p' <= max(p, ...)``: unchanged if ``p <= order * n``. The kept
        generators in their column order, then the box.

    Raises
    ------
    ValueError
        If ``method`` is unknown, ``order`` is below 1 or not finite, or ``G`` is not a
        finite matrix.
    TypeError
        If ``G`` is not real or ``order`` not a number.

    Notes
    -----
    Cost O(n p + p log p) for girard/combastel, plus an n×n SVD for pca.

    Examples
    --------
    Order 1 boxes all generators; the box's support dominates the original's everywhere:

    >>> G = np.array([[1.0, 0.0, 1.0, 0.5], [0.0, 1.0, 1.0, -0.5]])
    >>> Gr = reduce_generators(G, "girard", 1.0)
    >>> Gr
    array([[2.5, 0. ],
           [0. , 2.5]])
    >>> D = np.random.default_rng(0).standard_normal((50, 2))
    >>> bool(np.all(np.abs(D @ Gr).sum(axis=1) >= np.abs(D @ G).sum(axis=1)))
    True
    """
    if not isinstance(method, str) or method not in REDUCTION_METHODS:
        raise ValueError(f"method must be one of {REDUCTION_METHODS}, got {method!r}")
    order = as_real_scalar(order, "order")
    if order < 1:
        raise ValueError(f"order must be >= 1, got {order}")
    if not (isinstance(G, np.ndarray) and G.dtype == np.float64 and G.ndim == 2):
        G = as_matrix(G, "G")
    elif not np.isfinite(G).all():
        raise ValueError("G must be finite (no NaN or inf)")
    n, p = G.shape
    if order * n >= p:  # also avoids int() of a huge order
        return G
    max_gens = int(np.floor(order * n))
    if p <= max_gens:
        return G
    n_keep = max(max_gens - n, 0)
    if method == "combastel":
        score = np.linalg.norm(G, axis=0)
    else:
        score = np.abs(G).sum(axis=0) - np.abs(G).max(axis=0)
    # The n_keep largest scores are kept unchanged, in their column order (`girard_kept`);
    # the others, in theirs, are boxed.
    keep_idx = girard_kept(score, n_keep)
    reduced = np.ones(p, dtype=bool)
    reduced[keep_idx] = False
    Gr = G[:, reduced]
    if method == "pca":
        # Principal axes of the reduced generators: eigenvectors of the n x n matrix
        # Gr Gr^T (an orthogonal U; cheaper than an SVD that also forms the p x p factor).
        _, U = np.linalg.eigh(Gr @ Gr.T)
        r = np.abs(U.T @ Gr).sum(axis=1)
        boxed = (U * r)[:, r > 0]
    else:
        boxed = _box(Gr)
    return np.concatenate([G[:, keep_idx], boxed], axis=1)

"""Matrix zonotopes ``{C + sum_i beta_i A_i : ||beta||_inf <= 1}`` (Althoff 2010; Alanwar 2021).

A matrix zonotope is a zonotope in the space of ``n x k`` matrices. It describes an
uncertain linear map, e.g. the set of all models ``[A B]`` consistent with noisy data
(`zonoreach.experimental.linear`). Its product with a zonotope is not a zonotope in general
(the terms ``beta_i xi_j A_i g_j`` are bilinear in the factors); `MatZonotope.multiply`
returns the standard enclosure.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    FloatArray,
    as_float_array,
    as_matrix,
    as_positive_int,
    as_rng,
    as_tolerance,
    readonly,
)
from zonoreach.sets.zonotope import Zonotope

__all__ = ["IntervalMatrix", "MatZonotope"]

ProductMethod = Literal["generators", "box"]
PRODUCT_METHODS: tuple[str, ...] = ("generators", "box")


@dataclass(frozen=True)
class IntervalMatrix:
    """Entry-wise bounds ``lo <= X <= hi`` of a set of matrices (returned by `interval_matrix`).

    Unpacks as a pair: ``lo, hi = M.interval_matrix()``.

    Attributes
    ----------
    lo, hi : ndarray, shape (n, k)
        Lower and upper bound matrices (read-only), ``lo <= hi``.

    Examples
    --------
    >>> lo, hi = MatZonotope(np.eye(2), [[[0.1, 0.0], [0.0, 0.2]]]).interval_matrix()
    >>> hi
    array([[1.1, 0. ],
           [0. , 1.2]])
    >>> MatZonotope(np.eye(2), [[[0.1, 0.0], [0.0, 0.2]]]).interval_matrix().radius
    array([[0.1, 0. ],
           [0. , 0.2]])
    """

    lo: FloatArray
    hi: FloatArray

    def __post_init__(self) -> None:
        lo = as_matrix(self.lo, "lo")
        hi = as_matrix(self.hi, "hi", rows=lo.shape[0], cols=lo.shape[1])
        if np.any(lo > hi):
            raise ValueError("lo must be <= hi entry-wise")
        object.__setattr__(self, "lo", readonly(lo))
        object.__setattr__(self, "hi", readonly(hi))

    @property
    def center(self) -> FloatArray:
        """Midpoint matrix ``(lo + hi) / 2``, shape (n, k)."""
        return np.asarray((self.lo + self.hi) / 2.0)

    @property
    def radius(self) -> FloatArray:
        """Half-width matrix ``(hi - lo) / 2``, shape (n, k)."""
        return np.asarray((self.hi - self.lo) / 2.0)

    def __iter__(self) -> Iterator[FloatArray]:
        return iter((self.lo, self.hi))


class MatZonotope:
    """Matrix zonotope ``{C + sum_{i=1}^h beta_i A_i : beta in [-1, 1]^h}`` of n x k matrices.

    Parameters
    ----------
    center : array_like, shape (n, k)
        Centre matrix C.
    generators : array_like, shape (h, n, k), or a sequence of h matrices (n, k), optional
        Generator matrices ``A_1 .. A_h``; ``h = 0`` (the default) is a single matrix.

    Raises
    ------
    ValueError
        On wrong shapes or non-finite entries (the message names the argument).
    TypeError
        If an argument is not numeric.

    Notes
    -----
    Operations and their cost (h generators, n x k matrices, a zonotope with p generators):

    * ``M + N`` Minkowski sum (centres add, generators concatenate), exact; ``M + X``
      translation by a matrix.
    * ``M @ Y`` (Y of shape (k, r)) and ``Y @ M`` (Y of shape (r, n)): exact, O(h n k r).
    * ``M @ v`` (v of shape (k,)): the zonotope ``<C v, [A_1 v .. A_h v]>``, exact.
    * ``M @ Z`` (Z a zonotope in R^k): the enclosure of `multiply` with
      ``method="generators"``, O(h n k p).
    * `contains` one LP per matrix with ``h`` factors and ``n k`` equality rows.

    Examples
    --------
    >>> import numpy as np
    >>> M = MatZonotope(np.eye(2), [[[0.1, 0.0], [0.0, 0.0]]])   # a11 in [0.9, 1.1]
    >>> M
    MatZonotope(shape=(2, 2), generators=1)
    >>> lo, hi = M.interval_matrix()
    >>> hi
    array([[1.1, 0. ],
           [0. , 1. ]])
    >>> Z = M @ Zonotope([1.0, 1.0], np.zeros((2, 0)))         # M applied to one point
    >>> Z.interval().lo, Z.interval().hi
    (array([0.9, 1. ]), array([1.1, 1. ]))
    """

    __slots__ = ("_C", "_A")
    # Make `ndarray @ M` and `ndarray + M` defer to our reflected operators.
    __array_ufunc__ = None

    def __init__(self, center: Any, generators: Any = None) -> None:
        C = as_matrix(center, "center")
        n, k = C.shape
        if generators is None or (isinstance(generators, (list, tuple)) and not generators):
            A = np.zeros((0, n, k))
        else:
            A = as_float_array(generators, "generators")
            if A.ndim == 2 and A.shape == (n, k):
                A = A.reshape(1, n, k)
            if A.ndim != 3 or A.shape[1:] != (n, k):
                raise ValueError(
                    f"generators must have shape (h, {n}, {k}) (h matrices shaped like center), "
                    f"got {A.shape}"
                )
            if not np.all(np.isfinite(A)):
                raise ValueError("generators must be finite (no NaN or inf)")
        self._C = readonly(C)
        self._A = readonly(A)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_interval_matrix(cls, lo: Any, hi: Any) -> MatZonotope:
        """Return the interval matrix ``[lo, hi]`` as a matrix zonotope (exact).

        One generator per entry with ``lo < hi``: the generator has the half-width at that
        entry and zeros elsewhere.

        Parameters
        ----------
        lo, hi : array_like, shape (n, k)
            Entry-wise bounds with ``lo <= hi`` (the units of the matrix entries).

        Returns
        -------
        MatZonotope
            Centre ``(lo + hi) / 2``, shape (n, k), and h generators of shape (n, k), h the
            number of entries with ``lo < hi`` (at most n k).

        Raises
        ------
        ValueError
            On mismatched shapes, non-finite entries or ``lo > hi`` somewhere.
        TypeError
            If ``lo`` or ``hi`` is not numeric.

        Examples
        --------
        >>> M = MatZonotope.from_interval_matrix([[0.0, 1.0]], [[2.0, 1.0]])
        >>> M.center, M.n_generators
        (array([[1., 1.]]), 1)
        >>> M.generators          # half-width 1 at entry (0, 0); entry (0, 1) is fixed
        array([[[1., 0.]]])
        >>> lo, hi = M.interval_matrix()   # the conversion is exact
        >>> lo, hi
        (array([[0., 1.]]), array([[2., 1.]]))
        """
        lo_a = as_matrix(lo, "lo")
        hi_a = as_matrix(hi, "hi", rows=lo_a.shape[0], cols=lo_a.shape[1])
        if np.any(lo_a > hi_a):
            raise ValueError("lo must be <= hi entry-wise")
        rad = (hi_a - lo_a) / 2.0
        rows, cols = np.nonzero(rad > 0)
        A = np.zeros((rows.size, *lo_a.shape))
        A[np.arange(rows.size), rows, cols] = rad[rows, cols]
        return cls((lo_a + hi_a) / 2.0, A)

    # ------------------------------------------------------------------ properties
    @property
    def center(self) -> FloatArray:
        """Centre matrix C, shape (n, k)."""
        return self._C

    @property
    def generators(self) -> FloatArray:
        """Generator matrices stacked along the first axis, shape (h, n, k)."""
        return self._A

    @property
    def shape(self) -> tuple[int, int]:
        """Shape ``(n, k)`` of the matrices in the set."""
        return (int(self._C.shape[0]), int(self._C.shape[1]))

    @property
    def n_generators(self) -> int:
        """Number of generator matrices h."""
        return int(self._A.shape[0])

    # ------------------------------------------------------------------ algebra
    def __add__(self, other: Any) -> MatZonotope:
        """Return the Minkowski sum with a matrix zonotope, or the translation by a matrix."""
        if isinstance(other, MatZonotope):
            if other.shape != self.shape:
                raise ValueError(f"shape mismatch: {self.shape} vs {other.shape}")
            return MatZonotope(self._C + other._C, np.concatenate([self._A, other._A], axis=0))
        X = as_matrix(other, "other", rows=self.shape[0], cols=self.shape[1])
        return MatZonotope(self._C + X, self._A)

    __radd__ = __add__

    def __neg__(self) -> MatZonotope:
        """Return ``-M = {-X : X in M}`` (``<-C, A_i>``: the generators are symmetric)."""
        return MatZonotope(-self._C, self._A)

    def __sub__(self, other: Any) -> MatZonotope:
        """Return ``M + (-other)`` (Minkowski sum with the negated set, or a translation)."""
        if isinstance(other, MatZonotope):
            return self + (-other)
        return self + (-as_matrix(other, "other", rows=self.shape[0], cols=self.shape[1]))

    def __rsub__(self, other: Any) -> MatZonotope:
        """Return ``other - M`` for a matrix ``other``."""
        return (-self) + other

    def __mul__(self, s: Any) -> MatZonotope:
        """Return ``s M`` for a real scalar ``s`` (generators scaled by ``|s|`` suffice)."""
        if isinstance(s, bool) or not isinstance(s, (int, float, np.integer, np.floating)):
            return NotImplemented
        sv = float(s)
        if not np.isfinite(sv):
            raise ValueError(f"scalar must be finite, got {s}")
        return MatZonotope(sv * self._C, sv * self._A)

    __rmul__ = __mul__

    def __matmul__(self, other: Any) -> Any:
        """Return ``M @ other``: MatZonotope for a matrix, Zonotope for a vector or zonotope.

        A vector ``v`` (k,) gives the exact zonotope ``<C v, [A_1 v .. A_h v]>``; a matrix
        ``Y`` (k, r) the exact ``<C Y, A_i Y>``; a `Zonotope` the enclosure of `multiply`.
        """
        if isinstance(other, Zonotope):
            return self.multiply(other)
        if isinstance(other, MatZonotope):
            raise TypeError(
                "the product of two matrix zonotopes is not implemented; multiply by a "
                "matrix, a vector or a Zonotope"
            )
        k = self.shape[1]
        if np.ndim(other) == 1:
            v = as_float_array(other, "other")
            if v.shape != (k,) or not np.all(np.isfinite(v)):
                raise ValueError(f"other must be a finite vector of length {k}, got {v.shape}")
            return Zonotope(self._C @ v, (self._A @ v).T)
        Y = as_matrix(other, "other", rows=k)
        return MatZonotope(self._C @ Y, self._A @ Y)

    def __rmatmul__(self, other: Any) -> MatZonotope:
        """Return ``Y @ M = <Y C, Y A_i>`` (exact) for a matrix Y of shape (r, n)."""
        Y = as_matrix(other, "other", cols=self.shape[0])
        return MatZonotope(Y @ self._C, np.einsum("rn,hnk->hrk", Y, self._A))

    def multiply(self, Z: Zonotope, method: str = "generators") -> Zonotope:
        """Return a zonotope enclosing ``M Z = {X z : X in M, z in Z}``.

        With ``Z = <c, G>`` (p generators) every product is
        ``C c + C G xi + sum_i beta_i A_i c + sum_{i,j} beta_i xi_j A_i g_j`` with all factors
        in [-1, 1]. The first three terms are a zonotope; the bilinear terms have factors
        ``beta_i xi_j`` in [-1, 1] too, so treating each as an independent factor encloses
        them (the standard over-approximation, Althoff 2010, §3.2):

        * ``method="generators"``: ``<C c, [C G, A_1 c .. A_h c, A_i g_j (all i, j)]>``,
          ``p + h + h p`` generators (reduce the result to bound them);
        * ``method="box"``: the ``h p`` product generators are replaced by their box hull
          ``diag(sum_{i,j} |A_i g_j|)``, giving ``p + h + n`` generators (larger set).

        Both contain the true product set; "generators" is contained in "box". The result is
        exact when ``h = 0`` or ``p = 0``.

        Parameters
        ----------
        Z : Zonotope
            A zonotope in R^k (k = number of columns of the matrices).
        method : {"generators", "box"}

        Returns
        -------
        Zonotope
            In R^n. Cost O(h n k p).

        Raises
        ------
        TypeError
            If Z is not a Zonotope.
        ValueError
            On a dimension mismatch or an unknown method.

        Examples
        --------
        >>> import numpy as np
        >>> M = MatZonotope(np.eye(2), [0.1 * np.eye(2)])       # {s I : s in [0.9, 1.1]}
        >>> Z = Zonotope.box([1.0, 0.0], [0.5, 0.5])
        >>> M.multiply(Z).n_generators, M.multiply(Z, "box").n_generators
        (5, 5)
        >>> float(M.multiply(Z).support([1.0, 0.0]))
        1.65
        """
        if not isinstance(Z, Zonotope):
            raise TypeError(f"Z must be a Zonotope, got {type(Z).__name__}")
        n, k = self.shape
        if Z.dim != k:
            raise ValueError(f"Z must have dimension {k} (columns of the matrices), got {Z.dim}")
        if method not in PRODUCT_METHODS:
            raise ValueError(f"method must be one of {PRODUCT_METHODS}, got {method!r}")
        c, G = Z.center, Z.generators
        A = self._A
        parts = [self._C @ G, (A @ c).T]
        if A.shape[0] and G.shape[1]:
            prod = A @ G  # (h, n, p): product generator A_i g_j at [i, :, j]
            if method == "generators":
                parts.append(prod.transpose(1, 0, 2).reshape(n, -1))
            else:
                r = np.abs(prod).sum(axis=(0, 2))
                parts.append(np.diag(r)[:, r > 0])
        return Zonotope(self._C @ c, np.concatenate(parts, axis=1))

    # ------------------------------------------------------------------ queries
    def interval_matrix(self) -> IntervalMatrix:
        """Return the exact entry-wise hull ``C ± sum_i |A_i|`` (O(h n k)).

        Each bound is attained: entry ``(r, c)`` reaches its upper bound at
        ``beta_i = sign(A_i[r, c])``.

        Returns
        -------
        IntervalMatrix
            ``lo`` and ``hi``, each shape (n, k), read-only; unpacks as ``lo, hi``.

        Examples
        --------
        >>> import numpy as np
        >>> M = MatZonotope(np.zeros((1, 2)), [[[1.0, 2.0]], [[1.0, -1.0]]])
        >>> M.interval_matrix().hi
        array([[2., 3.]])
        >>> lo, hi = M.interval_matrix()
        >>> S = M.sample(200, rng=0)          # every sample lies within the bounds
        >>> bool(np.all((lo <= S) & (S <= hi)))
        True
        """
        r = np.abs(self._A).sum(axis=0)
        return IntervalMatrix(lo=readonly(self._C - r), hi=readonly(self._C + r))

    def sample(self, k: int, rng: Any = None, *, corners: float = 0.0) -> FloatArray:
        """Return ``k`` matrices ``C + sum_i beta_i A_i``, beta uniform in the box, (k, n, m).

        ``corners`` is the fraction of samples drawn at random corners
        ``beta in {-1, 1}^h`` (the extreme matrices matter most for soundness checks).

        Parameters
        ----------
        k : int
            Number of samples, >= 0.
        rng : numpy.random.Generator, int or None, optional
            Source of the factors beta (an int is a seed; None draws fresh entropy).
        corners : float, default 0
            Fraction in [0, 1] of the samples, taken first, that sit at corners
            (``round(corners * k)`` of them).

        Returns
        -------
        ndarray, shape (k, n, m)
            Sampled matrices, in the units of the centre.

        Raises
        ------
        ValueError
            If ``k < 0`` or ``corners`` is outside [0, 1].
        TypeError
            If ``k`` is not an int or ``rng`` is not a Generator, an int or None.

        Examples
        --------
        >>> import numpy as np
        >>> M = MatZonotope(np.eye(2), [np.ones((2, 2))])
        >>> M.sample(3, rng=0).shape
        (3, 2, 2)
        >>> S = M.sample(4, rng=0, corners=0.5)    # the first 2 are C + A or C - A
        >>> bool(np.all(np.abs(S[:2] - np.eye(2)) == 1.0))
        True
        """
        k = as_positive_int(k, "k", minimum=0)
        if isinstance(corners, bool) or not isinstance(corners, (int, float, np.floating)):
            raise TypeError(f"corners must be a number in [0, 1], got {type(corners).__name__}")
        if not 0.0 <= corners <= 1.0:
            raise ValueError(f"corners must be in [0, 1], got {corners}")
        gen = as_rng(rng)
        beta = gen.uniform(-1.0, 1.0, size=(k, self.n_generators))
        n_corner = int(round(corners * k))
        if n_corner:
            beta[:n_corner] = np.where(beta[:n_corner] >= 0, 1.0, -1.0)
        return np.asarray(self._C + np.einsum("sh,hnk->snk", beta, self._A))

    def contains(self, X: Any, tol: float = 1e-9) -> NDArray[np.bool_] | np.bool_:
        """Return whether each matrix lies in the matrix zonotope (one LP per matrix).

        ``X`` is inside iff ``min {||beta||_inf : sum_i beta_i A_i = X - C} <= 1``, the
        emptiness LP of `zonoreach.sets.emptiness` with the generators flattened to the
        columns of an ``(n k) x h`` matrix.

        Parameters
        ----------
        X : array_like, shape (n, k) or (s, n, k)
        tol : float
            Matrices with ``min ||beta||_inf <= 1 + tol`` are accepted (finite, ``>= 0``).

        Returns
        -------
        bool or ndarray of bool, shape (s,)

        Examples
        --------
        >>> import numpy as np
        >>> M = MatZonotope(np.zeros((2, 2)), [np.eye(2)])      # {s I : |s| <= 1}
        >>> bool(M.contains(0.5 * np.eye(2))), bool(M.contains(np.ones((2, 2))))
        (True, False)
        """
        tol = as_tolerance(tol, "tol")
        n, k = self.shape
        Xa = as_float_array(X, "X")
        single = Xa.ndim == 2
        if single:
            Xa = Xa.reshape(1, *Xa.shape)
        if Xa.ndim != 3 or Xa.shape[1:] != (n, k):
            raise ValueError(f"X must have shape ({n}, {k}) or (s, {n}, {k}), got {np.shape(X)}")
        if not np.all(np.isfinite(Xa)):
            raise ValueError("X must be finite (no NaN or inf)")
        D = (Xa - self._C).reshape(Xa.shape[0], n * k)
        if self.n_generators == 0:
            # A single matrix: equal to C up to rounding (relative to C's entries).
            scale = float(np.abs(self._C).max()) if self._C.size else 0.0
            inside = np.all(np.abs(D) <= tol * scale, axis=1)
        else:
            from zonoreach.sets.containment import _gauge_lps

            # One LP per matrix; the model is built once and only its right-hand side changes.
            res = _gauge_lps(self._A.reshape(self.n_generators, n * k).T, D)
            inside = np.array([r.v <= 1.0 + tol for r in res], dtype=bool)
        return inside[0] if single else inside

    def to_zonotope(self) -> Zonotope:
        """Return the set as a zonotope in R^(n k) of row-major flattened matrices (exact).

        Entry ``(r, c)`` becomes coordinate ``r k + c``, as ``C.reshape(-1)`` orders it;
        generator ``A_i`` becomes column i.

        Returns
        -------
        Zonotope
            Centre shape (n k,), generators shape (n k, h).

        Examples
        --------
        >>> import numpy as np
        >>> M = MatZonotope(np.eye(2), [[[0.1, 0.0], [0.0, 0.2]]])
        >>> Z = M.to_zonotope()
        >>> Z.center, Z.generators.T
        (array([1., 0., 0., 1.]), array([[0.1, 0. , 0. , 0.2]]))
        >>> bool(Z.contains(M.sample(1, rng=0)[0].reshape(-1)))
        True
        """
        n, k = self.shape
        return Zonotope(self._C.reshape(n * k), self._A.reshape(self.n_generators, n * k).T)

    # ------------------------------------------------------------------ dunder
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MatZonotope):
            return NotImplemented
        return bool(np.array_equal(self._C, other._C) and np.array_equal(self._A, other._A))

    def __hash__(self) -> int:
        return hash((self._C.tobytes(), self._A.tobytes(), self._A.shape))

    def __repr__(self) -> str:
        return f"MatZonotope(shape={self.shape}, generators={self.n_generators})"

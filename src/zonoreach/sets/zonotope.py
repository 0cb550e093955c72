"""Zonotopes ``<c, G> = {c + G xi : ||xi||_inf <= 1}``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    FloatArray,
    as_matrix,
    as_points,
    as_positive_int,
    as_real_scalar,
    as_rng,
    as_vector,
    readonly,
)
from zonoreach.sets._geometry import edge_normals, zonotope_polygon
from zonoreach.sets.interval import Interval
from zonoreach.sets.reduction import reduce_generators

if TYPE_CHECKING:
    from zonoreach.sets.conzonotope import ConZonotope

__all__ = ["Zonotope"]


def _directions(d: Any, dim: int) -> tuple[FloatArray, bool]:
    return as_points(d, "d", dim)


class _AffineSet:
    """Centre/generator storage and the 2-D drawing shared by Zonotope and ConZonotope."""

    __slots__ = ("_c", "_G")
    # Make `ndarray @ Z` and `ndarray + Z` defer to our reflected operators.
    __array_ufunc__ = None
    _c: FloatArray
    _G: FloatArray

    @property
    def center(self) -> FloatArray:
        """Centre c, shape (n,)."""
        return self._c

    @property
    def generators(self) -> FloatArray:
        """Generator matrix G, shape (n, p)."""
        return self._G

    @property
    def dim(self) -> int:
        """Dimension n of the ambient space."""
        return int(self._c.shape[0])

    @property
    def n_generators(self) -> int:
        """Number of generators p."""
        return int(self._G.shape[1])

    def vertices(self) -> FloatArray:  # pragma: no cover - overridden
        raise NotImplementedError

    def _require_2d(self, what: str) -> None:
        if self.dim != 2:
            raise ValueError(f"{what} needs a 2-D set, this one has dimension {self.dim}")

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """Draw the 2-D set with matplotlib and return the artist.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Defaults to the current axes.
        **kwargs
            Passed to `matplotlib.patches.Polygon` (e.g. ``color``, ``alpha``, ``label``).
        """
        from zonoreach.sets.plotting import plot_polygon

        self._require_2d("plot")
        return plot_polygon(self.vertices(), ax=ax, **kwargs)

    def _repr_svg_(self) -> str | None:
        if self.dim != 2:
            return None
        from zonoreach.sets.plotting import polygon_svg

        return polygon_svg(self.vertices())


class Zonotope(_AffineSet):
    """Zonotope ``<c, G> = {c + G xi : xi in [-1, 1]^p}``.

    Parameters
    ----------
    center : array_like, shape (n,)
        Centre c.
    generators : array_like, shape (n, p)
        Generator matrix G; ``p = 0`` (shape ``(n, 0)``) is a single point.

    Raises
    ------
    ValueError
        On wrong shapes or non-finite entries (the message names the argument).

    Examples
    --------
    >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
    >>> Z
    Zonotope(dim=2, generators=2)
    >>> Z.support([1.0, 0.0])
    1.5
    >>> (Z + [1.0, 1.0]).center
    array([1., 1.])
    """

    __slots__ = ()

    def __init__(self, center: Any, generators: Any) -> None:
        c = _as_center(center)
        G = as_float_array_2d(generators, c.shape[0])
        self._c = readonly(c)
        self._G = readonly(G)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def _trusted(cls, center: FloatArray, generators: FloatArray) -> Zonotope:
        """Return a zonotope from arrays already validated by the caller (no checks).

        For hot paths inside the library (reach recursions): ``center`` (n,) and
        ``generators`` (n, p) must be finite float64; both are made read-only here.
        """
        Z = object.__new__(cls)
        c = np.array(center, dtype=float)
        c.setflags(write=False)
        G = generators
        if G.flags.writeable:
            G = G.copy()
            G.setflags(write=False)
        Z._c, Z._G = c, G
        return Z

    @classmethod
    def _view(cls, center: FloatArray, generators: FloatArray) -> Zonotope:
        """Return a zonotope made of the caller's arrays themselves (no checks, no copies).

        For reach outputs that are finite float64 and already read-only (``center`` (n,),
        ``generators`` (n, p), e.g. views of one tube buffer): the set shares their memory.
        """
        Z = object.__new__(cls)
        Z._c, Z._G = center, generators
        return Z

    @classmethod
    def box(cls, center: Any, halfwidth: Any) -> Zonotope:
        """Return the axis-aligned box ``<center, diag(halfwidth)>`` (zero widths dropped).

        Parameters
        ----------
        center : array_like, shape (n,)
            Centre of the box.
        halfwidth : array_like, shape (n,)
            Half-widths, ``>= 0``; a zero width adds no generator.

        Returns
        -------
        Zonotope
            Dimension n, one generator per positive half-width.

        Raises
        ------
        ValueError
            If a half-width is negative, the shapes differ, or an entry is not finite.

        Examples
        --------
        >>> B = Zonotope.box([1.0, 2.0], [0.5, 0.0])
        >>> B.n_generators, B.interval()
        (1, Interval(dim=2, lo=[0.5, 2.0], hi=[1.5, 2.0]))
        """
        c = as_vector(center, "center")
        h = as_vector(halfwidth, "halfwidth", c.shape[0])
        if np.any(h < 0):
            raise ValueError("halfwidth must be >= 0")
        return cls(c, np.diag(h)[:, h > 0])

    @classmethod
    def from_interval(cls, lo: Any, hi: Any) -> Zonotope:
        """Return the box ``[lo, hi]`` as a zonotope.

        Parameters
        ----------
        lo, hi : array_like, shape (n,)
            Lower and upper corners, ``lo <= hi``.

        Returns
        -------
        Zonotope
            Centre ``(lo + hi) / 2`` and diagonal generators ``(hi - lo) / 2``.

        Raises
        ------
        ValueError
            If ``lo > hi`` somewhere, the shapes differ, or an entry is not finite.

        Examples
        --------
        >>> Z = Zonotope.from_interval([0.0, 0.0], [2.0, 1.0])
        >>> Z.center, Z.area()
        (array([1. , 0.5]), 2.0)
        """
        return Interval(lo, hi).to_zonotope()

    @classmethod
    def point(cls, x: Any) -> Zonotope:
        """Return the single point ``x`` as a zonotope with no generators.

        Parameters
        ----------
        x : array_like, shape (n,)
            The point.

        Returns
        -------
        Zonotope
            ``<x, G>`` with G of shape (n, 0).

        Examples
        --------
        >>> P = Zonotope.point([1.0, 2.0])
        >>> P.n_generators, P.support([1.0, 1.0])
        (0, 3.0)
        """
        c = _as_center(x, "x")
        return cls(c, np.zeros((c.shape[0], 0)))

    # ------------------------------------------------------------------ algebra
    def __add__(self, other: Any) -> Any:
        """Minkowski sum with a zonotope (generators concatenated) or translation by a vector."""
        from zonoreach.sets.conzonotope import ConZonotope

        if isinstance(other, ConZonotope):
            return other + self
        if isinstance(other, Zonotope):
            _same_dim(self, other)
            return Zonotope(self._c + other._c, np.concatenate([self._G, other._G], axis=1))
        if isinstance(other, Interval):
            return self + other.to_zonotope()
        v = as_vector(other, "other", self.dim)
        return Zonotope(self._c + v, self._G)

    __radd__ = __add__

    def __sub__(self, other: Any) -> Any:
        """Translate by ``-other`` (vector), or Minkowski sum with ``-other`` (set)."""
        if isinstance(other, (Zonotope, Interval)) or hasattr(other, "generators"):
            return self + (-other)
        return self + (-as_vector(other, "other", self.dim))

    def __neg__(self) -> Zonotope:
        """Return ``-Z = <-c, G>`` (a zonotope is symmetric about its centre)."""
        return Zonotope(-self._c, self._G)

    def __rmatmul__(self, M: Any) -> Zonotope:
        """Return the linear map ``M Z = <M c, M G>`` for M of shape (k, n)."""
        Mm = as_matrix(M, "M", cols=self.dim)
        return Zonotope(Mm @ self._c, Mm @ self._G)

    def linear_map(self, M: Any) -> Zonotope:
        """Return ``M Z = <M c, M G>`` (same as ``M @ Z``).

        Parameters
        ----------
        M : array_like, shape (k, n)
            Linear map.

        Returns
        -------
        Zonotope
            Dimension k, same number of generators. Cost O(k n p).

        Raises
        ------
        ValueError
            If ``M`` is not a matrix with n columns.

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
        >>> Z.linear_map([[2.0, 0.0], [0.0, 1.0]]).support([1.0, 0.0])
        3.0
        """
        return self.__rmatmul__(M)

    def cartesian(self, other: Zonotope) -> Zonotope:
        """Return the cartesian product ``Z x W = <[c; c_W], blkdiag(G, G_W)>``.

        Parameters
        ----------
        other : Zonotope or ConZonotope
            Set of dimension m; a ConZonotope gives a ConZonotope product.

        Returns
        -------
        Zonotope
            Dimension n + m with ``p + p_W`` generators.

        Raises
        ------
        TypeError
            If ``other`` is not a Zonotope or ConZonotope.

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
        >>> W = Z.cartesian(Zonotope.box([3.0], [0.5]))
        >>> W.dim, W.interval()
        (3, Interval(dim=3, lo=[-1.5, -1.0, 2.5], hi=[1.5, 1.0, 3.5]))
        """
        from zonoreach.sets.conzonotope import ConZonotope

        if isinstance(other, ConZonotope):
            return self.to_conzonotope().cartesian(other)  # type: ignore[return-value]
        if not isinstance(other, Zonotope):
            raise TypeError(f"other must be a Zonotope, got {type(other).__name__}")
        G = np.zeros((self.dim + other.dim, self.n_generators + other.n_generators))
        G[: self.dim, : self.n_generators] = self._G
        G[self.dim :, self.n_generators :] = other._G
        return Zonotope(np.concatenate([self._c, other._c]), G)

    def __and__(self, other: Any) -> ConZonotope:
        """Return the intersection as a ConZonotope (Scott et al. 2016)."""
        return self.to_conzonotope() & other

    def intersect_halfspace(self, h: Any, f: float) -> ConZonotope:
        """Return ``Z ∩ {x : h . x <= f}`` as a ConZonotope.

        Parameters
        ----------
        h : array_like, shape (n,)
            Normal of the halfspace.
        f : float
            Offset: points with ``h . x <= f`` are kept.

        Returns
        -------
        ConZonotope
            One extra generator and one equality constraint (exact intersection).

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
        >>> C = Z.intersect_halfspace([1.0, 0.0], 0.0)
        >>> round(C.support([1.0, 0.0]), 6), round(C.support([-1.0, 0.0]), 6)
        (0.0, 1.5)
        """
        return self.to_conzonotope().intersect_halfspace(h, f)

    # ------------------------------------------------------------------ queries
    def support(self, d: Any) -> Any:
        """Return the support function ``h(d) = d . c + ||G^T d||_1``.

        Parameters
        ----------
        d : array_like, shape (n,) or (k, n)
            Direction(s); need not be unit length.

        Returns
        -------
        float, or ndarray of shape (k,)
            Cost O(k n p).

        Raises
        ------
        ValueError
            If ``d`` has the wrong shape or non-finite entries.

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
        >>> Z.support([1.0, 1.0])
        2.5
        >>> Z.support([[1.0, 0.0], [0.0, -1.0]])
        array([1.5, 1. ])
        """
        D, single = _directions(d, self.dim)
        h = D @ self._c + np.abs(D @ self._G).sum(axis=1)
        return float(h[0]) if single else h

    def support_point(self, d: Any) -> FloatArray:
        """Return a point ``c + G sign(G^T d)`` attaining the support in direction(s) ``d``.

        Parameters
        ----------
        d : array_like, shape (n,) or (k, n)
            Direction(s).

        Returns
        -------
        ndarray, shape (n,) or (k, n)
            One maximiser of ``d . x`` over the set per direction; cost O(k n p).

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
        >>> x = Z.support_point([1.0, 1.0])
        >>> x, float(x.sum()) == Z.support([1.0, 1.0])
        (array([1.5, 1. ]), True)
        """
        D, single = _directions(d, self.dim)
        X = self._c + np.sign(D @ self._G) @ self._G.T
        return X[0] if single else X

    def interval(self) -> Interval:
        """Return the box hull ``c ± sum_j |G[:, j]|`` (exact, O(n p)).

        Returns
        -------
        Interval
            The smallest axis-aligned box containing the zonotope, dimension n.

        Examples
        --------
        >>> Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]]).interval()
        Interval(dim=2, lo=[-1.5, -1.0], hi=[1.5, 1.0])
        """
        r = np.abs(self._G).sum(axis=1)
        return Interval(self._c - r, self._c + r)

    def project(self, dims: Sequence[int]) -> Zonotope:
        """Return the projection onto the coordinates ``dims`` (rows of c and G).

        Parameters
        ----------
        dims : sequence of int
            Coordinates to keep, each in ``[0, n)``, in the order given.

        Returns
        -------
        Zonotope
            Dimension ``len(dims)``, same generators count.

        Raises
        ------
        ValueError
            If ``dims`` is empty, not integer, or out of range.

        Examples
        --------
        >>> Z = Zonotope([1.0, 2.0, 3.0], [[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
        >>> Z.project([2, 0]).interval()
        Interval(dim=2, lo=[1.0, 0.0], hi=[5.0, 2.0])
        """
        idx = _dims(dims, self.dim)
        return Zonotope(self._c[idx], self._G[idx])

    def reduce(self, method: str = "girard", order: float = 1.0) -> Zonotope:
        """Return an enclosing zonotope with at most ``order * n`` generators.

        See `zonoreach.sets.reduction.reduce_generators` for the methods
        (``"girard"``, ``"pca"``, ``"combastel"``); all are outer approximations.

        Parameters
        ----------
        method : {"girard", "pca", "combastel"}
            Reduction method.
        order : float
            Target order ``>= 1``: at most ``floor(order * n)`` generators are kept
            (unchanged if there are already that few).

        Returns
        -------
        Zonotope
            An enclosure of this zonotope with the same centre.

        Raises
        ------
        ValueError
            If ``method`` is unknown or ``order`` is below 1.

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.0, 1.0, 0.5], [0.0, 1.0, 1.0, -0.5]])
        >>> R = Z.reduce("girard", 1.0)
        >>> R.n_generators, bool(R.contains(Z.vertices()).all())
        (2, True)
        """
        return Zonotope(self._c, reduce_generators(self._G, method, order))

    def contains(self, points: Any, tol: float = 1e-9) -> NDArray[np.bool_] | np.bool_:
        """Return whether each point lies in the zonotope.

        A point ``x`` is inside iff ``min {||xi||_inf : G xi = x - c} <= 1``. In 2-D this is
        decided exactly and vectorised by the gauge over all facet normals; in other
        dimensions by one LP per point (the LP matrix is built once).

        Parameters
        ----------
        points : array_like, shape (n,) or (k, n)
        tol : float
            Relative slack (finite, ``> -1``; negative shrinks the set): points of
            ``<c, (1 + tol) G>`` are accepted, plus ``tol (||c||_inf + max_i sum_j
            |G_ij|)`` in flat directions (the size of the numbers involved, so the test
            does not depend on the units).

        Returns
        -------
        bool or ndarray of bool, shape (k,)

        Raises
        ------
        ValueError
            If ``points`` has the wrong shape or non-finite entries, or ``tol`` is not a
            finite number ``> -1``.
        TypeError
            If ``points`` is not real (complex, boolean, strings) or ``tol`` not a number.

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
        >>> Z.contains([[0.0, 0.0], [2.0, 0.0], [1.5, 1.0]])
        array([ True, False,  True])
        >>> bool(Z.contains([0.4, -0.9]))
        True
        """
        tol = as_real_scalar(tol, "tol")
        if tol <= -1.0:
            raise ValueError(f"tol must be > -1 (a negative tol shrinks the set), got {tol}")
        P, single = as_points(points, "points", self.dim)
        D = P - self._c
        size = float(np.abs(self._c).max(initial=0.0))
        size += float(np.abs(self._G).sum(axis=1).max(initial=0.0))
        if self.dim == 2:
            N = edge_normals(self._G)
            num = np.abs(D @ N.T)
            den = np.abs(N @ self._G).sum(axis=1)
            inside = np.all(num <= (1.0 + tol) * den + tol * size, axis=1)
        elif self.n_generators == 0:
            inside = np.all(np.abs(D) <= tol * size, axis=1)
        else:
            from zonoreach.sets.emptiness import EmptinessLP

            lp = EmptinessLP(self._G, tol=max(tol, 1e-15))
            # One LP per point: each is an independent feasibility question. A point is
            # outside only when a certificate proves it (within the tolerance).
            inside = np.array([not lp.solve(row).empty for row in D], dtype=bool)
        return inside[0] if single else inside

    def sample(self, k: int, rng: Any = None, *, corners: float = 0.0) -> FloatArray:
        """Return ``k`` points ``c + G xi`` with ``xi`` uniform in the unit box, shape (k, n).

        The points are uniform in the factor space, not in the set. ``corners`` is the
        fraction of points drawn at random corners ``xi in {-1, 1}^p`` (useful for
        soundness checks, where extreme points matter most).

        Parameters
        ----------
        k : int
            Number of points, ``>= 0``.
        rng : numpy.random.Generator, int or None
            Random generator or seed.
        corners : float
            Fraction in ``[0, 1]`` of points drawn at corners of the factor box.

        Returns
        -------
        ndarray, shape (k, n)
            Sampled points, all in the set.

        Raises
        ------
        ValueError
            If ``k < 0`` or ``corners`` is outside ``[0, 1]``.
        TypeError
            If ``rng`` is not a Generator, an int or None.

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
        >>> P = Z.sample(50, rng=0, corners=0.2)
        >>> P.shape, bool(Z.contains(P).all())
        ((50, 2), True)
        """
        k = as_positive_int(k, "k", minimum=0)
        corners = as_real_scalar(corners, "corners")
        if not 0.0 <= corners <= 1.0:
            raise ValueError(f"corners must be in [0, 1], got {corners}")
        gen = as_rng(rng)
        xi = gen.uniform(-1.0, 1.0, size=(k, self.n_generators))
        n_corner = int(round(corners * k))
        if n_corner:
            xi[:n_corner] = np.sign(xi[:n_corner])
        return np.asarray(self._c + xi @ self._G.T)

    def vertices(self) -> FloatArray:
        """Return the exact vertices of a 2-D zonotope, counter-clockwise, shape (q, 2).

        O(p log p): the edges are the generators sorted by angle.

        Returns
        -------
        ndarray, shape (q, 2)
            Vertices, counter-clockwise; ``q <= 2 p``.

        Raises
        ------
        ValueError
            If the zonotope is not 2-D.

        Examples
        --------
        >>> Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]]).vertices()
        array([[-1.5, -1. ],
               [ 0.5, -1. ],
               [ 1.5,  1. ],
               [-0.5,  1. ]])
        """
        self._require_2d("vertices")
        return zonotope_polygon(self._c, self._G)

    def area(self) -> float:
        """Return the area of a 2-D zonotope, ``4 sum_{i<j} |det(g_i, g_j)|`` (exact, O(p^2)).

        Errors as in `vertices` (the zonotope is not 2-D).

        Returns
        -------
        float
            Area in squared units of the coordinates.

        Examples
        --------
        >>> Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]]).area()
        4.0
        """
        self._require_2d("area")
        G = self._G
        cross = np.abs(np.outer(G[0], G[1]) - np.outer(G[1], G[0]))
        return float(4.0 * np.triu(cross, 1).sum())

    def contains_zonotope(self, inner: Zonotope, method: str = "auto") -> Any:
        """Return a `ContainmentResult` saying whether ``inner`` lies in this zonotope.

        See `zonoreach.sets.containment.contains_zonotope` (exact in 2-D by vertices;
        the Sadraddini-Tedrake LP, sufficient only, in general).
        """
        from zonoreach.sets.containment import contains_zonotope

        return contains_zonotope(self, inner, method=method)

    def to_conzonotope(self) -> ConZonotope:
        """Return the same set as a ConZonotope with no constraints.

        Returns
        -------
        ConZonotope
            Same centre and generators, constraint matrix of shape (0, p).

        Examples
        --------
        >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
        >>> C = Z.to_conzonotope()
        >>> C.n_constraints, C.support([1.0, 1.0]) == Z.support([1.0, 1.0])
        (0, True)
        """
        from zonoreach.sets.conzonotope import ConZonotope

        return ConZonotope(self._c, self._G, np.zeros((0, self.n_generators)), np.zeros(0))

    def is_empty(self) -> bool:
        """Return False: a zonotope always contains its centre.

        Returns
        -------
        bool
            Always ``False``.

        Examples
        --------
        >>> Zonotope.point([0.0, 0.0]).is_empty()
        False
        """
        return False

    # ------------------------------------------------------------------ dunder
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Zonotope):
            return NotImplemented
        return bool(np.array_equal(self._c, other._c) and np.array_equal(self._G, other._G))

    def __hash__(self) -> int:
        return hash((self._c.tobytes(), self._G.tobytes(), self._G.shape))

    def __repr__(self) -> str:
        return f"Zonotope(dim={self.dim}, generators={self.n_generators})"


def as_float_array_2d(generators: Any, n: int) -> FloatArray:
    """Return generators as an (n, p) array, accepting an empty list for p = 0."""
    if isinstance(generators, (list, tuple)) and len(generators) == 0:
        return np.zeros((n, 0))
    G = as_matrix(generators, "generators")
    if G.shape[0] != n:
        raise ValueError(f"generators must have {n} rows (the length of center), got {G.shape[0]}")
    return G


def _as_center(x: Any, name: str = "center") -> FloatArray:
    """Return a set's centre: a finite real vector of length >= 1."""
    c = as_vector(x, name)
    if c.shape[0] == 0:
        raise ValueError(f"{name} must have at least one coordinate, got an empty vector")
    return c


def _same_dim(a: _AffineSet, b: _AffineSet) -> None:
    if a.dim != b.dim:
        raise ValueError(f"dimension mismatch: {a.dim} vs {b.dim}")


def _dims(dims: Sequence[int], n: int) -> NDArray[np.intp]:
    idx = np.asarray(dims)
    if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"dims must be a non-empty sequence of integers, got {dims!r}")
    if np.any(idx < 0) or np.any(idx >= n):
        raise ValueError(f"dims must lie in [0, {n}), got {idx.tolist()}")
    if np.unique(idx).size != idx.size:
        raise ValueError(f"dims must be distinct coordinates, got {idx.tolist()}")
    return idx.astype(np.intp)

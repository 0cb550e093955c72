"""Axis-aligned boxes ``[lo, hi]``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import FloatArray, as_points, as_tolerance, as_vector, readonly

if TYPE_CHECKING:
    from zonoreach.sets.zonotope import Zonotope

__all__ = ["Interval"]


class Interval:
    """Box ``{x : lo <= x <= hi}`` in R^n.

    Parameters
    ----------
    lo, hi : array_like, shape (n,)
        Lower and upper bounds; ``lo <= hi`` element-wise, all finite.

    Raises
    ------
    ValueError
        If the shapes differ, a bound is not finite, or ``lo > hi`` somewhere.

    Examples
    --------
    >>> box = Interval([0.0, -1.0], [2.0, 1.0])
    >>> box.center, box.radius
    (array([1., 0.]), array([1., 1.]))
    >>> bool(box.contains([1.5, 0.5]))
    True
    """

    __slots__ = ("_lo", "_hi")
    __array_ufunc__ = None

    def __init__(self, lo: Any, hi: Any) -> None:
        lo_a = as_vector(lo, "lo")
        if lo_a.shape[0] == 0:
            raise ValueError("lo must have at least one coordinate, got an empty vector")
        hi_a = as_vector(hi, "hi", lo_a.shape[0])
        if np.any(lo_a > hi_a):
            bad = int(np.argmax(lo_a > hi_a))
            raise ValueError(
                f"lo must be <= hi element-wise (index {bad}: {lo_a[bad]} > {hi_a[bad]})"
            )
        self._lo = readonly(lo_a)
        self._hi = readonly(hi_a)

    @property
    def lo(self) -> FloatArray:
        """Lower bounds, shape (n,)."""
        return self._lo

    @property
    def hi(self) -> FloatArray:
        """Upper bounds, shape (n,)."""
        return self._hi

    @property
    def dim(self) -> int:
        """Dimension n."""
        return int(self._lo.shape[0])

    @property
    def center(self) -> FloatArray:
        """Midpoint ``(lo + hi) / 2``, shape (n,)."""
        return (self._lo + self._hi) / 2.0

    @property
    def radius(self) -> FloatArray:
        """Half-widths ``(hi - lo) / 2``, shape (n,)."""
        return (self._hi - self._lo) / 2.0

    def volume(self) -> float:
        """Return the Lebesgue measure ``prod(hi - lo)``.

        Returns
        -------
        float
            Volume in the product of the coordinates' units (0 for a flat box).

        Examples
        --------
        >>> Interval([0.0, -1.0], [2.0, 1.0]).volume(), Interval([0.0, 1.0], [2.0, 1.0]).volume()
        (4.0, 0.0)
        """
        return float(np.prod(self._hi - self._lo))

    def to_zonotope(self) -> Zonotope:
        """Return the box as a zonotope ``<center, diag(radius)>`` (zero widths dropped).

        Returns
        -------
        Zonotope
            Dimension n, one generator per coordinate of positive width.

        Examples
        --------
        >>> Z = Interval([0.0, 1.0], [2.0, 1.0]).to_zonotope()
        >>> Z.n_generators, Z.interval() == Interval([0.0, 1.0], [2.0, 1.0])
        (1, True)
        """
        from zonoreach.sets.zonotope import Zonotope

        r = self.radius
        keep = r > 0
        return Zonotope(self.center, np.diag(r)[:, keep])

    def contains(self, points: Any, tol: float = 1e-9) -> NDArray[np.bool_] | np.bool_:
        """Return whether each point lies in the box (within ``tol``).

        Parameters
        ----------
        points : array_like, shape (n,) or (k, n)
        tol : float
            Relative slack (finite, ``>= 0``): bound ``i`` is widened by
            ``tol max(|lo_i|, |hi_i|)``, so the test does not depend on the units.

        Returns
        -------
        bool or ndarray of bool, shape (k,)

        Raises
        ------
        ValueError
            If ``points`` has the wrong shape or non-finite entries.

        Examples
        --------
        >>> Interval([0.0, -1.0], [2.0, 1.0]).contains([[1.0, 0.0], [2.5, 0.0]])
        array([ True, False])
        """
        tol = as_tolerance(tol, "tol")
        pts, single = as_points(points, "points", self.dim)
        slack = tol * np.maximum(np.abs(self._lo), np.abs(self._hi))
        inside = np.all((pts >= self._lo - slack) & (pts <= self._hi + slack), axis=1)
        return inside[0] if single else inside

    def support(self, d: Any) -> float:
        """Return ``max_{x in box} d . x = d . center + |d| . radius``.

        Parameters
        ----------
        d : array_like, shape (n,)
            Direction; need not be unit length.

        Returns
        -------
        float
            The support value, O(n).

        Raises
        ------
        ValueError
            If ``d`` has the wrong shape or non-finite entries.

        Examples
        --------
        >>> Interval([0.0, -1.0], [2.0, 1.0]).support([1.0, -1.0])
        3.0
        """
        dv = as_vector(d, "d", self.dim)
        return float(dv @ self.center + np.abs(dv) @ self.radius)

    def __add__(self, other: Any) -> Interval:
        if isinstance(other, Interval):
            if other.dim != self.dim:
                raise ValueError(f"dimension mismatch: {self.dim} vs {other.dim}")
            return Interval(self._lo + other._lo, self._hi + other._hi)
        v = as_vector(other, "other", self.dim)
        return Interval(self._lo + v, self._hi + v)

    __radd__ = __add__

    def __and__(self, other: Interval) -> Interval | None:
        """Return the intersection box, or None when the boxes are disjoint."""
        if not isinstance(other, Interval):
            return NotImplemented
        lo = np.maximum(self._lo, other._lo)
        hi = np.minimum(self._hi, other._hi)
        if np.any(lo > hi):
            return None
        return Interval(lo, hi)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Interval):
            return NotImplemented
        return bool(np.array_equal(self._lo, other._lo) and np.array_equal(self._hi, other._hi))

    def __hash__(self) -> int:
        return hash((self._lo.tobytes(), self._hi.tobytes()))

    def __repr__(self) -> str:
        return f"Interval(dim={self.dim}, lo={self._lo.tolist()}, hi={self._hi.tolist()})"

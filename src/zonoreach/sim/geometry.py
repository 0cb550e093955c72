"""Planar geometry of the simulator: convex polygon obstacles and the footprint polygon.

Every obstacle is a convex polygon (vertices counter-clockwise, shape (k, 2)); an
axis-aligned box is a polygon that also remembers its centre and half-widths. `Obstacle`
gives exact signed distances and support values in plain numpy (the ground truth that
`zonoreach.sim.world.World` builds on) and converts to the sets the filter reasons with
(`Obstacle.to_zonotope`, `Obstacle.to_conzonotope`, `Obstacle.inflated`).
`footprint_zonotope` is the regular polygon that replaces the robot's footprint disk.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    as_matrix,
    as_nonnegative_float,
    as_points,
    as_positive_int,
    as_vector,
    readonly,
)
from zonoreach.sets import ConZonotope, Zonotope

__all__ = ["Obstacle", "footprint_zonotope"]

FloatArray = NDArray[np.float64]


#: Points are processed in blocks of this many rows so that the (points x edges) work
#: arrays stay small (a few MB) however many points are queried.
_BLOCK = 4096


def footprint_zonotope(radius: float, n_generators: int = 4, center: Any = (0.0, 0.0)) -> Zonotope:
    """Return a regular ``2q``-gon zonotope that contains the disk of the given radius.

    The zonotope has ``q = n_generators`` generators of equal length ``L`` at angles
    ``pi j / q`` (j = 0..q-1). Such a zonotope is a regular ``2q``-gon whose edges are
    the translates of ``2 g_j`` (side ``2 L``), so its inradius (apothem) is
    ``L cot(pi / (2q))``. Containing the disk needs inradius ``>= r``, hence
    ``L = r tan(pi / (2q))``; the polygon's circumradius, its largest overshoot beyond the
    disk, is then ``r / cos(pi / (2q))`` (8.2 % for q = 4, 2.0 % for q = 8). q = 2 gives
    the square of half-width r. L is rounded up by a relative 1e-12 so that the
    containment also holds in floating point. Cost: O(q).

    Parameters
    ----------
    radius : float
        Disk radius r >= 0 (m). ``r = 0`` gives a point (no generators).
    n_generators : int, default 4
        Number of generators q >= 2.
    center : array_like, shape (2,), default (0, 0)
        Centre of the disk (m).

    Returns
    -------
    Zonotope
        2-D zonotope with q generators (0 if ``radius == 0``).

    Raises
    ------
    TypeError, ValueError
        If ``radius`` is negative or not a number, ``n_generators < 2`` or ``center`` is
        not a finite 2-vector.

    Examples
    --------
    >>> Z = footprint_zonotope(0.1, 2)
    >>> Z.generators
    array([[0.1, 0. ],
           [0. , 0.1]])
    >>> float(Z.support([1.0, 0.0])) >= 0.1
    True
    """
    r = as_nonnegative_float(radius, "radius")
    q = as_positive_int(n_generators, "n_generators", minimum=2)
    c = as_vector(center, "center", 2)
    if r == 0.0:
        return Zonotope(c, np.zeros((2, 0)))
    theta = np.pi * np.arange(q) / q
    # Rounded up by 1e-12 relative: tan(pi/4) evaluates to 1 - 1 ulp, and the disk
    # must be contained in floating point too.
    length = r * np.tan(np.pi / (2 * q)) * (1.0 + 1e-12)
    U = np.vstack([np.cos(theta), np.sin(theta)])
    # Snap the cos(pi/2)-style rounding residue so axis generators are exactly axis-aligned.
    U[np.abs(U) < 1e-15] = 0.0
    return Zonotope(c, length * U)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Return the z-component of the 2-D cross product of the last axes."""
    return np.asarray(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])


def _convex_ccw(points: Any, name: str) -> FloatArray:
    """Return the vertices of a strictly convex polygon, counter-clockwise, shape (k, 2).

    The input may be in any order. Vertices are sorted by angle around their mean (an
    interior point of any non-degenerate convex polygon); collinear vertices are dropped;
    a reflex turn after sorting means the points are not in convex position.
    """
    V = as_matrix(points, name, cols=2)
    if V.shape[0] < 3:
        raise ValueError(f"{name} must have at least 3 vertices, got {V.shape[0]}")
    scale = float(np.max(np.ptp(V, axis=0)))
    if scale == 0.0:
        raise ValueError(f"{name} is degenerate (all vertices coincide)")
    m = V.mean(axis=0)
    V = V[np.argsort(np.arctan2(V[:, 1] - m[1], V[:, 0] - m[0]), kind="stable")]
    edges = np.roll(V, -1, axis=0) - V
    if np.any(np.hypot(edges[:, 0], edges[:, 1]) <= 1e-12 * scale):
        raise ValueError(f"{name} contains duplicate vertices")
    # Turn at vertex i is between the incoming edge i-1 and the outgoing edge i.
    turn = _cross(np.roll(edges, 1, axis=0), edges)
    tol = 1e-10 * scale**2
    if np.any(turn < -tol):
        raise ValueError(f"{name} is not convex (a vertex lies inside the hull of the others)")
    V = V[turn > tol]
    if V.shape[0] < 3:
        raise ValueError(f"{name} is degenerate (all vertices are collinear)")
    return V


def _fields_equal(a: Any, b: Any) -> bool:
    """Return whether two dataclass instances have equal fields (arrays compared exactly)."""
    if type(a) is not type(b):
        return False
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


def _fields_hash(a: Any) -> int:
    """Return a hash consistent with `_fields_equal`."""
    parts = []
    for f in dataclasses.fields(a):
        x = getattr(a, f.name)
        parts.append((x.shape, x.tobytes()) if isinstance(x, np.ndarray) else x)
    return hash(tuple(parts))


_C = TypeVar("_C", bound=type)


def _field_equality(*, hashable: bool) -> Any:
    """Class decorator: ``==`` by fields (`_fields_equal`) against instances of the class,
    and a matching hash (`_fields_hash`) if ``hashable``, else none (unhashable)."""

    def decorate(cls: _C) -> _C:
        def __eq__(self: Any, other: object) -> bool:
            if not isinstance(other, cls):
                return NotImplemented
            return _fields_equal(self, other)

        cls.__eq__ = __eq__  # type: ignore[assignment]
        cls.__hash__ = _fields_hash if hashable else None  # type: ignore[assignment]
        return cls

    return decorate


@_field_equality(hashable=True)
@dataclass(frozen=True, eq=False)
class Obstacle:
    """A static convex polygon obstacle in the plane.

    Build one with `Obstacle.box` or `Obstacle.polygon`; the constructor validates and
    normalises the vertices in the same way.

    Parameters
    ----------
    vertices : array_like, shape (k, 2)
        Vertices (m) of a convex polygon, in any order. They are stored sorted
        counter-clockwise, read-only, with collinear vertices removed.
    kind : {"polygon", "box"}, default "polygon"
        ``"box"`` marks an axis-aligned rectangle; it converts to a plain `Zonotope`.
    name : str, default ""
        Label used in plots and reports.

    Raises
    ------
    ValueError
        If the vertices are not finite, fewer than 3, not in convex position, degenerate
        (zero area, duplicates), or ``kind == "box"`` but they are not an axis-aligned
        rectangle.

    Examples
    --------
    >>> box = Obstacle.box([1.0, 0.0], [0.5, 0.25])
    >>> box.vertices
    array([[ 0.5 , -0.25],
           [ 1.5 , -0.25],
           [ 1.5 ,  0.25],
           [ 0.5 ,  0.25]])
    >>> float(box.signed_distance([3.0, 0.0]))
    1.5
    """

    vertices: FloatArray
    kind: str = "polygon"
    name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("polygon", "box"):
            raise ValueError(f"kind must be 'polygon' or 'box', got {self.kind!r}")
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {type(self.name).__name__}")
        V = _convex_ccw(self.vertices, "vertices")
        if self.kind == "box":
            lo, hi = V.min(axis=0), V.max(axis=0)
            corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
            if V.shape != (4, 2) or not np.allclose(V, corners, rtol=0.0, atol=1e-12):
                raise ValueError("vertices of a 'box' obstacle must form an axis-aligned rectangle")
            V = corners
        object.__setattr__(self, "vertices", readonly(V))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def box(cls, center: Any, halfwidth: Any, name: str = "") -> Obstacle:
        """Return the axis-aligned box ``center +- halfwidth``.

        Parameters
        ----------
        center : array_like, shape (2,)
            Box centre (m).
        halfwidth : array_like, shape (2,)
            Half side lengths (m), each > 0.
        name : str, default ""
            Label.

        Returns
        -------
        Obstacle
            With ``kind == "box"``.

        Raises
        ------
        ValueError
            If an argument is not a finite 2-vector or a half-width is not positive.

        Examples
        --------
        >>> Obstacle.box([0.0, 0.0], [1.0, 2.0]).halfwidth
        array([1., 2.])
        """
        c = as_vector(center, "center", 2)
        h = as_vector(halfwidth, "halfwidth", 2)
        if np.any(h <= 0):
            raise ValueError(f"halfwidth must be > 0, got {h}")
        lo, hi = c - h, c + h
        V = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        return cls(V, "box", name)

    @classmethod
    def polygon(cls, vertices: Any, name: str = "") -> Obstacle:
        """Return the convex polygon with the given vertices (any order).

        Parameters
        ----------
        vertices : array_like, shape (k, 2)
            Vertices (m), k >= 3, in convex position; they are sorted counter-clockwise.
        name : str, default ""
            Label.

        Returns
        -------
        Obstacle
            With ``kind == "polygon"``.

        Raises
        ------
        ValueError
            If the points are not a non-degenerate convex polygon.

        Examples
        --------
        >>> tri = Obstacle.polygon([[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]])   # clockwise input
        >>> tri.vertices
        array([[0., 0.],
               [1., 0.],
               [0., 1.]])
        """
        return cls(vertices, "polygon", name)

    # ------------------------------------------------------------------ properties
    @property
    def n_vertices(self) -> int:
        """Return the number of vertices k."""
        return int(self.vertices.shape[0])

    @property
    def center(self) -> FloatArray:
        """Return the mean of the vertices (an interior point; the centre of a box), (2,)."""
        return np.asarray(self.vertices.mean(axis=0))

    @property
    def halfwidth(self) -> FloatArray | None:
        """Return the half side lengths of a box (m), shape (2,); None for a polygon."""
        if self.kind != "box":
            return None
        return np.asarray((self.vertices[2] - self.vertices[0]) / 2.0)

    @property
    def area(self) -> float:
        """Return the polygon area (m^2), by the shoelace formula."""
        V = self.vertices
        return float(0.5 * np.sum(_cross(V, np.roll(V, -1, axis=0))))

    @property
    def edges(self) -> FloatArray:
        """Return the edges as (start, end) vertex pairs, shape (k, 2, 2), CCW order."""
        V = self.vertices
        return np.stack([V, np.roll(V, -1, axis=0)], axis=1)

    # ------------------------------------------------------------------ geometry
    def contains(self, points: Any, tol: float = 0.0) -> NDArray[np.bool_]:
        """Return whether each point lies in the closed polygon (grown by ``tol``).

        Parameters
        ----------
        points : array_like, shape (2,) or (k, 2)
            Query points (m).
        tol : float, default 0
            Points with signed distance ``<= tol`` count as inside (m).

        Returns
        -------
        ndarray of bool, shape (k,) or ()
            True where ``signed_distance(point) <= tol``; a 0-d array for one point.

        Raises
        ------
        ValueError
            If ``points`` is not finite or not of shape (2,) or (k, 2).

        Examples
        --------
        >>> box = Obstacle.box([1.0, 0.0], [0.5, 0.25])
        >>> box.contains([[1.0, 0.0], [1.5, 0.25], [1.6, 0.0]])   # inside, corner, outside
        array([ True,  True, False])
        >>> box.contains([1.55, 0.0], tol=0.1)                   # 0.05 m outside the face
        array(True)
        """
        if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)):
            raise TypeError(f"tol must be a number, got {type(tol).__name__}")
        if not np.isfinite(tol):
            raise ValueError(f"tol must be finite, got {tol}")
        return np.asarray(self.signed_distance(points) <= tol)

    def signed_distance(self, points: Any) -> FloatArray:
        """Return the exact signed distance from each point to the polygon boundary.

        Positive outside (the Euclidean distance to the polygon), negative inside (minus
        the distance to the boundary), zero on it. O(k * n_vertices).

        Parameters
        ----------
        points : array_like, shape (2,) or (k, 2)
            Query points (m).

        Returns
        -------
        ndarray, shape (k,) or ()
            Signed distances (m).

        Examples
        --------
        >>> sq = Obstacle.box([0.0, 0.0], [1.0, 1.0])
        >>> sq.signed_distance([[0.0, 0.0], [2.0, 2.0]])
        array([-1.        ,  1.41421356])
        """
        P, single = as_points(points, "points", 2)
        d = _signed_distances(P, *_edge_arrays((self,)))[:, 0]
        return d[0] if single else d

    def support(self, directions: Any) -> FloatArray:
        """Return the support function ``max_v d . v`` over the vertices, shape (k,) or ().

        ``h(d) = max over vertices v of d . v``; for a convex polygon this is the maximum
        over the whole set. O(k * n_vertices). Directions need not be unit vectors: ``h``
        is positively homogeneous, ``h(s d) = s h(d)`` for ``s >= 0``.

        Parameters
        ----------
        directions : array_like, shape (2,) or (k, 2)
            Directions d, one per row (any length; units 1/m give a dimensionless h).

        Returns
        -------
        ndarray, shape (k,) or ()
            Support values (m for unit directions); a 0-d value for a single direction.

        Raises
        ------
        ValueError
            If ``directions`` is not finite or not of shape (2,) or (k, 2).

        Examples
        --------
        >>> box = Obstacle.box([1.0, 0.0], [0.5, 0.25])
        >>> box.support([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
        array([ 1.5 , -0.5 ,  0.25,  1.75])
        >>> float(box.support([0.0, -2.0]))    # twice the distance to the lower face
        0.5
        """
        D, single = as_points(directions, "directions", 2)
        h = (D @ self.vertices.T).max(axis=1)
        return h[0] if single else h

    # ------------------------------------------------------------------ sets
    def to_zonotope(self) -> Zonotope:
        """Return a box obstacle as ``Zonotope(center, diag(halfwidth))``.

        Returns
        -------
        Zonotope
            2-D zonotope with centre (2,) and generators (2, 2) (m) equal to the box.

        Raises
        ------
        ValueError
            For a polygon obstacle (use `to_conzonotope`).

        Examples
        --------
        >>> Obstacle.box([1.0, 2.0], [0.5, 0.5]).to_zonotope().generators
        array([[0.5, 0. ],
               [0. , 0.5]])
        """
        h = self.halfwidth
        if h is None:
            raise ValueError(
                "a polygon obstacle does not convert to a Zonotope; use to_conzonotope()"
            )
        return Zonotope(self.center, np.diag(h))

    def to_conzonotope(self) -> ConZonotope:
        """Return the obstacle as a ConZonotope.

        A box becomes ``<c, diag(h), [], []>`` (no constraints); a polygon becomes
        `ConZonotope.from_polygon` of its vertices (k generators, 1 constraint).

        Returns
        -------
        ConZonotope
            2-D constrained zonotope (m) equal to the obstacle.

        Examples
        --------
        >>> C = Obstacle.polygon([[0, 0], [1, 0], [0, 1]]).to_conzonotope()
        >>> C.n_generators, C.n_constraints
        (3, 1)
        >>> bool(C.contains([0.2, 0.2])), bool(C.contains([0.6, 0.6]))
        (True, False)
        >>> Obstacle.box([0, 0], [1, 1]).to_conzonotope().n_constraints
        0
        """
        if self.kind == "box":
            return self.to_zonotope().to_conzonotope()
        return ConZonotope.from_polygon(self.vertices)

    def inflated(self, radius: float, n_generators: int = 4) -> Zonotope | ConZonotope:
        """Return the obstacle Minkowski-summed with a polygon containing a disk.

        The disk of radius ``radius`` is replaced by `footprint_zonotope` (a regular
        ``2q``-gon around it), so the result contains ``obstacle (+) disk`` exactly and
        exceeds it by at most ``radius * (1 / cos(pi / (2q)) - 1)``. A box stays a
        `Zonotope` (2 + q generators, no constraints) so the filter's fast 2-D path
        applies; a polygon gives a `ConZonotope` with the footprint generators appended
        (zero columns in its constraint).

        Parameters
        ----------
        radius : float
            Footprint radius r >= 0 (m).
        n_generators : int, default 4
            Footprint generators q >= 2.

        Returns
        -------
        Zonotope or ConZonotope

        Examples
        --------
        >>> Z = Obstacle.box([0.0, 0.0], [1.0, 1.0]).inflated(0.1, 2)
        >>> float(Z.support([1.0, 0.0]))
        1.1
        """
        disk = footprint_zonotope(radius, n_generators)
        if self.kind == "box":
            base = self.to_zonotope()
            return Zonotope(base.center, np.hstack([base.generators, disk.generators]))
        C = self.to_conzonotope()
        q = disk.n_generators
        A = np.hstack([C.A, np.zeros((C.n_constraints, q))])
        return ConZonotope(C.center, np.hstack([C.generators, disk.generators]), A, C.b)

    def translated(self, offset: Any) -> Obstacle:
        """Return the obstacle moved by ``offset`` (m), shape (2,), same kind and name.

        Parameters
        ----------
        offset : array_like, shape (2,)
            Translation (m).

        Returns
        -------
        Obstacle
            A new obstacle; this one is unchanged.

        Raises
        ------
        ValueError
            If ``offset`` is not a finite 2-vector.

        Examples
        --------
        >>> ob = Obstacle.box([1.0, 0.0], [0.2, 0.5])
        >>> moved = ob.translated([0.5, 1.0])
        >>> moved.center, moved.kind, ob.center
        (array([1.5, 1. ]), 'box', array([1., 0.]))
        """
        v = as_vector(offset, "offset", 2)
        return Obstacle(self.vertices + v, self.kind, self.name)

    def __repr__(self) -> str:
        label = f", name={self.name!r}" if self.name else ""
        if self.kind == "box":
            c, h = self.center, self.halfwidth
            return f"Obstacle.box(center={c.tolist()}, halfwidth={np.asarray(h).tolist()}{label})"
        return f"Obstacle.polygon(n_vertices={self.n_vertices}{label})"


def _edge_arrays(
    obstacles: Sequence[Obstacle],
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.intp]]:
    """Return all edges stacked: starts A (E, 2), vectors D (E, 2), outward unit normals
    N (E, 2), and the index of each obstacle's first edge (n_obs,)."""
    if not obstacles:
        empty = np.zeros((0, 2))
        return empty, empty, empty, np.zeros(0, dtype=np.intp)
    A = np.concatenate([o.vertices for o in obstacles])
    B = np.concatenate([np.roll(o.vertices, -1, axis=0) for o in obstacles])
    D = B - A
    # CCW polygon: the outward normal of edge a->b is the edge rotated by -90 degrees.
    N = np.stack([D[:, 1], -D[:, 0]], axis=1) / np.hypot(D[:, 0], D[:, 1])[:, None]
    counts = np.array([o.n_vertices for o in obstacles])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
    return A, D, N, starts


def _signed_distances(
    P: FloatArray, A: FloatArray, D: FloatArray, N: FloatArray, starts: NDArray[np.intp]
) -> FloatArray:
    """Return signed distances (k, n_obs) from points P (k, 2) to convex polygons.

    For a convex polygon the distance from any point, inside or out, to its boundary is
    the smallest point-to-edge-segment distance; the sign comes from the half-plane test
    (inside iff every outward normal sees the point behind its edge).
    """
    k = P.shape[0]
    out = np.empty((k, starts.shape[0]))
    if starts.shape[0] == 0:
        return out
    Dx, Dy, Nx, Ny = D[:, 0], D[:, 1], N[:, 0], N[:, 1]
    len2 = Dx * Dx + Dy * Dy
    for lo in range(0, k, _BLOCK):  # blocks bound the (points x edges) memory
        Q = P[lo : lo + _BLOCK]
        # x and y handled as separate (points x edges) arrays: ~5x faster than einsum on
        # (points x edges x 2) stacks.
        Wx = Q[:, 0:1] - A[:, 0]
        Wy = Q[:, 1:2] - A[:, 1]
        t = np.clip((Wx * Dx + Wy * Dy) / len2, 0.0, 1.0)
        Rx = Wx - t * Dx
        Ry = Wy - t * Dy
        dist2 = Rx * Rx + Ry * Ry
        side = Wx * Nx + Wy * Ny
        dmin = np.sqrt(np.minimum.reduceat(dist2, starts, axis=1))
        inside = np.maximum.reduceat(side, starts, axis=1) <= 0.0
        out[lo : lo + _BLOCK] = np.where(inside, -dmin, dmin)
    return out

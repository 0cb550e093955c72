"""Worlds with convex obstacles: exact geometry for judging episodes, sets for the filter.

Every obstacle is a convex polygon (vertices counter-clockwise, shape (k, 2)); an
axis-aligned box is a polygon that also remembers its centre and half-widths. Two views of
the same world are kept deliberately apart:

* **Ground truth** (`World.clearance`, `World.collides`, `World.ray_cast`): exact
  point-to-polygon distances and ray-segment intersections in plain numpy. Episodes judge
  collisions with these, independently of the safety filter and its set arithmetic.
* **Filter view** (`World.inflated_obstacles`): obstacles as (constrained) zonotopes,
  Minkowski-summed with a polygon that *contains* the robot's footprint disk, so that the
  filter, which reasons about the position of the robot's centre, guards the whole body.

The arena bounds, when given, are walls: outside them counts as a collision, and four wall
boxes just outside the bounds (`World.wall_obstacles`) stand in for them wherever a finite
obstacle is needed (lidar, filter).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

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
from zonoreach.observation import Observation
from zonoreach.sets import ConZonotope, Zonotope

if TYPE_CHECKING:
    from zonoreach.sim.lidar import Lidar

__all__ = ["Obstacle", "World", "footprint_zonotope"]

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
    def box(cls, center: Any, halfwidths: Any, name: str = "") -> Obstacle:
        """Return the axis-aligned box ``center +- halfwidths``.

        Parameters
        ----------
        center : array_like, shape (2,)
            Box centre (m).
        halfwidths : array_like, shape (2,)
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
        >>> Obstacle.box([0.0, 0.0], [1.0, 2.0]).halfwidths
        array([1., 2.])
        """
        c = as_vector(center, "center", 2)
        h = as_vector(halfwidths, "halfwidths", 2)
        if np.any(h <= 0):
            raise ValueError(f"halfwidths must be > 0, got {h}")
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
    def halfwidths(self) -> FloatArray | None:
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
        """Return a box obstacle as ``Zonotope(center, diag(halfwidths))``.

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
        h = self.halfwidths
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

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Obstacle):
            return NotImplemented
        return _fields_equal(self, other)

    def __hash__(self) -> int:
        return _fields_hash(self)

    def __repr__(self) -> str:
        label = f", name={self.name!r}" if self.name else ""
        if self.kind == "box":
            c, h = self.center, self.halfwidths
            return f"Obstacle.box(center={c.tolist()}, halfwidths={np.asarray(h).tolist()}{label})"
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


def _as_bounds(bounds: Any) -> tuple[float, float, float, float] | None:
    if bounds is None:
        return None
    b = as_vector(bounds, "bounds", 4)
    if not (b[0] < b[1] and b[2] < b[3]):
        raise ValueError(
            f"bounds must be (xmin, xmax, ymin, ymax) with xmin < xmax, ymin < ymax, got {b}"
        )
    return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))


@dataclass(frozen=True, eq=False)
class World:
    """A planar world: convex obstacles, a goal disk, the robot's footprint, optional walls.

    Parameters
    ----------
    obstacles : sequence of Obstacle
        Static obstacles (stored as a tuple).
    goal : array_like, shape (2,)
        Goal position (m).
    goal_radius : float, default 0.2
        Distance to the goal below which it counts as reached (m), > 0.
    robot_radius : float, default 0.105
        Radius of a disk containing the robot's footprint (m), >= 0 (0.105 m is the
        TurtleBot3 Burger's).
    bounds : (xmin, xmax, ymin, ymax) or None, default None
        Arena walls (m). Points outside count as collisions (`clearance`), and four boxes
        of thickness ``wall_thickness`` just outside (`wall_obstacles`) are seen by the
        lidar and the filter.
    wall_thickness : float, default 0.2
        Thickness of the wall boxes (m), > 0.
    footprint_generators : int, default 4
        Generators q of the polygon that replaces the footprint disk in
        `inflated_obstacles` (a regular 2q-gon; >= 2).
    name : str, default ""
        Label.

    Raises
    ------
    TypeError, ValueError
        If an argument has the wrong type, shape or range (the message names it).

    Examples
    --------
    >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.2])], goal=[2.0, 0.0], robot_radius=0.1)
    >>> w.clearance([[0.0, 0.0], [0.8, 0.0]])
    array([ 0.7, -0.1])
    >>> w.collides([0.8, 0.0])
    array(True)
    """

    obstacles: tuple[Obstacle, ...]
    goal: FloatArray
    goal_radius: float = 0.2
    robot_radius: float = 0.105
    bounds: tuple[float, float, float, float] | None = None
    wall_thickness: float = 0.2
    footprint_generators: int = 4
    name: str = field(default="")

    def __post_init__(self) -> None:
        if isinstance(self.obstacles, Obstacle) or not isinstance(self.obstacles, Sequence):
            raise TypeError("obstacles must be a sequence of Obstacle")
        obs = tuple(self.obstacles)
        for i, o in enumerate(obs):
            if not isinstance(o, Obstacle):
                raise TypeError(f"obstacles[{i}] must be an Obstacle, got {type(o).__name__}")
        object.__setattr__(self, "obstacles", obs)
        object.__setattr__(self, "goal", readonly(as_vector(self.goal, "goal", 2)))
        gr = as_nonnegative_float(self.goal_radius, "goal_radius")
        if gr == 0.0:
            raise ValueError("goal_radius must be > 0")
        object.__setattr__(self, "goal_radius", gr)
        object.__setattr__(
            self, "robot_radius", as_nonnegative_float(self.robot_radius, "robot_radius")
        )
        object.__setattr__(self, "bounds", _as_bounds(self.bounds))
        wt = as_nonnegative_float(self.wall_thickness, "wall_thickness")
        if wt == 0.0:
            raise ValueError("wall_thickness must be > 0")
        object.__setattr__(self, "wall_thickness", wt)
        q = as_positive_int(self.footprint_generators, "footprint_generators", minimum=2)
        object.__setattr__(self, "footprint_generators", q)
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {type(self.name).__name__}")

    # ------------------------------------------------------------------ obstacles
    @cached_property
    def wall_obstacles(self) -> tuple[Obstacle, ...]:
        """Return the four wall boxes just outside `bounds` (empty without bounds).

        The left and right walls span the full height plus both wall thicknesses, so the
        corners are closed.
        """
        if self.bounds is None:
            return ()
        x0, x1, y0, y1 = self.bounds
        t = self.wall_thickness
        cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        hx, hy = (x1 - x0) / 2.0 + t, (y1 - y0) / 2.0 + t
        return (
            Obstacle.box([cx, y0 - t / 2.0], [hx, t / 2.0], "wall_south"),
            Obstacle.box([cx, y1 + t / 2.0], [hx, t / 2.0], "wall_north"),
            Obstacle.box([x0 - t / 2.0, cy], [t / 2.0, hy], "wall_west"),
            Obstacle.box([x1 + t / 2.0, cy], [t / 2.0, hy], "wall_east"),
        )

    @property
    def all_obstacles(self) -> tuple[Obstacle, ...]:
        """Return `obstacles` followed by `wall_obstacles`."""
        return self.obstacles + self.wall_obstacles

    @cached_property
    def _edges(self) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.intp]]:
        return _edge_arrays(self.all_obstacles)

    @cached_property
    def _own_edges(self) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.intp]]:
        return _edge_arrays(self.obstacles)

    # ------------------------------------------------------------------ ground truth
    def signed_distances(self, points: Any) -> FloatArray:
        """Return the exact signed distance from each point to each obstacle's boundary.

        Columns follow `all_obstacles` (walls last); positive outside, negative inside.
        The footprint radius is not subtracted. O(k * E) for E edges in total.

        Parameters
        ----------
        points : array_like, shape (2,) or (k, 2)
            Query points (m).

        Returns
        -------
        ndarray, shape (k, n_obstacles) or (n_obstacles,)
            Signed distances (m).

        Examples
        --------
        >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
        >>> w.signed_distances([[0.0, 0.0], [1.0, 0.0]])      # outside, then inside
        array([[ 0.8],
               [-0.2]])
        """
        P, single = as_points(points, "points", 2)
        d = _signed_distances(P, *self._edges)
        return d[0] if single else d

    def distances(self, position: Any) -> FloatArray:
        """Return the exact Euclidean distance from a point to each obstacle (0 inside).

        Parameters
        ----------
        position : array_like, shape (2,)
            Query point (m).

        Returns
        -------
        ndarray, shape (n_obstacles,)
            Distances (m), columns as in `all_obstacles`.

        Examples
        --------
        >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
        >>> w.distances([0.0, 0.0]), w.distances([1.0, 0.0])
        (array([0.8]), array([0.]))
        """
        p = as_vector(position, "position", 2)
        return np.maximum(_signed_distances(p[None, :], *self._edges)[0], 0.0)

    def _bounds_distance(self, P: FloatArray) -> FloatArray:
        """Signed distance to the outside of the arena: + inside, - outside (m), (k,)."""
        if self.bounds is None:
            return np.full(P.shape[0], np.inf)
        x0, x1, y0, y1 = self.bounds
        inner = np.minimum.reduce([P[:, 0] - x0, x1 - P[:, 0], P[:, 1] - y0, y1 - P[:, 1]])
        dx = np.maximum.reduce([x0 - P[:, 0], np.zeros(P.shape[0]), P[:, 0] - x1])
        dy = np.maximum.reduce([y0 - P[:, 1], np.zeros(P.shape[0]), P[:, 1] - y1])
        return np.where(inner >= 0.0, inner, -np.hypot(dx, dy))

    def clearance(self, points: Any) -> FloatArray:
        """Return the exact clearance of the robot's footprint at each point.

        ``clearance(p) = min(min_o sd_o(p), sd_bounds(p)) - robot_radius`` with ``sd_o``
        the signed distance to obstacle o's boundary and ``sd_bounds`` the signed distance
        to the arena walls (positive inside the bounds). Negative means the footprint disk
        centred at p overlaps an obstacle or leaves the arena. ``+inf`` in an empty,
        unbounded world. Vectorised, O(k * E).

        Parameters
        ----------
        points : array_like, shape (2,) or (k, 2)
            Robot centre positions (m).

        Returns
        -------
        ndarray, shape (k,) or ()
            Clearance (m).

        Examples
        --------
        >>> w = World([], goal=[0.0, 0.0], robot_radius=0.1, bounds=(-1, 1, -1, 1))
        >>> w.clearance([[0.0, 0.0], [0.0, 2.0]])
        array([ 0.9, -1.1])
        """
        P, single = as_points(points, "points", 2)
        d = self._bounds_distance(P)
        if self.obstacles:
            d = np.minimum(d, _signed_distances(P, *self._own_edges).min(axis=1))
        c = d - self.robot_radius
        return c[0] if single else c

    def collides(self, points: Any) -> NDArray[np.bool_]:
        """Return whether the footprint at each point collides (``clearance < 0``).

        Parameters
        ----------
        points : array_like, shape (2,) or (k, 2)
            Robot centre positions (m).

        Returns
        -------
        ndarray of bool, shape (k,) or ()

        Examples
        --------
        The footprint (radius `robot_radius`) collides before the centre reaches the box:

        >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
        >>> w.collides([[0.0, 0.0], [0.75, 0.0]]), bool(0.75 + w.robot_radius > 0.8)
        (array([False,  True]), True)
        """
        return np.asarray(self.clearance(points) < 0.0)

    def reached_goal(self, points: Any) -> NDArray[np.bool_]:
        """Return whether each point is within `goal_radius` of the goal, shape (k,) or ().

        Parameters
        ----------
        points : array_like, shape (2,) or (k, 2)
            Robot centre positions (m).

        Returns
        -------
        ndarray of bool, shape (k,) or ()

        Raises
        ------
        ValueError
            If ``points`` has the wrong shape or non-finite entries.

        Examples
        --------
        >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
        >>> w.reached_goal([[2.0, 0.05], [0.0, 0.0]]), w.goal_radius
        (array([ True, False]), 0.2)
        """
        P, single = as_points(points, "points", 2)
        r = np.hypot(*(P - self.goal).T) <= self.goal_radius
        return np.asarray(r[0] if single else r)

    def ray_cast(self, origin: Any, directions: Any, max_range: float = np.inf) -> FloatArray:
        """Return the exact distance along each ray to the first obstacle edge it meets.

        Solves ``o + t d = a + s (b - a)`` for every ray and every edge of
        `all_obstacles` at once (O(B * E)): ``t = ((a - o) x e) / (d x e)``,
        ``s = ((a - o) x d) / (d x e)``, a hit when ``t >= 0`` and ``0 <= s <= 1``.
        Rays parallel to an edge are met by the neighbouring edges at its vertices. If
        the origin lies inside an obstacle (or on its boundary) every range is 0.

        Parameters
        ----------
        origin : array_like, shape (2,)
            Ray origin (m).
        directions : array_like, shape (B, 2)
            Ray directions (need not be unit; they are normalised).
        max_range : float, default inf
            Ranges are clipped to this value (m); also the value of a ray that hits nothing.

        Returns
        -------
        ndarray, shape (B,)
            Range of each ray (m).

        Raises
        ------
        ValueError
            On wrong shapes, non-finite values or a zero direction.

        Examples
        --------
        >>> w = World([Obstacle.box([2.0, 0.0], [0.5, 0.5])], goal=[0.0, 0.0])
        >>> w.ray_cast([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], max_range=3.5)
        array([1.5, 3.5])
        """
        o = as_vector(origin, "origin", 2)
        Dr = as_matrix(directions, "directions", cols=2)
        norm = np.hypot(Dr[:, 0], Dr[:, 1])
        if np.any(norm == 0.0):
            raise ValueError("directions must be non-zero")
        Dr = Dr / norm[:, None]
        mr = float(max_range)
        if np.isnan(mr) or mr < 0:
            raise ValueError(f"max_range must be >= 0, got {max_range}")
        A, E, N, starts = self._edges
        out = np.full(Dr.shape[0], np.inf)
        if starts.shape[0]:
            side = np.einsum("ej,ej->e", o[None, :] - A, N)
            if np.any(np.maximum.reduceat(side, starts) <= 0.0):
                return np.zeros(Dr.shape[0])
            W = A - o  # (E, 2)
            denom = _cross(Dr[:, None, :], E[None, :, :])  # (B, E)
            t_num = _cross(W, E)[None, :]
            s_num = _cross(W[None, :, :], Dr[:, None, :])
            ok = np.abs(denom) > 1e-12 * np.hypot(E[:, 0], E[:, 1])[None, :]
            safe = np.where(ok, denom, 1.0)
            t = t_num / safe
            s = s_num / safe
            # A small slack on s keeps rays through a vertex from slipping between the
            # two edges that share it by rounding.
            hit = ok & (t >= 0.0) & (s >= -1e-9) & (s <= 1.0 + 1e-9)
            out = np.where(hit, t, np.inf).min(axis=1)
        return np.minimum(out, mr)

    # ------------------------------------------------------------------ filter view
    def shortest_path(self, start: Any, goal: Any, resolution: float = 0.05) -> FloatArray:
        """Return a short collision-free path of the robot's centre, shape (k, 2), k >= 2.

        A path of the footprint disk (clearance >= 0 at every point, not only at grid
        nodes) from ``start`` to ``goal``, found in two stages:

        1. Dijkstra over the 8-neighbour grid of spacing h = ``resolution`` whose nodes
           have clearance > h / sqrt 2 (so the segment between two neighbouring free
           nodes, every point of it within h / sqrt 2 of an end, is clear: clearance is
           1-Lipschitz), from the node nearest ``start`` to the node nearest ``goal``;
        2. string pulling: from each kept vertex, jump to the farthest later vertex that
           it sees, where a segment counts as clear when its samples, spaced s = h / 4,
           all have clearance >= s / 2 (again by the Lipschitz bound).

        Its length is therefore an upper bound on the length of the shortest
        collision-free path; on worlds of convex obstacles it exceeds it by about one
        grid spacing per obstacle passed (the tests compare with the closed-form path
        around a box: +5 % at h = 0.05 m, +1.5 % at h = 0.02 m over a 2.1 m path).
        Cost: O(G log G) for G grid nodes plus O(k^2) segment checks.

        Parameters
        ----------
        start, goal : array_like, shape (2,)
            Centre positions (m); each must have clearance > h / sqrt 2 and lie within
            `bounds` (or, without bounds, within 1 m of the obstacles' bounding box).
        resolution : float, default 0.05
            Grid spacing h (m), > 0.

        Returns
        -------
        ndarray, shape (k, 2)
            Vertices from ``start`` to ``goal`` (m).

        Raises
        ------
        ValueError
            A bad argument, an endpoint too close to an obstacle, or no path on the grid
            (the message says which).

        Examples
        --------
        Around a 0.4 m box between two points 2 m apart:

        >>> w = World([Obstacle.box([0.0, 0.0], [0.2, 0.2])], goal=[1.0, 0.0],
        ...           robot_radius=0.1, bounds=(-1.5, 1.5, -1.0, 1.0))
        >>> P = w.shortest_path([-1.0, 0.0], [1.0, 0.0])
        >>> length = float(np.hypot(*np.diff(P, axis=0).T).sum())
        >>> exact = 2.1104  # tangents and arcs around the rounded box (closed form)
        >>> bool(exact <= length < 1.06 * exact), bool(np.all(w.clearance(P) >= 0))
        (True, True)
        """
        from scipy import sparse
        from scipy.sparse import csgraph

        a = as_vector(start, "start", 2)
        b = as_vector(goal, "goal", 2)
        h = as_nonnegative_float(resolution, "resolution")
        if h == 0.0:
            raise ValueError("resolution must be > 0")
        if self.bounds is not None:
            x0, x1, y0, y1 = self.bounds
        else:
            pts = np.vstack([a, b] + [o.vertices for o in self.obstacles])
            x0, y0 = pts.min(axis=0) - 1.0
            x1, y1 = pts.max(axis=0) + 1.0
        xs, ys = np.arange(x0, x1 + h / 2, h), np.arange(y0, y1 + h / 2, h)
        nx, ny = xs.size, ys.size
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        nodes = np.stack([X.ravel(), Y.ravel()], axis=1)
        free = self.clearance(nodes) > h / np.sqrt(2.0)
        for p, name in ((a, "start"), (b, "goal")):
            if not self.clearance(p) > h / np.sqrt(2.0):
                raise ValueError(
                    f"{name} {p.tolist()} is within {h / np.sqrt(2):.3g} m of a collision"
                )
        ids = np.arange(nx * ny).reshape(nx, ny)
        rows, cols, wts = [], [], []
        for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
            j0, j1 = max(0, -dy), ny - max(0, dy)
            u = ids[0 : nx - dx, j0:j1].ravel()
            v = ids[dx:nx, j0 + dy : j1 + dy].ravel()
            keep = free[u] & free[v]
            rows.append(u[keep])
            cols.append(v[keep])
            wts.append(np.full(int(keep.sum()), h * np.hypot(dx, dy)))
        r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
        graph = sparse.csr_matrix((w, (r, c)), shape=(nx * ny, nx * ny))

        def node(p: FloatArray) -> int:
            # The free node nearest p that p sees directly (its segment is clear).
            d = np.hypot(*(nodes - p).T)
            d[~free] = np.inf
            for i in np.argsort(d)[:16]:
                if np.isfinite(d[i]) and self._segment_clear(p, nodes[i], h):
                    return int(i)
            raise ValueError(f"no free grid node next to {p.tolist()}")

        ia, ib = node(a), node(b)
        dist, pred = csgraph.dijkstra(graph, directed=False, indices=ia, return_predecessors=True)
        if not np.isfinite(dist[ib]):
            raise ValueError(f"no collision-free path from {a.tolist()} to {b.tolist()}")
        chain = [ib]
        while chain[-1] != ia:
            chain.append(int(pred[chain[-1]]))
        P = nodes[chain[::-1]]
        if P.shape[0] > 2:  # keep only the grid path's turning points (and its ends)
            turn = np.any(np.abs(np.diff(P, 2, axis=0)) > h * 1e-6, axis=1)
            P = np.vstack([P[0], P[1:-1][turn], P[-1]])
        P = np.vstack([a, P, b])
        # String pulling: each vertex jumps to the farthest later vertex it sees.
        out, i = [P[0]], 0
        while i < P.shape[0] - 1:
            j = P.shape[0] - 1
            while j > i + 1 and not self._segment_clear(P[i], P[j], h):
                j -= 1
            out.append(P[j])
            i = j
        return np.asarray(out)

    def _segment_clear(self, p: FloatArray, q: FloatArray, h: float) -> bool:
        """Return whether samples of pq spaced <= h / 4 all have clearance >= h / 8."""
        s = h / 4.0
        k = max(1, int(np.ceil(np.hypot(*(q - p)) / s)))
        t = np.linspace(0.0, 1.0, k + 1)[:, None]
        return bool(np.all(self.clearance(p + t * (q - p)) >= s / 2.0))

    def inflated_obstacles(
        self,
        radius: float | None = None,
        *,
        position: Any = None,
        detection_distance: float | None = None,
    ) -> list[Zonotope | ConZonotope]:
        """Return every obstacle (walls included) grown by a polygon containing the footprint.

        Each obstacle O becomes ``O (+) P_q`` with ``P_q`` = `footprint_zonotope` of the
        radius (q = `footprint_generators`), which contains ``O (+) disk(r)``: the robot's
        centre is outside the result only if its footprint disk misses O. Boxes give
        `Zonotope` (no constraints), polygons give `ConZonotope`.

        Parameters
        ----------
        radius : float or None, default None
            Footprint radius (m); None uses `robot_radius`.
        position : array_like, shape (2,), optional
            With ``detection_distance``, keep only the obstacles returned by
            `visible_obstacles` for this position.
        detection_distance : float, optional
            See ``position``.

        Returns
        -------
        list of Zonotope or ConZonotope
            In the order of `all_obstacles` (filtered if requested).

        Examples
        --------
        >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.2])], goal=[2.0, 0.0])
        >>> [type(s).__name__ for s in w.inflated_obstacles(0.1)]
        ['Zonotope']
        """
        r = self.robot_radius if radius is None else as_nonnegative_float(radius, "radius")
        if (position is None) != (detection_distance is None):
            raise ValueError("position and detection_distance must be given together")
        if position is None:
            obs: Sequence[Obstacle] = self.all_obstacles
        else:
            assert detection_distance is not None
            obs = self.visible_obstacles(position, detection_distance)
        return [o.inflated(r, self.footprint_generators) for o in obs]

    def visible_obstacles(self, position: Any, detection_distance: float) -> list[Obstacle]:
        """Return the obstacles (walls included) within ``detection_distance`` of a point.

        Uses the exact Euclidean distance from ``position`` to each polygon (0 if inside),
        so an obstacle left out is certainly farther than ``detection_distance`` from that
        point. This is a statement about one point (the robot's centre), not about the
        robot's footprint or its reachable tube: a filter that skips obstacles must still
        prove that its tube cannot reach the skipped ones (e.g. tube radius + footprint
        radius < ``detection_distance``).

        Parameters
        ----------
        position : array_like, shape (2,)
            Query point (m), usually the robot's centre.
        detection_distance : float
            Distance d >= 0 (m).

        Returns
        -------
        list of Obstacle
            In the order of `all_obstacles`.

        Examples
        --------
        >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.2])], goal=[2.0, 0.0])
        >>> len(w.visible_obstacles([0.0, 0.0], 0.8)), len(w.visible_obstacles([0.0, 0.0], 0.7))
        (1, 0)
        """
        d = as_nonnegative_float(detection_distance, "detection_distance")
        dist = self.distances(position)
        return [o for o, di in zip(self.all_obstacles, dist, strict=True) if di <= d]

    # ------------------------------------------------------------------ observation
    def observation(
        self,
        state: Any,
        lidar: Lidar,
        horizon: int,
        input_lo: Any,
        input_hi: Any,
        dt: float = 0.1,
        step: int = 0,
        rng: np.random.Generator | int | None = None,
        input_names: tuple[str, ...] = ("v", "omega"),
    ) -> Observation:
        """Return what a planner sees at one control step: pose, goal, lidar, bounds.

        Parameters
        ----------
        state : array_like, shape (n,), n >= 4
            Robot state ``[px, py, cos psi, sin psi, ...]``.
        lidar : Lidar
            Sensor to scan this world with.
        horizon : int
            Number of inputs the planner must return (>= 1).
        input_lo, input_hi : array_like, shape (m,)
            Input bounds to state in the prompt.
        dt : float, default 0.1
            Sample time (s).
        step : int, default 0
            Control step index (>= 0).
        rng : numpy Generator, int or None
            Randomness for the lidar noise.
        input_names : tuple of str, default ("v", "omega")

        Returns
        -------
        Observation

        Examples
        --------
        >>> from zonoreach.sim.lidar import Lidar
        >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.2])], goal=[2.0, 0.0])
        >>> obs = w.observation([0.0, 0.0, 1.0, 0.0], Lidar(3, np.pi / 2), 3, [0, -0.5], [0.5, 0.5])
        >>> obs.lidar_ranges
        array([3.5, 0.8, 3.5])
        """
        from zonoreach.sim.lidar import Lidar

        if not isinstance(lidar, Lidar):
            raise TypeError(f"lidar must be a Lidar, got {type(lidar).__name__}")
        h = as_positive_int(horizon, "horizon")
        k = as_positive_int(step, "step", minimum=0)
        lo = as_vector(input_lo, "input_lo")
        hi = as_vector(input_hi, "input_hi", lo.shape[0])
        if np.any(lo > hi):
            raise ValueError("input_lo must be <= input_hi")
        dt_f = as_nonnegative_float(dt, "dt")
        if dt_f == 0.0:
            raise ValueError("dt must be > 0")
        names = tuple(input_names)
        if len(names) != lo.shape[0] or not all(isinstance(n, str) for n in names):
            raise ValueError(f"input_names must be {lo.shape[0]} strings, got {input_names!r}")
        scan = lidar.scan(self, state, rng)
        return Observation(
            state=np.array(scan.state),
            goal=np.array(self.goal),
            goal_radius=self.goal_radius,
            lidar_ranges=np.array(scan.ranges),
            lidar_angles=np.array(scan.angles),
            lidar_max_range=lidar.max_range,
            horizon=h,
            input_lo=lo,
            input_hi=hi,
            dt=dt_f,
            step=k,
            input_names=names,
        )

    # ------------------------------------------------------------------ plotting
    def plot(self, ax: Any = None, *, inflated: bool = False, **kwargs: Any) -> Any:
        """Draw the obstacles, walls, goal disk and (optionally) the inflated obstacles.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Axes to draw into; a new figure is made if None.
        inflated : bool, default False
            Also outline each obstacle grown by the footprint polygon.
        **kwargs
            Passed to the obstacle patches (e.g. ``facecolor``).

        Returns
        -------
        matplotlib Axes
            The axes drawn into, with equal aspect (units m).

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> import matplotlib.pyplot as plt
        >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.2])], goal=[2.0, 0.0])
        >>> ax = w.plot(inflated=True)
        >>> type(ax).__name__, len(ax.patches)    # obstacle, its inflation, goal disk
        ('Axes', 3)
        >>> plt.close(ax.figure)
        """
        import matplotlib.pyplot as plt
        from matplotlib.patches import Circle, Polygon

        if ax is None:
            _, ax = plt.subplots()
        style = {"facecolor": "0.6", "edgecolor": "0.2", "linewidth": 0.8}
        style.update(kwargs)
        for o in self.obstacles:
            ax.add_patch(Polygon(o.vertices, closed=True, **style))
        for o in self.wall_obstacles:
            ax.add_patch(Polygon(o.vertices, closed=True, facecolor="0.3", edgecolor="0.3"))
        if inflated:
            for o in self.all_obstacles:
                shape = o.inflated(self.robot_radius, self.footprint_generators)
                ax.add_patch(
                    Polygon(
                        shape.vertices(),
                        closed=True,
                        fill=False,
                        edgecolor="tab:orange",
                        linestyle="--",
                        linewidth=0.8,
                    )
                )
        ax.add_patch(Circle(tuple(self.goal), self.goal_radius, color="tab:red", alpha=0.6))
        ax.plot(*self.goal, marker="x", color="tab:red")
        ax.set_aspect("equal")
        ax.autoscale_view()
        return ax

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, World):
            return NotImplemented
        return _fields_equal(self, other)

    def __hash__(self) -> int:
        return _fields_hash(self)

    def __repr__(self) -> str:
        label = f"{self.name!r}, " if self.name else ""
        return (
            f"World({label}obstacles={len(self.obstacles)}, goal={self.goal.tolist()}, "
            f"robot_radius={self.robot_radius}, bounds={self.bounds})"
        )

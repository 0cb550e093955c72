"""The ground truth of a planar world: obstacles, walls, goal and the robot's footprint.

A `World` holds convex `zonoreach.sim.geometry.Obstacle` polygons, a goal disk, the radius
of a disk containing the robot's footprint and optional arena walls. Two views of it are
kept deliberately apart:

* **Ground truth** (`World.clearance`, `World.collides`, `World.ray_cast`,
  `World.shortest_path`): exact point-to-polygon distances and ray-segment intersections
  in plain numpy. Episodes judge collisions with these, independently of the safety filter
  and its set arithmetic.
* **Filter view** (`World.inflated_obstacles`): obstacles as (constrained) zonotopes,
  Minkowski-summed with a polygon that *contains* the robot's footprint disk, so that the
  filter, which reasons about the position of the robot's centre, guards the whole body.

The arena bounds, when given, are walls: outside them counts as a collision, and four wall
boxes just outside the bounds (`World.wall_obstacles`) stand in for them wherever a finite
obstacle is needed (lidar, filter). What a robot senses of a world is
`zonoreach.sim.lidar`; drawing one is `zonoreach.sim.plotting.plot_world`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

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
from zonoreach.sim.geometry import (
    Obstacle,
    _cross,
    _edge_arrays,
    _field_equality,
    _signed_distances,
)

__all__ = ["World"]

FloatArray = NDArray[np.float64]


def _as_bounds(bounds: Any) -> tuple[float, float, float, float] | None:
    if bounds is None:
        return None
    b = as_vector(bounds, "bounds", 4)
    if not (b[0] < b[1] and b[2] < b[3]):
        raise ValueError(
            f"bounds must be (xmin, xmax, ymin, ymax) with xmin < xmax, ymin < ymax, got {b}"
        )
    return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))


@_field_equality(hashable=True)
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

        `Obstacle.signed_distance` (whose ``points`` these are) of every obstacle, one
        column each, in the order of `all_obstacles` (walls last); positive outside,
        negative inside. The footprint radius is not subtracted. O(k * E) for E edges in
        total.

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
            Robot centre positions (m); a wrong shape or a non-finite entry raises
            ValueError.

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

        ``points`` (and its errors) as in `clearance`; the result is a bool array of shape
        (k,) or ().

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

        ``points`` (and its errors) as in `clearance`; the result is a bool array.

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
        from scipy.sparse import csgraph

        a = as_vector(start, "start", 2)
        b = as_vector(goal, "goal", 2)
        h = as_nonnegative_float(resolution, "resolution")
        if h == 0.0:
            raise ValueError("resolution must be > 0")
        nodes, free, graph = self._free_grid(a, b, h)
        for p, name in ((a, "start"), (b, "goal")):
            if not self.clearance(p) > h / np.sqrt(2.0):
                raise ValueError(
                    f"{name} {p.tolist()} is within {h / np.sqrt(2):.3g} m of a collision"
                )
        ia, ib = self._grid_node(nodes, free, a, h), self._grid_node(nodes, free, b, h)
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
        return self._string_pull(np.vstack([a, P, b]), h)

    def _free_grid(self, a: FloatArray, b: FloatArray, h: float) -> tuple[FloatArray, Any, Any]:
        """Return the grid nodes (G, 2), their free mask (G,) and the 8-neighbour graph.

        The grid of spacing h covers `bounds` (or the obstacles' bounding box and both
        endpoints, grown by 1 m); a node is free when its clearance exceeds h / sqrt 2, and
        an edge joins two free neighbours with its length as weight (a sparse (G, G) matrix).
        """
        from scipy import sparse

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
        return nodes, free, graph

    def _grid_node(self, nodes: FloatArray, free: Any, p: FloatArray, h: float) -> int:
        """Return the free node nearest p that p sees directly (its segment is clear)."""
        d = np.hypot(*(nodes - p).T)
        d[~free] = np.inf
        for i in np.argsort(d)[:16]:
            if np.isfinite(d[i]) and self._segment_clear(p, nodes[i], h):
                return int(i)
        raise ValueError(f"no free grid node next to {p.tolist()}")

    def _string_pull(self, P: FloatArray, h: float) -> FloatArray:
        """Return the polyline P shortened: each vertex jumps to the farthest later one it sees."""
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

    def __repr__(self) -> str:
        label = f"{self.name!r}, " if self.name else ""
        return (
            f"World({label}obstacles={len(self.obstacles)}, goal={self.goal.tolist()}, "
            f"robot_radius={self.robot_radius}, bounds={self.bounds})"
        )

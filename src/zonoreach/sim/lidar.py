"""A planar lidar with exact ray casting, and obstacle zonotopes built from its hits.

`Lidar.scan` casts evenly spaced beams from the robot's centre against every obstacle
edge of a `World` (one vectorised solve over beams x edges) and optionally adds bounded
uniform range noise. `obstacles_from_lidar` turns the hits within a detection distance
into small zonotopes for the filter when no map is available; it is an estimate of the
obstacles, not a proof (see its docstring for what it can miss).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    as_nonnegative_float,
    as_positive_int,
    as_vector,
    readonly,
)
from zonoreach.sets import Zonotope
from zonoreach.sim.world import _fields_equal, footprint_zonotope

if TYPE_CHECKING:
    from zonoreach.sim.world import World

__all__ = ["Lidar", "LidarScan", "lidar_points", "obstacles_from_lidar"]

FloatArray = NDArray[np.float64]


def _as_state(state: Any) -> FloatArray:
    """Return the state as a finite vector with at least [px, py, cos psi, sin psi]."""
    x = as_vector(state, "state")
    if x.shape[0] < 4:
        raise ValueError(f"state must be [px, py, cos psi, sin psi, ...], got length {x.shape[0]}")
    if x[2] == 0.0 and x[3] == 0.0:
        raise ValueError("state has a zero heading vector (cos psi = sin psi = 0)")
    return x


def _as_rng(rng: Any) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, bool)):
        return np.random.default_rng(rng)
    raise TypeError(f"rng must be a numpy Generator, an int seed or None, got {type(rng).__name__}")


@dataclass(frozen=True, eq=False)
class LidarScan:
    """One lidar scan: ranges and beam angles, and the state it was taken from.

    Parameters
    ----------
    ranges : ndarray, shape (B,)
        Range of each beam (m); ``max_range`` means no hit.
    angles : ndarray, shape (B,)
        Beam angles relative to the heading (rad, CCW positive), increasing.
    max_range : float
        Maximum range (m).
    state : ndarray, shape (n,)
        Robot state ``[px, py, cos psi, sin psi, ...]`` at the scan.

    Notes
    -----
    Scans compare equal when all fields are equal (arrays element-wise); they are not
    hashable. `Lidar.scan` returns read-only arrays.

    Examples
    --------
    A scan taken at the origin facing +y: the beam at -pi/2 (to the right) hits at 1 m,
    the beam straight ahead hits nothing.

    >>> scan = LidarScan(np.array([1.0, 3.5]), np.array([-np.pi / 2, 0.0]), 3.5,
    ...                  np.array([0.0, 0.0, 0.0, 1.0]))
    >>> scan.hits
    array([ True, False])
    >>> scan.points().round(12)
    array([[1., 0.]])
    """

    ranges: FloatArray
    angles: FloatArray
    max_range: float
    state: FloatArray

    @property
    def hits(self) -> NDArray[np.bool_]:
        """Return which beams hit something (``range < max_range``), shape (B,)."""
        return np.asarray(self.ranges < self.max_range)

    def points(self) -> FloatArray:
        """Return the hit points in the world frame (m), shape (k, 2), k = hits.sum().

        Beams at ``max_range`` (no hit) are dropped; see `lidar_points` for the formula.

        Returns
        -------
        ndarray, shape (k, 2)
            World-frame hit points (m), in beam order.

        Examples
        --------
        >>> from zonoreach.sim.world import Obstacle, World
        >>> w = World([Obstacle.box([2.0, 0.0], [0.5, 2.0])], goal=[0.0, 0.0])
        >>> Lidar(5, np.pi).scan(w, [0.0, 0.0, 1.0, 0.0]).points()
        array([[ 1.5, -1.5],
               [ 1.5,  0. ],
               [ 1.5,  1.5]])
        """
        return lidar_points(self.ranges, self.angles, self.state, self.max_range)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LidarScan):
            return NotImplemented
        return _fields_equal(self, other)

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class Lidar:
    """A planar lidar with ``n_beams`` beams spread evenly over a field of view.

    The beams sit at ``linspace(-fov / 2, fov / 2, n_beams)`` relative to the heading
    (a single beam looks straight ahead; a full circle ``fov = 2 pi`` does not repeat the
    beam at -pi). 37 beams over ``fov = pi`` and 19 beams over ``fov = pi / 2`` are the
    paper's TurtleBot3 sensors (5 degree spacing).

    Parameters
    ----------
    n_beams : int, default 37
        Number of beams B >= 1.
    fov : float, default pi
        Total field of view (rad), in (0, 2 pi].
    max_range : float, default 3.5
        Maximum range (m), > 0; beams that hit nothing report it.
    noise : float, default 0
        Half-width eta >= 0 (m) of the uniform noise added to each hit's range
        (``U[-eta, eta]``, the result clipped to ``[0, max_range]``).

    Raises
    ------
    TypeError, ValueError
        On a bad argument (the message names it).

    Examples
    --------
    >>> from zonoreach.sim.world import Obstacle, World
    >>> lidar = Lidar(5, np.pi)
    >>> np.degrees(lidar.angles)
    array([-90., -45.,   0.,  45.,  90.])
    >>> w = World([Obstacle.box([2.0, 0.0], [0.5, 2.0])], goal=[0.0, 0.0])
    >>> lidar.scan(w, [0.0, 0.0, 1.0, 0.0]).ranges
    array([3.5       , 2.12132034, 1.5       , 2.12132034, 3.5       ])
    """

    n_beams: int = 37
    fov: float = float(np.pi)
    max_range: float = 3.5
    noise: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_beams", as_positive_int(self.n_beams, "n_beams"))
        fov = as_nonnegative_float(self.fov, "fov")
        if not 0.0 < fov <= 2.0 * np.pi + 1e-12:
            raise ValueError(f"fov must be in (0, 2 pi], got {self.fov}")
        object.__setattr__(self, "fov", fov)
        mr = as_nonnegative_float(self.max_range, "max_range")
        if mr == 0.0:
            raise ValueError("max_range must be > 0")
        object.__setattr__(self, "max_range", mr)
        object.__setattr__(self, "noise", as_nonnegative_float(self.noise, "noise"))

    @property
    def angles(self) -> FloatArray:
        """Return the beam angles relative to the heading (rad), increasing, shape (B,)."""
        if self.n_beams == 1:
            return np.zeros(1)
        if self.fov >= 2.0 * np.pi - 1e-12:
            return np.asarray(-np.pi + 2.0 * np.pi * np.arange(self.n_beams) / self.n_beams)
        return np.linspace(-self.fov / 2.0, self.fov / 2.0, self.n_beams)

    @property
    def beam_spacing(self) -> float:
        """Return the angle between neighbouring beams (rad); 0 for a single beam."""
        if self.n_beams == 1:
            return 0.0
        return float(self.angles[1] - self.angles[0])

    def scan(self, world: World, state: Any, rng: Any = None) -> LidarScan:
        """Return one scan of ``world`` from the robot's centre and heading.

        Exact ray casting (`World.ray_cast`, O(B * E) for E obstacle edges) against all
        obstacles including the walls, then bounded uniform noise on the hits.

        Parameters
        ----------
        world : World
            The world to scan.
        state : array_like, shape (n,), n >= 4
            Robot state ``[px, py, cos psi, sin psi, ...]``; the heading is
            ``atan2(sin psi, cos psi)``.
        rng : numpy Generator, int or None
            Noise source (ignored when ``noise == 0``; None draws fresh entropy).

        Returns
        -------
        LidarScan
            Ranges (m) and angles (rad), shape (B,).

        Raises
        ------
        TypeError, ValueError
            On a bad state or rng.

        Examples
        --------
        The face of a box 1.5 m ahead; with range noise of 0.05 m every hit moves by at
        most 0.05 m and the beams that miss still report ``max_range``:

        >>> from zonoreach.sim.world import Obstacle, World
        >>> w = World([Obstacle.box([2.0, 0.0], [0.5, 2.0])], goal=[0.0, 0.0])
        >>> exact = Lidar(5, np.pi).scan(w, [0.0, 0.0, 1.0, 0.0])
        >>> float(exact.ranges[2]), exact.hits
        (1.5, array([False,  True,  True,  True, False]))
        >>> noisy = Lidar(5, np.pi, noise=0.05).scan(w, [0.0, 0.0, 1.0, 0.0], rng=0)
        >>> bool(np.all(np.abs(noisy.ranges - exact.ranges) <= 0.05)), noisy.ranges[[0, 4]]
        (True, array([3.5, 3.5]))
        """
        x = _as_state(state)
        psi = float(np.arctan2(x[3], x[2]))
        ang = self.angles
        dirs = np.stack([np.cos(psi + ang), np.sin(psi + ang)], axis=1)
        ranges = world.ray_cast(x[:2], dirs, self.max_range)
        if self.noise > 0.0:
            gen = _as_rng(rng)
            hit = ranges < self.max_range
            noisy = ranges + gen.uniform(-self.noise, self.noise, size=ranges.shape)
            ranges = np.where(hit, np.clip(noisy, 0.0, self.max_range), ranges)
        return LidarScan(readonly(ranges), readonly(ang), self.max_range, readonly(x.copy()))


def _scan_arrays(ranges: Any, angles: Any, state: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
    r = as_vector(ranges, "ranges")
    a = as_vector(angles, "angles", r.shape[0])
    if np.any(r < 0):
        raise ValueError("ranges must be >= 0")
    return r, a, _as_state(state)


def lidar_points(
    ranges: Any, angles: Any, state: Any, max_range: float | None = None
) -> FloatArray:
    """Return the beam end points in the world frame, ``p + r (cos(psi + a), sin(psi + a))``.

    Parameters
    ----------
    ranges : array_like, shape (B,)
        Ranges (m), >= 0.
    angles : array_like, shape (B,)
        Beam angles relative to the heading (rad).
    state : array_like, shape (n,), n >= 4
        Robot state ``[px, py, cos psi, sin psi, ...]``.
    max_range : float, optional
        If given, only beams with ``range < max_range`` (the hits) are returned.

    Returns
    -------
    ndarray, shape (k, 2)
        End points (m), in beam order.

    Examples
    --------
    >>> lidar_points([1.0, 3.5], [0.0, np.pi / 2], [1.0, 0.0, 0.0, 1.0], max_range=3.5)
    array([[1., 1.]])
    """
    r, a, x = _scan_arrays(ranges, angles, state)
    if max_range is not None:
        keep = r < as_nonnegative_float(max_range, "max_range")
        r, a = r[keep], a[keep]
    psi = float(np.arctan2(x[3], x[2]))
    return np.asarray(x[:2] + r[:, None] * np.stack([np.cos(psi + a), np.sin(psi + a)], axis=1))


def _chunk_zonotope(P: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
    """Return centre (2,) and generators (2, 2) of a rectangle holding points P grown by t.

    The rectangle is aligned with the chord from the first to the last point; it contains
    the convex hull of P Minkowski-summed with the disk of radius t.
    """
    chord = P[-1] - P[0]
    length = float(np.hypot(*chord))
    u = chord / length if length > 1e-12 else np.array([1.0, 0.0])
    w = np.array([-u[1], u[0]])
    a, b = (P - P[0]) @ u, (P - P[0]) @ w
    c = P[0] + u * (a.max() + a.min()) / 2.0 + w * (b.max() + b.min()) / 2.0
    G = np.stack([u * ((a.max() - a.min()) / 2.0 + t), w * ((b.max() - b.min()) / 2.0 + t)], axis=1)
    return c, G


def obstacles_from_lidar(
    ranges: Any,
    angles: Any,
    state: Any,
    detection_distance: float = 1.0,
    *,
    max_range: float = 3.5,
    noise: float = 0.0,
    points_per_obstacle: int = 3,
    max_link: float = 0.5,
    footprint_radius: float = 0.0,
    footprint_generators: int = 4,
) -> list[Zonotope]:
    """Return small zonotopes covering the lidar hits within the detection distance.

    Construction (for a scan of beams at increasing angles with spacing ``dtheta``):

    1. A beam is used if it hit something (``range < max_range``) and the hit may be
       within the detection distance d (``range - noise <= d``). Its world-frame hit
       point is ``p_i``.
    2. Neighbouring used beams are *linked* if their hit points are at most
       ``max_link + 2 noise`` apart; linked beams form runs that likely trace one surface.
    3. Each run is cut into chunks of ``points_per_obstacle`` consecutive hits that share
       their end points (so the polyline through the hits is covered without gaps); a
       lone hit is a chunk of one. Each chunk becomes a rectangle zonotope aligned with
       its chord that contains the hull of its hit points grown by a thickness t:

       * a chunk of several hits: ``t = 2 noise + max(g, l) / 2`` with ``l`` the longest
         link in the chunk and ``g = 2 (r + noise) sin(dtheta / 2)`` the chord between
         neighbouring beams at the chunk's largest range r (the gap a surface can hide in
         between beams). Why ``l / 2``: if the true boundary between two neighbouring
         hits is a convex chain that sees their segment under an angle of at least 90
         degrees (a flat face, or a corner of >= 90 degrees pointing at the robot between
         the beams), Thales' theorem puts it inside the disk whose diameter is that
         segment, hence within ``l / 2`` of it; the ``2 noise`` term covers the
         difference between the measured and the true hit points;
       * a lone hit: ``t = noise + g / 2``.
    4. With ``footprint_radius > 0`` each rectangle is also grown by `footprint_zonotope`.

    What this can miss (it is an estimate, not a guarantee; the known map
    `World.obstacles` is the sound source):

    * obstacles thinner than the beam gap ``2 r sin(dtheta / 2)`` at their range, which
      can fall between two beams and not be hit at all;
    * the part of an obstacle between the last beam of a run and the next beam (up to a
      beam gap sideways, and along the beam as far as the surface runs), and corners
      sharper than 90 degrees poking towards the robot between two beams;
    * surfaces seen at grazing incidence whose neighbouring hits are more than
      ``max_link`` apart (the segment between them is not covered);
    * anything beyond d, outside the field of view, or occluded.

    Parameters
    ----------
    ranges : array_like, shape (B,)
        Beam ranges (m), ``max_range`` for no hit.
    angles : array_like, shape (B,)
        Beam angles relative to the heading (rad), strictly increasing.
    state : array_like, shape (n,), n >= 4
        Robot state ``[px, py, cos psi, sin psi, ...]`` at the scan.
    detection_distance : float, default 1.0
        Detection distance d (m).
    max_range : float, default 3.5
        The lidar's maximum range (m).
    noise : float, default 0
        Bound on the range noise (m), as in `Lidar`.
    points_per_obstacle : int, default 3
        Hits per chunk (>= 2).
    max_link : float, default 0.5
        Largest distance between neighbouring hits that are joined (m).
    footprint_radius : float, default 0
        Robot footprint radius to grow each zonotope by (m).
    footprint_generators : int, default 4
        Generators of the footprint polygon (>= 2).

    Returns
    -------
    list of Zonotope
        2-D zonotopes (2 generators, plus q with a footprint), in beam order.

    Raises
    ------
    TypeError, ValueError
        On a bad argument (the message names it).

    Examples
    --------
    >>> Z = obstacles_from_lidar([1.0, 1.0, 3.5], [-0.1, 0.0, 0.1], [0.0, 0.0, 1.0, 0.0])
    >>> len(Z), bool(Z[0].contains([1.0, 0.0]))
    (1, True)
    """
    r, a, x = _scan_arrays(ranges, angles, state)
    if r.shape[0] > 1 and np.any(np.diff(a) <= 0):
        raise ValueError("angles must be strictly increasing")
    d = as_nonnegative_float(detection_distance, "detection_distance")
    mr = as_nonnegative_float(max_range, "max_range")
    eta = as_nonnegative_float(noise, "noise")
    k = as_positive_int(points_per_obstacle, "points_per_obstacle", minimum=2)
    link = as_nonnegative_float(max_link, "max_link")
    disk = footprint_zonotope(footprint_radius, footprint_generators)

    used = (r < mr) & (r - eta <= d)
    P = lidar_points(r, a, x)
    spacing = np.diff(a)
    # Each beam's gap angle is the wider of its two neighbouring spacings.
    gap = np.zeros(r.shape[0])
    if r.shape[0] > 1:
        gap = np.maximum(np.concatenate([spacing, [0.0]]), np.concatenate([[0.0], spacing]))
    beam_chord = 2.0 * (r + eta) * np.sin(gap / 2.0)

    step = np.hypot(*(P[1:] - P[:-1]).T) if r.shape[0] > 1 else np.zeros(0)
    linked = used[:-1] & used[1:] & (step <= link + 2.0 * eta)

    out: list[Zonotope] = []
    i, B = 0, r.shape[0]
    # Walks the beams run by run; B is tens of beams, and each run yields a few chunks.
    while i < B:
        if not used[i]:
            i += 1
            continue
        j = i
        while j < B - 1 and linked[j]:
            j += 1
        starts = range(i, j, k - 1) if j > i else range(i, i + 1)
        for s in starts:
            e = min(s + k - 1, j)
            if e > s:
                t = 2.0 * eta + max(beam_chord[s : e + 1].max(), step[s:e].max()) / 2.0
            else:
                t = eta + beam_chord[s] / 2.0
            c, G = _chunk_zonotope(P[s : e + 1], float(t))
            out.append(Zonotope(c, np.hstack([G, disk.generators])))
        i = j + 1
    return out

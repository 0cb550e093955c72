"""Sensing: a planar lidar with exact ray casting, the planner's observation, and obstacle
zonotopes built from the lidar's hits.

`Lidar.scan` casts evenly spaced beams from the robot's centre against every obstacle
edge of a `World` (one vectorised solve over beams x edges) and optionally adds bounded
uniform range noise. `obstacles_from_lidar` turns the hits within a detection distance
into thin zonotopes for the filter when no map is available: segments along the hits and
slivers over the gaps between beams, which cover every obstacle point the beams could
miss under stated assumptions on the obstacles (see its docstring for those, and for
what is not covered). `observe` assembles what a planner sees at one control step (pose,
goal, scan, input bounds) into a `zonoreach.observation.Observation`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    as_nonnegative_float,
    as_positive_int,
    as_rng,
    as_vector,
    readonly,
)
from zonoreach.observation import Observation
from zonoreach.sets import Zonotope
from zonoreach.sim.geometry import _field_equality, footprint_zonotope

if TYPE_CHECKING:
    from zonoreach.sim.robots import Robot
    from zonoreach.sim.scenarios import Scenario
    from zonoreach.sim.world import World

__all__ = ["Lidar", "LidarScan", "lidar_points", "observe", "obstacles_from_lidar"]

FloatArray = NDArray[np.float64]


def _as_state(state: Any) -> FloatArray:
    """Return the state as a finite vector with at least [px, py, cos psi, sin psi]."""
    x = as_vector(state, "state")
    if x.shape[0] < 4:
        raise ValueError(f"state must be [px, py, cos psi, sin psi, ...], got length {x.shape[0]}")
    if x[2] == 0.0 and x[3] == 0.0:
        raise ValueError("state has a zero heading vector (cos psi = sin psi = 0)")
    return x


@_field_equality(hashable=False)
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
        >>> from zonoreach.sim.geometry import Obstacle
        >>> from zonoreach.sim.world import World
        >>> w = World([Obstacle.box([2.0, 0.0], [0.5, 2.0])], goal=[0.0, 0.0])
        >>> Lidar(5, np.pi).scan(w, [0.0, 0.0, 1.0, 0.0]).points()
        array([[ 1.5, -1.5],
               [ 1.5,  0. ],
               [ 1.5,  1.5]])
        """
        return lidar_points(self.ranges, self.angles, self.state, self.max_range)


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
    TypeError
        If ``n_beams`` is not an int or another field is not a number.
    ValueError
        If ``n_beams < 1``, ``fov`` is outside (0, 2 pi], ``max_range <= 0`` or
        ``noise < 0``.

    Examples
    --------
    >>> from zonoreach.sim.geometry import Obstacle
    >>> from zonoreach.sim.world import World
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

            >>> from zonoreach.sim.geometry import Obstacle
        >>> from zonoreach.sim.world import World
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
            gen = as_rng(rng)
            hit = ranges < self.max_range
            noisy = ranges + gen.uniform(-self.noise, self.noise, size=ranges.shape)
            ranges = np.where(hit, np.clip(noisy, 0.0, self.max_range), ranges)
        return LidarScan(readonly(ranges), readonly(ang), self.max_range, readonly(x.copy()))


def observe(
    world: World,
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
    world : World
        The world scanned; supplies the goal and goal radius.
    state : array_like, shape (n,), n >= 4
        Robot state ``[px, py, cos psi, sin psi, ...]``.
    lidar : Lidar
        Sensor to scan the world with.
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
        The planner's input at ``step``: the scan from ``state``, the goal and the input
        bounds.

    Raises
    ------
    TypeError
        If ``lidar`` is not a `Lidar`, or ``horizon``, ``step`` or ``dt`` has the wrong type.
    ValueError
        If ``horizon < 1``, ``step < 0``, ``dt <= 0``, ``input_lo > input_hi`` somewhere,
        ``input_names`` does not name the m inputs, or ``state`` is malformed.

    Examples
    --------
    >>> from zonoreach.sim.geometry import Obstacle
    >>> from zonoreach.sim.world import World
    >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.2])], goal=[2.0, 0.0])
    >>> obs = observe(w, [0.0, 0.0, 1.0, 0.0], Lidar(3, np.pi / 2), 3, [0, -0.5], [0.5, 0.5])
    >>> obs.lidar_ranges
    array([3.5, 0.8, 3.5])
    """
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
    scan = lidar.scan(world, state, rng)
    return Observation(
        state=np.array(scan.state),
        goal=np.array(world.goal),
        goal_radius=world.goal_radius,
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


def _observe_with(
    world: World,
    state: Any,
    lidar: Lidar,
    horizon: int,
    inputs: Robot | Scenario,
    step: int,
    rng: np.random.Generator | int | None,
) -> Observation:
    """Return `observe` with the input bounds, input names and ``dt`` of ``inputs``.

    ``inputs`` is the robot driven in an episode, or a scenario for its own observation.
    """
    return observe(
        world,
        state,
        lidar,
        horizon,
        inputs.input_lo,
        inputs.input_hi,
        dt=inputs.dt,
        step=step,
        rng=rng,
        input_names=inputs.input_names,
    )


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


#: Smallest half-thickness (m) of a segment piece, so that every piece is 2-D.
_FLOOR = 1e-6
#: Turning angle (rad) below which three hits count as collinear (rounding of exact hits).
_COLLINEAR = 1e-9


def _chunk_zonotope(P: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
    """Return centre (2,) and generators (2, 2) of a rectangle holding points P grown by t.

    The rectangle is aligned with the chord from the first to the last point; it contains
    the convex hull of P Minkowski-summed with the square of half-width t (hence the disk
    of radius t).
    """
    chord = P[-1] - P[0]
    length = float(np.hypot(*chord))
    u = chord / length if length > 1e-12 else np.array([1.0, 0.0])
    w = np.array([-u[1], u[0]])
    a, b = (P - P[0]) @ u, (P - P[0]) @ w
    c = P[0] + u * (a.max() + a.min()) / 2.0 + w * (b.max() + b.min()) / 2.0
    G = np.stack([u * ((a.max() - a.min()) / 2.0 + t), w * ((b.max() - b.min()) / 2.0 + t)], axis=1)
    return c, G


def _turn(a: FloatArray, b: FloatArray) -> float:
    """Return the unsigned angle (rad) between directions a and b."""
    return float(abs(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b)))


def _segment_thickness(P: FloatArray, i: int, lo: int, hi: int, eta: float) -> float:
    """Return the half-thickness t of the piece over the segment ``P[i] -> P[i + 1]``.

    ``lo .. hi`` are the indices of the run. The true boundary between two hits of one
    convex obstacle lies in the triangle between the chord and the neighbouring chords
    extended (a line meets a convex curve at most twice), and, with corners of at least
    90 degrees, in the Thales disk of the chord (within ``l / 2`` of it). The triangle's
    height ``l / (cot b1 + cot b2)`` (b1, b2 the turning angles at the two ends) is used
    when both neighbours exist and both angles are acute; it is 0 when a neighbouring
    chord is collinear with this one (three collinear boundary points: a flat face). The
    same bounds hold at a concave junction of two such obstacles (on the far side of the
    chord), which is why the piece is symmetric about the chord. With range noise the
    neighbour directions are unreliable and the Thales bound is used, plus ``2 eta``.
    """
    d = P[i + 1] - P[i]
    length = float(np.hypot(*d))
    thales = length / 2.0
    if eta > 0.0 or length == 0.0:
        return thales + 2.0 * eta
    b1 = _turn(P[i] - P[i - 1], d) if i - 1 >= lo else None
    b2 = _turn(d, P[i + 2] - P[i + 1]) if i + 2 <= hi else None
    # Three collinear hits of a convex boundary: the boundary contains the segment
    # between the outer two, so this chord is on a face.
    if (b1 is not None and b1 < _COLLINEAR) or (b2 is not None and b2 < _COLLINEAR):
        return 0.0
    if b1 is None or b2 is None or b1 >= np.pi / 2 or b2 >= np.pi / 2:
        return thales
    return min(thales, length / (1.0 / np.tan(b1) + 1.0 / np.tan(b2)))


def obstacles_from_lidar(
    ranges: Any,
    angles: Any,
    state: Any,
    detection_distance: float = 1.0,
    *,
    max_range: float = 3.5,
    noise: float = 0.0,
    max_link: float = 0.3,
    footprint_radius: float = 0.0,
    footprint_generators: int = 4,
) -> list[Zonotope]:
    """Return thin zonotopes along the lidar hits that cover what the beams could miss.

    Let ``c(r) = 2 r sin(dtheta / 2)`` be the gap between neighbouring beams (spacing
    ``dtheta``) at range r. A beam is *used* if it hit something (``range < max_range``)
    that may lie within the reach of the detection distance d (``range - noise - c(range)
    <= d``); its world-frame hit point is ``p_i``. Neighbouring used beams whose hits are
    at most ``max_link + 2 noise`` apart are *linked*: a run of linked beams traces one
    surface. The result holds two kinds of pieces, each a 2-generator zonotope (plus the
    footprint's generators when ``footprint_radius > 0``):

    * **Segment pieces**, one per linked pair (collinear neighbours on a flat face are
      merged into one piece): a rectangle along the chord ``p_i p_{i+1}`` (lengthened by
      ``noise`` at both ends), of half-thickness t on both sides. ``t = 0`` on a flat
      face (a neighbouring chord collinear with it), else the height of the triangle
      formed with the neighbouring chords at a corner hidden between the beams, at
      most the Thales bound ``l / 2`` (l the chord length), plus ``2 noise`` with noise.
    * **Gap pieces**, one per pair of neighbouring beams that are not linked and of which
      at least one is used (the ends of runs, depth jumps, lone hits): a rectangle
      covering the part of the wedge between the two beams with range in
      ``[min(r_i, r_{i+1}) - noise - c, d + noise + c]``, c the beam gap there.

    What the beams can miss, and why this covers it. Assume (A1) every obstacle is a
    convex polygon whose corners are at least 90 degrees (boxes, walls, the regular
    polygons of the built-in scenarios), (A2) every obstacle is wider, in every
    direction, than the beam gap ``c(d + max_link)``, and (A3) linked hits lie on one
    obstacle or on two obstacles meeting at a corner of at least 90 degrees. Then every
    obstacle boundary point q the sensor could see (nothing between it and the sensor)
    at a bearing between two used neighbouring beams, within range d, lies in a piece:

    * between linked beams, q is on the boundary chain between the two hits, which a
      line meets at most twice, so it lies in the triangle of the chord and the
      neighbouring chords, and (A1) in the Thales disk of the chord;
    * between beams that are not linked, q's obstacle is too wide to fit between the
      beams (A2), so it crosses one of the two rays, and beyond that ray's first hit;
      a corner of at least 90 degrees (A1) then reaches at most one beam gap nearer to
      the sensor than that hit, so q is in the gap piece.

    Not covered, by design: obstacles that break (A1)-(A3) (thin posts between beams,
    sharp corners pointing at the robot), anything beyond d, outside the field of view
    (beyond the outermost beams) or hidden behind other obstacles. The known map
    `World.obstacles` is the sound source when those matter. `tests/sim/test_lidar.py`
    checks the claim by ray casting thousands of bearings between the beams of random
    box worlds.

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
    max_link : float, default 0.3
        Largest distance between neighbouring hits that are joined (m).
    footprint_radius : float, default 0
        Robot footprint radius to grow each zonotope by (m).
    footprint_generators : int, default 4
        Generators of the footprint polygon (>= 2).

    Returns
    -------
    list of Zonotope
        2-D zonotopes (2 generators, plus q with a footprint): segment pieces and gap
        pieces, in beam order.

    Raises
    ------
    TypeError, ValueError
        On a bad argument (the message names it).

    Examples
    --------
    A flat wall 1 m ahead, seen by three beams (the whole field of view, so there is no
    gap beyond the outer beams): one segment piece of zero thickness along the wall.

    >>> a = np.array([-0.1, 0.0, 0.1])
    >>> Z = obstacles_from_lidar(1.0 / np.cos(a), a, [0.0, 0.0, 1.0, 0.0])
    >>> len(Z), bool(Z[0].contains([1.0, 0.05])), bool(Z[0].contains([0.99, 0.0]))
    (1, True, False)
    """
    r, a, x = _scan_arrays(ranges, angles, state)
    if r.shape[0] > 1 and np.any(np.diff(a) <= 0):
        raise ValueError("angles must be strictly increasing")
    d = as_nonnegative_float(detection_distance, "detection_distance")
    mr = as_nonnegative_float(max_range, "max_range")
    eta = as_nonnegative_float(noise, "noise")
    link = as_nonnegative_float(max_link, "max_link")
    disk = footprint_zonotope(footprint_radius, footprint_generators)
    B = r.shape[0]
    if B == 0:
        return []
    P = lidar_points(r, a, x)
    spacing = np.diff(a)
    hit = r < mr
    near = r - eta
    if B > 1:
        reach_gap = 2.0 * r * np.sin(np.maximum(np.r_[spacing, 0.0], np.r_[0.0, spacing]) / 2.0)
    else:
        reach_gap = np.zeros(1)
    used = hit & (near - reach_gap <= d)
    step = np.hypot(*(P[1:] - P[:-1]).T) if B > 1 else np.zeros(0)
    linked = used[:-1] & used[1:] & (step <= link + 2.0 * eta)

    pieces = _segment_pieces(P, used, linked, eta) + _gap_pieces(r, a, x, used, linked, eta, d)
    return [Zonotope(c, np.hstack([G, disk.generators])) for c, G in pieces]


def _segment_pieces(
    P: FloatArray, used: NDArray[np.bool_], linked: NDArray[np.bool_], eta: float
) -> list[tuple[FloatArray, FloatArray]]:
    """Return (centre, generators) of the segment pieces of every run of linked beams."""
    B = P.shape[0]
    out: list[tuple[FloatArray, FloatArray]] = []
    i = 0
    while i < B:
        if not used[i]:
            i += 1
            continue
        j = i
        while j < B - 1 and linked[j]:
            j += 1
        # Segment pieces over the run i..j, merging flat stretches.
        s = i
        while s < j:
            t = _segment_thickness(P, s, i, j, eta)
            e = s + 1
            while t == 0.0 and e < j and _segment_thickness(P, e, i, j, eta) == 0.0:
                e += 1
            u = P[e] - P[s]
            length = max(float(np.hypot(*u)), 1e-300)
            nrm = np.array([-u[1], u[0]]) / length
            # With noise the true hits may lie up to eta further along the chord.
            along = u / 2.0 * (1.0 + 2.0 * eta / length)
            out.append(((P[s] + P[e]) / 2.0, np.stack([along, nrm * max(t, _FLOOR)], axis=1)))
            s = e
        i = j + 1
    return out


def _gap_pieces(
    r: FloatArray,
    a: FloatArray,
    x: FloatArray,
    used: NDArray[np.bool_],
    linked: NDArray[np.bool_],
    eta: float,
    d: float,
) -> list[tuple[FloatArray, FloatArray]]:
    """Return (centre, generators) of the gap pieces between neighbours that are not linked
    (one of them used)."""
    psi = float(np.arctan2(x[3], x[2]))
    p0 = x[:2]
    spacing = np.diff(a)
    gap_at = lambda rho, k: 2.0 * rho * np.sin(spacing[k] / 2.0)  # noqa: E731
    out: list[tuple[FloatArray, FloatArray]] = []
    for k in range(r.shape[0] - 1):
        if linked[k] or not (used[k] or used[k + 1]):
            continue
        rho0 = float(min(r[k], r[k + 1])) - eta
        rho0 -= float(gap_at(max(rho0, 0.0), k))
        rho0 = max(rho0, 0.0)
        rho1 = d + eta
        rho1 += float(gap_at(rho1, k))
        if rho1 <= rho0:
            continue
        # The wedge slice rho0 <= range <= rho1 between the two rays lies in the
        # quadrilateral of the near chord and the tangent to the far arc (which meets
        # the rays at rho1 / cos(dtheta / 2)); cover it by a rectangle along the bisector.
        u0 = np.array([np.cos(psi + a[k]), np.sin(psi + a[k])])
        u1 = np.array([np.cos(psi + a[k + 1]), np.sin(psi + a[k + 1])])
        mid = (u0 + u1) / np.hypot(*(u0 + u1))
        far = rho1 / np.cos(spacing[k] / 2.0)
        V = np.stack(
            [
                p0 + rho0 * mid,
                p0 + rho0 * u0,
                p0 + far * u0,
                p0 + far * u1,
                p0 + rho0 * u1,
                p0 + rho1 * mid,
            ]
        )
        out.append(_chunk_zonotope(V, 0.0))
    return out

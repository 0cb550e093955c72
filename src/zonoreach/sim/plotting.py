"""Every figure of the simulator: worlds, closed-loop episodes and reach tubes (matplotlib).

matplotlib is the optional ``plot`` extra; it is imported only when a figure is drawn.
`save_episode_figure` draws on a `matplotlib.figure.Figure` with the Agg canvas, without
pyplot, so it works headless and never changes the global backend.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from zonoreach._validation import as_matrix, as_vector
from zonoreach.sim.episode import EpisodeRecord
from zonoreach.sim.world import World

__all__ = ["plot_episode", "plot_pose", "plot_tube_zoom", "plot_world", "save_episode_figure"]

#: Colours of the tube sets by status of the plan they belong to.
_TUBE_COLOR = "tab:blue"
_TRAJ_COLOR = "black"
_COLLISION_COLOR = "tab:red"


def _outline(shape: Any, **style: Any) -> Any:
    """Return an unfilled dashed orange polygon patch of a 2-D set (an inflated obstacle)."""
    from matplotlib.patches import Polygon

    kw: dict[str, Any] = {
        "closed": True,
        "fill": False,
        "edgecolor": "tab:orange",
        "linestyle": "--",
    }
    kw.update(style)
    return Polygon(shape.vertices(), **kw)


def plot_world(world: World, ax: Any = None, *, inflated: bool = False, **kwargs: Any) -> Any:
    """Draw the obstacles, walls, goal disk and (optionally) the inflated obstacles.

    Parameters
    ----------
    world : World
        The world to draw.
    ax : matplotlib Axes, optional
        Axes to draw into; a new figure is made (via pyplot) if None.
    inflated : bool, default False
        Also outline each obstacle grown by the footprint polygon.
    **kwargs
        Passed to the obstacle patches (e.g. ``facecolor``).

    Returns
    -------
    matplotlib Axes
        The axes drawn into, with equal aspect (units m).

    Raises
    ------
    TypeError
        ``world`` is not a `World`.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> from zonoreach.sim.geometry import Obstacle
    >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.2])], goal=[2.0, 0.0])
    >>> ax = plot_world(w, Figure().add_subplot(), inflated=True)
    >>> type(ax).__name__, len(ax.patches)    # obstacle, its inflation, goal disk
    ('Axes', 3)
    """
    if not isinstance(world, World):
        raise TypeError(f"world must be a World, got {type(world).__name__}")
    from matplotlib.patches import Circle, Polygon

    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    style = {"facecolor": "0.6", "edgecolor": "0.2", "linewidth": 0.8}
    style.update(kwargs)
    for o in world.obstacles:
        ax.add_patch(Polygon(o.vertices, closed=True, **style))
    for o in world.wall_obstacles:
        ax.add_patch(Polygon(o.vertices, closed=True, facecolor="0.3", edgecolor="0.3"))
    if inflated:
        for o in world.all_obstacles:
            shape = o.inflated(world.robot_radius, world.footprint_generators)
            ax.add_patch(_outline(shape, linewidth=0.8))
    ax.add_patch(Circle(tuple(world.goal), world.goal_radius, color="tab:red", alpha=0.6))
    ax.plot(*world.goal, marker="x", color="tab:red")
    ax.set_aspect("equal")
    ax.autoscale_view()
    return ax


def plot_pose(world: World, state: Any, path: Any = None, ax: Any = None) -> Any:
    """Draw the world, the path so far and the robot's footprint and heading (no axes).

    The view of `zonoreach.sim.gym_env.ZonoreachNavEnv.render`: the arena with its walls
    fills the axes, the footprint is a disk of `World.robot_radius` and the heading a line
    twice as long.

    Parameters
    ----------
    world : World
    state : array_like, shape (n,), n >= 4
        Robot state ``[px, py, cos psi, sin psi, ...]``.
    path : array_like, shape (k, 2), optional
        Positions driven so far (m); default the current position only.
    ax : matplotlib Axes, optional
        Axes to draw into (default: a new figure via pyplot).

    Returns
    -------
    matplotlib Axes

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> from zonoreach.sim.geometry import Obstacle
    >>> w = World([Obstacle.box([1.0, 0.0], [0.2, 0.2])], goal=[2.0, 0.0], bounds=(-1, 3, -1, 1))
    >>> ax = plot_pose(w, [0.0, 0.0, 1.0, 0.0], [[-0.5, 0.0], [0.0, 0.0]], Figure().add_subplot())
    >>> [float(v) for v in ax.get_xlim()], len(ax.lines)   # goal mark, path, heading
    ([-1.2, 3.2], 3)
    """
    from matplotlib.patches import Circle

    x = as_vector(state, "state")
    ax = plot_world(world, ax)
    if world.bounds is not None:
        x0, x1, y0, y1 = world.bounds
        t = world.wall_thickness
        ax.set_xlim(x0 - t, x1 + t)
        ax.set_ylim(y0 - t, y1 + t)
    ax.set_axis_off()
    P = np.asarray(x[:2]).reshape(1, 2) if path is None else as_matrix(path, "path", cols=2)
    ax.plot(P[:, 0], P[:, 1], color="tab:blue", linewidth=1.0)
    ax.add_patch(Circle((x[0], x[1]), world.robot_radius, color="tab:blue", alpha=0.8))
    psi = math.atan2(x[3], x[2])
    r = 2.0 * world.robot_radius
    ax.plot([x[0], x[0] + r * math.cos(psi)], [x[1], x[1] + r * math.sin(psi)], color="k")
    return ax


def plot_episode(
    record: EpisodeRecord,
    world: World,
    ax: Any = None,
    *,
    tubes: bool = True,
    inflated: bool = True,
    title: str | None = None,
) -> Any:
    """Return a matplotlib Axes showing one episode in the position plane.

    Draws the obstacles and walls (`plot_world`), the inflated obstacles the filter sees
    as faint dashed outlines, the goal disk, the recorded reach tubes (`EpisodeRecord.tubes`,
    sets ``R_1 .. R_K`` of each snapshot, lighter further ahead), the true trajectory, the
    start, open diamonds where the filter adjusted (bent) the plan and squares where it
    fell back to its backup, and a red cross where the footprint first overlapped an
    obstacle. The default title gives the outcome, the mean applied speed and the
    smallest clearance.

    Parameters
    ----------
    record : EpisodeRecord
        The episode.
    world : World
        The world it ran in.
    ax : matplotlib Axes, optional
        Axes to draw into (default: a new figure via pyplot).
    tubes : bool, default True
        Draw the recorded tubes.
    inflated : bool, default True
        Draw the inflated obstacles.
    title : str, optional
        Axes title; default a one-line summary of the episode.

    Returns
    -------
    matplotlib Axes
        The axes drawn into (equal aspect, axes in m), with a legend and the title.

    Raises
    ------
    TypeError
        ``record`` is not an `EpisodeRecord` or ``world`` not a `World`.
    ImportError
        matplotlib is missing (``pip install zonoreach[plot]``).

    Examples
    --------
    An unfiltered straight drive into a box; the collision is marked. Drawing on a
    `matplotlib.figure.Figure` keeps pyplot and the global backend out of it:

    >>> import numpy as np
    >>> from matplotlib.figure import Figure
    >>> from zonoreach.sim import Lidar, Obstacle, Unicycle, World
    >>> from zonoreach.sim.arms import Unfiltered
    >>> from zonoreach.sim.episode import run_episode
    >>> world = World([Obstacle.box([0.4, 0.0], [0.1, 0.5])], goal=[2.0, 0.0])
    >>> rec = run_episode(world, Unicycle(), Straight(), Unfiltered([0, -0.5], [0.1, 0.5]), rng=0,
    ...                   max_steps=40, x0=[0.0, 0.0, 1.0, 0.0], lidar=Lidar(5), horizon=3)
    >>> ax = plot_episode(rec, world, Figure().add_subplot())
    >>> rec.termination, [t.get_text() for t in ax.get_legend().get_texts()]
    ('collision', ['trajectory', 'start', 'collision'])
    """
    if not isinstance(record, EpisodeRecord):
        raise TypeError(f"record must be an EpisodeRecord, got {type(record).__name__}")
    if not isinstance(world, World):
        raise TypeError(f"world must be a World, got {type(world).__name__}")
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(7, 6))
    plot_world(world, ax, inflated=False)
    if inflated:
        for o in world.all_obstacles:
            shape = o.inflated(world.robot_radius, world.footprint_generators)
            ax.add_patch(_outline(shape, alpha=0.45, linewidth=0.7))
    if tubes:
        _draw_tubes(ax, record)
    _draw_path(ax, record)
    _frame(ax, world)
    ax.set_title(_summary(record) if title is None else title, fontsize=9)
    ax.legend(loc="upper left", fontsize=8)
    return ax


def _draw_tubes(ax: Any, record: EpisodeRecord) -> None:
    """Fill the sets R_1 .. R_K of every recorded tube, lighter further ahead."""
    from matplotlib.patches import Polygon

    for snap in record.tubes:
        K = len(snap.sets) - 1
        # R_0 is the (tiny) localisation box; the sets ahead carry the information.
        for j, Z in enumerate(snap.sets[1:], start=1):
            ax.add_patch(
                Polygon(
                    Z.vertices(),
                    closed=True,
                    facecolor=_TUBE_COLOR,
                    edgecolor=_TUBE_COLOR,
                    alpha=0.35 * (1.0 - 0.5 * (j - 1) / max(K, 1)),
                    linewidth=0.5,
                )
            )


def _draw_path(ax: Any, record: EpisodeRecord) -> None:
    """Draw the trajectory, its start, the adjusted and backup steps and the collision."""
    P = record.trajectory[:, :2]
    ax.plot(P[:, 0], P[:, 1], color=_TRAJ_COLOR, linewidth=1.2, label="trajectory")
    ax.plot(*P[0], marker="o", color=_TRAJ_COLOR, markersize=5, label="start")
    status = np.array(record.statuses, dtype=object)
    for name, marker, color in (("adjusted", "D", "tab:orange"), ("backup", "s", "tab:red")):
        k = np.flatnonzero(status == name)
        if k.size:
            label = "filter bent the plan" if name == "adjusted" else "backup plan"
            ax.plot(
                P[k, 0],
                P[k, 1],
                linestyle="none",
                marker=marker,
                markersize=4,
                markerfacecolor="none",
                color=color,
                label=f"{label} ({k.size} step{'s' if k.size > 1 else ''})",
            )
    hit = record.collision_step
    if hit is not None:
        ax.plot(*P[hit], marker="X", color=_COLLISION_COLOR, markersize=10, label="collision")


def _frame(ax: Any, world: World) -> None:
    """Set the limits (the arena and its walls, if bounded), equal aspect and axis labels."""
    if world.bounds is not None:
        x0, x1, y0, y1 = world.bounds
        pad = world.wall_thickness + 0.1
        ax.set_xlim(x0 - pad, x1 + pad)
        ax.set_ylim(y0 - pad, y1 + pad)
    else:
        ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _summary(record: EpisodeRecord) -> str:
    """Return the one-line default title of `plot_episode`."""
    speed = float(record.inputs[:, 0].mean()) if record.n_steps else 0.0
    return (
        f"{record.scenario or 'episode'} | {record.arm or 'filter'} | "
        f"{record.planner or 'planner'}: {record.termination} after {record.n_steps} "
        f"steps, mean speed {speed:.2f} m/s, min clearance {record.min_clearance:.3f} m"
    )


def _closest_snapshot(record: EpisodeRecord, world: World) -> int | None:
    """Return the index of the tube snapshot taken nearest to an obstacle, or None."""
    if not record.tubes:
        return None
    steps = np.array([snap.step for snap in record.tubes])
    clear = np.atleast_1d(world.clearance(record.trajectory[steps, :2]))
    return int(np.argmin(clear))


def plot_tube_zoom(
    record: EpisodeRecord,
    world: World,
    ax: Any = None,
    *,
    snapshot: int | None = None,
    halfwidth: float = 0.3,
) -> Any:
    """Return a matplotlib Axes zoomed onto one recorded reach tube and its surroundings.

    The tubes of a whole episode are small next to the world (a few centimetres per step),
    so this view shows one snapshot up close: the sets ``R_0 .. R_K`` with their edges,
    the inflated obstacles the filter checked them against, and the true trajectory.

    Parameters
    ----------
    record : EpisodeRecord
    world : World
    ax : matplotlib Axes, optional
        Axes to draw into (default: a new figure via pyplot).
    snapshot : int, optional
        Index into ``record.tubes``; default the snapshot taken closest to an obstacle.
    halfwidth : float, default 0.3
        Half side of the square window around the tube's first set (m).

    Returns
    -------
    matplotlib Axes
        The axes drawn into: a ``2 halfwidth`` square window (m) centred on the
        snapshot's ``R_0``, titled with the clearance at that step.

    Raises
    ------
    TypeError
        ``record`` is not an `EpisodeRecord` or ``world`` not a `World`.
    ValueError
        The record has no tubes, or ``snapshot`` is out of range.
    ImportError
        matplotlib is missing (``pip install zonoreach[plot]``).

    Examples
    --------
    Tubes come from a `zonoreach.adjust.SafetyFilter`; to stay fast, this example
    attaches a hand-made two-set tube to an unfiltered record:

    >>> import dataclasses
    >>> import numpy as np
    >>> from matplotlib.figure import Figure
    >>> from zonoreach.sets import Zonotope
    >>> from zonoreach.sim import Lidar, Obstacle, Unicycle, World
    >>> from zonoreach.sim.arms import Unfiltered
    >>> from zonoreach.sim.episode import TubeSnapshot, run_episode
    >>> world = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
    >>> rec = run_episode(world, Unicycle(), Still(), Unfiltered([0, -0.5], [0.1, 0.5]), rng=0,
    ...                   max_steps=3, x0=[0.0, 0.0, 1.0, 0.0], lidar=Lidar(5), horizon=2)
    >>> tube = (Zonotope.box([0.0, 0.0], [0.01, 0.01]), Zonotope.box([0.02, 0.0], [0.02, 0.02]))
    >>> rec = dataclasses.replace(rec, tubes=(TubeSnapshot(0, tube, True),))
    >>> ax = plot_tube_zoom(rec, world, Figure().add_subplot(), halfwidth=0.5)
    >>> [float(v) for v in ax.get_xlim()], ax.get_title()
    ([-0.5, 0.5], 'tube at step 0 (clearance 0.695 m)')
    >>> plot_tube_zoom(rec, world, snapshot=1)
    Traceback (most recent call last):
    ...
    ValueError: snapshot must be in [0, 1), got 1
    """
    if not isinstance(record, EpisodeRecord):
        raise TypeError(f"record must be an EpisodeRecord, got {type(record).__name__}")
    if not isinstance(world, World):
        raise TypeError(f"world must be a World, got {type(world).__name__}")
    if not record.tubes:
        raise ValueError("record has no tubes (run the episode with record_tubes_every > 0)")
    i = _closest_snapshot(record, world) if snapshot is None else int(snapshot)
    if i is None or not 0 <= i < len(record.tubes):
        raise ValueError(f"snapshot must be in [0, {len(record.tubes)}), got {snapshot}")
    from matplotlib.patches import Polygon

    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(5, 5))
    snap = record.tubes[i]
    plot_world(world, ax, inflated=True)
    for j, Z in enumerate(snap.sets):
        ax.add_patch(
            Polygon(
                Z.vertices(),
                closed=True,
                facecolor=_TUBE_COLOR,
                edgecolor="navy",
                alpha=0.25 if j else 0.5,
                linewidth=0.8,
                label="reach sets R_0..R_K" if j == 0 else None,
            )
        )
    P = record.trajectory[:, :2]
    ax.plot(P[:, 0], P[:, 1], color=_TRAJ_COLOR, linewidth=1.0, marker=".", markersize=2)
    c = snap.sets[0].center
    h = float(halfwidth)
    ax.set_xlim(c[0] - h, c[0] + h)
    ax.set_ylim(c[1] - h, c[1] + h)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    clear = float(world.clearance(record.trajectory[snap.step, :2]))
    ax.set_title(f"tube at step {snap.step} (clearance {clear:.3f} m)", fontsize=9)
    ax.legend(loc="upper left", fontsize=8)
    return ax


def save_episode_figure(
    record: EpisodeRecord,
    world: World,
    path: str | Path,
    *,
    dpi: int = 120,
    **kwargs: Any,
) -> Path:
    """Return the path of a PNG (or any matplotlib format) showing the episode.

    Draws `plot_episode` on a new `matplotlib.figure.Figure` with the Agg canvas (no
    pyplot, no global backend change) and, when the record has tubes, `plot_tube_zoom`
    beside it; the format follows the suffix.

    Parameters
    ----------
    record : EpisodeRecord
    world : World
    path : str or Path
        Output file; parent directories must exist.
    dpi : int, default 120
    **kwargs
        Passed to `plot_episode` (``tubes``, ``inflated``, ``title``).

    Returns
    -------
    Path

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from zonoreach.sim import Lidar, Obstacle, Unicycle, World
    >>> from zonoreach.sim.arms import Unfiltered
    >>> from zonoreach.sim.episode import run_episode
    >>> world = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
    >>> rec = run_episode(world, Unicycle(), Straight(), Unfiltered([0, -0.5], [0.1, 0.5]), rng=0,
    ...                   max_steps=20, x0=[0.0, 0.0, 1.0, 0.0], lidar=Lidar(5), horizon=3)
    >>> out = save_episode_figure(rec, world, os.path.join(tempfile.mkdtemp(), "e.png"))
    >>> out.read_bytes()[:4] == b"\\x89PNG"
    True
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(path)
    zoom = bool(record.tubes) and kwargs.get("tubes", True)
    fig = Figure(figsize=(12, 6) if zoom else (7, 6))
    FigureCanvasAgg(fig)
    if zoom:
        grid = fig.add_gridspec(1, 2, width_ratios=(7, 5))
        plot_episode(record, world, fig.add_subplot(grid[0, 0]), **kwargs)
        plot_tube_zoom(record, world, fig.add_subplot(grid[0, 1]))
    else:
        plot_episode(record, world, fig.add_subplot(1, 1, 1), **kwargs)
    fig.tight_layout()
    fig.savefig(out, dpi=int(np.clip(dpi, 20, 600)))
    return out

"""Draw the documentation's figures from the library: ``python docs/scripts/make_figures.py``.

Every figure under ``docs/figures/`` is computed here with zonoreach itself (seeded, so a
rerun on the same code draws the same picture); none is drawn by hand. ``make figures``
runs this script; rerun it when the code behind a figure changes, and commit the PNGs.

========================  ==============================================================
``sets.png``              concepts/sets.md: an intersection, the emptiness LP's two
                          verdicts with their certificates, and order reduction
``tubes.png``             concepts/reachability.md: the three reach models' tubes for one
                          plan, over Monte-Carlo rollouts of the true robot
``filter_step.png``       concepts/guarantee.md: one filter step, the proposed plan's tube
                          against the verified plan's tube with its braking tail
``demo.png``              index.md: the closed-loop demo (``zonoreach demo``)
========================  ==============================================================

Usage: ``python docs/scripts/make_figures.py [--out DIR] [NAME ...]``, NAME without ``.png``
(default: all figures, into ``docs/figures``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from zonoreach.adjust import SafetyFilter
from zonoreach.datadriven import (
    UNICYCLE_FEATURES,
    Dataset,
    LiftedReach,
    LipschitzReach,
    audit_tube,
)
from zonoreach.experimental import ScheduledReach
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle, collect_data
from zonoreach.sim.geometry import footprint_zonotope

DOCS = Path(__file__).resolve().parents[1]
DPI = 110


def _robot_data():
    robot = Unicycle()
    data = collect_data(robot, samples=600, rng=0)
    W = Zonotope.box(*robot.noise_box)
    return robot, data, W


def sets(path: Path) -> None:
    """Intersection, emptiness verdicts with certificates, and Girard reduction."""
    fig, axes = plt.subplots(1, 3, figsize=(12.5, 4.0))

    ax = axes[0]
    Z = Zonotope([0.0, 0.0], [[0.5, 0.2, 0.1], [0.0, 0.3, -0.2]])
    box = Zonotope.box([0.6, 0.3], [0.3, 0.2])
    C = Z & box
    Z.plot(ax, color="tab:blue", alpha=0.3, label="Z = <c, G>")
    box.plot(ax, color="tab:orange", alpha=0.3, label="box")
    C.plot(ax, color="tab:red", alpha=0.8, label="Z & box (ConZonotope)")
    pts = Z.sample(400, rng=0)
    ax.scatter(*pts.T, s=2, color="k", label="samples c + G xi")
    ax.set_title(f"intersection: {C.n_constraints} equality constraints")
    ax.legend(loc="lower right", fontsize=7)

    ax = axes[1]
    near = Zonotope.box([0.75, 0.45], [0.2, 0.2])
    far = Zonotope.box([1.1, -0.75], [0.2, 0.2])
    Z.plot(ax, color="tab:blue", alpha=0.3)
    for other, color in ((near, "tab:red"), (far, "tab:green")):
        res = (Z & other).emptiness()
        assert res.certificate.verify(Z & other)
        verdict = "empty" if res.empty else "non-empty"
        label = f"v* = {res.v:.2f}: {verdict}, {res.certificate.kind} certificate"
        other.plot(ax, color=color, alpha=0.35, label=label)
        if not res.empty:
            point = res.point(Z & other)
            ax.plot(*point, "k*", ms=10, label="witness point c + G z")
    ax.set_title("the emptiness LP: non-empty iff v* <= 1")
    ax.legend(loc="upper left", fontsize=7)

    ax = axes[2]
    rng = np.random.default_rng(3)
    angles = np.sort(rng.uniform(0.0, np.pi, 20))
    G = np.vstack([np.cos(angles), np.sin(angles)]) * rng.uniform(0.02, 0.12, 20)
    Z20 = Zonotope([0.0, 0.0], G)
    for order, color in ((1, "tab:red"), (2, "tab:orange")):
        R = Z20.reduce("girard", order=order)
        R.plot(ax, color=color, alpha=0.25, label=f"girard, order {order}: {R.n_generators} gens")
    Z20.plot(ax, color="tab:blue", alpha=0.6, label=f"Z: {Z20.n_generators} generators")
    ax.set_title("order reduction encloses the set")
    ax.legend(loc="upper left", fontsize=7)

    for ax in axes:
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _lifted(data: Dataset, W: Zonotope) -> LiftedReach:
    """The lifted model with the sim's unicycle settings (`zonoreach.sim.make_model`)."""
    return LiftedReach.fit(data, W, features=UNICYCLE_FEATURES, invariant_dims=(0, 1))


def tubes(path: Path) -> None:
    """The three reach models' position tubes for one turning plan, with an audit each."""
    robot, data, W = _robot_data()
    models = {
        "LipschitzReach (paper Alg. 2)": LipschitzReach.fit(data, W, invariant_dims=(0, 1)),
        "ScheduledReach (heading windows)": ScheduledReach.fit(data, W, invariant_dims=(0, 1)),
        "LiftedReach (default)": _lifted(data, W),
    }
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    R0 = Zonotope.box(x0, [0.01, 0.01, 0.002, 0.002])
    plan = np.tile([0.4, 0.5], (8, 1))  # 8 steps of (v, omega): a left arc

    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.6))
    for ax, (name, model) in zip(axes, models.items(), strict=True):
        tube = model.reach(R0, plan)
        audit = audit_tube(robot, R0, plan, tube, n=300, rng=1)
        assert audit.sound, name  # the caption says every rollout stays inside
        for k, R in enumerate(tube.project((0, 1))):
            R.plot(ax, color=plt.cm.viridis(k / len(tube)), alpha=0.25)
        ax.scatter(*audit.states[:, :, :2].reshape(-1, 2).T, s=1, color="k")
        area = tube.sets[-1].project((0, 1)).area()
        ax.set_title(
            f"{name}\nlast set {area * 1e4:.1f} cm$^2$, "
            f"rollouts inside: {audit.inside_fraction.min():.3f}",
            fontsize=9,
        )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("y [m]")
    fig.suptitle("position tubes R_0..R_8 (colour: step) and 300 rollouts of the true robot")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def filter_step(path: Path) -> None:
    """One filter step: a plan into a wall, the tube that fails, the tube that is accepted."""
    robot, data, W = _robot_data()
    model = _lifted(data, W)
    halfwidth = [0.01, 0.01, 0.002, 0.002]
    safety = SafetyFilter(
        model, robot.input_lo, robot.input_hi, first_step_hi=[0.1, 0.5], x0_halfwidth=halfwidth
    )
    wall = Zonotope.box([0.40, 0.0], [0.05, 0.4])
    inflated = wall + footprint_zonotope(0.105)
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    proposed = np.tile([0.5, 0.0], (6, 1))
    # The tube of the proposed plan as the filter sees it: clipped, braking step appended.
    clipped = np.clip(proposed, robot.input_lo, robot.input_hi)
    clipped[0] = np.minimum(clipped[0], [0.1, 0.5])
    braked = np.vstack([clipped, np.zeros((1, 2))])
    R0 = Zonotope.box(x0, halfwidth)
    rejected = model.reach(R0, braked)
    result = safety.step(x0, proposed, [inflated])
    accepted = model.reach(R0, result.plan)

    fig, ax = plt.subplots(figsize=(9.0, 3.6))
    inflated.plot(ax, color="tab:red", alpha=0.12, label="wall + footprint (what is checked)")
    wall.plot(ax, color="tab:red", alpha=0.6, label="wall")
    hit = [(R & inflated.to_conzonotope()).emptiness().v <= 1.0 for R in rejected.project((0, 1))]
    assert any(hit), "the proposed plan of the figure must collide"
    for k, R in enumerate(rejected.project((0, 1))[1:], start=1):
        first = hit.index(hit[k], 1) == k
        label = (
            ("proposed plan: meets the wall" if hit[k] else "proposed plan: clear")
            if first
            else None
        )
        R.plot(ax, color="tab:red" if hit[k] else "tab:gray", alpha=0.35, label=label)
    assert all((R & inflated).emptiness().v > 1.0 for R in accepted.project((0, 1)))
    label = f"{result.status} plan (braking tail included): all sets disjoint"
    for R in accepted.project((0, 1))[1:]:
        R.plot(ax, color="tab:blue", alpha=0.35, label=label)
        label = None
    ax.plot(*x0[:2], "ko", ms=4, label="x_k")
    ax.set_aspect("equal")
    ax.set_xlim(-0.05, 0.55)
    ax.set_ylim(-0.12, 0.12)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    ax.set_title(
        f"one filter step: proposed v = 0.5 m/s into the wall, status {result.status!r}, "
        f"applied u = {np.round(result.u, 3).tolist()}",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def demo(path: Path) -> None:
    """The figure of ``zonoreach demo`` (cubic world, heuristic planner, seed 0)."""
    cmd = [sys.executable, "-m", "zonoreach.cli", "demo", "--out", str(path)]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


FIGURES: dict[str, Callable[[Path], None]] = {
    "sets": sets,
    "tubes": tubes,
    "filter_step": filter_step,
    "demo": demo,
}
"""Figure name -> the function that draws ``docs/figures/<name>.png``."""


def main(argv: list[str] | None = None) -> int:
    """Draw the figures named in ``argv`` (all by default) and return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DOCS / "figures")
    parser.add_argument("names", nargs="*", metavar="NAME", help=", ".join(FIGURES))
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(FIGURES))
    if unknown:
        parser.error(f"unknown figure(s) {unknown}; choose from {list(FIGURES)}")
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.names or FIGURES:
        path = args.out / f"{name}.png"
        FIGURES[name](path)
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

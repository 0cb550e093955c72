"""Does the filter let a careful robot arrive? A scripted measurement (not a unit test).

A map-aware planner that never collides on its own (a cost-to-go field on a grid of the
known map, with a clearance margin, followed by a unicycle pursuit controller) drives
randomised cubic worlds, unfiltered and behind `SafetyFilter` at full speed (no first-step
cap). Reported per arm: goals, collisions, median steps to goal, the share of
filter-changed ("adjusted") steps that apply v = 0, and the filter's mean/p99 step time.

Run from the repository root::

    PYTHONPATH=src python -m benchmarks.arrival [--seeds 6] [--cap] [--model lifted]

``--cap`` adds the paper's first-step cap ``v <= 0.1`` to the filter (the sim's
``make_filter`` setting of today).
"""

from __future__ import annotations

import argparse
import heapq
import time
from typing import Any

import numpy as np

from zonoreach.adjust import SafetyFilter
from zonoreach.sim import make_model, run_episode
from zonoreach.sim.arms import SIM_X0_HALFWIDTH, Unfiltered, make_robot
from zonoreach.sim.scenarios import cubic_world

GRID = 0.05
MARGIN = 0.04  # clearance (m) the planner keeps from every obstacle and wall


def cost_to_go(
    world: Any, margin: float = MARGIN
) -> tuple[np.ndarray, tuple[float, float], np.ndarray]:
    """Return the Dijkstra cost-to-go (m, clearance-weighted) to the goal on a grid."""
    x0, x1, y0, y1 = world.bounds
    xs, ys = np.arange(x0, x1 + GRID / 2, GRID), np.arange(y0, y1 + GRID / 2, GRID)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    clear = world.clearance(np.stack([X.ravel(), Y.ravel()], axis=1)).reshape(X.shape)
    free = clear > margin
    cost = np.full(X.shape, np.inf)
    g = (int(np.rint((world.goal[0] - x0) / GRID)), int(np.rint((world.goal[1] - y0) / GRID)))
    cost[g] = 0.0
    heap = [(0.0, g)]
    steps = [(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0)]
    while heap:
        c, (i, j) = heapq.heappop(heap)
        if c > cost[i, j]:
            continue
        for a, b in steps:
            p, q = i + a, j + b
            if 0 <= p < X.shape[0] and 0 <= q < X.shape[1] and free[p, q]:
                # Prefer clearance: a cell near an obstacle costs more.
                w = GRID * np.hypot(a, b) * (1.0 + 0.01 / max(clear[p, q] - margin, 0.01))
                if c + w < cost[p, q]:
                    cost[p, q] = c + w
                    heapq.heappush(heap, (c + w, (p, q)))
    return cost, (x0, y0), clear


class CarefulPlanner:
    """Follow the cost-to-go field at full speed; turn in place when facing away."""

    def __init__(
        self, world: Any, v_max: float = 0.5, w_max: float = 0.5, margin: float = MARGIN
    ) -> None:
        self.cost, self.origin, _ = cost_to_go(world, margin)
        self.goal = np.asarray(world.goal, dtype=float)
        self.v_max, self.w_max = v_max, w_max

    def _target(self, p: np.ndarray) -> np.ndarray:
        """Return a point ~0.3 m down the cost-to-go field from ``p``."""
        i = int(np.rint((p[0] - self.origin[0]) / GRID))
        j = int(np.rint((p[1] - self.origin[1]) / GRID))
        for _ in range(6):
            best = (self.cost[i, j], i, j)
            for a in (-1, 0, 1):
                for b in (-1, 0, 1):
                    p_, q_ = i + a, j + b
                    if 0 <= p_ < self.cost.shape[0] and 0 <= q_ < self.cost.shape[1]:
                        best = min(best, (self.cost[p_, q_], p_, q_))
            if best[1:] == (i, j):
                break
            i, j = best[1], best[2]
        t = np.array([self.origin[0] + i * GRID, self.origin[1] + j * GRID])
        return self.goal if np.hypot(*(self.goal - p)) < 0.35 else t

    def _control(self, x: np.ndarray) -> np.ndarray:
        p, psi = x[:2], np.arctan2(x[3], x[2])
        d = self._target(p) - p
        err = (np.arctan2(d[1], d[0]) - psi + np.pi) % (2 * np.pi) - np.pi
        v = self.v_max * max(0.0, np.cos(err)) ** 4
        return np.array([v, np.clip(2.0 * err, -self.w_max, self.w_max)])

    def plan(self, obs: Any) -> np.ndarray:
        x = np.array(obs.state, dtype=float)
        rows = []
        for _ in range(obs.horizon):
            u = self._control(x)
            rows.append(u)
            psi = np.arctan2(x[3], x[2]) + obs.dt * u[1]
            x = np.array(
                [x[0] + obs.dt * u[0] * x[2], x[1] + obs.dt * u[0] * x[3], np.cos(psi), np.sin(psi)]
            )
        return np.array(rows)


def run(
    seeds: int, cap: bool, kind: str, max_steps: int, margin: float, verbose: bool = False
) -> None:
    rows = []
    for arm in ("none", "filter"):
        goals, collisions, steps, v0, adj, times = 0, 0, [], 0, 0, []
        t0 = time.perf_counter()
        for seed in range(seeds):
            sc = cubic_world(seed=seed, randomize=True)
            robot = make_robot(sc)
            if arm == "none":
                f: Any = Unfiltered(sc.input_lo, sc.input_hi)
            else:
                first_hi = sc.input_hi.copy()
                if cap:
                    first_hi[0] = 0.1
                f = SafetyFilter(
                    make_model(robot, kind),
                    sc.input_lo,
                    sc.input_hi,
                    first_step_hi=first_hi,
                    x0_halfwidth=SIM_X0_HALFWIDTH,
                    n_brake=1,
                    time_budget=3600.0,
                )
            rec = run_episode(
                sc,
                robot,
                CarefulPlanner(sc.world, margin=margin),
                f,
                rng=seed,
                max_steps=max_steps,
            )
            goals += rec.goal_reached
            collisions += rec.collided
            if rec.goal_reached:
                steps.append(rec.n_steps)
            st = np.array(rec.statuses)
            is_adj = st == "adjusted"
            adj += int(is_adj.sum())
            v0 += int((is_adj & (rec.inputs[:, 0] <= 1e-9)).sum())
            times.extend(rec.filter_times.tolist())
            if verbose:
                print(
                    f"  {arm} seed {seed}: {rec.termination} after {rec.n_steps} steps, "
                    f"adjusted {int(is_adj.sum())}, of which v=0 "
                    f"{int((is_adj & (rec.inputs[:, 0] <= 1e-9)).sum())}, min clearance "
                    f"{rec.min_clearance:.3f}",
                    flush=True,
                )
        med = float(np.median(steps)) if steps else float("nan")
        share = v0 / adj if adj else float("nan")
        rows.append(
            f"{arm:7s} goals {goals}/{seeds}  collisions {collisions}  median steps {med:.0f}  "
            f"adjusted {adj}  v=0 share {share:.2f}  filter mean "
            f"{1e3 * np.mean(times):.2f} ms p99 {1e3 * np.percentile(times, 99):.2f} ms  "
            f"({time.perf_counter() - t0:.0f} s)"
        )
        print(rows[-1], flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--cap", action="store_true")
    ap.add_argument("--model", default="lifted")
    ap.add_argument("--max-steps", type=int, default=600)
    ap.add_argument("--margin", type=float, default=MARGIN)
    ap.add_argument("--verbose", action="store_true")
    a = ap.parse_args()
    run(a.seeds, a.cap, a.model, a.max_steps, a.margin, a.verbose)


if __name__ == "__main__":
    main()

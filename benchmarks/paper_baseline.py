"""A paper-faithful safety-filter step, for in-process speed comparisons only.

It does what the paper's public code does per filter step: one `scipy.optimize.linprog`
per (reach set, obstacle) pair, the equality duals as the gradient, and at most three
projected-gradient iterations with a fixed step, recomputing the tube every iteration.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import linprog

from zonoreach.sets import Zonotope


def _lp(R: Zonotope, O: Zonotope) -> tuple[float, np.ndarray]:
    C = R & O
    p = C.n_generators
    # Variables [z (p), v]: min v s.t. A z = b, z - v <= 0, -z - v <= 0.
    c = np.zeros(p + 1)
    c[-1] = 1.0
    A_ub = np.block([[np.eye(p), -np.ones((p, 1))], [-np.eye(p), -np.ones((p, 1))]])
    A_eq = np.concatenate([C.A, np.zeros((C.A.shape[0], 1))], axis=1)
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(2 * p), A_eq=A_eq, b_eq=C.b, bounds=(None, None))
    return float(res.fun), np.asarray(res.eqlin.marginals)


def paper_step(model, R0, plan, obstacles, lo, hi, gamma=0.05, iterations=3):
    """Return ``(plan, safe)`` after at most ``iterations`` paper-style gradient steps."""
    p = np.clip(plan, lo, hi)
    safe = False
    for _ in range(iterations + 1):
        tube = model.reach(R0, p)
        grad = np.zeros_like(p)
        safe = True
        for k in range(1, len(tube.sets)):
            R = tube.sets[k].project((0, 1))
            for O in obstacles:
                v, lam = _lp(R, O)
                if v <= 1.0:
                    safe = False
                    g_c = -lam[-2:]  # dv/dc_R
                    grad -= np.einsum("d,hdm->hm", g_c, tube.jacobians[k][:, :2, :])
        if safe:
            break
        p = np.clip(p - gamma * grad, lo, hi)
    return p, safe


def baseline_ms(model, R0, plan, obstacles, input_lo, input_hi, rounds=5):
    """Return the median time (ms) of `paper_step` over ``rounds`` runs, in this process.

    The plan boxes are ``input_lo``/``input_hi`` (m,) tiled over the plan, with the first
    step's speed capped at 0.1 m/s as in the paper's first-step preset.
    """
    lo = np.tile(input_lo, (len(plan), 1))
    hi = np.tile(input_hi, (len(plan), 1))
    hi[0, 0] = 0.1
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        paper_step(model, R0, plan, obstacles, lo, hi)
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))

"""Independent LP references for constrained zonotopes (scipy's HiGHS, tight tolerances).

With the default dual feasibility tolerance (1e-7) HiGHS may stop early when many
generators are tiny and underestimate the support by ~p 1e-7, hence the tight options.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linprog

from zonoreach.sets import ConZonotope

TIGHT = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def maximize(C: ConZonotope, d: np.ndarray) -> Any:
    """Solve ``max d.(G xi)`` over ``A xi = b, |xi| <= 1`` (the result of `linprog`)."""
    res = linprog(
        -(C.generators.T @ d),
        A_eq=C.A if C.n_constraints else None,
        b_eq=C.b if C.n_constraints else None,
        bounds=[(-1.0, 1.0)] * C.n_generators,
        method="highs",
        options=TIGHT,
    )
    assert res.status == 0
    return res


def support_lp(C: ConZonotope, D: np.ndarray) -> np.ndarray:
    """Support function ``max d.(c + G xi)`` of ``C`` in each row ``d`` of ``D``."""
    return np.array([-maximize(C, d).fun + d @ C.center for d in D])


def lp_point(C: ConZonotope, d: np.ndarray) -> np.ndarray:
    """A point of ``C`` that maximizes ``d.x`` (``c + G xi*``)."""
    return np.asarray(C.center + C.generators @ maximize(C, d).x)

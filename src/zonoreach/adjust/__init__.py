"""Collision checks with certificates, plan adjustment and the SafetyFilter (SPEC.md §4).

Internals (`zonoreach.adjust.collision.PairEvaluator`, `GaugeTable`, `LPTable`,
`zonoreach.adjust.adjustment.PlanProblem`, `linearized_plan`, `closest_safe_plan`, the
settings of `zonoreach.adjust.config`, the constant ``CERT_TOL``) are importable from
their defining modules; the paper's presets are `SafetyFilter.paper` and the class
attributes ``SafetyFilter.PAPER_X0_HALFWIDTH`` and ``SafetyFilter.PAPER_FIRST_STEP_V_MAX``.
"""

from zonoreach.adjust.adjustment import AdjustResult, adjust_plan, plan_distance
from zonoreach.adjust.collision import CollisionReport, check_tube
from zonoreach.adjust.filter import FilterResult, SafetyFilter

__all__ = [
    "AdjustResult",
    "CollisionReport",
    "FilterResult",
    "SafetyFilter",
    "adjust_plan",
    "check_tube",
    "plan_distance",
]

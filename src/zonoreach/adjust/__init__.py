"""Collision checks with certificates, plan adjustment and the SafetyFilter (SPEC.md §4)."""

from zonoreach.adjust.adjustment import (
    AdjustResult,
    PlanProblem,
    adjust_plan,
    closest_safe_plan,
    intervention_weights,
    linearized_plan,
    plan_distance,
)
from zonoreach.adjust.collision import (
    CERT_TOL,
    CollisionReport,
    GaugeTable,
    LPTable,
    PairEvaluator,
    check_tube,
)
from zonoreach.adjust.filter import (
    PAPER_FIRST_STEP_V_MAX,
    PAPER_X0_HALFWIDTH,
    FilterResult,
    SafetyFilter,
)

__all__ = [
    "CERT_TOL",
    "PAPER_FIRST_STEP_V_MAX",
    "PAPER_X0_HALFWIDTH",
    "AdjustResult",
    "CollisionReport",
    "FilterResult",
    "GaugeTable",
    "LPTable",
    "PairEvaluator",
    "PlanProblem",
    "SafetyFilter",
    "adjust_plan",
    "check_tube",
    "closest_safe_plan",
    "intervention_weights",
    "linearized_plan",
    "plan_distance",
]

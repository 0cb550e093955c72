"""Data-driven reachability from recorded data (paper Alg. 2, SPEC.md §3)."""

from zonoreach.datadriven.audit import AuditResult, audit_tube, rollout_states
from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.estimates import (
    LipschitzEstimate,
    covering_radius,
    lipschitz_constants,
    nearest_sample_distance,
)
from zonoreach.datadriven.lifted import (
    BICYCLE_FEATURES,
    UNICYCLE_CUBIC_FEATURES,
    UNICYCLE_FEATURES,
    FeatureEnclosure,
    LiftedReach,
    enclose_features,
    feature_matrix,
    local_covering_radius,
)
from zonoreach.datadriven.linear import LinearDataDrivenReach, noise_matrix_zonotope
from zonoreach.datadriven.local import LocalReach, LocalStep, ScheduledReach
from zonoreach.datadriven.reach import (
    AffineModel,
    LipschitzReach,
    PlanBoxTube,
    ReachModel,
    ReachTube,
    TubeCoverage,
)

__all__ = [
    "BICYCLE_FEATURES",
    "UNICYCLE_CUBIC_FEATURES",
    "UNICYCLE_FEATURES",
    "FeatureEnclosure",
    "LiftedReach",
    "enclose_features",
    "feature_matrix",
    "local_covering_radius",
    "AffineModel",
    "AuditResult",
    "Dataset",
    "ReachModel",
    "LipschitzEstimate",
    "LinearDataDrivenReach",
    "LipschitzReach",
    "LocalReach",
    "LocalStep",
    "PlanBoxTube",
    "ReachTube",
    "ScheduledReach",
    "TubeCoverage",
    "audit_tube",
    "covering_radius",
    "lipschitz_constants",
    "nearest_sample_distance",
    "noise_matrix_zonotope",
    "rollout_states",
]

"""Data-driven reachability from recorded data (paper Alg. 2, SPEC.md §3)."""

from zonoreach.datadriven.audit import AuditResult, audit_tube, rollout_states
from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.estimates import (
    LipschitzEstimate,
    covering_radius,
    lipschitz_constants,
    nearest_sample_distance,
)
from zonoreach.datadriven.reach import AffineModel, LipschitzReach, ReachTube, TubeCoverage

__all__ = [
    "AffineModel",
    "AuditResult",
    "Dataset",
    "LipschitzEstimate",
    "LipschitzReach",
    "ReachTube",
    "TubeCoverage",
    "audit_tube",
    "covering_radius",
    "lipschitz_constants",
    "nearest_sample_distance",
    "rollout_states",
]

"""Data-driven reachability from recorded data (paper Alg. 2, SPEC.md §3).

The public models derive from one base (`zonoreach.datadriven.base.ReachModelBase`):
`LiftedReach` (the default: monomial features with affine-arithmetic tubes) and
`LipschitzReach` (the paper's affine model). Experimental models live in
`zonoreach.experimental`; helpers (feature tuples other than `UNICYCLE_FEATURES`,
`PlanBoxTube`, `AffineModel`, the estimates) are imported from their defining modules.
"""

from zonoreach.datadriven.audit import AuditResult, audit_tube
from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.estimates import covering_radius, lipschitz_constants
from zonoreach.datadriven.lifted import UNICYCLE_FEATURES, LiftedReach
from zonoreach.datadriven.reach import LipschitzReach, ReachModel, ReachTube, TubeCoverage

__all__ = [
    "AuditResult",
    "Dataset",
    "LiftedReach",
    "LipschitzReach",
    "ReachModel",
    "ReachTube",
    "TubeCoverage",
    "UNICYCLE_FEATURES",
    "audit_tube",
    "covering_radius",
    "lipschitz_constants",
]

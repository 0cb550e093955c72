"""zonoreach: provably safe LLM-driven robots via data-driven zonotope reachability.

Layers (imports only go downwards): `zonoreach.sets` < `zonoreach.datadriven` <
`zonoreach.adjust` < {`zonoreach.llm`, `zonoreach.sim`}. The most used names of the lower
three layers are re-exported here; `zonoreach.llm` and `zonoreach.sim` are imported as
subpackages.
"""

from zonoreach.adjust import (
    CollisionReport,
    FilterResult,
    SafetyFilter,
    adjust_plan,
    check_tube,
)
from zonoreach.datadriven import (
    Dataset,
    LiftedReach,
    LipschitzReach,
    ReachTube,
    ScheduledReach,
    audit_tube,
    covering_radius,
    lipschitz_constants,
)
from zonoreach.observation import Observation
from zonoreach.sets import (
    ConZonotope,
    EmptinessCertificate,
    EmptinessResult,
    Interval,
    Zonotope,
    solve_emptiness,
)
from zonoreach.sets.emptiness import EmptinessLP

__version__ = "0.1.0"
"""The package version."""

__all__ = [
    "CollisionReport",
    "ConZonotope",
    "Dataset",
    "EmptinessCertificate",
    "EmptinessLP",
    "EmptinessResult",
    "FilterResult",
    "Interval",
    "LiftedReach",
    "LipschitzReach",
    "Observation",
    "ReachTube",
    "SafetyFilter",
    "ScheduledReach",
    "Zonotope",
    "__version__",
    "adjust_plan",
    "audit_tube",
    "check_tube",
    "covering_radius",
    "lipschitz_constants",
    "solve_emptiness",
]

"""zonoreach: provably safe LLM-driven robots via data-driven zonotope reachability.

Layers (imports only go downwards): `zonoreach.sets` < `zonoreach.datadriven` <
`zonoreach.adjust` < {`zonoreach.llm`, `zonoreach.sim`}.
"""

from zonoreach.observation import Observation
from zonoreach.sets import (
    ConZonotope,
    EmptinessCertificate,
    EmptinessLP,
    EmptinessResult,
    Interval,
    Zonotope,
    solve_emptiness,
)

__version__ = "0.1.0"

__all__ = [
    "ConZonotope",
    "EmptinessCertificate",
    "EmptinessLP",
    "EmptinessResult",
    "Interval",
    "Observation",
    "Zonotope",
    "__version__",
    "solve_emptiness",
]

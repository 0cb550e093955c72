"""Set representations: intervals, zonotopes and constrained zonotopes (SPEC.md §2).

Every set is immutable. The shared protocol: ``center``, ``generators``, ``dim``,
``support(d)``, ``support_point(d)``, ``interval()``, ``project(dims)``, ``contains(points)``,
``sample(k, rng)``, ``reduce(method, order)``, and for 2-D sets ``vertices()`` and ``plot()``.

Internals are importable from their defining modules: `zonoreach.sets.emptiness`
(``EmptinessLP``, ``BACKENDS``, ``DEFAULT_BACKEND``, ``nearest_point``),
`zonoreach.sets.containment` (``ContainmentResult``, ``CONTAINMENT_METHODS``),
`zonoreach.sets.constraint_reduction`, `zonoreach.sets.matzonotope` (``IntervalMatrix``)
and `zonoreach.sets.reduction` (``REDUCTION_METHODS``).
"""

from zonoreach.sets.containment import contains_zonotope
from zonoreach.sets.conzonotope import ConZonotope
from zonoreach.sets.emptiness import (
    EmptinessCertificate,
    EmptinessResult,
    SolverError,
    solve_emptiness,
)
from zonoreach.sets.interval import Interval
from zonoreach.sets.matzonotope import MatZonotope
from zonoreach.sets.reduction import reduce_generators
from zonoreach.sets.zonotope import Zonotope

__all__ = [
    "ConZonotope",
    "EmptinessCertificate",
    "EmptinessResult",
    "Interval",
    "MatZonotope",
    "SolverError",
    "Zonotope",
    "contains_zonotope",
    "reduce_generators",
    "solve_emptiness",
]

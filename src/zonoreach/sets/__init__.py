"""Set representations: intervals, zonotopes and constrained zonotopes (SPEC.md §2).

Every set is immutable. The shared protocol: ``center``, ``generators``, ``dim``,
``support(d)``, ``support_point(d)``, ``interval()``, ``project(dims)``, ``contains(points)``,
``sample(k, rng)``, ``reduce(method, order)``, and for 2-D sets ``vertices()`` and ``plot()``.
"""

from zonoreach.sets.constraint_reduction import (
    ConstraintReduction,
    reduce_constraints,
    reduce_constraints_full,
)
from zonoreach.sets.containment import CONTAINMENT_METHODS, ContainmentResult, contains_zonotope
from zonoreach.sets.conzonotope import ConZonotope
from zonoreach.sets.emptiness import (
    BACKENDS,
    DEFAULT_BACKEND,
    EmptinessCertificate,
    EmptinessLP,
    EmptinessResult,
    SolverError,
    nearest_point,
    solve_emptiness,
)
from zonoreach.sets.interval import Interval
from zonoreach.sets.matzonotope import IntervalMatrix, MatZonotope
from zonoreach.sets.reduction import REDUCTION_METHODS, reduce_generators
from zonoreach.sets.zonotope import Zonotope

__all__ = [
    "BACKENDS",
    "CONTAINMENT_METHODS",
    "ConstraintReduction",
    "ContainmentResult",
    "IntervalMatrix",
    "MatZonotope",
    "contains_zonotope",
    "reduce_constraints",
    "reduce_constraints_full",
    "DEFAULT_BACKEND",
    "REDUCTION_METHODS",
    "ConZonotope",
    "EmptinessCertificate",
    "EmptinessLP",
    "EmptinessResult",
    "Interval",
    "SolverError",
    "Zonotope",
    "nearest_point",
    "reduce_generators",
    "solve_emptiness",
]

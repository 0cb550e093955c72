"""Benchmarks of zonoreach.sets (pytest-benchmark).

Run: ``PYTHONPATH=src .venv/bin/python -m pytest benchmarks/test_sets.py --benchmark-only -q
-p no:cacheprovider``.

Emptiness: a 2-D zonotope with p generators against a box (A = [G1, -G2], shape (2, p + 2)),
for p = 10, 40, 120 and the four backends:
- ``oneshot``: `solve_emptiness` (model built and solved per call; what
  `ConZonotope.is_empty()` costs);
- ``resolve-walk``: `EmptinessLP.solve` with the right-hand side moving by small steps (the
  pattern of plan adjustment, where only the reachable-set center moves);
- ``resolve-jump``: `EmptinessLP.solve` with independent right-hand sides.
The right-hand sides put v* around 1.25 (disjoint sets, so each call builds a certificate).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np
import pytest

from zonoreach.sets.emptiness import BACKENDS, EmptinessLP, solve_emptiness

if TYPE_CHECKING:
    from pytest_benchmark.fixture import BenchmarkFixture

GENERATOR_COUNTS = (10, 40, 120)


def _zonotope_vs_box(p: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Return (A, b) of a 2-D zonotope with p generators intersected with a box, v* = 1.25."""
    rng = np.random.default_rng(seed + p)
    G1 = rng.normal(size=(2, p)) * (1.0 / np.sqrt(p))
    G2 = np.diag([0.4, 0.3])
    A = np.concatenate([G1, -G2], axis=1)
    direction = np.array([np.cos(0.7), np.sin(0.7)])
    v_unit = solve_emptiness(A, direction).v
    return A, direction * 1.25 / v_unit


def _rhs_sequence(b: np.ndarray, kind: str, count: int = 64) -> list[np.ndarray]:
    rng = np.random.default_rng(1)
    if kind == "walk":
        steps = rng.normal(size=(count, 2)) * 0.01 * np.linalg.norm(b)
        # Back and forth, so the cycle has no jump where it wraps around.
        path = b + np.cumsum(steps, axis=0)
        return list(np.vstack([path, path[::-1]]))
    angles = rng.uniform(0.0, 2.0 * np.pi, size=count)
    radii = np.linalg.norm(b) * rng.uniform(0.6, 1.4, size=count)
    return list(radii[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1))


@pytest.mark.parametrize("p", GENERATOR_COUNTS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_emptiness_oneshot(benchmark: BenchmarkFixture, backend: str, p: int) -> None:
    benchmark.group = f"emptiness oneshot p={p}"
    A, b = _zonotope_vs_box(p)
    result = benchmark(solve_emptiness, A, b, backend=backend)
    assert result.empty and result.certificate.kind == "dual"


@pytest.mark.parametrize("kind", ["walk", "jump"])
@pytest.mark.parametrize("p", GENERATOR_COUNTS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_emptiness_resolve(benchmark: BenchmarkFixture, backend: str, p: int, kind: str) -> None:
    benchmark.group = f"emptiness resolve-{kind} p={p}"
    A, b = _zonotope_vs_box(p)
    lp = EmptinessLP(A, backend=backend)
    rhs = itertools.cycle(_rhs_sequence(b, kind))
    lp.solve(next(rhs))  # build any lazy state before timing
    result = benchmark(lambda: lp.solve(next(rhs)))
    assert np.isfinite(result.v)

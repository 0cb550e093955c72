"""Basic set operations: support, Minkowski sum, linear map, reduction, vertices, containment."""

from __future__ import annotations

import numpy as np
import pytest

from zonoreach.sets import Zonotope

RNG = np.random.default_rng(0)


@pytest.fixture(params=[10, 40, 120], ids=lambda p: f"p{p}")
def zono(request):
    p = request.param
    return Zonotope(RNG.normal(size=4), RNG.normal(size=(4, p)))


def test_support_100_directions(benchmark, zono):
    D = RNG.normal(size=(100, 4))
    benchmark(zono.support, D)


def test_minkowski_sum(benchmark, zono):
    benchmark(lambda: zono + zono)


def test_linear_map(benchmark, zono):
    M = RNG.normal(size=(4, 4))
    benchmark(lambda: M @ zono)


@pytest.mark.parametrize("method", ["girard", "pca", "combastel"])
def test_reduce_to_order_5(benchmark, zono, method):
    benchmark(zono.reduce, method, 5)


def test_vertices_2d(benchmark, zono):
    Z2 = zono.project([0, 1])
    benchmark(Z2.vertices)


def test_contains_1000_points_2d(benchmark, zono):
    Z2 = zono.project([0, 1])
    P = RNG.normal(size=(1000, 2)) * 5
    benchmark(Z2.contains, P)


def test_interval_hull(benchmark, zono):
    benchmark(zono.interval)

"""The public API: a budget of names, each with one import path (issue 15, item 3).

A public name is one listed in a package's ``__all__``. Every package's list is sorted,
names no object twice, and no object is public under two paths; in all there are at
most 60 names. Each name imports from its package and is the object the package says.
"""

from __future__ import annotations

import importlib

import pytest

PACKAGES = (
    "zonoreach",
    "zonoreach.sets",
    "zonoreach.datadriven",
    "zonoreach.experimental",
    "zonoreach.adjust",
    "zonoreach.llm",
    "zonoreach.sim",
)
BUDGET = 60


def _public() -> dict[str, list[str]]:
    return {p: list(importlib.import_module(p).__all__) for p in PACKAGES}


@pytest.mark.parametrize("package", PACKAGES)
def test_all_is_sorted_unique_and_importable(package: str) -> None:
    module = importlib.import_module(package)
    names = list(module.__all__)
    assert names == sorted(names), f"{package}.__all__ is not sorted"
    assert len(set(names)) == len(names), f"{package}.__all__ repeats a name"
    for name in names:
        assert hasattr(module, name), f"{package}.{name} is listed but does not import"


def test_at_most_60_public_names_each_with_one_path() -> None:
    paths: dict[int, list[str]] = {}
    total = 0
    for package, names in _public().items():
        module = importlib.import_module(package)
        for name in names:
            obj = getattr(module, name)
            total += 1
            if not isinstance(obj, (int, float, str, tuple, frozenset)):  # constants may coincide
                paths.setdefault(id(obj), []).append(f"{package}.{name}")
    twice = [p for p in paths.values() if len(p) > 1]
    assert not twice, f"public under two paths: {twice}"
    assert total <= BUDGET, f"{total} public names, budget {BUDGET}"


def test_internals_are_not_exported() -> None:
    """Names the maintainers' review listed as internals stay out of the packages."""
    internals = {
        "zonoreach.adjust": ("GaugeTable", "LPTable", "PairEvaluator", "PlanProblem"),
        "zonoreach.sets": ("EmptinessLP",),
        "zonoreach.sim": ("CSV_COLUMNS",),
    }
    public = _public()
    for package, names in internals.items():
        for name in names:
            assert name not in public[package], f"{package}.{name} is exported"
            assert not hasattr(importlib.import_module(package), name), (
                f"{package}.{name} is still importable from the package"
            )

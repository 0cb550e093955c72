"""LiftedReach's default features: products of three regressors when the data allow them.

A bicycle whose steering angle is an input turns by about ``v delta`` per step, so its
heading's successor needs ``sin psi v delta``. With the bilinear set only, its tubes leave
the data within a few steps (the filter then brakes, forever); with the default set they
stay covered and hold every rollout.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.datadriven.blackboxes import HOLDOUT, audit
from zonoreach.datadriven import LiftedReach
from zonoreach.datadriven.fitting import (
    MIN_SAMPLES_PER_PARAMETER,
    bilinear_features,
    default_features,
    trilinear_features,
)
from zonoreach.sets import Zonotope


@pytest.mark.parametrize("d", [1, 2, 3, 4, 6])
def test_trilinear_features_are_every_product_of_up_to_three_distinct_regressors(d: int) -> None:
    expected = {c for k in range(4) for c in itertools.combinations(range(d), k)}
    feats = trilinear_features(d)
    assert set(feats) == expected and len(feats) == len(expected)
    assert feats[: len(bilinear_features(d))] == bilinear_features(d)


@pytest.mark.parametrize("d", [2, 4, 5, 6])
def test_default_features_need_enough_samples_for_each_held_out_half(d: int) -> None:
    need = 2 * MIN_SAMPLES_PER_PARAMETER * len(trilinear_features(d))
    assert default_features(d, need) == trilinear_features(d)
    assert default_features(d, need - 1) == bilinear_features(d)


def test_fit_uses_the_default_features() -> None:
    box = HOLDOUT["slip-bicycle"]()
    model = LiftedReach.fit(box.collect(600, rng=0), box.W, invariant_dims=(0, 1))
    assert model.features == trilinear_features(4)  # z = [c, s, v, delta], 300 <= 600
    few = LiftedReach.fit(
        box.collect(299, rng=0), box.W, invariant_dims=(0, 1), sparse_data="allow"
    )
    assert few.features == bilinear_features(4)


@pytest.fixture(scope="module")
def slip() -> tuple[object, object, np.ndarray]:
    box = HOLDOUT["slip-bicycle"]()
    data = box.collect(600, rng=0)
    rng = np.random.default_rng(2)
    starts = data.X_minus[:, rng.integers(data.n_samples, size=3)]
    return box, data, starts


def _tube(model: LiftedReach, x: np.ndarray, plan: np.ndarray) -> tuple[Zonotope, object]:
    R0 = Zonotope.box(x, [0.05, 0.05, 0.01, 0.01])
    return R0, model.reach(R0, plan)


def test_a_steering_bicycle_stays_covered_and_every_rollout_is_inside(slip) -> None:
    box, data, starts = slip
    model = LiftedReach.fit(data, box.W, invariant_dims=(0, 1))
    bilinear = LiftedReach.fit(data, box.W, invariant_dims=(0, 1), features=bilinear_features(4))
    plan = np.tile([0.4, 0.25], (10, 1))  # a steady left turn at 0.4 m/s
    for k in range(starts.shape[1]):
        R0, tube = _tube(model, starts[:, k], plan)
        assert tube.coverage.covered, k
        res = audit(box, tube, R0, plan, model.input_halfwidth, 300, rng=k)
        assert res.n_misses == 0, (k, res.misses)
        # The bilinear set cannot follow the turn: the same tube leaves the data.
        assert not _tube(bilinear, starts[:, k], plan)[1].coverage.covered, k

"""Soundness on robots the library was not written against (issue 12).

A small Monte-Carlo audit over the black-box family of `blackboxes` (the benchmark
`benchmarks/test_audit_family.py` runs >= 1e5 rollouts per robot), the issue's
reproducers, and the fit-time tests of the assumptions.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.datadriven.blackboxes import FAMILY, audit, contains_points, lag_unicycle
from zonoreach.adjust import SafetyFilter
from zonoreach.datadriven import Dataset, LiftedReach, LipschitzReach
from zonoreach.datadriven.fitting import heading_norm_verdict
from zonoreach.experimental.local import ScheduledReach
from zonoreach.sets import Zonotope

HORIZON = 5


def _fits(name: str) -> tuple[object, Dataset, dict[str, object]]:
    box = FAMILY[name]()
    data = box.collect(600, rng=0)
    models = {
        "lifted": LiftedReach.fit(data, box.W, features=box.features, invariant_dims=(0, 1)),
        "affine": LipschitzReach.fit(data, box.W, invariant_dims=(0, 1)),
    }
    return box, data, models


@pytest.fixture(scope="module", params=sorted(FAMILY))
def family_case(request: pytest.FixtureRequest) -> tuple[object, Dataset, dict[str, object]]:
    return _fits(request.param)


def test_contains_points_is_exact() -> None:
    # Against the LP of every point (no screening), on points near the boundary.
    rng = np.random.default_rng(3)
    Z = Zonotope(rng.normal(size=5), rng.normal(size=(5, 9)))
    box = Z.interval()
    P = rng.uniform(box.lo, box.hi, (300, 5))
    P = Z.center + (P - Z.center) * 0.3
    fast = contains_points(Z, P)
    slow = np.array([bool(Z.contains(p)) for p in P])
    assert np.array_equal(fast, slow) and 0 < fast.sum() < 300


def test_covered_tubes_hold_every_rollout(family_case) -> None:
    box, data, models = family_case
    rng = np.random.default_rng(5)
    pool = box.hidden_pool() if box.n_hidden else None
    covered = dict.fromkeys(models, 0)
    for _ in range(3):
        c = data.X_minus[:, rng.integers(data.n_samples)].copy()
        hw = np.full(box.n_observed, 0.01)
        hw[:2] = 0.05
        R0 = Zonotope.box(c, hw)
        plan = rng.uniform(box.input_lo, box.input_hi, (HORIZON, box.n_inputs))
        for name, model in models.items():
            tube = model.reach(R0, plan)
            if not tube.coverage.covered:
                continue
            covered[name] += 1
            res = audit(box, tube, R0, plan, model.input_halfwidth, 150, rng, hidden=pool)
            assert res.n_misses == 0, (box.name, name, res.misses)
    assert covered["lifted"] >= 1, box.name  # the audit must exercise covered tubes


def test_issue_lag_unicycle_heading_is_not_normalised() -> None:
    """The issue's robot keeps its heading norm: normalising it is refused, not assumed."""
    box = lag_unicycle()
    data = box.collect(600, rng=0)
    assert heading_norm_verdict(data.X_minus, data.X_plus, (2, 3), box.W) == "follows"
    with pytest.raises(ValueError, match="heading normalisation"):
        LiftedReach.fit(data, box.W, features=box.features, invariant_dims=(0, 1), unit_dims=(2, 3))
    model = LiftedReach.fit(data, box.W, features=box.features, invariant_dims=(0, 1))
    assert model.unit_dims == ()
    # The issue's first reproducer: the 32 noise-free corner successors lie in R_1.
    R0 = Zonotope.box([0.0, 0.0, 1.0, 0.0, 0.25], np.full(5, 0.01))
    u = np.array([0.3, 0.0])
    tube = model.reach(R0, u[None])
    corners = np.array(list(itertools.product([-0.01, 0.01], repeat=5))) + R0.center
    nxt = box.f(corners, np.tile(u, (32, 1)))
    assert tube.coverage.covered and contains_points(tube.sets[1], nxt).all()


def test_inputs_outside_the_data_are_never_covered() -> None:
    box = lag_unicycle()
    data = box.collect(600, rng=0)
    models = [
        LiftedReach.fit(data, box.W, features=box.features, invariant_dims=(0, 1)),
        LipschitzReach.fit(data, box.W, invariant_dims=(0, 1)),
        ScheduledReach.fit(data, box.W, invariant_dims=(0, 1)),
    ]
    R0 = Zonotope.box(data.X_minus[:, 32], np.full(5, 1e-3))
    for u in ([0.7, 0.0], [0.25, 0.8], [-0.2, 0.0]):
        for model in models:
            cov = model.reach(R0, np.array([u])).coverage
            assert not cov.covered and cov.input_excess.max() > 0.15, (type(model).__name__, u)


def test_degenerate_data_raise_naming_the_assumption() -> None:
    # The issue's constant inputs: too few samples for 5 coefficients, and with more
    # samples still no excitation.
    rng = np.random.default_rng(0)
    W = Zonotope.box(np.zeros(2), np.full(2, 1e-3))
    for T, match in ((40, "enough samples"), (80, "input excitation")):
        X, U = rng.uniform(-1, 1, (2, T)), np.full((2, T), 0.3)
        with pytest.raises(ValueError, match=match):
            LipschitzReach.fit(Dataset(X, X + 0.1 * U, U), W)
    box = lag_unicycle()
    tiny = box.collect(6, rng=0, n_trajectories=1)
    with pytest.raises(ValueError, match="enough samples"):
        LipschitzReach.fit(tiny, box.W, invariant_dims=(0, 1))
    with pytest.raises(ValueError, match="enough samples"):
        LiftedReach.fit(tiny, box.W, features=box.features, invariant_dims=(0, 1))


def test_translation_invariance_contradicted_by_the_data() -> None:
    # x+ = x + 0.1 u + 0.05 (px, 0): the increment depends on the position.
    rng = np.random.default_rng(1)
    X, U = rng.uniform(-1, 1, (2, 200)), rng.uniform(-1, 1, (2, 200))
    Xp = X + 0.1 * U + 0.05 * np.vstack([X[0], np.zeros(200)])
    W = Zonotope.box([0.0, 0.0], [1e-4, 1e-4])
    data = Dataset(X, Xp + rng.uniform(-1e-4, 1e-4, Xp.shape), U)
    with pytest.raises(ValueError, match="translation invariance"):
        LipschitzReach.fit(data, W, invariant_dims=(0, 1))
    # The true invariance passes (200 transitions for 3 regressors: opted in, for speed).
    LipschitzReach.fit(data, W, invariant_dims=(1,), sparse_data="allow")


def test_uncovered_tube_is_never_verified() -> None:
    # A wall ahead that a straight plan misses by far, but the plan leaves the data's
    # speeds: the default filter must not call it verified.
    rng = np.random.default_rng(0)
    X, U = rng.uniform(-1, 1, (2, 60)), rng.uniform(-0.2, 0.2, (2, 60))
    W = Zonotope.box([0.0, 0.0], [1e-3, 1e-3])
    # 60 transitions for 2 regressors: the default fit refuses them; opted in, the filter
    # must still fail closed.
    model = LipschitzReach.fit(
        Dataset(X, X + 0.1 * U, U), W, invariant_dims=(0, 1), sparse_data="allow"
    )
    far = [Zonotope.box([5.0, 5.0], [0.1, 0.1])]
    f = SafetyFilter(model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.01, n_brake=1)
    res = f.step([0.0, 0.0], [[0.9, 0.0]] * 3, far)
    assert res.status != "verified" and res.status != "adjusted"
    slow = f.step([0.0, 0.0], [[0.1, 0.0]] * 3, far)
    assert slow.status == "verified"

"""The one model base: shared validation, defaults, coverage, caching and capabilities."""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

import numpy as np
import pytest

from zonoreach.datadriven import Dataset, LiftedReach, LipschitzReach, TubeCoverage
from zonoreach.datadriven.base import ReachModelBase, validate_fit
from zonoreach.datadriven.estimates import local_covering_radius
from zonoreach.datadriven.reach import model_capabilities
from zonoreach.experimental import LinearDataDrivenReach, LocalReach, ScheduledReach
from zonoreach.sets import Zonotope

MODELS = (LiftedReach, LipschitzReach, LinearDataDrivenReach, LocalReach, ScheduledReach)
#: `_linear_data` is small for speed (200 transitions for 3 regressors): its fits with an
#: estimated L opt in to sparse data.
SPARSE: dict[str, Any] = {"sparse_data": "allow"}


def _linear_data(T: int = 200, seed: int = 0) -> tuple[Dataset, Zonotope]:
    rng = np.random.default_rng(seed)
    A, B = np.array([[1.0, 0.1], [0.0, 0.9]]), np.array([[0.0], [0.1]])
    X, U = rng.uniform(-1, 1, (2, T)), rng.uniform(-1, 1, (1, T))
    W = Zonotope.box([0.0, 0.0], [1e-3, 1e-3])
    return Dataset(X, A @ X + B @ U + rng.uniform(-1e-3, 1e-3, (2, T)), U), W


@pytest.mark.parametrize("cls", MODELS)
def test_every_model_derives_from_the_base_with_one_jacobian_signature(cls: Any) -> None:
    assert issubclass(cls, ReachModelBase)
    params = list(inspect.signature(cls.center_jacobians).parameters)
    assert params == ["self", "centers", "plan"]
    assert isinstance(model_capabilities(cls), frozenset)


@pytest.mark.parametrize("cls", [LiftedReach, LipschitzReach, LocalReach, ScheduledReach])
def test_invariant_dims_default_is_none_assumed(cls: Any) -> None:
    # The default is written once, in validate_fit; every fit forwards its `**options`.
    assert inspect.signature(validate_fit).parameters["invariant_dims"].default == ()
    data, W = _linear_data()
    if cls is ScheduledReach:
        sched = ScheduledReach.fit(data, W, unit_dims=(0, 1), n_windows=2, window_halfwidth=np.pi)
        fitted = [w for w in sched.windows if w is not None]
    else:
        fitted = [cls.fit(data, W, **SPARSE, **({"unit_dims": ()} if cls is LiftedReach else {}))]
    assert fitted and all(m.invariant_dims == () for m in fitted)
    assert all(m.regressor_dims == (0, 1) for m in fitted)  # every state is a regressor


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"dataset": "data"}, TypeError, "dataset"),
        ({"W": np.zeros(2)}, TypeError, "W"),
        ({"W": Zonotope.point(np.zeros(3))}, ValueError, "W must have dimension 2"),
        ({"invariant_dims": (0, 5)}, ValueError, "invariant_dims"),
        ({"invariant_dims": "01"}, TypeError, "invariant_dims"),
        ({"input_halfwidth": -0.1}, ValueError, "input_halfwidth"),
        ({"input_halfwidth": [0.1, 0.1]}, ValueError, "input_halfwidth"),
        ({"order": 0.5}, ValueError, "order"),
        ({"order": True}, TypeError, "order"),
        ({"reduction": "none"}, ValueError, "reduction"),
        ({"lipschitz": "exact"}, ValueError, "lipschitz"),
        ({"sparse_data": "yes"}, ValueError, "sparse_data must be 'refuse' or 'allow'"),
        ({"sparse_data": True}, ValueError, "sparse_data must be 'refuse' or 'allow'"),
    ],
)
def test_every_fit_validates_the_shared_options_alike(
    kwargs: dict[str, Any], error: type, match: str
) -> None:
    data, W = _linear_data()
    args: dict[str, Any] = {"dataset": data, "W": W, **kwargs}
    with pytest.raises(error, match=match):
        validate_fit(**args)
    for cls in (LipschitzReach, LiftedReach, LocalReach):
        fit_args = dict(args)
        if cls is LiftedReach:
            fit_args["unit_dims"] = ()
        with pytest.raises(error, match=match):
            cls.fit(**fit_args)


@pytest.mark.parametrize("cls", [LiftedReach, LipschitzReach, LocalReach, ScheduledReach])
def test_an_unknown_fit_keyword_is_a_type_error_naming_it(cls: Any) -> None:
    data, W = _linear_data()
    with pytest.raises(TypeError, match="ordr"):
        cls.fit(data, W, ordr=3.0)


def test_every_model_stores_the_validated_options_and_replace_keeps_them() -> None:
    # The options are declared once (`_FitOptions`); each model stores what validate_fit
    # returned, not what the caller passed: sorted distinct dims, a broadcast half-width.
    rng = np.random.default_rng(0)
    X, U = rng.uniform(-1, 1, (2, 200)), rng.uniform(-1, 1, (1, 200))
    Xp = X + np.array([[0.1], [0.05]]) @ U + rng.uniform(-1e-3, 1e-3, (2, 200))
    data, W = Dataset(X, Xp, U), Zonotope.box([0.0, 0.0], [1e-3, 1e-3])  # invariant
    raw: dict[str, Any] = {
        "invariant_dims": [1, 0, 1],
        "input_halfwidth": 0.02,
        "order": 7,
        "reduction": "pca",
        "lipschitz": "paper",
    }
    want = validate_fit(data, W, **raw)
    for cls in (LipschitzReach, LiftedReach, LocalReach):
        extra = {"unit_dims": ()} if cls is LiftedReach else {}
        model = cls.fit(data, W, **raw, **extra)
        assert model.invariant_dims == (0, 1) and model.regressor_dims == ()
        assert isinstance(model.order, float) and model.order == 7.0
        assert (model.reduction, model.lipschitz) == ("pca", "paper")
        np.testing.assert_array_equal(model.input_halfwidth, [0.02])
        assert not model.input_halfwidth.flags.writeable
        assert model._options().keys() == want._options().keys()
        again = dataclasses.replace(model, order=3.0)
        assert again.order == 3.0 and again.invariant_dims == (0, 1)
    sched = ScheduledReach.fit(
        data,
        W,
        unit_dims=(0, 1),
        n_windows=2,
        window_halfwidth=np.pi,
        **{**raw, "invariant_dims": ()},
    )
    for w in sched.windows:
        assert w is not None and w.order == 7.0 and w.lipschitz == "paper"
        np.testing.assert_array_equal(w.input_halfwidth, [0.02])


def test_cache_is_bounded_and_not_shared_by_replace() -> None:
    data, W = _linear_data()
    model = LipschitzReach.fit(data, W, **SPARSE)
    built = []
    for k in range(100):
        model._memo(("k", k), lambda k=k: built.append(k) or k)
    assert len(model._cache) <= 64 and built == list(range(100))
    assert model._memo(("k", 99), lambda: -1) == 99  # a hit does not rebuild
    other = dataclasses.replace(model)
    assert other._cache == {}


def test_coverage_is_the_local_covering_radius_of_each_step() -> None:
    # Independent check: the base's coverage radius per step equals
    # `local_covering_radius` of the step's regressor box [x_j +- r_j; u_j +- eps_u].
    data, W = _linear_data()
    model = LipschitzReach.fit(data, W, **SPARSE)
    plan = np.array([[0.2], [0.4], [-0.3]])
    tube = model.reach(Zonotope.box([0.1, -0.2], [0.05, 0.05]), plan)
    cov = model.coverage(tube.sets, plan)
    assert isinstance(cov, TubeCoverage)
    for j in range(3):
        r = tube.sets[j].interval()
        lo = np.concatenate([r.lo, plan[j] - model.input_halfwidth])
        hi = np.concatenate([r.hi, plan[j] + model.input_halfwidth])
        assert cov.radius[j] == pytest.approx(local_covering_radius(model.samples, lo, hi))
    np.testing.assert_allclose(cov.radius, tube.coverage.radius)
    assert cov.covered == tube.coverage.covered == bool(cov.radius.max() <= model.coverage_radius)
    # A nominal input beyond the data is never covered, however near the states are.
    assert not model.coverage(tube.sets, plan + 1.5).covered


def test_affine_jacobians_ignore_the_centres_but_check_their_shape() -> None:
    data, W = _linear_data()
    model = LipschitzReach.fit(data, W, **SPARSE)
    plan = np.zeros((4, 1))
    J = model.center_jacobians(None, plan)
    C = model.centers([0.0, 0.0], plan)
    assert np.array_equal(J, model.center_jacobians(C, plan))
    with pytest.raises(ValueError, match="centers"):
        model.center_jacobians(np.zeros((3, 2)), plan)
    # Against finite differences of the exact centre recursion.
    bump = plan.copy()
    bump[1, 0] = 1e-3
    d = model.centers([0.0, 0.0], bump) - C
    np.testing.assert_allclose(d[4], 1e-3 * J[4, 1, :, 0], atol=1e-12)


def test_every_reach_checks_the_initial_set_alike() -> None:
    # The contract of `ReachModelBase.reach`, kept by every model through the base's check.
    data, W = _linear_data()
    models = [
        LipschitzReach.fit(data, W, **SPARSE),
        LiftedReach.fit(data, W, unit_dims=(), **SPARSE),
        LocalReach.fit(data, W),
        LinearDataDrivenReach.fit(data, W),
    ]
    plan = np.zeros((2, 1))
    for model in models:
        assert model.n_inputs == data.n_inputs == model.input_halfwidth.shape[0]
        assert len(model.reach(Zonotope.box([0.1, -0.2], [0.05, 0.05]), plan).sets) == 3
        with pytest.raises(TypeError, match="R0 must be a Zonotope, got ndarray"):
            model.reach(np.zeros(2), plan)
        with pytest.raises(ValueError, match="R0 must have dimension 2, got 3"):
            model.reach(Zonotope.point(np.zeros(3)), plan)

"""The diagonal regressor metric ``||Lambda dz||_2`` of `LiftedReach` (issue 12, item 7).

Every distance in regressor space that the bound uses (``L``, the covering radii, the
residual bounds' neighbours, the held-out check, coverage) is measured in one metric
chosen at fit time (`choose_regressor_scale`). Held to: the scorer the search uses
against the reference computed with the fit's own functions; the chosen metric against
the identity on the held-out score; a metric scaled by 2 against the unscaled one (every
distance must scale, or the tube changes); Monte-Carlo rollouts of family robots whose
fitted metric is not the identity; and the keyword's validation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.datadriven.blackboxes import FAMILY, audit
from zonoreach.datadriven import LiftedReach
from zonoreach.datadriven import fitting as F
from zonoreach.datadriven.lifted import feature_matrix
from zonoreach.sets import Zonotope


def _regression(name: str) -> tuple[object, object, dict[str, np.ndarray]]:
    box = FAMILY[name]()
    data = box.collect(600, rng=0)
    n = box.n_observed
    S = np.zeros((n, n))
    S[[0, 1], [0, 1]] = 1.0
    Z = np.concatenate([data.X_minus[2:], data.U_minus])
    arrays = {
        "Phi": feature_matrix(box.features, Z),
        "Y": data.X_plus - S @ data.X_minus,
        "Z": Z,
        "box": np.concatenate([F.SCALE_BOX * np.ptp(Z[: n - 2], axis=1), np.full(2, 0.01)]),
    }
    return box, data, arrays


@pytest.mark.parametrize("factor", [F.FINITE_SAMPLE_FACTOR, 1.0])
@pytest.mark.parametrize("name", ["lag-bicycle", "correlated-unicycle"])
def test_the_search_scores_as_the_reference(name: str, factor: float) -> None:
    """`_PairScorer` (pairwise differences stored once) equals `held_out_score`, which
    runs `sound_lipschitz`, `residual_bounds` and a k-d tree on the scaled samples, at
    the fit's finite-sample factor of L (the default, and a user's 1)."""
    box, data, a = _regression(name)
    halves = F._halves(a["Phi"], a["Y"], a["Z"], box.W, data.trajectory_ids, 120)
    scorers = [F._PairScorer(*half, box.W, factor) for half in halves]
    rng = np.random.default_rng(1)
    for _ in range(4):
        lam = 2.0 ** rng.uniform(-3.0, 3.0, a["Z"].shape[0])
        fast, fast_short = F._fast_score(scorers, lam, None, box.n_observed, a["box"])
        ref, ref_short = F.held_out_score(
            a["Phi"], a["Y"], a["Z"], box.W, lam, groups=data.trajectory_ids, samples=120,
            box=a["box"], factor=factor,
        )  # fmt: skip
        assert fast == pytest.approx(ref, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(fast_short, ref_short, rtol=1e-9, atol=1e-15)
    other = F.held_out_score(
        a["Phi"], a["Y"], a["Z"], box.W, lam, groups=data.trajectory_ids, samples=120,
        box=a["box"], factor=2.0 * factor,
    )[0]  # fmt: skip
    assert other > ref  # a larger L widens every bound: the factor reaches the score


def test_the_chosen_metric_never_loosens_the_held_out_score() -> None:
    """On every family robot the fitted metric scores at most the identity's (the
    reference scorer, the search's samples and boxes) and passes the shortfall check;
    on most of them it is not the identity."""
    not_identity = 0
    for name in sorted(FAMILY):
        box, data, a = _regression(name)
        model = LiftedReach.fit(
            data, box.W, features=box.features, invariant_dims=(0, 1), regressor_scale="auto"
        )
        lam = np.asarray(model.regressor_scale)

        def score(scale: np.ndarray) -> tuple[float, np.ndarray]:
            return F.held_out_score(
                a["Phi"], a["Y"], a["Z"], box.W, scale, groups=data.trajectory_ids,  # noqa: B023
                samples=F.SCALE_SAMPLES, box=a["box"],  # noqa: B023
            )  # fmt: skip

        chosen, short = score(lam)
        identity, short0 = score(np.ones_like(lam))
        assert chosen <= identity + 1e-9, name
        noise = box.W.interval()
        allowed = np.maximum(F.SCALE_SHORTFALL * short0, noise.hi - noise.lo)
        assert np.all(short <= allowed * (1 + 1e-6)), name
        assert lam.max() / lam.min() <= F.SCALE_RANGE * (1 + 1e-12)
        not_identity += bool(np.any(lam != 1.0))
        if np.any(lam != 1.0):
            assert chosen < identity - F.SCALE_GAIN, name
    assert not_identity >= 3


def test_every_distance_scales_with_the_metric() -> None:
    """``Lambda`` and ``2 Lambda`` are the same metric up to a power of two: L halves,
    every radius doubles (exactly, in binary), and the tubes and the coverage verdicts
    are the same. A distance measured without the metric somewhere would break it."""
    box = FAMILY["saturated-unicycle"]()
    data = box.collect(600, rng=0)
    lam = np.array([0.125, 0.25, 2.0, 1.0])
    kw = {"features": box.features, "invariant_dims": (0, 1)}
    one = LiftedReach.fit(data, box.W, **kw, regressor_scale=lam)
    two = LiftedReach.fit(data, box.W, **kw, regressor_scale=2.0 * lam)
    np.testing.assert_allclose(two.L, one.L / 2.0, rtol=1e-12)
    assert two.delta == pytest.approx(2.0 * one.delta, rel=1e-12)
    assert two.coverage_radius == pytest.approx(2.0 * one.coverage_radius, rel=1e-12)
    np.testing.assert_allclose(two.sample_lo, one.sample_lo, rtol=1e-9, atol=1e-15)
    rng = np.random.default_rng(4)
    for _ in range(5):
        c = data.X_minus[:, rng.integers(data.n_samples)]
        R0 = Zonotope.box(c, [0.05, 0.05, 0.01, 0.01])
        plan = rng.uniform(box.input_lo, box.input_hi, (8, 2))
        for backend in ("numpy", "auto"):
            t1 = dataclasses.replace(one, backend=backend).reach(R0, plan)
            t2 = dataclasses.replace(two, backend=backend).reach(R0, plan)
            for A, B in zip(t1.sets, t2.sets, strict=True):
                np.testing.assert_allclose(A.center, B.center, rtol=0, atol=1e-12)
                np.testing.assert_allclose(
                    np.abs(A.generators).sum(axis=1), np.abs(B.generators).sum(axis=1),
                    rtol=1e-9, atol=1e-12,
                )  # fmt: skip
            np.testing.assert_allclose(t2.coverage.radius, 2.0 * t1.coverage.radius, rtol=1e-12)
            assert t1.coverage.covered == t2.coverage.covered
            base = one.coverage(t1.sets, plan)  # the base's coverage, in the same metric
            np.testing.assert_allclose(base.radius, t1.coverage.radius, rtol=1e-12)


@pytest.mark.parametrize("name", ["saturated-unicycle", "correlated-unicycle"])
def test_tubes_in_the_fitted_metric_hold_every_rollout(name: str) -> None:
    """Monte-Carlo: 10-step tubes of a model whose fitted metric is not the identity hold
    every rollout of the true system (exact containment decisions)."""
    box = FAMILY[name]()
    data = box.collect(600, rng=0)
    model = LiftedReach.fit(
        data, box.W, features=box.features, invariant_dims=(0, 1), regressor_scale="auto"
    )
    assert np.any(model.regressor_scale != 1.0)
    assert "regressor_scale=(" in repr(model)
    rng = np.random.default_rng(8)
    covered = 0
    for _ in range(4):
        c = data.X_minus[:, rng.integers(data.n_samples)].copy()
        R0 = Zonotope.box(c, [0.05, 0.05, 0.01, 0.01])
        plan = rng.uniform(box.input_lo, box.input_hi, (10, 2))
        tube = model.reach(R0, plan)
        if not tube.coverage.covered:
            continue
        covered += 1
        res = audit(box, tube, R0, plan, model.input_halfwidth, 250, rng)
        assert res.n_misses == 0, (name, res.misses)
    assert covered >= 3


def test_regressor_scale_is_validated() -> None:
    box = FAMILY["drifting-unicycle"]()
    data = box.collect(400, rng=0)
    kw = {"features": box.features, "invariant_dims": (0, 1)}
    for bad in ([1.0, 1.0, 1.0], [1.0, 0.0, 1.0, 1.0], [1.0, -2.0, 1.0, 1.0], [1, np.inf, 1, 1]):
        with pytest.raises(ValueError, match="regressor_scale"):
            LiftedReach.fit(data, box.W, **kw, regressor_scale=bad)
    with pytest.raises(TypeError, match="regressor_scale"):
        LiftedReach.fit(data, box.W, **kw, regressor_scale="isotropic")
    given = LiftedReach.fit(data, box.W, **kw, regressor_scale=[1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(given.regressor_scale, [1.0, 2.0, 3.0, 4.0])
    # A user's L (per unit of ||dz||_2) keeps the identity under "auto".
    user = LiftedReach.fit(data, box.W, **kw, L=np.full(4, 0.01), regressor_scale="auto")
    np.testing.assert_array_equal(user.regressor_scale, np.ones(4))
    assert "regressor_scale" not in repr(user)
    with pytest.raises(ValueError, match="regressor_scale"):
        dataclasses.replace(user, regressor_scale=np.ones(3))


@pytest.mark.parametrize("samples", [300, 600])
def test_the_chosen_metric_keeps_the_input_corners_covered(samples: int) -> None:
    """Plans at the corners of the input range (braking, turning in place at full rate)
    are where the data thin out: recomputed from the fitted models' own samples and
    tolerances, the chosen metric covers at least as many such queries as the identity.
    (On the 300-sample sim unicycle, a metric chosen without this check left turning in
    place uncovered.)"""
    from zonoreach.datadriven.lifted import UNICYCLE_FEATURES
    from zonoreach.sim import Unicycle
    from zonoreach.sim.data import collect_data

    robot = Unicycle()
    data = collect_data(robot, samples, rng=0)
    W = Zonotope.box(*robot.noise_box)
    kw = {"features": UNICYCLE_FEATURES, "invariant_dims": (0, 1), "unit_dims": (2, 3)}
    kw["sparse_data"] = "allow"  # 300 of the samples: 75 per regressor
    auto = LiftedReach.fit(data, W, **kw, regressor_scale="auto")
    plain = LiftedReach.fit(data, W, **kw)  # the default: the identity
    rng = np.random.default_rng(0)
    psi = rng.uniform(-np.pi, np.pi, 300)
    queries = np.array(
        [[np.cos(a), np.sin(a), v, w] for a in psi for v in (0.0, 0.5) for w in (-0.5, 0.5)]
    )
    h = np.concatenate([F.SCALE_BOX * np.ptp(auto.samples[:2], axis=1), auto.input_halfwidth])

    def share(model: LiftedReach) -> float:
        lam = np.ones(4) if model.regressor_scale is None else model.regressor_scale
        P = (model.samples * lam[:, None]).T
        near = np.sqrt((((queries * lam)[:, None, :] - P[None]) ** 2).sum(axis=2)).min(axis=1)
        return float(np.mean(near + np.linalg.norm(lam * h) <= model.coverage_radius))

    assert share(auto) >= share(plain) - 0.02  # (the search queries other samples)
    # The filter's own coverage of turning in place, at every recorded heading.
    for model in (auto, plain):
        covered = [
            model.covering_bound(q - h, q + h) <= model.coverage_radius for q in queries[::4]
        ]
        assert np.mean(covered) >= 0.95

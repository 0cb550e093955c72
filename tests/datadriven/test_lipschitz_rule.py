"""The Lipschitz estimate of the sound fit: noise-net chord maxima as a floor (issue 12, item 7).

`lipschitz_lower_bounds` nets every chord of the noisy residuals of the largest noise
difference, so given the noise bound no Lipschitz constant of the residual can be
smaller; `sound_lipschitz` raises the chord estimate of `lipschitz_constants` to it where
the residual is steeper at short range than far-apart chords show. These tests hold the
estimator to a brute-force computation and to known functions, and the fitted one-step
sets to the true successors of fresh transitions with the noise at every corner of W.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.spatial.distance import pdist

from tests.datadriven.blackboxes import FAMILY, HOLDOUT, contains_points
from tests.datadriven.strategies import Samples, residual_samples
from zonoreach.datadriven import LiftedReach
from zonoreach.datadriven.estimates import lipschitz_constants, lipschitz_lower_bounds
from zonoreach.datadriven.fitting import (
    FAR_FRACTION,
    FINITE_SAMPLE_FACTOR,
    JUMP_RATIO,
    LOWER_BOUND_FACTOR,
    SPACING_REFERENCE,
    sample_spacing,
    sound_lipschitz,
    spacing_factor,
)
from zonoreach.datadriven.lifted import feature_matrix
from zonoreach.sets import Zonotope


@settings(max_examples=30, deadline=None)
@given(case=residual_samples(60, 3))
def test_lower_bounds_equal_the_brute_force(case: Samples) -> None:
    Z, R, block, rng = case
    n = R.shape[0]
    eta = rng.uniform(0.0, 1.0, n)
    est = lipschitz_lower_bounds(Z, R, eta, block=block)
    dz = pdist(Z.T)
    for i in range(n):
        net = np.maximum(pdist(R[i][:, None], "cityblock") - eta[i], 0.0) / dz
        assert est.L[i] == pytest.approx(float(net.max()), rel=1e-12, abs=1e-15)
        a, b = est.pairs[i]
        ratio = max(abs(R[i, a] - R[i, b]) - eta[i], 0.0) / np.linalg.norm(Z[:, a] - Z[:, b])
        assert ratio == pytest.approx(est.L[i], rel=1e-12, abs=1e-15)
    # Without noise: the plain chord maximum over every distinct pair.
    plain = lipschitz_lower_bounds(Z, R, 0.0, block=block)
    np.testing.assert_allclose(plain.L, lipschitz_constants(Z, R, min_dist=0.0).L, rtol=1e-12)
    # With min_dist: only the chords at least that long.
    md = float(np.median(dz))
    far = lipschitz_lower_bounds(Z, R, eta, block=block, min_dist=md)
    for i in range(n):
        net = np.maximum(pdist(R[i][:, None], "cityblock") - eta[i], 0.0) / dz
        assert far.L[i] == pytest.approx(float(net[dz >= md].max()), rel=1e-12, abs=1e-15)


def test_lower_bounds_stay_below_the_true_constant() -> None:
    """A curved residual ``r = a z_0^2`` on [0, 1]^3 (Lipschitz constant 2a) with uniform
    noise: the noise-net maximum never exceeds 2a, whatever the draws, and it comes close
    (the steep end is sampled)."""
    a, eta = 0.05, 2e-3
    for seed in range(20):
        rng = np.random.default_rng(seed)
        z = rng.uniform(0.0, 1.0, (3, 600))
        R = a * z[:1] ** 2 + rng.uniform(-eta, eta, (1, 600))
        lower = lipschitz_lower_bounds(z, R, 2 * eta).L[0]
        assert 0.7 * 2 * a < lower <= 2 * a
    with pytest.raises(ValueError, match="noise"):
        lipschitz_lower_bounds(z, R, -1.0)
    with pytest.raises(ValueError, match="at least 2"):
        lipschitz_lower_bounds(z[:, :1], R[:, :1], 0.0)


@pytest.mark.parametrize("name", ["lag-unicycle", "correlated-unicycle", "lag-bicycle"])
def test_sound_lipschitz_on_a_black_box_stays_below_its_noise_free_slopes(name: str) -> None:
    """The residuals of a fit to a family robot, noisy (the data) and noise-free (the true
    map at the same regressors): the noise-net maxima of the noisy ones never exceed the
    chord maxima of the noise-free ones (pair by pair), and where `sound_lipschitz` raises
    the chord estimate, the noise-free residual is steeper than the chord estimate."""
    box = FAMILY[name]()
    data = box.collect(600, rng=0)
    S = np.zeros((box.n_observed, box.n_observed))
    S[[0, 1], [0, 1]] = 1.0
    Z = np.concatenate([data.X_minus[2:], data.U_minus])
    Phi = feature_matrix(box.features, Z)
    Y = data.X_plus - S @ data.X_minus
    M = (Y - box.W.center[:, None]) @ np.linalg.pinv(Phi)
    E = Y - M @ Phi
    r = box.f(data.X_minus.T, data.U_minus.T).T - S @ data.X_minus - M @ Phi
    noise = box.W.interval()
    lower = lipschitz_lower_bounds(Z, E, noise.hi - noise.lo).L
    true_slope = lipschitz_constants(Z, r, min_dist=0.0).L
    assert np.all(lower <= true_slope * (1 + 1e-12))
    L, rules = sound_lipschitz(Z, E, box.W)
    chord = lipschitz_constants(Z, E, noise=np.abs(box.W.generators).sum(axis=1)).L
    assert np.all(L >= chord)
    raised = np.array([rule == "lower" for rule in rules])
    assert raised.any()  # the heading coordinates: curved in the turn rate
    np.testing.assert_allclose(L[raised], LOWER_BOUND_FACTOR * lower[raised])
    assert np.all(true_slope[raised] > chord[raised])


def _far_slopes(Z: np.ndarray, E: np.ndarray, eta: float) -> np.ndarray:
    """Brute force: per row of E, the largest ``(|dE| - eta)_+ / |dz|`` over the chords at
    least `FAR_FRACTION` of the median nearest-neighbour distance long."""
    D = np.sqrt(((Z[:, :, None] - Z[:, None, :]) ** 2).sum(axis=0))
    nn = np.median(np.where(np.eye(Z.shape[1], dtype=bool), np.inf, D).min(axis=1))
    long = np.triu(D >= FAR_FRACTION * nn, k=1)
    out = []
    for row in E:
        net = np.maximum(np.abs(row[:, None] - row[None, :]) - eta, 0.0)
        out.append((net[long] / D[long]).max())
    return np.array(out)


def test_sound_lipschitz_keeps_the_chord_estimate_for_a_hidden_jump() -> None:
    """A residual that a hidden bit moves by +-0.02 (no function of the regressors), beside
    a smooth one: its noise-net short-range slopes are far above its chord estimate, and
    the jump rule ignores them, but not the chords of half the median spacing or more:
    ``L`` is at least 1.15 times their noise-net slopes (`FAR_FRACTION`); the held-out
    halves repeat a given decision."""
    rng = np.random.default_rng(3)
    T = 600
    Z = rng.uniform(-1.0, 1.0, (2, T))
    eta = 1e-3
    W = Zonotope.box([0.0, 0.0], [eta, eta])
    smooth = 0.05 * Z[0] ** 2
    jumpy = 0.02 * rng.choice([-1.0, 1.0], T) + 0.01 * Z[1]
    E = np.stack([smooth, jumpy]) + rng.uniform(-eta, eta, (2, T))
    L, rules = sound_lipschitz(Z, E, W)
    chord = lipschitz_constants(Z, E, noise=[eta, eta]).L
    lower = lipschitz_lower_bounds(Z, E, [2 * eta, 2 * eta]).L
    far = _far_slopes(Z, E, 2 * eta)
    assert rules[1] == "chord"
    assert lower[1] > JUMP_RATIO * chord[1]
    # The jump's far chords ((0.04 - noise) over half a spacing) outweigh the chord estimate.
    assert LOWER_BOUND_FACTOR * far[1] > chord[1]
    assert L[1] == pytest.approx(LOWER_BOUND_FACTOR * far[1], rel=1e-12)
    assert L[1] < LOWER_BOUND_FACTOR * lower[1]  # the shortest chords are left out
    assert np.all(L >= chord) and np.all(L >= LOWER_BOUND_FACTOR * far * (1 - 1e-12))
    L2, rules2 = sound_lipschitz(Z, E, W, rules=("chord", "lower"))
    assert rules2 == ("chord", "lower")
    assert L2[0] == pytest.approx(max(chord[0], LOWER_BOUND_FACTOR * far[0]), rel=1e-12)
    assert L2[1] == pytest.approx(LOWER_BOUND_FACTOR * lower[1])
    # LiftedReach's finite-sample rule multiplies the chord or lower estimate, rules
    # unchanged; the floor of the far chords is not multiplied.
    L3, rules3 = sound_lipschitz(Z, E, W, factor=FINITE_SAMPLE_FACTOR)
    assert rules3 == rules
    np.testing.assert_allclose(L3[0], FINITE_SAMPLE_FACTOR * L[0], rtol=1e-12)
    expected = max(FINITE_SAMPLE_FACTOR * chord[1], LOWER_BOUND_FACTOR * far[1])
    assert L3[1] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("metric", ["identity", "auto"])
@pytest.mark.parametrize(
    "name", ["lag-unicycle", "lag-bicycle", "correlated-unicycle", "saturated-unicycle"]
)
def test_one_step_sets_hold_fresh_transitions_with_the_noise_at_every_corner(
    name: str, metric: str
) -> None:
    """R_1 from a point at 800 fresh transitions of the robot (the data's distribution,
    another seed) holds ``f(x, u) + w`` for every vertex w of W: the bound on the model
    error holds pointwise, not only on average over the noise. With the chord estimate
    alone, lag-unicycle's R_1 missed 48 of these 25 600 successors. The models use the
    regressor metric `choose_regressor_scale` chose (``"auto"``; not the identity on these
    robots) or the default identity.

    One data set per robot here; `test_one_step_sets_hold_on_the_data_sets_that_missed`
    adds three, and `benchmarks/corner_seeds.py` sweeps ten."""
    box = FAMILY[name]()
    model = LiftedReach.fit(
        box.collect(600, rng=0),
        box.W,
        features=box.features,
        invariant_dims=(0, 1),
        regressor_scale=metric,
    )
    assert np.any(model.regressor_scale != 1.0) == (metric == "auto")
    _assert_corners_inside(model, box, box.collect(800, rng=7))


@pytest.mark.parametrize(("seed", "samples"), [(6, 600), (15, 600), (6, 300)])
def test_one_step_sets_hold_on_the_data_sets_that_missed(seed: int, samples: int) -> None:
    """lag-bicycle's data sets that missed in `benchmarks/corner_seeds.py` (data seed,
    samples): without `FINITE_SAMPLE_FACTOR`, (6, 600) missed 76 corner successors of
    9600; with a factor of 2 instead of 3, (15, 600) missed 16 and (6, 300) 32. The misses
    sat at queries 0.2 to 0.3 from the nearest sample, near the edges of the data."""
    box = FAMILY["lag-bicycle"]()
    model = LiftedReach.fit(
        box.collect(samples, rng=seed),
        box.W,
        features=box.features,
        invariant_dims=(0, 1),
        sparse_data="allow",  # (6, 300): 60 per regressor, what the default fit refuses
    )
    _assert_corners_inside(model, box, box.collect(300, rng=100 + seed))


def _assert_corners_inside(model: LiftedReach, box: Any, fresh: Any) -> None:
    """Every covered R_1 from a point of ``fresh`` holds ``f(x, u) + w`` at every vertex
    w of W; every step is covered."""
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=box.W.n_generators)))
    corners = box.W.center + signs @ box.W.generators.T
    for j in range(fresh.n_samples):
        x, u = fresh.X_minus[:, j], fresh.U_minus[:, j]
        tube = model.reach(Zonotope.point(x), u[None])
        assert tube.coverage.covered
        successors = box.f(x[None], u[None])[0] + corners
        assert np.all(contains_points(tube.sets[1], successors)), j


def test_the_finite_sample_factor_is_the_users_to_state() -> None:
    """`LiftedReach.fit(finite_sample_factor=...)` scales the estimated L (the default is
    `spacing_factor` of the regressors), leaves a user's L alone, and refuses values
    below 1."""
    box = FAMILY["lag-unicycle"]()
    data = box.collect(300, rng=1)
    kw: dict[str, Any] = {"features": box.features, "invariant_dims": (0, 1)}
    kw["sparse_data"] = "allow"  # 300 transitions for 5 regressors, for speed
    default = LiftedReach.fit(data, box.W, **kw)
    one = LiftedReach.fit(data, box.W, **kw, finite_sample_factor=1.0)
    # lag-unicycle keeps its heading's norm, so its regressors are the data as recorded.
    assert default.unit_dims == ()
    factor = spacing_factor(np.vstack([data.X_minus[2:], data.U_minus]))
    assert factor >= FINITE_SAMPLE_FACTOR
    np.testing.assert_allclose(default.L, factor * one.L, rtol=1e-12)
    five = LiftedReach.fit(data, box.W, **kw, finite_sample_factor=5.0)
    np.testing.assert_allclose(five.L, 5.0 * one.L, rtol=1e-12)
    user = LiftedReach.fit(data, box.W, **kw, L=np.full(5, 0.01), finite_sample_factor=2.0)
    np.testing.assert_array_equal(user.L, np.full(5, 0.01))
    for bad in (0.5, np.inf, np.nan):
        with pytest.raises(ValueError, match="finite_sample_factor"):
            LiftedReach.fit(data, box.W, **kw, finite_sample_factor=bad)
    with pytest.raises(TypeError, match="finite_sample_factor"):
        LiftedReach.fit(data, box.W, **kw, finite_sample_factor="3")


@settings(max_examples=30, deadline=None)
@given(case=residual_samples(40, 3))
def test_sample_spacing_is_the_median_nearest_distance_in_range_units(case: Samples) -> None:
    """`sample_spacing` against the full distance matrix of the range-scaled samples
    (duplicates counted once, a constant coordinate left out)."""
    Z, _, _, rng = case
    Z = np.vstack([Z * rng.uniform(0.1, 10.0, (Z.shape[0], 1)), np.full((1, Z.shape[1]), 2.0)])
    Z = np.hstack([Z, Z[:, :5]])  # five duplicates
    span = Z.max(axis=1) - Z.min(axis=1)
    U = np.unique((Z[span > 0] / span[span > 0, None]).T, axis=0)
    D = np.sqrt(((U[:, None, :] - U[None, :, :]) ** 2).sum(axis=2))
    np.fill_diagonal(D, np.inf)
    assert sample_spacing(Z) == pytest.approx(float(np.median(D.min(axis=1))), rel=1e-12)
    assert spacing_factor(Z) == pytest.approx(
        FINITE_SAMPLE_FACTOR * max(1.0, sample_spacing(Z) / SPACING_REFERENCE), rel=1e-12
    )


def test_sparse_data_get_a_larger_factor_and_their_one_step_sets_hold() -> None:
    """`delayed-unicycle` (six regressors, default features) on the data set where the
    flat factor 3 missed 64 of 9600 corner successors (the heading's sine, near the edges
    of the delayed turn rate): its samples are 0.245 apart in range units, so the fit's
    factor is about 4.1, and every corner successor is inside R_1."""
    box = HOLDOUT["delayed-unicycle"]()
    data = box.collect(600, rng=10)
    model = LiftedReach.fit(data, box.W, invariant_dims=(0, 1))
    one = LiftedReach.fit(data, box.W, invariant_dims=(0, 1), finite_sample_factor=1.0)
    Z = np.vstack([data.X_minus[2:], data.U_minus])
    Z[:2] /= np.hypot(Z[0], Z[1])  # the fit normalises the re-normalised heading
    assert model.unit_dims == (2, 3)
    factor = spacing_factor(Z)
    assert factor > 4.0
    # The default is the spacing factor: the fit given it explicitly is the same. It
    # multiplies the chord or lower estimate; the floor of the far chords (`FAR_FRACTION`),
    # which sets the heading's sine and cosine here, is not multiplied.
    explicit = LiftedReach.fit(data, box.W, invariant_dims=(0, 1), finite_sample_factor=factor)
    np.testing.assert_array_equal(model.L, explicit.L)
    assert np.all(model.L >= one.L)
    scaled = np.isclose(model.L, factor * one.L, rtol=1e-12)
    assert scaled.sum() >= 4 and np.all(model.L[~scaled] < factor * one.L[~scaled])
    _assert_corners_inside(model, box, box.collect(300, rng=110))

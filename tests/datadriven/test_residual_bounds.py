"""The residual bounds that count the noise once (issue 12, item 7).

`residual_bounds` intersects, over the nearest samples, the intervals that each noisy
residual ``e_i = r(z_i) + w_i`` gives for ``r`` at a sample; `LiftedReach` takes their
hull near each step's regressor box (`local_residual_hull`). These tests hold the bounds
to a direct O(T^2) computation, to the true residual of known functions, and the tubes
to Monte-Carlo rollouts, with the old global box (``box(E) ⊕ (-W)``) as the yardstick
they must beat.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.datadriven.blackboxes import FAMILY, audit
from zonoreach.datadriven import Dataset, LiftedReach
from zonoreach.datadriven.fitting import held_out_check, residual_bounds
from zonoreach.datadriven.lifted import local_residual_hull
from zonoreach.sets import Zonotope

# An asymmetric, correlated noise zonotope with a centre off 0 (its box is what counts).
W2 = Zonotope([0.02, -0.01], [[0.03, 0.01, 0.0], [0.0, 0.02, 0.015]])


def _direct(E, Z, W, L, idx):
    """[D_j, U_j] by the definition: the intersection over the samples ``idx[j]``."""
    n, T = E.shape
    w = np.abs(W.generators).sum(axis=1)
    w_lo, w_hi = W.center - w, W.center + w
    D, U = np.empty((n, T)), np.empty((n, T))
    for j in range(T):
        for k in range(n):
            lo = max(E[k, i] - w_hi[k] - L[k] * np.linalg.norm(Z[:, i] - Z[:, j]) for i in idx[j])
            hi = min(E[k, i] - w_lo[k] + L[k] * np.linalg.norm(Z[:, i] - Z[:, j]) for i in idx[j])
            if lo > hi:  # the data contradict L or W here: the sample's own interval
                lo, hi = E[k, j] - w_hi[k], E[k, j] - w_lo[k]
            D[k, j], U[k, j] = lo, hi
    return D, U


@pytest.mark.parametrize("neighbours", [1, 5, 60])
def test_residual_bounds_are_the_intersection_over_the_nearest_samples(neighbours: int) -> None:
    rng = np.random.default_rng(0)
    T = 60
    Z = rng.uniform(-1, 1, (3, T))
    E = 0.005 * np.sin(Z[:2] * 3) + rng.uniform(-0.03, 0.03, (2, T))
    E[:, 7] += 0.4  # one sample far off: its neighbours' intervals do not meet it
    L = np.array([0.02, 0.01])
    D, U = residual_bounds(E, Z, W2, L, neighbours=neighbours)
    dist = np.linalg.norm(Z[:, :, None] - Z[:, None, :], axis=0)
    idx = np.argsort(dist, axis=0, kind="stable")[:neighbours].T  # (T, k), self first
    D0, U0 = _direct(E, Z, W2, L, idx)
    np.testing.assert_allclose(D, D0, atol=1e-13)
    np.testing.assert_allclose(U, U0, atol=1e-13)
    own = np.abs(W2.generators).sum(axis=1)[:, None]
    assert np.all(U - D <= 2 * own + 1e-12)  # never wider than the sample's own interval
    # The outlier meets none of its neighbours' intervals: its own interval (the fallback).
    np.testing.assert_allclose(U[:, 7] - D[:, 7], 2 * own[:, 0])
    if neighbours == 5:  # neighbours with other noise draws cut the other intervals
        assert np.mean(U - D) < 0.7 * np.mean(2 * own)
    if neighbours == 60:  # every intersection includes the outlier: all fall back
        np.testing.assert_allclose(U - D, np.broadcast_to(2 * own, U.shape))


def test_residual_bounds_hold_the_true_residual_and_count_the_noise_once() -> None:
    """``r`` Lipschitz with L, noise uniform in an asymmetric W with a centre off 0."""
    rng = np.random.default_rng(1)
    T = 800
    Z = rng.uniform(-1, 1, (2, T))
    b = np.array([1.5, -2.0])
    L = np.array([0.08 * np.linalg.norm(b), 0.05 * np.linalg.norm(b)])
    r = np.stack([0.08 * np.sin(b @ Z), 0.05 * np.cos(b @ Z)])
    xi = rng.uniform(-1, 1, (W2.n_generators, T))
    E = r + W2.center[:, None] + W2.generators @ xi
    D, U = residual_bounds(E, Z, W2, L)
    assert np.all(D <= r + 1e-12) and np.all(r <= U + 1e-12)
    width = 2 * np.abs(W2.generators).sum(axis=1)
    # The sample's own interval is the noise width; the neighbours cut it to a fraction.
    assert np.all(np.median(U - D, axis=1) < 0.6 * width)
    # Without L (the paper form): the own interval, which needs none.
    D1, U1 = residual_bounds(E, Z, W2, None)
    np.testing.assert_allclose(U1 - D1, np.broadcast_to(width[:, None], (2, T)))


def test_local_residual_hull_takes_the_samples_near_the_box() -> None:
    rng = np.random.default_rng(2)
    Z = rng.uniform(-1, 1, (2, 200))
    lo_s, hi_s = rng.normal(size=(2, 200)), rng.normal(size=(2, 200)) + 3.0
    lo, hi, rho = np.array([-0.2, 0.1]), np.array([0.1, 0.3]), 0.15
    b_lo, b_hi = local_residual_hull(Z, lo_s, hi_s, lo, hi, rho)
    gap = np.linalg.norm(Z.T - np.clip(Z.T, lo, hi), axis=1)  # distance to the box
    near = gap <= rho
    assert 0 < near.sum() < 200
    np.testing.assert_array_equal(b_lo, lo_s[:, near].min(axis=1))
    np.testing.assert_array_equal(b_hi, hi_s[:, near].max(axis=1))


def _old_global(model: LiftedReach) -> LiftedReach:
    """The model with the global box of before: ``box(E) ⊕ (-W)`` and its held-out margin
    (the margin of this fit, which checks the new, narrower bound: at least as large)."""
    I_lo, I_hi = model.residual_lo, model.residual_hi
    mid = 0.5 * (I_lo + I_hi)
    Z_L = (Zonotope.box(mid, 0.5 * (I_hi - I_lo)) + (-model.W)) - mid
    Z_L = Z_L + Zonotope.box(np.zeros(model.n_states), model.margin)
    return dataclasses.replace(model, Z_L=Z_L, offset=mid, local_residual=False)


@pytest.mark.parametrize("name", ["lag-unicycle", "correlated-unicycle", "drifting-unicycle"])
def test_one_step_sets_are_narrower_than_the_old_box_and_hold_every_successor(name: str) -> None:
    """Uniform (correlated, biased) noise: R_1 narrower than with box(E) ⊕ (-W) ⊕ W, and
    every sampled true successor (a quarter from corners, noise included) inside it."""
    box = FAMILY[name]()
    data = box.collect(600, rng=0)
    model = LiftedReach.fit(data, box.W, features=box.features, invariant_dims=(0, 1))
    old = _old_global(model)
    rng = np.random.default_rng(4)
    n = model.n_states
    shrink = []
    for _ in range(6):
        c = data.X_minus[:, rng.integers(data.n_samples)].copy()
        R0 = Zonotope.box(c, np.full(n, 0.002))
        plan = rng.uniform(box.input_lo, box.input_hi, (1, box.n_inputs))
        tube, ref = model.reach(R0, plan), old.reach(R0, plan)
        assert tube.coverage.covered
        new_w = np.abs(tube.sets[1].generators).sum(axis=1)
        old_w = np.abs(ref.sets[1].generators).sum(axis=1)
        shrink.append(new_w / old_w)
        res = audit(box, tube, R0, plan, model.input_halfwidth, 3000, rng)
        assert res.n_misses == 0
    shrink = np.array(shrink)
    assert np.all(shrink <= 1.0 + 1e-9)
    assert np.median(shrink[:, :2]) < 0.9  # the position: noise no longer counted thrice


def test_held_out_check_audits_the_local_bound() -> None:
    """A disturbance that W omits and the regressors cannot see (a hidden state): the
    local bound at the nearest sample fails on held-out data while the global box holds,
    so the local margin is positive, and the one-step sets still hold fresh transitions."""
    rng = np.random.default_rng(5)
    T = 600
    X = rng.uniform(-1, 1, (1, T))
    U = rng.uniform(-1, 1, (1, T))
    hidden = rng.choice([-0.05, 0.05], T)  # a hidden bit, unseen by the regressors
    W = Zonotope.box([0.0], [1e-3])
    Xp = X + 0.1 * X * U + hidden + rng.uniform(-1e-3, 1e-3, (1, T))
    data = Dataset(X, Xp, U, trajectory_ids=np.arange(T) * 4 // T)
    # The user states L of the part the features miss (none but the bit: L = 0.01 holds
    # it); the estimated L (times FINITE_SAMPLE_FACTOR) would already cover the bit.
    model = LiftedReach.fit(
        data, W, features=[(), (0,), (1,), (0, 1)], invariant_dims=(), unit_dims=(), L=[0.01]
    )
    assert model.local_margin[0] > 0.02  # the bit's spread shows up on held-out data
    Phi = np.stack([np.ones(T), X[0], U[0], X[0] * U[0]])
    lam = np.asarray(model.regressor_scale)  # the fit's regressor metric
    _, _, local_short = held_out_check(
        Phi, Xp, np.concatenate([X, U]) * lam[:, None], W, lipschitz="sound", L=np.array([0.01]),
        min_dist=None, groups=data.trajectory_ids,
    )  # fmt: skip
    np.testing.assert_allclose(model.local_margin, 2.0 * local_short)
    # Fresh transitions from tiny boxes at fresh points: inside R_1.
    for x0, u0 in rng.uniform(-0.9, 0.9, (30, 2)):
        tube = model.reach(Zonotope.box([x0], [1e-4]), [[u0]])
        R1 = tube.sets[1].interval()
        nxt = x0 + 0.1 * x0 * u0 + np.array([-0.05, 0.05])[:, None] + np.array([-1e-3, 1e-3])
        assert np.all(R1.lo[0] <= nxt.min() + 1e-9) and np.all(nxt.max() <= R1.hi[0] + 1e-9)

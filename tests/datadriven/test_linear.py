import numpy as np
import pytest

from zonoreach.datadriven import Dataset, ReachTube, audit_tube
from zonoreach.datadriven.reach import ReachModel
from zonoreach.experimental.linear import LinearDataDrivenReach, noise_matrix_zonotope
from zonoreach.sets import Zonotope
from zonoreach.sets.containment import contains_zonotope


class LTI:
    """Tiny black box x+ = A x + B u + w, w uniform in the box c_w ± hw (rows are samples)."""

    def __init__(self, A, B, hw, cw=None):
        self.A, self.B, self.hw = A, B, hw
        self.cw = np.zeros(A.shape[0]) if cw is None else cw

    def step_many(self, X, U, rng=None):
        X, U = np.atleast_2d(X), np.atleast_2d(U)
        w = self.cw
        if rng is not None:
            # a quarter of the noise at corners of the box: extremes matter for soundness
            xi = rng.uniform(-1, 1, size=X.shape)
            k = X.shape[0] // 4
            xi[:k] = np.sign(xi[:k])
            w = self.cw + xi * self.hw
        return X @ self.A.T + U @ self.B.T + w


def _random_system(rng, n, m):
    A = rng.normal(size=(n, n))
    A *= rng.uniform(0.5, 0.95) / max(abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(n, m))
    return A, B


def _collect(sys, rng, T, n_traj=4):
    """Data from a few trajectories under random inputs in [-1, 1]."""
    n, m = sys.B.shape
    per = T // n_traj
    trajs = []
    for _ in range(n_traj):
        X = np.empty((n, per + 1))
        X[:, 0] = rng.uniform(-1, 1, n)
        U = rng.uniform(-1, 1, (m, per))
        for t in range(per):
            X[:, t + 1] = sys.step_many(X[:, t], U[:, t], rng)[0]
        trajs.append((X, U))
    return Dataset.from_trajectories(trajs)


def _true_tube(A, B, W, R0, plan, hw_u):
    sets = [R0]
    for u in plan:
        sets.append(A @ sets[-1] + B @ Zonotope.box(u, hw_u) + W)
    return sets


CASES = [(n, m, seed) for n in (2, 3, 4) for m in (1, 2) for seed in (0, 1)]


@pytest.mark.parametrize(("n", "m", "seed"), CASES)
def test_data_driven_tube_contains_true_model_tube(n, m, seed):
    rng = np.random.default_rng(100 * n + 10 * m + seed)
    A, B = _random_system(rng, n, m)
    hw = rng.uniform(0.002, 0.02, n)
    cw = rng.uniform(-0.005, 0.005, n)
    sys = LTI(A, B, hw, cw)
    W = Zonotope.box(cw, hw)
    data = _collect(sys, rng, T=80)
    model = LinearDataDrivenReach.fit(data, W, input_halfwidth=0.02, order=10)
    # Lemma 1 of Alanwar et al.: the true model lies in M_Sigma (checked by an LP)
    assert model.M_Sigma.contains(np.hstack([A, B]))
    R0 = Zonotope.box(rng.uniform(-1, 1, n), np.full(n, 0.05))
    plan = rng.uniform(-1, 1, (8, m))
    tube = model.reach(R0, plan)
    true = _true_tube(A, B, W, R0, plan, model.input_halfwidth)
    D = rng.normal(size=(300, n))
    for k, (S, T) in enumerate(zip(tube.sets, true, strict=True)):
        assert np.all(S.support(D) >= T.support(D) - 1e-9), k
        assert S.n_generators <= max(10 * n, R0.n_generators)
    for k in (1, len(true) - 1):
        assert contains_zonotope(tube.sets[k], true[k]).contained
    audit = audit_tube(sys, R0, plan, tube, n=250, rng=seed, input_halfwidth=model.input_halfwidth)
    assert audit.sound, audit.worst_violation


def test_step_equals_general_matrix_zonotope_product(rng):
    n, m = 3, 2
    A, B = _random_system(rng, n, m)
    W = Zonotope(np.full(n, 0.001), rng.normal(size=(n, 2)) * 0.01)  # not a box
    sys = LTI(A, B, np.zeros(n))
    data = _collect(sys, rng, T=40)
    Xp = data.X_plus + (W.sample(data.n_samples, rng)).T
    data = Dataset(data.X_minus, Xp, data.U_minus)
    model = LinearDataDrivenReach.fit(data, W)
    R = Zonotope(rng.normal(size=n), rng.normal(size=(n, 4)) * 0.1)
    U = Zonotope.box(rng.normal(size=m), [0.05, 0.0])
    fast = model.step(R, U, reduce=False)
    general = model.M_Sigma.multiply(R.cartesian(U), "generators") + W
    D = rng.normal(size=(60, n))
    np.testing.assert_allclose(fast.support(D), general.support(D), rtol=1e-9, atol=1e-12)
    assert fast.n_generators < general.n_generators / 10
    # the centre follows the centre model
    np.testing.assert_allclose(
        fast.center,
        model.model.step_centers(R.center[None], U.center[None])[0],
        atol=1e-12,
    )


def test_noise_matrix_zonotope_is_the_product_of_noise_sets(rng):
    W = Zonotope([0.1, -0.2], [[0.01, 0.02, 0.0], [0.0, 0.01, 0.03]])
    T = 4
    Mw = noise_matrix_zonotope(W, T)
    assert Mw.shape == (2, T) and Mw.n_generators == 3 * T
    I = Mw.interval_matrix()
    box = W.interval()
    np.testing.assert_allclose(I.lo, np.repeat(box.lo[:, None], T, axis=1))
    np.testing.assert_allclose(I.hi, np.repeat(box.hi[:, None], T, axis=1))
    # every sequence of independent samples of W is in M_w; columns from a larger set are not
    seqs = np.stack([W.sample(T, rng, corners=0.5).T for _ in range(10)])
    assert np.all(Mw.contains(seqs))
    bad = seqs[0].copy()
    bad[:, 2] = W.center + 1.2 * W.generators.sum(axis=1)
    assert not Mw.contains(bad)
    with pytest.raises(TypeError, match="W"):
        noise_matrix_zonotope(np.zeros(2), 3)


def test_noise_free_data_recover_the_model(rng):
    n, m = 3, 1
    A, B = _random_system(rng, n, m)
    data = _collect(LTI(A, B, np.zeros(n)), rng, T=30)
    W = Zonotope.point(np.zeros(n))
    model = LinearDataDrivenReach.fit(data, W, input_halfwidth=0.0)
    assert model.M_Sigma.n_generators == 0
    np.testing.assert_allclose(model.center_matrix, np.hstack([A, B]), atol=1e-10)
    R0 = Zonotope.box(np.ones(n), np.full(n, 0.1))
    plan = rng.uniform(-1, 1, (5, m))
    tube = model.reach(R0, plan)
    true = _true_tube(A, B, W, R0, plan, np.zeros(m))
    D = rng.normal(size=(50, n))
    for S, T in zip(tube.sets, true, strict=True):
        np.testing.assert_allclose(S.support(D), T.support(D), atol=1e-8)


def test_tube_conventions_and_jacobians(rng):
    n, m, N = 3, 2, 6
    A, B = _random_system(rng, n, m)
    W = Zonotope.box(np.full(n, 0.001), np.full(n, 0.01))
    sys = LTI(A, B, np.full(n, 0.01), np.full(n, 0.001))
    model = LinearDataDrivenReach.fit(_collect(sys, rng, T=60), W, order=5)
    R0 = Zonotope.box(rng.normal(size=n), np.full(n, 0.05))
    plan = rng.uniform(-1, 1, (N, m))
    tube = model.reach(R0, plan)
    assert isinstance(tube, ReachTube) and len(tube) == N + 1 and tube.horizon == N
    assert not tube.plan_invariant_generators
    assert tube.sets[0] is R0
    assert all(S.n_generators <= 5 * n for S in tube.sets[1:])
    np.testing.assert_allclose(tube.centers, model.centers(R0.center, plan), atol=1e-12)
    np.testing.assert_allclose(tube.centers, [S.center for S in tube.sets])
    assert tube.coverage.covered and tube.coverage.tolerance == np.inf
    assert tube.coverage.names == ("x0", "x1", "x2", "u0", "u1")
    # jacobians against central finite differences of the tube centres
    h = 1e-6
    for k, hh, j in ((N, 0, 1), (3, 2, 0), (N, N - 1, 1)):
        dp = np.zeros_like(plan)
        dp[hh, j] = h
        fd = (model.reach(R0, plan + dp).centers[k] - model.reach(R0, plan - dp).centers[k]) / (
            2 * h
        )
        np.testing.assert_allclose(tube.jacobians[k, hh, :, j], fd, atol=1e-6)
    assert np.all(tube.jacobians[2, 2:] == 0)
    # generators depend on the plan: shifting the inputs changes the set shapes
    other = model.reach(R0, plan + 0.5)
    assert not np.allclose(
        np.abs(other.sets[-1].generators).sum(), np.abs(tube.sets[-1].generators).sum()
    )
    assert "LinearDataDrivenReach(n=3, m=2" in repr(model)
    assert isinstance(model, ReachModel)  # usable wherever the safety filter takes a model


def test_fit_and_reach_validation(rng):
    n, m = 2, 1
    A, B = _random_system(rng, n, m)
    sys = LTI(A, B, np.full(n, 0.01))
    data = _collect(sys, rng, T=20)
    W = Zonotope.box(np.zeros(n), np.full(n, 0.01))
    with pytest.raises(TypeError, match="dataset"):
        LinearDataDrivenReach.fit(np.zeros((2, 3)), W)
    with pytest.raises(TypeError, match="W"):
        LinearDataDrivenReach.fit(data, np.zeros(2))
    with pytest.raises(ValueError, match="dimension 2"):
        LinearDataDrivenReach.fit(data, Zonotope.box(np.zeros(3), np.ones(3)))
    with pytest.raises(ValueError, match="reduction"):
        LinearDataDrivenReach.fit(data, W, reduction="nope")
    with pytest.raises(ValueError, match="order"):
        LinearDataDrivenReach.fit(data, W, order=0.5)
    with pytest.raises(ValueError, match="input_halfwidth"):
        LinearDataDrivenReach.fit(data, W, input_halfwidth=-1.0)
    flat = Dataset(data.X_minus, data.X_plus, np.zeros_like(data.U_minus))
    with pytest.raises(ValueError, match="rank deficient"):
        LinearDataDrivenReach.fit(flat, W)
    short = Dataset(data.X_minus[:, :2], data.X_plus[:, :2], data.U_minus[:, :2])
    with pytest.raises(ValueError, match="at least n \\+ m"):
        LinearDataDrivenReach.fit(short, W)
    model = LinearDataDrivenReach.fit(data, W)
    with pytest.raises(TypeError, match="R0"):
        model.reach(np.zeros(2), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="R0 must have dimension"):
        model.reach(Zonotope.box(np.zeros(3), np.ones(3)), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="plan"):
        model.reach(Zonotope.box(np.zeros(2), np.ones(2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="U must have dimension"):
        model.step(Zonotope.box(np.zeros(2), np.ones(2)), Zonotope.box(np.zeros(2), np.ones(2)))
    # a 1-D plan is accepted for a single input
    assert model.reach(Zonotope.box(np.zeros(2), np.ones(2)), np.zeros(3)).horizon == 3

"""A heading recorded as a wrapped angle is refused by every fit, with a message that says
what to do; the same data unwrapped fit, and their one-step sets hold the true successors.

The robot is the one a user writes first: a unicycle with state ``[px, py, theta]``
(dt 0.1 s, inputs ``[v, omega]``). Recorded with ``theta`` wrapped to ``(-pi, pi]``, its
map jumps by a whole turn at the cut: the fit used to accept it and return a model whose
heading bound was 34 rad wide after one step (sound, but never covered), with no word.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.datadriven.blackboxes import contains_points
from zonoreach.datadriven import Dataset, LiftedReach, LipschitzReach
from zonoreach.datadriven.fitting import check_wrapped_angles
from zonoreach.sets import Zonotope

DT = 0.1
W = Zonotope.box([0.0, 0.0, 0.0], [2e-4, 2e-4, 5e-4])
U_LO, U_HI = np.array([0.0, -1.0]), np.array([0.5, 1.0])


def step(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The noise-free map with the angle left continuous, (k, 3) from (k, 3), (k, 2)."""
    th = X[:, 2]
    return np.column_stack(
        [
            X[:, 0] + DT * U[:, 0] * np.cos(th),
            X[:, 1] + DT * U[:, 0] * np.sin(th),
            th + DT * U[:, 1],
        ]
    )


def record(
    T: int, seed: int, length: int = 20
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return continuous trajectories ``(X_minus, X_plus, U, ids)`` (columns per transition)."""
    rng = np.random.default_rng(seed)
    Xm, Xp, Us, ids = [], [], [], []
    for t in range(T // length):
        x = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
        for _ in range(length):
            u = rng.uniform(U_LO, U_HI)
            xn = step(x[None], u[None])[0] + W.center + W.generators @ rng.uniform(-1, 1, 3)
            Xm.append(x)
            Xp.append(xn)
            Us.append(u)
            ids.append(t)
            x = xn
    return np.array(Xm).T, np.array(Xp).T, np.array(Us).T, np.array(ids)


def wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


@pytest.fixture(scope="module")
def recorded():
    return record(600, seed=0)


@pytest.mark.parametrize("model", [LiftedReach, LipschitzReach])
def test_every_fit_refuses_a_wrapped_angle(recorded, model):
    Xm, Xp, U, ids = recorded
    Xm, Xp = Xm.copy(), Xp.copy()
    Xm[2], Xp[2] = wrap(Xm[2]), wrap(Xp[2])
    data = Dataset(Xm, Xp, U, trajectory_ids=ids)
    with pytest.raises(ValueError, match=r"continuous states: state coordinate 2 .*2 pi.*unwrap"):
        model.fit(data, W, invariant_dims=(0, 1))


def test_degrees_in_zero_to_360_are_refused_too(recorded):
    Xm, Xp, U, ids = recorded
    Xm, Xp = Xm.copy(), Xp.copy()
    Xm[2], Xp[2] = np.degrees(Xm[2]) % 360.0, np.degrees(Xp[2]) % 360.0
    with pytest.raises(ValueError, match="state coordinate 2 jumps by about 360"):
        check_wrapped_angles(Xm, Xp)


def test_the_unwrapped_angle_fits_and_its_one_step_sets_hold_every_noise_corner(recorded):
    # The remedy the message names: the same trajectories, wrapped and then unwrapped per
    # trajectory, fit; one-step sets from fresh points hold f(x, u) + w at every vertex of W.
    Xm, Xp, U, ids = recorded
    un_m, un_p = Xm.copy(), Xp.copy()
    for t in np.unique(ids):
        cols = np.flatnonzero(ids == t)
        path = np.unwrap(wrap(np.concatenate([Xm[2, cols[:1]], Xp[2, cols]])))
        un_m[2, cols], un_p[2, cols] = path[:-1], path[1:]
    np.testing.assert_allclose(un_p[2], Xp[2], atol=1e-9)  # the recorded path back
    model = LiftedReach.fit(Dataset(un_m, un_p, U, trajectory_ids=ids), W, invariant_dims=(0, 1))
    fm, _, fu, _ = record(60, seed=100)
    corners = W.center + np.array(list(itertools.product([-1.0, 1.0], repeat=3))) @ W.generators.T
    covered = 0
    for j in range(fm.shape[1]):
        x, u = fm[:, j], fu[:, j]
        tube = model.reach(Zonotope.point(x), u[None])
        if not tube.coverage.covered:
            continue
        covered += 1
        assert contains_points(tube.sets[1], step(x[None], u[None])[0] + corners).all()
    assert covered >= 40  # the fresh points lie in the data: most are covered


def test_no_false_alarm_on_large_ordinary_steps_or_on_a_toggle():
    rng = np.random.default_rng(1)
    # An angle in (-pi, pi] that moves by up to 2 rad per step: nothing to tell a wrap by.
    a = rng.uniform(-np.pi, np.pi, 200)
    check_wrapped_angles(a[None, :-1], wrap(a[None, :-1] + rng.uniform(-2, 2, 199)))
    # A gripper that toggles between 0 and 1: it jumps, but not by a period.
    g = rng.integers(0, 2, 200).astype(float)
    check_wrapped_angles(g[None, :-1], g[None, 1:])
    # An angle that never reaches the cut.
    th = np.cumsum(rng.uniform(-0.05, 0.05, 200))
    check_wrapped_angles(th[None, :-1], th[None, 1:])

"""Tests for the offline data collection `collect_data`."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import pdist, squareform

from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.estimates import covering_radius
from zonoreach.sim.data import collect_data
from zonoreach.sim.robots import KinematicBicycle, Robot, Unicycle


def _headings(X: np.ndarray) -> np.ndarray:
    return np.arctan2(X[3], X[2])


def _largest_circular_gap(angles: np.ndarray) -> float:
    a = np.sort(np.mod(angles, 2 * np.pi))
    gaps = np.diff(np.concatenate((a, [a[0] + 2 * np.pi])))
    return float(gaps.max())


@pytest.mark.parametrize("robot", [Unicycle(), KinematicBicycle()], ids=lambda r: r.name)
def test_default_shapes_and_trajectory_layout(robot: Robot) -> None:
    data = collect_data(robot, rng=0)
    assert isinstance(data, Dataset)
    assert data.X_minus.shape == data.X_plus.shape == (4, 600)
    assert data.U_minus.shape == (2, 600)
    assert data.n_trajectories == 12
    np.testing.assert_array_equal(data.trajectory_starts, np.arange(0, 600, 50))
    ids = data.trajectory_ids
    within = ids[1:] == ids[:-1]
    # Inside a trajectory the next sample starts where the previous one ended (exactly) ...
    np.testing.assert_array_equal(data.X_plus[:, :-1][:, within], data.X_minus[:, 1:][:, within])
    # ... and at a boundary it does not: no column pair spans two trajectories.
    boundary = np.flatnonzero(~within)
    np.testing.assert_array_equal(boundary + 1, np.arange(50, 600, 50))
    jumps = np.linalg.norm(data.X_plus[:2, boundary] - data.X_minus[:2, boundary + 1], axis=0)
    assert np.all(jumps > 1e-3)


def test_uneven_split_gives_extra_steps_to_first_trajectories() -> None:
    data = collect_data(Unicycle(), samples=605, rng=1, n_trajectories=12)
    lengths = np.bincount(data.trajectory_ids)
    np.testing.assert_array_equal(lengths, [51] * 5 + [50] * 7)
    assert data.n_samples == 605


def test_transitions_follow_the_robot_within_the_noise_box() -> None:
    robot = Unicycle(noise_halfwidth=[1e-3, 1e-3, 2e-3, 2e-3])
    data = collect_data(robot, rng=2)
    W = data.X_plus.T - robot.f(data.X_minus.T, data.U_minus.T)
    assert np.all(np.abs(W) <= robot.W_halfwidth + 1e-15)
    assert np.all(np.abs(W).max(axis=0) > 0.9 * robot.W_halfwidth)
    clean = collect_data(robot, rng=2, noisy=False)
    np.testing.assert_array_equal(clean.X_plus.T, robot.f(clean.X_minus.T, clean.U_minus.T))


def test_inputs_uniform_in_the_input_box() -> None:
    robot = KinematicBicycle()
    U = collect_data(robot, samples=3000, rng=3, n_trajectories=30).U_minus
    assert np.all(U >= robot.input_lo[:, None]) and np.all(U <= robot.input_hi[:, None])
    span = robot.input_hi - robot.input_lo
    np.testing.assert_array_less(U.min(axis=1), robot.input_lo + 0.01 * span)
    np.testing.assert_array_less(robot.input_hi - 0.01 * span, U.max(axis=1))
    np.testing.assert_allclose(U.mean(axis=1), (robot.input_lo + robot.input_hi) / 2, atol=0.02)


def test_headings_cover_the_whole_circle() -> None:
    data = collect_data(Unicycle(), rng=4)
    starts = data.X_minus[:, data.trajectory_starts]
    expected = np.angle(np.exp(2j * np.pi * np.arange(12) / 12))
    np.testing.assert_allclose(_headings(starts), expected, atol=1e-12)
    assert _largest_circular_gap(_headings(data.X_minus)) < 2 * np.pi / 12
    # The paper's single 600-step walk, by contrast, misses most headings.
    single = collect_data(Unicycle(), rng=4, n_trajectories=1, x0=[0.0, 0.0, 1.0, 0.0])
    assert single.n_trajectories == 1
    assert _largest_circular_gap(_headings(single.X_minus)) > np.pi


def test_positions_drawn_in_the_position_box() -> None:
    data = collect_data(Unicycle(), rng=5, position_lo=(2.0, -1.0), position_hi=(3.0, 0.0))
    starts = data.X_minus[:2, data.trajectory_starts]
    assert np.all((starts[0] >= 2.0) & (starts[0] <= 3.0))
    assert np.all((starts[1] >= -1.0) & (starts[1] <= 0.0))
    assert len(np.unique(starts[0])) == 12


def test_x0_overrides_start_states() -> None:
    x0 = np.array([1.0, 2.0, 0.0, 1.0])
    data = collect_data(Unicycle(), samples=40, rng=6, n_trajectories=4, x0=x0)
    np.testing.assert_array_equal(data.X_minus[:, data.trajectory_starts], np.tile(x0, (4, 1)).T)
    rows = np.arange(16.0).reshape(4, 4)
    rows[:, 2:] = [1.0, 0.0]
    data = collect_data(Unicycle(), samples=40, rng=6, n_trajectories=4, x0=rows)
    np.testing.assert_array_equal(data.X_minus[:, data.trajectory_starts], rows.T)


def test_reproducible_with_seed() -> None:
    a = collect_data(Unicycle(), rng=7)
    b = collect_data(Unicycle(), rng=np.random.default_rng(7))
    c = collect_data(Unicycle(), rng=8)
    np.testing.assert_array_equal(a.X_plus, b.X_plus)
    assert not np.array_equal(a.X_plus, c.X_plus)


def test_covering_radius_reported_for_default_data() -> None:
    data = collect_data(Unicycle(), rng=0)
    Z_rest = data.regressors(exclude_states=(0, 1))  # [cos psi, sin psi, v, omega]
    Z_full = data.regressors()
    delta_rest = covering_radius(Z_rest)
    delta_full = covering_radius(Z_full)
    # Brute force, independent of the k-d tree.
    for Z, delta in ((Z_rest, delta_rest), (Z_full, delta_full)):
        D = squareform(pdist(Z.T))
        np.fill_diagonal(D, np.inf)
        assert delta == pytest.approx(D.min(axis=1).max(), rel=1e-12)
    # Leaving the position out makes the space smaller and the data denser.
    assert delta_rest < delta_full
    assert 0.05 < delta_rest < 0.5


def test_bad_arguments() -> None:
    robot = Unicycle()
    with pytest.raises(TypeError, match="robot"):
        collect_data("robot")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_trajectories"):
        collect_data(robot, samples=5, n_trajectories=6)
    with pytest.raises(ValueError, match="samples"):
        collect_data(robot, samples=0)
    with pytest.raises(TypeError, match="rng"):
        collect_data(robot, rng="seed")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="x0"):
        collect_data(robot, samples=20, n_trajectories=2, x0=np.zeros((3, 4)))
    with pytest.raises(ValueError, match="position_lo"):
        collect_data(robot, position_lo=(1.0, 1.0), position_hi=(0.0, 0.0))

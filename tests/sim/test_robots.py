"""Tests for the black-box robots: exact discretisation, noise box, vectorisation, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoreach.sim.robots import KinematicBicycle, Robot, Unicycle

ROBOTS = [Unicycle(), KinematicBicycle()]


def _turn_rate(robot: Robot, u: np.ndarray) -> float:
    """Continuous-time turn rate from the robot's documented kinematics (independent)."""
    if isinstance(robot, KinematicBicycle):
        return float(u[0] * np.tan(u[1]) / robot.wheelbase)
    return float(u[1])


def _rk4(robot: Robot, x: np.ndarray, u: np.ndarray, substeps: int = 400) -> np.ndarray:
    """Integrate px' = v cos psi, py' = v sin psi, psi' = omega with classic RK4."""
    v, om = float(u[0]), _turn_rate(robot, u)

    def rhs(s: np.ndarray) -> np.ndarray:
        return np.array([v * np.cos(s[2]), v * np.sin(s[2]), om])

    s = np.array([x[0], x[1], np.arctan2(x[3], x[2])])
    h = robot.dt / substeps
    for _ in range(substeps):
        k1 = rhs(s)
        k2 = rhs(s + 0.5 * h * k1)
        k3 = rhs(s + 0.5 * h * k2)
        k4 = rhs(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array([s[0], s[1], np.cos(s[2]), np.sin(s[2])])


def _random_states(rng: np.random.Generator, k: int) -> np.ndarray:
    psi = rng.uniform(-np.pi, np.pi, k)
    pos = rng.uniform(-3, 3, (k, 2))
    return np.column_stack((pos, np.cos(psi), np.sin(psi)))


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_exact_discretisation_matches_rk4(robot: Robot) -> None:
    rng = np.random.default_rng(1)
    X = _random_states(rng, 25)
    U = rng.uniform(robot.input_lo, robot.input_hi, (25, 2))
    U[0] = robot.input_hi  # fastest, sharpest turn
    U[1] = [robot.input_hi[0], robot.input_lo[1]]
    for x, u in zip(X, U, strict=True):
        np.testing.assert_allclose(robot.f(x, u), _rk4(robot, x, u), atol=1e-11)


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_long_dt_matches_rk4(robot: Robot) -> None:
    # Over a long step the arc is far from a straight line: Euler would be visibly wrong.
    slow: Robot = Unicycle(dt=2.0) if isinstance(robot, Unicycle) else KinematicBicycle(dt=2.0)
    x = np.array([0.3, -0.2, np.cos(0.7), np.sin(0.7)])
    u = slow.input_hi.copy()
    exact = _rk4(slow, x, u, substeps=4000)
    np.testing.assert_allclose(slow.f(x, u), exact, atol=1e-10)
    euler = x[:2] + slow.dt * u[0] * x[2:]
    assert np.linalg.norm(euler - exact[:2]) > 1e-2


def test_arc_closed_form_and_straight_limit() -> None:
    robot = Unicycle()
    x = np.array([1.0, 2.0, np.cos(0.3), np.sin(0.3)])
    v, dt = 0.4, robot.dt
    # Textbook arc with 1/omega, accurate for moderate omega.
    for om in (0.5, -0.37, 1e-2):
        px = 1.0 + v / om * (np.sin(0.3 + om * dt) - np.sin(0.3))
        py = 2.0 - v / om * (np.cos(0.3 + om * dt) - np.cos(0.3))
        np.testing.assert_allclose(robot.f(x, [v, om])[:2], [px, py], atol=1e-14)
    straight = np.array([1.0 + v * dt * np.cos(0.3), 2.0 + v * dt * np.sin(0.3)])
    np.testing.assert_allclose(robot.f(x, [v, 0.0])[:2], straight, atol=1e-15)
    # Continuity through omega = 0: the deviation shrinks linearly, no 0/0 blow-up.
    devs = [np.linalg.norm(robot.f(x, [v, om])[:2] - straight) for om in (1e-3, 1e-6, 1e-9)]
    assert devs[0] < 1e-5
    assert devs[1] < 1e-8
    assert devs[2] < 1e-11
    assert np.all(np.isfinite(robot.f(x, [v, 1e-300])))


def test_bicycle_heading_change_closed_form() -> None:
    car = KinematicBicycle(wheelbase=0.2)
    x = Robot.state_from_pose(0.0, 0.0, 0.1)
    x1 = car.f(x, [0.3, -0.25])
    assert Robot.pose_from_state(x1)[2] == pytest.approx(0.1 + 0.1 * 0.3 * np.tan(-0.25) / 0.2)
    # With zero speed the car does not move whatever the steering.
    np.testing.assert_allclose(car.f(x, [0.0, 0.4]), x, atol=1e-15)


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_f_renormalises_heading(robot: Robot) -> None:
    x = np.array([0.5, 0.5, 0.6, 0.8])
    u = np.array([0.3, 0.2])
    scaled = x.copy()
    scaled[2:] *= 1.7
    np.testing.assert_allclose(robot.f(scaled, u), robot.f(x, u), atol=1e-15)
    assert np.hypot(*robot.f(scaled, u)[2:]) == pytest.approx(1.0)


def test_noise_bounded_by_box_and_fills_it() -> None:
    hw = np.array([1e-3, 2e-3, 5e-4, 0.0])
    c = np.array([1e-4, 0.0, -2e-4, 3e-5])
    robot = Unicycle(noise_halfwidth=hw, noise_center=c)
    center, halfwidth = robot.noise_box
    np.testing.assert_array_equal(center, c)
    np.testing.assert_array_equal(halfwidth, hw)
    rng = np.random.default_rng(3)
    X = _random_states(rng, 5000)
    U = rng.uniform(robot.input_lo, robot.input_hi, (5000, 2))
    W = robot.step_many(X, U, rng) - robot.f(X, U)
    assert np.all(np.abs(W - c) <= hw + 1e-15)
    # Uniform in the box: the extremes are nearly reached and the mean is the centre.
    np.testing.assert_array_less(hw[:3] * 0.99, np.max(np.abs(W - c), axis=0)[:3])
    np.testing.assert_allclose(W.mean(axis=0), c, atol=float(hw.max()) * 0.05)
    single = np.array(
        [robot.step(x, u, rng) - robot.f(x, u) for x, u in zip(X[:200], U[:200], strict=True)]
    )
    assert np.all(np.abs(single - c) <= hw + 1e-15)


def test_default_noise_box() -> None:
    for robot in ROBOTS:
        np.testing.assert_array_equal(robot.W_halfwidth, np.full(4, 1e-4))
        np.testing.assert_array_equal(robot.W_center, np.zeros(4))
        assert not robot.W_halfwidth.flags.writeable
        assert robot.dt == 0.1
        assert (robot.n_states, robot.n_inputs) == (4, 2)
    np.testing.assert_array_equal(Unicycle().input_lo, [0.0, -0.5])
    np.testing.assert_array_equal(Unicycle().input_hi, [0.5, 0.5])
    np.testing.assert_array_equal(KinematicBicycle().input_hi, [0.5, 0.4])
    assert Unicycle().input_names == ("v", "omega")
    assert KinematicBicycle().input_names == ("v", "steering")


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_step_many_equals_looped_step(robot: Robot) -> None:
    rng = np.random.default_rng(4)
    X = _random_states(rng, 50)
    U = rng.uniform(robot.input_lo, robot.input_hi, (50, 2))
    looped = np.array([robot.step(x, u) for x, u in zip(X, U, strict=True)])
    np.testing.assert_array_equal(robot.step_many(X, U), looped)
    np.testing.assert_array_equal(robot.f(X, U), looped)
    # Broadcasting one state against many inputs and vice versa.
    np.testing.assert_array_equal(robot.f(X[0], U), robot.f(np.tile(X[0], (50, 1)), U))
    np.testing.assert_array_equal(robot.f(X, U[0]), robot.f(X, np.tile(U[0], (50, 1))))


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_rollout(robot: Robot) -> None:
    rng = np.random.default_rng(5)
    x0 = np.array([0.0, 1.0, 0.0, 1.0])
    plan = rng.uniform(robot.input_lo, robot.input_hi, (7, 2))
    traj = robot.rollout(x0, plan)
    assert traj.shape == (8, 4)
    np.testing.assert_array_equal(traj[0], x0)
    x = x0
    for j, u in enumerate(plan):
        x = robot.step(x, u)
        np.testing.assert_array_equal(traj[j + 1], x)
    noisy = robot.rollout(x0, plan, np.random.default_rng(6))
    dev = noisy[1:] - robot.f(noisy[:-1], plan)
    assert np.all(np.abs(dev) <= robot.W_halfwidth + 1e-15)
    assert np.any(dev != 0)
    assert robot.rollout(x0, np.zeros((0, 2))).shape == (1, 4)


def test_brake_clip_and_pose_helpers() -> None:
    robot = Unicycle()
    x = Robot.state_from_pose(1.0, -2.0, 2.5)
    np.testing.assert_allclose(robot.f(x, robot.brake_input()), x, atol=1e-15)
    np.testing.assert_array_equal(
        robot.clip_input([[0.9, -3.0], [0.2, 0.1]]), [[0.5, -0.5], [0.2, 0.1]]
    )
    poses = Robot.state_from_pose(np.zeros(3), np.ones(3), np.array([0.0, 1.0, -3.0]))
    assert poses.shape == (3, 4)
    np.testing.assert_allclose(Robot.pose_from_state(poses)[:, 2], [0.0, 1.0, -3.0])


@settings(max_examples=60, deadline=None)
@given(
    psi=st.floats(-np.pi, np.pi),
    v=st.floats(0.0, 0.5),
    om=st.floats(-0.5, 0.5),
    bicycle=st.booleans(),
)
def test_properties_of_one_step(psi: float, v: float, om: float, bicycle: bool) -> None:
    robot: Robot = KinematicBicycle() if bicycle else Unicycle()
    if bicycle:
        om = om * 0.8  # steering bound 0.4
    x = Robot.state_from_pose(0.2, -0.1, psi)
    x1 = robot.f(x, [v, om])
    # Chord never exceeds arc length v dt; heading vector stays unit; heading turns by omega dt.
    assert np.hypot(*(x1[:2] - x[:2])) <= v * robot.dt + 1e-15
    assert np.hypot(x1[2], x1[3]) == pytest.approx(1.0)
    turn = np.angle(np.exp(1j * (Robot.pose_from_state(x1)[2] - psi)))
    assert turn == pytest.approx(robot.dt * _turn_rate(robot, np.array([v, om])), abs=1e-12)


def test_bad_inputs_raise_naming_the_argument() -> None:
    robot = Unicycle()
    x = np.array([0.0, 0.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="x must have length 4"):
        robot.step(x[:3], [0.1, 0.0])
    with pytest.raises(ValueError, match="u must have length 2"):
        robot.step(x, [0.1])
    with pytest.raises(ValueError, match="x must be finite"):
        robot.step([0.0, np.nan, 1.0, 0.0], [0.1, 0.0])
    with pytest.raises(ValueError, match="u must be finite"):
        robot.step(x, [np.inf, 0.0])
    with pytest.raises(ValueError, match=r"u row 0: v = 0.6 is outside \[0.0, 0.5\]"):
        robot.step(x, [0.6, 0.0])
    with pytest.raises(ValueError, match="omega"):
        robot.step(x, [0.1, -0.51])
    robot.step(x, [0.5 + 1e-12, -0.5 - 1e-12])  # within the documented tolerance
    with pytest.raises(ValueError, match="heading"):
        robot.step([0.0, 0.0, 0.0, 0.0], [0.1, 0.0])
    with pytest.raises(TypeError, match="rng"):
        robot.step(x, [0.1, 0.0], rng=3)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="x must be array-like"):
        robot.step("abc", [0.1, 0.0])
    with pytest.raises(ValueError, match="same number of rows"):
        robot.step_many(np.tile(x, (3, 1)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="X must have 4 columns"):
        robot.step_many(np.zeros((3, 3)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="U row 1"):
        robot.step_many(np.tile(x, (2, 1)), [[0.0, 0.0], [-0.1, 0.0]])
    with pytest.raises(ValueError, match="plan"):
        robot.rollout(x, [[0.1, 0.0], [0.1, 2.0]])
    with pytest.raises(ValueError, match="plan must be a matrix"):
        robot.rollout(x, [0.1, 0.0])
    with pytest.raises(ValueError, match="x0"):
        robot.rollout(x[:2], [[0.1, 0.0]])
    with pytest.raises(ValueError, match="u must be finite"):
        robot.clip_input([np.nan, 0.0])
    with pytest.raises(ValueError, match="psi"):
        Robot.state_from_pose(0.0, 0.0, np.nan)


def test_bad_constructor_arguments() -> None:
    with pytest.raises(ValueError, match="dt"):
        Unicycle(dt=0.0)
    with pytest.raises(TypeError, match="dt"):
        Unicycle(dt="0.1")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="v_max"):
        Unicycle(v_max=-1.0)
    with pytest.raises(ValueError, match="noise_halfwidth"):
        Unicycle(noise_halfwidth=-1e-4)
    with pytest.raises(ValueError, match="noise_halfwidth must have length 4"):
        Unicycle(noise_halfwidth=[1e-4, 1e-4])
    with pytest.raises(ValueError, match="noise_center"):
        Unicycle(noise_center=np.nan)
    with pytest.raises(ValueError, match="wheelbase"):
        KinematicBicycle(wheelbase=0.0)
    with pytest.raises(ValueError, match="steer_max"):
        KinematicBicycle(steer_max=2.0)

"""The compiled reach path (`zonoreach.datadriven._kernels`) against the NumPy reference.

`LiftedReach.reach` with ``backend="numba"`` must compute the tube of ``backend="numpy"``
(the reference `_Engine`, itself tested against the step-by-step recursion in
test_lifted.py): the same sets, column for column, to 1e-12 absolute and relative, the
same centres, Jacobians and coverage. Checked on many seeded random initial sets and
plans, on the unicycle and bicycle feature sets and on models that switch off the
heading normalisation, the invariant coordinates, the local covering radius, or use a
non-axis-aligned noise set. Then the loud fallback to NumPy when the kernels do not
compile, and the backend switch's validation.
"""

from __future__ import annotations

import dataclasses
from importlib.util import find_spec
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import cdist

from zonoreach._compiled import disabled_reason
from zonoreach.datadriven import Dataset, _kernels, audit_tube
from zonoreach.datadriven.lifted import (
    BICYCLE_FEATURES,
    UNICYCLE_CUBIC_FEATURES,
    UNICYCLE_FEATURES,
    LiftedReach,
    _Engine,
    _share_plan,
)
from zonoreach.sets import Zonotope
from zonoreach.sim.data import collect_data
from zonoreach.sim.robots import KinematicBicycle, Robot, Unicycle

#: Every test here runs the compiled path (or simulates its failure): with the kernels
#: switched off (``ZONOREACH_NO_NUMBA``) or numba missing there is none, and `reach` is
#: the NumPy reference, tested on its own in test_lifted.py.
pytestmark = pytest.mark.skipif(
    disabled_reason() is not None or find_spec("numba") is None,
    reason="the compiled kernels are switched off or numba is missing",
)

TOL = 1e-12
#: Features on ``z = [cos, sin, v, omega]`` with products of the two state rows.
STATE_PRODUCTS = UNICYCLE_FEATURES + ((0, 0), (1, 1), (0, 1), (0, 1, 2), (1, 0, 3), (1, 1, 3))


def _close(a: np.ndarray, b: np.ndarray, what: str, scale: Any = None) -> None:
    """Assert |a - b| <= 1e-12 entrywise, and <= 1e-12 |b| where |b| >= 1 (same shape);
    ``scale`` (broadcast to b) replaces |b| where it is larger."""
    assert a.shape == b.shape, f"{what}: shapes {a.shape} != {b.shape}"
    err = np.abs(a - b)
    ref = np.abs(b) if scale is None else np.maximum(np.abs(b), scale)
    assert np.all(err <= TOL * np.maximum(1.0, ref)), f"{what}: max error {err.max()}"


def _assert_same(fast: Any, ref: Any) -> None:
    assert len(fast.sets) == len(ref.sets)
    for k, (A, B) in enumerate(zip(fast.sets, ref.sets, strict=True)):
        # Centre and generators are sums of terms as large as the set (products of
        # features at the centre, beside the radius terms): rounding relative to the
        # set's extent per coordinate, its radius where that exceeds the entry.
        extent = np.abs(B.generators).sum(axis=1)
        _close(A.center, B.center, f"center {k}", extent)
        _close(A.generators, B.generators, f"generators {k}", extent[:, None])
    _close(fast.centers, ref.centers, "centers")
    # A Jacobian entry is a sum over the chain rule: relative to its matrix's largest entry
    # (on sets that blow up, an entry of 0.2 beside entries of 1e52 carries their rounding).
    J = ref.jacobians
    scale = np.abs(J).max(axis=(1, 2), keepdims=True) if J.size else None
    _close(fast.jacobians, J, "jacobians", scale)
    _close(fast.plan, ref.plan, "plan")
    cf, cr = fast.coverage, ref.coverage
    _close(cf.radius, cr.radius, "coverage radius")
    _close(cf.excess, cr.excess, "coverage excess")
    _close(cf.input_excess, cr.input_excess, "input excess")
    assert cf.names == cr.names and cf.tolerance == cr.tolerance
    assert cf.covered == cr.covered
    assert fast.plan_invariant_generators is False and fast.model is None


def _compare(fast: LiftedReach, ref: LiftedReach, R0: Zonotope, plan: np.ndarray) -> bool:
    """Compare the two paths; False when the reference fails (a set that blows up: both
    must then raise the same error)."""
    try:
        expected = ref.reach(R0, plan)
    except (ValueError, OverflowError, RuntimeWarning) as exc:  # warnings are errors here
        with pytest.raises(type(exc)):
            fast.reach(R0, plan)
        return False
    _assert_same(fast.reach(R0, plan), expected)
    return True


def _pair(model: LiftedReach) -> tuple[LiftedReach, LiftedReach]:
    fast = dataclasses.replace(model, backend="numba")
    ref = dataclasses.replace(model, backend="numpy")
    return fast, ref


@pytest.fixture(scope="module")
def unicycle_data() -> tuple[Robot, Dataset, Zonotope]:
    robot = Unicycle()
    return robot, collect_data(robot, 600, rng=0), Zonotope.box(*robot.noise_box)


@pytest.fixture(scope="module")
def models(unicycle_data: Any) -> dict[str, tuple[Robot, LiftedReach]]:
    robot, data, W = unicycle_data
    bike = KinematicBicycle()
    bike_data = collect_data(bike, 600, rng=1)
    tilted = Zonotope(np.zeros(4), W.generators + np.roll(W.generators, 1, axis=0) * 0.5)
    # The sim's settings (zonoreach.sim.arms.make_model), then variations of them, then
    # the library's generic defaults (bilinear features, no invariant coordinates).
    sim = {"features": UNICYCLE_FEATURES, "invariant_dims": (0, 1), "unit_dims": (2, 3)}
    out = {
        "unicycle": LiftedReach.fit(data, W, **sim),
        "fitted-metric": LiftedReach.fit(data, W, **sim, regressor_scale="auto"),
        "bicycle": LiftedReach.fit(
            bike_data,
            Zonotope.box(*bike.noise_box),
            features=BICYCLE_FEATURES,
            invariant_dims=(0, 1),
            unit_dims=(2, 3),
        ),
        "cubic-order5": LiftedReach.fit(
            data, W, **{**sim, "features": UNICYCLE_CUBIC_FEATURES}, order=5
        ),
        "no-unit": LiftedReach.fit(
            data, W, **{**sim, "unit_dims": ()}, input_halfwidth=[0.01, 0.0]
        ),
        "no-invariant": LiftedReach.fit(data, W, invariant_dims=(), unit_dims=(), order=3),
        "global-paper": LiftedReach.fit(data, W, **sim, local_delta=False, lipschitz="paper"),
        "tilted-cells3": LiftedReach.fit(data, tilted, **sim, max_cells=3),
        "defaults": LiftedReach.fit(data, W),
        # Products of state rows (the heading unnormalised): squares, a pair in both
        # orders and as the prefix of a triple, whose pair sums the kernel reuses.
        "state-products": LiftedReach.fit(
            data, W, **{**sim, "unit_dims": (), "features": STATE_PRODUCTS}
        ),
    }
    # The residual box of each step: the global one only, and a local one with a held-out
    # margin met with a global bound it partly misses (both branches of the meeting).
    out["global-residual"] = dataclasses.replace(out["unicycle"], local_residual=False)
    base = out["unicycle"]
    out["local-margin"] = dataclasses.replace(
        base,
        local_margin=np.full(4, 2e-3),
        Z_L=Zonotope.point(np.zeros(4)),
        offset=base.offset + np.array([0.05, 0.0, 0.0, 0.0]),
    )
    # A regressor metric far from the fitted one (every coordinate scaled differently):
    # the samples' tree is rebuilt in it, and both paths scale the step's box by it.
    out["anisotropic"] = dataclasses.replace(base, regressor_scale=np.array([0.3, 2.5, 1.7, 0.6]))
    out["bicycle-anisotropic"] = dataclasses.replace(
        out["bicycle"], regressor_scale=np.array([4.0, 0.5, 0.2, 3.0])
    )
    robots = {"bicycle": bike, "bicycle-anisotropic": bike}
    return {name: (robots.get(name, robot), m) for name, m in out.items()}


def _random_case(
    robot: Robot, rng: np.random.Generator, max_steps: int
) -> tuple[Zonotope, np.ndarray]:
    x, y = rng.uniform(-1.0, 1.0, 2)
    c = robot.state_from_pose(x, y, rng.uniform(-np.pi, np.pi))
    kind = rng.uniform()
    if kind < 0.35:  # a correlated set, possibly with more generators than the order
        R0 = Zonotope(c, rng.normal(size=(4, int(rng.integers(1, 100)))) * 0.003)
    elif kind < 0.9:  # a box, some widths zero
        R0 = Zonotope.box(c, rng.uniform(0.0, 0.06, 4) * (rng.uniform(size=4) > 0.15))
    else:  # a point
        R0 = Zonotope.point(c)
    lo = robot.input_lo + np.array([0.0, 0.01])
    hi = robot.input_hi - 0.01
    plan = rng.uniform(lo, hi, size=(int(rng.integers(0, max_steps + 1)), 2))
    if plan.shape[0] and rng.uniform() < 0.5:
        plan[-1] = 0.0  # the filter's braking step
    return R0, plan


@pytest.mark.parametrize(
    "name",
    [
        "unicycle",
        "bicycle",
        "cubic-order5",
        "no-unit",
        "no-invariant",
        "global-paper",
        "tilted-cells3",
        "defaults",
        "global-residual",
        "local-margin",
        "state-products",
        "fitted-metric",
        "anisotropic",
        "bicycle-anisotropic",
    ],
)
def test_compiled_reach_equals_numpy_on_random_cases(models: Any, name: str) -> None:
    robot, model = models[name]
    if name in ("fitted-metric", "anisotropic", "bicycle-anisotropic"):
        assert model._scale is not None  # a metric other than the identity
        tree = np.asarray(model._tree.data)
        np.testing.assert_array_equal(tree, (model.samples * model.regressor_scale[:, None]).T)
    fast, ref = _pair(model)
    rng = np.random.default_rng(sum(map(ord, name)))
    compared = 0
    # The generic defaults (positions among the regressors) leave the data within a few
    # steps and their 50-step sets grow to 1e90, where rounding is all that is compared;
    # the unnormalised state products grow to 1e4 by step 40 (rounding then 1e-12 of it).
    longest = 12 if name in ("defaults", "state-products") else 50
    for i in range(30):
        R0, plan = _random_case(robot, rng, longest if i % 10 == 0 else 12)
        compared += _compare(fast, ref, R0, plan)
    assert compared >= 25
    assert fast._engine.kernel is not None and ref._engine.kernel is None
    if name == "anisotropic":  # the samples are scanned by another coordinate than the first
        assert fast._engine.kernel.ints[_kernels.HEAD - 1] == 1


def test_default_backend_is_the_compiled_path(models: Any) -> None:
    _, model = models["unicycle"]
    fresh = dataclasses.replace(model)
    assert fresh.backend == "auto"
    fresh.reach(Zonotope.point(np.array([0.0, 0.0, 1.0, 0.0])), np.zeros((2, 2)))
    assert fresh._engine.kernel is not None


@pytest.mark.parametrize("name", ["unicycle", "bicycle"])
def test_wide_heading_sets_take_the_arcs_box_as_the_reference(models: Any, name: str) -> None:
    """Wide heading sets (the linear form of the normalisation is too loose: the box
    hull of the arc, `_normalize_form`), sets around h = 0 (the full box) and long
    plans whose sets grow wide as they leave the data."""
    robot, model = models[name]
    fast, ref = _pair(model)
    rng = np.random.default_rng(5)
    plan = np.tile([0.3, 0.4], (8, 1))
    for R0 in (
        Zonotope.box([0.0, 0.0, 0.0, 1.0], [0.1, 0.1, 0.2, 0.55]),
        Zonotope.box([0.0, 0.0, 0.01, 0.0], [0.1, 0.1, 0.05, 0.05]),  # holds h = 0
        Zonotope(robot.state_from_pose(0.1, 0.2, -2.0), rng.normal(size=(4, 30)) * 0.08),
    ):
        assert _compare(fast, ref, R0, plan)
    lo, hi = robot.input_lo + [0.0, 0.01], robot.input_hi - 0.01
    for _ in range(3):
        long = rng.uniform(lo, hi, size=(45, 2))
        R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, rng.uniform(-3, 3)), [0.02] * 4)
        assert _compare(fast, ref, R0, long)


def test_steps_left_to_the_reference_are_handed_over(
    models: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A step the kernel declines (non-finite numbers, a heading of norm 0) goes to
    `_Engine.step`, and the kernel resumes after it: here a kernel that declines step 3
    of 8 (the others stay compiled). The tube is the reference's."""
    robot, model = models["unicycle"]
    fast, ref = _pair(model)
    calls: list[int] = []
    step = _Engine.step

    def counting(self: _Engine, *args: Any, **kwargs: Any) -> Any:
        calls.append(1)
        return step(self, *args, **kwargs)

    real = _kernels.reach_steps

    def declining(j0: int, P: np.ndarray, *args: Any) -> int:
        if j0 <= 3 < P.shape[0]:
            assert real(j0, P[:3], *args) == _kernels.DONE
            return 3
        return int(real(j0, P, *args))

    monkeypatch.setattr(_Engine, "step", counting)
    monkeypatch.setattr(_kernels, "reach_steps", declining)
    plan = np.tile([0.3, 0.4], (8, 1))
    R0 = Zonotope.box(robot.state_from_pose(0.2, 0.1, 0.7), [0.02, 0.02, 0.01, 0.01])
    tube = fast.reach(R0, plan)
    assert len(calls) == 1
    _assert_same(tube, ref.reach(R0, plan))


def test_sets_that_blow_up_fail_as_the_reference(models: Any) -> None:
    _, model = models["no-invariant"]
    fast, ref = _pair(model)
    R0 = Zonotope.box([0.0, 0.0, 1.0, 0.0], [0.01] * 4)
    for scale in (1e30, 1e100):
        assert not _compare(fast, ref, R0, np.tile([scale, scale], (6, 1)))


def test_compiled_tubes_contain_the_true_trajectories(models: Any) -> None:
    """Monte-Carlo on the compiled path (the default): rollouts of the simulator from
    R0 stay in the tube (the soundness tests of test_lifted.py run on it too)."""
    for name in ("unicycle", "bicycle"):
        robot, model = models[name]
        fast = dataclasses.replace(model, backend="numba")
        rng = np.random.default_rng(7)
        for psi in (2.5,):
            R0 = Zonotope.box(robot.state_from_pose(0.3, -0.2, psi), [0.05, 0.05, 0.01, 0.01])
            plan = rng.uniform(robot.input_lo + [0.0, 0.01], robot.input_hi - 0.01, (10, 2))
            tube = fast.reach(R0, plan)
            assert tube.coverage.covered
            res = audit_tube(
                robot, R0, plan, tube, n=300, rng=3, input_halfwidth=model.input_halfwidth
            )
            assert res.n_misses == 0, (name, psi, res.worst_violation)


# ---------------------------------------------------------------------- uncovered tubes
def _leaving_cases(
    robot: Robot, rng: np.random.Generator, count: int
) -> list[tuple[Zonotope, np.ndarray]]:
    """Initial sets with wide headings and plans over the whole input box (most leave the
    data within a few steps, some stay), a short set and plan that stay in it, and a
    plan with a speed beyond the data's."""
    cases = []
    for _ in range(count):
        half = [0.02, 0.02, *rng.uniform(0.0, 0.3, 2)]
        R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, rng.uniform(-3.0, 3.0)), half)
        plan = rng.uniform(robot.input_lo, robot.input_hi, (int(rng.integers(6, 16)), 2))
        cases.append((R0, plan))
    small = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.3), [0.01] * 4)
    cases.append((small, np.tile([0.3, 0.1], (3, 1))))  # stays in the data
    fast = np.tile([0.3, 0.1], (6, 1))
    fast[2, 0] = robot.input_hi[0] + 0.3  # beyond the data's speeds: uncovered from step 0
    cases.append((small, fast))
    return cases


def _step_box(model: LiftedReach, R: Zonotope, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The regressor box of ``R x U`` in the metric's coordinates (`regressor_form`)."""
    z0, Gz = model.regressor_form(R, u)
    r = np.abs(Gz).sum(axis=1)
    lam = np.ones(r.shape[0]) if model.regressor_scale is None else model.regressor_scale
    return (z0 - r) * lam, (z0 + r) * lam


def _brute_covering(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, rng: Any) -> float:
    """A lower bound of ``sup_{z in [lo, hi]} min_i |z - z_i|``: its corners, a grid and
    random points of the box, each against every sample."""
    d = lo.shape[0]
    corners = np.array(np.meshgrid(*zip(lo, hi, strict=True), indexing="ij")).reshape(d, -1).T
    axes = np.meshgrid(*[np.linspace(lo[i], hi[i], 5) for i in range(d)], indexing="ij")
    grid = np.stack(axes, -1).reshape(-1, d)
    pts = np.concatenate([corners, grid, rng.uniform(lo, hi, (1000, d))])
    return float(cdist(pts, points.T).min(axis=1).max())


@pytest.mark.parametrize(
    "name", ["unicycle", "bicycle", "no-unit", "global-paper", "local-margin", "anisotropic"]
)
def test_uncovered_tubes_bound_the_covering_radius_past_the_first_uncovered_step(
    models: Any, name: str
) -> None:
    """Once a step's covering radius exceeds the tolerance (or a nominal input leaves the
    data's range), coverage says "not covered" whatever follows, and the later steps take
    the cheap upper bound ``min_i max_{z in box} |z - z_i|`` of their covering radius:

    * the compiled path equals the NumPy reference on such tubes (1e-12);
    * a covered tube, and an uncovered one up to its first uncovered step, are bit for bit
      those of a model that never switches (tolerance inf: the exact scan every step);
    * past it, the reported radius is that bound of the step's regressor box, and at
      least the covering radius of the box by brute force (so the Lipschitz term and the
      local residual hull stay sound), and the tube stays uncovered."""
    robot, model = models[name]
    fast, ref = _pair(model)
    exact = dataclasses.replace(model, coverage_radius=np.inf, backend="numba")
    points = model.samples * _metric(model)[:, None]
    rng = np.random.default_rng(sum(map(ord, name)) + 1)
    switched = covered = 0
    for R0, plan in _leaving_cases(robot, rng, 7):
        tube = fast.reach(R0, plan)
        _assert_same(tube, ref.reach(R0, plan))
        whole = exact.reach(R0, plan)
        cov = tube.coverage
        over = np.flatnonzero(~(cov.radius <= cov.tolerance))
        if cov.input_excess.any():
            first = -1  # uncovered before any step
        elif over.size:
            first = int(over[0])
        else:  # covered: the exact tube, bit for bit
            assert cov.covered
            covered += 1
            first = plan.shape[0]
        for k in range(first + 2 if first < plan.shape[0] else first + 1):
            A, B = tube.sets[k], whole.sets[k]
            assert np.array_equal(A.center, B.center) and np.array_equal(A.generators, B.generators)
        np.testing.assert_array_equal(cov.radius[: first + 1], whole.coverage.radius[: first + 1])
        if first == plan.shape[0]:
            np.testing.assert_array_equal(tube.jacobians, whole.jacobians)
            continue
        assert not cov.covered
        for j in range(first + 1, plan.shape[0]):
            lo, hi = _step_box(model, tube.sets[j], plan[j])
            corner = np.maximum(np.abs(points - lo[:, None]), np.abs(points - hi[:, None]))
            bound = float(np.sqrt((corner**2).sum(axis=0)).min())
            assert cov.radius[j] == pytest.approx(bound, rel=1e-9, abs=1e-12)
            assert cov.radius[j] >= _brute_covering(points, lo, hi, rng)
            switched += 1
    assert switched >= 5 and covered >= 1


def _metric(model: LiftedReach) -> np.ndarray:
    """``Lambda`` (d,) of the model's regressor metric (ones for the identity)."""
    scale = model.regressor_scale
    return np.ones(model.samples.shape[0]) if scale is None else np.asarray(scale)


# ---------------------------------------------------------------------- the switch
def test_fallback_to_numpy_is_loud(models: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    _, model = models["unicycle"]
    R0 = Zonotope.box([0.0, 0.0, 1.0, 0.0], [0.02, 0.02, 0.01, 0.01])
    plan = np.tile([0.3, 0.1], (6, 1))
    expected = dataclasses.replace(model, backend="numpy").reach(R0, plan)

    def broken() -> None:
        raise RuntimeError("LLVM ran out of luck")

    monkeypatch.setattr(_kernels, "_STATUS", {})
    monkeypatch.setattr(_kernels, "_warm_up", broken)
    auto = dataclasses.replace(model)
    with pytest.warns(_kernels.CompiledPathWarning, match="LLVM ran out of luck"):
        tube = auto.reach(R0, plan)
    assert issubclass(_kernels.CompiledPathWarning, RuntimeWarning)
    assert auto._engine.kernel is None
    _assert_same(tube, expected)
    with pytest.raises(RuntimeError, match="numba.*unavailable"):
        dataclasses.replace(model, backend="numba").reach(R0, plan)


def test_fallback_without_numba_is_loud(models: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    _, model = models["unicycle"]
    monkeypatch.setattr(_kernels, "_STATUS", {})

    def missing() -> None:
        raise ImportError("No module named 'numba'")

    monkeypatch.setattr(_kernels, "_import_numba", missing)
    with pytest.warns(_kernels.CompiledPathWarning, match="numba could not be imported"):
        dataclasses.replace(model).reach(Zonotope.point([0.0, 0.0, 1.0, 0.0]), [[0.2, 0.0]])
    monkeypatch.setattr(_kernels, "_STATUS", {})
    monkeypatch.setenv("ZONOREACH_NO_NUMBA", "1")
    with pytest.warns(_kernels.CompiledPathWarning, match="ZONOREACH_NO_NUMBA"):
        dataclasses.replace(model).reach(Zonotope.point([0.0, 0.0, 1.0, 0.0]), [[0.2, 0.0]])


def test_backend_validation(models: Any, unicycle_data: Any) -> None:
    _, model = models["unicycle"]
    with pytest.raises(ValueError, match="backend must be one of"):
        dataclasses.replace(model, backend="cuda")
    _, data, W = unicycle_data
    pca = LiftedReach.fit(data, W, reduction="pca")
    with pytest.raises(ValueError, match="girard"):
        dataclasses.replace(pca, backend="numba").reach(
            Zonotope.point([0.0, 0.0, 1.0, 0.0]), [[0.2, 0.0]]
        )
    pca.reach(Zonotope.point([0.0, 0.0, 1.0, 0.0]), [[0.2, 0.0]])  # auto: NumPy, no warning
    assert pca._engine.kernel is None


# ---------------------------------------------------------------------- the fast call
def test_plans_of_every_form_give_the_reference_tube(models: Any) -> None:
    """The compiled path skips `as_plan` for float64 (N, m) arrays (the kernel checks
    their finiteness): lists, integer, Fortran-ordered and strided plans take `as_plan`
    and give the same tube; the tube owns a copy of the plan and read-only sets that
    are C-contiguous views (what the collision checker reads)."""
    robot, model = models["unicycle"]
    fast, ref = _pair(model)
    R0 = Zonotope.box(robot.state_from_pose(0.1, -0.2, 0.4), [0.02, 0.02, 0.01, 0.01])
    base = np.tile([0.3, 0.2], (7, 1))
    wide = np.zeros((7, 4))
    wide[:, ::2] = base
    for plan in (base, base.tolist(), np.asfortranarray(base), wide[:, ::2], base.astype(int)):
        _assert_same(fast.reach(R0, plan), ref.reach(R0, plan))
    plan = base.copy()
    tube = fast.reach(R0, plan)
    plan[0] = 9.0  # the caller's array is not the tube's
    assert tube.plan[0, 0] == 0.3 and not tube.plan.flags.writeable
    for Z in tube.sets[1:]:
        for a in (Z.center, Z.generators):
            assert a.flags.c_contiguous and not a.flags.writeable
    with pytest.raises(ValueError):
        tube.sets[1].generators[0, 0] = 1.0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_plans_are_refused_as_by_the_reference(models: Any, bad: float) -> None:
    robot, model = models["unicycle"]
    fast, ref = _pair(model)
    R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.0), [0.01] * 4)
    for row in (0, 5):  # found before any step is computed, wherever it is
        plan = np.tile([0.3, 0.1], (6, 1))
        plan[row, 1] = bad
        for m in (fast, ref):
            with pytest.raises(ValueError, match="plan"):
                m.reach(R0, plan)
    with pytest.raises(ValueError, match="plan"):
        fast.reach(R0, np.zeros((6, 3)))  # wrong width: as_plan's error
    empty = fast.reach(R0, np.zeros((0, 2)))
    _assert_same(empty, ref.reach(R0, np.zeros((0, 2))))


def test_covering_kernel_equals_the_reference_on_random_boxes(models: Any) -> None:
    """`_kernels._covering` (the samples screened by their distance to the box centre
    when few are near it, else one scan of the sorted samples per cell; a cell stopped
    early, and none for a cell within the largest distance so far of the previous cell's
    nearest sample) against `_Covering.__call__` (all screened samples for every cell) on boxes
    from tiny to wider than the data, for several cell budgets, with the samples sorted
    by each of their coordinates (the kernel scans by the one of widest spread); and
    `_kernels._covering_upper` against `_Covering.upper`."""
    _kernels.load()
    _, model = models["unicycle"]
    engine = dataclasses.replace(model, backend="numpy")._engine_ready()
    cov = engine.covering
    d, T = cov.points.shape
    by_key = [
        np.ascontiguousarray(cov.points[:, np.argsort(cov.points[key], kind="stable")])
        for key in range(d)
    ]
    hint = np.full(1, -1, dtype=np.int64)  # carried from box to box: any value is valid
    fw, iw = np.empty(5 * d), np.empty(2 * d, dtype=np.int64)
    cand, cand_sq = np.empty(T, dtype=np.int64), np.empty(T)
    rng = np.random.default_rng(11)
    for i in range(300):
        q = cov.points[:, rng.integers(T)] + rng.normal(size=d) * 0.2
        half = rng.uniform(0.0, 1.0, d) * 10.0 ** rng.uniform(-4, 0.3)
        half[rng.uniform(size=d) < 0.15] = 0.0
        lo, hi = q - half, q + half
        for cells in (1, 7, 64):
            cov.max_cells = cells
            expected = cov(lo, hi, q)
            for key, points in enumerate(by_key):
                got = _kernels._covering(lo, hi, cells, points, fw, iw, key, cand, cand_sq, hint)
                assert abs(got - expected) <= 1e-12 * max(1.0, expected), (i, cells, key)
        # The bound past a tube's first uncovered step: the same minimum, whichever
        # coordinate the samples are sorted by (the scan stops early on it).
        upper = cov.upper(lo, hi)
        for key, points in enumerate(by_key):
            got = _kernels._covering_upper(lo, hi, points, key)
            assert abs(got - upper) <= 1e-15 * upper, (i, key)
    cov.max_cells = model.max_cells
    nan = np.array([np.nan, 0.0, 0.0, 0.0])
    assert np.isnan(_kernels._covering_upper(nan, nan, by_key[0], 0))


@settings(max_examples=300, deadline=None)
@given(
    q=st.integers(1, 90),
    kind=st.sampled_from(["normal", "sparse", "integers", "parallel", "one-sign"]),
    seed=st.integers(0, 10_000),
)
def test_pair_abs_sum_equals_the_double_sum(q: int, kind: str, seed: int) -> None:
    """`_kernels._pair_abs_sum` (the ratios split by sign) against the double sum
    ``sum_{t, u} |a_t b_u + a_u b_t|`` over the support (the reference's): never below
    it, and above it by no more than its stated rounding allowance. The cases hold zeros
    in one or both vectors, ties (integers), ``b = +-a`` (every ratio the same) and
    ratios of one sign but a few (the sums of one sign, the walk through few of the
    other)."""
    _kernels.load()
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=q), rng.normal(size=q)
    if kind == "sparse":
        a, b = a * (rng.uniform(size=q) < 0.5), b * (rng.uniform(size=q) < 0.5)
    elif kind == "integers":
        a, b = rng.integers(-2, 3, q).astype(float), rng.integers(-2, 3, q).astype(float)
    elif kind == "parallel":
        b = rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 2.0) * a
    elif kind == "one-sign":  # every ratio a / b of one sign but for a few (maybe none)
        a = np.abs(a) * np.sign(b) * rng.choice([-1.0, 1.0])
        a[rng.choice(q, min(q, int(rng.integers(0, 4))), replace=False)] *= -1.0
    support = np.flatnonzero((a != 0) | (b != 0)).astype(np.int64)
    ns = support.size
    double = float(np.abs(np.outer(a, b) + np.outer(b, a))[np.ix_(support, support)].sum())
    stack = np.empty(128, dtype=np.int64)
    got = _kernels._pair_abs_sum(a, b, support, ns, np.empty((5, q + 1)), stack)
    allowance = 8.0 * (ns + 3) * 2.3e-16 * np.abs(a).sum() * np.abs(b).sum()
    assert double <= got <= double + allowance + 1e-300


@pytest.mark.parametrize("kind", ["normal", "integers", "zeros"])
def test_pair_abs_sum_sorts_past_its_direct_bound(kind: str) -> None:
    """Past `_kernels.CROSS_DIRECT` pairs of opposite signs `_kernels._pair_abs_sum`
    sorts (`_cross_sorted`) instead of summing them all (`_cross_sum`): both against the
    double sum over the support, and against each other, on a size that takes the sort."""
    _kernels.load()
    rng = np.random.default_rng(len(kind))
    q = 1000
    a, b = rng.normal(size=q), rng.normal(size=q)
    if kind == "integers":
        a, b = rng.integers(-2, 3, q).astype(float), rng.integers(-2, 3, q).astype(float)
    elif kind == "zeros":
        a[: q // 4], b[q // 4 : q // 2] = 0.0, 0.0
    support = np.flatnonzero((a != 0) | (b != 0)).astype(np.int64)
    ns = support.size
    r = a[support][b[support] != 0] / b[support][b[support] != 0]
    assert (r >= 0).sum() * (r < 0).sum() > _kernels.CROSS_DIRECT  # the sorted walk
    double = float(np.abs(np.outer(a, b) + np.outer(b, a))[np.ix_(support, support)].sum())
    stack = np.empty(128, dtype=np.int64)
    got = _kernels._pair_abs_sum(a, b, support, ns, np.empty((5, q + 1)), stack)
    allowance = 8.0 * (ns + 3) * 2.3e-16 * np.abs(a).sum() * np.abs(b).sum()
    assert double <= got <= double + allowance
    # The two cross sums of the same sides agree to rounding.
    p, w_p = r[r >= 0], np.abs(b[support][b[support] != 0])[r >= 0]
    qq, w_q = -r[r < 0], np.abs(b[support][b[support] != 0])[r < 0]
    direct = _kernels._cross_sum(p.copy(), w_p.copy(), p.size, qq.copy(), w_q.copy(), qq.size)
    walk = _kernels._cross_sorted(
        p.copy(), w_p.copy(), p.size, qq.copy(), w_q.copy(), qq.size,
        float(w_q.sum()), float((w_q * qq).sum()), stack,
    )  # fmt: skip
    exact = float((w_p[:, None] * w_q[None, :] * np.abs(p[:, None] - qq[None, :])).sum())
    assert abs(direct - exact) <= 1e-13 * exact
    assert abs(walk - exact) <= 1e-13 * exact


@pytest.mark.parametrize("kind", ["normal", "equal", "few", "sorted", "reversed"])
def test_select_is_the_stable_order_statistic(kind: str) -> None:
    """`_kernels._select` (Girard's cut by quickselect): the k-th column of the stable
    ascending argsort, for every k, ties (equal scores) ordered by column."""
    _kernels.load()
    rng = np.random.default_rng(len(kind))
    for p in (1, 2, 3, 17, 60, 125):
        score = {
            "normal": rng.normal(size=p),
            "equal": np.zeros(p),
            "few": rng.integers(0, 3, p).astype(float),
            "sorted": np.arange(p, dtype=float),
            "reversed": -np.arange(p, dtype=float),
        }[kind]
        order = np.argsort(score, kind="stable")
        ids = np.empty(p, dtype=np.int64)
        got = [_kernels._select(score, ids, p, k) for k in range(1, p + 1)]
        assert got == order.tolist()


@settings(max_examples=40, deadline=None)
@given(
    p=st.integers(0, 130),
    order=st.sampled_from([1.0, 1.5, 5.0, 20.0]),
    seed=st.integers(0, 10**6),
)
def test_finish_kernel_equals_the_engine(
    unicycle_data: Any, p: int, order: float, seed: int
) -> None:
    """`_kernels._finish` (the sweep of tiny entries and Girard's reduction, its cut by
    selection) against `_Engine._finish`, column for column, on sparse generators with
    tiny entries and equal scores (sign-flipped copies: ties kept by column)."""
    _kernels.load()
    robot, data, W = unicycle_data
    engine = _Engine(LiftedReach.fit(data, W, order=order))
    n = engine.n
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(n, p)) * 10.0 ** rng.uniform(-12, 0, size=(n, p))
    G[rng.uniform(size=(n, p)) < 0.3] = 0.0
    if p >= 16:
        G[:, 1:13] = G[:, :1] * rng.choice([-1.0, 1.0], size=(n, 12))
    expected, radii = engine._finish(G)
    mg = engine.max_gens
    out = np.empty(n * mg + n)
    fw = np.empty(p + 3 * n)
    iw = np.empty(2 * (p + n), dtype=np.int64)
    g = _kernels._finish(np.ascontiguousarray(G), p, mg, engine.n_keep, out, fw, iw)
    assert g == expected.shape[1]
    np.testing.assert_allclose(out[: n * g].reshape(n, g), expected, rtol=1e-14, atol=1e-24)
    np.testing.assert_allclose(out[n * mg :], radii, rtol=1e-14, atol=1e-24)


@pytest.mark.parametrize("kind", ["normal", "sorted", "reversed", "equal", "few", "organ"])
@pytest.mark.parametrize("n", [0, 1, 2, 15, 17, 90, 1000])
def test_sort_with_sorts_and_carries_the_payload(kind: str, n: int) -> None:
    """`_kernels._sort_with` (the pair sum's in-place quicksort): ascending keys, each
    payload still beside its key, on the inputs that break naive quicksorts."""
    _kernels.load()
    rng = np.random.default_rng(n)
    r = {
        "normal": rng.normal(size=n),
        "sorted": np.arange(n, dtype=float),
        "reversed": -np.arange(n, dtype=float),
        "equal": np.ones(n),
        "few": rng.integers(0, 3, n).astype(float),
        "organ": np.abs(np.arange(n) - n // 2).astype(float),
    }[kind]
    rs, ws = r.copy(), np.arange(n, dtype=float)  # payload: where each key came from
    _kernels._sort_with(rs, ws, n, np.empty(128, dtype=np.int64))
    np.testing.assert_array_equal(rs, np.sort(r))
    np.testing.assert_array_equal(np.sort(ws), np.arange(n))  # a permutation
    np.testing.assert_array_equal(r[ws.astype(int)], rs)


def test_share_plan_marks_the_factors_that_can_share_a_symbol() -> None:
    """`_share_plan`: state rows share the state's symbols, an input only its own (none
    at half-width 0); a product of three factors starts from an earlier product of its
    first two (in that order)."""
    # z = [x0, x1, u0, u1]: two state rows, u0 with a half-width, u1 without.
    feats = ((), (0,), (0, 1), (0, 2), (2, 2), (3, 3), (0, 1, 2), (1, 0, 2), (0, 2, 2), (0, 3, 1))
    share, prefix = _share_plan(feats, 2, np.array([0.1, 0.0]), 3)
    assert share.tolist() == [
        [0, 1, 0],  # x0 x1: the state's symbols
        [0, 0, 0],  # x0 u0
        [0, 1, 0],  # u0 u0
        [0, 0, 0],  # u1 u1: no symbol
        [0, 1, 0],  # x0 x1 u0
        [0, 1, 0],  # x1 x0 u0
        [0, 0, 1],  # x0 u0 u0
        [0, 0, 1],  # x0 u1 x1
    ]
    assert prefix.tolist() == [-1, -1, -1, -1, 0, -1, 1, -1]


def test_pack_refuses_incomplete_or_malformed_data() -> None:
    floats = {name: np.zeros(2) for name in _kernels.FLOATS}
    ints = {name: np.zeros(2, dtype=np.int64) for name in _kernels.INTS}
    head, fconst, iconst = _kernels.pack([0] * _kernels.HEAD, floats, ints)
    assert head.shape == (_kernels.HEAD + 3 * (len(floats) + len(ints)),)
    assert fconst.shape == (2 * len(floats),) and iconst.dtype == np.int64
    with pytest.raises(ValueError, match="every array"):
        _kernels.pack([0] * _kernels.HEAD, {k: floats[k] for k in list(floats)[1:]}, ints)
    with pytest.raises(ValueError, match="1-D or 2-D"):
        _kernels.pack([0] * _kernels.HEAD, {**floats, "M": np.zeros((1, 1, 1))}, ints)


@pytest.mark.parametrize("m", [1, 3])
def test_compiled_reach_equals_numpy_for_other_input_counts(m: int) -> None:
    # The Jacobian chain rule has a pass of its own for two inputs (every robot above):
    # one and three inputs take the general loop, compared here on a bilinear system
    # x+ = x + 0.1 (x_0 u_0, .., x_{m-1} u_{m-1}) with features 1, x, u, x_i u_i.
    rng = np.random.default_rng(m)
    T = 300
    X, U = rng.uniform(-1, 1, (m, T)), rng.uniform(-1, 1, (m, T))
    Xn = X + 0.1 * X * U + 0.05 * X[::-1] + rng.uniform(-1e-3, 1e-3, (m, T))
    feats = [(), *((i,) for i in range(2 * m)), *((i, m + i) for i in range(m))]
    model = LiftedReach.fit(
        Dataset(X, Xn, U),
        Zonotope.box(np.zeros(m), np.full(m, 1e-3)),
        features=feats,
        invariant_dims=(),
        unit_dims=(),
        sparse_data="allow",  # m = 3: 300 transitions for 6 regressors, for speed
    )
    fast, ref = _pair(model)
    for N in (1, 7, 30):
        R0 = Zonotope.box(rng.uniform(-0.3, 0.3, m), np.full(m, 0.01))
        plan = rng.uniform(-0.5, 0.5, (N, m))
        tube = fast.reach(R0, plan)
        assert tube.jacobians.shape == (N + 1, N, m, m)
        _assert_same(tube, ref.reach(R0, plan))
    assert fast._engine.kernel is not None and ref._engine.kernel is None

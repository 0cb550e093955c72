"""Bad input to the sets layer: a clear TypeError/ValueError naming the argument, never a
silent wrong answer (issue 13). One case per class of bad input and entry point."""

from __future__ import annotations

import numpy as np
import pytest

from zonoreach.sets import (
    ConZonotope,
    EmptinessCertificate,
    Interval,
    MatZonotope,
    Zonotope,
    contains_zonotope,
    reduce_generators,
    solve_emptiness,
)
from zonoreach.sets.emptiness import EmptinessLP, nearest_point
from zonoreach.sets.matzonotope import IntervalMatrix

NAN, INF = float("nan"), float("inf")
Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
C = ConZonotope([0.0, 0.0], np.eye(2), [[1.0, 1.0]], [0.0])
I = Interval([0.0, 0.0], [1.0, 1.0])
M = MatZonotope(np.eye(2), [[[0.1, 0.0], [0.0, 0.0]]])

# Bad vectors and matrices: (label, value, exception).
VECTORS = [
    ("nan", [NAN, 0.0], ValueError),
    ("inf", [INF, 0.0], ValueError),
    ("complex", np.array([1 + 1j, 0.0]), TypeError),
    ("complex-list", [1j, 0.0], TypeError),
    ("bool", np.array([True, False]), TypeError),
    ("strings", np.array(["1", "2"]), TypeError),
    ("str", "ab", TypeError),
    ("None", None, TypeError),
    ("3-D", np.zeros((2, 2, 2)), ValueError),
    ("wrong length", [1.0, 2.0, 3.0], ValueError),
    ("ragged", [[1.0], [1.0, 2.0]], TypeError),
]
MATRICES = [
    ("nan", [[NAN, 0.0], [0.0, 1.0]], ValueError),
    ("inf", [[INF, 0.0], [0.0, 1.0]], ValueError),
    ("complex", np.eye(2) * (1 + 1j), TypeError),
    ("bool", np.eye(2, dtype=bool), TypeError),
    ("str", "ab", TypeError),
    ("None", None, TypeError),
    ("vector", [1.0, 2.0], ValueError),
    ("3-D", np.zeros((2, 2, 2)), ValueError),
    ("wrong rows", np.zeros((3, 2)), ValueError),
]
VECTOR_ENTRIES = [
    ("Zonotope center", "center", lambda v: Zonotope(v, np.eye(2))),
    ("Zonotope.box halfwidth", "halfwidth", lambda v: Zonotope.box([0.0, 0.0], v)),
    ("Interval hi", "hi", lambda v: Interval([0.0, 0.0], v)),
    ("Zonotope.support", "d", lambda v: Z.support(v)),
    ("Zonotope.support_point", "d", lambda v: Z.support_point(v)),
    ("Zonotope.contains", "points", lambda v: Z.contains(v)),
    ("ConZonotope.contains", "points", lambda v: C.contains(v)),
    ("Interval.contains", "points", lambda v: I.contains(v)),
    ("Zonotope + vector", "other", lambda v: Z + v),
    ("intersect_halfspace", "h", lambda v: Z.intersect_halfspace(v, 0.0)),
    ("ConZonotope b", "b", lambda v: ConZonotope([0.0, 0.0], np.eye(2), np.eye(2), v)),
    ("solve_emptiness b", "b", lambda v: solve_emptiness(np.eye(2), v)),
    (
        "nearest_point x",
        "x",
        lambda v: nearest_point([0.0, 0.0], np.eye(2), np.zeros((0, 2)), [], v),
    ),
]
MATRIX_ENTRIES = [
    ("Zonotope generators", "generators", lambda v: Zonotope([0.0, 0.0], v)),
    ("ConZonotope A", "A", lambda v: ConZonotope([0.0, 0.0], np.eye(2), v, [0.0, 0.0])),
    ("linear map", "M", lambda v: Z.linear_map(v)),
    ("MatZonotope center", "center", lambda v: MatZonotope(v)),
    ("solve_emptiness A", "A", lambda v: solve_emptiness(v, [0.0, 0.0])),
    ("EmptinessLP A", "A", lambda v: EmptinessLP(v)),
    ("reduce_generators G", "G", lambda v: reduce_generators(v, "girard", 1.0)),
    ("IntervalMatrix lo", "lo", lambda v: IntervalMatrix(v, np.ones((2, 2)))),
    ("MatZonotope.contains", "X", lambda v: M.contains(v)),
]
# "wrong length" / "wrong rows" only mean something where a length is implied.
_SHAPE_FREE = {"MatZonotope center", "EmptinessLP A", "reduce_generators G", "linear map"}
# Where the other argument fixes the shape, a wrong-shaped matrix is named with it.
_PAIRED = {"ConZonotope A": "A|b", "solve_emptiness A": "A|b", "IntervalMatrix lo": "lo|hi"}


@pytest.mark.parametrize(("label", "value", "exc"), VECTORS, ids=[c[0] for c in VECTORS])
@pytest.mark.parametrize(
    ("entry", "name", "call"), VECTOR_ENTRIES, ids=[e[0] for e in VECTOR_ENTRIES]
)
def test_bad_vectors_raise_naming_the_argument(entry, name, call, label, value, exc):
    if label == "wrong length" and entry == "Zonotope center":
        name = "generators"  # a centre of any length is valid; G must then match it
    with pytest.raises(exc, match=rf"\b{name}\b"):
        call(value)


@pytest.mark.parametrize(("label", "value", "exc"), MATRICES, ids=[c[0] for c in MATRICES])
@pytest.mark.parametrize(
    ("entry", "name", "call"), MATRIX_ENTRIES, ids=[e[0] for e in MATRIX_ENTRIES]
)
def test_bad_matrices_raise_naming_the_argument(entry, name, call, label, value, exc):
    if label == "wrong rows" and entry in _SHAPE_FREE:
        assert call(value) is not None  # a 3 x 2 matrix is valid there
        return
    if label == "3-D" and entry == "MatZonotope.contains":
        assert call(value).shape == (2,)  # two 2 x 2 matrices
        return
    if label == "wrong rows" and entry in _PAIRED:
        name = _PAIRED[entry]
    with pytest.raises(exc, match=rf"\b({name})\b"):
        call(value)


TOLERANCES = [
    (NAN, ValueError),
    (INF, ValueError),
    (-INF, ValueError),
    (1j, TypeError),
    (True, TypeError),
    ("1e-9", TypeError),
    (None, TypeError),
    (np.ones(2), TypeError),
]
TOL_ENTRIES = [
    ("Zonotope.contains", lambda t: Z.contains([0.0, 0.0], tol=t)),
    ("ConZonotope.contains", lambda t: C.contains([0.0, 0.0], tol=t)),
    ("Interval.contains", lambda t: I.contains([0.0, 0.0], tol=t)),
    ("MatZonotope.contains", lambda t: M.contains(np.eye(2), tol=t)),
    ("ConZonotope.vertices", lambda t: C.vertices(tol=t)),
    ("EmptinessLP", lambda t: EmptinessLP(np.eye(2), tol=t)),
    ("certificate.verify", lambda t: EmptinessCertificate("dual", [1.0], None).verify(C, tol=t)),
    ("contains_zonotope", lambda t: contains_zonotope(Z, Z, tol=t)),
]


@pytest.mark.parametrize(("tol", "exc"), TOLERANCES, ids=[repr(t[0]) for t in TOLERANCES])
@pytest.mark.parametrize(("entry", "call"), TOL_ENTRIES, ids=[e[0] for e in TOL_ENTRIES])
def test_non_finite_or_non_real_tolerances_raise(entry, call, tol, exc):
    with pytest.raises(exc, match="tol"):
        call(tol)


def test_nan_tolerance_no_longer_puts_the_centre_outside():
    # contains(center, tol=nan) used to answer False (every comparison with NaN is False).
    with pytest.raises(ValueError, match="tol"):
        Z.contains(Z.center, tol=NAN)
    assert bool(Z.contains(Z.center, tol=0.0))


def test_complex_input_is_rejected_not_truncated():
    # The imaginary part used to be dropped with a ComplexWarning only.
    with pytest.raises(TypeError, match="complex"):
        Zonotope(np.array([1.0 + 2j, 0.0]), np.eye(2))
    with pytest.raises(TypeError, match="lam"):
        EmptinessCertificate("dual", np.array([1j]), None)


@pytest.mark.parametrize(
    ("call", "exc", "name"),
    [
        (lambda: Zonotope([], np.zeros((0, 0))), ValueError, "center"),
        (lambda: Zonotope.point([]), ValueError, "x"),
        (lambda: Interval([], []), ValueError, "lo"),
        (lambda: Z.project([0, 0]), ValueError, "dims"),
        (lambda: Z.project([True]), ValueError, "dims"),
        (lambda: Z.project([2]), ValueError, "dims"),
        (lambda: Z.reduce("girard", NAN), ValueError, "order"),
        (lambda: Z.reduce("girard", True), TypeError, "order"),
        (lambda: Z.reduce("girard", 0.5), ValueError, "order"),
        (lambda: Z.reduce(1, 2), ValueError, "method"),
        (lambda: Z.sample(3, corners=NAN), ValueError, "corners"),
        (lambda: Z.sample(3, corners="a"), TypeError, "corners"),
        (lambda: Z.sample(True), TypeError, "k"),
        (lambda: C.sample(3, burn_in=-1), ValueError, "burn_in"),
        (lambda: C.sample(3, burn_in=2.5), TypeError, "burn_in"),
        (lambda: Z.intersect_halfspace([1.0, 0.0], NAN), ValueError, "f"),
        (lambda: IntervalMatrix(np.ones((2, 2)), np.zeros((2, 2))), ValueError, "lo"),
        (lambda: IntervalMatrix(np.ones((2, 2)), np.ones((3, 2))), ValueError, "hi"),
        (lambda: EmptinessCertificate("dual", np.array([NAN]), None), ValueError, "lam"),
        (lambda: EmptinessCertificate("witness", None, np.zeros((2, 2))), ValueError, "z"),
        (lambda: EmptinessCertificate("dual", "ab", None), TypeError, "lam"),
        (lambda: EmptinessCertificate("proof", [1.0], None), ValueError, "kind"),
        (lambda: solve_emptiness(np.eye(2), [0.0, 0.0], backend=1), ValueError, "backend"),
        (lambda: C.emptiness(backend="glpk"), ValueError, "backend"),
        (lambda: EmptinessLP(np.eye(2), solver_options=1), TypeError, "solver_options"),
        (
            lambda: EmptinessCertificate("dual", [1.0, 0.0], None).verify_constraints(
                np.eye(2) * 1j, [0.0, 0.0]
            ),
            TypeError,
            "A",
        ),
    ],
)
def test_other_bad_arguments(call, exc, name):
    with pytest.raises(exc, match=rf"\b{name}\b"):
        call()


def _writable_inputs():
    c, G = np.array([0.0, 0.0]), np.eye(2)
    A, b = np.array([[1.0, 1.0]]), np.array([0.0])
    return c, G, A, b


def test_constructors_copy_and_freeze_their_inputs():
    c, G, A, b = _writable_inputs()
    sets = [
        Zonotope(c, G),
        Zonotope.box(c, np.array([1.0, 1.0])),
        Zonotope.point(c),
        ConZonotope(c, G, A, b),
        Interval(c, c + 1.0),
    ]
    M0 = np.eye(2)
    mz = MatZonotope(M0, G[None])
    im = IntervalMatrix(M0, M0 + 1.0)
    lp = EmptinessLP(A)
    lam = np.array([1.0])
    cert = EmptinessCertificate("dual", lam, None)
    before = [s.center.copy() for s in sets]
    # Mutate every caller-owned array: nothing held by the objects may change.
    for arr in (c, G, A, b, M0, lam):
        arr[...] = 7.0
    for s, c0 in zip(sets, before, strict=True):
        np.testing.assert_array_equal(s.center, c0)
    assert sets[0].generators[0, 0] == 1.0 and sets[3].A[0, 0] == 1.0 and sets[3].b[0] == 0.0
    assert mz.center[0, 0] == 1.0 and mz.generators[0, 0, 0] == 1.0
    assert im.lo[0, 0] == 1.0 and lp.A[0, 0] == 1.0 and cert.lam[0] == 1.0
    # ... and the arrays they hand out are read-only.
    held = [sets[0].center, sets[0].generators, sets[3].A, sets[3].b, sets[4].lo, sets[4].hi]
    held += [mz.center, mz.generators, im.lo, im.hi, lp.A, cert.lam]
    for arr in held:
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[...] = 0.0
    r = solve_emptiness(A, [3.0])
    assert not r.lam.flags.writeable and (r.z is None or not r.z.flags.writeable)


@pytest.mark.parametrize("scale", [1e-15, 1e-9, 1.0, 1e9])
def test_set_queries_do_not_depend_on_the_units(scale):
    # The same sets in other units give the same answers (tolerances are relative): a
    # rotated box of size 1e-15 is a box, not a point; a point 1e-9 outside a 1e-9 box is
    # outside.
    rng = np.random.default_rng(0)
    R = Zonotope([0.3, -0.2], [[1.0, 1.0, 0.2], [1.0, -1.0, 0.1]])
    P = rng.uniform(-3, 3, (200, 2))
    box = Interval([-1.0, -0.5], [1.0, 0.5])
    Rs = Zonotope(R.center * scale, R.generators * scale)
    np.testing.assert_allclose(Rs.vertices() / scale, R.vertices(), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(Rs.contains(P * scale), R.contains(P))
    boxes = Interval(box.lo * scale, box.hi * scale)
    np.testing.assert_array_equal(boxes.contains(P * scale), box.contains(P))
    Cs = Rs.to_conzonotope() & Zonotope.box([0.0, 0.0], [scale, scale])
    C = R.to_conzonotope() & Zonotope.box([0.0, 0.0], [1.0, 1.0])
    Q = P[:40] * 0.5
    np.testing.assert_array_equal(Cs.contains(Q * scale), C.contains(Q))
    assert 10 < int(R.contains(P).sum()) < 190  # both answers occur

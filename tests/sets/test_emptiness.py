"""Tests of the emptiness LP against independent computations.

Independent references used here:
- exact 2-D polygon geometry (corner points of the zonotopes, separating-axis theorem on the
  polygon edge normals, cross-checked against scipy.spatial.ConvexHull);
- the closed-form gauge of a 2-D symmetric zonotope, v* = max_j |n_j.b| / ||A^T n_j||_1 over
  the facet normals n_j (perpendiculars of the columns of A), which also gives the dual;
- differently formulated scipy LPs (box-bounded feasibility in z1, z2; the dual LP (D));
- central finite differences for dv*/db.
"""

from __future__ import annotations

import itertools
import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from zonoreach.sets.emptiness import (
    BACKENDS,
    DEFAULT_BACKEND,
    EmptinessCertificate,
    EmptinessLP,
    EmptinessResult,
    SolverError,
    nearest_point,
    solve_emptiness,
)

Arr = NDArray[np.float64]
PMAX = 6  # generators per random 2-D zonotope (2**6 corners each)


# ---------------------------------------------------------------------------------------
# Independent references
# ---------------------------------------------------------------------------------------


def _random_pairs(rng: np.random.Generator, k: int, dim: int = 2, pmax: int = PMAX):
    """Return k random zonotope pairs, generators zero-padded to pmax columns."""
    p1 = rng.integers(2, pmax + 1, size=k)
    p2 = rng.integers(2, pmax + 1, size=k)
    scale = rng.uniform(0.2, 1.0, size=(k, 1, 1))
    G1 = rng.normal(size=(k, dim, pmax)) * scale
    G2 = rng.normal(size=(k, dim, pmax)) * scale
    G1 *= np.arange(pmax)[None, None, :] < p1[:, None, None]
    G2 *= np.arange(pmax)[None, None, :] < p2[:, None, None]
    c1 = rng.uniform(-2.0, 2.0, size=(k, dim))
    c2 = rng.uniform(-2.0, 2.0, size=(k, dim))
    return c1, G1, p1, c2, G2, p2


def _corners(c: Arr, G: Arr) -> Arr:
    """Return all 2**p corner points c + G s, s in {-1, 1}^p, batched: (k, 2**p, n)."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=G.shape[-1])))
    return c[:, None, :] + np.einsum("knp,sp->ksn", G, signs)


def _sat_margin(c1: Arr, G1: Arr, c2: Arr, G2: Arr) -> Arr:
    """Return the separating-axis margin of two batches of 2-D zonotope polygons.

    Every edge of a 2-D zonotope polygon is parallel to one of its generators, so the
    perpendiculars of all generators contain every edge normal of both polygons; the
    polygons are disjoint iff some axis separates their vertex sets (SAT).  The margin is
    the largest gap along a unit axis: > 0 disjoint, < 0 overlapping.
    """
    P, Q = _corners(c1, G1), _corners(c2, G2)
    gens = np.concatenate([G1, G2], axis=2)  # (k, 2, q)
    axes = np.stack([-gens[:, 1], gens[:, 0]], axis=2)  # (k, q, 2)
    norm = np.linalg.norm(axes, axis=2)
    valid = norm > 1e-12
    axes = axes / np.where(valid, norm, 1.0)[..., None]
    prP = np.einsum("kad,ksd->kas", axes, P)
    prQ = np.einsum("kad,ksd->kas", axes, Q)
    gap = np.maximum(prQ.min(2) - prP.max(2), prP.min(2) - prQ.max(2))
    return np.where(valid, gap, -np.inf).max(axis=1)


def _hull_equations(c: Arr, G: Arr) -> Arr:
    """Return ConvexHull facet equations [n, off] (n.x + off <= 0 inside) of one polygon."""
    return ConvexHull(_corners(c[None], G[None])[0]).equations


def _gauge_2d(A: Arr, b: Arr) -> tuple[float, Arr, float]:
    """Return (v*, dual, relative gap to the runner-up) of the 2-D gauge in closed form.

    ``v* = min {v : b in v Z(0, A)}``; the facet normals of the symmetric zonotope Z(0, A)
    are the perpendiculars n_j of its generators, with support ||A^T n_j||_1.
    """
    n = np.stack([-A[1], A[0]], axis=1)
    n = n[np.linalg.norm(n, axis=1) > 1e-12]
    h = np.abs(n @ A).sum(axis=1)
    ratio = np.abs(n @ b) / h
    order = np.argsort(ratio)[::-1]
    j = order[0]
    lam = np.sign(n[j] @ b) * n[j] / h[j]
    # Parallel generators give the same facet; only a different direction is a competitor.
    unit = n / np.linalg.norm(n, axis=1, keepdims=True)
    others = [i for i in order[1:] if abs(abs(unit[i] @ unit[j]) - 1.0) > 1e-9]
    gap = (ratio[j] - ratio[others[0]]) / ratio[j] if others else 1.0
    return float(ratio[j]), lam, float(gap)


def _dual_form_lp(A: Arr, b: Arr) -> float:
    """Return v* from the dual LP (D): max b.lam s.t. ||A^T lam||_1 <= 1 (scipy)."""
    nc, p = A.shape
    # Variables [lam (nc), t (p)]: A^T lam <= t, -A^T lam <= t, sum t <= 1.
    c = np.r_[-b, np.zeros(p)]
    A_ub = np.block([[A.T, -np.eye(p)], [-A.T, -np.eye(p)], [np.zeros((1, nc)), np.ones((1, p))]])
    b_ub = np.r_[np.zeros(2 * p), 1.0]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * nc + [(0, None)] * p)
    assert res.status == 0
    return float(-res.fun)


def _box_feasible(A: Arr, b: Arr) -> bool:
    """Return whether A z = b has a solution with ||z||_inf <= 1 (box-bounded LP, scipy)."""
    res = linprog(np.zeros(A.shape[1]), A_eq=A, b_eq=b, bounds=(-1.0, 1.0))
    assert res.status in (0, 2)
    return bool(res.status == 0)


def _in_zonotope_lp(c: Arr, G: Arr, x: Arr) -> float:
    """Return min ||z||_inf s.t. c + G z = x (<= 1 iff x is in the zonotope), scipy."""
    n, p = G.shape
    res = linprog(
        np.r_[np.zeros(p), 1.0],
        A_ub=np.block([[np.eye(p), -np.ones((p, 1))], [-np.eye(p), -np.ones((p, 1))]]),
        b_ub=np.zeros(2 * p),
        A_eq=np.c_[G, np.zeros(n)],
        b_eq=x - c,
        bounds=[(None, None)] * p + [(0, None)],
    )
    assert res.status == 0
    return float(res.fun)


def _intersection(c1: Arr, G1: Arr, c2: Arr, G2: Arr) -> SimpleNamespace:
    """Return Z1 & Z2 as a duck-typed ConZonotope (Scott et al. 2016)."""
    A = np.concatenate([G1, -G2], axis=1)
    return SimpleNamespace(
        center=c1,
        generators=np.concatenate([G1, np.zeros_like(G2)], axis=1),
        A=A,
        b=c2 - c1,
    )


def _instance(k: int, c1, G1, p1, c2, G2, p2) -> SimpleNamespace:
    return _intersection(c1[k], G1[k][:, : p1[k]], c2[k], G2[k][:, : p2[k]])


def _scaled(C: SimpleNamespace, s: float) -> SimpleNamespace:
    """Return C with every generator scaled by s (v* scales by 1/s)."""
    return SimpleNamespace(center=C.center, generators=C.generators * s, A=C.A * s, b=C.b)


# ---------------------------------------------------------------------------------------
# 2-D random intersections against polygon geometry
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pairs_2d():
    rng = np.random.default_rng(20240601)
    k = 2000
    data = _random_pairs(rng, k)
    margin = _sat_margin(data[0], data[1], data[3], data[4])
    return data, margin


def test_sat_geometry_matches_convex_hull(pairs_2d):
    # Self-check of the reference: SAT on generator perpendiculars vs qhull facets.
    (c1, G1, p1, c2, G2, p2), margin = pairs_2d
    for k in range(150):
        E1 = _hull_equations(c1[k], G1[k][:, : p1[k]])
        E2 = _hull_equations(c2[k], G2[k][:, : p2[k]])
        P = _corners(c1[k][None], G1[k][None, :, : p1[k]])[0]
        Q = _corners(c2[k][None], G2[k][None, :, : p2[k]])[0]
        sep = max(
            ((Q @ E1[:, :2].T) + E1[:, 2]).min(axis=0).max(),
            ((P @ E2[:, :2].T) + E2[:, 2]).min(axis=0).max(),
        )
        assert (sep > 0) == (margin[k] > 0) or abs(margin[k]) < 1e-9


def test_random_2d_intersections_match_polygon_geometry(pairs_2d):
    (c1, G1, p1, c2, G2, p2), margin = pairs_2d
    n_empty = n_nonempty = 0
    for k in range(len(margin)):  # one LP per instance: each has its own A
        C = _instance(k, c1, G1, p1, c2, G2, p2)
        r = solve_emptiness(C.A, C.b)
        assert r.backend == DEFAULT_BACKEND
        g, _, _ = _gauge_2d(C.A, C.b)
        assert r.v == pytest.approx(g, rel=1e-9, abs=1e-12)
        if margin[k] > 1e-9:
            n_empty += 1
            assert r.empty
            assert r.certificate.kind == "dual"
            assert r.certificate.verify(C)
            assert r.point(C) is None
        elif margin[k] < -1e-9:
            n_nonempty += 1
            assert not r.empty
            assert r.certificate.kind == "witness"
            assert r.certificate.verify(C)
            x = r.certificate.point(C)
            for c, G, p in ((c1[k], G1[k], p1[k]), (c2[k], G2[k], p2[k])):
                E = _hull_equations(c, G[:, :p])
                assert np.all(E[:, :2] @ x + E[:, 2] <= 1e-8)
    # Both verdicts must be well represented for the test to mean anything.
    assert n_empty > 400 and n_nonempty > 400


@pytest.mark.parametrize("backend", BACKENDS)
def test_backends_agree_with_geometry(pairs_2d, backend):
    (c1, G1, p1, c2, G2, p2), margin = pairs_2d
    n = {"highs": 200, "clarabel": 200, "scipy": 150, "cvxpy": 80}[backend]
    for k in range(n):
        C = _instance(k, c1, G1, p1, c2, G2, p2)
        r = solve_emptiness(C.A, C.b, backend=backend)
        ref = solve_emptiness(C.A, C.b)  # default backend, already checked above
        assert r.backend == backend
        assert r.v == pytest.approx(ref.v, rel=1e-6)
        if abs(r.v - 1.0) > 1e-5:
            assert r.empty == ref.empty == (margin[k] > 0)
        if r.empty:
            assert r.certificate.verify(C)
        elif r.v < 1.0 - 1e-5:
            x = r.certificate.point(C)
            assert _in_zonotope_lp(c2[k], G2[k][:, : p2[k]], x) <= 1.0 + 1e-7


@pytest.mark.parametrize("backend", BACKENDS)
def test_touching_is_never_reported_empty(pairs_2d, backend):
    (c1, G1, p1, c2, G2, p2), margin = pairs_2d
    n = {"highs": 150, "clarabel": 150, "scipy": 80, "cvxpy": 40}[backend]
    overshoots = 0
    for k in range(n):
        C = _instance(k, c1, G1, p1, c2, G2, p2)
        g, _, _ = _gauge_2d(C.A, C.b)
        for target in (1.0, 1.0 - 1e-6, 1.0 + 1e-6):
            Cs = _scaled(C, g / target)  # closed form: v* of Cs is `target`
            r = solve_emptiness(Cs.A, Cs.b, backend=backend)
            if target <= 1.0:
                assert not r.empty, (k, target, r.v)
            if target == 1.0:
                assert r.touching
                assert r.certificate.verify(Cs, tol=1e-6)
                # Without the touching band the verdict rests on the certificate alone: a
                # solver value just above 1 has no dual that verifies, as none exists.
                r0 = solve_emptiness(Cs.A, Cs.b, backend=backend, touch_tol=0.0)
                assert not r0.empty, (k, r0.v)
                overshoots += r0.v > 1.0
            if target > 1.0:
                # The polygons really are 1e-6-separated ...
                sat = _sat_margin(
                    Cs.center[None],
                    Cs.generators[None, :, : p1[k]],
                    Cs.center[None] + Cs.b[None],
                    -Cs.A[None, :, p1[k] :],
                )
                assert sat[0] > 0
                # ... which the exact simplex backends prove; interior point may abstain.
                if backend in ("highs", "scipy"):
                    assert r.empty and not r.touching
                if r.empty:
                    assert r.certificate.verify(Cs)
    # Solver values above 1 at true v* = 1 must occur, else the touch_tol=0 check is idle.
    assert overshoots >= 3


# ---------------------------------------------------------------------------------------
# 4-D instances against differently formulated LPs
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_random_4d_against_box_feasibility_and_dual_lp(backend):
    rng = np.random.default_rng(7)
    n = 25 if backend == "cvxpy" else 60
    c1, G1, p1, c2, G2, p2 = _random_pairs(rng, n, dim=4, pmax=8)
    c2 = c1 + (c2 - c1) * 0.8
    verdicts = set()
    for k in range(n):
        C = _instance(k, c1, G1, p1, c2, G2, p2)
        r = solve_emptiness(C.A, C.b, backend=backend)
        assert r.v == pytest.approx(_dual_form_lp(C.A, C.b), rel=1e-6)
        if abs(r.v - 1.0) > 1e-5:
            assert r.empty == (not _box_feasible(C.A, C.b))
            verdicts.add(r.empty)
        if r.empty:
            assert r.certificate.verify(C)
        else:
            assert r.certificate.verify(C, tol=1e-7)
            x = r.certificate.point(C)
            assert _in_zonotope_lp(c1[k], G1[k][:, : p1[k]], x) <= 1.0 + 1e-7
            assert _in_zonotope_lp(c2[k], G2[k][:, : p2[k]], x) <= 1.0 + 1e-7
    assert verdicts == {True, False}


# ---------------------------------------------------------------------------------------
# Certificates
# ---------------------------------------------------------------------------------------


def _some_instances(empty: bool, count: int, seed: int = 3) -> list[SimpleNamespace]:
    rng = np.random.default_rng(seed)
    data = _random_pairs(rng, 400)
    margin = _sat_margin(data[0], data[1], data[3], data[4])
    keep = np.flatnonzero(margin > 1e-3 if empty else margin < -1e-3)[:count]
    return [_instance(k, *data) for k in keep]


def test_tampered_dual_certificates_are_rejected():
    empties = _some_instances(True, 40)
    nonempties = _some_instances(False, 40, seed=4)
    rng = np.random.default_rng(11)
    for C, D in zip(empties, nonempties, strict=True):
        r = solve_emptiness(C.A, C.b)
        cert = r.certificate
        assert cert.kind == "dual" and cert.verify(C)
        lam = np.asarray(cert.lam)
        # Scale-free: any positive multiple proves the same thing.
        for s in (1e-6, 3.0, 1e6):
            assert EmptinessCertificate("dual", s * lam, None).verify(C)
        # A flipped sign, or lam orthogonal to b, gives b.lam <= 0: never a proof.
        assert not EmptinessCertificate("dual", -lam, None).verify(C)
        lam_orth = lam - (C.b @ lam) / (C.b @ C.b) * C.b
        assert not EmptinessCertificate("dual", lam_orth, None).verify(C)
        # Used on a non-empty set it would contradict weak duality: must be rejected.
        assert not EmptinessCertificate("dual", lam, None).verify(D)
        # Random perturbation: accepted only if it still certifies v* > 1 for real
        # (checked against the closed-form v*, which bounds every valid certificate).
        g, _, _ = _gauge_2d(C.A, C.b)
        for _ in range(5):
            lam_p = lam + rng.normal(size=lam.shape) * np.abs(lam).max()
            ok = EmptinessCertificate("dual", lam_p, None).verify(C)
            ratio = (C.b @ lam_p) / np.abs(C.A.T @ lam_p).sum()
            assert ratio <= g * (1 + 1e-12)
            assert ok == (ratio > 1.0 + 1e-6) or abs(ratio - 1.0) <= 1e-6
        # A valid dual is no Farkas ray: A z = b does have solutions here (A has rank 2).
        assert not EmptinessCertificate("farkas", lam, None).verify(C)
        # Wrong shape is rejected, not an exception.
        assert not EmptinessCertificate("dual", np.r_[lam, 1.0], None).verify(C)


def test_dual_certificate_at_exactly_one_is_rejected():
    A = np.array([[1.0, -1.0]])
    C = SimpleNamespace(center=np.zeros(1), generators=np.array([[1.0, 0.0]]), A=A, b=[2.0])
    assert not EmptinessCertificate("dual", [0.5], None).verify(C)  # b.lam = ||A^T lam||_1
    C2 = SimpleNamespace(center=np.zeros(1), generators=C.generators, A=A, b=[2.0 + 1e-6])
    assert EmptinessCertificate("dual", [0.5], None).verify(C2)


def test_tampered_witnesses_are_rejected():
    nonempties = _some_instances(False, 40, seed=5)
    empties = _some_instances(True, 40, seed=6)
    rng = np.random.default_rng(12)
    for C, D in zip(nonempties, empties, strict=True):
        r = solve_emptiness(C.A, C.b)
        z = np.asarray(r.certificate.z)
        assert r.certificate.verify(C)
        # On A z = b but outside the unit box: move along the null space of A.
        null = np.linalg.svd(C.A)[2][-1]
        zb = z + null * 2.0 / np.abs(null).max()
        assert np.abs(C.A @ zb - C.b).max() < 1e-12 and np.abs(zb).max() > 1.0 + 1e-3
        assert not EmptinessCertificate("witness", None, zb).verify(C)
        # For an empty set every solution of A z = b leaves the box (here least squares).
        z_ls = np.linalg.lstsq(D.A, D.b, rcond=None)[0]
        assert not EmptinessCertificate("witness", None, z_ls).verify(D)
        # Off the affine subspace A z = b (perturbation with A dz clearly non-zero).
        dz = rng.normal(size=z.shape) * 1e-3
        assert np.abs(C.A @ dz).max() > 1e-6
        assert not EmptinessCertificate("witness", None, z + dz).verify(C)
        # For an empty set no witness can exist.
        assert not EmptinessCertificate("witness", None, z[: D.A.shape[1]]).verify(D)
        assert not EmptinessCertificate("witness", None, np.r_[z, 0.0]).verify(C)


def test_certificate_validation():
    with pytest.raises(ValueError, match="kind"):
        EmptinessCertificate("proof", None, np.zeros(2))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="lam"):
        EmptinessCertificate("dual", None, None)
    with pytest.raises(ValueError, match="z"):
        EmptinessCertificate("witness", np.zeros(1), None)
    cert = EmptinessCertificate("witness", None, [0.5])
    assert not cert.z.flags.writeable
    C = SimpleNamespace(center=np.zeros(2), generators=np.ones((2, 2)), A=np.ones((1, 2)), b=[1])
    with pytest.raises(ValueError, match="C"):
        cert.point(C)


# ---------------------------------------------------------------------------------------
# Derivatives and duals
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_dual_is_gradient_of_v(backend):
    rng = np.random.default_rng(21)
    data = _random_pairs(rng, 200)
    checked = 0
    h = 1e-4
    tol = 1e-7 if backend in ("highs", "scipy") else 1e-3
    for k in range(200):
        C = _instance(k, *data)
        g, lam_ref, gap = _gauge_2d(C.A, C.b)
        if gap < 0.05:  # degenerate (several optimal duals) or kink within reach of h
            continue
        lp = EmptinessLP(C.A, backend=backend)
        r = lp.solve(C.b)
        fd = np.array(
            [(lp.solve(C.b + h * e).v - lp.solve(C.b - h * e).v) / (2 * h) for e in np.eye(2)]
        )
        np.testing.assert_allclose(r.lam, fd, atol=tol, rtol=0)
        np.testing.assert_allclose(r.lam, lam_ref, atol=max(tol, 1e-6), rtol=0)
        # Strong duality: v* = b.lam.
        assert C.b @ r.lam == pytest.approx(r.v, rel=1e-6)
        checked += 1
        if checked == (6 if backend == "cvxpy" else 25):
            break
    assert checked >= 6


def test_rank_deficient_consistent_rows():
    rng = np.random.default_rng(31)
    for _ in range(20):
        A1 = rng.normal(size=(2, 5))
        b1 = rng.normal(size=2)
        A = np.vstack([A1, 2.0 * A1[0]])  # a redundant third row
        b = np.r_[b1, 2.0 * b1[0]]
        for backend in BACKENDS:
            r = solve_emptiness(A, b, backend=backend)
            assert r.v == pytest.approx(_dual_form_lp(A1, b1), rel=1e-6)
            # The dual of the redundant system still bounds v* and equals b.lam.
            assert b @ r.lam == pytest.approx(r.v, rel=1e-6)
            assert np.abs(A.T @ r.lam).sum() == pytest.approx(1.0, rel=1e-6)


# ---------------------------------------------------------------------------------------
# Inconsistent systems and trivial cases
# ---------------------------------------------------------------------------------------


def _inconsistent_systems() -> list[tuple[Arr, Arr]]:
    rng = np.random.default_rng(41)
    out = []
    for _ in range(5):
        a = rng.normal(size=(1, 6))
        out.append((np.vstack([a, a]), np.array([0.3, 0.3 + rng.uniform(0.1, 1.0)])))
        # Zero generators: two points c1 != c2 give A = 0, b = c2 - c1.
        out.append((np.zeros((2, 4)), rng.normal(size=2)))
        # Rank 1 in three rows with a generic right-hand side.
        u = rng.normal(size=(3, 1))
        out.append((u @ rng.normal(size=(1, 5)), rng.normal(size=3)))
    return out


@pytest.mark.parametrize("backend", BACKENDS)
def test_inconsistent_constraints_give_farkas(backend):
    for A, b in _inconsistent_systems():
        # Independent: least squares leaves a residual, so A z = b has no solution at all.
        res = b - A @ np.linalg.pinv(A) @ b
        assert np.linalg.norm(res) > 1e-3
        r = solve_emptiness(A, b, backend=backend)
        assert r.empty and math.isinf(r.v) and r.z is None
        assert r.certificate.kind == "farkas"
        lam = np.asarray(r.certificate.lam)
        assert np.abs(A.T @ lam).max() <= 1e-9 * np.abs(lam).max() * max(1.0, np.abs(A).max())
        assert b @ lam == pytest.approx(1.0)
        C = SimpleNamespace(center=np.zeros(2), generators=np.zeros((2, A.shape[1])), A=A, b=b)
        assert r.certificate.verify(C)
        # Against a consistent right-hand side the same ray proves nothing.
        assert not r.certificate.verify_constraints(A, A @ rng_vec(A.shape[1]))
        assert not r.touching


def rng_vec(p: int) -> Arr:
    return np.random.default_rng(p).uniform(-1, 1, size=p)


@pytest.mark.parametrize("backend", BACKENDS)
def test_no_constraints_and_no_generators(backend):
    r = solve_emptiness(np.zeros((0, 3)), np.zeros(0), backend=backend)
    assert (r.v, r.empty, r.status) == (0.0, False, "trivial")
    assert r.z.shape == (3,) and r.lam.shape == (0,)
    C = SimpleNamespace(center=np.ones(2), generators=np.eye(2, 3), A=np.zeros((0, 3)), b=[])
    assert r.certificate.verify(C)
    np.testing.assert_array_equal(r.point(C), np.ones(2))
    # p == 0: "0 = b" holds only for b = 0.
    assert not solve_emptiness(np.zeros((2, 0)), np.zeros(2), backend=backend).empty
    r0 = solve_emptiness(np.zeros((2, 0)), np.array([0.0, 1e-3]), backend=backend)
    assert r0.empty and r0.certificate.kind == "farkas"
    assert r0.certificate.verify_constraints(np.zeros((2, 0)), [0.0, 1e-3])


# ---------------------------------------------------------------------------------------
# EmptinessLP re-solves, result object, errors
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_emptinesslp_resolves_match_fresh_solves(backend):
    rng = np.random.default_rng(51)
    A = np.c_[rng.normal(size=(2, 12)) * 0.4, -np.eye(2)]
    lp = EmptinessLP(A, backend=backend)
    assert lp.backend == backend and lp.A.shape == (2, 14) and not lp.A.flags.writeable
    bs = np.cumsum(rng.normal(size=(15, 2)) * 0.6, axis=0)
    bs = np.vstack([bs, [[0.0, 0.0]], bs[::-1]])
    tol = 1e-9 if backend in ("highs", "scipy") else 1e-6
    for b in bs:
        r1, r2 = lp.solve(b), solve_emptiness(A, b, backend=backend)
        assert r1.v == pytest.approx(r2.v, rel=tol, abs=tol)
        assert r1.v == pytest.approx(_dual_form_lp(A, b), rel=1e-6, abs=1e-9)
        if abs(r1.v - 1.0) > 1e-5:
            assert r1.empty == r2.empty


@pytest.mark.parametrize("backend", BACKENDS)
def test_badly_scaled_rows(backend):
    # v* is invariant under scaling the rows of (A, b); the dual scales inversely; and the
    # verdict with its certificate is too (tolerances are relative to each row), down to
    # sets of size 1e-12.
    rng = np.random.default_rng(52)
    data = _random_pairs(rng, 30)
    for k in range(30):
        C = _instance(k, *data)
        g, lam_ref, gap = _gauge_2d(C.A, C.b)
        for s in ([1e-4, 1e-4], [1e3, 1e-3], [1e6, 1e6], [1e-12, 1e-12]):
            d = np.array(s)
            As, bs = C.A * d[:, None], C.b * d
            r = solve_emptiness(As, bs, backend=backend)
            assert r.v == pytest.approx(g, rel=1e-6)
            if gap > 0.05:
                np.testing.assert_allclose(r.lam * d, lam_ref, rtol=1e-4, atol=1e-6)
            if abs(g - 1.0) > 0.05:
                assert r.empty == (g > 1.0)
                assert r.certificate.verify_constraints(As, bs)


def test_result_is_frozen_and_read_only():
    r = solve_emptiness([[1.0, -1.0]], [2.5])
    assert isinstance(r, EmptinessResult)
    with pytest.raises(AttributeError):
        r.v = 0.0  # type: ignore[misc]
    assert not r.lam.flags.writeable and not r.z.flags.writeable
    assert r.lam == pytest.approx([0.5])  # v* = |b| / 2, dv*/db = 1/2


def test_bad_input_names_the_argument():
    A = np.ones((2, 3))
    b = np.zeros(2)
    for bad, name in [
        (np.ones(3), "A"),
        (np.full((2, 3), np.nan), "A"),
        (np.ones((2, 3, 1)), "A"),
    ]:
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            solve_emptiness(bad, b)
    for bad, name in [
        (np.zeros((2, 1)), "b"),
        (np.zeros(3), "b"),
        (np.array([0.0, np.inf]), "b"),
    ]:
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            solve_emptiness(A, bad)
    with pytest.raises(TypeError, match=r"\bA\b"):
        solve_emptiness(np.ones((2, 3)) * 1j, b)
    with pytest.raises(TypeError, match=r"\bb\b"):
        solve_emptiness(A, "ab")
    with pytest.raises(ValueError, match="highs.*clarabel.*cvxpy.*scipy"):
        solve_emptiness(A, b, backend="gurobi")
    with pytest.raises(ValueError, match="tol"):
        solve_emptiness(A, b, tol=-1.0)
    with pytest.raises(ValueError, match="solver_options"):
        solve_emptiness(A, b, solver_options={"no_such_option": 1})
    lp = EmptinessLP(A)
    with pytest.raises(ValueError, match=r"\bb\b"):
        lp.solve(np.zeros(5))


@pytest.mark.parametrize(
    ("backend", "options"),
    [
        ("highs", {"simplex_iteration_limit": 1}),
        ("clarabel", {"max_iter": 1}),
        ("cvxpy", {"max_iter": 1}),
        ("scipy", {"time_limit": 0.0}),
    ],
)
def test_solver_failure_raises_solver_error(backend, options):
    rng = np.random.default_rng(61)
    A, b = rng.normal(size=(3, 30)), rng.normal(size=3) * 5
    with pytest.raises(SolverError, match=backend) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy warns about the inaccurate solution first
        solve_emptiness(A, b, backend=backend, solver_options=options)
    assert info.value.backend == backend and isinstance(info.value, RuntimeError)


# ---------------------------------------------------------------------------------------
# Properties
# ---------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    nc=st.integers(1, 3),
    p=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
    t=st.floats(0.05, 20.0),
)
def test_v_is_positively_homogeneous_and_matches_dual_lp(nc, p, seed, t):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(nc, p))
    b = A @ rng.uniform(-2, 2, size=p) if nc <= p else rng.normal(size=nc)
    r = solve_emptiness(A, b)
    if math.isinf(r.v):
        assert r.empty and r.certificate.verify_constraints(A, b)
        return
    assert r.v == pytest.approx(_dual_form_lp(A, b), rel=1e-7, abs=1e-9)
    assert solve_emptiness(A, t * b).v == pytest.approx(t * r.v, rel=1e-7, abs=1e-9)
    if r.empty:
        assert r.certificate.verify_constraints(A, b)
    elif r.v < 1.0 - 1e-7:
        assert r.certificate.verify_constraints(A, b)


# ---------------------------------------------------------------------------------------
# nearest_point
# ---------------------------------------------------------------------------------------


def _project_polygon(V: Arr, E: Arr, x: Arr) -> Arr:
    """Return the projection of x onto a convex polygon (vertices V, qhull equations E)."""
    if np.all(E[:, :2] @ x + E[:, 2] <= 0):
        return x
    best, dist = x, np.inf
    for a, b in zip(V, np.roll(V, -1, axis=0), strict=True):  # loop over a handful of polygon edges
        t = np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        y = a + t * (b - a)
        if np.linalg.norm(x - y) < dist:
            best, dist = y, np.linalg.norm(x - y)
    return best


def test_nearest_point_zonotope_matches_polygon_projection():
    rng = np.random.default_rng(71)
    for _ in range(40):
        p = int(rng.integers(2, 6))
        c, G = rng.normal(size=2), rng.normal(size=(2, p))
        hull = ConvexHull(_corners(c[None], G[None])[0])
        V = hull.points[hull.vertices]  # counter-clockwise for 2-D
        x = rng.normal(size=2) * 3
        y = nearest_point(c, G, np.zeros((0, p)), np.zeros(0), x)
        np.testing.assert_allclose(y, _project_polygon(V, hull.equations, x), atol=1e-6)


def test_nearest_point_conzonotope_satisfies_optimality():
    rng = np.random.default_rng(72)
    done = 0
    for _ in range(60):
        C = _intersection(
            rng.normal(size=3) * 0.5,
            rng.normal(size=(3, 4)),
            rng.normal(size=3) * 0.5,
            rng.normal(size=(3, 4)),
        )
        if solve_emptiness(C.A, C.b).empty:
            with pytest.raises(ValueError, match="empty"):
                nearest_point(C.center, C.generators, C.A, C.b, np.zeros(3))
            continue
        x = rng.normal(size=3) * 3
        y = nearest_point(C.center, C.generators, C.A, C.b, x)
        # y in C: c + G z = y, A z = b, |z| <= 1 feasible (box-bounded LP).
        M = np.vstack([C.generators, C.A])
        assert _box_feasible(M, np.r_[y - C.center, C.b]) or _box_feasible(
            M, np.r_[y - C.center, C.b] * (1 - 1e-7)
        )
        # Optimality: the support of C in direction d = x - y is attained at y.
        d = x - y
        res = linprog(-(d @ C.generators), A_eq=C.A, b_eq=C.b, bounds=(-1.0, 1.0))
        h = float(d @ C.center - res.fun)
        assert h <= d @ y + 1e-6 * max(1.0, np.linalg.norm(d))
        done += 1
    assert done >= 15


def test_nearest_point_validation():
    G = np.eye(2)
    with pytest.raises(ValueError, match="center"):
        nearest_point(np.zeros(3), G, np.zeros((0, 2)), np.zeros(0), np.zeros(2))
    with pytest.raises(ValueError, match=r"\bx\b"):
        nearest_point(np.zeros(2), G, np.zeros((0, 2)), np.zeros(0), np.zeros(3))
    with pytest.raises(ValueError, match=r"\bA\b"):
        nearest_point(np.zeros(2), G, np.zeros((1, 3)), np.zeros(1), np.zeros(2))
    with pytest.raises(ValueError, match=r"\bb\b"):
        nearest_point(np.zeros(2), G, np.zeros((1, 2)), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="x"):
        nearest_point(np.zeros(2), G, np.zeros((0, 2)), np.zeros(0), [np.nan, 0.0])
    # Empty: a point set {c} with a violated constraint 0 = 1.
    with pytest.raises(ValueError, match="empty"):
        nearest_point(np.zeros(2), np.zeros((2, 0)), np.zeros((1, 0)), np.ones(1), np.zeros(2))
    np.testing.assert_array_equal(
        nearest_point([1.0, 2.0], np.zeros((2, 0)), np.zeros((0, 0)), np.zeros(0), [5.0, 5.0]),
        [1.0, 2.0],
    )


# ---------------------------------------------------------------------------------------
# Soundness against a misbehaving solver (stub models replace the backend's private model)
# ---------------------------------------------------------------------------------------


class _LyingModel:
    """Backend stub returning fixed verdicts, to exercise the post-processing alone."""

    def __init__(self, answers):
        self.answers = list(answers)
        self.calls = []

    def solve(self, b):
        self.calls.append(np.array(b))
        return self.answers.pop(0)


def test_a_solver_claiming_v_above_one_cannot_make_a_set_empty():
    from zonoreach.sets.emptiness import _Raw

    C = _some_instances(False, 1, seed=8)[0]
    lp = EmptinessLP(C.A)
    honest = lp.solve(C.b)
    assert not honest.empty
    rng = np.random.default_rng(81)
    lies = [
        _Raw(True, 2.0, np.asarray(honest.z) * 3.0, rng.normal(size=2), "Optimal")
        for _ in range(20)
    ]
    lp._model = _LyingModel(lies)  # the solver now reports v* = 2 with arbitrary duals
    for _ in range(20):
        r = lp.solve(C.b)
        # No dual can certify emptiness of a non-empty set, so the lie is caught.
        assert not r.empty and r.v == 2.0


def test_infeasible_claim_on_consistent_system_falls_back_to_projection():
    from zonoreach.sets.emptiness import _Raw

    C = _some_instances(False, 1, seed=9)[0]
    lp = EmptinessLP(C.A)
    honest = lp.solve(C.b)
    stub = _LyingModel(
        [
            _Raw(False, math.inf, None, None, "Infeasible"),
            _Raw(True, honest.v, np.asarray(honest.z), np.asarray(honest.lam), "Optimal"),
        ]
    )
    lp._model = stub
    r = lp.solve(C.b)
    # Least squares shows A z = b is consistent: no Farkas claim; re-solved at A z_ls.
    assert not r.empty and r.v == honest.v and r.certificate.verify(C)
    assert len(stub.calls) == 2
    np.testing.assert_allclose(stub.calls[1], stub.calls[0], atol=1e-12)  # A z_ls = b
    lp._model = _LyingModel([_Raw(False, math.inf, None, None, "Infeasible")] * 2)
    with pytest.raises(SolverError, match="highs"):
        lp.solve(C.b)


@settings(max_examples=80, deadline=None)
@given(
    nc=st.integers(1, 3),
    p=st.integers(1, 5),
    seed=st.integers(0, 2**32 - 1),
    log_e=st.floats(-14.0, -9.5),
)
def test_no_emptiness_certificate_coexists_with_a_witness(nc, p, seed, log_e):
    # A z0 = b + e with ||z0||_inf <= 1 and e below the (row-relative) witness tolerance:
    # z0 verifies, so no dual or Farkas vector may verify as well (whatever its origin).
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(nc, p)) * 10.0 ** rng.uniform(-3, 3)
    z0 = rng.uniform(-1, 1, size=p)
    z0[rng.integers(p)] = 1.0  # on the boundary: the hardest case
    e = rng.uniform(-1, 1, size=nc) * 10.0**log_e * np.abs(A).sum(axis=1)
    b = A @ z0 + e
    assert EmptinessCertificate("witness", None, z0).verify_constraints(A, b)
    lams = [rng.normal(size=nc) for _ in range(20)]
    lams += [np.linalg.lstsq(A.T, rng.normal(size=p), rcond=None)[0]]
    lams += [solve_emptiness(A, b * 1.01).lam, solve_emptiness(A, b).lam]
    for lam in lams:
        for kind in ("dual", "farkas"):
            assert not EmptinessCertificate(kind, lam, None).verify_constraints(A, b)
    assert not solve_emptiness(A, b).empty


def test_consistent_to_tolerance_is_not_farkas_empty():
    # Tolerances are relative to each row: the verdict is the same at every scale g.
    for g in (1e-38, 1e-20, 1e-12, 1.0, 1e20):
        A = np.full((3, 1), g)
        b = np.array([0.5, 0.5 * (1 + 1e-11), 0.5]) * g  # inconsistent by 1e-11 relative
        for backend in BACKENDS:
            r = solve_emptiness(A, b, backend=backend)
            assert not r.empty and r.v <= 1.0 and r.certificate.verify_constraints(A, b)
        b = np.array([0.5 * g, 0.0, 0.0])  # inconsistent by half its size
        r = solve_emptiness(A, b)
        assert r.empty and r.certificate.kind == "farkas"
        assert r.certificate.verify_constraints(A, b)


# (A, b, truth, decided): "truth" is emptiness with the row-relative witness tolerance
# eps_i = tol (||A_i||_1 + |b_i|), derived by hand; "decided" says whether the float64
# pipeline can prove it. Undecided cases (an overflowing dual, or a decisive row hidden
# from the solvers as negligible next to the others) must come back "not empty", the safe
# answer, never a wrong "empty".
_EXTREME_CASES = [
    ([[2.2e-311]], [1.0], True, True),  # subnormal generator: z = 4.5e310 needed
    ([[2.2e-311]], [3e-311], True, False),  # v* = 1.36; the dual 1/2.2e-311 overflows
    ([[1.0, 1e-300], [1e-300, 1e-300]], [0.5, 1.0], True, True),
    ([[1.0, 2.0]], [1e300], True, True),
    ([[1e300, 1e300]], [1e308], True, True),
    # Row 2 forces z1 = 0, then row 1 needs z2 = 3e11; row 2 is hidden (1e-231 of row 1).
    ([[-0.296, 1e-12], [-6.9e-231, 0.0]], [0.29596055880247096, 0.0], True, False),
    ([[5.85e-231] * 2] * 3, [0.0, 8.5e-231, 8.5e-231], True, True),  # rank 1, inconsistent
    ([[-1.3], [8.9e-174]], [0.1055, 0.0], True, False),  # z = -0.08 and z = 0; row 2 hidden
    ([[1.0, 0.5], [1e-14, 0.0]], [0.3, 1e-3], True, True),  # negligible row, decisive rhs
    ([[1.0], [2.2e-311]], [0.5, 1e-300], True, True),  # row 2 needs z = 4.5e10
    ([[1.0, 0.5], [1e-14, 0.0]], [0.3, 1e-15], False, True),  # z = (0.1, 0.4)
    ([[2.2e-311]], [1.1e-311], False, True),  # z = 0.5, subnormal
]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("A", "b", "truth", "decided"), _EXTREME_CASES)
def test_extreme_magnitudes(backend, A, b, truth, decided):
    # Verdicts derived by hand per case (comments above); the solvers see these rows only
    # after exact power-of-two row scaling, snapping and the row-certificate pre-check.
    A, b = np.array(A), np.array(b)
    r = solve_emptiness(A, b, backend=backend)
    assert r.empty == (truth and decided)
    if r.empty or not truth:
        assert r.certificate.verify_constraints(A, b)
    if not truth:
        z = np.asarray(r.certificate.z)
        assert np.abs(z).max() <= 1.0 + 1e-9
        eps = 1e-9 * (np.abs(A).sum(axis=1) + np.abs(b))
        assert np.all(np.abs(A @ z - b) <= eps)

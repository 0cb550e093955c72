"""Constrained zonotopes ``<c, G, A, b> = {c + G xi : ||xi||_inf <= 1, A xi = b}``.

Scott, Raimondo, Marseglia and Braatz, "Constrained zonotopes: A new tool for set-based
estimation and fault detection", Automatica 69 (2016).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from zonoreach._validation import (
    FloatArray,
    as_matrix,
    as_points,
    as_positive_int,
    as_rng,
    as_tolerance,
    as_vector,
    readonly,
)
from zonoreach.sets.interval import Interval
from zonoreach.sets.reduction import reduce_generators
from zonoreach.sets.zonotope import (
    Zonotope,
    _AffineSet,
    _as_center,
    _dims,
    _same_dim,
    as_float_array_2d,
)

if TYPE_CHECKING:
    from zonoreach.sets.emptiness import EmptinessResult

__all__ = ["ConZonotope"]


class ConZonotope(_AffineSet):
    """Constrained zonotope ``{c + G xi : xi in [-1, 1]^p, A xi = b}``.

    Parameters
    ----------
    center : array_like, shape (n,)
    generators : array_like, shape (n, p)
    A : array_like, shape (nc, p)
        Constraint matrix; ``nc = 0`` (shape ``(0, p)``) gives a plain zonotope.
    b : array_like, shape (nc,)

    Raises
    ------
    ValueError
        On wrong or mismatched shapes or non-finite entries (naming the argument).

    Examples
    --------
    >>> # the unit box cut by the line x + y = 0
    >>> C = ConZonotope([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]], [0.0])
    >>> C
    ConZonotope(dim=2, generators=2, constraints=1)
    >>> C.is_empty()
    False
    >>> round(C.support([1.0, 0.0]), 9)
    1.0
    """

    __slots__ = ("_A", "_b")

    def __init__(self, center: Any, generators: Any, A: Any, b: Any) -> None:
        c = _as_center(center)
        G = as_float_array_2d(generators, c.shape[0])
        p = G.shape[1]
        b_a = as_vector(b, "b")
        if isinstance(A, (list, tuple)) and len(A) == 0:
            A_a = np.zeros((0, p))
        else:
            A_a = as_matrix(A, "A")
            if A_a.shape[0] == 0:
                A_a = A_a.reshape(0, p)
        if A_a.shape[1] != p:
            raise ValueError(f"A must have {p} columns (one per generator), got shape {A_a.shape}")
        if A_a.shape[0] != b_a.shape[0]:
            raise ValueError(f"b must have {A_a.shape[0]} entries (rows of A), got {b_a.shape[0]}")
        self._c = readonly(c)
        self._G = readonly(G)
        self._A = readonly(A_a)
        self._b = readonly(b_a)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_polygon(cls, vertices: Any) -> ConZonotope:
        """Return the convex hull of 2-D (or n-D) points as a ConZonotope.

        With the points ``v_i = m + w_i`` around their mean ``m``, the hull is
        ``{m + sum_i lambda_i w_i : lambda >= 0, sum lambda = 1}``; substituting
        ``lambda_i = (1 + xi_i) / 2`` gives ``<m + W 1 / 2, W / 2, 1^T, 2 - k>``.

        Parameters
        ----------
        vertices : array_like, shape (k, n)
            Points whose convex hull is wanted (need not be in any order).

        Returns
        -------
        ConZonotope
            Dimension n, ``k`` generators and one equality constraint.

        Raises
        ------
        ValueError
            If ``vertices`` is empty, not a matrix, or has non-finite entries.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> T
        ConZonotope(dim=2, generators=3, constraints=1)
        >>> round(T.area(), 6), bool(T.contains([0.2, 0.2])), bool(T.contains([0.6, 0.6]))
        (0.5, True, False)
        """
        V = as_matrix(vertices, "vertices")
        if V.shape[0] < 1:
            raise ValueError("vertices must contain at least one point")
        m = V.mean(axis=0)
        W = (V - m).T
        k = V.shape[0]
        return cls(m + W.sum(axis=1) / 2.0, W / 2.0, np.ones((1, k)), [2.0 - k])

    # ------------------------------------------------------------------ properties
    @property
    def A(self) -> FloatArray:
        """Constraint matrix, shape (nc, p)."""
        return self._A

    @property
    def b(self) -> FloatArray:
        """Constraint right-hand side, shape (nc,)."""
        return self._b

    @property
    def n_constraints(self) -> int:
        """Number of equality constraints nc."""
        return int(self._A.shape[0])

    # ------------------------------------------------------------------ algebra
    def __add__(self, other: Any) -> ConZonotope:
        """Minkowski sum with a (constrained) zonotope, or translation by a vector."""
        if isinstance(other, Zonotope):
            other = other.to_conzonotope()
        if isinstance(other, Interval):
            other = other.to_zonotope().to_conzonotope()
        if isinstance(other, ConZonotope):
            _same_dim(self, other)
            A = _blkdiag(self._A, other._A)
            return ConZonotope(
                self._c + other._c,
                np.concatenate([self._G, other._G], axis=1),
                A,
                np.concatenate([self._b, other._b]),
            )
        v = as_vector(other, "other", self.dim)
        return ConZonotope(self._c + v, self._G, self._A, self._b)

    __radd__ = __add__

    def __sub__(self, other: Any) -> ConZonotope:
        """Translate by ``-other`` (vector), or Minkowski sum with ``-other`` (set)."""
        if isinstance(other, (Zonotope, ConZonotope, Interval)):
            return self + (-other)  # type: ignore[operator]
        return self + (-as_vector(other, "other", self.dim))

    def __neg__(self) -> ConZonotope:
        """Return ``-C = <-c, -G, A, b>``."""
        return ConZonotope(-self._c, -self._G, self._A, self._b)

    def __rmatmul__(self, M: Any) -> ConZonotope:
        """Return the linear map ``M C = <M c, M G, A, b>`` for M of shape (k, n)."""
        Mm = as_matrix(M, "M", cols=self.dim)
        return ConZonotope(Mm @ self._c, Mm @ self._G, self._A, self._b)

    def linear_map(self, M: Any) -> ConZonotope:
        """Return ``M C = <M c, M G, A, b>`` (same as ``M @ C``).

        Parameters and errors as in `Zonotope.linear_map`; the result has dimension k and
        the constraints of C.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> round(T.linear_map([[2.0, 0.0], [0.0, 1.0]]).support([1.0, 0.0]), 6)
        2.0
        """
        return self.__rmatmul__(M)

    def cartesian(self, other: Any) -> ConZonotope:
        """Return the cartesian product ``C x W`` (block-diagonal generators and constraints).

        Parameters and errors as in `Zonotope.cartesian`; the result, of dimension n + m,
        stacks the generators and the constraints block-diagonally.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[1.0, 1.0], [2.0, 1.0], [1.0, 2.0]])
        >>> P = T.cartesian(Zonotope.box([0.0], [1.0]))
        >>> P
        ConZonotope(dim=3, generators=4, constraints=1)
        >>> P.interval()
        Interval(dim=3, lo=[1.0, 1.0, -1.0], hi=[2.0, 2.0, 1.0])
        """
        if isinstance(other, Zonotope):
            other = other.to_conzonotope()
        if not isinstance(other, ConZonotope):
            raise TypeError(f"other must be a Zonotope or ConZonotope, got {type(other).__name__}")
        return ConZonotope(
            np.concatenate([self._c, other._c]),
            _blkdiag(self._G, other._G),
            _blkdiag(self._A, other._A),
            np.concatenate([self._b, other._b]),
        )

    def __and__(self, other: Any) -> ConZonotope:
        """Return ``C1 ∩ C2`` (Scott et al. 2016, Prop. 1).

        ``<c1, [G1 0], [[A1 0], [0 A2], [G1 -G2]], [b1; b2; c2 - c1]>``: the last block
        forces the two parametrised points to coincide.
        """
        if isinstance(other, Zonotope):
            other = other.to_conzonotope()
        if not isinstance(other, ConZonotope):
            raise TypeError(f"other must be a Zonotope or ConZonotope, got {type(other).__name__}")
        _same_dim(self, other)
        p1, p2 = self.n_generators, other.n_generators
        A = np.concatenate(
            [_blkdiag(self._A, other._A), np.concatenate([self._G, -other._G], axis=1)], axis=0
        )
        b = np.concatenate([self._b, other._b, other._c - self._c])
        G = np.concatenate([self._G, np.zeros((self.dim, p2))], axis=1)
        assert G.shape[1] == p1 + p2
        return ConZonotope(self._c, G, A, b)

    def intersect_halfspace(self, h: Any, f: float) -> ConZonotope:
        """Return ``C ∩ {x : h . x <= f}``.

        The inequality becomes an equality with one new factor ``sigma in [-1, 1]``:
        ``h^T G xi + (s/2) sigma = f - h^T c - s/2`` with ``s = f - h^T c + ||G^T h||_1``,
        the largest slack over the zonotope hull (Raghuraman and Koeln 2022). If the
        half-space contains the whole hull, ``C`` is returned unchanged; if it misses the
        hull, the result carries an inconsistent constraint (an empty set). ``h`` and ``f``
        as in `Zonotope.intersect_halfspace`; the result is the exact intersection, with at
        most one more generator and constraint.

        Raises
        ------
        ValueError
            If ``h`` has the wrong shape or ``h``/``f`` are not finite.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> round(T.intersect_halfspace([1.0, 0.0], 0.5).area(), 6)
        0.375
        >>> T.intersect_halfspace([1.0, 1.0], -1.0).is_empty()
        True
        """
        hv = as_vector(h, "h", self.dim)
        fv = float(as_vector(f, "f", 1)[0])
        hG = hv @ self._G
        lo = float(hv @ self._c - np.abs(hG).sum())
        hi = float(hv @ self._c + np.abs(hG).sum())
        if hi <= fv:
            return self
        p = self.n_generators
        if lo > fv:
            # No point of the hull satisfies h.x <= f: encode 0 = 1, which is empty.
            A = np.concatenate([self._A, np.zeros((1, p))], axis=0)
            return ConZonotope(self._c, self._G, A, np.concatenate([self._b, [1.0]]))
        s = fv - lo
        A = np.zeros((self.n_constraints + 1, p + 1))
        A[:-1, :p] = self._A
        A[-1, :p] = hG
        A[-1, p] = s / 2.0
        b = np.concatenate([self._b, [fv - float(hv @ self._c) - s / 2.0]])
        G = np.concatenate([self._G, np.zeros((self.dim, 1))], axis=1)
        return ConZonotope(self._c, G, A, b)

    # ------------------------------------------------------------------ emptiness
    def emptiness(self, backend: str | None = None) -> EmptinessResult:
        """Return the emptiness LP result ``v* = min {v : A xi = b, |xi| <= v}``.

        The set is non-empty iff ``v* <= 1``. The result carries the dual ``lam = dv*/db``
        and a certificate: a witness factor vector when non-empty, a dual (or Farkas)
        vector that `EmptinessCertificate.verify` re-checks without a solver when empty.

        Parameters
        ----------
        backend : str, optional
            LP backend, one of `zonoreach.sets.BACKENDS`; ``None`` uses
            `zonoreach.sets.DEFAULT_BACKEND`.

        Returns
        -------
        EmptinessResult
            ``v`` (``inf`` if infeasible), ``empty``, the witness ``z`` of shape (p,) or
            ``None``, the dual ``lam`` of shape (nc,) and the certificate.

        Raises
        ------
        ValueError
            If ``backend`` is unknown.
        SolverError
            If the LP solver fails.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> r = T.emptiness()
        >>> bool(r.empty), round(r.v, 6), r.certificate.kind
        (False, 0.333333, 'witness')
        >>> E = T.intersect_halfspace([1.0, 1.0], -1.0)
        >>> r = E.emptiness()
        >>> bool(r.empty), r.certificate.verify(E)
        (True, True)
        """
        from zonoreach.sets.emptiness import solve_emptiness

        return solve_emptiness(self._A, self._b, backend=backend)

    def is_empty(self, backend: str | None = None) -> bool:
        """Return True only when emptiness is proven by a verified certificate.

        Parameters
        ----------
        backend : str, optional
            LP backend (see `emptiness`); unused when there are no constraints.

        Returns
        -------
        bool
            ``True`` if C is proven empty, ``False`` otherwise.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> T.is_empty(), T.intersect_halfspace([1.0, 1.0], -0.1).is_empty()
        (False, True)
        """
        if self.n_constraints == 0:
            return False
        return bool(self.emptiness(backend).empty)

    # ------------------------------------------------------------------ queries
    def _lp_max(self, d: FloatArray) -> tuple[float, FloatArray | None]:
        """Return ``max d . G xi`` over the factor set and the maximiser (None if empty)."""
        p = self.n_generators
        if p == 0:
            feasible = self.n_constraints == 0 or bool(np.all(np.abs(self._b) <= 1e-12))
            return (0.0, np.zeros(0)) if feasible else (-np.inf, None)
        w = self._G.T @ d
        if self.n_constraints == 0:  # a plain zonotope: the exact closed form
            xi = np.sign(w)
            return float(np.abs(w).sum()), xi
        # Tight tolerances: HiGHS's defaults (1e-7) under-estimate the support by up to
        # p * 1e-7, and an under-estimated support is an unsafe answer.
        res = linprog(
            -w,
            A_eq=self._A,
            b_eq=self._b,
            bounds=[(-1.0, 1.0)] * p,
            method="highs",
            options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
        )
        if res.status == 2:
            return -np.inf, None
        if res.status != 0:
            raise RuntimeError(
                f"support LP failed (scipy/HiGHS status {res.status}: {res.message})"
            )
        return float(-res.fun), np.asarray(res.x)

    def support(self, d: Any) -> Any:
        """Return the support function ``max {d . x : x in C}`` (one LP per direction).

        Parameters, return value and errors as in `Zonotope.support`, plus: the support of
        an empty set is ``-inf``, and a RuntimeError means that the LP solver failed.

        Examples
        --------
        >>> C = ConZonotope([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]], [0.0])
        >>> C.support([[1.0, 0.0], [1.0, -1.0]])
        array([1., 2.])
        """
        D, single = as_points(d, "d", self.dim)
        # One LP per direction: the problems share nothing but the feasible set.
        h = np.array([self._lp_max(row)[0] + row @ self._c for row in D])
        return float(h[0]) if single else h

    def support_point(self, d: Any) -> FloatArray:
        """Return a point of C attaining the support in direction ``d`` (shape (n,)).

        Parameters
        ----------
        d : array_like, shape (n,)
            One direction.

        Returns
        -------
        ndarray, shape (n,)
            A maximiser of ``d . x`` over C.

        Raises
        ------
        ValueError
            If C is empty or ``d`` has the wrong shape.

        Examples
        --------
        >>> C = ConZonotope([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]], [0.0])
        >>> C.support_point([1.0, -1.0])
        array([ 1., -1.])
        """
        dv = as_vector(d, "d", self.dim)
        _, xi = self._lp_max(dv)
        if xi is None:
            raise ValueError("support_point of an empty set")
        return np.asarray(self._c + self._G @ xi)

    def interval(self) -> Interval:
        """Return the box hull (2 n LPs); raises ValueError for an empty set.

        Returns
        -------
        Interval
            The smallest axis-aligned box containing C, dimension n.

        Raises
        ------
        ValueError
            If C is empty.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[1.0, 1.0], [2.0, 1.0], [1.0, 2.0]])
        >>> T.interval()
        Interval(dim=2, lo=[1.0, 1.0], hi=[2.0, 2.0])
        """
        E = np.eye(self.dim)
        hi = self.support(E)
        lo = -self.support(-E)
        if not np.all(np.isfinite(hi)):
            raise ValueError("the box hull of an empty set is undefined")
        return Interval(np.minimum(lo, hi), np.maximum(lo, hi))

    def project(self, dims: Sequence[int]) -> ConZonotope:
        """Return the projection onto the coordinates ``dims``.

        Parameters and errors as in `Zonotope.project`; the result selects the generators'
        rows and keeps the constraints.

        Examples
        --------
        >>> C = ConZonotope([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]], [0.0])
        >>> C.project([1]).interval()
        Interval(dim=1, lo=[-1.0], hi=[1.0])
        """
        idx = _dims(dims, self.dim)
        return ConZonotope(self._c[idx], self._G[idx], self._A, self._b)

    def drop_constraints(self) -> Zonotope:
        """Return the zonotope ``<c, G>`` that encloses C (its constraints dropped).

        Returns
        -------
        Zonotope
            Same centre and generators; a superset of C.

        Examples
        --------
        >>> C = ConZonotope([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]], [0.0])
        >>> Z = C.drop_constraints()
        >>> Z.area(), round(C.area(), 6)
        (4.0, 0.0)
        """
        return Zonotope(self._c, self._G)

    def reduce_constraints(
        self, n_constraints: int | None = None, *, bounds: str = "propagation"
    ) -> ConZonotope:
        """Return an enclosing ConZonotope with at most ``n_constraints`` constraints.

        The ``set`` of `zonoreach.sets.constraint_reduction.reduce_constraints` (Scott et
        al. 2016, §4.2), which also reports the cost of each elimination; ``None`` removes
        only constraints whose elimination is exact.
        """
        from zonoreach.sets.constraint_reduction import reduce_constraints

        return reduce_constraints(self, n_constraints, bounds=bounds).set

    def reduce(self, method: str = "girard", order: float = 1.0) -> ConZonotope:
        """Return an enclosing ConZonotope with at most ``order * (n + nc)`` generators.

        Scott et al. 2016, §4.2: reduce the lifted zonotope ``<[c; -b], [G; A]>`` (whose
        points with zero lower block are exactly C) and split the rows again. Parameters
        and errors as in `Zonotope.reduce`, with the order relative to ``n + nc``; the
        result encloses C and has its centre and number of constraints.

        Examples
        --------
        >>> t = np.linspace(0.0, 2.0 * np.pi, 7)[:-1]
        >>> H = ConZonotope.from_polygon(np.c_[np.cos(t), np.sin(t)])
        >>> R = H.reduce("girard", 1.0)
        >>> H.n_generators, R.n_generators, bool(R.contains(H.vertices()).all())
        (6, 3, True)
        """
        nc = self.n_constraints
        if nc == 0:
            return ConZonotope(self._c, reduce_generators(self._G, method, order), self._A, self._b)
        lifted = np.concatenate([self._G, self._A], axis=0)
        Gl = reduce_generators(lifted, method, order)
        return ConZonotope(self._c, Gl[: self.dim], Gl[self.dim :], self._b)

    def contains(self, points: Any, tol: float = 1e-9) -> NDArray[np.bool_] | np.bool_:
        """Return whether each point lies in C (one LP per point).

        ``x`` is in C iff ``min {||xi||_inf : G xi = x - c, A xi = b} <= 1``; points with
        ``v* <= 1 + tol`` are accepted.

        ``points``, the return value and the errors as in `Zonotope.contains`; here ``tol``
        is a relative slack on the factor bound (finite, ``>= 0``); see
        `EmptinessCertificate.verify_constraints` for the row-relative residuals.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> T.contains([[0.2, 0.2], [0.6, 0.6], [1.0, 0.0]])
        array([ True, False,  True])
        """
        tol = as_tolerance(tol, "tol")
        P, single = as_points(points, "points", self.dim)
        if self.n_generators == 0:
            # No factors: A xi = b reads 0 = b; the point must be the centre (to rounding).
            ok = not np.any(self._b)
            size = float(np.abs(self._c).max(initial=0.0))
            inside = np.all(np.abs(P - self._c) <= tol * size, axis=1) & ok
            return inside[0] if single else inside
        from zonoreach.sets.emptiness import EmptinessLP

        lp = EmptinessLP(np.concatenate([self._G, self._A], axis=0), tol=max(tol, 1e-15))
        # One LP per point; the model is built once and only its right-hand side changes.
        # A point is outside only when a certificate proves it (within the tolerance).
        inside = np.array(
            [not lp.solve(np.concatenate([x - self._c, self._b])).empty for x in P], dtype=bool
        )
        return inside[0] if single else inside

    def sample(self, k: int, rng: Any = None, *, burn_in: int = 50) -> FloatArray:
        """Return ``k`` points of C (hit-and-run in the factor polytope), shape (k, n).

        The factor set ``{xi in [-1, 1]^p : A xi = b}`` is sampled by ``k`` independent
        hit-and-run chains started at the emptiness LP's most interior point (minimal
        ``||xi||_inf``); directions lie in the null space of A. Points are approximately
        uniform in the factor polytope, not in C.

        ``k`` and ``rng`` as in `Zonotope.sample`, and ``burn_in`` hit-and-run steps per
        chain. An empty C is a ValueError.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        >>> P = T.sample(20, rng=0)
        >>> P.shape, bool(T.contains(P).all())
        ((20, 2), True)
        """
        k = as_positive_int(k, "k", minimum=0)
        burn_in = as_positive_int(burn_in, "burn_in", minimum=0)
        gen = as_rng(rng)
        p = self.n_generators
        if self.n_constraints == 0:
            return Zonotope(self._c, self._G).sample(k, gen)
        res = self.emptiness()
        if res.empty or res.z is None:
            raise ValueError("cannot sample an empty constrained zonotope")
        _, s, Vt = np.linalg.svd(self._A)
        rank = int(np.sum(s > 1e-10 * max(1.0, float(s.max()) if s.size else 1.0)))
        N = Vt[rank:].T  # (p, p - rank) null-space basis of A
        xi = np.tile(np.clip(res.z, -1.0, 1.0), (k, 1))
        if N.shape[1] > 0:
            for _ in range(burn_in):
                d = gen.standard_normal((k, N.shape[1])) @ N.T  # (k, p)
                with np.errstate(divide="ignore", invalid="ignore"):
                    t1 = (-1.0 - xi) / d
                    t2 = (1.0 - xi) / d
                lo = np.where(d != 0, np.minimum(t1, t2), -np.inf).max(axis=1)
                hi = np.where(d != 0, np.maximum(t1, t2), np.inf).min(axis=1)
                hi = np.maximum(hi, lo)
                t = lo + (hi - lo) * gen.uniform(size=k)
                xi = np.clip(xi + t[:, None] * d, -1.0, 1.0)
        assert xi.shape == (k, p)
        return np.asarray(self._c + xi @ self._G.T)

    def vertices(self, tol: float = 1e-9) -> FloatArray:
        """Return the vertices of a 2-D ConZonotope, counter-clockwise, shape (q, 2).

        Found by support LPs: start from the extreme points in four directions, then for
        every edge between consecutive known vertices ask for the support point in the
        edge's outward normal; a point beyond the edge (by more than ``tol``) is a new
        vertex, otherwise the edge is a facet. Exact up to the LP tolerance; about
        ``2 q`` LPs for ``q`` vertices.

        Parameters
        ----------
        tol : float
            Absolute distance (scaled up with the set's size) below which a support point
            is taken to lie on a known edge.

        Returns
        -------
        ndarray, shape (q, 2)
            Vertices, counter-clockwise.

        Raises
        ------
        ValueError
            If C is empty or not 2-D.

        Examples
        --------
        >>> T = ConZonotope.from_polygon([[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]])
        >>> np.round(T.vertices(), 6) + 0.0
        array([[0., 0.],
               [1., 0.],
               [0., 1.]])
        """
        tol = as_tolerance(tol, "tol")
        self._require_2d("vertices")
        if self.n_constraints == 0:
            return Zonotope(self._c, self._G).vertices()
        # The tolerance scales with the set so that tiny generators cannot make the
        # search chase LP round-off.
        scale = float(np.abs(self._G).sum()) + float(np.abs(self._c).max(initial=0.0))
        tol = max(tol, 1e-9 * scale)
        dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
        pts = []
        for d in dirs:
            val, xi = self._lp_max(d)
            if xi is None:
                raise ValueError("vertices of an empty set are undefined")
            pts.append(self._c + self._G @ xi)
        verts = _unique_ccw(np.array(pts), tol)
        if verts.shape[0] < 2:
            return verts
        i = 0
        # Each pass either certifies edge i as a facet or inserts one new vertex.
        while i < verts.shape[0] and verts.shape[0] < 10_000:
            a, b = verts[i], verts[(i + 1) % verts.shape[0]]
            e = b - a
            n = np.array([e[1], -e[0]])
            norm = float(np.linalg.norm(n))
            if norm <= tol:
                i += 1
                continue
            n /= norm
            val, xi = self._lp_max(n)
            assert xi is not None
            x = self._c + self._G @ xi
            if float(n @ x) > float(n @ a) + tol:
                verts = np.insert(verts, i + 1, x, axis=0)
            else:
                i += 1
        return verts

    def area(self) -> float:
        """Return the area of a 2-D ConZonotope (shoelace formula on its vertices).

        Errors as in `vertices` (C empty or not 2-D).

        Returns
        -------
        float
            Area in squared units; 0 for a segment or a point.

        Examples
        --------
        >>> C = Zonotope.box([0.0, 0.0], [1.0, 1.0]).intersect_halfspace([1.0, 1.0], 0.0)
        >>> round(C.area(), 6)
        2.0
        """
        v = self.vertices()
        if v.shape[0] < 3:
            return 0.0
        x, y = v[:, 0], v[:, 1]
        return float(0.5 * abs(x @ np.roll(y, -1) - y @ np.roll(x, -1)))

    # ------------------------------------------------------------------ dunder
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ConZonotope):
            return NotImplemented
        return all(
            np.array_equal(x, y)
            for x, y in (
                (self._c, other._c),
                (self._G, other._G),
                (self._A, other._A),
                (self._b, other._b),
            )
        )

    def __hash__(self) -> int:
        return hash((self._c.tobytes(), self._G.tobytes(), self._A.tobytes(), self._b.tobytes()))

    def __repr__(self) -> str:
        return (
            f"ConZonotope(dim={self.dim}, generators={self.n_generators}, "
            f"constraints={self.n_constraints})"
        )


def _blkdiag(X: FloatArray, Y: FloatArray) -> FloatArray:
    out = np.zeros((X.shape[0] + Y.shape[0], X.shape[1] + Y.shape[1]))
    out[: X.shape[0], : X.shape[1]] = X
    out[X.shape[0] :, X.shape[1] :] = Y
    return out


def _unique_ccw(P: FloatArray, tol: float) -> FloatArray:
    """Return distinct points of ``P`` sorted counter-clockwise around their mean."""
    keep: list[FloatArray] = []
    for p in P:
        if all(np.linalg.norm(p - q) > tol for q in keep):
            keep.append(p)
    Q = np.array(keep)
    if Q.shape[0] <= 2:
        return Q
    m = Q.mean(axis=0)
    ang = np.arctan2(Q[:, 1] - m[1], Q[:, 0] - m[0])
    return np.asarray(Q[np.argsort(ang)])

"""Data-driven reachability of linear systems from noisy data (Alanwar et al. 2021, Alg. 1).

For an unknown system ``x_+ = A x + B u + w`` with ``w in W = <c_w, G_w>`` and data
``X_+ = A X_- + B U_- + W_-`` (``W_-`` the unknown noise sequence, every column in W), the
matrix zonotope

    M_w = { c_w 1^T + sum_{a, t} beta_{a,t} g_a e_t^T : beta in [-1, 1]^(q T) }

contains every admissible noise sequence (generator ``(a, t)`` puts column ``g_a`` of G_w at
time column t). When ``H = [X_-; U_-]`` has full row rank, ``H H^+ = I`` and

    [A B] = (X_+ - W_-) H^+  in  M_Sigma = (X_+ - M_w) H^+,

the set of all models consistent with the data (Alanwar et al. 2021, Lemma 1). The reach
recursion ``R_{k+1} = M_Sigma (R_k x U_k) + W`` then contains the true reachable sets.

Structure used for speed (and exactly equal to the general matrix-zonotope product): the
generators of ``M_Sigma`` are the rank-one matrices ``-g_a h_t^T`` with ``h_t`` the rows of
``H^+``. For ``Z = <z, G_z>`` the enclosure of `MatZonotope.multiply` adds the generators
``g_a (h_t . z)`` and ``g_a (h_t . g_j)``, all parallel to ``g_a``; parallel generators sum
exactly, so the whole bilinear part is ``G_w rho`` with
``rho = ||H^+ z||_1 + sum_j ||H^+ g_j||_1``, and with the noise W of the step

    R_{k+1} = < C_Sigma z + c_w, [C_Sigma G_z, (1 + rho) G_w] >,   z = [c_k; u_k].

``rho`` depends on the centre ``z``, so the generators depend on the plan.

Experimental
------------
`LinearDataDrivenReach` lives in `zonoreach.experimental`: it is sound only for systems
that are linear (no mismatch term bounds a nonlinear robot), and its coverage cannot say
when that assumption fails. Behind the fail-closed safety filter use
`zonoreach.datadriven.LiftedReach` or `zonoreach.datadriven.LipschitzReach`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from zonoreach._validation import (
    FloatArray,
    as_matrix,
    as_positive_int,
    as_vector,
    readonly,
)
from zonoreach.datadriven.base import CoverageSpec, ReachModelBase, validate_fit
from zonoreach.datadriven.data import Dataset
from zonoreach.datadriven.reach import (
    AffineModel,
    ReachTube,
    affine_center_jacobians,
    as_plan,
)
from zonoreach.sets import Zonotope
from zonoreach.sets.matzonotope import MatZonotope
from zonoreach.sets.reduction import reduce_generators

__all__ = ["LinearDataDrivenReach", "noise_matrix_zonotope"]


def noise_matrix_zonotope(W: Zonotope, T: int) -> MatZonotope:
    """Return ``M_w``, the matrix zonotope of all noise sequences ``[w_1 .. w_T]``, ``w_t in W``.

    Centre ``c_w 1^T``; one generator per pair (generator a of W, time t): the matrix with
    column ``g_a`` at column t and zeros elsewhere, so ``q T`` generators of shape (n, T).
    The set is exactly ``W x ... x W`` (T copies), column by column.

    Parameters
    ----------
    W : Zonotope
        Noise set in R^n with q generators.
    T : int
        Number of time columns (>= 1).

    Returns
    -------
    MatZonotope
        Shape (n, T), ``q T`` generators (ordered a-major: generator ``a T + t``).

    Examples
    --------
    >>> M = noise_matrix_zonotope(Zonotope.box([0.0, 0.0], [0.1, 0.2]), 3)
    >>> M.shape, M.n_generators
    ((2, 3), 6)
    >>> M.interval_matrix().hi
    array([[0.1, 0.1, 0.1],
           [0.2, 0.2, 0.2]])
    """
    if not isinstance(W, Zonotope):
        raise TypeError(f"W must be a Zonotope, got {type(W).__name__}")
    T = as_positive_int(T, "T")
    n, q = W.dim, W.n_generators
    gens = np.zeros((q, T, n, T))
    idx = np.arange(T)
    gens[:, idx, :, idx] = W.generators.T[None, :, :]  # gens[a, t, :, t] = g_a
    return MatZonotope(np.repeat(W.center[:, None], T, axis=1), gens.reshape(q * T, n, T))


@dataclass(frozen=True, eq=False)
class LinearDataDrivenReach(ReachModelBase):
    """Data-driven reach model of a linear system (Alanwar et al. 2021): the set ``M_Sigma``.

    Experimental (`zonoreach.experimental`): sound only if the system is linear, which
    its coverage (tolerance ``inf``) cannot check.

    Build it with `LinearDataDrivenReach.fit`; `reach` computes tubes for any plan, and
    `step` one set-valued step.

    Attributes
    ----------
    center_matrix : ndarray, shape (n, n + m)
        ``C_Sigma = (X_+ - c_w 1^T) H^+``, the least-squares model ``[A_hat B_hat]``.
    H_pinv : ndarray, shape (T, n + m)
        ``H^+`` for ``H = [X_-; U_-]``.
    W : Zonotope
        Process-noise set.
    input_halfwidth : ndarray, shape (m,)
        Half-widths of the input zonotopes ``U_j = <u_j, diag(input_halfwidth)>``.
    order : float
        Reduction order of the tube sets (at most ``order * n`` generators).
    reduction : str
        Reduction method ("girard", "pca" or "combastel").
    regressor_lo, regressor_hi : ndarray, shape (n + m,)
        Box hull of the data ``[x; u]`` (informational: the linear model holds globally).

    Examples
    --------
    The tube of a plan holds the true system's noise-free trajectory:

    >>> rng = np.random.default_rng(0)
    >>> A, B = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[0.0], [1.0]])
    >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (1, 40))
    >>> Xp = A @ X + B @ U + rng.uniform(-0.01, 0.01, (2, 40))
    >>> m = LinearDataDrivenReach.fit(Dataset(X, Xp, U), Zonotope.box([0.0, 0.0], [0.01, 0.01]))
    >>> plan = np.full((4, 1), 0.5)
    >>> tube = m.reach(Zonotope.box([1.0, 0.0], [0.05, 0.05]), plan)
    >>> x, inside = np.array([1.0, 0.0]), []
    >>> for k, u in enumerate(plan, start=1):
    ...     x = A @ x + B @ u
    ...     inside.append(bool(tube.sets[k].contains(x)))
    >>> inside
    [True, True, True, True]
    """

    center_matrix: FloatArray
    H_pinv: FloatArray
    W: Zonotope
    input_halfwidth: FloatArray
    order: float
    reduction: str
    regressor_lo: FloatArray
    regressor_hi: FloatArray

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return int(self.center_matrix.shape[0])

    @property
    def n_inputs(self) -> int:
        """Input dimension m."""
        return int(self.center_matrix.shape[1] - self.center_matrix.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of transitions T in the data."""
        return int(self.H_pinv.shape[0])

    @property
    def model(self) -> AffineModel:
        """The centre model ``x_+ = c_w + A_hat x + B_hat u`` (``a = 0``, ``offset = c_w``)."""
        n = self.n_states
        return AffineModel(
            a=readonly(np.zeros(n)),
            M_x=readonly(self.center_matrix[:, :n]),
            M_u=readonly(self.center_matrix[:, n:]),
            offset=self.W.center,
        )

    @cached_property
    def M_Sigma(self) -> MatZonotope:
        """Return the matrix zonotope ``(X_+ - M_w) H^+`` of all consistent ``[A B]``.

        ``q T`` rank-one generators ``-g_a h_t^T`` of shape (n, n + m); built on first use
        (O(q T n (n + m)) memory).
        """
        G_w = self.W.generators
        gens = -np.einsum("na,tk->atnk", G_w, self.H_pinv)
        q, T = gens.shape[0], gens.shape[1]
        return MatZonotope(self.center_matrix, gens.reshape(q * T, *self.center_matrix.shape))

    # ------------------------------------------------------------------ fitting
    @classmethod
    def fit(
        cls,
        dataset: Dataset,
        W: Zonotope,
        *,
        input_halfwidth: Any = 0.01,
        order: float = 20.0,
        reduction: str = "girard",
        rank_tol: float = 1e-10,
    ) -> LinearDataDrivenReach:
        """Return the model set ``M_Sigma`` of ``dataset`` for the noise set ``W``.

        Parameters
        ----------
        dataset : Dataset
            ``X_minus`` (n, T), ``X_plus`` (n, T), ``U_minus`` (m, T) of a linear system.
        W : Zonotope
            Process-noise zonotope ``<c_w, G_w>`` in R^n; every noise sample must lie in it.
        input_halfwidth : float or array_like, shape (m,)
            Half-widths of the input zonotopes ``<u_j, diag(eps)>`` (default 0.01).
        order : float
            Reduction order of the tube sets (``>= 1``).
        reduction : {"girard", "pca", "combastel"}
        rank_tol : float
            ``H = [X_-; U_-]`` counts as rank deficient when its smallest singular value is
            below ``rank_tol`` times its largest.

        Returns
        -------
        LinearDataDrivenReach

        Raises
        ------
        TypeError
            If ``dataset`` or ``W`` has the wrong type.
        ValueError
            On dimension mismatches, bad options, or data that are not rich enough
            (``H`` without full row rank n + m: then ``H H^+ != I`` and ``M_Sigma`` need
            not contain the true model).

        Examples
        --------
        >>> import numpy as np
        >>> rng = np.random.default_rng(0)
        >>> A, B = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[0.0], [1.0]])
        >>> X = rng.uniform(-1, 1, (2, 40)); U = rng.uniform(-1, 1, (1, 40))
        >>> W = Zonotope.box([0.0, 0.0], [0.01, 0.01])
        >>> Xp = A @ X + B @ U + rng.uniform(-0.01, 0.01, (2, 40))
        >>> m = LinearDataDrivenReach.fit(Dataset(X, Xp, U), W)
        >>> bool(m.M_Sigma.contains(np.hstack([A, B])))
        True
        >>> tube = m.reach(Zonotope.box([1.0, 0.0], [0.05, 0.05]), np.zeros((3, 1)))
        >>> len(tube), tube.plan_invariant_generators
        (4, False)
        """
        opts = validate_fit(
            dataset, W, input_halfwidth=input_halfwidth, order=order, reduction=reduction
        )
        n, m, T, eps_u = opts.n, opts.m, opts.T, opts.input_halfwidth
        if not (isinstance(rank_tol, (int, float)) and 0 <= rank_tol < 1):
            raise ValueError(f"rank_tol must be in [0, 1), got {rank_tol!r}")
        d = n + m
        if T < d:
            raise ValueError(
                f"dataset has {T} samples; [X_minus; U_minus] needs at least n + m = {d} "
                "columns to have full row rank"
            )
        H = np.concatenate([dataset.X_minus, dataset.U_minus], axis=0)
        s = np.linalg.svd(H, compute_uv=False)
        if s[-1] <= rank_tol * s[0]:
            raise ValueError(
                f"[X_minus; U_minus] is rank deficient (singular values {s[0]:.3g} .. "
                f"{s[-1]:.3g}): the data do not excite every state and input direction, so "
                "the set of consistent models is unbounded"
            )
        H_pinv = np.linalg.pinv(H)  # (T, n + m)
        C_sigma = (dataset.X_plus - W.center[:, None]) @ H_pinv
        return cls(
            center_matrix=readonly(C_sigma),
            H_pinv=readonly(H_pinv),
            W=W,
            input_halfwidth=eps_u,
            order=opts.order,
            reduction=opts.reduction,
            regressor_lo=readonly(H.min(axis=1)),
            regressor_hi=readonly(H.max(axis=1)),
        )

    # ------------------------------------------------------------------ reach
    def step(self, R: Zonotope, U: Zonotope, *, reduce: bool = True) -> Zonotope:
        """Return ``M_Sigma (R x U) + W`` (enclosure), optionally order-reduced.

        Parameters
        ----------
        R : Zonotope
            State set in R^n.
        U : Zonotope
            Input set in R^m.
        reduce : bool
            Reduce the result to ``order`` (default True).

        Returns
        -------
        Zonotope
            ``<C_Sigma z + c_w, [C_Sigma G_z, (1 + rho) G_w]>`` with ``z``, ``G_z`` the
            centre and generators of ``R x U`` and
            ``rho = ||H^+ z||_1 + sum_j ||H^+ g_j||_1`` (module docstring). Cost
            O(T (n + m) p) for p generators.

        Raises
        ------
        TypeError, ValueError
            On wrong set types or dimensions.

        Examples
        --------
        >>> A, B = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[0.0], [1.0]])
        >>> m = matrix_model  # LinearDataDrivenReach of x+ = A x + B u (src/conftest.py)
        >>> R, U1 = Zonotope.box([1.0, 0.0], [0.05, 0.05]), Zonotope.box([0.5], [0.01])
        >>> R1 = m.step(R, U1)
        >>> bool(R1.contains(A @ [1.0, 0.0] + B @ [0.5])), R1.dim
        (True, 2)
        """
        if not isinstance(R, Zonotope) or not isinstance(U, Zonotope):
            raise TypeError("R and U must be Zonotopes")
        if R.dim != self.n_states:
            raise ValueError(f"R must have dimension {self.n_states}, got {R.dim}")
        if U.dim != self.n_inputs:
            raise ValueError(f"U must have dimension {self.n_inputs}, got {U.dim}")
        Z = R.cartesian(U)
        return self._step(Z.center, Z.generators, reduce)

    def _step(self, z: FloatArray, Gz: FloatArray, reduce: bool) -> Zonotope:
        Hp = self.H_pinv
        rho = float(np.abs(Hp @ z).sum() + np.abs(Hp @ Gz).sum())
        G = np.concatenate([self.center_matrix @ Gz, (1.0 + rho) * self.W.generators], axis=1)
        G = G[:, np.any(G != 0, axis=0)]
        if reduce:
            G = reduce_generators(G, self.reduction, self.order)
        return Zonotope(self.center_matrix @ z + self.W.center, G)

    def reach(self, R0: Zonotope, plan: Any) -> ReachTube:
        """Return the reach tube of ``plan`` from ``R0``: ``R_{k+1} = M_Sigma (R_k x U_k) + W``.

        Parameters and errors as in `ReachModelBase.reach`.

        Returns
        -------
        ReachTube
            ``N + 1`` sets (each reduced to at most ``order * n`` generators after the first);
            ``centers`` follow the centre model exactly, ``jacobians[k, h] =
            A_hat^(k-1-h) B_hat``; ``plan_invariant_generators`` is False (the generator
            ``(1 + rho) G_w`` grows with ``||H^+ [c_k; u_k]||_1``). ``coverage`` reports how
            far the tube leaves the data's box hull with tolerance ``inf``: under the
            linearity assumption ``M_Sigma`` holds everywhere.

        Examples
        --------
        >>> A, B = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[0.0], [1.0]])
        >>> m = matrix_model  # LinearDataDrivenReach of x+ = A x + B u (src/conftest.py)
        >>> tube = m.reach(Zonotope.box([1.0, 0.0], [0.05, 0.05]), np.zeros((3, 1)))
        >>> x = np.linalg.matrix_power(A, 3) @ [1.0, 0.0]           # zero input, no noise
        >>> len(tube), bool(tube.sets[3].contains(x)), tube.coverage.covered
        (4, True, True)
        """
        self._check_initial(R0)
        P = as_plan(plan, self.n_inputs)
        N, n, m = P.shape[0], self.n_states, self.n_inputs
        hw = self.input_halfwidth
        Gu = np.diag(hw)[:, hw > 0]
        sets = [R0]
        centers = np.empty((N + 1, n))
        centers[0] = R0.center
        R = R0
        for j in range(N):  # a recursion: each set needs the previous one
            G = R.generators
            Gz = np.zeros((n + m, G.shape[1] + Gu.shape[1]))
            Gz[:n, : G.shape[1]] = G
            Gz[n:, G.shape[1] :] = Gu
            R = self._step(np.concatenate([R.center, P[j]]), Gz, True)
            sets.append(R)
            centers[j + 1] = R.center
        return ReachTube(
            sets=tuple(sets),
            plan=readonly(P),
            centers=readonly(centers),
            jacobians=self._jacobians(N),
            model=self.model,
            coverage=self.coverage(sets, P),
            plan_invariant_generators=False,
        )

    def centers(self, c0: Any, plan: Any) -> FloatArray:
        """Return the tube centres ``c_0 .. c_N``, ``c_{j+1} = c_w + A_hat c_j + B_hat u_j``.

        Parameters, returns and errors as in `LipschitzReach.centers`; the centres are
        those of `reach`.

        Examples
        --------
        >>> m = matrix_model  # LinearDataDrivenReach of a 2-D system (src/conftest.py)
        >>> plan = np.full((3, 1), 0.5)
        >>> C = m.centers([1.0, 0.0], plan)
        >>> R0 = Zonotope.box([1.0, 0.0], [0.05, 0.05])
        >>> C.shape, bool(np.allclose(C, m.reach(R0, plan).centers))
        ((4, 2), True)
        """
        c = as_vector(c0, "c0", self.n_states)
        P = as_plan(plan, self.n_inputs)
        out = np.empty((P.shape[0] + 1, self.n_states))
        out[0] = c
        for j in range(P.shape[0]):  # a recursion: each centre needs the previous one
            out[j + 1] = self.W.center + self.center_matrix @ np.concatenate([out[j], P[j]])
        return out

    def center_jacobians(self, centers: Any, plan: Any) -> FloatArray:
        """Return ``J[k, h] = dc_k/du_h = A_hat^(k-1-h) B_hat`` (h < k), shape (N+1, N, n, m).

        Parameters, returns and errors as in `ReachModelBase.center_jacobians`; as for
        the affine `LipschitzReach`, only the horizon of ``plan`` matters and the array is
        read-only (cached per horizon).

        Examples
        --------
        >>> m = matrix_model  # LinearDataDrivenReach of a 2-D system (src/conftest.py)
        >>> J = m.center_jacobians(None, np.zeros((3, 1)))
        >>> bump = m.centers([0.0, 0.0], [[0.0], [1e-3], [0.0]])   # nudge u_1 only
        >>> d = bump - m.centers([0.0, 0.0], np.zeros((3, 1)))
        >>> J.shape, bool(np.allclose(d[3], 1e-3 * J[3, 1, :, 0]))
        ((4, 3, 2, 1), True)
        """
        P = as_plan(plan, self.n_inputs)
        if centers is not None:
            as_matrix(centers, "centers", rows=P.shape[0] + 1, cols=self.n_states)
        return self._jacobians(P.shape[0])

    def _jacobians(self, N: int) -> FloatArray:
        n = self.n_states
        A_hat, B_hat = self.center_matrix[:, :n], self.center_matrix[:, n:]
        return self._memo(("J", N), lambda: affine_center_jacobians(A_hat, B_hat, N))

    def _coverage_spec(self) -> CoverageSpec:
        # Every state is a regressor; the tolerance is inf (the linear model set holds
        # everywhere if the system is linear), so only the nominal inputs can leave.
        return CoverageSpec(
            regressor_dims=tuple(range(self.n_states)),
            input_halfwidth=self.input_halfwidth,
            regressor_lo=self.regressor_lo,
            regressor_hi=self.regressor_hi,
            tolerance=float("inf"),
            clip_dims=(),
            input_gap=np.zeros(self.n_inputs),
            samples=None,
        )

    def __repr__(self) -> str:
        return (
            f"LinearDataDrivenReach(n={self.n_states}, m={self.n_inputs}, T={self.n_samples}, "
            f"order={self.order:g}, reduction={self.reduction!r})"
        )

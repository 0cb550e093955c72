"""Input-state data matrices ``(X_minus, X_plus, U_minus)`` of paper Eq. (data), SPEC.md §3.

Columns are samples: column i holds one transition ``x_i -> x_{i+1}`` under input ``u_i``.
Several trajectories are concatenated column-wise, and a transition never spans two
trajectories (the last state of one trajectory is never paired with the first state of the
next). `Dataset.trajectory_ids` records which trajectory each column came from.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import FloatArray, as_matrix, readonly

__all__ = ["Dataset"]

IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Dataset:
    """Return a validated, immutable set of T transitions ``x_+ = f(x, u) + w``.

    Parameters
    ----------
    X_minus : array_like, shape (n, T)
        States before each transition, ``[x_0 ... x_{T-1}]`` per trajectory.
    X_plus : array_like, shape (n, T)
        States after each transition, ``[x_1 ... x_T]`` per trajectory.
    U_minus : array_like, shape (m, T)
        Inputs applied, ``[u_0 ... u_{T-1}]`` per trajectory.
    trajectory_ids : array_like of int, shape (T,), optional
        Trajectory index of each column, non-decreasing (columns of one trajectory are
        contiguous). Default: all zeros (one trajectory, or samples without order).

    Attributes
    ----------
    X_minus, X_plus, U_minus : ndarray
        Read-only float64 copies of the inputs.
    trajectory_ids : ndarray of int64, shape (T,)
        Read-only trajectory index per column.

    Raises
    ------
    ValueError
        Not 2-D, column counts differ, NaN/inf, T = 0, or bad ``trajectory_ids``.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.arange(8.0).reshape(2, 4)          # one trajectory, 4 states
    >>> U = np.ones((1, 3))
    >>> d = Dataset.from_trajectories([(X, U)])
    >>> d.n_states, d.n_inputs, d.n_samples
    (2, 1, 3)
    >>> d.X_plus[:, 0].tolist() == d.X_minus[:, 1].tolist()
    True
    """

    X_minus: FloatArray
    X_plus: FloatArray
    U_minus: FloatArray
    trajectory_ids: IntArray = field(default=None)  # type: ignore[arg-type]

    def __post_init__(self) -> None:
        xm = as_matrix(self.X_minus, "X_minus")
        n, T = xm.shape
        if T == 0:
            raise ValueError("X_minus must have at least one column (sample)")
        if n == 0:
            raise ValueError("X_minus must have at least one row (state)")
        xp = as_matrix(self.X_plus, "X_plus", rows=n, cols=T)
        um = as_matrix(self.U_minus, "U_minus", cols=T)
        ids = _validate_ids(self.trajectory_ids, T)
        object.__setattr__(self, "X_minus", readonly(xm))
        object.__setattr__(self, "X_plus", readonly(xp))
        object.__setattr__(self, "U_minus", readonly(um))
        object.__setattr__(self, "trajectory_ids", ids)

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        """Return the state dimension n."""
        return int(self.X_minus.shape[0])

    @property
    def n_inputs(self) -> int:
        """Return the input dimension m (may be 0)."""
        return int(self.U_minus.shape[0])

    @property
    def n_samples(self) -> int:
        """Return the number of transitions T (columns)."""
        return int(self.X_minus.shape[1])

    @property
    def n_trajectories(self) -> int:
        """Return the number of distinct trajectories."""
        return int(self.trajectory_starts.shape[0])

    @property
    def trajectory_starts(self) -> IntArray:
        """Return the first column index of each trajectory, shape (q,), increasing."""
        ids = self.trajectory_ids
        change = np.flatnonzero(ids[1:] != ids[:-1]) + 1
        return np.concatenate(([0], change)).astype(np.int64)

    # ------------------------------------------------------------------ views
    def regressors(self, exclude_states: Sequence[int] = ()) -> FloatArray:
        """Return the regressor matrix ``[X_minus; U_minus]`` without some states, shape (d, T).

        Parameters
        ----------
        exclude_states : sequence of int, default ()
            State rows to leave out, e.g. ``(0, 1)`` for translation-invariant position
            coordinates (SPEC.md §3b); then ``d = n - 2 + m``.

        Returns
        -------
        ndarray, shape (d, T)
            The kept state rows of ``X_minus`` (in order), then ``U_minus``;
            ``d = n - len(exclude_states) + m``.

        Raises
        ------
        ValueError
            An index is out of range or repeated.

        Examples
        --------
        >>> import numpy as np
        >>> d = Dataset(np.zeros((4, 3)), np.zeros((4, 3)), np.ones((2, 3)))
        >>> d.regressors().shape, d.regressors(exclude_states=(0, 1)).shape
        ((6, 3), (4, 3))
        """
        drop = [int(i) for i in exclude_states]
        if len(set(drop)) != len(drop) or any(not 0 <= i < self.n_states for i in drop):
            raise ValueError(
                f"exclude_states must be distinct indices in [0, {self.n_states}), got {drop}"
            )
        keep = [i for i in range(self.n_states) if i not in drop]
        return np.vstack((self.X_minus[keep], self.U_minus))

    # ------------------------------------------------------------------ building
    def concat(self, other: Dataset) -> Dataset:
        """Return this dataset followed by ``other`` (column-wise); trajectories stay apart.

        ``other``'s trajectory ids are shifted past this dataset's, so no transition and
        no trajectory spans the join.

        Parameters
        ----------
        other : Dataset
            Transitions with the same state and input dimensions.

        Returns
        -------
        Dataset
            ``T + T_other`` transitions, ``q + q_other`` trajectories.

        Raises
        ------
        TypeError
            ``other`` is not a `Dataset`.
        ValueError
            State or input dimensions differ.

        Examples
        --------
        >>> import numpy as np
        >>> a = Dataset(np.zeros((2, 3)), np.ones((2, 3)), np.zeros((1, 3)))
        >>> b = a.concat(a)
        >>> b.n_samples, b.n_trajectories, b.trajectory_starts.tolist()
        (6, 2, [0, 3])
        """
        if not isinstance(other, Dataset):
            raise TypeError(f"other must be a Dataset, got {type(other).__name__}")
        if (other.n_states, other.n_inputs) != (self.n_states, self.n_inputs):
            raise ValueError(
                f"other has (n_states, n_inputs) = ({other.n_states}, {other.n_inputs}), "
                f"expected ({self.n_states}, {self.n_inputs})"
            )
        shift = int(self.trajectory_ids[-1]) + 1 - int(other.trajectory_ids[0])
        return Dataset(
            np.hstack((self.X_minus, other.X_minus)),
            np.hstack((self.X_plus, other.X_plus)),
            np.hstack((self.U_minus, other.U_minus)),
            np.concatenate((self.trajectory_ids, other.trajectory_ids + shift)),
        )

    @classmethod
    def from_trajectories(cls, trajectories: Iterable[tuple[Any, Any]]) -> Dataset:
        """Return the dataset of several trajectories, each split into its transitions.

        Parameters
        ----------
        trajectories : iterable of (X, U)
            ``X`` of shape (n, T_j + 1) holds the visited states ``x_0 ... x_{T_j}`` as
            columns and ``U`` of shape (m, T_j) the inputs ``u_0 ... u_{T_j - 1}``;
            T_j >= 1. Trajectory j gets id j.

        Returns
        -------
        Dataset
            ``X_minus = [X_0[:, :-1], X_1[:, :-1], ...]``, ``X_plus = [X_0[:, 1:], ...]``,
            ``U_minus = [U_0, U_1, ...]``.

        Raises
        ------
        ValueError
            No trajectories, or a trajectory with bad shapes, NaN/inf or T_j = 0.

        Examples
        --------
        >>> import numpy as np
        >>> X0, U0 = np.zeros((1, 3)), np.zeros((1, 2))
        >>> X1, U1 = np.ones((1, 2)), np.ones((1, 1))
        >>> Dataset.from_trajectories([(X0, U0), (X1, U1)]).trajectory_ids.tolist()
        [0, 0, 1]
        """
        xm: list[FloatArray] = []
        xp: list[FloatArray] = []
        um: list[FloatArray] = []
        ids: list[IntArray] = []
        n = m = None
        for j, item in enumerate(trajectories):
            if not isinstance(item, (tuple, list)) or len(item) != 2:
                raise ValueError(f"trajectories[{j}] must be a pair (X, U)")
            X = as_matrix(item[0], f"trajectories[{j}] X")
            if X.shape[1] < 2:
                raise ValueError(f"trajectories[{j}] X must have at least 2 columns (states)")
            U = as_matrix(item[1], f"trajectories[{j}] U", cols=X.shape[1] - 1)
            if n is None:
                n, m = X.shape[0], U.shape[0]
            elif (X.shape[0], U.shape[0]) != (n, m):
                raise ValueError(
                    f"trajectories[{j}] has (n, m) = ({X.shape[0]}, {U.shape[0]}), "
                    f"expected ({n}, {m}) as in trajectories[0]"
                )
            xm.append(X[:, :-1])
            xp.append(X[:, 1:])
            um.append(U)
            ids.append(np.full(U.shape[1], j, dtype=np.int64))
        if not xm:
            raise ValueError("trajectories must contain at least one (X, U) pair")
        return cls(np.hstack(xm), np.hstack(xp), np.hstack(um), np.concatenate(ids))

    def __repr__(self) -> str:
        return (
            f"Dataset(n_states={self.n_states}, n_inputs={self.n_inputs}, "
            f"n_samples={self.n_samples}, n_trajectories={self.n_trajectories})"
        )


def _validate_ids(ids: Any, T: int) -> IntArray:
    if ids is None:
        out = np.zeros(T, dtype=np.int64)
    else:
        arr = np.asarray(ids)
        if arr.shape != (T,):
            raise ValueError(f"trajectory_ids must have shape ({T},), got {arr.shape}")
        if arr.dtype.kind == "f":
            if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
                raise ValueError("trajectory_ids must be integers")
        elif arr.dtype.kind not in "iu":
            raise TypeError(f"trajectory_ids must be integers, got dtype {arr.dtype}")
        out = arr.astype(np.int64)
        if np.any(np.diff(out) < 0):
            raise ValueError(
                "trajectory_ids must be non-decreasing (each trajectory's columns contiguous)"
            )
    out.setflags(write=False)
    return out

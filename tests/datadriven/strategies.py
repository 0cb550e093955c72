"""Hypothesis strategies shared by the estimator tests."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from hypothesis import strategies as st


class Samples(NamedTuple):
    """Regressors ``Z`` (d, T) and residuals ``R`` (n, T), standard normal, with the
    ``block`` size to run the pairwise estimator with and the generator that drew them."""

    Z: np.ndarray
    R: np.ndarray
    block: int
    rng: np.random.Generator


@st.composite
def residual_samples(draw: st.DrawFn, max_samples: int, max_dims: int) -> Samples:
    """Draw `Samples` with 2..``max_samples`` samples in 1..``max_dims`` regressor and
    1..3 residual coordinates, and a block size of 1 to ``max_samples + 10``."""
    T = draw(st.integers(2, max_samples))
    d = draw(st.integers(1, max_dims))
    n = draw(st.integers(1, 3))
    block = draw(st.integers(1, max_samples + 10))
    rng = np.random.default_rng(draw(st.integers(0, 10_000)))
    return Samples(rng.normal(size=(d, T)), rng.normal(size=(n, T)), block, rng)

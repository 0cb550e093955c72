"""Hypothesis strategies for random sets."""

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from zonoreach.sets import Zonotope

floats = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False, width=64)


@st.composite
def zonotopes(draw, dim=None, max_gens=6, min_gens=0):
    n = draw(st.integers(1, 4)) if dim is None else dim
    p = draw(st.integers(min_gens, max_gens))
    c = draw(arrays(np.float64, (n,), elements=floats))
    G = draw(arrays(np.float64, (n, p), elements=floats))
    return Zonotope(c, G)


@st.composite
def directions(draw, n):
    d = draw(arrays(np.float64, (n,), elements=floats))
    return d

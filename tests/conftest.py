import os

import matplotlib
import numpy as np
import pytest
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile(
    "zonoreach",
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
# CI runs the same examples every time (a red CI must be reproducible); locally the
# examples are random, and `make fuzz` runs many more of them.
settings.register_profile("ci", parent=settings.get_profile("zonoreach"), derandomize=True)
settings.register_profile(
    "fuzz", parent=settings.get_profile("zonoreach"), max_examples=1000, derandomize=False
)
settings.load_profile(
    os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "zonoreach")
)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)

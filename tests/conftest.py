import os
from collections.abc import Iterator

import matplotlib
import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from tests.datadriven.robot_cases import robot_data
from tests.llm.fake_server import FakeLLMServer
from zonoreach._compiled import disabled_reason
from zonoreach.datadriven import Dataset, LipschitzReach
from zonoreach.sets import Zonotope
from zonoreach.sim.robots import Robot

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


def pytest_configure(config: pytest.Config) -> None:
    """With the compiled paths switched off (``ZONOREACH_NO_NUMBA``), their fallback
    warning is expected: it is not an error there (pyproject turns RuntimeWarnings of
    zonoreach into errors, so that an unexpected fallback fails the suite elsewhere)."""
    if disabled_reason() is not None:
        config.addinivalue_line("filterwarnings", "ignore::zonoreach._compiled.CompiledPathWarning")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def unicycle_case() -> tuple[Robot, Dataset, Zonotope]:
    """The paper's TurtleBot case: the sim `Unicycle`, 600 random transitions of it
    (`collect_data`, seed 0) and its noise box W (`robot_data`). Built once per session;
    the robot, the data and W are immutable."""
    return robot_data("unicycle", 600, rng=0)


@pytest.fixture(scope="session")
def unicycle_lipschitz(unicycle_case: tuple[Robot, Dataset, Zonotope]) -> LipschitzReach:
    """The `LipschitzReach` of `unicycle_case` with the position translation invariant
    (``invariant_dims=(0, 1)``); shared by the tests that check its tubes (its cache only
    memoises)."""
    _, data, W = unicycle_case
    return LipschitzReach.fit(data, W, invariant_dims=(0, 1))


@pytest.fixture
def fake_llm() -> Iterator[FakeLLMServer]:
    """Yield a running fake chat-completions server (tests/llm/fake_server.py); shut it
    down afterwards."""
    server = FakeLLMServer()
    try:
        yield server
    finally:
        server.close()


#: The environment variables that configure an LLM endpoint (`zonoreach.llm`).
LLM_ENV = (
    "ZONOREACH_LLM_BASE_URL",
    "OPENAI_BASE_URL",
    "ZONOREACH_LLM_MODEL",
    "ZONOREACH_LLM_API_KEY",
    "OPENAI_API_KEY",
    "OPENAI_CUSTOM_HEADERS",
)


@pytest.fixture
def no_llm_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """Clear the LLM environment variables so the host configuration cannot leak in."""
    for name in LLM_ENV:
        monkeypatch.delenv(name, raising=False)

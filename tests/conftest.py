import os
from collections.abc import Iterator

import matplotlib
import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from tests.llm.fake_server import FakeLLMServer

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

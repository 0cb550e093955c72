"""Fixtures for the LLM layer tests (see fake_server.py; ``fake_llm`` is in tests/conftest.py)."""

from __future__ import annotations

import socket
from typing import Any

import pytest

from .fake_server import make_obs


@pytest.fixture
def closed_port_url() -> str:
    """Return a 127.0.0.1 URL on a port that nothing listens on (connection refused)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = int(sock.getsockname()[1])
    return f"http://127.0.0.1:{port}/v1"


@pytest.fixture(autouse=True)
def _no_llm_env(no_llm_env: None) -> None:
    """Every llm test runs without the host's LLM configuration (tests/conftest.py)."""


@pytest.fixture
def obs_factory() -> Any:
    """Return `make_obs`, the Observation factory of fake_server.py."""
    return make_obs

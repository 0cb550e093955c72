import pytest

from zonoreach.datadriven import LipschitzReach

from .cases import fit_integrator


@pytest.fixture(scope="session")
def integrator_model() -> LipschitzReach:
    """The integrator's `LipschitzReach` (`tests.adjust.cases.fit_integrator`), built once."""
    return fit_integrator()

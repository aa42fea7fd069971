"""Fixtures of the identification tests (the model itself is in ``ident_model``)."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.identification import ParameterStructure
from ident_model import discrete_model, simulate


@pytest.fixture(scope="session")
def theta_true() -> np.ndarray:
    return discrete_model()


@pytest.fixture(scope="session")
def fc2(theta_true) -> ParameterStructure:
    return ParameterStructure.fc2(theta_true)


@pytest.fixture(scope="session")
def flight(theta_true):
    """Noise-free 60 s of flight: (x (301, 4), u (300, 2))."""
    return simulate(theta_true, 300)

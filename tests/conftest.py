import numpy as np
import pytest

from slabmodes.model import GranularModel


@pytest.fixture
def model():
    """The paper's model (immutable, but function-scoped all the same)."""
    return GranularModel()


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

import numpy as np
import pytest

from slabmodes.model import GranularModel
from slabmodes.solvers import BACKENDS

from _backends import HAVE_SLEPC

#: Every registered backend, in the order the tests report them (the dense one is the reference).
ALL_BACKENDS = tuple(BACKENDS)



@pytest.fixture(params=ALL_BACKENDS)
def backend(request):
    """A backend name: every registered backend, or the subset a test names with
    ``@pytest.mark.parametrize("backend", [...], indirect=True)``; slepc skipped only when absent."""
    if request.param not in BACKENDS:
        raise ValueError(f"backend={request.param!r} is not registered (registered: {', '.join(BACKENDS)})")
    if request.param == "slepc" and not HAVE_SLEPC:
        pytest.skip("petsc4py/slepc4py not installed")
    return request.param


@pytest.fixture
def model():
    """The paper's model (immutable, but function-scoped all the same)."""
    return GranularModel()


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

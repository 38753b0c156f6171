"""What the test machine has: the one SLEPc probe every test file uses (conftest's backend fixture too)."""
from __future__ import annotations

import pytest

from slabmodes.solvers._slepc import available

#: petsc4py/slepc4py importable here.  ``available`` answers False only for the backend's own
#: BackendUnavailableError (the modules absent); any other exception, a bug in the package, fails
#: the collection instead of skipping the slepc tests.
HAVE_SLEPC = available()

#: Marks a test that needs PETSc/SLEPc (with MUMPS, which Debian's build always has).
needs_slepc = pytest.mark.skipif(not HAVE_SLEPC, reason="petsc4py/slepc4py with MUMPS not installed")

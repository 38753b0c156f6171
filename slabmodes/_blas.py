"""How many threads BLAS may use inside a block of code (a leaf module: imports nothing of the package).

The small dense linear algebra of this package (6 x 6 and 12 x 12 blocks of the
Green's function, band structures and Zak phases, Gram matrices of a few modes,
ARPACK's short vectors) makes thousands of tiny BLAS/LAPACK calls.  With more than
one OpenBLAS thread each call hands work to threads that mostly wait for one
another; on a shared 2-core machine one classification at 1e5 layers took 11-18 s
instead of 1.8-3.6 s (measured under load; the CPU time is the same, the rest is
waiting).  Such code runs with one BLAS thread.

A limit applies to the BLAS libraries loaded when it is set.  scipy brings its own
OpenBLAS and is imported lazily (:mod:`slabmodes._lazy`), so a block that may call
scipy's LAPACK asks for it to be loaded first (``scipy=True``, the default): else its
LAPACK would run with every thread inside the block, and the same solve could round
differently from one process to the next.  The libraries are looked up again whenever scipy or
PETSc (whose BLAS the SLEPc backend's dense steps use) has been imported since the last look.
"""
from __future__ import annotations

import contextlib
import sys

__all__ = ["blas_threads"]

_CONTROLLER = None
#: Modules that bring BLAS libraries of their own: the controller is made again when one has come in.
_BLAS_MODULES = ("scipy.linalg", "petsc4py.PETSc")
_LOADED: tuple = ()


def blas_threads(n: int | None, *, scipy: bool = True):
    """Context limiting BLAS to ``n`` threads (None: leave as is).

    Parameters
    ----------
    n : int or None
    scipy : bool
        Load scipy's linear algebra (and its BLAS) first, so that the limit covers it (default).
        False for blocks that use numpy's BLAS alone (and must not pay for importing scipy).
    """
    if n is None:
        return contextlib.nullcontext()
    global _CONTROLLER, _LOADED
    if scipy:
        import scipy.linalg  # noqa: F401  (its OpenBLAS must exist before the limit is set)
    loaded = tuple(name in sys.modules for name in _BLAS_MODULES)
    if _CONTROLLER is None or loaded != _LOADED:  # (made again once scipy or PETSc has come in)
        import threadpoolctl

        _CONTROLLER = threadpoolctl.ThreadpoolController()
        _LOADED = loaded
    return _CONTROLLER.limit(limits=n, user_api="blas")

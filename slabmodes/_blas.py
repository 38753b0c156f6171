"""How many threads BLAS may use inside a block of code (a leaf module: imports nothing of the package).

The small dense linear algebra of this package (6 x 6 and 12 x 12 blocks of the
Green's function, band structures and Zak phases, Gram matrices of a few modes,
ARPACK's short vectors) makes thousands of tiny BLAS/LAPACK calls.  With more than
one OpenBLAS thread each call hands work to threads that mostly wait for one
another; on a shared 2-core machine one classification at 1e5 layers took 11-18 s
instead of 1.8-3.6 s (measured under load; the CPU time is the same, the rest is
waiting).  Such code runs with one BLAS thread.
"""
from __future__ import annotations

import contextlib

__all__ = ["blas_threads"]

_CONTROLLER = None


def blas_threads(n: int | None):
    """Context limiting BLAS to ``n`` threads (None: leave as is)."""
    if n is None:
        return contextlib.nullcontext()
    global _CONTROLLER
    if _CONTROLLER is None:
        import threadpoolctl

        _CONTROLLER = threadpoolctl.ThreadpoolController()
    return _CONTROLLER.limit(limits=n, user_api="blas")

"""Eigen-solvers behind one interface: :func:`solve` (a slab at one k∥), :func:`solve_path` (a batch over
k∥) and :func:`solve_matrix` (any real symmetric K with diagonal M).

Backends (:data:`BACKENDS`):

``"dense"``
    LAPACK ``eigh`` with a value window: the reference every other backend is tested against.
``"scipy"``
    ARPACK shift-invert (``eigsh``) on an explicit LAPACK banded LU passed as ``OPinv``; the number
    of modes asked for is the window's certified count (block LDL^T inertia); wide windows are
    sliced by inertia.
``"slepc"``
    SLEPc Krylov-Schur, shift-invert with MUMPS Cholesky, spectrum slicing for wide windows,
    certified by MUMPS inertia; imported on first use (slabmodes works without PETSc).
``"auto"``
    dense for small matrices or windows holding most of the spectrum, otherwise scipy
    (:func:`choose_backend`).

Every solve returns exactly the certified number of modes or raises
:class:`~slabmodes.errors.ConvergenceError` (with the converged part) /
:class:`~slabmodes.errors.CertificationError`.  :func:`solve_distributed` solves one slab on a
PETSc matrix distributed over MPI ranks; :func:`solve_path` splits k-points over ranks under
``mpiexec``.
"""
from ._result import Modes
from ._bands import Bands, solve_path
from ._interface import BACKENDS, residuals, solve, solve_matrix, solve_scaled
from ._auto import choose_backend
from ._batch import iter_solve
from ._distributed import solve_distributed
from ._scipy import WindowSolver

__all__ = ["Modes", "Bands", "solve_path", "BACKENDS", "solve", "solve_matrix", "solve_scaled", "residuals",
           "choose_backend", "iter_solve", "solve_distributed", "WindowSolver"]

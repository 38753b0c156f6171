"""Eigen-solvers behind one interface: :func:`solve` (a slab at one k∥), :func:`solve_path` (a batch over
k∥) and :func:`solve_matrix` (any real symmetric or complex Hermitian K with diagonal M).

Backends (:data:`BACKENDS`):

``"dense"``
    LAPACK ``eigh`` with a value window: the reference every other backend is tested against.
``"scipy"``
    For slab matrices (layer blocks known): symmetry sectors (mirror components, layer-reversal
    fold) solved by compiled Sturm bisection and Rayleigh-quotient iteration (``_ckernels.c``, built at
    install; LAPACK per sector without it).  Otherwise
    ARPACK shift-invert (``eigsh``) on an explicit LAPACK banded LU passed as ``OPinv``; the number
    of modes asked for is the window's certified count (block LDL^T inertia); wide windows are
    sliced by inertia.
``"slepc"``
    SLEPc.  Slab matrices: the sector engine with SLEPc as its per-sector solver (inverse iteration
    then Rayleigh-quotient iteration, ``EPSPOWER``, on every eigenvalue isolated by Sylvester counts,
    Krylov-Schur on clusters, shift-and-invert by the compiled banded LDL^T as a PCSHELL; sectors too
    small for SLEPc to pay by the compiled kernels), certified by the sector counts
    (:mod:`._slepc_sectors`); up to 120 DOF dense LAPACK.  Other and distributed matrices (and any
    window the sector route declines): MUMPS Cholesky shift-invert or spectrum slicing, certified by
    inertia.  PETSc's options database is honoured, or a solve that cannot honour it is refused.
    Imported on first use (slabmodes works without PETSc).
``"auto"``
    dense LAPACK up to 240 DOF and for the whole spectrum of small matrices, the sector engine for
    windows of real slabs above 600 DOF, the scipy chain otherwise (:data:`._auto.AUTO_RULE`).

Which strategy solves a problem is decided in one place, :func:`._plan.route`, where every size
threshold is named once with the measurement that set it.

Windows are half-open, ``(f_min, f_max]``, with one edge rule for every backend
(:func:`._window.apply_edge_rule`): an eigenvalue within 1e-11 relative of an edge counts as on it,
inside at ``f_max`` and outside at ``f_min``, a degenerate cluster whole.  Every backend returns a
:class:`WindowResult` with exactly the certified number of modes or raises
:class:`~slabmodes.errors.ConvergenceError` / :class:`~slabmodes.errors.CertificationError` whose
``partial`` is a :class:`WindowResult` (from :func:`solve`: a :class:`Modes`).  :func:`solve`,
:func:`solve_path` and :func:`solve_matrix` default to ``"auto"``; options a backend does not
take raise :class:`~slabmodes.errors.ParameterError` naming them (:func:`accepted_options`), and so
does a method or PETSc option the chosen strategy cannot honour.  :func:`solve_distributed` solves one
slab on a PETSc matrix distributed over MPI ranks; :func:`solve_path` splits k-points over ranks under
``mpiexec``.
"""
from ._result import Modes
from ._window import ShiftInvert, WindowResult
from ._bands import Bands, solve_path
from ._interface import BACKENDS, DEFAULT_BACKEND, accepted_options, residuals, solve, solve_matrix, solve_scaled
from ._auto import choose_backend
from ._batch import iter_solve
from ._distributed import solve_distributed
from ._scipy import WindowSolver

__all__ = ["Modes", "WindowResult", "ShiftInvert", "Bands", "solve_path", "BACKENDS", "DEFAULT_BACKEND",
           "accepted_options", "solve", "solve_matrix", "solve_scaled", "residuals", "choose_backend", "iter_solve",
           "solve_distributed", "WindowSolver"]

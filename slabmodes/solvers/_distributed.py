"""One slab too large for one process: a distributed PETSc matrix solved by SLEPc across MPI ranks.

Each rank assembles only its own contiguous range of layers (rows) straight
from the slab's six distinct 6x6 blocks, so no rank ever holds the whole
matrix; MUMPS factors it in parallel, counts the window by its LDL^T inertia,
and SLEPc's Krylov-Schur finds the modes.  Residuals are computed from the
local rows and reduced over the ranks.

Run under ``mpiexec -n P``; every rank calls :func:`solve_distributed` and gets
the same :class:`Modes` (vectors gathered to every rank, or only frequencies
with ``vectors=False``).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._lazy import scipy_sparse as sp
from .._validate import finite_array, window as check_window
from ..units import KHZ, hz_to_omega2, omega2_to_hz
from ..errors import ParameterError
from ._result import Modes
from ._slepc import SlepcWindowSolver, _Matrices, check_options_database, petsc_modules
from ._window import apply_edge_rule, certify

__all__ = ["solve_distributed", "local_rows"]


def local_rows(slab, k_pi_over_a: ArrayLike, first_layer: int, end_layer: int) -> sp.csr_matrix:
    """Rows of the mass-scaled real-gauge ``H(k∥)`` of layers ``[first_layer, end_layer)``.

    Returns
    -------
    csr_matrix, shape=(6 (end_layer - first_layer), 6 N)
        Global column indices, ascending in every row.
    """
    blocks = slab.layer_blocks(np.asarray(k_pi_over_a, dtype=float)[None, :])
    n_layers = slab.n_layers
    layer = np.arange(first_layer, end_layer)
    n_local = len(layer)
    diag = blocks.diagonal[0][blocks.layer_type[layer]]  # (n_local, 6, 6)
    up = blocks.upper[0]
    values = np.empty((n_local, 6, 3, 6))
    values[:, :, 0, :] = up.T[None]  # A[l, l-1] = U^T
    values[:, :, 1, :] = diag
    values[:, :, 2, :] = up[None]
    c = np.arange(6)
    cols = 6 * (layer[:, None, None, None] + np.arange(-1, 2)[None, None, :, None]) + c[None, None, None, :]
    cols = np.broadcast_to(cols, values.shape)
    valid = np.ones(values.shape, dtype=bool)
    valid[layer == 0, :, 0, :] = False
    valid[layer == n_layers - 1, :, 2, :] = False
    row_nnz = valid.reshape(n_local * 6, -1).sum(axis=1)
    indptr = np.concatenate([[0], np.cumsum(row_nnz)])
    return sp.csr_matrix((values[valid], cols[valid], indptr), shape=(6 * n_local, slab.n_dof))


def solve_distributed(slab, k_pi_over_a: ArrayLike, window_khz, *, vectors: bool = True, comm=None,
                      **options) -> Modes:
    """All modes of a slab at one k∥ in a window, on a PETSc matrix distributed over ``comm``.

    Parameters
    ----------
    slab : FinalizedSlab
    k_pi_over_a : array_like, shape=(2,)
    window_khz : (float, float)
    vectors : bool
        Gather eigenvectors (physical gauge, M-orthonormal) to every rank.
    comm : petsc4py communicator, optional
        Default ``PETSc.COMM_WORLD``.
    **options
        :class:`SlepcWindowSolver` options (``tol``, ``max_it``, ``max_slice_modes``).

    Returns
    -------
    Modes
        Identical on every rank; ``info["ranks"]`` says how many shared the matrix.
    """
    PETSc, _ = petsc_modules()
    comm = comm if comm is not None else PETSc.COMM_WORLD
    k = finite_array("k∥", k_pi_over_a, (2,))
    window_khz = check_window("window", window_khz)
    if window_khz is None:

        raise ParameterError("solve_distributed needs a window (f_min, f_max) in kHz")
    window_hz = (window_khz[0] * KHZ, window_khz[1] * KHZ)
    rank, size = comm.getRank(), comm.getSize()
    first, end = slab.n_layers * rank // size, slab.n_layers * (rank + 1) // size
    rows = local_rows(slab, k, first, end)
    n = slab.n_dof
    A = PETSc.Mat().createAIJ(size=((rows.shape[0], n), (rows.shape[0], n)),
                              csr=(rows.indptr.astype(PETSc.IntType), rows.indices.astype(PETSc.IntType),
                                   rows.data), comm=comm)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    A.assemble()
    check_options_database()
    solver = SlepcWindowSolver(comm=comm, **options)
    result = certify(solver.solve_petsc(_Matrices.from_petsc(PETSc, A), apply_edge_rule(hz_to_omega2(window_hz)),
                                        vectors), "slepc-distributed")
    count, info, y = result.certified_count, dict(result.stats), result.vectors
    order = np.argsort(result.omega2)
    w = result.omega2[order]
    x = res = None
    if vectors:
        y = np.asarray(y)[:, order]
        mpi = comm.tompi4py()
        sq = np.sqrt(slab.mass_diagonal)
        local = slice(6 * first, 6 * end)
        # ||K x - w M x|| / (||K||_1 ||x||) from the local rows, as in solve.residuals.
        r2 = mpi.allreduce(np.sum((sq[local, None] * (rows @ y - y[local] * w[None, :])) ** 2, axis=0))
        norm_k = mpi.allreduce(np.max(sq[local] * (abs(rows) @ sq)), op=_max_op(mpi))
        res = np.sqrt(r2) / (norm_k * np.linalg.norm(y / sq[:, None], axis=0))
        x = slab.gauge[:, None] * (y / sq[:, None])
    A.destroy()
    return Modes(frequencies_hz=omega2_to_hz(w), vectors=x, residuals=res, certified_count=count,
                 backend="slepc-distributed", k_pi_over_a=k, window_hz=window_hz, info=info)


def _max_op(mpi):
    from mpi4py import MPI

    return MPI.MAX

"""The one sparse product of a time step, ``acc <- A' y + acc`` with ``A' = 2 I - dt^2 H`` (private).

Two implementations of the same three verbs (``multiply_add``, ``dot``, ``gather``), so the
integrator loop is one piece of code for a serial and a distributed run:

``SerialOperator``
    scipy's CSR kernel ``csr_matvec``, which accumulates into its output array: no temporary, so a
    step is the product plus one in-place pass over the previous state.
``PetscOperator``
    this rank's rows of a PETSc MPIAIJ matrix (each rank assembles its own bead range, as
    :mod:`slabmodes.finite._petsc` does) and ``MatMultAdd`` into PETSc vectors that wrap the numpy
    state arrays, so sources, damping, energy and recording act on the same memory.
"""
from __future__ import annotations

import numpy as np

from .._lazy import scipy_sparse as sp

__all__ = ["step_matrix", "SerialOperator", "PetscOperator"]


def step_matrix(h_rows, dt_s: float, first_dof: int = 0) -> "sp.csr_matrix":
    """``A' = 2 I - dt^2 H`` for the rows ``[first_dof, first_dof + n_local)`` of H, CSR, float64."""
    n_local, n = h_rows.shape
    rows = np.arange(n_local)
    eye = sp.csr_matrix((np.full(n_local, 2.0), (rows, rows + first_dof)), shape=(n_local, n))
    a = (h_rows * (-dt_s * dt_s) + eye).tocsr()
    a.sort_indices()
    return a


class SerialOperator:
    """``acc += A' y`` with scipy's CSR kernel; one process."""

    first_dof = 0
    rank, size = 0, 1

    def __init__(self, a):
        from scipy.sparse import _sparsetools

        self._matvec = _sparsetools.csr_matvec  # y += A x, in place (the kernel behind A @ x)
        self.a = a
        self.n_local = self.n_global = a.shape[0]
        self.nnz = a.nnz

    def bind(self, buffers) -> None:
        self.buffers = buffers

    def multiply_add(self, x: int, acc: int) -> None:
        a = self.a
        self._matvec(self.n_local, self.n_global, a.indptr, a.indices, a.data, self.buffers[x], self.buffers[acc])

    @staticmethod
    def dot(u, v) -> float:
        return float(u @ v)

    @staticmethod
    def reduce_sum(x: float) -> float:
        return float(x)

    @staticmethod
    def reduce_max(x: float) -> float:
        return float(x)

    @staticmethod
    def gather(local):
        return [local]

    def destroy(self) -> None:
        pass


class PetscOperator:
    """``acc += A' y`` with this rank's rows of a distributed PETSc matrix."""

    def __init__(self, a_rows, first_dof: int, comm):
        from ..finite._petsc import petsc_modules

        PETSc, _ = petsc_modules()
        self.PETSc = PETSc
        self.comm = comm
        self.mpi = comm.tompi4py()
        self.rank, self.size = comm.getRank(), comm.getSize()
        self.first_dof = first_dof
        self.n_local, self.n_global = a_rows.shape
        self.nnz = self.reduce_sum(a_rows.nnz)
        mat = PETSc.Mat().createAIJ(size=((self.n_local, self.n_global), (self.n_local, self.n_global)), comm=comm,
                                    csr=(a_rows.indptr.astype(PETSc.IntType), a_rows.indices.astype(PETSc.IntType),
                                         a_rows.data))
        mat.assemble()
        self.mat = mat
        self._vecs = []

    def bind(self, buffers) -> None:
        PETSc = self.PETSc
        self.buffers = buffers
        self._vecs = [PETSc.Vec().createWithArray(b, size=(self.n_local, self.n_global), comm=self.comm)
                      for b in buffers]

    def multiply_add(self, x: int, acc: int) -> None:
        v = self._vecs[acc]
        self.mat.multAdd(self._vecs[x], v, v)

    def dot(self, u, v) -> float:
        return self.reduce_sum(float(u @ v))

    def reduce_sum(self, x: float) -> float:
        from mpi4py import MPI

        return self.mpi.allreduce(x, op=MPI.SUM)

    def reduce_max(self, x: float) -> float:
        from mpi4py import MPI

        return self.mpi.allreduce(x, op=MPI.MAX)

    def gather(self, local):
        """Every rank's ``local`` on rank 0 (rank order), None elsewhere."""
        return self.mpi.gather(local, root=0)

    def destroy(self) -> None:
        for v in self._vecs:
            v.destroy()
        self.mat.destroy()


def petsc_matvec(h_rows, comm):
    """``(matvec, destroy)`` of H's rows on local numpy arrays, for the Lanczos estimate under MPI."""
    from ..finite._petsc import petsc_modules

    PETSc, _ = petsc_modules()
    n_local, n = h_rows.shape
    mat = PETSc.Mat().createAIJ(size=((n_local, n), (n_local, n)), comm=comm,
                                csr=(h_rows.indptr.astype(PETSc.IntType), h_rows.indices.astype(PETSc.IntType),
                                     h_rows.data))
    mat.assemble()
    x_arr, y_arr = np.zeros(n_local), np.zeros(n_local)
    x = PETSc.Vec().createWithArray(x_arr, size=(n_local, n), comm=comm)
    y = PETSc.Vec().createWithArray(y_arr, size=(n_local, n), comm=comm)

    def matvec(v):
        x_arr[:] = v
        mat.mult(x, y)
        return y_arr.copy()

    def destroy():
        x.destroy()
        y.destroy()
        mat.destroy()

    return matvec, destroy

"""PETSc/SLEPc start-up and the distributed stiffness of a box (private).

Each rank assembles only the rows of its own bead range (:meth:`FinalizedBox.rows`) and hands
them to ``MatCreateMPIAIJWithArrays``-style construction (``createAIJ(csr=...)``): the global
matrix never exists on any one rank.
"""
from __future__ import annotations

from ..solvers._slepc import petsc_modules as _solver_petsc_modules

__all__ = ["petsc_modules", "distributed_matrix", "LocalRows"]

INSTALL_HINT = ("the distributed finite-sample solver needs petsc4py and slepc4py built with real scalars and "
                "MUMPS (Debian: python3-petsc4py-real python3-slepc4py-real; see scripts/setup.sh)")


def petsc_modules():
    """``(PETSc, SLEPc)``, initialised (the slepc backend's start-up, with this solver's install hint)."""
    return _solver_petsc_modules(INSTALL_HINT)


class LocalRows:
    """The rows a rank owns: bead range, scipy CSR of its rows of H, and the PETSc matrix built from them.

    Attributes
    ----------
    first_bead, end_bead : int
    rows : scipy.sparse.csr_matrix, shape=(6 n_local, n_dof)
        Mass-scaled real-gauge rows (kept: residuals and norms use them).
    A : petsc4py.PETSc.Mat
        The distributed MPIAIJ (SEQAIJ on one rank) matrix ``H``.
    """

    def __init__(self, box, comm):
        PETSc, _ = petsc_modules()
        rank, size = comm.getRank(), comm.getSize()
        self.first_bead, self.end_bead = box.bead_range(rank, size)
        self.rows = box.rows(self.first_bead, self.end_bead, mass_scaled=True)
        n_local, n = self.rows.shape
        self.first_dof, self.end_dof = 6 * self.first_bead, 6 * self.end_bead
        A = PETSc.Mat().createAIJ(size=((n_local, n), (n_local, n)), comm=comm,
                                  csr=(self.rows.indptr.astype(PETSc.IntType),
                                       self.rows.indices.astype(PETSc.IntType), self.rows.data))
        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        A.assemble()
        self.A = A
        self.comm = comm

    @property
    def n_local_dof(self) -> int:
        return self.end_dof - self.first_dof

    def destroy(self) -> None:
        self.A.destroy()


def distributed_matrix(box, comm=None) -> LocalRows:
    """Assemble ``H = M^-1/2 K M^-1/2`` of a finalized box over ``comm`` (default ``PETSc.COMM_WORLD``)."""
    PETSc, _ = petsc_modules()
    return LocalRows(box, comm if comm is not None else PETSc.COMM_WORLD)

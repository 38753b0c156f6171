"""PETSc/SLEPc start-up and the distributed stiffness of a box (private).

Each rank assembles only the rows of its own bead range (:meth:`FinalizedBox.rows`) and hands
them to ``MatCreateMPIAIJWithArrays``-style construction (``createAIJ(csr=...)``): the global
matrix never exists on any one rank.
"""
from __future__ import annotations

from ..solvers._slepc import petsc_modules as _solver_petsc_modules

__all__ = ["petsc_modules", "distributed_matrix", "sector_matrix", "LocalRows", "SectorRows"]

INSTALL_HINT = ("the distributed finite-sample solver needs petsc4py and slepc4py built with real scalars and "
                "MUMPS (Debian: python3-petsc4py-real python3-slepc4py-real; see scripts/setup.sh)")


_MODULES = []


def petsc_modules():
    """``(PETSc, SLEPc)``, initialised (the slepc backend's start-up, with this solver's install hint; once
    per process: each start-up call costs ~20 ms)."""
    if not _MODULES:
        _MODULES.append(_solver_petsc_modules(INSTALL_HINT))
    return _MODULES[0]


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


class SectorRows:
    """The rows a rank owns of a matrix given by local CSR rows: ``first_row``, ``n`` (global order),
    ``rows`` (scipy CSR, shape=(n_local, n)) and the PETSc matrix ``A`` built from them."""

    def __init__(self, rows, first_row: int, comm):
        PETSc, _ = petsc_modules()
        self.rows = rows.tocsr()
        self.first_row = int(first_row)
        n_local, self.n = self.rows.shape
        A = PETSc.Mat().createAIJ(size=((n_local, self.n), (n_local, self.n)), comm=comm,
                                  csr=(self.rows.indptr.astype(PETSc.IntType),
                                       self.rows.indices.astype(PETSc.IntType), self.rows.data))
        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        A.assemble()
        self.A = A

    def destroy(self) -> None:
        self.A.destroy()


def sector_matrix(box, basis, comm, *, box_rows=None) -> SectorRows:
    """This rank's rows of ``B^T H B`` for a sector basis ``B`` (CSR, shape=(n_dof, n_s)), or of ``H``
    itself (``basis`` None: the rank's bead range, with ``box_rows`` its rows if already built).

    A sector's rows are split evenly over the ranks; each rank assembles the rows of H of exactly the
    beads its basis columns touch (:meth:`FinalizedBox.bead_rows`), so no rank holds the whole matrix.
    """
    rank, size = comm.getRank(), comm.getSize()
    if basis is None:
        first_bead, end_bead = box.bead_range(rank, size)
        rows = box_rows if box_rows is not None else box.rows(first_bead, end_bead, mass_scaled=True)
        return SectorRows(rows, 6 * first_bead, comm)
    import numpy as np

    n_s = basis.shape[1]
    r0, r1 = n_s * rank // size, n_s * (rank + 1) // size
    columns = basis[:, r0:r1].tocsc()
    dofs = np.unique(columns.indices)
    beads = np.unique(dofs // 6)
    if box_rows is not None and box_rows.shape[0] == box.n_dof and len(beads) == box.n_beads:
        h = box_rows  # one rank: every orbit is its own, and H is already built
    else:
        h = box.bead_rows(beads, mass_scaled=True)  # rows of the beads touched, shape=(6 len(beads), n_dof)
    bt = columns.T.tocsr()[:, (6 * beads[:, None] + np.arange(6)).ravel()]  # (r1 - r0, 6 len(beads))
    local = (bt @ h @ basis).tocsr()
    local.sum_duplicates()
    local.eliminate_zeros()
    return SectorRows(local, r0, comm)

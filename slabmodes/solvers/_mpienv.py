"""MPI start-up defaults, set before the first MPI_Init (mpi4py or petsc4py).

Open MPI probes every network transport it was built with (libfabric, UCX) at
MPI_Init: 0.2 s of every start-up here, a third of a 2-rank ``slabmodes path``
run's fixed cost.  When every rank is on this machine (or there is no launcher:
a singleton, as in a serial slepc run) the shared-memory path of the ``ob1``
PML is what would be chosen anyway, so it is named directly.  Multi-node runs,
other launchers and anything the user set (``OMPI_MCA_pml``, ``OMPI_MCA_mtl``)
are left alone; other MPI implementations ignore these variables.
"""
from __future__ import annotations

import os

__all__ = ["local_mpi_defaults"]

#: Launcher variables of multi-process runs that are not Open MPI's own mpiexec.
_OTHER_LAUNCHERS = ("PMI_SIZE", "PMIX_RANK", "SLURM_NTASKS", "MPI_LOCALNRANKS")


def local_mpi_defaults(environ=None) -> bool:
    """Name the shared-memory PML when all ranks are local; returns whether it did.

    Parameters
    ----------
    environ : mapping, optional
        The environment to edit (default ``os.environ``, read by MPI_Init in this process).
    """
    env = os.environ if environ is None else environ
    if "OMPI_MCA_pml" in env or "OMPI_MCA_mtl" in env:
        return False
    size, local = env.get("OMPI_COMM_WORLD_SIZE"), env.get("OMPI_COMM_WORLD_LOCAL_SIZE")
    if size is not None:
        single_node = local is not None and size == local
    else:
        single_node = not any(var in env for var in _OTHER_LAUNCHERS)
    if single_node:
        env["OMPI_MCA_pml"] = "ob1"
    return single_node

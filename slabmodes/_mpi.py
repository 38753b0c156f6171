"""MPI launch detection, start-up defaults and failure agreement: the one place that knows about mpiexec.

Launcher detection
    A process started by ``mpiexec``/``srun`` finds the launcher's variables in its
    environment.  mpi4py is imported only then: importing it initialises MPI,
    which costs time and may warn in a plain shell.

Start-up defaults
    Open MPI probes every network transport it was built with (libfabric, UCX) at
    MPI_Init: 0.2 s of every start-up here, a third of a 2-rank ``slabmodes path``
    run's fixed cost.  When every rank is on this machine (or there is no launcher:
    a singleton, as in a serial slepc run) the shared-memory path of the ``ob1``
    PML is what would be chosen anyway, so it is named directly.  Multi-node runs,
    other launchers and anything the user set (``OMPI_MCA_pml``, ``OMPI_MCA_mtl``)
    are left alone; other MPI implementations ignore these variables.

Failure agreement
    A rank that fails and leaves would let the others wait for ever in the next
    collective (a gather).  :func:`agree` is itself a collective: every rank
    passes its error (or None) and every rank raises if any failed, so the job
    ends on every rank with the same message.
"""
from __future__ import annotations

import os

__all__ = ["local_mpi_defaults", "launched_ranks", "launcher_rank", "world_communicator", "agree"]

#: Launcher variables of multi-process runs that are not Open MPI's own mpiexec.
_OTHER_LAUNCHERS = ("PMI_SIZE", "PMIX_RANK", "SLURM_NTASKS", "MPI_LOCALNRANKS")
#: Variables holding the number of ranks (Open MPI, MPICH/Intel PMI, MPICH hydra, Slurm).
_SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "MPI_LOCALNRANKS", "SLURM_NTASKS")
#: Variables only a launcher sets for the processes it starts (``SLURM_NTASKS`` is also set in a job script).
_STARTED_BY_A_LAUNCHER = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "MPI_LOCALNRANKS", "PMIX_RANK")
#: Variables holding this process's rank, same launchers (PMIx has a rank but no size variable).
_RANK_VARIABLES = ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK", "SLURM_PROCID")


def local_mpi_defaults(environ=None) -> bool:
    """Name the shared-memory PML when all ranks are local; returns whether it did.

    Parameters
    ----------
    environ : mapping, optional
        The environment to edit (default ``os.environ``, read by MPI_Init in this process).
    """
    env = os.environ if environ is None else environ
    local_ranks = env.get("OMPI_COMM_WORLD_LOCAL_SIZE", "")
    if local_ranks.isdigit() and int(local_ranks) > 1 and "OPENBLAS_NUM_THREADS" not in env:
        # PETSc's BLAS (OpenBLAS through Debian's alternatives) is loaded after this: one thread per
        # rank when several ranks share the node, or their threads fight over the cores.
        env["OPENBLAS_NUM_THREADS"] = "1"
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


def launched_ranks(environ=None) -> int | None:
    """Ranks a launcher started, from its environment: an int, 0 if launched with an unknown size, None if not.

    Parameters
    ----------
    environ : mapping, optional
        Default ``os.environ``.
    """
    env = os.environ if environ is None else environ
    for var in _SIZE_VARIABLES:
        if env.get(var, "").isdigit():
            return int(env[var])
    return 0 if "PMIX_RANK" in env else None


def launcher_rank(environ=None) -> int:
    """This process's rank from the launcher's environment (0 without a launcher); MPI is not initialised."""
    env = os.environ if environ is None else environ
    for var in _RANK_VARIABLES:
        if env.get(var, "").isdigit():
            return int(env[var])
    return 0


def world_communicator(comm="auto"):
    """The MPI communicator to split work over, or None for a serial run.

    ``"auto"`` returns ``mpi4py.MPI.COMM_WORLD`` only when the process was started by
    ``mpiexec``/``srun`` with more than one rank (mpi4py is not even imported otherwise);
    a communicator is returned if it has more than one rank.
    """
    if comm is None:
        return None
    if isinstance(comm, str):
        if comm != "auto":
            from .errors import ParameterError

            raise ParameterError(f"comm must be 'auto', None or an mpi4py communicator, got {comm!r}")
        size = launched_ranks()
        if size is None or size == 1:
            return None
        local_mpi_defaults()
        try:
            from mpi4py import MPI
        except ImportError:
            if not any(var in os.environ for var in _STARTED_BY_A_LAUNCHER):
                return None  # only Slurm's allocation size: a plain process inside a job script, not srun
            from .errors import BackendUnavailableError

            raise BackendUnavailableError(f"started by an MPI launcher ({size or 'several'} ranks) but mpi4py is "
                                          "not installed: install mpi4py or run without mpiexec") from None
        comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


def _describe(error: BaseException) -> str:
    text = str(error).splitlines()[0] if str(error) else ""
    return text or type(error).__name__


def agree(comm, error: BaseException | None) -> None:
    """Collective error check: raise on every rank if any rank failed.

    Every rank of ``comm`` must call it at the same point, with the exception it
    caught (or None).  Without a communicator ``error`` is simply re-raised.

    Raises
    ------
    MPIRankError
        On every rank when some rank failed; the message is the first failed
        rank's.  Its ``silent`` is True except on rank 0, so a command line prints
        it once.  An interrupt (``KeyboardInterrupt``) is re-raised as itself on
        the rank it happened on.
    """
    if comm is None:
        if error is not None:
            raise error
        return
    reports = comm.allgather(None if error is None else _describe(error))
    failed = [(rank, text) for rank, text in enumerate(reports) if text is not None]
    if not failed:
        return
    if error is not None and not isinstance(error, Exception):
        raise error
    from .errors import MPIRankError

    rank, text = failed[0]
    raise MPIRankError(f"{text} (on MPI rank {rank} of {comm.Get_size()})", rank=rank,
                       silent=comm.Get_rank() != 0) from error

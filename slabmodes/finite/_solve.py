"""One entry point for the modes of a finite box: serial dense/scipy reference or distributed SLEPc (private)."""
from __future__ import annotations

import resource
import time

import numpy as np

from .._validate import choice, window as check_window
from ..assembly.box import Box, FinalizedBox
from ..errors import CertificationError, ParameterError
from ..solvers import solve_matrix
from ..units import KHZ, hz_to_omega2, omega2_to_hz
from ._result import FiniteModes
from ._shares import energy_shares, fix_cluster_bases

__all__ = ["solve_box", "FINITE_BACKENDS", "DENSE_MAX_DOF"]

#: ``"auto"``: dense LAPACK up to this many DOF (a few seconds), SLEPc with MUMPS above.
DENSE_MAX_DOF = 3000
FINITE_BACKENDS = ("auto", "dense", "scipy", "slepc")


def _finalized(box) -> FinalizedBox:
    if isinstance(box, Box):
        return box.finalized()
    if isinstance(box, FinalizedBox):
        return box
    raise ParameterError(f"box must be a Box or FinalizedBox, got {type(box).__name__}")


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MB (Linux ``ru_maxrss`` is in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def solve_box(box, window_khz, *, backend: str = "auto", vectors: bool = True, comm=None,
              **options) -> FiniteModes:
    """Every mode of a finite box with frequency in ``(f_min, f_max]`` kHz, with energy shares and residuals.

    Parameters
    ----------
    box : Box or FinalizedBox
    window_khz : (float, float)
        ``(f_min, f_max]`` in kHz.  An edge on an eigenvalue is decided by rounding: a box with no
        wall or fixed face has six rigid modes at 0, so give ``f_min`` slightly below 0 to include
        them and slightly above to exclude them (``f_min = 0`` counts an arbitrary subset).
    backend : {"auto", "dense", "scipy", "slepc"}
        ``dense``: LAPACK on the whole matrix (the reference; exact count).  ``scipy``: the
        project's serial sparse solver (:func:`slabmodes.solvers.solve_matrix`).  ``slepc``: the
        distributed PETSc matrix, MUMPS inertia count and SLEPc shift-invert/spectrum slicing,
        over ``comm`` (default ``PETSc.COMM_WORLD``: every rank of ``mpiexec`` calls this).
        ``auto`` (default): dense up to :data:`DENSE_MAX_DOF` DOF in a single process, else slepc.
    vectors : bool
        Keep the (local rows of the) eigenvectors in the result.
    comm : petsc4py communicator, optional
    **options
        ``slepc``: ``tol``, ``max_it``, ``max_shift_invert`` (see :func:`window_eigenpairs`).

    Returns
    -------
    FiniteModes
        Frequencies, counts, shares and residuals are the same on every rank.
    """
    fbox = _finalized(box)
    choice("backend", backend, FINITE_BACKENDS)
    window_khz = check_window("window", window_khz)
    if window_khz is None:
        raise ParameterError("solve_box needs a window (f_min, f_max) in kHz")
    window_hz = (window_khz[0] * KHZ, window_khz[1] * KHZ)
    unknown = set(options) - {"tol", "max_it", "max_shift_invert"}
    if unknown:
        raise ParameterError(f"unknown solve_box option(s): {', '.join(sorted(unknown))}")
    if backend == "auto":
        several = comm is not None and comm.getSize() > 1
        backend = "dense" if fbox.n_dof <= DENSE_MAX_DOF and not several else "slepc"
    t0 = time.perf_counter()
    if backend == "slepc":
        return _slepc(fbox, window_hz, vectors, comm, t0, **options)
    if options:
        raise ParameterError(f"option(s) {', '.join(sorted(options))} apply to the slepc backend only")
    return _serial(fbox, window_hz, vectors, backend, t0)


def _serial(fbox, window_hz, vectors, backend, t0) -> FiniteModes:
    K = fbox.stiffness()
    t_assembly = time.perf_counter() - t0
    f, x, res, count, info = solve_matrix(K, fbox.mass_diagonal, window_hz, vectors=True, backend=backend)
    if len(f) != count:
        raise CertificationError(f"{backend} solve returned {len(f)} modes for a certified count of {count}",
                                 found=len(f), expected=count)
    y = x * np.sqrt(fbox.mass_diagonal)[:, None]
    regions = fbox.regions()
    y, cluster = fix_cluster_bases(hz_to_omega2(f), y, regions.get("top"))
    shares = energy_shares(y, regions)
    info = {**info, "ranks": 1, "assembly_seconds": t_assembly, "seconds": time.perf_counter() - t0,
            "peak_rss_mb": peak_rss_mb(), "n_dof": fbox.n_dof}
    q = fbox.to_physical(y) if vectors else None
    return FiniteModes(box=fbox.description, frequencies_hz=np.asarray(f), residuals=np.asarray(res),
                       certified_count=int(count), shares=shares, cluster=cluster, backend=backend,
                       window_hz=window_hz, vectors=q, first_bead=0, end_bead=fbox.n_beads, info=info)


def _slepc(fbox, window_hz, vectors, comm, t0, **options) -> FiniteModes:
    from ._eigs import window_eigenpairs
    from ._petsc import distributed_matrix, petsc_modules

    PETSc, _ = petsc_modules()
    comm = comm if comm is not None else PETSc.COMM_WORLD
    mpi = comm.tompi4py()

    def allreduce(a):
        return mpi.allreduce(a) if comm.getSize() > 1 else a

    local = distributed_matrix(fbox, comm)
    t_assembly = time.perf_counter() - t0
    try:
        found = window_eigenpairs(local.A, tuple(hz_to_omega2(window_hz)), comm=comm, **options)
        res = _residuals(local, fbox, found.omega2, found.local_vectors, mpi)
    finally:
        local.destroy()
    beads = slice(local.first_bead, local.end_bead)
    regions = fbox.regions(beads)
    y, cluster = fix_cluster_bases(found.omega2, found.local_vectors, regions.get("top"), allreduce)
    shares = energy_shares(y, regions, allreduce)
    rss = peak_rss_mb()
    info = {**found.info, "assembly_seconds": t_assembly, "seconds": time.perf_counter() - t0,
            "peak_rss_mb": rss, "peak_rss_mb_per_rank": mpi.allgather(rss) if comm.getSize() > 1 else [rss],
            "n_dof": fbox.n_dof, "local_beads": (local.first_bead, local.end_bead)}
    q = fbox.to_physical(y) if vectors else None
    return FiniteModes(box=fbox.description, frequencies_hz=omega2_to_hz(found.omega2), residuals=res,
                       certified_count=found.count, shares=shares, cluster=cluster, backend="slepc",
                       window_hz=window_hz, vectors=q, first_bead=local.first_bead, end_bead=local.end_bead,
                       info=info)


def _residuals(local, fbox, omega2, y, mpi) -> np.ndarray:
    """``||K x - w M x|| / (||K||_1 ||x||)`` of distributed pairs, from H, without forming K (collective)."""
    from mpi4py import MPI

    m = len(omega2)
    sq_bead = np.sqrt(fbox.bead_mass)
    rows = local.rows
    # Row sums of |K| = sqrt(m_i) sum_j |H_ij| sqrt(m_j); every bead has the same six masses.
    abs_rows = abs(rows)
    abs_rows.data *= sq_bead[rows.indices % 6]
    sq_local = np.tile(sq_bead, local.n_local_dof // 6)
    local_norm = float(np.max(sq_local * np.asarray(abs_rows.sum(axis=1)).ravel())) if rows.shape[0] else 0.0
    norm_k = mpi.allreduce(local_norm, op=MPI.MAX)
    if m == 0:
        return np.zeros(0)
    x, r = local.A.createVecs()
    out = np.zeros((2, m))
    for j in range(m):
        x.setArray(y[:, j])
        local.A.mult(x, r)
        diff = sq_local * (r.getArray() - omega2[j] * y[:, j])
        out[0, j] = diff @ diff
        out[1, j] = np.sum((y[:, j] / sq_local) ** 2)
    x.destroy()
    r.destroy()
    out = mpi.allreduce(out)
    return np.sqrt(out[0]) / (norm_k * np.sqrt(out[1]))

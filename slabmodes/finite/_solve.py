"""One entry point for the modes of a finite box: serial dense/scipy reference or distributed SLEPc (private)."""
from __future__ import annotations

import resource
import time
from dataclasses import dataclass

import numpy as np

from .._validate import choice, window as check_window
from ..assembly.box import Box, FinalizedBox
from ..errors import CertificationError, ConvergenceError, ParameterError
from ..solvers import solve_matrix
from ..units import KHZ, hz_to_omega2, omega2_to_hz
from ._result import FiniteModes
from ._shares import clusters, energy_shares, fix_cluster_bases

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


#: Peak bytes per DOF of assembling a box's rows (COO triplets, then CSR: 3.9 kB measured on 82 944 DOF).
ASSEMBLY_BYTES_PER_DOF = 4.0e3
#: Bytes per entry of a dense LAPACK solve (the matrix, its copy inside eigh, the eigenvectors).
DENSE_BYTES_PER_ENTRY = 24


def memory_estimate(fbox, backend: str, ranks: int = 1) -> dict:
    """What a solve of ``fbox`` needs before anything large is allocated, in bytes per rank.

    ``assembly``: the rows of H (:data:`ASSEMBLY_BYTES_PER_DOF`); ``front``: a lower bound of the
    factor, the dense front of the first nested-dissection separator (a plane across the longest
    side: ``3 d1 d2`` DOF for the two shorter sides ``d1, d2`` in planes, ``s^2 / 2`` entries), which
    MUMPS's analysis then replaces by its own estimate; ``dense``: LAPACK on the whole matrix.
    """
    d1, d2, _ = sorted(fbox.size)
    front = 3.0 * d1 * d2
    out = {"assembly": ASSEMBLY_BYTES_PER_DOF * fbox.n_dof / ranks, "front": 8.0 * front * front / 2 / ranks}
    if backend in ("dense", "scipy"):
        out["dense"] = DENSE_BYTES_PER_ENTRY * float(fbox.n_dof) ** 2 if backend == "dense" else 0.0
    return out


def check_box_fits(fbox, backend: str, ranks: int = 1) -> None:
    """Refuse a box whose solve cannot fit in memory, before assembling it (ParameterError naming both numbers)."""
    from .._memory import available_bytes

    need = memory_estimate(fbox, backend, ranks)
    have = available_bytes()
    what = f"a {' x '.join(map(str, fbox.size))} box ({fbox.n_dof} DOF)"
    if need.get("dense", 0.0) > have:
        raise ParameterError(f"{what}: dense LAPACK needs about {need['dense'] / 1e9:.3g} GB ({fbox.n_dof}^2 entries) but "
                             f"{have / 1e9:.3g} GB are available; use backend='slepc'")
    if max(need["assembly"], need["front"]) > have:
        raise ParameterError(f"{what}: its matrix needs about {need['assembly'] / 1e9:.3g} GB to assemble and its "
                             f"factor at least {need['front'] / 1e9:.3g} GB (the first separator's dense front) per rank, "
                             f"but {have / 1e9:.3g} GB are available")


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MB (Linux ``ru_maxrss`` is in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def solve_box(box, window_khz, *, backend: str = "auto", vectors: bool = True, comm=None, sectors: bool = True,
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
        distributed PETSc matrix of every symmetry sector, MUMPS LDL^T inertia at the window edges and
        block Lanczos on one MUMPS shift-invert factor inside (:mod:`._eigs`), over ``comm``
        (default ``PETSc.COMM_WORLD``: every rank of ``mpiexec`` calls this).
        ``auto`` (default): dense up to :data:`DENSE_MAX_DOF` DOF in a single process, else slepc.
    vectors : bool
        Keep the (local rows of the) eigenvectors in the result.
    comm : petsc4py communicator, optional
    sectors : bool
        ``slepc``: split a mirror-symmetric box into its exact symmetry sectors, each factored on its
        own (:mod:`._sectors`; default True); the sector of every mode is ``FiniteModes.sectors``.
    **options
        ``slepc``: ``rtol``, ``block``, ``max_slice_modes``, ``ordering`` (see
        :func:`~slabmodes.finite._eigs.window_eigenpairs`).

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
    unknown = set(options) - {"rtol", "block", "max_slice_modes", "ordering"}
    if unknown:
        raise ParameterError(f"unknown solve_box option(s): {', '.join(sorted(unknown))}")
    if backend == "auto":
        several = comm is not None and comm.getSize() > 1
        backend = "dense" if fbox.n_dof <= DENSE_MAX_DOF and not several else "slepc"
    check_box_fits(fbox, backend, 1 if comm is None else comm.getSize())
    t0 = time.perf_counter()
    if backend == "slepc":
        return _slepc(fbox, window_hz, vectors, comm, t0, sectors=bool(sectors), **options)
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


def _slepc(fbox, window_hz, vectors, comm, t0, sectors=True, **options) -> FiniteModes:
    from ._petsc import petsc_modules
    from ._sectors import Sector, box_sectors

    PETSc, _ = petsc_modules()
    comm = comm if comm is not None else PETSc.COMM_WORLD
    mpi = comm.tompi4py()
    rank, size = comm.getRank(), comm.getSize()

    def allreduce(a):
        return mpi.allreduce(a) if size > 1 else a

    def allgather_rows(y):
        return np.vstack(mpi.allgather(y)) if size > 1 else y

    first_bead, end_bead = fbox.bead_range(rank, size)
    own = slice(6 * first_bead, 6 * end_bead)
    box_rows = fbox.rows(first_bead, end_bead, mass_scaled=True)
    parts = box_sectors(fbox) if sectors else [Sector("whole", None)]
    t_assembly = time.perf_counter() - t0
    window_omega2 = tuple(hz_to_omega2(window_hz))
    if 1 < size <= len(parts):  # whole sectors per rank; with more ranks than sectors, each over all ranks
        blocks = _sectors_over_ranks(fbox, parts, window_omega2, comm, options)
    else:
        blocks = [b for part in parts
                  for b in _sector_blocks(fbox, part, window_omega2, comm, box_rows, own, allreduce, allgather_rows,
                                          options)]
    omega2 = [b.omega2 for b in blocks]
    local_y = [b.vectors for b in blocks]
    labels = [b.label for b in blocks for _ in b.omega2]
    sector_stats = [b.stats for b in blocks if b.stats is not None]
    # Each sector's pairs number exactly its inertia count (window_eigenpairs raises otherwise); a copy
    # (the d-image of x+y-) has the same count.
    count = sum(st["count"] * (1 + len(st["copies"])) for st in sector_stats)
    omega2 = np.concatenate(omega2) if omega2 else np.zeros(0)
    order = np.argsort(omega2, kind="stable")
    omega2 = omega2[order]
    y = np.hstack(local_y)[:, order] if local_y else np.zeros((box_rows.shape[0], 0))
    labels = np.array(labels, dtype=object)[order].astype(str) if labels else np.zeros(0, dtype=str)
    res = _residuals(box_rows, fbox, omega2, y, first_bead, allreduce, allgather_rows, mpi)
    regions = fbox.regions(slice(first_bead, end_bead))
    shares = energy_shares(y, regions, allreduce)
    rss = peak_rss_mb()
    info = {"ranks": size, "method": sector_stats[0]["method"] if sector_stats else "",
            "factorization": sector_stats[0].get("factorization") if sector_stats else "",
            "sectors": sector_stats, "factorizations": sum(st.get("factorizations", 0) for st in sector_stats),
            "rhs": sum(st.get("rhs", 0) for st in sector_stats),
            "eigensolve_seconds": sum(st.get("eigensolve_seconds", 0.0) for st in sector_stats),
            "assembly_seconds": t_assembly + sum(st["assembly_seconds"] for st in sector_stats),
            "seconds": time.perf_counter() - t0, "peak_rss_mb": rss,
            "peak_rss_mb_per_rank": mpi.allgather(rss) if size > 1 else [rss], "n_dof": fbox.n_dof,
            "local_beads": (first_bead, end_bead)}
    q = fbox.to_physical(y) if vectors else None
    return FiniteModes(box=fbox.description, frequencies_hz=omega2_to_hz(omega2), residuals=res,
                       certified_count=count, shares=shares, cluster=clusters(omega2), backend="slepc",
                       window_hz=window_hz, vectors=q, first_bead=first_bead, end_bead=end_bead, info=info,
                       sectors=labels)


@dataclass(frozen=True)
class _SectorModes:
    """The modes of one sector (or of its copy): ``label``, ``omega2`` (m,), ``vectors`` (this rank's rows of
    the box, 6 n_local x m), ``stats`` (the sector's solver statistics; None on a copy)."""

    label: str
    omega2: np.ndarray
    vectors: np.ndarray
    stats: dict | None


def _sector_blocks(fbox, part, window_omega2, comm, box_rows, own, allreduce, allgather_rows, options):
    """Solve one sector over ``comm`` (each rank its rows): a :class:`_SectorModes` for the sector and one
    for each of its copies."""
    from ._eigs import window_eigenpairs
    from ._petsc import sector_matrix

    serial = comm.getSize() == 1
    t1, cpu1 = time.perf_counter(), time.process_time()
    local = sector_matrix(fbox, part.basis, comm, box_rows=box_rows)
    t_sector_assembly = time.perf_counter() - t1
    try:
        found = window_eigenpairs(local.A, window_omega2, first_row=local.first_row, rows=local.rows if serial else None,
                                  groups=(np.arange(local.n) // 6) if part.basis is None else part.groups, **options)
    finally:
        local.destroy()
    stats = {"sector": part.label, "n_dof": local.n, "count": found.certified_count,
             "copies": [label for label, _ in part.copies], "rank": None,
             "assembly_seconds": t_sector_assembly, **found.stats,
             "cpu_seconds": time.process_time() - cpu1}  # this process, sector matrix to pairs
    if part.basis is None:
        images = [found.vectors]
        first_bead = own.start // 6
        regions = fbox.regions(slice(first_bead, first_bead + found.vectors.shape[0] // 6))
    else:
        full = allgather_rows(found.vectors)  # the sector's vectors, every row (n_s x m)
        box_vectors = part.basis @ full
        images = [box_vectors[own]] + [(op @ box_vectors)[own] for _, op in part.copies]
        regions = fbox.regions(slice(own.start // 6, own.stop // 6))
    out = []
    for i, ((label, _), y) in enumerate(zip([(part.label, None)] + list(part.copies), images)):
        # Degenerate clusters are rotated inside the sector: the vectors keep their symmetry.
        y, _ = fix_cluster_bases(found.omega2, y, regions.get("top"), allreduce)
        out.append(_SectorModes(label, found.omega2, y, stats if i == 0 else None))
    return out


def _sectors_over_ranks(fbox, parts, window_omega2, comm, options):
    """Several ranks and several sectors: each rank solves whole sectors alone (one process each, METIS),
    then every rank receives its rows of every mode.  Sectors are independent, so nothing is
    communicated while they are solved (the per-step reductions of a distributed Lanczos dominated
    2-rank runs on a loaded machine).  Sectors go to ranks by decreasing DOF^2, to the least loaded."""
    from ._petsc import petsc_modules

    PETSc, _ = petsc_modules()
    mpi = comm.tompi4py()
    rank, size = comm.getRank(), comm.getSize()
    load, owner = [0.0] * size, [0] * len(parts)
    for i in sorted(range(len(parts)), key=lambda i: -parts[i].n_dof):
        owner[i] = int(np.argmin(load))
        load[owner[i]] += float(parts[i].n_dof) ** 2
    whole_rows = None
    mine, error = {}, None
    try:
        for i, part in enumerate(parts):
            if owner[i] != rank:
                continue
            if whole_rows is None:
                whole_rows = fbox.rows(0, fbox.n_beads, mass_scaled=True)
            mine[i] = _sector_blocks(fbox, part, window_omega2, PETSc.COMM_SELF, whole_rows, slice(0, fbox.n_dof),
                                     lambda a: a, lambda y: y, options)
            mine[i][0].stats["rank"] = rank  # which rank solved it (alone)
    except Exception as exc:  # every rank must learn of it before the exchange below, or it waits forever
        error = exc
    errors = mpi.allgather(None if error is None else f"{type(error).__name__}: {error}")
    if error is not None:
        raise error
    failed = [(r, e) for r, e in enumerate(errors) if e is not None]
    if failed:
        from ..solvers._window import WindowResult

        raise ConvergenceError(f"finite solver: rank {failed[0][0]} failed on its sectors ({failed[0][1]})",
                               partial=WindowResult.empty(0, True, 0, {"failed_rank": failed[0][0]}))
    ranges = [fbox.bead_range(r, size) for r in range(size)]
    outgoing = [{i: [_SectorModes(m.label, m.omega2, m.vectors[6 * a:6 * b], m.stats) for m in blocks]
                 for i, blocks in mine.items()} for a, b in ranges]
    received = {}
    for part_blocks in mpi.alltoall(outgoing):
        received.update(part_blocks)
    return [b for i in range(len(parts)) for b in received[i]]


#: Modes per batch of the residual products (bounds the gathered vectors' memory).
RESIDUAL_BATCH = 16


def _residuals(box_rows, fbox, omega2, y, first_bead, allreduce, allgather_rows, mpi) -> np.ndarray:
    """``||K x - w M x|| / (||K||_1 ||x||)`` of distributed pairs, from this rank's rows of H (collective)."""
    from mpi4py import MPI

    m = len(omega2)
    sq_bead = np.sqrt(fbox.bead_mass)
    # Row sums of |K| = sqrt(m_i) sum_j |H_ij| sqrt(m_j); every bead has the same six masses.
    abs_rows = abs(box_rows)
    abs_rows.data *= sq_bead[abs_rows.indices % 6]
    sq_local = np.tile(sq_bead, box_rows.shape[0] // 6)
    local_norm = float(np.max(sq_local * np.asarray(abs_rows.sum(axis=1)).ravel())) if box_rows.shape[0] else 0.0
    norm_k = mpi.allreduce(local_norm, op=MPI.MAX) if mpi.Get_size() > 1 else local_norm
    out = np.zeros((2, m))
    for j0 in range(0, m, RESIDUAL_BATCH):
        cols = slice(j0, min(m, j0 + RESIDUAL_BATCH))
        full = allgather_rows(y[:, cols])
        diff = sq_local[:, None] * (box_rows @ full - omega2[cols][None, :] * y[:, cols])
        out[0, cols] = np.einsum("ij,ij->j", diff, diff)
        out[1, cols] = np.einsum("ij,ij->j", y[:, cols] / sq_local[:, None], y[:, cols] / sq_local[:, None])
    out = allreduce(out)
    return np.sqrt(out[0]) / (norm_k * np.sqrt(out[1])) if m else np.zeros(0)

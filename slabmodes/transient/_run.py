"""``simulate``: a sample, a source, a recording -> a TransientResult (private).

Order of work: validate everything and estimate the memory (refused up front), assemble this rank's
rows of H, estimate the stability limit (Lanczos), build ``A' = 2 I - dt^2 H`` (H is dropped), run the
loop, gather the record, Fourier-transform the recorded line.
"""
from __future__ import annotations

import math
import resource
import time

import numpy as np

from .._validate import real_number
from ..errors import ParameterError
from ._damping import Damping
from ._integrator import integrate
from ._operator import PetscOperator, SerialOperator, step_matrix
from ._recording import Recording, check_fits, memory_estimate
from ._result import COMPONENT_NAMES, TransientResult
from ._sample import TransientSample
from ._source import LineSource
from ._spectrum import space_time_spectrum
from ._stability import SAFETY_FACTOR, stability_limit

__all__ = ["simulate", "NNZ_PER_ROW_BOUND"]

#: Up-front memory estimates assume this many nonzeros per row of H: the FCC contact blocks leave
#: 33-34 per row in a box interior (docs/model.md §2; measured, MEASUREMENTS of the project), a slab 18.
NNZ_PER_ROW_BOUND = 36
#: Beads whose rows are assembled first for a lower bound of lambda_max (their diagonal entries).
PROBE_BEADS = 64


def _rounded_down(x: float, digits: int = 4) -> float:
    """``x`` rounded down to ``digits`` significant digits: the same dt whatever the rank layout's rounding."""
    e = math.floor(math.log10(x)) - digits + 1
    return float(f"{math.floor(x / 10.0**e) * 10.0**e:.{digits}g}")  # 1.471e-06, not 1.4710000000000002e-06


def simulate(sample: TransientSample, source: LineSource, duration_s: float, *, dt_s: float | None = None,
             recording: Recording | None = None, damping: Damping | None = None, snapshots: int = 0,
             fft_component: str = "uz", fft_window: str = "hann", fft_pad: int = 2, comm=None,
             progress=None) -> TransientResult:
    """Integrate ``M u'' + C u' + K u = f(t)`` from rest by central differences.

    Parameters
    ----------
    sample : TransientSample
        :func:`box_sample`, :func:`ribbon_sample` or :func:`slab_sample`.
    source : LineSource
    duration_s : float
        Simulated time (s), > 0; the run takes ``ceil(duration / dt)`` steps.
    dt_s : float or None
        Time step (s); None: the stable default (safety factor times the Lanczos limit, rounded down
        to 4 digits).  A dt above the limit is refused with the limit.
    recording : Recording
        Default: the top layer's line along x, every step.
    damping : Damping or None
    snapshots : int
        Whole-field snapshots at evenly spaced times (for VTU series), default 0.
    fft_component : str
        Recorded component whose space-time FFT is the dispersion (default "uz").
    fft_window : {"hann", "none"}
    fft_pad : int
        Zero padding: to ``fft_pad`` times the next power of two in t and x (default 2).
    comm : petsc4py communicator or None
        None: serial (scipy CSR).  A communicator: every rank assembles its rows of a PETSc MPIAIJ
        matrix and integrates its DOFs; every rank returns the full record (snapshots on rank 0).
    progress : callable(done_steps, total_steps), optional

    Returns
    -------
    TransientResult
    """
    if not isinstance(sample, TransientSample):
        raise ParameterError(f"sample must be a TransientSample (box_sample, ribbon_sample, slab_sample), got {sample!r}")
    if not isinstance(source, LineSource):
        raise ParameterError(f"source must be a LineSource, got {source!r}")
    duration_s = real_number("duration (s)", duration_s, positive=True)
    recording = Recording() if recording is None else recording
    damping = Damping() if damping is None else damping
    if fft_component not in COMPONENT_NAMES:
        raise ParameterError(f"FFT component must be one of {', '.join(COMPONENT_NAMES)}; got {fft_component!r}")
    snapshots = int(snapshots)
    if snapshots < 0:
        raise ParameterError(f"snapshots must be >= 0, got {snapshots}")
    if dt_s is not None:
        dt_s = real_number("time step dt (s)", dt_s, positive=True)
    t_start = time.perf_counter()
    src_dofs, src_force = source.spatial_profile(sample)  # names a bad layer/aperture/k before any work
    rec_beads = recording.beads(sample)
    rec_dofs = (6 * rec_beads[:, None] + np.arange(6)[None, :]).ravel()

    # Memory, up front, before the matrix is assembled: with the default dt the step count is bounded
    # from below through a diagonal entry of H (a Rayleigh quotient, so <= lambda_max) of a few beads.
    def estimate(dt):
        steps = int(math.ceil(duration_s / dt))
        est = memory_estimate(sample.n_dof, NNZ_PER_ROW_BOUND * sample.n_dof, len(rec_dofs),
                              recording.n_samples(steps, dt), snapshots_dof=snapshots * sample.n_dof)
        est["matrix_bytes"] *= 2  # H and A' coexist while A' is built
        est["total_bytes"] += est["matrix_bytes"] / 2
        return steps, est

    what = f"a run of {duration_s * 1e3:g} ms recording {len(rec_beads)} beads every {recording.every} steps"
    if dt_s is None:
        middle = sample.n_beads // 2
        probe = sample.rows(middle, min(middle + PROBE_BEADS, sample.n_beads))
        diagonal = probe[np.arange(probe.shape[0]), 6 * middle + np.arange(probe.shape[0])]
        lambda_lower = float(np.max(diagonal))
        if lambda_lower > 0:
            steps_lower, est = estimate(SAFETY_FACTOR * 2.0 / np.sqrt(lambda_lower))
            check_fits(est, f"{what} (at least {steps_lower} steps)")
    else:
        check_fits(estimate(dt_s)[1], what)
    distributed = comm is not None
    rank, size = (comm.getRank(), comm.getSize()) if distributed else (0, 1)
    first_bead, end_bead = sample.bead_range(rank, size)
    first_dof, end_dof = 6 * first_bead, 6 * end_bead
    t0 = time.perf_counter()
    h_rows = sample.rows(first_bead, end_bead)
    assembly_seconds = time.perf_counter() - t0
    t0 = time.perf_counter()
    if distributed:
        from ._operator import petsc_matvec

        matvec, destroy = petsc_matvec(h_rows, comm)
        mpi = comm.tompi4py()
        from mpi4py import MPI

        limit = stability_limit(h_rows, matvec=matvec, dot=lambda a, b: mpi.allreduce(float(a @ b), op=MPI.SUM),
                                first_row=first_dof, n_global=sample.n_dof,
                                allreduce_max=lambda x: mpi.allreduce(x, op=MPI.MAX))
        destroy()
    else:
        limit = stability_limit(h_rows)
    stability_seconds = time.perf_counter() - t0
    if dt_s is None:
        dt_s = _rounded_down(limit.dt_s)
    else:
        limit.check(dt_s)
    steps, est = estimate(dt_s)
    check_fits(est, f"{what} ({steps} steps of {dt_s * 1e6:.4g} us)")
    a_rows = step_matrix(h_rows, dt_s, first_dof)
    nnz_h = h_rows.nnz
    del h_rows
    op = PetscOperator(a_rows, first_dof, comm) if distributed else SerialOperator(a_rows)
    if distributed:
        del a_rows
    nnz = op.reduce_sum(nnz_h)

    def local(dofs):
        inside = (dofs >= first_dof) & (dofs < end_dof)
        return inside, dofs[inside] - first_dof

    src_in, src_local = local(src_dofs)
    rec_in, rec_local = local(rec_dofs)
    c = damping.rates(sample, np.arange(first_bead, end_bead), dt_s) if damping.active else None
    snap_steps = (np.unique(np.rint(np.linspace(0, steps, snapshots)).astype(np.int64)) if snapshots
                  else np.zeros(0, np.int64))
    report = None if progress is None else (lambda done: progress(done, steps))
    run = integrate(op, steps, dt_s, source_dofs=src_local, source_force=src_force[src_in],
                    profile=source.profile, damping=c, record_dofs=rec_local, record_every=recording.every,
                    record_start=recording.first_step(dt_s), snapshot_steps=snap_steps, progress=report)
    seconds = op.reduce_max(run.seconds)
    # Gather the record in global DOF order (ranks own contiguous DOF ranges in rank order).
    recorded = run.recorded
    snaps = run.snapshots
    if distributed:
        parts = op.mpi.allgather(recorded)
        recorded = np.concatenate(parts, axis=1)
        snap_parts = op.gather(snaps)
        snaps = np.concatenate(snap_parts, axis=1) if rank == 0 else None
    op.destroy()
    inv_sqrt_m = np.tile(1.0 / np.sqrt(sample.bead_mass), len(rec_beads))
    field = (recorded * inv_sqrt_m[None, :]).reshape(len(recorded), len(rec_beads), 6)
    if snaps is not None and len(snap_steps):
        snaps = (snaps * np.tile(1.0 / np.sqrt(sample.bead_mass), sample.n_beads)[None, :]).reshape(
            len(snap_steps), sample.n_beads, 6)
    else:
        snaps = None
    time_s = dt_s * (recording.first_step(dt_s) + recording.every * np.arange(len(field)))
    ci = COMPONENT_NAMES.index(fft_component)
    if sample.kind == "slab":
        disp = space_time_spectrum(field[:, :1, ci] if len(rec_beads) == 1 else field[:, :, ci].sum(axis=1)[:, None],
                                   dt_s * recording.every, None, window=fft_window, pad=fft_pad,
                                   k_pi_over_a=sample.k_pi_over_a[0], scheme_dt_s=dt_s)
    elif recording.what == "line":
        x_over_a = 0.5 * sample.bead_coordinates(rec_beads)[:, 0]
        disp = space_time_spectrum(field[:, :, ci], dt_s * recording.every, x_over_a, window=fft_window, pad=fft_pad,
                                   scheme_dt_s=dt_s)
    else:  # a layer or everything: the line of the recorded layer at the middle of y is the FFT's
        line = Recording("line", recording.recorded_layer(sample) if recording.what == "layer" else None).beads(sample)
        pick = np.searchsorted(rec_beads, line)
        x_over_a = 0.5 * sample.bead_coordinates(line)[:, 0]
        disp = space_time_spectrum(field[:, pick, ci], dt_s * recording.every, x_over_a, window=fft_window,
                                   pad=fft_pad, scheme_dt_s=dt_s)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
    peak = op.reduce_sum(rss) if distributed else rss
    timing = {"seconds": seconds, "steps_per_s": steps / seconds if seconds > 0 else float("inf"),
              "cpu_seconds": op.reduce_max(run.cpu_seconds) if distributed else run.cpu_seconds,
              "assembly_seconds": assembly_seconds, "stability_seconds": stability_seconds,
              "total_seconds": time.perf_counter() - t_start, "ranks": size, "dof": sample.n_dof, "nnz": int(nnz),
              "peak_rss_bytes": peak, "bytes_per_dof": peak / sample.n_dof,
              "planned_bytes": est["total_bytes"], "backend": "petsc" if distributed else "scipy"}
    e_time = dt_s * (run.energy_steps + 0.5)
    return TransientResult(time_s=time_s, recorded_beads=rec_beads, recorded_positions_m=sample.bead_positions(rec_beads),
                           recorded_field=field, energy_time_s=e_time, energy_j=run.energy, work_j=run.work,
                           dispersion=disp, dispersion_component=fft_component, dt_s=dt_s, steps=steps,
                           energy_drift=run.energy_drift, sample=sample.metadata, source=source.to_dict(),
                           recording=recording.to_dict(), damping=damping.to_dict(), stability=limit.to_dict(),
                           timing=timing, model=sample.metadata["model"],
                           snapshot_time_s=dt_s * snap_steps.astype(float), snapshots=snaps)

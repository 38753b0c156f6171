"""Batches over k∥: reused solver objects, batched inertia, progress on stderr, streaming, MPI.

The sparsity pattern of ``H(k∥)`` never changes, so the band-storage map (scipy)
or the PETSc matrix, KSP and MUMPS symbolic analysis (slepc) are built once and
refilled at every k∥.  The certified counts of all k-points come from one
batched block-inertia evaluation.  Results are handed out per k∥ as they are
finished (a generator and an ``on_result`` callback), so an interrupted batch
keeps what it did.

Under ``mpiexec -n P`` (detected from the environment) the k-points are dealt
round-robin to the ranks, each solving its own on a self communicator, and the
per-k records are gathered in k order: the result equals the serial one.  A
rank whose share fails says so before the gather (``slabmodes._mpi.agree``), and every
rank raises the same error instead of waiting for it.
"""
from __future__ import annotations

import inspect
import sys
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from ..assembly.energy import surface_weights
from ..units import KHZ, hz_to_omega2
from ._inertia import from_layer_blocks, window_counts
from ._interface import BLOCK_BACKENDS, SOLVER_CLASSES, solve
from .._mpi import agree, world_communicator
from ._result import Modes
from .._blas import blas_threads
from .._status import Progress
from ._window import apply_edge_rule

__all__ = ["iter_solve", "KRecord", "world_communicator"]

#: Inertia of at most this many k-points is evaluated in one vectorised call (bounds memory).
INERTIA_CHUNK = 256


@dataclass(frozen=True)
class KRecord:
    """What a batch keeps of the solve at one k∥ (no vectors: they stay on the rank that made them).

    Attributes
    ----------
    index : int
        Position of the k-point in the batch.
    modes : Modes
        With ``vectors=None``; frequencies, residuals, certified count, info.
    weight_top, weight_bottom : ndarray, shape=(n_modes,) or None
        Kinetic-energy share in the top / bottom ``surface_layers`` layers.
    """
    index: int
    modes: Modes
    weight_top: NDArray[np.float64] | None
    weight_bottom: NDArray[np.float64] | None


def _solver_for(backend: str, options: dict):
    """A reusable solver object for backends that have one (and the options it consumed)."""
    options = dict(options)
    solver_class = SOLVER_CLASSES.get(backend)
    if "solver" in options or solver_class is None:
        return options
    # The solver's own keyword arguments are whatever its constructor takes.
    keys = [k for k in inspect.signature(solver_class).parameters if k in options]
    options["solver"] = solver_class(**{k: options.pop(k) for k in keys})
    return options


def _batched_counts(slab, k: NDArray, window_hz) -> tuple[NDArray, NDArray]:
    """Certified counts at every k-point (one vectorised inertia evaluation per chunk) and block structures."""
    edges = np.array(apply_edge_rule(hz_to_omega2(np.asarray(window_hz, dtype=float))))  # as solve() counts
    counts = np.zeros(len(k), dtype=np.int64)
    moved = np.zeros(len(k), dtype=bool)
    for start in range(0, len(k), INERTIA_CHUNK):
        blocks = from_layer_blocks(slab.layer_blocks(k[start:start + INERTIA_CHUNK]))
        c, used = window_counts(blocks, edges[None, :])
        counts[start:start + INERTIA_CHUNK] = c[:, 1] - c[:, 0]
        moved[start:start + INERTIA_CHUNK] = np.any(used != edges[None, :], axis=1)
    return counts, moved


def iter_solve(slab, k_points: NDArray, window_khz=None, *, vectors: bool = True, backend: str = "auto",
               indices=None, progress: bool = False, surface_layers: int | None = None,
               **options) -> Iterator[tuple[int, Modes, tuple | None]]:
    """Solve a slab at many k∥, yielding results one k-point at a time, in order.

    Parameters
    ----------
    slab : FinalizedSlab
    k_points : ndarray, shape=(n_k, 2)
        k∥ in pi/a.
    window_khz : (float, float) or None
    vectors : bool
        Compute eigenvectors (needed for surface weights and residuals).
    backend : str
    indices : array_like of int, optional
        Solve only these k-points (an MPI rank's share); default all.
    progress : bool
        Draw a progress bar on stderr.
    surface_layers : int, optional
        When given (and vectors are computed), also yield the surface weights.

    Yields
    ------
    index : int
    modes : Modes
        Vectors included when ``vectors``.
    weights : (ndarray, ndarray) or None
        ``(weight_top, weight_bottom)`` when ``surface_layers`` is given.
    """
    k = np.atleast_2d(np.asarray(k_points, dtype=float))
    indices = np.arange(len(k)) if indices is None else np.asarray(indices, dtype=np.int64)
    options = _solver_for(backend, options)
    counts = moved = None
    if backend in BLOCK_BACKENDS and window_khz is not None and len(indices):
        counts, moved = _batched_counts(slab, k[indices], (window_khz[0] * KHZ, window_khz[1] * KHZ))
    bar = Progress("solve k∥", len(indices), True).__enter__() if progress else None
    try:
        for j, i in enumerate(indices):
            opts = dict(options)
            if counts is not None and not moved[j]:
                opts["count"] = int(counts[j])
            modes = solve(slab, k[i], window_khz, vectors=vectors, backend=backend, **opts)
            weights = None
            if surface_layers is not None and modes.vectors is not None:
                weights = surface_weights(slab, modes.vectors, surface_layers, mass_normalised=True)
            yield int(i), modes, weights
            if bar is not None:
                bar.advance()
    finally:
        if bar is not None:
            bar.close(failed=sys.exc_info()[0] is not None)


def solve_records(slab, k: NDArray, window_khz, *, vectors: bool, backend: str, surface_layers: int,
                  progress: bool = False, on_result: Callable | None = None, comm="auto",
                  **options) -> list[KRecord]:
    """Per-k records of a batch, split over MPI ranks when running under ``mpiexec``.

    Every rank returns the full, ordered list.  ``on_result(record)`` is called on
    the rank that solved each k-point, as soon as it is done.
    """
    comm = world_communicator(comm)
    rank, size = (comm.Get_rank(), comm.Get_size()) if comm is not None else (0, 1)
    # Round-robin: neighbouring k-points cost about the same, so the ranks stay balanced.
    mine = np.arange(rank, len(k), size)
    records = []
    # One BLAS thread per process for the sparse backends (tiny BLAS calls; ranks share the cores).
    error = None
    try:
        with blas_threads(1 if (backend != "dense" or size > 1) else None):
            _collect(slab, k, window_khz, vectors, backend, mine, progress and rank == 0, surface_layers, on_result,
                     records, options)
    except BaseException as exc:  # noqa: BLE001 - raised again on every rank by agree
        error = exc
    agree(comm, error)
    if comm is not None:
        gathered = comm.allgather(records)
        records = sorted((r for part in gathered for r in part), key=lambda r: r.index)
    return records


def _collect(slab, k, window_khz, vectors, backend, mine, progress, surface_layers, on_result, records, options):
    for i, modes, weights in iter_solve(slab, k, window_khz, vectors=vectors, backend=backend, indices=mine,
                                        progress=progress, surface_layers=surface_layers, **options):
        light = Modes(frequencies_hz=modes.frequencies_hz, vectors=None, residuals=modes.residuals,
                      certified_count=modes.certified_count, backend=modes.backend,
                      k_pi_over_a=modes.k_pi_over_a, window_hz=modes.window_hz,
                      info={key: v for key, v in modes.info.items() if np.isscalar(v) or isinstance(v, str)})
        record = KRecord(i, light, *(weights if weights is not None else (None, None)))
        records.append(record)
        if on_result is not None:
            on_result(record)

"""Sizes a user can type, checked before the work against an estimate of its memory and time (private).

Every command and scene calls these before allocating or solving anything, so
``--points 1e9`` is refused in a millisecond with one line naming the input, the
estimate and the limit, instead of failing after the allocation (or a day later).
The estimates are deliberately rough (a factor of a few): they exist to catch
requests that are orders of magnitude beyond the machine, and every constant
says where its number comes from.  The out-of-memory catch of the command line
stays as the last resort.

Limits: memory is :data:`MEMORY_FRACTION` of what the machine has now
(:func:`slabmodes._memory.available_bytes`);
time is :data:`MAX_SECONDS`, raised with ``SLABMODES_MAX_HOURS`` for a job planned to
run longer; pixels are what the drawing libraries can make.
"""
from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

from ._memory import BYTES_PER_LAYER, available_bytes
from .errors import ParameterError

__all__ = ["MAX_SECONDS", "time_limit_seconds", "check_estimate", "sweep_points", "path_points", "spectral_path", "bulk_points",
           "isofrequency_grid", "export_shape", "pvd_frames", "render_pixels", "ribbon", "nodal_grid", "slab_layers",
           "figure_pixels", "MAX_RENDER_SIDE", "MAX_FIGURE_SIDE", "SMALLEST_FIGURE_IN"]

#: Share of the available memory a job may plan to use: the estimates are rough (a factor of about two)
#: and the machine runs other processes.
MEMORY_FRACTION = 0.5

#: Longest job accepted without asking (s): a request estimated beyond six hours on this kind of machine
#: is far more often a typo (an extra zero) than a plan; ``SLABMODES_MAX_HOURS`` raises it.
MAX_SECONDS = 6 * 3600.0

# ----------------------------------------------------------------------------- unit costs
# Measured on the 2-core development machine (loaded), rounded down so the estimates err on the
# side of accepting: a refused request is at least this expensive.

#: One design of a sweep at one k∥ (bulk bands, gap, slab states, decay, class): 0.05-0.3 s each
#: (benchmarks/bench_sweep.py); the cache makes repeats cheaper, never a new grid.
SWEEP_SECONDS_PER_DESIGN = 0.02
#: A sweep point's record (parameters, gap, states) and its share of the arrays kept.
SWEEP_BYTES_PER_POINT = 2e3
#: One certified window solve at one k∥, per slab layer (0.3-1 ms for a thin slab, ~0.5 s at 1e5 layers).
PATH_SECONDS_PER_K_LAYER = 2e-6
#: Floor of one k∥ whatever the thickness (inertia count, assembly, Python overhead).
PATH_SECONDS_PER_K = 2e-4
#: What a path keeps per k∥ besides its modes: the k-point, the record object, counts (about 1 kB in Python).
PATH_BYTES_PER_K = 1e3
#: One bulk k-point (a 6x6 Hermitian eigenproblem, batched) and what its bands keep and draw.
BULK_SECONDS_PER_K = 1e-5
BULK_BYTES_PER_K = 500.0
#: One (k∥, f) point of the Sancho-Rubio decimation with its refinements and fallbacks: 1-3e-4 s measured
#: on this 2-core machine (2026-12-22, spectral --points/--nf maps); the lower end, so only what surely
#: exceeds the limit is refused.
SPECTRAL_SECONDS_PER_POINT = 1e-4
#: Working memory per (k∥, f) point of a decimation chunk: ~10 complex 6x6 blocks (5.8 kB).
SPECTRAL_WORK_BYTES_PER_POINT = 5.8e3
#: Copies of an A(k∥, f) map held at once (the chunks, their concatenation, the figure's array).
MAP_COPIES = 3
#: One k-point of a zone map at one frequency (decimation to convergence, the grid's bookkeeping): the
#: README's 201 x 201 map took 220 s at load 12 (5e-3 s per k∥); a quiet machine is ~20x faster.
ZONE_SECONDS_PER_K = 2.5e-4
#: Arrays per k-point of a zone map (values, the k-points, the ring mask), float64 each.
ZONE_ARRAYS = 4
#: k-points of one decimation chunk (cli/spectral.py: 20000 // n_f k-points of n_f frequencies).
SPECTRAL_CHUNK_POINTS = 20000
#: k-points of one dense batch of the slab map (slabmodes.analysis.isofrequency.CHUNK_SLAB).
SLAB_MAP_CHUNK = 256
#: Dense eigendecomposition of a 6N x 6N Hermitian block: ~(6N)^3 flop at about 1 Gflop/s on one loaded core.
DENSE_FLOP_PER_SECOND = 1e9
#: Bytes per bead of an exported mode shape in memory (positions, complex displacements and rotations,
#: the VTK arrays built from them): about 0.5 kB.
SHAPE_BYTES_PER_BEAD = 500.0
#: Seconds per bead of unfolding a mode over the patch (phases, the rotation fields, VTK arrays): ~10 us.
SHAPE_SECONDS_PER_BEAD = 1e-5
#: Bytes per bead of one .vtu frame on disk (binary points, displacement and rotation vectors, cells).
VTU_BYTES_PER_BEAD = 120.0
#: Seconds per bead and frame written (VTK assembly and compression): ~1 us.
VTU_SECONDS_PER_BEAD = 1e-6
#: ... and per frame file whatever its size (opened, written, renamed into place): ~2 ms.
VTU_SECONDS_PER_FRAME = 2e-3
#: Bytes per pixel of an offscreen render: RGB(A) colour buffers, a float depth buffer and the copy
#: read back (VTK asked for 3 bytes x 1e10 px = 30 GB at 100000 x 100000, and then failed).
RENDER_BYTES_PER_PIXEL = 16.0
#: Largest side of an offscreen render: the maximum viewport of Mesa and of most OpenGL drivers.
MAX_RENDER_SIDE = 16384
#: Largest side of a matplotlib Agg canvas (it refuses 2**16 pixels or more).
MAX_FIGURE_SIDE = 65535
#: Every figure slabmodes draws is at least this big (inches; the slab bands are 4.2 x 4.8): a --dpi that
#: overflows the canvas at this size is refused before any solve, the figure's own size before drawing.
SMALLEST_FIGURE_IN = (4.0, 4.0)
#: Bytes per pixel of a drawn figure (RGBA canvas and the PNG encoder's copy).
FIGURE_BYTES_PER_PIXEL = 8.0
#: Seconds per pixel of a drawn figure: 2.6e9 pixels (6.4 x 4 in at --dpi 10000) took 225 s.
FIGURE_SECONDS_PER_PIXEL = 5e-8
#: Factorised ribbon of a driven response, per degree of freedom: the nested-dissection LU of a 2D
#: ribbon (fill ~ N log N) took ~5 kB per DOF at 40 x 400 columns (96 000 DOF, 0.5 GB; README).
RIBBON_BYTES_PER_DOF = 5e3
#: ... and ~0.25 ms per DOF (23-57 s at 96 000 DOF on the loaded machine), taken at the low end.
RIBBON_SECONDS_PER_DOF = 5e-5
#: One k-point of a nodal-ring grid search (a batched 6x6 eigenproblem, its gaps and minima): ~5 us.
NODAL_SECONDS_PER_POINT = 2e-6
#: Working memory per grid point of a plane search (D(k) and its eigenvectors, 6x6 complex each, bands,
#: gaps, masks, copies): ~3 kB (a 6000 x 6000 grid of spacing 0.001 was killed for memory at 24 GB).
NODAL_BYTES_PER_POINT = 3e3
#: Plane-search grids of the full search: the (001) and (110) mirror planes and the off-plane
#: slices, each about (6 / spacing)^2 points (slabmodes.analysis.nodal._grid.offset_grid over +-3 pi/a).
NODAL_GRIDS = 8


def time_limit_seconds() -> float:
    """:data:`MAX_SECONDS`, or ``SLABMODES_MAX_HOURS`` hours when that is set to a positive number."""
    text = os.environ.get("SLABMODES_MAX_HOURS")
    if text:
        try:
            hours = float(text)
        except ValueError:
            raise ParameterError(f"SLABMODES_MAX_HOURS must be a number of hours, got {text!r}") from None
        if math.isfinite(hours) and hours > 0:
            return hours * 3600.0
        raise ParameterError(f"SLABMODES_MAX_HOURS must be a positive number of hours, got {text!r}")
    return MAX_SECONDS


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


def _seconds(s: float) -> str:
    for unit, size in (("years", 3.156e7), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= size:
            return f"{s / size:.3g} {unit}"
    return f"{s:.3g} s"


def check_estimate(what: str, *, memory_bytes: float = 0.0, seconds: float = 0.0, basis: str = "",
                   disk_bytes: float = 0.0, disk_path=None) -> None:
    """Refuse ``what`` (the input as typed, e.g. ``"--points 1000000000"``) when its estimate is beyond a limit.

    Parameters
    ----------
    what : str
        The input the user gave, named in the message.
    memory_bytes, seconds, disk_bytes : float
        The estimate.
    basis : str
        How it was estimated (``"1e9 k-points x 6 layers"``), in the message.
    disk_path : path-like, optional
        Where ``disk_bytes`` would be written: its file system's free space is the limit.

    Raises
    ------
    ParameterError
        One line: the input, the estimate, the limit.
    """
    how = f" ({basis})" if basis else ""
    have = available_bytes()
    if memory_bytes > MEMORY_FRACTION * have:
        raise ParameterError(f"{what} needs about {_bytes(memory_bytes)} of memory{how}, above half of the "
                             f"{_bytes(have)} available: reduce it")
    if disk_bytes and disk_path is not None:
        free = _free_disk(Path(disk_path))
        if free is not None and disk_bytes > free:
            raise ParameterError(f"{what} writes about {_bytes(disk_bytes)}{how}, above the {_bytes(free)} free "
                                 f"under {str(disk_path)!r}: reduce it")
    limit = time_limit_seconds()
    if seconds > limit:
        raise ParameterError(f"{what} would take about {_seconds(seconds)}{how}, above the limit of "
                             f"{_seconds(limit)} (set SLABMODES_MAX_HOURS to allow longer): reduce it")


def _free_disk(path: Path) -> float | None:
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        return float(shutil.disk_usage(path).free)
    except OSError:
        return None


# ----------------------------------------------------------------------------- the estimates
def sweep_points(counts, option: str = "--vary", what: str | None = None) -> int:
    """Refuse a design grid of ``prod(count)`` points beyond the limits; ``counts`` is ``[(name, count), ...]``.

    Returns the number of points.
    """
    n = 1
    for _, c in counts:
        n *= int(c)
    what = what or " and ".join(f"{option} {name} ... {int(c)}" for name, c in counts)
    check_estimate(what, memory_bytes=n * SWEEP_BYTES_PER_POINT, seconds=n * SWEEP_SECONDS_PER_DESIGN,
                   basis=f"{n:.3g} designs at {SWEEP_SECONDS_PER_DESIGN:g} s and {_bytes(SWEEP_BYTES_PER_POINT)} each")
    return n


def path_points(points: int, layers: int, option: str = "--points") -> None:
    """Refuse a path of ``points`` k-points through a ``layers``-layer slab beyond the limits."""
    per_k = PATH_SECONDS_PER_K + PATH_SECONDS_PER_K_LAYER * layers
    check_estimate(f"{option} {points}", memory_bytes=points * PATH_BYTES_PER_K + BYTES_PER_LAYER * layers,
                   seconds=points * per_k,
                   basis=f"{points:.3g} k-points of a {layers}-layer slab at {_seconds(per_k)} each")


def bulk_points(n_k: int, what: str) -> None:
    """Refuse bulk bands at ``n_k`` k-points beyond the limits (a 6x6 eigenproblem each, and the figure)."""
    check_estimate(what, memory_bytes=n_k * BULK_BYTES_PER_K, seconds=n_k * BULK_SECONDS_PER_K,
                   basis=f"{n_k:.3g} bulk k-points")


def spectral_path(n_k: int, n_f: int, what: str) -> None:
    """Refuse an A(k∥, f) map of ``n_k x n_f`` points beyond the limits (``what``: the options as typed)."""
    points = float(n_k) * n_f
    chunk = max(SPECTRAL_CHUNK_POINTS, n_f)  # a chunk holds at least one k-point of every frequency
    check_estimate(what, memory_bytes=points * 8.0 * MAP_COPIES + chunk * SPECTRAL_WORK_BYTES_PER_POINT,
                   seconds=points * SPECTRAL_SECONDS_PER_POINT,
                   basis=f"{n_k:.3g} k-points x {n_f:.3g} frequencies")


def isofrequency_grid(grid: int, slab_layers: int | None, what: str) -> None:
    """Refuse a zone map of ``grid x grid`` k-points (and, with ``slab_layers``, dense slab solves) beyond the limits."""
    points = float(grid) ** 2
    check_estimate(what, memory_bytes=points * 8.0 * ZONE_ARRAYS, seconds=points * ZONE_SECONDS_PER_K,
                   basis=f"{points:.3g} k-points")
    if slab_layers is not None:
        dof = 6.0 * slab_layers
        batch = min(points, SLAB_MAP_CHUNK)
        check_estimate(f"--slab-layers {slab_layers}", memory_bytes=batch * dof * dof * 16.0 * 2,
                       seconds=points * dof ** 3 / DENSE_FLOP_PER_SECOND,
                       basis=f"{points:.3g} dense {int(dof)} x {int(dof)} eigenproblems, {int(batch)} at a time")


def slab_layers(layers: int, option: str = "--layers") -> None:
    """Refuse a slab whose finalized form and solve do not fit (:data:`slabmodes._memory.BYTES_PER_LAYER`)."""
    check_estimate(f"{option} {layers}", memory_bytes=float(layers) * BYTES_PER_LAYER,
                   basis=f"{_bytes(BYTES_PER_LAYER)} per layer")


def export_shape(cells, layers: int, option: str = "--cells") -> int:
    """Refuse a mode unfolded over ``cells = (n_x, n_y)`` conventional cells beyond the limits; return the beads."""
    beads = 2 * int(cells[0]) * int(cells[1]) * int(layers)
    check_estimate(f"{option} {cells[0]} {cells[1]}", memory_bytes=beads * SHAPE_BYTES_PER_BEAD,
                   seconds=beads * SHAPE_SECONDS_PER_BEAD,
                   basis=f"{beads:.3g} beads of {layers} layers")
    return beads


def pvd_frames(frames: int, beads: int, folder, option: str = "--frames") -> None:
    """Refuse an animation of ``frames`` .vtu frames of ``beads`` beads beyond the time and the free disk."""
    check_estimate(f"{option} {frames}", disk_bytes=float(frames) * beads * VTU_BYTES_PER_BEAD, disk_path=folder,
                   seconds=float(frames) * (beads * VTU_SECONDS_PER_BEAD + VTU_SECONDS_PER_FRAME),
                   basis=f"{frames:.3g} frames of {beads:.3g} beads")


def render_pixels(width: int, height: int, option: str = "--window-size") -> None:
    """Refuse an offscreen render larger than the GL viewport or the memory."""
    what = f"{option} {width} {height}"
    if max(width, height) > MAX_RENDER_SIDE:
        raise ParameterError(f"{what} is beyond the largest render of {MAX_RENDER_SIDE} pixels a side (the "
                             "OpenGL viewport limit): reduce it")
    check_estimate(what, memory_bytes=float(width) * height * RENDER_BYTES_PER_PIXEL,
                   basis=f"{float(width) * height:.3g} pixels at {RENDER_BYTES_PER_PIXEL:g} bytes")


def ribbon(layers: int, columns: int, what: str) -> None:
    """Refuse a driven ribbon of ``layers x columns`` beads whose factorisation is beyond the limits."""
    dof = 6.0 * layers * columns
    fill = max(1.0, math.log2(dof / 96000.0) + 1.0) if dof > 96000 else 1.0  # nested dissection: ~N log N
    check_estimate(what, memory_bytes=dof * RIBBON_BYTES_PER_DOF * fill, seconds=dof * RIBBON_SECONDS_PER_DOF * fill,
                   basis=f"a {dof:.3g}-DOF ribbon of {layers} layers x {columns} columns")


def nodal_grid(spacing: float, planes_only: bool, option: str = "--spacing") -> None:
    """Refuse a nodal-ring search on a grid of ``spacing`` pi/a beyond the limits."""
    per_grid = (6.0 / spacing) ** 2  # offset_grid over +-3 pi/a (6000001 nodes a side at 1e-6)
    points = per_grid * (2 if planes_only else NODAL_GRIDS)
    check_estimate(f"{option} {spacing:g}", memory_bytes=per_grid * NODAL_BYTES_PER_POINT,
                   seconds=points * NODAL_SECONDS_PER_POINT, basis=f"{points:.3g} grid k-points")


def figure_pixels(width_in: float, height_in: float, dpi: int, option: str = "--dpi") -> None:
    """Refuse a figure of ``width_in x height_in`` inches at ``dpi`` beyond matplotlib's canvas or the memory."""
    w, h = width_in * dpi, height_in * dpi
    what = f"{option} {dpi}"
    if max(w, h) > MAX_FIGURE_SIDE:
        raise ParameterError(f"{what} draws the {width_in:g} x {height_in:g} in figure at {w:.0f} x {h:.0f} pixels, "
                             f"beyond matplotlib's {MAX_FIGURE_SIDE} pixels a side: reduce it")
    check_estimate(what, memory_bytes=w * h * FIGURE_BYTES_PER_PIXEL, seconds=w * h * FIGURE_SECONDS_PER_PIXEL,
                   basis=f"{w:.0f} x {h:.0f} pixels")

"""``slabmodes path``: slab modes in a frequency window at every k∥ of a surface path (batch, MPI-aware).

Under ``mpiexec -n P slabmodes path ...`` the k-points are split over the ranks
and rank 0 writes the gathered result (identical to a serial run).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ._common import (_jsonable, add_model_arguments, add_surface_argument, check_destination, check_surface_layers,
                      check_window, entry_point, finite_float, model_from_args, positive_int)

COMMAND = "path"
HELP = "modes of an N-layer slab in a window (kHz) along a surface k-path; JSON or NPZ with surface weights"


def add_arguments(parser):
    from ..assembly import TERMINATIONS
    from ..solvers import BACKENDS
    from ..solvers._auto import AUTO_RULE

    parser.add_argument("--layers", type=positive_int, required=True, metavar="N", help="number of layers N >= 1")
    parser.add_argument("--top", choices=TERMINATIONS, default="free", help="top termination (default free)")
    parser.add_argument("--bottom", choices=TERMINATIONS, default="free", help="bottom termination (default free)")
    add_surface_argument(parser)
    parser.add_argument("--path", default=None, metavar="SPEC",
                        help="surface path through named points of the cut, e.g. 'Γ̄-X̄' or 'G-X-M-G' "
                             "(111: 'G-K-M-G'; default Γ̄-X̄, for 111 Γ̄-K̄)")
    parser.add_argument("--points", type=positive_int, default=201, metavar="N_K",
                        help="number of k-points along the path (default 201)")
    parser.add_argument("--window", nargs=2, type=finite_float, required=True, metavar=("FMIN", "FMAX"),
                        help="frequency window in kHz, (FMIN, FMAX]")
    parser.add_argument("--backend", choices=tuple(BACKENDS), default="auto", help=f"eigensolver (default auto: {AUTO_RULE})")
    parser.add_argument("--surface-layers", type=positive_int, default=None, metavar="S",
                        help="layers counted as surface on each side (default 4)")
    parser.add_argument("--no-weights", action="store_true",
                        help="frequencies only (no eigenvectors: no surface weights, no residuals)")
    parser.add_argument("--output", "-o", metavar="FILE",
                        help="write the result to FILE (.json, or a result file .npz/.h5); default: JSON on stdout")
    parser.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    parser.add_argument("--stream", action="store_true",
                        help="print one JSON line per k-point on stdout as soon as it is solved")
    parser.add_argument("--quiet", action="store_true",
                        help="no status on stderr (progress: a bar on a terminal, lines in a log; the 'wrote' line)")
    add_model_arguments(parser)


def _record_line(record, k) -> dict:
    m = record.modes
    row = {"k_index": record.index, "k_pi_over_a": list(k), "certified_count": m.certified_count,
           "frequency_khz": m.frequencies_khz}
    if record.weight_top is not None:
        row.update(weight_top=record.weight_top, weight_bottom=record.weight_bottom, residual=m.residuals)
    return row


def bands_to_json(bands) -> dict:
    """A JSON-ready dict: per-k lists of frequencies (kHz), surface weights and residuals."""
    per_k = []
    for i in range(bands.n_k):
        sel = bands.k_index == i
        row = {"k_pi_over_a": bands.k_pi_over_a[i], "certified_count": int(bands.certified_counts[i]),
               "frequency_khz": bands.frequencies_khz[sel]}
        if bands.weight_top is not None:
            row.update(weight_top=bands.weight_top[sel], weight_bottom=bands.weight_bottom[sel],
                       residual=bands.residuals[sel])
        per_k.append(row)
    out = {"layers": bands.layers, "surface": getattr(bands, "surface", "001"), "top": bands.top,
           "bottom": bands.bottom, "model": bands.model,
           "backend": bands.backend, "surface_layers": bands.surface_layers,
           "window_khz": None if bands.window_hz is None else [w / 1e3 for w in bands.window_hz], "k": per_k}
    if bands.path is not None:
        out["distance"] = bands.path.distance
        out["tick_distance"] = bands.path.tick_distance
        out["tick_labels"] = list(bands.path.tick_labels)
    return out


def write_bands(path: Path, bands, *, overwrite: bool = False) -> None:
    """Save Bands as ``.json`` (per-k lists, kHz) or as a result file (``.npz``/``.h5``), atomically."""
    from ..io import save_result
    from ..io._common import atomic_path

    if path.suffix.lower() == ".json":
        text = json.dumps(bands_to_json(bands), default=_jsonable, allow_nan=False)
        with atomic_path(path, overwrite=overwrite) as tmp:
            tmp.write_text(text + "\n", encoding="utf-8")
    else:
        save_result(path, bands, overwrite=overwrite)


def run(args) -> int:
    from ..assembly import Slab
    from ..lattice import surface_path
    from ..solvers import solve_path
    from ..solvers._batch import world_communicator
    from ._common import print_json

    from .. import _limits, _validate

    if not args.window[0] < args.window[1]:
        raise ValueError(f"--window needs FMIN < FMAX, got FMIN={args.window[0]:g}, FMAX={args.window[1]:g}")
    _validate.only_with("--overwrite", args.overwrite, "--output FILE", args.output is not None,
                        "the JSON goes to stdout")
    _validate.exclusive("--no-weights", "--surface-layers", args.no_weights, args.surface_layers is not None,
                        "the surface layers are those the weights are summed over")
    _limits.path_points(args.points, args.layers)
    output = Path(args.output) if args.output else None
    if output is not None:
        if output.suffix.lower() not in (".json", ".npz", ".h5", ".hdf5"):
            raise ValueError(f"--output must end in .json, .npz, .h5 or .hdf5, got {str(output)!r}")
        check_destination(output, overwrite=args.overwrite)
    comm = world_communicator("auto")
    rank = comm.Get_rank() if comm is not None else 0
    surface_layers = check_surface_layers(args.surface_layers, args.layers)
    kpath = surface_path(args.path, n_points=args.points, surface=args.surface)
    slab = Slab(args.layers, top=args.top, bottom=args.bottom, model=model_from_args(args), surface=args.surface).finalized()
    # Every rank counts (a few k∥, cheap), so a refused window stops them all before any collective call.
    check_window(slab, kpath.k_pi_over_a, tuple(args.window), announce=rank == 0 and not args.quiet)

    on_result = None
    if args.stream:
        def on_result(record):
            sys.stdout.write(json.dumps(_record_line(record, kpath.k_pi_over_a[record.index]),
                                        default=_jsonable, allow_nan=False) + "\n")
            sys.stdout.flush()

    progress = not args.quiet  # a bar on a terminal, status lines in a log (slabmodes._status)
    bands = solve_path(slab, kpath, tuple(args.window), weights=not args.no_weights,
                       surface_layers=surface_layers, backend=args.backend, progress=progress,
                       on_result=on_result, comm=comm)
    if rank != 0:
        return 0
    if output is not None:
        write_bands(output, bands, overwrite=args.overwrite)
        if not args.quiet:  # a status line: stdout stays the data (--stream's JSON lines)
            sys.stderr.write(f"wrote {output} ({bands.n_k} k-points, {len(bands.frequencies_khz)} modes)\n")
    elif not args.stream:
        print_json(bands_to_json(bands))
    return 0


main = entry_point(COMMAND)

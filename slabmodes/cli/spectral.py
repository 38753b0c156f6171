"""``slabmodes spectral``: the semi-infinite surface spectral function A(k∥, f) as NPZ and a PNG map.

A(k∥, f) is the kinetic-energy-weighted density of states of the surface layer of a
semi-infinite crystal (Sancho-Rubio decimation, :mod:`slabmodes.analysis.greens`): no
slab, no finite-size artefacts.  Surface states show as sharp lines of width set by
``--broadening-khz``; the bulk continuum as a smooth background.  With ``--poles`` the exact
surface-state frequencies inside the projected gaps are found (no broadening) and drawn.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._common import add_model_arguments, finite_float, wavevector, model_from_args, positive_int, print_json

COMMAND = "spectral"
HELP = "surface spectral function A(k∥, f) of a semi-infinite crystal along a surface path: result file + PNG map"


def add_arguments(parser):
    from ..assembly import TERMINATIONS

    parser.add_argument("--termination", choices=TERMINATIONS, default="free", help="surface termination (default free)")
    parser.add_argument("--side", choices=("top", "bottom"), default="top", help="which surface (default top)")
    parser.add_argument("--path", default="Γ̄-X̄", help="surface path, e.g. 'G-X' (default Γ̄-X̄)")
    parser.add_argument("--points", type=positive_int, default=81, metavar="NK", help="k-points on the path (default 81)")
    parser.add_argument("--k", nargs=2, type=wavevector, metavar=("KX", "KY"),
                        help="one k∥ (pi/a) instead of a path: the PNG is then A(f)")
    parser.add_argument("--window", nargs=2, type=finite_float, default=(60.0, 160.0), metavar=("FMIN", "FMAX"),
                        help="frequency range in kHz (default 60 160)")
    parser.add_argument("--nf", type=positive_int, default=601, metavar="NF", help="frequencies (default 601)")
    parser.add_argument("--broadening-khz", type=finite_float, default=0.1, metavar="ETA",
                        help="Lorentzian half-width in kHz (default 0.1)")
    parser.add_argument("--poles", action="store_true",
                        help="also find the exact surface-state frequencies in the projected gaps")
    parser.add_argument("--output", "-o", default="spectral.npz", metavar="FILE",
                        help="result file (.npz/.h5) to write; the PNG map goes beside it with the same stem "
                             "(default spectral.npz)")
    parser.add_argument("--overwrite", action="store_true", help="replace FILE and its PNG if they exist")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print a JSON summary")


def run(args) -> int:
    from ..analysis import projected_band_ranges, spectral_function
    from ..errors import ParameterError
    from ..io import RESULT_FORMATS, SpectralMap, bandplot, save_result
    from ..io._figures import spectral_figure
    from ..lattice import surface_path
    from ..scene._progress import Progress
    from ..units import KHZ
    from ._common import check_destinations

    if not args.window[0] < args.window[1] or args.window[0] <= 0:
        raise ParameterError(f"--window needs 0 < FMIN < FMAX, got {args.window[0]:g} {args.window[1]:g}")
    if args.broadening_khz <= 0:
        raise ParameterError(f"--broadening-khz must be > 0, got {args.broadening_khz:g}")
    result_path = Path(args.output)
    if result_path.suffix.lower() not in RESULT_FORMATS:
        raise ParameterError(f"--output must be a result file ending in {', '.join(RESULT_FORMATS)}, "
                             f"got {args.output!r}")
    png_path = result_path.with_suffix(".png")
    check_destinations([result_path, png_path], overwrite=args.overwrite)
    model = model_from_args(args)
    if args.k is not None:
        k = np.array([args.k], dtype=float)
        distance, ticks, labels = np.zeros(1), np.zeros(1), ("",)
    else:
        path = surface_path(args.path, n_points=args.points)
        k, distance, ticks, labels = path.k_pi_over_a, path.distance, path.tick_distance, path.tick_labels
    f_hz = np.linspace(args.window[0], args.window[1], args.nf) * KHZ
    # Chunks of k-points keep the batched 6x6 decimation within a few tens of MB.
    chunk = max(1, 20000 // args.nf)
    parts = []
    with Progress("spectral", len(k), not args.quiet) as bar:
        for i in range(0, len(k), chunk):
            parts.append(spectral_function(model, k[i:i + chunk], f_hz, args.termination, side=args.side,
                                           broadening_hz=args.broadening_khz * KHZ))
            bar.advance(len(k[i:i + chunk]))
    A = np.concatenate(parts)
    band_min, band_max = projected_band_ranges(model, k)
    idx = freq = None
    if args.poles:
        # On mirror lines each sector is searched in its own gaps: every pole carries its sector,
        # in_sector_gap, in_gap and binding, as the modes of `slab --json` do (analysis.poles).
        from ..analysis.poles import labelled_surface_poles

        poles = []
        with Progress("poles", len(k), not args.quiet) as bar:
            for i, kk in enumerate(k):
                poles += [(i, p) for p in labelled_surface_poles(model, kk, args.termination, side=args.side,
                                                                 window_hz=(f_hz[0], f_hz[-1]))]
                bar.advance()
        idx = np.array([i for i, _ in poles], dtype=np.int64)
        freq = np.array([p.frequency_hz for _, p in poles], dtype=float)
    result = SpectralMap(k_pi_over_a=k, distance_pi_over_a=np.asarray(distance, dtype=float),
                         tick_distance_pi_over_a=np.asarray(ticks, dtype=float), tick_labels=tuple(labels),
                         frequencies_hz=f_hz, spectral_function_per_hz=A, termination=args.termination,
                         side=args.side, broadening_khz=args.broadening_khz, model=model.to_dict(),
                         band_min_hz=band_min, band_max_hz=band_max, surface_state_k_index=idx,
                         surface_state_frequency_hz=freq)
    save_result(result_path, result, overwrite=args.overwrite)
    bandplot.write(png_path, spectral_figure(result), overwrite=args.overwrite)
    summary = {"result": str(result_path), "png": str(png_path), "n_k": len(k), "n_f": len(f_hz),
               "termination": args.termination, "side": args.side, "broadening_khz": args.broadening_khz}
    if idx is not None:
        summary["surface_states"] = [{"k_pi_over_a": k[i].tolist(), **p.record()} for i, p in poles]
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {result_path} and {png_path} ({len(k)} k-points x {len(f_hz)} frequencies)")
        if idx is not None and args.k is not None:
            print("surface states (kHz): " + ", ".join(
                f"{p.frequency_hz / KHZ:.6f}" + (f" ({p.sector}, {p.binding})" if p.sector else "") for _, p in poles))
    return 0


def main(argv=None) -> int:
    from . import main as cli_main

    return cli_main(["spectral", *(argv or [])])

"""``slabmodes plot``: band diagrams (PNG/PDF) from a saved result file, the bulk bands, or a fresh solve.

* ``slabmodes plot RESULT`` re-draws any saved result file without solving (.npz/.h5: slab bands,
  bulk bands, a spectral map, driven field maps, a sweep, a transient's space-time FFT, and the
  iso-frequency map of ``spectral --frequency``).
* ``slabmodes plot --bulk`` draws the bulk bands over the FCC path (the paper's Fig. 1b).
* ``slabmodes plot --layers N ...`` solves a slab along a surface path first; with
  ``--colour-by none`` it solves without eigenvectors (nothing drawn needs them),
  and ``--save RESULT`` keeps the bands for later re-plots.
"""
from __future__ import annotations

from pathlib import Path

from ._common import (add_model_arguments, add_surface_argument, check_destinations, check_surface_layers, check_window,
                      entry_point, finite_float, model_from_args, positive_int, print_json, print_written)

COMMAND = "plot"
HELP = "plot a saved result file (RESULT .npz/.h5), the bulk bands (--bulk) or a fresh slab solve (--layers N) to PNG/PDF"


def add_arguments(parser):
    from ..assembly import TERMINATIONS
    from ..solvers import BACKENDS
    from ..solvers._auto import AUTO_RULE

    parser.add_argument("result", nargs="?", metavar="RESULT",
                        help="a saved result file (.npz/.h5) of any command or scene")
    parser.add_argument("--bulk", action="store_true", help="bulk bands over the FCC path (Fig. 1b)")
    parser.add_argument("--output", "-o", nargs="+", metavar="FILE",
                        help="PNG and/or PDF files to write (default: RESULT's name with .png and .pdf, "
                             "or bulk-bands.png/.pdf, slab-bands.png/.pdf in the current folder)")
    parser.add_argument("--overwrite", action="store_true", help="replace output files that exist")
    parser.add_argument("--ylim", nargs=2, type=finite_float, metavar=("FMIN", "FMAX"), help="frequency range, kHz")
    parser.add_argument("--colour-by", "--color-by", dest="colour_by", choices=("auto", "side", "surface", "none"),
                        default="auto", help="dot colours: top/bottom side, total surface weight, or none (default auto: "
                             "top/bottom side, as the scenes draw)")
    parser.add_argument("--no-projected", action="store_true", help="do not shade the projected bulk bands")
    parser.add_argument("--title", help="figure title")
    parser.add_argument("--dpi", type=positive_int, default=200, help="PNG resolution (default 200)")
    g = parser.add_argument_group("solve a slab first (instead of RESULT)")
    g.add_argument("--layers", type=positive_int, metavar="N", help="number of layers")
    g.add_argument("--top", choices=TERMINATIONS, default="free", help="top termination (default free)")
    g.add_argument("--bottom", choices=TERMINATIONS, default="free", help="bottom termination (default free)")
    add_surface_argument(g)
    g.add_argument("--path", default=None,
                   help="surface path, e.g. 'G-X' or 'G-X-M-G' (111: 'G-K-M-G'; default Γ̄-X̄, for 111 Γ̄-K̄)")
    g.add_argument("--points", type=positive_int, default=101, metavar="NK", help="k-points on the path (default 101)")
    g.add_argument("--window", nargs=2, type=finite_float, metavar=("FMIN", "FMAX"), help="window in kHz (default all)")
    g.add_argument("--surface-layers", type=positive_int, default=None, metavar="S", help="surface layers (default 4)")
    g.add_argument("--backend", choices=tuple(BACKENDS), default="auto", help=f"eigensolver (default auto: {AUTO_RULE})")
    g.add_argument("--save", metavar="RESULT", help="save the solved bands (.npz/.h5)")
    add_model_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _outputs(args, default_stem: Path) -> list[Path]:
    from ..io._common import check_suffix

    names = args.output or [str(default_stem.with_suffix(".png")), str(default_stem.with_suffix(".pdf"))]
    return [check_suffix(n, (".png", ".pdf"), "plot") for n in names]


#: The options of the "solve a slab first" group, by argparse dest.
SOLVE_OPTIONS = {"top": "--top", "bottom": "--bottom", "surface": "--surface", "path": "--path", "points": "--points",
                 "window": "--window", "surface_layers": "--surface-layers", "backend": "--backend", "save": "--save"}


def run(args) -> int:
    from ..errors import ParameterError
    from ..io import _format, load_result, save_result
    from ..plots import bandplot, result_figure
    from ..scene._progress import Progress
    from ..solvers import Bands

    sources = sum([args.result is not None, args.bulk, args.layers is not None])
    if sources != 1:
        raise ParameterError("give exactly one of RESULT, --bulk and --layers N")
    from .. import _limits
    from .._validate import only_with

    for dest, option in SOLVE_OPTIONS.items():  # they set the solve: alone they would do nothing
        only_with(option, dest in getattr(args, "typed", ()), "--layers N", args.layers is not None,
                  "it sets the slab solved first")
    _limits.figure_pixels(*_limits.SMALLEST_FIGURE_IN, args.dpi)  # before any solve (sizes: slabmodes._limits)
    if args.ylim is not None and not args.ylim[0] < args.ylim[1]:
        raise ParameterError(f"--ylim needs FMIN < FMAX, got {args.ylim[0]:g} {args.ylim[1]:g}")
    written, solved = [], False
    if args.bulk:
        outputs = _outputs(args, Path("bulk-bands"))
        check_destinations(outputs, overwrite=args.overwrite)
        fig = bandplot.bulk_figure(model_from_args(args), **({"title": args.title} if args.title else {}))
        if args.ylim:
            fig.axes[0].set_ylim(*args.ylim)
    elif args.result is not None:
        outputs = _outputs(args, Path(args.result))
        check_destinations(outputs, overwrite=args.overwrite)
        result = load_result(args.result)
        options = {}
        if isinstance(result, Bands):
            options = {"projected": not args.no_projected, "colour_by": args.colour_by}
        fig = result_figure(result, ylim_khz=args.ylim, title=args.title, **options)
    else:
        from ..assembly import Slab
        from ..lattice import surface_path
        from ..solvers import solve_path

        if args.window is not None and not args.window[0] < args.window[1]:
            raise ParameterError(f"--window needs FMIN < FMAX, got {args.window[0]:g} {args.window[1]:g}")
        outputs = _outputs(args, Path("slab-bands"))
        check_destinations(outputs + ([Path(args.save)] if args.save else []), overwrite=args.overwrite)
        if args.save:
            _format(args.save)
        surface_layers = check_surface_layers(args.surface_layers, args.layers)
        _limits.path_points(args.points, args.layers)
        path = surface_path(args.path, n_points=max(args.points, 2), surface=args.surface)
        slab = Slab(args.layers, top=args.top, bottom=args.bottom, model=model_from_args(args),
                    surface=args.surface).finalized()
        check_window(slab, path.k_pi_over_a, None if args.window is None else tuple(args.window),
                     announce=not args.quiet)
        # Surface weights are the only eigenvector quantity drawn: without them, no vectors.
        bands = solve_path(slab, path, args.window, weights=args.colour_by != "none",
                           surface_layers=surface_layers, backend=args.backend, progress=not args.quiet)
        solved = True
        if args.save:
            written.append(save_result(args.save, bands, overwrite=args.overwrite))
        fig = bandplot.bands_figure(bands, projected=not args.no_projected, colour_by=args.colour_by,
                                    ylim_khz=args.ylim, title=args.title)
    _limits.figure_pixels(*fig.get_size_inches(), args.dpi)
    with Progress("draw", len(outputs), not args.quiet) as bar:
        for p in outputs:
            written.append(bandplot.write(p, fig, dpi=args.dpi, overwrite=args.overwrite))
            bar.advance()
    if args.json:
        print_json({"files": [str(p) for p in written], "solved": solved})
    else:
        print_written(written)
    return 0


main = entry_point(COMMAND)

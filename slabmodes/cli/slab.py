"""``slabmodes slab``: all modes of an N-layer slab at one k∥ inside a window."""
from __future__ import annotations

from ._common import (add_k_argument, add_model_arguments, add_surface_argument, check_surface_layers, check_window,
                      finite_float, k_from_args, model_from_args, positive_int, print_json)

COMMAND = "slab"
HELP = "modes of an N-layer (001), (110) or (111) slab at one k∥ (pi/a) inside a frequency window (kHz)"


def add_arguments(parser):
    from ..assembly import TERMINATIONS
    from ..solvers import BACKENDS
    from ..solvers._auto import AUTO_RULE

    parser.add_argument("--layers", type=positive_int, required=True, metavar="N", help="number of layers N >= 1")
    add_k_argument(parser, required=True)
    add_surface_argument(parser)
    parser.add_argument("--top", choices=TERMINATIONS, default="free", help="top termination (default free)")
    parser.add_argument("--bottom", choices=TERMINATIONS, default="free", help="bottom termination (default free)")
    parser.add_argument("--window", nargs=2, type=finite_float, metavar=("FMIN", "FMAX"),
                        help="frequency window in kHz (default: all modes)")
    parser.add_argument("--surface-layers", type=positive_int, default=None, metavar="S",
                        help="layers counted as surface on each side (default 4)")
    parser.add_argument("--backend", choices=tuple(BACKENDS), default="auto",
                        help=f"eigensolver: slepc, scipy, dense or auto (default auto: {AUTO_RULE})")
    add_model_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no status on stderr (shown only when the solve is long)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from ..analysis import Thresholds, classify_modes
    from ..assembly import Slab
    from ..solvers import solve

    if args.window is not None and not args.window[0] < args.window[1]:
        raise ValueError(f"--window needs FMIN < FMAX, got FMIN={args.window[0]:g}, FMAX={args.window[1]:g}")
    surface_layers = check_surface_layers(args.surface_layers, args.layers)
    args.k = k_from_args(args.k, args.surface)
    slab = Slab(args.layers, top=args.top, bottom=args.bottom, model=model_from_args(args), surface=args.surface).finalized()
    check_window(slab, [args.k], args.window, announce=not args.json)
    from .._status import Progress

    with Progress("solve", 1, not args.quiet, only_if_slow=True) as bar:  # a thick slab takes seconds
        modes = solve(slab, args.k, args.window, vectors=True, backend=args.backend)
        # Surface metrics after rotating degenerate top/bottom pairs apart (analysis.cluster), with the
        # class, side, decay length, in-gap flag and Zak phase of each mode (analysis.classify).
        evidence = classify_modes(slab, args.k, modes.frequencies_hz, modes.vectors, overwrite_vectors=True,
                                  thresholds=Thresholds(surface_layers=surface_layers)).records()
        bar.advance()
    rows = [{"frequency_khz": f, **e, "residual": r}
            for f, e, r in zip(modes.frequencies_khz, evidence, modes.residuals)]
    if args.json:
        print_json({"layers": args.layers, "surface": args.surface, "k_pi_over_a": list(args.k), "top": args.top,
                    "bottom": args.bottom,
                    "window_khz": args.window, "backend": modes.backend,
                    "certified_count": modes.certified_count, "modes": rows})
    else:
        print(f"{args.layers}-layer ({args.surface}) slab, top {args.top}, bottom {args.bottom}, k∥ = ({args.k[0]:g}, {args.k[1]:g}) pi/a, "
              f"{len(rows)} modes ({modes.backend})")
        print(f"{'f (kHz)':>14} {'top':>7} {'bottom':>7} {'residual':>9} {'class':>17} {'side':>6} {'sector':>6} "
              f"{'binding':>18}")
        for r in rows:
            print(f"{r['frequency_khz']:14.6f} {r['weight_top']:7.3f} {r['weight_bottom']:7.3f} {r['residual']:9.1e}"
                  f" {r['class']:>17} {r['side']:>6} {r['sector'] or '-':>6} {r['binding'] or '-':>18}")
    return 0


def main(argv=None) -> int:
    from . import main as cli_main

    return cli_main(["slab", *(argv or [])])

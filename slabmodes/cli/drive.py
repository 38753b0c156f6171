"""``slabmodes drive``: forced response of a ribbon to a phased source (the paper's Fig. 4).

Without ``--frequency`` or ``--case`` it runs the paper's four cases (free and
fixed top, at the topological and the trivial frequency chosen from the slab's
modes).  ``--case NAME`` runs one; ``--frequency F`` drives the ribbon described
by ``--top``/``--bottom`` at F kHz.
"""
from __future__ import annotations

from ._common import (add_model_arguments, add_source_arguments, entry_point, finite_float, model_from_args,
                      positive_int, print_json, wavevector)

COMMAND = "drive"
HELP = "driven response of a slab finite along x to a phased source (paper Fig. 4); PNG/VTU field maps"


def add_arguments(parser):
    from ..assembly import TERMINATIONS
    from ..response import SOLVER_BACKENDS
    from ..response.cases import CASES

    parser.add_argument("--layers", type=positive_int, default=40, metavar="N", help="number of layers (default 40)")
    parser.add_argument("--length", type=positive_int, default=400, metavar="L",
                        help="columns along x, a/2 apart, margins included (default 400)")
    parser.add_argument("--top", choices=TERMINATIONS, default=None, help="top termination (default free)")
    parser.add_argument("--bottom", choices=TERMINATIONS, default="free", help="bottom termination (default free)")
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--frequency", type=finite_float, metavar="F", help="driving frequency in kHz")
    what.add_argument("--case", choices=(*CASES, "all"), default=None,
                      help="one of the paper's cases (default: all four)")
    parser.add_argument("--k", nargs=2, type=wavevector, default=(1.9, 0.0), metavar=("KX", "KY"),
                        help="k∥ in pi/a: the source's phase gradient k_x and the Bloch k_y (default 1.9 0; "
                             "the paper's cases need KY = 0)")
    add_source_arguments(parser, layer_help="driven layer, 0 = bottom (default: ante-penultimate from the top, N-3)",
                         aperture_help="driven columns (default 40)")
    parser.add_argument("--margin", type=int, default=120, metavar="COLS",
                        help="absorbing margin width at each x end in columns (default 120)")
    parser.add_argument("--margin-loss", type=finite_float, default=0.03, metavar="S",
                        help="loss factor at the outer edge of the margins (default 0.03)")
    parser.add_argument("--backend", choices=SOLVER_BACKENDS, default="scipy", help="sparse direct solver (default scipy)")
    parser.add_argument("--output", "-o", metavar="DIR",
                        help="folder, created if missing, for <case>_field.png, <case>.vtu and summary.json")
    parser.add_argument("--overwrite", action="store_true", help="replace output files that exist")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    import json
    from pathlib import Path

    from ..io._common import atomic_path
    from ..response import AbsorbingMargins, PhasedSource, drive
    from ..response.cases import CASES, drive_cases, summarize
    from ..response.output import write_field_png, write_field_vtu
    from ..scene._progress import Progress
    from ._common import check_destination, check_destinations

    from .. import _limits
    from .._validate import only_with, ribbon_columns
    from ..errors import ParameterError

    only_with("--overwrite", args.overwrite, "--output DIR", args.output is not None, "nothing else is written")

    _limits.ribbon(args.layers, args.length, f"--layers {args.layers} --length {args.length}")
    if args.margin < 0:
        raise ParameterError(f"--margin must be >= 0 columns, got {args.margin}")
    # the scene's rule for the same ribbon (response.columns): room for the source and the measurement
    ribbon_columns(args.length, args.margin, args.aperture, names=("--length", "--margin", "--aperture"))
    model = model_from_args(args)
    k_x, k_y = args.k
    source = PhasedSource(k_x_pi_over_a=k_x, layer=args.source_layer, aperture_columns=args.aperture,
                          components=tuple(args.components))
    margins = AbsorbingMargins(columns=args.margin, loss=args.margin_loss)
    if k_y != 0.0 and args.frequency is None:
        raise ValueError("--k KX KY with KY != 0 applies to --frequency runs only; the paper's cases use k_y = 0")
    if args.frequency is not None:
        if not args.frequency > 0:
            raise ValueError(f"--frequency must be > 0 kHz, got {args.frequency:g}")
        names = (f"{args.top or 'free'}-{args.frequency:g}kHz",)
    else:
        names = tuple(CASES) if args.case in (None, "all") else (args.case,)
        if args.top is not None:
            raise ValueError("--top is set by the case; use --frequency to choose the termination yourself")
    folder = None
    if args.output is not None:
        folder = Path(args.output)
        check_destination(folder, folder=True)
        check_destinations([folder / f for n in names for f in (f"{n}_field.png", f"{n}.vtu")]
                           + [folder / "summary.json"], overwrite=args.overwrite, created_folder=folder)
        folder.mkdir(parents=True, exist_ok=True)
    with Progress("drive", len(names), not args.quiet) as bar:
        if args.frequency is not None:
            from ..response import Ribbon

            top = args.top or "free"
            ribbon = Ribbon(args.layers, args.length, top=top, bottom=args.bottom, model=model).finalized()
            response = drive(ribbon, args.frequency * 1e3, source, margins, k_y_pi_over_a=k_y, backend=args.backend)
            rows = [{"case": names[0], **summarize(response)}]
            if folder is not None:
                write_field_png(response, folder / f"{names[0]}_field.png")
                write_field_vtu(response, folder / f"{names[0]}.vtu")
            bar.advance()
        else:
            rows = []
            for name in names:
                rows += drive_cases((name,), layers=args.layers, columns=args.length, bottom=args.bottom,
                                    source=source, margins=margins, model=model, backend=args.backend,
                                    output_dir=folder)
                bar.advance()
    if folder is not None:
        with atomic_path(folder / "summary.json") as tmp:
            tmp.write_text(json.dumps({"cases": rows}, indent=1) + "\n", encoding="utf-8")
    if args.json:
        print_json({"cases": rows})
    else:
        print(f"{'case':<18} {'f (kHz)':>9} {'top':>6} {'surf.4':>7} {'near src':>8} {'decay/a':>8} "
              f"{'depth/a':>8} {'residual':>9} {'factor s':>8} {'MB':>6}")
        for r in rows:
            decay = "-" if r["decay_length_a"] is None else f"{r['decay_length_a']:.3f}"
            print(f"{r['case']:<18} {r['frequency_khz']:9.3f} {r['top']:>6} {r['surface_fraction_top']:7.3f} "
                  f"{r['source_confinement']:8.3f} {decay:>8} {r['centroid_depth_a']:8.3f} "
                  f"{r['relative_residual']:9.1e} {r['factor_seconds']:8.2f} {r['factor_megabytes']:6.0f}")
            if "choice" in r:
                print(f"{'':<18} {r['choice']}")
    return 0


main = entry_point(COMMAND)

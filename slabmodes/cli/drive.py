"""``slabmodes drive``: forced response of a ribbon to a phased source (the paper's Fig. 4).

Without ``--frequency`` or ``--case`` it runs the paper's four cases (free and
fixed top, at the topological and the trivial frequency chosen from the slab's
modes).  ``--case NAME`` runs one; ``--frequency F`` drives the ribbon described
by ``--top``/``--bottom`` at F kHz.
"""
from __future__ import annotations

import os

from ._common import add_model_arguments, finite_float, model_from_args, positive_int, print_json

COMMAND = "drive"
HELP = "driven response of a slab finite along x to a phased source (paper Fig. 4); PNG/VTU field maps"


def add_arguments(parser):
    from ..assembly import TERMINATIONS
    from ..response import FORCE_COMPONENTS, SOLVER_BACKENDS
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
    parser.add_argument("--kx", type=finite_float, default=1.9, metavar="KX",
                        help="source phase gradient k_x in pi/a (default 1.9)")
    parser.add_argument("--ky", type=finite_float, default=0.0, metavar="KY", help="Bloch k_y in pi/a (default 0)")
    parser.add_argument("--source-layer", type=int, default=None, metavar="LAYER",
                        help="driven layer, 0 = bottom (default: ante-penultimate from the top, N-3)")
    parser.add_argument("--aperture", type=positive_int, default=40, metavar="COLS",
                        help="driven columns (default 40)")
    parser.add_argument("--components", nargs="+", choices=FORCE_COMPONENTS, default=["fz"],
                        help="driven force/moment components (default fz)")
    parser.add_argument("--margin", type=int, default=120, metavar="COLS",
                        help="absorbing margin width at each x end in columns (default 120)")
    parser.add_argument("--margin-loss", type=finite_float, default=0.03, metavar="S",
                        help="loss factor at the outer edge of the margins (default 0.03)")
    parser.add_argument("--backend", choices=SOLVER_BACKENDS, default="scipy", help="sparse direct solver (default scipy)")
    parser.add_argument("--output", metavar="DIR", help="write <case>_field.png, <case>.vtu and summary.json here")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    import json
    import tempfile

    from ..response import AbsorbingMargins, PhasedSource, drive
    from ..response.cases import CASES, drive_cases, summarize
    from ..response.output import write_field_png, write_field_vtu

    model = model_from_args(args)
    source = PhasedSource(k_x_pi_over_a=args.kx, layer=args.source_layer, aperture_columns=args.aperture,
                          components=tuple(args.components))
    margins = AbsorbingMargins(columns=args.margin, loss=args.margin_loss)
    if args.output is not None and not os.path.isdir(args.output):
        raise ValueError(f"--output folder does not exist: {args.output}")
    if args.ky != 0.0 and args.frequency is None:
        raise ValueError("--ky applies to --frequency runs only; the paper's cases use k_y = 0")
    if args.frequency is not None:
        if not args.frequency > 0:
            raise ValueError(f"--frequency must be > 0 kHz, got {args.frequency:g}")
        from ..response import Ribbon

        top = args.top or "free"
        ribbon = Ribbon(args.layers, args.length, top=top, bottom=args.bottom, model=model).finalized()
        response = drive(ribbon, args.frequency * 1e3, source, margins, k_y_pi_over_a=args.ky, backend=args.backend)
        name = f"{top}-{args.frequency:g}kHz"
        rows = [{"case": name, **summarize(response)}]
        if args.output is not None:
            write_field_png(response, os.path.join(args.output, f"{name}_field.png"))
            write_field_vtu(response, os.path.join(args.output, f"{name}.vtu"))
    else:
        names = tuple(CASES) if args.case in (None, "all") else (args.case,)
        if args.top is not None:
            raise ValueError("--top is set by the case; use --frequency to choose the termination yourself")
        rows = drive_cases(names, layers=args.layers, columns=args.length, bottom=args.bottom, source=source,
                           margins=margins, model=model, backend=args.backend, output_dir=args.output)
    if args.output is not None:
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=args.output)
        with os.fdopen(fd, "w") as fh:
            json.dump({"cases": rows}, fh, indent=1)
        os.replace(tmp, os.path.join(args.output, "summary.json"))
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


def main(argv=None) -> int:
    from . import main as cli_main

    return cli_main(["drive", *(argv or [])])

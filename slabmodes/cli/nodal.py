"""``slabmodes nodal``: bulk nodal rings and chains in a frequency window (the paper's Fig. 1d)."""
from __future__ import annotations

import json
from pathlib import Path

from ._common import (add_model_arguments, check_destination, entry_point, finite_float, model_from_args, print_json,
                      print_written)

COMMAND = "nodal"
HELP = "bulk nodal rings and chains between consecutive bands in a frequency window (mirror planes + full zone)"


def add_arguments(parser):
    parser.add_argument("--window", nargs=2, type=finite_float, default=(140.0, 160.0), metavar=("FMIN", "FMAX"),
                        help="frequency window in kHz (default 140 160)")
    parser.add_argument("--spacing", type=finite_float, default=0.025, metavar="DK",
                        help="search-grid spacing in pi/a (default 0.025; every point is refined anyway)")
    parser.add_argument("--planes-only", action="store_true",
                        help="search the mirror planes only (skip the off-plane PT lines, the (111)-face sheet sections and the census)")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument("--output", metavar="DIR",
                        help="write nodal_rings.json, nodal_rings.txt, nodal_rings.vtu (VTK), plane_001.png, plane_110.png, the paper's "
                             "Fig. 1d one family at a time (fig1d_001.png, fig1d_110.png, fig1d_L.png, the Hopf link "
                             "fig1d_hopf.png), the nodal sheets nodal_sheets.png and the 3D render nodal_chains_3d.png (the names a scene uses)")
    parser.add_argument("--no-render", action="store_true",
                        help="with --output: no pyvista render (skip nodal_chains_3d.png; nodal_sheets.png drawn "
                             "by matplotlib as sampled points instead of iso-surfaces)")
    parser.add_argument("--overwrite", action="store_true", help="replace files in --output that exist")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args) -> int:
    from ..analysis.nodal import find_nodal_rings
    from ..io.nodal_report import report_table

    from .. import _limits
    from .._validate import only_with

    for given, option in ((args.overwrite, "--overwrite"), (args.no_render, "--no-render")):
        only_with(option, given, "--output DIR", args.output is not None, "it is about the files written there")

    if args.spacing > 0:  # the search names a spacing <= 0 itself
        _limits.nodal_grid(args.spacing, args.planes_only)
    model = model_from_args(args)
    if args.output and not args.no_render:
        import importlib.util

        from ..errors import ParameterError

        if importlib.util.find_spec("pyvista") is None:  # before the search, not after it
            raise ParameterError("--output renders the chains with pyvista, which is not installed (pip install "
                                 "'slabmodes[render]'); add --no-render")
    if args.output:
        check_destination(args.output, folder=True)
        from ..io.nodal_report import REPORT_FILE, TABLE_FILE
        from ..plots.nodal_figures import FIG1D_FILES
        from ..plots.nodal_plots import RENDER_FILE, VTK_FILE

        for name in (REPORT_FILE, TABLE_FILE, VTK_FILE, "plane_001.png", "plane_110.png", RENDER_FILE, *FIG1D_FILES):
            check_destination(Path(args.output) / name, overwrite=args.overwrite, parent_created=True)
    from ..scene._progress import Progress

    with Progress("nodal search", 1, not args.quiet) as bar:
        report = find_nodal_rings(model, tuple(args.window), spacing=args.spacing, full_zone=not args.planes_only)
        bar.advance()
    doc = report.to_dict()
    if args.output:
        written = _write_outputs(Path(args.output), report, doc, model, render=not args.no_render)
        doc["files"] = written
    if args.json:
        print_json(doc)
    else:
        print(report_table(report))
        if args.output:
            print_written(doc["files"])
    return 0


def _write_outputs(folder: Path, report, doc: dict, model, *, render: bool) -> list[str]:
    """Every file is written to a temporary name and renamed: nothing half-done is left."""
    from ..plots import nodal_figures, nodal_plots
    from ..io._common import atomic_path
    from ..io.nodal_report import REPORT_FILE, TABLE_FILE, report_table

    written = []
    with atomic_path(folder / REPORT_FILE) as tmp:
        tmp.write_text(json.dumps(doc, allow_nan=False, default=float) + "\n")
    written.append(str(folder / REPORT_FILE))
    with atomic_path(folder / TABLE_FILE) as tmp:
        tmp.write_text(report_table(report) + "\n")
    written.append(str(folder / TABLE_FILE))
    if report.rings:
        written.append(str(nodal_plots.write_vtk(folder / nodal_plots.VTK_FILE, report)))
        for name in sorted({r.plane for r in report.rings} & {"(001)", "(110)"}):
            tag = name.strip("()")
            written.append(str(nodal_plots.write_plane_plot(folder / f"plane_{tag}.png", report, name)))
        written += [str(p) for p in nodal_figures.write_fig1d(folder, report, model, render=render)]
        if render:
            written.append(str(nodal_plots.write_render(folder / nodal_plots.RENDER_FILE, report)))
    return written


main = entry_point(COMMAND)

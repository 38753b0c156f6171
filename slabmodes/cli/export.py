"""``slabmodes export``: one slab mode to VTK (.vtu), a ParaView animation (.pvd) and a 3D render (.png).

Only what the export needs is solved: the mode's own k∥, and vectors only in a
narrow window around it (see :func:`slabmodes.io.select_mode`).  With
``--from RESULT`` nothing is solved: the mode is taken from a saved Modes file.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import argparse

from ._common import (add_k_argument, add_model_arguments, entry_point, finite_float, k_from_args, model_from_args,
                      nonnegative_float, positive_float, positive_int, print_json, print_written)

COMMAND = "export"
HELP = "export one slab mode (by k∥ and frequency or index) to .vtu / .pvd / .png (default folder meshes/)"

FORMATS = ("vtu", "pvd", "png")


class _CutOrSide(argparse.Action):
    """``--surface`` names the cut (001, 110, 111) or the side of a degenerate pair (top, bottom); both may be given."""

    def __call__(self, parser, namespace, values, option_string=None):
        from ..lattice.cuts import CUTS

        cuts = list(getattr(namespace, "_cuts_given", []))
        sides = list(getattr(namespace, "_sides_given", []))
        for v in values:
            if v in CUTS:
                cuts.append(v)
            elif v in ("top", "bottom"):
                sides.append(v)
            else:
                parser.error(f"argument {option_string}: expected a cut ({', '.join(CUTS)}) and/or a side (top, bottom); "
                             f"got {v!r}")
        # One cut and one side at most: with two, the last one would win silently.
        for kind, given in (("cut", cuts), ("side", sides)):
            if len(given) > 1:
                parser.error(f"argument {option_string}: two {kind}s given ({' and '.join(given)}); give one "
                             f"{kind}" + (" and at most one side" if kind == "cut" else " and at most one cut"))
        namespace._cuts_given, namespace._sides_given = cuts, sides
        if cuts:
            namespace.cut = cuts[0]
        if sides:
            namespace.surface = sides[0]


def add_arguments(parser):
    from ..assembly import TERMINATIONS
    from ..solvers import BACKENDS

    src = parser.add_argument_group("which mode")
    src.add_argument("--layers", type=positive_int, metavar="N", help="number of layers N >= 1 (solve a slab)")
    src.add_argument("--from", dest="source", metavar="RESULT",
                     help="take the mode from a saved Modes file (.npz/.h5) instead of solving")
    add_k_argument(src)
    pick = src.add_mutually_exclusive_group(required=True)
    pick.add_argument("--frequency", type=nonnegative_float, metavar="F", help="the mode nearest to F kHz (>= 0)")
    pick.add_argument("--index", type=int, metavar="I", help="the I-th mode from the lowest (0-based)")
    src.add_argument("--surface", nargs="+", action=_CutOrSide, default=None, metavar="CUT|SIDE",
                     help="the cut 001, 110 or 111 (default 001) and/or, inside a degenerate top/bottom pair, "
                          "the side to take (top, bottom): e.g. --surface 111 top")
    parser.set_defaults(cut="001")
    src.add_argument("--top", choices=TERMINATIONS, default="free", help="top termination (default free)")
    src.add_argument("--bottom", choices=TERMINATIONS, default="free", help="bottom termination (default free)")
    src.add_argument("--half-width", type=positive_float, default=0.5, metavar="DF",
                     help="half width in kHz of the window solved around --frequency (default 0.5, widened if empty)")
    default_backend = "auto" if "auto" in BACKENDS else "dense"
    src.add_argument("--backend", choices=tuple(BACKENDS), default=default_backend,
                     help=f"eigensolver (default {default_backend})")
    add_model_arguments(parser)
    out = parser.add_argument_group("output")
    out.add_argument("--format", nargs="+", choices=FORMATS, default=list(FORMATS), dest="formats",
                     help="what to write (default: vtu pvd png)")
    out.add_argument("--output", "-o", default="meshes", metavar="DIR",
                     help="folder of the outputs, created if missing (default meshes)")
    out.add_argument("--name", metavar="STEM",
                     help="file stem, a plain name without folders (default from N, terminations, k∥, f, and the "
                          "--surface or --index asked for)")
    out.add_argument("--cells", nargs=2, type=positive_int, default=(6, 6), metavar=("NX", "NY"),
                     help="conventional cells of the in-plane patch (default 6 6)")
    out.add_argument("--phase", type=finite_float, default=0.0, metavar="DEG",
                     help="phase omega*t in degrees of the real displacement in the .vtu and .png (default 0)")
    out.add_argument("--frames", type=positive_int, default=None, metavar="M",
                     help="frames per period in the .pvd (default 24)")
    out.add_argument("--amplitude", type=positive_float, metavar="A",
                     help="largest bead amplitude in m (default 0.4 bead radii)")
    out.add_argument("--window-size", nargs=2, type=positive_int, default=None, metavar=("W", "H"),
                     help="PNG size in pixels (default 1600 1200)")
    out.add_argument("--depth-layers", type=positive_int, default=None, metavar="L",
                     help="layers shown below the surface in the PNG (default 6)")
    out.add_argument("--rotations", action="store_true", help="draw rotation-vector arrows in the PNG")
    out.add_argument("--save-modes", metavar="RESULT", help="also save the solved window as a Modes file (.npz/.h5)")
    out.add_argument("--overwrite", action="store_true", help="replace output files that exist")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _stem(shape, args) -> str:
    """Default file stem; the --surface or --index asked for is part of it, so the two members of a
    degenerate top/bottom pair (equal frequencies) never get the same name."""
    kx, ky = shape.k_pi_over_a
    cut = "" if shape.surface == "001" else f"{shape.surface}_"
    text = f"mode_{cut}N{shape.layers}_{shape.top}-{shape.bottom}_k{kx:.4g}_{ky:.4g}_f{shape.frequency_khz:.3f}kHz"
    if args.surface is not None:
        text += f"_{args.surface}"
    if args.index is not None:
        text += f"_index{args.index}"
    return re.sub(r"[^A-Za-z0-9_.+-]", "", text)


def check_name(name: str) -> str:
    """``--name`` as a plain file stem: it must not leave the output folder."""
    from ..errors import ParameterError

    if not name or name in (".", "..") or Path(name).name != name or "/" in name or "\\" in name:
        raise ParameterError(f"--name must be a plain file name without folders, got {name!r}")
    return name


#: Options of a solve that a mode read with --from does not use, by argparse dest.
FROM_IDLE = {"k": "--k", "top": "--top", "bottom": "--bottom", "half_width": "--half-width", "backend": "--backend",
             "stiffness": "--stiffness", "radius": "--radius", "density": "--density", "surface": "--surface"}


def _select(args):
    """(slab, modes, chosen) from a solve or from a saved file."""
    import numpy as np

    from ..assembly import Slab
    from ..errors import ParameterError
    from ..io import load_result, result_metadata, select_mode, slab_from_metadata
    from ..solvers import Modes

    if (args.layers is None) == (args.source is None):
        raise ParameterError("give exactly one of --layers N (solve) and --from RESULT (saved modes)")
    if args.source is not None:
        from .._validate import exclusive

        for dest, option in FROM_IDLE.items():  # the saved file fixes these: given, they would do nothing
            exclusive("--from", option, True, dest in getattr(args, "typed", ()), "the mode comes from the file")
        modes = load_result(args.source)
        if not isinstance(modes, Modes) or modes.vectors is None:
            raise ParameterError(f"--from needs a Modes file saved with vectors, got {args.source!r}")
        slab = slab_from_metadata(result_metadata(args.source)).finalized()
        if args.index is not None:
            if not 0 <= args.index < len(modes):
                raise ParameterError(f"--index must be in 0..{len(modes) - 1} for {args.source!r}, got {args.index}")
            return slab, modes, args.index
        return slab, modes, int(np.argmin(np.abs(modes.frequencies_khz - args.frequency)))
    if args.k is None:
        raise ParameterError("--k KX KY is needed with --layers")
    if args.index is not None and args.index < 0:
        raise ParameterError(f"--index must be >= 0, got {args.index}")
    args.k = k_from_args(args.k, args.cut)
    slab = Slab(args.layers, top=args.top, bottom=args.bottom, model=model_from_args(args), surface=args.cut).finalized()
    if args.frequency is not None:
        _check_mode_near(slab, args.k, args.frequency, args.half_width)
    modes, chosen = select_mode(slab, args.k, frequency_khz=args.frequency, index=args.index,
                                half_width_khz=args.half_width, surface=args.surface, backend=args.backend)
    return slab, modes, chosen


#: ``--frequency F`` picks the mode nearest to F; when every mode of the slab lies more than this many
#: ``--half-width`` below F there is no mode near it (``--frequency 1e6`` found the 163.7 kHz top mode).
NEAR_HALF_WIDTHS = 10


def _check_mode_near(slab, k, frequency_khz: float, half_width_khz: float) -> None:
    """Refuse, by inertia count before solving, a ``--frequency`` above the whole spectrum of the slab at k∥."""
    import numpy as np

    from ..errors import ParameterError
    from ..solvers._inertia import counts_below, from_layer_blocks
    from ..units import KHZ, hz_to_omega2

    below = max(frequency_khz - NEAR_HALF_WIDTHS * half_width_khz, 0.0)
    shifts = hz_to_omega2(np.array([below * KHZ]))
    n = int(counts_below(from_layer_blocks(slab.layer_blocks(np.asarray(k, dtype=float)[None])), shifts)[0][0][0])
    if n >= slab.n_dof:
        raise ParameterError(f"--frequency {frequency_khz:g} kHz: no mode near it, every one of the {slab.n_dof} modes "
                             f"of the slab at k∥ = ({k[0]:g}, {k[1]:g}) pi/a is below {below:g} kHz "
                             f"({NEAR_HALF_WIDTHS} x --half-width under F)")


#: Defaults of the options that belong to one format: None in the parser, so that one given for a format
#: not written (``--frames`` without pvd), where it would do nothing, is refused by name.
FORMAT_OPTIONS = {"frames": ("--frames", "pvd", 24), "window_size": ("--window-size", "png", (1600, 1200)),
                  "depth_layers": ("--depth-layers", "png", 6), "rotations": ("--rotations", "png", False)}


def _check_render(args) -> None:
    """Options of formats not written, the PNG's optional package and its pixels, before any work."""
    import importlib.util

    from .. import _limits
    from .._validate import only_with
    from ..errors import ParameterError

    args.given = {name for name in FORMAT_OPTIONS if getattr(args, name) not in (None, False)}
    for name, (option, fmt, default) in FORMAT_OPTIONS.items():
        only_with(option, getattr(args, name) not in (None, False), f"--format {fmt}", fmt in args.formats,
                  f"it sets the .{fmt}")
        if getattr(args, name) is None:
            setattr(args, name, default)

    if "png" in args.formats:
        if importlib.util.find_spec("pyvista") is None:
            raise ParameterError("--format png needs pyvista (pip install 'slabmodes[render]'); "
                                 "or leave png out of --format")
        _limits.render_pixels(*args.window_size)


def _check_sizes(args, layers: int) -> None:
    """The unfolded patch (cells x layers beads) and the animation (frames x beads), before they are made."""
    from .. import _limits
    from .._validate import at_most

    _limits.slab_layers(layers)
    if "depth_layers" in args.given:  # the default 6 is the whole of a thinner slab
        at_most("--depth-layers", args.depth_layers, f"the {layers} layers of the slab", layers)
    beads = _limits.export_shape(args.cells, layers)
    if "pvd" in args.formats:
        _limits.pvd_frames(args.frames, beads, args.output)


def run(args) -> int:
    from ..io import RESULT_FORMATS, mode_shape, pvd, save_result, vtu
    from ..plots import render
    from ..errors import OutputError, ParameterError
    from ..scene._progress import Progress
    from ._common import check_destination, check_destinations

    folder = Path(args.output)
    check_destination(folder, folder=True)
    if args.name is not None:
        check_name(args.name)
    if args.save_modes is not None and Path(args.save_modes).suffix.lower() not in RESULT_FORMATS:
        raise ParameterError(f"--save-modes must end in {', '.join(RESULT_FORMATS)}, got {args.save_modes!r}")
    if args.save_modes is not None:  # known before the solve (the other names need its frequency)
        check_destination(args.save_modes, overwrite=args.overwrite)
    _check_render(args)
    if args.layers is not None:  # a saved mode's layers are known once it is read (no solve either way)
        _check_sizes(args, args.layers)
    with Progress("solve", 1, not args.quiet) as bar:
        slab, modes, chosen = _select(args)
        bar.advance()
    if args.layers is None:
        _check_sizes(args, slab.n_layers)
    shape = mode_shape(slab, modes, chosen, cells=tuple(args.cells), amplitude_m=args.amplitude)
    stem = args.name or _stem(shape, args)
    phase = math.radians(args.phase)
    targets = {fmt: folder / f"{stem}.{fmt}" for fmt in args.formats}
    destinations = list(targets.values()) + ([Path(args.save_modes)] if args.save_modes else [])
    # Every destination is checked before anything is written: a refused one leaves no partial export.
    check_destinations(destinations, overwrite=args.overwrite, created_folder=folder)
    frames = folder / f"{stem}_frames"  # the animation's frames, beside the .pvd
    if "pvd" in targets and frames.exists() and not args.overwrite:
        raise OutputError(f"output {str(frames)!r} exists; pass --overwrite to replace it")
    overwrite = args.overwrite
    written = []
    # All or nothing: the command's output set (cli._common.report_errors) puts the files in place together.
    with Progress("write", len(destinations) + ("pvd" in targets), not args.quiet) as bar:
        if args.save_modes:
            written.append(save_result(args.save_modes, modes, slab=slab, overwrite=overwrite))
            bar.advance()
        if "vtu" in targets:
            written.append(vtu.write(targets["vtu"], shape, phase_rad=phase, overwrite=overwrite))
            bar.advance()
        if "pvd" in targets:
            written.append(pvd.write(targets["pvd"], shape, n_frames=args.frames, overwrite=overwrite))
            bar.advance(2)
        if "png" in targets:
            written.append(render.write(targets["png"], shape, phase_rad=phase, window_size=tuple(args.window_size),
                                        depth_layers=args.depth_layers, rotations=args.rotations,
                                        overwrite=overwrite))
            bar.advance()
    info = shape.info
    if args.json:
        print_json({"frequency_khz": shape.frequency_khz, "k_pi_over_a": shape.k_pi_over_a, "surface": shape.surface,
                    "layers": shape.layers,
                    "top": shape.top, "bottom": shape.bottom, "beads": shape.n_beads,
                    "weight_top": info.get("weight_top"), "weight_bottom": info.get("weight_bottom"),
                    "solved_window_khz": None if modes.window_hz is None else [w / 1e3 for w in modes.window_hz],
                    "modes_solved": len(modes), "files": [str(p) for p in written]})
    else:
        print(f"mode at {shape.frequency_khz:.6f} kHz, k∥ = ({shape.k_pi_over_a[0]:g}, {shape.k_pi_over_a[1]:g}) pi/a, "
              f"{shape.n_beads} beads")
        print_written(written, indent="  ")
    return 0


main = entry_point(COMMAND)

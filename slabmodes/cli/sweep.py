"""``slabmodes sweep``: the projected gap and its surface states over a grid of one or two design knobs."""
from __future__ import annotations

from pathlib import Path

from ..errors import ParameterError
from ._common import entry_point, finite_float, positive_int, print_json, print_written
from .._status import Stages
from ._design_args import add_design_arguments, cache_folder, fixed_values, terminations, vary_bounds

COMMAND = "sweep"
HELP = ("projected gap edges and surface states at one k∥ (pi/a) over a grid of one or two design knobs "
        "(bridge, material, bead size or stiffnesses)")


def add_arguments(parser):
    from ..design import OUTPUTS, PARAMETERS

    parser.add_argument("--vary", nargs=4, action="append", required=True,
                        metavar=("NAME", "START", "STOP", "COUNT"),
                        help="a swept knob and its grid (once or twice). NAME: " + ", ".join(PARAMETERS))
    parser.add_argument("--log", action="store_true", help="geometric instead of linear grids")
    parser.add_argument("--k", nargs=2, type=finite_float, required=True, metavar=("KX", "KY"),
                        help="in-plane wavevector in units of pi/a")
    parser.add_argument("--terminations", type=str, default="free", metavar="LIST",
                        help="comma-separated surface terminations (free, wall, fixed; default free)")
    parser.add_argument("--outputs", type=str, default="gap,states,decay,class", metavar="LIST",
                        help=f"what to compute per point, comma-separated from {', '.join(OUTPUTS)} "
                             "(default gap,states,decay,class)")
    add_design_arguments(parser)
    parser.add_argument("-o", "--output", metavar="FILE", help="result file (.npz, .h5)")
    parser.add_argument("--plot", metavar="FILE", help="line plot or 2-D maps (.png, .pdf, .svg)")
    parser.add_argument("--overwrite", action="store_true", help="replace the --output and --plot files if they exist")
    parser.add_argument("--json", action="store_true",
                        help='print {"points": [{"params", "gap_khz", "surface_states": [...]}]}')


def axes_of(vary, log: bool):
    """Axis objects of the --vary options; a bad value is named in one line, a grid too large is refused
    (:func:`slabmodes._limits.sweep_points`) before any of it is made."""
    from .. import _limits, _validate
    from ..design import Axis, PARAMETERS
    from ..errors import ParameterError

    grids = []
    for name, start, stop, count in vary:
        if name not in PARAMETERS:
            from ..design import check_value

            check_value(name, 1.0)  # unknown NAME, with a did-you-mean
        values = vary_bounds(name, (("START", start), ("STOP", stop)))
        try:
            n = positive_int(count)
        except Exception:
            raise ParameterError(f"--vary {name}: COUNT must be an integer >= 1, got {count!r}") from None
        if n > 1:
            _validate.increasing_range(f"--vary {name}", values[0], values[1])
        grids.append((name, values[0], values[1], n))
    _limits.sweep_points([(name, n) for name, _, _, n in grids])
    axes = []
    for name, start, stop, n in grids:
        try:
            axes.append(Axis.grid(name, start, stop, n, log))
        except ParameterError as exc:
            raise ParameterError(f"--vary {name}: {exc}") from None
    return axes


def outputs_of(text: str) -> tuple:
    """``--outputs a,b``: known names, at least one (an empty list would compute nothing)."""
    from .._validate import nonempty_list
    from ..design import OUTPUTS

    return nonempty_list("--outputs", (o.strip() for o in text.split(",") if o.strip()), OUTPUTS)


def run(args) -> int:
    from ..design import sweep
    from ..io import RESULT_FORMATS
    from ._common import check_destinations

    from .._validate import gap_above_band

    from .._validate import only_with

    only_with("--overwrite", args.overwrite, "--output or --plot", bool(args.output or args.plot),
              "nothing else is written")
    axes = axes_of(args.vary, args.log)
    outputs = outputs_of(args.outputs)
    gap_above_band(args.gap_above_band, name="--gap-above-band")
    if args.output and Path(args.output).suffix.lower() not in RESULT_FORMATS:
        raise ParameterError(f"--output must be a result file ending in {', '.join(RESULT_FORMATS)}, "
                             f"got {args.output!r}")
    if args.plot and Path(args.plot).suffix.lower() not in (".png", ".pdf", ".svg"):
        raise ParameterError(f"--plot must end in .png, .pdf or .svg, got {args.plot!r}")
    check_destinations([p for p in (args.output, args.plot) if p], overwrite=args.overwrite)
    # a bar per stage on a terminal, status lines in a log; a failed stage leaves only the error line
    with Stages(not args.quiet) as progress:
        result = sweep(axes, args.k, terminations=terminations(args.terminations), outputs=outputs,
                       fixed=fixed_values(args.set), gap_above_band=args.gap_above_band,
                       cache_dir=cache_folder(args), progress=progress)
    if result.mpi_rank != 0:  # every rank holds the result; rank 0 writes and prints
        return 0
    written = []
    if args.output:
        from ..io import sweepfile

        written.append(sweepfile.write(args.output, result, overwrite=args.overwrite))
    if args.plot:
        from ..plots import sweepplots

        written.append(sweepplots.write(args.plot, result, overwrite=args.overwrite))
    if args.json:
        print_json({"points": result.records()})
        return 0
    k = result.k_pi_over_a
    names = [a.name for a in result.axes]
    print(f"sweep of {' x '.join(names)} at k∥ = ({k[0]:g}, {k[1]:g}) pi/a: {len(result.points)} points, "
          f"{result.evaluated} distinct designs computed, {result.loaded} from the cache; "
          + (f"gap above band {result.bands_below}" if result.bands_below is not None else "no projected gap"))
    print("  ".join(f"{n:>14}" for n in names) + f"  {'gap (kHz)':>21}  surface states (kHz, class, decay layers)")
    for p in result.points:
        gap = "closed" if p.gap_hz is None else f"{p.gap_hz[0] / 1e3:.4f}-{p.gap_hz[1] / 1e3:.4f}"
        states = ", ".join(f"{s.termination} {s.frequency_hz / 1e3:.4f}"
                           + (f" {s.mode_class}" if s.mode_class else "")
                           + (f" {s.decay_length_layers:.2f}" if s.decay_length_layers is not None else "")
                           for s in p.states)
        print("  ".join(f"{p.params[n]:14.6g}" for n in names) + f"  {gap:>21}  {states or '-'}")
    if len(result.axes) == 1:
        from ..design import locate_transitions

        for e in locate_transitions(result, cache_dir=cache_folder(args)):
            print(f"{e['event']} at {names[0]} = {e['at']:.9g} (between {e['between'][0]:.6g} and "
                  f"{e['between'][1]:.6g})")
    print_written(written)
    return 0


main = entry_point(COMMAND)

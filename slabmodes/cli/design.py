"""``slabmodes design``: the knob values that put a surface state at a target frequency, centre it in its gap,
or maximise the gap, with the sensitivity d f / d parameter."""
from __future__ import annotations

from ._common import entry_point, finite_float, print_json
from .._status import Stages
from ._design_args import add_design_arguments, cache_folder, fixed_values, vary_bounds

COMMAND = "design"
HELP = ("inverse design: knob values (within bounds) that put a surface state at --target-frequency (kHz), "
        "centre it in its gap, or maximise the gap; reports d f / d parameter")


def add_arguments(parser):
    from ..assembly import TERMINATIONS
    from ..design import PARAMETERS

    parser.add_argument("--vary", nargs=3, action="append", required=True, metavar=("NAME", "LOW", "HIGH"),
                        help="a knob and its bounds (once or twice). NAME: " + ", ".join(PARAMETERS))
    parser.add_argument("--target-frequency", type=finite_float, metavar="F",
                        help="put the followed surface state at F kHz")
    parser.add_argument("--centre", "--center", action="store_true", help="put the followed state mid-gap")
    parser.add_argument("--maximize-gap", action="store_true",
                        help="maximise the relative gap width (with two knobs and a target: subject to it)")
    parser.add_argument("--k", nargs=2, type=finite_float, default=(1.9, 0.0), metavar=("KX", "KY"),
                        help="in-plane wavevector in units of pi/a (default 1.9 0)")
    parser.add_argument("--termination", choices=TERMINATIONS, default="free",
                        help="whose surface state is followed (default free)")
    parser.add_argument("--state", type=int, default=0, metavar="I",
                        help="which state of the gap, from the lowest (default 0)")
    add_design_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from ..design import design
    from ..errors import ParameterError

    vary = [(name, *vary_bounds(name, (("LOW", low), ("HIGH", high)))) for name, low, high in args.vary]
    from .._validate import gap_above_band

    gap_above_band(args.gap_above_band, name="--gap-above-band")
    if args.state < 0:
        raise ParameterError(f"--state must be >= 0, got {args.state}")
    # a bar per stage on a terminal, status lines in a log; a failed stage leaves only the error line
    with Stages(not args.quiet) as progress:
        result = design(vary, args.k, target_frequency_hz=None if args.target_frequency is None
                        else args.target_frequency * 1e3, centre=args.centre, maximize_gap=args.maximize_gap,
                        termination=args.termination, state_index=args.state, fixed=fixed_values(args.set),
                        gap_above_band=args.gap_above_band, cache_dir=cache_folder(args), progress=progress)
    if result.mpi_rank != 0:  # every rank holds the result; rank 0 writes and prints
        return 0
    if args.json:
        print_json(result.record())
        return 0
    rec = result.record()
    print(f"{result.objective} at k∥ = ({args.k[0]:g}, {args.k[1]:g}) pi/a, {result.termination} state #"
          f"{result.state_index}: {result.evaluations} designs evaluated")
    for name, value in result.values.items():
        print(f"  {name} = {value:.10g}")
    if rec["state_frequency_khz"] is not None:
        print(f"  state {rec['state_frequency_khz']:.9f} kHz" + (f" (target residual {rec['residual_khz']:.2e} kHz)"
                                                                 if rec["residual_khz"] is not None else ""))
    if rec["gap_khz"] is not None:
        lo, hi = rec["gap_khz"]
        pos = "" if rec["position_in_gap"] is None else f", state at {rec['position_in_gap']:.4f} of the gap"
        print(f"  gap {lo:.6f}-{hi:.6f} kHz (width {hi - lo:.6f} kHz{pos})")
    for name, s in rec["sensitivity"].items():
        parts = []
        if s["state_khz_per_unit"] is not None:
            parts.append(f"d f/d {name} = {s['state_khz_per_unit']:.6g} kHz per unit "
                         f"(d ln f/d ln p = {s['log_derivative']:.6g}"
                         + (f", exactly {s['exact_log_derivative']:g}" if s["exact_log_derivative"] is not None else "")
                         + ")")
        if s["gap_lower_khz_per_unit"] is not None:
            parts.append(f"gap edges {s['gap_lower_khz_per_unit']:.6g}, {s['gap_upper_khz_per_unit']:.6g} kHz per unit")
        print(f"  sensitivity to {name}: " + "; ".join(parts))
    return 0


main = entry_point(COMMAND)

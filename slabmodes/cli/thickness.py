"""``slabmodes thickness``: the thinnest slab whose surface-state frequency meets a target error."""
from __future__ import annotations

from ._common import (add_k_argument, add_model_arguments, add_surface_argument, entry_point, finite_float, k_from_args,
                      model_from_args, positive_int, print_json)

COMMAND = "thickness"
HELP = ("thinnest slab whose surface state near a frequency (kHz) at k∥ (pi/a) is within a relative error "
        "of the semi-infinite crystal")


#: A surface state farther than this from --frequency is named as such in the answer (kHz).
FAR_KHZ = 1.0


def add_arguments(parser):
    from ..assembly import TERMINATIONS

    add_surface_argument(parser)
    add_k_argument(parser, required=True)
    parser.add_argument("--frequency", type=finite_float, required=True, metavar="F",
                        help="frequency of interest in kHz, inside a projected bulk gap")
    parser.add_argument("--rtol", type=finite_float, default=1e-8, metavar="E",
                        help="target relative frequency error (default 1e-8)")
    parser.add_argument("--top", choices=TERMINATIONS, default="free", help="top termination (default free)")
    parser.add_argument("--bottom", choices=TERMINATIONS, default="free", help="bottom termination (default free)")
    parser.add_argument("--calibration", nargs=2, type=positive_int, default=(12, 20), metavar=("N1", "N2"),
                        help="the two thin calibration slabs (default 12 20)")
    parser.add_argument("--check", action="store_true",
                        help="also solve the chosen slab and its neighbours and step until exact")
    add_model_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no status on stderr (shown only when it is long)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from ..analysis import choose_thickness

    from .._status import Progress

    k = k_from_args(args.k, args.surface)
    with Progress("thickness", 1, not args.quiet, only_if_slow=True) as bar:
        choice = choose_thickness(model_from_args(args), k, args.frequency * 1e3, args.rtol, top=args.top,
                                  bottom=args.bottom, calibration_layers=tuple(args.calibration), check=args.check,
                                  surface=args.surface)
        bar.advance()
    distance_khz = abs(choice.reference_hz / 1e3 - args.frequency)
    far = distance_khz > FAR_KHZ
    if args.json:
        print_json({"frequency_asked_khz": args.frequency, "distance_khz": distance_khz,
                    "layers": choice.layers, "predicted_layers": choice.predicted_layers,
                    "target_rtol": choice.target_rtol, "reference_khz": choice.reference_hz / 1e3,
                    "decay_length_layers": choice.decay_length_layers, "prefactor": choice.prefactor,
                    "calibration_layers": list(choice.calibration_layers),
                    "calibration_rtol": list(choice.calibration_rtol),
                    "measured_rtol": {str(n): e for n, e in choice.measured_rtol.items()},
                    "gap_khz": [g / 1e3 for g in choice.gap_hz], "k_pi_over_a": choice.k_pi_over_a,
                    "top": choice.top, "bottom": choice.bottom, "surface": choice.surface,
                    "envelope_layers": choice.envelope_layers})
        return 0
    if far:
        print(f"note: no surface state near {args.frequency:g} kHz; the nearest is {choice.reference_hz / 1e3:.6f} kHz, "
              f"{distance_khz:.3f} kHz away: the answer is about that state")
    print(f"surface state {choice.reference_hz / 1e3:.9f} kHz (semi-infinite, gap "
          f"{choice.gap_hz[0] / 1e3:.4f}-{choice.gap_hz[1] / 1e3:.4f} kHz) at k = ({k[0]:g}, {k[1]:g}) pi/a, "
          f"({choice.surface}) surface, top {choice.top}, bottom {choice.bottom}")
    (n1, n2), (e1, e2) = choice.calibration_layers, choice.calibration_rtol
    envelope = (f" (errors oscillate with N: their envelope over {choice.envelope_layers} layers)"
                if choice.envelope_layers > 1 else "")
    print(f"  calibration: N={n1}: {e1:.3e}, N={n2}: {e2:.3e}{envelope} -> decay length "
          f"{choice.decay_length_layers:.3f} layers")
    print(f"  layers: {choice.layers} for relative error <= {choice.target_rtol:g} "
          f"(model predicts {choice.predicted_rtol(choice.layers):.2e})")
    return 0


main = entry_point(COMMAND)

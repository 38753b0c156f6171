"""``slabmodes bulk``: the six bulk frequencies at one k."""
from __future__ import annotations

from ._common import add_model_arguments, entry_point, model_from_args, print_json, wavevector

COMMAND = "bulk"
HELP = "bulk FCC frequencies at one wavevector (k in units of pi/a)"


def add_arguments(parser):
    parser.add_argument("--k", nargs=3, type=wavevector, required=True, metavar=("KX", "KY", "KZ"),
                        help="wavevector in units of pi/a")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from ..assembly import bulk_modes

    model = model_from_args(args)
    f_khz = bulk_modes(model, args.k) / 1e3
    if args.json:
        print_json({"k_pi_over_a": list(args.k), "frequencies_khz": f_khz})
    else:
        print(f"k = ({args.k[0]:g}, {args.k[1]:g}, {args.k[2]:g}) pi/a")
        for i, f in enumerate(f_khz):
            print(f"  band {i + 1}: {f:12.6f} kHz")
    return 0


main = entry_point(COMMAND)

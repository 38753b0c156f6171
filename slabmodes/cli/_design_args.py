"""Arguments shared by ``slabmodes sweep`` and ``slabmodes design``: knobs, fixed values, the cache (private)."""
from __future__ import annotations

from ._common import finite_float

__all__ = ["add_design_arguments", "vary_bounds", "fixed_values", "terminations", "cache_folder"]


def add_design_arguments(parser) -> None:
    from ..design import PARAMETERS

    parser.add_argument("--set", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"),
                        help="hold a knob at VALUE (SI units; bridge sizes as fractions of r_b); others take "
                             "the paper's values. NAME: " + ", ".join(PARAMETERS))
    parser.add_argument("--gap-above-band", type=int, metavar="N",
                        help="follow the projected gap above bulk band N (1-5; default: the gap open at most points)")
    parser.add_argument("--no-cache", action="store_true",
                        help="do not read or write the per-design cache ($SLABMODES_CACHE/design)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress on stderr (a bar on a terminal, one status line per stage otherwise)")


def vary_bounds(name: str, labelled) -> list[float]:
    """The numbers of one ``--vary NAME ...`` from its ``(label, text)`` pairs; a bad one is named in one line."""
    from ..errors import ParameterError

    values = []
    for label, text in labelled:
        try:
            values.append(finite_float(text))
        except Exception:
            raise ParameterError(f"--vary {name}: {label} must be a finite number, got {text!r}") from None
    return values


def fixed_values(pairs) -> dict:
    from ..design import check_value

    out = {}
    for name, text in pairs:
        try:
            value = finite_float(text)
        except Exception:
            raise ValueError(f"--set {name}: VALUE must be a finite number, got {text!r}") from None
        out[name] = check_value(name, value)
    return out


def terminations(text: str) -> tuple:
    from ..assembly import TERMINATIONS

    names = tuple(t.strip() for t in text.split(",") if t.strip())
    for t in names or ("",):
        if t not in TERMINATIONS:
            raise ValueError(f"--terminations: unknown termination {t!r} (allowed: {', '.join(TERMINATIONS)})")
    return names


def cache_folder(args):
    if args.no_cache:
        return None
    from ..scene import default_cache_dir

    return default_cache_dir()

"""The ``slabmodes`` command line: a thin layer over the library.

Every subcommand is one module of this package (``bulk.py``, ``slab.py``, ...)
exposing ``COMMAND``, ``HELP``, ``add_arguments(parser)``, ``run(args) -> int``
and ``main(argv=None) -> int``.  Modules whose names start with ``_`` are
helpers.  Library exceptions become one line on stderr and exit code 2;
Ctrl-C exits with 130; ``slabmodes`` without arguments prints usage (exit 2).

One meaning per option word, in every subcommand and scene key:

==================  ===========================================================
``--output``, -o    where the results go: the FILE for commands that write one
                    result (``path``, ``spectral``: its PNG goes beside it with
                    the same stem; ``plot``: one or more PNG/PDF files), the
                    FOLDER, created if missing, for commands that write a set
                    (``run``, ``drive``, ``export``, ``nodal``)
``--overwrite``     replace outputs that exist; without it an existing file is
                    never replaced (the command stops before any work)
``--k KX KY``       in-plane wavevector k∥ in pi/a (|k| <= 1e6)
``--window A B``    frequency window in kHz, (A, B]
``--colour-by``     band-dot colours (scene key ``colour_by``)
``--broadening-khz`` Lorentzian half-width in kHz (scene key ``broadening_khz``)
``--quiet``         no progress on stderr (a bar on a terminal, one status
                    line per stage otherwise)
``--json``          one JSON object on stdout instead of text
==================  ===========================================================

Options are never abbreviated (``allow_abbrev=False``): ``--surface`` is not
``--surface-layers``.  Frequencies are in kHz, wavevectors in pi/a and model
parameters in SI units, with the unit in every long option that is not one of
these (``--half-width`` kHz, ``--amplitude`` m).
"""
from __future__ import annotations

import importlib
import pkgutil
import sys

from ._warnings import one_line_warnings
from ._common import OneLineParser, interrupted, report_errors

__all__ = ["main", "subcommands"]


def _module_names() -> list[str]:
    """Names of the subcommand modules (each module's name is its ``COMMAND``), without importing them."""
    return sorted(info.name for info in pkgutil.iter_modules(__path__) if not info.name.startswith("_"))


def subcommands(only: str | None = None) -> dict:
    """``{name: module}`` of every subcommand module in this package (or of the one named ``only``)."""
    found = {}
    for name in _module_names():
        if only is not None and name != only:
            continue
        module = importlib.import_module(f"{__name__}.{name}")
        found[module.COMMAND] = module
    return dict(sorted(found.items()))


def build_parser(only: str | None = None) -> OneLineParser:
    """The whole parser, or with ``only`` the parser of that one subcommand (a command run imports
    its own module, not the other twelve with their libraries: 0.06-0.09 s of every start-up)."""
    from .. import __version__

    parser = OneLineParser(prog="slabmodes", description="Vibration eigenmodes of FCC granular slabs.")
    parser.add_argument("--version", action="version", version=f"slabmodes {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for name, module in subcommands(only).items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``slabmodes`` console script."""
    one_line_warnings()  # a discarded cache record or an unwritable cache: one line each
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        parser = build_parser(argv[0] if argv and argv[0] in _module_names() else None)
        if not argv:  # as every Unix tool: usage, not a computation
            sys.stderr.write(parser.format_help())
            return 2
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help / --version (0), or a bad argument already reported in one line (2)
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt:
        return interrupted()
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 0
    return report_errors(args._run, args)

"""The ``slabmodes`` command line: a thin layer over the library.

Every subcommand is one module of this package (``bulk.py``, ``slab.py``, ...)
exposing ``COMMAND``, ``HELP``, ``add_arguments(parser)``, ``run(args) -> int``
and ``main(argv=None) -> int``.  Modules whose names start with ``_`` are
helpers.  Library exceptions become one line on stderr and exit code 2.
"""
from __future__ import annotations

import importlib
import pkgutil
import sys

from ._common import OneLineParser, report_errors

__all__ = ["main", "subcommands"]


def subcommands() -> dict:
    """``{name: module}`` of every subcommand module in this package."""
    found = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        found[module.COMMAND] = module
    return dict(sorted(found.items()))


def build_parser() -> OneLineParser:
    from .. import __version__

    parser = OneLineParser(prog="slabmodes", description="Vibration eigenmodes of FCC granular slabs.")
    parser.add_argument("--version", action="version", version=f"slabmodes {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for name, module in subcommands().items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``slabmodes`` console script."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        argv = ["run"] if "run" in subcommands() else ["--help"]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help / --version (0), or a bad argument already reported in one line (2)
        return exc.code if isinstance(exc.code, int) else 0
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 0
    return report_errors(args._run, args)

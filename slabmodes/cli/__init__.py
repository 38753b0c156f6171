"""The ``slabmodes`` command line: a thin layer over the library.

Every subcommand is one module of this package (``bulk.py``, ``slab.py``, ...)
exposing ``COMMAND``, ``HELP``, ``add_arguments(parser)``, ``run(args) -> int``
and ``main(argv=None) -> int``.  Modules whose names start with ``_`` are
helpers.  Library exceptions become one line on stderr and exit code 2;
Ctrl-C exits with 130; a reader that closes the pipe (``slabmodes ... | head``)
ends the command silently with 141, as the shell reports a tool ended by
SIGPIPE; ``slabmodes`` without arguments prints usage (exit 2).  A misspelt
option or command is refused with a did-you-mean.  Sizes are checked against
an estimate of their memory and time before any work (:mod:`slabmodes._limits`),
and options that conflict or do nothing in the mode given are refused naming
both (the rules shared with scenes live in :mod:`slabmodes._validate`).

One meaning per option word, in every subcommand and scene key:

==================  ===========================================================
``--output``, -o    where the results go: the FILE for commands that write one
                    result (``path``, ``spectral``: its PNG goes beside it with
                    the same stem; ``plot``: one or more PNG/PDF files; its
                    folder must exist), the FOLDER, created if missing, for
                    commands that write a set (``run``, ``drive``, ``export``,
                    ``nodal``)
``--overwrite``     replace outputs that exist; without it an existing file is
                    never replaced (the command stops before any work)
``--k KX KY``       in-plane wavevector k∥ in pi/a (|k| <= 1e6)
``--window A B``    frequency window in kHz, (A, B]
``--colour-by``     band-dot colours (scene key ``colour_by``)
``--broadening-khz`` Lorentzian half-width in kHz (scene key ``broadening_khz``)
``--quiet``         no status on stderr (a bar on a terminal; off it a line
                    per stage, and for a stage past 2 s a line when it runs
                    and every 30 s: :mod:`slabmodes._status`)
``--json``          one JSON object on stdout instead of text
==================  ===========================================================

Options are never abbreviated (``allow_abbrev=False``): ``--surface`` is not
``--surface-layers``.  Frequencies are in kHz, wavevectors in pi/a and model
parameters in SI units, with the unit in every long option that is not one of
these (``--half-width`` kHz, ``--amplitude`` m).
"""
from __future__ import annotations

import importlib
import os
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


def _subparser(parser: OneLineParser, name: str):
    for action in parser._subparsers._group_actions:  # argparse keeps its subparsers on the action
        if name in getattr(action, "choices", {}):
            return action.choices[name]
    return None


def _misspelt_option(parser: OneLineParser, argv: list[str]) -> None:
    """Refuse an option the subcommand does not have, with a did-you-mean (``--windw`` -> ``--window``).

    Checked before argparse parses: a misspelt required option would otherwise be reported as
    missing (``the following arguments are required: --window``) without naming what was typed.
    """
    sub = _subparser(parser, argv[0])
    if sub is None:
        return
    known = [o for o in sub._option_string_actions if o.startswith("--")]
    for token in argv[1:]:
        if token == "--":
            break
        option = token.split("=", 1)[0]
        if option.startswith("--") and len(option) > 2 and option not in sub._option_string_actions:
            import difflib  # (only for a misspelt option: not a cost of every run)

            close = difflib.get_close_matches(option, known, n=1, cutoff=0.6)
            sub.error(f"unrecognized arguments: {option}" + (f"; did you mean {close[0]}?" if close else
                                                         f" (slabmodes {argv[0]} --help lists them)"))


def _typed_options(parser: OneLineParser, argv: list[str]) -> frozenset:
    """``dest`` of every option the user typed (not a default): the mode checks name what does nothing."""
    sub = _subparser(parser, argv[0]) if argv else None
    if sub is None:
        return frozenset()
    typed = set()
    for token in argv[1:]:
        if token == "--":
            break
        action = sub._option_string_actions.get(token.split("=", 1)[0]) if token.startswith("-") else None
        if action is not None:
            typed.add(action.dest)
    return frozenset(typed)


def _unknown_command(parser: OneLineParser, word: str) -> None:
    import difflib

    names = _module_names()
    close = difflib.get_close_matches(word, names, n=1, cutoff=0.6)
    parser.error(f"unknown command {word!r}" + (f"; did you mean {close[0]!r}?" if close else "")
                 + f" (commands: {', '.join(names)})")


def main(argv=None) -> int:
    """Entry point of the ``slabmodes`` console script."""
    from ._common import broken_pipe

    try:
        code = _main(argv)
        sys.stdout.flush()  # here, not at interpreter exit, so that a closed pipe is handled
    except BrokenPipeError:  # slabmodes ... | head: the reader has what it wanted
        return broken_pipe()
    return code


def _main(argv) -> int:
    one_line_warnings()  # a discarded cache record or an unwritable cache: one line each
    try:
        argv = [os.fspath(a) if isinstance(a, os.PathLike) else a for a in (sys.argv[1:] if argv is None else argv)]
        # A command's run builds its own parser only; so does --version (which needs none of the twelve).
        only = argv[0] if argv and argv[0] in _module_names() else ("" if argv == ["--version"] else None)
        parser = build_parser(only)
        if not argv:  # as every Unix tool: usage, not a computation
            sys.stderr.write(parser.format_help())
            return 2
        if not argv[0].startswith("-") and argv[0] not in _module_names():
            _unknown_command(parser, argv[0])
        if argv[0].startswith("--") and argv[0].split("=", 1)[0] not in parser._option_string_actions:
            import difflib

            close = difflib.get_close_matches(argv[0], ["--version", "--help"], n=1, cutoff=0.6)
            parser.error(f"unrecognized arguments: {argv[0]}" + (f"; did you mean {close[0]}?" if close else
                                                                 " (slabmodes --help lists the commands)"))
        _misspelt_option(parser, argv)
        args = parser.parse_args(argv)
        args.typed = _typed_options(parser, argv)
    except SystemExit as exc:  # --help / --version (0), or a bad argument already reported in one line (2)
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt:
        return interrupted()
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 0
    return report_errors(args._run, args)

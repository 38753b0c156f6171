"""Shared pieces of the subcommands: one-line errors, model options, output."""
from __future__ import annotations

import argparse
import json
import math
import re
import sys

import numpy as np

from ..errors import MPIRankError, SlabmodesError

__all__ = ["OneLineParser", "report_errors", "interrupted", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE", "broken_pipe", "check_destination", "check_destinations", "wavevector", "K_MAX_PI_OVER_A", "MAX_WINDOW_MODES", "check_window", "window_mode_count",
           "check_surface_layers", "finite_float", "positive_int", "add_model_arguments",
           "model_from_args", "print_json", "print_written", "fail", "add_surface_argument", "add_k_argument",
           "k_from_args", "add_source_arguments", "entry_point"]


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line and exits with code 2.

    Negative numbers in exponent form (``-1e3``) and ``-inf``/``-nan`` are read as
    values, not options, so that the type check can name them.
    """

    def __init__(self, *args, **kwargs):
        kwargs["allow_abbrev"] = False  # a misspelt or future option is an error, never a prefix match
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^-(inf|nan|infinity)$",
                                                   re.IGNORECASE)

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def fail(message: str) -> int:
    """Print ``slabmodes: error: message`` and return exit code 2 (the code alone when there is no stderr)."""
    if sys.stderr is not None:
        sys.stderr.write(f"slabmodes: error: {message}\n")
    return 2


def report_errors(run, args) -> int:
    """Run a subcommand; library errors and OS errors become one line and exit 2.

    Every file the command writes is put in place only once all of them are written
    (:func:`slabmodes.io._atomic.output_set`): a failure leaves the previous files, not part of a set.
    """
    from ..io._atomic import output_set

    try:
        with output_set():
            return int(run(args) or 0)
    except MPIRankError as exc:  # raised on every rank of a failed MPI job: rank 0 says it once
        return 2 if exc.silent else fail(str(exc))
    except (SlabmodesError, ValueError) as exc:
        return fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    except BrokenPipeError:
        return broken_pipe()
    except OSError as exc:
        return fail(f"{exc.strerror or exc}: {exc.filename}" if exc.filename else str(exc))
    except MemoryError as exc:  # the estimates refuse known sizes first; this is the backstop
        return fail(f"out of memory: {str(exc).splitlines()[0] if str(exc) else 'the problem is too large'}")
    except OverflowError as exc:
        return fail(f"a number overflowed: {exc}")
    except KeyboardInterrupt:
        return interrupted()


#: Exit code of a command stopped by Ctrl-C (128 + SIGINT), as shells report it.
EXIT_INTERRUPTED = 130


#: Exit code of a command whose reader went away (``slabmodes ... | head``): 128 + SIGPIPE, as a shell
#: reports a tool that the closed pipe ended; nothing is printed, as such a tool prints nothing.
EXIT_BROKEN_PIPE = 141


def broken_pipe() -> int:
    """Silence stdout (its reader is gone; the interpreter's last flush must not fail) and return
    :data:`EXIT_BROKEN_PIPE`."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # stdout is not a file (captured in tests)
        pass
    return EXIT_BROKEN_PIPE


def interrupted() -> int:
    """Say so on stderr and return :data:`EXIT_INTERRUPTED`."""
    sys.stderr.write("slabmodes: interrupted\n")
    return EXIT_INTERRUPTED


def check_destination(path, *, folder: bool = False, overwrite: bool | None = None,
                      parent_created: bool = False) -> None:
    """Refuse, before any work, an output that cannot be written.

    ``path`` is a file to write (or, with ``folder=True``, a folder to create).
    Its nearest existing ancestor must be a writable folder, and an existing
    ``path`` must be of the right kind; with ``overwrite=False`` an existing
    file is refused (the user did not ask to replace it).  A file's folder must
    exist, unless ``parent_created`` (the command creates that folder itself:
    ``export``, ``drive``, ``nodal`` outputs).  Nothing is created.
    """
    import os
    from pathlib import Path

    from ..errors import OutputError

    path = Path(path)
    if path.exists() and path.is_dir() != folder:
        kind = "a folder" if path.is_dir() else "a file"
        raise ValueError(f"output {str(path)!r} is {kind}; expected {'a folder' if folder else 'a file'}")
    if overwrite is False and path.exists() and not folder:
        raise OutputError(f"output {str(path)!r} exists; pass --overwrite to replace it")
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if ancestor.exists() and not ancestor.is_dir():
        raise ValueError(f"cannot write output {str(path)!r}: {str(ancestor)!r} is not a folder")
    if not folder and not parent_created and not path.parent.is_dir():
        # As cp and every Unix tool: a file goes into a folder that exists (a typo must not create a tree).
        raise OutputError(f"cannot write output {str(path)!r}: folder {str(path.parent)!r} does not exist "
                          "(create it first)")
    if ancestor.exists() and not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write output {str(path)!r}: folder {str(ancestor)!r} is not writable")
    if not folder and path.suffix.lower() in (".h5", ".hdf5"):
        import importlib.util

        from ..errors import ParameterError

        if importlib.util.find_spec("h5py") is None:  # before the work, not when the result is saved
            raise ParameterError(f"output {str(path)!r}: HDF5 files need h5py (pip install h5py); use a .npz file")


def check_destinations(paths, *, overwrite: bool, created_folder=None) -> None:
    """:func:`check_destination` of every file a command will write, and no two of them the same;
    files directly in ``created_folder`` (the command's output folder, made if missing) need not find it."""
    from pathlib import Path

    seen = {}
    for p in paths:
        key = Path(p).resolve()
        if key in seen:
            raise ValueError(f"two outputs would both be written to {str(p)!r}")
        seen[key] = p
        check_destination(p, overwrite=overwrite, parent_created=created_folder is not None
                          and Path(p).parent == Path(created_folder))


def finite_float(text: str) -> float:
    """argparse type: a finite float (rejects nan, inf)."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return x


#: Largest |k| component accepted, in pi/a.  The Bloch phase pi k x is formed in double precision:
#: at |k| = 1e6 about ten significant digits of it are left, beyond that fewer and fewer (none at 1e16).
K_MAX_PI_OVER_A = 1.0e6


def wavevector(text: str) -> float:
    """argparse type: a wavevector component in pi/a, finite and at most :data:`K_MAX_PI_OVER_A` in size."""
    k = finite_float(text)
    if abs(k) > K_MAX_PI_OVER_A:
        raise argparse.ArgumentTypeError(f"wavevector component {text!r} pi/a is beyond +-{K_MAX_PI_OVER_A:g}: the "
                                         "Bloch phase would lose its digits; reduce it into the zone (period 2 or 4)")
    return k


def add_surface_argument(parser) -> None:
    """``--surface 001|110|111`` (default 001): the cut of the slab (docs/model.md §5b)."""
    from ..lattice.cuts import CUTS

    parser.add_argument("--surface", choices=CUTS, default="001",
                        help="surface cut: 001, 110 or 111 (default 001; frames in docs/model.md)")


class _KPointAction(argparse.Action):
    """``--k KX KY`` (pi/a) or ``--k NAME`` (a named point of the cut, resolved with ``--surface``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if len(values) == 2:
            try:
                value = tuple(wavevector(v) for v in values)
            except argparse.ArgumentTypeError as exc:
                parser.error(f"argument {option_string}: {exc}")
        elif len(values) == 1 and not _is_number(values[0]):
            value = values[0]
        else:
            parser.error(f"argument {option_string}: expected KX KY (pi/a) or a named point such as G, X, K; "
                         f"got {' '.join(values)!r}")
        setattr(namespace, self.dest, value)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def add_k_argument(parser, *, required: bool = False, default=None, help: str = "in-plane wavevector") -> None:
    """``--k KX KY`` in pi/a, or ``--k NAME`` for a named point of the surface zone (``G``, ``X``, ``K``, ...)."""
    parser.add_argument("--k", nargs="+", action=_KPointAction, required=required, default=default,
                        metavar="KX KY | NAME", help=f"{help}: KX KY in units of pi/a, or a named point of the "
                                                     "surface zone (001: G X Y M; 110: G X Y S; 111: G K M)")


def k_from_args(value, surface: str = "001") -> tuple[float, float] | None:
    """The ``--k`` value as ``(kx, ky)`` pi/a: numbers as given, a name looked up among the cut's points."""
    from ..lattice.surface import surface_point

    if value is None or not isinstance(value, str):
        return None if value is None else (float(value[0]), float(value[1]))
    return tuple(float(x) for x in surface_point(value, surface))


#: Most modes one window may hold at one k∥.  The full spectrum of a 1,667-layer slab (10,000 modes)
#: takes minutes on two cores and ~2 GB; more is refused with the count, so narrow the window.
MAX_WINDOW_MODES = 10_000

#: Windows holding more modes than this are announced on stderr before the solve starts.
ANNOUNCE_WINDOW_MODES = 1_000

#: k-points sampled by the up-front count of a path (the solve itself certifies every one).
_COUNT_SAMPLES = 9


def window_mode_count(fslab, k_points, window_khz) -> tuple[int, int]:
    """``(most modes in the window at one k∥, its index)`` by Sylvester inertia, before any solve.

    ``window_khz`` None means every mode (6N).  A path is sampled at a few k∥.
    """
    from ..solvers._inertia import counts_below, from_layer_blocks
    from ..units import KHZ, hz_to_omega2

    k = np.atleast_2d(np.asarray(k_points, dtype=float))
    if window_khz is None:
        return 6 * fslab.n_layers, 0
    picks = np.unique(np.linspace(0, len(k) - 1, min(len(k), _COUNT_SAMPLES)).round().astype(int))
    shifts = hz_to_omega2(np.asarray(window_khz, dtype=float) * KHZ)
    counts = [int(np.diff(counts_below(from_layer_blocks(fslab.layer_blocks(k[i][None])), shifts)[0][0])[0])
              for i in picks]
    j = int(np.argmax(counts))
    return counts[j], int(picks[j])


def check_window(fslab, k_points, window_khz, *, announce: bool = True) -> int:
    """Refuse, before solving, a window above :data:`MAX_WINDOW_MODES` modes; announce a large one."""
    from ..errors import ParameterError

    n, i = window_mode_count(fslab, k_points, window_khz)
    k = np.atleast_2d(np.asarray(k_points, dtype=float))[i]
    where = "every mode" if window_khz is None else f"the window ({window_khz[0]:g}, {window_khz[1]:g}] kHz"
    if n > MAX_WINDOW_MODES:
        raise ParameterError(f"{where} holds {n} modes at k∥ = ({k[0]:g}, {k[1]:g}) pi/a (inertia count), above the "
                             f"limit of {MAX_WINDOW_MODES} per k∥: narrow --window")
    if announce and n > ANNOUNCE_WINDOW_MODES:
        sys.stderr.write(f"{where} holds up to {n} modes per k∥ (inertia count)\n")
    return n


def check_surface_layers(surface_layers: int | None, layers: int) -> int:
    """``--surface-layers`` (default 4): a value the user gave must leave the top and bottom regions apart
    (the rule of the scene key ``analysis.surface_layers`` too: :func:`slabmodes._validate.surface_layers`)."""
    from .._validate import surface_layers as checked

    if surface_layers is None:
        return 4
    return checked(surface_layers, layers, name="--surface-layers", slab="the slab")


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    x = finite_float(text)
    if x <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return x


def nonnegative_float(text: str) -> float:
    """argparse type: a finite float >= 0."""
    x = finite_float(text)
    if x < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return x


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (``1e9`` is read as 1000000000, so that the size check can name it)."""
    try:
        n = int(text)
    except ValueError:
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x.is_integer() and "e" in text.lower()):
            raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
        n = int(x)
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return n


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """``--stiffness KN KS GT GB``, ``--radius R``, ``--density RHO`` (SI units; paper defaults)."""
    g = parser.add_argument_group("model (SI units; defaults: the paper's steel beads)")
    g.add_argument("--stiffness", nargs=4, type=finite_float, metavar=("KN", "KS", "GT", "GB"),
                   help="contact stiffnesses K_N, K_S (N/m), G_T, G_B (N m/rad)")
    g.add_argument("--radius", type=finite_float, metavar="R", help="bead radius in m (default 5e-3)")
    g.add_argument("--density", type=finite_float, metavar="RHO", help="bead density in kg/m^3 (default 7.7e3)")


def model_from_args(args):
    """The GranularModel the model options describe."""
    from ..model import GranularModel, Stiffness

    kwargs = {}
    if args.radius is not None:
        kwargs["radius"] = args.radius
    if args.density is not None:
        kwargs["density"] = args.density
    if args.stiffness is not None:
        kwargs["stiffness"] = Stiffness(*args.stiffness)
    return GranularModel(**kwargs)


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x)}")


def print_json(obj) -> None:
    """One JSON object on stdout."""
    sys.stdout.write(json.dumps(obj, default=_jsonable, allow_nan=False) + "\n")


def print_written(paths, indent: str = "") -> None:
    """``wrote PATH`` on stdout for each file (or folder) a command wrote."""
    for p in paths:
        print(f"{indent}wrote {p}")


def add_source_arguments(group, *, layer_help: str, aperture_help: str) -> None:
    """The aperture options of a phased line source (``drive``, ``transient``): layer, columns, components."""
    from .._phased_lines import FORCE_COMPONENTS

    group.add_argument("--source-layer", type=int, default=None, metavar="LAYER", help=layer_help)
    group.add_argument("--aperture", type=positive_int, default=40, metavar="COLS", help=aperture_help)
    group.add_argument("--components", nargs="+", choices=FORCE_COMPONENTS, default=["fz"],
                       help="driven force/moment components (default fz)")


def entry_point(command: str):
    """The ``main(argv=None) -> int`` of a subcommand module: ``slabmodes COMMAND argv...``."""
    def main(argv=None) -> int:
        from . import main as cli_main

        return cli_main([command, *(argv or [])])

    main.__doc__ = f"``slabmodes {command} ...``: the :func:`slabmodes.cli.main` of this one subcommand."
    return main

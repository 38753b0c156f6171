"""``slabmodes finite``: every mode of a finite box of beads in a window, with where its energy lives.

Runs on one process or under ``mpiexec -n P`` (backend slepc: each rank assembles its own rows
of a distributed PETSc matrix; only rank 0 prints).
"""
from __future__ import annotations

import argparse

from ._common import (add_model_arguments, check_destination, entry_point, finite_float, model_from_args, positive_int,
                      print_json)

COMMAND = "finite"
HELP = "modes of a finite FCC box (faces free/wall/fixed) in a frequency window (kHz), with face/edge/bulk shares"

#: Default window: the slab's gap near X̄ (k∥ = (1.9, 0) pi/a) that holds the drumhead surface band.
DEFAULT_WINDOW_KHZ = (138.4, 145.5)


def _face(text: str):
    from ..assembly import TERMINATIONS
    from ..assembly.box import FACES

    name, sep, term = text.partition("=")
    if not sep or name not in FACES or term not in TERMINATIONS:
        raise argparse.ArgumentTypeError(f"expected FACE=TERM with FACE in {', '.join(FACES)} and TERM in "
                                         f"{', '.join(TERMINATIONS)}, got {text!r}")
    return name, term


def add_arguments(parser):
    from ..finite import FINITE_BACKENDS

    parser.add_argument("--size", nargs=3, type=positive_int, required=True, metavar=("NX", "NY", "NZ"),
                        help="bead planes along x, y, z (a/2 apart); about NX*NY*NZ/2 beads")
    parser.add_argument("--faces", nargs="+", type=_face, default=[], metavar="FACE=TERM",
                        help="terminations, e.g. top=free bottom=fixed xmin=wall (faces: xmin xmax ymin ymax bottom "
                             "top; default all free)")
    parser.add_argument("--window", nargs=2, type=finite_float, default=DEFAULT_WINDOW_KHZ, metavar=("FMIN", "FMAX"),
                        help="frequency window in kHz (default %(default)s: the slab gap near X̄)")
    parser.add_argument("--k-y", type=finite_float, default=None, metavar="KY",
                        help="Bloch-periodic along y with this k_y (pi/a) instead of finite (needs even NY; NY=2 is "
                             "the ribbon's cell)")
    parser.add_argument("--backend", choices=FINITE_BACKENDS, default="auto",
                        help="auto (dense when small and serial, else slepc), dense, scipy or slepc (MPI)")
    parser.add_argument("--vtu", metavar="PATH", help="write a mode over the whole sample: .vtu (serial) or .pvtu "
                                                      "(one piece per rank)")
    parser.add_argument("--mode", type=int, default=None, metavar="I",
                        help="which mode --vtu writes (0-based in the window; default: the largest top share); "
                             "needs --vtu")
    parser.add_argument("--overwrite", action="store_true", help="let --vtu replace an existing file")
    parser.add_argument("--no-sectors", dest="sectors", action="store_false",
                        help="solve a mirror-symmetric box unsplit (default: each symmetry sector on its own)")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _comm(backend: str):
    """The PETSc world communicator when the run may be distributed, else None (no MPI start-up)."""
    from .._mpi import launched_ranks  # the package's one launcher detector

    launched = launched_ranks() is not None
    if backend == "slepc" or (backend == "auto" and launched):
        from ..finite._petsc import petsc_modules

        return petsc_modules()[0].COMM_WORLD
    return None


def run(args) -> int:
    import numpy as np

    from ..assembly.box import Box
    from ..finite import solve_box, write_mode

    if not args.window[0] < args.window[1]:
        raise ValueError(f"--window needs FMIN < FMAX, got FMIN={args.window[0]:g}, FMAX={args.window[1]:g}")
    given = {}
    for face, term in args.faces:
        if face in given and given[face] != term:
            raise ValueError(f"--faces gives {face} twice ({face}={given[face]} and {face}={term}); give each face once")
        given[face] = term
    if args.mode is not None and args.vtu is None:
        raise ValueError(f"--mode {args.mode} chooses the mode --vtu writes; give --vtu PATH too")
    if args.mode is not None and args.mode < 0:
        raise ValueError(f"--mode must be >= 0 (0-based in the window), got {args.mode}")
    if args.vtu is not None:
        from pathlib import Path

        if Path(args.vtu).suffix.lower() not in (".vtu", ".pvtu"):
            raise ValueError(f"--vtu must end in .vtu or .pvtu (one piece per rank), got {args.vtu!r}")
        check_destination(args.vtu, overwrite=args.overwrite)
    box = Box(tuple(args.size), faces=dict(args.faces), model=model_from_args(args), k_y_pi_over_a=args.k_y)
    comm = _comm(args.backend)
    if args.vtu is not None and comm is not None and comm.getSize() > 1 and args.vtu.lower().endswith(".vtu"):
        raise ValueError(f"{comm.getSize()} ranks write a parallel .pvtu (one piece per rank), got --vtu {args.vtu!r}")
    modes = solve_box(box, tuple(args.window), backend=args.backend, comm=comm, vectors=args.vtu is not None,
                      sectors=args.sectors)
    rank = 0 if comm is None else comm.getRank()
    written = None
    if args.vtu is not None and len(modes):
        index = int(np.argmax(modes.shares["top"])) if args.mode is None else args.mode
        written = str(write_mode(args.vtu, modes, index, comm=comm if comm is not None and comm.getSize() > 1 else None,
                                 overwrite=args.overwrite))
    if rank != 0:
        return 0
    info = modes.info
    if args.json:
        print_json({"size": list(box.size), "faces": dict(zip(("xmin", "xmax", "ymin", "ymax", "bottom", "top"),
                                                              box.faces)),
                    "k_y_pi_over_a": box.k_y_pi_over_a, "window_khz": list(args.window), "backend": modes.backend,
                    "n_dof": info["n_dof"], "ranks": info["ranks"], "certified_count": modes.certified_count,
                    "seconds": info["seconds"], "peak_rss_mb_per_rank": info.get("peak_rss_mb_per_rank",
                                                                                 [info["peak_rss_mb"]]),
                    "method": info.get("method", info.get("chosen_backend", modes.backend)), "vtu": written,
                    "modes": modes.records()})
        return 0
    faces = [f for f in ("top", "bottom", "xmin", "xmax", "ymin", "ymax") if f in modes.shares]
    print(f"box {box.size[0]} x {box.size[1]} x {box.size[2]} planes ({info['n_dof']} DOF), "
          f"faces {' '.join(f'{n}={t}' for n, t in zip(('xmin', 'xmax', 'ymin', 'ymax', 'bottom', 'top'), box.faces))}"
          f"{f', periodic y at k_y = {box.k_y_pi_over_a:g} pi/a' if box.periodic_y else ''}: "
          f"{modes.certified_count} modes in {args.window[0]:g}-{args.window[1]:g} kHz "
          f"({modes.backend}, {info['ranks']} rank(s), {info['seconds']:.2f} s)")
    header = (f"{'f (kHz)':>12} " + " ".join(f"{f:>6}" for f in faces)
              + f" {'edges':>6} {'corner':>6} {'bulk':>6} {'residual':>9} {'sector':>8}")
    print(header)
    for i, f in enumerate(modes.frequencies_khz):
        print(f"{f:12.6f} " + " ".join(f"{modes.shares[n][i]:6.3f}" for n in faces)
              + f" {modes.shares['edges'][i]:6.3f} {modes.shares['corners'][i]:6.3f} {modes.shares['bulk'][i]:6.3f}"
              f" {modes.residuals[i]:9.1e} {modes.sectors[i]:>8}")
    if written:
        print(f"wrote {written}")
    return 0


main = entry_point(COMMAND)

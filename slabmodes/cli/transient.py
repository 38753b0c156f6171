"""``slabmodes transient``: the paper's time-domain method -- a phased line source, a transient, its space-time FFT.

Samples: a finite box (``--size NX NY NZ --faces ...`` as ``slabmodes finite``; with ``--k-y`` it
is Bloch-periodic along y, ``NY = 2`` being the ribbon of ``slabmodes drive``), or a slab at one
k∥ (``--layers N --k KX KY``).  Under ``mpiexec -n P`` a box is distributed (each rank its rows of a
PETSc matrix); only rank 0 writes and prints.
"""
from __future__ import annotations

from ._common import (add_model_arguments, add_source_arguments, check_destination, check_destinations, entry_point,
                      finite_float, model_from_args, nonnegative_float, positive_float, positive_int, print_json,
                      print_written, wavevector)

COMMAND = "transient"
HELP = ("time-domain run (leapfrog) of a box, ribbon or slab under a phased line source (burst, harmonic, pulse); "
        "space-time FFT band diagram, energy drift, VTU series")


def add_arguments(parser):
    from ..assembly import TERMINATIONS
    from ..transient import PROFILES, RECORD_KINDS
    from ..transient._result import COMPONENT_NAMES
    from .finite import _face

    g = parser.add_argument_group("sample (one of --size and --layers)")
    what = g.add_mutually_exclusive_group(required=True)
    what.add_argument("--size", nargs=3, type=positive_int, metavar=("NX", "NY", "NZ"),
                      help="a box of bead planes along x, y, z (a/2 apart), as 'slabmodes finite'")
    what.add_argument("--layers", type=positive_int, metavar="N", help="a slab of N layers at one k∥ (--k)")
    g.add_argument("--faces", nargs="+", type=_face, default=[], metavar="FACE=TERM",
                   help="box terminations, e.g. top=free bottom=fixed (default all free)")
    g.add_argument("--k-y", type=finite_float, default=None, metavar="KY",
                   help="box Bloch-periodic along y with this k_y (pi/a); NY = 2 is the ribbon (Fig. 4 geometry)")
    g.add_argument("--k", nargs=2, type=wavevector, default=(1.9, 0.0), metavar=("KX", "KY"),
                   help="k∥ of a slab (pi/a, default 1.9 0)")
    g.add_argument("--top", choices=TERMINATIONS, default="free", help="slab top termination (default free)")
    g.add_argument("--bottom", choices=TERMINATIONS, default="free", help="slab bottom termination (default free)")
    s = parser.add_argument_group("source: lines of beads along y at one layer")
    s.add_argument("--source-k", type=finite_float, default=None, metavar="KX",
                   help="phase gradient k_x of the source (pi/a; default 1.9, a slab's own k_x)")
    add_source_arguments(s, layer_help="driven layer, 0 = bottom (default: the ante-penultimate from the top, N-3)",
                         aperture_help="driven columns, a/2 apart, Hann-tapered (default 40; 1: a single line)")
    s.add_argument("--profile", choices=PROFILES, default="burst",
                   help="time profile: Hann tone burst, harmonic with ramp, Gaussian pulse (default burst)")
    s.add_argument("--frequency", type=nonnegative_float, default=141.0, metavar="F",
                   help="carrier (pulse: centre) frequency in kHz (default 141)")
    s.add_argument("--cycles", type=positive_float, default=5.0, metavar="C", help="burst length in periods (default 5)")
    s.add_argument("--ramp-cycles", type=nonnegative_float, default=10.0, metavar="C",
                   help="harmonic ramp-up in periods (default 10)")
    s.add_argument("--bandwidth", type=positive_float, default=None, metavar="B",
                   help="pulse spectral FWHM in kHz (required with --profile pulse)")
    r = parser.add_argument_group("run and record")
    r.add_argument("--duration-ms", type=positive_float, default=1.0, metavar="T", help="simulated time, ms (default 1)")
    r.add_argument("--dt-us", type=positive_float, default=None, metavar="DT",
                   help="time step in us (default: 0.9 of the stability limit from a Lanczos estimate)")
    r.add_argument("--record", choices=RECORD_KINDS, default="line",
                   help="line: the recorded layer's beads along x at mid y (default); layer; all")
    r.add_argument("--record-layer", type=int, default=None, metavar="LAYER", help="recorded layer (default the top)")
    r.add_argument("--record-every", type=positive_int, default=1, metavar="N", help="record every N steps (default 1)")
    r.add_argument("--record-from-ms", type=nonnegative_float, default=0.0, metavar="T",
                   help="record from this time on, ms (default 0)")
    r.add_argument("--damping", type=nonnegative_float, default=0.0, metavar="ALPHA",
                   help="uniform mass-proportional damping rate alpha, 1/s (default 0)")
    r.add_argument("--margin", type=int, default=0, metavar="COLS",
                   help="absorbing margins at both x ends, columns (drive's graded loss; default 0: none)")
    r.add_argument("--margin-loss", type=nonnegative_float, default=0.03, metavar="S",
                   help="loss factor at the margins' outer edge (default 0.03), rate 2 pi F s(x)")
    r.add_argument("--fft-component", choices=COMPONENT_NAMES, default="uz",
                   help="component of the space-time FFT (default uz)")
    r.add_argument("--snapshots", type=int, default=0, metavar="N", help="whole-field snapshots for --vtu (default 0)")
    o = parser.add_argument_group("output")
    o.add_argument("--output", "-o", metavar="FILE", help="result file (.npz/.h5, kind Transient; 'slabmodes plot' reads it)")
    o.add_argument("--figure", metavar="PNG", help="the band diagram: |S(k, f)| with the slab's eigen bands and projected bulk")
    o.add_argument("--ylim", nargs=2, type=finite_float, metavar=("FMIN", "FMAX"), help="figure frequency range, kHz")
    o.add_argument("--vtu", metavar="PVD", help="the snapshots as a ParaView series (.pvd + <stem>_frames/*.vtu)")
    o.add_argument("--png-frames", metavar="DIR", help="the snapshots as a PNG sequence of u_z in the x-z plane (folder)")
    o.add_argument("--overwrite", action="store_true", help="replace output files that exist")
    o.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _comm(args):
    """The PETSc world when launched by mpiexec with several ranks, else None (no MPI start-up)."""
    from .._mpi import launched_ranks

    ranks = launched_ranks()
    if ranks is None or ranks < 2:
        return None
    from ..finite._petsc import petsc_modules

    return petsc_modules()[0].COMM_WORLD


def _sample(args, model):
    from ..assembly import Slab
    from ..assembly.box import Box
    from ..transient import box_sample, slab_sample

    if args.size is not None:
        if args.faces and args.layers is not None:
            raise ValueError("--faces applies to a box (--size)")
        return box_sample(Box(tuple(args.size), faces=dict(args.faces), model=model, k_y_pi_over_a=args.k_y))
    if args.faces:
        raise ValueError("--faces applies to a box (--size); a slab takes --top and --bottom")
    if args.k_y is not None:
        raise ValueError("--k-y applies to a box (--size); a slab takes --k KX KY")
    return slab_sample(Slab(args.layers, top=args.top, bottom=args.bottom, model=model), args.k)


def run(args) -> int:
    from pathlib import Path

    from ..transient import Damping, LineSource, Recording, TimeProfile, simulate

    model = model_from_args(args)
    if args.ylim is not None and not args.ylim[0] < args.ylim[1]:
        raise ValueError(f"--ylim needs FMIN < FMAX, got {args.ylim[0]:g} {args.ylim[1]:g}")
    if args.snapshots < 0:
        raise ValueError(f"--snapshots must be >= 0, got {args.snapshots}")
    for name, value in (("--vtu", args.vtu), ("--png-frames", args.png_frames)):
        if value is not None and args.snapshots == 0:
            raise ValueError(f"{name} writes the snapshots: give --snapshots N (N >= 1)")
    if args.margin < 0:
        raise ValueError(f"--margin must be >= 0 columns, got {args.margin}")
    outputs = [Path(p) for p in (args.output, args.figure, args.vtu, args.png_frames) if p is not None]
    for p, suffixes, what in ((args.output, (".npz", ".h5", ".hdf5"), "-o"), (args.figure, (".png", ".pdf"), "--figure"),
                              (args.vtu, (".pvd",), "--vtu")):
        if p is not None and Path(p).suffix.lower() not in suffixes:
            raise ValueError(f"{what} must end in {' or '.join(suffixes)}, got {p!r}")
    for p in outputs:
        check_destination(p)
    check_destinations(outputs, overwrite=args.overwrite)
    sample = _sample(args, model)
    if args.profile == "pulse" and args.bandwidth is None:
        raise ValueError("--profile pulse needs --bandwidth B (kHz, spectral FWHM)")
    if args.profile != "pulse" and not args.frequency > 0:
        raise ValueError(f"--frequency must be > 0 kHz for a {args.profile}, got {args.frequency:g}")
    profile = TimeProfile(args.profile, args.frequency * 1e3, cycles=args.cycles, ramp_cycles=args.ramp_cycles,
                          bandwidth_hz=None if args.bandwidth is None else args.bandwidth * 1e3)
    source_k = args.source_k
    if source_k is None:
        source_k = args.k[0] if sample.kind == "slab" else 1.9
    source = LineSource(profile, k_x_pi_over_a=source_k, layer=args.source_layer, aperture_columns=args.aperture,
                        components=tuple(args.components))
    recording = Recording(args.record, args.record_layer, args.record_every, start_s=args.record_from_ms * 1e-3)
    margins = None
    if args.margin > 0:
        from ..response import AbsorbingMargins

        if sample.kind == "slab":
            raise ValueError("--margin needs a sample finite along x (--size)")
        margins = AbsorbingMargins(columns=args.margin, loss=args.margin_loss)
        if 2 * args.margin >= sample.n_columns:
            raise ValueError(f"--margin {args.margin} leaves no interior in {sample.n_columns} columns (need 2*margin < NX)")
    damping = Damping(args.damping, margins, args.frequency * 1e3 if margins is not None else None)
    comm = _comm(args)
    rank = 0 if comm is None else comm.getRank()
    from ..scene._progress import Progress

    with Progress("transient", 100, not args.quiet and rank == 0) as bar:
        state = {"percent": 0}

        def progress(done, total):  # the bar counts percent of the steps
            percent = int(100 * done / max(total, 1))
            if percent > state["percent"]:
                bar.advance(percent - state["percent"])
                state["percent"] = percent

        result = simulate(sample, source, args.duration_ms * 1e-3, dt_s=None if args.dt_us is None else args.dt_us * 1e-6,
                          recording=recording, damping=damping, snapshots=args.snapshots,
                          fft_component=args.fft_component, comm=comm, progress=progress)
        bar.advance(100 - state["percent"])
    if rank != 0:
        return 0
    written = []
    if args.output is not None:
        from ..io import save_result

        written.append(str(save_result(args.output, result, overwrite=args.overwrite)))
    if args.figure is not None:
        from ..plots import bandplot
        from ..transient import dispersion_figure

        fig = dispersion_figure(result, ylim_khz=None if args.ylim is None else tuple(args.ylim))
        written.append(str(bandplot.write(args.figure, fig, overwrite=args.overwrite)))
    if args.vtu is not None:
        from ..transient._snapshots import write_series

        written.append(str(write_series(args.vtu, result, sample, overwrite=args.overwrite)))
    if args.png_frames is not None:
        from ..transient import write_png_frames

        frames = write_png_frames(args.png_frames, result, sample)
        written.append(f"{args.png_frames}/ ({len(frames)} PNG frames)")
    summary = result.summary() | {"files": written}
    if args.json:
        print_json(summary)
        return 0
    t = result.timing
    print(f"{sample.kind} ({sample.n_dof} DOF, {t['nnz']} nonzeros, {t['ranks']} rank(s)): {result.steps} steps of "
          f"{result.dt_s * 1e6:.4g} us (limit {result.stability['dt_limit_s'] * 1e6:.4g} us, f_max "
          f"{result.stability['max_frequency_hz'] / 1e3:.4g} kHz), {result.steps * result.dt_s * 1e3:.4g} ms simulated")
    print(f"{t['seconds']:.2f} s: {t['steps_per_s']:.1f} steps/s, energy drift {result.energy_drift:.2e}, "
          f"{t['bytes_per_dof']:.0f} B per DOF peak")
    d = result.dispersion
    print(f"space-time FFT of {result.dispersion_component}: {len(d.k_pi_over_a)} k x {len(d.frequency_hz)} f bins "
          f"(Hann window, zero padding x{d.pad}; bin {d.frequency_bin_hz:.4g} Hz, k bin {d.k_bin_pi_over_a:.4g} pi/a)")
    print_written(written)
    return 0


main = entry_point(COMMAND)

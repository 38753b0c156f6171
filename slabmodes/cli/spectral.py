"""``slabmodes spectral``: the semi-infinite surface spectral function A(k∥, f) as NPZ and a PNG map.

A(k∥, f) is the kinetic-energy-weighted density of states of the surface layer of a
semi-infinite crystal (Sancho-Rubio decimation, :mod:`slabmodes.analysis.greens`): no
slab, no finite-size artefacts.  Surface states show as sharp lines of width set by
``--broadening-khz``; the bulk continuum as a smooth background.  With ``--poles`` the exact
surface-state frequencies inside the projected gaps are found (no broadening) and drawn.

With ``--frequency F`` the map is instead A(k∥, F) over the whole surface zone of the cut
(``--grid N`` points per axis, :mod:`slabmodes.analysis.isofrequency`), with the zone, its
named points and the projected bulk nodal rings drawn over it; ``--slab-layers N`` adds the
slab-mode version (surface weight of the in-gap modes of an N-layer slab), as ``STEM_slab``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._common import (add_k_argument, add_model_arguments, add_surface_argument, entry_point, finite_float, k_from_args,
                      model_from_args, positive_int, print_json)

COMMAND = "spectral"
HELP = ("surface spectral function A(k∥, f) of a semi-infinite crystal along a surface path, or over the whole "
        "surface zone at one --frequency: result file + PNG map")


def add_arguments(parser):
    from ..assembly import TERMINATIONS

    parser.add_argument("--termination", choices=TERMINATIONS, default="free", help="surface termination (default free)")
    parser.add_argument("--side", choices=("top", "bottom"), default="top", help="which surface (default top)")
    add_surface_argument(parser)
    parser.add_argument("--path", default=None,
                        help="surface path, e.g. 'G-X' (default Γ̄-X̄, for (111) Γ̄-K̄)")
    parser.add_argument("--points", type=positive_int, default=None, metavar="NK",
                        help="k-points on the path (default 81)")
    add_k_argument(parser, help="one k∥ instead of a path (the PNG is then A(f))")
    parser.add_argument("--frequency", type=finite_float, default=None, metavar="F",
                        help="iso-frequency map: A(k∥, F) at F kHz over the whole surface zone instead of a path")
    parser.add_argument("--grid", type=int, default=None, metavar="N",
                        help="with --frequency: N x N k-points over the zone (default 101)")
    parser.add_argument("--slab-layers", type=positive_int, default=None, metavar="N",
                        help="with --frequency: also the map of the in-gap modes of an N-layer slab (STEM_slab.npz/png)")
    parser.add_argument("--ring-window-khz", type=finite_float, default=None, metavar="W",
                        help="with --frequency: draw the bulk nodal rings within W kHz of F (default 10; 0: none)")
    parser.add_argument("--window", nargs=2, type=finite_float, default=None, metavar=("FMIN", "FMAX"),
                        help="frequency range in kHz (default 60 160)")
    parser.add_argument("--nf", type=positive_int, default=None, metavar="NF", help="frequencies (default 601)")
    parser.add_argument("--broadening-khz", type=finite_float, default=0.1, metavar="ETA",
                        help="Lorentzian half-width in kHz (default 0.1)")
    parser.add_argument("--poles", action="store_true",
                        help="also find the exact surface-state frequencies in the projected gaps")
    parser.add_argument("--output", "-o", default="spectral.npz", metavar="FILE",
                        help="result file (.npz/.h5) to write; the PNG map goes beside it with the same stem "
                             "(default spectral.npz)")
    parser.add_argument("--overwrite", action="store_true", help="replace FILE and its PNG if they exist")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print a JSON summary")


#: Defaults of the options that belong to one mode (a path map or a zone map at --frequency): None in the
#: parser, so that an option given in the other mode, where it would do nothing, is refused by name.
PATH_DEFAULTS = {"points": 81, "window": (60.0, 160.0), "nf": 601}
ISOMAP_DEFAULTS = {"grid": 101, "ring_window_khz": 10.0}
_OPTION = {"points": "--points", "window": "--window", "nf": "--nf", "path": "--path", "poles": "--poles",
           "grid": "--grid", "ring_window_khz": "--ring-window-khz", "slab_layers": "--slab-layers"}


def check_mode_options(args) -> None:
    """Options of the other mode are errors naming both (``--frequency 141 --points 5``; ``--grid 5`` alone)."""
    from .._validate import exclusive, only_with

    given = lambda name: getattr(args, name) not in (None, False)  # noqa: E731
    for name in ("path", "points", "window", "nf", "poles"):
        exclusive("--frequency", _OPTION[name], args.frequency is not None, given(name),
                  "--frequency maps the whole zone at one frequency instead of a path")
    for name in ("path", "points"):
        exclusive("--k", _OPTION[name], args.k is not None, given(name), "--k draws A(f) at one k∥, not along a path")
    for name in ("grid", "slab_layers", "ring_window_khz"):
        only_with(_OPTION[name], given(name), "--frequency", args.frequency is not None, "it sets the zone map")
    args.given = {name for name in _OPTION if given(name)}  # the messages name what was typed
    for name, value in {**PATH_DEFAULTS, **ISOMAP_DEFAULTS}.items():
        if getattr(args, name) is None:
            setattr(args, name, value)


def run(args) -> int:
    check_mode_options(args)
    if args.frequency is not None:
        return run_isomap(args)
    return run_path(args)


def run_path(args) -> int:
    """A(k∥, f) along a path or at one k∥."""
    from ..analysis import projected_band_ranges, spectral_function
    from ..errors import ParameterError
    from ..io import RESULT_FORMATS, SpectralMap, save_result
    from ..plots import bandplot
    from ..plots._figures import spectral_figure
    from ..lattice import surface_path
    from ..lattice.surface import DEFAULT_SURFACE_PATHS
    from ..scene._progress import Progress
    from ..units import KHZ
    from ._common import check_destinations

    if not args.window[0] < args.window[1] or args.window[0] <= 0:
        raise ParameterError(f"--window needs 0 < FMIN < FMAX, got {args.window[0]:g} {args.window[1]:g}")
    if args.broadening_khz <= 0:
        raise ParameterError(f"--broadening-khz must be > 0, got {args.broadening_khz:g}")
    result_path = Path(args.output)
    if result_path.suffix.lower() not in RESULT_FORMATS:
        raise ParameterError(f"--output must be a result file ending in {', '.join(RESULT_FORMATS)}, "
                             f"got {args.output!r}")
    png_path = result_path.with_suffix(".png")
    check_destinations([result_path, png_path], overwrite=args.overwrite)
    from .. import _limits

    n_k = 1 if args.k is not None else args.points
    typed = [f"{_OPTION[n]} {getattr(args, n)}" for n in ("points", "nf") if n in args.given]
    _limits.spectral_path(n_k, args.nf, " x ".join(typed) or f"--points {n_k} x --nf {args.nf}")
    model = model_from_args(args)
    if args.k is not None:
        k = np.array([k_from_args(args.k, args.surface)], dtype=float)
        distance, ticks, labels = np.zeros(1), np.zeros(1), ("",)
    else:
        path = surface_path(args.path or DEFAULT_SURFACE_PATHS[args.surface], n_points=args.points,
                            surface=args.surface)
        k, distance, ticks, labels = path.k_pi_over_a, path.distance, path.tick_distance, path.tick_labels
    f_hz = np.linspace(args.window[0], args.window[1], args.nf) * KHZ
    # Chunks of k-points keep the batched 6x6 decimation within a few tens of MB.
    chunk = max(1, 20000 // args.nf)
    parts = []
    with Progress("spectral", len(k), not args.quiet) as bar:
        for i in range(0, len(k), chunk):
            parts.append(spectral_function(model, k[i:i + chunk], f_hz, args.termination, side=args.side,
                                           broadening_hz=args.broadening_khz * KHZ, surface=args.surface))
            bar.advance(len(k[i:i + chunk]))
    A = np.concatenate(parts)
    band_min, band_max = projected_band_ranges(model, k, surface=args.surface)
    idx = freq = None
    pole_labels = {}
    if args.poles:
        # On mirror lines each sector is searched in its own gaps: every pole carries its sector,
        # in_sector_gap, in_gap and binding, as the modes of `slab --json` do (analysis.poles).
        from ..analysis.poles import labelled_surface_poles

        poles = []
        with Progress("poles", len(k), not args.quiet) as bar:
            for i, kk in enumerate(k):
                found = labelled_surface_poles(model, kk, args.termination, side=args.side,
                                               window_hz=(f_hz[0], f_hz[-1]), surface=args.surface)
                poles += [(i, p) for p in found]
                bar.advance()
        idx = np.array([i for i, _ in poles], dtype=np.int64)
        freq = np.array([p.frequency_hz for _, p in poles], dtype=float)
        # The labels the JSON summary gives each pole, as arrays (no sector off mirror lines: "none").
        pole_labels = {
            "surface_state_sector": np.array([p.sector or "none" for _, p in poles], dtype=str).reshape(-1),
            "surface_state_binding": np.array([p.binding for _, p in poles], dtype=str).reshape(-1),
            "surface_state_in_gap": np.array([p.in_gap for _, p in poles], dtype=bool).reshape(-1)}
    result = SpectralMap(k_pi_over_a=k, distance_pi_over_a=np.asarray(distance, dtype=float),
                         tick_distance_pi_over_a=np.asarray(ticks, dtype=float), tick_labels=tuple(labels),
                         frequencies_hz=f_hz, spectral_function_per_hz=A, termination=args.termination,
                         side=args.side, broadening_khz=args.broadening_khz, model=model.to_dict(),
                         band_min_hz=band_min, band_max_hz=band_max, surface_state_k_index=idx,
                         surface_state_frequency_hz=freq, **pole_labels)
    save_result(result_path, result, overwrite=args.overwrite)
    bandplot.write(png_path, spectral_figure(result), overwrite=args.overwrite)
    summary = {"result": str(result_path), "png": str(png_path), "n_k": len(k), "n_f": len(f_hz),
               "termination": args.termination, "side": args.side, "broadening_khz": args.broadening_khz}
    if idx is not None:
        summary["surface_states"] = [{"k_pi_over_a": k[i].tolist(), **p.record()} for i, p in poles]
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {result_path} and {png_path} ({len(k)} k-points x {len(f_hz)} frequencies)")
        if idx is not None and args.k is not None:
            print("surface states (kHz): " + ", ".join(
                f"{p.frequency_hz / KHZ:.6f}" + (f" ({p.sector}, {p.binding})" if p.sector else "") for _, p in poles))
    return 0


#: A zone map above every bulk band is empty (and far above, (2 pi F)^2 overflows into a map of NaN):
#: F may exceed the highest bulk frequency found at sampled k by this factor (the sampled maximum can
#: sit a little below the true band top; surface states of a stiffer surface lie above it).
ABOVE_BANDS_FACTOR = 2.0


def _check_frequency_in_bands(model, frequency_khz: float) -> None:
    """Refuse a ``--frequency`` far above the model's bulk bands (their top from 64 sampled k, all named points)."""
    from ..assembly import bulk_modes
    from ..errors import ParameterError

    named = np.array([[0, 0, 0], [2, 0, 0], [1, 1, 1], [2, 1, 0], [1.5, 1.5, 0]], dtype=float)
    sampled = np.random.default_rng(31).uniform(-2.0, 2.0, size=(59, 3))
    top_khz = float(np.max(bulk_modes(model, np.vstack([named, sampled])))) / 1e3
    if frequency_khz > ABOVE_BANDS_FACTOR * top_khz:
        raise ParameterError(f"--frequency {frequency_khz:g} kHz is above every bulk band of the model (the highest "
                             f"is about {top_khz:.4g} kHz; at most {ABOVE_BANDS_FACTOR:g}x that): the map would be empty")


def run_isomap(args) -> int:
    """A(k∥, F) over the whole surface zone (and the slab-mode version), NPZ + PNG."""
    import time

    from ..analysis.isofrequency import projected_rings, slab_map, spectral_map
    from ..errors import ParameterError
    from ..io import isomap
    from ..plots import isomap as isomap_plot
    from ..units import KHZ
    from ._common import check_destinations

    if not args.frequency > 0:
        raise ParameterError(f"--frequency must be > 0 kHz, got {args.frequency:g}")
    if args.grid < 2:
        raise ParameterError(f"--grid must be at least 2 (points per axis of the zone), got {args.grid}")
    if args.broadening_khz <= 0:
        raise ParameterError(f"--broadening-khz must be > 0, got {args.broadening_khz:g}")
    if args.ring_window_khz < 0:
        raise ParameterError(f"--ring-window-khz must be >= 0, got {args.ring_window_khz:g}")
    from .._validate import exclusive

    exclusive("--k", "--frequency", args.k is not None, True, "--frequency maps the whole zone")
    result_path = Path(args.output)
    if result_path.suffix.lower() != ".npz":
        raise ParameterError(f"--output must end in .npz with --frequency, got {args.output!r}")
    paths = [result_path, result_path.with_suffix(".png")]
    if args.slab_layers is not None:
        if args.slab_layers < 8:
            raise ParameterError(f"--slab-layers must be at least 8 (4 surface layers per side), got {args.slab_layers}")
        slab_stem = result_path.with_name(result_path.stem + "_slab")
        paths += [slab_stem.with_suffix(".npz"), slab_stem.with_suffix(".png")]
    check_destinations(paths, overwrite=args.overwrite)
    from .. import _limits

    _limits.isofrequency_grid(args.grid, args.slab_layers, f"--grid {args.grid}")
    model = model_from_args(args)
    _check_frequency_in_bands(model, args.frequency)
    f_hz, eta_hz = args.frequency * KHZ, args.broadening_khz * KHZ
    maps = [spectral_map(model, args.surface, f_hz, args.grid, args.termination, side=args.side, broadening_hz=eta_hz)]
    if args.slab_layers is not None:
        maps.append(slab_map(model, args.surface, f_hz, args.grid, args.slab_layers, args.termination,
                             side=args.side, broadening_hz=eta_hz))
    rings, ranges, ring_s = (), (), 0.0
    if args.ring_window_khz > 0:
        start = time.perf_counter()
        rings, ranges = projected_rings(model, args.surface, f_hz, window_khz=args.ring_window_khz)
        ring_s = time.perf_counter() - start
    from dataclasses import replace

    maps = [replace(m, rings=rings, ring_frequency_khz=ranges) for m in maps]
    for m, (npz, png) in zip(maps, zip(paths[::2], paths[1::2])):
        isomap.write(npz, m, overwrite=args.overwrite, model=model.to_dict())
        isomap_plot.write_png(png, m, overwrite=args.overwrite)
    summary = {"written": [str(p) for p in paths], "surface": args.surface, "frequency_khz": args.frequency,
               "grid": args.grid, "broadening_khz": args.broadening_khz, "termination": args.termination,
               "side": args.side, "map_seconds": [round(m.elapsed_s, 3) for m in maps],
               "ring_seconds": round(ring_s, 3), "ring_polylines": len(rings),
               "max_per_khz": [float(m.values_per_hz.max() * KHZ) for m in maps]}
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {', '.join(map(str, paths))}: ({args.surface}) {args.side} {args.termination} at "
              f"{args.frequency:g} kHz, {args.grid}x{args.grid} k-points, eta = {args.broadening_khz:g} kHz, "
              f"map {maps[0].elapsed_s:.1f} s" + (f", slab map {maps[1].elapsed_s:.1f} s" if len(maps) > 1 else "")
              + f", {len(rings)} ring polylines ({ring_s:.1f} s)")
    return 0


main = entry_point(COMMAND)

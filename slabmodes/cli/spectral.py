"""``slabmodes spectral``: the semi-infinite surface spectral function A(k∥, f) as NPZ and a PNG map.

A(k∥, f) is the kinetic-energy-weighted density of states of the surface layer of a
semi-infinite crystal (Sancho-Rubio decimation, :mod:`slabmodes.analysis.greens`): no
slab, no finite-size artefacts.  Surface states show as sharp lines of width set by
``--broadening``; the bulk continuum as a smooth background.  With ``--poles`` the exact
surface-state frequencies inside the projected gaps are found (no broadening) and drawn.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._common import add_model_arguments, check_destination, finite_float, model_from_args, positive_int, print_json

COMMAND = "spectral"
HELP = "surface spectral function A(k∥, f) of a semi-infinite crystal along a surface path: NPZ + PNG map"


def add_arguments(parser):
    from ..assembly import TERMINATIONS

    parser.add_argument("--termination", choices=TERMINATIONS, default="free", help="surface termination (default free)")
    parser.add_argument("--side", choices=("top", "bottom"), default="top", help="which surface (default top)")
    parser.add_argument("--path", default="Γ̄-X̄", help="surface path, e.g. 'G-X' (default Γ̄-X̄)")
    parser.add_argument("--points", type=positive_int, default=81, metavar="NK", help="k-points on the path (default 81)")
    parser.add_argument("--k", nargs=2, type=finite_float, metavar=("KX", "KY"),
                        help="one k∥ (pi/a) instead of a path: the PNG is then A(f)")
    parser.add_argument("--window", nargs=2, type=finite_float, default=(60.0, 160.0), metavar=("FMIN", "FMAX"),
                        help="frequency range in kHz (default 60 160)")
    parser.add_argument("--nf", type=positive_int, default=601, metavar="NF", help="frequencies (default 601)")
    parser.add_argument("--broadening", type=finite_float, default=100.0, metavar="HZ",
                        help="Lorentzian half-width in Hz (default 100)")
    parser.add_argument("--poles", action="store_true",
                        help="also find the exact surface-state frequencies in the projected gaps")
    parser.add_argument("--output", "-o", default="spectral", metavar="PREFIX",
                        help="writes PREFIX.npz and PREFIX.png (default 'spectral')")
    add_model_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print a JSON summary")


def _figure(distance, ticks, labels, f_khz, A_per_khz, band_ranges, poles, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=100)
    if len(distance) > 1:
        floor = max(A_per_khz.max() * 1e-6, 1e-12)
        mesh = ax.pcolormesh(distance, f_khz, np.log10(np.maximum(A_per_khz, floor)).T, shading="nearest",
                             cmap="magma")
        fig.colorbar(mesh, ax=ax, label="log10 A (1/kHz)")
        if poles is not None and len(poles[0]):
            ax.plot(distance[poles[0]], poles[1], ".", ms=2, color="cyan", label="surface states (poles)")
            ax.legend(loc="lower left", fontsize=7)
        ax.set_xticks(ticks)
        ax.set_xticklabels(labels)
        ax.set_xlim(distance[0], distance[-1])
        ax.set_ylabel("frequency (kHz)")
    else:
        ax.semilogy(f_khz, A_per_khz[0], lw=0.8)
        lo, hi = band_ranges
        for a, b in zip(lo[0], hi[0]):
            ax.axvspan(a / 1e3, b / 1e3, color="0.85", lw=0)
        if poles is not None:
            for p in poles[1]:
                ax.axvline(p, color="C3", lw=0.6)
        ax.set_xlabel("frequency (kHz)")
        ax.set_ylabel("A (1/kHz)")
        ax.set_xlim(f_khz[0], f_khz[-1])
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def run(args) -> int:
    from ..analysis import projected_band_ranges, spectral_function, surface_state_frequencies
    from ..errors import ParameterError
    from ..io._common import atomic_path
    from ..lattice import surface_path

    if not args.window[0] < args.window[1] or args.window[0] <= 0:
        raise ParameterError(f"--window needs 0 < FMIN < FMAX, got {args.window[0]:g} {args.window[1]:g}")
    if args.broadening <= 0:
        raise ParameterError(f"--broadening must be > 0 Hz, got {args.broadening:g}")
    prefix = Path(args.output)
    npz_path, png_path = prefix.with_name(prefix.name + ".npz"), prefix.with_name(prefix.name + ".png")
    check_destination(npz_path)
    check_destination(png_path)
    model = model_from_args(args)
    if args.k is not None:
        k = np.array([args.k], dtype=float)
        distance, ticks, labels = np.zeros(1), np.zeros(1), ("",)
    else:
        path = surface_path(args.path, n_points=args.points)
        k, distance, ticks, labels = path.k_pi_over_a, path.distance, path.tick_distance, path.tick_labels
    f_hz = np.linspace(args.window[0], args.window[1], args.nf) * 1e3
    # Chunks of k-points keep the batched 6x6 decimation within a few tens of MB.
    chunk = max(1, 20000 // args.nf)
    A = np.concatenate([spectral_function(model, k[i:i + chunk], f_hz, args.termination, side=args.side,
                                          broadening_hz=args.broadening) for i in range(0, len(k), chunk)])
    band_min, band_max = projected_band_ranges(model, k)
    poles = None
    if args.poles:
        idx, freq = [], []
        for i, kk in enumerate(k):
            for lo, hi, states in surface_state_frequencies(model, kk, args.termination, side=args.side):
                keep = (states >= f_hz[0]) & (states <= f_hz[-1])
                idx += [i] * int(keep.sum())
                freq += list(states[keep])
        poles = (np.array(idx, dtype=np.int64), np.array(freq) / 1e3)
    arrays = {"k_pi_over_a": k, "distance_pi_over_a": distance, "frequencies_hz": f_hz,
              "spectral_per_hz": A, "band_min_hz": band_min, "band_max_hz": band_max,
              "termination": np.array(args.termination), "side": np.array(args.side),
              "broadening_hz": np.array(args.broadening),
              "tick_distance": np.asarray(ticks, dtype=float), "tick_labels": np.array(list(labels))}
    if poles is not None:
        arrays["surface_state_k_index"], arrays["surface_state_frequency_hz"] = poles[0], poles[1] * 1e3
    title = (f"surface spectral function, {args.termination} {args.side} surface, "
             f"broadening {args.broadening:g} Hz")
    fig = _figure(distance, ticks, labels, f_hz / 1e3, A * 1e3, (band_min, band_max), poles, title)
    with atomic_path(npz_path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        with atomic_path(png_path) as tmp_png:
            fig.savefig(tmp_png)
    import matplotlib.pyplot as plt

    plt.close(fig)
    summary = {"npz": str(npz_path), "png": str(png_path), "n_k": len(k), "n_f": len(f_hz),
               "termination": args.termination, "side": args.side, "broadening_hz": args.broadening}
    if poles is not None:
        summary["surface_states"] = [{"k_pi_over_a": k[i].tolist(), "frequency_khz": float(p)}
                                     for i, p in zip(*poles)]
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {npz_path} and {png_path} ({len(k)} k-points x {len(f_hz)} frequencies)")
        if poles is not None and args.k is not None:
            print("surface states (kHz): " + ", ".join(f"{p:.6f}" for p in poles[1]))
    return 0


def main(argv=None) -> int:
    from . import main as cli_main

    return cli_main(["spectral", *(argv or [])])

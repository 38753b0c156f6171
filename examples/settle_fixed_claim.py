"""Settle the paper's claim that with a fixed termination the topological state sits at 145 kHz (Fig. 4c).

At k∥ = (1.9, 0) pi/a, for the free, wall and fixed terminations of the top surface
(bottom free, as in the paper's slab), this prints

1. the projected bulk gap around 140 kHz (refined edges) and the Zak phase of the
   band group below it, measured from the termination plane;
2. the surface-state poles of the semi-infinite crystal inside every projected gap
   (exact roots, no broadening);
3. the top-surface modes of 60- and 200-layer slabs between 60 and 150 kHz with their class;
4. the strongest peaks of the surface spectral function between 135 and 150 kHz, with
   small broadening, and for a peak inside the bulk continuum its intrinsic width.

Run: .venv/bin/python examples/settle_fixed_claim.py   (--layers, --step-hz, --fine-step-hz: a smaller, coarser run)
"""
from __future__ import annotations

import numpy as np

from slabmodes.analysis import (classify_modes, projected_bands, spectral_function, surface_state_frequencies,
                                zak_phases)
from slabmodes.assembly import Slab
from slabmodes.model import GranularModel
from slabmodes.solvers import solve

K = (1.9, 0.0)
TERMS = ("free", "wall", "fixed")


def peaks(f_hz, A, count=4):
    i = np.flatnonzero((A[1:-1] > A[:-2]) & (A[1:-1] > A[2:])) + 1
    i = i[np.argsort(-A[i])][:count]
    return sorted(i)


def fwhm(f_hz, A, i):
    half = A[i] / 2
    lo, hi = i, i
    while lo > 0 and A[lo] > half:
        lo -= 1
    while hi < len(A) - 1 and A[hi] > half:
        hi += 1
    return f_hz[hi] - f_hz[lo]


def main(argv=None):
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    p.add_argument("--layers", nargs="+", type=int, default=[60, 200], metavar="N", help="slab thicknesses (default 60 200)")
    p.add_argument("--step-hz", type=float, default=1.0, help="frequency step of the spectral scan (default 1 Hz)")
    p.add_argument("--fine-step-hz", type=float, default=0.02,
                   help="frequency step of the fine scan around each peak (default 0.02 Hz)")
    args = p.parse_args(argv)
    model = GranularModel()
    pb = projected_bands(model, K)
    zak = zak_phases(model, K)
    gap = [g for g in pb.gaps if g.bands_below == 3][0]
    print(f"k∥ = {K} pi/a")
    print(f"projected gap: {gap.lower_hz / 1e3:.6f} - {gap.upper_hz / 1e3:.6f} kHz "
          f"(paper: 138 - 146), {gap.bands_below} bands below, Zak phase (termination plane) = "
          f"{zak.below(gap.bands_below)} pi, from the bead = {zak_phases(model, K, origin='bead').below(3)} pi")
    print("all gaps (kHz):", [(round(g.lower_hz / 1e3, 4), round(g.upper_hz / 1e3, 4), g.bands_below) for g in pb.gaps])
    for term in TERMS:
        print(f"\n=== top termination: {term}")
        for lo, hi, states in surface_state_frequencies(model, K, term):
            print(f"  semi-infinite poles in gap {lo / 1e3:.4f}-{hi / 1e3:.4f} kHz: "
                  + (", ".join(f"{s / 1e3:.6f}" for s in states) or "none"))
        for n in args.layers:
            slab = Slab(n, top=term, bottom="free", model=model).finalized()
            modes = solve(slab, K, (60.0, 150.0))
            c = classify_modes(slab, K, modes.frequencies_hz, modes.vectors, persistence=False,
                               projected=pb, zak=zak)
            top = [i for i in range(len(modes)) if c.side[i] == "top"]
            print(f"  {n}-layer slab (bottom free), top-surface modes 60-150 kHz: "
                  + ", ".join(f"{c.frequencies_hz[i] / 1e3:.6f} ({c.mode_class[i]}, xi={c.decay_length_layers[i]:.2f})"
                              for i in top) or "none")
            if term == "fixed":
                w = c.localization.weight_top
                j = np.argsort(-w)[:3]
                print(f"  {n}-layer slab: largest top weights: "
                      + ", ".join(f"{modes.frequencies_khz[i]:.4f} kHz w={w[i]:.3f}" for i in sorted(j)))
        f = np.arange(135e3, 150e3 + 0.5 * args.step_hz, args.step_hz)
        A = spectral_function(model, K, f, term, broadening_hz=2.0)[0]
        out = []
        found = peaks(f, A)
        for i in found:
            others = [abs(f[i] - f[o]) for o in found if o != i]
            half_window = min([600.0] + [0.45 * d for d in others])
            where = "in gap" if gap.contains(f[i]) else "in bulk band"
            # Bound pole or leaky resonance?  A bound pole's peak height grows like 1/broadening
            # (area fixed), a resonance's stays put: compare heights at 2 Hz and 0.25 Hz.
            local = f[i] + np.arange(-half_window, half_window + 0.5 * args.fine_step_hz, args.fine_step_hz)
            A_fine = spectral_function(model, K, local, term, broadening_hz=0.25)[0]
            j = int(np.argmax(A_fine))
            ratio = A_fine[j] / A[i]
            kind = "bound pole" if ratio > 4 else "leaky resonance"
            out.append(f"{local[j] / 1e3:.4f} kHz ({where}; FWHM {fwhm(f, A, i):.0f} Hz at 2 Hz broadening; "
                       f"peak height x{ratio:.1f} at 0.25 Hz: {kind}; A={A[i] * 1e3:.3g}/kHz)")
        print("  spectral peaks 135-150 kHz:\n    " + "\n    ".join(out))


if __name__ == "__main__":
    main()

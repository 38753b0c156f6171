"""What is the fixed-surface pole at 145.9217 kHz (k∥ = (1.9, 0) pi/a)?  The evidence, printed.

1. Mirror sectors (docs/model.md §8): the projected bulk of each sector at k∥ = (1.9, 0),
   and the poles of the semi-infinite fixed surface with their sector.
2. Decay against distance to the sector band edge: along k_x on Γ̄-X̄ the pole, the gap
   of its own sector, the distance delta to the nearest edge of that gap, and the slowest
   evanescent decay length of that sector at the pole (a bound state near a band edge
   decays like delta^-1/2).
3. Finite slabs (fixed top, free bottom, N = 200 and 400): the mode at the pole, its
   parity, and its energy in the top 4 and the top 40 layers.
4. Off the mirror line (k_y != 0) the sectors mix: the surface spectral function near the
   pole at small k_y, its peak and its intrinsic width (with the broadening removed).
5. A phased source at the pole (optional, ``--drive``; ~10 s per frequency).

Run: .venv/bin/python examples/bic_fixed_145.py [--drive] [--quick]
(``--quick``: one 200-layer slab, three k_x and two k_y, for the README test.)
"""
from __future__ import annotations

import sys

import numpy as np

from slabmodes.analysis import (classify_modes, evanescent_decay_lengths, projected_bands, spectral_function,
                                surface_state_frequencies)
from slabmodes.analysis.greens import surface_state_sectors
from slabmodes.assembly import Slab
from slabmodes.model import GranularModel
from slabmodes.solvers import solve

K = (1.9, 0.0)


def sector_gaps(model, k, sector):
    pb = projected_bands(model, k, sector=sector)
    return pb, [(g.lower_hz, g.upper_hz if np.isfinite(g.upper_hz) else 2 * g.lower_hz) for g in pb.gaps]


def main(drive: bool = False, quick: bool = False) -> None:
    model = GranularModel()
    print(f"1. sectors at k∥ = {K} pi/a")
    for s in ("even", "odd"):
        pb, _ = sector_gaps(model, K, s)
        print(f"  {s:>4} bands: " + ", ".join(f"{lo / 1e3:.4f}-{hi / 1e3:.4f}" for lo, hi in
                                              zip(pb.band_min_hz, pb.band_max_hz)) + " kHz")
    # Each sector searched in its own gaps (a gap of one sector is continuum of the other).
    poles = sorted((f, s) for s in ("even", "odd")
                   for lo, hi, fs, ss in surface_state_sectors(model, K, "fixed", gaps_hz=sector_gaps(model, K, s)[1],
                                                               sector=s)
                   for f in fs)
    print("  fixed-surface poles (kHz, sector):", [(round(f / 1e3, 5), s) for f, s in poles])
    full = surface_state_frequencies(model, K, "fixed")
    print("  in gaps of the full projection:", [list(np.round(f / 1e3, 5)) for _, _, f in full])
    f_pole = [f for f, s in poles if 145e3 < f < 146.5e3][0]

    print("\n2. pole against its sector's band edge along Γ̄-X̄ (even sector, fixed top)")
    print(f"  {'k_x':>6} {'pole kHz':>11} {'gap kHz':>19} {'delta Hz':>9} {'xi layers':>10} {'xi*sqrt(delta)':>14}")
    for kx in (1.84, 1.90, 1.96) if quick else (1.80, 1.84, 1.88, 1.90, 1.92, 1.96, 2.0):
        k = (kx, 0.0)
        pb, gaps = sector_gaps(model, k, "even")
        found = surface_state_frequencies(model, k, "fixed", gaps_hz=gaps, sector="even")
        for (lo, hi, fs), g in zip(found, pb.gaps):
            for f in fs:
                if not 140e3 < f < 150e3:
                    continue
                delta = min(f - lo, hi - f)
                xi = evanescent_decay_lengths(model, k, [f], sector="even")[0, 0]
                print(f"  {kx:6.3f} {f / 1e3:11.5f} {lo / 1e3:9.4f}-{hi / 1e3:9.4f} {delta:9.2f} {xi:10.1f} "
                      f"{xi * np.sqrt(delta):14.1f}")

    print("\n3. finite slabs, fixed top, free bottom")
    for n in (200,) if quick else (200, 400):
        slab = Slab(n, top="fixed", bottom="free").finalized()
        modes = solve(slab, K, (f_pole / 1e3 - 0.01, f_pole / 1e3 + 0.01))
        c = classify_modes(slab, K, modes.frequencies_hz, modes.vectors, persistence=False)
        for i in range(len(c.frequencies_hz)):
            e = c.localization.layer_energy[i]
            print(f"  N={n}: {c.frequencies_hz[i] / 1e3:.6f} kHz, parity {c.parity[i]:+.12f} ({c.sector[i]}), "
                  f"top 4 layers {e[-4:].sum():.3f}, top 40 {e[-40:].sum():.3f}, top N/2 {e[n // 2:].sum():.3f}, "
                  f"in_sector_gap {c.in_sector_gap[i]}, binding {c.binding[i]}, class {c.mode_class[i]}")

    print("\n4. off the mirror line: fixed-surface spectral function near the pole")
    broadening = 0.01  # Hz: far below the widths measured (the peak is resolved on a 2 mHz grid)
    for ky in (0.0, 0.02) if quick else (0.0, 0.01, 0.02, 0.05, 0.1):
        k = (1.9, ky)
        coarse = np.linspace(f_pole - 30.0, f_pole + 30.0, 601)
        A = spectral_function(model, k, coarse, "fixed", broadening_hz=0.2)[0]
        centre = coarse[int(np.argmax(A))]
        f = np.linspace(centre - 1.5, centre + 1.5, 1501)
        A = spectral_function(model, k, f, "fixed", broadening_hz=broadening)[0]
        i = int(np.argmax(A))
        above = np.flatnonzero(A > A[i] / 2)
        fwhm = f[above[-1]] - f[above[0]] if above.size > 1 else f[1] - f[0]
        print(f"  k_y = {ky:5.3f} pi/a: peak {f[i] / 1e3:.6f} kHz, FWHM {fwhm * 1e3:8.1f} mHz "
              f"(broadening contributes {2e3 * broadening:.0f} mHz), peak A = {A[i]:.3e} 1/Hz")

    if drive:
        from slabmodes.response import Ribbon, drive as run_drive
        from slabmodes.response.cases import summarize

        print("\n5. phased source (k_x = 1.9 pi/a, ante-penultimate layer, f_z), fixed top, free bottom")
        for layers in (40, 80):
            ribbon = Ribbon(layers, 400, top="fixed", bottom="free").finalized()
            for f in (f_pole, 145.538e3):
                s = summarize(run_drive(ribbon, f))
                xi = s["decay_length_a"]
                print(f"  {layers} layers, {f / 1e3:.4f} kHz: top-4-layer fraction {s['surface_fraction_top']:.3f}, "
                      f"decay length {'none' if xi is None else f'{xi:.1f}'} a, "
                      f"centroid depth {s['centroid_depth_a']:.2f} a")

if __name__ == "__main__":
    main(drive="--drive" in sys.argv[1:], quick="--quick" in sys.argv[1:])

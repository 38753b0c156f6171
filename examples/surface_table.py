"""The README table: surface states near 141 kHz and near 72 kHz per cut and termination.

For every cut (001, 110, 111) and termination (free, wall, fixed) the exact surface poles of
the semi-infinite crystal (:func:`slabmodes.analysis.surface_state_frequencies`, no
broadening) are searched in every projected gap at the k∥ of a closed path through the
named points of the cut's zone.  Near each target frequency (within ``--halfwidth`` kHz) the
pole closest to it is reported with its k∥, the number of path points where the surface has
such a state, its decay lengths and its class: the slowest bulk evanescent channel at the pole
(:func:`slabmodes.analysis.evanescent_decay_lengths`, the longest tail it can have), and a slab of ``--layers`` layers with that
termination on both sides is solved around the pole and the mode nearest it is classified
(:func:`slabmodes.analysis.classify_modes`: decay length fitted to its profile, class by the
Zak phase along the cut's normal from the termination plane of the band group under its gap).

    .venv/bin/python examples/surface_table.py            # the README table (a few minutes)
    .venv/bin/python examples/surface_table.py --quick    # 7 k-points per path (the README test)
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from slabmodes import GranularModel
from slabmodes.analysis import classify_modes, evanescent_decay_lengths, projected_bands, surface_state_frequencies
from slabmodes.assembly import Slab
from slabmodes.lattice.surface import surface_path
from slabmodes.solvers import solve

#: Closed paths through the named points of each cut's zone.
PATHS = {"001": "Γ̄-X̄-M̄-Γ̄", "110": "Γ̄-X̄-S̄-Ȳ-Γ̄", "111": "Γ̄-K̄-M̄-Γ̄"}
TERMINATIONS = ("free", "wall", "fixed")
TARGETS_KHZ = (141.0, 72.0)


def poles_on_path(model, cut: str, termination: str, k_points) -> list[tuple[int, float]]:
    """(index of k∥, pole frequency in Hz) of every surface pole in every bounded projected gap."""
    found = []
    for i, k in enumerate(k_points):
        gaps = [(g.lower_hz, g.upper_hz) for g in projected_bands(model, k, surface=cut).gaps
                if np.isfinite(g.upper_hz) and g.upper_hz > 0]
        for _, _, f in surface_state_frequencies(model, k, termination, surface=cut, gaps_hz=gaps):
            found += [(i, float(x)) for x in f]
    return found


def slab_evidence(model, cut: str, termination: str, k, pole_hz: float, layers: int) -> dict:
    """Decay length and class of the slab mode nearest the pole (both sides ``termination``)."""
    slab = Slab(layers, termination, termination, model=model, surface=cut).finalized()
    window = (pole_hz / 1e3 - 0.5, pole_hz / 1e3 + 0.5)
    modes = solve(slab, k, window, vectors=True)
    if len(modes.frequencies_hz) == 0:
        return {"slab_khz": None, "xi": None, "class": "unresolved", "zak": None}
    c = classify_modes(slab, k, modes.frequencies_hz, modes.vectors, persistence=False)
    i = int(np.argmin(np.abs(c.frequencies_hz - pole_hz)))
    xi = c.decay_length_layers[i]
    return {"slab_khz": c.frequencies_hz[i] / 1e3, "xi": float(xi) if np.isfinite(xi) else None,
            "class": str(c.mode_class[i]), "zak": c.zak_phase_pi[i]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=31, help="k-points per closed path (default 31)")
    parser.add_argument("--halfwidth", type=float, default=5.0, help="kHz around each target (default 5)")
    parser.add_argument("--layers", type=int, default=80, help="slab for decay length and class (default 80)")
    parser.add_argument("--quick", action="store_true", help="7 k-points per path, 40-layer slabs")
    args = parser.parse_args(argv)
    if args.quick:
        args.points, args.layers = 7, 40
    model = GranularModel()
    start = time.perf_counter()
    print("| cut | termination | near | pole (kHz) | k∥ (π/a) | path points with a state | ξ slab mode (layers) "
          "| slowest bulk channel (layers) | Zak phase | class |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for cut in ("001", "110", "111"):
        path = surface_path(PATHS[cut], n_points=args.points, surface=cut)
        k_points = path.k_pi_over_a
        for termination in TERMINATIONS:
            poles = poles_on_path(model, cut, termination, k_points)
            for target in TARGETS_KHZ:
                near = [(i, f) for i, f in poles if abs(f / 1e3 - target) <= args.halfwidth]
                if not near:
                    print(f"| ({cut}) | {termination} | {target:g} | none | | 0 of {len(k_points)} | | | | |")
                    continue
                i, f = min(near, key=lambda p: abs(p[1] / 1e3 - target))
                k = k_points[i]
                ev = slab_evidence(model, cut, termination, k, f, args.layers)
                xi = "—" if ev["xi"] is None else f"{ev['xi']:.1f}"
                zak = {None: "undefined", 0.0: "0", 1.0: "π"}.get(ev["zak"], str(ev["zak"]))
                n_k = len({j for j, _ in near})
                slowest = evanescent_decay_lengths(model, k, [f], surface=cut)[0, 0]
                print(f"| ({cut}) | {termination} | {target:g} | {f / 1e3:.3f} | ({k[0]:.3f}, {k[1]:.3f}) | "
                      f"{n_k} of {len(k_points)} | {xi} | {slowest:.1f} | {zak} | {ev['class']} |", flush=True)
    print(f"\n{args.points} k-points per closed path ({', '.join(f'{c}: {p}' for c, p in PATHS.items())}), "
          f"targets ±{args.halfwidth:g} kHz, {args.layers}-layer slabs; {time.perf_counter() - start:.0f} s",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""Design sweeps (issue 18): a 41 x 41 sweep of gap edges and surface-state frequency at k∥ = (1.9, 0) pi/a,
against the naive loop of full slab solves, measured in one run.

Measured (free top, paper parameters for the knobs not swept, no cache unless said):

* ``slabmodes.design.sweep`` over bridge_radius x poisson_ratio (41 x 41 = 1681 designs, all of different
  shape: the scale reduction saves nothing) and over bridge_radius x youngs_modulus (Young's modulus only
  rescales the spectrum: 41 distinct designs), outputs gap edges and surface-state frequencies;
  then the first sweep again from its per-design cache (a resumed or repeated sweep);
* the per-design loop over the analysis functions (``projected_bands`` + ``surface_state_frequencies``,
  one model at a time), timed on a few designs and extrapolated;
* the naive loop of full slab solves: per design a 60-layer slab (dense, every mode, vectors, as
  ``slabmodes slab --layers 60 --k 1.9 0`` does) and ``classify_modes`` (projected bulk gap, Zak phase,
  surface states), timed on a few designs and extrapolated;
* accuracy at the timed designs: sweep gap edges against ``projected_bands``, sweep states against the
  Green's-function poles of ``surface_state_frequencies`` and against the 60-layer slab's surface states.

Writes (or replaces) the section ``## Design sweeps`` at the end of BENCHMARKS.md; ``--out FILE`` writes
the section to another file instead.

Usage::

    .venv/bin/python benchmarks/bench_sweep.py            # ~2-4 minutes on 2 shared cores
    .venv/bin/python benchmarks/bench_sweep.py --n 11     # a quick run (11 x 11), to /tmp unless --out
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import tempfile

import numpy as np

from _harness import REPO, timed, write_section  # noqa: E402 - benchmarks/ is on sys.path

K = (1.9, 0.0)
HEADING = "## Design sweeps"


def naive_point(values):
    """One design by a full slab solve: 60 layers, every mode with vectors, then classify."""
    from slabmodes.analysis import classify_modes
    from slabmodes.assembly import Slab
    from slabmodes.design import model_of
    from slabmodes.solvers import solve

    slab = Slab(60, model=model_of(values)).finalized()
    modes = solve(slab, K, None, vectors=True, backend="dense")
    c = classify_modes(slab, K, modes.frequencies_hz, modes.vectors)
    gap = next((g for g in c.projected.gaps if g.bands_below == 3), None)
    top = (c.side == "top") & (c.gap_index >= 0) & (c.mode_class != "bulk")
    states = np.sort(c.frequencies_hz[top])
    if gap is not None:
        states = states[(states > gap.lower_hz) & (states < gap.upper_hz)]
    return gap, states


def analysis_point(values):
    """One design by the per-model analysis functions (no slab)."""
    from slabmodes.analysis import projected_bands, surface_state_frequencies
    from slabmodes.design import model_of

    m = model_of(values)
    pb = projected_bands(m, K)
    gap = next((g for g in pb.gaps if g.bands_below == 3), None)
    if gap is None:
        return None, np.zeros(0)
    return gap, surface_state_frequencies(m, K, "free", gaps_hz=[(gap.lower_hz, gap.upper_hz)])[0][2]


def knob_table() -> list[str]:
    """``d ln f / d ln p`` of the gap edges and the lower free state, and the shift of its position in the gap,
    for every knob at the paper's design (central differences, relative step 1e-3): the README's table."""
    from slabmodes.design import Evaluator, default_values, model_of

    ev = Evaluator(K, ("free",), ("gap", "states"), comm=None)
    knobs = dict(default_values())
    knobs.update(zip(("kn", "ks", "gt", "gb"), model_of({}).stiffness.as_tuple()))
    h = 1e-3
    dlog = np.log(1 + h) - np.log(1 - h)
    rows = ["| knob | lower edge | upper edge | state | position in gap | gap width |",
            "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for name, x in knobs.items():
        pts = ev.evaluate([{name: x * (1 - h)}, {name: x * (1 + h)}])
        lo, hi = (np.array([p.gap_hz[i] for p in pts]) for i in (0, 1))
        f = np.array([p.states[0].frequency_hz for p in pts])
        pos = (f - lo) / (hi - lo)
        d = [round(np.diff(np.log(v))[0] / dlog, 4) + 0.0 for v in (lo, hi, f)]  # + 0.0: no "-0.0000"
        rows.append(f"| {name} | {d[0]:.4f} | {d[1]:.4f} | {d[2]:.4f} | {round(np.diff(pos)[0] / dlog, 4) + 0.0:+.4f} | "
                    f"{np.diff(np.log(hi - lo))[0] / dlog:.4f} |")
    p = ev.evaluate([{}])[0]
    position = (p.states[0].frequency_hz - p.gap_hz[0]) / (p.gap_hz[1] - p.gap_hz[0])
    return ["Which knobs move what, at the paper's design (d ln f / d ln p of the gap edges, of the lower "
            f"free-surface state and of the gap width; the change of the state's position in the gap, "
            f"0 = lower edge, 1 = upper, per unit of ln p; paper position {position:.4f}):", ""] + rows + [""]


def main(argv=None) -> int:
    from slabmodes.design import Axis, sweep

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=41, help="grid points per knob (default 41)")
    parser.add_argument("--samples", type=int, default=4, help="designs timed by the per-design loops (default 4)")
    parser.add_argument("--out", help="write the section here instead of BENCHMARKS.md")
    args = parser.parse_args(argv)
    n = args.n
    out_path = args.out or (os.path.join(REPO, "BENCHMARKS.md") if n == 41 else os.path.join(tempfile.gettempdir(),
                                                                                             "bench_sweep.md"))
    outputs = ("gap", "states")
    shape_axes = [Axis.grid("bridge_radius", 0.02, 0.12, n), Axis.grid("poisson_ratio", 0.0, 0.49, n)]
    scale_axes = [Axis.grid("bridge_radius", 0.02, 0.12, n), Axis.grid("youngs_modulus", 50e9, 400e9, n, log=True)]
    sweep(shape_axes[:1] and [Axis.grid("bridge_radius", 0.04, 0.05, 2)], K, outputs=outputs)  # warm-up: imports

    # Process CPU times are kept beside the walls (less hurt by other jobs on the machine).
    t_shape, c_shape, s_shape = timed(sweep, shape_axes, K, outputs=outputs)
    t_scale, c_scale, s_scale = timed(sweep, scale_axes, K, outputs=outputs)
    with tempfile.TemporaryDirectory() as cache:
        t_cold_cached, _, _ = timed(sweep, shape_axes, K, outputs=outputs, cache_dir=cache)
        t_warm, c_warm, s_warm = timed(sweep, shape_axes, K, outputs=outputs, cache_dir=cache)
    assert s_warm.records() == s_shape.records()

    rng = np.random.default_rng(18)
    picks = rng.choice(len(s_shape.points), size=args.samples, replace=False)
    picks = [i for i in picks if s_shape.points[i].gap_hz is not None][:args.samples]
    paper = {"bridge_radius": 0.05, "poisson_ratio": 0.3}
    designs = [paper] + [dict((k, v) for k, v in s_shape.points[i].params.items()) for i in picks]
    mine = sweep([Axis("bridge_radius", np.array([d["bridge_radius"]])) for d in designs[:1]], K,
                 outputs=outputs, fixed={"poisson_ratio": 0.3}).points[:1] + [s_shape.points[i] for i in picks]
    t_naive, t_analysis, c_naive, c_analysis = [], [], [], []
    err_edges_analysis, err_states_analysis, err_states_slab = [], [], []
    for d, p in zip(designs, mine):
        dt, cpu_s, (gap, states) = timed(analysis_point, d)
        t_analysis.append(dt)
        c_analysis.append(cpu_s)
        if gap is not None and p.gap_hz is not None:
            err_edges_analysis.append(max(abs(p.gap_hz[0] / gap.lower_hz - 1), abs(p.gap_hz[1] / gap.upper_hz - 1)))
            f = np.array([s.frequency_hz for s in p.states])
            if len(f) == len(states) and len(f):
                err_states_analysis.append(np.max(np.abs(f / states - 1)))
        dt, cpu_s, (gap_slab, states_slab) = timed(naive_point, d)
        t_naive.append(dt)
        c_naive.append(cpu_s)
        f = np.array([s.frequency_hz for s in p.states])
        if len(f) and len(states_slab) == len(f):
            err_states_slab.append(np.max(np.abs(f / states_slab - 1)))
    per_naive, per_analysis = float(np.mean(t_naive)), float(np.mean(t_analysis))
    n_points = n * n
    naive_total, analysis_total = per_naive * n_points, per_analysis * n_points
    cpu_naive, cpu_analysis = float(np.mean(c_naive)) * n_points, float(np.mean(c_analysis)) * n_points
    cpu = {"shape": c_shape, "scale": c_scale, "warm": c_warm}
    width = s_shape.gap_width_hz()
    open_points = int(np.sum(width > 0))
    states_found = int(sum(len(p.states) for p in s_shape.points))
    nu = shape_axes[1].values
    closed_below = [nu[np.flatnonzero(row == 0)].max() for row in width if np.any(row == 0)]
    closing = (f"it is closed up to Poisson's ratio {min(closed_below):.3f}-{max(closed_below):.3f} on the "
               f"{len(closed_below)} grid rows where it closes" if closed_below else "it never closes")

    def fmt(x):
        return f"{x:.1f} s" if x < 600 else f"{x / 60:.1f} min" if x < 7200 else f"{x / 3600:.1f} h"

    lines = [HEADING, "",
             f"Made by `benchmarks/bench_sweep.py` on {datetime.date.today().isoformat()} ({platform.machine()}, "
             f"{os.cpu_count()} cores shared with other jobs: ratios from the same run are the numbers to trust). "
             f"{n} x {n} = {n_points} designs at k∥ = (1.9, 0) π/a, outputs: edges of the projected gap above "
             "band 3 and the free-surface state frequencies in it (no Zak phases, no decay lengths).", "",
             "| method | wall time for the sweep | per design | vs naive (wall) | CPU time | vs naive (CPU) |",
             "| --- | ---: | ---: | ---: | ---: | ---: |",
             f"| naive: 60-layer slab, dense, all modes + `classify_modes` (timed on {len(t_naive)} designs, "
             f"extrapolated) | {fmt(naive_total)} | {per_naive * 1e3:.0f} ms | 1× | {fmt(cpu_naive)} | 1× |",
             f"| per design: `projected_bands` + `surface_state_frequencies` (timed on {len(t_analysis)}, "
             f"extrapolated) | {fmt(analysis_total)} | {per_analysis * 1e3:.0f} ms | "
             f"{naive_total / analysis_total:.0f}× | {fmt(cpu_analysis)} | {cpu_naive / cpu_analysis:.0f}× |",
             f"| `sweep`: bridge_radius × poisson_ratio ({s_shape.evaluated} distinct designs) | {fmt(t_shape)} | "
             f"{t_shape / n_points * 1e3:.1f} ms | {naive_total / t_shape:.0f}× | {fmt(cpu['shape'])} | "
             f"{cpu_naive / cpu['shape']:.0f}× |",
             f"| `sweep`: bridge_radius × youngs_modulus, log ({s_scale.evaluated} distinct: E only rescales) | "
             f"{fmt(t_scale)} | {t_scale / n_points * 1e3:.2f} ms | {naive_total / t_scale:.0f}× | "
             f"{fmt(cpu['scale'])} | {cpu_naive / cpu['scale']:.0f}× |",
             f"| `sweep` bridge_radius × poisson_ratio, first run writing the cache | {fmt(t_cold_cached)} | "
             f"{t_cold_cached / n_points * 1e3:.1f} ms | {naive_total / t_cold_cached:.0f}× | | |",
             f"| the same again from the per-design cache (a resumed sweep) | {fmt(t_warm)} | "
             f"{t_warm / n_points * 1e3:.2f} ms | {naive_total / t_warm:.0f}× | {fmt(cpu['warm'])} | "
             f"{cpu_naive / cpu['warm']:.0f}× |", "",
             f"Load on the machine during this run: 1-minute load average {os.getloadavg()[0]:.1f} on "
             f"{os.cpu_count()} cores (wall times are stretched by other jobs; CPU times much less).", "",
             "Accuracy at the timed designs (largest relative difference):", "",
             f"- gap edges, sweep vs `projected_bands`: {max(err_edges_analysis):.1e} (both refine the band extremes "
             "over k_z; the sweep's golden-section search ends on equal or more extreme values);",
             f"- surface states, sweep vs `surface_state_frequencies` (Green's-function poles): "
             f"{max(err_states_analysis):.1e};",
             (f"- surface states, sweep vs the 60-layer slab's top-surface states: {max(err_states_slab):.1e} "
              "(the slab's own finite-size error, e^(-N/ξ)-small)." if err_states_slab else
              "- surface states vs slab: no design with states in both."), "",
             f"In the bridge_radius × poisson_ratio map the gap above band 3 is open at {open_points} of "
             f"{n_points} designs ({closing}, depending on the bridge radius) and "
             f"holds {states_found} free-surface states in all.", ""] + knob_table()
    section = "\n".join(lines)
    if args.out or n != 41:
        with open(out_path, "w", encoding="utf-8") as fh:
            fh.write(section)
    else:
        write_section(HEADING, section, out_path)
    print(section)
    print(f"wrote {out_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""The paper's Fig. 4: launch surface states with a phased source, four cases, plus solver timings.

Usage::

    .venv/bin/python scripts/fig4_launch.py [--layers 40] [--length 400] [--output DIR] [--compare-backends]
                                            [--reflection]

Writes ``<case>_field.png``, ``<case>.vtu`` and ``summary.json`` in DIR (default ``fig4``) and prints
one line per case (frequency, surface share, confinement, penetration depth, time and memory per
frequency).  ``--compare-backends`` also times the PETSc/MUMPS real block form against SciPy's complex
SuperLU on the same system in the same run (ratios, since the machine is shared); ``--reflection``
measures what the absorbing margins reflect against margins four times wider.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from slabmodes.response import AbsorbingMargins, PhasedSource, Ribbon, drive, margin_reflection, sweep
from slabmodes.response.cases import CASES, choose_case_frequency, drive_cases


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--layers", type=int, default=40)
    p.add_argument("--length", type=int, default=400)
    p.add_argument("--output", default="fig4")
    p.add_argument("--compare-backends", action="store_true")
    p.add_argument("--reflection", action="store_true")
    args = p.parse_args(argv)
    os.makedirs(args.output, exist_ok=True)
    t0 = time.perf_counter()
    rows = drive_cases(tuple(CASES), layers=args.layers, columns=args.length, output_dir=args.output)
    report = {"cases": rows, "wall_seconds": time.perf_counter() - t0}
    for r in rows:
        decay = "-" if r["decay_length_a"] is None else f"{r['decay_length_a']:.3f} a"
        print(f"{r['case']:<18} {r['frequency_khz']:9.3f} kHz  top-4 share {r['surface_fraction_top']:.4f} "
              f"(slab mode {r['slab_top_weight']:.4f})  near-source {r['source_confinement']:.3f}  decay {decay}  "
              f"centroid {r['centroid_depth_a']:.3f} a  residual {r['relative_residual']:.1e}  "
              f"factor {r['factor_seconds']:.2f} s  solve {r['solve_seconds']:.2f} s  "
              f"factors {r['factor_megabytes']:.0f} MB  peak RSS {r['peak_rss_megabytes']:.0f} MB")
        print(f"{'':<18} {r['choice']}")
    ribbon = Ribbon(args.layers, args.length, top="free").finalized()
    f_top = choose_case_frequency("free-topological", args.layers).frequency_hz
    if args.compare_backends:
        timing = {}
        for backend in ("scipy", "petsc"):
            runs = sweep(ribbon, [f_top, f_top * 1.001], PhasedSource(), AbsorbingMargins(), backend=backend)
            timing[backend] = [{k: r.info[k] for k in ("factor_seconds", "solve_seconds", "factor_megabytes",
                                                         "reused_analysis")} | {"residual": r.residual}
                               for r in runs]
            print(backend, json.dumps(timing[backend]))
        ratio = timing["petsc"][0]["factor_seconds"] / timing["scipy"][0]["factor_seconds"]
        ratio_reuse = timing["petsc"][1]["factor_seconds"] / timing["scipy"][1]["factor_seconds"]
        print(f"petsc/scipy factor time: first frequency {ratio:.2f}, with reused analysis {ratio_reuse:.2f}")
        report["backends"] = timing
    if args.reflection:
        out = {}
        for name in ("free-topological", "free-trivial", "fixed-topological", "fixed-trivial"):
            pick = choose_case_frequency(name, args.layers)
            m = AbsorbingMargins()
            r = drive(Ribbon(args.layers, args.length, top=pick.top), pick.frequency_hz, PhasedSource(), m)
            wide = Ribbon(args.layers, args.length - 2 * m.columns + 8 * m.columns, top=pick.top)
            ref = drive(wide, pick.frequency_hz, PhasedSource(), AbsorbingMargins(4 * m.columns, m.loss / 2))
            out[name] = margin_reflection(r, ref)
            print(f"margin reflection {name:<18} {out[name]:.2e}")
        report["margin_reflection"] = out
    with open(os.path.join(args.output, "fig4_report.json"), "w") as fh:
        json.dump(report, fh, indent=1, default=lambda x: x.item() if isinstance(x, np.generic) else str(x))
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""The paper's Fig. 4 beyond `slabmodes drive`: what the absorbing margins reflect, and the two backends.

The four driven cases themselves are ``slabmodes drive --output fig4`` (PNG maps, VTU fields,
summary.json).  This example measures what the README quotes about them::

    .venv/bin/python examples/fig4_margins.py [--layers 40] [--length 400] [--output DIR]
                                              [--reflection] [--compare-backends]

``--reflection`` drives each case against margins four times wider and prints what the margins
reflect; ``--compare-backends`` times the PETSc/MUMPS real block form against SciPy's complex SuperLU
on the same system in the same run (ratios, since the machine is shared).  Writes
``fig4_report.json`` in DIR (default ``fig4``).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from slabmodes.response import AbsorbingMargins, PhasedSource, Ribbon, drive, margin_reflection, sweep
from slabmodes.response.cases import CASES, choose_case_frequency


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
    report = {}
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
        for name in CASES:
            pick = choose_case_frequency(name, args.layers)
            m = AbsorbingMargins()
            r = drive(Ribbon(args.layers, args.length, top=pick.top), pick.frequency_hz, PhasedSource(), m)
            wide = Ribbon(args.layers, args.length - 2 * m.columns + 8 * m.columns, top=pick.top)
            ref = drive(wide, pick.frequency_hz, PhasedSource(), AbsorbingMargins(4 * m.columns, m.loss / 2))
            out[name] = margin_reflection(r, ref)
            print(f"margin reflection {name:<18} {out[name]:.2e}")
        report["margin_reflection"] = out
    report["wall_seconds"] = time.perf_counter() - t0
    with open(os.path.join(args.output, "fig4_report.json"), "w") as fh:
        json.dump(report, fh, indent=1, default=lambda x: x.item() if isinstance(x, np.generic) else str(x))
    return 0


if __name__ == "__main__":
    sys.exit(main())

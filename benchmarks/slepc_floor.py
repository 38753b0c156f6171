#!/usr/bin/env python
"""Where the slepc backend's time goes on slab windows, against the fastest backend in the same run.

For each case (gap window 138.5–145.4 kHz at k∥ = (1.9, 0) π/a for each N; wide 130–150 kHz and
broad 60–150 kHz at N = 100): the best-of-R wall time of ``auto`` and of ``slepc`` (default: the
compiled LDL^T as a PCSHELL, RQI per isolated eigenvalue), interleaved; the compiled work the slepc
route did (LDL^T factorizations and solves, from ``info``) priced at the kernels' measured cost at
the order it ran on (a sector, or a 64-layer surface piece on slabs of >= 2000 layers), plus the
Sylvester counts (two per sector, two narrowing counts per slice); and from PETSc's event log the
EPSSolve count and time.  "floor" is that compiled work; the rest is SLEPc's own bookkeeping
(EPSSolve minus the applies) and Python.

Usage::

    .venv/bin/python benchmarks/slepc_floor.py [--sizes 300 3000 10000 100000] [--repeats 7]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from _harness import rounds  # noqa: E402 - benchmarks/ is on sys.path

WINDOWS = {"gap": (138.5, 145.4), "wide": (130.0, 150.0), "broad": (60.0, 150.0)}


def _kernel_costs(K, n: int, kd: int = 5, repeats: int = 30):
    """Seconds per compiled LDL^T and per LDL^T solve of an order-``n`` band (best of ``repeats``)."""
    ab = np.random.default_rng(1).standard_normal((kd + 1, n))
    ab[0] += 100.0
    work, x = np.empty_like(ab), np.ones(n)
    (t_ldl, _), (t_solve, _) = rounds([lambda: K.ldl(ab, kd, 0.0, work), lambda: K.ldl_solve(work, kd, x)], repeats)
    return t_ldl, t_solve


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="*", type=int, default=[100, 300, 1000, 3000, 10000, 30000, 100000])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    from slabmodes.solvers._slepc import SlepcWindowSolver, petsc_modules

    PETSc, _ = petsc_modules()
    PETSc.Log.begin()
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve
    from slabmodes.solvers._layered import LOCALIZED_LAYERS, LOCALIZED_MIN_LAYERS
    from slabmodes.solvers._native import kernels as _kernels
    from slabmodes.solvers._slepc_sectors import NARROWING_STEPS

    K = _kernels()
    print(f"# load average at start {os.getloadavg()[0]:.2f}; best of {args.repeats}, interleaved")
    print("| window | N | modes | auto (ms) | slepc (ms) | slepc / auto | LDL^T fact. + solves | counts | "
          "order | floor (ms) | EPSSolve calls, ms | rest (ms) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    cases = [("gap", n) for n in args.sizes] + [("wide", 100), ("broad", 100)]
    k = (1.9, 0.0)
    for win, n in cases:
        slab = Slab(n).finalized()
        window = WINDOWS[win]
        solver = SlepcWindowSolver()
        solve(slab, k, window, backend="slepc", solver=solver)  # builds the PETSc objects
        solve(slab, k, window, backend="auto")
        best = {"auto": np.inf, "slepc": np.inf}
        eps_calls = eps_time = 0.0
        for _ in range(args.repeats):
            t = time.perf_counter()
            solve(slab, k, window, backend="auto")
            best["auto"] = min(best["auto"], time.perf_counter() - t)
            before = PETSc.Log.Event("EPSSolve").getPerfInfo()
            t = time.perf_counter()
            got = solve(slab, k, window, backend="slepc", solver=solver)
            dt = time.perf_counter() - t
            if dt < best["slepc"]:
                best["slepc"] = dt
                after = PETSc.Log.Event("EPSSolve").getPerfInfo()
                eps_calls, eps_time = after["count"] - before["count"], after["time"] - before["time"]
                info = got.info
        sectors = len(info.get("symmetry_sector_counts", [])) or 1
        order = slab.n_dof // sectors
        if n >= LOCALIZED_MIN_LAYERS and info.get("localized_sectors"):
            order = LOCALIZED_LAYERS * 3  # the surface pieces (the whole-sector counts stay at full order)
        t_ldl, t_solve = _kernel_costs(K, order)
        t_count_full = _kernel_costs(K, slab.n_dof // sectors, repeats=5)[0]
        fact, solves = info.get("ldl_factorizations", 0), info.get("ldl_solves", 0)
        counts = 2 * sectors + NARROWING_STEPS * info.get("slices", 0)
        floor = fact * t_ldl + solves * t_solve + 2 * sectors * t_count_full \
            + NARROWING_STEPS * info.get("slices", 0) * t_ldl
        print(f"| {win} | {n} | {len(got)} | {best['auto'] * 1e3:.3f} | {best['slepc'] * 1e3:.3f} | "
              f"{best['slepc'] / best['auto']:.2f} | {fact} + {solves} | {counts} | {order} | {floor * 1e3:.3f} | "
              f"{eps_calls:.0f}, {eps_time * 1e3:.3f} | {(best['slepc'] - floor) * 1e3:.3f} |", flush=True)
    print(f"# load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""Where the slepc backend's time goes on slab windows, against the fastest backend in the same run.

For each N (gap window 138.5–145.4 kHz at k∥ = (1.9, 0) π/a, and the 91-mode window at
k∥ = (1.0, 0) π/a for N = 200): the best-of-R wall time of ``auto`` and of ``slepc`` (its
PETSc banded Cholesky, and its PCSHELL variant that applies the compiled LDL^T from Python),
interleaved, and from PETSc's event log the per-solve cost of EPS set-up, EPS solve, the
factorization, one shift-invert apply and one orthogonalisation; for the shell, the Python
callback cost per apply (its PCApply minus the compiled solve it makes).

Usage::

    .venv/bin/python scripts/slepc_floor.py [--sizes 300 3000 10000 100000] [--repeats 7]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

EVENTS = ("EPSSetUp", "EPSSolve", "MatCholFctrNum", "STApply", "PCApply", "MatSolve", "BVOrthogonalizeV")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="*", type=int, default=[300, 3000, 10000, 100000])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    from slabmodes.solvers._slepc import SlepcWindowSolver, petsc_modules

    PETSc, _ = petsc_modules()
    PETSc.Log.begin()
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve
    from slabmodes.solvers._slepc_sectors import _kernels

    K = _kernels()
    print(f"load average at start {os.getloadavg()[0]:.2f}")
    cases = [(n, (1.9, 0.0)) for n in args.sizes] + [(200, (1.0, 0.0))]
    for n, k in cases:
        slab = Slab(n).finalized()
        window = (138.5, 145.4)
        solvers = {"petsc": SlepcWindowSolver(), "shell": SlepcWindowSolver(factorization="shell")}
        best = {"auto": np.inf, "petsc": np.inf, "shell": np.inf}
        perf = {name: {} for name in solvers}
        modes = {}
        for name, s in solvers.items():
            solve(slab, k, window, backend="slepc", solver=s)  # first solve: builds the PETSc objects
        solve(slab, k, window, backend="auto")
        for _ in range(args.repeats):
            t = time.perf_counter()
            ref = solve(slab, k, window, backend="auto")
            best["auto"] = min(best["auto"], time.perf_counter() - t)
            for name, s in solvers.items():
                before = {e: PETSc.Log.Event(e).getPerfInfo() for e in EVENTS}
                t = time.perf_counter()
                modes[name] = solve(slab, k, window, backend="slepc", solver=s)
                dt = time.perf_counter() - t
                if dt < best[name]:
                    best[name] = dt
                    after = {e: PETSc.Log.Event(e).getPerfInfo() for e in EVENTS}
                    perf[name] = {e: (after[e]["count"] - before[e]["count"], after[e]["time"] - before[e]["time"])
                                  for e in EVENTS}
        err = max(float(np.max(np.abs(m.frequencies_hz - ref.frequencies_hz) / ref.frequencies_hz)) if len(m) else 0.0
                  for m in modes.values())
        print(f"\nN = {n}, k = {k}, {len(ref)} modes: auto {best['auto'] * 1e3:.2f} ms; slepc {best['petsc'] * 1e3:.2f} ms "
              f"({best['petsc'] / best['auto']:.2f}x); slepc shell {best['shell'] * 1e3:.2f} ms "
              f"({best['shell'] / best['auto']:.2f}x); max rel. frequency difference to auto {err:.1e}; "
              f"slices {modes['petsc'].info.get('slices')}, Krylov-Schur restarts {modes['petsc'].info.get('iterations')}")
        for name in solvers:
            p = perf[name]
            line = ", ".join(f"{e} {c} x {t / c * 1e6:.0f} us" for e, (c, t) in p.items() if c)
            print(f"  {name}: {line}")
        sp_, ss = perf["shell"], perf["petsc"]
        if sp_.get("PCApply", (0, 0))[0]:
            sec_n = 3 * n // 2
            ab = np.random.default_rng(1).standard_normal((6, sec_n))
            ab[0] += 100.0
            work = np.empty_like(ab)
            K.ldl(ab, 5, 0.0, work)
            x = np.ones(sec_n)
            t = time.perf_counter()
            for _ in range(50):
                K.ldl_solve(work, 5, x)
            solve_us = (time.perf_counter() - t) / 50 * 1e6
            c, tt = sp_["PCApply"]
            print(f"  shell: PCApply {tt / c * 1e6:.1f} us per call, compiled LDL^T solve alone {solve_us:.1f} us: "
                  f"Python callback {tt / c * 1e6 - solve_us:.1f} us per apply; PETSc's own MatSolve "
                  f"{ss['MatSolve'][1] / max(ss['MatSolve'][0], 1) * 1e6:.1f} us")
    print(f"\nload average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

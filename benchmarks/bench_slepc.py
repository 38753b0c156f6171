#!/usr/bin/env python
"""The slepc backend against the fastest other backend, same run, interleaved, best of R.

For every case (window, N) of BENCHMARKS.md's "slepc against the fastest backend" section (gap
138.5–145.4 kHz, wide 130–150 kHz, broad 60–150 kHz at k∥ = (1.9, 0) π/a), each repeat times one
``solve`` of every backend in turn (``slepc`` at its defaults, ``auto``, ``scipy``, ``dense`` at
full accuracy; dense only up to N = 300; in a fresh random order every repeat), and reports the
best time of each, the ratio
slepc / fastest other, and the largest frequency difference of each against dense (N <= 300) or
against the fastest other backend (larger N).

Usage::

    .venv/bin/python benchmarks/bench_slepc.py [--repeats 7] [--max-layers 100000] [--only gap]
        [--variant NAME KEY=VALUE ...]

``--variant shellks max_slice_modes=24`` adds a slepc variant with those options (values parsed as
Python literals), e.g. to compare ``max_slice_modes=8``.  ``--fresh`` times every backend of a case in
a forked process of its own (warm-up on 10 layers, then best of R), as ``benchmarks/bench.py`` does.
"""
from __future__ import annotations

import argparse
import ast
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

WINDOWS = {"gap": (138.5, 145.4), "wide": (130.0, 150.0), "broad": (60.0, 150.0)}
CASES = ([("gap", n) for n in (10, 30, 100, 300, 1000, 3000, 10000, 30000, 100000)]
         + [("wide", n) for n in (10, 30, 100, 300)] + [("broad", n) for n in (10, 30, 100)])
DENSE_MAX_LAYERS = 300


def _variants(specs):
    out = [("slepc", "slepc", {})]
    for spec in specs or []:
        name, *pairs = spec
        opts = {}
        for pair in pairs:
            key, value = pair.split("=", 1)
            try:
                opts[key] = ast.literal_eval(value)
            except (ValueError, SyntaxError):
                opts[key] = value
        out.append((f"slepc[{name}]", "slepc", opts))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--max-layers", type=int, default=100000)
    ap.add_argument("--min-layers", type=int, default=0)
    ap.add_argument("--only", choices=tuple(WINDOWS), default=None)
    ap.add_argument("--variant", nargs="+", action="append", metavar=("NAME", "KEY=VALUE"))
    ap.add_argument("--fresh", action="store_true", help="one forked process per backend and case")
    args = ap.parse_args(argv)
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve

    k = np.array([1.9, 0.0])
    slepcs = _variants(args.variant)
    print(f"# load average at start {os.getloadavg()[0]:.2f}; best of {args.repeats}, interleaved", flush=True)
    print("| window | N | modes | " + " | ".join(f"{name} (ms)" for name, _, _ in slepcs)
          + " | auto (ms) | scipy (ms) | dense (ms) | fastest | slepc / fastest | slepc error | fastest error |")
    print("| --- | ---: | ---: |" + " ---: |" * len(slepcs) + " ---: | ---: | ---: | --- | ---: | ---: | ---: |")
    best_all = []
    for win, n in CASES:
        if args.only and win != args.only or not args.min_layers <= n <= args.max_layers:
            continue
        slab = Slab(n).finalized()
        window = WINDOWS[win]
        runs = slepcs + [("auto", "auto", {}), ("scipy", "scipy", {})]
        if n <= DENSE_MAX_LAYERS:
            runs.append(("dense", "dense", {}))
        best, freqs = {}, {}
        if args.fresh:
            for name, backend, opts in runs:
                best[name], freqs[name] = _in_child(n, k, window, backend, opts, args.repeats)
        rng = np.random.default_rng(len(best_all))
        for rep in range(0 if args.fresh else args.repeats):
            # a fresh order every repeat: no backend always runs right after dense (whose BLAS threads
            # keep spinning for a while after a call and slow the next solve down)
            for j in rng.permutation(len(runs)):
                name, backend, opts = runs[j]
                t0 = time.perf_counter()
                got = solve(slab, k, window, backend=backend, **opts)
                dt = time.perf_counter() - t0
                best[name] = min(best.get(name, np.inf), dt)
                freqs[name] = got.frequencies_hz
        best_all.append(best)
        others = {name: t for name, t in best.items() if not name.startswith("slepc")}
        fastest = min(others, key=others.get)
        ref = freqs["dense"] if "dense" in freqs else freqs[fastest]

        def err(name):
            f = freqs[name]
            if len(f) != len(ref):
                return "count differs"
            return f"{(np.abs(f - ref) / ref).max(initial=0.0):.1e}"

        cells = " | ".join(f"{1e3 * best[name]:.3f}" for name, _, _ in slepcs)
        dense = f"{1e3 * best['dense']:.3f}" if "dense" in best else "—"
        print(f"| {win} | {n} | {len(ref)} | {cells} | {1e3 * best['auto']:.3f} | {1e3 * best['scipy']:.3f} | {dense} | "
              f"{fastest} | **{best['slepc'] / best[fastest]:.2f}** | {err('slepc')} | {err(fastest)} |", flush=True)
    print(f"# load average at end {os.getloadavg()[0]:.2f}")
    return 0


def _in_child(n, k, window, backend, opts, repeats):
    """``(best time, frequencies)`` of ``repeats`` solves in a forked process (after a 10-layer warm-up)."""
    import multiprocessing as mp

    from _harness import best_of

    def work(conn):
        from slabmodes.assembly import Slab
        from slabmodes.solvers import solve

        solve(Slab(10).finalized(), k, window, backend=backend, **opts)
        slab = Slab(n).finalized()
        best, got = best_of(lambda: solve(slab, k, window, backend=backend, **opts), repeats)
        conn.send((best, got.frequencies_hz))
        conn.close()

    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=work, args=(child,))
    proc.start()
    out = parent.recv()
    proc.join()
    return out


if __name__ == "__main__":
    sys.exit(main())

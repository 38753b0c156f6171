#!/usr/bin/env python
"""Benchmarks of the eigen-solvers (issue #3): ratios against peers measured in the same run.

Sections (all by default, or pick with flags):

--path       N = 200, 201 k∥ along Γ̄-X̄, window 138.5-145.4 kHz, with vectors: solve_path (scipy,
             auto, slepc) against numpy.linalg.eigh of the complex Hermitian matrix (full spectrum),
             timed on every ``--eigh-stride``-th k-point and scaled to the path; largest relative
             frequency difference on those k-points.
--thickness  time per k∥ of a gap window (k = 1.9..2.0 pi/a) from N = 1e3 to 1e5, each N in its own
             process for its peak memory (ru_maxrss).
--mpi        ``slabmodes path`` serial against ``mpiexec -n 2`` on the 201-point path (wall times of
             the whole command, interpreter start-up included), results compared.
--orderings  factorization of H - sigma I: LAPACK band LU against splu NATURAL / COLAMD.
--auto       dense against scipy for small slabs (the auto rule's crossover).
--crossover  inverse iteration (cyclic reduction) against ARPACK (banded LU) for the 4-mode gap
             window from N = 200 to 5000 (the ``inverse_min_dof`` rule).

The machine is shared: run when ``uptime`` shows a low load, and read ratios, not absolute times.
Usage: .venv/bin/python benchmarks/bench_solvers.py [--path] [--thickness] [--mpi] [--orderings] [--auto]
       [--crossover]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from _harness import best_of

WINDOW = (138.5, 145.4)


def bench_path(n_layers=200, n_points=201, eigh_stride=20, backends=("scipy", "auto", "slepc")):
    from slabmodes.assembly import Slab
    from slabmodes.lattice import surface_path
    from slabmodes.solvers import solve_path
    from slabmodes.units import KHZ

    slab = Slab(n_layers).finalized()
    path = surface_path("Γ̄-X̄", n_points=n_points)
    results = {"layers": n_layers, "k_points": n_points, "window_khz": WINDOW}
    bands = {}
    for backend in backends:
        try:
            t, b = best_of(lambda: solve_path(slab, path, WINDOW, backend=backend, comm=None), 1)
        except ImportError as exc:
            results[backend] = f"unavailable: {exc}"
            continue
        bands[backend] = b
        results[backend] = {"seconds": t, "per_k_ms": 1e3 * t / n_points, "modes": int(len(b.frequencies_hz)),
                            "max_residual": float(b.residuals.max())}
    # The physicist's first code: the complex Hermitian mass-scaled matrix, all modes and vectors.
    sample = np.arange(0, n_points, eigh_stride)
    sq = 1.0 / np.sqrt(slab.mass_diagonal)
    t_eigh = []
    max_rel = 0.0
    for i in sample:
        Kp = slab.stiffness(path.k_pi_over_a[i], gauge="physical").toarray()
        Hc = sq[:, None] * Kp * sq[None, :]
        t0 = time.perf_counter()
        lam, vec = np.linalg.eigh(Hc)
        t_eigh.append(time.perf_counter() - t0)
        f = np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)
        ref = f[(f > WINDOW[0] * KHZ) & (f <= WINDOW[1] * KHZ)]
        for b in bands.values():
            got = b.at(i)
            assert len(got) == len(ref), (i, len(got), len(ref))
            if len(ref):
                max_rel = max(max_rel, float(np.abs(got / ref - 1).max()))
    per_k = float(np.mean(t_eigh))
    results["numpy_eigh_complex"] = {"per_k_ms": 1e3 * per_k, "sampled_k": int(len(sample)),
                                     "path_seconds_scaled": per_k * n_points}
    results["max_relative_frequency_difference"] = max_rel
    for backend in bands:
        results[backend]["speedup_vs_numpy_eigh"] = per_k * n_points / results[backend]["seconds"]
    # Where the window really is a gap (only surface states in it, <= 16 modes) against where bulk
    # bands cross it: the two regimes cost very differently.
    if "scipy" in bands:
        counts = np.asarray(bands["scipy"].certified_counts)
        for name, sel in (("gap_only", counts <= 16), ("bulk_in_window", counts > 16)):
            if sel.any():
                t, _ = best_of(lambda: solve_path(slab, path.k_pi_over_a[sel], WINDOW, backend="scipy", comm=None), 1)
                results[f"scipy_{name}"] = {"k_points": int(sel.sum()), "seconds": t,
                                            "per_k_ms": 1e3 * t / sel.sum(),
                                            "modes_per_k": float(counts[sel].mean()),
                                            "speedup_vs_numpy_eigh": per_k * sel.sum() / t}
    return results


def bench_crossover(layers=(200, 500, 1000, 2000, 5000), n_points=5):
    """Inverse iteration (cyclic reduction) against ARPACK (banded LU) for the 4-mode gap window."""
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve_path

    k = np.column_stack([np.linspace(1.9, 2.0, n_points), np.zeros(n_points)])
    rows = []
    for n in layers:
        slab = Slab(n).finalized()
        row = {"layers": n, "dof": 6 * n}
        for method in ("arpack", "inverse"):
            t, b = best_of(lambda: solve_path(slab, k, WINDOW, backend="scipy", comm=None, method=method), 2)
            row[f"{method}_ms_per_k"] = 1e3 * t / n_points
            row[f"{method}_max_residual"] = float(b.residuals.max())
        row["arpack_over_inverse"] = row["arpack_ms_per_k"] / row["inverse_ms_per_k"]
        rows.append(row)
    return rows


def _thickness_child(n_layers: int) -> dict:
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve_path

    t0 = time.perf_counter()
    slab = Slab(n_layers).finalized()
    t_final = time.perf_counter() - t0
    k = np.column_stack([np.linspace(1.9, 2.0, 3), np.zeros(3)])
    t, b = best_of(lambda: solve_path(slab, k, WINDOW, backend="scipy", comm=None), 1)
    return {"layers": n_layers, "dof": 6 * n_layers, "finalize_seconds": t_final, "per_k_seconds": t / len(k),
            "counts": b.certified_counts.tolist(), "max_residual": float(b.residuals.max()),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def bench_thickness(layers=(1000, 3000, 10000, 30000, 100000)):
    rows = []
    for n in layers:
        out = subprocess.run([sys.executable, __file__, "--thickness-child", str(n)], capture_output=True,
                             text=True, check=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    base = rows[0]
    for r in rows:
        # Linear growth means this stays ~1 as N grows.
        r["time_per_layer_relative_to_first"] = (r["per_k_seconds"] / r["layers"]) / (base["per_k_seconds"] / base["layers"])
    return rows


def bench_mpi(n_layers=200, n_points=201, backend="scipy", repeat=3, bind="none"):
    """Serial ``slabmodes path`` against ``mpiexec -n 2`` (``--bind-to bind``).

    Open MPI binds each rank to a core by default; on a shared machine a rank bound to
    the core another process is using cannot move (measured: 2 of 3 runs no faster than
    serial), so the default here lets the kernel place the ranks.
    """
    mpiexec = shutil.which("mpiexec")
    if mpiexec is None:
        return "unavailable: no mpiexec"
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    tmp = tempfile.mkdtemp()
    cmd = [sys.executable, "-m", "slabmodes.cli", "path", "--layers", str(n_layers), "--points", str(n_points),
           "--window", str(WINDOW[0]), str(WINDOW[1]), "--backend", backend, "--quiet"]
    serial, mpi = [], []
    for _ in range(repeat):  # interleaved, best of each: the machine's load changes by the second
        serial.append(best_of(lambda: subprocess.run(cmd + ["-o", f"{tmp}/serial.npz"], env=env, check=True), 1)[0])
        mpi.append(best_of(lambda: subprocess.run([mpiexec, "-n", "2", "--oversubscribe", "--bind-to", bind, *cmd,
                                                  "-o", f"{tmp}/mpi.npz"], env=env, check=True), 1)[0])
    t_serial, t_mpi = min(serial), min(mpi)
    a, b = np.load(f"{tmp}/serial.npz"), np.load(f"{tmp}/mpi.npz")
    same = bool(np.array_equal(a["certified_counts"], b["certified_counts"])
                and np.allclose(a["frequencies_hz"], b["frequencies_hz"], rtol=1e-12, atol=0))
    return {"layers": n_layers, "k_points": n_points, "bind_to": bind, "serial_runs": serial, "mpi2_runs": mpi,
            "serial_seconds": t_serial, "mpi2_seconds": t_mpi,
            "speedup": t_serial / t_mpi, "results_equal": same}


def bench_orderings(layers=(1000, 10000)):
    from slabmodes.assembly import Slab
    from slabmodes.solvers._factorizations import BandedShiftInvert, SplitShiftInvert
    from slabmodes.units import hz_to_omega2

    sigma = float(np.mean(hz_to_omega2(np.array(WINDOW) * 1e3)))
    rows = []
    for n in layers:
        H = Slab(n).finalized().mass_scaled([1.9, 0.0])
        row = {"layers": n}
        for name, fac in (("band", BandedShiftInvert(H)), ("splu_natural", SplitShiftInvert(H, "NATURAL")),
                          ("splu_colamd", SplitShiftInvert(H, "COLAMD"))):
            row[f"{name}_ms"] = 1e3 * best_of(lambda: fac.factor(H, sigma), 3)[0]
            x = np.ones(H.shape[0])
            row[f"{name}_solve_ms"] = 1e3 * best_of(lambda: fac.solve(x), 3)[0]
        rows.append(row)
    return rows


def bench_auto(layers=(10, 20, 40, 60, 100, 160), windows=(WINDOW, (120.0, 160.0))):
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve

    rows = []
    for n in layers:
        slab = Slab(n).finalized()
        for window in windows:
            row = {"layers": n, "dof": 6 * n, "window_khz": window}
            for backend in ("dense", "scipy"):
                t, m = best_of(lambda: solve(slab, [1.9, 0.0], window, backend=backend), 3)
                row[f"{backend}_ms"] = 1e3 * t
                row["modes"] = len(m)
            rows.append(row)
    return rows


SECTIONS = ("path", "thickness", "mpi", "orderings", "auto", "crossover")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in SECTIONS:
        parser.add_argument(f"--{name}", action="store_true")
    parser.add_argument("--eigh-stride", type=int, default=20)
    parser.add_argument("--thickness-child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.thickness_child:
        print(json.dumps(_thickness_child(args.thickness_child)))
        return 0
    chosen = [n for n in SECTIONS if getattr(args, n)] or list(SECTIONS)
    report = {"uptime": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}
    for name in chosen:
        t0 = time.perf_counter()
        report[name] = {"path": lambda: bench_path(eigh_stride=args.eigh_stride), "thickness": bench_thickness,
                        "mpi": bench_mpi, "orderings": bench_orderings, "auto": bench_auto,
                        "crossover": bench_crossover}[name]()
        sys.stderr.write(f"bench {name}: {time.perf_counter() - t0:.1f} s\n")
        print(json.dumps({name: report[name]}, indent=1, default=str), flush=True)
    report["uptime_after"] = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(json.dumps({"uptime": report["uptime"], "uptime_after": report["uptime_after"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

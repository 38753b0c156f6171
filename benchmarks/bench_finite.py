"""Benchmark the distributed finite-sample solver; append/replace ``## Finite samples`` in BENCHMARKS.md.

Problem: boxes of n x n x NZ planes (top free, bottom fixed, free sides: the drumhead geometry),
paper parameters, a narrow window centred at 141.0 kHz whose width is chosen for about
``--modes`` modes (the measured density of box modes there is ~0.0123 per kHz per DOF).  Every case
runs in its own ``mpiexec -n P`` process (P = 1 and 2 in the same command: the strong-scaling
ratio is measured back to back on the same machine state) and reports the solver's own timings,
its certified count and the peak RSS of every rank.  With ``--factor-stats`` (default on), the
P = 1 run also factors ``H - sigma I`` once more and reports MUMPS's operation count (RINFOG(1))
and factor entries (INFOG(29)), the quantities the projection to 1e8 DOF extrapolates.

Usage::

    python benchmarks/bench_finite.py                       # sizes 16 24 32, P = 1 2, writes BENCHMARKS.md
    python benchmarks/bench_finite.py --sizes 16 24 --no-write
    python benchmarks/bench_finite.py --worker ...          # (internal: one case under mpiexec)
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SECTION = "## Finite samples"
#: Modes per kHz per DOF near 141 kHz in boxes with a free top and a fixed bottom (measured: 212 modes in
#: 140.9-141.3 kHz for 43 200 DOF); sets the window width for a wanted number of modes.
MODE_DENSITY_PER_KHZ_DOF = 0.0123
CENTRE_KHZ = 141.0


def estimate_worker(args) -> int:
    """Assemble and start one MUMPS factorization with verbose output; the parent stops it after the analysis."""
    import numpy as np

    from slabmodes.assembly.box import Box
    from slabmodes.finite._eigs import _factor_ksp
    from slabmodes.finite._petsc import distributed_matrix, petsc_modules

    PETSc, _ = petsc_modules()
    box = Box((args.n, args.n_y or args.n, args.nz), faces={"top": "free", "bottom": "fixed"}).finalized()
    print(f"ESTIMATE_DOF {box.n_dof}", flush=True)
    local = distributed_matrix(box, PETSc.COMM_WORLD)
    local.A.shift(-(2 * np.pi * CENTRE_KHZ * 1e3) ** 2)
    PETSc.Options().setValue("-bench_finite_estimate_mat_mumps_icntl_4", 2)
    ksp = _factor_ksp(PETSc, PETSc.COMM_WORLD, "bench_finite_estimate_")
    ksp.setOperators(local.A)
    ksp.setUp()  # the parent reads the analysis report and stops the process before this returns
    return 0


#: What the MUMPS analysis report says, by line pattern.
_ESTIMATES = {"factor_entries": r"entries in factors \(estim\.\)\s*=\s*(\d+)",
              "factor_flops": r"RINFOG\(1\) Operations during elimination \(estim\)\s*=\s*([0-9.D+E-]+)",
              "in_core_mb": r"IC factorization\s*\(INFOG\(17\)\):\s*(\d+)",
              "out_of_core_mb": r"OOC factorization\s*\(INFOG\(27\)\):\s*(\d+)"}


def run_estimate(n, n_y, nz) -> dict:
    """MUMPS's own estimates of one factorization (analysis only: seconds even where factoring takes hours)."""
    import re

    cmd = [sys.executable, __file__, "--worker", "--estimate", "--n", str(n), "--n-y", str(n_y), "--nz", str(nz)]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = {"n": n, "n_y": n_y, "nz": nz}
    try:
        for line in proc.stdout:
            if line.startswith("ESTIMATE_DOF"):
                out["n_dof"] = int(line.split()[1])
            for key, pattern in _ESTIMATES.items():
                m = re.search(pattern, line)
                if m:
                    out[key] = float(m.group(1).replace("D", "E"))
            if "Elapsed time in analysis driver" in line:
                break
    finally:
        proc.kill()  # our own child, by its handle: the factorization itself is not wanted
        proc.wait()
    out["analysis_seconds"] = time.perf_counter() - t0
    missing = [k for k in ("n_dof", *_ESTIMATES) if k not in out]
    if missing:
        raise RuntimeError(f"estimate {n}x{n_y}x{nz}: MUMPS report lacks {missing}")
    return out


def worker(args) -> int:
    import numpy as np

    from slabmodes.assembly.box import Box
    from slabmodes.finite import solve_box
    from slabmodes.finite._eigs import _factor_ksp
    from slabmodes.finite._petsc import distributed_matrix, petsc_modules

    PETSc, _ = petsc_modules()
    comm = PETSc.COMM_WORLD
    box = Box((args.n, args.n, args.nz), faces={"top": "free", "bottom": "fixed"})
    n_dof = box.finalized().n_dof
    half = 0.5 * args.modes / (MODE_DENSITY_PER_KHZ_DOF * n_dof)
    window = (CENTRE_KHZ - half, CENTRE_KHZ + half)
    t0 = time.perf_counter()
    modes = solve_box(box, window, backend="slepc", comm=comm, vectors=False)
    wall = time.perf_counter() - t0
    out = {"n": args.n, "nz": args.nz, "n_dof": n_dof, "ranks": comm.getSize(), "window_khz": window,
           "count": modes.certified_count, "seconds": wall, "assembly_seconds": modes.info["assembly_seconds"],
           "eigensolve_seconds": modes.info["eigensolve_seconds"], "method": modes.info["method"],
           "max_residual": float(modes.residuals.max()) if len(modes) else 0.0,
           "peak_rss_mb_per_rank": modes.info["peak_rss_mb_per_rank"],
           "slicing_factorizations": len(modes.info["attempts"][0].get("shifts", [])) if modes.info.get("attempts")
           else None}
    if args.factor_stats:
        local = distributed_matrix(box.finalized(), comm)
        shifted = local.A.duplicate(copy=True)
        shifted.shift(-(2 * np.pi * CENTRE_KHZ * 1e3) ** 2)
        ksp = _factor_ksp(PETSc, comm, "bench_finite_stats_")  # the solver's own MUMPS controls (PORD)
        pc = ksp.getPC()
        ksp.setOperators(shifted)
        t1 = time.perf_counter()
        ksp.setUp()
        factor = pc.getFactorMatrix()
        out.update(factor_seconds=time.perf_counter() - t1, factor_flops=float(factor.getMumpsRinfog(1)),
                   factor_entries=int(factor.getMumpsInfog(29)),
                   factor_peak_mb_total=int(factor.getMumpsInfog(22)))
        ksp.destroy()
        shifted.destroy()
        local.destroy()
    if comm.getRank() == 0:
        print("RESULT " + json.dumps(out))
    return 0


def run_case(n, nz, ranks, modes, factor_stats, bind) -> dict:
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               # A waiting rank yields its core instead of busy-polling: on a loaded (oversubscribed)
               # machine the polling rank steals the CPU the computing one needs (2 ranks, 16x16x12:
               # one factorization 4.5 s polling against 1.6 s yielding, measured back to back).
               OMPI_MCA_mpi_yield_when_idle="1")
    cmd = [shutil.which("mpiexec") or "mpiexec", "-n", str(ranks), "--oversubscribe", "--bind-to", bind,
           sys.executable, __file__, "--worker", "--n", str(n), "--nz", str(nz), "--modes", str(modes)]
    if factor_stats:
        cmd.append("--factor-stats")
    t0 = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"case n={n} P={ranks} failed:\n{done.stderr[-2000:]}")
    line = [s for s in done.stdout.splitlines() if s.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT "):])
    out["process_seconds"] = time.perf_counter() - t0
    return out


def _fit(x, y):
    import numpy as np

    if len(x) < 2:
        return float("nan")
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def section(results, args, started, total) -> str:
    import numpy as np

    load = os.getloadavg()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    lines = [SECTION, "",
             f"Generated by `benchmarks/bench_finite.py{' ' + ' '.join(args.argv) if args.argv else ''}` on "
             f"{started:%Y-%m-%d %H:%M} (UTC), total {total:.0f} s, commit {commit}; "
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average (1 min) "
             f"{args.load_start:.2f} at start, {load[0]:.2f} at end (a shared machine: compare ratios "
             "measured in the same run). MUMPS here is linked against the reference (netlib) BLAS of "
             "Debian's `libblas3`: the flop rates below are those of that BLAS.",
             "",
             f"Problem: box of n x n x {args.nz} planes (top free, bottom fixed, free sides), paper parameters; "
             f"window centred at {CENTRE_KHZ} kHz, about {args.modes} modes (width from the measured mode "
             "density); backend `slepc` (each rank assembles its own rows; SLEPc spectrum slicing with MUMPS "
             "LDL^T, count certified by the inertias of the slicing's factors). `time` is the whole "
             "`solve_box` (assembly + factorizations + Lanczos + residuals + shares); `factor` is one more "
             "MUMPS factorization of H - sigma I on its own (P = 1 rank) with its operation count and factor "
             "size.", "",
             "| n x n x nz | DOF | ranks | modes | time (s) | assembly (s) | speed-up 1->2 | peak RSS per rank (MB) "
             "| factor (s) | factor Gflop | factor entries (M) | max residual |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |"]
    by_key = {(r["n"], r["ranks"]): r for r in results}
    for r in results:
        one = by_key.get((r["n"], 1))
        speed = f"{one['seconds'] / r['seconds']:.2f}" if one and r["ranks"] > 1 else ""
        rss = " / ".join(f"{x:.0f}" for x in r["peak_rss_mb_per_rank"])
        fs = (f"{r['factor_seconds']:.2f} | {r['factor_flops'] / 1e9:.1f} | {r['factor_entries'] / 1e6:.1f}"
              if "factor_seconds" in r else " | | ")
        lines.append(f"| {r['n']} x {r['n']} x {r['nz']} | {r['n_dof']} | {r['ranks']} | {r['count']} | "
                     f"{r['seconds']:.2f} | {r['assembly_seconds']:.2f} | {speed} | {rss} | {fs} | "
                     f"{r['max_residual']:.1e} |")
    lines.append("")
    ones = [r for r in results if r["ranks"] == 1]
    if len(ones) >= 2:
        dof = np.array([r["n_dof"] for r in ones], float)
        fits = {"time": _fit(dof, [r["seconds"] for r in ones]),
                "peak RSS": _fit(dof, [max(r["peak_rss_mb_per_rank"]) for r in ones])}
        if all("factor_flops" in r for r in ones):
            fits["factor flops"] = _fit(dof, [r["factor_flops"] for r in ones])
            fits["factor entries"] = _fit(dof, [r["factor_entries"] for r in ones])
            rate = [r["factor_flops"] / r["factor_seconds"] / 1e9 for r in ones]
            lines.append(f"Factorization rate (P = 1): {min(rate):.2f}-{max(rate):.2f} Gflop/s.")
        lines.append("Measured growth with DOF at fixed thickness (log-log slope, P = 1): "
                     + ", ".join(f"{k} ~ DOF^{v:.2f}" for k, v in fits.items()) + ".")
        lines.append("")
    if args.estimates:
        lines += ["Larger boxes, MUMPS analysis only (its own estimates of one factorization of H - sigma I, "
                  "PORD ordering, 1 rank; seconds to obtain, where the factorization itself would take the time "
                  "in the last column at the fastest rate measured above):", "",
                  "| box (planes) | DOF | factor entries (M) | factor Tflop | in-core memory (GB) | out-of-core (GB) "
                  f"| fits this machine in core | factorization time at {rate / 1e9:.2f} Gflop/s |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | --- | ---: |"]
        ram_gb = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
        rates = [r["factor_flops"] / r["factor_seconds"] for r in results if "factor_seconds" in r]
        rate = max(rates) if rates else 1.0e9  # the fastest factorization of this run (1 Gflop/s if none ran)
        for e in args.estimates:
            fits = "yes" if e["in_core_mb"] / 1024 < 0.9 * ram_gb else "no"
            lines.append(f"| {e['n']} x {e['n_y']} x {e['nz']} | {e['n_dof']} | {e['factor_entries'] / 1e6:.0f} | "
                         f"{e['factor_flops'] / 1e12:.2f} | {e['in_core_mb'] / 1024:.1f} | "
                         f"{e['out_of_core_mb'] / 1024:.1f} | {fits} ({ram_gb:.1f} GB RAM) | "
                         f"{e['factor_flops'] / rate / 60:.0f} min |")
        lines.append("")
    lines.append("The plan past this machine (cluster recipe, projection to 1e8 DOF, direct against "
                 "iterative) is `docs/finite.md`.")
    return "\n".join(lines) + "\n"


def write_section(text: str) -> None:
    """Replace this script's section of BENCHMARKS.md in place (up to the next ``## `` heading), or append it."""
    path = ROOT / "BENCHMARKS.md"
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    at = old.find(SECTION + "\n")
    if at >= 0 and (at == 0 or old[at - 1] == "\n"):
        nxt = old.find("\n## ", at + len(SECTION))
        rest = old[nxt + 1:] if nxt >= 0 else ""
        path.write_text(old[:at] + text + ("\n" + rest if rest else ""), encoding="utf-8")
        return
    old = old.rstrip("\n")
    path.write_text((old + "\n\n" if old else "") + text, encoding="utf-8")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--n", type=int, help=argparse.SUPPRESS)
    p.add_argument("--sizes", type=int, nargs="*", default=[16, 24, 32], help="lateral sizes n (planes)")
    p.add_argument("--nz", type=int, default=12, help="planes along z (default 12)")
    p.add_argument("--ranks", type=int, nargs="+", default=[1, 2], help="rank counts (default 1 2)")
    p.add_argument("--modes", type=int, default=20, help="modes per window (default 20)")
    p.add_argument("--factor-stats", dest="factor_stats", action="store_true", default=None)
    p.add_argument("--no-factor-stats", dest="factor_stats", action="store_false")
    p.add_argument("--bind-to", default="none", help="mpiexec --bind-to (default none: a shared machine)")
    p.add_argument("--no-write", action="store_true", help="print the section instead of writing BENCHMARKS.md")
    p.add_argument("--estimate", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--n-y", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--estimate-boxes", nargs="*", default=["64x64x12", "128x128x12", "64x64x64"], metavar="NXxNYxNZ",
                   help="boxes whose MUMPS analysis estimates are reported (default 64x64x12 128x128x12 64x64x64)")
    raw = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(raw)
    if args.worker:
        if args.estimate:
            return estimate_worker(args)
        args.factor_stats = bool(args.factor_stats)
        return worker(args)
    args.argv = raw
    args.load_start = os.getloadavg()[0]
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    results = []
    for n in args.sizes:
        for ranks in args.ranks:
            stats = (args.factor_stats is not False) and ranks == 1
            r = run_case(n, args.nz, ranks, args.modes, stats, args.bind_to)
            results.append(r)
            print(f"n={n} DOF={r['n_dof']} P={ranks}: {r['count']} modes, {r['seconds']:.2f} s, "
                  f"RSS {r['peak_rss_mb_per_rank']} MB" + (f", factor {r['factor_seconds']:.2f} s "
                                                          f"{r['factor_flops'] / 1e9:.1f} Gflop" if stats else ""),
                  flush=True)
    args.estimates = []
    for spec in args.estimate_boxes:
        n, n_y, nz = (int(x) for x in spec.lower().split("x"))
        e = run_estimate(n, n_y, nz)
        args.estimates.append(e)
        print(f"estimate {spec}: {e['n_dof']} DOF, {e['factor_flops'] / 1e12:.2f} Tflop, "
              f"{e['in_core_mb'] / 1024:.1f} GB in core", flush=True)
    text = section(results, args, started, time.perf_counter() - t0)
    if args.no_write:
        print(text)
    else:
        write_section(text)
        print(f"wrote {SECTION!r} in BENCHMARKS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())

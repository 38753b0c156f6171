"""Benchmark the time-domain solver (slabmodes.transient); replace ``## Transient`` in BENCHMARKS.md.

Three measurements, each in its own process (clean peak RSS):

1. steps/s of the leapfrog loop against one scipy CSR product of the same matrix ``A' = 2 I - dt^2 H``
   in the same process, interleaved in blocks (best block of each: the machine is shared), for a few
   samples; the bound is ``A' @ x`` (scipy's product, output allocated) and also the in-place kernel
   ``csr_matvec`` the loop itself calls;
2. a sample of about 1e6 DOF (box 120 x 120 x 24 planes, top free, bottom fixed), 1e4 steps through
   ``simulate`` (assembly, Lanczos, loop, FFT), with the products timed before and after;
3. the same sample under ``mpiexec -n 2`` (PETSc MPIAIJ, each rank its rows) against a serial run
   of the same steps: speed-up and the largest difference of the record.

Usage::

    python benchmarks/bench_transient.py                 # everything, writes BENCHMARKS.md (~15 min)
    python benchmarks/bench_transient.py --no-big --no-mpi --no-write
    python benchmarks/bench_transient.py --worker KIND ...   (internal)
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SECTION = "## Transient (time domain, issue 28)"
#: Ratio-table samples: (label, size, k_y or None).
CASES = {"box-24": ((24, 24, 12), None), "ribbon-400x40": ((400, 2, 40), 0.0), "box-48": ((48, 48, 16), None),
         "box-96": ((96, 96, 18), None)}
BIG = (120, 120, 24)
#: Energy measured every 50 steps in the blocks, as in a 1e4-step run (ENERGY_SAMPLES = 200 per run).
ENERGY_EVERY = 50
FACES = {"top": "free", "bottom": "fixed"}


def _uptime() -> str:
    try:
        return Path("/proc/loadavg").read_text().split(" ", 3)[:3].__str__()
    except OSError:
        return "n/a"


def _load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "n/a"


def _sample(size, k_y):
    from slabmodes.assembly.box import Box
    from slabmodes.transient import box_sample

    return box_sample(Box(tuple(size), faces=FACES, k_y_pi_over_a=k_y))


def ratio_worker(args) -> dict:
    """Interleaved blocks of products and of loop steps on one sample."""
    import numpy as np
    from scipy.sparse import _sparsetools

    from slabmodes.transient import LineSource, TimeProfile
    from slabmodes.transient._integrator import integrate
    from slabmodes.transient._operator import SerialOperator, step_matrix
    from slabmodes.transient._stability import stability_limit

    size, k_y = CASES[args.case]
    t0 = time.perf_counter()
    sample = _sample(size, k_y)
    h = sample.matrix()
    assembly = time.perf_counter() - t0
    t0 = time.perf_counter()
    limit = stability_limit(h)
    lanczos = time.perf_counter() - t0
    a = step_matrix(h, limit.dt_s)
    nnz = a.nnz
    del h
    op = SerialOperator(a)
    source = LineSource(TimeProfile("burst", 141e3, cycles=5), aperture_columns=min(40, sample.n_columns // 2))
    dofs, force = source.spatial_profile(sample)
    line = np.arange(0, sample.n_dof, max(1, sample.n_dof // 600))  # a few hundred recorded DOFs
    x = np.random.default_rng(1).standard_normal(sample.n_dof)
    out = np.zeros(sample.n_dof)
    block = max(20, int(4e8 / (12 * nnz)))  # about 0.1-0.5 s per block
    best = {"product": math.inf, "inplace": math.inf, "step": math.inf}
    for _ in range(args.repeats):
        t = time.perf_counter()
        for _ in range(block):
            y = a @ x
        best["product"] = min(best["product"], (time.perf_counter() - t) / block)
        t = time.perf_counter()
        for _ in range(block):
            _sparsetools.csr_matvec(a.shape[0], a.shape[1], a.indptr, a.indices, a.data, x, out)
        best["inplace"] = min(best["inplace"], (time.perf_counter() - t) / block)
        run = integrate(op, block, limit.dt_s, source_dofs=dofs, source_force=force, profile=source.profile,
                        damping=None, record_dofs=line, record_every=1, energy_every=ENERGY_EVERY)
        best["step"] = min(best["step"], run.seconds / block)
    del y
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
    return {"case": args.case, "size": list(size), "k_y": k_y, "dof": sample.n_dof, "nnz": nnz,
            "assembly_s": assembly, "lanczos_s": lanczos, "dt_s": limit.dt_s, "block": block,
            "product_s": best["product"], "inplace_s": best["inplace"], "step_s": best["step"],
            "steps_per_s": 1 / best["step"], "ratio_product": best["product"] / best["step"],
            "ratio_inplace": best["inplace"] / best["step"], "csr_bytes_per_dof": (12 * nnz + 8 * sample.n_dof) / sample.n_dof,
            "peak_rss_bytes_per_dof": rss / sample.n_dof, "load": _load()}


def big_worker(args) -> dict:
    """One simulate() of ``args.steps`` steps (serial, or distributed under mpiexec)."""
    import numpy as np

    from slabmodes.transient import LineSource, TimeProfile, simulate
    from slabmodes.transient._run import _rounded_down
    from slabmodes.transient._stability import stability_limit

    comm = None
    if args.mpi:
        from slabmodes.finite._petsc import petsc_modules

        comm = petsc_modules()[0].COMM_WORLD
    t_start = time.perf_counter()
    sample = _sample(BIG, None)
    rank = 0 if comm is None else comm.getRank()
    product = None
    if comm is None:  # the bound in the same run: the product of the step matrix, before and after
        from slabmodes.transient._operator import step_matrix

        h = sample.matrix()
        dt = _rounded_down(stability_limit(h).dt_s)
        a = step_matrix(h, dt)
        del h
        x = np.random.default_rng(1).standard_normal(sample.n_dof)
        product = [_best_product(a, x)]
        del a
    else:
        dt = args.dt
    dt = args.dt or dt
    source = LineSource(TimeProfile("burst", 141e3, cycles=5))
    load_before = _load()
    result = simulate(sample, source, (args.steps - 0.5) * dt, dt_s=dt, comm=comm)
    load_after = _load()
    if comm is None:
        from slabmodes.transient._operator import step_matrix

        a = step_matrix(sample.matrix(), dt)
        product.append(_best_product(a, x))
        del a
    if rank != 0:
        return {}
    if args.save:
        np.save(args.save, result.recorded_field)
    t = result.timing
    return {"dof": sample.n_dof, "nnz": t["nnz"], "ranks": t["ranks"], "steps": result.steps, "dt_s": result.dt_s,
            "loop_s": t["seconds"], "loop_cpu_s": t.get("cpu_seconds"), "steps_per_s": t["steps_per_s"], "assembly_s": t["assembly_seconds"],
            "lanczos_s": t["stability_seconds"], "simulate_s": t["total_seconds"],
            "wall_s": time.perf_counter() - t_start, "energy_drift": result.energy_drift,
            "peak_rss_bytes": t["peak_rss_bytes"], "bytes_per_dof": t["bytes_per_dof"],
            "product_s": product, "load_before": load_before, "load_after": load_after}


def _best_product(a, x, repeats: int = 5, block: int = 10) -> float:
    """Seconds of one CSR product, the best block of ``block`` products out of ``repeats``."""
    from _harness import best_of

    def products():
        for _ in range(block):
            a @ x

    return best_of(products, repeats)[0] / block


def _run(cmd, env=None, timeout=3600) -> dict:
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout, cwd=ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stderr[-3000:]}")
    lines = [s for s in done.stdout.splitlines() if s.startswith("{")]
    return json.loads(lines[-1])


def section(ratios, big, mpi, serial_small) -> str:
    lines = [SECTION, "",
             f"`python benchmarks/bench_transient.py` at {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC on "
             f"{platform.machine()} ({os.cpu_count()} cores, shared with other jobs: load averages are given per "
             "measurement). Leapfrog `y+ = A' y - y- + dt^2 g`, `A' = 2 I - dt^2 H` (mass-scaled real gauge), one "
             "in-place CSR product per step. Boxes have a free top, a fixed bottom, free sides; dt = 0.9 of the "
             "Lanczos stability limit (about 1.47 us, f_max about 194 kHz).", ""]
    if ratios:
        lines += ["### Steps per second against one CSR product of the same matrix (same process)", "",
                  "Best of interleaved blocks. `A' @ x`: scipy's product (allocates its output), the bound of the "
                  "issue; in place: the `csr_matvec` kernel the loop calls. A step: the product into the negated "
                  "previous state, the source on its DOFs, one recorded line, the energy every 50 steps (as in a "
                  "1e4-step run).", "",
                  "| sample | DOF | nnz/row | product `A' @ x` | in place | step | steps/s | ratio to `A' @ x` | "
                  "ratio to in place | CSR B/DOF | peak RSS B/DOF | load |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
        for r in ratios:
            lines.append(f"| {r['case']} {'x'.join(map(str, r['size']))} | {r['dof']:,} | {r['nnz'] / r['dof']:.1f} | "
                         f"{r['product_s'] * 1e3:.3f} ms | {r['inplace_s'] * 1e3:.3f} ms | {r['step_s'] * 1e3:.3f} ms | "
                         f"{r['steps_per_s']:.0f} | {r['ratio_product']:.2f} | {r['ratio_inplace']:.2f} | "
                         f"{r['csr_bytes_per_dof']:.0f} | {r['peak_rss_bytes_per_dof']:.0f} | {r['load']} |")
        lines.append("")
    if big:
        p = big["product_s"]
        bound = min(p)
        lines += [f"### 1e6 DOF, 1e4 steps (box {' x '.join(map(str, BIG))} planes)", "",
                  f"- {big['dof']:,} DOF, {big['nnz']:,} nonzeros; {big['steps']} steps of {big['dt_s'] * 1e6:.4g} us "
                  f"({big['steps'] * big['dt_s'] * 1e3:.3g} ms simulated)",
                  f"- wall {big['wall_s']:.0f} s for the whole process ({big['simulate_s']:.0f} s in `simulate`: "
                  f"assembly {big['assembly_s']:.1f} s, Lanczos {big['lanczos_s']:.1f} s, loop {big['loop_s']:.0f} s"
                  + (f", of which {big['loop_cpu_s']:.0f} s CPU time of the process" if big.get("loop_cpu_s") else "")
                  + ")",
                  f"- {big['steps_per_s']:.1f} steps/s; one `A' @ x` {p[0] * 1e3:.1f} ms before and {p[1] * 1e3:.1f} ms "
                  f"after the run: ratio {big['steps_per_s'] * bound:.2f} to the faster",
                  f"- energy drift {big['energy_drift']:.1e}; peak RSS {big['peak_rss_bytes'] / 1e9:.2f} GB = "
                  f"{big['bytes_per_dof']:.0f} B per DOF",
                  f"- load average before / after the run: {big['load_before']} / {big['load_after']}", ""]
    if mpi:
        s, m = serial_small, mpi
        lines += [f"### 2 MPI ranks (PETSc MPIAIJ, `mpiexec -n 2`), same sample, {m['steps']} steps", "",
                  f"- serial {s['steps_per_s']:.1f} steps/s, 2 ranks {m['steps_per_s']:.1f} steps/s: speed-up "
                  f"{m['steps_per_s'] / s['steps_per_s']:.2f} (loads {s['load_before']} / {m['load_before']})",
                  f"- largest difference of the recorded line, relative to its largest value: {m['difference']:.1e}",
                  f"- peak RSS summed over ranks {m['peak_rss_bytes'] / 1e9:.2f} GB = {m['bytes_per_dof']:.0f} B per DOF", ""]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worker", choices=("ratio", "big"), help=argparse.SUPPRESS)
    p.add_argument("--case", help=argparse.SUPPRESS)
    p.add_argument("--mpi", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--dt", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--save", help=argparse.SUPPRESS)
    p.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES), help="ratio-table samples")
    p.add_argument("--repeats", type=int, default=7, help="interleaved blocks per sample (default 7)")
    p.add_argument("--steps", type=int, default=10_000, help="steps of the 1e6-DOF run (default 10000)")
    p.add_argument("--mpi-steps", type=int, default=1000, help="steps of the serial/MPI comparison (default 1000)")
    p.add_argument("--no-big", action="store_true")
    p.add_argument("--no-mpi", action="store_true")
    p.add_argument("--no-write", action="store_true", help="print the section instead of writing BENCHMARKS.md")
    args = p.parse_args(argv)
    if args.worker == "ratio":
        print(json.dumps(ratio_worker(args)))
        return 0
    if args.worker == "big":
        out = big_worker(args)
        if out:
            print(json.dumps(out))
        return 0
    me = [sys.executable, str(Path(__file__).resolve())]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    ratios = []
    for case in args.cases:
        ratios.append(_run(me + ["--worker", "ratio", "--case", case, "--repeats", str(args.repeats)], env))
        print(json.dumps(ratios[-1]), flush=True)
    big = None
    if not args.no_big:
        big = _run(me + ["--worker", "big", "--steps", str(args.steps)], env)
        print(json.dumps(big), flush=True)
    mpi = serial_small = None
    if not args.no_mpi and shutil.which("mpiexec"):
        import numpy as np

        with tempfile.TemporaryDirectory() as tmp:
            serial_small = _run(me + ["--worker", "big", "--steps", str(args.mpi_steps), "--save", f"{tmp}/serial.npy"],
                                env)
            mpi_env = dict(env, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
            mpi = _run(["mpiexec", "-n", "2", "--oversubscribe", *me, "--worker", "big", "--mpi", "--steps",
                        str(args.mpi_steps), "--dt", repr(serial_small["dt_s"]), "--save", f"{tmp}/mpi.npy"], mpi_env)
            a, b = np.load(f"{tmp}/serial.npy"), np.load(f"{tmp}/mpi.npy")
            mpi["difference"] = float(np.abs(a - b).max() / np.abs(a).max())
        print(json.dumps(mpi), flush=True)
    text = section(ratios, big, mpi, serial_small)
    from _harness import publish  # (not at the top: the MPI workers never need it)

    publish(SECTION, text, write=not args.no_write)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark the finite-sample solver end to end; write ``## Finite samples`` in BENCHMARKS.md.

Problem: boxes of n x n x 12 planes (top free, bottom fixed, free sides: the drumhead geometry,
mirror-symmetric: 4 sectors), paper parameters, a window centred at 141.0 kHz holding about
``--modes`` modes (width from the measured mode density), or 140.95-141.05 kHz for the 24 x 24 x 12
box (the issue's 22-mode window).  Every case runs in its own process (``mpiexec -n P``), and its
result (times, certified count, residuals, factorizations, right-hand sides, peak RSS per rank,
the load average when it ran) is stored in ``benchmarks/bench_finite.json``; the section is made
from every stored result, so the biggest case can be run once on its own and kept.

Cases (``--cases``):

``unit-N``      one factorization of the whole N x N x 12 box at the window centre: MUMPS through
                its C interface with METIS, and through PETSc with PORD (the time unit of the targets),
                and one 8-column block solve;
``solve-N``     ``solve_box`` as a user runs it (sectors, METIS);  ``whole-N``: ``sectors=False``;
``pord-N``      sectors, PORD through PETSc (what the ranks run);  ``mpi2-N``: 2 ranks;
``scipy-N``     scipy ``eigsh(k = count + 4, sigma = centre)`` with its SuperLU factorization (the peer);
``orders-N``    MUMPS analysis with every ordering (PORD, METIS, AMD, QAMD, AMF; PETSc's own orderings
                do not reach MUMPS through PETSc 3.18), whole box;  N may be ``NxNYxNZ``.

Usage::

    python benchmarks/bench_finite.py --cases unit-24 solve-24 whole-24 scipy-24   # run, store, write
    python benchmarks/bench_finite.py --cases solve-128 &                           # the big one, once
    python benchmarks/bench_finite.py --write-only                                  # section from the store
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
STORE = Path(__file__).with_name("bench_finite.json")
SECTION = "## Finite samples"
#: Modes per kHz per DOF near 141 kHz in boxes with a free top and a fixed bottom (212 modes in
#: 140.9-141.3 kHz for 43 200 DOF); sets the window width for a wanted number of modes.
MODE_DENSITY_PER_KHZ_DOF = 0.0123
CENTRE_KHZ = 141.0
#: The issue's window of the 24 x 24 x 12 box (22 modes).
WINDOW_24 = (140.95, 141.05)
FACES = {"top": "free", "bottom": "fixed"}


def _size(spec: str) -> tuple[int, int, int]:
    parts = [int(x) for x in spec.lower().split("x")]
    return (parts[0], parts[0], 12) if len(parts) == 1 else tuple(parts)


def _window(size, modes: int):
    if size == (24, 24, 12):
        return WINDOW_24
    n_dof = 6 * (size[0] * size[1] * size[2] // 2)
    half = 0.5 * modes / (MODE_DENSITY_PER_KHZ_DOF * n_dof)
    return (CENTRE_KHZ - half, CENTRE_KHZ + half)


def _load() -> float:
    return os.getloadavg()[0]


# ---------------------------------------------------------------------------------------------- workers
def worker_solve(size, modes, options) -> dict:
    import numpy as np

    from slabmodes.assembly.box import Box
    from slabmodes.finite import solve_box
    from slabmodes.finite._petsc import petsc_modules

    PETSc, _ = petsc_modules()
    comm = PETSc.COMM_WORLD
    # The solver's modules loaded, as in any process that has solved before (not timed: interpreter
    # and library start-up, ~1.7 s here, are not the window's cost).
    import pymetis  # noqa: F401
    import scipy.linalg  # noqa: F401
    import scipy.sparse.linalg  # noqa: F401

    from slabmodes.finite import _eigs, _lanczos, _mumps_direct, _ordering, _sectors  # noqa: F401

    _mumps_direct._library()
    box = Box(size, faces=FACES)
    window = _window(size, modes)
    load = _load()
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    found = solve_box(box, window, backend="slepc", comm=comm, vectors=False, **options)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    cpu_per_rank = comm.tompi4py().allgather(cpu) if comm.getSize() > 1 else [cpu]
    info = found.info
    sectors = info["sectors"]
    return {"n_dof": info["n_dof"], "ranks": comm.getSize(), "window_khz": window, "count": found.certified_count,
            "found": len(found), "seconds": wall, "assembly_seconds": info["assembly_seconds"],
            "eigensolve_seconds": info["eigensolve_seconds"], "max_residual": float(found.residuals.max(initial=0.0)),
            "factorizations": info["factorizations"], "rhs": info["rhs"],
            "factor_flops": float(sum(sum(s["factor_flops"]) for s in sectors)),
            "factor_seconds": float(sum(sum(s["factor_seconds"]) for s in sectors)),
            "sectors": [{**{k: s[k] for k in ("sector", "n_dof", "count", "rhs", "factorizations", "factorization")},
                         "entries": s.get("factor_entries", 0), "copies": len(s.get("copies", [])),
                         "cpu_seconds": s.get("cpu_seconds"), "rank": s.get("rank"),
                         "bases": [sl["basis"] for sl in s.get("slices", [])],
                         "flops_each": s["factor_flops"]} for s in sectors],
            "frequencies_khz": [float(f) for f in found.frequencies_khz], "peak_rss_mb_per_rank": info["peak_rss_mb_per_rank"],
            "load_start": load, "load_end": _load(), "options": options, "cpu_seconds_per_rank": cpu_per_rank,
            "sector_labels": sorted(set(str(s) for s in found.sectors))}


def worker_unit(size) -> dict:
    """One factorization of the whole box at the window centre, both routes, and one block solve."""
    import numpy as np

    from slabmodes.assembly.box import Box
    from slabmodes.finite._mumps import ShiftedFactor
    from slabmodes.finite._mumps_direct import DirectFactor
    from slabmodes.finite._ordering import nested_dissection
    from slabmodes.finite._petsc import distributed_matrix, petsc_modules

    PETSc, _ = petsc_modules()
    fbox = Box(size, faces=FACES).finalized()
    sigma = (2 * np.pi * CENTRE_KHZ * 1e3) ** 2
    load = _load()
    t0 = time.perf_counter()
    local = distributed_matrix(fbox, PETSc.COMM_SELF)
    assembly = time.perf_counter() - t0
    out = {"n_dof": fbox.n_dof, "assembly_seconds": assembly, "load_start": load}
    t0 = time.perf_counter()
    order = nested_dissection(local.rows, np.arange(fbox.n_dof) // 6)
    out["metis_seconds"] = time.perf_counter() - t0
    X = np.random.default_rng(0).standard_normal((fbox.n_dof, 8))
    for name, make in (("metis", lambda: DirectFactor(local.rows, order)), ("pord", lambda: ShiftedFactor(local.A))):
        f = make()
        f.factor(sigma, 1.0)
        f.factor(sigma * (1 + 1e-9), 1.0)  # the numerical refactorization alone (analysis kept)
        t0 = time.perf_counter()
        f.solve(X)
        solve8 = time.perf_counter() - t0
        first, again = f.costs
        out[name] = {"first_seconds": first.seconds, "numeric_seconds": again.seconds, "flops": first.flops,
                     "entries": first.entries, "memory_mb": first.memory_mb, "solve8_seconds": solve8}
        f.destroy()
    out["load_end"] = _load()
    return out


def worker_scipy(size, modes, count) -> dict:
    import numpy as np
    import scipy.sparse.linalg as sla

    from slabmodes.assembly.box import Box

    fbox = Box(size, faces=FACES).finalized()
    window = _window(size, modes)
    lo, hi = ((2 * np.pi * f * 1e3) ** 2 for f in window)
    load = _load()
    t0 = time.perf_counter()
    H = fbox.stiffness(mass_scaled=True)
    w, y = sla.eigsh(H, k=count + 4, sigma=0.5 * (lo + hi), which="LM")
    wall = time.perf_counter() - t0
    inside = (w > lo) & (w <= hi)
    res = np.linalg.norm(H @ y - y * w, axis=0) / abs(H).sum(axis=1).max()
    return {"n_dof": fbox.n_dof, "seconds": wall, "k": count + 4, "in_window": int(inside.sum()),
            "max_residual": float(res.max()), "load_start": load, "load_end": _load(),
            "frequencies_khz": sorted(float(np.sqrt(x) / (2 * np.pi) / 1e3) for x in w[inside])}


def worker_orders(size) -> dict:
    import numpy as np

    from slabmodes.assembly.box import Box
    from slabmodes.finite._mumps_direct import analyse
    from slabmodes.finite._ordering import nested_dissection

    fbox = Box(size, faces=FACES).finalized()
    H = fbox.stiffness(mass_scaled=True)
    sigma = (2 * np.pi * CENTRE_KHZ * 1e3) ** 2
    out = {"n_dof": fbox.n_dof, "load_start": _load()}
    t0 = time.perf_counter()
    order = nested_dissection(H, np.arange(fbox.n_dof) // 6)
    out["metis_seconds"] = time.perf_counter() - t0
    for name, kw in (("PORD", {"ordering": 4}), ("METIS", {"ordering": 1, "perm": order}), ("AMD", {"ordering": 0}),
                     ("QAMD", {"ordering": 6}), ("AMF", {"ordering": 2})):
        out[name] = analyse(H, sigma, **kw)
    out["load_end"] = _load()
    return out


def worker(args) -> int:
    size = _size(args.size)
    kind = args.kind
    if kind == "solve":
        out = worker_solve(size, args.modes, json.loads(args.options))
    elif kind == "unit":
        out = worker_unit(size)
    elif kind == "scipy":
        out = worker_scipy(size, args.modes, args.count)
    elif kind == "orders":
        out = worker_orders(size)
    else:
        raise SystemExit(f"unknown worker kind {kind!r}")
    from slabmodes.finite._petsc import petsc_modules

    if petsc_modules()[0].COMM_WORLD.getRank() == 0:
        print("RESULT " + json.dumps(out), flush=True)
    return 0


# ---------------------------------------------------------------------------------------------- driver
def run_case(case: str, modes: int, store: dict) -> dict:
    kind, _, spec = case.partition("-")
    size = _size(spec)
    ranks = 2 if kind == "mpi2" else 1
    options = {"solve": {}, "whole": {"sectors": False}, "pord": {"ordering": "pord"}, "mpi2": {}}.get(kind)
    worker_kind = "solve" if options is not None else kind
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               OMPI_MCA_mpi_yield_when_idle="1")
    cmd = [sys.executable, __file__, "--worker", worker_kind, "--size", spec, "--modes", str(modes),
           "--options", json.dumps(options or {})]
    if kind == "scipy":
        ref = store.get(f"solve-{spec}")
        cmd += ["--count", str(ref["count"] if ref else modes)]
    if ranks > 1 or kind in ("solve", "whole", "pord"):
        cmd = [shutil.which("mpiexec") or "mpiexec", "-n", str(ranks), "--oversubscribe", "--bind-to", "none", *cmd]
    uptime = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    t0 = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"case {case} failed:\n{done.stderr[-3000:]}")
    line = [s for s in done.stdout.splitlines() if s.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT "):])
    out.update(case=case, process_seconds=time.perf_counter() - t0, uptime=uptime,
               when=datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"), commit=commit)
    return out


def _f(x, fmt=".2f"):
    return "" if x is None else format(x, fmt)


def _floor(r, unit):
    """Flops of one solve (factorizations, block solves, basis vectors) and its floor, timed at the unit's rate."""
    if unit is None or not r["sectors"] or "entries" not in r["sectors"][0]:
        return None
    m = unit["metis"]
    rate = m["flops"] / m["numeric_seconds"]
    factor = sum(sum(s["flops_each"]) for s in r["sectors"])
    solve = sum(4.0 * s["entries"] * s["rhs"] for s in r["sectors"])
    vectors = sum(4.0 * s["n_dof"] * b * b for s in r["sectors"] for b in s["bases"])
    floor = sum(3.0 * (sum(s["flops_each"]) / max(len(s["flops_each"]), 1)) for s in r["sectors"])
    return {"factor": factor, "solve": solve, "vectors": vectors, "rate": rate,
            "work_seconds": (factor + solve + vectors) / rate, "floor_seconds": floor / rate}


def section(store: dict) -> str:
    lines = [SECTION, "",
             f"Made by `benchmarks/bench_finite.py` from the results stored in `benchmarks/bench_finite.json` "
             f"({platform.machine()}, {os.cpu_count()} cores shared with other jobs: every row names its load average; "
             "compare ratios measured in the same run). MUMPS 5.5 with OpenBLAS; one thread per rank. "
             "Boxes of n x n x 12 planes, top free, bottom fixed, free sides (mirror-symmetric: 4 sectors "
             "`z2±d±`), paper parameters; residuals are `||Kx - w^2 Mx|| / (||K||_1 ||x||)`.", ""]
    units = {k[5:]: v for k, v in store.items() if k.startswith("unit-")}
    if units:
        lines += ["### One factorization of the whole box (the unit of the targets)", "",
                  "| box | DOF | METIS (s) | METIS numeric only (s) | METIS Gflop | METIS factor entries (M) | PORD via PETSc (s) "
                  "| PORD numeric (s) | PORD Gflop | PORD entries (M) | 8-column solve METIS / PORD (ms) | load |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |"]
        for spec, u in sorted(units.items(), key=lambda kv: kv[1]["n_dof"]):
            m, p = u["metis"], u["pord"]
            lines.append(f"| {spec} | {u['n_dof']} | {m['first_seconds'] + u['metis_seconds']:.2f} | "
                         f"{m['numeric_seconds']:.2f} | {m['flops'] / 1e9:.1f} | {m['entries'] / 1e6:.1f} | "
                         f"{p['first_seconds']:.2f} | {p['numeric_seconds']:.2f} | {p['flops'] / 1e9:.1f} | "
                         f"{p['entries'] / 1e6:.1f} | {1e3 * m['solve8_seconds']:.0f} / {1e3 * p['solve8_seconds']:.0f} | "
                         f"{u['load_start']:.1f}-{u['load_end']:.1f} |")
        lines.append("")
    solves = [v for k, v in store.items() if k.split("-")[0] in ("solve", "whole", "pord", "mpi2")]
    if solves:
        lines += ["### Certified windows end to end", "",
                  "`time` is the whole `solve_box` (assembly of every sector, METIS, factorizations, Lanczos, "
                  "residuals, shares); `in F` divides it by one factorization of the whole box from the table above "
                  "(METIS, analysis included; where none was run, MUMPS's estimate of its flops at the largest unit's "
                  "rate); `factorizations` counts every MUMPS factorization of every sector "
                  "(2 edges + 1 centre per sector for a narrow window).", "",
                  "| case | box | DOF | ranks | route | modes (certified) | time (s) | in F | factorizations | factor "
                  "Gflop (all) | right-hand sides | max residual | peak RSS per rank (MB) | load | when |",
                  "| --- | --- | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- | --- |"]
        for r in sorted(solves, key=lambda r: (r["n_dof"], r["case"])):
            spec = r["case"].split("-", 1)[1]
            unit = units.get(spec)
            in_f = r["seconds"] / (unit["metis"]["first_seconds"] + unit["metis_seconds"]) if unit else None
            estimate = store.get(f"orders-{spec}")
            if in_f is None and estimate and units:
                # No whole-box factorization was run: MUMPS's estimate of its flops at the largest unit's rate.
                big = max(units.values(), key=lambda u: u["n_dof"])["metis"]
                in_f = r["seconds"] / (estimate["METIS"]["estimated_flops"] / (big["flops"] / big["numeric_seconds"]))
            route = (f"{len(r['sectors'])} sectors" if r["sectors"][0]["sector"] != "whole" else "whole box") + \
                (", PORD" if "PORD" in r["sectors"][0]["factorization"] else ", METIS")
            lines.append(f"| {r['case']} | {spec} | {r['n_dof']} | {r['ranks']} | {route} | {r['count']} | "
                         f"{r['seconds']:.2f} | {_f(in_f)} | {r['factorizations']} | {r['factor_flops'] / 1e9:.1f} | "
                         f"{r['rhs']} | {r['max_residual']:.1e} | "
                         f"{' / '.join(f'{x:.0f}' for x in r['peak_rss_mb_per_rank'])} | "
                         f"{r['load_start']:.1f}-{r['load_end']:.1f} | {r['when']} |")
        lines.append("")
        for r in sorted(solves, key=lambda r: r["n_dof"]):
            if r.get("note"):
                lines.append(f"- {r['case']}: {r['note']}.")
        for spec in sorted({r["case"].split("-", 1)[1] for r in solves}):
            serial, pord, two = store.get(f"solve-{spec}"), store.get(f"pord-{spec}"), store.get(f"mpi2-{spec}")
            peer = store.get(f"scipy-{spec}")
            if serial and serial.get("cpu_seconds_per_rank"):
                lines.append(f"- {spec}: CPU time of the whole `solve_box` {serial['cpu_seconds_per_rank'][0]:.2f} s against "
                             f"{serial['seconds']:.2f} s of wall time at load {serial['load_start']:.1f}: what the window "
                             "costs on a core of its own.")
            if serial and peer:
                lines.append(f"- {spec}: scipy `eigsh(k={peer['k']})` + SuperLU {peer['seconds']:.2f} s "
                             f"({peer['in_window']} of its pairs in the window, max residual {peer['max_residual']:.1e}, "
                             f"load {peer['load_start']:.1f}) against {serial['seconds']:.2f} s: "
                             f"**{peer['seconds'] / serial['seconds']:.1f}x**.")
            if two and serial:
                import numpy as np

                a, b = np.array(two["frequencies_khz"]), np.array(serial["frequencies_khz"])
                diff = float(np.max(np.abs(a - b) / np.abs(b))) if len(a) == len(b) and len(a) else float("nan")
                cpu = ""
                if all(x.get("cpu_seconds") is not None for x in serial["sectors"] + two["sectors"]):
                    one = sum(x["cpu_seconds"] for x in serial["sectors"])
                    per = [sum(x["cpu_seconds"] for x in two["sectors"] if x["rank"] == r) for r in range(two["ranks"])]
                    cpu = (f" (CPU time of the sector solves: {one:.1f} s on one rank, "
                           f"{' / '.join(f'{c:.1f}' for c in per)} s on the two: the work splits {one / max(per):.2f}x, "
                           "the speed-up two free cores would give)")
                lines.append(f"- {spec}: 2 ranks (each solving whole sectors) {two['seconds']:.2f} s against 1 rank "
                             f"{serial['seconds']:.2f} s: speed-up **{serial['seconds'] / two['seconds']:.2f}x**{cpu}; "
                             f"frequencies equal to {diff:.1e} (relative); load averages {serial['load_start']:.1f} and "
                             f"{two['load_start']:.1f} on 2 cores (a second rank has no free core to run on above 1).")
            floor = _floor(serial, units.get(spec)) if serial else None
            if floor:
                lines.append(f"- {spec}, floor: the work done was {floor['factor'] / 1e9:.1f} Gflop of factorizations, "
                             f"{floor['solve'] / 1e9:.1f} Gflop of block solves ({serial['rhs']} right-hand sides) and "
                             f"{floor['vectors'] / 1e9:.1f} Gflop of basis vectors; at the unit factorization's rate "
                             f"({floor['rate'] / 1e9:.2f} Gflop/s, same run state) that is {floor['work_seconds']:.2f} s. "
                             f"The method's floor, 3 factorizations per sector (two inertias and one shift-invert), is "
                             f"{floor['floor_seconds']:.2f} s at that rate: the measured {serial['seconds']:.2f} s is "
                             f"**{serial['seconds'] / floor['floor_seconds']:.2f}x** the floor and "
                             f"{serial['seconds'] / floor['work_seconds']:.2f}x its own arithmetic.")
        lines.append("")
    orders = {k[7:]: v for k, v in store.items() if k.startswith("orders-")}
    if orders:
        lines += ["### Orderings (MUMPS analysis of the whole box at 141 kHz, one process)", "",
                  "Estimated factorization flops and factor entries (RINFOG(1), INFOG(20)); METIS is nested "
                  "dissection of the bead graph (pymetis) given to MUMPS as `perm_in` (ICNTL(7) = 1) through MUMPS's "
                  "C interface: PETSc 3.18's MUMPS interface ignores PETSc's own orderings (`-pc_factor_mat_ordering_type "
                  "nd|rcm|qmd|natural` leave INFOG(7) at MUMPS's choice, measured) and Debian's MUMPS has no "
                  "METIS/SCOTCH.", "",
                  "| box | DOF | PORD Gflop / M entries / analysis s | METIS (incl. METIS s) | AMD | QAMD | AMF | best |",
                  "| --- | ---: | --- | --- | --- | --- | --- | --- |"]
        for spec, o in sorted(orders.items(), key=lambda kv: kv[1]["n_dof"]):
            cells, best = [], min(("PORD", "METIS", "AMD", "QAMD", "AMF"), key=lambda k: o[k]["estimated_flops"])
            for k in ("PORD", "METIS", "AMD", "QAMD", "AMF"):
                extra = o["metis_seconds"] if k == "METIS" else 0.0
                cells.append(f"{o[k]['estimated_flops'] / 1e9:.1f} / {o[k]['estimated_entries'] / 1e6:.1f} / "
                             f"{o[k]['analysis_seconds'] + extra:.2f}")
            lines.append(f"| {spec} | {o['n_dof']} | " + " | ".join(cells) + f" | {best} |")
        lines.append("")
        gains = [(o["n_dof"], 1 - o["METIS"]["estimated_flops"] / o["PORD"]["estimated_flops"],
                  o["PORD"]["analysis_seconds"] / (o["METIS"]["analysis_seconds"] + o["metis_seconds"]))
                 for o in sorted(orders.values(), key=lambda o: o["n_dof"])]
        lines.append("Which wins where: " + "; ".join(f"{n} DOF: METIS {100 * g:.0f} % fewer flops than PORD, "
                                                      f"analysis {a:.1f}x faster" for n, g, a in gains)
                     + ". AMD/QAMD/AMF lose at every size. Default: METIS on one rank (and on every rank that "
                     "solves whole sectors); PORD for a matrix distributed over ranks (PETSc passes it no ordering).")
        lines.append("")
    lines.append("How the solver works and the plan past this machine: `docs/finite.md`.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    p.add_argument("--size", default="24", help=argparse.SUPPRESS)
    p.add_argument("--options", default="{}", help=argparse.SUPPRESS)
    p.add_argument("--count", type=int, default=20, help=argparse.SUPPRESS)
    p.add_argument("--cases", nargs="*", default=[], help="cases to run (see the module text)")
    p.add_argument("--modes", type=int, default=20, help="modes per window (default 20)")
    p.add_argument("--write-only", action="store_true", help="only make the section from the stored results")
    p.add_argument("--no-write", action="store_true", help="print the section instead of writing BENCHMARKS.md")
    args = p.parse_args(argv)
    if args.worker:
        args.kind = args.worker
        return worker(args)
    store = json.loads(STORE.read_text()) if STORE.exists() else {}
    for case in ([] if args.write_only else args.cases):
        r = run_case(case, args.modes, store)
        store[case] = r
        STORE.write_text(json.dumps(store, indent=1, sort_keys=True) + "\n")
        print(f"{case}: {json.dumps({k: r[k] for k in r if k in ('seconds', 'count', 'max_residual', 'factorizations', 'rhs', 'peak_rss_mb_per_rank', 'n_dof')})} ({r['uptime']})", flush=True)
    text = section(store)
    from _harness import publish  # (not at the top: the MPI workers never need it)

    publish(SECTION, text, write=not args.no_write)
    return 0


if __name__ == "__main__":
    sys.exit(main())

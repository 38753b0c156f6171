#!/usr/bin/env python
"""Run time against error of every slabmodes backend and its peers, measured in one run (issue 9).

What is measured (one k∥ = (1.9, 0) pi/a, free/free slabs, paper parameters):

* every backend (``slabmodes.solvers.BACKENDS``) x tolerance x thickness N x window, and
  the peers: ``numpy.linalg.eigh`` on the complex Hermitian matrix (whole spectrum,
  vectors), ``scipy.linalg.eigh`` with ``subset_by_value`` on the real-gauge matrix,
  ``scipy.sparse.linalg.eigsh`` with its defaults (``sigma`` at the window centre in
  omega^2, default factorization, ``k`` = the certified count);
* time per k∥ includes assembling ``H(k∥)`` for every method (the k-independent slab
  set-up is not timed); the best of 2-3 repeats (one above 20 s) after a warm-up on a 10-layer slab;
* error: the largest relative frequency difference against the dense reference
  (``scipy.linalg.eigh(driver="evd")``, whole spectrum, where it fits) and, in the gap
  window, against the semi-infinite surface states (poles of the Sancho-Rubio surface
  Green's function); a mode missing or extra is reported, never hidden;
* peak memory: each case runs in its own forked process, which reports its
  ``ru_maxrss`` (the import baseline is reported separately);
* the scaling of time per k∥ with N in the gap window (N = 1e3 ... 1e5);
* the 201-point Γ̄–X̄ path at N = 200 against ``numpy.linalg.eigh``;
* thickness control: :func:`slabmodes.analysis.choose_thickness` against the
  Green's-function reference (chosen N meets the target, thinner slabs do not).

Outputs (both generated here): ``BENCHMARKS.md`` at the repo root and a Pareto plot
PNG (``benchmarks.png``).  ``--quick`` runs a small grid for development.

Usage::

    .venv/bin/python benchmarks/bench.py --quick        # ~1-2 minutes, writes to /tmp unless --out
    .venv/bin/python benchmarks/bench.py                # full grid: BENCHMARKS.md + benchmarks.png
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import multiprocessing as mp
import os
import platform
import resource
import sys
import time
import traceback

import numpy as np

from _harness import REPO, split_sections  # noqa: E402 - benchmarks/ is on sys.path
from slabmodes.io._atomic import write_bytes  # noqa: E402

K_GAP = (1.9, 0.0)
#: Windows in kHz: the projected gap (4 surface modes at every N), and wider ones holding bulk modes.
WINDOWS = {"gap": (138.5, 145.4), "wide": (130.0, 150.0), "broad": (60.0, 150.0)}
#: The projected gap at K_GAP (analysis.projected_bands): where the Green's-function poles are searched.
GAP_HZ = (138.383e3, 145.475e3)
BACKEND_TOLERANCES = {"scipy": [0.0, 1e-8, 1e-4], "auto": [0.0, 1e-8, 1e-4], "slepc": [1e-13, 1e-8, 1e-4],
                      "dense": [None]}
PEERS = ("numpy-eigh", "scipy-eigh", "eigsh")
METHOD_LABEL = {"numpy-eigh": "numpy.linalg.eigh (complex, all modes)",
                "scipy-eigh": "scipy.linalg.eigh (real, subset_by_value)",
                "eigsh": "scipy.sparse.linalg.eigsh (defaults, sigma=centre)"}


# ---------------------------------------------------------------------------------------------- plan
def plan(quick: bool) -> dict:
    """The grid of cases; which method runs at which N and window."""
    if quick:
        sizes = [10, 30, 100, 1000, 10000]
        g = dict(dense_max=100, numpy_max=100, scipy_eigh_max=100, wide_max=100, broad_max=30,
                 tol_variants_max=1000, ref_max=100, timeout=120.0, path_stride=10, path_points=41, fixed_stride=4, path_budget_s=30.0, max_seconds=600.0, big_tol_backends=("scipy",))
    else:
        sizes = [10, 30, 100, 300, 1000, 3000, 10000, 30000, 100000]
        g = dict(dense_max=300, numpy_max=300, scipy_eigh_max=300, wide_max=300, broad_max=100,
                 tol_variants_max=100000, ref_max=300, timeout=240.0, path_stride=20, path_points=201, fixed_stride=2, path_budget_s=90.0, max_seconds=780.0,
                 big_tol_backends=("scipy", "slepc"))
    g["sizes"] = sizes
    return g


def cases(grid: dict, backends) -> list[dict]:
    out = []
    for n in grid["sizes"]:
        for window, _ in WINDOWS.items():
            if window == "wide" and n > grid["wide_max"] or window == "broad" and n > grid["broad_max"]:
                continue
            for b in backends:
                if b == "dense" and n > grid["dense_max"]:
                    continue
                tols = BACKEND_TOLERANCES.get(b, [None])
                if n >= 30000 and b not in grid["big_tol_backends"] or n > grid["tol_variants_max"]:
                    tols = tols[:1]
                for tol in tols:
                    out.append(dict(method=b, N=n, window=window, tol=tol))
            if n <= grid["scipy_eigh_max"]:
                out.append(dict(method="scipy-eigh", N=n, window=window, tol=None))
            out.append(dict(method="eigsh", N=n, window=window, tol=None))
        if n <= grid["numpy_max"]:
            out.append(dict(method="numpy-eigh", N=n, window="all", tol=None))
    # Priority: default tolerances in the gap window (Pareto + scaling) first, then wider windows,
    # then the tolerance variants; a time budget may cut the tail, which is then listed as skipped.
    def tier(c):
        default_tol = c["tol"] == BACKEND_TOLERANCES.get(c["method"], [None])[0]
        return (0 if default_tol and c["window"] in ("gap", "all") else 1 if default_tol else 2, c["N"])
    return sorted(out, key=tier)


# ---------------------------------------------------------------------------------------------- workers
def _complex_scaled(slab, k):
    """Mass-scaled complex Hermitian H in the physical gauge (what a naive code would diagonalise)."""
    K = slab.stiffness(k, gauge="physical")
    s = 1.0 / np.sqrt(slab.mass_diagonal)
    return K.multiply(s[:, None]).multiply(s[None, :]).tocsr()


def _runner(case: dict, slab):
    """A closure solving the case once: returns (frequencies_hz, max residual, certified count or None)."""
    import scipy.linalg as sl
    import scipy.sparse.linalg as spla

    from slabmodes.solvers import solve
    from slabmodes.units import hz_to_omega2, omega2_to_hz

    k = np.array(K_GAP)
    method = case["method"]
    window = WINDOWS.get(case["window"])
    if method in ("dense", "scipy", "slepc", "auto"):
        opts = {} if case["tol"] is None else {"tol": case["tol"]}

        def run():
            modes = solve(slab, k, window, vectors=True, backend=method, **opts)
            res = float(modes.residuals.max()) if len(modes) else 0.0
            return modes.frequencies_hz, res, modes.certified_count
        return run
    if method == "numpy-eigh":
        def run():
            A = _complex_scaled(slab, k).toarray()
            w, v = np.linalg.eigh(A)
            r = np.linalg.norm(A @ v - v * w[None, :], axis=0) / np.abs(A).sum(axis=0).max()
            return omega2_to_hz(w), float(r.max()), None
        return run
    lo, hi = hz_to_omega2(np.array(window) * 1e3)
    if method == "scipy-eigh":
        def run():
            A = slab.mass_scaled(k).toarray()
            w, v = sl.eigh(A, subset_by_value=(lo, hi), check_finite=False)
            r = np.linalg.norm(A @ v - v * w[None, :], axis=0) / np.abs(A).sum(axis=0).max() if len(w) else [0.0]
            return omega2_to_hz(w), float(np.max(r)), None
        return run
    if method == "eigsh":
        count = int(case["count"])

        def run():
            H = slab.mass_scaled(k)
            if count == 0:
                return np.zeros(0), 0.0, None
            w, v = spla.eigsh(H, k=count, sigma=0.5 * (lo + hi))
            r = np.linalg.norm(H @ v - v * w[None, :], axis=0) / abs(H).sum(axis=0).max()
            return omega2_to_hz(np.sort(w)), float(r.max()), None
        return run
    raise ValueError(f"unknown method {method!r}")


def run_case(case: dict) -> dict:
    """One timed case (in a forked child): warm-up on 10 layers, then up to 3 timed repeats."""
    from slabmodes.assembly import Slab

    slab = Slab(case["N"]).finalized()
    _runner(dict(case, N=10, count=min(case.get("count", 4), 40)), Slab(10).finalized())()
    run = _runner(case, slab)
    times = []
    # At least two repeats below 20 s (a shared machine has load spikes), three (--repeats) while cheap.
    most = max(int(case.get("repeats", 3)), 2)
    while len(times) < most and (len(times) < 2 and (not times or times[0] < 20.0) or sum(times) < 1.5):
        t0 = time.perf_counter()
        f, res, count = run()
        times.append(time.perf_counter() - t0)
    return dict(time_s=min(times), repeats=len(times), frequencies_hz=np.asarray(f).tolist(), residual_max=res,
                certified_count=count)


def run_reference(task: dict) -> dict:
    """Reference data (not timed): dense spectrum, certified counts, Green's-function poles."""
    from slabmodes.assembly import Slab

    k = np.array(K_GAP)
    if task["kind"] == "dense":
        import scipy.linalg as sl

        from slabmodes.units import omega2_to_hz

        A = Slab(task["N"]).finalized().mass_scaled(k).toarray()
        return dict(frequencies_hz=omega2_to_hz(sl.eigh(A, eigvals_only=True, driver="evd")).tolist())
    if task["kind"] == "count":
        from slabmodes.solvers._inertia import from_layer_blocks, window_counts  # counts only, no solve
        from slabmodes.units import hz_to_omega2

        slab = Slab(task["N"]).finalized()
        blocks = from_layer_blocks(slab.layer_blocks(k[None, :]))
        out = {}
        for name, (lo, hi) in WINDOWS.items():
            c, _ = window_counts(blocks, hz_to_omega2(np.array([[lo, hi]]) * 1e3))
            out[name] = int(c[0, 1] - c[0, 0])
        return out
    if task["kind"] == "greens":
        from slabmodes.analysis import surface_state_frequencies
        from slabmodes.model import GranularModel

        poles = [surface_state_frequencies(GranularModel(), k, "free", side=side, gaps_hz=[GAP_HZ])[0][2]
                 for side in ("top", "bottom")]
        return dict(poles_hz=np.sort(np.concatenate(poles)).tolist())
    if task["kind"] == "baseline":
        import scipy.linalg  # noqa: F401
        import scipy.sparse.linalg  # noqa: F401

        from slabmodes.solvers import solve  # noqa: F401
        return {}
    if task["kind"] == "path":
        return run_path(task)
    if task["kind"] == "thickness":
        return run_thickness(task)
    raise ValueError(task)


def _child(fn, task, conn):
    try:
        out = fn(task)
        out["ok"] = True
    except Exception as exc:  # recorded in the table, never hidden
        out = dict(ok=False, error=f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}",
                   trace=traceback.format_exc(limit=3))
    out["maxrss_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    conn.send(json.dumps(out))
    conn.close()


def in_child(fn, task: dict, timeout: float) -> dict:
    """Run ``fn(task)`` in a forked process; its peak RSS comes back with the result."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_child, args=(fn, task, child))
    t0 = time.perf_counter()
    p.start()
    child.close()
    out = None
    if parent.poll(timeout):
        try:
            out = json.loads(parent.recv())
        except EOFError:
            out = None
    p.join(5)
    if p.is_alive():
        p.kill()
        p.join()
    if out is None:
        out = dict(ok=False, error=f"timeout after {timeout:.0f} s" if time.perf_counter() - t0 >= timeout
                   else f"worker died (exit code {p.exitcode})", maxrss_kb=None)
    out["wall_s"] = time.perf_counter() - t0
    return out


# ---------------------------------------------------------------------------------------------- path and thickness
def run_path(task: dict) -> dict:
    """The Γ̄–X̄ path (201 points in the full run) at N = 200: slabmodes (fixed gap window, and the tracked projected gap) vs numpy.linalg.eigh."""
    from slabmodes.analysis import projected_bands
    from slabmodes.assembly import Slab
    from slabmodes.lattice import surface_path
    from slabmodes.model import GranularModel
    from slabmodes.solvers import solve, solve_path
    from slabmodes.solvers._scipy import WindowSolver
    from slabmodes.units import omega2_to_hz

    n_layers, n_points, backend = task["N"], task["points"], task["backend"]
    slab = Slab(n_layers).finalized()
    path = surface_path("Γ̄-X̄", n_points=n_points)
    k = np.asarray(path.k_pi_over_a)
    lo, hi = WINDOWS["gap"]
    # warm-up
    solve_path(Slab(10).finalized(), k[-3:], (lo, hi), backend=backend)
    # The fixed window holds up to ~180 bulk modes away from X̄: solved on every fixed_stride-th point.
    # Chunks of 10 points until the time budget is spent (a loaded machine must not stall the run).
    fixed_idx = np.arange(0, len(k), task["fixed_stride"])
    fixed, counts, t_fixed = {}, [], 0.0
    for start in range(0, len(fixed_idx), 10):
        chunk = fixed_idx[start:start + 10]
        t0 = time.perf_counter()
        bands = solve_path(slab, k[chunk], (lo, hi), backend=backend)
        t_fixed += time.perf_counter() - t0
        fixed.update({int(i): bands.at(j) for j, i in enumerate(chunk)})
        counts += [int(c) for c in bands.certified_counts]
        if t_fixed > task["budget_s"]:
            break
    fixed_idx = np.array(sorted(fixed))
    # Tracked gap: the projected bulk gap around 141 kHz at each k∥ where one exists (found once,
    # outside the timing: both methods need it to pick the surface states).
    gaps = []
    model = GranularModel()
    for kk in k:
        g = [x for x in projected_bands(model, kk).gaps if x.lower_hz < 141.5e3 < x.upper_hz]
        # Pulled in by 1e-7: at X̄ a flat bulk band (N-fold degenerate) sits exactly on the upper edge.
        gaps.append((g[0].lower_hz * (1 + 1e-7) / 1e3, g[0].upper_hz * (1 - 1e-7) / 1e3) if g else None)
    tracked_idx = [i for i, g in enumerate(gaps) if g is not None]
    if backend == "slepc":
        from slabmodes.solvers._slepc import SlepcWindowSolver

        solver = SlepcWindowSolver()  # its sector matrices and EPS objects are reused, as solve_path does
    else:
        solver = WindowSolver()
    t0 = time.perf_counter()
    tracked = {}
    for i in tracked_idx:
        m = solve(slab, k[i], gaps[i], vectors=True, backend=backend,
                  **({"solver": solver} if backend in ("scipy", "auto", "slepc") else {}))
        tracked[i] = m.frequencies_hz
    t_tracked = time.perf_counter() - t0
    # numpy on every stride-th point (all of them would take minutes): per-k time and frequencies.
    stride = task["stride"]
    # Priority: points with a gap (every third), then every stride-th point, within the time budget.
    sample = list(dict.fromkeys(list(tracked_idx[::3]) + [len(k) - 1] + list(range(0, len(k), stride))))
    peer = task.get("peer", True)
    if not peer:  # errors only (the peer's time comes from the main path job): real dense eigvalsh, 8 points
        sample = sample[:8]
    s = 1.0 / np.sqrt(slab.mass_diagonal)
    t_np, diff_fixed, diff_tracked = [], [], []
    np.linalg.eigh(np.eye(6 * 10))
    t_numpy_start, done = time.perf_counter(), []
    for i in sample:
        if time.perf_counter() - t_numpy_start > task["budget_s"] and len(done) >= 3:
            break
        done.append(i)
        t1 = time.perf_counter()
        if peer:
            A = slab.stiffness(k[i], gauge="physical").multiply(s[:, None]).multiply(s[None, :]).toarray()
            w = np.linalg.eigh(A)[0]
        else:
            import scipy.linalg as sl

            w = sl.eigh(slab.mass_scaled(k[i]).toarray(), eigvals_only=True, driver="evd")
        t_np.append(time.perf_counter() - t1)
        f = omega2_to_hz(w)
        ref = f[(f > lo * 1e3) & (f <= hi * 1e3)]
        if i in fixed:
            diff_fixed.append(_rel_diff(fixed[i], ref))
        if i in tracked:
            g = gaps[i]
            ref_t = f[(f > g[0] * 1e3) & (f <= g[1] * 1e3)]
            diff_tracked.append(_rel_diff(tracked[i], ref_t))
    sample = done
    return dict(points=len(k), n_fixed=len(fixed_idx), n_tracked_compared=len(diff_tracked), t_fixed=t_fixed, t_tracked=t_tracked, n_tracked=len(tracked_idx),
                tracked_modes=int(sum(len(v) for v in tracked.values())),
                numpy_per_k=float(np.mean(t_np)), numpy_points=len(sample), budget_s=task["budget_s"], max_rel_diff_fixed=float(np.max(diff_fixed)),
                max_rel_diff_tracked=float(np.max(diff_tracked)) if diff_tracked else None,
                counts_min=min(counts), counts_max=max(counts), counts_mean=float(np.mean(counts)),
                tracked_k_first=float(k[tracked_idx[0], 0]) if tracked_idx else None)


def _rel_diff(found, ref) -> float:
    found, ref = np.sort(np.asarray(found)), np.sort(np.asarray(ref))
    if len(found) != len(ref):
        return math.inf
    return float(np.max(np.abs(found - ref) / np.abs(ref))) if len(ref) else 0.0


def run_thickness(task: dict) -> dict:
    """Chosen thickness vs target, checked against the Green's-function pole; and the error-vs-N curve."""
    from slabmodes.analysis import choose_thickness
    from slabmodes.analysis.thickness import surface_state_error, surface_state_reference
    from slabmodes.model import GranularModel

    model = GranularModel()
    k = np.array(task["k"])
    top, bottom = task["top"], task["bottom"]
    ref, poles, gap = surface_state_reference(model, k, task["f_hz"], top=top, bottom=bottom)
    err = {}

    def e(n):
        if n >= 1 and n not in err:
            err[n] = surface_state_error(model, k, n, ref, poles, gap, top=top, bottom=bottom)
        return err.get(n)

    rows = []
    for target in task["targets"]:
        t0 = time.perf_counter()
        c = choose_thickness(model, k, task["f_hz"], target, top=top, bottom=bottom)
        dt = time.perf_counter() - t0
        rows.append(dict(target=target, layers=c.layers, predicted=c.predicted_layers, xi=c.decay_length_layers,
                         calibration=list(c.calibration_layers), seconds=dt,
                         err={str(n): e(n) for n in range(c.layers - 3, c.layers + 1) if n >= 1}))
    curve = {str(n): e(n) for n in task["curve"]}
    return dict(reference_hz=ref, rows=rows, curve=curve)


# ---------------------------------------------------------------------------------------------- evaluation
def evaluate(results: list[dict], refs: dict, counts: dict, poles) -> None:
    """Adds err_dense, err_gf, n_found, n_ref to every result (in place)."""
    for r in results:
        if not r.get("ok"):
            continue
        f = np.asarray(r["frequencies_hz"])
        windows = [r["window"]] if r["window"] != "all" else list(WINDOWS)
        r["per_window"] = {}
        for w in windows:
            lo, hi = np.array(WINDOWS[w]) * 1e3
            fw = f[(f > lo) & (f <= hi)] if r["method"] in ("numpy-eigh",) else f
            entry = dict(n_found=int(len(fw)), n_ref=counts.get((r["N"], w)))
            if r["N"] in refs:
                ref = refs[r["N"]]
                ref = ref[(ref > lo) & (ref <= hi)]
                entry["n_ref"] = len(ref)
                entry["err_dense"] = _rel_diff(fw, ref)
            if w == "gap" and poles is not None:
                entry["err_gf"] = _rel_diff(fw, poles)
            r["per_window"][w] = entry


def solver_error(entry: dict, n_layers: int):
    """The error of the solver alone: vs dense where it exists, else vs the Green's function (N >= 100,
    where the finite-size shift ~ e^(-N/1.6) is far below rounding)."""
    if entry.get("err_dense") is not None:
        return entry["err_dense"], "dense"
    if entry.get("err_gf") is not None and n_layers >= 100:
        return entry["err_gf"], "GF"
    return None, None


# ---------------------------------------------------------------------------------------------- report
def machine_info() -> dict:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = "unknown"
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal"):
                    mem = f"{int(line.split()[1]) / 1024 ** 2:.1f} GiB"
    except OSError:
        pass
    versions = {}
    for name in ("numpy", "scipy", "matplotlib", "petsc4py", "slepc4py", "threadpoolctl"):
        try:
            mod = __import__(name)
            versions[name] = getattr(mod, "__version__", "?")
        except Exception:
            versions[name] = "not installed"
    try:
        import slabmodes

        versions["slabmodes"] = slabmodes.__version__
    except Exception:
        pass
    blas = []
    try:
        import threadpoolctl

        for info in threadpoolctl.threadpool_info():
            blas.append(f"{info.get('internal_api')} {info.get('version')} ({info.get('num_threads')} threads)")
    except Exception:
        pass
    try:
        import subprocess

        commit = subprocess.run(["git", "-C", REPO, "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True).stdout.strip()
    except Exception:
        commit = "?"
    return dict(cpu=cpu, cores=os.cpu_count(), memory=mem, python=platform.python_version(),
                platform=platform.platform(), versions=versions, blas=sorted(set(blas)), commit=commit)


def _fmt(x, spec=".2e"):
    if x is None:
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "count differs"
    return format(x, spec)


def _label(r):
    m = r["method"]
    if m in PEERS:
        return m
    return m if r["tol"] is None else f"{m} tol={r['tol']:g}"


def slepc_summary(rows) -> list[str]:
    """Lines of the "slepc against the fastest backend" table: slepc (tol 1e-13) vs the fastest of
    dense / scipy / auto at full accuracy (tol 0), per window and N, from the same run."""
    full = {("dense", None), ("scipy", 0.0), ("auto", 0.0)}
    ok = [r for r in rows if r.get("ok") and "per_window" in r]
    out = ["## slepc against the fastest backend (same run)\n",
           "`slepc` (default tol 1e-13: SLEPc per symmetry sector, each eigenvalue isolated by Sylvester counts "
           "and solved by SLEPc's power method, inverse iteration then Rayleigh-quotient shifts, through a PCSHELL "
           "applying the compiled banded LDL^T; Krylov-Schur for clusters) against the "
           "fastest of `dense`, `scipy` and `auto` at full accuracy (tol 0) at the same N and window; target of "
           "issue 13: at most 1.5×. Errors against the dense reference (N ≤ 300) or the Green's-function poles "
           "(gap window, N ≥ 1000).\n",
           "| window | N | modes | slepc (s) | fastest (s) | which | slepc / fastest | slepc error | fastest error |",
           "| --- | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: |"]
    for w in WINDOWS:
        for n in sorted({r["N"] for r in ok}):
            sl_rows = [r for r in ok if r["method"] == "slepc" and r["tol"] == 1e-13 and r["N"] == n and r["window"] == w]
            peers = [r for r in ok if (r["method"], r["tol"]) in full and r["N"] == n and r["window"] == w]
            if not sl_rows or not peers:
                continue
            a, b = sl_rows[0], min(peers, key=lambda r: r["time_s"])
            ea, _ = solver_error(a["per_window"][w], n)
            eb, _ = solver_error(b["per_window"][w], n)
            out.append(f"| {w} | {n} | {a['per_window'][w]['n_found']} | {a['time_s']:.3g} | {b['time_s']:.3g} | "
                       f"{_label(b)} | **{a['time_s'] / b['time_s']:.2f}** | {_fmt(ea)} | {_fmt(eb)} |")
    out.append("")
    return out


#: Headings of the sections this script writes; every other ``## `` section of BENCHMARKS.md belongs to
#: another script (bench_engine, bench_finite, bench_sweep, bench_complex, ...) and is kept as it is.
OWN_SECTIONS = ("## Window `", "## slepc against", "## Scaling of time", "## Γ̄–X̄ path", "## Thickness control",
                "## Plot", "## Skipped", "## Failures")


def _kept_sections(path_md) -> tuple[list[str], list[str]]:
    """Other scripts' sections of BENCHMARKS.md: ``(## Engine targets, every other one)`` as lists of text."""
    kept = [part for part in split_sections(path_md)[1] if not part.startswith(OWN_SECTIONS)]
    engine = [k for k in kept if k.startswith("## Engine targets")]
    return engine, [k for k in kept if not k.startswith("## Engine targets")]


def write_report(path_md, path_png, results, extras, info, args, started, elapsed, loads):
    rows = [r for r in results if "per_window" in r or not r.get("ok")]
    numpy_time = {r["N"]: r["time_s"] for r in results if r["method"] == "numpy-eigh" and r.get("ok")}
    eigsh_time = {(r["N"], r["window"]): r["time_s"] for r in results if r["method"] == "eigsh" and r.get("ok")}
    L = []
    L.append("# Benchmarks: run time against error\n")
    L.append(f"Generated by `{args.command}` on {started} (UTC), total {elapsed:.0f} s, commit {info['commit']}.\n")
    L.append(f"- Machine: {info['cpu']}, {info['cores']} cores, {info['memory']}; {info['platform']}")
    L.append(f"- Load average (1 min) at start / end: {loads[0]:.2f} / {loads[1]:.2f} (a shared machine: read "
             "ratios between methods measured in the same run, not absolute times)")
    L.append(f"- Python {info['python']}; " + ", ".join(f"{k} {v}" for k, v in info["versions"].items()))
    L.append(f"- BLAS: {'; '.join(info['blas']) or 'unknown'}")
    L.append(f"- Import baseline of a worker process (numpy, scipy, slabmodes): {extras['baseline_mb']:.0f} MB "
             "peak RSS; every case below runs in its own forked process and reports its own peak RSS.\n")
    L.append("Problem: free/free (001) slab of N layers, paper parameters, k∥ = (1.9, 0) π/a; windows "
             + ", ".join(f"`{k}` = {lo}–{hi} kHz" for k, (lo, hi) in WINDOWS.items())
             + ". Time per k∥ includes assembling H(k∥); best of 2–3 repeats (one above 20 s) after a warm-up on 10 layers.\n")
    L.append("Errors are the largest relative frequency difference over the window's modes: `err dense` against "
             "the whole-spectrum dense reference (`scipy.linalg.eigh(driver='evd')`, N ≤ "
             f"{extras['ref_max']}), `err GF` against the semi-infinite surface states (Green's-function poles "
             f"{', '.join(f'{p / 1e3:.9f}' for p in extras['poles_hz'])} kHz; it includes the finite-size shift for "
             "thin slabs). `count differs` means a mode was missed or added. `×numpy` is how many times faster "
             "than numpy.linalg.eigh at the same N; `×eigsh` the same against scipy's eigsh.\n")

    engine_section, other_sections = _kept_sections(path_md)
    L.extend(engine_section)

    # --- main tables, one per window
    for w in WINDOWS:
        L.append(f"## Window `{w}` ({WINDOWS[w][0]}–{WINDOWS[w][1]} kHz)\n")
        L.append("| method | N | modes | time / k∥ (s) | ×numpy | ×eigsh | err dense | err GF | max residual | peak RSS (MB) |")
        L.append("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
        for r in sorted((r for r in rows if r["window"] in (w, "all")), key=lambda r: (r["N"], _label(r))):
            if not r.get("ok"):
                if r["window"] == w:
                    L.append(f"| {_label(r)} | {r['N']} | — | — | — | — | — | — | — | "
                             f"{_fmt((r.get('maxrss_kb') or 0) / 1024, '.0f')} ({r['error']}) |")
                continue
            e = r["per_window"].get(w)
            if e is None:
                continue
            t = r["time_s"]
            xn = numpy_time.get(r["N"])
            xe = eigsh_time.get((r["N"], w))
            L.append(f"| {_label(r)} | {r['N']} | {e['n_found']} | {t:.3g} | {_fmt(xn / t if xn else None, '.3g')} | "
                     f"{_fmt(xe / t if xe else None, '.3g')} | {_fmt(e.get('err_dense'))} | {_fmt(e.get('err_gf'))} | "
                     f"{_fmt(r['residual_max'])} | {r['maxrss_kb'] / 1024:.0f} |")
        L.append("")

    # --- slepc against the fastest other backend
    L.extend(slepc_summary(rows))

    # --- scaling
    L.append("## Scaling of time per k∥ with N (gap window)\n")
    big = sorted({r["N"] for r in rows if r["N"] >= 1000})
    methods = sorted({_label(r) for r in rows if r["window"] == "gap" and r["N"] >= 1000 and r.get("ok")})
    L.append("| method | " + " | ".join(f"N={n:g}" for n in big) + " | exponent (fit) |")
    L.append("| --- | " + " | ".join("---:" for _ in big) + " | ---: |")
    slopes = {}
    for m in methods:
        ts = {r["N"]: r["time_s"] for r in rows if r.get("ok") and r["window"] == "gap" and _label(r) == m}
        ns = [n for n in big if n in ts]
        slope = np.polyfit(np.log(ns), np.log([ts[n] for n in ns]), 1)[0] if len(ns) >= 2 else None
        slopes[m] = slope
        L.append(f"| {m} | " + " | ".join(_fmt(ts.get(n), ".3g") for n in big) + f" | {_fmt(slope, '.2f')} |")
    L.append("")

    # --- path
    p = extras.get("path")
    if p and p.get("ok"):
        n_pts = p["points"]
        t_np_total = p["numpy_per_k"] * n_pts
        L.append(f"## Γ̄–X̄ path, {n_pts} points, N = {extras['path_N']} (backend `{extras['path_backend']}`)\n")
        L.append(f"numpy.linalg.eigh (complex Hermitian, all {6 * extras['path_N']} modes and vectors) was timed on "
                 f"{p['numpy_points']} of the {n_pts} points (every third point with a gap, the last, then every "
                 f"{extras['path_stride']}th, within a {p.get('budget_s', 0):.0f} s budget): {p['numpy_per_k']:.3g} s per k∥, {t_np_total:.1f} s for the whole path by "
                 "extrapolation; frequencies are compared on those points. numpy runs with the default BLAS threads, "
                 "the slabmodes sparse path with 1 BLAS thread.\n")
        L.append("| what | k-points solved | modes per k∥ | slabmodes time | per k∥ | × faster than numpy.linalg.eigh (per k∥) | max relative frequency difference (points compared) |")
        L.append("| --- | ---: | --- | ---: | ---: | ---: | ---: |")
        if p["n_tracked"]:
            per = p["t_tracked"] / p["n_tracked"]
            L.append(f"| **gap tracking**: window = the projected bulk gap around 141 kHz at each k∥ (pulled in by "
                     f"1e-7), surface states with vectors; {p['points'] - p['n_tracked']} points have no gap there "
                     f"(k_x < {p['tracked_k_first']:.3f} π/a) and need no solve | {p['n_tracked']} | "
                     f"{p['tracked_modes'] / p['n_tracked']:.1f} | {p['t_tracked']:.2f} s | {per:.3g} s | "
                     f"**{p['numpy_per_k'] / per:.0f}** | {_fmt(p['max_rel_diff_tracked'])} ({p['n_tracked_compared']}) |")
        per_f = p["t_fixed"] / p["n_fixed"]
        L.append(f"| fixed window {WINDOWS['gap'][0]}–{WINDOWS['gap'][1]} kHz (bulk modes away from X̄), with surface "
                 f"weights (every {extras.get('fixed_stride', 1)}th point, {p.get('budget_s', 0):.0f} s budget) | {p['n_fixed']} | {p['counts_min']}–{p['counts_max']} (mean {p['counts_mean']:.0f}) | "
                 f"{p['t_fixed']:.2f} s | {per_f:.3g} s | {p['numpy_per_k'] / per_f:.1f} | {_fmt(p['max_rel_diff_fixed'])} |")
        ps = extras.get("path_slepc")
        if ps and ps.get("ok"):
            if ps["n_tracked"] and p["n_tracked"]:
                per_s, per_a = ps["t_tracked"] / ps["n_tracked"], p["t_tracked"] / p["n_tracked"]
                L.append(f"| **slepc backend**, gap tracking (same points; {per_s / per_a:.2f}× the `auto` time above) | "
                         f"{ps['n_tracked']} | {ps['tracked_modes'] / ps['n_tracked']:.1f} | {ps['t_tracked']:.2f} s | "
                         f"{per_s:.3g} s | {p['numpy_per_k'] / per_s:.0f} | {_fmt(ps['max_rel_diff_tracked'])} "
                         f"({ps['n_tracked_compared']}, vs scipy eigh) |")
            per_fs = ps["t_fixed"] / ps["n_fixed"]
            L.append(f"| **slepc backend**, fixed window ({per_fs / per_f:.2f}× the `auto` time above) | {ps['n_fixed']} | "
                     f"{ps['counts_min']}–{ps['counts_max']} (mean {ps['counts_mean']:.0f}) | {ps['t_fixed']:.2f} s | "
                     f"{per_fs:.3g} s | {p['numpy_per_k'] / per_fs:.1f} | {_fmt(ps['max_rel_diff_fixed'])} (vs scipy eigh) |")
        elif ps:
            L.append(f"| slepc backend | failed: {ps.get('error')} | | | | | |")
        L.append("")
        ok_track = p["n_tracked"] and p["numpy_per_k"] / (p["t_tracked"] / p["n_tracked"]) >= 100 and \
            (p["max_rel_diff_tracked"] or 0) <= 1e-10
        L.append("Target of the issue: ≥ 100× faster than numpy.linalg.eigh with max relative frequency difference "
                 f"≤ 1e-10. Gap tracking: {'met' if ok_track else 'NOT met'}. The fixed window is "
                 f"{p['numpy_per_k'] / per_f:.0f}× faster: away from X̄ it is full of bulk modes (up to "
                 f"{p['counts_max']}), all of which must be computed.\n")
    elif p:
        L.append(f"## Γ̄–X̄ path\n\nfailed: {p.get('error')}\n")

    # --- thickness
    L.append("## Thickness control (`slabmodes.analysis.choose_thickness`)\n")
    L.append("Error of the surface state nearest 141 kHz at k∥ = (1.9, 0) π/a against the semi-infinite crystal "
             "(Green's-function pole), for the N chosen by the decay-length model (two thin calibration solves, "
             "no check) and for slabs 1–3 layers thinner.\n")
    for t in extras.get("thickness", []):
        if not t.get("ok"):
            L.append(f"- {t['label']}: failed ({t.get('error')})\n")
            continue
        L.append(f"### {t['label']} (reference {t['reference_hz'] / 1e3:.9f} kHz)\n")
        L.append("| target | chosen N | ξ_err (layers) | calibration | err(N) | err(N−1) | err(N−2) | err(N−3) | meets | N−1 fails | time (s) |")
        L.append("| ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | --- | --- | ---: |")
        for row in t["rows"]:
            n, e = row["layers"], row["err"]
            get = lambda m: e.get(str(m))  # noqa: E731
            L.append(f"| {row['target']:.0e} | {n} | {row['xi']:.3f} | {row['calibration']} | {_fmt(get(n))} | "
                     f"{_fmt(get(n - 1))} | {_fmt(get(n - 2))} | {_fmt(get(n - 3))} | "
                     f"{'yes' if get(n) is not None and get(n) <= row['target'] else 'NO'} | "
                     f"{'yes' if get(n - 1) is None or get(n - 1) > row['target'] else 'no'} | {row['seconds']:.2f} |")
        L.append("")
        L.append("Error against N (the thickness-vs-error curve):\n")
        L.append("| N | " + " | ".join(t["curve"].keys()) + " |")
        L.append("| --- | " + " | ".join("---:" for _ in t["curve"]) + " |")
        L.append("| err | " + " | ".join(_fmt(v, ".1e") for v in t["curve"].values()) + " |")
        L.append("")

    L.append("## Plot\n")
    L.append(f"![Pareto plot]({os.path.basename(path_png)})\n")
    L.append("Left: time per k∥ against the solver error (vs dense, or vs the Green's function for N ≥ 100; "
             "errors below 1e-16 are drawn at 1e-16), one marker per method, colour = log10 N. Middle: time "
             "per k∥ against N in the gap window. Right: surface-state error against thickness (Green's-function "
             "reference) with the thickness chosen for each target.\n")
    if extras.get("skipped"):
        L.append("## Skipped (time budget)\n")
        L.append(", ".join(f"{_label(c)} N={c['N']} {c['window']}" for c in extras["skipped"]) + "\n")
    failed = [r for r in results if not r.get("ok")]
    if failed:
        L.append("## Failures\n")
        for r in failed:
            L.append(f"- {_label(r)}, N={r['N']}, window {r['window']}: {r['error']}")
        L.append("")
    L.extend(other_sections)
    write_bytes(path_md, ("\n".join(L) + "\n").encode())
    plot(path_png, rows, extras, slopes)


def plot(path_png, rows, extras, slopes):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    markers = {"dense": "s", "scipy": "o", "slepc": "^", "auto": "D", "numpy-eigh": "X", "scipy-eigh": "P",
               "eigsh": "v"}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    cmap = plt.get_cmap("viridis")
    sizes = sorted({r["N"] for r in rows})
    lognorm = matplotlib.colors.Normalize(vmin=math.log10(min(sizes)), vmax=math.log10(max(sizes)))
    for m, mk in markers.items():
        xs, ys, cs = [], [], []
        for r in rows:
            if r.get("ok") and r["method"] == m:
                for w, e in r["per_window"].items():
                    err, _ = solver_error(e, r["N"])
                    if err is None or not math.isfinite(err):
                        continue
                    xs.append(max(err, 1e-16))
                    ys.append(r["time_s"])
                    cs.append(math.log10(r["N"]))
        if xs:
            ax.scatter(xs, ys, marker=mk, c=cs, cmap=cmap, norm=lognorm, s=36, edgecolors="k", linewidths=0.4,
                       label=METHOD_LABEL.get(m, f"slabmodes {m}"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("max relative frequency error")
    ax.set_ylabel("time per k∥ (s)")
    ax.set_title("time vs error (all N, windows, tolerances)")
    ax.legend(fontsize=6.5, loc="best", framealpha=0.6)
    sm = plt.cm.ScalarMappable(norm=lognorm, cmap=cmap)
    fig.colorbar(sm, ax=ax, label="log10 N")
    ax = axes[1]
    for m, mk in markers.items():
        pts = sorted((r["N"], r["time_s"]) for r in rows if r.get("ok") and r["method"] == m and r["window"] in ("gap", "all")
                     and r.get("tol") in (None, 0.0, 1e-13))
        if pts:
            ax.loglog(*zip(*pts), marker=mk, label=m, lw=1)
    ax.set_xlabel("layers N")
    ax.set_ylabel("time per k∥ (s)")
    ax.set_title(f"gap window {WINDOWS['gap'][0]}–{WINDOWS['gap'][1]} kHz (numpy: whole spectrum)")
    ax.legend(fontsize=7)
    ax = axes[2]
    for t in extras.get("thickness", []):
        if not t.get("ok"):
            continue
        curve = sorted((int(n), v) for n, v in t["curve"].items() if v is not None and v > 0)
        line, = ax.semilogy(*zip(*curve), marker=".", label=t["label"])
        for row in t["rows"]:
            e = row["err"].get(str(row["layers"]))
            if e:
                ax.plot(row["layers"], e, "o", mfc="none", color=line.get_color(), ms=9)
                ax.axhline(row["target"], color="0.85", lw=0.6, zorder=0)
    ax.set_xlabel("layers N")
    ax.set_ylabel("relative error of the 141 kHz surface state")
    ax.set_title("thickness vs error (circles: chosen N per target)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path_png + ".tmp.png", dpi=80)
    plt.close(fig)
    os.replace(path_png + ".tmp.png", path_png)


# ---------------------------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small grid for development (~2 min)")
    ap.add_argument("--out", default=None, help="markdown output (default BENCHMARKS.md at the repo root; "
                    "/tmp/BENCHMARKS-quick.md with --quick)")
    ap.add_argument("--png", default=None, help="plot output (default benchmarks.png next to --out)")
    ap.add_argument("--json", default=None, help="also dump the raw results here")
    ap.add_argument("--max-seconds", type=float, default=None,
                    help="time budget: later (lower-priority) cases are skipped and listed (default 780, quick 600)")
    ap.add_argument("--commit", default=None, help="commit to report (when running from an exported tree)")
    ap.add_argument("--from-json", default=None, help="only re-render the report from a --json dump")
    ap.add_argument("--backends", nargs="*", default=None, help="subset of slabmodes backends")
    ap.add_argument("--repeats", type=int, default=3, help="most timed repeats of a cheap case (default 3; "
                    "more on a loaded machine, where the best of 3 is still noisy)")
    args = ap.parse_args(argv)
    args.command = "benchmarks/bench.py" + (" --quick" if args.quick else "")
    out = args.out or (os.path.join("/tmp", "BENCHMARKS-quick.md") if args.quick else os.path.join(REPO, "BENCHMARKS.md"))
    png = args.png or os.path.join(os.path.dirname(os.path.abspath(out)), "benchmarks.png")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    if args.from_json:
        # Re-render the report from a saved run (no measuring).
        with open(args.from_json) as fh:
            d = json.load(fh)
        args.command = d["command"]
        write_report(out, png, d["results"], d["extras"], d["info"], args, d["started"], d["elapsed"], d["loads"])
        return 0
    grid = plan(args.quick)
    from slabmodes.solvers import BACKENDS

    backends = args.backends or sorted(BACKENDS)
    started = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M")
    load0 = os.getloadavg()[0]
    t_start = time.perf_counter()
    info = machine_info()
    if args.commit:
        info["commit"] = args.commit
    log = lambda *a: print(*a, file=sys.stderr, flush=True)  # noqa: E731

    extras = dict(ref_max=grid["ref_max"], path_N=200, path_stride=grid["path_stride"], path_backend="auto",
                  fixed_stride=grid["fixed_stride"])
    extras["path_slepc_wanted"] = "slepc" in backends
    extras["baseline_mb"] = in_child(run_reference, dict(kind="baseline"), 60)["maxrss_kb"] / 1024
    gf = in_child(run_reference, dict(kind="greens"), 120)
    poles = np.array(gf["poles_hz"]) if gf.get("ok") else None
    extras["poles_hz"] = [] if poles is None else poles.tolist()
    refs, counts = {}, {}
    for n in grid["sizes"]:
        if n <= grid["ref_max"]:
            r = in_child(run_reference, dict(kind="dense", N=n), grid["timeout"])
            if r.get("ok"):
                refs[n] = np.array(r["frequencies_hz"])
                for w, (lo, hi) in WINDOWS.items():
                    counts[(n, w)] = int(np.sum((refs[n] > lo * 1e3) & (refs[n] <= hi * 1e3)))
                continue
        r = in_child(run_reference, dict(kind="count", N=n), grid["timeout"])
        for w in WINDOWS:
            counts[(n, w)] = r.get(w)
    log(f"references done in {time.perf_counter() - t_start:.0f} s")

    results, skipped = [], []
    todo = cases(grid, backends)
    budget = args.max_seconds if args.max_seconds is not None else grid["max_seconds"]
    side_jobs_done = False
    for i, case in enumerate(todo):
        if not side_jobs_done and (case["window"] not in ("gap", "all") or case["tol"] != BACKEND_TOLERANCES.get(
                case["method"], [None])[0]):
            side_jobs(extras, grid, log, t_start)
            side_jobs_done = True
        if time.perf_counter() - t_start > budget:
            skipped.append(case)
            continue
        if case["method"] == "eigsh":
            case["count"] = counts.get((case["N"], case["window"]))
            if case["count"] is None or case["count"] >= 6 * case["N"] - 1:
                continue
        r = in_child(run_case, dict(case, repeats=args.repeats), grid["timeout"])
        r.update(case)
        results.append(r)
        log(f"[{i + 1}/{len(todo)}] {_label(r):22s} N={case['N']:<6d} {case['window']:5s} "
            + (f"{r['time_s']:.3g} s" if r.get("ok") else r["error"]) + f"  (wall {r['wall_s']:.1f} s)")
    if not side_jobs_done:
        side_jobs(extras, grid, log, t_start)
    evaluate(results, refs, counts, poles)
    extras["skipped"] = skipped
    elapsed = time.perf_counter() - t_start
    loads = (load0, os.getloadavg()[0])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(results=results, extras=extras, info=info, started=started, elapsed=elapsed,
                           loads=loads, command=args.command), fh, default=float)
    write_report(out, png, results, extras, info, args, started, elapsed, loads)
    log(f"wrote {out} and {png} in {elapsed:.0f} s")
    return 0


def side_jobs(extras, grid, log, t_start):
    """The Γ̄–X̄ path comparison and the thickness control (run once the main gap-window cases are done)."""
    extras["path"] = in_child(run_reference, dict(kind="path", N=extras["path_N"], points=grid["path_points"],
                                                  stride=grid["path_stride"], backend=extras["path_backend"],
                                                  fixed_stride=grid["fixed_stride"], budget_s=grid["path_budget_s"]),
                              900.0)
    log(f"path: {extras['path'].get('error') or 'done'}")
    if extras.get("path_slepc_wanted"):  # the same path by the slepc backend (its errors against dense)
        extras["path_slepc"] = in_child(run_reference, dict(kind="path", N=extras["path_N"], points=grid["path_points"],
                                                            stride=grid["path_stride"], backend="slepc", peer=False,
                                                            fixed_stride=grid["fixed_stride"],
                                                            budget_s=grid["path_budget_s"]), 900.0)
        log(f"slepc path: {extras['path_slepc'].get('error') or 'done'}")
    targets = [1e-4, 1e-6, 1e-8, 1e-10, 1e-12]
    extras["thickness"] = []
    for label, top, bottom in (("free/free", "free", "free"), ("free top / fixed bottom", "free", "fixed")):
        t = in_child(run_reference, dict(kind="thickness", k=list(K_GAP), f_hz=141e3, top=top, bottom=bottom,
                                         targets=targets, curve=list(range(4, 44, 2))), 300.0)
        t["label"] = label
        extras["thickness"].append(t)
    log(f"thickness done at {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    sys.exit(main())

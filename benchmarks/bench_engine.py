"""The solver engine's speed targets, each against its peer measured in the same run, with errors against dense.

    .venv/bin/python benchmarks/bench_engine.py            # all cases; writes the "## Engine targets" section
    .venv/bin/python benchmarks/bench_engine.py --quick    # fewer k-points and a 2e4-layer thick case (smoke run)

Cases (paper parameters, free/free (001) slab, window 138.5-145.4 kHz unless said):

A. fixed gap window, N = 200, 201 k∥ on Γ̄-X̄, with vectors, against complex ``numpy.linalg.eigh``
   (the whole spectrum of the 1200 x 1200 Hermitian matrix, sampled every 10th k∥ and scaled) and
   against LAPACK ``dsbevx`` (``scipy.linalg.eig_banded(select='v')`` on the real mass-scaled matrix
   after reverse Cuthill-McKee, with vectors, at the same sampled k∥);
B. tracking the local projected gap: at each k∥ where the projected bulk gap around 141 kHz is
   open, the window is that gap (the projection's time is reported apart);
C. N = 1e5, batch of 8 k∥ in k_x = 1.9-2.0 (in a fresh process), one ``slabmodes slab`` process
   (start-up included), peak memory, and scipy ``eigsh`` + ``splu`` as the peer;
D. the whole spectrum (band diagram, no window) at N = 200, 201 k∥, against ``numpy.linalg.eigh``.

The section it writes replaces an earlier one in BENCHMARKS.md and leaves every other section alone.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

from _harness import REPO, best_of, machine, timed, write_section  # noqa: E402 - benchmarks/ is on sys.path

WINDOW = (138.5, 145.4)
GF_POLES_KHZ = np.array([140.955828646, 140.955828646, 141.182382804, 141.182382804])
SECTION = "## Engine targets"
#: Timed runs of each slabmodes case (the best is reported); the numpy peer is a mean over its samples.
REPEATS = 3


def _eigh_reference(slab, k, window_khz=None):
    """Complex Hermitian mass-scaled matrix, all modes and vectors: the physicist's first code."""
    sq = 1.0 / np.sqrt(slab.mass_diagonal)
    Kp = slab.stiffness(k, gauge="physical").toarray()
    H = sq[:, None] * Kp * sq[None, :]
    dt, _, (lam, _) = timed(np.linalg.eigh, H)
    f = np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)
    if window_khz is not None:
        f = f[(f > window_khz[0] * 1e3) & (f <= window_khz[1] * 1e3)]
    return dt, f


def _dsbevx_reference(slab, k, window_khz):
    """LAPACK ``dsbevx`` (``scipy.linalg.eig_banded(select='v')``) on the real mass-scaled H(k∥) after
    reverse Cuthill-McKee, with vectors: the peer of a user who knows the slab is banded."""
    import scipy.linalg as sl
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    t0 = time.perf_counter()
    H = slab.mass_scaled(k).tocsr()
    p = reverse_cuthill_mckee(H, symmetric_mode=True)
    A = H[p][:, p].tocoo()
    lower = A.row >= A.col
    kd = int((A.row - A.col)[lower].max())
    ab = np.zeros((kd + 1, H.shape[0]))
    ab[(A.row - A.col)[lower], A.col[lower]] = A.data[lower]
    lo, hi = (2e3 * np.pi * np.asarray(window_khz)) ** 2
    lam, _ = sl.eig_banded(ab, lower=True, select="v", select_range=(lo, hi), check_finite=False)
    dt = time.perf_counter() - t0
    return dt, np.sqrt(lam) / (2 * np.pi), kd


def _rel(got, ref):
    if len(got) != len(ref):
        return np.inf
    return float(np.abs(got / ref - 1).max()) if len(ref) else 0.0


def case_fixed_window(n_layers, n_points, stride):
    from slabmodes.assembly import Slab
    from slabmodes.lattice import surface_path
    from slabmodes.solvers import solve_path

    slab = Slab(n_layers).finalized()
    path = surface_path("Γ̄-X̄", n_points=n_points)
    solve_path(slab, path.k_pi_over_a[:3], WINDOW, comm=None)  # warm-up (compiled kernels, caches)
    # best of REPEATS: this shared machine's speed wanders by 20-30 %
    t_path, bands = best_of(lambda: solve_path(slab, path, WINDOW, comm=None), REPEATS)
    t_ref, t_band, err, err_band, kd = [], [], 0.0, 0.0, 0
    for i in range(0, n_points, stride):
        dt, f = _eigh_reference(slab, path.k_pi_over_a[i], WINDOW)
        t_ref.append(dt)
        err = max(err, _rel(bands.at(i), f))
        dt, f_band, kd = _dsbevx_reference(slab, path.k_pi_over_a[i], WINDOW)
        t_band.append(dt)
        err_band = max(err_band, _rel(f_band, f))
    per_k_ref = float(np.mean(t_ref))
    per_k_band = float(np.mean(t_band))
    counts = np.asarray(bands.certified_counts)
    return {"layers": n_layers, "k_points": n_points, "seconds": t_path, "per_k_ms": 1e3 * t_path / n_points,
            "eigh_per_k_ms": 1e3 * per_k_ref, "speedup": per_k_ref * n_points / t_path,
            "dsbevx_per_k_ms": 1e3 * per_k_band, "speedup_vs_dsbevx": per_k_band * n_points / t_path,
            "dsbevx_half_bandwidth": kd, "dsbevx_max_rel_error": err_band, "max_rel_error": err,
            "modes": int(counts.sum()), "modes_per_k": float(counts.mean()),
            "max_residual": float(bands.residuals.max()), "eigh_samples": len(t_ref)}


def case_local_gap(n_layers, n_points, stride):
    from slabmodes.analysis.projected import projected_bands
    from slabmodes.assembly import Slab
    from slabmodes.lattice import surface_path
    from slabmodes.solvers import solve

    slab = Slab(n_layers).finalized()
    path = surface_path("Γ̄-X̄", n_points=n_points)
    t0 = time.perf_counter()
    windows = {}
    for i, k in enumerate(path.k_pi_over_a):
        for g in projected_bands(slab.model, k).gaps:
            if np.isfinite(g.upper_hz) and g.lower_hz > 0 and g.lower_hz < 145.4e3 and g.upper_hz > 138.5e3:
                windows[i] = (g.lower_hz / 1e3, g.upper_hz / 1e3)
    t_gaps = time.perf_counter() - t0
    idx = sorted(windows)
    solve(slab, path.k_pi_over_a[idx[0]], windows[idx[0]])  # warm-up
    t_solve, found = best_of(lambda: {i: solve(slab, path.k_pi_over_a[i], windows[i]) for i in idx}, REPEATS)
    t_ref, err = [], 0.0
    for i in idx[::max(1, stride // 2)]:
        dt, f = _eigh_reference(slab, path.k_pi_over_a[i], windows[i])
        t_ref.append(dt)
        err = max(err, _rel(found[i].frequencies_hz, f))
    per_k_ref = float(np.mean(t_ref))
    n = len(idx)
    return {"layers": n_layers, "k_points_open": n, "k_points": n_points, "seconds": t_solve,
            "per_k_ms": 1e3 * t_solve / n, "projection_seconds": t_gaps, "eigh_per_k_ms": 1e3 * per_k_ref,
            "speedup": per_k_ref * n / t_solve, "speedup_with_projection": per_k_ref * n / (t_solve + t_gaps * n / n_points),
            "max_rel_error": err, "modes": int(sum(len(m) for m in found.values())),
            "max_residual": float(max((m.residuals.max() for m in found.values() if len(m)), default=0.0))}


def _thick_child(n_layers):
    """In a fresh process: a batch of 8 k∥ at N layers, peak RSS (run with --thick-child)."""
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve_path

    slab = Slab(n_layers).finalized()
    k = np.column_stack([np.linspace(1.9, 2.0, 8), np.zeros(8)])
    solve_path(slab, k[:1], WINDOW, comm=None)  # warm-up (kernel cache load)
    dt, bands = best_of(lambda: solve_path(slab, k, WINDOW, comm=None), REPEATS)
    f = bands.at(0) / 1e3
    return {"per_k_s": dt / 8, "counts": [int(c) for c in bands.certified_counts],
            "err_gf": float(np.abs(f / GF_POLES_KHZ - 1).max()) if len(f) == 4 else None,
            "max_residual": float(bands.residuals.max()),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def _eigsh_child(n_layers):
    import scipy.sparse.linalg as spla

    from slabmodes.assembly import Slab

    slab = Slab(n_layers).finalized()
    t0 = time.perf_counter()
    H = slab.mass_scaled(np.array([1.9, 0.0])).tocsc()
    sigma = (2 * np.pi * 141.9e3) ** 2
    w = spla.eigsh(H, k=4, sigma=sigma, which="LM")[0]
    return {"seconds": time.perf_counter() - t0, "frequencies_khz": sorted((np.sqrt(w) / 2 / np.pi / 1e3).tolist())}


def _in_child(flag, n_layers):
    out = subprocess.run([sys.executable, os.path.abspath(__file__), flag, str(n_layers)], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


#: Timed runs of the one-process case (the best is reported, every run listed).
PROCESS_RUNS = 5


def case_thick(n_layers):
    thick = _in_child("--thick-child", n_layers)
    peer = _in_child("--eigsh-child", n_layers)
    cli = os.path.join(os.path.dirname(sys.executable), "slabmodes")
    # As a user runs it: Python may write its bytecode (a sandbox's PYTHONDONTWRITEBYTECODE=1 would make
    # every process recompile the package, ~0.1 s); the first, untimed run writes it.
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    command = ["/usr/bin/time", "-f", "%M", cli, "slab", "--layers", str(n_layers), "--k", "1.9", "0",
               "--window", "138.5", "145.4", "--json"]
    subprocess.run(command, capture_output=True, text=True, check=True, env=env)
    walls, rss = [], []
    for _ in range(PROCESS_RUNS):
        t0 = time.perf_counter()
        out = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
        walls.append(time.perf_counter() - t0)
        rss.append(int(out.stderr.strip().splitlines()[-1]) / 1024)
        modes = json.loads(out.stdout)["modes"]
    f = np.array([m["frequency_khz"] for m in modes])
    return {"layers": n_layers, **thick, "eigsh_s": peer["seconds"], "speedup_vs_eigsh": peer["seconds"] / thick["per_k_s"],
            "process_s": min(walls), "process_runs_s": walls, "process_peak_rss_mb": max(rss),
            "process_err_gf": float(np.abs(f / GF_POLES_KHZ - 1).max()) if len(f) == 4 else None}


def case_full(n_layers, n_points, stride):
    from slabmodes.assembly import Slab
    from slabmodes.lattice import surface_path
    from slabmodes.solvers import solve_path

    slab = Slab(n_layers).finalized()
    path = surface_path("Γ̄-X̄", n_points=n_points)
    solve_path(slab, path.k_pi_over_a[:2], None, comm=None)
    t_path, _, bands = timed(solve_path, slab, path, None, comm=None)
    t_ref, err = [], 0.0
    for i in range(0, n_points, stride):
        dt, f = _eigh_reference(slab, path.k_pi_over_a[i])
        t_ref.append(dt)
        got, keep = bands.at(i), np.abs(f) > 1.0  # relative error of the non-zero modes
        err = max(err, _rel(got[keep], f[keep]))
    per_k_ref = float(np.mean(t_ref))
    return {"layers": n_layers, "k_points": n_points, "seconds": t_path, "per_k_ms": 1e3 * t_path / n_points,
            "eigh_per_k_ms": 1e3 * per_k_ref, "speedup": per_k_ref * n_points / t_path, "max_rel_error": err,
            "max_residual": float(bands.residuals.max())}


def floors(a, c):
    """Flop floors: one banded LDL^T + one solve of the mode's sector per returned mode, and the vectors."""
    kd, sector = 5, 3 * a["layers"] // 2  # Γ̄-X̄, free/free: 4 sectors of 3N/2 DOF, half-bandwidth 5
    per_mode = sector * kd * kd + 4 * sector * kd  # LDL^T (n kd^2) + solve and product (4 n kd)
    fa = a["modes_per_k"] * per_mode
    sector_c = 3 * c["layers"] // 2
    fc = 4 * (sector_c * kd * kd + 4 * sector_c * kd)
    return {"fixed_flops_per_k": fa, "fixed_floor_ms_at_1gflops": fa / 1e6, "thick_flops_per_k": fc,
            "thick_floor_ms_at_1gflops": fc / 1e6, "thick_vector_mb": 4 * 6 * c["layers"] * 16 / 1e6}


def _load_caveat(info, a) -> str:
    """A warning when the machine was busier than its cores: the peers' multi-threaded BLAS then slows
    down far more than slabmodes' single-threaded kernels, so the ratios overstate the quiet ones."""
    if max(info["load"]) <= (os.cpu_count() or 1):
        return ""
    return (f" **The load exceeded the {os.cpu_count()} cores during this run**: `numpy.linalg.eigh` took "
            f"{a['eigh_per_k_ms'] / 1e3:.1f} s per k∥ (about 1 s on a quiet machine) while the slabmodes path "
            f"took {a['per_k_ms']:.1f} ms per k∥: the peers (multi-threaded BLAS on oversubscribed cores) "
            "slowed down more than slabmodes' single-threaded kernels, so these ratios overstate the quiet ones; "
            "the absolute times are upper bounds.")


def report(r, info):
    a, b, c, d, fl = r["fixed"], r["local_gap"], r["thick"], r["full"], r["floors"]
    lines = [SECTION, "",
             f"Generated by `benchmarks/bench_engine.py` on {info['date']} (UTC); load average (1 min) at start / end "
             f"{info['load'][0]:.2f} / {info['load'][1]:.2f} on {info['cpu']}, {os.cpu_count()} cores. Every ratio is "
             "against the peer measured in the same run (complex `numpy.linalg.eigh` of the 6N x 6N Hermitian "
             "matrix with vectors, 2 BLAS threads, sampled k∥ scaled to the path); errors are the largest "
             "relative frequency difference against that dense reference (count mismatches would show as inf). "
             f"slabmodes times are the best of {REPEATS} runs (cases A, B and the batch of C: this machine's speed wanders by "
             "20-30 % between runs), the peer's a mean over its sampled k∥." + _load_caveat(info, a),
             "", "| case | slabmodes | peer | ratio | target | error | max residual |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
             f"| A. gap window 138.5–145.4 kHz, N = {a['layers']}, {a['k_points']} k∥ Γ̄–X̄, vectors ({a['modes']} modes, "
             f"{a['modes_per_k']:.1f} per k∥) | {a['seconds']:.2f} s ({a['per_k_ms']:.1f} ms/k∥) | "
             f"{a['eigh_per_k_ms']:.0f} ms/k∥ | **{a['speedup']:.0f}×** | 100× | {a['max_rel_error']:.1e} | {a['max_residual']:.1e} |",
             f"| A'. the same against LAPACK `dsbevx` (`eig_banded(select='v')`, real mass-scaled H after reverse "
             f"Cuthill–McKee, half-bandwidth {a['dsbevx_half_bandwidth']}, with vectors) | {a['seconds']:.2f} s | "
             f"{a['dsbevx_per_k_ms']:.0f} ms/k∥ | **{a['speedup_vs_dsbevx']:.0f}×** | 50× | "
             f"{a['dsbevx_max_rel_error']:.1e} (dsbevx vs eigh) | |",
             f"| B. local projected gap, N = {b['layers']}, the {b['k_points_open']} of {b['k_points']} k∥ where it is open "
             f"({b['modes']} modes) | {b['seconds']:.3f} s ({b['per_k_ms']:.2f} ms/k∥) | {b['eigh_per_k_ms']:.0f} ms/k∥ | "
             f"**{b['speedup']:.0f}×** ({b['speedup_with_projection']:.0f}× with the projection, "
             f"{1e3 * b['projection_seconds'] / b['k_points']:.1f} ms/k∥) | 500× | {b['max_rel_error']:.1e} | {b['max_residual']:.1e} |",
             f"| C. N = {c['layers']:.0e} gap window, batch of 8 k∥ | {c['per_k_s']:.3f} s/k∥, peak RSS {c['peak_rss_mb']:.0f} MB | "
             f"eigsh+splu {c['eigsh_s']:.2f} s | **{c['speedup_vs_eigsh']:.0f}×** | ≤ 0.3 s/k∥ | "
             f"{c['err_gf']:.1e} vs GF poles | {c['max_residual']:.1e} |",
             f"| C. one `slabmodes slab --layers {c['layers']} --json` process, start-up included | {c['process_s']:.2f} s "
             f"(runs {', '.join(f'{x:.2f}' for x in c['process_runs_s'])}), peak RSS {c['process_peak_rss_mb']:.0f} MB | | | ≤ 0.6 s | "
             f"{c['process_err_gf']:.1e} vs GF poles | |",
             f"| D. whole spectrum, N = {d['layers']}, {d['k_points']} k∥, vectors and surface weights | {d['seconds']:.1f} s "
             f"({d['per_k_ms']:.0f} ms/k∥) | {d['eigh_per_k_ms']:.0f} ms/k∥ | **{d['speedup']:.1f}×** | 10× | "
             f"{d['max_rel_error']:.1e} | {d['max_residual']:.1e} |", "",
             "Floors (flops of the work itself, not of the method): A needs per mode at least one banded LDL^T and "
             f"one solve of its 300-DOF sector, about {fl['fixed_flops_per_k'] / 1e6:.2f} Mflop per k∥ "
             f"({fl['fixed_floor_ms_at_1gflops']:.2f} ms at 1 Gflop/s, the rate of these short band loops): the "
             f"measured {a['per_k_ms']:.1f} ms/k∥ is {a['per_k_ms'] / fl['fixed_floor_ms_at_1gflops']:.0f}× that floor "
             "(the safeguarded Rayleigh-quotient iteration takes about 3.6 factorizations per mode, plus the per-k∥ Python "
             f"work of assembly, inertia and surface weights). C needs four {3 * c['layers'] // 2}-DOF factorizations "
             f"({fl['thick_flops_per_k'] / 1e6:.0f} Mflop, {fl['thick_floor_ms_at_1gflops']:.0f} ms) and writes "
             f"{fl['thick_vector_mb']:.0f} MB of complex vectors; the measured {1e3 * c['per_k_s']:.0f} ms is "
             f"{1e3 * c['per_k_s'] / fl['thick_floor_ms_at_1gflops']:.0f}× that floor (two certifying counts per sector: "
             "the pairs themselves come from the first 64 layers of each sector, accepted on their whole-sector "
             "residuals; then block tables, sector set-up and the complex physical-gauge vectors). The one process "
             "adds start-up (Python, numpy, scipy.linalg and the package: about 0.2 s) and the classification "
             "(cluster rotations, localization, projected bulk, Zak phases, Green's-function persistence). "
             "Method: mirror sectors × layer-reversal fold (4 sectors on Γ̄–X̄ with equal terminations), each "
             "solved by compiled Sturm bisection + safeguarded Rayleigh-quotient iteration (C, `_ckernels.c`, built at "
             "install; LAPACK per sector where no C compiler was), counts "
             "certified by block LDL^T inertia per sector (they must add up to the whole matrix's count).", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(REPO / "BENCHMARKS.md"))
    ap.add_argument("--json", default=None)
    ap.add_argument("--load-note", default="", help="said after the CPU (e.g. who else shares the machine)")
    ap.add_argument("--thick-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--eigsh-child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.thick_child:
        print(json.dumps(_thick_child(args.thick_child)))
        return 0
    if args.eigsh_child:
        print(json.dumps(_eigsh_child(args.eigsh_child)))
        return 0
    n_points, stride, thick = (41, 10, 20000) if args.quick else (201, 10, 100000)
    load0 = os.getloadavg()[0]
    r = {"fixed": case_fixed_window(200, n_points, stride), "local_gap": case_local_gap(200, n_points, stride),
         "thick": case_thick(thick), "full": case_full(200, n_points, 2 * stride)}
    r["floors"] = floors(r["fixed"], r["thick"])
    run = machine()
    info = {"date": run["date"], "load": (load0, os.getloadavg()[0]), "cpu": run["cpu"]}
    if args.load_note:
        info["cpu"] += f" ({args.load_note})"
    section = report(r, info)
    print(section)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({**r, "info": info}, fh, indent=1, default=float)
    if not args.quick:
        write_section(SECTION, section, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

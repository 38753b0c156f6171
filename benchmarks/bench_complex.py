"""Complex Hermitian solves (the (111) slab, the (001) slab in its physical gauge) against the real case and eigh.

    .venv/bin/python benchmarks/bench_complex.py            # N = 200 and 1e4 (and 1e5 counts); writes the section
    .venv/bin/python benchmarks/bench_complex.py --quick    # N = 200 and 2000 only, prints, writes nothing
    .venv/bin/python benchmarks/bench_complex.py --big      # also the 1e5-layer gap window

Every timed row is the best of ``REPEATS`` runs, measured in the same process as its peers:

* ``(001) real``: the real-gauge (001) slab, backend ``auto`` (the compiled sector engine; the
  whole spectrum: sectors + LAPACK), the lead's fast path;
* ``(001) real, same algorithm``: the real-gauge slab on the path the complex matrix takes
  (scipy ``method="inverse"``: inertia multisection + block inverse iteration on the typed cyclic
  reduction; whole spectrum: dense LAPACK ``dsyevr`` on the whole matrix);
* ``(001) complex gauge``: the same slab in its physical gauge (complex Hermitian, the same
  spectrum), backend ``auto``, the like-for-like complex/real ratio;
* ``(111)``: the (111) slab at a k∥ off the mirror lines (complex in every gauge), backend ``auto``,
  and on the line k_y = 0, where ``solvers._gauged`` solves it in its real gauge;
* ``numpy.linalg.eigh``: the complex Hermitian matrix, all eigenpairs (at N = 1e4 extrapolated
  as n^3 from measured sizes: a 6e4 x 6e4 complex matrix is 58 GB).

Errors: the complex-gauge frequencies against the real-gauge dense LAPACK solve (N = 200) or the
real-gauge sector engine (N = 1e4, certified there by its own counts); the (111) frequencies against
dense ``zheevr`` at N = 200.  Certified counts: block LDL^H (complex) against block LDL^T (real).
The section "## Complex Hermitian (111)" of BENCHMARKS.md is replaced, every other section left alone.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

from _harness import best_of, rounds, write_section  # noqa: E402 - benchmarks/ is on sys.path
from slabmodes._testing import PhysicalGauge  # noqa: E402 - the same view the tests use
SECTION = "## Complex Hermitian (111)"
REPEATS = 3
#: (001): the paper's window and k∥ (4 surface modes in the projected gap); (111): the topological
#: surface pair near 141 kHz (README table) at a k∥ off every mirror line (no real gauge there).
K_001 = (1.9, 0.0)
WINDOW = (138.5, 145.4)
K_111 = (1.81, 0.065)
WINDOW_111 = (134.0, 142.5)
#: The same pair on the mirror line Γ̄-K̄ (k_y = 0), where a per-bead gauge makes the (111) slab real.
K_111_LINE = (1.81, 0.0)


def rel(got, ref) -> float:
    got, ref = np.asarray(got), np.asarray(ref)
    if len(got) != len(ref):
        return float("inf")
    return float(np.abs(got - ref).max() / np.abs(ref).max()) if len(ref) else 0.0


def eigh_seconds(H_dense) -> float:
    t0 = time.perf_counter()
    np.linalg.eigh(H_dense)
    return time.perf_counter() - t0


def eigh_extrapolated(slab_c, k, n_target, sizes=(100, 200)):
    """numpy eigh of the complex matrix at ``sizes`` layers, scaled as n^3 to ``n_target`` DOF (best of 2)."""
    from slabmodes.assembly import Slab

    per = []
    for L in sizes:
        s = PhysicalGauge(Slab(L).finalized())
        H = s.mass_scaled(k).toarray()
        t = min(eigh_seconds(H) for _ in range(2))
        per.append(t / (6 * L) ** 3)
    return float(np.mean(per)) * n_target ** 3


def gap_rows(N, reference_dense: bool):
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve

    real = Slab(N).finalized()
    cplx = PhysicalGauge(real)
    s111 = Slab(N, surface="111").finalized()
    rows = []
    probe = solve(cplx, K_001, WINDOW)
    method = "inverse" if "inverse iteration" in probe.info.get("method", "") else "arpack"
    (t_real, m_real), (t_same, m_same), (t_c, m_c), (t_111, m_111) = rounds([
        lambda: solve(real, K_001, WINDOW), lambda: solve(real, K_001, WINDOW, backend="scipy", method=method),
        lambda: solve(cplx, K_001, WINDOW), lambda: solve(s111, K_111, WINDOW_111)])
    (t_line, m_line), = rounds([lambda: solve(s111, K_111_LINE, WINDOW_111)])
    ref = solve(real, K_001, WINDOW, backend="dense") if reference_dense else m_real
    ref_111 = solve(s111, K_111, WINDOW_111, backend="dense") if reference_dense else None
    if reference_dense:
        H = cplx.mass_scaled(np.array(K_001)).toarray()
        t_eigh = min(eigh_seconds(H) for _ in range(REPEATS))
        eigh_note = "measured"
    else:
        t_eigh = eigh_extrapolated(cplx, np.array(K_001), 6 * N)
        eigh_note = "extrapolated n^3 from N = 100, 200"
    rows.append(("(001) real, auto (sector engine)", t_real, m_real, rel(m_real.frequencies_hz, ref.frequencies_hz)))
    rows.append((f"(001) real, same algorithm as complex (scipy {method})", t_same, m_same,
                 rel(m_same.frequencies_hz, ref.frequencies_hz)))
    rows.append(("(001) complex physical gauge, auto", t_c, m_c, rel(m_c.frequencies_hz, ref.frequencies_hz)))
    rows.append((f"(111) k∥ = {K_111}, {WINDOW_111[0]}-{WINDOW_111[1]} kHz, auto", t_111, m_111,
                 rel(m_111.frequencies_hz, ref_111.frequencies_hz) if ref_111 is not None else float("nan")))
    rows.append((f"(111) k∥ = {K_111_LINE} (mirror line: solved in its real gauge), auto", t_line, m_line,
                 rel(m_line.frequencies_hz, solve(s111, K_111_LINE, WINDOW_111, backend="dense").frequencies_hz)
                 if reference_dense else float("nan")))
    return rows, t_eigh, eigh_note


def full_rows(N):
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve

    real = Slab(N).finalized()
    cplx = PhysicalGauge(real)
    s111 = Slab(N, surface="111").finalized()
    ref = solve(real, K_001, None, backend="dense")
    H = cplx.mass_scaled(np.array(K_001)).toarray()
    (t_real, m_real), (t_same, m_same), (t_c, m_c), (t_111, m_111), (t_eigh, _) = rounds([
        lambda: solve(real, K_001, None), lambda: solve(real, K_001, None, backend="dense"),
        lambda: solve(cplx, K_001, None), lambda: solve(s111, K_111, None), lambda: np.linalg.eigh(H)])
    return [("(001) real, auto (sectors + LAPACK)", t_real, m_real, rel(m_real.frequencies_hz, ref.frequencies_hz)),
            ("(001) real, dense dsyevr (same algorithm as complex)", t_same, m_same, 0.0),
            ("(001) complex physical gauge, auto (dense zheevr)", t_c, m_c,
             rel(m_c.frequencies_hz, ref.frequencies_hz)),
            (f"(111) k∥ = {K_111}, auto (dense zheevr)", t_111, m_111, float("nan"))], t_eigh


def count_rows(N_list):
    """Certified window counts: block LDL^H (complex) against LDL^T (real), and one block factorization."""
    from slabmodes.assembly import Slab
    from slabmodes.solvers._cyclic import CyclicShiftInvert
    from slabmodes.solvers._inertia import from_layer_blocks, window_counts
    from slabmodes.units import KHZ, hz_to_omega2

    edges = hz_to_omega2(np.array(WINDOW) * KHZ)[None, :]
    out = []
    for N in N_list:
        real = Slab(N).finalized()
        k = np.array([K_001])
        br = from_layer_blocks(real.layer_blocks(k))
        bc = from_layer_blocks(real.layer_blocks(k, gauge="physical"))
        b111 = from_layer_blocks(Slab(N, surface="111").finalized().layer_blocks(np.array([K_111])))
        edges_111 = hz_to_omega2(np.array(WINDOW_111) * KHZ)[None, :]
        t_r, (cr, _) = best_of(lambda: window_counts(br, edges), 5)
        t_c, (cc, _) = best_of(lambda: window_counts(bc, edges), 5)
        t_1, (c1, _) = best_of(lambda: window_counts(b111, edges_111), 5)
        sigma = float(edges[0].mean())
        fr, fc = CyclicShiftInvert(br), CyclicShiftInvert(bc)
        t_fr, _ = best_of(lambda: fr.factor(None, sigma), 5)
        t_fc, _ = best_of(lambda: fc.factor(None, sigma), 5)
        x = np.random.default_rng(0).standard_normal((br.n, 4))
        t_sr, _ = best_of(lambda: fr.solve(x), 3)
        t_sc, _ = best_of(lambda: fc.solve(x + 0j), 3)
        out.append((N, t_r, t_c, t_1, int(cr[0, 1] - cr[0, 0]), int(cc[0, 1] - cc[0, 0]), int(c1[0, 1] - c1[0, 0]),
                    t_fr, t_fc, t_sr, t_sc))
    return out


def fmt_rows(rows, t_eigh, eigh_note):
    peer = rows[0][1]
    same = rows[1][1]
    lines = ["| case | time (s) | modes / certified | max residual | error vs reference | / real auto "
             "| / real same algorithm | eigh / this |",
             "|---|---|---|---|---|---|---|---|"]
    for name, t, m, err in rows:
        res = float(m.residuals.max()) if m.residuals is not None and len(m) else float("nan")
        lines.append(f"| {name} | {t:.4f} | {len(m)} / {m.certified_count} | {res:.1e} | {err:.1e} | "
                     f"{t / peer:.2f} | {t / same:.2f} | {t_eigh / t:.1f} |")
    lines.append(f"| `numpy.linalg.eigh`, complex, all pairs ({eigh_note}) | "
                 f"{t_eigh:.3f} | | | | {t_eigh / peer:.1f} | {t_eigh / same:.1f} | 1 |")
    return lines


def floor_text(counts, gap_summary, full) -> list[str]:
    """What the flop floor says and how far from it the complex paths are (from this run's numbers)."""
    N, _, _, _, _, _, _, t_fr, t_fc, t_sr, t_sc = counts[-1]
    lines = ["**Floor.** A complex multiply-add is 4 real ones and a complex entry is 2 reals in memory: the "
             "flop floor of a complex LU / LDL^H, triangular solve or eigensolve is 4x the real one per entry "
             "(2x the bytes when memory-bound).  A complex/real ratio at or below 4x on the same algorithm means "
             "the complex path costs nothing beyond its arithmetic; below 4x, fixed per-call costs (Python, "
             "ARPACK bookkeeping) that do not scale with the arithmetic dominate both.  Measured here:",
             f"* one typed cyclic-reduction solve (4 right-hand sides) at N = {N}: complex / real = "
             f"{t_sc / t_sr:.1f}x (floor 4x); one typed factorization (O(log N) 6x6 block operations, "
             f"Python-bound): {t_fc / t_fr:.1f}x;"]
    for n, (t_real, t_same, t_c, t_111) in sorted(gap_summary.items()):
        lines.append(f"* gap window, N = {n}: complex-gauge (001) / real (001) on the same algorithm = "
                     f"{t_c / t_same:.2f}x (floor 4x), / the real sector engine = {t_c / t_real:.1f}x "
                     f"(the compiled sector kernels are real-only: mirror sectors and the layer-reversal fold need "
                     f"a real gauge, which (111) has only on the mirror lines); (111) / real sector engine = "
                     f"{t_111 / t_real:.1f}x.")
    t_same, t_c, t_111, t_eigh = full[1][1], full[2][1], full[3][1], full[4]
    lines += [f"* whole spectrum, N = 200: LAPACK zheevr on the whole complex matrix (no symmetry sectors without "
              f"a real gauge), complex-gauge (001) / dsyevr = {t_c / t_same:.2f}x, (111) / dsyevr = "
              f"{t_111 / t_same:.2f}x (floor 4x); against `numpy.linalg.eigh` (zheevd) on the same matrix, "
              f"eigh time / this = {t_eigh / t_c:.2f}x and {t_eigh / t_111:.2f}x.", ""]
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--big", action="store_true")
    args = parser.parse_args(argv)
    sizes = (200, 2000) if args.quick else (200, 10000)
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = os.getloadavg()[0]
    out = [SECTION, "",
           f"`benchmarks/bench_complex.py` ({started}, {platform.machine()}, 2 shared cores, load {load:.1f} at the "
           f"start: timings are best of {REPEATS}, ratios from the same run).  Free/free slabs; (001) at "
           f"k∥ = {K_001}, window {WINDOW[0]}-{WINDOW[1]} kHz (the paper's gap: 4 surface modes); (111) at "
           f"k∥ = {K_111} (off every mirror line: complex in every gauge), window {WINDOW_111[0]}-"
           f"{WINDOW_111[1]} kHz (its projected gap with the topological surface pair near 141.3 kHz).  The "
           f"complex-gauge (001) slab is the real slab's physical-gauge stiffness, mass-scaled entry by entry "
           f"(`PhysicalGauge`).", ""]
    gap_summary = {}
    for N in sizes + ((100000,) if args.big else ()):
        rows, t_eigh, note = gap_rows(N, reference_dense=N <= 400)
        gap_summary[N] = (rows[0][1], rows[1][1], rows[2][1], rows[3][1])
        out += [f"### Gap window, N = {N} ({6 * N} DOF)", ""] + fmt_rows(rows, t_eigh, note) + [""]
        for name, _, m, _ in rows:
            out.append(f"* {name}: {m.info.get('method', '')}")
        out.append("")
        print("\n".join(out[-len(rows) - 12:]), flush=True)
    rows, t_eigh = full_rows(200)
    full = rows + [t_eigh]
    out += ["### Whole spectrum, N = 200 (1200 DOF)", ""] + fmt_rows(rows, t_eigh, "measured") + [""]
    print("\n".join(out[-10:]), flush=True)
    counts = count_rows((200, 10000, 100000) if not args.quick else (200, 2000))
    out += ["### Certified counts and one block factorization (typed cyclic reduction)", "",
            "| N | window count real / complex / (111) | count real (ms) | complex (ms) | (111) (ms) | "
            "factor real (ms) | factor complex (ms) | solve 4 rhs real (ms) | complex (ms) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for N, t_r, t_c, t_1, cr, cc, c1, t_fr, t_fc, t_sr, t_sc in counts:
        out.append(f"| {N} | {cr} / {cc} / {c1} | {1e3 * t_r:.2f} | {1e3 * t_c:.2f} | {1e3 * t_1:.2f} | "
                   f"{1e3 * t_fr:.2f} | {1e3 * t_fc:.2f} | {1e3 * t_sr:.1f} | {1e3 * t_sc:.1f} |")
    out.append("")
    out += floor_text(counts, gap_summary, full)
    print("\n".join(out[-len(counts) - 12:]), flush=True)
    if args.quick:
        return 0
    write_section(SECTION, "\n".join(out).rstrip() + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

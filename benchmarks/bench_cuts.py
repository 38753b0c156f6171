"""Assembly of (001), (110), (111) slabs at N layers: finalize, CSR pattern, matrix at a new k∥, layer blocks.

Best of ``--repeat`` runs each (the machine is shared: compare rows of one run, not runs), with today's
(001) ``FinalizedSlab`` as the peer.  Also prints the imaginary part of each cut's matrix in its working gauge.

    .venv/bin/python benchmarks/bench_cuts.py [--layers 10000] [--repeat 5]
"""
from __future__ import annotations

import argparse

import numpy as np

from _harness import best_of
from slabmodes.assembly import FinalizedCutSlab, Slab


def best(fn, repeat) -> float:
    """Best seconds of ``repeat`` calls."""
    return best_of(fn, repeat)[0]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--layers", type=int, default=10_000)
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    n, r = args.layers, args.repeat
    k0, k1 = np.array([0.3, 0.2]), np.array([0.7, -0.4])
    print(f"N = {n} layers, best of {r} (ms)")
    print(f"{'slab':>24} {'finalize':>9} {'pattern':>8} {'new k':>7} {'blocks':>7} {'nnz':>9} {'max|Im H|/max|H|':>17}")
    rows = [("001 FinalizedSlab", lambda: Slab(n).finalized())]
    rows += [(f"{c} FinalizedCutSlab", (lambda c=c: FinalizedCutSlab(Slab(n, surface=c)))) for c in ("001", "110", "111")]
    for label, make in rows:
        t_fin = best(make, r)
        slabs = [make() for _ in range(r)]
        it = iter(slabs)
        t_pat = best(lambda: next(it)._build_pattern(), r)
        s = slabs[0]
        s.mass_scaled(k0)
        t_k = best(lambda: s.mass_scaled(k1), r)
        t_b = best(lambda: s.layer_blocks(k1[None]), r)
        H = s.mass_scaled(k1)
        imag = abs(H.imag).max() / abs(H).max() if np.iscomplexobj(H.data) else 0.0
        print(f"{label:>24} {1e3 * t_fin:9.2f} {1e3 * t_pat:8.2f} {1e3 * t_k:7.2f} {1e3 * t_b:7.2f} {s.nnz:9d} {imag:17.3g}")


if __name__ == "__main__":
    main()

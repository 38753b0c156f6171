"""The ``auto`` backend: the default of every entry point; :func:`._plan.route` picks dense or the scipy chain.

The rule (measured by ``benchmarks/bench_engine.py`` and ``benchmarks/bench_solvers.py --auto``; the
thresholds are named in :mod:`._plan`):

* small matrices (``n <= DENSE_MAX_DOF``): ``dense`` (LAPACK's windowed ``eigh`` beats any set-up there);
* windows of at most ``DENSE_WIDE_MAX_DOF`` are counted by block inertia first: those holding a large
  share of the spectrum (``count > DENSE_SHARE * n``) go to ``dense``;
* the rest to the scipy chain (:class:`._scipy.WindowSolver`): the compiled sector engine for real
  layered (slab) matrices, whose whole spectrum is dense LAPACK on each sector; complex Hermitian
  (111) windows to inverse iteration or ARPACK after a block LDL^H count, their whole spectrum to
  dense LAPACK.

SLEPc is never chosen automatically: its sector route (each eigenvalue of a sector isolated by the
same Sylvester counts, then SLEPc's power method with Rayleigh-quotient shifts through a PCSHELL
applying the compiled LDL^T; Krylov-Schur for clusters) is certified and as accurate, and 0.5-1.2x
the time of the fastest backend (up to 1.6x on slabs of 10-30 layers; BENCHMARKS.md, "slepc against
the fastest"); ask for it, or use the distributed solvers, for matrices that do not fit one process.
"""
from __future__ import annotations

from .._blas import blas_threads
from ._dense import dense_window
from ._plan import DENSE_MAX_DOF, route
from ._scipy import WindowSolver, certified_counts
from ._window import WindowResult

__all__ = ["auto_window", "choose_backend", "AUTO_RULE"]

#: What ``auto`` does, in one line for help texts (the CLI's ``--backend`` and the scene schema).
AUTO_RULE = (f"dense LAPACK up to {DENSE_MAX_DOF} DOF ({DENSE_MAX_DOF // 6} layers) and for the whole spectrum; "
             f"above, the sector engine (symmetry sectors, compiled Sturm counts and Rayleigh-quotient "
             f"iteration; complex (111) windows: block-inertia count, then inverse iteration or ARPACK)")


def choose_backend(n: int, count: int | None) -> str:
    """``"dense"`` or ``"scipy"`` for an ``n x n`` matrix without layer structure whose window holds
    ``count`` modes (None: the whole spectrum), by :func:`._plan.route`."""
    return "dense" if route("auto", n, window=count is not None, layered=False, count=count) == "dense" else "scipy"


def auto_window(H, window_omega2, vectors: bool, *, solver: WindowSolver | None = None, blocks=None,
                count: int | None = None, shift: float | None = None, **options) -> WindowResult:
    """Backend ``"auto"``: dense LAPACK or the scipy chain, as :func:`._plan.route` says (counting the
    window first where the rule needs its count).

    ``shift`` (omega^2) is the shift-invert target of the scipy solve (a per-solve
    argument, not a :class:`WindowSolver` option); the dense path has no shift and ignores it.
    ``options`` go to :class:`WindowSolver`.

    Returns
    -------
    WindowResult
        ``stats["chosen_backend"]`` says which backend ran.
    """
    n = H.shape[0]
    one = blocks is not None and blocks.n_batch == 1 and not blocks.padding
    complex_ = blocks is not None and blocks.is_complex
    method = getattr(solver, "method", options.get("method", "auto"))

    def ask():
        return route("auto", n, window=window_omega2 is not None, layered=one, complex_=complex_, count=count,
                     method=method)

    chosen = ask()
    if chosen == "count":
        (c_lo, c_hi), edges, _ = certified_counts(H, list(window_omega2), blocks)
        count, window_omega2 = int(c_hi - c_lo), tuple(edges)
        chosen = ask()
    solver = solver if solver is not None else WindowSolver(**options)
    if chosen == "dense":
        solver.refuse_ignored("dense")
        return _tagged(dense_window(H, window_omega2, vectors), "dense")
    with blas_threads(1 if window_omega2 is not None else None):
        result = solver.solve(H, window_omega2, vectors, blocks=blocks, count=count, shift=shift)
    return _tagged(result, "scipy")


def _tagged(result: WindowResult, chosen: str) -> WindowResult:
    return WindowResult(result.omega2, result.vectors, result.certified_count, result.h_times_y,
                        {**result.stats, "chosen_backend": chosen}, residuals=result.residuals)

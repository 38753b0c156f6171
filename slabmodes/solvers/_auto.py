"""The ``auto`` backend: the default of every entry point; picks dense or the sector engine.

The rule (measured by ``benchmarks/bench_engine.py`` and ``benchmarks/bench_solvers.py --auto``):

* small matrices (``n <= DENSE_MAX_DOF``): ``dense`` (LAPACK's windowed ``eigh`` beats any set-up there);
* a layered (slab) matrix above ``DENSE_WIDE_MAX_DOF``: the scipy backend's compiled sector engine
  (mirror sectors x layer-reversal fold, Sturm bisection + Rayleigh-quotient iteration), which
  certifies the window by the Sylvester counts of its sectors; the whole spectrum (no window) is dense
  LAPACK on each sector;
* otherwise the window is counted by block inertia first: windows holding a large share of the
  spectrum of a small matrix (``count > DENSE_SHARE * n`` and ``n <= DENSE_WIDE_MAX_DOF``) go to
  ``dense``, the rest to ``scipy``.

Complex Hermitian matrices (the (111) slab) follow the same rule, except that the sector engine is
real-only: their windows go to the scipy chain (complex block LDL^H count, then inverse iteration on
the complex cyclic reduction or ARPACK on the complex banded LU) and their whole spectrum to dense
LAPACK.

SLEPc is never chosen automatically: its sector route (each eigenvalue of a sector isolated by the
same Sylvester counts, then SLEPc's power method with Rayleigh-quotient shifts through a PCSHELL
applying the compiled LDL^T; Krylov-Schur for clusters) is certified and as accurate, and 0.5-1.2x
the time of the fastest backend (up to 1.6x on slabs of 10-30 layers; BENCHMARKS.md, "slepc against
the fastest"); ask for it, or use the distributed solvers, for matrices
that do not fit one process.
"""
from __future__ import annotations

from ._dense import dense_window
from .._blas import blas_threads
from ._plan import DENSE_MAX_DOF, DENSE_SHARE, DENSE_WIDE_MAX_DOF, route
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
    return route("auto", n, window=count is not None, layered=False, count=count)


def auto_window(H, window_omega2, vectors: bool, *, solver: WindowSolver | None = None, blocks=None,
                count: int | None = None, shift: float | None = None, **options) -> WindowResult:
    """Backend ``"auto"``: counts the window by inertia, then runs the backend :func:`choose_backend` names.

    ``shift`` (omega^2) is the shift-invert target of the scipy solve (a per-solve
    argument, not a :class:`WindowSolver` option); the dense path has no shift and ignores it.
    ``options`` go to :class:`WindowSolver`.

    Returns
    -------
    WindowResult
        ``stats["chosen_backend"]`` says which backend ran.
    """
    n = H.shape[0]
    window = window_omega2 is not None
    layered, complex_ = blocks is not None, blocks is not None and blocks.is_complex
    chosen = route("auto", n, window=window, layered=layered, complex_=complex_, count=count)
    if chosen == "dense":
        return _tagged(dense_window(H, window_omega2, vectors), "dense")
    edges_used = window_omega2
    if window and chosen == "scipy" and count is None and n <= DENSE_WIDE_MAX_DOF:
        # the wide-window rule needs the count (the engine certifies its windows itself)
        (c_lo, c_hi), edges_used, method = certified_counts(H, list(window_omega2), blocks)
        count = int(c_hi - c_lo)
        if route("auto", n, window=True, layered=layered, complex_=complex_, count=count) == "dense":
            return _tagged(dense_window(H, tuple(edges_used), vectors), "dense")
    if not window:  # the whole spectrum of a layered matrix: its symmetry sectors, each dense
        solver = solver if solver is not None else WindowSolver(**options)
        return _tagged(solver.solve(H, None, vectors, blocks=blocks), "scipy")
    solver = solver if solver is not None else WindowSolver(**options)
    with blas_threads(1):
        result = solver.solve(H, tuple(edges_used), vectors, blocks=blocks, count=count, shift=shift)
    return _tagged(result, "scipy")


def _tagged(result: WindowResult, chosen: str) -> WindowResult:
    return WindowResult(result.omega2, result.vectors, result.certified_count, result.h_times_y,
                        {**result.stats, "chosen_backend": chosen}, residuals=result.residuals)

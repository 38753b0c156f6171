"""The ``scipy`` backend: one window asks :func:`._plan.route` for its strategy and runs it.

:class:`WindowSolver` holds the options and the state reused over a batch (the banded LU's pattern);
:meth:`WindowSolver.solve` asks the planner with what it knows of the matrix (layered, complex, the
``method`` option, the count once counted, whether the engine declined) and runs the one strategy
named:

* ``"engine"``: the sector engine (:mod:`._layered`: mirror sectors x layer-reversal fold, compiled
  Sturm bisection + Rayleigh-quotient iteration, certified by the sector counts; the whole spectrum
  by dense LAPACK on each sector).  It declines a window with an edge within rounding of a sector
  eigenvalue; the window is then counted by block inertia and the planner asked again;
* ``"dense"``: LAPACK on the whole matrix (:mod:`._dense`), reconciled with the certified count;
* ``"arpack"`` / ``"inverse"``: the ARPACK strategy (:mod:`._arpack`: block-inertia count, spectrum
  slices, shift-invert ARPACK on the banded LU with deflation), ``"inverse"`` with inverse iteration on
  the cyclic reduction (:mod:`._inverse`) as its first stage.

Complex Hermitian ``H`` (the (111) slab; any slab in its physical gauge) never reaches the real-only
engine: its windows take the ARPACK strategy (block LDL^H count, ``zgbtrf`` banded LU, ARPACK
``znaupd``; inverse iteration on the complex cyclic reduction for few modes in a long slab) and its
whole spectrum dense LAPACK.
"""
from __future__ import annotations

import inspect

import numpy as np

from .._blas import blas_threads
from ..errors import ParameterError
from ._arpack import ArpackWindow, as_hermitian_csr, certified_counts
from ._dense import dense_counted, dense_window
from ._factorizations import FACTORIZATIONS
from ._layered import layered_result, layered_spectrum
from ._plan import INVERSE_MAX_MODES, INVERSE_MIN_DOF, route
from ._window import WindowResult

__all__ = ["scipy_window", "WindowSolver", "certified_counts", "as_hermitian_csr", "METHODS"]

#: Eigen-methods of :class:`WindowSolver`.
METHODS = ("auto", "layered", "inverse", "arpack")
#: :class:`WindowSolver`'s options that tune ARPACK and inverse iteration (:meth:`WindowSolver.refuse_ignored`).
_ARPACK_OPTIONS = ("factorization", "max_slice_modes", "tol", "maxiter", "ncv_min", "ncv_factor", "max_depth",
                   "residual_tol")


class WindowSolver:
    """Reusable solver state for many matrices of one sparsity pattern (a batch over k∥).

    Parameters
    ----------
    factorization : {"band", "natural", "colamd", "mmd_at_plus_a"}
        Factorization passed to ARPACK as ``OPinv`` (default LAPACK banded LU).
    max_slice_modes : int
        Wider windows are split by inertia bisection into slices holding at most this many modes.
    tol : float
        ARPACK tolerance (0: machine precision).
    maxiter : int or None
        ARPACK restarts.
    ncv_min, ncv_factor : int
        Lanczos basis size ``max(ncv_factor * k + 1, ncv_min)`` for ``k`` wanted modes.
    max_depth : int
        Bisections of a slice that will not converge before giving up (ConvergenceError).
    method : {"auto", "layered", "inverse", "arpack"}
        ``"layered"``: the sector engine (:mod:`._layered`; real layered matrices only).
        ``"inverse"``: inertia multisection + shifted block inverse iteration on the typed cyclic
        reduction (:mod:`._inverse`; needs the slab's block structure; a cluster that does not
        converge hands the window to ARPACK).  ``"arpack"``: shift-invert ARPACK with deflation on
        the banded LU.  ``"auto"`` (default): as :func:`._plan.route` says (the engine for real
        layered matrices, inverse iteration for windows of at most ``inverse_max_modes`` modes in
        matrices of at least ``inverse_min_dof``, else ARPACK).
    inverse_max_modes : int
        Largest window count that ``"auto"`` gives to inverse iteration.
    inverse_min_dof : int
        Smallest order that ``"auto"`` gives to inverse iteration (below it ARPACK on the banded LU is
        faster: measured crossover near N = 1000 layers, benchmarks/bench_solvers.py --crossover).
    residual_tol
        Residual bar of inverse iteration (relative to the largest row sum of ``|H|``).
    """

    def __init__(self, *, factorization: str = "band", max_slice_modes: int = 32, tol: float = 0.0,
                 maxiter: int | None = None, ncv_min: int = 20, ncv_factor: int = 2, max_depth: int = 12,
                 method: str = "auto", residual_tol: float = 1e-13, inverse_max_modes: int = INVERSE_MAX_MODES,
                 inverse_min_dof: int = INVERSE_MIN_DOF):
        if factorization not in FACTORIZATIONS:
            raise ParameterError(f"factorization must be one of {', '.join(FACTORIZATIONS)}; got {factorization!r}")
        if int(max_slice_modes) < 1:
            raise ParameterError(f"max_slice_modes must be >= 1, got {max_slice_modes!r}")
        if method not in METHODS:
            raise ParameterError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
        self.method = method
        self.inverse_max_modes = int(inverse_max_modes)
        self.inverse_min_dof = int(inverse_min_dof)
        self.arpack = ArpackWindow(factorization, int(max_slice_modes), float(tol), maxiter, int(ncv_min),
                                   int(ncv_factor), int(max_depth), float(residual_tol))
        given, defaults = locals(), inspect.signature(WindowSolver).parameters
        #: The ARPACK / inverse-iteration options set to other than their defaults (:meth:`refuse_ignored`).
        self.tuned = tuple(sorted(k for k in _ARPACK_OPTIONS if given[k] != defaults[k].default))

    def refuse_ignored(self, strategy: str) -> None:
        """ParameterError when options that tune ARPACK or inverse iteration were given but ``strategy``
        (the planner's answer: the engine or dense LAPACK) would not use them: never silently ignored."""
        if self.tuned and strategy in ("engine", "dense"):
            what = "the sector engine" if strategy == "engine" else "dense LAPACK"
            raise ParameterError(f"option{'s' if len(self.tuned) > 1 else ''} {', '.join(self.tuned)} tune ARPACK "
                                 f"and inverse iteration, but this window is solved by {what}: pass "
                                 "method='arpack' (or 'inverse') to run them, or leave them out")

    def _refuse_what_cannot_run(self, H, window_omega2, blocks) -> None:
        """A ``method`` this matrix cannot take is a ParameterError naming it, never another route."""
        if window_omega2 is None:
            return  # (the whole spectrum: dense LAPACK, on each sector where there are sectors)
        one = blocks is not None and blocks.n_batch == 1 and not blocks.padding
        if self.method == "layered" and not (one and not blocks.is_complex):
            why = ("this matrix is complex Hermitian" if (blocks is not None and blocks.is_complex)
                   or np.iscomplexobj(H.data) else "its layer blocks are not known (solve a slab, not a bare matrix)")
            raise ParameterError(f"method='layered' (the sector engine) takes real layered matrices only: {why}")
        if self.method == "inverse" and not one:
            raise ParameterError("method='inverse' (inverse iteration on the cyclic reduction) needs the layer "
                                 "blocks of one slab matrix: solve a slab, not a bare matrix")

    def solve(self, H, window_omega2, vectors: bool, *, blocks=None, count=None, shift=None):
        """Every eigenpair of ``H`` in the window, certified.

        Parameters
        ----------
        H : csr_matrix, shape=(n, n)
            Real symmetric (float64) or complex Hermitian (complex128).
        window_omega2 : (float, float) or None
        vectors : bool
        blocks : BlockTridiagonal, optional
            Layer structure of ``H`` for the inertia count (found from the pattern if absent).
        count : int, optional
            Certified count if already known (batched inertia over k∥).
        shift : float, optional
            Shift-invert target of ARPACK in omega^2 (default: window centre); off-centre shifts work
            but are slower.  The engine and inverse iteration place their own shifts and ignore it.

        Returns
        -------
        WindowResult
        """
        H = as_hermitian_csr(H)
        self._refuse_what_cannot_run(H, window_omega2, blocks)
        n = H.shape[0]
        one = blocks is not None and blocks.n_batch == 1 and not blocks.padding
        complex_ = np.iscomplexobj(H.data) or (blocks is not None and blocks.is_complex)
        info = self.arpack.new_stats()

        def ask(declined=False):
            return route("scipy", n, window=window_omega2 is not None, layered=one, complex_=complex_,
                         count=count, method=self.method, engine_declined=declined,
                         inverse_min_dof=self.inverse_min_dof, inverse_max_modes=self.inverse_max_modes)

        self.refuse_ignored(ask())
        if window_omega2 is None:
            if ask() == "engine":
                w, y, hy, _ = layered_spectrum(blocks, vectors, info)
                info["method"] = "symmetry sectors + dense LAPACK on each (whole spectrum)"
                return WindowResult(w, y, len(w), hy, info)
            whole = dense_window(H, None, vectors)
            info["method"] = "dense (whole spectrum requested)"
            return WindowResult(whole.omega2, whole.vectors, whole.certified_count, None, info)
        lo, hi = map(float, window_omega2)
        if count == 0:
            return _nothing(n, vectors, info)
        declined = False
        if ask() == "engine":
            # the symmetry sectors certify the window themselves (their Sylvester counts add up)
            result = layered_result(blocks, lo, hi, count, vectors, info)
            if result is not None:
                return result
            declined = True  # an edge within rounding of a sector eigenvalue
            info["layered_fallbacks"] = 1
        if count is None:
            (c_lo, c_hi), (lo, hi), info["inertia"] = certified_counts(H, [lo, hi], blocks)
            info["inertia_evaluations"] += 2
            count = int(c_hi - c_lo)
            if count == 0:
                return _nothing(n, vectors, info)
        info["window_omega2"] = (lo, hi)
        strategy = ask(declined)
        if strategy == "dense":
            info["method"] = "dense LAPACK (the symmetry sectors disagreed with the certified count)"
            return dense_counted(H, lo, hi, count, vectors, info)
        return self.arpack.solve(H, lo, hi, count, vectors, blocks, info, shift=shift,
                                 inverse_first=strategy == "inverse")


def _nothing(n: int, vectors: bool, info: dict) -> WindowResult:
    info["method"] = "inertia count (the window holds no eigenvalue)"
    return WindowResult.empty(n, vectors, 0, info)


def scipy_window(H, window_omega2, vectors: bool, *, solver: WindowSolver | None = None, blocks=None,
                 count: int | None = None, shift: float | None = None, blas_threads_limit: int | None = 1,
                 **options):
    """Backend ``"scipy"``: see :class:`WindowSolver` for ``options``.

    Returns
    -------
    WindowResult
    """
    solver = solver if solver is not None else WindowSolver(**options)
    with blas_threads(blas_threads_limit):
        return solver.solve(H, window_omega2, vectors, blocks=blocks, count=count, shift=shift)

"""One solve() over every backend: windows, gauge, M-orthonormal vectors and residuals.

``H`` may be real symmetric (a real gauge: the (001) and (110) slabs) or complex
Hermitian (the (111) slab, any slab in its physical gauge): dense, scipy and auto
take either; complex matrices never go to the real-only compiled sector engine
(but a complex slab that a per-DOF gauge makes real at this k∥, the (111) slab on
k_y = 0, is solved in that gauge, sector engine included: :mod:`._gauged`),
and the slepc backend (real PETSc scalars) solves the real embedding
``[[A, -B], [B, A]]`` of ``H = A + iB`` (:func:`real_embedding`), which doubles
every eigenvalue, and maps the pairs back.
"""
from __future__ import annotations

import functools
import inspect
import time

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._lazy import scipy_sparse as sp
from .._validate import choice, finite_array, window as check_window
from ..errors import CertificationError, ConvergenceError, ParameterError
from ..units import KHZ, hz_to_omega2, omega2_to_hz
from ._auto import auto_window
from ._cyclic import weighted_abs_row_sums
from ._dense import dense_window
from ._embedding import embedded_window
from ._gauged import RealGaugeView, real_gauge_view
from ._inertia import from_layer_blocks
from ._result import Modes
from ._layered import layered_result, layered_spectrum
from ._scipy import WindowSolver, as_hermitian_csr, scipy_window
from ._plan import dense_at_most, route
from ._slepc import SlepcWindowSolver, slepc_blocks, slepc_window
from ._window import WindowResult, apply_edge_rule, certify

__all__ = ["BACKENDS", "BLOCK_BACKENDS", "DEFAULT_BACKEND", "accepted_options", "solve", "solve_matrix",
           "solve_scaled", "residuals"]

#: name -> callable(H, window_omega2, vectors, **options) -> WindowResult.  (The slepc module
#: imports PETSc only when a solve needs it: slabmodes works without PETSc.)
BACKENDS = {"dense": dense_window, "scipy": scipy_window, "slepc": slepc_window, "auto": auto_window}

#: Backends with real arithmetic only (PETSc real scalars): a complex Hermitian H goes through its
#: real embedding ``[[A, -B], [B, A]]`` (:mod:`._embedding`), every eigenvalue twice.
REAL_ONLY_BACKENDS = ("slepc",)

#: What every entry point solves with unless told otherwise (the CLI, scenes and the library alike).
DEFAULT_BACKEND = "auto"

#: The solver classes whose constructor options each backend passes through (and that a batch builds
#: once and reuses at every k∥).
SOLVER_CLASSES = {"scipy": WindowSolver, "auto": WindowSolver, "slepc": SlepcWindowSolver}


@functools.lru_cache(maxsize=None)
def accepted_options(backend: str) -> tuple[str, ...]:
    """The keyword options ``backend`` accepts (its function's and its solver class's), sorted."""
    names = set()
    for fn in (BACKENDS[backend], SOLVER_CLASSES.get(backend)):
        if fn is None:
            continue
        for p in inspect.signature(fn).parameters.values():
            if p.kind == p.KEYWORD_ONLY:
                names.add(p.name)
    return tuple(sorted(names))


def _check_options(backend: str, options: dict) -> None:
    unknown = sorted(set(options) - set(accepted_options(backend)))
    if unknown:
        allowed = ", ".join(accepted_options(backend)) or "none"
        raise ParameterError(f"unknown option{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                             f"for backend {backend!r}; accepted: {allowed}")

#: Backends that take the slab's layer structure (``blocks=``) for their inertia counts (exact block
#: LDL^T; slepc keeps MUMPS inertia for matrices without block structure).
BLOCK_BACKENDS = ("scipy", "auto", "slepc")


def residuals(H: sp.spmatrix, mass_diagonal: NDArray, omega2: NDArray, y: NDArray, *,
              h_times_y: NDArray | None = None, norm_k: float | None = None) -> NDArray[np.float64]:
    """Relative residuals ``||K x - omega^2 M x|| / (||K||_1 ||x||)`` of mass-scaled pairs (real or complex).

    Computed from ``H = M^-1/2 K M^-1/2`` and ``y = M^1/2 x`` without forming K:
    ``K x - omega^2 M x = M^1/2 (H y - omega^2 y)`` and the column sums of ``|K|``
    are ``sqrt(m) * (|H| sqrt(m))``.

    Parameters
    ----------
    H : sparse, shape=(n, n), float64 or complex128 (Hermitian)
    mass_diagonal : ndarray, shape=(n,)
    omega2 : ndarray, shape=(m,)
    y : ndarray, shape=(n, m), float64 or complex128
    h_times_y : ndarray, shape=(n, m), optional
        ``H @ y`` if the solver has it already (it is not trusted blindly: the solver computed
        it with ``H`` itself, as a product, never from the eigen-equation).
    norm_k : float, optional
        ``max_i sum_j |K_ij|`` if known (the slab computes it from its few distinct blocks).
    """
    if y.shape[1] == 0:
        return np.zeros(0)
    sq = np.sqrt(mass_diagonal)
    hy = H @ y if h_times_y is None else h_times_y
    if np.iscomplexobj(hy) or np.iscomplexobj(y):
        r = np.array(hy, dtype=complex)
        r -= y * omega2[None, :]
        r *= sq[:, None]
        if norm_k is None:
            norm_k = np.max(sq * (_abs(H) @ sq))
        y2 = y.real ** 2 + y.imag ** 2
        x_norm = np.sqrt(np.einsum("ij,i->j", y2, 1.0 / mass_diagonal))
        return np.sqrt(np.einsum("ij->j", r.real ** 2 + r.imag ** 2)) / (norm_k * x_norm)
    r = np.array(hy, dtype=float)
    r -= y * omega2[None, :]
    r *= sq[:, None]
    if norm_k is None:
        norm_k = np.max(sq * (_abs(H) @ sq))
    x_norm = np.sqrt(np.einsum("ij,ij,i->j", y, y, 1.0 / mass_diagonal))
    return np.sqrt(np.einsum("ij,ij->j", r, r)) / (norm_k * x_norm)


def _abs(H):
    """``|H|``; for CSR it shares H's index arrays (``abs(H)`` copies them: 10 M nonzeros at 1e5 layers)."""
    if not sp.issparse(H):
        return np.abs(H)
    H = sp.csr_matrix(H)
    return sp.csr_matrix((np.abs(H.data), H.indices, H.indptr), shape=H.shape, copy=False)


def _mass_scale(K, mass_diagonal):
    """``M^-1/2 K M^-1/2`` of a sparse K (real or complex Hermitian), scaled entry by entry."""
    K = as_hermitian_csr(K)
    s = 1.0 / np.sqrt(mass_diagonal)
    H = K.copy()
    rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
    H.data *= s[rows] * s[K.indices]
    return H


def solve_scaled(H, mass_diagonal, window_hz, *, vectors: bool, backend: str, norm_k: float | None = None,
                 **options):
    """Solve ``H y = omega^2 y`` in a frequency window; return M-orthonormal ``x = M^-1/2 y``.

    Returns
    -------
    frequency_hz : ndarray, shape=(m,)
    x : ndarray, shape=(n, m) or None
    residual : ndarray, shape=(m,) or None
    certified_count : int
    info : dict
    """
    choice("backend", backend, tuple(BACKENDS))
    _check_options(backend, options)
    m = np.asarray(mass_diagonal, dtype=float)
    lam_window = _counting_window(window_hz)
    t0 = time.perf_counter()
    # A backend's ConvergenceError / CertificationError carries a WindowResult as ``partial``.
    if backend in REAL_ONLY_BACKENDS and np.iscomplexobj(H.data if sp.issparse(H) else H):
        result = embedded_window(BACKENDS[backend], H, lam_window, vectors, **options)
    else:
        result = BACKENDS[backend](H, lam_window, vectors, **options)
    return _finish(H, m, result, t0, vectors, norm_k, backend=backend)


def _counting_window(window_hz):
    """The omega^2 interval every strategy counts and solves: the edge rule applied to ``window_hz``."""
    return apply_edge_rule(None if window_hz is None else tuple(hz_to_omega2(np.asarray(window_hz, dtype=float))))


def _finish(H, m, result: WindowResult, t0, vectors, norm_k=None, gauge=None, in_place: bool = False,
            backend: str | None = None):
    """Certify, sort, compute residuals and undo the mass scaling (and apply a per-DOF ``gauge``, in the
    same pass).

    ``backend``: raise :class:`~slabmodes.errors.CertificationError` (the result as ``partial``) unless
    the result holds exactly its certified count (None: a partial result, finished as it is).
    ``in_place``: the result's sorted vectors are the real part of a zeroed complex buffer
    (:func:`._layered.layered_window` with ``complex_buffer``), which is scaled in place.
    """
    if backend is not None:
        certify(result, backend)
    info = dict(result.stats)
    info["solve_seconds"] = time.perf_counter() - t0
    ordered = bool(np.all(np.diff(result.omega2) >= 0))  # the sector engine hands them over sorted
    order = slice(None) if ordered else np.argsort(result.omega2)
    omega2 = result.omega2[order]
    x = res = None
    y = result.vectors
    if vectors and y is not None:
        y = np.asarray(y)[:, order] if ordered else np.take(y, order, axis=1)
        if result.residuals is not None and norm_k is not None:
            res = np.asarray(result.residuals, dtype=float)[order]
        else:
            hy = result.h_times_y
            hy = None if hy is None or hy.shape != y.shape else (hy if ordered else np.take(hy, order, axis=1))
            res = residuals(H, m, omega2, y, h_times_y=hy, norm_k=norm_k)
        scale = 1.0 / np.sqrt(m) if gauge is None else gauge / np.sqrt(m)
        buffer = y.base if in_place and ordered else None
        if buffer is not None and np.iscomplexobj(buffer) and buffer.shape == y.shape:
            # its imaginary part is zero (the real vectors): two real products, not a complex one
            np.multiply(buffer.real, scale.imag[:, None], out=buffer.imag)
            buffer.real *= scale.real[:, None]
            x = buffer
        elif np.iscomplexobj(scale) and not np.iscomplexobj(y):
            x = np.empty(y.shape, dtype=complex)
            np.multiply(y, scale.real[:, None], out=x.real)
            np.multiply(y, scale.imag[:, None], out=x.imag)
        else:
            x = y * scale[:, None]
    return omega2_to_hz(omega2), x, res, result.certified_count, info


def solve_matrix(K, mass_diagonal: ArrayLike, window_hz=None, *, vectors: bool = True,
                 backend: str = DEFAULT_BACKEND, **options):
    """All modes of ``K x = omega^2 M x`` with frequency in ``(f_min, f_max]``.

    Parameters
    ----------
    K : sparse or ndarray, shape=(n, n), float64 or complex128
        Real symmetric stiffness (a real gauge) or complex Hermitian (the (111) slab, a physical gauge).
    mass_diagonal : array_like, shape=(n,)
        Positive masses and moments of inertia.
    window_hz : (float, float) or None
        Frequency window in Hz; None for the whole spectrum.
    vectors : bool
        Return eigenvectors (M-orthonormal, still in K's gauge) and residuals.
    backend : str
        A key of :data:`BACKENDS` (default ``"auto"``).
    **options
        Backend options (:func:`accepted_options`); a misspelt one raises ParameterError.

    Returns
    -------
    frequency_hz, x, residual, certified_count, info
        As :func:`solve_scaled`.
    """
    window_hz = check_window("window", window_hz)
    m = np.asarray(mass_diagonal, dtype=float)
    return solve_scaled(_mass_scale(K, m), m, window_hz, vectors=vectors, backend=backend, **options)


def solve(slab, k_pi_over_a: ArrayLike, window_khz=None, *, vectors: bool = True,
          backend: str = DEFAULT_BACKEND, **options) -> Modes:
    """All modes of a finalized slab at one k∥ inside a frequency window.

    Parameters
    ----------
    slab : FinalizedSlab
        Or any finalized cut (``FinalizedCutSlab``); ``mass_scaled(k)`` may be complex Hermitian (111).
    k_pi_over_a : array_like, shape=(2,)
        In-plane wavevector in units of pi/a.
    window_khz : (float, float) or None
        Window ``(f_min, f_max]`` in kHz; None for all 6N modes.
    vectors : bool
        Also return eigenvectors (physical gauge, M-orthonormal) and residuals.
    backend : str
        A key of :data:`BACKENDS` (default ``"auto"``: dense LAPACK for small problems, the compiled
        sector kernels for windows of layered matrices).
    **options
        Backend options (:func:`accepted_options`); a misspelt one raises ParameterError.

    Returns
    -------
    Modes
    """
    k = finite_array("k∥", k_pi_over_a, (2,))
    if k.ndim != 1:
        raise ParameterError(f"k∥ must be one point (kx, ky), got shape {k.shape}")
    window_khz = check_window("window", window_khz)
    window_hz = None if window_khz is None else (window_khz[0] * KHZ, window_khz[1] * KHZ)
    choice("backend", backend, tuple(BACKENDS))
    gauged = real_gauge_view(slab, k) if "blocks" not in options else None
    if gauged is not None:  # a complex slab that a per-DOF gauge makes real here (111 on k_y = 0): the real paths
        slab = gauged
    asked = getattr(options.get("solver"), "method", options.get("method", "auto")) != "auto"  # (needs the blocks)
    if backend in BLOCK_BACKENDS and "blocks" not in options and (slab.n_dof > dense_at_most(backend) or asked):
        options["blocks"] = from_layer_blocks(slab.layer_blocks(k[None, :]))
    norm_k = _norm_k(slab, options.get("blocks")) if vectors else None
    H = None
    try:
        direct = _sector_engine_solve(slab, backend, window_hz, vectors, norm_k, options)
        if direct is not None:  # the sector engine needs no sparse matrix (44 ms to build at 1e5 layers)
            return _modes(slab, k, window_hz, backend, *direct, gauged=True)
        H = slab.mass_scaled(k)
        f, x, res, count, info = solve_scaled(H, slab.mass_diagonal, window_hz,
                                              vectors=vectors, backend=backend, norm_k=norm_k, **options)
    except (ConvergenceError, CertificationError) as exc:
        # The converged part, as a Modes like a full result (residuals included).
        if isinstance(exc.partial, WindowResult):
            direct_path = H is None  # (the sector engine's vectors are in the physical gauge already)
            finished = _finish(H, slab.mass_diagonal, exc.partial, time.perf_counter(), vectors, norm_k,
                               gauge=slab.gauge if direct_path else None)
            exc.partial = _modes(slab, k, window_hz, backend, *finished, gauged=direct_path)
        raise
    return _modes(slab, k, window_hz, backend, f, x, res, count, info)


def _sector_engine_solve(slab, backend, window_hz, vectors, norm_k, options):
    """The window (or the whole spectrum) straight from the layer blocks when the backend would give it to
    the sector engine.

    That is: slepc's sector route, or where :func:`._plan.route` answers ``"engine"`` for auto/scipy, with
    no option but the batch's own (``blocks``, ``count``, ``solver``, ``shift``, ``blas_threads_limit``;
    a batch's ``solver`` refuses the options the engine would ignore).  Returns the :func:`_finish` tuple,
    or None to take the ordinary path (which also handles the engine declining).
    """
    blocks = options.get("blocks")
    if blocks is None or (vectors and norm_k is None):
        return None
    t0 = time.perf_counter()
    m = np.asarray(slab.mass_diagonal, dtype=float)
    # residuals inside the sectors (no H y assembled) when every layer has the same masses
    weights = (m[:blocks.block_size], norm_k) if vectors and _uniform_layers(m, blocks.block_size) else None
    if backend == "slepc":
        if window_hz is None or blocks.is_complex:  # (complex: the real embedding of H, the ordinary path)
            return None
        # slepc's sector route (SLEPc per symmetry sector, no MUMPS) from the blocks; None: MUMPS on H
        _check_options(backend, options)
        result = slepc_blocks(blocks, _counting_window(window_hz), vectors, options, residual_weights=weights)
        return None if result is None else _finish(None, m, result, t0, vectors, norm_k, gauge=slab.gauge,
                                                   backend=backend)
    solver = options.get("solver")
    if (backend not in ("auto", "scipy") or blocks.n_batch != 1
            or set(options) - {"blocks", "count", "solver", "shift", "blas_threads_limit"}
            or route(backend, slab.n_dof, window=window_hz is not None, layered=not blocks.padding,
                     complex_=blocks.is_complex, count=options.get("count"),
                     method=getattr(solver, "method", "auto")) != "engine"):
        return None  # (the engine is real-only: complex Hermitian blocks take the ordinary path)
    if solver is not None:
        solver.refuse_ignored("engine")
    info = {"chosen_backend": "scipy"} if backend == "auto" else {}
    if window_hz is None:  # the whole spectrum: dense LAPACK on each symmetry sector
        w, y, hy, res = layered_spectrum(blocks, vectors, info, weights)
        info["method"] = "symmetry sectors + dense LAPACK on each (whole spectrum)"
        return _finish(None, m, WindowResult(w, y, len(w), hy, info, residuals=res), t0, vectors, norm_k,
                       gauge=slab.gauge, backend=backend)
    lo, hi = _counting_window(window_hz)
    complex_gauge = np.iscomplexobj(slab.gauge)
    result = layered_result(blocks, float(lo), float(hi), options.get("count"), vectors, info, weights,
                            complex_buffer=complex_gauge)
    if result is None:
        return None
    return _finish(None, m, result, t0, vectors, norm_k, gauge=slab.gauge, in_place=complex_gauge, backend=backend)


def _uniform_layers(m: NDArray, b: int) -> bool:
    """Whether the masses repeat layer after layer (blocks of ``b``)."""
    return m.size % b == 0 and bool(np.all(m.reshape(-1, b) == m[:b]))


def _norm_k(slab, blocks) -> float | None:
    """``max_i sum_j |K_ij|`` of the slab from its block tables (None: let residuals() take it from H)."""
    if blocks is None or blocks.n_batch != 1 or blocks.padding:
        return None
    b = blocks.block_size
    m = np.asarray(slab.mass_diagonal, dtype=float)
    if not _uniform_layers(m, b):
        return None  # beads of different masses: no per-layer weight
    sq = np.sqrt(m[:b])
    return float(np.max(weighted_abs_row_sums(blocks, sq).reshape(-1, b) * sq))


def _modes(slab, k, window_hz, backend, f, x, res, count, info, gauged: bool = False) -> Modes:
    if x is not None and not gauged:
        x = slab.gauge[:, None] * x
    if isinstance(slab, RealGaugeView):
        info = {**info, "gauge": "real on this k∥ (mirror with time reversal), mapped back to the physical one"}
    return Modes(frequencies_hz=f, vectors=x, residuals=res, certified_count=count, backend=backend,
                 k_pi_over_a=k, window_hz=window_hz, info=info)

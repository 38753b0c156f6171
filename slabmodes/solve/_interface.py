"""One solve() over every backend: windows, gauge, M-orthonormal vectors and residuals."""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, finite_array, window as check_window
from ..errors import ParameterError
from ..units import KHZ, hz_to_omega2, omega2_to_hz
from ._dense import dense_window
from ._result import Modes

__all__ = ["BACKENDS", "solve", "solve_matrix", "solve_scaled", "residuals"]

#: name -> callable(H, window_omega2, vectors, **options) -> (omega2, y, certified_count, info_dict or None)
BACKENDS = {"dense": dense_window}


def residuals(H: sp.spmatrix, mass_diagonal: NDArray, omega2: NDArray, y: NDArray) -> NDArray[np.float64]:
    """Relative residuals ``||K x - omega^2 M x|| / (||K||_1 ||x||)`` of mass-scaled pairs.

    Computed from ``H = M^-1/2 K M^-1/2`` and ``y = M^1/2 x`` without forming K:
    ``K x - omega^2 M x = M^1/2 (H y - omega^2 y)`` and the column sums of ``|K|``
    are ``sqrt(m) * (|H| sqrt(m))``.

    Parameters
    ----------
    H : sparse, shape=(n, n)
    mass_diagonal : ndarray, shape=(n,)
    omega2 : ndarray, shape=(m,)
    y : ndarray, shape=(n, m)
    """
    if y.shape[1] == 0:
        return np.zeros(0)
    sq = np.sqrt(mass_diagonal)
    r = sq[:, None] * (H @ y - y * omega2[None, :])
    norm_k = np.max(sq * (abs(H) @ sq))
    x_norm = np.linalg.norm(y / sq[:, None], axis=0)
    return np.linalg.norm(r, axis=0) / (norm_k * x_norm)


def _mass_scale(K, mass_diagonal):
    """``M^-1/2 K M^-1/2`` of a sparse K, scaled entry by entry."""
    K = sp.csr_matrix(K, dtype=float)
    s = 1.0 / np.sqrt(mass_diagonal)
    H = K.copy()
    rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
    H.data *= s[rows] * s[K.indices]
    return H


def solve_scaled(H, mass_diagonal, window_hz, *, vectors: bool, backend: str, **options):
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
    m = np.asarray(mass_diagonal, dtype=float)
    lam_window = None if window_hz is None else tuple(hz_to_omega2(window_hz))
    t0 = time.perf_counter()
    omega2, y, count, *rest = BACKENDS[backend](H, lam_window, vectors, **options)
    info = dict(rest[0]) if rest and rest[0] else {}
    info["solve_seconds"] = time.perf_counter() - t0
    order = np.argsort(omega2)
    omega2 = np.asarray(omega2)[order]
    x = res = None
    if vectors:
        y = np.asarray(y)[:, order]
        res = residuals(H, m, omega2, y)
        x = y / np.sqrt(m)[:, None]
    return omega2_to_hz(omega2), x, res, count, info


def solve_matrix(K, mass_diagonal: ArrayLike, window_hz=None, *, vectors: bool = True,
                 backend: str = "dense", **options):
    """All modes of ``K x = omega^2 M x`` with frequency in ``(f_min, f_max]``.

    Parameters
    ----------
    K : sparse or ndarray, shape=(n, n), float64
        Real symmetric stiffness (the real gauge).
    mass_diagonal : array_like, shape=(n,)
        Positive masses and moments of inertia.
    window_hz : (float, float) or None
        Frequency window in Hz; None for the whole spectrum.
    vectors : bool
        Return eigenvectors (M-orthonormal, still in K's gauge) and residuals.
    backend : str
        A key of :data:`BACKENDS`.

    Returns
    -------
    frequency_hz, x, residual, certified_count, info
        As :func:`solve_scaled`.
    """
    window_hz = check_window("window", window_hz)
    m = np.asarray(mass_diagonal, dtype=float)
    return solve_scaled(_mass_scale(K, m), m, window_hz, vectors=vectors, backend=backend, **options)


def solve(slab, k_pi_over_a: ArrayLike, window_khz=None, *, vectors: bool = True,
          backend: str = "dense", **options) -> Modes:
    """All modes of a finalized slab at one k∥ inside a frequency window.

    Parameters
    ----------
    slab : FinalizedSlab
    k_pi_over_a : array_like, shape=(2,)
        In-plane wavevector in units of pi/a.
    window_khz : (float, float) or None
        Window ``(f_min, f_max]`` in kHz; None for all 6N modes.
    vectors : bool
        Also return eigenvectors (physical gauge, M-orthonormal) and residuals.
    backend : str
        A key of :data:`BACKENDS`.

    Returns
    -------
    Modes
    """
    k = finite_array("k∥", k_pi_over_a, (2,))
    if k.ndim != 1:
        raise ParameterError(f"k∥ must be one point (kx, ky), got shape {k.shape}")
    window_khz = check_window("window", window_khz)
    window_hz = None if window_khz is None else (window_khz[0] * KHZ, window_khz[1] * KHZ)
    f, x, res, count, info = solve_scaled(slab.mass_scaled(k), slab.mass_diagonal, window_hz,
                                          vectors=vectors, backend=backend, **options)
    if x is not None:
        x = slab.gauge[:, None] * x
    return Modes(frequencies_hz=f, vectors=x, residuals=res, certified_count=count, backend=backend,
                 k_pi_over_a=k, window_hz=window_hz, info=info)

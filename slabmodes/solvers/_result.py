"""The result of an eigen-solve, with its evidence."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..units import KHZ

__all__ = ["Modes"]


@dataclass(frozen=True)
class Modes:
    """Eigenmodes of a slab at one k∥ inside a frequency window.

    Attributes
    ----------
    frequencies_hz : ndarray, shape=(n_modes,), float64
        Ascending, signed (negative for omega^2 < 0).
    vectors : ndarray, shape=(6N, n_modes), complex128, or None
        Displacements and rotations ``q`` in the physical gauge, M-orthonormal
        (``q^H M q = 1``); ``None`` when vectors were not asked for.
    residuals : ndarray, shape=(n_modes,), or None
        ``||K x - omega^2 M x|| / (||K||_1 ||x||)`` of every pair (2-norms of
        vectors, 1-norm of K, working gauge (real, or complex Hermitian for (111)), SI units).
    certified_count : int or None
        Eigenvalues inside the window by Sylvester's inertia or an exact dense
        count; equals ``n_modes`` for a certified result.
    backend : str
        Which solver produced the modes.
    k_pi_over_a : ndarray, shape=(2,)
        The in-plane wavevector, pi/a.
    window_hz : tuple of float or None
        The frequency window ``(f_min, f_max]``; None for the whole spectrum.
    info : dict
        Backend details (shift, iterations, timings).
    """

    frequencies_hz: NDArray[np.float64]
    vectors: NDArray[np.complex128] | None
    residuals: NDArray[np.float64] | None
    certified_count: int | None
    backend: str
    k_pi_over_a: NDArray[np.float64]
    window_hz: tuple | None = None
    info: dict = field(default_factory=dict)

    @property
    def frequencies_khz(self) -> NDArray[np.float64]:
        """Frequencies in kHz, shape=(n_modes,)."""
        return self.frequencies_hz / KHZ

    def __len__(self) -> int:
        return len(self.frequencies_hz)

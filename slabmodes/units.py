"""Units in one place.

Internally frequencies are in Hz and eigenvalues are ``omega**2`` in rad^2/s^2
of the mass-scaled problem; wavevectors are in units of pi/a and positions in
units of the cubic lattice constant ``a``.  kHz and pi/a appear only at the
edges (CLI, files, plots), always with the unit in the name.

Unstable or negative eigenvalues are reported as negative frequencies,
``sign(lam) * sqrt(|lam|) / 2 pi`` (phonopy's convention), never NaN.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["KHZ", "TWO_PI", "omega2_to_hz", "hz_to_omega2"]

KHZ = 1.0e3
TWO_PI = 2.0 * np.pi


def omega2_to_hz(omega2: ArrayLike) -> NDArray[np.float64]:
    """Signed frequency in Hz of eigenvalues ``omega**2`` (rad^2/s^2)."""
    lam = np.asarray(omega2, dtype=float)
    return np.sign(lam) * np.sqrt(np.abs(lam)) / TWO_PI


def hz_to_omega2(frequency_hz: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`omega2_to_hz`: signed ``omega**2`` of a signed frequency."""
    f = np.asarray(frequency_hz, dtype=float)
    return np.sign(f) * (TWO_PI * f) ** 2

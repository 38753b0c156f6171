"""Bulk Bloch problem ``D(k) q = omega^2 M q`` (docs/model.md §4 and §7)."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, finite_array
from ..model.materials import GranularModel
from ..units import omega2_to_hz
from ._bonds import bond_blocks, mass_diagonal

__all__ = ["bulk_dynamical_matrix", "bulk_modes", "BULK_GAUGE"]

#: Inversion x time reversal makes ``U^H D U`` real with this per-bead gauge (docs/model.md §7).
BULK_GAUGE = np.array([1j, 1j, 1j, 1, 1, 1])


def bulk_dynamical_matrix(model: GranularModel, k_pi_over_a: ArrayLike, *, gauge: str = "real",
                          mass_scaled: bool = True) -> NDArray:
    """Bulk Bloch matrix at many k at once.

    ``D(k) = sum_bonds [K_aa + K_ab exp(i k.d)]`` with one bead per primitive cell.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(n_k, 3) or (3,)
        Wavevectors in units of pi/a.
    gauge : {"real", "physical"}
        ``"real"`` returns ``U^H D U`` with ``U = diag(i, i, i, 1, 1, 1)``, real symmetric.
    mass_scaled : bool
        Return ``M^-1/2 D M^-1/2`` (eigenvalues omega^2 in rad^2/s^2) instead of D in SI.

    Returns
    -------
    ndarray, shape=(n_k, 6, 6) (or (6, 6) for a single k)
        float64 in the real gauge, complex128 in the physical one.
    """
    choice("gauge", gauge, ("real", "physical"))
    k = finite_array("k", k_pi_over_a, (3,))
    single = k.ndim == 1
    k = np.atleast_2d(k)
    bonds, k_self, k_pair = bond_blocks(model)
    phase = np.exp(1j * np.pi * k @ bonds.T)  # (n_k, 12)
    D = k_self.sum(axis=0)[None] + np.einsum("kb,bij->kij", phase, k_pair)
    scale = np.ones(6, dtype=complex)
    if mass_scaled:
        scale = scale / np.sqrt(mass_diagonal(model))
    if gauge == "real":
        scale = scale * BULK_GAUGE
    D = np.conj(scale)[:, None] * D * scale[None, :]
    if gauge == "real":
        D = D.real  # the imaginary part vanishes to rounding (tested)
    return D[0] if single else D


def bulk_modes(model: GranularModel, k_pi_over_a: ArrayLike, *, vectors: bool = False):
    """Bulk frequencies (and real-gauge mass-scaled eigenvectors) at many k.

    Returns
    -------
    frequency_hz : ndarray, shape=(n_k, 6)
        Ascending, signed (negative for negative omega^2).
    vectors : ndarray, shape=(n_k, 6, 6), optional
        Columns are orthonormal eigenvectors of the real-gauge mass-scaled D(k).
    """
    D = bulk_dynamical_matrix(model, k_pi_over_a)
    if vectors:
        lam, vec = np.linalg.eigh(D)
        return omega2_to_hz(lam), vec
    return omega2_to_hz(np.linalg.eigvalsh(D))

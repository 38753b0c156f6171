"""Bond blocks of a surface cut in its frame, and the interior layer couplings B_m(k∥) (docs/model.md §5b).

Displacements and rotations are expressed in the surface frame: ``u_frame = R u``
and ``w_frame = R w`` with ``R = cut.frame`` (the rows x, y, n), so every 6x6
contact block becomes ``R6 K R6^T`` with ``R6 = diag(R, R)``.  (The contact law
is isotropic, so this is also the element of the rotated bond; the (110) frame
of the issue is left-handed, x × y = -n, and rotating the blocks, rather than
re-evaluating the contact law in frame coordinates, keeps ``w`` the physical
rotation vector there too.)
"""
from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array
from ..lattice.cuts import SurfaceCut, surface_cut
from ..model.materials import GranularModel
from ._bonds import bond_blocks, mass_diagonal

__all__ = ["cut_bond_blocks", "wall_block", "layer_couplings"]


def _rotation6(cut: SurfaceCut) -> NDArray:
    r6 = np.zeros((6, 6))
    r6[:3, :3] = r6[3:, 3:] = cut.frame
    return r6


@functools.lru_cache(maxsize=64)
def _cached_blocks(model: GranularModel, name: str) -> tuple[NDArray, NDArray, NDArray]:
    cut = surface_cut(name)
    _, k_self, k_pair = bond_blocks(model)
    r6 = _rotation6(cut)
    out = (np.asarray(cut.bonds_a), np.einsum("ia,mab,jb->mij", r6, k_self, r6),
           np.einsum("ia,mab,jb->mij", r6, k_pair, r6))
    for b in out[1:]:
        b.setflags(write=False)
    return out


def cut_bond_blocks(model: GranularModel, cut) -> tuple[NDArray, NDArray, NDArray]:
    """The 12 bonds and their contact blocks in the surface frame of ``cut``.

    Returns
    -------
    bonds_a : ndarray, shape=(12, 3)
        Bond vectors in the frame, units of a (``cut.bonds_a``).
    k_self, k_pair : ndarray, shape=(12, 6, 6), float64
        ``K_aa`` and ``K_ab`` of each bond, frame components, SI; cached and read-only.
    """
    return _cached_blocks(model, surface_cut(cut).name)


def wall_block(model: GranularModel, cut, side: str) -> NDArray[np.float64]:
    """``K_aa`` of a contact with a rigid plane of normal ``+n`` (top) or ``-n`` (bottom) at r_b, frame, shape=(6, 6)."""
    cut = surface_cut(cut)
    normal = cut.frame[2] * (0.5 if side == "top" else -0.5)
    r6 = _rotation6(cut)
    return r6 @ bond_blocks(model, normal[None, :])[1][0] @ r6.T


def layer_couplings(model: GranularModel, cut, k_pi_over_a: ArrayLike, *, mass_scaled: bool = True) -> NDArray:
    """Interior layer couplings ``B_m(k∥)``, m = -J..J (J = ``cut.max_jump``), physical gauge, frame components.

    ``B_m = delta_m0 sum_bonds K_aa + sum_{bonds with jump m} K_ab exp(i pi k∥.d∥)``, so that
    ``sum_m B_m exp(i q m)`` is the bulk Bloch matrix of :func:`~slabmodes.assembly.bulk.bulk_dynamical_matrix`
    (physical gauge) at the cubic wavevector ``frame.T @ (k_x, k_y, q / (pi h))`` (pi/a), rotated into the frame.
    Rows of an interior layer only: no terminations.

    Parameters
    ----------
    model : GranularModel
    cut : str or SurfaceCut
        ``"001"``, ``"110"`` or ``"111"``.
    k_pi_over_a : array_like, shape=(n_k, 2) or (2,)
        In-plane wavevectors (k_x, k_y) in pi/a along the frame's x and y (a single point counts as n_k = 1).
    mass_scaled : bool
        Return ``M^-1/2 B_m M^-1/2`` (rad^2/s^2) instead of SI stiffness.

    Returns
    -------
    ndarray, shape=(n_k, 2J+1, 6, 6), complex128
        ``B[:, J + m]`` couples layer l (rows) to layer l + m (columns); ``B_{-m} = B_m^H``.
    """
    cut = surface_cut(cut)
    k = np.atleast_2d(finite_array("k∥", k_pi_over_a, (2,)))
    bonds, k_self, k_pair = cut_bond_blocks(model, cut)
    J = cut.max_jump
    phase = np.exp(1j * np.pi * k @ bonds[:, :2].T)  # (n_k, 12)
    onehot = (cut.jumps[:, None] == np.arange(-J, J + 1)[None, :]).astype(float)  # (12, 2J+1)
    B = np.einsum("kb,bm,bij->kmij", phase, onehot, k_pair)
    B[:, J] += k_self.sum(axis=0)
    if mass_scaled:
        s = 1.0 / np.sqrt(mass_diagonal(model))
        B = B * (s[:, None] * s[None, :])
    return B

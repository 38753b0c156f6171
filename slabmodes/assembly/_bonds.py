"""6x6 blocks of the 12 FCC contacts, computed once per model (private)."""
from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from ..lattice.fcc import fcc_bonds
from ..model.contact import contact_element
from ..model.materials import GranularModel


@functools.lru_cache(maxsize=64)
def _fcc_bond_blocks(model: GranularModel) -> tuple[NDArray, NDArray, NDArray]:
    # The 12 contact elements depend on the model only: computed once per model, not per k
    # (root finders evaluate D(k) one k at a time, and this was 3/4 of such a call).
    bonds_a = fcc_bonds()
    element = contact_element(bonds_a, model.stiffness, model.radius)
    blocks = (bonds_a, element[:, :6, :6].copy(), element[:, :6, 6:].copy())
    for b in blocks:
        b.setflags(write=False)  # shared between callers
    return blocks


def bond_blocks(model: GranularModel, bonds_a: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """The alpha-alpha and alpha-beta 6x6 blocks of each bond's contact element.

    Returns
    -------
    bonds_a : ndarray, shape=(m, 3)
        Bond vectors in units of a (default: the 12 FCC bonds of :func:`fcc_bonds`).
    k_self : ndarray, shape=(m, 6, 6)
        ``K_aa``: what the contact adds to the diagonal block of bead alpha.
    k_pair : ndarray, shape=(m, 6, 6)
        ``K_ab``: the coupling of alpha to beta.

    With the default bonds the arrays are cached per model and read-only.
    """
    if bonds_a is None:
        return _fcc_bond_blocks(model)
    bonds_a = np.asarray(bonds_a, dtype=float)
    element = contact_element(bonds_a, model.stiffness, model.radius)
    return bonds_a, element[:, :6, :6], element[:, :6, 6:]


def mass_diagonal(model: GranularModel) -> NDArray[np.float64]:
    """``(m, m, m, I, I, I)`` of one bead, shape=(6,)."""
    return np.array([model.mass] * 3 + [model.inertia] * 3)

"""The bulk FCC crystal: 12 nearest-neighbour bonds and high-symmetry points (docs/model.md §1, §4)."""
from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from .paths import KPath, path_through

__all__ = ["fcc_bonds", "reciprocal_vectors", "FCC_POINTS_PI_OVER_A", "fcc_path", "FCC_STANDARD_PATH"]


def fcc_bonds() -> NDArray[np.float64]:
    """The 12 nearest-neighbour bond vectors in units of ``a``.

    Returns
    -------
    ndarray, shape=(12, 3)
        ``(1/2)(+-1, +-1, 0)`` and permutations; ordered in-layer (z = 0)
        first, then the four with z > 0, then the four with z < 0, which is the
        order the (001) slab assembly relies on.
    """
    bonds = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        for si, sj in itertools.product((1, -1), repeat=2):
            v = np.zeros(3)
            v[i], v[j] = 0.5 * si, 0.5 * sj
            bonds.append(v)
    bonds = np.array(bonds)
    order = np.lexsort((np.arange(12), np.where(bonds[:, 2] == 0, 0, np.where(bonds[:, 2] > 0, 1, 2))))
    return bonds[order]


def reciprocal_vectors() -> NDArray[np.float64]:
    """Primitive reciprocal vectors of FCC in units of pi/a, shape=(3, 3) (rows).

    ``(2)(-1, 1, 1)`` and permutations: a Bloch matrix is periodic under
    ``k -> k + G`` for every integer combination of these rows.
    """
    return 2.0 * np.array([[-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0]])


#: FCC high-symmetry points in units of pi/a (docs/model.md §4 gives them in 2 pi / a).
FCC_POINTS_PI_OVER_A: dict[str, NDArray[np.float64]] = {
    "Γ": np.array([0.0, 0.0, 0.0]),
    "X": np.array([0.0, 2.0, 0.0]),
    "W": np.array([1.0, 2.0, 0.0]),
    "K": np.array([1.5, 1.5, 0.0]),
    "L": np.array([1.0, 1.0, 1.0]),
    "U": np.array([0.5, 2.0, 0.5]),
}

#: The standard FCC path (Setyawan-Curtarolo); "|" marks a jump.
FCC_STANDARD_PATH = "Γ-X-W-K-Γ-L-U-W-L-K|U-X"


def fcc_path(spec: str = FCC_STANDARD_PATH, points_per_inverse_pi_over_a: float = 40.0) -> KPath:
    """A path through named FCC points, e.g. ``"Γ-X-W-K-Γ-L"``; ``G`` is accepted for Γ."""
    return path_through(spec, FCC_POINTS_PI_OVER_A, points_per_inverse_pi_over_a)

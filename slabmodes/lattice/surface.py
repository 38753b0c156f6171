"""The (001) surface Brillouin zone (docs/model.md §5).

The slab's 2D lattice is spanned by ``(a/2)(1, 1)`` and ``(a/2)(1, -1)``; its
zone is a square with corners at ``(+-2, 0)`` and ``(0, +-2)`` pi/a.  Labels
follow the paper: X̄ is the corner ``(2, 0)`` pi/a, the projection of bulk X
along [100]; M̄ is the edge midpoint ``(1, 1)`` pi/a.  The paper's Γ̄-X̄ runs
along k_x from 0 to 2 pi/a and its mode launching uses ``k_x = 1.9 pi/a``.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array, integer
from .paths import KPath, path_through

__all__ = ["SURFACE_POINTS_PI_OVER_A", "SURFACE_RECIPROCAL_PI_OVER_A", "surface_path", "surface_grid",
           "fold_to_surface_zone"]

SURFACE_POINTS_PI_OVER_A: dict[str, NDArray[np.float64]] = {
    "Γ̄": np.array([0.0, 0.0]),
    "X̄": np.array([2.0, 0.0]),
    "Ȳ": np.array([0.0, 2.0]),
    "M̄": np.array([1.0, 1.0]),
}

#: Reciprocal vectors of the slab's 2D lattice (rows), pi/a.
SURFACE_RECIPROCAL_PI_OVER_A = np.array([[2.0, 2.0], [2.0, -2.0]])


def surface_path(spec: str = "Γ̄-X̄", points_per_inverse_pi_over_a: float = 100.0, *, n_points: int | None = None) -> KPath:
    """A path through named surface points, e.g. ``"Γ̄-X̄"`` or the closed ``"Γ̄-X̄-M̄-Γ̄"``.

    ASCII names ``G``, ``X``, ``Y``, ``M`` are accepted.  With ``n_points`` the
    whole path has exactly that many points (endpoints included).
    """
    return path_through(spec, SURFACE_POINTS_PI_OVER_A, points_per_inverse_pi_over_a, n_points=n_points)


def surface_grid(n: int, *, extent_pi_over_a: float = 2.0) -> NDArray[np.float64]:
    """A uniform ``n x n`` grid of k∥ over the square ``[-e, e]^2`` pi/a, shape=(n*n, 2)."""
    n = integer("grid size", n, minimum=1)
    axis = np.linspace(-extent_pi_over_a, extent_pi_over_a, n)
    kx, ky = np.meshgrid(axis, axis, indexing="ij")
    return np.column_stack([kx.ravel(), ky.ravel()])


def fold_to_surface_zone(k_pi_over_a: ArrayLike) -> NDArray[np.float64]:
    """Map k∥ (shape=(..., 2), pi/a) into the first surface zone ``|kx| + |ky| <= 2``.

    The slab's Bloch matrix is periodic under the reciprocal vectors
    ``(2, 2)`` and ``(2, -2)`` pi/a, so this changes no physics.
    """
    k = finite_array("k∥", k_pi_over_a, (2,))
    # Coordinates along the reciprocal basis: k = s b1 + t b2 with b1 = (2,2), b2 = (2,-2).
    s = (k[..., 0] + k[..., 1]) / 4.0
    t = (k[..., 0] - k[..., 1]) / 4.0
    s = s - np.round(s)
    t = t - np.round(t)
    return np.stack([2.0 * (s + t), 2.0 * (s - t)], axis=-1)

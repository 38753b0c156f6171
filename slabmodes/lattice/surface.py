"""Surface Brillouin zones: the (001) zone of the paper, and those of every cut (docs/model.md §5, §5b).

The slab's 2D lattice is spanned by ``(a/2)(1, 1)`` and ``(a/2)(1, -1)``; its
zone is a square with corners at ``(+-2, 0)`` and ``(0, +-2)`` pi/a.  Labels
follow the paper: X̄ is the corner ``(2, 0)`` pi/a, the projection of bulk X
along [100]; M̄ is the edge midpoint ``(1, 1)`` pi/a.  The paper's Γ̄-X̄ runs
along k_x from 0 to 2 pi/a and its mode launching uses ``k_x = 1.9 pi/a``.

Every function takes ``surface="001" | "110" | "111"``: the named points, zone
and reciprocal vectors of that cut (:mod:`slabmodes.lattice.cuts`); the (001)
results are unchanged.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array, integer
from .cuts import surface_cut
from .paths import KPath, named_point, path_through

__all__ = ["SURFACE_POINTS_PI_OVER_A", "SURFACE_RECIPROCAL_PI_OVER_A", "DEFAULT_SURFACE_PATHS", "surface_points",
           "surface_point", "surface_path", "surface_grid", "fold_to_surface_zone", "surface_zone_corners"]

SURFACE_POINTS_PI_OVER_A: dict[str, NDArray[np.float64]] = {
    "Γ̄": np.array([0.0, 0.0]),
    "X̄": np.array([2.0, 0.0]),
    "Ȳ": np.array([0.0, 2.0]),
    "M̄": np.array([1.0, 1.0]),
}

#: Reciprocal vectors of the slab's 2D lattice (rows), pi/a.
SURFACE_RECIPROCAL_PI_OVER_A = np.array([[2.0, 2.0], [2.0, -2.0]])


#: Default path of each cut: from Γ̄ to the first zone-boundary point (the paper's Γ̄-X̄ for 001).
DEFAULT_SURFACE_PATHS = {"001": "Γ̄-X̄", "110": "Γ̄-X̄", "111": "Γ̄-K̄"}


def surface_points(surface="001") -> dict[str, NDArray[np.float64]]:
    """Named points of the cut's surface zone in pi/a (001: Γ̄ X̄ Ȳ M̄; 110: Γ̄ X̄ Ȳ S̄; 111: Γ̄ K̄ M̄)."""
    cut = surface_cut(surface)
    return SURFACE_POINTS_PI_OVER_A if cut.name == "001" else cut.points


def surface_point(name: str, surface="001") -> NDArray[np.float64]:
    """One named point of the cut, shape=(2,), pi/a; ASCII names (``G``, ``K``, ``S``, ...) are accepted.

    Raises
    ------
    ParameterError
        Not a point of this cut (the message names the allowed ones).
    """
    return named_point(name, surface_points(surface))[1].copy()


def surface_path(spec: str = "Γ̄-X̄", points_per_inverse_pi_over_a: float = 100.0, *, n_points: int | None = None,
                 surface="001") -> KPath:
    """A path through named surface points, e.g. ``"Γ̄-X̄"`` or the closed ``"Γ̄-X̄-M̄-Γ̄"``.

    ASCII names ``G``, ``X``, ``Y``, ``M`` (``S`` for 110, ``K`` for 111) are accepted.  With
    ``n_points`` the whole path has exactly that many points (endpoints included).  ``spec=None``
    takes the cut's :data:`DEFAULT_SURFACE_PATHS` entry.
    """
    cut = surface_cut(surface)
    spec = DEFAULT_SURFACE_PATHS[cut.name] if spec is None else spec
    return path_through(spec, surface_points(cut), points_per_inverse_pi_over_a, n_points=n_points)


def surface_zone_corners(surface="001") -> NDArray[np.float64]:
    """Corners of the cut's first surface zone (Wigner-Seitz cell of the reciprocal lattice), pi/a.

    Returns
    -------
    ndarray, shape=(n_corners, 2)
        Counter-clockwise from the positive k_x axis (4 for the 001 and 110 rectangles, 6 for 111).
    """
    b = surface_cut(surface).reciprocal_pi_over_a
    n = np.array([(i, j) for i in range(-2, 3) for j in range(-2, 3) if (i, j) != (0, 0)], dtype=float)
    G = n @ b  # (24, 2) shortest reciprocal vectors and a few more
    # Vertices: intersections of pairs of Bragg lines k.G = |G|^2/2 that satisfy every constraint.
    i, j = np.triu_indices(len(G), 1)
    A = np.stack([G[i], G[j]], axis=1)
    det = np.linalg.det(A)
    ok = np.abs(det) > 1e-12
    rhs = 0.5 * np.stack([(G[i] ** 2).sum(1), (G[j] ** 2).sum(1)], axis=1)
    v = np.linalg.solve(A[ok], rhs[ok][..., None])[..., 0]
    inside = np.all(v @ G.T <= 0.5 * (G ** 2).sum(1) + 1e-9, axis=1)
    v = np.unique(np.round(v[inside], 12), axis=0)
    angle = np.mod(np.arctan2(v[:, 1], v[:, 0]), 2 * np.pi)
    return v[np.argsort(angle)]


def surface_grid(n: int, *, extent_pi_over_a: float | None = None, surface="001") -> NDArray[np.float64]:
    """A uniform ``n x n`` grid of k∥ over a rectangle around the surface zone, shape=(n*n, 2), pi/a.

    ``extent_pi_over_a`` e gives the square ``[-e, e]^2``; the default is the cut's zone bounding box
    (001: ``[-2, 2]^2`` as before; 110: ``[-sqrt2, sqrt2] x [-1, 1]``; 111: ``[-4 sqrt2/3, ...] x [-2 sqrt(2/3), ...]``).
    """
    n = integer("grid size", n, minimum=1)
    if extent_pi_over_a is None:
        ex, ey = np.abs(surface_zone_corners(surface)).max(axis=0) if surface_cut(surface).name != "001" else (2.0, 2.0)
    else:
        ex = ey = extent_pi_over_a
    kx, ky = np.meshgrid(np.linspace(-ex, ex, n), np.linspace(-ey, ey, n), indexing="ij")
    return np.column_stack([kx.ravel(), ky.ravel()])


def fold_to_surface_zone(k_pi_over_a: ArrayLike, surface="001") -> NDArray[np.float64]:
    """Map k∥ (shape=(..., 2), pi/a) into the cut's first surface zone (001: ``|kx| + |ky| <= 2``).

    The slab's Bloch matrix is periodic under the cut's reciprocal vectors
    (001: ``(2, 2)`` and ``(2, -2)`` pi/a), so this changes no physics.
    """
    k = finite_array("k∥", k_pi_over_a, (2,))
    cut = surface_cut(surface)
    if cut.name != "001":
        b = cut.reciprocal_pi_over_a
        frac = k @ np.linalg.inv(b)
        base = (frac - np.round(frac)) @ b
        shifts = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)], dtype=float) @ b  # (9, 2)
        images = base[..., None, :] + shifts
        best = np.argmin((images ** 2).sum(-1), axis=-1)
        return np.take_along_axis(images, best[..., None, None], axis=-2)[..., 0, :]
    # Coordinates along the reciprocal basis: k = s b1 + t b2 with b1 = (2,2), b2 = (2,-2).
    s = (k[..., 0] + k[..., 1]) / 4.0
    t = (k[..., 0] - k[..., 1]) / 4.0
    s = s - np.round(s)
    t = t - np.round(t)
    return np.stack([2.0 * (s + t), 2.0 * (s - t)], axis=-1)

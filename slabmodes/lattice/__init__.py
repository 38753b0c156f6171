"""FCC geometry, nearest neighbours and Brillouin-zone paths.

Positions are in units of the cubic lattice constant ``a``; wavevectors are in
units of ``pi/a``, so a Bloch phase is ``exp(i pi k.d)``.
"""
from .fcc import FCC_POINTS_PI_OVER_A, fcc_bonds, fcc_path, reciprocal_vectors
from .surface import (SURFACE_POINTS_PI_OVER_A, surface_path, surface_grid, fold_to_surface_zone, surface_points,
                      surface_point, surface_zone_corners, DEFAULT_SURFACE_PATHS)
from .paths import KPath, path_through
from .cuts import CUTS, SurfaceCut, surface_cut

__all__ = [
    "fcc_bonds",
    "reciprocal_vectors",
    "FCC_POINTS_PI_OVER_A",
    "fcc_path",
    "SURFACE_POINTS_PI_OVER_A",
    "surface_path",
    "surface_grid",
    "fold_to_surface_zone",
    "KPath",
    "path_through",
    "surface_points",
    "surface_point",
    "surface_zone_corners",
    "DEFAULT_SURFACE_PATHS",
    "CUTS",
    "SurfaceCut",
    "surface_cut",
]

"""Bloch matrices: the bulk D(k) and the sparse (001) slab K(k∥), M, terminations, real gauge."""
from .bulk import bulk_dynamical_matrix, bulk_modes, BULK_GAUGE
from .slab import Slab, FinalizedSlab, TERMINATIONS, SLAB_GAUGE, COMPONENTS

__all__ = [
    "bulk_dynamical_matrix",
    "bulk_modes",
    "BULK_GAUGE",
    "Slab",
    "FinalizedSlab",
    "TERMINATIONS",
    "SLAB_GAUGE",
    "COMPONENTS",
]

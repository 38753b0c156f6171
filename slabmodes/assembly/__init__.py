"""Bloch matrices: the bulk D(k) and the sparse slab K(k∥) of the (001), (110), (111) cuts, M, terminations, gauges."""
from .bulk import bulk_dynamical_matrix, bulk_modes, BULK_GAUGE
from .slab import Slab, FinalizedSlab, TERMINATIONS, SLAB_GAUGE, COMPONENTS
from .cut import FinalizedCutSlab, layer_couplings

__all__ = [
    "bulk_dynamical_matrix",
    "bulk_modes",
    "BULK_GAUGE",
    "Slab",
    "FinalizedSlab",
    "TERMINATIONS",
    "SLAB_GAUGE",
    "COMPONENTS",
    "FinalizedCutSlab",
    "layer_couplings",
]

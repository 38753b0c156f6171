"""The DOF components of a bead and the per-bead real gauge of the (001) and (110) slabs (docs/model.md §7)."""
from __future__ import annotations

import numpy as np

__all__ = ["COMPONENTS", "SLAB_GAUGE"]

COMPONENTS = ("ux", "uy", "uz", "wx", "wy", "wz")

#: Time reversal x C2 about the normal makes ``U^H K U`` real with this per-bead gauge (docs/model.md §7).
SLAB_GAUGE = np.array([1j, 1j, 1, 1j, 1j, 1])

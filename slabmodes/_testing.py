"""Views shared by the tests and the benchmarks (not public API): a slab seen in its physical gauge."""
from __future__ import annotations

import numpy as np

__all__ = ["PhysicalGauge"]


class PhysicalGauge:
    """A (001) slab seen in its physical gauge: ``mass_scaled`` complex Hermitian, ``gauge`` all ones.

    The same spectrum as the real-gauge slab, so the complex paths can be checked and timed against
    the real ones on one matrix.
    """

    def __init__(self, slab):
        self._slab = slab
        for name in ("description", "n_layers", "n_dof", "top", "bottom", "model", "mass_diagonal", "dof_layer",
                     "dof_component"):
            setattr(self, name, getattr(slab, name))
        self.gauge = np.ones(slab.n_dof, dtype=complex)
        self._scale = 1.0 / np.sqrt(slab.mass_diagonal)

    def mass_scaled(self, k):
        K = self._slab.stiffness(k, gauge="physical")  # complex CSR; scaled entry by entry (no sparse products)
        rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
        K.data *= self._scale[rows] * self._scale[K.indices]
        return K

    def layer_blocks(self, k, **_):
        return self._slab.layer_blocks(k, gauge="physical")

"""Helpers shared by tests and benchmarks: a slab seen in its physical gauge, and the check of a window
against the dense reference."""
from __future__ import annotations

import numpy as np


class PhysicalGauge:
    """A (001) slab seen in its physical gauge: ``mass_scaled`` complex Hermitian, ``gauge`` all ones."""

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


def assert_same_window(got, ref, slab, rtol):
    """``got`` (any backend's Modes) equals the dense ``ref``: count, frequencies, residuals, M-orthonormal
    vectors spanning the same invariant subspace (basis-free inside degenerate clusters)."""
    assert got.certified_count == len(got) == len(ref) == ref.certified_count
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=rtol, atol=1e-6)
    if len(got):
        assert got.residuals.max() <= 1e-12
        mass = slab.mass_diagonal
        gram = (got.vectors.conj().T * mass) @ got.vectors
        np.testing.assert_allclose(gram, np.eye(len(got)), atol=1e-10)
        p_got = got.vectors @ (got.vectors.conj().T * mass)
        p_ref = ref.vectors @ (ref.vectors.conj().T * mass)
        assert np.abs(p_got - p_ref).max() <= 1e-8 * max(np.abs(p_ref).max(), 1.0)


def rescaled_model(scale: float):
    """The paper's beads with normal and twisting stiffness times ``scale`` and rolling divided by it
    (the random stiffness sets of the backend property tests)."""
    from slabmodes.model import GranularModel, Stiffness

    s0 = GranularModel().stiffness
    return GranularModel(stiffness=Stiffness(normal=s0.normal * scale, shear=s0.shear, torsion=s0.torsion * scale,
                                             bending=s0.bending / scale))

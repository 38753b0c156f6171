"""Helpers shared by the tests: the check of a window against the dense reference (the physical-gauge view
lives in ``slabmodes._testing``, shared with the benchmarks)."""
from __future__ import annotations

import numpy as np

from slabmodes._testing import PhysicalGauge  # noqa: F401 - re-exported for the tests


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


def slab_windows(max_layers: int):
    """Hypothesis strategy of ``(slab, k, window_khz)`` for the backend property tests: 2 to ``max_layers``
    layers, any terminations, stiffnesses rescaled by 0.2-5 (:func:`rescaled_model`), kx in [-2, 2] with
    ky 0, 0.37 or kx / 2, and a window 0.5-40 kHz wide centred in 60-200 kHz."""
    from hypothesis import strategies as st

    from slabmodes.assembly import TERMINATIONS, Slab

    def build(layers, top, bottom, kx, ky, scale, centre, width):
        slab = Slab(layers, top, bottom, rescaled_model(scale)).finalized()
        return slab, (kx, kx * 0.5 if ky is None else ky), (centre - width / 2, centre + width / 2)

    return st.builds(build, layers=st.integers(2, max_layers), top=st.sampled_from(TERMINATIONS),
                     bottom=st.sampled_from(TERMINATIONS), kx=st.floats(-2.0, 2.0),
                     ky=st.sampled_from([0.0, 0.37, None]), scale=st.floats(0.2, 5.0),
                     centre=st.floats(60.0, 200.0), width=st.floats(0.5, 40.0))

"""Slabs of the (001), (110) and (111) surfaces (docs/model.md §5b): geometry, couplings, assembly."""
import numpy as np
import pytest

from slabmodes.assembly.bulk import bulk_dynamical_matrix
from slabmodes.assembly.cut import layer_couplings
from slabmodes.errors import ParameterError
from slabmodes.lattice.cuts import CUTS, surface_cut
from slabmodes.model.materials import GranularModel

MODEL = GranularModel()


def _rotation6(cut):
    r6 = np.zeros((6, 6))
    r6[:3, :3] = r6[3:, 3:] = cut.frame
    return r6


@pytest.mark.parametrize("name", CUTS)
def test_cut_geometry_is_consistent(name):
    cut = surface_cut(name)
    assert np.allclose(cut.frame @ cut.frame.T, np.eye(3), atol=1e-15)
    assert np.allclose(cut.cell_a @ cut.reciprocal_pi_over_a.T, 2 * np.eye(2), atol=1e-14)
    # every bond lands on a bead: normal part = jump * h, in-plane part = jump * shift + a cell vector
    assert np.allclose(cut.bonds_a[:, 2], cut.jumps * cut.spacing_a, atol=1e-15)
    frac = (cut.bonds_a[:, :2] - cut.jumps[:, None] * cut.layer_shift_a) @ np.linalg.inv(cut.cell_a)
    assert np.allclose(frac, np.round(frac), atol=1e-14)
    assert cut.max_jump == {"001": 1, "110": 2, "111": 1}[name]
    # one bead per cell per layer: the cell area times h is the FCC volume per bead, a^3 / 4
    assert abs(abs(np.linalg.det(cut.cell_a)) * cut.spacing_a - 0.25) < 1e-15


@pytest.mark.parametrize("name", CUTS)
def test_layer_couplings_sum_to_rotated_bulk_matrix(name):
    cut = surface_cut(name)
    rng = np.random.default_rng(16)
    k = rng.uniform(-3, 3, (7, 2))
    q = rng.uniform(-np.pi, np.pi, 7)
    J = cut.max_jump
    for mass_scaled in (False, True):
        B = layer_couplings(MODEL, name, k, mass_scaled=mass_scaled)
        assert B.shape == (7, 2 * J + 1, 6, 6)
        total = np.einsum("kmij,km->kij", B, np.exp(1j * q[:, None] * np.arange(-J, J + 1)))
        k_cubic = np.column_stack([k, q / (np.pi * cut.spacing_a)]) @ cut.frame
        D = bulk_dynamical_matrix(MODEL, k_cubic, gauge="physical", mass_scaled=mass_scaled)
        r6 = _rotation6(cut)
        expected = r6 @ D @ r6.T
        assert np.abs(total - expected).max() <= 1e-14 * np.abs(expected).max()
        # B_{-m} = B_m^H
        assert np.allclose(B[:, ::-1], np.conj(np.swapaxes(B, -1, -2)), rtol=0, atol=1e-15 * np.abs(B).max())


def test_surface_cut_rejects_unknown_name():
    with pytest.raises(ParameterError, match=r"surface must be one of 001, 110, 111; got '100'"):
        surface_cut("100")

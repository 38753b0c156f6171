import numpy as np
import pytest

from slabmodes.assembly import BULK_GAUGE, bulk_dynamical_matrix, bulk_modes
from slabmodes.lattice import FCC_POINTS_PI_OVER_A, fcc_bonds, fcc_path, reciprocal_vectors
from slabmodes.model import GranularModel, Stiffness


def test_gamma_point_exact(model):
    f = bulk_modes(model, [0.0, 0.0, 0.0])
    scale = f.max()
    assert np.all(np.abs(f[:3]) < 1e-6 * scale)  # three rigid translations
    exact = np.sqrt(16 * model.stiffness.shear * model.radius**2 / model.inertia) / (2 * np.pi)
    np.testing.assert_allclose(f[3:], exact, rtol=1e-12)
    assert abs(exact - 195e3) < 1e3  # about 195 kHz (docs/model.md §4)


@pytest.mark.parametrize("stiffness", [Stiffness(1e8, 3e7, 2.0, 9.0), Stiffness(5e8, 1e8, 0.0, 0.0)])
def test_gamma_rotational_mode_any_stiffness(stiffness):
    m = GranularModel(radius=3e-3, density=2e3, stiffness=stiffness)
    f = bulk_modes(m, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(f[3:], m.rotational_gamma_hz, rtol=1e-12)


def test_dynamical_matrix_hermitian_and_real_gauge(model, rng):
    k = rng.uniform(-3, 3, size=(50, 3))
    D = bulk_dynamical_matrix(model, k, gauge="physical")
    scale = np.abs(D).max()
    assert np.abs(D - np.conj(np.swapaxes(D, 1, 2))).max() < 1e-14 * scale
    g = np.conj(BULK_GAUGE)[:, None] * D * BULK_GAUGE[None, :]
    assert np.abs(g.imag).max() < 1e-14 * scale
    R = bulk_dynamical_matrix(model, k)
    assert R.dtype == np.float64
    np.testing.assert_allclose(R, np.swapaxes(R, 1, 2), atol=1e-14 * scale)
    # The gauge change is unitary: same spectrum in both gauges.
    np.testing.assert_allclose(np.linalg.eigvalsh(R), np.linalg.eigvalsh(D), atol=1e-13 * scale)


def test_periodic_under_reciprocal_vectors(model, rng):
    k = rng.uniform(-2, 2, size=(20, 3))
    for G in reciprocal_vectors():
        np.testing.assert_allclose(bulk_modes(model, k + G), bulk_modes(model, k), rtol=1e-11, atol=1e-6)
    # and along z by 4 pi/a, the period of the (001) slab's layer stacking
    np.testing.assert_allclose(bulk_modes(model, k + [0, 0, 4]), bulk_modes(model, k), rtol=1e-11, atol=1e-6)


def test_cubic_symmetry_of_spectrum(model, rng):
    k = rng.uniform(-2, 2, size=(10, 3))
    f = bulk_modes(model, k)
    for perm in ([1, 2, 0], [2, 0, 1], [1, 0, 2]):
        np.testing.assert_allclose(bulk_modes(model, k[:, perm]), f, rtol=1e-11, atol=1e-6)
    np.testing.assert_allclose(bulk_modes(model, -k), f, rtol=1e-11, atol=1e-6)


def test_bonds_are_fcc_contacts():
    b = fcc_bonds()
    np.testing.assert_allclose(np.linalg.norm(b, axis=1), np.sqrt(2) / 2)
    assert len({tuple(v) for v in b}) == 12
    np.testing.assert_allclose(b.T @ b, 0.5 * 4 * np.eye(3))  # |b|^2 = 1/2 and sum n n^T = 4 I


def test_fcc_path_labels():
    p = fcc_path()
    assert p.tick_labels[0] == "Γ" and p.tick_labels[-1] == "X"
    np.testing.assert_allclose(p.k_pi_over_a[-1], FCC_POINTS_PI_OVER_A["X"])
    assert np.all(np.diff(p.distance) >= 0)

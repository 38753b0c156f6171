import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slabmodes.errors import ParameterError
from slabmodes.model import Bridge, GranularModel, Material, Stiffness, contact_element


def test_paper_stiffnesses_at_printed_precision(model):
    k_n, k_s, g_t, g_b = model.stiffness.as_tuple()
    assert f"{k_n:.1e}" == "3.9e+08"
    assert f"{k_s:.1e}" == "1.5e+08"
    assert round(g_t, 1) == 4.7
    assert round(g_b, 1) == 6.1
    assert math.isclose(model.lattice_constant, 2 * math.sqrt(2) * 5e-3)
    assert math.isclose(model.inertia, 0.4 * model.mass * 25e-6)


def test_from_material_matches_formulas():
    mat = Material(young_modulus=70e9, poisson_ratio=0.25, density=2.7e3)
    m = GranularModel.from_material(mat, radius=2e-3, bridge=Bridge(0.1, 0.05))
    r_s, h_s = 2e-4, 1e-4
    k_n = math.pi * 70e9 * r_s**2 / h_s
    assert math.isclose(m.stiffness.normal, k_n)
    assert math.isclose(m.stiffness.shear, k_n / 2.5)
    assert math.isclose(m.stiffness.torsion, k_n / 2.5 * r_s**2 / 2)
    assert math.isclose(m.stiffness.bending, k_n * r_s**2 / 4)
    assert m.density == 2.7e3


@pytest.mark.parametrize("field,kwargs", [
    ("radius", {"radius": 0.0}),
    ("radius", {"radius": -1e-3}),
    ("density", {"density": float("nan")}),
    ("density", {"density": 0}),
    ("radius", {"radius": float("inf")}),
])
def test_model_validation_names_field(field, kwargs):
    with pytest.raises(ParameterError, match=field):
        GranularModel(**kwargs)


@pytest.mark.parametrize("values,name", [
    ((0, 1, 1, 1), "K_N"), ((1, -1, 1, 1), "K_S"), ((1, 1, -1, 1), "G_T"), ((1, 1, 1, -1e-9), "G_B"),
    ((float("nan"), 1, 1, 1), "K_N"), ((1, float("inf"), 1, 1), "K_S"), ((1, 1, "x", 1), "G_T"),
])
def test_stiffness_validation(values, name):
    with pytest.raises(ParameterError, match=name):
        Stiffness(*values)


def test_material_validation():
    with pytest.raises(ParameterError, match="poisson_ratio"):
        Material(poisson_ratio=0.5)
    with pytest.raises(ParameterError, match="young_modulus"):
        Material(young_modulus=-1)


def _rigid_motions(n, r):
    """Six rigid motions of a pair at -r n and +r n about the midpoint, shape (12, 6)."""
    out = []
    for t in np.eye(3):
        out.append(np.concatenate([t, np.zeros(3), t, np.zeros(3)]))
    for omega in np.eye(3):
        ua, ub = np.cross(omega, -r * n), np.cross(omega, r * n)
        out.append(np.concatenate([ua, omega, ub, omega]))
    return np.array(out).T


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(1e-6, 1e3), min_size=4, max_size=4), st.floats(1e-4, 1e-1),
       st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 1e-2))
def test_contact_element_symmetric_psd_rigid_null_space(scales, radius, normal):
    s = Stiffness(1e8 * scales[0], 1e8 * scales[1], scales[2], scales[3])
    n = np.array(normal) / np.linalg.norm(normal)
    K = contact_element(n[None], s, radius)[0]
    scale = np.abs(K).max()
    assert np.abs(K - K.T).max() <= 1e-14 * scale
    # Rigid motions carry no energy; the rest of the spectrum is non-negative.
    R = _rigid_motions(n, radius)
    assert np.abs(K @ R).max() <= 1e-12 * scale * np.abs(R).max()
    assert np.linalg.eigvalsh(K).min() >= -1e-12 * scale
    assert np.linalg.matrix_rank(R) == 6


def test_contact_forces_match_paper_equations(model, rng):
    """Force on alpha is C delta; torque on alpha is G theta + r_b n x F (docs/model.md §2)."""
    n = np.array([0.0, 1.0, 1.0]) / np.sqrt(2)
    r = model.radius
    s = model.stiffness
    q = rng.normal(size=12)
    ua, wa, ub, wb = q[:3], q[3:6], q[6:9], q[9:]
    delta = ub - ua - r * np.cross(wa + wb, n)
    theta = wb - wa
    C = s.normal * np.outer(n, n) + s.shear * (np.eye(3) - np.outer(n, n))
    G = s.torsion * np.outer(n, n) + s.bending * (np.eye(3) - np.outer(n, n))
    F = C @ delta
    torque = G @ theta + r * np.cross(n, F)
    generalized = -(contact_element(n[None], s, r)[0] @ q)
    np.testing.assert_allclose(generalized[:3], F, rtol=1e-12, atol=1e-12 * np.abs(F).max())
    np.testing.assert_allclose(generalized[3:6], torque, rtol=1e-10, atol=1e-10 * np.abs(torque).max())

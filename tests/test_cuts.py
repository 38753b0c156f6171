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


# ---------------------------------------------------------------------------- the slab against a reference

TERMINATION_PAIRS = [(t, b) for t in ("free", "wall", "fixed") for b in ("free", "wall", "fixed")]


def _reference_stiffness(cut, layers, top, bottom, k_frame):
    """Dense K(k∥) from bead positions, by explicit loops (test reference, independent of the cut tables).

    FCC lattice points in cubic coordinates; layers are the planes r.n = l h, h the smallest positive
    r.n; the neighbours of a bead are the lattice points at distance a/sqrt2; a missing neighbour
    (outside the slab) is dropped (free), kept as K_aa (fixed) or, for a bead of the outermost
    layer, replaced by one contact with the plane at distance r_b (wall).
    """
    from slabmodes.model.contact import contact_element

    n = cut.frame[2]
    primitive = 0.5 * np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]], dtype=float)
    grid = np.array([(i, j, k) for i in range(-3, 4) for j in range(-3, 4) for k in range(-3, 4)], dtype=float)
    points = grid @ primitive
    heights = points @ n
    h = heights[heights > 1e-9].min()
    neighbours = points[np.abs(np.linalg.norm(points, axis=1) - 1 / np.sqrt(2)) < 1e-9]
    assert len(neighbours) == 12
    k_cubic = cut.frame[:2].T @ np.asarray(k_frame)
    r6 = _rotation6(cut)

    def blocks(normal):
        element = contact_element(normal[None, :], MODEL.stiffness, MODEL.radius)[0]
        return r6 @ element[:6, :6] @ r6.T, r6 @ element[:6, 6:] @ r6.T

    K = np.zeros((6 * layers, 6 * layers), dtype=complex)
    for layer in range(layers):
        # any bead of this layer: the phases use actual bond vectors, so the choice does not matter
        bead = points[np.argmin(np.abs(heights - layer * h) + 10 * (np.abs(heights - layer * h) > 1e-9))]
        assert abs(bead @ n - layer * h) < 1e-9
        rows = slice(6 * layer, 6 * layer + 6)
        for d in neighbours:
            other = int(round(((bead + d) @ n) / h))
            k_aa, k_ab = blocks(d)
            if 0 <= other < layers:
                K[rows, rows] += k_aa
                K[rows, 6 * other:6 * other + 6] += k_ab * np.exp(1j * np.pi * k_cubic @ d)
            elif (top if other >= layers else bottom) == "fixed":
                K[rows, rows] += k_aa
        for side, term, outermost in (("top", top, layers - 1), ("bottom", bottom, 0)):
            if term == "wall" and layer == outermost:
                K[rows, rows] += blocks(n * (0.5 if side == "top" else -0.5))[0]
    return K


@pytest.mark.parametrize("name", CUTS)
@pytest.mark.parametrize("top,bottom", TERMINATION_PAIRS)
def test_cut_slab_equals_reference_from_bead_positions(name, top, bottom):
    from slabmodes.assembly.cut import FinalizedCutSlab
    from slabmodes.assembly.slab import Slab

    rng = np.random.default_rng(abs(hash((name, top, bottom))) % 2**32)
    for layers in (1, 2, 3, 6):
        slab = FinalizedCutSlab(Slab(layers, top=top, bottom=bottom, surface=name))
        k = rng.uniform(-3, 3, 2)
        expected = _reference_stiffness(slab.surface, layers, top, bottom, k)
        scale = np.abs(expected).max()
        physical = slab.stiffness(k, gauge="physical").toarray()
        assert np.abs(physical - expected).max() <= 1e-13 * scale
        working = slab.stiffness(k).toarray()
        U = np.diag(slab.gauge)
        assert np.abs(working - U.conj().T @ expected @ U).max() <= 1e-13 * scale
        assert working.dtype == (np.complex128 if name == "111" else np.float64)
        H = slab.mass_scaled(k).toarray()
        s = 1 / np.sqrt(slab.mass_diagonal)
        assert np.abs(H - s[:, None] * working * s[None, :]).max() <= 1e-13 * np.abs(H).max()


@pytest.mark.parametrize("name", ("001", "110"))
def test_real_gauge_makes_the_matrix_real(name):
    from slabmodes.assembly.slab import Slab

    slab = Slab(7, top="wall", bottom="fixed", surface=name).finalized()
    rng = np.random.default_rng(3)
    for k in rng.uniform(-3, 3, (5, 2)):
        K = slab.stiffness(k, gauge="physical").toarray()
        U = np.diag(slab.gauge)
        gauged = U.conj().T @ K @ U
        assert np.abs(gauged.imag).max() <= 1e-15 * np.abs(K).max()


def test_111_slab_is_complex_in_its_gauge():
    from slabmodes.assembly.slab import Slab

    slab = Slab(8, surface="111").finalized()
    assert slab.is_complex
    H = slab.mass_scaled([0.7, 0.3])
    assert H.dtype == np.complex128
    assert abs(H - H.conj().T).max() <= 1e-15 * abs(H).max()
    # the imaginary part is a few per cent of the matrix off the mirror lines (0.078 here; 0 at Γ̄)
    assert 0.01 < np.linalg.norm(H.imag.toarray()) / np.linalg.norm(H.toarray()) < 0.3
    assert abs(slab.mass_scaled([0.0, 0.0]).imag).max() <= 1e-15 * abs(H).max()


@pytest.mark.parametrize("top,bottom", TERMINATION_PAIRS)
def test_001_through_the_cut_code_equals_finalized_slab(top, bottom):
    from slabmodes.assembly.cut import FinalizedCutSlab
    from slabmodes.assembly.slab import FinalizedSlab, Slab

    description = Slab(9, top=top, bottom=bottom)
    old = description.finalized()
    assert isinstance(old, FinalizedSlab)
    new = FinalizedCutSlab(description)
    rng = np.random.default_rng(1)
    for k in rng.uniform(-3, 3, (3, 2)):
        for gauge in ("real", "physical"):
            a, b = old.stiffness(k, gauge=gauge), new.stiffness(k, gauge=gauge)
            assert abs(a - b).max() <= 1e-12 * abs(a).max()
        a, b = old.mass_scaled(k), new.mass_scaled(k)
        assert a.dtype == b.dtype == np.float64
        assert abs(a - b).max() <= 1e-12 * abs(a).max()
    assert np.array_equal(old.gauge, new.gauge) and np.array_equal(old.mass_diagonal, new.mass_diagonal)
    assert np.allclose(old.bead_positions(), new.bead_positions(), rtol=0, atol=1e-15)

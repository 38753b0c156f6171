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

    import zlib

    # (a seed that is the same in every process: hash() of a str is salted per interpreter)
    rng = np.random.default_rng(zlib.crc32(f"{name}-{top}-{bottom}".encode()))
    for layers in (1, 2, 3, 6):
        slab = FinalizedCutSlab(Slab(layers, top=top, bottom=bottom, surface=name))
        for k in rng.uniform(-3, 3, (3, 2)):
            expected = _reference_stiffness(slab.surface, layers, top, bottom, k)
            scale = np.abs(expected).max()
            # Both sum the same contact blocks in another order; a diagonal entry cancels terms ~10x its
            # size, so rounding reaches a few 1e-13 of the largest entry (3.4e-13 seen at one k for (110)).
            physical = slab.stiffness(k, gauge="physical").toarray()
            assert np.abs(physical - expected).max() <= 1e-12 * scale
            working = slab.stiffness(k).toarray()
            U = np.diag(slab.gauge)
            assert np.abs(working - U.conj().T @ expected @ U).max() <= 1e-12 * scale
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


# ---------------------------------------------------------------------------- physics of the cut slabs

@pytest.mark.parametrize("name", CUTS)
def test_free_slab_has_exactly_the_three_translations_as_zero_modes_at_gamma(name):
    from slabmodes.assembly.slab import Slab

    for top, bottom in TERMINATION_PAIRS:
        slab = Slab(6, top=top, bottom=bottom, surface=name).finalized()
        lam, vec = np.linalg.eigh(slab.mass_scaled([0.0, 0.0]).toarray())
        zero = np.abs(lam) <= 1e-12 * lam.max()
        if (top, bottom) == ("free", "free"):
            # rigid rotations are no Bloch waves at k∥ = 0 (u = w x r grows across the plane): only translations
            assert zero.sum() == 3 and lam[3] > 1e-3 * lam.max()
            x = slab.to_physical(vec[:, :3]).reshape(6, 6, 3)
            u, w = x[:, :3], x[:, 3:]
            # Each quantity in its own unit: a rotation w (rad) moves the contact point by w r_b (m), compared
            # with the translations u (m).  Rounding leaves eps ||H|| / lam[3] (about 1.4e-14, lam[3] being
            # 1.6-4 % of ||H||) in the mass-scaled vectors; the mass map multiplies a rotation by
            # sqrt(m_b / I_b) r_b = 1.6 of that: observed up to 1.1e-14 over the OpenBLAS core types.
            assert np.abs(w).max() * slab.model.radius <= 1e-12 * np.abs(u).max()  # no rotation
            assert np.abs(u - u[:1]).max() <= 1e-10 * np.abs(u).max()  # the same in every layer
        else:
            assert zero.sum() == 0  # a wall or a fixed side pins the translations


@pytest.mark.parametrize("name", CUTS)
@pytest.mark.parametrize("top,bottom", [("free", "free"), ("wall", "fixed")])
def test_thick_slab_spectrum_lies_in_the_projected_bulk_but_for_surface_states(name, top, bottom):
    from slabmodes.assembly.slab import Slab

    n = 60
    slab = Slab(n, top=top, bottom=bottom, surface=name).finalized()
    k = np.array([0.6, 0.3])
    lam, vec = np.linalg.eigh(slab.mass_scaled(k).toarray())
    B = layer_couplings(MODEL, name, k)[0]
    J = slab.surface.max_jump
    q = np.linspace(-np.pi, np.pi, 2001)
    bulk = np.linalg.eigvalsh(np.einsum("mij,qm->qij", B, np.exp(1j * q[:, None] * np.arange(-J, J + 1))))
    lo, hi = bulk.min(axis=0), bulk.max(axis=0)
    tol = 1e-6 * lam.max()  # the q grid's sampling error of band edges is far below this
    outside = ~np.any((lam[:, None] >= lo - tol) & (lam[:, None] <= hi + tol), axis=1)
    energy = (np.abs(vec) ** 2).reshape(n, 6, -1).sum(axis=1)
    surface_weight = energy[:4].sum(axis=0) + energy[-4:].sum(axis=0)
    assert outside.sum() <= 4  # a few surface states in the gaps
    assert np.all(surface_weight[outside] > 0.5)  # (Rayleigh-like ones below the bulk included)


# ---------------------------------------------------------------------------- inertia data and solvers

@pytest.mark.parametrize("name", CUTS)
@pytest.mark.parametrize("layers", [1, 2, 5, 8])
def test_layer_blocks_count_eigenvalues_like_the_dense_spectrum(name, layers):
    from slabmodes.assembly.slab import Slab
    from slabmodes.solvers._inertia import counts_below, from_layer_blocks

    slab = Slab(layers, top="wall", bottom="free", surface=name).finalized()
    k = np.array([0.4, 0.9])
    lam = np.linalg.eigvalsh(slab.mass_scaled(k).toarray())
    blocks = from_layer_blocks(slab.layer_blocks(k[None]))
    shifts = np.sort(np.random.default_rng(layers).uniform(-0.1 * lam.max(), 1.1 * lam.max(), 25))
    count, ambiguous = counts_below(blocks, shifts)
    assert not ambiguous.any()
    assert np.array_equal(count[0], (lam[None, :] < shifts[:, None]).sum(axis=1))


@pytest.mark.parametrize("backend", ["scipy", "auto", "slepc"], indirect=True)
@pytest.mark.parametrize("name,layers", [("110", 41), ("110", 40), ("111", 41)])
def test_sparse_solvers_agree_with_dense_on_cut_slabs(name, layers, backend):
    from slabmodes.assembly.slab import Slab
    from slabmodes.solvers import solve

    slab = Slab(layers, top="free", bottom="wall", surface=name).finalized()
    k = np.array([0.5, 0.3])
    reference = solve(slab, k, (138.0, 146.0), backend="dense")
    modes = solve(slab, k, (138.0, 146.0), backend=backend)
    assert modes.certified_count == len(reference) == len(modes)
    assert np.allclose(modes.frequencies_hz, reference.frequencies_hz, rtol=1e-10, atol=0)
    assert modes.residuals.max() < 1e-12


# ---------------------------------------------------------------------------- zones, points, paths

@pytest.mark.parametrize("name,names,corners", [("001", ("Γ̄", "X̄", "Ȳ", "M̄"), 4), ("110", ("Γ̄", "X̄", "Ȳ", "S̄"), 4),
                                               ("111", ("Γ̄", "K̄", "M̄"), 6)])
def test_named_points_lie_on_the_zone_boundary_and_paths_run_through_them(name, names, corners):
    from slabmodes.lattice.surface import (fold_to_surface_zone, surface_path, surface_point, surface_points,
                                           surface_zone_corners)

    points = surface_points(name)
    assert tuple(points) == names
    zone = surface_zone_corners(name)
    assert len(zone) == corners
    b = surface_cut(name).reciprocal_pi_over_a
    G = np.array([i * b[0] + j * b[1] for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0)])
    for label, p in points.items():
        # on the boundary: as close to some G as to Γ̄ (not for Γ̄ itself), never closer
        d_gamma, d_g = np.linalg.norm(p), np.linalg.norm(p - G, axis=1).min()
        assert d_g >= d_gamma - 1e-12
        assert label == "Γ̄" or abs(d_g - d_gamma) < 1e-12
    ascii_spec = "-".join({"Γ̄": "G"}.get(n, n[0]) for n in names) + "-G"
    path = surface_path(ascii_spec, n_points=31, surface=name)
    assert path.tick_labels == names + ("Γ̄",)
    for label in names:
        assert np.allclose(surface_point(label[0] if label != "Γ̄" else "G", name), points[label])
    k = np.random.default_rng(2).uniform(-9, 9, (50, 2))
    folded = fold_to_surface_zone(k, name)
    frac = (folded - k) @ np.linalg.inv(b)
    assert np.allclose(frac, np.round(frac), atol=1e-9)  # moved by reciprocal vectors only
    assert np.all(np.linalg.norm(folded[:, None] - G[None], axis=2).min(axis=1) >= np.linalg.norm(folded, axis=1) - 1e-9)


def test_slab_matrix_is_periodic_under_the_cut_reciprocal_vectors():
    from slabmodes.assembly.slab import Slab

    for name in CUTS:
        slab = Slab(4, top="fixed", surface=name).finalized()
        k = np.array([0.3, -0.7])
        for b in surface_cut(name).reciprocal_pi_over_a:
            # Bloch phases of true positions: K(k + b) = P^H K(k) P with P the per-layer phase exp(i pi b.r_l)
            r = slab.bead_positions()[:, :2] / MODEL.lattice_constant
            P = np.diag(np.repeat(np.exp(1j * np.pi * r @ b), 6))
            K0 = slab.stiffness(k, gauge="physical").toarray()
            K1 = slab.stiffness(k + b, gauge="physical").toarray()
            assert np.abs(K1 - P.conj().T @ K0 @ P).max() <= 1e-13 * np.abs(K0).max()


def test_scene_schema_knows_the_same_cuts():
    from slabmodes.scene._schema import CUTS as SCENE_CUTS

    assert SCENE_CUTS == CUTS


# ---------------------------------------------------------------------------- command line, files, scenes

def _cli(capsys, *argv):
    from slabmodes.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_refuses_an_unknown_surface_in_one_line(capsys):
    for command in (["slab", "--layers", "4", "--k", "0", "0"], ["path", "--layers", "4", "--window", "1", "2"]):
        code, out, err = _cli(capsys, *command, "--surface", "100")
        assert code == 2 and out == ""
        assert len(err.strip().splitlines()) == 1 and "'100'" in err and "001" in err and "110" in err and "111" in err
    code, _, err = _cli(capsys, "slab", "--surface", "110", "--layers", "4", "--k", "K")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "'K'" in err and "S̄" in err
    code, _, err = _cli(capsys, "slab", "--layers", "4", "--k", "1.9")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--k" in err


def test_cli_slab_111_at_a_named_point(capsys):
    import json

    code, out, _ = _cli(capsys, "slab", "--surface", "111", "--layers", "40", "--k", "K", "--window", "138", "146",
                        "--json")
    assert code == 0
    result = json.loads(out)
    assert result["surface"] == "111" and np.allclose(result["k_pi_over_a"], [4 * np.sqrt(2) / 3, 0])
    f = np.array([m["frequency_khz"] for m in result["modes"]])
    assert result["certified_count"] == len(f) > 0 and np.all((f > 138) & (f <= 146))
    assert max(m["residual"] for m in result["modes"]) < 1e-12
    # the same modes as a dense solve of the library's slab
    from slabmodes.assembly.slab import Slab
    from slabmodes.solvers import solve

    reference = solve(Slab(40, surface="111").finalized(), result["k_pi_over_a"], (138, 146), backend="dense")
    assert np.allclose(f, reference.frequencies_khz, rtol=1e-10)


def test_cli_path_110_through_named_points(capsys):
    import json

    code, out, _ = _cli(capsys, "path", "--surface", "110", "--layers", "12", "--path", "G-X-S-Y-G", "--points", "9",
                        "--window", "130", "150", "--quiet")
    assert code == 0
    result = json.loads(out)
    assert result["surface"] == "110" and result["tick_labels"] == ["Γ̄", "X̄", "S̄", "Ȳ", "Γ̄"]
    k = np.array([row["k_pi_over_a"] for row in result["k"]])
    assert np.allclose(k[0], 0) and np.allclose(k[-1], 0) and np.isclose(np.abs(k[:, 0]).max(), np.sqrt(2))


def test_vtu_of_a_cut_slab_mode_keeps_the_frame(tmp_path):
    from slabmodes.assembly.slab import Slab
    from slabmodes.io import mode_shape, vtu
    from slabmodes.solvers import solve

    slab = Slab(6, surface="110").finalized()
    modes = solve(slab, [0.4, 0.2], (100, 160), backend="dense")
    shape = mode_shape(slab, modes, 0, cells=(2, 3))
    assert shape.surface == "110" and shape.n_beads == 6 * 2 * 3
    # bead heights are the layer planes l h of the frame, and nearest neighbours sit a/sqrt2 apart
    a = MODEL.lattice_constant
    assert np.allclose(shape.positions_m[:, 2] / a, shape.layer * np.sqrt(2) / 4)
    d = np.linalg.norm(shape.positions_m[:, None] - shape.positions_m[None], axis=2)
    assert np.isclose(d[d > 0].min(), a / np.sqrt(2))
    back = vtu.read(vtu.write(tmp_path / "m.vtu", shape))
    assert back.surface == "110" and np.allclose(back.positions_m, shape.positions_m)
    assert np.allclose(back.displacement_m, shape.displacement_m, rtol=1e-12, atol=1e-14 * np.abs(shape.displacement_m).max())


def test_bands_result_file_remembers_the_cut(tmp_path):
    from slabmodes.assembly.slab import Slab
    from slabmodes.io import load_result, save_result
    from slabmodes.lattice.surface import surface_path
    from slabmodes.solvers import solve_path

    slab = Slab(5, surface="111").finalized()
    bands = solve_path(slab, surface_path("G-K", n_points=3, surface="111"), (100, 160), backend="dense")
    assert bands.surface == "111"
    assert load_result(save_result(tmp_path / "b.npz", bands)).surface == "111"


def test_scene_surface_key(tmp_path):
    from slabmodes.errors import SceneError
    from slabmodes.scene import parse_scene

    text = '[slab]\nlayers = 8\nsurface = "111"\n[k]\npath = "G-K-M"\nn_points = 5\n[outputs.result]\nfile = "b.npz"\n'
    scene = parse_scene(text, "s.toml")
    assert scene.slabs[0].surface == "111" and np.allclose(scene.k_pi_over_a[2], [4 * np.sqrt(2) / 3, 0])
    with pytest.raises(SceneError, match="surface"):
        parse_scene(text.replace('"111"', '"100"'), "s.toml")
    with pytest.raises(SceneError, match="K"):
        parse_scene(text.replace('"111"', '"110"'), "s.toml")


def test_a_cut_slab_too_large_for_memory_is_refused_before_allocating(monkeypatch):
    import slabmodes._memory as memory
    from slabmodes.assembly.slab import Slab

    monkeypatch.setattr(memory, "available_bytes", lambda: 1e9)
    with pytest.raises(ParameterError, match=r"\(110\) slab needs about .* GB"):
        Slab(10**6, surface="110").finalized()


def test_111_slab_is_real_on_the_gamma_k_line_in_the_mirror_gauge():
    from slabmodes.assembly.slab import Slab

    slab = Slab(7, top="wall", bottom="fixed", surface="111").finalized()
    for k in ([1.3, 0.0], [4 * np.sqrt(2) / 3, 0.0], [-2.7, 0.0]):
        U = np.diag(slab.real_gauge(k))
        K = slab.stiffness(k, gauge="physical").toarray()
        assert np.abs((U.conj().T @ K @ U).imag).max() <= 1e-15 * np.abs(K).max()
    assert slab.real_gauge([0.5, 0.3]) is None
    assert np.array_equal(Slab(3, surface="110").finalized().real_gauge([0.5, 0.3]), np.tile([1j, 1j, 1, 1j, 1j, 1], 3))

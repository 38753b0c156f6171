"""Driven response of a ribbon (finite x, Bloch y): assembly against the slab, solves, physics of Fig. 4."""
import json

import numpy as np
import pytest

from slabmodes.assembly import TERMINATIONS, Slab
from slabmodes.errors import ParameterError
from slabmodes.response import (AbsorbingMargins, PhasedSource, Ribbon, drive, margin_reflection, source_confinement,
                                surface_fraction, sweep)
from slabmodes.response._solver import petsc_available
from slabmodes.response.cases import choose_case_frequency
from slabmodes.solvers import solve

# Small but physical: 10 layers, 120 interior columns (60 a), default margins (120 columns each side).
LAYERS, COLUMNS = 10, 360
SOURCE = PhasedSource(aperture_columns=20)


@pytest.mark.parametrize("top", TERMINATIONS)
@pytest.mark.parametrize("k_y", [0.0, 0.37])
def test_periodic_ribbon_spectrum_is_the_slabs_folded(top, k_y):
    # With Bloch-periodic x (twist k_x), a ribbon of n_x columns holds exactly the slab's modes at
    # k_x + 4 m / n_x (pi/a): the translation (a/2, a/2, 0) maps a column onto the next.
    n, nx, k_x = 5, 3, 1.9
    ribbon = Ribbon(n, nx, top=top, bottom="wall").finalized()
    k = ribbon.stiffness(k_y, periodic_k_x_pi_over_a=k_x).toarray()
    assert np.allclose(k, k.conj().T, rtol=0, atol=1e-12 * abs(k).max())
    s = 1 / np.sqrt(ribbon.mass_diagonal)
    lam = np.linalg.eigvalsh(s[:, None] * k * s[None, :])
    f_ribbon = np.sign(lam) * np.sqrt(abs(lam)) / (2 * np.pi)
    slab = Slab(n, top=top, bottom="wall").finalized()
    f_slab = np.concatenate([solve(slab, (k_x + 4 * m / nx, k_y), vectors=False).frequencies_hz for m in range(nx)])
    # Both are LAPACK eigenvalues of well-scaled matrices: agreement to ~1e3 eps of the largest.
    assert np.allclose(np.sort(f_slab), np.sort(f_ribbon), rtol=0, atol=1e-12 * f_ribbon.max())
    # In particular the ribbon contains the slab's spectrum at k_x itself.
    f0 = solve(slab, (k_x, k_y), vectors=False).frequencies_hz
    assert np.all(np.min(abs(f0[:, None] - f_ribbon[None, :]), axis=1) < 1e-9 * f_ribbon.max())


def test_open_ribbon_is_real_at_ky0_and_translations_cost_nothing():
    ribbon = Ribbon(4, 7).finalized()
    k = ribbon.stiffness(0.0)
    assert k.dtype == np.float64
    assert abs(k - k.T).max() <= 1e-12 * abs(k).max()
    for c in range(3):  # free top, bottom and x ends: rigid translations are zero modes
        t = (ribbon.dof_component == c).astype(float)
        assert np.linalg.norm(k @ t) <= 1e-12 * abs(k).max() * np.linalg.norm(t)


def test_source_phase_profile_layer_and_components():
    ribbon = Ribbon(8, 100).finalized()
    src = PhasedSource(k_x_pi_over_a=1.9, aperture_columns=10, components=("fz", "my"), taper="none")
    f = src.force_vector(ribbon).reshape(-1, 8, 6)
    cols = src.driven_columns(ribbon)
    assert src.driven_layer(ribbon) == 5  # ante-penultimate from the top of 8 layers
    fz = f[cols, 5, 2]
    # Consecutive columns are a/2 apart: phase step pi k_x / 2.
    assert np.allclose(fz[1:] / fz[:-1], np.exp(1j * np.pi * 1.9 / 2), atol=1e-14)
    assert np.allclose(f[cols, 5, 4], fz)
    assert np.count_nonzero(f) == 2 * len(cols)
    with pytest.raises(ParameterError):
        PhasedSource(components=("fw",))
    with pytest.raises(ParameterError):
        PhasedSource(layer=8).force_vector(ribbon)
    with pytest.raises(ParameterError):
        drive(ribbon, 141e3, src, AbsorbingMargins(columns=50))


@pytest.fixture
def free_topological():
    """Free top (fixed bottom, as the slab the frequency is picked from) at the topological frequency."""
    pick = choose_case_frequency("free-topological", LAYERS)
    ribbon = Ribbon(LAYERS, COLUMNS, top="free", bottom="fixed").finalized()
    return pick, drive(ribbon, pick.frequency_hz, SOURCE)


def test_topological_free_surface_field_sits_at_the_surface(free_topological):
    pick, response = free_topological
    assert 140.5e3 < pick.frequency_hz < 141.5e3  # the paper's 141 kHz
    assert response.residual <= 1e-10
    # Far from the source the field is the launched surface state: its share in the top 4 layers is the
    # eigenmode's (measured equal to 5e-6; the rest is what the margins reflect and the source radiates).
    assert surface_fraction(response, 4) >= pick.slab_top_weight - 1e-3
    # The state is one-sided along x (its group velocity is negative at k_x = 1.9 pi/a) and leaves the region.
    assert source_confinement(response) < 0.8


def test_margins_reflect_little(free_topological):
    pick, response = free_topological
    # Reference: margins four times wider (and half as lossy) around the same interior and source.
    wide = Ribbon(LAYERS, COLUMNS - 2 * 120 + 2 * 480, top="free", bottom="fixed")
    reference = drive(wide, pick.frequency_hz, SOURCE, AbsorbingMargins(columns=480, loss=0.015))
    # Measured 0.29 % for the slow topological surface wave, the hardest to absorb.
    assert margin_reflection(response, reference) < 0.01


def test_fixed_top_at_72khz_keeps_the_field_at_the_source():
    pick = choose_case_frequency("fixed-trivial", LAYERS)
    assert pick.candidates_khz == []  # no trivial surface state under a fixed top
    fixed = drive(Ribbon(LAYERS, COLUMNS, top="fixed"), pick.frequency_hz, SOURCE)
    free_pick = choose_case_frequency("free-trivial", LAYERS)
    free = drive(Ribbon(LAYERS, COLUMNS, top="free", bottom="fixed"), free_pick.frequency_hz, SOURCE)
    assert fixed.residual <= 1e-10 and free.residual <= 1e-10
    # Within one aperture of the source: > 99 % of the field energy (measured 99.65 %) with a fixed top,
    # against about half with a free top, where the trivial state carries it away.
    assert source_confinement(fixed) > 0.99
    assert source_confinement(free) < 0.6
    assert surface_fraction(free, 4) >= free_pick.slab_top_weight - 1e-3


def test_sweep_matches_single_drives():
    ribbon = Ribbon(6, 200, top="free").finalized()
    margins = AbsorbingMargins(columns=60)
    freqs = [139e3, 141e3]
    swept = sweep(ribbon, freqs, SOURCE, margins)
    for r, f in zip(swept, freqs):
        single = drive(ribbon, f, SOURCE, margins)
        assert r.residual <= 1e-10
        assert np.allclose(r.field, single.field, rtol=0, atol=1e-10 * abs(single.field).max())


@pytest.mark.skipif(not petsc_available(), reason="petsc4py not installed")
@pytest.mark.parametrize("k_y", [0.0, 0.3])
def test_petsc_block_form_agrees_with_scipy(k_y):
    ribbon = Ribbon(6, 160, top="fixed", bottom="wall").finalized()
    margins = AbsorbingMargins(columns=50)
    ref = drive(ribbon, 141e3, SOURCE, margins, k_y_pi_over_a=k_y, backend="scipy")
    runs = sweep(ribbon, [141e3, 141e3], SOURCE, margins, k_y_pi_over_a=k_y, backend="petsc")
    assert runs[1].info["reused_analysis"]
    for r in runs:
        assert r.residual <= 1e-10
        assert np.allclose(r.field, ref.field, rtol=0, atol=1e-9 * abs(ref.field).max())


def test_vtu_round_trip_and_png(tmp_path):
    import meshio

    from slabmodes.response.output import write_field_png, write_field_vtu

    response = drive(Ribbon(4, 80), 141e3, PhasedSource(aperture_columns=8), AbsorbingMargins(columns=20))
    write_field_vtu(response, tmp_path / "f.vtu")
    mesh = meshio.read(tmp_path / "f.vtu")
    assert np.allclose(mesh.points, response.ribbon.site_positions())
    back = mesh.point_data["u_real"] + 1j * mesh.point_data["u_imag"]
    assert np.array_equal(back, response.field[:, :3])
    assert np.array_equal(mesh.point_data["w_imag"], response.field[:, 3:].imag)
    write_field_png(response, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png", "f.vtu"]  # no temporary left


def test_cli_drive(tmp_path, capsys):
    from slabmodes.cli import main

    argv = ["drive", "--layers", "4", "--length", "120", "--margin", "40", "--aperture", "10", "--json"]
    assert main([*argv, "--frequency", "141", "--output", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    row = out["cases"][0]
    assert row["relative_residual"] <= 1e-10 and row["n_dof"] == 4 * 120 * 6
    assert {p.name for p in tmp_path.iterdir()} == {"free-141kHz_field.png", "free-141kHz.vtu", "summary.json"}
    assert main([*argv, "--case", "fixed-trivial"]) == 0
    assert json.loads(capsys.readouterr().out)["cases"][0]["frequency_khz"] == 72.0
    assert main([*argv, "--frequency", "141", "--margin", "60"]) == 2  # no interior left
    assert main([*argv, "--frequency", "-3"]) == 2
    assert main([*argv, "--case", "free-trivial", "--top", "fixed"]) == 2


def test_docstring_examples_run():
    import doctest

    import slabmodes.response.driven as driven

    assert doctest.testmod(driven).failed == 0

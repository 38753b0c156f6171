"""Mode-shape export: VTU round trip through meshio, Bloch phase of the unfolded field, PVD series, narrow solves."""
import json

import meshio
import numpy as np
import pytest

from slabmodes import OutputError, ParameterError, Slab, solve
from slabmodes.cli import main
from slabmodes.io import mode_shape, pvd, select_mode, vtu

from _roundtrip import write_read

K = np.array([0.7, 0.3])  # a generic k∥ (no symmetry), pi/a


@pytest.fixture
def slab():
    return Slab(6, top="free", bottom="wall").finalized()


@pytest.fixture
def shape(slab):
    modes = solve(slab, K)
    return mode_shape(slab, modes, 17, cells=(3, 2))


def test_vtu_round_trip_through_meshio(tmp_path, shape):
    phase = 0.4
    path = tmp_path / "mode.vtu"
    back = write_read(vtu.write, vtu.read, shape, path, phase_rad=phase)
    mesh = meshio.read(path)
    # One point per bead: 2 beads per layer per conventional cell.
    assert len(mesh.points) == shape.n_beads == 2 * 3 * 2 * 6
    for name in vtu.POINT_DATA_UNITS:
        assert name in mesh.point_data
    u, w = shape.at_phase(phase)
    np.testing.assert_array_equal(mesh.points, shape.positions_m)
    np.testing.assert_array_equal(mesh.point_data["displacement"], u)  # float64 binary: bit for bit
    np.testing.assert_array_equal(mesh.point_data["rotation"], w)
    np.testing.assert_array_equal(mesh.point_data["layer"].ravel(), shape.layer)
    np.testing.assert_array_equal(mesh.point_data["kinetic_energy_share"], shape.kinetic_energy_share)
    assert mesh.point_data["kinetic_energy_share"].sum() == pytest.approx(1.0, abs=1e-14)
    fd = mesh.field_data
    assert fd["frequency_hz"][0] == shape.frequency_hz
    np.testing.assert_array_equal(fd["k_pi_over_a"], K)
    assert fd["layers"][0] == 6 and tuple(fd["cells"]) == (3, 2)
    assert (fd["top_termination"][0], fd["bottom_termination"][0]) == (0, 1)  # free, wall
    meta = json.loads(fd["metadata_json"].tobytes().decode())
    assert meta["top"] == "free" and meta["bottom"] == "wall" and meta["units"]["displacement"] == "m"
    assert "numpy" in meta["versions"] and "meshio" in meta["versions"]
    # Complex amplitudes come back from |z| and arg z: equal to rounding.
    scale = np.abs(shape.displacement_m).max()
    np.testing.assert_allclose(back.displacement_m, shape.displacement_m, rtol=0, atol=1e-14 * scale)
    np.testing.assert_allclose(back.rotation_rad, shape.rotation_rad, rtol=0,
                               atol=1e-14 * np.abs(shape.rotation_rad).max())
    assert back.frequency_hz == shape.frequency_hz and back.model == shape.model
    assert (back.top, back.bottom, back.cells, back.layers) == ("free", "wall", (3, 2), 6)


def test_exported_field_obeys_the_bloch_phase(tmp_path, shape):
    """Copies of a bead one cell apart differ by exp(i pi k.R) exactly (R in units of a)."""
    mesh = meshio.read(vtu.write(tmp_path / "m.vtu", shape))
    pd = mesh.point_data
    u = pd["displacement_amplitude"] * np.exp(1j * pd["displacement_phase"])
    w = pd["rotation_amplitude"] * np.exp(1j * pd["rotation_phase"])
    a = shape.model["radius_m"] * 2 * np.sqrt(2)
    positions = mesh.points
    key = {tuple(np.round(p / a * 2).astype(int)): n for n, p in enumerate(positions)}  # half-a grid
    checked = 0
    for step_a in ([1.0, 0.0], [0.0, 1.0], [0.5, 0.5]):
        shift = np.round(np.array(step_a + [0.0]) * 2).astype(int)
        ratio = np.exp(1j * np.pi * K @ np.array(step_a))
        for n, p in enumerate(positions):
            m = key.get(tuple(np.round(p / a * 2).astype(int) + shift))
            if m is None:
                continue
            np.testing.assert_allclose(u[m], u[n] * ratio, rtol=0, atol=1e-13 * np.abs(u).max())
            np.testing.assert_allclose(w[m], w[n] * ratio, rtol=0, atol=1e-13 * np.abs(w).max())
            checked += 1
    assert checked > 100
    # The real field at phase 0 is the real part of the complex one.
    np.testing.assert_allclose(pd["displacement"], u.real, rtol=0, atol=1e-13 * np.abs(u).max())


def test_unfolded_mode_satisfies_the_equations_of_motion(slab):
    """Interior bead of the patch: sum of contact forces from its 12 neighbours equals omega^2 m u."""
    from slabmodes.assembly._bonds import bond_blocks

    modes = solve(slab, K)
    shape = mode_shape(slab, modes, 20, cells=(3, 3))
    a = slab.model.lattice_constant
    bonds, k_self, k_pair = bond_blocks(slab.model)
    q = np.concatenate([shape.displacement_m, shape.rotation_rad], axis=1)
    grid = {tuple(np.round(p / a * 2).astype(int)): n for n, p in enumerate(shape.positions_m)}
    centre = [n for n, (l, c) in enumerate(zip(shape.layer, shape.cell)) if 0 < l < 5 and tuple(c) == (1, 1)][0]
    p0 = np.round(shape.positions_m[centre] / a * 2).astype(int)
    force = sum(k_self[b] @ q[centre] + k_pair[b] @ q[grid[tuple(p0 + np.round(bonds[b] * 2).astype(int))]]
                for b in range(12))
    omega2 = (2 * np.pi * shape.frequency_hz) ** 2
    inertia = omega2 * slab.mass_diagonal[:6] * q[centre]
    np.testing.assert_allclose(force, inertia, rtol=0, atol=1e-10 * np.abs(inertia).max())  # eigen-residual ~1e-15 relative


def test_pvd_series_covers_one_period(tmp_path, shape):
    path = tmp_path / "anim.pvd"
    frames = write_read(pvd.write, pvd.read, shape, path, n_frames=6)
    assert [t for t, _ in frames] == pytest.approx([j / 6 for j in range(6)])
    for j, (_, frame) in enumerate(frames):
        mesh = meshio.read(frame)
        u, _ = shape.at_phase(2 * np.pi * j / 6)
        np.testing.assert_array_equal(mesh.point_data["displacement"], u)
    # Rewriting replaces the series and leaves no temporary files.
    pvd.write(path, shape, n_frames=3)
    assert len(pvd.read(path)) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["anim.pvd", "anim_frames"]
    assert len(list((tmp_path / "anim_frames").iterdir())) == 3


def test_writes_are_atomic_and_checked(tmp_path, shape):
    path = vtu.write(tmp_path / "m.vtu", shape)
    with pytest.raises(OutputError):
        vtu.write(path, shape, overwrite=False)
    with pytest.raises(ParameterError):
        vtu.write(tmp_path / "m.vtk", shape)
    with pytest.raises(ParameterError):
        vtu.write(tmp_path / "bad.vtu", shape, phase_rad=float("nan"))
    assert [p.name for p in tmp_path.iterdir()] == ["m.vtu"]


def test_select_mode_solves_a_narrow_window_and_agrees_with_the_full_spectrum():
    slab = Slab(40).finalized()
    full = solve(slab, [1.9, 0.0], vectors=False).frequencies_khz
    modes, chosen = select_mode(slab, [1.9, 0.0], frequency_khz=141.0, surface="top")
    assert modes.window_hz[1] - modes.window_hz[0] <= 1e3 + 1e-9  # 1 kHz wide: the 4 gap states only
    assert len(modes) == 4
    f = modes.frequencies_khz[chosen]
    assert np.min(np.abs(full - f)) < 1e-9 * f
    assert abs(f - 140.956) < 1e-3  # docs/model.md §12: the lower surface pair
    # The degenerate top/bottom pair is separated: the chosen one lives at the top.
    assert modes.info["weight_top"] > 0.99 and modes.info["weight_bottom"] < 1e-6
    by_index, i = select_mode(slab, [1.9, 0.0], index=100)
    assert by_index.frequencies_khz[i] == pytest.approx(full[100], rel=1e-10)
    assert len(by_index) <= 2
    # Indices are found by inertia counts, not a solve: every one agrees with the full spectrum, and
    # the two members of a degenerate top/bottom pair are two different (orthogonal) modes.
    pair = np.flatnonzero(np.abs(full - 140.9558) < 1e-3)
    assert len(pair) == 2
    picked = [select_mode(slab, [1.9, 0.0], index=int(j)) for j in (0, 57, *pair, len(full) - 1)]
    for (m, j), expected in zip(picked, full[[0, 57, *pair, len(full) - 1]]):
        assert m.frequencies_khz[j] == pytest.approx(expected, rel=1e-10)
    (ma, a), (mb, b) = picked[2], picked[3]
    overlap = ma.vectors[:, a].conj() @ (slab.mass_diagonal * mb.vectors[:, b])
    assert abs(overlap) < 1e-8
    with pytest.raises(ParameterError):
        select_mode(slab, [1.9, 0.0])


def test_export_cli_writes_vtu_and_pvd(tmp_path, capsys):
    code = main(["export", "--layers", "12", "--k", "1.9", "0", "--frequency", "141", "--format", "vtu", "pvd",
                 "--cells", "2", "2", "--frames", "4", "--output", str(tmp_path), "--name", "m",
                 "--save-modes", str(tmp_path / "modes.npz"), "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["beads"] == 2 * 2 * 2 * 12
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pvd", "m.vtu", "m_frames", "modes.npz"]
    # Re-export from the saved modes without solving: the same field.
    code = main(["export", "--from", str(tmp_path / "modes.npz"), "--frequency", "141", "--format", "vtu",
                 "--cells", "2", "2", "--output", str(tmp_path), "--name", "again"])
    assert code == 0
    a, b = vtu.read(tmp_path / "m.vtu"), vtu.read(tmp_path / "again.vtu")
    assert a.frequency_hz == b.frequency_hz
    np.testing.assert_allclose(b.displacement_m, a.displacement_m, atol=1e-14 * np.abs(a.displacement_m).max())


@pytest.mark.parametrize("argv", [
    ["export", "--k", "1", "0", "--frequency", "10"],                       # neither --layers nor --from
    ["export", "--layers", "4", "--k", "1", "0", "--index", "24"],          # only 6N = 24 modes
    ["export", "--layers", "4", "--k", "1", "0"],                           # no frequency or index
])
def test_export_cli_rejects_bad_input(tmp_path, capsys, argv):
    code = main(argv + ["--output", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []

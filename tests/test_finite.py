"""Finite boxes: assembly against an independent dense reference, rigid modes, certified counts,
serial against distributed (2 ranks), the y-periodic box against the ribbon, VTU export."""
import itertools
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from slabmodes.assembly.box import FACES, Box
from slabmodes.model import GranularModel, Stiffness, contact_element
from slabmodes.response._ribbon import Ribbon
from _backends import HAVE_SLEPC, needs_slepc

TERMS = ("free", "wall", "fixed")
# Eigenvalues of H agree to rounding relative to ||H|| (a few hundred ulps for a few-thousand-row matrix).
EIG_RTOL = 1e-12


def _random_model(rng):
    """A stiffness set far from the paper's: every ratio between the four stiffnesses changes."""
    k_n = 10 ** rng.uniform(7, 9)
    return GranularModel(radius=rng.uniform(2e-3, 8e-3), density=rng.uniform(2e3, 9e3),
                         stiffness=Stiffness(k_n, k_n * rng.uniform(0.05, 1.0), rng.uniform(0.1, 20.0),
                                             rng.uniform(0.1, 20.0)))


def reference_stiffness(size, faces, model):
    """K of a box built bead by bead from positions only (loops: this is the slow, obvious reference).

    Returns K (dense, SI) and the (i, j, l) of its beads, in the reference's own order.
    """
    nx, ny, nz = size
    half = model.lattice_constant / 2
    coords = [(i, j, l) for i in range(nx) for j in range(ny) for l in range(nz) if (i + j + l) % 2 == 0]
    pos = np.array(coords, float) * half
    index = {c: b for b, c in enumerate(coords)}
    n = len(coords)
    K = np.zeros((6 * n, 6 * n))
    contact = 2 * model.radius
    directions = [np.array(d) for d in itertools.product((-1, 0, 1), repeat=3) if sum(map(abs, d)) == 2]
    for a, ca in enumerate(coords):
        for d in directions:
            cb = tuple(np.array(ca) + d)
            normal = d * half / contact
            if cb in index:
                b = index[cb]
                assert abs(np.linalg.norm(pos[b] - pos[a]) - contact) < 1e-12 * contact
                k = contact_element(normal[None], model.stiffness, model.radius)[0]
                K[6 * a:6 * a + 6, 6 * a:6 * a + 6] += k[:6, :6]
                K[6 * a:6 * a + 6, 6 * b:6 * b + 6] += k[:6, 6:]
                continue
            crossed = [f for f, name in enumerate(FACES)
                       if (cb[f // 2] >= size[f // 2] if f % 2 else cb[f // 2] < 0)]
            if any(faces[f] == "fixed" for f in crossed):
                K[6 * a:6 * a + 6, 6 * a:6 * a + 6] += contact_element(normal[None], model.stiffness,
                                                                       model.radius)[0][:6, :6]
        for f in range(6):
            axis, upper = divmod(f, 2)
            if faces[f] == "wall" and ca[axis] == (size[axis] - 1 if upper else 0):
                normal = np.zeros(3)
                normal[axis] = 1.0 if upper else -1.0
                K[6 * a:6 * a + 6, 6 * a:6 * a + 6] += contact_element(normal[None], model.stiffness,
                                                                       model.radius)[0][:6, :6]
    return K, np.array(coords)


def _permuted(box_f, coords):
    """DOF permutation taking the reference order to the box's."""
    beads = box_f.bead_index(coords)
    assert np.all(beads >= 0) and len(np.unique(beads)) == box_f.n_beads
    return (6 * beads[:, None] + np.arange(6)).ravel()


@pytest.mark.parametrize("term", TERMS)
def test_every_face_with_one_termination_equals_the_reference(term, model):
    size = (4, 3, 5)
    faces = (term,) * 6
    box = Box(size, faces=faces, model=model).finalized()
    K_ref, coords = reference_stiffness(size, faces, model)
    p = _permuted(box, coords)
    K = np.zeros_like(K_ref)
    K[np.ix_(p, p)] = K_ref
    np.testing.assert_allclose(box.stiffness().toarray(), K, rtol=0, atol=1e-13 * np.abs(K).max())


def test_random_stiffness_and_mixed_faces_equal_the_reference(rng):
    for trial in range(4):
        model = _random_model(rng)
        size = tuple(int(n) for n in rng.integers(2, 6, size=3))
        faces = tuple(rng.choice(TERMS, size=6))
        box = Box(size, faces=faces, model=model).finalized()
        K_ref, coords = reference_stiffness(size, faces, model)
        p = _permuted(box, coords)
        K = np.zeros_like(K_ref)
        K[np.ix_(p, p)] = K_ref
        np.testing.assert_allclose(box.stiffness().toarray(), K, rtol=0, atol=1e-13 * np.abs(K).max(),
                                   err_msg=f"size {size}, faces {faces}")


def test_rows_of_bead_ranges_stack_to_the_whole_matrix(model):
    box = Box((5, 4, 6), faces={"top": "wall", "xmin": "fixed"}, model=model).finalized()
    whole = box.stiffness(mass_scaled=True)
    for size in (1, 2, 3, 7):
        ranges = [box.bead_range(r, size) for r in range(size)]
        assert ranges[0][0] == 0 and ranges[-1][1] == box.n_beads
        assert all(a[1] == b[0] for a, b in zip(ranges, ranges[1:]))
        stacked = np.vstack([box.rows(*r).toarray() for r in ranges])
        np.testing.assert_array_equal(stacked, whole.toarray())


def test_fully_free_box_has_exactly_six_rigid_modes(rng):
    for model in (GranularModel(), _random_model(rng)):
        H = Box((5, 4, 4), model=model).finalized().stiffness(mass_scaled=True).toarray()
        lam = np.linalg.eigvalsh(H)
        scale = lam[-1]
        assert np.all(np.abs(lam[:6]) < 1e-12 * scale)
        assert lam[6] > 1e-4 * scale
    # Any wall or fixed face pins them.
    H = Box((5, 4, 4), faces={"bottom": "wall"}).finalized().stiffness(mass_scaled=True).toarray()
    assert np.linalg.eigvalsh(H)[0] > 1e-6 * scale


@pytest.mark.parametrize("k_y", [0.0, 0.63, 1.9])
def test_y_periodic_one_period_box_equals_the_ribbon(k_y, model):
    for top, bottom in (("free", "fixed"), ("wall", "free")):
        ribbon = Ribbon(6, 5, top=top, bottom=bottom).finalized()
        K = ribbon.stiffness(k_y).toarray()
        s = 1 / np.sqrt(ribbon.mass_diagonal)
        ref = np.linalg.eigvalsh(s[:, None] * K * s[None, :])
        box = Box((5, 2, 6), faces={"top": top, "bottom": bottom}, k_y_pi_over_a=k_y).finalized()
        H = box.stiffness(mass_scaled=True)
        assert H.dtype == np.float64
        np.testing.assert_allclose(np.linalg.eigvalsh(H.toarray()), ref, rtol=0, atol=EIG_RTOL * ref[-1])


def test_y_periodic_supercell_folds_onto_the_ribbon():
    box = Box((4, 4, 5), faces={"bottom": "wall"}, k_y_pi_over_a=1.0).finalized()
    lam = np.linalg.eigvalsh(box.stiffness(mass_scaled=True).toarray())
    ribbon = Ribbon(5, 4, bottom="wall").finalized()
    s = 1 / np.sqrt(ribbon.mass_diagonal)
    # A 4-plane supercell at k_y = 1 holds the one-period cell at k_y = 1 + 4 m / 4, m = 0, 1.
    ref = np.sort(np.concatenate([np.linalg.eigvalsh(s[:, None] * ribbon.stiffness(k).toarray() * s[None, :])
                                  for k in (1.0, 2.0)]))
    np.testing.assert_allclose(lam, ref, rtol=0, atol=EIG_RTOL * ref[-1])


def test_bad_boxes_are_refused_naming_the_value():
    from slabmodes.errors import ParameterError

    with pytest.raises(ParameterError, match="n_y"):
        Box((4, 3, 4), k_y_pi_over_a=0.5)
    with pytest.raises(ParameterError, match="ymin"):
        Box((4, 2, 4), faces={"ymin": "wall"}, k_y_pi_over_a=0.5)
    with pytest.raises(ParameterError, match="k_y"):
        Box((4, 6, 4), k_y_pi_over_a=0.5)
    with pytest.raises(ParameterError, match="face"):
        Box((4, 4, 4), faces={"front": "free"})
    with pytest.raises(ParameterError, match="termination"):
        Box((4, 4, 4), faces={"top": "glued"})
    with pytest.raises(ParameterError, match="n_z"):
        Box((4, 4, 1))


@needs_slepc
def test_slepc_equals_dense_with_certified_counts_and_shares():
    from slabmodes.finite import solve_box

    box = Box((6, 6, 7), faces={"bottom": "fixed", "xmin": "wall", "ymax": "fixed"})
    slices = []
    for window in ((140.0, 141.5), (60.0, 150.0)):  # one slice, then several
        dense = solve_box(box, window, backend="dense")
        sl = solve_box(box, window, backend="slepc")
        assert sl.certified_count == dense.certified_count == len(sl) == len(dense)
        np.testing.assert_allclose(sl.frequencies_hz, dense.frequencies_hz, rtol=1e-10)
        for name in dense.shares:
            np.testing.assert_allclose(sl.shares[name], dense.shares[name], atol=1e-7, err_msg=name)
        assert sl.residuals.max() < 1e-12 and dense.residuals.max() < 1e-12
        (whole,) = sl.info["sectors"]  # no mirror symmetry: one matrix
        slices.append(len(whole["slices"]))
        # Two edges, the interior slice edges and one centre per slice: nothing else is factored.
        assert whole["factorizations"] == 2 + 2 * slices[-1] - 1
    assert slices[1] > slices[0] >= 1  # slices sized by the measured factorization cost


@needs_slepc
def test_mumps_inertia_counts_equal_the_dense_count():
    from slabmodes.finite._eigs import inertia_counts
    from slabmodes.finite._petsc import distributed_matrix, petsc_modules

    PETSc, _ = petsc_modules()
    box = Box((5, 5, 6), faces={"top": "wall"}).finalized()
    lam = np.linalg.eigvalsh(box.stiffness(mass_scaled=True).toarray())
    shifts = np.quantile(lam, [0.1, 0.37, 0.5, 0.93]) + 1e-3 * np.diff(lam).mean()
    local = distributed_matrix(box, PETSc.COMM_SELF)
    counts, used = inertia_counts(local.A, shifts)
    local.destroy()
    np.testing.assert_array_equal(counts, [np.sum(lam < s) for s in used])


def test_shares_fix_the_basis_inside_degenerate_clusters():
    from slabmodes.finite import solve_box

    # A cubic box with six equal faces: cubic symmetry makes most modes degenerate.
    modes = solve_box(Box((6, 6, 6)), (140.0, 141.5), backend="dense")
    assert np.any(np.bincount(modes.cluster) > 1)
    for c in np.unique(modes.cluster):
        top = modes.shares["top"][modes.cluster == c]
        assert np.all(np.diff(top) <= 1e-9)  # top-most first inside a cluster
    for name in ("top", "bulk", "edges"):
        assert np.all((modes.shares[name] >= -1e-12) & (modes.shares[name] <= 1 + 1e-12))


def test_vtu_export_round_trip(tmp_path):
    from slabmodes.finite import solve_box, write_mode
    from slabmodes.io import pvtu

    box = Box((6, 4, 6), faces={"bottom": "fixed"})
    modes = solve_box(box, (140.0, 141.5), backend="dense")
    for name in ("mode.vtu", "mode.pvtu"):
        path = write_mode(tmp_path / name, modes, 2)
        shape = pvtu.read(path)
        assert shape.n_beads == box.finalized().n_beads
        np.testing.assert_allclose(shape.kinetic_energy_share.sum(), 1.0, rtol=1e-12)
        assert shape.frequency_hz == modes.frequencies_hz[2]
        assert shape.info["faces"]["bottom"] == "fixed"
        q = modes.vectors[:, 2].reshape(-1, 6)
        scale = shape.amplitude_m / max(np.linalg.norm(q[:, :3], axis=1).max(),
                                        box.model.radius * np.linalg.norm(q[:, 3:], axis=1).max())
        np.testing.assert_allclose(shape.displacement_m.real, scale * q[:, :3], atol=1e-15)


def test_cli_finite_json_and_bad_faces(capsys):
    from slabmodes.cli import main

    assert main(["finite", "--size", "4", "4", "4", "--faces", "bottom=fixed", "--window", "130", "150",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["certified_count"] == len(out["modes"]) > 0
    assert {"top", "bottom", "edges", "corners", "bulk", "xmin/bottom", "residual"} <= set(out["modes"][0])
    assert main(["finite", "--size", "4", "4", "4", "--faces", "front=free"]) == 2
    assert "FACE=TERM" in capsys.readouterr().err


MPIEXEC = shutil.which("mpiexec")
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1", OPENBLAS_NUM_THREADS="1")


@pytest.mark.mpi
@needs_slepc
def test_two_ranks_equal_the_serial_run_and_write_a_parallel_vtu(tmp_path):
    if MPIEXEC is None:
        pytest.skip("mpiexec not installed (openmpi-bin)")
    from slabmodes.finite import solve_box
    from slabmodes.io import pvtu

    args = ["--size", "8", "6", "7", "--faces", "bottom=fixed", "xmax=wall", "--window", "140", "141.5"]
    done = subprocess.run([MPIEXEC, "-n", "2", "--oversubscribe", sys.executable, "-m", "slabmodes.cli", "finite",
                           *args, "--backend", "slepc", "--json", "--vtu", str(tmp_path / "m.pvtu"), "--mode", "3"],
                          cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    ref = solve_box(Box((8, 6, 7), faces={"bottom": "fixed", "xmax": "wall"}), (140, 141.5), backend="dense")
    assert got["ranks"] == 2 and len(got["peak_rss_mb_per_rank"]) == 2
    assert got["certified_count"] == ref.certified_count == len(got["modes"])
    np.testing.assert_allclose([m["frequency_khz"] for m in got["modes"]], ref.frequencies_khz, rtol=1e-10)
    for name in ("top", "bottom", "xmax", "edges", "bulk"):
        np.testing.assert_allclose([m[name] for m in got["modes"]], ref.shares[name], atol=1e-7, err_msg=name)
    assert max(m["residual"] for m in got["modes"]) < 1e-12
    shape = pvtu.read(tmp_path / "m.pvtu")
    assert len(pvtu.piece_paths(tmp_path / "m.pvtu", 2)) == 2 and shape.n_beads == Box((8, 6, 7)).finalized().n_beads
    np.testing.assert_allclose(shape.kinetic_energy_share.sum(), 1.0, rtol=1e-12)
    np.testing.assert_allclose(shape.frequency_hz / 1e3, ref.frequencies_khz[3], rtol=1e-10)


def test_box_scene_validates_and_runs(tmp_path):
    from slabmodes.errors import SceneError
    from slabmodes.scene import load_scene, parse_scene, run_scene

    assert load_scene("finite-drumhead").box.size == (24, 24, 12)
    text = ('[box]\nsize = [6, 4, 6]\nfaces = { bottom = "fixed", xmin = "wall" }\n'
            '[window]\nf_min_khz = 140.0\nf_max_khz = 141.5\n'
            '[outputs.finite_table]\nfile = "t.json"\n[outputs.finite_mode]\nvtk = "m.vtu"\n')
    result = run_scene(parse_scene(text, "box.toml"), tmp_path / "out", cache_dir=None)
    table = json.loads((result.output_dir / "t.json").read_text())
    ref = solve_box_dense(Box((6, 4, 6), faces={"bottom": "fixed", "xmin": "wall"}), (140.0, 141.5))
    assert table["certified_count"] == ref.certified_count == len(table["modes"])
    assert (result.output_dir / "m.vtu").is_file()
    with pytest.raises(SceneError, match="ymin"):
        parse_scene(text.replace('xmin = "wall"', 'ymin = "wall"').replace("[box]\n", "[box]\nk_y_pi_over_a = 0.5\n"),
                    "box.toml")


def solve_box_dense(box, window):
    from slabmodes.finite import solve_box

    return solve_box(box, window, backend="dense")


def test_empty_window_and_rigid_modes_inside_a_window():
    from slabmodes.finite import solve_box

    box = Box((5, 4, 4))
    for backend in ("dense",) + (("slepc",) if HAVE_SLEPC else ()):
        empty = solve_box(box, (1000.0, 1001.0), backend=backend)
        assert len(empty) == empty.certified_count == 0 and set(empty.shares) >= {"top", "bulk"}
        # f_min below 0: the six rigid modes (omega^2 ~ +-1e-16 ||H||) are inside.
        rigid = solve_box(box, (-1.0, 30.0), backend=backend)
        assert np.sum(np.abs(rigid.frequencies_khz) < 1e-3) == 6

"""The finite-box window solver: sectors, orderings, clusters, memory refusals, command-line checks (issue 27)."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from slabmodes.assembly.box import Box
from slabmodes.model import GranularModel, Stiffness
from _backends import needs_slepc


def _omega2(modes):
    return np.sign(modes.frequencies_hz) * (2 * np.pi * modes.frequencies_hz) ** 2


def test_sector_bases_are_exact_and_split_the_spectrum():
    """Every sector basis is orthonormal, commutes H into blocks, and the blocks' spectra make the box's."""
    from slabmodes.finite._sectors import box_sectors, box_symmetries

    cases = [((5, 5, 4), {"bottom": "fixed"}, {"x", "y", "d"}, 6),   # C4v: x+-y+-, d splits x+y+ and x-y-
             ((6, 6, 4), {"top": "wall"}, {"z2", "d"}, 4),            # even square: half turn and diagonal
             ((5, 4, 5), {"xmin": "wall", "xmax": "wall"}, {"x"}, 2),
             ((4, 6, 5), {"xmin": "wall"}, set(), 1)]                 # xmin != xmax: no symmetry
    for size, faces, names, n_sectors in cases:
        fbox = Box(size, faces=faces).finalized()
        H = fbox.stiffness(mass_scaled=True)
        syms = box_symmetries(fbox)
        assert set(syms) == names
        for op in syms.values():
            O = op.operator()
            assert abs(O @ H - H @ O).max() <= 1e-15 * abs(H).max()
        sectors = box_sectors(fbox)
        assert len(sectors) == (n_sectors - 1 if "d" in names and "x" in names else n_sectors)
        if not names:
            assert sectors[0].basis is None
            continue
        parts = []
        for s in sectors:
            B = s.basis.toarray()
            np.testing.assert_allclose(B.T @ B, np.eye(B.shape[1]), atol=1e-15)
            w = np.linalg.eigvalsh(B.T @ H.toarray() @ B)
            parts += [w] * (1 + len(s.copies))
        np.testing.assert_allclose(np.sort(np.concatenate(parts)), np.linalg.eigvalsh(H.toarray()),
                                   rtol=0, atol=1e-13 * abs(H).max())


@needs_slepc
@pytest.mark.parametrize("size,faces,window", [((5, 5, 6), {"bottom": "fixed"}, (138.0, 142.0)),
                                               ((6, 6, 5), {"top": "wall", "bottom": "fixed"}, (138.0, 141.5)),
                                               ((7, 4, 5), {"bottom": "fixed"}, (138.0, 143.0))])
def test_sectors_give_the_modes_of_the_unsplit_box(size, faces, window):
    """Same eigenvalues as dense LAPACK on the whole box (1e-12), every sector's modes symmetric."""
    from slabmodes.finite import solve_box
    from slabmodes.finite._sectors import box_symmetries

    box = Box(size, faces=faces)
    dense = solve_box(box, window, backend="dense")
    split = solve_box(box, window, backend="slepc")
    assert split.certified_count == len(split) == dense.certified_count
    np.testing.assert_allclose(_omega2(split), _omega2(dense), rtol=1e-12)
    assert split.residuals.max() < 1e-12 and "whole" not in set(split.sectors)
    assert set(dense.sectors) == {"whole"}
    syms = box_symmetries(box.finalized())
    q = split.vectors
    for i, label in enumerate(split.sectors):
        for name, op in syms.items():
            sign = label.split(name)[1][0] if name in label else None
            if sign is not None:  # the mode is even (+) or odd (-) under this operation
                image = op.operator() @ q[:, i]
                np.testing.assert_allclose(image, (1 if sign == "+" else -1) * q[:, i], atol=1e-10 * abs(q[:, i]).max())


@needs_slepc
def test_metis_and_pord_orderings_agree():
    from slabmodes.finite import solve_box

    box = Box((6, 5, 6), faces={"bottom": "fixed", "xmin": "wall"})
    a = solve_box(box, (138.0, 142.0), backend="slepc", ordering="metis")
    b = solve_box(box, (138.0, 142.0), backend="slepc", ordering="pord")
    assert a.certified_count == b.certified_count == len(a) > 0
    np.testing.assert_allclose(_omega2(a), _omega2(b), rtol=1e-12)
    assert "METIS" in a.info["sectors"][0]["factorization"] and "PORD" in b.info["sectors"][0]["factorization"]


@needs_slepc
def test_a_window_with_more_than_40_nearly_equal_eigenvalues():
    """K_S r^2 = G_B and G_T = 0 decouple the rotations of neighbours; K_N = 1e6 K_S pushes the
    translations away: every bead then rotates alone at 194.15 kHz, 96 modes (3 per bead) within 1e-6 relative."""
    from slabmodes.finite import solve_box

    k_s = 1.5e8
    r = GranularModel().radius
    model = GranularModel(stiffness=Stiffness(1e6 * k_s, k_s, 0.0, k_s * r * r))
    box = Box((4, 4, 4), faces={f: "fixed" for f in ("xmin", "xmax", "ymin", "ymax", "bottom", "top")}, model=model)
    window = (194.0, 194.3)
    dense = solve_box(box, window, backend="dense")
    f = dense.frequencies_khz
    assert len(f) == 96 and (f.max() - f.min()) / f.max() < 1e-6
    # Eigenvalue errors of any backward-stable solver scale with ||H|| (here K_N / m, 1e6 above the cluster).
    norm_h = abs(box.finalized().stiffness(mass_scaled=True)).sum(axis=1).max()
    for sectors in (False, True):
        got = solve_box(box, window, backend="slepc", sectors=sectors)
        assert got.certified_count == len(got) == 96
        np.testing.assert_allclose(_omega2(got), _omega2(dense), rtol=0, atol=1e-13 * norm_h)
        assert got.residuals.max() < 1e-12


@needs_slepc
def test_a_factorization_that_cannot_fit_is_refused_after_the_analysis(monkeypatch):
    from slabmodes import _memory
    from slabmodes.errors import ParameterError
    from slabmodes.finite import solve_box

    from slabmodes.finite import _solve

    box = Box((6, 6, 6), faces={"bottom": "fixed"})
    # The estimate before assembly passes; then 1 MB is less than MUMPS's own estimate of the factor.
    monkeypatch.setattr(_solve, "check_box_fits", lambda *a, **k: None)
    monkeypatch.setattr(_memory, "available_bytes", lambda: 1e6)
    with pytest.raises(ParameterError, match=r"needs about [0-9.e+-]+ GB \(MUMPS analysis estimate.*0.001 GB are available"):
        solve_box(box, (140.0, 141.0), backend="slepc", sectors=False)


def _cli(*args, timeout=120):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "slabmodes.cli", "finite", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.mark.parametrize("args,message", [
    (["--size", "200", "200", "200"], r"200 x 200 x 200 box \(24000000 DOF\).*GB to assemble.*GB are available"),
    (["--size", "1000", "1000", "1000"], r"3000000000 DOF.*GB are available"),
    (["--size", "40", "40", "40", "--backend", "dense"], r"192000 DOF\): dense LAPACK needs about \d+ GB"),
    (["--size", "4", "4", "4", "--faces", "top=free", "top=fixed"], r"gives top twice"),
    (["--size", "4", "4", "4", "--mode", "2"], r"--mode 2 .* give --vtu"),
])
def test_cli_refuses_bad_finite_input_in_one_line(args, message, tmp_path):
    import re

    done = _cli(*args)
    assert done.returncode == 2, done.stderr
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err
    assert not list(tmp_path.iterdir())


def test_cli_vtu_does_not_replace_a_file_without_overwrite(tmp_path):
    path = tmp_path / "mode.vtu"
    path.write_text("keep me")
    done = _cli("--size", "4", "4", "4", "--faces", "bottom=fixed", "--window", "130", "150", "--vtu", str(path))
    assert done.returncode == 2 and "--overwrite" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert path.read_text() == "keep me"
    done = _cli("--size", "4", "4", "4", "--faces", "bottom=fixed", "--window", "130", "150", "--vtu", str(path),
                "--overwrite", "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["vtu"] == str(path) and path.read_text() != "keep me"


MPIEXEC = shutil.which("mpiexec")


@pytest.mark.mpi
@needs_slepc
def test_two_ranks_solve_sectors_and_equal_the_serial_run():
    if MPIEXEC is None:
        pytest.skip("mpiexec not installed (openmpi-bin)")
    from slabmodes.finite import solve_box

    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1", OPENBLAS_NUM_THREADS="1", OMPI_MCA_mpi_yield_when_idle="1")
    args = ["--size", "7", "7", "5", "--faces", "bottom=fixed", "--window", "120", "141.5", "--backend", "slepc",
            "--json"]
    done = subprocess.run([MPIEXEC, "-n", "2", "--oversubscribe", sys.executable, "-m", "slabmodes.cli", "finite",
                           *args], env=env, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    ref = solve_box(Box((7, 7, 5), faces={"bottom": "fixed"}), (120.0, 141.5), backend="slepc")
    assert got["ranks"] == 2 and got["certified_count"] == ref.certified_count == len(got["modes"])
    np.testing.assert_allclose([m["frequency_khz"] for m in got["modes"]], ref.frequencies_khz, rtol=1e-12)
    assert [m["sector"] for m in got["modes"]] == list(ref.sectors)
    np.testing.assert_allclose([m["top"] for m in got["modes"]], ref.shares["top"], atol=1e-12)


@needs_slepc
@pytest.mark.parametrize("sectors", [False, True])
def test_window_edges_on_eigenvalues_follow_the_edge_rule(sectors):
    """Edges placed exactly on eigenvalues (from dense LAPACK): the count and the pairs agree with each other,
    every pair lies in the window to the slab solver's edge tolerance, and only edge modes may differ."""
    from slabmodes.finite import solve_box
    from slabmodes.solvers._window import edge_tolerance

    box = Box((5, 5, 5), faces={"bottom": "fixed"})  # C4v: the x+y-/x-y+ pairs are exactly degenerate
    f = solve_box(box, (130.0, 150.0), backend="dense").frequencies_khz
    lo, hi = f[3], f[20]
    got = solve_box(box, (lo, hi), backend="slepc", sectors=sectors)
    assert got.certified_count == len(got)
    w = _omega2(got)
    a, b = ((2 * np.pi * 1e3 * x) ** 2 for x in (lo, hi))
    tol = edge_tolerance(a, b)
    assert np.all((w > a - tol) & (w <= b + tol))
    inside = f[(f > lo) & (f < hi)]  # strictly inside: found whatever the edges decide
    edges = np.sum(np.isclose(f, lo, rtol=1e-12)) + np.sum(np.isclose(f, hi, rtol=1e-12))
    assert len(inside) <= len(got) <= len(inside) + edges
    assert np.all(np.isin(np.round(inside, 9), np.round(got.frequencies_khz, 9)))

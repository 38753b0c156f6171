"""Scenes: validation before any work, the lazy cached pipeline, resume, `slabmodes run`."""
import importlib
import os
import subprocess
import sys

import numpy as np
import pytest

from slabmodes import Slab, solve
from slabmodes.cli import main
from slabmodes.errors import SceneError
from slabmodes.scene import builtin_scenes, load_scene, parse_scene, run_scene

SMALL = """\
[scene]
name = "small"

[slab]
layers = 12
top = "free"
bottom = "fixed"

[k]
path = "G-X"
n_points = 9

[window]
f_min_khz = 50.0
f_max_khz = 150.0

[outputs.band_plot]
file = "bands.png"

[outputs.result]
file = "bands.npz"
"""


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private cache folder, also the default one for the CLI."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("SLABMODES_CACHE", str(folder))
    return folder


@pytest.fixture
def solver_calls(monkeypatch):
    """Every call of slabmodes.solvers.solve made by the pipeline, as (k, vectors)."""
    calls = []

    def counting(slab, k, *args, **kwargs):
        calls.append((tuple(np.asarray(k, dtype=float)), kwargs.get("vectors")))
        return solve(slab, k, *args, **kwargs)

    # Every solve of the pipeline (per k-point, or batched by _batch.iter_solve) is solvers._interface.solve.
    monkeypatch.setattr(importlib.import_module("slabmodes.solvers._interface"), "solve", counting)
    monkeypatch.setattr(importlib.import_module("slabmodes.solvers._batch"), "solve", counting)
    return calls


def load_npz(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("name", sorted(builtin_scenes()))
def test_every_builtin_scene_validates(name):
    scene = load_scene(name)
    assert scene.name == name
    assert scene.outputs


def test_run_list_names_the_builtin_scenes(capsys):
    code, out, err = run_cli(capsys, "run", "--list")
    assert code == 0 and err == ""
    for name in builtin_scenes():
        assert name in out
    assert "quick" in out


def _bad(text, old, new):
    assert old in text
    return text.replace(old, new, 1)


BAD_SCENES = [
    # (replace old -> new in SMALL, substrings the one-line message must hold)
    (("layers = 12", "layres = 12"), ["line 5", "slab.layres", "did you mean 'layers'"]),
    (("layers = 12", "layers = -3"), ["line 5", "slab.layers", "-3", "integer >= 1"]),
    (("layers = 12", "layers = 2.5"), ["slab.layers", "2.5", "integer"]),
    (("layers = 12", 'layers = "12"'), ["slab.layers", "'12'", "integer"]),
    (("f_min_khz = 50.0", "f_min_khz = 500.0"), ["window", "f_min_khz < f_max_khz", "500"]),
    (('top = "free"', 'top = "glue"'), ["line 6", "slab.top", "'glue'", "'free', 'wall', 'fixed'"]),
    (('top = "free"', 'top = "fixd"'), ["slab.top", "did you mean 'fixed'"]),
    (("[window]", "[windw]"), ["windw", "did you mean 'window'"]),
    (("n_points = 9", "n_points = 1"), ["k.n_points", "integer >= 2"]),
    (('path = "G-X"', 'path = "G-Q"'), ["k.path", "'Q'"]),
    (('file = "bands.png"', 'file = "bands.txt"'), ["outputs.band_plot.file", ".png"]),
    (("[outputs.result]", "[outputs.reslut]"), ["outputs.reslut", "did you mean 'result'"]),
]


@pytest.mark.parametrize("edit,expected", BAD_SCENES)
def test_bad_scene_fails_before_any_work(tmp_path, cache, capsys, solver_calls, edit, expected):
    scene = tmp_path / "bad.toml"
    scene.write_text(_bad(SMALL, *edit), encoding="utf-8")
    out_dir = tmp_path / "out"
    code, out, err = run_cli(capsys, "run", str(scene), "--output", str(out_dir))
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for piece in expected:
        assert piece in lines[0], (piece, lines[0])
    assert not out_dir.exists() and not cache.exists()
    assert solver_calls == []


def test_missing_scene_file(tmp_path, cache, capsys):
    code, out, err = run_cli(capsys, "run", str(tmp_path / "nope.toml"), "--output", str(tmp_path / "out"))
    assert code == 2 and out == ""
    assert "nope.toml" in err and "no such file" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_misspelt_builtin_name_suggests_the_right_one():
    with pytest.raises(SceneError, match="did you mean the built-in scene 'quick'"):
        load_scene("quik")


def test_unwritable_output_folder(tmp_path, cache, capsys, solver_calls):
    scene = tmp_path / "small.toml"
    scene.write_text(SMALL, encoding="utf-8")
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    code, out, err = run_cli(capsys, "run", str(scene), "--output", str(blocker / "out"))
    assert code == 2 and out == ""
    assert "cannot write output folder" in err and len(err.strip().splitlines()) == 1
    assert blocker.read_text() == "not a folder"
    assert solver_calls == [] and not cache.exists()


def test_existing_output_folder_is_replaced_only_with_overwrite(tmp_path, cache, capsys, solver_calls):
    scene = tmp_path / "small.toml"
    scene.write_text(SMALL, encoding="utf-8")
    out_dir = tmp_path / "out"
    code, out, err = run_cli(capsys, "run", str(scene), "--output", str(out_dir), "--quiet")
    assert code == 0 and out.strip() == str(out_dir.absolute())
    (out_dir / "bands.png").write_text("an older plot")
    calls = len(solver_calls)
    # Rerunning the same scene replaces its own outputs (tests/test_faults.py); another scene needs --overwrite.
    other = tmp_path / "other.toml"
    other.write_text(SMALL.replace('name = "small"', 'name = "other"'), encoding="utf-8")
    code, out, err = run_cli(capsys, "run", str(other), "--output", str(out_dir))
    assert code == 2 and "--overwrite" in err and len(err.strip().splitlines()) == 1
    assert (out_dir / "bands.png").read_text() == "an older plot"
    assert len(solver_calls) == calls
    code, out, err = run_cli(capsys, "run", str(other), "--output", str(out_dir), "--overwrite", "--quiet")
    assert code == 0 and out.strip() == str(out_dir.absolute())
    assert sorted(p.name for p in out_dir.iterdir()) == [".slabmodes-scene", "bands.npz", "bands.png"]
    assert (out_dir / "bands.png").stat().st_size > 10_000
    # Nothing is left behind beside the folder (staging or old copies).
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache", "other.toml", "out", "small.toml"]


def test_overwrite_never_replaces_a_folder_a_scene_did_not_write(tmp_path, cache, capsys, solver_calls):
    scene = tmp_path / "small.toml"
    scene.write_text(SMALL, encoding="utf-8")
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    code, out, err = run_cli(capsys, "run", str(scene), "--output", str(home), "--overwrite")
    assert code == 2 and "not written by slabmodes run" in err
    assert sorted(p.name for p in home.iterdir()) == ["thesis.tex"] and solver_calls == []


def test_both_stiffness_and_material_is_refused():
    text = SMALL + "\n[model.stiffness]\nK_N = 1e8\nK_S = 1e8\nG_T = 1.0\nG_B = 1.0\n[model.material]\n"
    with pytest.raises(SceneError, match=r"either \[model.stiffness\] or \[model.material\]"):
        parse_scene(text, "x.toml")


def test_output_needing_a_missing_optional_package_is_refused(monkeypatch):
    """An output that needs an optional package (h5py) that is absent fails validation, naming it."""
    from slabmodes.scene import _stages

    real = _stages._installed
    monkeypatch.setattr(_stages, "_installed", lambda name: False if name == "h5py" else real(name))
    text = SMALL.replace('file = "bands.npz"', 'file = "bands.h5"')
    assert text != SMALL
    with pytest.raises(SceneError, match=r"outputs.result: cannot be made here: HDF5 result files need h5py"):
        parse_scene(text, "x.toml")


# ----------------------------------------------------------------------------- running
def test_quick_default_scene_end_to_end(tmp_path, cache, capsys, monkeypatch):
    """`slabmodes run` runs the quick scene, says where the outputs went, and the numbers are the physics."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys)
    assert code == 2 and "usage: slabmodes" in err and not (tmp_path / "slabmodes-output").exists()
    code, out, err = run_cli(capsys, "run")
    assert code == 0, err
    assert "\r" not in err and "solve: " in err  # not a terminal: one status line per stage, no bars
    out_dir = tmp_path / "slabmodes-output" / "quick"
    assert str(out_dir) in out
    assert (out_dir / "bands.png").stat().st_size > 10_000
    r = load_npz(out_dir / "bands.npz")
    k = r["k_pi_over_a"]
    assert k.shape == (21, 2)
    np.testing.assert_allclose(k[:, 0], np.linspace(0, 2, 21), atol=1e-12)
    # Certified counts: every mode the window holds is there.
    assert np.array_equal(np.bincount(r["k_index"], minlength=21), r["certified_counts"])
    # Agreement with a direct dense solve at k_x = 1.9 pi/a (same code path: equal to rounding).
    i = 19
    direct = solve(Slab(30).finalized(), k[i], (0.0, 200.0), vectors=False)
    np.testing.assert_allclose(r["frequencies_hz"][r["k_index"] == i], direct.frequencies_hz, rtol=1e-12)
    # The paper's surface state near 141 kHz inside the projected gap (top + bottom weight ~ 1).
    at = r["k_index"] == i
    f_khz = r["frequencies_hz"][at] / 1e3
    surface = (r["weight_top"][at] + r["weight_bottom"][at]) > 0.9
    assert np.any(surface & (np.abs(f_khz - 141.0) < 0.5))
    # ... and the trivial surface states near 72 kHz.
    assert np.any(surface & (np.abs(f_khz - 72.0) < 1.5))


def _small(tmp_path, text=SMALL):
    path = tmp_path / "small.toml"
    path.write_text(text, encoding="utf-8")
    return load_scene(str(path))


class Interrupt(Exception):
    pass


def test_interrupt_then_resume_equals_one_run(tmp_path, solver_calls):
    scene = _small(tmp_path)
    reference = run_scene(scene, tmp_path / "reference", cache_dir=None)
    n_k = len(scene.k_pi_over_a)
    assert len(solver_calls) == n_k
    solver_calls.clear()

    def stop_after_four(label, i):
        if i == 3:
            raise Interrupt

    cache = tmp_path / "cache"
    with pytest.raises(Interrupt):
        run_scene(scene, tmp_path / "resumed", cache_dir=cache, on_k_point=stop_after_four)
    assert len(solver_calls) == 4
    assert not (tmp_path / "resumed").exists()  # an interrupted run writes no output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache", "reference", "small.toml"]
    solver_calls.clear()
    resumed = run_scene(scene, tmp_path / "resumed", cache_dir=cache)
    assert len(solver_calls) == n_k - 4 and resumed.cached == 4 and resumed.solved == n_k - 4
    a, b = load_npz(tmp_path / "reference" / "bands.npz"), load_npz(tmp_path / "resumed" / "bands.npz")
    assert set(a) == set(b)
    for key in a:
        if not key.startswith("metadata"):  # metadata holds the creation time
            assert np.array_equal(a[key], b[key]), key
    assert reference.surface_counts == resumed.surface_counts


def test_cache_hit_does_not_solve_again(tmp_path, solver_calls):
    scene = _small(tmp_path)
    cache = tmp_path / "cache"
    first = run_scene(scene, tmp_path / "one", cache_dir=cache)
    assert first.solved == len(scene.k_pi_over_a) == len(solver_calls)
    solver_calls.clear()
    second = run_scene(scene, tmp_path / "two", cache_dir=cache)
    assert solver_calls == [] and second.cached == len(scene.k_pi_over_a)
    assert np.array_equal(load_npz(tmp_path / "one" / "bands.npz")["frequencies_hz"],
                          load_npz(tmp_path / "two" / "bands.npz")["frequencies_hz"])
    # A different termination is a different key: solved afresh.
    other = _small(tmp_path, SMALL.replace('bottom = "fixed"', 'bottom = "wall"'))
    run_scene(other, tmp_path / "three", cache_dir=cache)
    assert len(solver_calls) == len(scene.k_pi_over_a)


def test_lazy_no_vectors_when_no_output_uses_them(tmp_path, solver_calls):
    text = SMALL.replace('file = "bands.png"', 'file = "bands.png"\ncolour_by = "none"')
    text = text.replace('[outputs.result]\nfile = "bands.npz"\n', "")
    scene = _small(tmp_path, text)
    result = run_scene(scene, tmp_path / "out", cache_dir=None)
    assert [v for _, v in solver_calls] == [False] * len(scene.k_pi_over_a)
    # Exactly the k-points asked for, each once.
    assert sorted(k for k, _ in solver_calls) == sorted(map(tuple, scene.k_pi_over_a))
    assert result.bands[""].weight_top is None
    assert [p.name for p in result.files] == ["bands.png"]


def test_cached_eigenvalues_do_not_serve_a_run_that_needs_weights(tmp_path, solver_calls):
    no_weights = SMALL.replace('file = "bands.png"', 'file = "bands.png"\ncolour_by = "none"')
    no_weights = no_weights.replace('file = "bands.npz"', 'file = "bands.npz"\nweights = false')
    cache = tmp_path / "cache"
    run_scene(_small(tmp_path, no_weights), tmp_path / "a", cache_dir=cache)
    solver_calls.clear()
    result = run_scene(_small(tmp_path), tmp_path / "b", cache_dir=cache)
    assert len(solver_calls) == result.solved == 9 and all(v for _, v in solver_calls)
    assert result.bands[""].weight_top is not None


def test_several_slabs_side_by_side(tmp_path, solver_calls):
    text = SMALL.replace('[slab]\nlayers = 12\ntop = "free"\nbottom = "fixed"\n',
                         '[[slab]]\nlayers = 12\ntop = "free"\n\n[[slab]]\nlayers = 12\ntop = "fixed"\n')
    scene = _small(tmp_path, text)
    assert [s.top for s in scene.slabs] == ["free", "fixed"]
    result = run_scene(scene, tmp_path / "out", cache_dir=None)
    assert sorted(p.name for p in result.files) == ["bands-top-fixed-bottom-free.npz",
                                                    "bands-top-free-bottom-free.npz", "bands.png"]
    assert len(solver_calls) == 2 * len(scene.k_pi_over_a)


def test_error_in_second_slab_table_names_it_and_its_line(tmp_path):
    text = '[[slab]]\nlayers = 12\n\n[[slab]]\nlayers = 12\ntop = "sticky"\n\n[k]\npoints = [[1.9, 0.0]]\n' \
           '[outputs.result]\nfile = "r.npz"\n'
    with pytest.raises(SceneError) as exc:
        parse_scene(text, "two.toml")
    assert str(exc.value).startswith("two.toml line 6: slab[2].top: got 'sticky'")


@pytest.mark.mpi
def test_two_mpi_ranks_give_the_serial_result(tmp_path):
    """`mpiexec -n 2 slabmodes run` splits the k-points; rank 0 writes the same file as a serial run."""
    mpiexec = "/usr/bin/mpiexec"
    if not os.path.exists(mpiexec):
        pytest.skip("no mpiexec")
    try:
        import mpi4py  # noqa: F401
    except ImportError:
        pytest.skip("no mpi4py")
    scene = tmp_path / "small.toml"
    scene.write_text(SMALL, encoding="utf-8")
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
    r = subprocess.run([mpiexec, "-n", "2", sys.executable, "-m", "slabmodes.cli", "run", str(scene),
                        "--output", str(tmp_path / "mpi"), "--cache-dir", str(tmp_path / "cache")],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("outputs in") == 1  # only rank 0 reports
    assert "9 solved" in r.stdout
    serial = run_scene(load_scene(str(scene)), tmp_path / "serial", cache_dir=None)
    a = load_npz(tmp_path / "mpi" / "bands.npz")
    b = load_npz(serial.output_dir / "bands.npz")
    for key in ("k_index", "frequencies_hz", "certified_counts"):
        np.testing.assert_array_equal(a[key], b[key])
    np.testing.assert_allclose(a["weight_top"], b["weight_top"], atol=1e-9)


def test_toml_syntax_error_names_the_line(tmp_path, capsys):
    scene = tmp_path / "broken.toml"
    scene.write_text("[slab]\nlayers = = 3\n", encoding="utf-8")
    code, out, err = run_cli(capsys, "run", str(scene), "--output", str(tmp_path / "out"))
    assert code == 2 and "broken.toml" in err and "line 2" in err and len(err.strip().splitlines()) == 1


SINGLE_K = """\
[slab]
layers = 30

[k]
points = [[1.9, 0.0]]

[window]
f_min_khz = 60.0
f_max_khz = 146.0

[analysis]
classify = true

[outputs.result]
file = "modes.h5"

[outputs.localization_table]
file = "surface.csv"
min_surface_weight = 0.5
"""


def test_classification_finds_the_papers_states(tmp_path):
    """At k_x = 1.9 pi/a: topological surface states near 141 kHz, trivial ones near 72 kHz (docs/model.md §12)."""
    import csv

    from slabmodes.io import load_result

    result = run_scene(_small(tmp_path, SINGLE_K), tmp_path / "out", cache_dir=tmp_path / "cache")
    counts = result.surface_counts[""]
    assert counts["topological top"] >= 1 and counts["topological bottom"] >= 1
    assert counts["trivial top"] >= 1 and counts["trivial bottom"] >= 1
    assert any("by class" in line for line in result.summary())
    with open(tmp_path / "out" / "surface.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    topo = [float(r["frequency_khz"]) for r in rows if r["class"] == "topological"]
    trivial = [float(r["frequency_khz"]) for r in rows if r["class"] == "trivial"]
    assert topo and all(abs(f - 141.0) < 0.5 for f in topo)
    assert any(abs(f - 72.0) < 1.5 for f in trivial)
    bands = load_result(tmp_path / "out" / "modes.h5")  # HDF5 through slabmodes.io, with the classes
    np.testing.assert_array_equal(bands.frequencies_hz, result.bands[""].frequencies_hz)
    assert sorted(set(np.asarray(bands.extra["class"]).astype(str))) == ["bulk", "topological", "trivial"]


def test_mode_export_writes_vtu_of_the_surface_states(tmp_path, solver_calls):
    import meshio

    text = """\
[slab]
layers = 12

[outputs.modes]
k = [1.9, 0.0]
window_khz = [138.5, 145.4]
select = "surface"
vtk = true
render = false
cells = [2, 3]
"""
    result = run_scene(_small(tmp_path, text), tmp_path / "out", cache_dir=None)
    assert solver_calls == [((1.9, 0.0), True)]  # only the export's k∥, once, with vectors
    vtus = sorted(p for p in result.files if p.suffix == ".vtu")
    assert len(vtus) >= 2  # the top and the bottom surface state
    for path in vtus:
        mesh = meshio.read(path)
        assert len(mesh.points) == 2 * 2 * 3 * 12  # two beads per conventional cell and layer
        f_khz = float(np.ravel(mesh.field_data["frequency_khz"])[0])
        assert 138.5 < f_khz < 145.4


def test_spectral_map_peaks_at_the_surface_state(tmp_path, solver_calls):
    text = """\
[slab]
layers = 10

[k]
points = [[1.8, 0.0], [1.9, 0.0], [2.0, 0.0]]

[window]
f_min_khz = 136.0
f_max_khz = 146.0

[outputs.spectral_map]
termination = "free"
broadening_khz = 0.3
n_frequencies = 81
"""
    run_scene(_small(tmp_path, text), tmp_path / "out", cache_dir=None)
    assert solver_calls == []  # the semi-infinite surface needs no slab solve
    data = load_npz(tmp_path / "out" / "spectral_map.npz")
    A, f_khz = data["spectral_function_per_hz"], data["frequencies_hz"] / 1e3
    assert A.shape == (3, 81) and np.all(A > -1e-12)
    gap = (f_khz > 138.5) & (f_khz < 145.4)
    peak = f_khz[gap][np.argmax(A[1][gap])]  # k_x = 1.9 pi/a; frequency step 0.125 kHz
    assert abs(peak - 141.0) < 0.5
    assert (tmp_path / "out" / "spectral_map.png").stat().st_size > 10_000


def test_nodal_lines_only_for_bulk_scenes():
    with pytest.raises(SceneError, match=r"outputs.nodal_lines: is only available for \[bulk\] scenes"):
        parse_scene(SMALL + '\n[outputs.nodal_lines]\nfile = "rings.json"\n', "x.toml")


@pytest.mark.slow
def test_nodal_lines_output_reports_the_mirror_plane_rings(tmp_path):
    import json

    text = '[bulk]\n[outputs.nodal_lines]\nwindow_khz = [140.0, 160.0]\nfull_zone = false\nvtk = false\n' \
           'plane_plots = false\n'
    result = run_scene(_small(tmp_path, text), tmp_path / "out", cache_dir=None)
    doc = json.loads((tmp_path / "out" / "nodal_rings.json").read_text())
    planes = {r["plane"] for r in doc["rings"]}
    assert {"(001)", "(110)"} <= planes
    assert (tmp_path / "out" / "nodal_rings.txt").read_text().startswith("nodal rings")
    assert [p.name for p in result.files] == ["nodal_rings.json", "nodal_rings.txt"]


@pytest.mark.slow
def test_killed_run_resumes_from_the_cache(tmp_path):
    """SIGKILL a real `slabmodes run` halfway: the next run loads the finished k-points and gives the same file."""
    import signal
    import time

    n_k = 40
    text = SMALL.replace("layers = 12", "layers = 30").replace("n_points = 9", f"n_points = {n_k}")
    text = text.replace("f_min_khz = 50.0", "f_min_khz = 0.0").replace("f_max_khz = 150.0", "f_max_khz = 200.0")
    scene = tmp_path / "slow.toml"
    scene.write_text(text, encoding="utf-8")
    cache = tmp_path / "cache"
    cmd = [sys.executable, "-m", "slabmodes.cli", "run", str(scene), "--cache-dir", str(cache), "--quiet"]
    proc = subprocess.Popen(cmd + ["--output", str(tmp_path / "killed")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if cache.exists() and len(list(cache.rglob("*.npz"))) >= 5:
            break
        time.sleep(0.01)
    if proc.poll() is not None:
        pytest.skip("the run finished before it could be killed")
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert not (tmp_path / "killed").exists()  # nothing half-written in place of the output
    finished = len(list(cache.rglob("*.npz")))
    assert 5 <= finished < n_k
    resumed = run_scene(load_scene(str(scene)), tmp_path / "resumed", cache_dir=cache)
    assert resumed.cached >= finished - 1 and resumed.solved <= n_k - finished + 1  # one file may have been mid-write
    reference = run_scene(load_scene(str(scene)), tmp_path / "reference", cache_dir=None)
    a, b = load_npz(tmp_path / "resumed" / "bands.npz"), load_npz(tmp_path / "reference" / "bands.npz")
    for key in ("k_index", "frequencies_hz", "weight_top", "weight_bottom", "certified_counts"):
        np.testing.assert_array_equal(a[key], b[key])


def test_progress_bar_on_a_terminal_one_status_line_per_stage_otherwise():
    import io

    from slabmodes.scene._progress import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Terminal(), io.StringIO()
    for stream in (tty, pipe):
        with Progress("solve", 3, True, stream=stream) as bar:
            for _ in range(3):
                bar.advance()
    assert "solve" in tty.getvalue() and "3/3" in tty.getvalue() and "\r" in tty.getvalue()
    assert "\r" not in pipe.getvalue() and pipe.getvalue().startswith("solve: 3/3 done in ")
    assert len(pipe.getvalue().splitlines()) == 1
    failed = io.StringIO()
    with pytest.raises(RuntimeError), Progress("solve", 3, True, stream=failed):
        raise RuntimeError("the error line says it")
    assert failed.getvalue() == ""
    quiet = Terminal()
    with Progress("solve", 3, False, stream=quiet) as bar:
        bar.advance()
    assert quiet.getvalue() == ""


@pytest.mark.parametrize("backend", ["scipy", "slepc", "auto"], indirect=True)
def test_every_registered_backend_gives_the_dense_result(tmp_path, backend):
    gap = SMALL.replace("f_min_khz = 50.0", "f_min_khz = 138.5").replace("f_max_khz = 150.0", "f_max_khz = 145.4")
    gap = gap.replace('n_points = 9\n', '').replace('path = "G-X"', 'points = [[1.7, 0.0], [1.8, 0.0], [1.9, 0.0]]')
    gap = gap.replace('[outputs.band_plot]\nfile = "bands.png"\n', "")
    dense = run_scene(_small(tmp_path, gap), tmp_path / "dense", cache_dir=None).bands[""]
    other = run_scene(_small(tmp_path, gap + f'\n[solver]\nbackend = "{backend}"\n'), tmp_path / backend,
                      cache_dir=None).bands[""]
    np.testing.assert_array_equal(other.certified_counts, dense.certified_counts)
    np.testing.assert_allclose(other.frequencies_hz, dense.frequencies_hz, rtol=1e-10)
    np.testing.assert_allclose(other.weight_top + other.weight_bottom, dense.weight_top + dense.weight_bottom,
                               atol=1e-6)


def test_bulk_projection_is_computed_once_per_k_and_only_for_classification(tmp_path, monkeypatch):
    import slabmodes.analysis as analysis

    calls = []
    original = analysis.projected_bands

    def counting(model, k, **kwargs):
        calls.append(tuple(np.asarray(k, dtype=float)))
        return original(model, k, **kwargs)

    monkeypatch.setattr(analysis, "projected_bands", counting)
    cache = tmp_path / "cache"
    run_scene(_small(tmp_path), tmp_path / "plain", cache_dir=cache)
    assert calls == []  # nothing classified: no bulk projection
    two_slabs = SINGLE_K.replace("[slab]\nlayers = 30\n", '[[slab]]\nlayers = 30\n\n[[slab]]\nlayers = 30\ntop = "wall"\n')
    run_scene(_small(tmp_path, two_slabs), tmp_path / "two", cache_dir=cache)
    assert calls == [(1.9, 0.0)]  # one k∥, shared by both slabs
    run_scene(_small(tmp_path, two_slabs.replace("layers = 30", "layers = 24")), tmp_path / "thinner", cache_dir=cache)
    assert calls == [(1.9, 0.0)]  # new slabs, same beads and k∥: the projection comes from the cache


def test_response_output_launches_the_surface_state(tmp_path, solver_calls):
    text = """\
[[slab]]
label = "free"
layers = 12

[outputs.response]
frequencies_khz = [141.0]
columns = 140
aperture_columns = 20
margin_columns = 40
"""
    result = run_scene(_small(tmp_path, text), tmp_path / "out", cache_dir=None)
    assert solver_calls == []  # a forced response needs no eigen-solve
    data = load_npz(tmp_path / "out" / "response.npz")
    profile = data["profile__free_141p000kHz"]  # energy share per layer from the top, away from the source
    assert profile[:4].sum() > 0.9  # the topological state carries the field along the free surface
    assert any("141.000 kHz" in line for line in result.summary())


def test_response_frequencies_per_slab_must_name_existing_slabs():
    text = ('[[slab]]\nlabel = "free"\nlayers = 12\n\n[[slab]]\nlabel = "fixed"\nlayers = 12\ntop = "fixed"\n\n'
            '[outputs.response]\nfrequencies_khz = { free = [141.0], fixd = [145.0] }\n')
    with pytest.raises(SceneError, match=r"frequencies_khz.fixd: no slab has this label; did you mean 'fixed'"):
        parse_scene(text, "x.toml")


def test_named_response_frequency_needs_a_free_or_fixed_top():
    text = '[slab]\nlayers = 12\ntop = "wall"\n\n[outputs.response]\nfrequencies_khz = ["topological"]\n'
    with pytest.raises(SceneError, match=r"has top 'wall': give the frequency in kHz"):
        parse_scene(text, "x.toml")
    with pytest.raises(SceneError, match=r"got 'topologcal'.*did you mean 'topological'"):
        parse_scene(text.replace('"topological"', '"topologcal"').replace('"wall"', '"free"'), "x.toml")

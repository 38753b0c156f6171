"""Faults that must not lose work or lie (issue 19): each case scaled down, plus a short soak.

A failed MPI rank ends the whole job; a damaged cache record is recomputed; extreme
parameters are refused by name; a full disk names the file; killed runs leave
nothing that lasts; concurrent runs into one folder are refused; outputs get the
umask; a scene reruns into its own folder.  ``_soak.py`` holds the soak (short here, long when slow).
"""
import contextlib
import json
import os
import signal
import stat
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import _soak

import slabmodes
from slabmodes.errors import CacheWarning, NonFiniteError, OutputBusyError, OutputError
from slabmodes.io._atomic import FileLock, savez
from slabmodes.model import GranularModel, Stiffness
from slabmodes.scene import load_scene, run_scene
from slabmodes.scene import _output
from slabmodes.scene._cache import KPointCache, ProjectionCache

ROOT = Path(slabmodes.__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1", OMPI_ALLOW_RUN_AS_ROOT="1",
           OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
CLI = [sys.executable, "-m", "slabmodes.cli"]

#: Results only (no PNG: rendering would dominate the time of every run here).
SCENE = """\
[scene]
name = "{name}"

[slab]
layers = 10
top = "free"
bottom = "fixed"

[k]
path = "G-X"
n_points = {n_k}

[window]
f_min_khz = 50.0
f_max_khz = 150.0

[outputs.result]
file = "bands.npz"
"""


def _scene(tmp_path, name="faults", n_k=6) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(SCENE.format(name=name, n_k=n_k), encoding="utf-8")
    return path


def _cli(*args, cwd, timeout=120, **kw):
    return subprocess.run([*CLI, *map(str, args)], cwd=cwd, env=ENV, capture_output=True, text=True,
                          timeout=timeout, **kw)


def _arrays(path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k != "metadata_json"}


def _same_result(a, b) -> None:
    x, y = _arrays(a), _arrays(b)
    assert sorted(x) == sorted(y)
    for key in x:
        np.testing.assert_array_equal(x[key], y[key], err_msg=key)


# ----------------------------------------------------------------------------- 1. MPI: a failed rank ends the job
FAIL_ON_RANK_1 = """\
import os, sys
import slabmodes.solvers._batch as batch
import slabmodes.solvers._interface as interface
from slabmodes.errors import ConvergenceError
real = interface.solve
def solve(*args, **kwargs):
    if os.environ.get("OMPI_COMM_WORLD_RANK") == "1":
        raise ConvergenceError("injected failure of rank 1")
    return real(*args, **kwargs)
interface.solve = solve
batch.solve = solve  # where the batch looks it up, if it imported it at the top
from slabmodes.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.mpi
@pytest.mark.parametrize("command", ["path", "run"])
def test_one_failed_mpi_rank_ends_every_rank_with_one_message(tmp_path, command):
    """Before: rank 0 waited in the gather for ever (``path``); now exit 2 within seconds, one message."""
    import shutil

    mpiexec = shutil.which("mpiexec")
    if mpiexec is None:
        pytest.skip("mpiexec not installed")
    pytest.importorskip("mpi4py")
    script = tmp_path / "fail.py"
    script.write_text(FAIL_ON_RANK_1, encoding="utf-8")
    if command == "path":
        args = ["path", "--layers", "10", "--points", "4", "--window", "50", "150", "--backend", "dense", "--quiet",
                "-o", str(tmp_path / "p.npz")]
    else:
        args = ["run", str(_scene(tmp_path)), "--output", str(tmp_path / "out"), "--cache-dir",
                str(tmp_path / "cache"), "--quiet"]
    t0 = time.monotonic()
    done = subprocess.run([mpiexec, "-n", "2", "--oversubscribe", sys.executable, str(script), *args], cwd=tmp_path,
                          env=ENV, capture_output=True, text=True, timeout=120)
    elapsed = time.monotonic() - t0
    assert done.returncode == 2, done.stderr
    ours = [line for line in done.stderr.splitlines() if line.startswith("slabmodes:")]
    assert ours == ["slabmodes: error: injected failure of rank 1 (on MPI rank 1 of 2)"], done.stderr
    assert "Traceback" not in done.stderr
    assert elapsed < 60
    assert not (tmp_path / "p.npz").exists() and not (tmp_path / "out").exists()


def test_one_launcher_detector():
    from slabmodes.solvers import _batch
    from slabmodes._mpi import launched_ranks, launcher_rank, world_communicator

    assert _batch.world_communicator is world_communicator
    assert launched_ranks({}) is None and launched_ranks({"OMPI_COMM_WORLD_SIZE": "4"}) == 4
    assert launched_ranks({"PMI_SIZE": "1"}) == 1 and launched_ranks({"PMIX_RANK": "0"}) == 0
    assert launcher_rank({"OMPI_COMM_WORLD_RANK": "3"}) == 3 and launcher_rank({}) == 0


def test_a_job_script_without_mpi4py_runs_serially(monkeypatch):
    """SLURM_NTASKS alone (a plain process in a batch script) is no launcher: serial, even without mpi4py."""
    from slabmodes.errors import BackendUnavailableError
    from slabmodes._mpi import world_communicator

    for var in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "MPI_LOCALNRANKS", "PMIX_RANK"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("OMPI_MCA_pml", "ob1")  # so local_mpi_defaults leaves os.environ alone
    monkeypatch.setitem(sys.modules, "mpi4py", None)  # import fails
    monkeypatch.setenv("SLURM_NTASKS", "4")
    assert world_communicator("auto") is None
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "4")
    with pytest.raises(BackendUnavailableError, match="mpi4py is not installed"):
        world_communicator("auto")


# ----------------------------------------------------------------------------- 3. damaged cache records
def _cached_run(tmp_path, out, cache):
    return run_scene(load_scene(str(_scene(tmp_path))), tmp_path / out, cache_dir=cache)


@pytest.mark.parametrize("damage", ["truncate", "flip", "empty", "garbage"])
def test_damaged_cache_record_is_discarded_and_recomputed(tmp_path, damage):
    cache = tmp_path / "cache"
    first = _cached_run(tmp_path, "a", cache)
    records = sorted(cache.rglob("*.npz"))
    assert first.solved == len(records) == 6
    victim = records[2]
    data = victim.read_bytes()
    if damage == "truncate":  # what a kill or a full disk mid-write leaves
        victim.write_bytes(data[: len(data) // 2])
    elif damage == "flip":  # inside an array: the ZIP CRC-32 catches it
        i = data.index(b"frequencies_hz.npy") + 200
        victim.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:])
    elif damage == "empty":
        victim.write_bytes(b"")
    else:
        victim.write_bytes(os.urandom(len(data)))
    with pytest.warns(CacheWarning, match="discarded an unreadable cache record") as caught:
        second = _cached_run(tmp_path, "b", cache)
    assert len([w for w in caught if issubclass(w.category, CacheWarning)]) == 1
    assert (second.solved, second.cached) == (1, 5)
    _same_result(tmp_path / "a" / "bands.npz", tmp_path / "b" / "bands.npz")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the record was rewritten whole: no warning a third time
        third = _cached_run(tmp_path, "c", cache)
    assert third.cached == 6


def test_damaged_cache_warning_is_one_line_on_the_command_line(tmp_path):
    cache = tmp_path / "cache"
    scene = _scene(tmp_path)
    assert _cli("run", scene, "--output", "a", "--cache-dir", cache, "--quiet", cwd=tmp_path).returncode == 0
    victim = sorted(cache.rglob("*.npz"))[0]
    victim.write_bytes(victim.read_bytes()[:100])
    done = _cli("run", scene, "--output", "b", "--cache-dir", cache, "--quiet", cwd=tmp_path)
    assert done.returncode == 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slabmodes: warning: discarded an unreadable cache record")


def test_record_with_inconsistent_arrays_is_discarded(tmp_path):
    cache = KPointCache(tmp_path, "0" * 64)
    cache.store([0.1, 0.0], {"frequencies_hz": np.array([1.0, 2.0]), "certified_count": np.int64(2),
                             "weight_top": np.array([0.5]), "weight_bottom": np.array([0.5, 0.1]),
                             "residuals": np.zeros(2), "surface_layers": np.int64(4)})
    with pytest.warns(CacheWarning, match="weight_top has"):
        assert cache.load([0.1, 0.0], weights=4, vectors=False) is None
    assert not list(tmp_path.rglob("*.npz"))


def _projection_pair(k=(0.5, 0.0)):
    from slabmodes.analysis import projected_bands, zak_phases

    model = GranularModel()
    return projected_bands(model, k), zak_phases(model, k)


def test_projection_record_round_trips_to_equal_objects(tmp_path):
    bulk, zak = _projection_pair()
    store = ProjectionCache(tmp_path, GranularModel().to_dict())
    store.store([0.5, 0.0], (bulk, zak))
    got_bulk, got_zak = store.load([0.5, 0.0])
    for name in ("k_pi_over_a", "kz_pi_over_a", "frequencies_hz", "band_min_hz", "band_max_hz", "band_min_kz",
                 "band_max_kz"):
        np.testing.assert_array_equal(getattr(got_bulk, name), getattr(bulk, name))
    assert (got_bulk.gaps, got_bulk.sector, got_bulk.mirror, got_bulk.surface) == \
        (bulk.gaps, bulk.sector, bulk.mirror, bulk.surface)
    assert got_zak.phase_pi == zak.phase_pi and (got_zak.origin, got_zak.n_kz, got_zak.surface) == \
        (zak.origin, zak.n_kz, zak.surface)
    np.testing.assert_array_equal(got_zak.min_direct_gap_hz, zak.min_direct_gap_hz)


def test_flipped_record_byte_is_caught(tmp_path):
    store = ProjectionCache(tmp_path, GranularModel().to_dict())
    store.store([0.5, 0.0], _projection_pair())
    (record,) = [p for p in tmp_path.rglob("*.npz")]
    data = bytearray(record.read_bytes())
    data[len(data) // 2] ^= 0x01
    record.write_bytes(bytes(data))
    with pytest.warns(CacheWarning, match="discarded an unreadable cache record"):
        assert store.load([0.5, 0.0]) is None
    assert not record.exists()


@contextlib.contextmanager
def _unprivileged():
    """Root writes into read-only folders: as root (CI), run the block with the effective ids of nobody."""
    if os.geteuid() != 0:
        yield
        return
    os.setegid(65534)
    os.seteuid(65534)
    try:
        yield
    finally:
        os.seteuid(0)
        os.setegid(0)


def test_read_only_cache_folder_is_said_once():
    with tempfile.TemporaryDirectory() as work:  # (under /tmp: nobody can reach it, unlike tmp_path)
        work = Path(work)
        work.chmod(0o777)
        cache = work / "cache"
        cache.mkdir()
        cache.chmod(0o555)
        scene = load_scene(str(_scene(work)))
        try:
            with _unprivileged(), pytest.warns(CacheWarning, match="cannot be written") as caught:
                result = run_scene(scene, work / "a", cache_dir=cache)
        finally:
            cache.chmod(0o755)
    assert result.solved == 6 and len(caught) == 1


def test_read_only_cache_dir_on_the_command_line_is_said(tmp_path):
    """A read-only file system (as root, the only read-only there is): one warning line, the run succeeds."""
    where = tmp_path / "ro"
    where.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(where)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        done = _cli("run", _scene(tmp_path), "--output", "out", "--cache-dir", where, "--quiet", cwd=tmp_path)
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)
    assert done.returncode == 0, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("slabmodes: warning: cache folder") and "Read-only file system" in line, line


def test_unwritable_cache_record_folder_is_said_once(tmp_path, monkeypatch):
    """As root a read-only folder is writable: make every record write fail instead."""
    from slabmodes.io import _cache

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(_cache, "write_bytes", refuse)
    monkeypatch.setattr(_cache, "_UNWRITABLE", set())
    with pytest.warns(CacheWarning, match="cannot be written.*not cached") as caught:
        result = _cached_run(tmp_path, "a", tmp_path / "cache")
    assert result.solved == 6 and len(caught) == 1


# ----------------------------------------------------------------------------- 4. extreme parameters
@pytest.mark.parametrize("option,named", [
    (["--stiffness", "1e200", "1e200", "1e200", "1e200"], "K_N"),
    (["--stiffness", "1e300", "1e300", "1e300", "1e300"], "K_N"),
    (["--density", "1e-300"], "density"),
    (["--radius", "1e300"], "radius"),
    (["--stiffness", "1e-80", "1e8", "1", "1"], "K_N"),
])
def test_extreme_parameters_are_refused_naming_the_input(tmp_path, option, named):
    done = _cli("slab", "--layers", "6", "--k", "0", "0", "--window", "0", "1000", "--backend", "dense", "--json",
                *option, cwd=tmp_path)
    assert done.returncode == 2 and done.stdout == ""
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("slabmodes: error:") and named in line and "outside" in line


def test_json_at_the_edge_of_the_range_holds_only_finite_numbers(tmp_path):
    def refuse(name):
        raise AssertionError(f"non-finite number {name} in the JSON")

    model = GranularModel(stiffness=Stiffness(1e72, 4e71, 1e67, 1e67))
    f_max_khz = 3e-3 * model.rotational_gamma_hz
    done = _cli("slab", "--layers", "6", "--k", "0.3", "0.1", "--window", "0", repr(f_max_khz), "--backend", "dense",
                "--stiffness", "1e72", "4e71", "1e67", "1e67", "--json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout, parse_constant=refuse)
    assert doc


def test_scene_with_huge_stiffnesses_is_refused(tmp_path):
    text = SCENE.format(name="huge", n_k=3) + "\n[model.stiffness]\nK_N = 1e300\nK_S = 1e300\nG_T = 1e300\nG_B = 1e300\n"
    scene = tmp_path / "huge.toml"
    scene.write_text(text, encoding="utf-8")
    done = _cli("run", scene, "--output", "out", "--no-cache", cwd=tmp_path)
    assert done.returncode == 2 and "K_N" in done.stderr and "outside" in done.stderr
    assert not (tmp_path / "out").exists()


def test_scales_at_the_edge_of_the_range_give_finite_results():
    """1e72 N/m and 1e-60 kg/m^3 are inside the range: finite frequencies, residuals at machine precision."""
    from slabmodes import Slab, solve

    for model in (GranularModel(stiffness=Stiffness(1e72, 4e71, 1e67, 1e67)), GranularModel(density=1e-60)):
        f0 = model.rotational_gamma_hz
        modes = solve(Slab(6, model=model).finalized(), [0.3, 0.1], (0.0, 3e-3 * f0), backend="dense")
        assert len(modes) > 0 and np.all(np.isfinite(modes.frequencies_hz))
        assert np.max(modes.residuals) < 1e-13
    with pytest.raises(NonFiniteError, match="K_N/m"):
        GranularModel(stiffness=Stiffness(1e75, 1e8, 1.0, 1.0))


# ----------------------------------------------------------------------------- 6. disk full, leftovers, the swap
def test_npz_onto_a_full_device_is_one_clean_error():
    """``np.savez`` into a file on a full disk printed ``Exception ignored in ZipFile.__del__``; ours does not."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    code = ("import numpy as np\nfrom slabmodes.io._atomic import savez\n"
            "try:\n    savez('/dev/full', x=np.zeros(100000))\nexcept OSError as e:\n    print(e.errno)\n")
    done = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "28" and done.stderr == ""


@pytest.fixture
def small_disk(tmp_path):
    """A 96 kB tmpfs (needs mount rights, as root in a container)."""
    where = tmp_path / "disk"
    where.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(where)], capture_output=True)
    if done.returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    yield where
    subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_full_disk_names_the_file_and_leaves_nothing(tmp_path, small_disk):
    (small_disk / "filler").write_bytes(b"\0" * 60_000)
    scene = _scene(tmp_path, n_k=40)
    done = _cli("run", scene, "--output", small_disk / "out", "--no-cache", "--quiet", cwd=tmp_path)
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert "No space left on device" in line and str(small_disk / "out" / "bands.npz") in line, line
    done = _cli("path", "--layers", "40", "--points", "60", "--window", "0", "200", "--backend", "dense", "--quiet",
                "-o", small_disk / "p.npz", cwd=tmp_path)
    assert done.returncode == 2 and "Exception ignored" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert "No space left on device" in line and "p.npz" in line, line
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler"]


FULL_AT_THE_PVD = """\
import errno, os, sys
import slabmodes.io.pvd as pvd
def full(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
pvd.write = full
from slabmodes.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_export_failing_halfway_leaves_no_partial_set(tmp_path):
    script = tmp_path / "full.py"
    script.write_text(FULL_AT_THE_PVD, encoding="utf-8")
    done = subprocess.run([sys.executable, str(script), "export", "--layers", "6", "--k", "0.3", "0.1", "--frequency",
                           "100", "--backend", "dense", "--format", "vtu", "pvd", "--save-modes", "modes.npz",
                           "--output", "meshes", "--name", "m", "--quiet"], cwd=tmp_path, env=ENV,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "No space left on device" in done.stderr, done.stderr
    assert not (tmp_path / "modes.npz").exists() and not list((tmp_path / "meshes").glob("*"))


def test_full_cache_folder_is_one_warning_and_the_run_succeeds(tmp_path, small_disk):
    """Before: ``Exception ignored in ZipFile.__del__`` tracebacks on a successful run with a full cache folder."""
    (small_disk / "filler").write_bytes(b"\0" * 90_000)
    done = _cli("run", _scene(tmp_path), "--output", "out", "--cache-dir", small_disk / "cache", "--quiet",
                cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("slabmodes: warning: cache folder") and "No space left on device" in line, line
    assert not list((small_disk / "cache").rglob(".*.partial-*"))


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_cache_write_removes_a_dead_writers_temporary_file(tmp_path):
    cache = KPointCache(tmp_path, "1" * 64)
    cache.folder.mkdir(parents=True)
    (cache.folder / f".0123abcd.npz.partial-{_dead_pid()}-xyz.npz").write_bytes(b"half a record")
    cache.store([0.0, 0.0], {"frequencies_hz": np.array([1.0]), "certified_count": np.int64(1)})
    assert [p.name for p in cache.folder.iterdir() if p.name.startswith(".")] == []
    assert cache.load([0.0, 0.0], weights=None, vectors=False)["certified_count"] == 1


def test_stale_staging_of_a_killed_run_is_removed_by_the_next(tmp_path):
    scene = _scene(tmp_path)
    dead = subprocess.Popen(["true"])
    dead.wait()
    out = tmp_path / "out"
    # What kills left: staging folders of the current and the old naming, a staged result file.
    for name in (f".out.partial-{dead.pid}-abcd", ".out.partial-x1y2z3"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "bands.npz").write_bytes(b"half")
    assert _cli("run", scene, "--output", out, "--no-cache", "--quiet", cwd=tmp_path).returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["faults.toml", "out"]
    stale = tmp_path / f".p.npz.partial-{dead.pid}-wxyz.npz"
    stale.write_bytes(b"half")
    assert _cli("path", "--layers", "6", "--points", "2", "--window", "50", "150", "--backend", "dense", "--quiet",
                "-o", tmp_path / "p.npz", cwd=tmp_path).returncode == 0
    assert not stale.exists() and (tmp_path / "p.npz").is_file()
    # A killed export's frame staging beside the .pvd.
    (tmp_path / "meshes").mkdir()
    frames = tmp_path / "meshes" / f".m_frames.partial-{dead.pid}-qrst"
    frames.mkdir()
    assert _cli("export", "--layers", "6", "--k", "0.3", "0.1", "--frequency", "100", "--backend", "dense",
                "--format", "pvd", "--frames", "2", "--output", "meshes", "--name", "m", "--quiet",
                cwd=tmp_path).returncode == 0
    assert sorted(p.name for p in (tmp_path / "meshes").iterdir()) == ["m.pvd", "m_frames"]


KILL_BETWEEN_RENAMES = """\
import os, signal, sys
from slabmodes.scene import _output
_output.exchange = lambda a, b: False             # the two-rename swap (no renameat2)
_output._between_renames = lambda: os.kill(os.getpid(), signal.SIGKILL)
from slabmodes.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_kill_between_the_two_renames_of_the_swap_is_finished_by_the_next_run(tmp_path):
    scene_a, scene_b = _scene(tmp_path, "a"), _scene(tmp_path, "b", n_k=4)
    out = tmp_path / "out"
    assert _cli("run", scene_a, "--output", out, "--no-cache", "--quiet", cwd=tmp_path).returncode == 0
    script = tmp_path / "kill.py"
    script.write_text(KILL_BETWEEN_RENAMES, encoding="utf-8")
    done = subprocess.run([sys.executable, str(script), "run", str(scene_b), "--output", str(out), "--overwrite",
                           "--no-cache", "--quiet"], cwd=tmp_path, env=ENV, capture_output=True, timeout=120)
    assert done.returncode == -signal.SIGKILL
    assert not out.exists()  # the window the issue describes: only hidden copies are left
    assert _output.recover(out) == "finished"  # what the next run does first, holding the lock
    assert len(_arrays(out / "bands.npz")["k_pi_over_a"]) == 4  # scene b's outputs, complete
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "a.toml", "b.toml", "kill.py", "out"]
    # The killed run's lock file (no longer locked: its process is gone) goes with the next run.
    assert _cli("run", scene_b, "--output", out, "--no-cache", "--quiet", cwd=tmp_path).returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml", "b.toml", "kill.py", "out"]


def test_swap_restores_the_old_folder_when_no_complete_staging_is_left(tmp_path):
    out = tmp_path / "out"
    old = tmp_path / ".out.old-123"
    old.mkdir()
    (old / _output.MARKER).write_text("x\n")
    (tmp_path / ".out.partial-123-abc").mkdir()  # killed before its marker: incomplete
    assert _output.recover(out) == "restored"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


# ----------------------------------------------------------------------------- 7. concurrent writers
HOLD_LOCK = """\
import sys, time
from slabmodes.io._atomic import FileLock
lock = FileLock(sys.argv[1], "x").acquire()
print("locked", flush=True)
time.sleep(60)
"""


def test_second_run_into_a_locked_folder_is_refused(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(tmp_path / ".out.lock")], env=ENV,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        done = _cli("run", _scene(tmp_path), "--output", tmp_path / "out", "--no-cache", cwd=tmp_path)
        assert done.returncode == 2
        (line,) = done.stderr.strip().splitlines()
        assert "being written by another slabmodes process" in line and f"pid {holder.pid}" in line
        assert not (tmp_path / "out").exists()
    finally:
        holder.kill()
        holder.wait()
    # The kernel drops the lock of a killed holder: the next run goes ahead.
    assert _cli("run", _scene(tmp_path), "--output", tmp_path / "out", "--no-cache", "--quiet",
                cwd=tmp_path).returncode == 0
    assert not (tmp_path / ".out.lock").exists()


def test_two_scenes_started_together_into_one_folder(tmp_path):
    """Both started at once: one writes, the other is refused (before: both exit 0, one's files lost)."""
    a, b = _scene(tmp_path, "a", n_k=30), _scene(tmp_path, "b", n_k=30)
    procs = [subprocess.Popen([*CLI, "run", str(s), "--output", "out", "--no-cache", "--quiet"], cwd=tmp_path,
                              env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for s in (a, b)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    if codes == [0, 0]:
        pytest.skip("the runs did not overlap (one finished before the other started)")
    assert codes == [0, 2]
    assert any("being written by another" in err or "holds the outputs of another scene" in err for _, err in results)


def test_file_lock_in_process():
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        first = FileLock(Path(d) / "x.lock", "thing").acquire()
        with pytest.raises(OutputBusyError, match="thing is being written"):
            FileLock(Path(d) / "x.lock", "thing").acquire()
        first.release()
        FileLock(Path(d) / "x.lock", "thing").acquire().release()


# ----------------------------------------------------------------------------- 8. permissions
def test_outputs_get_the_umask(tmp_path):
    scene = _scene(tmp_path)
    code = ("import os, sys\nos.umask(0o022)\nfrom slabmodes.cli import main\nsys.exit(main(sys.argv[1:]))\n")
    for args in (["run", str(scene), "--output", "out", "--no-cache", "--quiet"],
                 ["path", "--layers", "6", "--points", "2", "--window", "50", "150", "--quiet", "-o", "p.npz"]):
        done = subprocess.run([sys.executable, "-c", code, *args], cwd=tmp_path, env=ENV, capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 0, done.stderr
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == 0o755
    assert stat.S_IMODE((tmp_path / "out" / "bands.npz").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "p.npz").stat().st_mode) == 0o644


# ----------------------------------------------------------------------------- issue 14 item 4: run twice
def test_scene_reruns_into_its_own_folder_and_needs_overwrite_for_another(tmp_path):
    a, b = _scene(tmp_path, "a"), _scene(tmp_path, "b", n_k=4)
    for _ in range(2):
        done = _cli("run", a, "--output", "out", "--no-cache", "--quiet", cwd=tmp_path)
        assert done.returncode == 0, done.stderr
    done = _cli("run", b, "--output", "out", "--no-cache", "--quiet", cwd=tmp_path)
    assert done.returncode == 2 and "--overwrite" in done.stderr and "another scene" in done.stderr
    assert _cli("run", b, "--output", "out", "--overwrite", "--no-cache", "--quiet", cwd=tmp_path).returncode == 0
    assert len(_arrays(tmp_path / "out" / "bands.npz")["k_pi_over_a"]) == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml", "b.toml", "out"]


def test_folder_no_scene_wrote_is_never_replaced(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    with pytest.raises(OutputError, match="not written by slabmodes run"):
        _output.prepare_output(home, overwrite=True, owner="anything")
    assert [p.name for p in home.iterdir()] == ["thesis.tex"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home"]


# ----------------------------------------------------------------------------- soak (short; the slow one is long)
def test_soak_random_kills_and_corruptions_give_the_uninterrupted_result(tmp_path):
    """Kill `run` at random moments and damage random cache records; every completed output equals the reference."""
    report = _soak.soak(tmp_path, rounds=8, seed=19, budget_s=35.0)
    assert report["completed"] >= 1 and report["mismatches"] == 0, report
    assert report["leftovers"] == [], report


@pytest.mark.slow
def test_long_soak_of_random_slabs(tmp_path):
    """The long soak of issue 19: 200 random slab scenes, 3 kill/damage rounds each (about an hour here)."""
    report = _soak.soak(tmp_path, slabs=200, rounds=3, seed=19, budget_s=3600.0)
    assert report["completed"] >= report["slabs"] and report["mismatches"] == 0, report
    assert report["leftovers"] == [] and report["failures"] == [], report

"""Planted and hostile files (issue 31.1, 31.2, 31.5): nothing executes from the cache, no lock or staging
name is followed through a link, scene names stay inside the output folder, a rerun keeps the user's files,
and a full disk leaves the previous state, one line naming the file and no lock or staging behind."""
from __future__ import annotations

import contextlib
import errno
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from slabmodes.errors import CacheWarning, OutputError
from slabmodes.io import _atomic
from slabmodes.io._atomic import FileLock, atomic_file, output_set, write_bytes
from slabmodes.io._cache import RecordStore
from slabmodes.scene import load_scene, run_scene

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
SCENE = """\
[scene]
name = "{name}"

[solver]
backend = "dense"

[slab]
layers = 6
top = "free"
bottom = "fixed"

[window]
f_min_khz = 0.0
f_max_khz = 200.0

[k]
path = "G-X"
n_points = 4

[outputs.result]
file = "bands.npz"
{extra}"""


def _scene(folder: Path, name="hostile", extra="") -> Path:
    path = folder / f"{name.replace('/', '_')}.toml"
    path.write_text(SCENE.format(name=name, extra=extra), encoding="utf-8")
    return path


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "slabmodes.cli", *map(str, args)], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=300)


def _arrays(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k != "metadata_json"}


def _hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


class _Planted:
    """Unpickling this runs a command: what a planted cache record would do."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


# ----------------------------------------------------------------------------- 31.1 nothing runs from the cache
@pytest.mark.parametrize("how", ["pickle", "object-array npz"])
def test_planted_record_does_not_execute_and_is_recomputed(tmp_path, how):
    cache = tmp_path / "cache"
    scene = load_scene(str(_scene(tmp_path)))
    first = run_scene(scene, tmp_path / "a", cache_dir=cache)
    records = sorted(cache.rglob("*.npz"))
    assert first.solved == len(records) == 4
    marker = tmp_path / "pwned"
    for victim in records:
        if how == "pickle":
            victim.write_bytes(pickle.dumps(_Planted(marker)))
        else:
            np.savez(victim, frequencies_hz=np.array([_Planted(marker)], dtype=object), certified_count=np.int64(1))
    with pytest.warns(CacheWarning, match="discarded an unreadable cache record") as caught:
        second = run_scene(scene, tmp_path / "b", cache_dir=cache)
    assert not marker.exists()
    assert (second.solved, second.cached) == (4, 0)
    assert all(str(w.message).count(str(cache)) == 1 for w in caught)  # each names its file
    a, b = _arrays(tmp_path / "a" / "bands.npz"), _arrays(tmp_path / "b" / "bands.npz")
    assert sorted(a) == sorted(b) and all(np.array_equal(a[k], b[k]) for k in a)


def test_record_copied_to_another_key_is_damaged(tmp_path):
    store = RecordStore(tmp_path, "test", {"model": 1})
    store.store(["a"], {"x": np.arange(3.0)})
    store.path(["a"]).rename(store.path(["b"]))
    with pytest.warns(CacheWarning, match="another key"):
        assert store.load(["b"]) is None
    assert not store.path(["b"]).exists()


def test_record_with_changed_numbers_fails_its_digest(tmp_path):
    store = RecordStore(tmp_path, "test", {"model": 1})
    store.store(["a"], {"x": np.arange(3.0)})
    path = store.path(["a"])
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["x"] = arrays["x"] + 1.0  # a rewritten archive: valid ZIP, valid CRCs, wrong numbers
    np.savez(path, **arrays)
    with pytest.warns(CacheWarning, match="checksum mismatch"):
        assert store.load(["a"]) is None


def test_cache_refuses_to_store_objects(tmp_path):
    store = RecordStore(tmp_path, "test", {})
    with pytest.raises(ValueError, match="numbers and strings only"):
        store.store(["a"], {"x": np.array([object()], dtype=object)})


# ----------------------------------------------------------------------------- 31.2 locks and staging
def test_planted_symlink_lock_is_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / ".out.lock").symlink_to(victim)
    scene = load_scene(str(_scene(tmp_path)))
    with pytest.raises(OutputError, match="symbolic link"):
        run_scene(scene, tmp_path / "out", cache_dir=None)
    assert victim.read_text() == "precious\n"
    assert not (tmp_path / "out").exists()


def test_planted_hard_link_lock_is_not_written(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    os.link(victim, tmp_path / ".out.lock")
    with pytest.raises(OutputError, match="2 links"):
        FileLock(tmp_path / ".out.lock", "output folder out").acquire()
    assert victim.read_text() == "precious\n"


def test_lock_of_another_user_is_refused(tmp_path):
    lock = tmp_path / ".out.lock"
    lock.write_text("")
    if os.geteuid() == 0:
        os.chown(lock, 65534, 65534)
    else:  # only root can give a file away: check the rule through the same fstat
        pytest.skip("needs root to plant a file of another user")
    with pytest.raises(OutputError, match="another user"):
        FileLock(lock, "output folder out").acquire()


def test_failed_lock_leaves_no_lock_file(tmp_path, monkeypatch):
    import fcntl

    def refuse(fd, how):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", refuse)
    with pytest.raises(OutputError, match="No locks available"):
        FileLock(tmp_path / ".out.lock", "output folder out").acquire()
    assert list(tmp_path.iterdir()) == []


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_planted_staging_links_are_unlinked_not_followed(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("mine")
    (tmp_path / f".out.partial-{_dead_pid()}-xyz").symlink_to(elsewhere)
    (tmp_path / ".out.old-1").symlink_to(elsewhere)
    run_scene(load_scene(str(_scene(tmp_path))), tmp_path / "out", cache_dir=None)
    assert (elsewhere / "keep.txt").read_text() == "mine"
    assert _hidden(tmp_path) == []


def test_symlinked_output_folder_is_written_where_it_points(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "out").symlink_to(real)
    scene = load_scene(str(_scene(tmp_path)))
    for _ in range(2):  # a first run and a rerun
        run_scene(scene, tmp_path / "out", cache_dir=None)
    assert (tmp_path / "out").is_symlink() and (real / "bands.npz").is_file()
    assert _hidden(tmp_path) == []


@pytest.mark.parametrize("name", ["../../x", "/tmp/slabmodes-absolute-name", "a/b", ".."])
def test_scene_name_that_is_not_one_folder_name_is_refused(tmp_path, name):
    work = tmp_path / "deep" / "work"
    work.mkdir(parents=True)
    scene = _scene(work, name=name)
    done = _cli("run", scene, "--no-cache", cwd=work)
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith(f"slabmodes: error: scene name {name!r}"), line
    assert sorted(p.name for p in work.iterdir()) == [scene.name]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deep"]
    assert not Path("/tmp/slabmodes-absolute-name").exists()


def test_rerun_keeps_the_users_files(tmp_path):
    scene = load_scene(str(_scene(tmp_path)))
    out = tmp_path / "out"
    run_scene(scene, out, cache_dir=None)
    (out / "notes.txt").write_text("my notes")
    (out / "mydata").mkdir()
    (out / "mydata" / "x.csv").write_text("1,2")
    run_scene(scene, out, cache_dir=None)
    assert (out / "notes.txt").read_text() == "my notes" and (out / "mydata" / "x.csv").read_text() == "1,2"
    assert sorted(p.name for p in out.iterdir()) == [".slabmodes-scene", "bands.npz", "mydata", "notes.txt"]
    assert _hidden(tmp_path) == []


def test_rerun_that_would_replace_a_users_file_needs_overwrite(tmp_path):
    out = tmp_path / "out"
    run_scene(load_scene(str(_scene(tmp_path))), out, cache_dir=None)
    (out / "bands.png").write_text("the user's picture")
    with_plot = load_scene(str(_scene(tmp_path, extra='\n[outputs.band_plot]\nfile = "bands.png"\n')))
    with pytest.raises(OutputError, match="'bands.png', which no slabmodes run wrote"):
        run_scene(with_plot, out, cache_dir=None)
    assert (out / "bands.png").read_text() == "the user's picture"
    assert _hidden(tmp_path) == []
    run_scene(with_plot, out, overwrite=True, cache_dir=None)
    assert (out / "bands.png").read_bytes()[:4] == b"\x89PNG"


def test_users_files_survive_an_interrupt_between_the_swap_and_the_move(tmp_path, monkeypatch):
    from slabmodes.scene import _output

    scene = load_scene(str(_scene(tmp_path)))
    out = tmp_path / "out"
    run_scene(scene, out, cache_dir=None)
    (out / "notes.txt").write_text("my notes")

    carry = _output._carry_user_entries

    def interrupted(previous, final, names):
        monkeypatch.setattr(_output, "_carry_user_entries", carry)
        raise KeyboardInterrupt  # Ctrl-C right after the swap: the previous folder still holds notes.txt

    monkeypatch.setattr(_output, "_carry_user_entries", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene, out, cache_dir=None)
    assert (out / "notes.txt").read_text() == "my notes"  # moved across by the clean-up of the failed run
    assert _hidden(tmp_path) == []


def test_users_files_survive_a_kill_between_the_swap_and_the_move(tmp_path):
    from slabmodes.scene import _output

    out = tmp_path / "out"
    run_scene(load_scene(str(_scene(tmp_path))), out, cache_dir=None)
    # What SIGKILL right after the swap leaves: the previous folder (its marker lists its products) beside.
    previous = tmp_path / f".out.partial-{_dead_pid()}-abc"
    previous.mkdir()
    (previous / "notes.txt").write_text("my notes")
    (previous / "bands.npz").write_text("old product")
    (previous / _output.MARKER).write_text("someone\nproducts:\nbands.npz\n")
    run_scene(load_scene(str(_scene(tmp_path))), out, cache_dir=None)  # the next run repairs it
    assert (out / "notes.txt").read_text() == "my notes" and (out / "bands.npz").read_bytes()[:2] == b"PK"
    assert _hidden(tmp_path) == []


# ----------------------------------------------------------------------------- 31.5 full disk
@contextlib.contextmanager
def _small_disk(where: Path, size="256k"):
    where.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def _fill(folder: Path) -> None:
    with contextlib.suppress(OSError), open(folder / "filler", "wb") as fh:
        while True:
            fh.write(b"\0" * 4096)
            fh.flush()


def test_full_disk_rerun_leaves_the_previous_folder_one_line_no_lock(tmp_path):
    with _small_disk(tmp_path / "disk", "2m") as disk:
        first = _scene(tmp_path)
        assert _cli("run", first, "--output", disk / "out", "--no-cache", "--quiet", cwd=tmp_path).returncode == 0
        before = {p.name: p.read_bytes() for p in (disk / "out").iterdir()}
        _fill(disk)
        bigger = _scene(tmp_path, extra='\n[outputs.band_plot]\nfile = "bands.png"\n')
        done = _cli("run", bigger, "--output", disk / "out", "--no-cache", "--quiet", "--overwrite", cwd=tmp_path)
        assert done.returncode == 2
        (line,) = done.stderr.strip().splitlines()
        assert line.startswith("slabmodes: error: cannot write") and str(disk / "out") in line, line
        assert {p.name: p.read_bytes() for p in (disk / "out").iterdir()} == before
        assert _hidden(disk) == []


def test_full_disk_plot_leaves_neither_file_of_the_set(tmp_path):
    result = tmp_path / "bands.npz"
    assert _cli("path", "--layers", "6", "--points", "5", "--window", "0", "200", "--backend", "dense",
                "-o", result, cwd=tmp_path).returncode == 0
    with _small_disk(tmp_path / "disk", "256k") as disk:
        (disk / "b.png").write_bytes(b"old png")
        _fill(disk)
        done = _cli("plot", result, "-o", disk / "b.png", disk / "b.pdf", "--overwrite", "--quiet", cwd=tmp_path)
        assert done.returncode == 2
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1, done.stderr
        (line,) = lines
        assert line.startswith("slabmodes: error: cannot write '") and "No space left on device" in line, line
        assert (disk / "b.png").read_bytes() == b"old png" and not (disk / "b.pdf").exists()
        assert sorted(p.name for p in disk.iterdir()) == ["b.png", "filler"]


def test_output_set_is_all_or_nothing(tmp_path):
    (tmp_path / "a.txt").write_text("old a")

    with pytest.raises(OutputError, match=r"cannot write '.*b\.txt': \[Errno 28\]"):
        with output_set():
            write_bytes(tmp_path / "a.txt", b"new a")
            with atomic_file(tmp_path / "b.txt") as tmp:
                raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
    assert (tmp_path / "a.txt").read_text() == "old a" and not (tmp_path / "b.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    with output_set():
        write_bytes(tmp_path / "a.txt", b"new a")
        write_bytes(tmp_path / "b.txt", b"new b")
        assert (tmp_path / "a.txt").read_text() == "old a"  # held back until the set is complete
    assert (tmp_path / "a.txt").read_text() == "new a" and (tmp_path / "b.txt").read_text() == "new b"


def test_error_raised_while_handling_a_full_disk_names_the_file(tmp_path):
    import zlib

    with pytest.raises(OutputError, match=r"cannot write '.*b\.pdf': \[Errno 28\] No space left on device"):
        with atomic_file(tmp_path / "b.pdf"):
            try:
                raise OSError(errno.ENOSPC, "No space left on device")
            except OSError:
                raise zlib.error("Error -2 while flushing: inconsistent stream state") from None
    assert list(tmp_path.iterdir()) == []
    assert _atomic._os_error_of(ValueError("x")) is None


def test_export_failing_at_the_pvd_leaves_the_previous_set(tmp_path):
    """A rerun that fails at its last file (a full disk at the .pvd) leaves the earlier export's files as they were."""
    args = ["export", "--layers", "6", "--k", "0.3", "0.1", "--frequency", "100", "--backend", "dense",
            "--format", "vtu", "pvd", "--save-modes", "modes.npz", "--output", "meshes", "--name", "m", "--quiet"]
    assert _cli(*args, cwd=tmp_path).returncode == 0
    before = {p.name: p.read_bytes() for p in sorted(tmp_path.rglob("*")) if p.is_file()}
    script = tmp_path / "full.py"
    script.write_text("import errno, os, sys\nimport slabmodes.io.pvd as pvd\n"
                      "def full(*args, **kwargs):\n    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))\n"
                      "pvd.write = full\nfrom slabmodes.cli import main\nsys.exit(main(sys.argv[1:]))\n")
    before[script.name] = script.read_bytes()
    done = subprocess.run([sys.executable, str(script), *args, "--overwrite", "--frequency", "120"], cwd=tmp_path,
                          env=ENV, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "No space left on device" in done.stderr, done.stderr
    assert {p.name: p.read_bytes() for p in sorted(tmp_path.rglob("*")) if p.is_file()} == before

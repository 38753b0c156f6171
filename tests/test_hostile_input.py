"""Hostile input (issue 31 items 3, 4, 6; issue 29 item 2): huge sizes, conflicting or idle options, typos.

Every case must end with exit code 2, exactly one line on stderr naming the input,
no traceback, and nothing written in the working folder (compared before and
after).  Huge sizes are refused by their estimate (``slabmodes._limits``) before
any allocation, so each case takes milliseconds: the commands run in-process
through :func:`slabmodes.cli.main`.  Scenes are validated with ``run --check``,
which computes nothing even if a check were missing.
"""
from __future__ import annotations

import io
import os
from pathlib import Path

import pytest

from slabmodes import cli

from _refusal import A_FILE, assert_refused, prepare_workdir

EXPORT = ["export", "--layers", "6", "--k", "1.9", "0", "--frequency", "141"]
SWEEP = ["sweep", "--vary", "bridge_radius", "0.02", "0.12", "3", "--k", "1.9", "0"]
PATH = ["path", "--layers", "6", "--window", "138", "146"]


def case(argv, needle, id=None):
    return pytest.param(argv, needle, id=id or " ".join(argv)[:90])


SIZES = [  # issue 31.3: every size a user can type, refused before the work with its estimate and limit
    case(["sweep", "--vary", "bridge_radius", "0.02", "0.12", "1000000000", "--k", "1.9", "0"], "1000000000"),
    case(["sweep", "--vary", "bridge_radius", "0.02", "0.12", "1e9", "--k", "1.9", "0"], "1000000000"),
    case(["sweep", "--vary", "bridge_radius", "0.02", "0.12", "100000", "--vary", "poisson_ratio", "0.1", "0.3",
          "100000", "--k", "1.9", "0"], "100000"),
    case(["sweep", "--vary", "bridge_radius", "0.02", "0.12", "2000000", "--k", "1.9", "0"], "would take"),
    case([*EXPORT, "--format", "pvd", "--frames", "10000000"], "--frames 10000000"),
    case([*EXPORT, "--format", "png", "--window-size", "100000", "100000"], "--window-size 100000 100000"),
    case([*EXPORT, "--format", "png", "--window-size", "20000", "100"], "16384"),
    case([*EXPORT, "--format", "vtu", "--cells", "100000", "100000"], "--cells 100000 100000"),
    case([*PATH, "--points", "1e9"], "--points 1000000000"),
    case([*PATH, "--points", "1000000000"], "--points 1000000000"),
    case(["path", "--layers", "100000", "--window", "138", "146", "--points", "1000000"], "would take"),
    case(["spectral", "--nf", "1e9"], "--nf 1000000000"),
    case(["spectral", "--points", "100000", "--nf", "100000"], "--points 100000 x --nf 100000"),
    case(["spectral", "--points", "1e9"], "--points 1000000000"),
    case(["spectral", "--k", "1.9", "0", "--nf", "1000000000"], "--nf 1000000000"),
    case(["spectral", "--frequency", "141", "--slab-layers", "100000"], "--slab-layers 100000"),
    case(["spectral", "--frequency", "141", "--grid", "100000"], "--grid 100000"),
    case(["drive", "--length", "10000000", "--frequency", "141"], "--length 10000000"),
    case(["export", "--layers", "1e9", "--k", "1.9", "0", "--frequency", "141", "--format", "vtu"], "--layers 1000000000"),
    case(["path", "--layers", "1e9", "--window", "138", "146", "--points", "3"], "1000000000-layer"),
    case(["drive", "--layers", "1e9", "--frequency", "141"], "--layers 1000000000"),
    case(["drive", "--layers", "100000", "--length", "100000", "--frequency", "141"], "--layers 100000"),
    case(["nodal", "--spacing", "1e-6"], "--spacing 1e-06"),
    case(["nodal", "--spacing", "1e-4", "--planes-only"], "--spacing 0.0001"),
    case(["plot", "--layers", "6", "--points", "1e9"], "--points 1000000000"),
    case(["slab", "--layers", "1e9", "--k", "1.9", "0"], "1e+09-layer"),
    case(["plot", "--bulk", "--dpi", "100000"], "--dpi 100000"),
    case(["plot", "--layers", "4", "--points", "3", "--dpi", "100000"], "--dpi 100000"),
    case(["plot", "--bulk", "--dpi", "50000"], "--dpi 50000"),
]

CONFLICTS = [  # issue 31.4: options that conflict or do nothing are errors naming both
    case([*EXPORT, "--format", "vtu", "--surface", "top", "bottom"], "top and bottom"),
    case([*EXPORT, "--format", "vtu", "--surface", "110", "111"], "110 and 111"),
    case([*EXPORT, "--format", "vtu", "--surface", "110", "--surface", "111"], "110 and 111"),
    case([*EXPORT, "--format", "vtu", "--surface", "top", "--surface", "bottom"], "top and bottom"),
    case(["spectral", "--frequency", "141", "--path", "G-X"], "--frequency and --path"),
    case(["spectral", "--frequency", "141", "--points", "5"], "--frequency and --points"),
    case(["spectral", "--frequency", "141", "--poles"], "--frequency and --poles"),
    case(["spectral", "--frequency", "141", "--nf", "11"], "--frequency and --nf"),
    case(["spectral", "--frequency", "141", "--window", "100", "150"], "--frequency and --window"),
    case(["spectral", "--frequency", "141", "--k", "1.9", "0"], "--k and --frequency"),
    case(["spectral", "--k", "1.9", "0", "--points", "5"], "--k and --points"),
    case(["spectral", "--k", "1.9", "0", "--path", "G-X"], "--k and --path"),
    case(["spectral", "--grid", "5"], "--grid has no effect without --frequency"),
    case(["spectral", "--slab-layers", "10"], "--slab-layers has no effect without --frequency"),
    case(["spectral", "--ring-window-khz", "5"], "--ring-window-khz has no effect without --frequency"),
    case(["spectral", "--frequency", "1e300"], "1e+300"),
    case(["spectral", "--frequency", "5000"], "above every bulk band"),
    case([*PATH, "--points", "3", "--overwrite"], "--overwrite has no effect without --output"),
    case([*PATH, "--points", "3", "--no-weights", "--surface-layers", "2"], "--no-weights and --surface-layers"),
    case([*SWEEP, "--overwrite"], "--overwrite has no effect without --output or --plot"),
    case(["drive", "--frequency", "141", "--overwrite"], "--overwrite has no effect without --output"),
    case(["nodal", "--overwrite"], "--overwrite has no effect without --output"),
    case(["nodal", "--no-render"], "--no-render has no effect without --output"),
    case(["run", "quick", "--cache-dir", "c", "--no-cache"], "--cache-dir and --no-cache"),
    case(["run", "--list", "quick"], "--list and SCENE"),
    case(["run", "quick", "--check", "--output", "out"], "--check and --output"),
    case(["plot", "--bulk", "--top", "fixed"], "--top has no effect without --layers"),
    case(["plot", "--bulk", "--points", "31"], "--points has no effect without --layers"),
    case(["plot", "a_file.txt", "--window", "100", "150"], "--window has no effect without --layers"),
    case(["plot", "--bulk", "--save", "b.npz"], "--save has no effect without --layers"),
    case(["export", "--from", "modes.npz", "--k", "1.9", "0", "--frequency", "141", "--format", "vtu"],
         "--from and --k"),
    case(["export", "--from", "modes.npz", "--top", "fixed", "--frequency", "141", "--format", "vtu"],
         "--from and --top"),
    case(["export", "--from", "modes.npz", "--radius", "0.004", "--index", "0", "--format", "vtu"],
         "--from and --radius"),
    case([*EXPORT, "--format", "png", "--depth-layers", "1000000000"], "--depth-layers 1000000000"),
    case([*EXPORT, "--format", "png", "--depth-layers", "7"], "at most 6"),
    case([*EXPORT, "--format", "vtu", "--depth-layers", "3"], "--depth-layers has no effect without --format png"),
    case([*EXPORT, "--format", "vtu", "--frames", "12"], "--frames has no effect without --format pvd"),
    case([*EXPORT, "--format", "vtu", "pvd", "--window-size", "800", "600"], "--window-size has no effect"),
    case([*EXPORT, "--format", "vtu", "--rotations"], "--rotations has no effect without --format png"),
    case(["drive", "--layers", "6", "--length", "300", "--margin", "100", "--aperture", "1e9", "--frequency", "141"],
         "--aperture 1000000000"),
    case(["drive", "--layers", "6", "--length", "300", "--margin", "100", "--aperture", "101", "--frequency", "141"],
         "= 406"),
    case(["drive", "--layers", "6", "--length", "260", "--margin", "100", "--frequency", "141"],
         "--length 260 is too few for --margin 100 and --aperture 40"),
    case([*SWEEP, "--outputs", ""], "--outputs is empty"),
    case([*SWEEP, "--outputs", ",,"], "--outputs is empty"),
    case([*SWEEP, "--gap-above-band", "0"], "--gap-above-band"),
    case([*SWEEP, "--gap-above-band", "6"], "--gap-above-band"),
    case(["design", "--target-frequency", "141", "--vary", "stiffness_scale", "0.5", "2", "--gap-above-band", "0"],
         "--gap-above-band"),
    case(["sweep", "--vary", "bridge_radius", "0.12", "0.02", "3", "--k", "1.9", "0"], "START must be below STOP"),
    case(["sweep", "--vary", "bridge_radius", "0.05", "0.05", "3", "--k", "1.9", "0"], "COUNT 1"),
    case([*EXPORT[:-1], "1e6", "--format", "vtu"], "no mode near"),
    case([*EXPORT[:-1], "500", "--format", "vtu"], "no mode near"),
    case([*PATH, "--points", "3", "-o", "/nonexistent/dir/p.npz"], "/nonexistent/dir"),
    case(["spectral", "--points", "2", "--nf", "3", "-o", "no_such_folder/s.npz"], "does not exist"),
    case([*SWEEP, "-o", "no_such_folder/s.npz"], "no_such_folder"),
    case(["plot", "--bulk", "-o", "no_such_folder/b.png"], "no_such_folder"),
    case(["plot", "--layers", "4", "--points", "3", "--save", "no_such_folder/b.npz"], "no_such_folder"),
]

TYPOS = [  # issue 29.2: a misspelt option gets a did-you-mean in every subcommand
    case(["path", "--layers", "4", "--windw", "130", "150"], "did you mean --window?"),
    case(["slab", "--layers", "4", "--k", "1", "0", "--windw", "1", "2"], "did you mean --window?"),
    case([*EXPORT[:-2], "--frequncy", "141"], "did you mean --frequency?"),
    case([*SWEEP, "--outptus", "gap"], "did you mean --outputs?"),
    case(["spectral", "--nff", "10"], "did you mean --nf?"),
    case(["run", "quick", "--ouput", "x"], "did you mean --output?"),
    case(["plot", "--bulk", "--dpii", "5"], "did you mean --dpi?"),
    case(["nodal", "--spacng", "0.1"], "did you mean --spacing?"),
    case(["drive", "--lenght", "10"], "did you mean --length?"),
    case(["bulk", "--kk", "0", "0", "0"], "did you mean --k?"),
    case(["thickness", "--frequancy", "141"], "did you mean --frequency?"),
    case(["design", "--centr"], "did you mean --centre?"),
    case(["paht", "--layers", "3"], "did you mean 'path'?"),
    case(["--verison"], "did you mean --version?"),
]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.delenv("SLABMODES_MAX_HOURS", raising=False)
    # The memory limit is half of what the machine has now: fixed here, so every case meets the same limit.
    monkeypatch.setattr("slabmodes._limits.available_bytes", lambda: 16e9)
    return prepare_workdir(tmp_path, monkeypatch)


def _check(argv, needles, workdir, capsys):
    line = assert_refused(argv, needles, workdir, capsys)
    assert not Path("/nonexistent").exists()
    return line


@pytest.mark.parametrize("argv,needle", SIZES)
def test_huge_size_refused_before_the_work(argv, needle, workdir, capsys):
    line = _check(argv, needle, workdir, capsys)
    # the estimate and the limit: "needs about X ... above half of the Y available", "would take about X ...
    # above the limit of Y", "writes about X ... above the Y free", or a hard size "... beyond N pixels a side"
    assert ("about" in line and ("available" in line or "limit" in line or "free" in line)) or "beyond" in line


@pytest.mark.parametrize("argv,needle", CONFLICTS)
def test_conflicting_or_idle_option_refused(argv, needle, workdir, capsys):
    _check(argv, needle, workdir, capsys)


@pytest.mark.parametrize("argv,needle", TYPOS)
def test_misspelt_option_gets_did_you_mean(argv, needle, workdir, capsys):
    _check(argv, needle, workdir, capsys)


def test_time_limit_can_be_raised(workdir, capsys, monkeypatch):
    """SLABMODES_MAX_HOURS raises the time limit (the memory limit stays); a bad value is named."""
    from slabmodes import _limits

    with pytest.raises(ValueError, match="would take"):
        _limits.sweep_points([("bridge_radius", 2_000_000)])
    monkeypatch.setenv("SLABMODES_MAX_HOURS", "1000")
    assert _limits.sweep_points([("bridge_radius", 2_000_000)]) == 2_000_000
    monkeypatch.setenv("SLABMODES_MAX_HOURS", "soon")
    _check([*SWEEP[:-2], "1.9", "0"], "SLABMODES_MAX_HOURS", workdir, capsys)


def test_export_png_without_pyvista_refused_before_the_solve(workdir, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pyvista" else real(name, *a))
    _check([*EXPORT, "--format", "vtu", "png", "-o", "renders"], "pyvista", workdir, capsys)
    assert not (workdir / "renders").exists()


@pytest.mark.parametrize("argv", [
    [*PATH, "--points", "3", "-o", "bands.h5"],
    [*SWEEP, "-o", "sweep.h5"],
    ["spectral", "--points", "2", "--nf", "3", "-o", "map.hdf5"],
    ["plot", "--layers", "4", "--points", "3", "--save", "bands.h5"],
    [*EXPORT, "--format", "vtu", "--save-modes", "modes.h5", "-o", "out"],
], ids=["path", "sweep", "spectral", "plot", "export"])
def test_hdf5_output_without_h5py_refused_before_the_work(argv, workdir, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "h5py" else real(name, *a))
    _check(argv, "h5py", workdir, capsys)


def test_nodal_render_without_pyvista_refused_before_the_search(workdir, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pyvista" else real(name, *a))
    _check(["nodal", "--output", "rings"], "--no-render", workdir, capsys)
    assert not (workdir / "rings").exists()


# ----------------------------------------------------------------------------- scenes: the same rules
SLAB_SCENE = """\
[scene]
name = "tiny"

[slab]
layers = 4

[k]
path = "G-X"
n_points = 3

[window]
f_min_khz = 0.0
f_max_khz = 200.0

[solver]
backend = "dense"

[outputs.result]
file = "bands.npz"
"""

SWEEP_SCENE = """\
[scene]
name = "sw"

[sweep]
k_pi_over_a = [1.9, 0.0]
terminations = ["free"]

[[sweep.vary]]
name = "bridge_radius"
start = 0.04
stop = 0.05
count = 2

[outputs.sweep_plot]
file = "sweep.png"
"""

#: (id, base, old text, new text, what the line must name)
SCENE_CASES = [
    ("surface_layers above half the slab", SLAB_SCENE, "[solver]", "[analysis]\nsurface_layers = 50\n\n[solver]",
     ["surface_layers", "50", "4 layers"]),
    ("sweep_plot termination not computed", SWEEP_SCENE, 'file = "sweep.png"', 'file = "sweep.png"\ntermination = "fixed"',
     ["termination", "'fixed'", "sweep.terminations"]),
    ("sweep count 1e9", SWEEP_SCENE, "count = 2", "count = 1000000000", ["1000000000", "sweep.vary"]),
    ("sweep reversed range", SWEEP_SCENE, "stop = 0.05", "stop = 0.01", ["start must be below stop"]),
    ("sweep gap_above_band 0", SWEEP_SCENE, 'terminations = ["free"]', 'terminations = ["free"]\ngap_above_band = 0',
     ["gap_above_band", "1-5"]),
    ("sweep outputs empty", SWEEP_SCENE, 'terminations = ["free"]', 'terminations = ["free"]\noutputs = []',
     ["outputs"]),
    ("k n_points 1e9", SLAB_SCENE, "n_points = 3", "n_points = 1000000000", ["n_points", "1000000000"]),
    ("k density 1e9", SLAB_SCENE, "n_points = 3", "points_per_pi_over_a = 1e9", ["points_per_pi_over_a"]),
    ("two unknown keys", SLAB_SCENE, "layers = 4", "layers = 4\nlayer_count = 4\n[analysis]\nsurface_layer = 2",
     ["2 problems", "layer_count", "surface_layer", "did you mean"]),
    ("unknown key and unknown output", SLAB_SCENE, 'file = "bands.npz"',
     'file = "bands.npz"\nfiel = "x"\n[outputs.band_plots]', ["2 problems", "fiel", "band_plots"]),
    ("two bad values in one table", SLAB_SCENE, "layers = 4", 'layers = -4\ntop = "glue"', ["2 problems", "-4", "glue"]),
    ("response columns huge", SLAB_SCENE, 'file = "bands.npz"',
     'file = "bands.npz"\n[outputs.response]\nfrequencies_khz = [141.0]\ncolumns = 100000000', ["columns", "100000000"]),
    ("spectral map too large", SLAB_SCENE.replace("n_points = 3", "n_points = 100000"), 'file = "bands.npz"',
     'file = "bands.npz"\n[outputs.spectral_map]\nn_frequencies = 20000', ["n_frequencies", "100000 k-points"]),
    ("bad values in two tables", SLAB_SCENE, "layers = 4", "layers = 0\n[analysis]\nsurface_threshold = 2.0",
     ["2 problems", "slab.layers", "analysis.surface_threshold"]),
    ("bad values in three tables", SLAB_SCENE.replace('name = "tiny"', 'name = "tiny"\ndescription = 3'),
     'backend = "dense"', 'backend = "dense"\nthreads = -1\n[model]\nradius_m = -1.0',
     ["3 problems", "threads", "radius_m", "description"]),
    ("bulk density 1e9", "[scene]\nname = \"b\"\n[bulk]\npoints_per_pi_over_a = 1e9\n[outputs.result]\n",
     "[bulk]", "[bulk]", ["points_per_pi_over_a", "bulk k-points"]),
    ("k grid on a thick slab", SLAB_SCENE.replace("layers = 4", "layers = 100000"), 'path = "G-X"\nn_points = 3',
     "[k.grid]\nn = 501", ["k.grid.n", "251001 k-points", "would take"]),
    ("modes cells huge", SLAB_SCENE, 'file = "bands.npz"',
     'file = "bands.npz"\n[outputs.modes]\nk = [1.9, 0.0]\ncells = [100000, 100000]', ["cells", "100000"]),
]


@pytest.mark.parametrize("name,base,old,new,needles", SCENE_CASES, ids=[c[0] for c in SCENE_CASES])
def test_scene_follows_the_command_line_rules(name, base, old, new, needles, workdir, capsys):
    assert old in base
    scene = workdir / "scene.toml"
    scene.write_text(base.replace(old, new, 1))
    _check(["run", str(scene), "--check"], needles, workdir, capsys)


@pytest.mark.parametrize("base", [SLAB_SCENE, SWEEP_SCENE], ids=["slab", "sweep"])
def test_scene_bases_are_valid(base, workdir, capsys):
    scene = workdir / "scene.toml"
    scene.write_text(base)
    assert cli.main(["run", str(scene), "--check"]) == 0, capsys.readouterr().err


# ----------------------------------------------------------------------------- status (issue 29.2)
class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_status_off_a_terminal_says_a_long_stage_runs_without_carriage_returns(monkeypatch):
    import time

    from slabmodes import _status

    monkeypatch.setattr(_status, "FIRST_LINE_S", 0.05)
    monkeypatch.setattr(_status, "HEARTBEAT_S", 0.1)
    log = io.StringIO()
    with _status.Progress("response", 1, True, stream=log) as bar:
        time.sleep(0.3)  # a long stage: its line comes while it runs, not after it
        assert log.getvalue().startswith("response: running, 0/1 after ")
        bar.advance()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and len(lines) >= 3
    assert lines[-1].startswith("response: 1/1 done in ")
    quick = io.StringIO()
    with _status.Progress("draw", 2, True, stream=quick) as bar:
        bar.advance(2)
    assert quick.getvalue().startswith("draw: 2/2 done in ") and len(quick.getvalue().splitlines()) == 1


def test_status_of_a_quick_command_only_when_it_is_slow(monkeypatch):
    import time

    from slabmodes import _status

    quick = io.StringIO()
    with _status.Progress("solve", 1, True, stream=quick, only_if_slow=True) as bar:
        bar.advance()
    assert quick.getvalue() == ""
    monkeypatch.setattr(_status, "FIRST_LINE_S", 0.05)
    slow = _Terminal()
    with _status.Progress("solve", 1, True, stream=slow, only_if_slow=True) as bar:
        time.sleep(0.2)
        bar.advance()
    assert "\r" in slow.getvalue() and slow.getvalue().endswith("\n")


def test_status_on_a_terminal_is_a_bar_and_quiet_is_silent():
    from slabmodes._status import Progress, Stages

    tty = _Terminal()
    with Progress("solve", 3, True, stream=tty) as bar:
        bar.advance(3)
    assert "\r" in tty.getvalue() and "3/3" in tty.getvalue() and tty.getvalue().endswith("\n")
    quiet = _Terminal()
    with Stages(False, stream=quiet) as progress:
        progress("bands", 1, 2)
        progress("states", 2, 2)
    assert quiet.getvalue() == ""
    log = io.StringIO()
    with Stages(True, stream=log) as progress:
        progress("bands", 2, 2)
        progress("states free", 1, 1)
    assert [line.split(":")[0] for line in log.getvalue().splitlines()] == ["bands", "states free"]


def test_batch_progress_is_the_one_reporter():
    """solvers/_batch has no bar of its own (it drew \\r frames into logs)."""
    from slabmodes.solvers import _batch

    assert not hasattr(_batch, "ProgressBar") and _batch.Progress.__module__ == "slabmodes._status"
    from slabmodes.scene._progress import Progress

    assert Progress is _batch.Progress


def test_broken_pipe_ends_quietly(capsys, monkeypatch):
    """``slabmodes ... | head``: the reader left; no '[Errno 32] Broken pipe', exit 141 (128 + SIGPIPE)."""
    import sys

    class Closed(io.StringIO):
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", Closed())
    code = cli.main(["bulk", "--k", "0", "0", "0", "--json"])
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert code == 141 and err == ""


def test_broken_pipe_of_a_real_pipe_subprocess():
    """The console entry point in a real pipe closed by its reader: no traceback, no message, exit 141."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "slabmodes.cli", "run", "--list"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the first line (head -0)
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert err == "" and proc.returncode == 141

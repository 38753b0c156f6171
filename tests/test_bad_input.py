"""Bad-input survey (issue 9): every CLI command and scene key, with bad values.

Each case must end with exit code 2, exactly one line on stderr that names the bad
value (or the key / file it came from), no traceback, and nothing written: the
working folder (the default output place) is compared before and after.

Commands run in-process through :func:`slabmodes.cli.main`.  Cases are kept cheap
(thin slabs, few k-points) so that a command that fails to reject its input still
returns quickly.  A case a command gets wrong is marked ``xfail(strict=True)`` with
the reason, so that it turns into a failure once the command is fixed.

Permissions cannot make a folder unwritable here (the tests may run as root), so
"unwritable output" is a path whose parent is a regular file, or a missing folder
where the command does not create folders.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from slabmodes import cli

from _refusal import A_FILE, assert_refused, prepare_workdir

# Files prepared in the working folder before each case (see ``workdir``): A_FILE, a regular file used where a
# folder is expected (_refusal.prepare_workdir), and GARBAGE_NPZ, not a zip archive.
GARBAGE_NPZ = "garbage.npz"


def xfail(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


def case(argv, needle, *marks, id=None):
    return pytest.param(argv, needle, marks=marks, id=id or " ".join(argv)[:80])


UNDER_FILE = f"{A_FILE}/out"

#: The valid start of each command's cases: a case appends the one bad option (or changes the last).
BULK = ["bulk", "--k", "1", "0", "0"]
SLAB = ["slab", "--layers", "4", "--k", "1", "0"]
EXPORT = ["export", "--layers", "6", "--k", "1.9", "0"]
EXPORT_141 = [*EXPORT, "--frequency", "141"]
EXPORT_VTU = [*EXPORT_141, "--format", "vtu"]
PLOT = ["plot", "--layers", "4", "--points", "3"]
DRIVE_141 = ["drive", "--layers", "6", "--length", "300", "--margin", "100", "--frequency", "141"]
PATH = ["path", "--layers", "4", "--points", "3", "--window", "138", "146"]
THICKNESS = ["thickness", "--k", "1.9", "0", "--frequency", "141"]
SPECTRAL = ["spectral", "--points", "3", "--nf", "11"]
FINITE = ["finite", "--size", "4", "4", "4"]
RIBBON = ["transient", "--size", "20", "2", "6", "--k-y", "0", "--aperture", "4"]

CASES = [
    # ------------------------------------------------------------------ bulk
    case(["bulk", "--k", "nan", "0", "0"], "nan"),
    case(["bulk", "--k", "1", "inf", "0"], "inf"),
    case(["bulk", "--k", "one", "0", "0"], "one"),
    case(["bulk", "--k", "1", "0"], "--k"),
    case([*BULK, "--radius", "-0.005"], "radius"),
    case([*BULK, "--radius", "0"], "radius"),
    case([*BULK, "--density", "0"], "density"),
    case([*BULK, "--density", "nan"], "nan"),
    case([*BULK, "--stiffness", "-1", "1", "1", "1"], "-1"),
    case([*BULK, "--stiffness", "1e8", "1e8", "1", "inf"], "inf"),
    # ------------------------------------------------------------------ slab
    case(["slab", "--layers", "0", "--k", "1", "0"], "0"),
    case(["slab", "--layers", "-3", "--k", "1", "0"], "-3"),
    case(["slab", "--layers", "2.5", "--k", "1", "0"], "2.5"),
    case(["slab", "--layers", "ten", "--k", "1", "0"], "ten"),
    case(["slab", "--layers", "4", "--k", "nan", "0"], "nan"),
    case([*SLAB, "--window", "150", "140"], "150"),
    case([*SLAB, "--window", "140", "140"], "140"),
    case([*SLAB, "--window", "140", "inf"], "inf"),
    # negative window edges are allowed (negative omega^2); -inf in exponent-free form must be named
    case([*SLAB, "--window", "-inf", "140"], "-inf"),
    case([*SLAB, "--surface-layers", "0"], "0"),
    case([*SLAB, "--backend", "magic"], "magic"),
    case([*SLAB, "--top", "glue"], "glue"),
    case([*SLAB, "--radius", "-1"], "radius"),
    # ------------------------------------------------------------------ export
    case(["export", "--layers", "0", "--k", "1.9", "0", "--frequency", "141"], "0"),
    case([*EXPORT, "--frequency", "nan"], "nan"),
    case([*EXPORT, "--frequency", "-141", "--format", "vtu"], "-141"),
    case([*EXPORT, "--index", "-1", "--format", "vtu"], "-1"),
    case([*EXPORT, "--index", "100000", "--format", "vtu"], "100000"),
    case(["export", "--from", "missing.npz", "--frequency", "141", "--format", "vtu"], "missing.npz"),
    case(["export", "--from", GARBAGE_NPZ, "--frequency", "141", "--format", "vtu"], GARBAGE_NPZ),
    case([*EXPORT_VTU, "--output", UNDER_FILE], A_FILE),
    case([*EXPORT_VTU, "--output", A_FILE], A_FILE),
    case([*EXPORT_141, "--format", "stl"], "stl"),
    case([*EXPORT_VTU, "--cells", "0", "3"], "0"),
    case([*EXPORT_141, "--format", "pvd", "--frames", "0"], "0"),
    case([*EXPORT_VTU, "--amplitude", "-1"], "-1"),
    case([*EXPORT_VTU, "--amplitude", "nan"], "nan"),
    case([*EXPORT_VTU, "--half-width", "0"], "0"),
    case([*EXPORT_VTU, "--half-width", "-0.5"], "-0.5"),
    case([*EXPORT_VTU, "--phase", "inf"], "inf"),
    # ------------------------------------------------------------------ plot
    case(["plot", "missing.npz"], "missing.npz"),
    case(["plot", GARBAGE_NPZ], GARBAGE_NPZ),
    case(["plot", "--layers", "0"], "0"),
    case(["plot", "--layers", "4", "--points", "0"], "0"),
    case([*PLOT, "--window", "nan", "100"], "nan"),
    case([*PLOT, "--ylim", "150", "140"], "150"),
    case([*PLOT, "--dpi", "0"], "0"),
    case([*PLOT, "--dpi", "-72"], "-72"),
    case([*PLOT, "--path", "G-Q"], "'Q'"),
    case([*PLOT, "--output", "bands.txt"], "bands.txt"),
    case([*PLOT, "--output", f"{UNDER_FILE}.png"], A_FILE),
    case(["plot", "--bulk", "--output", f"{UNDER_FILE}.png"], A_FILE),
    # ------------------------------------------------------------------ run (command line; scene keys below)
    case(["run", "missing.toml", "--no-cache", "--quiet"], "missing.toml"),
    case(["run", "no-such-builtin-scene", "--no-cache", "--quiet"], "no-such-builtin-scene"),
    case(["run", "quick", "--no-cache", "--quiet", "--output", UNDER_FILE], A_FILE),
    case(["run", "quick", "--no-cache", "--quiet", "--output", A_FILE], A_FILE),
]

# Commands added by other helpers: parsed lazily so that a missing one does not break collection.
LATER_CASES = {
    "drive": [
        case(["drive", "--layers", "0", "--frequency", "141"], "0"),
        case(["drive", "--layers", "6", "--length", "300", "--margin", "100", "--frequency", "nan"], "nan"),
        case(["drive", "--layers", "6", "--length", "300", "--margin", "100", "--frequency", "-141"], "-141"),
        case(["drive", "--layers", "6", "--length", "300", "--margin", "100", "--frequency", "0"], "0"),
        case([*DRIVE_141, "--k", "inf", "0"], "inf"),
        case(["drive", "--layers", "6", "--length", "0", "--frequency", "141"], "0"),
        case(["drive", "--layers", "6", "--length", "100", "--frequency", "141"], "margin"),
        case([*DRIVE_141, "--aperture", "0"], "0"),
        case([*DRIVE_141, "--source-layer", "-1"], "-1"),
        case([*DRIVE_141, "--source-layer", "99"], "99"),
        case(["drive", "--layers", "6", "--length", "300", "--frequency", "141", "--margin", "-5"], "-5"),
        case([*DRIVE_141, "--margin-loss", "-0.1"], "-0.1"),
        case([*DRIVE_141, "--output", UNDER_FILE], A_FILE),
    ],
    "nodal": [
        case(["nodal", "--window", "160", "140"], "160"),
        case(["nodal", "--window", "nan", "160"], "nan"),
        case(["nodal", "--spacing", "0"], "0"),
        case(["nodal", "--spacing", "-0.1"], "-0.1"),
        case(["nodal", "--spacing", "inf"], "inf"),
        # The output folder is only checked after the search: the narrowest window keeps this case cheap.
        case(["nodal", "--planes-only", "--spacing", "0.2", "--window", "149", "150", "--no-render",
              "--output", UNDER_FILE], A_FILE),
    ],
    "path": [
        case(["path", "--layers", "0", "--window", "138", "146"], "0"),
        case(["path", "--layers", "4", "--points", "0", "--window", "138", "146"], "0"),
        case(["path", "--layers", "4", "--points", "3", "--window", "146", "138"], "146"),
        case(["path", "--layers", "4", "--points", "3", "--window", "138", "inf"], "inf"),
        case([*PATH, "--path", "G-Q"], "'Q'"),
        case([*PATH, "--surface-layers", "0"], "0"),
        case([*PATH, "--backend", "magic"], "magic"),
        case([*PATH, "--quiet",
              "--output", "bands.txt"], "bands.txt"),
        case([*PATH, "--quiet",
              "--output", f"{UNDER_FILE}.npz"], A_FILE),
    ],
    "thickness": [
        case(["thickness", "--k", "1.9", "0", "--frequency", "120"], "120 kHz"),
        case(["thickness", "--k", "1.9", "0", "--frequency", "nan"], "nan"),
        case(["thickness", "--k", "1.9", "0", "--frequency", "-141"], "-141"),
        case(["thickness", "--k", "inf", "0", "--frequency", "141"], "inf"),
        case([*THICKNESS, "--rtol", "0"], "0"),
        case([*THICKNESS, "--rtol", "-0.001"], "-0.001"),
        case([*THICKNESS, "--rtol", "1e-20"], "1e-20"),
        case([*THICKNESS, "--rtol", "0.5"], "0.5"),
        case([*THICKNESS, "--calibration", "20", "12"], "(20, 12)"),
        case([*THICKNESS, "--calibration", "0", "12"], "0"),
        case([*THICKNESS, "--top", "glue"], "glue"),
    ],
    "spectral": [
        case(["spectral", "--points", "0"], "0"),
        case(["spectral", "--points", "3", "--nf", "0"], "0"),
        case([*SPECTRAL, "--broadening-khz", "-1"], "-1"),
        case([*SPECTRAL, "--broadening-khz", "nan"], "nan"),
        case([*SPECTRAL, "--window", "160", "60"], "160"),
        case([*SPECTRAL, "--window", "-10", "60"], "-10"),
        case(["spectral", "--k", "nan", "0", "--nf", "11"], "nan"),
        case([*SPECTRAL, "--path", "G-Q"], "'Q'"),
        case([*SPECTRAL, "--termination", "glue"], "glue"),
        case(["spectral", "--points", "2", "--nf", "3", "--window", "140", "141", "--output", f"{UNDER_FILE}"], A_FILE),
    ],
    "sweep": [
        case(["sweep", "--vary", "bridge_radus", "0.04", "0.05", "2", "--k", "1.9", "0"], "'bridge_radus'"),
        case(["sweep", "--vary", "bridge_radius", "-0.04", "0.05", "2", "--k", "1.9", "0"], "-0.04"),
        case(["sweep", "--vary", "youngs_modulus", "0", "1e11", "2", "--k", "1.9", "0"], "youngs_modulus"),
        case(["sweep", "--vary", "bridge_radius", "0.04", "0.05", "0", "--k", "1.9", "0"], "'0'"),
        case(["sweep", "--vary", "bridge_radius", "0.04", "0.05", "two", "--k", "1.9", "0"], "'two'"),
        case(["sweep", "--vary", "poisson_ratio", "0.3", "0.6", "2", "--k", "1.9", "0"], "0.6"),
        case(["sweep", "--vary", "density", "nan", "8e3", "2", "--k", "1.9", "0"], "nan"),
        case(["sweep", "--vary", "density", "7e3", "8e3", "2", "--k", "nan", "0"], "nan"),
        case(["sweep", "--vary", "density", "7e3", "8e3", "2", "--k", "1.9", "0", "--terminations", "free,glue"],
             "glue"),
        case(["sweep", "--vary", "density", "7e3", "8e3", "2", "--k", "1.9", "0", "--outputs", "gap,colour"],
             "colour"),
        case(["sweep", "--vary", "kn", "1e8", "2e8", "2", "--k", "1.9", "0", "--set", "poisson_ratio", "0.3"],
             "not both"),
        case(["sweep", "--vary", "density", "7e3", "8e3", "2", "--k", "1.9", "0", "-o", "s.txt"], "s.txt"),
        case(["sweep", "--vary", "density", "7e3", "8e3", "2", "--k", "1.9", "0", "-o", f"{UNDER_FILE}.npz"], A_FILE),
    ],
    "finite": [
        case(["finite", "--size", "0", "4", "4"], "'0'"),
        case(["finite", "--size", "4", "4", "1"], "n_z"),
        case([*FINITE, "--faces", "front=free"], "front=free"),
        case([*FINITE, "--faces", "top=glue"], "top=glue"),
        case([*FINITE, "--window", "142", "141"], "FMIN"),
        case([*FINITE, "--window", "nan", "141"], "nan"),
        case(["finite", "--size", "4", "3", "4", "--k-y", "0.5"], "n_y"),
        case(["finite", "--size", "4", "2", "4", "--k-y", "0.5", "--faces", "ymin=wall"], "ymin"),
        case([*FINITE, "--vtu", "mode.txt"], "mode.txt"),
        case([*FINITE, "--vtu", f"{UNDER_FILE}/m.vtu"], A_FILE),
    ],
    "design": [
        case(["design", "--target-frequency", "100", "--vary", "stiffness_scale", "2", "1"], "LOW < HIGH"),
        case(["design", "--target-frequency", "-5", "--vary", "stiffness_scale", "0.5", "2"], "-5"),
        case(["design", "--vary", "stiffness_scale", "0.5", "2"], "objective"),
        case(["design", "--target-frequency", "100", "--vary", "stiffnes_scale", "0.5", "2"], "'stiffnes_scale'"),
        case(["design", "--target-frequency", "100", "--vary", "bead_radius", "0", "1e-2"], "bead_radius"),
        case(["design", "--target-frequency", "10", "--vary", "stiffness_scale", "0.9", "1.1", "--no-cache", "--quiet"],
             "not reached"),
    ],
    "transient": [
        case(["transient", "--layers", "6", "--dt-us", "100", "--quiet"], "stability limit"),
        case([*RIBBON, "--source-layer", "9", "--quiet"], "9"),
        case([*RIBBON, "--source-k", "2.5", "--quiet"], "2.5"),
        case(["transient", "--size", "20", "2", "6", "--k-y", "0", "--quiet"], "aperture"),
        case(["transient", "--layers", "6", "--source-k", "1.0", "--quiet"], "source k_x"),
        case(["transient", "--layers", "6", "--duration-ms", "1e9", "--quiet"], "GB"),
        case(["transient", "--layers", "6", "--duration-ms", "0"], "'0'"),
        case([*RIBBON, "--record-layer", "7", "--quiet"], "7"),
        case([*RIBBON, "-o", f"{UNDER_FILE}/r.npz"], A_FILE),
    ],
}

SURVEYED = {"bulk", "slab", "export", "plot", "run", *LATER_CASES}

# A small scene (4 layers, 3 k-points, dense): a bad key that slips through still finishes fast.
BASE_SCENE = """\
[scene]
name = "tiny"

[model]
radius_m = 5e-3
density_kg_m3 = 7.7e3

[slab]
layers = 4
top = "free"
bottom = "free"

[k]
path = "Γ̄-X̄"
n_points = 3

[window]
f_min_khz = 0.0
f_max_khz = 200.0

[solver]
backend = "dense"

[outputs.band_plot]
file = "bands.png"

[outputs.result]
file = "bands.npz"
"""

#: (description, old text, new text, substring the error must contain)
SCENE_EDITS = [
    ("layers negative", "layers = 4", "layers = -4", "-4"),
    ("layers zero", "layers = 4", "layers = 0", "layers"),
    ("layers wrong type", "layers = 4", 'layers = "four"', "four"),
    ("layers float", "layers = 4", "layers = 4.5", "4.5"),
    ("layers nan", "layers = 4", "layers = nan", "nan"),
    ("radius negative", "radius_m = 5e-3", "radius_m = -5e-3", "radius_m"),
    ("radius zero", "radius_m = 5e-3", "radius_m = 0.0", "radius_m"),
    ("radius inf", "radius_m = 5e-3", "radius_m = inf", "inf"),
    ("density nan", "density_kg_m3 = 7.7e3", "density_kg_m3 = nan", "nan"),
    ("density wrong type", "density_kg_m3 = 7.7e3", "density_kg_m3 = [7.7e3]", "density_kg_m3"),
    ("termination unknown", 'top = "free"', 'top = "glue"', "glue"),
    ("termination wrong type", 'top = "free"', "top = 1", "top"),
    ("n_points one", "n_points = 3", "n_points = 1", "n_points"),
    ("n_points negative", "n_points = 3", "n_points = -3", "-3"),
    ("path unknown", 'path = "Γ̄-X̄"', 'path = "G-Q"', "'Q'"),
    ("window inf", "f_max_khz = 200.0", "f_max_khz = inf", "inf"),
    ("window nan", "f_min_khz = 0.0", "f_min_khz = nan", "nan"),
    ("window reversed", "f_max_khz = 200.0", "f_max_khz = -10.0", "f_max_khz"),
    ("window wrong type", "f_max_khz = 200.0", 'f_max_khz = "200"', "f_max_khz"),
    ("backend unknown", 'backend = "dense"', 'backend = "magic"', "magic"),
    ("plot file extension", 'file = "bands.png"', 'file = "bands.txt"', "bands.txt"),
    ("result file extension", 'file = "bands.npz"', 'file = "bands.csv"', "bands.csv"),
    ("result file absolute", 'file = "bands.npz"', 'file = "/etc/bands.npz"', "/etc/bands.npz"),
    ("result file escapes", 'file = "bands.npz"', 'file = "../bands.npz"', "../bands.npz"),
    ("stiffness K_N negative", "density_kg_m3 = 7.7e3", "density_kg_m3 = 7.7e3\n[model.stiffness]\n"
     "K_N = -3.9e8\nK_S = 1.5e8\nG_T = 4.7\nG_B = 6.1", "K_N"),
    ("stiffness G_B nan", "density_kg_m3 = 7.7e3", "density_kg_m3 = 7.7e3\n[model.stiffness]\n"
     "K_N = 3.9e8\nK_S = 1.5e8\nG_T = 4.7\nG_B = nan", "nan"),
    ("poisson ratio 0.5", "density_kg_m3 = 7.7e3", "density_kg_m3 = 7.7e3\n[model.material]\npoisson_ratio = 0.5",
     "poisson_ratio"),
    ("grid n zero", 'path = "Γ̄-X̄"\nn_points = 3', "[k.grid]\nn = 0", "n"),
    ("surface_layers zero", "[solver]", "[analysis]\nsurface_layers = 0\n\n[solver]", "surface_layers"),
    ("surface_threshold 2", "[solver]", "[analysis]\nsurface_threshold = 2.0\n\n[solver]", "surface_threshold"),
    ("threads negative", 'backend = "dense"', 'backend = "dense"\nthreads = -1', "threads"),
    ("unknown key", "layers = 4", "layers = 4\nlayer_count = 4", "layer_count"),
    ("missing required key", "layers = 4\n", "", "layers"),
    ("TOML syntax", "layers = 4", "layers = = 4", "tiny.toml"),
]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A fresh working folder (the default output place) holding a regular file and a garbage .npz."""
    prepare_workdir(tmp_path, monkeypatch)
    (tmp_path / GARBAGE_NPZ).write_bytes(b"this is not a zip archive\n")
    return tmp_path


def _run(argv) -> int:
    return cli.main(list(argv))


def _check(argv, needle, workdir, capsys):
    assert_refused(argv, needle, workdir, capsys)


@pytest.mark.parametrize("argv,needle", CASES)
def test_bad_command_line(argv, needle, workdir, capsys):
    _check(argv, needle, workdir, capsys)


def _later_params():
    params = []
    for command, cases_ in LATER_CASES.items():
        for p in cases_:
            params.append(pytest.param(*p.values, marks=list(p.marks), id=p.id))
    return params


@pytest.mark.parametrize("argv,needle", _later_params())
def test_bad_command_line_newer_commands(argv, needle, workdir, capsys):
    _check(argv, needle, workdir, capsys)


@pytest.mark.parametrize("name,old,new,needle", SCENE_EDITS, ids=[e[0] for e in SCENE_EDITS])
def test_bad_scene_key(name, old, new, needle, workdir, capsys):
    assert old in BASE_SCENE
    scene = workdir / "tiny.toml"
    scene.write_text(BASE_SCENE.replace(old, new, 1))
    _check(["run", str(scene), "--no-cache", "--quiet", "--output", str(workdir / "out")], needle, workdir, capsys)


def test_base_scene_is_valid(workdir, capsys):
    """The unedited scene runs: every failure above is caused by its one edit."""
    scene = workdir / "tiny.toml"
    scene.write_text(BASE_SCENE)
    assert _run(["run", str(scene), "--no-cache", "--quiet", "--output", str(workdir / "out")]) == 0
    assert (workdir / "out" / "bands.npz").exists()


def test_every_command_is_surveyed():
    """A new subcommand needs bad-input cases here."""
    assert set(cli.subcommands()) <= SURVEYED, sorted(set(cli.subcommands()) - SURVEYED)


@pytest.mark.parametrize("argv", [
    ["nodal", "--output", "{file}/out"],
    ["spectral", "-o", "{file}/out"],
    ["plot", "--bulk", "-o", "{file}/bulk.png"],
    ["plot", "--layers", "4", "--points", "3", "--save", "{file}/bands.npz"],
    ["run", "--cache-dir", "{file}/cache", "--output", "{tmp}/never"],
])
def test_unwritable_destination_refused_before_any_work(tmp_path, capsys, argv):
    """An output under a file is refused (exit 2, one line naming it), and nothing is written."""
    from slabmodes.cli import main

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    argv = [a.format(file=blocker, tmp=tmp_path) for a in argv]
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and str(blocker) in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before

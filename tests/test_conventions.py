"""One convention everywhere: every result file reads back, existing files survive, options mean one thing."""
import json

import numpy as np
import pytest

from slabmodes import ParameterError
from slabmodes.cli import build_parser, main, subcommands
from slabmodes.io import BulkBands, FieldMaps, SpectralMap, load_result, result_metadata
from slabmodes.io._records import SCHEMA
from slabmodes.scene import parse_scene, run_scene
from slabmodes.solvers import Bands, Modes

SCENES = {
    "bulk": ("""\
[bulk]
points_per_pi_over_a = 6

[outputs.band_plot]
file = "bulk.png"

[outputs.result]
file = "bulk.npz"
""", {"bulk.npz": BulkBands}),
    "spectral": ("""\
[slab]
layers = 6

[k]
points = [[1.8, 0.0], [1.9, 0.0]]

[outputs.spectral_map]
broadening_khz = 0.3
n_frequencies = 21
window_khz = [136.0, 146.0]
""", {"spectral_map.npz": SpectralMap}),
    "launch": ("""\
[[slab]]
label = "free"
layers = 6

[outputs.response]
frequencies_khz = [141.0]
columns = 90
aperture_columns = 10
margin_columns = 30
""", {"response.npz": FieldMaps}),
    "slab": ("""\
[slab]
layers = 6

[k]
path = "G-X"
n_points = 3

[window]
f_min_khz = 100.0
f_max_khz = 150.0

[outputs.result]
file = "bands.h5"

[outputs.modes]
k = [1.9, 0.0]
window_khz = [140.0, 142.0]
vtk = false
""", {"bands.h5": Bands, "modes/modes.npz": Modes}),
}


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_result_file(path, kind):
    """The file has the schema, units of every array, versions and model, and loads as ``kind``."""
    meta = result_metadata(path)
    assert meta["schema"] == SCHEMA and meta["kind"] == kind.__name__
    assert set(meta["units"]) == set(meta["arrays"]) and meta["arrays"]
    assert "slabmodes" in meta["versions"] and "numpy" in meta["versions"]
    assert isinstance(meta["model"], dict) and meta["model"]["radius_m"] > 0
    assert isinstance(load_result(path), kind)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_every_result_file_a_scene_writes_reads_back_and_plots(tmp_path, capsys, name):
    text, expected = SCENES[name]
    out = tmp_path / "out"
    run_scene(parse_scene(text, f"{name}.toml"), out, cache_dir=None)
    written = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.suffix in (".npz", ".h5"))
    assert written == sorted(expected)  # every result file the scene made is one we check
    for rel, kind in expected.items():
        assert_result_file(out / rel, kind)
        code, _, err = cli(capsys, "plot", out / rel, "-o", tmp_path / f"{name}-{kind.__name__}.png", "--quiet")
        if kind is Modes:  # mode shapes are drawn by export, and plot says so in one line
            assert code == 2 and "export --from" in err and len(err.strip().splitlines()) == 1
        else:
            assert code == 0, err
            assert (tmp_path / f"{name}-{kind.__name__}.png").stat().st_size > 5_000


def test_every_result_file_a_command_writes_reads_back_and_plots(tmp_path, capsys):
    files = {
        "path.npz": (["path", "--layers", "6", "--points", "4", "--window", "100", "150", "-o"], Bands),
        "path.h5": (["path", "--layers", "6", "--points", "4", "--window", "100", "150", "--no-weights", "-o"],
                    Bands),
        "spectral.npz": (["spectral", "--points", "3", "--nf", "11", "--quiet", "-o"], SpectralMap),
        "saved.npz": (["plot", "--layers", "6", "--points", "3", "--window", "0", "150", "--quiet",
                       "-o", tmp_path / "fresh.png", "--save"], Bands),
        "modes.npz": (["export", "--layers", "6", "--k", "1.9", "0", "--frequency", "141", "--format", "vtu",
                       "--output", tmp_path / "meshes", "--quiet", "--save-modes"], Modes),
    }
    for name, (argv, kind) in files.items():
        code, _, err = cli(capsys, *argv, tmp_path / name)
        assert code == 0, (name, err)
        assert_result_file(tmp_path / name, kind)
        if kind is not Modes:
            code, _, err = cli(capsys, "plot", tmp_path / name, "-o", tmp_path / f"re-{name}.png", "--quiet")
            assert code == 0, (name, err)


@pytest.fixture
def bands_file(tmp_path, capsys):
    path = tmp_path / "gap.npz"
    assert cli(capsys, "path", "--layers", "6", "--points", "4", "--window", "100", "150", "-o", path)[0] == 0
    return path


def _rewrite(path, out, **changes):
    """A copy of an NPZ result file with some arrays (or metadata keys, prefixed ``meta_``) replaced."""
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["metadata_json"]))
    for key, value in changes.items():
        if key.startswith("meta_"):
            meta[key[5:]] = value
        else:
            arrays[key] = value
    arrays["metadata_json"] = np.array(json.dumps(meta))
    np.savez(out, **arrays)
    return out


@pytest.mark.parametrize("change, words", [
    (lambda a: {"k_index": a["k_index"] + 100}, "k_index runs over"),
    (lambda a: {"frequencies_hz": np.full_like(a["frequencies_hz"], np.nan)}, "non-finite"),
    (lambda a: {"frequencies_hz": a["frequencies_hz"][:-1]}, "shape"),
    (lambda a: {"certified_counts": a["certified_counts"] + 1}, "certified_counts"),
    (lambda a: {"meta_layers": -6}, "layers = -6"),
    (lambda a: {"meta_surface_layers": 50}, "surface_layers = 50"),
    (lambda a: {"weight_top": -a["weight_top"] - 1}, "weight_top holds"),
    (lambda a: {"meta_schema": None}, "schema None"),
])
def test_inconsistent_result_file_is_refused_in_one_line(tmp_path, capsys, bands_file, change, words):
    with np.load(bands_file) as z:
        bad = _rewrite(bands_file, tmp_path / "bad.npz", **change({k: z[k] for k in z.files}))
    with pytest.raises(ParameterError, match=words):
        load_result(bad)
    code, out, err = cli(capsys, "plot", bad, "-o", tmp_path / "bad.png")
    assert code == 2 and words.split()[0] in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "bad.png").exists()


@pytest.mark.parametrize("argv, name", [
    (["path", "--layers", "4", "--points", "2", "--window", "100", "150", "-o"], "gap.npz"),
    (["plot", "--bulk", "--quiet", "-o"], "bulk.png"),
    (["spectral", "--points", "2", "--nf", "5", "--quiet", "-o"], "spectral.npz"),
])
def test_an_existing_file_is_replaced_only_with_overwrite(tmp_path, capsys, argv, name):
    target = tmp_path / name
    target.write_bytes(b"precious")
    code, _, err = cli(capsys, *argv, target)
    assert code == 2 and "--overwrite" in err and target.read_bytes() == b"precious"
    code, _, err = cli(capsys, *argv, target, "--overwrite")
    assert code == 0, err
    assert target.read_bytes() != b"precious"


def test_export_never_replaces_and_never_gives_two_modes_one_name(tmp_path, capsys):
    base = ["export", "--layers", "8", "--k", "1.9", "0", "--frequency", "141", "--format", "vtu", "--quiet",
            "--output", tmp_path, "--cells", "1", "1"]
    assert cli(capsys, *base, "--surface", "top")[0] == 0
    assert cli(capsys, *base, "--surface", "bottom")[0] == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert len(names) == 2 and names[0].endswith("_bottom.vtu") and names[1].endswith("_top.vtu")
    before = {p: p.read_bytes() for p in tmp_path.iterdir()}
    code, _, err = cli(capsys, *base, "--surface", "top")
    assert code == 2 and "--overwrite" in err
    assert {p: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert cli(capsys, *base, "--surface", "top", "--overwrite")[0] == 0


def test_export_checks_every_destination_before_writing(tmp_path, capsys):
    (tmp_path / "m.vtu").write_bytes(b"keep")
    code, _, err = cli(capsys, "export", "--layers", "6", "--k", "1.9", "0", "--frequency", "141", "--format", "vtu",
                       "--output", tmp_path, "--name", "m", "--save-modes", tmp_path / "modes.npz", "--quiet")
    assert code == 2 and "m.vtu" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.vtu"]  # the modes file was not written either


@pytest.mark.parametrize("name", ["../../escape", "sub/m", "..", ""])
def test_export_name_cannot_leave_its_folder(tmp_path, capsys, name):
    out = tmp_path / "a" / "b"
    code, _, err = cli(capsys, "export", "--layers", "6", "--k", "1.9", "0", "--frequency", "141",
                       "--format", "vtu", "--output", out, "--name", name)
    assert code == 2 and "--name" in err
    assert list(tmp_path.rglob("*")) == []


def test_drive_output_folder_is_created_and_files_kept(tmp_path, capsys):
    out = tmp_path / "new" / "fig4"
    argv = ["drive", "--layers", "6", "--length", "90", "--margin", "30", "--aperture", "10", "--frequency", "141",
            "--k", "1.9", "0", "--output", out, "--quiet"]
    code, _, err = cli(capsys, *argv)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["free-141kHz.vtu", "free-141kHz_field.png", "summary.json"]
    from slabmodes.io.vtu import _insert_field_data  # noqa: F401  (the writer the VTU metadata comes from)
    import meshio

    field = meshio.read(out / "free-141kHz.vtu").field_data
    assert float(np.ravel(field["frequency_hz"])[0]) == 141e3 and np.ravel(field["k_pi_over_a"]).tolist() == [1.9, 0.0]
    meta = json.loads(np.asarray(field["metadata_json"], dtype=np.uint8).tobytes().decode())
    assert meta["time_dependence"].startswith("exp(-i omega t)") and meta["units"]["u_real"] == "m"
    code, _, err = cli(capsys, *argv)
    assert code == 2 and "--overwrite" in err


def test_abbreviated_options_are_rejected_by_every_parser(capsys):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert parser.allow_abbrev is False
    assert set(sub.choices) == set(subcommands())
    for name, p in sub.choices.items():
        assert p.allow_abbrev is False, name
    code, _, err = cli(capsys, "slab", "--surface-lay", "2", "--layers", "6", "--k", "0", "0")
    assert code == 2 and "unrecognized arguments: --surface-lay" in err
    code, _, err = cli(capsys, "bulk", "--k", "0", "0", "0", "--js")
    assert code == 2 and "--js" in err


def test_bare_command_prints_usage_and_ctrl_c_exits_130(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(capsys)
    assert code == 2 and "usage: slabmodes" in err and list(tmp_path.iterdir()) == []
    from slabmodes.cli import bulk

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(bulk, "run", interrupted)
    code, _, err = cli(capsys, "bulk", "--k", "0", "0", "0")
    assert code == 130 and "interrupted" in err


def test_one_word_one_meaning():
    """--k is two numbers (or, on the slab commands, a named point) everywhere it exists; broadening is in kHz
    with the unit in its name."""
    from slabmodes.cli._common import _KPointAction

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        options = {s: a for a in p._actions for s in a.option_strings}
        assert "--kx" not in options and "--ky" not in options and "--broadening" not in options, name
        assert "--output-dir" not in options and "--no-overwrite" not in options, name
        if "--k" in options and name != "bulk":
            assert options["--k"].nargs == 2 or isinstance(options["--k"], _KPointAction), name
        if "--output" in options and name not in ("run",):
            assert "--overwrite" in options, name


def test_wavevector_beyond_the_limit_is_refused(capsys):
    code, _, err = cli(capsys, "slab", "--layers", "6", "--k", "1e300", "0")
    assert code == 2 and "1e300" in err and len(err.strip().splitlines()) == 1


def test_bulk_standing_waves_are_not_counted_as_surface_states():
    from slabmodes.scene._pipeline import _sides

    wt, wb = np.array([0.25, 0.9, 0.05, 0.3]), np.array([0.25, 0.05, 0.93, 0.3])
    assert _sides(wt, wb, 0.5).tolist() == ["bulk", "top", "bottom", "bulk"]


def test_scene_band_plot_auto_colours_top_red_and_bottom_blue(tmp_path, monkeypatch):
    from slabmodes.plots import bandplot

    seen = []
    real = bandplot.bands_panels_figure
    monkeypatch.setattr(bandplot, "bands_panels_figure",
                        lambda bands, **kw: seen.append(kw["colour_by"]) or real(bands, **kw))
    text = SCENES["slab"][0].replace('[outputs.result]\nfile = "bands.h5"', '[outputs.band_plot]\nfile = "b.png"')
    run_scene(parse_scene(text.split("[outputs.modes]")[0], "s.toml"), tmp_path / "o", cache_dir=None)
    assert seen == ["side"]


@pytest.mark.parametrize("argv, words", [
    (["slab", "--layers", "100000000000", "--k", "1.9", "0", "--window", "138", "145"], "GB"),
    (["slab", "--layers", "6", "--surface-layers", "50", "--k", "1.9", "0"], "more than half"),
    (["path", "--layers", "6", "--surface-layers", "4", "--window", "100", "150", "--points", "2"], "more than half"),
    (["slab", "--layers", "20000", "--k", "1.9", "0", "--window", "0", "300"], "120000 modes"),
    (["plot", "--layers", "2000", "--points", "2", "--quiet"], "12000 modes"),
])
def test_fuzz_inputs_are_refused_up_front_in_one_line(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(capsys, *argv)
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_a_scene_too_large_for_memory_is_refused_with_the_numbers(tmp_path):
    text = SCENES["slab"][0].replace("layers = 6", "layers = 1000000000000")
    with pytest.raises(ParameterError, match=r"1e\+12-layer slab needs about .* GB"):
        run_scene(parse_scene(text, "huge.toml"), tmp_path / "o", cache_dir=None)


def test_thickness_says_when_the_state_is_far_from_the_asked_frequency(capsys):
    code, out, _ = cli(capsys, "thickness", "--k", "1.9", "0", "--frequency", "50")
    assert code == 0 and out.startswith("note: no surface state near 50 kHz; the nearest is 69.45")
    code, out, _ = cli(capsys, "thickness", "--k", "1.9", "0", "--frequency", "141", "--json")
    assert json.loads(out)["distance_khz"] < 0.1 and not out.startswith("note")


def test_a_rerun_does_not_remake_outputs_whose_inputs_did_not_change(tmp_path, monkeypatch):
    from slabmodes.scene import _stages

    drawn = []
    real = _stages.WRITERS["band_plot"]
    monkeypatch.setitem(_stages.WRITERS, "band_plot", lambda ctx, o, f: drawn.append(o["file"]) or real(ctx, o, f))
    text = SCENES["slab"][0].split("[outputs.modes]")[0] + '\n[outputs.band_plot]\nfile = "b.png"\n'
    out, cache = tmp_path / "out", tmp_path / "cache"
    first = run_scene(parse_scene(text, "s.toml"), out, cache_dir=cache)
    png = (out / "b.png").stat()
    second = run_scene(parse_scene(text, "s.toml"), out, cache_dir=cache)
    assert drawn == ["b.png"] and "solve" not in second.stage_seconds  # nothing solved, nothing drawn again
    assert (out / "b.png").stat().st_mtime_ns == png.st_mtime_ns and (out / "bands.h5").is_file()
    assert sorted(p.name for p in second.files) == sorted(p.name for p in first.files)
    assert any("not remade: result, band_plot" in line for line in second.summary())
    # A changed option remakes that output only; a file changed by hand is remade; --no-cache remakes all.
    run_scene(parse_scene(text.replace('file = "b.png"', 'file = "b.png"\nylim_khz = [100.0, 150.0]'), "s.toml"),
              out, cache_dir=cache)
    assert drawn == ["b.png", "b.png"]
    (out / "b.png").write_bytes(b"edited")
    run_scene(parse_scene(text.replace('file = "b.png"', 'file = "b.png"\nylim_khz = [100.0, 150.0]'), "s.toml"),
              out, cache_dir=cache)
    assert len(drawn) == 3 and (out / "b.png").read_bytes() != b"edited"
    run_scene(parse_scene(text, "s.toml"), out, cache_dir=None)
    assert len(drawn) == 4


@pytest.mark.parametrize("argv, stages", [
    (["spectral", "--points", "2", "--nf", "5", "--poles"], ["spectral: 2/2 done", "poles: 2/2 done"]),
    (["drive", "--layers", "6", "--length", "90", "--margin", "30", "--aperture", "10", "--frequency", "141"],
     ["drive: 1/1 done"]),
    (["export", "--layers", "6", "--k", "1.9", "0", "--frequency", "141", "--format", "vtu"],
     ["solve: 1/1 done", "write: 1/1 done"]),
])
def test_long_jobs_print_one_status_line_per_stage_off_a_terminal(tmp_path, capsys, monkeypatch, argv, stages):
    monkeypatch.chdir(tmp_path)
    code, _, err = cli(capsys, *argv, "-o", tmp_path / ("x.npz" if argv[0] == "spectral" else "out"))
    assert code == 0, err
    assert "\r" not in err
    for stage in stages:
        assert any(line.startswith(stage) for line in err.splitlines()), (stage, err)
    code, _, err = cli(capsys, *argv, "-o", tmp_path / ("y.npz" if argv[0] == "spectral" else "out2"), "--quiet")
    assert code == 0 and err == ""


def test_two_slabs_never_give_their_outputs_one_name():
    from slabmodes import SceneError

    text = '[[slab]]\nlabel = "Free"\nlayers = 6\n\n[[slab]]\nlabel = "free"\nlayers = 6\ntop = "wall"\n\n' \
           '[outputs.result]\nfile = "bands.npz"\n'
    with pytest.raises(SceneError, match="file names"):
        parse_scene(text, "two.toml")

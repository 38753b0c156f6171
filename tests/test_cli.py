import json
import subprocess
import sys

import numpy as np
import pytest

from slabmodes.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_bulk_json(capsys):
    code, out, err = run_cli(capsys, "bulk", "--k", "0", "0", "0", "--json")
    assert code == 0
    f = json.loads(out)["frequencies_khz"]
    assert len(f) == 6 and f == sorted(f)
    assert abs(f[3] - 194.83) < 0.01


def test_slab_json_lists_surface_states(capsys):
    code, out, err = run_cli(capsys, "slab", "--layers", "60", "--k", "1.9", "0", "--window", "130", "150", "--json")
    assert code == 0
    doc = json.loads(out)
    modes = doc["modes"]
    f = [m["frequency_khz"] for m in modes]
    assert f == sorted(f)
    surface = [m for m in modes if m["weight_top"] + m["weight_bottom"] > 0.9]
    assert len(surface) == 4
    assert all(abs(m["frequency_khz"] - 141) < 0.5 for m in surface)
    assert doc["certified_count"] == len(modes)


def test_stiffness_option_changes_spectrum(capsys):
    _, out, _ = run_cli(capsys, "bulk", "--k", "0", "0", "0", "--stiffness", "1e8", "1e8", "1", "1", "--json")
    f = json.loads(out)["frequencies_khz"]
    m = 7.7e3 * 4 / 3 * np.pi * 5e-3**3
    expected = np.sqrt(16 * 1e8 * 25e-6 / (0.4 * m * 25e-6)) / (2 * np.pi) / 1e3
    assert abs(f[3] - expected) < 1e-6 * expected


@pytest.mark.parametrize("argv,name", [
    (["slab", "--layers", "0", "--k", "1", "0"], "--layers"),
    (["slab", "--layers", "x", "--k", "1", "0"], "--layers"),
    (["slab", "--layers", "3", "--k", "nan", "0"], "--k"),
    (["slab", "--layers", "3", "--k", "1", "0", "--top", "glue"], "--top"),
    (["slab", "--layers", "3", "--k", "1", "0", "--bottom", "soft"], "--bottom"),
    (["slab", "--layers", "3", "--k", "1", "0", "--window", "5", "1"], "--window"),
    (["slab", "--layers", "3", "--k", "1", "0", "--window", "1", "inf"], "--window"),
    (["bulk", "--k", "0", "0"], "--k"),
    (["bulk", "--k", "0", "0", "0", "--radius", "-1"], "radius"),
    (["bulk", "--k", "0", "0", "0", "--stiffness", "1", "-1", "1", "1"], "K_S"),
    (["bulk", "--k", "0", "0", "0", "--density", "0"], "density"),
])
def test_bad_arguments_exit_2_with_one_line(capsys, argv, name):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and name in lines[0]
    assert "Traceback" not in err


def test_console_script_entry_point():
    r = subprocess.run([sys.executable, "-m", "slabmodes.cli", "bulk", "--k", "1", "1", "1", "--json"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert len(json.loads(r.stdout)["frequencies_khz"]) == 6

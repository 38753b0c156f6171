"""What a process imports before its work (the start-up of one ``slabmodes slab`` is part of its time)."""
import json
import subprocess
import sys

import slabmodes


def _modules(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys, json\n"
                          "print(json.dumps(sorted(m for m in sys.modules if m.startswith('slabmodes'))))"],
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def test_import_slabmodes_imports_no_subpackage():
    assert _modules("import slabmodes") == ["slabmodes", "slabmodes._namespace", "slabmodes.errors"]


def test_version_builds_no_subcommand():
    out = subprocess.run([sys.executable, "-c", "import sys; from slabmodes.cli import main; sys.exit(main(['--version']))"],
                         capture_output=True, text=True, timeout=120)
    assert (out.returncode, out.stdout) == (0, f"slabmodes {slabmodes.__version__}\n")
    loaded = _modules("from slabmodes.cli import main\ntry:\n    main(['--version'])\nexcept SystemExit:\n    pass")
    assert not [m for m in loaded if m.startswith("slabmodes.cli.") and not m.split(".")[-1].startswith("_")]


def test_slab_run_imports_neither_nodal_search_nor_writers():
    loaded = _modules("import contextlib, io\nfrom slabmodes.cli import main\n"
                      "with contextlib.redirect_stdout(io.StringIO()):\n"
                      "    main(['slab', '--layers', '20', '--k', '1.9', '0', '--window', '138.5', '145.4', '--json'])")
    assert "slabmodes.analysis.classify" in loaded
    for unused in ("slabmodes.analysis.nodal", "slabmodes.analysis.isofrequency", "slabmodes.analysis.thickness",
                   "slabmodes.io.vtu", "slabmodes.io.hdf5", "slabmodes.plots"):
        assert unused not in loaded

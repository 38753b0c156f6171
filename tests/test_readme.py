"""Every command block of the README and of the docs pages it sends readers to runs as written
(with small sizes where theirs are large).

The commands are read from the files themselves, so a changed option or a new example that no
longer works fails here; :func:`shrink` is the only place that makes them smaller.
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from slabmodes.cli import main

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
#: The pages whose commands run, in this order (later ones read files earlier ones wrote).
PAGES = (README, REPO / "docs" / "usage.md", REPO / "docs" / "findings.md")
#: The README is a guide, not the reference (issue 29): it stays this short.
README_MAX_LINES = 260

#: Commands not run here, and why.
SKIPPED = {
    "sh scripts/setup.sh": "installs Debian packages as root (checked by its own idempotent second run)",
    ".venv/bin/python -m pytest": "the test suite itself",
}


def page_commands(page: Path) -> list[str]:
    """Every line of a page's indented code blocks (4 spaces or more, outside fences), in order,
    without trailing comments."""
    commands, in_fence = [], False
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
        elif not in_fence and line.strip() and len(line) - len(line.lstrip()) >= 4:
            commands.append(re.sub(r"\s+#\s.*$", "", line.strip()))
    return commands


def readme_commands() -> list[str]:
    """The commands of every page in :data:`PAGES`, each once, in page order."""
    seen = []
    for page in PAGES:
        seen += [c for c in page_commands(page) if c not in seen]
    return seen


def readme_python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def _set(argv: list[str], option: str, value: list[str], *, cap: int | None = None) -> list[str]:
    """``option value`` in argv: replaced if there (only when above ``cap`` if given), else appended."""
    if option in argv:
        i = argv.index(option)
        if cap is None or float(argv[i + 1]) > cap:
            argv[i + 1:i + 1 + len(value)] = value
        return argv
    return argv + [option, *value]


def shrink(argv: list[str]) -> list[str]:
    """The same command on a small problem: few layers, k-points and frequencies, small pictures."""
    argv = list(argv)
    command = argv[0] if argv else "run"
    if command in ("slab", "plot", "export", "drive") and (command != "plot" or "--layers" in argv):
        argv = _set(argv, "--layers", ["12"], cap=12)
    if command == "path":  # the README's 200 layers at 5 k∥ take a second: kept, so the sizes it names are run
        argv = _set(argv, "--layers", ["200"], cap=200)
    if command == "path" or (command == "plot" and "--layers" in argv):
        argv = _set(argv, "--points", ["5"])
    if command == "spectral" and "--frequency" in argv:  # an iso-frequency map: a small grid
        argv = _set(argv, "--grid", ["15"], cap=15)
    elif command == "spectral":
        argv = _set(argv, "--points", ["5"]) if "--k" not in argv else argv
        argv = _set(argv, "--nf", ["41"])
    if command == "export":
        argv = _set(argv, "--cells", ["2", "2"])
        argv = _set(argv, "--frames", ["3"])
        argv = _set(argv, "--window-size", ["320", "240"])
    if command == "drive":
        argv = _set(argv, "--length", ["100"])
        argv = _set(argv, "--margin", ["30"])
        argv = _set(argv, "--aperture", ["10"])
    if command == "nodal" and "--output" not in argv:  # the mirror planes on a coarse grid: seconds
        argv = _set(argv, "--spacing", ["0.1"]) + (["--planes-only"] if "--planes-only" not in argv else [])
    if command == "sweep":  # every --vary COUNT capped at 3 (41 x 41 with classes is a minute)
        argv = [("3" if i >= 4 and argv[i - 4] == "--vary" and int(w) > 3 else w) for i, w in enumerate(argv)]
    if command == "transient":  # a shorter record of the same ribbon: the FFT and the figure as written
        argv = _set(argv, "--duration-ms", ["0.5"], cap=0.5)
    if command == "run" and len(argv) > 1 and not argv[1].startswith("-"):
        pass  # a named scene: the README names only small ones
    return argv


#: The small run of each script the README names (a script without an entry runs as written).
SCRIPT_OPTIONS = {"settle_fixed_claim.py": ["--layers", "12", "--step-hz", "25", "--fine-step-hz", "5"],
                  "bic_fixed_145.py": ["--quick"], "surface_table.py": ["--quick"]}


def test_the_readme_is_a_short_guide_that_links_its_pages():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= README_MAX_LINES
    for page in PAGES[1:]:
        assert f"docs/{page.name}" in text, page.name
    for image in re.findall(r"\]\((meshes/[^)]+\.png)\)", text):
        assert (REPO / image).is_file(), image


def test_the_readme_has_the_command_blocks_this_test_runs():
    commands = readme_commands()
    assert len(page_commands(README)) >= 15
    for c in commands:
        assert c.startswith((".venv/bin/", "sh scripts/", "mpiexec ")), f"README block this test cannot run: {c!r}"
    assert len(readme_python_blocks()) >= 1


def test_every_readme_command_runs(tmp_path, monkeypatch, capsys):
    """All blocks in one working folder and in README order, so later commands read earlier outputs."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SLABMODES_CACHE", str(tmp_path / "cache"))
    ran = []
    for text in readme_commands():
        if any(text.startswith(s) for s in SKIPPED):
            continue
        words = shlex.split(text)
        if words[0] == "mpiexec":
            if shutil.which("mpiexec") is None:
                continue
            slabmodes = words.index(".venv/bin/slabmodes")
            argv = shrink(words[slabmodes + 1:])
            cmd = words[:slabmodes] + [sys.executable, "-c", "import sys; from slabmodes.cli import main; "
                                                              "sys.exit(main())", *argv]
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
            assert proc.returncode == 0, (text, proc.stderr[-2000:])
        elif words[0] == ".venv/bin/python":
            script = REPO / words[1]
            assert script.is_file(), text
            cmd = [sys.executable, str(script), *words[2:], *SCRIPT_OPTIONS.get(script.name, [])]
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
            assert proc.returncode == 0, (text, proc.stderr[-2000:])
        else:
            assert words[0] == ".venv/bin/slabmodes", text
            argv = shrink(words[1:])
            code = main(argv)
            out, err = capsys.readouterr()
            assert code == 0, (text, argv, err)
        ran.append(text)
    assert len(ran) >= 14
    # What the README says these commands leave behind.
    for name in ("gap.npz", "bands.npz", "bands.png", "fixed.npz", "fixed.png", "fixed-1.9.npz",
                 "fig4/summary.json", "slabmodes-output/quick/bands.png"):
        assert (tmp_path / name).is_file(), name
    assert any(p.suffix == ".vtu" for p in (tmp_path / "meshes").iterdir())


def test_readme_python_example_runs(capsys):
    for block in readme_python_blocks():
        exec(compile(block.replace("Slab(60", "Slab(12"), "README.md", "exec"), {})
    assert "certified" not in capsys.readouterr().err

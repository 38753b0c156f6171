"""The check shared by the bad-input and hostile-input tests: a refused command line exits 2 with one
line on stderr naming the bad value, and writes nothing."""
from __future__ import annotations

import os
from pathlib import Path

from slabmodes import cli


#: A regular file in the working folder, used where a folder is expected.
A_FILE = "a_file.txt"


def prepare_workdir(tmp_path: Path, monkeypatch) -> Path:
    """Make ``tmp_path`` the working folder (the default output place) with its own cache, the Agg backend and
    :data:`A_FILE`; return it."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SLABMODES_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    (tmp_path / A_FILE).write_text("not a folder\n")
    return tmp_path


def snapshot(folder: Path) -> dict:
    """Every file, folder and link under ``folder`` with its size and modification time (links not followed)."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = Path(root, name)
            st = p.lstat()
            out[str(p.relative_to(folder))] = (p.is_dir(), st.st_size, st.st_mtime_ns)
    return out


def assert_refused(argv, needles, workdir: Path, capsys) -> str:
    """Run the CLI on ``argv``; assert exit code 2, one stderr line naming every one of ``needles``
    (a string or a list of them), no traceback and nothing written under ``workdir``; return that line."""
    before = snapshot(workdir)
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, f"exit code {code}; stderr: {err!r}"
    assert "Traceback" not in err
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    for needle in [needles] if isinstance(needles, str) else needles:
        assert needle in lines[0], f"{needle!r} not named in {lines[0]!r}"
    assert snapshot(workdir) == before, "something was written"
    return lines[0]

"""The investigations the docs quote (``examples/``): each is run as docs/findings.md says and the numbers
it prints are checked against the numbers the docs print (slow: 0.5 to 20 minutes each here)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FINDINGS = ROOT / "docs" / "findings.md"

pytestmark = pytest.mark.slow


def _run(script: str, *args: str) -> str:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    done = subprocess.run([sys.executable, str(ROOT / "examples" / script), *args], capture_output=True, text=True,
                          env=env, timeout=3600)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def _docs_table(header_start: str) -> tuple[str, list[str]]:
    """The header line and the rows of the docs' table whose header line starts with ``header_start``."""
    lines = FINDINGS.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(line)
    return lines[start], rows


def _printed(value: str, text: str) -> bool:
    """Whether ``text`` holds a number that rounds to ``value`` (as many decimals as the docs give)."""
    decimals = len(value.split(".")[1])
    return any(abs(float(x) - float(value)) <= 0.5 * 10.0 ** -decimals * (1 + 1e-9)
               for x in re.findall(r"\d+\.\d+", text))


def test_surface_table_prints_the_table_of_the_docs():
    _, rows = _docs_table("| cut | termination | near | pole (kHz)")
    printed = {line.strip() for line in _run("surface_table.py", "--points", "61").splitlines()}
    missing = [row for row in rows if row.strip() not in printed]
    assert not missing, "rows of docs/findings.md the script no longer prints:\n" + "\n".join(missing)


def test_settle_fixed_claim_prints_the_poles_of_the_docs():
    header, rows = _docs_table("| top termination |")
    out = _run("settle_fixed_claim.py")
    for line in [header] + [r for r in rows if r.startswith(("| free", "| wall"))]:
        for value in re.findall(r"\d+\.\d+", line):
            assert _printed(value, out), f"{value} (docs: {line!r}) not in the script's output"


def test_bic_fixed_145_prints_the_bound_state_of_the_docs():
    """The fixed-surface bound state in the continuum: pole, sector gap, distance to the edge, 200- and
    400-layer slabs, and the intrinsic widths off the mirror line (FWHM minus the broadening)."""
    docs = FINDINGS.read_text(encoding="utf-8")
    out = _run("bic_fixed_145.py")
    for value in ("145.9217", "145.8695", "145.9232", "1.44", "145.92165", "145.921744"):
        assert value in docs, f"{value} is no longer in docs/findings.md"
        assert _printed(value, out), f"{value} (docs/findings.md) not in the script's output"
    widths = [round(float(fwhm) - float(broadening)) for fwhm, broadening in
              re.findall(r"FWHM\s+(\d+\.\d+) mHz \(broadening contributes (\d+) mHz\)", out)]
    assert "FWHM 30, 128, 820 mHz" in docs and widths[1:4] == [30, 128, 820], widths


def test_fig4_margins_reflection_is_the_range_of_the_docs(tmp_path):
    """What the absorbing margins of `slabmodes drive` reflect, against margins four times wider, over the
    paper's four cases: the range docs/usage.md gives (its ends as rounded there)."""
    usage = (ROOT / "docs" / "usage.md").read_text(encoding="utf-8")
    low, high = re.search(r"(\d+\.\d+)–(\d+\.\d+) % against margins four times wider", usage).groups()
    out = _run("fig4_margins.py", "--reflection", "--output", str(tmp_path / "fig4"))
    percent = [100 * float(x) for x in re.findall(r"margin reflection \S+\s+(\S+)", out)]
    assert len(percent) == 4, out
    assert _printed(low, f"{min(percent):.6f}") and _printed(high, f"{max(percent):.6f}"), percent

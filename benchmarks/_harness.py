"""The one timing harness and the one BENCHMARKS.md section writer every benchmark uses.

Timing
    :func:`best_of` times a call ``repeats`` times and keeps the fastest (the
    machine is shared: the minimum is the run least disturbed by other jobs);
    :func:`rounds` does the same for several cases round-robin, so a change of
    load hits every case alike and ratios from one run stay comparable;
    :func:`timed` is one call with its wall and process CPU time.

BENCHMARKS.md
    Each benchmark owns the ``## `` sections it writes.  :func:`write_section`
    replaces one section in place (up to the next ``## `` heading) or appends it,
    and leaves every other section as it is; :func:`split_sections` gives the
    sections of the file to a script that writes several.  The file is replaced
    atomically (:func:`slabmodes.io._atomic.write_bytes`).
"""
from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from slabmodes.io._atomic import write_bytes  # noqa: E402 - the checkout's package, not an installed one

__all__ = ["REPO", "BENCHMARKS", "best_of", "rounds", "timed", "machine", "split_sections", "write_section",
           "publish"]

#: The file the sections go to.
BENCHMARKS = REPO / "BENCHMARKS.md"


def best_of(fn, repeats: int = 3):
    """``(best seconds, result of the last call)`` of ``repeats`` calls of ``fn()``."""
    best, out = float("inf"), None
    for _ in range(max(int(repeats), 1)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def rounds(cases, repeats: int = 3) -> list:
    """``[(best seconds, last result), ...]`` of every case (a callable), timed round-robin."""
    times = [float("inf")] * len(cases)
    outs = [None] * len(cases)
    for _ in range(max(int(repeats), 1)):
        for i, fn in enumerate(cases):
            t0 = time.perf_counter()
            outs[i] = fn()
            times[i] = min(times[i], time.perf_counter() - t0)
    return list(zip(times, outs))


def timed(fn, *args, **kwargs):
    """``(wall seconds, process CPU seconds, result)`` of one call ``fn(*args, **kwargs)``."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args, **kwargs)
    return time.perf_counter() - t0, time.process_time() - c0, out


def machine() -> dict:
    """What a section says about the run: UTC date, machine, CPU model, cores, load average now."""
    cpu = "?"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), "?")
    except OSError:
        pass
    return {"date": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "machine": platform.machine(), "cpu": cpu,
            "cores": os.cpu_count(), "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")}


def split_sections(path=BENCHMARKS) -> tuple[str, list[str]]:
    """``(text before the first section, [each "## " section with its text])`` of ``path`` (empty if absent)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        return "", []
    if text.startswith("## "):
        text = "\n" + text
    head, *parts = text.split("\n## ")
    return head, ["## " + p.rstrip("\n") + "\n" for p in parts]


def write_section(heading: str, text: str, path=BENCHMARKS) -> Path:
    """Replace the section whose heading line starts with ``heading`` by ``text`` (which starts with its
    heading), or append it; every other section is left as it is."""
    head, sections = split_sections(path)
    text = text.rstrip("\n") + "\n"
    mine = [i for i, s in enumerate(sections) if s.startswith(heading)]
    if mine:
        sections[mine[0]] = text
        sections = [s for i, s in enumerate(sections) if i not in mine[1:]]
    else:
        sections.append(text)
    parts = ([head.rstrip("\n") + "\n"] if head.strip() else []) + sections
    write_bytes(path, "\n".join(parts).encode("utf-8"))
    return Path(path)


def publish(heading: str, text: str, *, write: bool = True, path=BENCHMARKS) -> None:
    """A script's last step: write its section into ``path`` and say so, or (``write=False``) print it."""
    if not write:
        print(text)
        return
    write_section(heading, text, path)
    print(f"wrote {heading!r} in {Path(path).name}")

"""Soak test of resumable runs: random slabs, random kills of `slabmodes run`, random damage to cache records.

Every output folder a run completes must equal the uninterrupted run's (bit for
bit), and nothing may be left behind (staging folders, old copies, locks,
temporary cache files).  ``tests/test_faults.py`` runs a few rounds, and the long soak of issue 19
(200 random slabs, 3 rounds each) as a slow test::

    .venv/bin/python -m pytest tests/test_faults.py -m slow -k soak
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SCENE = """\
[scene]
name = "soak"

[slab]
layers = {layers}
top = "{top}"
bottom = "{bottom}"

[k]
path = "{path}"
n_points = {n_k}

[window]
f_min_khz = {f_min}
f_max_khz = {f_max}

[outputs.result]
file = "bands.npz"
"""


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")


def _run(scene: Path, out: str, cache: Path | None, cwd: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "slabmodes.cli", "run", str(scene), "--output", out, "--quiet"]
    cmd += ["--no-cache"] if cache is None else ["--cache-dir", str(cache)]
    return subprocess.Popen(cmd, cwd=cwd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _arrays(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k != "metadata_json"}


def _equal(a: Path, b: Path) -> bool:
    x, y = _arrays(a), _arrays(b)
    return sorted(x) == sorted(y) and all(np.array_equal(x[k], y[k]) for k in x)


def _damage(cache: Path, rng: random.Random) -> int:
    """Truncate, flip a byte of, or overwrite a few random cache records; returns how many."""
    records = sorted(cache.rglob("*.npz"))
    victims = rng.sample(records, min(len(records), rng.randint(0, 3)))
    for path in victims:
        data = path.read_bytes()
        how = rng.choice(["truncate", "flip", "garbage"])
        if how == "truncate":
            data = data[: rng.randrange(max(len(data), 1))]
        elif how == "flip" and data:
            i = rng.randrange(len(data))
            data = data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1:]
        else:
            data = os.urandom(len(data))
        path.write_bytes(data)
    return len(victims)


def _leftovers(work: Path, cache: Path) -> list[str]:
    found = [p.name for p in work.iterdir() if p.name.startswith(".out.")]
    found += [str(p) for p in cache.rglob(".*.partial-*")] if cache.exists() else []
    return found


def random_scene(rng: random.Random) -> str:
    top, bottom = rng.choice(["free", "wall", "fixed"]), rng.choice(["free", "wall", "fixed"])
    f_min = rng.choice([0.0, 50.0, 100.0, 130.0])
    return SCENE.format(layers=rng.randint(4, 16), top=top, bottom=bottom, path=rng.choice(["G-X", "G-M", "X-M"]),
                        n_k=rng.randint(4, 16), f_min=f_min, f_max=f_min + rng.choice([20.0, 60.0, 150.0]))


def soak(work, *, slabs: int = 1, rounds: int = 4, seed: int = 19, budget_s: float = 40.0, log=None) -> dict:
    """Run the soak in folder ``work``; returns a summary (``mismatches`` and ``leftovers`` must be 0 and [])."""
    work = Path(work)
    rng = random.Random(seed)
    t_start = time.monotonic()
    report = {"slabs": 0, "rounds": 0, "killed": 0, "completed": 0, "damaged_records": 0, "mismatches": 0, "leftovers": [],
              "failures": []}
    for s in range(slabs):
        if s and time.monotonic() - t_start > budget_s:
            break
        report["slabs"] = s + 1
        folder = work / f"slab{s}"
        folder.mkdir(parents=True)
        scene = folder / "soak.toml"
        scene.write_text(random_scene(rng) if slabs > 1 else SCENE.format(
            layers=16, top="free", bottom="fixed", path="G-X", n_k=96, f_min=50.0, f_max=150.0), encoding="utf-8")
        cache = folder / "cache"
        t0 = time.monotonic()
        ref = _run(scene, "reference", None, folder)
        if ref.wait() != 0:
            report["failures"].append(f"slab {s}: reference run failed: {ref.stderr.read().strip()}")
            continue
        t_full = time.monotonic() - t0
        for r in range(rounds):
            if time.monotonic() - t_start > budget_s:
                break
            report["rounds"] += 1
            if cache.exists() and rng.random() < 0.6:  # forget part of the cache: the run has solving to do
                records = sorted(cache.rglob("*.npz"))
                for path in rng.sample(records, int(len(records) * rng.uniform(0.3, 1.0))):
                    path.unlink()
            proc = _run(scene, "out", cache, folder)
            delay = rng.uniform(0.5, 1.2) * t_full  # the first half is mostly start-up (imports)
            try:
                code = proc.wait(timeout=delay)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGKILL)
                code = proc.wait()
                report["killed"] += 1
            if code == 0:
                report["completed"] += 1
            elif code != -signal.SIGKILL:
                report["failures"].append(f"slab {s} round {r}: exit {code}: {proc.stderr.read().strip()}")
            out = folder / "out" / "bands.npz"
            if out.exists() and not _equal(out, folder / "reference" / "bands.npz"):
                report["mismatches"] += 1
            report["damaged_records"] += _damage(cache, rng) if cache.exists() else 0
            if log:
                held = len(list(cache.rglob("*.npz"))) if cache.exists() else 0
                log(f"slab {s} round {r}: exit {code} after {delay:.2f} s, {held} cache records, "
                    f"output {'present' if out.exists() else 'absent'}")
        # A last run to completion: it must repair everything the kills and the damage left.
        final = _run(scene, "out", cache, folder)
        if final.wait() != 0:
            report["failures"].append(f"slab {s}: final run failed: {final.stderr.read().strip()}")
        else:
            report["completed"] += 1
            if not _equal(folder / "out" / "bands.npz", folder / "reference" / "bands.npz"):
                report["mismatches"] += 1
        report["leftovers"] += _leftovers(folder, cache)
    report["seconds"] = round(time.monotonic() - t_start, 1)
    return report

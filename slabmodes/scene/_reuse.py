"""Outputs a rerun does not remake: their inputs (scene, plan, code) did not change (private).

The solve is cached per k-point (:mod:`slabmodes.scene._cache`); this caches what
comes after it.  For every output folder the cache holds a manifest
(``<cache>/outputs/<digest of the folder's path>.json``) with per output a key, its
files and their sizes and modification times.  The key is a SHA-256 of the scene without its outputs, the output's
own options, the lazy plan of the whole scene (which quantities are computed, so a
result file that carries a classification only because the band plot asks for it
is remade when that changes) and the package's source files (path, size, mtime).
A rerun into the folder links (or copies) an output whose key is unchanged and whose
files are as that run left them, instead of computing and drawing it again; the
stages only such outputs read are then skipped.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..io._atomic import direct_writes, write_bytes

__all__ = ["manifest_path", "output_keys", "reusable", "adopt", "write_manifest"]


def manifest_path(cache_root: Path, final: Path) -> Path:
    """Where the cache keeps the manifest of the output folder ``final``."""
    digest = hashlib.sha256(str(Path(final).resolve()).encode()).hexdigest()[:32]
    return Path(cache_root) / "outputs" / f"{digest}.json"


@lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of the package's source files (relative path, size, modification time)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")) + sorted(root.rglob("*.toml")):
        st = path.stat()
        h.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def _canonical(x):
    """JSON-ready, complete (no truncated arrays) form of a scene's values."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _canonical(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canonical(v) for v in x]
    if isinstance(x, np.ndarray):
        return {"shape": list(x.shape), "values": x.tolist()}
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if x is None or isinstance(x, (str, int, float, bool)):
        return x
    if hasattr(x, "to_dict"):
        return _canonical(x.to_dict())
    return repr(x)


def output_keys(scene, plan: dict) -> dict:
    """``{output name: key}`` of every output of ``scene``."""
    base = _canonical(dataclasses.replace(scene, outputs={}, source=""))
    common = json.dumps({"scene": base, "plan": plan, "code": code_digest()}, sort_keys=True)
    return {name: hashlib.sha256(json.dumps({"common": common, "output": name, "options": _canonical(options)},
                                            sort_keys=True).encode()).hexdigest()
            for name, options in scene.outputs.items()}


def _stamp(path: Path) -> list:
    st = path.stat()
    return [st.st_size, st.st_mtime_ns]


def _unchanged(previous: Path, rel, stamp) -> bool:
    if not isinstance(rel, str) or Path(rel).is_absolute() or ".." in Path(rel).parts:
        return False
    path = previous / rel
    return path.is_file() and not path.is_symlink() and _stamp(path) == stamp


def reusable(manifest: Path, previous: Path, keys: dict) -> dict:
    """``{output name: [relative file paths]}`` the previous run in ``previous`` made with the same key
    and left as they were (same size and modification time)."""
    try:
        doc = json.loads(Path(manifest).read_text(encoding="utf-8"))
        entries = doc["outputs"] if doc.get("folder") == str(Path(previous).resolve()) else {}
    except (OSError, ValueError, KeyError, AttributeError, TypeError):
        return {}
    found = {}
    for name, entry in entries.items():
        try:
            files, stamps = entry["files"], entry["stamps"]
            if (name in keys and entry["key"] == keys[name] and files and len(files) == len(stamps)
                    and all(_unchanged(previous, f, st) for f, st in zip(files, stamps))):
                found[name] = list(files)
        except (KeyError, TypeError):
            continue
    return found


def adopt(previous: Path, staging: Path, files: list) -> list:
    """Link (or copy) the previous run's ``files`` into the staging folder; the new paths."""
    out = []
    for rel in files:
        src, dst = previous / rel, staging / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)
        out.append(dst)
    return out


def write_manifest(manifest: Path, final: Path, staging: Path, keys: dict, files: dict) -> None:
    """The manifest of this run (files relative to the output folder, stamped as they are in staging:
    the swap into place keeps sizes and times).  A cache that cannot be written only costs the reuse."""
    doc = {"folder": str(Path(final).resolve()),
           "outputs": {name: {"key": keys[name], "files": [Path(p).relative_to(staging).as_posix() for p in paths],
                              "stamps": [_stamp(Path(p)) for p in paths]}
                       for name, paths in files.items()}}
    manifest = Path(manifest)
    try:
        manifest.parent.mkdir(parents=True, exist_ok=True)
        with direct_writes():  # the cache's, not the command's output
            write_bytes(manifest, (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode())
    except OSError:
        pass

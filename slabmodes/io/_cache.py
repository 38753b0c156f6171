"""Content-addressed cache records: arrays in NPZ, metadata in JSON, nothing executable (private).

Every cache of the package stores its records here: the scene's per-k-point
spectra and bulk projections (:mod:`slabmodes.scene._cache`) and the design
sweep's per-design evaluations (:mod:`slabmodes.design._cache`).

Record
    One ``.npz`` file per record, named by a SHA-256 of the store's key and the
    record's own key.  Its arrays are the payload (numbers and strings, never
    Python objects); the entry ``__record__`` holds JSON: the format, the
    record's key, the SHA-256 of the payload and the caller's metadata.  It is
    read with ``allow_pickle=False``, so a record planted in a shared cache
    folder (``$SLABMODES_CACHE`` on a group folder, a CI cache) holds nothing that
    runs when it is loaded: at worst wrong numbers, and those fail the digest.

Damage (one rule for every cache)
    A record that cannot be read, holds an object array, has another format or
    another record's key, whose payload does not match its digest, or that the
    caller's check rejects is deleted with a one-line
    :class:`slabmodes.errors.CacheWarning` naming the file, and computed again.

Writing
    Records are written atomically (:func:`slabmodes.io._atomic.write_bytes`:
    a pid-stamped staging name, fsync, rename), so concurrent writers never
    interleave and a killed one leaves a staging file that the next writer into
    the folder removes.  A cache folder that cannot be written is said once (a
    warning) and the run goes on uncached.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import warnings
from pathlib import Path

import numpy as np

from ..errors import CacheWarning
from ._atomic import direct_writes, npz_bytes, remove_dead_staging_in, write_bytes

__all__ = ["FORMAT", "digest", "RecordStore"]

#: Written into every record; part of every store's key, so records of another format are never looked up.
FORMAT = "slabmodes-cache/2"
#: The NPZ entry that holds a record's JSON header.
HEADER = "__record__"
#: Cache roots already reported as unwritable in this process (say it once, not per record).
_UNWRITABLE: set = set()


def digest(obj) -> str:
    """SHA-256 (hex) of the canonical JSON of ``obj``."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=repr).encode()).hexdigest()


def payload_digest(arrays: dict) -> str:
    """SHA-256 (hex) of arrays: every name, dtype, shape and the bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(json.dumps([name, a.dtype.str, list(a.shape)]).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _warn_discarded(path: Path, reason) -> None:
    warnings.warn(f"discarded an unreadable cache record {path} ({reason}); it will be computed again",
                  CacheWarning, stacklevel=4)
    with contextlib.suppress(OSError):
        path.unlink()


def _warn_unwritable(root, exc: OSError) -> None:
    key = str(root)
    if key not in _UNWRITABLE:
        _UNWRITABLE.add(key)
        warnings.warn(f"cache folder {root} cannot be written ({exc.strerror or exc}); "
                      f"results of this run are not cached", CacheWarning, stacklevel=4)


class RecordStore:
    """A folder of records under one key; ``root=None`` stores nothing.

    Parameters
    ----------
    root : path or None
        The cache root (:func:`slabmodes.scene.default_cache_dir`).
    namespace : str
        The kind of record (``"kpoints"``, ``"projection"``, ``"design"``); the first folder level.
    key : JSON-able
        Everything the records depend on (model, slab, version, ...); hashed with :data:`FORMAT`.
    """

    def __init__(self, root, namespace: str, key):
        self.key = digest({"format": FORMAT, "namespace": namespace, "key": key})
        self.root = None if root is None else Path(root)
        self.folder = None if root is None else self.root / namespace / self.key[:2] / self.key[2:24]
        self._swept = False

    def path(self, item) -> Path:
        """The file of the record ``item`` (a JSON-able key: a k∥ in hex, a ratio triple, ...)."""
        return self.folder / (digest([self.key, item])[:24] + ".npz")

    def load(self, item, check=None) -> tuple[dict, dict] | None:
        """``(arrays, metadata)`` of the record ``item``, or None (absent, or damaged: deleted with a warning).

        ``check(arrays, metadata)`` returns what is wrong with a record that read back whole, or None.
        """
        if self.folder is None:
            return None
        path = self.path(item)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {name: z[name] for name in z.files}
        except FileNotFoundError:
            return None
        except Exception as exc:  # noqa: BLE001 - any damage (BadZipFile, bad CRC, object arrays, bad header)
            _warn_discarded(path, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
            return None
        problem, metadata = self._problem(arrays, item)
        if problem is None and check is not None:
            problem = check(arrays, metadata)
        if problem:
            _warn_discarded(path, problem)
            return None
        return arrays, metadata

    def _problem(self, arrays: dict, item) -> tuple[str | None, dict]:
        header = arrays.pop(HEADER, None)
        if header is None or header.shape != () or header.dtype.kind != "U":
            return "no record header", {}
        try:
            head = json.loads(str(header))
        except ValueError:
            return "unreadable record header", {}
        if not isinstance(head, dict) or head.get("format") != FORMAT:
            return "another record format", {}
        if head.get("record") != digest([self.key, item]):
            return "the record of another key", {}
        if head.get("sha256") != payload_digest(arrays):
            return "checksum mismatch", {}
        metadata = head.get("metadata", {})
        return (None, metadata) if isinstance(metadata, dict) else ("metadata is not a table", {})

    def store(self, item, arrays: dict, metadata: dict | None = None) -> None:
        """Write one record atomically.  A folder that cannot be written is reported once
        (:class:`CacheWarning`) and this store stops caching; nothing is raised."""
        if self.folder is None:
            return
        arrays = {name: np.asarray(a) for name, a in arrays.items() if a is not None}
        bad = [name for name, a in arrays.items() if a.dtype.kind == "O" or name == HEADER]
        if bad:
            raise ValueError(f"cache records hold numbers and strings only; {bad} cannot be stored")
        head = {"format": FORMAT, "record": digest([self.key, item]), "sha256": payload_digest(arrays),
                "metadata": metadata or {}}
        data = npz_bytes({**arrays, HEADER: np.array(json.dumps(head, sort_keys=True))})
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            if not self._swept:  # a killed writer's staging files: removed once per store
                remove_dead_staging_in(self.folder)
                self._swept = True
            with direct_writes():  # in place at once, even inside a command's output set: a kill keeps it
                write_bytes(self.path(item), data)
        except OSError as exc:
            _warn_unwritable(self.root, getattr(exc, "__cause__", None) or exc)
            self.folder = None

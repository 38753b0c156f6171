"""Per-k-point result cache, keyed by a hash of the inputs that matter (private).

One small NPZ file per (slab, window, solver, k∥): a run killed halfway keeps
every k-point it finished, and the next run loads them instead of solving.
The key holds everything the numbers depend on (model parameters, layers,
terminations, window, backend, k∥ to the last bit, the package version and
the record format), never what only changes the presentation.

Damaged records
    A record is written to a temporary file and renamed, under the folder's
    lock (so concurrent runs never interleave, and under the lock any temporary
    file is a dead writer's, removed).  A record that still does not read back
    whole (a full disk or a crash of the machine mid-write, flipped bytes: a bad
    ZIP, a bad CRC, a missing or inconsistent array) is deleted with a one-line
    :class:`slabmodes.errors.CacheWarning` and solved again.  A cache folder
    that cannot be written is said once (a warning) and the run goes on uncached.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from ..errors import CacheWarning
from ..io._atomic import FileLock, npz_bytes

__all__ = ["default_cache_dir", "KPointCache", "ObjectCache", "slab_key"]

#: Arrays of a record with one entry per mode (their lengths must agree with ``frequencies_hz``).
_PER_MODE = ("residuals", "weight_top", "weight_bottom", "mode_class", "side", "in_gap", "zak_phase_pi",
             "decay_length_layers")
_TEMPORARY = ".tmp-"
#: Cache roots already reported as unwritable in this process (say it once, not per record).
_UNWRITABLE: set = set()


def _discard(path: Path, reason) -> None:
    """Delete an unreadable record, with a one-line warning."""
    warnings.warn(f"discarded an unreadable cache record {path} ({reason}); it will be computed again",
                  CacheWarning, stacklevel=3)
    with contextlib.suppress(OSError):
        path.unlink()


def _unwritable(root, exc: OSError) -> None:
    key = str(root)
    if key not in _UNWRITABLE:
        _UNWRITABLE.add(key)
        warnings.warn(f"cache folder {root} cannot be written ({exc.strerror or exc}); "
                      f"results of this run are not cached", CacheWarning, stacklevel=3)


def _write_locked(folder: Path, target: Path, data: bytes, suffix: str) -> None:
    """Write ``data`` to ``target`` through a temporary file, holding the folder's lock."""
    folder.mkdir(parents=True, exist_ok=True)
    with FileLock(folder / ".lock", f"cache folder {folder}", blocking=True):
        for stale in folder.glob(_TEMPORARY + "*"):  # under the lock nobody else is writing
            with contextlib.suppress(OSError):
                stale.unlink()
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=_TEMPORARY, suffix=suffix)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise


def default_cache_dir() -> Path:
    """``$SLABMODES_CACHE``, else ``$XDG_CACHE_HOME/slabmodes``, else ``~/.cache/slabmodes``."""
    if os.environ.get("SLABMODES_CACHE"):
        return Path(os.environ["SLABMODES_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "slabmodes"


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=repr).encode()).hexdigest()


def slab_key(model_dict: dict, layers: int, top: str, bottom: str, window_khz, backend: str, *,
             surface: str = "001") -> str:
    """Hash of everything a slab's per-k-point spectrum depends on, except k∥ ((001) keys as before)."""
    from .. import __version__
    from ._schema import SCHEMA_VERSION

    fields = {"model": {k: float(v).hex() for k, v in model_dict.items()}, "layers": layers, "top": top,
              "bottom": bottom, "window_khz": None if window_khz is None else [float(w).hex() for w in window_khz],
              "backend": backend, "version": __version__, "record": SCHEMA_VERSION}
    if surface != "001":
        fields["surface"] = surface
    return _digest(fields)


class KPointCache:
    """A folder of per-k-point records for one slab key; ``None`` folder disables caching.

    A record holds ``frequencies_hz`` and ``certified_count`` and, when they
    were computed, ``residuals``, ``weight_top``/``weight_bottom`` (with the
    ``surface_layers`` they used) and ``vectors``.
    """

    def __init__(self, root: Path | None, key: str):
        self.folder = None if root is None else Path(root) / key[:2] / key[2:24]
        self.key = key

    def _file(self, k) -> Path:
        kk = [float(x).hex() for x in np.asarray(k, dtype=float)]
        return self.folder / (_digest([self.key, kk])[:24] + ".npz")

    def load(self, k, *, weights: int | None, vectors: bool, classified: str | None = None) -> dict | None:
        """The record at ``k`` if it holds what is needed, else None.

        ``weights`` is the ``surface_layers`` the weights must use (None: not needed);
        ``classified`` the thresholds (JSON) a classification must have used (None: not needed).
        """
        if self.folder is None:
            return None
        path = self._file(k)
        try:
            with np.load(path, allow_pickle=False) as z:
                rec = {name: z[name] for name in z.files}
        except FileNotFoundError:
            return None
        except Exception as exc:  # noqa: BLE001 - any damage (BadZipFile, bad CRC, bad header) means: solve again
            _discard(path, f"{type(exc).__name__}: {exc}")
            return None
        problem = _damage(rec)
        if problem:
            _discard(path, problem)
            return None
        if weights is not None and ("weight_top" not in rec or int(rec["surface_layers"]) != weights):
            return None
        if vectors and "vectors" not in rec:
            return None
        if classified is not None and ("classified" not in rec or str(rec["classified"]) != classified):
            return None
        rec["certified_count"] = int(rec["certified_count"])
        return rec

    def store(self, k, record: dict) -> None:
        """Write one record atomically (temporary file, then rename, under the folder's lock).

        A folder that cannot be written is reported once (:class:`CacheWarning`) and
        caching stops for this object; nothing is raised.
        """
        if self.folder is None:
            return
        data = npz_bytes({k_: v for k_, v in record.items() if v is not None})
        try:
            _write_locked(self.folder, self._file(k), data, ".npz")
        except OSError as exc:
            _unwritable(self.folder.parent.parent, exc)
            self.folder = None


def _damage(rec: dict) -> str | None:
    """What is wrong with a record that read back, or None."""
    if "frequencies_hz" not in rec or "certified_count" not in rec:
        return "frequencies_hz or certified_count missing"
    f = rec["frequencies_hz"]
    if f.ndim != 1 or f.dtype.kind != "f" or not np.all(np.isfinite(f)):
        return "frequencies_hz not a finite 1-D float array"
    if rec["certified_count"].shape != () or rec["certified_count"].dtype.kind not in "iu":
        return "certified_count not an integer"
    for name in _PER_MODE:
        if name in rec and rec[name].shape[:1] != f.shape:
            return f"{name} has {rec[name].shape[:1]} entries for {len(f)} modes"
    if "vectors" in rec and (rec["vectors"].ndim != 2 or rec["vectors"].shape[1] != len(f)):
        return f"vectors of shape {rec['vectors'].shape} for {len(f)} modes"
    return None


class ObjectCache:
    """Pickled per-k-point objects (bulk projection and Zak phases), keyed like :class:`KPointCache`.

    They depend on the model and k∥ only, so they are shared by every slab and
    every scene with the same beads.  The cache is the user's own folder, written
    only by slabmodes, so unpickling it is no more trusting than running the code.
    """

    def __init__(self, root: Path | None, what: str, model_dict: dict):
        from .. import __version__
        from ._schema import SCHEMA_VERSION

        self.key = _digest({"what": what, "model": {k: float(v).hex() for k, v in model_dict.items()},
                            "version": __version__, "record": SCHEMA_VERSION, "format": "sha256+pickle"})
        self.folder = None if root is None else Path(root) / "objects" / self.key[:24]

    def _file(self, k) -> Path:
        return self.folder / (_digest([self.key, [float(x).hex() for x in np.asarray(k, dtype=float)]])[:24] + ".pkl")

    def load(self, k):
        """The object stored at ``k``, or None (absent; or damaged: then deleted with a warning)."""
        import pickle

        if self.folder is None:
            return None
        path = self._file(k)
        try:
            blob = path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as exc:
            _discard(path, exc.strerror or exc)
            return None
        # The file is the payload's SHA-256 then the payload: a pickle with flipped bytes may still
        # load (as a wrong object), so damage is found by the digest, not by the unpickler.
        digest, payload = blob[:32], blob[32:]
        if hashlib.sha256(payload).digest() != digest:
            _discard(path, "checksum mismatch")
            return None
        try:
            return pickle.loads(payload)
        except Exception as exc:  # noqa: BLE001 - written by another version of the code
            _discard(path, f"{type(exc).__name__}: {exc}")
            return None

    def store(self, k, obj) -> None:
        """Write one object atomically; an unwritable folder is reported once and caching stops."""
        import pickle

        if self.folder is None:
            return
        payload = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            _write_locked(self.folder, self._file(k), hashlib.sha256(payload).digest() + payload, ".pkl")
        except OSError as exc:
            _unwritable(self.folder.parent.parent, exc)
            self.folder = None

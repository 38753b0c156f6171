"""Per-k-point result cache, keyed by a hash of the inputs that matter (private).

One small NPZ file per (slab, window, solver, k∥): a run killed halfway keeps
every k-point it finished, and the next run loads them instead of solving.
The key holds everything the numbers depend on (model parameters, layers,
terminations, window, backend, k∥ to the last bit, the package version and
the record format), never what only changes the presentation.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["default_cache_dir", "KPointCache", "ObjectCache", "slab_key"]


def default_cache_dir() -> Path:
    """``$SLABMODES_CACHE``, else ``$XDG_CACHE_HOME/slabmodes``, else ``~/.cache/slabmodes``."""
    if os.environ.get("SLABMODES_CACHE"):
        return Path(os.environ["SLABMODES_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "slabmodes"


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=repr).encode()).hexdigest()


def slab_key(model_dict: dict, layers: int, top: str, bottom: str, window_khz, backend: str) -> str:
    """Hash of everything a slab's per-k-point spectrum depends on, except k∥."""
    from .. import __version__
    from ._schema import SCHEMA_VERSION

    return _digest({"model": {k: float(v).hex() for k, v in model_dict.items()}, "layers": layers, "top": top,
                    "bottom": bottom, "window_khz": None if window_khz is None else [float(w).hex() for w in window_khz],
                    "backend": backend, "version": __version__, "record": SCHEMA_VERSION})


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
        except (OSError, ValueError, EOFError, KeyError):
            return None  # absent or truncated by a kill: solve again
        if weights is not None and ("weight_top" not in rec or int(rec["surface_layers"]) != weights):
            return None
        if vectors and "vectors" not in rec:
            return None
        if classified is not None and ("classified" not in rec or str(rec["classified"]) != classified):
            return None
        rec["certified_count"] = int(rec["certified_count"])
        return rec

    def store(self, k, record: dict) -> None:
        """Write one record atomically (temporary file, then rename)."""
        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self._file(k)
        fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=".tmp-", suffix=".npz")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **{k_: v for k_, v in record.items() if v is not None})
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise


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
                            "version": __version__, "record": SCHEMA_VERSION})
        self.folder = None if root is None else Path(root) / "objects" / self.key[:24]

    def _file(self, k) -> Path:
        return self.folder / (_digest([self.key, [float(x).hex() for x in np.asarray(k, dtype=float)]])[:24] + ".pkl")

    def load(self, k):
        import pickle

        if self.folder is None:
            return None
        try:
            with open(self._file(k), "rb") as fh:
                return pickle.load(fh)
        except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError, ValueError):
            return None

    def store(self, k, obj) -> None:
        import pickle

        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=".tmp-", suffix=".pkl")
        try:
            with os.fdopen(fd, "wb") as fh:
                pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, self._file(k))
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

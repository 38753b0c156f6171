"""Result files in NumPy's ``.npz`` (any result kind with its metadata).

Every array of the record (see :data:`slabmodes.io._records.ARRAY_UNITS` for
units) is one entry; ``metadata_json`` holds the JSON metadata (parameters,
N, terminations, window, backend, package versions, units).  Nothing is
pickled: the file loads with ``allow_pickle=False``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ._atomic import savez
from ._common import atomic_path, check_suffix, dumps
from ._records import from_record, to_record

__all__ = ["write", "read", "read_metadata"]


def write(path, result, *, slab=None, overwrite: bool = True) -> Path:
    """Save a result (Bands, Modes, BulkBands, SpectralMap, FieldMaps) to ``path`` (``.npz``), atomically.

    Parameters
    ----------
    path : str or Path
    result : Bands, Modes, BulkBands, SpectralMap or FieldMaps
    slab : FinalizedSlab or Slab, optional
        Required for Modes.
    overwrite : bool
    """
    path = check_suffix(path, (".npz",), "NPZ result")
    return write_archive(path, *to_record(result, slab), overwrite=overwrite)


def write_archive(path: Path, arrays: dict, meta: dict, *, overwrite: bool = True) -> Path:
    """``arrays`` and ``meta`` (as the JSON entry ``metadata_json``) in one compressed ``.npz``, atomically
    and in one write (a full disk is one error).  The archive of every slabmodes ``.npz`` file."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        with open(tmp, "wb") as fh:
            savez(fh, compressed=True, metadata_json=np.array(dumps(meta)), **arrays)
    return path


def load_archive(path: Path) -> tuple[dict, dict]:
    """``(arrays, metadata)`` of an archive written by :func:`write_archive` (no pickle)."""
    with np.load(path, allow_pickle=False) as data:
        if "metadata_json" not in data:
            raise ParameterError(f"{str(path)!r} is not a slabmodes result file (no metadata_json)")
        meta = json.loads(str(data["metadata_json"]))
        arrays = {name: data[name] for name in data.files if name != "metadata_json"}
    return arrays, meta


def _load(path):
    return load_archive(check_suffix(path, (".npz",), "NPZ result"))


def read(path):
    """Load the result saved by :func:`write`, after checking its arrays against each other."""
    return from_record(*_load(path))


def read_metadata(path) -> dict:
    """The metadata of a result file (parameters, slab, window, versions, units)."""
    return _load(path)[1]

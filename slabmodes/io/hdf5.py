"""Result files in HDF5 (``.h5`` / ``.hdf5``, through h5py): any result kind with metadata.

Layout: one dataset per array of the record at the root, each with a
``units`` attribute; the root attribute ``metadata_json`` holds the JSON
metadata (parameters, N, terminations, window, backend, package versions,
units) and scalar root attributes repeat the most used fields (``kind``,
``layers``, ``top``, ``bottom``, ``backend``) for browsing with ``h5ls``/``h5dump``.
String arrays (classifications) are stored as UTF-8 and come back as ``str``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import BackendUnavailableError, ParameterError
from ._common import atomic_path, check_suffix, dumps
from ._records import from_record, to_record

__all__ = ["write", "read", "read_metadata"]

_SUFFIXES = (".h5", ".hdf5")


def _h5py():
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - h5py is in the dev extra
        raise BackendUnavailableError("HDF5 result files need h5py: pip install h5py (or save as .npz)") from exc
    return h5py


def write(path, result, *, slab=None, overwrite: bool = True) -> Path:
    """Save a result to ``path`` (``.h5``/``.hdf5``), atomically: the record :func:`slabmodes.io.npz.write`
    writes (same parameters), each array a dataset with its unit, strings as UTF-8."""
    h5py = _h5py()
    path = check_suffix(path, _SUFFIXES, "HDF5 result")
    arrays, meta = to_record(result, slab)
    with atomic_path(path, overwrite=overwrite) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["metadata_json"] = dumps(meta)
            for key in ("kind", "layers", "top", "bottom", "backend"):
                if meta.get(key) is not None:
                    f.attrs[key] = meta[key]
            for name, value in arrays.items():
                if value.dtype.kind == "U":
                    ds = f.create_dataset(name, data=value.astype(object), dtype=h5py.string_dtype("utf-8"))
                else:
                    ds = f.create_dataset(name, data=value, compression="gzip" if value.size > 1024 else None)
                ds.attrs["units"] = meta["units"][name]
    return path


def _load(path):
    h5py = _h5py()
    path = check_suffix(path, _SUFFIXES, "HDF5 result")
    with h5py.File(path, "r") as f:
        if "metadata_json" not in f.attrs:
            raise ParameterError(f"{str(path)!r} is not a slabmodes result file (no metadata_json)")
        meta = json.loads(f.attrs["metadata_json"])
        arrays = {}
        for name in f:
            ds = f[name]
            if h5py.check_string_dtype(ds.dtype) is not None:
                arrays[name] = np.asarray(ds.asstr()[()], dtype=str)
            else:
                arrays[name] = ds[()]
    return arrays, meta


def read(path):
    """Load the result saved by :func:`write`, after checking its arrays against each other."""
    return from_record(*_load(path))


def read_metadata(path) -> dict:
    """The metadata of a result file (parameters, slab, window, versions, units)."""
    return _load(path)[1]

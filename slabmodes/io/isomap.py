"""Iso-frequency surface maps (:class:`~slabmodes.analysis.isofrequency.IsoFrequencyMap`): NPZ and PNG.

``write(path, m)`` stores every array of the map and its metadata (JSON, no pickle) in one
``.npz`` (atomically); ``read(path)`` gives the map back.  The figure of a map is
:mod:`slabmodes.plots.isomap`'s.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ._common import check_suffix, package_versions
from .npz import load_archive, write_archive

__all__ = ["write", "read", "holds_isomap"]

_KIND = "isofrequency_map"


def write(path, isomap, *, overwrite: bool = True, model: dict | None = None) -> Path:
    """Save an iso-frequency map as ``.npz`` (atomically); ``model`` (a dict) goes into the metadata."""
    path = check_suffix(path, (".npz",), "iso-frequency map")
    rings = list(isomap.rings)
    ring_points = np.concatenate(rings) if rings else np.zeros((0, 2))
    ring_offsets = np.cumsum([0] + [len(r) for r in rings]).astype(np.int64)
    meta = {"kind": _KIND, "map_kind": isomap.kind, "surface": isomap.surface, "frequency_hz": isomap.frequency_hz,
            "broadening_hz": isomap.broadening_hz, "termination": isomap.termination, "side": isomap.side,
            "layers": isomap.layers, "elapsed_s": isomap.elapsed_s, "point_names": list(isomap.points),
            "units": {"k": "pi/a", "values": "1/Hz", "frequency": "Hz"}, "model": model,
            "versions": package_versions()}
    arrays = {"kx_pi_over_a": isomap.kx_pi_over_a, "ky_pi_over_a": isomap.ky_pi_over_a,
              "values_per_hz": isomap.values_per_hz, "zone_corners_pi_over_a": isomap.zone_corners_pi_over_a,
              "point_k_pi_over_a": np.array([isomap.points[p] for p in isomap.points]).reshape(-1, 2),
              "ring_points_pi_over_a": ring_points, "ring_offsets": ring_offsets,
              "ring_frequency_khz": np.array(isomap.ring_frequency_khz, dtype=float).reshape(-1, 2)}
    return write_archive(path, arrays, meta, overwrite=overwrite)


def holds_isomap(path) -> bool:
    """Whether ``path`` is an ``.npz`` written by :func:`write` (its metadata says so; nothing else is read)."""
    path = Path(path)
    if path.suffix.lower() != ".npz" or not path.is_file():
        return False
    try:
        with np.load(path, allow_pickle=False) as data:
            if "metadata_json" not in data.files:
                return False
            return json.loads(str(data["metadata_json"])).get("kind") == _KIND
    except (OSError, ValueError):
        return False  # not an archive: the result readers name the problem


def read_metadata(path) -> dict:
    """The metadata of a map written by :func:`write`."""
    return load_archive(check_suffix(path, (".npz",), "iso-frequency map"))[1]


def read(path):
    """The :class:`IsoFrequencyMap` saved by :func:`write`."""
    from ..analysis.isofrequency import IsoFrequencyMap

    a, meta = load_archive(check_suffix(path, (".npz",), "iso-frequency map"))
    if meta.get("kind") != _KIND:
        raise ParameterError(f"{str(path)!r} holds a {meta.get('kind')!r}, not an iso-frequency map")
    off = a["ring_offsets"]
    rings = tuple(a["ring_points_pi_over_a"][off[i]:off[i + 1]] for i in range(len(off) - 1))
    return IsoFrequencyMap(kind=meta["map_kind"], surface=meta["surface"], frequency_hz=meta["frequency_hz"],
                           broadening_hz=meta["broadening_hz"], termination=meta["termination"], side=meta["side"],
                           kx_pi_over_a=a["kx_pi_over_a"], ky_pi_over_a=a["ky_pi_over_a"],
                           values_per_hz=a["values_per_hz"], zone_corners_pi_over_a=a["zone_corners_pi_over_a"],
                           points=dict(zip(meta["point_names"], a["point_k_pi_over_a"])), rings=rings,
                           ring_frequency_khz=tuple(map(tuple, a["ring_frequency_khz"])), layers=meta["layers"],
                           elapsed_s=meta["elapsed_s"])

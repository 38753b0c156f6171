"""Bands and Modes as flat named arrays plus JSON metadata: the schema of the result files (private).

Both file formats (NPZ, HDF5) store exactly this record, so what one writes the
other can hold and the round trip is the same code.
"""
from __future__ import annotations

import datetime

import numpy as np

from ..errors import ParameterError
from ..lattice.paths import KPath
from ._common import package_versions

__all__ = ["SCHEMA", "to_record", "from_record", "ARRAY_UNITS"]

SCHEMA = "slabmodes-result/1"

#: Units of every array a result file can hold.
ARRAY_UNITS = {
    "k_pi_over_a": "pi/a", "k_index": "1 (index into k_pi_over_a)", "frequencies_hz": "Hz",
    "certified_counts": "1 (modes in the window, inertia count)", "residuals": "1 (||Kx - w^2 Mx|| / (||K||_1 ||x||))",
    "weight_top": "1 (kinetic-energy share of the top surface layers)",
    "weight_bottom": "1 (kinetic-energy share of the bottom surface layers)",
    "path_k_pi_over_a": "pi/a", "path_distance": "pi/a", "path_tick_distance": "pi/a",
    "vectors": "m for u, rad for w (M-orthonormal: q^H M q = 1 with M in kg, kg m^2)",
}
_EXTRA = "extra__"
_BANDS_OPTIONAL = ("residuals", "weight_top", "weight_bottom")


def _slab_metadata(slab) -> dict:
    d = getattr(slab, "description", slab)
    return {"layers": d.layers, "top": d.top, "bottom": d.bottom, "model": d.model.to_dict()}


def _array(x):
    a = np.asarray(x)
    if a.dtype == object:
        a = a.astype(str)  # classification labels: store as fixed-width unicode, never pickled
    return a


def to_record(result, slab=None) -> tuple[dict, dict]:
    """``(arrays, metadata)`` of a :class:`Bands` or :class:`Modes`.

    Parameters
    ----------
    result : Bands or Modes
    slab : FinalizedSlab or Slab, optional
        Required for Modes (a Modes does not know its slab); ignored for Bands.
    """
    from ..solvers import Bands, Modes

    meta = {"schema": SCHEMA, "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "versions": package_versions()}
    if isinstance(result, Bands):
        arrays = {name: np.asarray(getattr(result, name)) for name in
                  ("k_pi_over_a", "k_index", "frequencies_hz", "certified_counts")}
        for name in _BANDS_OPTIONAL:
            if getattr(result, name) is not None:
                arrays[name] = np.asarray(getattr(result, name))
        if result.path is not None:
            arrays.update(path_k_pi_over_a=result.path.k_pi_over_a, path_distance=result.path.distance,
                          path_tick_distance=result.path.tick_distance)
        for name, value in result.extra.items():
            arrays[_EXTRA + name] = _array(value)
        meta.update(kind="Bands", layers=result.layers, top=result.top, bottom=result.bottom, model=result.model,
                    window_hz=result.window_hz, backend=result.backend, surface_layers=result.surface_layers,
                    path_tick_labels=list(result.path.tick_labels) if result.path is not None else None,
                    extra=list(result.extra))
    elif isinstance(result, Modes):
        if slab is None:
            raise ParameterError("saving Modes needs the slab they belong to (slab=...)")
        arrays = {"frequencies_hz": np.asarray(result.frequencies_hz),
                  "k_pi_over_a": np.asarray(result.k_pi_over_a, dtype=float)}
        if result.vectors is not None:
            arrays["vectors"] = np.asarray(result.vectors)
        if result.residuals is not None:
            arrays["residuals"] = np.asarray(result.residuals)
        meta.update(kind="Modes", **_slab_metadata(slab), window_hz=result.window_hz, backend=result.backend,
                    certified_count=result.certified_count, info=result.info)
    else:
        raise ParameterError(f"can save Bands or Modes, got {type(result).__name__}")
    meta["arrays"] = sorted(arrays)
    meta["units"] = {name: ARRAY_UNITS.get(name, "1") for name in arrays}
    return arrays, meta


def _window(value):
    return None if value is None else tuple(float(x) for x in value)


def from_record(arrays: dict, meta: dict):
    """Inverse of :func:`to_record`: a :class:`Bands` or :class:`Modes`."""
    from ..solvers import Bands, Modes

    if meta.get("schema") != SCHEMA:
        raise ParameterError(f"not a slabmodes result file (schema {meta.get('schema')!r}, expected {SCHEMA!r})")
    kind = meta.get("kind")
    if kind == "Bands":
        path = None
        if "path_k_pi_over_a" in arrays:
            path = KPath(arrays["path_k_pi_over_a"], arrays["path_distance"], arrays["path_tick_distance"],
                         tuple(meta["path_tick_labels"]))
        extra = {name: arrays[_EXTRA + name] for name in meta.get("extra", [])}
        return Bands(k_pi_over_a=arrays["k_pi_over_a"], k_index=arrays["k_index"],
                     frequencies_hz=arrays["frequencies_hz"], certified_counts=arrays["certified_counts"],
                     **{name: arrays.get(name) for name in _BANDS_OPTIONAL}, layers=int(meta["layers"]),
                     top=meta["top"], bottom=meta["bottom"], model=meta["model"], window_hz=_window(meta["window_hz"]),
                     backend=meta["backend"], surface_layers=int(meta["surface_layers"]), path=path, extra=extra)
    if kind == "Modes":
        return Modes(frequencies_hz=arrays["frequencies_hz"], vectors=arrays.get("vectors"),
                     residuals=arrays.get("residuals"), certified_count=meta["certified_count"],
                     backend=meta["backend"], k_pi_over_a=arrays["k_pi_over_a"], window_hz=_window(meta["window_hz"]),
                     info=meta["info"])
    raise ParameterError(f"unknown result kind {kind!r} (expected Bands or Modes)")


def slab_from_metadata(meta: dict):
    """The :class:`Slab` description a result file was computed for."""
    from ..assembly import Slab
    from ..model import GranularModel

    return Slab(int(meta["layers"]), top=meta["top"], bottom=meta["bottom"], model=GranularModel.from_dict(meta["model"]))

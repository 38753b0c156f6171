"""Design sweeps (:class:`slabmodes.design.Sweep`) in NPZ or HDF5, with units and the swept axes.

The same conventions as the Bands/Modes result files (:mod:`.npz`, :mod:`.hdf5`):
one named array per quantity, ``metadata_json`` with the schema, the axes
(name, unit, linear or log), k∥, terminations, outputs, fixed knobs, the gap
followed, package versions and the unit of every array; written atomically;
nothing pickled.  In HDF5 every dataset carries a ``units`` attribute.

Arrays (``G`` is the grid shape, ``n_1`` or ``(n_1, n_2)``):

=============================  =====================  ==========================================
name                           shape                  units
=============================  =====================  ==========================================
``axis_<i>``                   ``(n_i,)``             the knob's unit
``gap_lower_hz``, ``_upper``   ``G``                  Hz (NaN: gap closed)
``band_min_hz``, ``_max``      ``G + (6,)``           Hz
``state_frequency_hz``         ``G + (n_term, m)``    Hz (NaN: no such state)
``state_decay_length_layers``  ``G + (n_term, m)``    layers
``state_class``                ``G + (n_term, m)``    "topological", "trivial" or ""
``zak_phase_pi``               ``G``                  pi
``complete_gap_lower_hz`` ...  ``G``                  Hz
=============================  =====================  ==========================================
"""
from __future__ import annotations

import datetime
import json
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ._common import atomic_path, check_suffix, dumps, package_versions

__all__ = ["SCHEMA", "write", "read", "read_metadata"]

SCHEMA = "slabmodes-sweep/1"
_SUFFIXES = (".npz", ".h5", ".hdf5")
_UNITS = {"gap_lower_hz": "Hz", "gap_upper_hz": "Hz", "band_min_hz": "Hz", "band_max_hz": "Hz",
          "state_frequency_hz": "Hz", "state_decay_length_layers": "layers (a/2)", "state_class": "1",
          "zak_phase_pi": "pi", "complete_gap_lower_hz": "Hz", "complete_gap_upper_hz": "Hz"}


def _record(sweep) -> tuple[dict, dict]:
    arrays = {f"axis_{i}": np.asarray(a.values, dtype=float) for i, a in enumerate(sweep.axes)}
    lo, hi = sweep.gap_edges_hz()
    arrays.update(gap_lower_hz=lo, gap_upper_hz=hi,
                  band_min_hz=np.array([p.band_min_hz for p in sweep.points]).reshape(sweep.shape + (6,)),
                  band_max_hz=np.array([p.band_max_hz for p in sweep.points]).reshape(sweep.shape + (6,)))
    if "states" in sweep.outputs:
        arrays["state_frequency_hz"] = sweep.state_array("frequency_hz")
        if "decay" in sweep.outputs:
            arrays["state_decay_length_layers"] = sweep.state_array("decay_length_layers")
        if "class" in sweep.outputs:
            cls = np.full(arrays["state_frequency_hz"].shape, "", dtype="U11").reshape(len(sweep.points),
                                                                                       len(sweep.terminations), -1)
            for i, p in enumerate(sweep.points):
                for j, t in enumerate(sweep.terminations):
                    names = [s.mode_class or "" for s in p.states if s.termination == t]
                    cls[i, j, :len(names)] = names
            arrays["state_class"] = cls.reshape(arrays["state_frequency_hz"].shape)
            arrays["zak_phase_pi"] = np.array([np.nan if p.zak_phase_pi is None else p.zak_phase_pi
                                               for p in sweep.points]).reshape(sweep.shape)
    if "complete_gap" in sweep.outputs:
        g = [p.complete_gap_hz or (np.nan, np.nan) for p in sweep.points]
        arrays["complete_gap_lower_hz"] = np.array([x[0] for x in g]).reshape(sweep.shape)
        arrays["complete_gap_upper_hz"] = np.array([x[1] for x in g]).reshape(sweep.shape)
    units = {name: _UNITS.get(name, "1") for name in arrays}
    for i, a in enumerate(sweep.axes):
        units[f"axis_{i}"] = a.unit
    meta = {"schema": SCHEMA, "kind": "Sweep",
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "versions": package_versions(),
            "axes": [{"name": a.name, "unit": a.unit, "log": a.log, "array": f"axis_{i}"}
                     for i, a in enumerate(sweep.axes)],
            "k_pi_over_a": [float(x) for x in sweep.k_pi_over_a], "terminations": list(sweep.terminations),
            "outputs": list(sweep.outputs), "fixed": dict(sweep.fixed), "bands_below": sweep.bands_below,
            "side": "top", "arrays": sorted(arrays), "units": units}
    return arrays, meta


def write(path, sweep, *, overwrite: bool = True) -> Path:
    """Save a Sweep to ``path`` (``.npz``, ``.h5`` or ``.hdf5``), atomically."""
    path = check_suffix(path, _SUFFIXES, "sweep result")
    arrays, meta = _record(sweep)
    with atomic_path(path, overwrite=overwrite) as tmp:
        if path.suffix.lower() == ".npz":
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, metadata_json=np.array(dumps(meta)), **arrays)
        else:
            from .hdf5 import _h5py

            h5py = _h5py()
            with h5py.File(tmp, "w") as f:
                f.attrs["metadata_json"] = dumps(meta)
                f.attrs["kind"] = "Sweep"
                for name, value in arrays.items():
                    if value.dtype.kind == "U":
                        ds = f.create_dataset(name, data=value.astype(object), dtype=h5py.string_dtype("utf-8"))
                    else:
                        ds = f.create_dataset(name, data=value)
                    ds.attrs["units"] = meta["units"][name]
    return path


def _load(path):
    path = check_suffix(path, _SUFFIXES, "sweep result")
    if path.suffix.lower() == ".npz":
        with np.load(path, allow_pickle=False) as data:
            if "metadata_json" not in data:
                raise ParameterError(f"{str(path)!r} is not a slabmodes sweep file (no metadata_json)")
            meta = json.loads(str(data["metadata_json"]))
            arrays = {name: data[name] for name in data.files if name != "metadata_json"}
    else:
        from .hdf5 import _h5py

        h5py = _h5py()
        with h5py.File(path, "r") as f:
            if "metadata_json" not in f.attrs:
                raise ParameterError(f"{str(path)!r} is not a slabmodes sweep file (no metadata_json)")
            meta = json.loads(f.attrs["metadata_json"])
            arrays = {}
            for name in f:
                ds = f[name]
                arrays[name] = (np.asarray(ds.asstr()[()], dtype=str) if h5py.check_string_dtype(ds.dtype)
                                is not None else ds[()])
    if meta.get("schema") != SCHEMA:
        raise ParameterError(f"{str(path)!r} is not a slabmodes sweep file (schema {meta.get('schema')!r})")
    return arrays, meta


def read_metadata(path) -> dict:
    """The metadata of a sweep file (axes, k∥, terminations, units, versions)."""
    return _load(path)[1]


def read(path):
    """The :class:`slabmodes.design.Sweep` saved by :func:`write`."""
    import itertools

    from ..design import Axis, PointResult, Sweep, SurfaceState

    arrays, meta = _load(path)
    axes = tuple(Axis(a["name"], arrays[a["array"]], bool(a["log"])) for a in meta["axes"])
    shape = tuple(len(a.values) for a in axes)
    n = int(np.prod(shape))
    flat = {name: np.asarray(v).reshape((n,) + np.asarray(v).shape[len(shape):]) for name, v in arrays.items()
            if not name.startswith("axis_")}
    terms = tuple(meta["terminations"])
    outputs = tuple(meta["outputs"])
    points = []
    for i, combo in enumerate(itertools.product(*[a.values for a in axes])):
        states = []
        if "state_frequency_hz" in flat:
            for j, t in enumerate(terms):
                for m, f in enumerate(flat["state_frequency_hz"][i, j]):
                    if np.isnan(f):
                        continue
                    xi = flat["state_decay_length_layers"][i, j, m] if "state_decay_length_layers" in flat else None
                    cls = str(flat["state_class"][i, j, m]) or None if "state_class" in flat else None
                    states.append(SurfaceState(float(f), t, meta.get("side", "top"), cls,
                                               None if xi is None or not np.isfinite(xi) else float(xi)))
        lo, hi = flat["gap_lower_hz"][i], flat["gap_upper_hz"][i]
        zak = flat["zak_phase_pi"][i] if "zak_phase_pi" in flat else np.nan
        complete = None
        if "complete_gap_lower_hz" in flat and np.isfinite(flat["complete_gap_lower_hz"][i]):
            complete = (float(flat["complete_gap_lower_hz"][i]), float(flat["complete_gap_upper_hz"][i]))
        params = {**meta["fixed"], **{a.name: float(x) for a, x in zip(axes, combo)}}
        points.append(PointResult(params=params, gap_hz=None if np.isnan(lo) else (float(lo), float(hi)),
                                  bands_below=meta["bands_below"], band_min_hz=flat["band_min_hz"][i],
                                  band_max_hz=flat["band_max_hz"][i], states=tuple(states),
                                  zak_phase_pi=None if np.isnan(zak) else float(zak), complete_gap_hz=complete,
                                  outputs=outputs))
    return Sweep(axes=axes, k_pi_over_a=np.asarray(meta["k_pi_over_a"]), terminations=terms, outputs=outputs,
                 fixed=dict(meta["fixed"]), bands_below=meta["bands_below"], points=points)

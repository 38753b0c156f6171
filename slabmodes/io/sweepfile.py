"""Design sweeps (:class:`slabmodes.design.Sweep`) as result files: kind ``Sweep`` of the one result schema.

The record (arrays, metadata, units, read-time checks) is defined here and
stored by :mod:`.npz` / :mod:`.hdf5` like every other kind, so
:func:`slabmodes.io.save_result`, :func:`~slabmodes.io.load_result` and
``slabmodes plot FILE`` handle sweep files too; :func:`write` and :func:`read`
are those two calls.  The metadata holds the axes (name, unit, linear or log),
k∥, terminations, outputs, fixed knobs, the gap followed and the model of the
fixed design; every array has its unit (in HDF5 also as a ``units`` attribute).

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

from pathlib import Path

import numpy as np

__all__ = ["write", "read", "read_metadata", "record", "check", "build"]

_UNITS = {"gap_lower_hz": "Hz", "gap_upper_hz": "Hz", "band_min_hz": "Hz", "band_max_hz": "Hz",
          "state_frequency_hz": "Hz", "state_decay_length_layers": "layers (a/2)", "state_class": "1",
          "zak_phase_pi": "pi", "complete_gap_lower_hz": "Hz", "complete_gap_upper_hz": "Hz"}


def record(sweep) -> tuple[dict, dict, dict]:
    """``(arrays, metadata fields, units)`` of a Sweep (module docstring)."""
    from ..design import model_of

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
    fields = {"model": model_of(sweep.fixed).to_dict(),
              "axes": [{"name": a.name, "unit": a.unit, "log": a.log, "array": f"axis_{i}"}
                       for i, a in enumerate(sweep.axes)],
              "k_pi_over_a": [float(x) for x in sweep.k_pi_over_a], "terminations": list(sweep.terminations),
              "outputs": list(sweep.outputs), "fixed": dict(sweep.fixed), "bands_below": sweep.bands_below,
              "side": "top"}
    return arrays, fields, units


def write(path, sweep, *, overwrite: bool = True) -> Path:
    """Save a Sweep to ``path`` (``.npz``, ``.h5`` or ``.hdf5``), atomically (:func:`slabmodes.io.save_result`)."""
    from . import save_result

    return save_result(path, sweep, overwrite=overwrite)


def read_metadata(path) -> dict:
    """The metadata of a sweep file (axes, k∥, terminations, units, versions)."""
    from . import result_metadata

    return result_metadata(path)


def check(c) -> None:
    """Read-time checks of a Sweep record (a :class:`slabmodes.io._records._Checker`)."""
    axes = c.meta.get("axes")
    if not isinstance(axes, list) or not 1 <= len(axes) <= 2:
        c.fail(f"axes = {axes!r}, expected a list of one or two axes")
    shape = []
    for a in axes:
        values = c.finite(a.get("array", ""))
        c.shape(a["array"], (None,))
        shape.append(len(values))
    shape = tuple(shape)
    terms = c.meta.get("terminations") or []
    for name in ("gap_lower_hz", "gap_upper_hz"):
        c.shape(name, shape)
    for name in ("band_min_hz", "band_max_hz"):
        c.finite(name)
        c.shape(name, shape + (6,))
    lo, hi = c.get("gap_lower_hz"), c.get("gap_upper_hz")
    if np.any(np.isnan(lo) != np.isnan(hi)) or np.any(hi[np.isfinite(hi)] <= lo[np.isfinite(lo)]):
        c.fail("gap_lower_hz and gap_upper_hz disagree (NaN in one only, or lower >= upper)")
    f = c.shape("state_frequency_hz", shape + (len(terms), None), optional=True)
    for name in ("state_decay_length_layers", "state_class"):
        if name in c.arrays:
            if f is None:
                c.fail(f"{name} without state_frequency_hz")
            c.shape(name, f.shape)
    for name in ("zak_phase_pi", "complete_gap_lower_hz", "complete_gap_upper_hz"):
        c.shape(name, shape, optional=True)


def build(arrays: dict, meta: dict):
    """The Sweep of a checked record."""
    return _build(arrays, meta)


def read(path):
    """The :class:`slabmodes.design.Sweep` saved by :func:`write` (:func:`slabmodes.io.load_result`)."""
    from . import load_result
    from ..errors import ParameterError

    result = load_result(path)
    if type(result).__name__ != "Sweep":
        raise ParameterError(f"{str(path)!r} holds {type(result).__name__}, not a design sweep")
    return result


def _build(arrays: dict, meta: dict):
    import itertools

    from ..design import Axis, PointResult, Sweep, SurfaceState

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

"""Every result kind as flat named arrays plus JSON metadata: the schema of the result files (private).

Both file formats (NPZ, HDF5) store exactly this record, so what one writes the
other can hold and the round trip is the same code.  Every record carries the
schema, its kind, the model, the units of every array and the package
versions; :func:`from_record` checks the arrays against each other (shapes,
finiteness, index ranges) and names the first inconsistency in one line.

=============  ==========================================================
kind           written by
=============  ==========================================================
Bands          ``slabmodes path -o``, ``plot --save``, scene ``result``
Modes          ``export --save-modes``, scene ``modes``
BulkBands      scene ``result`` of a bulk scene (fig1b)
SpectralMap    ``slabmodes spectral``, scene ``spectral_map``
FieldMaps      scene ``response`` data (fig4-launch)
Sweep          ``slabmodes sweep -o``, scene ``sweep_result`` (record in :mod:`.sweepfile`)
Transient      ``slabmodes transient -o``, scene ``transient`` (record in :mod:`slabmodes.transient._result`)
=============  ==========================================================
"""
from __future__ import annotations

import datetime

import numpy as np

from ..errors import ParameterError
from ..lattice.paths import KPath
from ._common import package_versions
from ._kinds import BulkBands, FieldMaps, SpectralMap

__all__ = ["SCHEMA", "KINDS", "to_record", "from_record", "ARRAY_UNITS"]

SCHEMA = "slabmodes-result/1"

#: The kinds a result file can hold.
KINDS = ("Bands", "Modes", "BulkBands", "SpectralMap", "FieldMaps", "Sweep", "Transient")

#: Units of every array a result file can hold (FieldMaps entries are named ``<array>__<tag>``).
ARRAY_UNITS = {
    "k_pi_over_a": "pi/a", "k_index": "1 (index into k_pi_over_a)", "frequencies_hz": "Hz",
    "certified_counts": "1 (modes in the window, inertia count)", "residuals": "1 (||Kx - w^2 Mx|| / (||K||_1 ||x||))",
    "weight_top": "1 (kinetic-energy share of the top surface layers)",
    "weight_bottom": "1 (kinetic-energy share of the bottom surface layers)",
    "path_k_pi_over_a": "pi/a", "path_distance": "pi/a", "path_tick_distance": "pi/a",
    "vectors": "m for u, rad for w (M-orthonormal: q^H M q = 1 with M in kg, kg m^2)",
    "distance_pi_over_a": "pi/a", "tick_distance_pi_over_a": "pi/a", "spectral_function_per_hz": "1/Hz",
    "band_min_hz": "Hz", "band_max_hz": "Hz", "surface_state_k_index": "1 (index into k_pi_over_a)",
    "surface_state_frequency_hz": "Hz", "surface_state_sector": "1 (mirror sector: even, odd or none)",
    "surface_state_binding": "1 (bound, bound_in_continuum or resonance)",
    "surface_state_in_gap": "1 (inside a gap of the full projection)", "displacement_map_m": "m", "rotation_map_rad": "rad",
    "profile": "1 (layer share of the kinetic energy)",
}
_EXTRA = "extra__"
_BANDS_OPTIONAL = ("residuals", "weight_top", "weight_bottom")
_SPECTRAL_OPTIONAL = ("band_min_hz", "band_max_hz", "surface_state_k_index", "surface_state_frequency_hz",
                      "surface_state_sector", "surface_state_binding", "surface_state_in_gap")
#: Per-pole labels of a SpectralMap and the values each may hold (analysis.poles.SurfacePole).
_POLE_LABELS = {"surface_state_sector": ("even", "odd", "none"),
                "surface_state_binding": ("bound", "bound_in_continuum", "resonance")}
#: The path arrays BulkBands and SpectralMap begin with (:class:`._kinds._PathFrequencies`).
_PATH_ARRAYS = ("k_pi_over_a", "distance_pi_over_a", "tick_distance_pi_over_a", "frequencies_hz")
_MAP_ARRAYS = ("displacement_map_m", "rotation_map_rad", "profile")


def _slab_metadata(slab) -> dict:
    d = getattr(slab, "description", slab)
    meta = {"layers": d.layers, "top": d.top, "bottom": d.bottom, "model": d.model.to_dict()}
    return meta | _surface_metadata(getattr(d, "surface", "001"))


def _surface_metadata(surface: str) -> dict:
    # (001) records stay as they were; other cuts say which they are
    return {} if surface == "001" else {"surface": surface}


def _array(x):
    a = np.asarray(x)
    if a.dtype == object:
        a = a.astype(str)  # classification labels: store as fixed-width unicode, never pickled
    return a


def to_record(result, slab=None) -> tuple[dict, dict]:
    """``(arrays, metadata)`` of any result kind (:data:`KINDS`).

    Parameters
    ----------
    result : Bands, Modes, BulkBands, SpectralMap or FieldMaps
    slab : FinalizedSlab or Slab, optional
        Required for Modes (a Modes does not know its slab); ignored otherwise.
    """
    from ..design import Sweep
    from ..solvers import Bands, Modes

    own_units = {}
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
                    extra=list(result.extra), **_surface_metadata(getattr(result, "surface", "001")))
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
    elif isinstance(result, BulkBands):
        arrays = {name: np.asarray(getattr(result, name), dtype=float) for name in _PATH_ARRAYS}
        meta.update(kind="BulkBands", model=result.model, tick_labels=list(result.tick_labels))
    elif isinstance(result, SpectralMap):
        arrays = {name: np.asarray(getattr(result, name), dtype=float) for name in
                  (*_PATH_ARRAYS, "spectral_function_per_hz")}
        for name in _SPECTRAL_OPTIONAL:
            if getattr(result, name) is not None:
                arrays[name] = _array(getattr(result, name))
        meta.update(kind="SpectralMap", model=result.model, tick_labels=list(result.tick_labels),
                    termination=result.termination, side=result.side, broadening_khz=float(result.broadening_khz))
    elif isinstance(result, FieldMaps):
        arrays = {"frequencies_hz": np.asarray(result.frequencies_hz, dtype=float)}
        for tag, u, w, p in zip(result.tags, result.displacement_maps_m, result.rotation_maps_rad, result.profiles):
            for name, value in zip(_MAP_ARRAYS, (u, w, p)):
                arrays[f"{name}__{tag}"] = np.asarray(value, dtype=float)
        meta.update(kind="FieldMaps", model=result.model, tags=list(result.tags), options=result.options)
    elif isinstance(result, Sweep):
        from .sweepfile import record

        arrays, fields, own_units = record(result)
        meta.update(kind="Sweep", **fields)
    elif type(result).__name__ == "TransientResult":  # slabmodes.transient, imported only when used
        from ..transient._result import record as transient_record

        arrays, fields, own_units = transient_record(result)
        meta.update(kind="Transient", **fields)
    else:
        raise ParameterError(f"can save {', '.join(KINDS)}, got {type(result).__name__}")
    meta["arrays"] = sorted(arrays)
    meta["units"] = {name: ARRAY_UNITS.get(name.split("__")[0] if "__" in name and not name.startswith(_EXTRA)
                                           else name, "1") for name in arrays}
    meta["units"].update(own_units)  # a kind whose units depend on the record (a sweep's axes)
    return arrays, meta


def _window(value):
    return None if value is None else tuple(float(x) for x in value)


class _Checker:
    """Checks of a record's arrays against each other; the first failure is one ParameterError line."""

    def __init__(self, arrays: dict, meta: dict):
        self.arrays, self.meta = arrays, meta

    def fail(self, message: str):
        raise ParameterError(f"inconsistent {self.meta.get('kind')} result file: {message}")

    def get(self, name: str, *, optional: bool = False):
        if name not in self.arrays:
            if optional:
                return None
            self.fail(f"array {name!r} is missing")
        return self.arrays[name]

    def shape(self, name: str, expected: tuple, *, optional: bool = False):
        """``expected`` holds ints and None (any size)."""
        a = self.get(name, optional=optional)
        if a is None:
            return None
        if a.ndim != len(expected) or any(e is not None and e != n for e, n in zip(expected, a.shape)):
            want = "(" + ", ".join("*" if e is None else str(e) for e in expected) + ("," if len(expected) == 1 else "") + ")"
            self.fail(f"{name} has shape {a.shape}, expected {want}")
        return a

    def finite(self, name: str, *, optional: bool = False, minimum: float | None = None):
        a = self.get(name, optional=optional)
        if a is None:
            return None
        if a.dtype.kind not in "biufc":
            self.fail(f"{name} is not numeric (dtype {a.dtype})")
        if not np.all(np.isfinite(a)):
            self.fail(f"{name} holds {int(np.size(a) - np.isfinite(a).sum())} non-finite values")
        if minimum is not None and a.size and a.min() < minimum:
            self.fail(f"{name} holds {a.min():g} < {minimum:g}")
        return a

    def index(self, name: str, size: int, *, optional: bool = False):
        a = self.get(name, optional=optional)
        if a is None:
            return None
        if a.dtype.kind not in "iu":
            self.fail(f"{name} is not an integer array (dtype {a.dtype})")
        if a.size and (a.min() < 0 or a.max() >= size):
            self.fail(f"{name} runs over {a.min()}..{a.max()}, outside 0..{size - 1}")
        return a

    def count(self, key: str, *, minimum: int = 0) -> int:
        value = self.meta.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
            self.fail(f"{key} = {value!r}, expected an integer >= {minimum}")
        return int(value)


def _check_bands(c: _Checker) -> None:
    layers = c.count("layers", minimum=1)
    surface = c.count("surface_layers", minimum=1)
    if surface > layers:
        c.fail(f"surface_layers = {surface} exceeds layers = {layers}")
    k = c.finite("k_pi_over_a")
    c.shape("k_pi_over_a", (None, 2))
    n_k = len(k)
    f = c.finite("frequencies_hz")
    c.shape("frequencies_hz", (None,))
    n = len(f)
    k_index = c.index("k_index", n_k)
    c.shape("k_index", (n,))
    if n and np.any(np.diff(k_index) < 0):
        c.fail("k_index is not non-decreasing")
    counts = c.index("certified_counts", n + 1)
    c.shape("certified_counts", (n_k,))
    found = np.bincount(k_index, minlength=n_k) if n_k else np.zeros(0, int)
    if np.any(found != counts):
        i = int(np.flatnonzero(found != counts)[0])
        c.fail(f"k-point {i} holds {found[i]} modes but certified_counts[{i}] = {counts[i]}")
    for name in _BANDS_OPTIONAL:
        c.finite(name, optional=True, minimum=0.0)
        c.shape(name, (n,), optional=True)
    for name in ("weight_top", "weight_bottom"):
        w = c.get(name, optional=True)
        if w is not None and w.size and w.max() > 1 + 1e-9:  # energy shares, rounding aside
            c.fail(f"{name} holds {w.max():g} > 1")
    if "path_k_pi_over_a" in c.arrays:
        c.shape("path_k_pi_over_a", (n_k, 2))
        c.finite("path_distance")
        c.shape("path_distance", (n_k,))
        ticks = c.finite("path_tick_distance")
        if len(c.meta.get("path_tick_labels") or ()) != len(ticks):
            c.fail(f"{len(ticks)} path ticks but {len(c.meta.get('path_tick_labels') or ())} labels")
    for name in c.meta.get("extra", []):
        c.shape(_EXTRA + name, (n,))


def _check_modes(c: _Checker) -> None:
    layers = c.count("layers", minimum=1)
    f = c.finite("frequencies_hz")
    c.shape("frequencies_hz", (None,))
    c.finite("k_pi_over_a")
    c.shape("k_pi_over_a", (2,))
    c.finite("residuals", optional=True, minimum=0.0)
    c.shape("residuals", (len(f),), optional=True)
    c.finite("vectors", optional=True)
    c.shape("vectors", (6 * layers, len(f)), optional=True)
    if c.meta.get("certified_count") is not None:
        c.count("certified_count")


def _check_path(c: _Checker, dim: int) -> int:
    k = c.finite("k_pi_over_a")
    c.shape("k_pi_over_a", (None, dim))
    c.finite("distance_pi_over_a")
    c.shape("distance_pi_over_a", (len(k),))
    ticks = c.finite("tick_distance_pi_over_a")
    c.shape("tick_distance_pi_over_a", (None,))
    if len(c.meta.get("tick_labels") or ()) != len(ticks):
        c.fail(f"{len(ticks)} ticks but {len(c.meta.get('tick_labels') or ())} tick labels")
    return len(k)


def _check_bulk(c: _Checker) -> None:
    n_k = _check_path(c, 3)
    c.finite("frequencies_hz")
    c.shape("frequencies_hz", (n_k, 6))


def _check_spectral(c: _Checker) -> None:
    n_k = _check_path(c, 2)
    f = c.finite("frequencies_hz", minimum=0.0)
    c.shape("frequencies_hz", (None,))
    c.finite("spectral_function_per_hz", minimum=0.0)
    c.shape("spectral_function_per_hz", (n_k, len(f)))
    for name in ("band_min_hz", "band_max_hz"):
        c.finite(name, optional=True)
        c.shape(name, (n_k, 6), optional=True)
    if ("surface_state_k_index" in c.arrays) != ("surface_state_frequency_hz" in c.arrays):
        c.fail("surface_state_k_index and surface_state_frequency_hz come together")
    idx = c.index("surface_state_k_index", n_k, optional=True)
    if idx is not None:
        c.shape("surface_state_k_index", (None,))
        c.finite("surface_state_frequency_hz")
        c.shape("surface_state_frequency_hz", (len(idx),))
    labels = [name for name in (*_POLE_LABELS, "surface_state_in_gap") if name in c.arrays]
    if labels and (idx is None or len(labels) != 3):
        c.fail("surface_state_sector, surface_state_binding and surface_state_in_gap come together, "
               "with surface_state_k_index")
    if labels:
        for name, allowed in _POLE_LABELS.items():
            a = c.shape(name, (len(idx),))
            bad = sorted(set(a.astype(str).tolist()) - set(allowed)) if a.dtype.kind == "U" else [str(a.dtype)]
            if bad:
                c.fail(f"{name} holds {bad[0]!r}, expected one of {', '.join(allowed)}")
        if c.shape("surface_state_in_gap", (len(idx),)).dtype.kind != "b":
            c.fail(f"surface_state_in_gap is not boolean (dtype {c.arrays['surface_state_in_gap'].dtype})")
    b = c.meta.get("broadening_khz")
    if not isinstance(b, (int, float)) or not np.isfinite(b) or b <= 0:
        c.fail(f"broadening_khz = {b!r}, expected a number > 0")


def _check_fields(c: _Checker) -> None:
    tags = c.meta.get("tags")
    if not isinstance(tags, list):
        c.fail("tags missing from the metadata")
    c.finite("frequencies_hz")
    c.shape("frequencies_hz", (len(tags),))
    for tag in tags:
        u = c.finite(f"displacement_map_m__{tag}", minimum=0.0)
        c.shape(f"displacement_map_m__{tag}", (None, None))
        c.finite(f"rotation_map_rad__{tag}", minimum=0.0)
        c.shape(f"rotation_map_rad__{tag}", u.shape)
        c.finite(f"profile__{tag}", minimum=0.0)
        c.shape(f"profile__{tag}", (u.shape[0],))


def _check_sweep(c: _Checker) -> None:
    from .sweepfile import check

    check(c)


def _check_transient(c: _Checker) -> None:
    from ..transient._result import check

    check(c)


_CHECKS = {"Bands": _check_bands, "Modes": _check_modes, "BulkBands": _check_bulk, "SpectralMap": _check_spectral,
           "FieldMaps": _check_fields, "Sweep": _check_sweep, "Transient": _check_transient}


def check_record(arrays: dict, meta: dict) -> None:
    """Raise :class:`ParameterError` naming the first inconsistency of a record read from a file."""
    if meta.get("schema") != SCHEMA:
        raise ParameterError(f"not a slabmodes result file (schema {meta.get('schema')!r}, expected {SCHEMA!r})")
    kind = meta.get("kind")
    if kind not in _CHECKS:
        raise ParameterError(f"unknown result kind {kind!r} (expected one of {', '.join(KINDS)})")
    if not isinstance(meta.get("model"), dict):
        raise ParameterError(f"inconsistent {kind} result file: no model in the metadata")
    _CHECKS[kind](_Checker(arrays, meta))


def from_record(arrays: dict, meta: dict):
    """Inverse of :func:`to_record`, after :func:`check_record`."""
    from ..solvers import Bands, Modes

    check_record(arrays, meta)
    kind = meta["kind"]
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
                     backend=meta["backend"], surface_layers=int(meta["surface_layers"]), path=path, extra=extra,
                     surface=str(meta.get("surface", "001")))
    if kind == "Modes":
        return Modes(frequencies_hz=arrays["frequencies_hz"], vectors=arrays.get("vectors"),
                     residuals=arrays.get("residuals"), certified_count=meta["certified_count"],
                     backend=meta["backend"], k_pi_over_a=arrays["k_pi_over_a"], window_hz=_window(meta["window_hz"]),
                     info=meta["info"])
    if kind == "BulkBands":
        return BulkBands(**{name: arrays[name] for name in _PATH_ARRAYS}, tick_labels=tuple(meta["tick_labels"]),
                         model=meta["model"])
    if kind == "SpectralMap":
        return SpectralMap(**{name: arrays[name] for name in _PATH_ARRAYS}, tick_labels=tuple(meta["tick_labels"]),
                           spectral_function_per_hz=arrays["spectral_function_per_hz"],
                           termination=meta["termination"], side=meta["side"],
                           broadening_khz=float(meta["broadening_khz"]), model=meta["model"],
                           **{name: arrays.get(name) for name in _SPECTRAL_OPTIONAL})
    if kind == "Transient":
        from ..transient._result import build as transient_build

        return transient_build(arrays, meta)
    if kind == "Sweep":
        from .sweepfile import build

        return build(arrays, meta)
    tags = tuple(meta["tags"])
    return FieldMaps(tags=tags, frequencies_hz=arrays["frequencies_hz"],
                     displacement_maps_m=tuple(arrays[f"displacement_map_m__{t}"] for t in tags),
                     rotation_maps_rad=tuple(arrays[f"rotation_map_rad__{t}"] for t in tags),
                     profiles=tuple(arrays[f"profile__{t}"] for t in tags), model=meta["model"],
                     options=meta.get("options", {}))


def slab_from_metadata(meta: dict):
    """The :class:`Slab` description a result file was computed for."""
    from ..assembly import Slab
    from ..model import GranularModel

    return Slab(int(meta["layers"]), top=meta["top"], bottom=meta["bottom"], model=GranularModel.from_dict(meta["model"]),
                surface=str(meta.get("surface", "001")))

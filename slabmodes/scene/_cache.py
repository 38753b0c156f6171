"""Per-k-point result cache, keyed by a hash of the inputs that matter (private).

One small record per (slab, window, solver, k∥): a run killed halfway keeps
every k-point it finished, and the next run loads them instead of solving.
The key holds everything the numbers depend on (model parameters, layers,
terminations, window, backend, k∥ to the last bit, the package version and
the record format), never what only changes the presentation.

Records, their format (arrays in NPZ, metadata in JSON, no pickle), atomic
writes and the one damage rule (an unreadable or inconsistent record is
deleted with a one-line :class:`slabmodes.errors.CacheWarning` and solved
again) are :mod:`slabmodes.io._cache`'s; this module says what a k-point record
and a bulk projection hold and checks them.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io._cache import RecordStore, digest as _digest

__all__ = ["default_cache_dir", "KPointCache", "ProjectionCache", "slab_key"]

#: Arrays of a record with one entry per mode (their lengths must agree with ``frequencies_hz``).
_PER_MODE = ("residuals", "weight_top", "weight_bottom", "mode_class", "side", "in_gap", "zak_phase_pi",
             "decay_length_layers")


def _k_item(k) -> list:
    return [float(x).hex() for x in np.asarray(k, dtype=float)]


class _Records:
    """A cache over one :class:`RecordStore`; setting ``folder`` to None stops caching."""

    _store: RecordStore

    @property
    def folder(self) -> Path | None:
        """The records' folder (None: not cached)."""
        return self._store.folder

    @folder.setter
    def folder(self, value) -> None:
        self._store.folder = value


def default_cache_dir() -> Path:
    """``$SLABMODES_CACHE``, else ``$XDG_CACHE_HOME/slabmodes``, else ``~/.cache/slabmodes``."""
    if os.environ.get("SLABMODES_CACHE"):
        return Path(os.environ["SLABMODES_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "slabmodes"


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


class KPointCache(_Records):
    """A folder of per-k-point records for one slab key; ``None`` folder disables caching.

    A record holds ``frequencies_hz`` and ``certified_count`` and, when they
    were computed, ``residuals``, ``weight_top``/``weight_bottom`` (with the
    ``surface_layers`` they used) and ``vectors``.
    """

    def __init__(self, root: Path | None, key: str):
        self.key = key
        self._store = RecordStore(root, "kpoints", key)

    def load(self, k, *, weights: int | None, vectors: bool, classified: str | None = None) -> dict | None:
        """The record at ``k`` if it holds what is needed, else None.

        ``weights`` is the ``surface_layers`` the weights must use (None: not needed);
        ``classified`` the thresholds (JSON) a classification must have used (None: not needed).
        """
        found = self._store.load(_k_item(k), lambda arrays, _: _damage(arrays))
        if found is None:
            return None
        rec = found[0]
        if weights is not None and ("weight_top" not in rec or int(rec["surface_layers"]) != weights):
            return None
        if vectors and "vectors" not in rec:
            return None
        if classified is not None and ("classified" not in rec or str(rec["classified"]) != classified):
            return None
        rec["certified_count"] = int(rec["certified_count"])
        return rec

    def store(self, k, record: dict) -> None:
        """Write one record atomically; a folder that cannot be written is reported once
        (:class:`CacheWarning`) and caching stops for this object; nothing is raised."""
        self._store.store(_k_item(k), record)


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


class ProjectionCache(_Records):
    """The bulk projection and Zak phases per k∥ (:func:`projected_bands`, :func:`zak_phases`).

    They depend on the model and k∥ only, so they are shared by every slab and
    every scene with the same beads.  Stored as arrays and JSON like every
    record (:mod:`slabmodes.io._cache`), rebuilt into the same objects.
    """

    def __init__(self, root: Path | None, model_dict: dict):
        from .. import __version__
        from ._schema import SCHEMA_VERSION

        self._store = RecordStore(root, "projection", {
            "model": {k: float(v).hex() for k, v in model_dict.items()}, "version": __version__,
            "record": SCHEMA_VERSION})

    def load(self, k):
        """``(ProjectedBands, ZakPhases)`` at ``k``, or None (absent; or damaged: deleted with a warning)."""
        found = self._store.load(_k_item(k), _projection_damage)
        return None if found is None else _projection_from_record(*found)

    def store(self, k, pair) -> None:
        """Write ``(ProjectedBands, ZakPhases)`` at ``k``; an unwritable folder is reported once."""
        self._store.store(_k_item(k), *_projection_record(*pair))


def _projection_record(bulk, zak) -> tuple[dict, dict]:
    """Arrays and metadata of a projection: every field, gaps and Zak phases as parallel arrays."""
    arrays = {f"bulk_{name}": getattr(bulk, name) for name in
              ("k_pi_over_a", "kz_pi_over_a", "frequencies_hz", "band_min_hz", "band_max_hz", "band_min_kz",
               "band_max_kz")}
    arrays["gap_lower_hz"] = np.array([g.lower_hz for g in bulk.gaps], dtype=float)
    arrays["gap_upper_hz"] = np.array([g.upper_hz for g in bulk.gaps], dtype=float)
    arrays["gap_bands_below"] = np.array([g.bands_below for g in bulk.gaps], dtype=np.int64)
    arrays["zak_k_pi_over_a"] = zak.k_pi_over_a
    arrays["zak_phase_pi"] = np.array([np.nan if p is None else p for p in zak.phase_pi], dtype=float)
    arrays["zak_phase_defined"] = np.array([p is not None for p in zak.phase_pi], dtype=bool)
    arrays["zak_min_direct_gap_hz"] = zak.min_direct_gap_hz
    metadata = {"sector": bulk.sector, "mirror": bulk.mirror, "surface": bulk.surface, "zak_origin": zak.origin,
                "zak_n_kz": zak.n_kz, "zak_surface": zak.surface}
    return arrays, metadata


def _projection_damage(arrays: dict, metadata: dict) -> str | None:
    n_gaps = arrays.get("gap_lower_hz", np.empty(0)).shape
    for name in ("gap_upper_hz", "gap_bands_below"):
        if name not in arrays or arrays[name].shape != n_gaps:
            return f"{name} missing or of another length than gap_lower_hz"
    if "zak_phase_defined" not in arrays or arrays["zak_phase_defined"].shape != arrays.get("zak_phase_pi",
                                                                                            np.empty(0)).shape:
        return "zak_phase_pi and zak_phase_defined disagree"
    missing = {"sector", "mirror", "surface", "zak_origin", "zak_n_kz", "zak_surface"} - set(metadata)
    return f"metadata lacks {sorted(missing)}" if missing else None


def _projection_from_record(arrays: dict, metadata: dict):
    from ..analysis.projected import ProjectedBands, ProjectedGap
    from ..analysis.zak import ZakPhases

    gaps = tuple(ProjectedGap(float(lo), float(hi), int(below)) for lo, hi, below in
                 zip(arrays["gap_lower_hz"], arrays["gap_upper_hz"], arrays["gap_bands_below"]))
    bulk = ProjectedBands(**{name[len("bulk_"):]: a for name, a in arrays.items() if name.startswith("bulk_")},
                          gaps=gaps, sector=metadata["sector"], mirror=metadata["mirror"], surface=metadata["surface"])
    phases = tuple(float(p) if defined else None for p, defined in zip(arrays["zak_phase_pi"],
                                                                       arrays["zak_phase_defined"]))
    zak = ZakPhases(k_pi_over_a=arrays["zak_k_pi_over_a"], phase_pi=phases,
                    min_direct_gap_hz=arrays["zak_min_direct_gap_hz"], origin=metadata["zak_origin"],
                    n_kz=int(metadata["zak_n_kz"]), surface=metadata["zak_surface"])
    return bulk, zak

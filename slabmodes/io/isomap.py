"""Iso-frequency surface maps (:class:`~slabmodes.analysis.isofrequency.IsoFrequencyMap`): NPZ and PNG.

``write(path, m)`` stores every array of the map and its metadata (JSON, no pickle) in one
``.npz``; ``read(path)`` gives the map back; ``figure(m)`` draws it: log10 of the map over the
zone, the zone boundary, the named points and the projected nodal rings (the drumhead regions
at a glance); ``write_png(path, m)`` saves that figure.  Both writes are atomic.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ._atomic import savez
from ._common import atomic_path, check_suffix, dumps, package_versions

__all__ = ["write", "read", "figure", "write_png"]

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
    with atomic_path(path, overwrite=overwrite) as tmp:
        with open(tmp, "wb") as fh:
            savez(fh, compressed=True, metadata_json=np.array(dumps(meta)), **arrays)
    return path


def read(path):
    """The :class:`IsoFrequencyMap` saved by :func:`write`."""
    from ..analysis.isofrequency import IsoFrequencyMap

    path = check_suffix(path, (".npz",), "iso-frequency map")
    with np.load(path, allow_pickle=False) as data:
        if "metadata_json" not in data:
            raise ParameterError(f"{str(path)!r} is not a slabmodes result file (no metadata_json)")
        meta = json.loads(str(data["metadata_json"]))
        if meta.get("kind") != _KIND:
            raise ParameterError(f"{str(path)!r} holds a {meta.get('kind')!r}, not an iso-frequency map")
        a = {name: data[name] for name in data.files if name != "metadata_json"}
    off = a["ring_offsets"]
    rings = tuple(a["ring_points_pi_over_a"][off[i]:off[i + 1]] for i in range(len(off) - 1))
    return IsoFrequencyMap(kind=meta["map_kind"], surface=meta["surface"], frequency_hz=meta["frequency_hz"],
                           broadening_hz=meta["broadening_hz"], termination=meta["termination"], side=meta["side"],
                           kx_pi_over_a=a["kx_pi_over_a"], ky_pi_over_a=a["ky_pi_over_a"],
                           values_per_hz=a["values_per_hz"], zone_corners_pi_over_a=a["zone_corners_pi_over_a"],
                           points=dict(zip(meta["point_names"], a["point_k_pi_over_a"])), rings=rings,
                           ring_frequency_khz=tuple(map(tuple, a["ring_frequency_khz"])), layers=meta["layers"],
                           elapsed_s=meta["elapsed_s"])


def figure(isomap, *, title: str | None = None):
    """log10 of the map over the surface zone, with the zone, its named points and the projected rings."""
    from ._figures import _figure
    from .bandplot import _tick_label

    fig = _figure((5.6, 4.8))
    ax = fig.add_subplot()
    per_khz = isomap.values_per_hz * 1e3
    floor = max(per_khz.max(initial=0.0) * 1e-6, np.finfo(float).tiny)
    mesh = ax.pcolormesh(isomap.kx_pi_over_a, isomap.ky_pi_over_a, np.log10(np.maximum(per_khz, floor)).T,
                         shading="nearest", cmap="magma", rasterized=True)
    fig.colorbar(mesh, ax=ax, label="log10 A (1/kHz)" if isomap.kind == "green" else
                 "log10 surface weight x Lorentzian (1/kHz)")
    zone = np.vstack([isomap.zone_corners_pi_over_a, isomap.zone_corners_pi_over_a[:1]])
    ax.plot(zone[:, 0], zone[:, 1], color="white", lw=1.0)
    for name, p in isomap.points.items():
        ax.plot(*p, "o", ms=3, color="white")
        inward = (-12 if p[0] > 0 else 4, -11 if p[1] > 0 else 4)  # labels stay inside the zone
        ax.annotate(_tick_label(name), p, textcoords="offset points", xytext=inward, color="white", fontsize=9,
                    annotation_clip=False)
    for i, line in enumerate(isomap.rings):
        ax.plot(line[:, 0], line[:, 1], color="cyan", lw=0.7, alpha=0.8,
                label="bulk nodal rings, projected" if i == 0 else None)
    if isomap.rings:
        lo = min(r[0] for r in isomap.ring_frequency_khz)
        hi = max(r[1] for r in isomap.ring_frequency_khz)
        ax.legend(loc="lower left", fontsize=7, title=f"rings span {lo:.1f}-{hi:.1f} kHz", title_fontsize=7)
    ax.set_xlabel("k_x (π/a)")
    ax.set_ylabel("k_y (π/a)")
    ax.set_aspect("equal")
    pad = 0.03 * np.ptp(isomap.kx_pi_over_a)
    ax.set_xlim(isomap.kx_pi_over_a[0] - pad, isomap.kx_pi_over_a[-1] + pad)
    ax.set_ylim(isomap.ky_pi_over_a[0] - pad, isomap.ky_pi_over_a[-1] + pad)
    what = "semi-infinite A(k∥, f)" if isomap.kind == "green" else f"{isomap.layers}-layer slab, in-gap modes"
    ax.set_title(title or f"({isomap.surface}) {isomap.side} {isomap.termination}, {what} at "
                          f"{isomap.frequency_hz / 1e3:g} kHz (η = {isomap.broadening_hz:g} Hz)", fontsize=8)
    fig.tight_layout()
    return fig


def write_png(path, isomap, *, overwrite: bool = True, dpi: int = 150) -> Path:
    """Save :func:`figure` of the map as PNG (atomically)."""
    from . import bandplot

    path = check_suffix(path, (".png",), "iso-frequency map plot")
    return bandplot.write(path, figure(isomap), dpi=dpi, overwrite=overwrite)

"""The figure of an iso-frequency surface map (:class:`~slabmodes.analysis.isofrequency.IsoFrequencyMap`).

``figure(m)`` draws log10 of the map over the zone, the zone boundary, the named points and the
projected nodal rings (the drumhead regions at a glance); ``write_png(path, m)`` saves it (atomically).
The file format is :mod:`slabmodes.io.isomap`'s.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io._common import check_suffix
from . import bandplot
from ._canvas import _figure
from .bandplot import _tick_label

__all__ = ["figure", "write_png"]


def figure(isomap, *, title: str | None = None):
    """log10 of the map over the surface zone, with the zone, its named points and the projected rings."""
    fig = _figure((5.6, 5.2))
    fig.set_layout_engine("constrained")  # room for the legend below the map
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
        # Labels stand off their point towards the zone centre, inside the zone and off its edge.
        r = np.hypot(*p)
        inward = (-11 * p[0] / r, -11 * p[1] / r) if r > 0 else (7, 7)
        ax.annotate(_tick_label(name), p, textcoords="offset points", xytext=inward, color="white", fontsize=9,
                    ha="center", va="center", annotation_clip=False)
    for i, line in enumerate(isomap.rings):
        ax.plot(line[:, 0], line[:, 1], color="cyan", lw=0.7, alpha=0.8,
                label="bulk nodal rings, projected" if i == 0 else None)
    if isomap.rings:
        lo = min(r[0] for r in isomap.ring_frequency_khz)
        hi = max(r[1] for r in isomap.ring_frequency_khz)
        # Below the map, outside it: the legend must not hide data.
        fig.legend(loc="outside lower center", fontsize=8, frameon=False,
                   title=f"rings span {lo:.1f}–{hi:.1f} kHz", title_fontsize=8)
    ax.set_xlabel(r"$k_x$ ($\pi/a$)")
    ax.set_ylabel(r"$k_y$ ($\pi/a$)")
    ax.set_aspect("equal")
    pad = 0.03 * np.ptp(isomap.kx_pi_over_a)
    ax.set_xlim(isomap.kx_pi_over_a[0] - pad, isomap.kx_pi_over_a[-1] + pad)
    ax.set_ylim(isomap.ky_pi_over_a[0] - pad, isomap.ky_pi_over_a[-1] + pad)
    what = "semi-infinite A(k∥, f)" if isomap.kind == "green" else f"{isomap.layers}-layer slab, in-gap modes"
    ax.set_title(title or f"({isomap.surface}) {isomap.side} {isomap.termination}, {what} at "
                          f"{isomap.frequency_hz / 1e3:g} kHz (η = {isomap.broadening_hz:g} Hz)", fontsize=9)
    return fig


def write_png(path, isomap, *, overwrite: bool = True, dpi: int = 150) -> Path:
    """Save :func:`figure` of the map as PNG (atomically)."""
    path = check_suffix(path, (".png",), "iso-frequency map plot")
    return bandplot.write(path, figure(isomap), dpi=dpi, overwrite=overwrite)

"""Pictures of a design sweep: line plots (one knob) and 2-D maps (two knobs), PNG/PDF/SVG.

* one knob: the projected gap at k∥ shaded, the neighbouring bulk band edges,
  and every surface state of every termination (filled: topological, open:
  trivial or unclassified) against the knob; below it, each state's position
  inside the gap (0 at the lower edge, 1 at the upper);
* two knobs: two maps side by side, the gap width (kHz) and the position of the
  followed surface state inside its gap, ``(f - lower)/(upper - lower)`` from 0
  (lower edge) to 1 (upper edge), blank where there is none; the gap-closing
  contour (zero gap width, from the signed band separation, which is smooth
  through the closing) is drawn on both, and dashed where the followed state leaves the gap.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io._common import atomic_path, check_suffix

__all__ = ["figure", "write"]

_MARKERS = {"free": "o", "wall": "s", "fixed": "^"}
_COLOURS = {"free": "tab:red", "wall": "tab:blue", "fixed": "tab:green"}


def _label(axis) -> str:
    return f"{axis.name} ({axis.unit})"


def _signed_width_khz(sweep) -> np.ndarray:
    """Upper minus lower band edge around the followed gap (negative where bands overlap), kHz."""
    n = sweep.bands_below
    if n is None:
        return np.full(sweep.shape, -1.0)
    lo = np.array([0.0 if n == 0 else p.band_max_hz[n - 1] for p in sweep.points])
    hi = np.array([p.band_min_hz[n] for p in sweep.points])
    return ((hi - lo) / 1e3).reshape(sweep.shape)


def figure(sweep, *, termination: str | None = None, state_index: int = 0, title: str | None = None):
    """A matplotlib Figure of the sweep (module docstring); ``termination`` picks the state of the 2-D map."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    k = sweep.k_pi_over_a
    head = title or (f"k∥ = ({k[0]:g}, {k[1]:g}) π/a, gap above band {sweep.bands_below}"
                     if sweep.bands_below is not None else f"k∥ = ({k[0]:g}, {k[1]:g}) π/a, no gap")
    if len(sweep.axes) == 1:
        axis = sweep.axes[0]
        x = axis.values
        fig = Figure(figsize=(6.0, 6.4))
        FigureCanvasAgg(fig)
        ax, ax_pos = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
        lo, hi = sweep.gap_edges_hz()
        ax.fill_between(x, lo / 1e3, hi / 1e3, color="0.85", label="projected gap")
        n = sweep.bands_below
        if n is not None:
            below = np.array([0.0 if n == 0 else p.band_max_hz[n - 1] for p in sweep.points]) / 1e3
            above = np.array([p.band_min_hz[n] for p in sweep.points]) / 1e3
            if n:
                ax.plot(x, below, color="0.4", lw=0.8, label=f"top of band {n}")
            ax.plot(x, above, color="0.4", lw=0.8, ls="--", label=f"bottom of band {n + 1}")
        for t in sweep.terminations:
            xs, fs, pos, filled = [], [], [], []
            for xi, p in zip(x, sweep.points):
                for s in p.states:
                    if s.termination == t:
                        xs.append(xi), fs.append(s.frequency_hz / 1e3), filled.append(s.mode_class == "topological")
                        pos.append((s.frequency_hz - p.gap_hz[0]) / (p.gap_hz[1] - p.gap_hz[0]))
            xs, fs, pos, filled = np.asarray(xs), np.asarray(fs), np.asarray(pos), np.asarray(filled, bool)
            c, m = _COLOURS[t], _MARKERS[t]
            for target, y in ((ax, fs), (ax_pos, pos)):
                if filled.any():
                    target.scatter(xs[filled], y[filled], s=14, marker=m, color=c,
                                   label=f"{t} (topological)" if target is ax else None)
                if (~filled).any():
                    target.scatter(xs[~filled], y[~filled], s=14, marker=m, facecolors="none", edgecolors=c,
                                   label=(f"{t}" if "class" not in sweep.outputs else f"{t} (trivial)")
                                   if target is ax else None)
        if axis.log:
            ax.set_xscale("log")
        ax_pos.set_xlabel(_label(axis))
        ax.set_ylabel("Frequency (kHz)")
        ax_pos.set_ylabel("position in gap")
        ax_pos.set_ylim(0, 1)
        ax.set_title(head, fontsize=9)
        ax.legend(fontsize=7, loc="best")
        fig.tight_layout()
        return fig
    ax0, ax1 = sweep.axes
    X, Y = np.meshgrid(ax0.values, ax1.values, indexing="ij")
    fig = Figure(figsize=(10.5, 4.4))
    FigureCanvasAgg(fig)
    signed = _signed_width_khz(sweep)
    width = np.where(signed > 0, signed, np.nan)
    t = termination or sweep.terminations[0]
    position = sweep.state_position(t, state_index) if "states" in sweep.outputs else np.full(sweep.shape, np.nan)
    panels = [(width, "gap width (kHz)", "viridis", None),
              (position, f"{t} state #{state_index} position in the gap (0 lower, 1 upper edge)", "coolwarm", (0, 1))]
    for i, (data, label, cmap, limits) in enumerate(panels):
        ax = fig.add_subplot(1, 2, i + 1)
        kwargs = {} if limits is None else {"vmin": limits[0], "vmax": limits[1]}
        mesh = ax.pcolormesh(X, Y, np.ma.masked_invalid(data), shading="nearest", cmap=cmap, **kwargs)
        fig.colorbar(mesh, ax=ax, label=label)
        if np.nanmin(signed) < 0 < np.nanmax(signed):
            ax.contour(X, Y, signed, levels=[0.0], colors="k", linewidths=1.2)
        present = np.isfinite(position).astype(float)
        if 0 < present.sum() < present.size and min(present.shape) > 1:
            ax.contour(X, Y, present, levels=[0.5], colors="0.3", linewidths=1.0, linestyles="--")
        if ax0.log:
            ax.set_xscale("log")
        if ax1.log:
            ax.set_yscale("log")
        ax.set_xlabel(_label(ax0))
        ax.set_ylabel(_label(ax1))
        ax.set_title(head + ("; black: gap closes" if i == 0 else "; dashed: state leaves the gap"), fontsize=8)
    fig.tight_layout()
    return fig


def write(path, sweep, *, termination: str | None = None, state_index: int = 0, title: str | None = None,
          overwrite: bool = True) -> Path:
    """Draw the sweep to ``path`` (``.png``, ``.pdf`` or ``.svg``), atomically."""
    path = check_suffix(path, (".png", ".pdf", ".svg"), "sweep plot")
    fig = figure(sweep, termination=termination, state_index=state_index, title=title)
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=160)
    return path

"""Pictures of a design sweep: line plots (one knob) and 2-D maps (two knobs), PNG/PDF/SVG.

* one knob: the projected gap at k∥ shaded, the neighbouring bulk band edges,
  and every surface state of every termination (filled: topological, open:
  trivial or unclassified) against the knob; below it, each state's position
  inside the gap (0 at the lower edge, 1 at the upper);
* two knobs: two maps side by side, the gap width (kHz) and the position of the
  followed surface state inside its gap, ``(f - lower)/(upper - lower)`` from 0
  (lower edge) to 1 (upper edge), blank where there is none; the gap-closing
  line (the cell edges between designs with and without a gap) is drawn on both, and dashed
  where the followed state leaves the gap; one key below the maps names both lines and the
  blank cells.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io._common import atomic_path, check_suffix

__all__ = ["figure", "write"]

_MARKERS = {"free": "o", "wall": "s", "fixed": "^"}
_COLOURS = {"free": "tab:red", "wall": "tab:blue", "fixed": "tab:green"}


#: Axis labels as a physicist writes them: the symbol, and the unit only where there is one.
AXIS_LABELS = {"bridge_radius": "bridge radius $r_s/r_b$", "bridge_length": "bridge length $h_s/r_b$",
               "youngs_modulus": "Young's modulus $E$ (Pa)", "poisson_ratio": "Poisson's ratio $\\nu$",
               "density": "density $\\rho$ (kg/m$^3$)", "bead_radius": "bead radius $r_b$ (m)",
               "kn": "$K_N$ (N/m)", "ks": "$K_S$ (N/m)", "gt": "$G_T$ (N m/rad)", "gb": "$G_B$ (N m/rad)",
               "stiffness_scale": "stiffness scale (all four)"}


def _label(axis) -> str:
    if axis.name in AXIS_LABELS:
        return AXIS_LABELS[axis.name]
    return axis.name if axis.unit.startswith("1") else f"{axis.name} ({axis.unit})"


def _cell_edges(axis) -> np.ndarray:
    """Boundaries between neighbouring grid values (geometric means on a log axis), shape=(n - 1,)."""
    v = np.asarray(axis.values, dtype=float)
    return np.sqrt(v[1:] * v[:-1]) if axis.log else 0.5 * (v[1:] + v[:-1])


def _cell_boundaries(axis0, axis1, inside, **style):
    """The cell edges between designs where ``inside`` (shape=(n0, n1), bool) differs, as line segments."""
    from matplotlib.collections import LineCollection

    def outer(axis, e):
        v = np.asarray(axis.values, float)
        if axis.log:
            return np.concatenate([[v[0] ** 2 / e[0]], e, [v[-1] ** 2 / e[-1]]])
        return np.concatenate([[2 * v[0] - e[0]], e, [2 * v[-1] - e[-1]]])

    e0, e1 = _cell_edges(axis0), _cell_edges(axis1)
    b0, b1 = outer(axis0, e0), outer(axis1, e1)  # every cell's edges, shape=(n + 1,)
    lo0, hi0, lo1, hi1 = b0[:-1], b0[1:], b1[:-1], b1[1:]
    segments = []
    for i, j in zip(*np.nonzero(inside[1:, :] != inside[:-1, :])):  # vertical edges at e0[i]
        segments.append([(e0[i], lo1[j]), (e0[i], hi1[j])])
    for i, j in zip(*np.nonzero(inside[:, 1:] != inside[:, :-1])):  # horizontal edges at e1[j]
        segments.append([(lo0[i], e1[j]), (hi0[i], e1[j])])
    return LineCollection(segments, **style)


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
        fig = Figure(figsize=(6.0, 6.8), layout="constrained")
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
        ax_pos.set_ylabel("position in the gap\n(0 lower, 1 upper edge)")
        ax_pos.set_ylim(0, 1)
        ax.set_title(head, fontsize=9)
        # Below the panels, outside them: the legend must not hide data.
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=3, fontsize=8, frameon=False)
        return fig
    ax0, ax1 = sweep.axes
    X, Y = np.meshgrid(ax0.values, ax1.values, indexing="ij")
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(10.5, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    signed = _signed_width_khz(sweep)
    width = np.where(signed > 0, signed, np.nan)
    t = termination or sweep.terminations[0]
    position = sweep.state_position(t, state_index) if "states" in sweep.outputs else np.full(sweep.shape, np.nan)
    which = "lowest" if state_index == 0 else f"{state_index + 1}th from the bottom"
    panels = [(width, "gap width (kHz)", "viridis", None),
              (position, f"position of the {which} {t}-surface state in the gap\n(0: lower edge, 1: upper edge)",
               "coolwarm", (0, 1))]
    keys = {}
    for i, (data, label, cmap, limits) in enumerate(panels):
        ax = fig.add_subplot(1, 2, i + 1)
        kwargs = {} if limits is None else {"vmin": limits[0], "vmax": limits[1]}
        mesh = ax.pcolormesh(X, Y, np.ma.masked_invalid(data), shading="nearest", cmap=cmap, **kwargs)
        fig.colorbar(mesh, ax=ax, label=label)
        # Each cell is one design (shading="nearest"), so the lines follow the cell edges between
        # designs of opposite kind rather than an interpolated contour through the cells.
        opened = signed > 0
        if opened.any() and not opened.all():
            ax.add_collection(_cell_boundaries(ax0, ax1, opened, color="k", lw=1.4))
            keys["gap"] = Line2D([], [], color="k", lw=1.4, label="where the gap closes")
        present = np.isfinite(position)
        if present.any() and not present.all() and (present != opened).any():
            ax.add_collection(_cell_boundaries(ax0, ax1, present, color="0.25", lw=1.1, ls="--"))
            keys["leaves"] = Line2D([], [], color="0.25", lw=1.1, ls="--",
                                    label=f"where the {t}-surface state leaves the gap")
        ax.set_facecolor("0.93")
        if ax0.log:
            ax.set_xscale("log")
        if ax1.log:
            ax.set_yscale("log")
        ax.set_xlabel(_label(ax0))
        ax.set_ylabel(_label(ax1))
        ax.set_title(head, fontsize=9)
    keys["blank"] = Line2D([], [], ls="", marker="s", ms=8, mfc="0.93", mec="0.6",
                           label="light grey: no gap / no state there")
    fig.legend(handles=list(keys.values()), loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    return fig


def write(path, sweep, *, termination: str | None = None, state_index: int = 0, title: str | None = None,
          overwrite: bool = True) -> Path:
    """Draw the sweep to ``path`` (``.png``, ``.pdf`` or ``.svg``), atomically."""
    path = check_suffix(path, (".png", ".pdf", ".svg"), "sweep plot")
    fig = figure(sweep, termination=termination, state_index=state_index, title=title)
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=160)
    return path

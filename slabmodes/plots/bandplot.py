"""Band diagrams with matplotlib (Agg, no display): slab bands over projected bulk (Fig. 2), bulk bands (Fig. 1b).

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot
state), so the library never opens a window.  :func:`write` picks PNG or PDF
by the suffix and writes atomically.

Slab modes are dots coloured by their surface weights.  With ``colour_by=
"side"`` the colour mixes grey (bulk), red (top) and blue (bottom) by how far
each side's weight in the ``surface_layers`` layers is above a bulk mode's
share (:func:`_side_excess`), so that bulk dots stay the legend's grey.  A
degenerate top/bottom pair of a symmetric slab (within :data:`PAIR_RTOL`, the
pair the cluster rotation separated, docs/model.md §10.4) and a mode with
much weight on both sides are one state of both surfaces: one dot, its left
half red and its right half blue.  ``"surface"`` colours by the total surface
weight only; without weights (bands solved without vectors) the dots are
black.  Where ``Bands.extra["class"]`` is present, topological surface states
get a star and trivial ones a triangle, filled red (top), blue (bottom) or
half and half (both surfaces, pairs drawn once); a state bound only in its own
mirror sector (``Bands.extra["binding"] == "bound_in_continuum"``, when
present) is ringed.  Marker sizes follow the spacing of the k-points on the
canvas.  The projected bulk bands (all k_z at each k∥) are shaded grey, as in
the paper's Fig. 2; on a mirror line of the cut's surface zone (docs/model.md §8:
Γ̄-X̄ of (001) or (110), Γ̄-M̄ of (111)) they are
shaded per mirror sector: blue where only even bulk states
exist, orange where only odd ones, grey where both, so that a sector gap
inside the other sector's continuum shows.  A single slab with topological
states gets a second panel zoomed on their gap; several slabs share one
frequency axis and one legend (:func:`bands_panels_figure`).  A straight path
gets a numbered k axis in pi/a on top.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .._validate import choice, integer
from ..errors import ParameterError
from ..units import KHZ
from ..io._common import atomic_path, check_suffix, read_png

__all__ = ["write", "read", "bands_figure", "bands_panels_figure", "degenerate_pairs", "bulk_figure", "projected_bulk_edges", "mode_character",
           "mirror_plane_crossings", "CROSSING_WINDOW_KHZ"]

_SUFFIXES = (".png", ".pdf")
TOP_RGB = np.array([0.84, 0.15, 0.16])
BOTTOM_RGB = np.array([0.12, 0.35, 0.80])
SURFACE_RGB = np.array([0.80, 0.10, 0.35])
BULK_RGB = np.array([0.45, 0.45, 0.45])
SHADE_RGB = (0.87, 0.87, 0.87)
#: Sector shades: only even bulk states / only odd ones (grey where both sectors have states).
EVEN_RGB = (0.72, 0.83, 0.96)
ODD_RGB = (0.99, 0.82, 0.62)
#: The projected nodal rings (the paper's red circles).
RING_RGB = (0.85, 0.1, 0.1)


def _style(fig):
    for ax in fig.axes:
        ax.tick_params(direction="in", top=False, right=True, labelsize=9)
        for side in ax.spines.values():
            side.set_linewidth(0.8)


def _tick_label(name: str) -> str:
    """``"Γ̄"`` -> ``$\\bar{\\Gamma}$`` (combining macrons render badly), ``"U|K"`` -> ``U|K``."""
    parts = []
    for part in name.split("|"):
        bar = part.endswith("\u0304")
        core = part.rstrip("\u0304").replace("Γ", r"\Gamma")
        parts.append(rf"$\bar{{{core}}}$" if bar else (rf"${core}$" if core else ""))
    return "|".join(parts)


def _new_figure(figsize):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def projected_bulk_edges(model, k_parallel_pi_over_a, *, n_kz: int = 128, surface="001") -> tuple[NDArray, NDArray]:
    """Lowest and highest frequency of each bulk band over k_z at each k∥, Hz, for shading.

    The bulk D(k) on a grid of ``n_kz`` k_z over one period, in one vectorised batch
    (:func:`slabmodes.analysis.projected_band_ranges`); nothing is solved for the slab.
    Grid-sampled edges can sit inside the true ones by less than the band's change over
    one k_z step; :func:`slabmodes.analysis.projected_bands` refines them.

    Parameters
    ----------
    model : GranularModel
    k_parallel_pi_over_a : array_like, shape=(n_k, 2)
    n_kz : int
    surface : {"001", "110", "111"}
        The cut whose normal k_z runs along.

    Returns
    -------
    f_min_hz, f_max_hz : ndarray, shape=(n_k, 6)
    """
    from ..analysis import projected_band_ranges

    options = {} if surface == "001" else {"surface": surface}
    return projected_band_ranges(model, np.atleast_2d(np.asarray(k_parallel_pi_over_a, dtype=float)),
                                 n_kz=integer("n_kz", n_kz, minimum=8), **options)


def _distance(bands):
    if bands.path is not None and len(bands.path.distance) == bands.n_k:
        return bands.path.distance
    k = bands.k_pi_over_a
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(k, axis=0), axis=1))])


def _sector_line(k_pi_over_a, cut="001"):
    """The mirror line of the cut's zone holding every k∥ (None if they are not all on one)."""
    from ..analysis.sectors import mirror_line

    lines = [mirror_line(k, surface=cut) for k in np.atleast_2d(k_pi_over_a)]
    if lines and all(line is not None and line.name == lines[0].name for line in lines):
        return lines[0]
    return None


def _shade_sectors(ax, x, model, k, n_kz, ylim_khz, cut="001"):
    """Even-only, odd-only and both-sector bulk continua as three colours; returns legend handles."""
    from matplotlib.patches import Patch

    from ..analysis import projected_band_ranges

    f = np.linspace(ylim_khz[0], ylim_khz[1], 600)
    inside = {}
    for s in ("even", "odd"):
        lo, hi = projected_band_ranges(model, k, n_kz=n_kz, sector=s, surface=cut)
        inside[s] = np.any((f[None, :, None] >= lo[:, None, :] / KHZ) & (f[None, :, None] <= hi[:, None, :] / KHZ),
                           axis=2)  # (n_k, n_f)
    image = np.ones(inside["even"].shape + (3,))
    image[inside["even"] & ~inside["odd"]] = EVEN_RGB
    image[inside["odd"] & ~inside["even"]] = ODD_RGB
    image[inside["even"] & inside["odd"]] = SHADE_RGB
    ax.imshow(np.swapaxes(image, 0, 1), origin="lower", aspect="auto", interpolation="nearest", zorder=0,
              extent=(x[0], x[-1] if x[-1] > x[0] else x[0] + 1, ylim_khz[0], ylim_khz[1]))
    return [Patch(color=SHADE_RGB, label="bulk: both sectors"), Patch(color=EVEN_RGB, label="bulk: even only"),
            Patch(color=ODD_RGB, label="bulk: odd only")]


def mirror_plane_crossings(model, k_pi_over_a, *, n_kz: int = 512, window_khz=(0.0, np.inf),
                           surface="001") -> NDArray:
    """Where an even and an odd bulk band cross along the normal above each k∥ of a mirror line.

    On a mirror line of the surface zone the plane spanned by it and the cut's normal is a
    mirror plane of the bulk, and a band of one sector crossing a band of the other is
    protected: these are the nodal rings lying in that plane, and the points are their
    projections on the band plot (the paper's red circles in Fig. 2).  Sign changes of
    ``f_even,i - f_odd,j`` between samples of the normal wavevector (``n_kz`` over one period
    of the cut's bulk chain, docs/model.md §10.1), located by linear interpolation.

    Parameters
    ----------
    surface : {"001", "110", "111"}
        The cut (default "001"): its mirror lines and its normal.

    Returns
    -------
    ndarray, shape=(n_points, 3)
        ``(index into k_pi_over_a, normal wavevector in pi/a, frequency in Hz)`` of every
        crossing (k_z for (001)).
    """
    from ..analysis._chain import chain_matrices, normal_period_pi_over_a
    from ..analysis.sectors import mirror_line
    from ..units import omega2_to_hz

    k = np.atleast_2d(np.asarray(k_pi_over_a, dtype=float))
    kz = np.arange(n_kz + 1) * (normal_period_pi_over_a(surface) / n_kz)
    out = []
    for i, kp in enumerate(k):
        line = mirror_line(kp, surface=surface)
        if line is None:
            continue
        D = chain_matrices(model, surface, kp, kz)[0]
        f = {s: omega2_to_hz(np.linalg.eigvalsh(line.project(D, s))) for s in ("even", "odd")}
        diff = f["even"][:, :, None] - f["odd"][:, None, :]  # (n_kz+1, 3, 3)
        # Bands of the two sectors degenerate along the whole line (the transverse pair on the
        # k_z axis at Γ̄) change sign by rounding only: a crossing must separate the bands again.
        apart = np.abs(diff) > 1e-6 * np.abs(f["even"]).max()
        a, b, c = np.nonzero((np.sign(diff[1:]) * np.sign(diff[:-1]) < 0) & (apart[1:] | apart[:-1]))
        for j, be, bo in zip(a, b, c):
            d0, d1 = diff[j, be, bo], diff[j + 1, be, bo]
            s = d0 / (d0 - d1)
            freq = (1 - s) * f["even"][j, be] + s * f["even"][j + 1, be]
            if window_khz[0] * 1e3 <= freq <= window_khz[1] * 1e3:
                out.append((i, kz[j] + s * (kz[j + 1] - kz[j]), freq))
    return np.array(out).reshape(-1, 3)


def _numbered_k_axis(ax, bands, x):
    """k in pi/a on a top axis when the path is one straight segment (k_x along Γ̄-X̄)."""
    k = np.asarray(bands.k_pi_over_a, dtype=float)
    if len(k) < 2:
        return
    step = k[-1] - k[0]
    length = np.linalg.norm(step)
    if length == 0 or np.max(np.abs((k - k[0]) - np.outer((x - x[0]) / length, step))) > 1e-9 * max(length, 1):
        return
    unit = step / length
    along_x = abs(unit[0]) > 1 - 1e-12
    start = k[0, 0] if along_x else np.linalg.norm(k[0])
    sign = np.sign(unit[0]) if along_x else 1.0
    top = ax.secondary_xaxis("top", functions=(lambda d: start + sign * (d - x[0]),
                                               lambda v: x[0] + sign * (v - start)))
    top.set_xlabel(r"$k_x$ ($\pi/a$)" if along_x else r"$|k_\parallel|$ ($\pi/a$)", fontsize=9)
    top.tick_params(direction="in", labelsize=8)


#: Two modes at one k∥ closer than this (relative) with one on each surface are one degenerate pair
#: of a symmetric slab: the cluster tolerance of :func:`slabmodes.analysis.separate_surfaces`, which
#: rotated them apart, so that either order of the pair is the solver's arbitrary choice.
PAIR_RTOL = 1e-8
#: Largest and smallest marker sizes (points) of classified states; between them the size follows
#: the spacing of the k-points on the canvas, so that neighbouring markers touch but do not merge.
_MARKER_PT = (3.0, 8.0)
#: A mode with more than this much of full surface colour on each side is a state of both surfaces.
BOTH_SIDES_SHARE = 0.35


def _side_excess(weight, uniform):
    """How far a surface weight is above a bulk mode's share of the surface layers, 0..1.

    A bulk mode of an N-layer slab holds about ``uniform = layers / N`` of its energy in the
    surface layers of each side; colouring by the raw weight would tint every bulk dot.
    Full colour at a weight of 0.5, the default surface threshold.
    """
    return np.clip((weight - uniform) / max(0.5 - uniform, 1e-9), 0.0, 1.0)


def degenerate_pairs(k_index, frequencies_hz, on_top, on_bottom, rtol: float = PAIR_RTOL):
    """Index pairs ``(i, j)`` of modes at one k∥ within ``rtol`` that are one top and one bottom state.

    Parameters
    ----------
    k_index, frequencies_hz : ndarray, shape=(n_modes,)
    on_top, on_bottom : ndarray of bool, shape=(n_modes,)
        Which modes belong to each surface.

    Returns
    -------
    ndarray of int, shape=(n_pairs, 2)
    """
    k_index = np.asarray(k_index)
    f = np.asarray(frequencies_hz, dtype=float)
    order = np.lexsort((f, k_index))
    a, b = order[:-1], order[1:]
    close = (k_index[a] == k_index[b]) & (np.abs(f[b] - f[a]) <= rtol * np.maximum(np.abs(f[a]), np.abs(f[b])))
    opposite = (on_top[a] & on_bottom[b]) | (on_bottom[a] & on_top[b])
    pick = np.flatnonzero(close & opposite)
    # a mode in two pairs (three modes within rtol) keeps its first
    taken = np.zeros(f.size, bool)
    pairs = []
    for n in pick:
        if not (taken[a[n]] or taken[b[n]]):
            taken[a[n]] = taken[b[n]] = True
            pairs.append((a[n], b[n]))
    return np.array(pairs, dtype=int).reshape(-1, 2)


def _k_spacing_pt(ax, x, xlim):
    """Distance between neighbouring k-points on the canvas, points."""
    fig = ax.get_figure()
    width_pt = ax.get_position().width * fig.get_size_inches()[0] * 72.0
    steps = np.diff(np.unique(x))
    step = np.median(steps) if steps.size else 1.0
    return width_pt * step / max(xlim[1] - xlim[0], 1e-12)


#: Topological states further apart in frequency than this (kHz) belong to different bands for the zoom.
_ZOOM_SPLIT_KHZ = 2.0


def _zoom_window(bands, x, f_khz, classes):
    """The k and frequency range of the topological states, padded: the gap panel (None if there are none)."""
    topo = classes == "topological"
    if not topo.any():
        return None
    xs, fs = x[bands.k_index][topo], f_khz[topo]
    # The band the states form, without a stray state elsewhere stretching the panel: sorted, the
    # frequencies split where neighbours are more than _ZOOM_SPLIT_KHZ apart; the most populous run.
    order = np.argsort(fs)
    runs = np.split(order, np.flatnonzero(np.diff(fs[order]) > _ZOOM_SPLIT_KHZ) + 1)
    main = max(runs, key=len)
    xs, fs = xs[main], fs[main]
    f_lo, f_hi = fs.min(), fs.max()
    span_x = max(xs.max() - xs.min(), 0.1 * (x[-1] - x[0]))
    span_f = max(f_hi - f_lo, 2.0)
    xlim = (max(x[0], xs.min() - 0.15 * span_x), min(x[-1], xs.max() + 0.15 * span_x))
    if xlim[1] - xlim[0] < 1e-9:
        return None
    return xlim, (f_lo - 0.3 * span_f, f_hi + 0.6 * span_f)


def _draw_slab_bands(ax, bands, *, x, f_khz, xlim, ylim, colour_by, projected, line, n_kz, crossings, model):
    """One panel of slab bands; returns the legend handles (label -> handle)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = {}
    spacing = _k_spacing_pt(ax, x, xlim)
    ms = float(np.clip(0.9 * spacing, *_MARKER_PT))
    dot = float(np.clip(0.6 * spacing, 1.2, 3.5))  # diameter of a full-weight dot, points
    if projected and line is not None:
        for h in _shade_sectors(ax, x, model, np.atleast_2d(bands.k_pi_over_a), n_kz, ylim,
                                cut=getattr(bands, "surface", "001")):
            handles[h.get_label()] = h
    elif projected:
        lo, hi = projected_bulk_edges(model, bands.k_pi_over_a, n_kz=n_kz, surface=getattr(bands, "surface", "001"))
        for b in range(6):
            ax.fill_between(x, lo[:, b] / KHZ, hi[:, b] / KHZ, color=SHADE_RGB, linewidth=0, zorder=0)
        handles["projected bulk"] = Patch(color=SHADE_RGB, label="projected bulk")
    if crossings is not None and len(crossings):
        ring = dict(ls="", marker="o", ms=max(1.2, 0.35 * ms), mfc=RING_RGB, mec="none", zorder=1.5, alpha=0.8)
        ax.plot(x[crossings[:, 0].astype(int)], crossings[:, 2] / KHZ, **ring)
        handles["nodal rings (projected)"] = Line2D([], [], **{**ring, "ms": 3}, label="nodal rings (projected)")
    xm = x[bands.k_index]
    classes = bands.extra.get("class")
    classes = np.asarray(classes).astype(str) if classes is not None else None
    side = bands.extra.get("side")
    side = np.asarray(side).astype(str) if side is not None else None
    marked = np.isin(classes, ("topological", "trivial")) if classes is not None else np.zeros(xm.size, bool)
    if bands.weight_top is not None and colour_by != "none":
        uniform = (bands.surface_layers or 4) / max(bands.layers, 1)
        wt = np.clip(bands.weight_top, 0, 1)
        wb = np.clip(bands.weight_bottom, 0, 1)
        if colour_by == "side":
            et, eb = _side_excess(wt, uniform), _side_excess(wb, uniform)
            total = np.maximum(et + eb, 1.0)
            et, eb = et / total, eb / total
            rgb = (1 - et - eb)[:, None] * BULK_RGB + et[:, None] * TOP_RGB + eb[:, None] * BOTTOM_RGB
            strength = et + eb
            pairs = degenerate_pairs(bands.k_index, bands.frequencies_hz, (et > 0.5) & (et > eb),
                                     (eb > 0.5) & (eb > et))
            # A mode with much of its energy on each surface (a hybridised pair of a symmetric slab,
            # split by more than PAIR_RTOL) is one state of both surfaces too, drawn like a pair.
            both_sides = (et > BOTH_SIDES_SHARE) & (eb > BOTH_SIDES_SHARE)
            alone = ~marked & ~both_sides
            alone[pairs.ravel()] = False
            if np.any(alone & (et > 0.5)):
                handles["top"] = _colour_key("top")
            if np.any(alone & (eb > 0.5)):
                handles["bottom"] = _colour_key("bottom")
        else:
            strength = _side_excess(np.clip(wt + wb, 0, 1), 2 * uniform)
            rgb = (1 - strength)[:, None] * BULK_RGB + strength[:, None] * SURFACE_RGB
            pairs = np.zeros((0, 2), int)
            both_sides = np.zeros(xm.size, bool)
            handles["surface"] = Line2D([], [], ls="", marker="o", ms=4, color=SURFACE_RGB,
                                        label=f"surface ({bands.surface_layers} layers)")
        handles["bulk-like"] = Line2D([], [], ls="", marker="o", ms=2, color=BULK_RGB, label="bulk-like")
        single = ~marked & ~both_sides
        single[pairs.ravel()] = False
        order = np.flatnonzero(single)[np.argsort(strength[single])]  # surface states drawn last, on top
        # Area grows with the surface weight so that the few surface states stand out of the
        # dense bulk continuum of a thick slab.
        size = (0.45 * dot + 0.55 * dot * strength[order]) ** 2
        ax.scatter(xm[order], f_khz[order], s=size, c=np.clip(rgb[order], 0, 1), linewidths=0, zorder=2,
                   rasterized=len(order) > 20000)
        dots = np.concatenate([pairs[~marked[pairs[:, 0]] & ~marked[pairs[:, 1]], 0],
                               np.flatnonzero(both_sides & ~marked)])
        if len(dots):
            # One state of both surfaces: one dot, its left half red (top), its right half blue.
            ax.plot(xm[dots], f_khz[dots], ls="", marker="o", ms=dot, fillstyle="left", mfc=TOP_RGB,
                    mfcalt=BOTTOM_RGB, mec="none", zorder=2.5)
            handles["both"] = _colour_key("both")
    else:
        ax.scatter(xm, f_khz, s=1.5, c="k", linewidths=0, zorder=2, rasterized=len(xm) > 20000)
        handles["slab modes"] = Line2D([], [], ls="", marker="o", ms=2.5, color="k", label="slab modes")
    if classes is not None:
        if side is None:
            side = np.full(classes.shape, "none")
        side = side.copy()
        # A degenerate pair of marked states is drawn once, as a state of both surfaces.
        pairs = degenerate_pairs(bands.k_index, bands.frequencies_hz, marked & (side == "top"),
                                 marked & (side == "bottom"))
        side[pairs[:, 0]] = "both"
        shown = marked.copy()
        shown[pairs[:, 1]] = False
        style = {"top": dict(mfc=TOP_RGB), "bottom": dict(mfc=BOTTOM_RGB),
                 "both": dict(fillstyle="left", mfc=TOP_RGB, mfcalt=BOTTOM_RGB)}
        for cls, marker, scale in (("topological", "*", 1.25), ("trivial", "^", 0.85)):
            for s, kw in style.items():
                pick = shown & (classes == cls) & (side == s)
                ax.plot(xm[pick], f_khz[pick], ls="", marker=marker, ms=scale * ms, mec="k", mew=0.3,
                        zorder=4 if cls == "topological" else 3, **kw)
            unsided = shown & (classes == cls) & ~np.isin(side, list(style))
            ax.plot(xm[unsided], f_khz[unsided], ls="", marker=marker, ms=scale * ms, mfc="gold", mec="k", mew=0.3,
                    zorder=3)
        handles["topological surface state"] = Line2D([], [], ls="", marker="*", ms=8, mfc="0.6", mec="k", mew=0.4,
                                                      label="topological surface state")
        handles["trivial surface state"] = Line2D([], [], ls="", marker="^", ms=5, mfc="0.6", mec="k", mew=0.4,
                                                  label="trivial surface state")
        for s in ("top", "bottom", "both"):
            if s in set(side[shown]):
                handles[s] = _colour_key(s)
        binding = bands.extra.get("binding")
        if binding is not None:
            bic = shown & (np.asarray(binding).astype(str) == "bound_in_continuum")
            if bic.any():
                ax.plot(xm[bic], f_khz[bic], ls="", marker="o", ms=1.9 * ms, mfc="none", mec="k", mew=0.5, zorder=5)
                handles["bound in its sector's gap (BIC)"] = Line2D(
                    [], [], ls="", marker="o", ms=7, mfc="none", mec="k", label="bound in its sector's gap (BIC)")
    if bands.path is not None and len(bands.path.tick_distance):
        ticks = bands.path.tick_distance
        ax.set_xticks(ticks, [_tick_label(t) for t in bands.path.tick_labels])
        for t in ticks[1:-1]:
            ax.axvline(t, color="0.5", lw=0.6, zorder=1)
        ax.set_xlabel(r"$k_\parallel$")
    else:
        ax.set_xlabel(r"path length ($\pi/a$)")
    _numbered_k_axis(ax, bands, x)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    return handles


def _colour_key(side):
    """The legend's colour key: a square red (top), blue (bottom) or half and half (both surfaces)."""
    from matplotlib.lines import Line2D

    style = {"top": dict(mfc=TOP_RGB), "bottom": dict(mfc=BOTTOM_RGB),
             "both": dict(fillstyle="left", mfc=TOP_RGB, mfcalt=BOTTOM_RGB)}[side]
    label = {"top": "top surface", "bottom": "bottom surface", "both": "both surfaces (degenerate or split pair)"}
    return Line2D([], [], ls="", marker="s", ms=6, mec="none", label=label[side], **style)


#: Legend order: what is shaded, then the colours (which surface), then the shapes (which class).
_LEGEND_ORDER = ("bulk: both sectors", "bulk: even only", "bulk: odd only", "projected bulk", "nodal rings (projected)",
                 "top", "bottom", "both", "surface", "topological surface state", "trivial surface state",
                 "bound in its sector's gap (BIC)", "bulk-like", "slab modes")


def _legend_handles(handles):
    """The handles in :data:`_LEGEND_ORDER` (the dict keys name them; labels may repeat no entry)."""
    return [handles[k] for k in _LEGEND_ORDER if k in handles] + [h for k, h in handles.items()
                                                                  if k not in _LEGEND_ORDER]


def bands_panels_figure(bands_list, *, titles=None, projected: bool = True, colour_by: str = "auto",
                        n_kz: int = 128, ylim_khz=None, sectors: str | bool = "auto",
                        nodal_window_khz=(140.0, 160.0), zoom="auto", figsize=None, suptitle: str | None = None):
    """Slab bands of one or more slabs side by side, sharing the frequency axis and one legend.

    Every panel is drawn as :func:`bands_figure` draws its one; with ``zoom`` a single slab gets a
    second panel on the gap that holds its topological states (``"auto"``: the k and frequency
    span of the states classified topological, padded; a pair ``((x0, x1), (f0, f1))`` in path
    length (pi/a) and kHz; None: no zoom).  Several slabs get no zoom panel.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.patches import Rectangle

    from ..model import GranularModel

    bands_list = list(bands_list)
    if not bands_list:
        raise ParameterError("bands_panels_figure needs at least one Bands")
    choice("colour_by", colour_by, ("auto", "side", "surface", "none"))
    if sectors not in ("auto", True, False):
        raise ParameterError(f"sectors must be 'auto', True or False, got {sectors!r}")
    titles = list(titles) if titles is not None else [None] * len(bands_list)
    window = None
    if len(bands_list) == 1 and zoom is not None:
        b = bands_list[0]
        classes = b.extra.get("class")
        if isinstance(zoom, str):
            choice("zoom", zoom, ("auto",))
            window = (_zoom_window(b, _distance(b), b.frequencies_hz / KHZ, np.asarray(classes).astype(str))
                      if classes is not None else None)
        else:
            (x0, x1), (f0, f1) = zoom
            window = ((float(x0), float(x1)), (float(f0), float(f1)))
    n_panels = len(bands_list) + (window is not None)
    if figsize is None:
        figsize = (4.2 * n_panels if n_panels > 1 else 4.2, 5.0 if n_panels > 1 else 4.8)
    fig = _new_figure(figsize)
    axes = fig.subplots(1, n_panels, squeeze=False)[0]
    handles = {}
    for i, b in enumerate(bands_list):
        model = GranularModel.from_dict(b.model)
        x = _distance(b)
        f_khz = b.frequencies_hz / KHZ
        ylim = ylim_khz
        if ylim is None:
            if b.window_hz is not None:
                ylim = (max(b.window_hz[0] / KHZ, min(0.0, f_khz.min(initial=0.0))), b.window_hz[1] / KHZ)
            else:
                ylim = (min(0.0, f_khz.min(initial=0.0)), 1.02 * f_khz.max(initial=1.0))
        cut = getattr(b, "surface", "001")
        line = _sector_line(b.k_pi_over_a, cut) if projected and sectors is not False else None
        if sectors is True and line is None:
            raise ParameterError("sectors=True needs every k∥ on one mirror line of the surface zone")
        crossings = None
        if projected and line is not None and nodal_window_khz is not None:
            crossings = mirror_plane_crossings(model, b.k_pi_over_a, window_khz=nodal_window_khz, surface=cut)
        # "auto" is the scenes' choice for every slab, symmetric or not: red top / blue bottom, a
        # degenerate or hybridised pair of a symmetric slab one half-and-half dot (degenerate_pairs,
        # BOTH_SIDES_SHARE), so `plot RESULT` draws a scene's bands as the scene did.
        colour = "side" if colour_by == "auto" else colour_by
        xlim = (x[0], x[-1] if x[-1] > x[0] else x[0] + 1)
        common = dict(x=x, f_khz=f_khz, colour_by=colour, projected=projected, line=line, n_kz=n_kz,
                      crossings=crossings, model=model)
        handles.update(_draw_slab_bands(axes[i], b, xlim=xlim, ylim=ylim, **common))
        title = titles[i] if titles[i] is not None else f"N = {b.layers}, top {b.top}, bottom {b.bottom}"
        axes[i].set_title(title, fontsize=10)
        if i == 0:
            axes[i].set_ylabel("Frequency (kHz)")
        if window is not None:
            zx, zf = window
            axes[i].add_patch(Rectangle((zx[0], zf[0]), zx[1] - zx[0], zf[1] - zf[0], fill=False, ec="k", lw=0.8,
                                        ls="--", zorder=6))
            zax = axes[i + 1]
            handles.update(_draw_slab_bands(zax, b, xlim=zx, ylim=zf, **common))
            zax.set_title(f"dashed box zoomed: the gap, {zf[0]:.0f}–{zf[1]:.0f} kHz", fontsize=10)
            zax.set_ylabel("Frequency (kHz)")
            for spine in zax.spines.values():
                spine.set_linestyle("--")
    # One legend for every panel, below them, outside the data.
    fig.legend(handles=_legend_handles(handles), loc="outside lower center", ncol=2 if n_panels == 1 else 3,
               fontsize=7 if n_panels == 1 else 8, frameon=False, handletextpad=0.3, columnspacing=1.0)
    if suptitle:
        fig.suptitle(suptitle, fontsize=11)
    _style(fig)
    return fig


def bands_figure(bands, *, projected: bool = True, colour_by: str = "auto", n_kz: int = 128, ylim_khz=None,
                 title: str | None = None, figsize=None, sectors: str | bool = "auto",
                 nodal_window_khz=(140.0, 160.0), zoom="auto"):
    """Slab bands along their k-path, coloured by surface weight, over the shaded projected bulk.

    Parameters
    ----------
    bands : Bands
    projected : bool
        Shade the projected bulk bands (computed from the bulk D(k), no slab solve).
    colour_by : {"auto", "side", "surface", "none"}
        "side": red top, blue bottom (a degenerate top/bottom pair as one dot, half red, half
        blue); "surface": total surface weight; "auto" (default): "side" on every slab, as the
        scenes draw; "none": black dots.
    n_kz : int
        k_z samples of the projection.
    ylim_khz : (float, float), optional
        Frequency range; default the solve window or the data range.
    title : str, optional
        Default: layers and terminations.
    figsize : (float, float), optional
        Inches; default (4.2, 4.8), (8.4, 5.0) with a zoom panel.
    sectors : {"auto", True, False}
        Shade the projected bulk per mirror sector (default "auto": when every k∥ lies on one
        mirror line of the surface zone).
    nodal_window_khz : (float, float) or None
        On a mirror line, mark where the nodal rings of the bulk mirror plane above the line
        project (:func:`mirror_plane_crossings`, the paper's red circles, here small dots that
        leave the bands readable) in this window (default 140-160 kHz, the rings of Fig. 1d);
        None: not drawn.
    zoom : "auto", ((x0, x1), (f0, f1)) or None
        A second panel on the gap of the topological states (:func:`bands_panels_figure`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    return bands_panels_figure([bands], titles=[title], projected=projected, colour_by=colour_by, n_kz=n_kz,
                               ylim_khz=ylim_khz, sectors=sectors, nodal_window_khz=nodal_window_khz, zoom=zoom,
                               figsize=figsize)


#: Frequency band the paper's Fig. 1b highlights: the accidental crossings near 150 kHz (kHz).
CROSSING_WINDOW_KHZ = (145.0, 158.0)


def mode_character(model, k_pi_over_a) -> NDArray:
    """The paper's labels of bulk modes from the eigenvector: L, TR, R or RT, shape=(n_k, 6).

    Translation-dominated modes (over half of the kinetic energy in u) are ``"L"`` when u is
    mostly along k and ``"TR"`` otherwise; rotation-dominated ones are ``"R"`` when w is mostly
    along k and ``"RT"`` otherwise.  At k = 0, where there is no direction, ``""``.
    """
    from ..assembly import bulk_modes

    k = np.atleast_2d(np.asarray(k_pi_over_a, dtype=float))
    _, vec = bulk_modes(model, k, vectors=True)  # mass-scaled: |y|^2 is the kinetic-energy share
    norm = np.linalg.norm(k, axis=1)
    khat = k / np.where(norm > 0, norm, 1.0)[:, None]
    u, w = vec[:, :3, :], vec[:, 3:, :]
    translation = np.sum(np.abs(u) ** 2, axis=1)
    along_u = np.abs(np.einsum("ki,kib->kb", khat, u)) ** 2 / np.maximum(translation, 1e-300)
    along_w = np.abs(np.einsum("ki,kib->kb", khat, w)) ** 2 / np.maximum(1 - translation, 1e-300)
    label = np.where(translation > 0.5, np.where(along_u > 0.5, "L", "TR"), np.where(along_w > 0.5, "R", "RT"))
    label[norm == 0] = ""
    return label


#: Sampled gap minima below this (relative) are crossing candidates: a linear crossing between two samples
#: 1/60 pi/a apart leaves a sampled gap of up to ~3e-3 (the L-U and L-K crossings); each candidate is refined.
CROSSING_CANDIDATE_RTOL = 6e-3
#: A refined candidate is a crossing when its gap on a grid of _REFINE_POINTS across two samples closes below this.
_REFINED_RTOL, _REFINE_POINTS = 2e-4, 81


def _refined_crossings(model, path, x, ki, bi) -> tuple[NDArray, NDArray]:
    """Crossing candidates (sample ``ki``, lower band ``bi``) refined on a fine grid between their neighbours.

    Returns the path positions and frequencies (kHz) of the candidates whose gap closes there (the
    others, avoided crossings, are dropped).
    """
    from ..assembly import bulk_modes

    k = np.asarray(path.k_pi_over_a, dtype=float)
    out_x, out_y = [], []
    t = np.linspace(0.0, 1.0, _REFINE_POINTS)
    for i, b in zip(ki, bi):
        lo, hi = max(i - 1, 0), min(i + 1, len(x) - 1)
        if x[hi] - x[lo] <= 0:
            continue
        fine = bulk_modes(model, k[lo] + t[:, None] * (k[hi] - k[lo])) / KHZ
        gap = (fine[:, b + 1] - fine[:, b]) / fine[:, b + 1]
        j = int(np.argmin(gap))
        if gap[j] < _REFINED_RTOL:
            out_x.append(x[lo] + t[j] * (x[hi] - x[lo]))
            out_y.append(0.5 * (fine[j, b] + fine[j, b + 1]))
    return np.array(out_x), np.array(out_y)


def path_length_axis(ax, label: str = r"path length ($\pi/a$)"):
    """A numbered top axis: the distance along the k-path in pi/a (the bottom one names the points)."""
    top = ax.secondary_xaxis("top")
    top.set_xlabel(label, fontsize=8)
    top.tick_params(direction="in", labelsize=7)
    return top


#: The paper's Fig. 1b/1d symbols for crossings on these path segments (unordered end points).
_PAPER_SYMBOLS = {frozenset(("Γ", "X")): ("s", "square: Γ–X"), frozenset(("Γ", "K")): ("^", "triangle: Γ–K"),
                  frozenset(("L", "U")): ("D", "diamond: L–U"), frozenset(("L", "K")): ("h", "hexagon: L–K")}


def _paper_symbols(ax, path, x, y) -> None:
    """Overlay the paper's orange symbols on the crossing points of Γ–X, Γ–K, L–U and L–K (Fig. 1d's)."""
    ticks = np.asarray(path.tick_distance)
    names = [t.split("|") for t in path.tick_labels]
    segment = np.clip(np.searchsorted(ticks, x, side="right") - 1, 0, len(ticks) - 2)
    for key, (marker, label) in _PAPER_SYMBOLS.items():
        # a jump tick "K|U" ends the segment before it at K and starts the next at U
        mine = np.array([frozenset((names[s][-1], names[s + 1][0])) == key for s in segment], dtype=bool)
        if mine.any():
            ax.plot(x[mine], y[mine], ls="", marker=marker, ms=4.5, mfc=(1.0, 0.55, 0.0), mec="k", mew=0.5,
                    zorder=4, label=label)


def bulk_figure(model=None, path=None, *, figsize=(6.4, 4.0), title: str | None = "FCC bulk bands",
                frequencies_hz=None, annotate: bool = True):
    """The six bulk bands along an FCC path (the paper's Fig. 1b).

    Parameters
    ----------
    model : GranularModel, optional
        Default the paper's.
    path : KPath, optional
        Default :func:`slabmodes.lattice.fcc_path` (Γ-X-W-K-Γ-L-U-W-L-K|U-X).
    frequencies_hz : ndarray, shape=(n_k, 6), optional
        The bands at ``path``'s k-points, already computed (a saved BulkBands); default: computed from ``model``.
    annotate : bool
        Shade the crossing region near 150 kHz the paper highlights (:data:`CROSSING_WINDOW_KHZ`),
        mark the crossing points in it (sampled minima of the gaps, refined on a fine grid when
        the bands are computed here; the paper's orange symbols on Γ–X, Γ–K, L–U and L–K, as in
        Fig. 1d), and label each band on every path segment by
        its eigenvector character (:func:`mode_character`: L, TR, R, RT; default True).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..assembly import bulk_modes
    from ..lattice import fcc_path
    from ..model import GranularModel

    model = GranularModel() if model is None else model
    path = fcc_path(points_per_inverse_pi_over_a=60.0) if path is None else path
    f_khz = (bulk_modes(model, path.k_pi_over_a) if frequencies_hz is None else np.asarray(frequencies_hz)) / KHZ
    fig = _new_figure(figsize)
    ax = fig.add_subplot()
    x = path.distance
    # Break the lines at path jumps (a "U|K" tick): consecutive points at equal distance.
    jumps = np.flatnonzero(np.diff(x) == 0) + 1
    for seg in np.split(np.arange(len(x)), jumps):
        ax.plot(x[seg], f_khz[seg], color="k", lw=1.1)
    if annotate:
        lo, hi = CROSSING_WINDOW_KHZ
        # Named in the legend, not on the plot, where the text sat on bands and crossing points.
        ax.axhspan(lo, hi, color=(1.0, 0.93, 0.75), zorder=0, lw=0,
                   label=f"{lo:g}–{hi:g} kHz: the crossings near 150 kHz")
        gap = np.diff(f_khz, axis=1) / np.maximum(f_khz[:, 1:], 1e-9)
        near = (gap < CROSSING_CANDIDATE_RTOL) & (f_khz[:, 1:] > lo) & (f_khz[:, 1:] < hi)
        # Local minima of each neighbouring-band gap along the path, one marker per crossing; a
        # degeneracy along a whole segment (symmetry-enforced, e.g. the transverse pair on Γ-X) is
        # not a crossing: the gap must open three samples away on at least one side (a band that
        # crosses a degenerate pair leaves the gap closed on the other side).
        is_min = np.zeros_like(near)
        is_min[3:-3] = ((gap[3:-3] <= gap[2:-4]) & (gap[3:-3] <= gap[4:-2])
                        & ((gap[:-6] > CROSSING_CANDIDATE_RTOL) | (gap[6:] > CROSSING_CANDIDATE_RTOL)))
        ki, bi = np.nonzero(near & is_min)
        if frequencies_hz is None:  # the bands can be recomputed: refine every candidate on a fine grid
            x_cross, y_cross = _refined_crossings(model, path, x, ki, bi)
        else:
            x_cross, y_cross = x[ki], 0.5 * (f_khz[ki, bi] + f_khz[ki, bi + 1])
        ax.plot(x_cross, y_cross, ls="", marker="o", ms=5, mfc="none",
                mec=(0.85, 0.1, 0.1), mew=1.0, zorder=3, label="crossing points")
        _paper_symbols(ax, path, x_cross, y_cross)
        labels = mode_character(model, path.k_pi_over_a)
        ticks = np.asarray(path.tick_distance)
        for a, b in zip(ticks[:-1], ticks[1:]):
            if b - a < 1e-9:
                continue
            i = int(np.argmin(np.abs(x - 0.5 * (a + b))))
            order = np.argsort(f_khz[i])
            last = -np.inf
            for band in order:
                y = f_khz[i, band]
                if labels[i, band] and y - last > 0.035 * f_khz.max():  # no overlapping labels
                    ax.text(x[i], y, labels[i, band], fontsize=6, ha="center", va="bottom", color=(0.1, 0.3, 0.6),
                            zorder=4)
                    last = y
        # Outside the axes, below them: the legend must not hide data.
        fig.legend(loc="outside lower center", ncol=3, fontsize=7, frameon=False, handletextpad=0.3)
    ax.set_xticks(path.tick_distance, [_tick_label(t) for t in path.tick_labels])
    for t in path.tick_distance[1:-1]:
        ax.axvline(t, color="0.6", lw=0.6, zorder=0)
    ax.set_xlim(x[0], x[-1])
    path_length_axis(ax)
    ax.set_ylim(0, 1.04 * f_khz.max())
    ax.set_ylabel("Frequency (kHz)")
    ax.set_xlabel(r"$\mathbf{k}$ along the FCC path (labels: L longitudinal, TR transverse, R rotational, "
                  r"RT rotational-transverse)", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    _style(fig)
    return fig


def write(path, figure_or_bands, *, dpi: int = 200, overwrite: bool = True, **options) -> Path:
    """Save a band figure as PNG or PDF (by the suffix of ``path``), atomically.

    Parameters
    ----------
    path : str or Path
        Ends in ``.png`` or ``.pdf``.
    figure_or_bands : matplotlib Figure or Bands
        A Bands is drawn with :func:`bands_figure` (``options`` go there).
    dpi : int
        PNG resolution (PDF text and lines stay vector).
    overwrite : bool
    """
    from matplotlib.figure import Figure

    from ..solvers import Bands

    path = check_suffix(path, _SUFFIXES, "band plot")
    if isinstance(figure_or_bands, Bands):
        fig = bands_figure(figure_or_bands, **options)
    elif isinstance(figure_or_bands, Figure):
        if options:
            raise ParameterError(f"options {sorted(options)} apply to Bands only, not to a ready figure")
        fig = figure_or_bands
    else:
        raise ParameterError(f"can plot a Bands or a matplotlib Figure, got {type(figure_or_bands).__name__}")
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=integer("dpi", dpi, minimum=10), format=path.suffix.lower()[1:])
    return path


def read(path) -> NDArray[np.float64]:
    """A saved PNG plot as RGBA floats in [0, 1], shape=(height, width, 4)."""
    return read_png(path)

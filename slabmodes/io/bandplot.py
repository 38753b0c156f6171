"""Band diagrams with matplotlib (Agg, no display): slab bands over projected bulk (Fig. 2), bulk bands (Fig. 1b).

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot
state), so the library never opens a window.  :func:`write` picks PNG or PDF
by the suffix and writes atomically.

Slab modes are dots coloured by their surface weights.  With ``colour_by=
"side"`` the colour mixes grey (bulk), red (kinetic energy in the top
``surface_layers`` layers) and blue (bottom): ``rgb = (1 - wt - wb) grey + wt
red + wb blue``.  A slab with the same termination on both sides has exactly
or nearly degenerate top/bottom pairs whose solver eigenvectors are arbitrary
mixtures (docs/model.md §10.4), so by default (``"auto"``) such a slab is
coloured by the total surface weight ``wt + wb`` only, which does not depend
on the mixing.  Without weights (bands solved without vectors) the dots are
black.  Where ``Bands.extra["class"]`` is present, topological
surface states get a star and trivial ones an open triangle.  The projected
bulk bands (all k_z at each k∥) are shaded grey, as in the paper's Fig. 2.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .._validate import choice, integer
from ..errors import ParameterError
from ..units import KHZ
from ._common import atomic_path, check_suffix, read_png

__all__ = ["write", "read", "bands_figure", "bulk_figure", "projected_bulk_edges"]

_SUFFIXES = (".png", ".pdf")
TOP_RGB = np.array([0.84, 0.15, 0.16])
BOTTOM_RGB = np.array([0.12, 0.35, 0.80])
SURFACE_RGB = np.array([0.80, 0.10, 0.35])
BULK_RGB = np.array([0.45, 0.45, 0.45])
SHADE_RGB = (0.87, 0.87, 0.87)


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


def projected_bulk_edges(model, k_parallel_pi_over_a, *, n_kz: int = 128) -> tuple[NDArray, NDArray]:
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

    Returns
    -------
    f_min_hz, f_max_hz : ndarray, shape=(n_k, 6)
    """
    from ..analysis import projected_band_ranges

    return projected_band_ranges(model, np.atleast_2d(np.asarray(k_parallel_pi_over_a, dtype=float)),
                                 n_kz=integer("n_kz", n_kz, minimum=8))


def _distance(bands):
    if bands.path is not None and len(bands.path.distance) == bands.n_k:
        return bands.path.distance
    k = bands.k_pi_over_a
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(k, axis=0), axis=1))])


def bands_figure(bands, *, projected: bool = True, colour_by: str = "auto", n_kz: int = 128, ylim_khz=None,
                 title: str | None = None, figsize=(4.2, 4.8)):
    """Slab bands along their k-path, coloured by surface weight, over the shaded projected bulk.

    Parameters
    ----------
    bands : Bands
    projected : bool
        Shade the projected bulk bands (computed from the bulk D(k), no slab solve).
    colour_by : {"auto", "side", "surface", "none"}
        "side": red top, blue bottom; "surface": total surface weight; "auto": "surface"
        when both terminations are equal, else "side"; "none": black dots.
    n_kz : int
        k_z samples of the projection.
    ylim_khz : (float, float), optional
        Frequency range; default the solve window or the data range.
    title : str, optional
        Default: layers and terminations.
    figsize : (float, float)
        Inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from ..model import GranularModel

    fig = _new_figure(figsize)
    ax = fig.add_subplot()
    x = _distance(bands)
    f_khz = bands.frequencies_hz / KHZ
    if ylim_khz is None:
        if bands.window_hz is not None:
            ylim_khz = (max(bands.window_hz[0] / KHZ, min(0.0, f_khz.min(initial=0.0))), bands.window_hz[1] / KHZ)
        else:
            ylim_khz = (min(0.0, f_khz.min(initial=0.0)), 1.02 * f_khz.max(initial=1.0))
    handles = []
    if projected:
        lo, hi = projected_bulk_edges(GranularModel.from_dict(bands.model), bands.k_pi_over_a, n_kz=n_kz)
        for b in range(6):
            ax.fill_between(x, lo[:, b] / KHZ, hi[:, b] / KHZ, color=SHADE_RGB, linewidth=0, zorder=0)
        handles.append(Patch(color=SHADE_RGB, label="projected bulk"))
    xm = x[bands.k_index]
    choice("colour_by", colour_by, ("auto", "side", "surface", "none"))
    if colour_by == "auto":
        colour_by = "surface" if bands.top == bands.bottom else "side"
    if bands.weight_top is not None and colour_by != "none":
        wt = np.clip(bands.weight_top, 0, 1)
        wb = np.clip(bands.weight_bottom, 0, 1)
        surface = np.clip(wt + wb, 0, 1)
        if colour_by == "side":
            rgb = (1 - surface)[:, None] * BULK_RGB + wt[:, None] * TOP_RGB + wb[:, None] * BOTTOM_RGB
            handles += [Line2D([], [], ls="", marker="o", ms=4, color=TOP_RGB, label="top surface"),
                        Line2D([], [], ls="", marker="o", ms=4, color=BOTTOM_RGB, label="bottom surface")]
        else:
            rgb = (1 - surface)[:, None] * BULK_RGB + surface[:, None] * SURFACE_RGB
            handles.append(Line2D([], [], ls="", marker="o", ms=4, color=SURFACE_RGB,
                                  label=f"surface ({bands.surface_layers} layers each side)"))
        handles.append(Line2D([], [], ls="", marker="o", ms=2, color=BULK_RGB, label="bulk-like"))
        order = np.argsort(surface)  # surface states drawn last, on top
        # Area grows with the surface weight so that the few surface states stand out of
        # the dense bulk continuum of a thick slab.
        ax.scatter(xm[order], f_khz[order], s=0.5 + 6.0 * surface[order] ** 2, c=np.clip(rgb[order], 0, 1),
                   linewidths=0, zorder=2, rasterized=len(order) > 20000)
    else:
        ax.scatter(xm, f_khz, s=1.5, c="k", linewidths=0, zorder=2, rasterized=len(xm) > 20000)
        handles.append(Line2D([], [], ls="", marker="o", ms=2.5, color="k", label="slab modes"))
    classes = bands.extra.get("class")
    if classes is not None:
        classes = np.asarray(classes).astype(str)
        topo = classes == "topological"
        trivial = classes == "trivial"
        ax.scatter(xm[topo], f_khz[topo], marker="*", s=46, facecolors="gold", edgecolors="k", linewidths=0.5,
                   zorder=4)
        ax.scatter(xm[trivial], f_khz[trivial], marker="^", s=22, facecolors="none", edgecolors="k", linewidths=0.7,
                   zorder=3)
        handles += [Line2D([], [], ls="", marker="*", ms=8, mfc="gold", mec="k", mew=0.5, label="topological"),
                    Line2D([], [], ls="", marker="^", ms=5, mfc="none", mec="k", label="trivial surface")]
    if bands.path is not None and len(bands.path.tick_distance):
        ticks = bands.path.tick_distance
        ax.set_xticks(ticks, [_tick_label(t) for t in bands.path.tick_labels])
        for t in ticks[1:-1]:
            ax.axvline(t, color="0.5", lw=0.6, zorder=1)
        ax.set_xlabel(r"$k_\parallel$")
    else:
        ax.set_xlabel(r"path length ($\pi/a$)")
    ax.set_xlim(x[0], x[-1] if x[-1] > x[0] else x[0] + 1)
    ax.set_ylim(*ylim_khz)
    ax.set_ylabel("Frequency (kHz)")
    if title is None:
        title = f"N = {bands.layers}, top {bands.top}, bottom {bands.bottom}"
    ax.set_title(title, fontsize=10)
    ax.legend(handles=handles, loc="lower left", fontsize=7, frameon=True, framealpha=0.9, handletextpad=0.3,
              borderpad=0.4)
    _style(fig)
    return fig


def bulk_figure(model=None, path=None, *, figsize=(6.4, 4.0), title: str | None = "FCC bulk bands",
                frequencies_hz=None):
    """The six bulk bands along an FCC path (the paper's Fig. 1b).

    Parameters
    ----------
    model : GranularModel, optional
        Default the paper's.
    path : KPath, optional
        Default :func:`slabmodes.lattice.fcc_path` (Γ-X-W-K-Γ-L-U-W-L-K|U-X).
    frequencies_hz : ndarray, shape=(n_k, 6), optional
        The bands at ``path``'s k-points, already computed (a saved BulkBands); default: computed from ``model``.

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
    ax.set_xticks(path.tick_distance, [_tick_label(t) for t in path.tick_labels])
    for t in path.tick_distance[1:-1]:
        ax.axvline(t, color="0.6", lw=0.6, zorder=0)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(0, 1.04 * f_khz.max())
    ax.set_ylabel("Frequency (kHz)")
    ax.set_xlabel(r"$\mathbf{k}$")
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

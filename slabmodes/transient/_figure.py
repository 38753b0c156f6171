"""The band diagram the paper's way: |S(k, f)| of the recorded line with the eigen bands over it (private).

The map is the space-time FFT (:mod:`._spectrum`) on the true frequency axis, each k column
normalised to its largest value (the source's spectrum and the line's distance from it weigh the k
columns very differently: 1e4 between Γ̄ and X̄ for a pulse from one line) on a log scale; over it,
the edges of the projected bulk bands (:func:`slabmodes.plots.bandplot.projected_bulk_edges`) and
dots for the eigenfrequencies of the slab with the sample's layers and top/bottom terminations
(``slabmodes.solvers.solve_path``, dense) -- by default only those outside the projected bulk (the
surface states: inside, a thick slab's modes fill the bands), ``bands="all"`` draws every one.  So
the paper's Fig. 2 made by its method is read against ours.  A slab sample (one k_x) is drawn as
|S(f)| with its eigenfrequencies as lines.
"""
from __future__ import annotations

import numpy as np

from .._validate import integer
from ..errors import ParameterError

__all__ = ["dispersion_figure", "overlay_slab", "eigen_bands"]

#: Amplitudes below this fraction of the largest (of their k column) are drawn at the floor of the colour scale.
DYNAMIC_RANGE = 1e-4
#: A mode within this distance of a grid-sampled projected band counts as inside it (the sampled
#: edges lie inside the true ones by less than a band's change over one k_z step, n_kz = 128).
EDGE_TOLERANCE_HZ = 100.0


def overlay_slab(result):
    """The :class:`~slabmodes.assembly.Slab` whose bands the recorded line follows: the sample's layers
    and its top and bottom terminations (a box's top and bottom faces)."""
    from ..assembly import Slab
    from ..model import GranularModel

    s = result.sample
    model = GranularModel.from_dict(result.model)
    if s["sample"] == "box":
        layers, top, bottom = s["size"][2], s["faces"]["top"], s["faces"]["bottom"]
    else:
        layers, top, bottom = s["layers"], s["top"], s["bottom"]
    return Slab(int(layers), top=top, bottom=bottom, model=model)


def eigen_bands(slab, k_x_pi_over_a, window_khz):
    """``(k index, frequency Hz)`` of the slab's modes at ``(k_x, 0)`` in ``window_khz``."""
    from ..solvers import solve_path

    k = np.column_stack([np.asarray(k_x_pi_over_a, float), np.zeros(len(k_x_pi_over_a))])
    bands = solve_path(slab.finalized(), k, tuple(window_khz), weights=False, backend="dense")
    return bands.k_index, bands.frequencies_hz


def dispersion_figure(result, *, ylim_khz=None, k_range_pi_over_a=(0.0, 2.0), bands: str = "surface",
                      projected: bool = True, normalise: bool = True, n_band_k: int = 41, title: str | None = None):
    """|S(k, f)| of a :class:`TransientResult` (log scale) with the eigen bands and projected bulk overlaid.

    Parameters
    ----------
    result : TransientResult
    ylim_khz : (float, float) or None
        Frequency range (default 0 to the record's highest true frequency, at most 250 kHz).
    k_range_pi_over_a : (float, float)
        k_x range drawn (default Γ̄-X̄, 0..2).
    bands : {"surface", "all", "none"}
        Eigenmodes drawn: outside the projected bulk (default), every one, none.
    projected : bool
        Draw the projected bulk band edges.
    normalise : bool
        Each k column relative to its largest value (default True).
    n_band_k : int
        k_x points of the eigen overlay (default 41).
    """
    from ..plots.bandplot import projected_bulk_edges
    from ..model import GranularModel

    from .._validate import choice

    n_band_k = integer("overlay k-points", n_band_k, minimum=2)
    choice("bands", bands, ("surface", "all", "none"))
    d = result.dispersion
    f_khz = d.frequency_hz / 1e3
    if ylim_khz is None:
        ylim_khz = (0.0, float(min(f_khz[-1], 250.0)))
    if not ylim_khz[0] < ylim_khz[1]:
        raise ParameterError(f"ylim needs FMIN < FMAX, got {ylim_khz}")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.6, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    model = GranularModel.from_dict(result.model)
    slab = overlay_slab(result) if bands != "none" else None
    sel_f = (f_khz >= ylim_khz[0]) & (f_khz <= ylim_khz[1])
    if len(d.k_pi_over_a) == 1:  # a slab sample: the time spectrum at its k_x
        amp = d.amplitude[0]
        ax.semilogy(f_khz[sel_f], np.maximum(amp[sel_f], amp.max() * DYNAMIC_RANGE), lw=0.8, color="k")
        if slab is not None:
            _, f_modes = eigen_bands(slab, [d.k_pi_over_a[0]], ylim_khz)
            for f in f_modes:
                ax.axvline(f / 1e3, color="C3", lw=0.5)
        ax.set_xlabel("Frequency (kHz)")
        ax.set_ylabel("|S| (m)")
        ax.set_xlim(*ylim_khz)
    else:
        lo_k, hi_k = k_range_pi_over_a
        sel_k = (d.k_pi_over_a >= lo_k - 1e-12) & (d.k_pi_over_a <= hi_k + 1e-12)
        amp = d.amplitude[np.ix_(sel_k, sel_f)]
        if normalise:
            amp = amp / np.maximum(amp.max(axis=1, keepdims=True), np.finfo(float).tiny)
        floor = max(amp.max(initial=0.0) * DYNAMIC_RANGE, np.finfo(float).tiny)
        mesh = ax.pcolormesh(d.k_pi_over_a[sel_k], f_khz[sel_f], np.log10(np.maximum(amp, floor)).T,
                             shading="nearest", cmap="magma", rasterized=True)
        label = f"log10 |S| of {result.dispersion_component}" + (" (per k column)" if normalise else " (m)")
        fig.colorbar(mesh, ax=ax, label=label)
        kx = np.linspace(lo_k, hi_k, n_band_k)
        edges = None
        if projected or bands == "surface":
            edges = projected_bulk_edges(model, np.column_stack([kx, np.zeros_like(kx)]))
        if projected:
            for b in range(edges[0].shape[1]):
                for e in edges:
                    ax.plot(kx, e[:, b] / 1e3, color="0.75", lw=0.6)
        if slab is not None:
            ki, f_modes = eigen_bands(slab, kx, ylim_khz)
            if bands == "surface":
                lo, hi = edges
                inside = ((f_modes[:, None] >= lo[ki] - EDGE_TOLERANCE_HZ)
                          & (f_modes[:, None] <= hi[ki] + EDGE_TOLERANCE_HZ)).any(axis=1)
                ki, f_modes = ki[~inside], f_modes[~inside]
            what = "outside the projected bulk" if bands == "surface" else "all"
            ax.plot(kx[ki], f_modes / 1e3, "o", ms=2.2, mfc="none", mew=0.6, color="cyan",
                    label=f"slab eigenmodes, same layers and terminations ({what})")
            if projected:
                ax.plot([], [], color="0.75", lw=0.6, label="projected bulk band edges")
            fig.legend(loc="outside lower center", fontsize=7, frameon=False)
        ax.set_xlim(lo_k, hi_k)
        ax.set_ylim(*ylim_khz)
        ax.set_xlabel(r"$k_x$ ($\pi/a$), Γ̄–X̄")
        ax.set_ylabel("Frequency (kHz)")
    s = result.sample
    what = (f"box {' x '.join(map(str, s['size']))}" if s["sample"] == "box"
            else f"{s['sample']} of {s['layers']} layers, top {s['top']}")
    ax.set_title(title or f"space-time FFT, {what}; {result.steps} steps of {result.dt_s * 1e6:.3g} us", fontsize=8)
    return fig

"""One figure per result kind, so every saved result file can be drawn again without computing (private)."""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..units import KHZ
from ..io._kinds import BulkBands, FieldMaps, SpectralMap
from ._canvas import _figure

__all__ = ["result_figure", "spectral_figure", "field_maps_figure"]


#: How each binding of a surface-state pole is drawn: on the map (marker) and on A(f) at one k∥ (line style),
#: with its legend label.  Colours that read on the magma map's dark and bright ends alike.
POLE_STYLES = {
    "bound": dict(marker="o", mfc="cyan", mec="none", ls="-", color="C3", label="bound (full gap)"),
    "bound_in_continuum": dict(marker="D", mfc="none", mec="lime", ls="--", color="C2",
                               label="bound in its sector's gap (BIC)"),
    "resonance": dict(marker="x", mfc="none", mec="white", ls=":", color="C0", label="resonance"),
}


def _pole_groups(result: SpectralMap):
    """``[(label, style or None, mask)]`` of the poles by binding; one unlabelled group for files without labels."""
    n = 0 if result.surface_state_k_index is None else len(result.surface_state_k_index)
    if result.surface_state_binding is None:
        return [("surface states (poles)", None, np.ones(n, bool))] if n else []
    binding = np.asarray(result.surface_state_binding).astype(str)
    return [(style["label"], style, binding == name) for name, style in POLE_STYLES.items() if np.any(binding == name)]


def spectral_figure(result: SpectralMap, *, ylim_khz=None, title: str | None = None):
    """A(k∥, f) as a log-scale map along the path (or A(f) at a single k∥), poles as dots or lines.

    Poles with their labels (``surface_state_binding``) are drawn by binding with the styles of
    :data:`POLE_STYLES`: bound, bound in their sector's gap (BIC) and resonances apart, each in the
    legend; poles of files without labels all alike.
    """
    from .bandplot import _tick_label, path_length_axis

    f_khz = result.frequencies_hz / KHZ
    per_khz = result.spectral_function_per_hz * KHZ
    fig = _figure((5.6, 4.6))
    fig.set_layout_engine("constrained")  # room for the top axis and the legend below
    ax = fig.add_subplot()
    poles = result.surface_state_k_index, result.surface_state_frequency_hz
    groups = _pole_groups(result)
    if len(result.k_pi_over_a) > 1:
        floor = max(per_khz.max(initial=0.0) * 1e-6, np.finfo(float).tiny)
        mesh = ax.pcolormesh(result.distance_pi_over_a, f_khz, np.log10(np.maximum(per_khz, floor)).T,
                             shading="nearest", cmap="magma", rasterized=True)
        fig.colorbar(mesh, ax=ax, label="log10 A (1/kHz)")
        for label, style, pick in groups:
            marker = (dict(marker=".", ms=2, color="cyan") if style is None else
                      dict(marker=style["marker"], ms=3, mfc=style["mfc"], mec=style["mec"], mew=0.7))
            ax.plot(result.distance_pi_over_a[poles[0][pick]], poles[1][pick] / KHZ, ls="", label=label, **marker)
        if groups:
            # Below the map, outside it: the legend must not hide data.
            fig.legend(loc="outside lower center", ncol=len(groups), fontsize=7, frameon=False)
        ax.set_xticks(result.tick_distance_pi_over_a, [_tick_label(t) for t in result.tick_labels])
        ax.set_xlim(result.distance_pi_over_a[0], result.distance_pi_over_a[-1])
        ax.set_xlabel(r"$k_\parallel$ along the surface path", fontsize=8)
        path_length_axis(ax)
        ax.set_ylabel("Frequency (kHz)")
        if ylim_khz is not None:
            ax.set_ylim(*ylim_khz)
    else:
        ax.semilogy(f_khz, np.maximum(per_khz[0], np.finfo(float).tiny), lw=0.8, color="k",
                    label="A(f) of the surface layer")
        if result.band_min_hz is not None:
            for i, (lo, hi) in enumerate(zip(result.band_min_hz[0], result.band_max_hz[0])):
                ax.axvspan(lo / KHZ, hi / KHZ, color="0.85", lw=0, label="projected bulk bands" if i == 0 else None)
        for label, style, pick in groups:
            line = dict(color="C3", ls="-") if style is None else dict(color=style["color"], ls=style["ls"])
            for i, p in enumerate(poles[1][pick]):
                ax.axvline(p / KHZ, lw=0.8, label=(label if style else "surface-state poles") if i == 0 else None,
                           **line)
        ax.set_xlabel("Frequency (kHz)")
        ax.set_ylabel("A (1/kHz)")
        ax.set_xlim(*(ylim_khz if ylim_khz is not None else (f_khz[0], f_khz[-1])))
        # Below the plot, outside it: the legend must not hide data.
        fig.legend(loc="outside lower center", ncol=3, fontsize=7, frameon=False)
    at_k = ""
    if len(result.k_pi_over_a) == 1:
        kx, ky = np.asarray(result.k_pi_over_a, dtype=float)[0][:2]
        at_k = f" at k∥ = ({kx:g}, {ky:g}) π/a"
    ax.set_title(title or f"surface spectral function{at_k}, {result.side} {result.termination} "
                          f"(η = {result.broadening_khz:g} kHz)", fontsize=9)
    return fig


def field_maps_figure(result: FieldMaps, *, ylim_khz=None, title: str | None = None):
    """``|u|`` of every saved driven field, one panel per (slab, frequency), in units of a."""
    if ylim_khz is not None:
        raise ParameterError("--ylim does not apply to field maps")
    from matplotlib.lines import Line2D

    n = max(len(result.tags), 1)
    fig = _figure((11.0, 1.2 + 2.2 * n))
    fig.set_layout_engine("constrained")  # room for the key below the maps
    o = result.options or {}
    keys = {}
    for i, (tag, f_hz, u) in enumerate(zip(result.tags, result.frequencies_hz, result.displacement_maps_m)):
        ax = fig.add_subplot(n, 1, i + 1)
        # Sites are a/2 apart in x and z.
        extent = (-0.25, (u.shape[1] - 0.5) / 2, -0.25, (u.shape[0] - 0.5) / 2)
        im = ax.imshow(u, origin="lower", extent=extent, aspect="auto", cmap="inferno", interpolation="nearest")
        fig.colorbar(im, ax=ax, label="|u| (m)")
        margin = o.get("margin_columns")
        if margin:
            for col in (margin - 0.5, u.shape[1] - margin - 0.5):
                ax.axvline(col / 2, color="cyan", ls="--", lw=0.8)
            keys["margins"] = Line2D([], [], color="cyan", ls="--", lw=0.8,
                                     label="inner edges of the absorbing margins")
        # the tag is "<slab>_<f>kHz" with the dot written p (a file-safe key): the title says it plainly
        ax.set_title(f"{tag.split('_')[0]}: {f_hz / KHZ:.3f} kHz", fontsize=9)
        ax.set_ylabel("z / a")
    if result.tags:
        fig.axes[-2 if len(fig.axes) > 1 else -1].set_xlabel("x / a")
    if keys:
        fig.legend(handles=list(keys.values()), loc="outside lower center", fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def result_figure(result, *, ylim_khz=None, title: str | None = None, **options):
    """The figure of any result kind but Modes; ``options`` go to :func:`bandplot.bands_figure` for Bands.

    Kinds: Bands, BulkBands, SpectralMap, FieldMaps, Sweep, TransientResult (its space-time FFT band
    diagram, :func:`slabmodes.transient.dispersion_figure`) and IsoFrequencyMap.
    """
    from ..model import GranularModel
    from ..solvers import Bands, Modes
    from . import bandplot

    if isinstance(result, Bands):
        return bandplot.bands_figure(result, ylim_khz=ylim_khz, title=title, **options)
    if options:
        raise ParameterError(f"options {sorted(options)} apply to slab bands only, not to {type(result).__name__}")
    if isinstance(result, BulkBands):
        fig = bandplot.bulk_figure(GranularModel.from_dict(result.model), result.path,
                                   frequencies_hz=result.frequencies_hz,
                                   **({"title": title} if title else {}))
        if ylim_khz is not None:
            fig.axes[0].set_ylim(*ylim_khz)
        return fig
    if isinstance(result, SpectralMap):
        return spectral_figure(result, ylim_khz=ylim_khz, title=title)
    if isinstance(result, FieldMaps):
        return field_maps_figure(result, ylim_khz=ylim_khz, title=title)
    if type(result).__name__ == "Sweep":
        from .sweepplots import figure

        if ylim_khz is not None:
            raise ParameterError("--ylim does not apply to a sweep")
        return figure(result, title=title)
    if type(result).__name__ == "TransientResult":
        from ..transient import dispersion_figure

        return dispersion_figure(result, ylim_khz=ylim_khz, title=title)
    if type(result).__name__ == "IsoFrequencyMap":
        from .isomap import figure

        if ylim_khz is not None:
            raise ParameterError("--ylim does not apply to an iso-frequency map (it is at one frequency)")
        return figure(result, title=title)
    if isinstance(result, Modes):
        raise ParameterError("a Modes file holds mode shapes, not bands: draw one with 'slabmodes export --from FILE'")
    raise ParameterError(f"cannot draw {type(result).__name__}")

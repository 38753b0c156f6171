"""What each scene output needs, whether it is available, and how it is written (private).

Each output is a function ``write_<name>(context, options, folder) -> list[Path]``
that calls the library (``slabmodes.io``, ``slabmodes.analysis`` ...).  Outputs
that need an optional package which is not installed (h5py, pyvista) are
refused at validation time by :func:`missing_dependency`, never skipped silently.
"""
from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import numpy as np

from ._names import _slug, per_slab_names

__all__ = ["missing_dependency", "needs", "WRITERS"]


def _installed(module_name: str) -> bool:
    return importlib.util.find_spec(module_name) is not None


def missing_dependency(name: str, options: dict) -> str | None:
    """Why output ``name`` with ``options`` needs an optional package that is not installed, or None."""
    if name == "result" and Path(options["file"]).suffix.lower() in (".h5", ".hdf5") and not _installed("h5py"):
        return "HDF5 result files need h5py (pip install h5py); use a .npz file"
    if name in ("modes", "nodal_lines", "finite_mode") and options.get("render") and not _installed("pyvista"):
        return f"{name}.render needs pyvista (pip install 'slabmodes[render]')"
    return None


def needs(scene) -> dict:
    """What the outputs of ``scene`` need computed: the lazy plan.

    Returns
    -------
    dict
        ``weights`` (per-mode surface weights along the k-points, so
        eigenvectors), ``classify`` (bulk / trivial / topological, which needs the
        bulk projection and Zak phases at every k-point), ``path_solve`` (any
        output reads the k-point spectra), ``modes`` (mode export at its own
        k-point, with vectors).  The band plot's grey projected bulk is drawn by
        :mod:`slabmodes.plots.bandplot` from the bulk D(k) alone, only when asked.
    """
    o = scene.outputs
    classify = scene.classify or ("band_plot" in o and o["band_plot"]["colour_by"] == "class")
    weights = (("band_plot" in o and o["band_plot"]["colour_by"] != "none")
               or "localization_table" in o
               or ("result" in o and o["result"]["weights"]) or classify)
    # The spectral map is the semi-infinite surface's (Green's function): it needs no slab solve.
    path_solve = any(n in o for n in ("band_plot", "result", "localization_table"))
    return {"weights": bool(weights and not scene.is_bulk), "classify": bool(classify and path_solve),
            "path_solve": bool(path_solve), "modes": scene.modes is not None, "spectral": "spectral_map" in o}


# ----------------------------------------------------------------------------- helpers
# ----------------------------------------------------------------------------- writers
def write_band_plot(ctx, options: dict, folder: Path) -> list[Path]:
    from ..plots import bandplot

    path = folder / options["file"]
    if ctx.scene.is_bulk:
        fig = bandplot.bulk_figure(ctx.scene.model, ctx.scene.bulk_path, title=ctx.scene.description or None)
        return [bandplot.write(path, fig)]
    # A scene's weights come from degenerate pairs rotated apart (_pipeline._reduce), so "auto" is
    # red top / blue bottom for every slab; "class" draws the classification markers over that.
    colour = "side" if options["colour_by"] in ("auto", "class") else options["colour_by"]
    labels = list(ctx.bands)
    titles = [(f"{label}: " if label else "") + f"N = {b.layers}, top {b.top}, bottom {b.bottom}"
              for label, b in ctx.bands.items()]
    # Several slabs: one figure, panels side by side on one frequency axis with one legend (Fig. 3).
    fig = bandplot.bands_panels_figure([ctx.bands[label] for label in labels], titles=titles,
                                       projected=options["shade_bulk"], colour_by=colour,
                                       ylim_khz=options["ylim_khz"])
    return [bandplot.write(path, fig)]


def write_result(ctx, options: dict, folder: Path) -> list[Path]:
    from dataclasses import replace

    from ..io import save_result

    if ctx.scene.is_bulk:
        from ..io import BulkBands

        kp = ctx.scene.bulk_path
        bulk = BulkBands(k_pi_over_a=kp.k_pi_over_a, distance_pi_over_a=kp.distance,
                         tick_distance_pi_over_a=kp.tick_distance, tick_labels=tuple(kp.tick_labels),
                         frequencies_hz=ctx.bulk_frequencies_hz, model=ctx.scene.model.to_dict())
        return [save_result(folder / options["file"], bulk)]
    written = []
    for name, (label, b) in zip(per_slab_names(options["file"], list(ctx.bands)), ctx.bands.items()):
        if not options["weights"]:
            b = replace(b, weight_top=None, weight_bottom=None, residuals=None)
        written.append(save_result(folder / name, b, slab=ctx.slabs[label]))
    return written


def write_localization_table(ctx, options: dict, folder: Path) -> list[Path]:
    """One CSV row per mode above ``min_surface_weight``: where it lives and, if classified, what it is."""
    path = folder / options["file"]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["slab", "k_index", "kx_pi_over_a", "ky_pi_over_a", "frequency_khz", "weight_top",
                    "weight_bottom", "side", "class", "decay_length_layers", "in_gap", "zak_phase_pi"])
        for label, b in ctx.bands.items():
            total = b.weight_top + b.weight_bottom
            side = ctx.sides[label]
            extra = b.extra
            for i in np.flatnonzero(total >= options["min_surface_weight"]):
                kx, ky = b.k_pi_over_a[b.k_index[i]]
                row = [label or "slab", int(b.k_index[i]), f"{kx:.6g}", f"{ky:.6g}", f"{b.frequencies_khz[i]:.9g}",
                       f"{b.weight_top[i]:.6f}", f"{b.weight_bottom[i]:.6f}", side[i]]
                if "class" in extra:
                    xi, z = extra["decay_length_layers"][i], extra["zak_phase_pi"][i]
                    row += [extra["class"][i], f"{xi:.4g}" if np.isfinite(xi) else "", str(bool(extra["in_gap"][i])),
                            "" if np.isnan(z) else f"{z:g}"]
                else:
                    row += ["", "", "", ""]
                w.writerow(row)
    return [path]


def write_modes(ctx, options: dict, folder: Path) -> list[Path]:
    """Selected modes at the export k∥: an NPZ of the Modes, and per mode a VTU and/or a PNG render."""
    from ..io import mode_shape, save_result, vtu
    from ..plots import render

    export = ctx.scene.modes
    out = folder / export.folder
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for label, modes in ctx.mode_sets.items():
        prefix = f"{_slug(label)}-" if len(ctx.mode_sets) > 1 else ""
        fslab = ctx.slabs[label]
        keep = np.flatnonzero(ctx.mode_records[label]["selected"])
        written.append(save_result(out / f"{prefix}modes.npz", modes, slab=fslab))
        for rank, i in enumerate(keep):
            stem = f"{prefix}mode-{rank:02d}-{modes.frequencies_khz[i]:.3f}kHz"
            shape = mode_shape(fslab, modes, int(i), cells=export.cells)
            if export.vtk:
                written.append(vtu.write(out / f"{stem}.vtu", shape))
            if export.render:
                written.append(render.write(out / f"{stem}.png", shape, window_size=(1200, 900)))
    return written


def spectral_map(scene, options: dict):
    """``(frequencies_hz (n_f,), A (n_k, n_f) in 1/Hz)`` of the semi-infinite surface along the scene's k-points."""
    from ..analysis import spectral_function

    lo, hi = options["window_khz"]
    f_hz = np.linspace(lo, hi, options["n_frequencies"]) * 1e3
    f_hz = f_hz[f_hz > 0]  # A is defined for f > 0 (d omega^2 / df = 0 at f = 0)
    A = spectral_function(scene.model, scene.k_pi_over_a, f_hz, options["termination"], side=options["side"],
                          broadening_hz=options["broadening_khz"] * 1e3)
    return f_hz, A


def write_spectral_map(ctx, options: dict, folder: Path) -> list[Path]:
    """A(k∥, f) of the semi-infinite surface as a log-scale map (PNG/PDF) and its result file (SpectralMap)."""
    from ..io import SpectralMap, save_result
    from ..plots import bandplot
    from ..plots._figures import spectral_figure

    f_hz, A = ctx.spectral
    kp = ctx.scene.k_path
    result = SpectralMap(k_pi_over_a=ctx.scene.k_pi_over_a, distance_pi_over_a=kp.distance,
                         tick_distance_pi_over_a=kp.tick_distance, tick_labels=tuple(kp.tick_labels),
                         frequencies_hz=f_hz, spectral_function_per_hz=A, termination=options["termination"],
                         side=options["side"], broadening_khz=options["broadening_khz"],
                         model=ctx.scene.model.to_dict())
    data = save_result(folder / options["data"], result)
    path = bandplot.write(folder / options["file"], spectral_figure(result))
    return [path, data]


def write_nodal_lines(ctx, options: dict, folder: Path) -> list[Path]:
    """The nodal rings and chain points of the bulk (slabmodes.analysis.nodal) as JSON and a readable table."""
    report = ctx.nodal
    path = folder / options["file"]
    doc = dict(report.to_dict(), scene=ctx.scene.name, model=ctx.scene.model.to_dict())
    path.write_text(json.dumps(doc, indent=1, default=float), encoding="utf-8")
    table = folder / options["table"]
    from ..io.nodal_report import report_table

    table.write_text(report_table(report) + "\n", encoding="utf-8")
    written = [path, table]
    if report.rings:
        from ..plots import nodal_plots

        if options["vtk"]:
            written.append(nodal_plots.write_vtk(folder / nodal_plots.VTK_FILE, report))
        if options["plane_plots"]:
            for name in sorted({r.plane for r in report.rings} & {"(001)", "(110)"}):
                written.append(nodal_plots.write_plane_plot(folder / f"plane_{name.strip('()')}.png", report, name))
            from ..plots.nodal_figures import write_fig1d  # Fig. 1d one family at a time, the Hopf link, the sheets

            written += write_fig1d(folder, report, ctx.scene.model, render=options["render"])
        if options["render"]:
            written.append(nodal_plots.write_render(folder / nodal_plots.RENDER_FILE, report))
    return written


def driven_responses(scene, fslabs: dict, options: dict) -> dict:
    """``{slab label: [DrivenResponse per frequency]}`` of the phased source (slabmodes.response)."""
    from ..response import AbsorbingMargins, PhasedSource, Ribbon, sweep

    out = {}
    margins = AbsorbingMargins(columns=options["margin_columns"], loss=options["margin_loss"])
    for spec in scene.slabs:
        ribbon = Ribbon(spec.layers, options["columns"], top=spec.top, bottom=spec.bottom, model=scene.model)
        layer = max(spec.layers - 1 - options["source_depth_layers"], 0)
        source = PhasedSource(k_x_pi_over_a=options["k_x_pi_over_a"], layer=layer,
                              aperture_columns=options["aperture_columns"], components=tuple(options["components"]))
        freqs = options["frequencies_khz"]
        freqs = freqs[spec.label] if isinstance(freqs, dict) else freqs
        if any(isinstance(v, str) for v in freqs):
            from ..response.cases import choose_case_frequency

            freqs = [choose_case_frequency(f"{spec.top}-{v}", layers=spec.layers, bottom=spec.bottom,
                                           k_x_pi_over_a=options["k_x_pi_over_a"], model=scene.model).frequency_hz / 1e3
                     if isinstance(v, str) else v for v in freqs]
        # auto = scipy: on a quiet 2-core machine complex SuperLU factors the 96 000-DOF ribbon in 4.2 s
        # against 9.9 s for Debian's MUMPS (reference BLAS) on the real 2x2 block form.
        backend = "scipy" if options["backend"] == "auto" else options["backend"]
        out[spec.label] = sweep(ribbon, np.asarray(freqs) * 1e3, source, margins,
                                k_y_pi_over_a=options["k_y_pi_over_a"], backend=backend)
    return out


def write_response(ctx, options: dict, folder: Path) -> list[Path]:
    """Per (slab, frequency) the field maps |u|, |w| in the x-z plane (PNG) and optionally the bead field
    (VTU), written by slabmodes.response.output; one NPZ with the maps and the depth profiles."""
    from ..response import penetration_depth, surface_fraction
    from ..response.output import write_field_png, write_field_vtu

    out = folder / options["folder"]
    out.mkdir(parents=True, exist_ok=True)
    written, tags, frequencies_hz, maps = [], [], [], []
    a = ctx.scene.model.lattice_constant
    for label, responses in ctx.responses.items():
        for r in responses:
            tag = f"{_slug(label)}-{r.frequency_khz:.3f}kHz"
            depth = penetration_depth(r)
            share = surface_fraction(r, ctx.scene.surface_layers)
            title = (f"{label or 'slab'}: {r.ribbon.n_layers} layers, top {r.ribbon.top}, "
                     f"f = {r.frequency_khz:.3f} kHz, k_x = {r.source.k_x_pi_over_a:g} π/a\n"
                     f"share of the field's energy in the top {ctx.scene.surface_layers} layers: {share:.2f}")
            png = out / f"{tag}.png"
            write_field_png(r, png, title=title, log_scale=options["log_scale"])
            written.append(png)
            if options["vtk"]:
                vtu = out / f"{tag}.vtu"
                write_field_vtu(r, vtu)
                written.append(vtu)
            tags.append(tag.replace(".", "p").replace("-", "_"))
            frequencies_hz.append(r.frequency_hz)
            maps.append((r.displacement_map(), r.rotation_map(), depth.profile))
            ctx.response_summary.append(
                f"{label or 'slab'} at {r.frequency_khz:.3f} kHz: surface share {share:.3f}, centroid depth "
                f"{depth.centroid_depth_m / a:.2f} a, residual {r.residual:.1e}")
    from ..io import FieldMaps, save_result

    fields = FieldMaps(tags=tuple(tags), frequencies_hz=np.array(frequencies_hz, dtype=float),
                       displacement_maps_m=tuple(m[0] for m in maps), rotation_maps_rad=tuple(m[1] for m in maps),
                       profiles=tuple(m[2] for m in maps), model=ctx.scene.model.to_dict(), options=dict(options))
    return written + [save_result(folder / options["data"], fields)]


WRITERS = {"response": write_response, "nodal_lines": write_nodal_lines, "spectral_map": write_spectral_map, "band_plot": write_band_plot, "result": write_result, "localization_table": write_localization_table,
           "modes": write_modes}

from ._sweep_scene import SWEEP_WRITERS  # noqa: E402 - [sweep] scenes (slabmodes.design)

WRITERS.update(SWEEP_WRITERS)

from ._box_scene import BOX_WRITERS  # noqa: E402 - [box] scenes (slabmodes.finite)

WRITERS.update(BOX_WRITERS)

from ._transient_scene import TRANSIENT_WRITERS  # noqa: E402 - slab scenes' transient output (slabmodes.transient)

WRITERS.update(TRANSIENT_WRITERS)

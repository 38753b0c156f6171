"""What each scene output needs, whether it is available, and how it is written (private).

Each output is a function ``write_<name>(context, options, folder) -> list[Path]``
that calls the library (``slabmodes.io``, ``slabmodes.analysis`` ...).  Outputs
whose library module has not landed yet are refused at validation time by
:func:`unavailable` with the reason, never skipped silently.
"""
from __future__ import annotations

import csv
import importlib
import json
import re
from pathlib import Path

import numpy as np

__all__ = ["unavailable", "needs", "WRITERS", "FUTURE_BACKENDS"]

#: Backends announced by the solvers issue; asking for one before it is registered says so.
FUTURE_BACKENDS = ("scipy", "slepc", "auto")


def _module(name: str):
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


def _has(module_name: str, *attributes: str) -> bool:
    m = _module(module_name)
    return m is not None and all(hasattr(m, a) for a in attributes)


def unavailable(name: str, options: dict, scene_kind: str) -> str | None:
    """Why output ``name`` with ``options`` cannot be produced yet, or None when it can."""
    if name == "band_plot":
        if options.get("shade_bulk"):
            return "band_plot.shade_bulk needs the projected bulk bands of slabmodes.analysis (surface-physics issue)"
        if options.get("color_by") == "class":
            return "band_plot.color_by = 'class' needs the classification of slabmodes.analysis (surface-physics issue)"
        return None
    if name == "result":
        if Path(options["file"]).suffix.lower() in (".h5", ".hdf5"):
            return "HDF5 result files need slabmodes.io (outputs issue); use a .npz file"
        return None
    if name == "localization_table":
        return None
    if name == "modes":
        if options.get("vtk"):
            return "modes.vtk needs the VTK export of slabmodes.io (outputs issue); set vtk = false for an NPZ export"
        if options.get("render"):
            return "modes.render needs the pyvista renders of slabmodes.io (outputs issue)"
        return None
    if name == "spectral_map":
        return "spectral_map needs the surface Green's function of slabmodes.analysis (surface-physics issue)"
    if name == "response":
        return "response needs slabmodes.response (driven-response issue)"
    if name == "nodal_lines":
        return "nodal_lines needs slabmodes.analysis.nodal (nodal-rings issue)"
    return f"unknown output {name!r}"


def needs(scene) -> dict:
    """What the outputs of ``scene`` need computed: the lazy plan.

    Returns
    -------
    dict
        ``weights`` (per-mode surface weights along the k-points, so
        eigenvectors), ``projection`` (bulk bands projected over k_z),
        ``path_solve`` (any output reads the k-point spectra), ``modes``
        (mode export at its own k-point, with vectors).
    """
    o = scene.outputs
    weights = (("band_plot" in o and o["band_plot"]["color_by"] != "none")
               or "localization_table" in o
               or ("result" in o and o["result"]["weights"]))
    projection = ("band_plot" in o and o["band_plot"]["shade_bulk"]) or \
                 ("band_plot" in o and o["band_plot"]["color_by"] == "class")
    path_solve = any(n in o for n in ("band_plot", "result", "localization_table"))
    return {"weights": bool(weights and not scene.is_bulk), "projection": bool(projection),
            "path_solve": bool(path_solve), "modes": scene.modes is not None}


# ----------------------------------------------------------------------------- helpers
def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", label).strip("-").lower() or "slab"


def per_slab_names(file: str, labels: list[str]) -> list[str]:
    """``bands.npz`` for one slab; ``bands-<label>.npz`` for each of several."""
    if len(labels) == 1:
        return [file]
    p = Path(file)
    return [str(p.with_name(f"{p.stem}-{_slug(lab)}{p.suffix}")) for lab in labels]


def _metadata(ctx) -> dict:
    from .. import __version__

    s = ctx.scene
    return {"scene": s.name, "source": s.source, "slabmodes_version": __version__, "model": s.model.to_dict(),
            "window_khz": s.window_khz, "backend": s.backend, "surface_layers": s.surface_layers,
            "units": {"k_pi_over_a": "pi/a", "frequencies_hz": "Hz", "weight_top": "1", "weight_bottom": "1",
                      "residuals": "1", "distance_pi_over_a": "pi/a", "vectors": "m (u) and rad (w), M-orthonormal"}}


# ----------------------------------------------------------------------------- writers
def write_band_plot(ctx, options: dict, folder: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = folder / options["file"]
    if ctx.scene.is_bulk:
        kp = ctx.scene.bulk_path
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
        ax.plot(kp.distance, ctx.bulk_frequencies_hz / 1e3, color="k", lw=1.0)
        axes = [ax]
        titles = ["bulk FCC"]
        paths = [kp]
    else:
        n = len(ctx.bands)
        fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 1.0, 4.5), sharey=True, squeeze=False)
        axes = list(axes[0])
        titles, paths = [], []
        for ax, (label, bands) in zip(axes, ctx.bands.items()):
            d = ctx.scene.k_path.distance[bands.k_index]
            f = bands.frequencies_khz
            if options["color_by"] == "surface_weight" and bands.weight_top is not None:
                # Red for the top surface, blue for the bottom, grey for the bulk (size grows with the weight).
                side = bands.weight_top - bands.weight_bottom
                total = np.clip(bands.weight_top + bands.weight_bottom, 0.0, 1.0)
                order = np.argsort(total)
                sc = ax.scatter(d[order], f[order], c=side[order], cmap="coolwarm", vmin=-1, vmax=1,
                                s=2 + 14 * total[order], lw=0)
            else:
                sc = None
                ax.scatter(d, f, c="k", s=2, lw=0)
            titles.append(label or f"{bands.layers} layers, top {bands.top}, bottom {bands.bottom}")
            paths.append(ctx.scene.k_path)
        if sc is not None:
            cb = fig.colorbar(sc, ax=axes, shrink=0.8, pad=0.02)
            cb.set_label("surface weight: top − bottom")
    for ax, title, kp in zip(axes, titles, paths):
        ax.set_xlim(kp.distance[0], kp.distance[-1])
        ax.set_xticks(kp.tick_distance)
        ax.set_xticklabels(kp.tick_labels)
        for t in kp.tick_distance:
            ax.axvline(t, color="0.7", lw=0.5)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("k (π/a)" if not any(kp.tick_labels) else "")
    axes[0].set_ylabel("frequency (kHz)")
    if options["ylim_khz"] is not None:
        axes[0].set_ylim(*options["ylim_khz"])
    elif ctx.scene.window_khz is not None:
        axes[0].set_ylim(*ctx.scene.window_khz)
    fig.suptitle(ctx.scene.description or ctx.scene.name, fontsize=10)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return [path]


def write_result(ctx, options: dict, folder: Path) -> list[Path]:
    meta = _metadata(ctx)
    if ctx.scene.is_bulk:
        kp = ctx.scene.bulk_path
        path = folder / options["file"]
        np.savez(path, k_pi_over_a=kp.k_pi_over_a, distance_pi_over_a=kp.distance,
                 frequencies_hz=ctx.bulk_frequencies_hz, tick_distance=kp.tick_distance,
                 tick_labels=np.array(kp.tick_labels), metadata=json.dumps(meta))
        return [path]
    written = []
    names = per_slab_names(options["file"], list(ctx.bands))
    for name, (label, b) in zip(names, ctx.bands.items()):
        arrays = {"k_pi_over_a": b.k_pi_over_a, "k_index": b.k_index, "frequencies_hz": b.frequencies_hz,
                  "certified_counts": b.certified_counts}
        if options["weights"] and b.weight_top is not None:
            arrays.update(weight_top=b.weight_top, weight_bottom=b.weight_bottom, residuals=b.residuals)
        if ctx.scene.k_path is not None:
            arrays.update(distance_pi_over_a=ctx.scene.k_path.distance, tick_distance=ctx.scene.k_path.tick_distance,
                          tick_labels=np.array(ctx.scene.k_path.tick_labels))
        m = dict(meta, label=label, layers=b.layers, top=b.top, bottom=b.bottom)
        path = folder / name
        np.savez(path, **arrays, metadata=json.dumps(m))
        written.append(path)
    return written


def write_localization_table(ctx, options: dict, folder: Path) -> list[Path]:
    path = folder / options["file"]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["slab", "k_index", "kx_pi_over_a", "ky_pi_over_a", "frequency_khz", "weight_top",
                    "weight_bottom", "side"])
        for label, b in ctx.bands.items():
            total = b.weight_top + b.weight_bottom
            side = ctx.sides[label]
            for i in np.flatnonzero(total >= options["min_surface_weight"]):
                kx, ky = b.k_pi_over_a[b.k_index[i]]
                w.writerow([label or "slab", int(b.k_index[i]), f"{kx:.6g}", f"{ky:.6g}",
                            f"{b.frequencies_khz[i]:.9g}", f"{b.weight_top[i]:.6f}", f"{b.weight_bottom[i]:.6f}",
                            side[i]])
    return [path]


def write_modes(ctx, options: dict, folder: Path) -> list[Path]:
    out = folder / options["folder"]
    out.mkdir(parents=True, exist_ok=True)
    written = []
    names = per_slab_names("modes.npz", list(ctx.mode_records))
    for name, (label, rec) in zip(names, ctx.mode_records.items()):
        keep = rec["selected"]
        path = out / name
        np.savez(path, k_pi_over_a=np.asarray(ctx.scene.modes.k_pi_over_a), frequencies_hz=rec["frequencies_hz"][keep],
                 vectors=rec["vectors"][:, keep], weight_top=rec["weight_top"][keep],
                 weight_bottom=rec["weight_bottom"][keep], residuals=rec["residuals"][keep],
                 metadata=json.dumps(dict(_metadata(ctx), label=label, window_khz=ctx.scene.modes.window_khz)))
        written.append(path)
    return written


WRITERS = {"band_plot": write_band_plot, "result": write_result, "localization_table": write_localization_table,
           "modes": write_modes}

"""Files of a driven response: x-z field maps (PNG) and the bead field (VTK .vtu).

Both writers write to a temporary name beside the target and rename it, so a
failed write leaves nothing half-done.
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import OutputError
from ..io._atomic import atomic_file

__all__ = ["write_field_png", "write_field_vtu"]


def _atomic(path, write):
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise OutputError(f"output folder does not exist: {folder}")
    # Staged under a pid-stamped hidden name (a killed writer's is removed by the next), given the
    # umask's mode and named in the error of a full disk: slabmodes.io._atomic.
    with atomic_file(path) as tmp:
        write(str(tmp))


def write_field_png(response, path, *, title: str | None = None, log_scale: bool = False) -> None:
    """Maps of ``|u|`` and ``|w|`` per bead in the x-z plane, one panel each (matplotlib Agg).

    Dashed lines mark the inner edges of the absorbing margins; the source is marked outside the
    map, where it cannot hide the field it drives (a field confined at the source is the answer at
    72 kHz): a bar above the map over the driven columns and a triangle beside it at the driven
    layer.  A key below the maps names both.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ribbon = response.ribbon
    a = ribbon.model.lattice_constant
    half = 0.5 / 1.0  # sites are a/2 apart; axes in units of a
    extent = (-0.25, (ribbon.n_columns - 0.5) * half, -0.25, (ribbon.n_layers - 0.5) * half)
    maps = [(response.displacement_map(), "|u| (m)"), (response.rotation_map(), "|w| (rad)")]
    fig, axes = plt.subplots(2, 1, figsize=(11, 1.2 + 2 * max(1.2, 6.0 * ribbon.n_layers / ribbon.n_columns) + 2),
                             constrained_layout=True)
    from matplotlib.lines import Line2D
    from matplotlib.transforms import blended_transform_factory

    src_cols = response.source.driven_columns(ribbon)
    layer = response.source.driven_layer(ribbon)
    source_rgb = (0.1, 0.75, 0.3)
    for ax, (m, label) in zip(axes, maps):
        data = np.log10(np.maximum(m, m.max() * 1e-8)) if log_scale and m.max() > 0 else m
        im = ax.imshow(data, origin="lower", extent=extent, aspect="auto", cmap="inferno", interpolation="nearest")
        fig.colorbar(im, ax=ax, label=("log10 " + label) if log_scale else label)
        w = response.margins.columns
        for col in (w - 0.5, ribbon.n_columns - w - 0.5):
            ax.axvline(col * half, color="cyan", ls="--", lw=0.8)
        above = blended_transform_factory(ax.transData, ax.transAxes)
        ax.plot([src_cols.min() * half, src_cols.max() * half], [1.04, 1.04], transform=above, color=source_rgb,
                lw=3, solid_capstyle="butt", clip_on=False)
        beside = blended_transform_factory(ax.transAxes, ax.transData)
        ax.plot([1.008], [layer * half], transform=beside, marker="<", ms=6, color=source_rgb, clip_on=False)
        ax.set_xlabel("x / a")
        ax.set_ylabel("z / a")
    keys = [Line2D([], [], color="cyan", ls="--", lw=0.8, label="inner edges of the absorbing margins"),
            Line2D([], [], color=source_rgb, lw=3, label=f"phased source: driven columns (bar above the map), "
                                                          f"layer z = {layer * half:g} a (triangle at the right)")]
    fig.legend(handles=keys, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(title or (f"{ribbon.n_layers} layers, top {ribbon.top}, f = {response.frequency_khz:.3f} kHz, "
                           f"k_x = {response.source.k_x_pi_over_a:g} π/a (a = {a * 1e3:.3g} mm)"), fontsize=10)
    try:
        _atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        plt.close(fig)


def write_field_vtu(response, path) -> None:
    """The bead field as VTK unstructured points (meshio): one vertex per site, at y = 0 or a/2.

    Point data: ``u_real``, ``u_imag``, ``w_real``, ``w_imag`` (3-vectors), ``u_abs``, ``w_abs``,
    ``energy`` (kinetic-energy density), ``loss`` (margin loss factor), ``layer``, ``column``.
    """
    import meshio

    ribbon = response.ribbon
    q = response.field
    points = ribbon.site_positions()
    cells = [("vertex", np.arange(ribbon.n_sites).reshape(-1, 1))]
    m = ribbon.mass_diagonal[:6]
    data = {
        "u_real": q[:, :3].real.copy(), "u_imag": q[:, :3].imag.copy(),
        "w_real": q[:, 3:].real.copy(), "w_imag": q[:, 3:].imag.copy(),
        "u_abs": np.linalg.norm(q[:, :3], axis=1), "w_abs": np.linalg.norm(q[:, 3:], axis=1),
        "energy": (np.abs(q) ** 2 * m).sum(axis=1),
        "loss": response.margins.site_loss(ribbon),
        "layer": ribbon.site_layer.astype(np.int32), "column": ribbon.site_column.astype(np.int32),
    }
    mesh = meshio.Mesh(points, cells, point_data=data)
    field_data = _field_data(response)

    def write(tmp):
        from ..io.vtu import _insert_field_data

        meshio.write(tmp, mesh, file_format="vtu")
        _insert_field_data(tmp, field_data)

    _atomic(path, write)


#: Units of the point data of :func:`write_field_vtu`.
POINT_DATA_UNITS = {"u_real": "m", "u_imag": "m", "w_real": "rad", "w_imag": "rad", "u_abs": "m", "w_abs": "rad",
                    "energy": "kg m^2 (sum_c m_c |q_c|^2; omega^2/4 dropped)", "loss": "1", "layer": "1",
                    "column": "1"}


def _field_data(response) -> dict:
    """VTK field data of a driven field: frequency, k, the ribbon, the model, units (as export's VTU files)."""
    from dataclasses import asdict

    from ..io._common import TERMINATION_CODES, dumps, package_versions

    ribbon = response.ribbon
    m = ribbon.model.to_dict()
    k = [float(response.source.k_x_pi_over_a), float(response.k_y_pi_over_a)]
    meta = {"kind": "slabmodes.DrivenResponse", "frequency_hz": response.frequency_hz, "k_pi_over_a": k,
            "layers": ribbon.n_layers, "columns": ribbon.n_columns, "top": ribbon.top, "bottom": ribbon.bottom,
            "model": m, "source": asdict(response.source), "margins": asdict(response.margins),
            "residual": response.residual,
            "time_dependence": "exp(-i omega t); the bead field at time t is Re(q exp(-i omega t))",
            "units": {**POINT_DATA_UNITS, "points": "m", "frequency_hz": "Hz", "k_pi_over_a": "pi/a"},
            "versions": package_versions()}
    return {
        "frequency_hz": np.array([response.frequency_hz]), "frequency_khz": np.array([response.frequency_khz]),
        "k_pi_over_a": np.array(k), "layers": np.array([ribbon.n_layers], dtype=np.int32),
        "columns": np.array([ribbon.n_columns], dtype=np.int32),
        "top_termination": np.array([TERMINATION_CODES[ribbon.top]], dtype=np.int32),
        "bottom_termination": np.array([TERMINATION_CODES[ribbon.bottom]], dtype=np.int32),
        "model_si": np.array([m["radius_m"], m["density_kg_m3"], m["K_N_N_per_m"], m["K_S_N_per_m"],
                              m["G_T_Nm_per_rad"], m["G_B_Nm_per_rad"]]),
        "lattice_constant_m": np.array([ribbon.model.lattice_constant]),
        "metadata_json": np.frombuffer(dumps(meta).encode("utf-8"), dtype=np.uint8),
    }

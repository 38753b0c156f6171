"""Field snapshots of a transient run as a ParaView time series: one ``.vtu`` per time and a ``.pvd`` (private).

Each frame is a :class:`slabmodes.io.ModeShape` of the real field at that time (imaginary parts
zero, so the VTU ``displacement`` at phase 0 is the displacement itself, in metres; *Warp By
Vector* with a scale factor shows it) written by :func:`slabmodes.io.vtu.write`.  The frames are
written into a staging folder swapped in whole (:func:`slabmodes.io._atomic.atomic_folder`) before the
``.pvd`` is written atomically, as :func:`slabmodes.io.pvd.write` does for mode animations: an
interrupted run leaves the previous series or nothing.  PVD time values are in microseconds.

:func:`write_png_frames` draws the same snapshots as a PNG sequence (matplotlib): ``u_z`` on the
x-z grid of the beads of the recorded line's y rows, one colour scale for every frame.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..io import ModeShape
from ..io._atomic import atomic_folder
from ..io._common import check_suffix
from ..io.pvd import write_collection

__all__ = ["snapshot_shape", "write_series", "write_png_frames"]


def snapshot_shape(result, sample, index: int) -> ModeShape:
    """Snapshot ``index`` of ``result`` (with snapshots) as a ModeShape over the whole sample."""
    if result.snapshots is None or not 0 <= index < len(result.snapshots):
        raise ParameterError(f"snapshot index must be in 0..{0 if result.snapshots is None else len(result.snapshots) - 1}"
                             f" (run with snapshots > 0), got {index}")
    q = result.snapshots[index]
    ijl = sample.bead_coordinates()
    amplitude = float(max(np.max(np.linalg.norm(q[:, :3], axis=1), initial=0.0),
                          sample.model.radius * np.max(np.linalg.norm(q[:, 3:], axis=1), initial=0.0)))
    energy = (sample.bead_mass[None, :] * q * q).sum(axis=1)
    share = energy / max(float(energy.sum()), np.finfo(float).tiny)
    meta = result.sample
    top = meta.get("top", meta.get("faces", {}).get("top", "free"))
    bottom = meta.get("bottom", meta.get("faces", {}).get("bottom", "free"))
    return ModeShape(positions_m=sample.bead_positions(), displacement_m=q[:, :3].astype(complex),
                     rotation_rad=q[:, 3:].astype(complex), layer=ijl[:, 2].astype(np.int32),
                     cell=ijl[:, :2].astype(np.int32), kinetic_energy_share=share,
                     frequency_hz=float(result.source["profile"]["frequency_hz"]),
                     k_pi_over_a=np.array([result.source["k_x_pi_over_a"], 0.0]), layers=sample.n_layers, top=top,
                     bottom=bottom, model=result.model, cells=(sample.n_columns, 1), amplitude_m=amplitude,
                     info={"kind": "slabmodes.transient", "time_s": float(result.snapshot_time_s[index]),
                           "share_means": "share of sum m q^2 (a displacement snapshot, not a mode)",
                           "cell_means": "(i, j) plane indices of the bead, units of a/2"})


def write_series(path, result, sample, *, overwrite: bool = True) -> Path:
    """Write every snapshot of ``result`` as ``<stem>_frames/<stem>_NNNN.vtu`` and the ``.pvd`` at ``path``."""
    path = check_suffix(path, (".pvd",), "ParaView series")
    if result.snapshots is None or len(result.snapshots) == 0:
        raise ParameterError("the run kept no snapshots (snapshots > 0)")
    frames = ((float(result.snapshot_time_s[j]) * 1e6, snapshot_shape(result, sample, j), 0.0)
              for j in range(len(result.snapshots)))
    return write_collection(path, frames, overwrite=overwrite)


def _section(sample):
    """Beads of the x-z section (the line rows at mid y: one bead per (column, layer)) and their grid indices."""
    ijl = sample.bead_coordinates()
    if sample.kind == "box" and not sample.finalized.periodic_y:
        row = (sample.finalized.size[1] - 1) // 2
        keep = np.flatnonzero((ijl[:, 1] == row) | (ijl[:, 1] == row + 1))
    else:
        keep = np.arange(sample.n_beads)
    return keep, ijl[keep, 2], ijl[keep, 0]


def write_png_frames(folder, result, sample, *, component: int = 2, top_layers: int | None = None,
                     dpi: int = 120) -> list[Path]:
    """The snapshots as ``frame_NNNN.png`` in ``folder`` (created, written atomically as a whole), u_z by default.

    ``top_layers``: draw only the top this many layers (default all).  Returns the frame paths (time order).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if result.snapshots is None or len(result.snapshots) == 0:
        raise ParameterError("the run kept no snapshots (snapshots > 0)")
    folder = Path(folder)
    beads, layer, column = _section(sample)
    first = 0 if top_layers is None else max(sample.n_layers - int(top_layers), 0)
    keep = layer >= first
    beads, layer, column = beads[keep], layer[keep] - first, column[keep]
    n_shown = sample.n_layers - first
    grid = np.full((n_shown, sample.n_columns), np.nan)
    scale = float(np.max(np.abs(result.snapshots[:, beads, component]), initial=0.0)) or 1.0
    names = []
    with atomic_folder(folder) as staging:  # the folder appears whole (with the command's other outputs)
        for j, t in enumerate(result.snapshot_time_s):
            grid[layer, column] = result.snapshots[j, beads, component]
            fig = Figure(figsize=(10, 1.2 + 8.0 * max(0.12, n_shown / max(sample.n_columns, 1))))
            FigureCanvasAgg(fig)
            ax = fig.add_subplot()
            extent = (-0.25, (sample.n_columns - 0.5) / 2, (first - 0.5) / 2, (sample.n_layers - 0.5) / 2)
            im = ax.imshow(grid, origin="lower", extent=extent, aspect="auto", cmap="RdBu_r", vmin=-scale, vmax=scale,
                           interpolation="nearest")
            fig.colorbar(im, ax=ax, label=f"{('ux', 'uy', 'uz', 'wx', 'wy', 'wz')[component]} (m)")
            ax.set_xlabel("x / a")
            ax.set_ylabel("z / a")
            ax.set_title(f"t = {t * 1e6:.1f} us", fontsize=9)
            fig.tight_layout()
            name = f"frame_{j:04d}.png"
            fig.savefig(staging / name, dpi=dpi)
            names.append(name)
    return [folder / n for n in names]

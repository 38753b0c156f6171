"""Pictures of bulk nodal rings: 3D chains in the FCC zone (pyvista, VTK) and one 2D plot per mirror plane.

* :func:`write_vtk` — every zone copy of every ring as VTK poly-lines (meshio),
  point data ``frequency_khz`` and ``ring``; the zone wireframe as a second file.
* :func:`write_render` — off-screen pyvista PNG of the same scene, rings
  coloured by frequency inside the truncated-octahedron wireframe.  The
  off-screen window set-up is :mod:`slabmodes.plots.render`'s.
* :func:`write_plane_plot` — matplotlib (Agg) plot of the rings of one mirror
  plane in in-plane coordinates, with the zone cross-section, the
  high-symmetry points and the chain points with the paper's symbols.

The readable Fig. 1d, one figure per ring family, is :mod:`.nodal_figures`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..io._common import atomic_path, check_suffix, screenshot, zone_view
from .nodal_figures import _colour_limits, _extend, _plane_panel, _ring_curves, symbol_points

__all__ = ["zone_copies", "write_vtk", "write_render", "plane_figure", "write_plane_plot", "VTK_FILE", "RENDER_FILE"]

#: File names of the rings' VTK file and the 3D render, the same whichever command writes them.
VTK_FILE, RENDER_FILE = "nodal_rings.vtu", "nodal_chains_3d.png"


def zone_copies(report) -> list[tuple[int, object]]:
    """``(ring index, copy)`` for every O_h copy of every ring with centre in the first zone."""
    from ..analysis.nodal import ring_copies

    return [(i, c) for i, r in enumerate(report.rings) for c in ring_copies(r)]


def _polylines(copies):
    """Points folded into the first zone and the cells (index runs) that draw them.

    A curve that leaves the zone re-enters on the opposite face: folded, it is
    cut into runs wherever consecutive points jump across the zone, so no
    segment crosses the zone's interior.  A closed curve that never jumps
    repeats its first point at the end of its cell.
    """
    from ..analysis.nodal import fold_to_zone

    points, freq, ring_id, cells = [], [], [], []
    start = 0
    for index, ring in copies:
        n = len(ring.k_pi_over_a)
        folded = fold_to_zone(ring.k_pi_over_a)
        points.append(folded)
        freq.append(ring.frequency_khz)
        ring_id.append(np.full(n, index))
        ids = np.arange(start, start + n)
        closing = folded[0] - folded[-1]
        jumps = np.flatnonzero(np.linalg.norm(np.diff(folded, axis=0), axis=1) > 0.5)
        if ring.closed and np.linalg.norm(closing) <= 0.5:
            if len(jumps):  # start the runs after a jump so the closing step joins the last run to the first
                ids = np.roll(ids, -(jumps[0] + 1))
                jumps = np.flatnonzero(np.linalg.norm(np.diff(points[-1][ids - start], axis=0), axis=1) > 0.5)
            else:
                ids = np.append(ids, start)
        runs = np.split(ids, jumps + 1) if len(jumps) else [ids]
        cells += [r for r in runs if len(r) > 1]
        start += n
    return np.concatenate(points), np.concatenate(freq), np.concatenate(ring_id), cells


def write_vtk(path, report, *, overwrite: bool = True) -> Path:
    """Write the rings (all zone copies) as VTK poly-lines; k in pi/a.

    Parameters
    ----------
    path : str or Path
        Ends in ``.vtu`` or ``.vtk``.  Points are folded into the first zone; cells are two-point ``line``
        segments along each curve, cut where it crosses the zone face (closed
        rings include the closing segment); point data
        ``frequency_khz`` (float) and ``ring`` (index into ``report.rings``).

    Returns
    -------
    Path
    """
    import meshio

    path = check_suffix(path, (".vtu", ".vtk"), "nodal-ring VTK")
    copies = zone_copies(report)
    if not copies:
        raise ParameterError("the report holds no rings to write")
    points, freq, ring_id, cells = _polylines(copies)
    # meshio has no poly-line cell: each curve becomes its chain of two-point line cells
    segments = np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in cells])
    mesh = meshio.Mesh(points, [("line", segments)], point_data={"frequency_khz": freq, "ring": ring_id.astype(np.int32)})
    with atomic_path(path, overwrite=overwrite) as tmp:
        mesh.write(tmp)
    return path


def write_render(path, report, *, window_size=(1600, 1400), colormap: str = "viridis",
                 overwrite: bool = True) -> Path:
    """Off-screen 3D PNG of the nodal chains in the FCC zone wireframe, one view per ring family.

    Every O_h copy of every ring in one zone is a tangle nobody can read; a 2 × 2 grid shows the
    (001)-plane rings, the (110)-plane rings, the rings around L and all of them, each from the
    same direction, coloured by frequency on one scale (the search window), so that the chains
    are seen family by family and then together.
    """
    from ..analysis.nodal import zone_wireframe
    from .nodal_figures import FAMILIES, family_rings
    from .render import _pyvista

    path = check_suffix(path, (".png",), "nodal-chain render")
    pv = _pyvista()
    copies = zone_copies(report)
    if not copies:
        raise ParameterError("the report holds no rings to render")
    edges = zone_wireframe()
    wire = pv.PolyData(np.concatenate(edges), lines=np.concatenate([[2, 2 * i, 2 * i + 1] for i in range(len(edges))]))
    views = [(FAMILIES[f][0], set(family_rings(report, f))) for f in ("001", "110", "L")]
    views.append(("all rings: the chains", {i for i, _ in copies}))
    width, height = (int(x) for x in window_size)
    plotter = pv.Plotter(off_screen=True, shape=(2, 2), window_size=(width, height), border=False)
    plotter.set_background("white")
    bar = {"title": "", "color": "black", "vertical": False, "position_x": 0.15, "position_y": 0.03, "width": 0.7,
           "height": 0.05, "label_font_size": 14, "fmt": "%.0f", "n_labels": 5}
    for n, (title, rings) in enumerate(views):
        plotter.subplot(n // 2, n % 2)
        plotter.add_mesh(wire, color="gray", line_width=1.5)
        mine = [(i, c) for i, c in copies if i in rings]
        if mine:
            points, freq, _, cells = _polylines(mine)
            lines = np.concatenate([np.concatenate([[len(c)], c]) for c in cells])
            tubes = pv.PolyData(points, lines=lines)
            tubes.point_data["frequency (kHz)"] = freq
            plotter.add_mesh(tubes.tube(radius=0.03), scalars="frequency (kHz)", cmap=colormap,
                             clim=list(report.window_khz), show_scalar_bar=n == 3, scalar_bar_args=bar)
        if n == 3:
            # the bar's own title collides with its labels: a line of text above it instead
            plotter.add_text("frequency (kHz)", position=(int(0.42 * width / 2), int(0.115 * height / 2)),
                             font_size=10, color="black")
        plotter.add_text(title if mine else f"{title}: none", position="upper_edge", font_size=11, color="black")
        zone_view(plotter)
    return screenshot(plotter, path, overwrite=overwrite)


def plane_figure(report, plane_name: str, *, figsize=(8.0, 8.4)):
    """The rings of one mirror plane in its (u, v) coordinates, coloured by frequency (a Figure).

    The chain points on Γ–X, Γ–K, L–U and L–K carry the paper's symbols
    (:data:`slabmodes.plots.nodal_figures.CHAIN_SYMBOLS`), named in a legend below the plot; ring
    indices (the ``slabmodes nodal`` table's) label the rings without overlapping.

    Parameters
    ----------
    plane_name : str
        A key of :data:`slabmodes.analysis.nodal.MIRROR_PLANES`.
    figsize : (float, float)
        Inches at 100 dpi.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    from ..analysis.nodal import MIRROR_PLANES

    if plane_name not in MIRROR_PLANES:
        raise ParameterError(f"plane must be one of {', '.join(MIRROR_PLANES)}; got {plane_name!r}")
    plane = MIRROR_PLANES[plane_name]
    indices = [i for i, r in enumerate(report.rings) if r.plane == plane_name]
    points = symbol_points(report, indices)
    curves = _ring_curves(report, indices)
    norm = Normalize(*_colour_limits(curves, points, report.window_khz)) if curves else Normalize(*report.window_khz)
    fig = Figure(figsize=figsize, dpi=100)
    FigureCanvasAgg(fig)
    ax, handles = _plane_panel(fig, 111, report, plane_name, indices, norm, "viridis", points)
    lo, hi = report.window_khz
    # Two lines, so that the title never runs past the figure.
    ax.set_title(f"nodal rings in the {plane.name} mirror plane ({plane.equation}), {lo:g}–{hi:g} kHz\n"
                 "labels: ring index (slabmodes nodal table)", fontsize=10)
    fig.subplots_adjust(left=0.1, right=0.86, bottom=0.08 + 0.028 * len(handles), top=0.92)
    extend = _extend(curves, norm)  # a ring followed beyond the window: an arrow, not a wider scale
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap="viridis"), extend=extend,
                       cax=fig.add_axes((0.88, 0.3, 0.02, 0.5)))
    bar.set_label("frequency (kHz)" if extend == "neither" else "frequency (kHz); arrow: beyond the window")
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=1, fontsize=8, frameon=False)
    return fig


def write_plane_plot(path, report, plane_name: str, *, overwrite: bool = True) -> Path:
    """Save :func:`plane_figure` (matplotlib Agg) as ``.png``, ``.pdf`` or ``.svg``, atomically."""
    path = check_suffix(path, (".png", ".pdf", ".svg"), "mirror-plane plot")
    fig = plane_figure(report, plane_name)
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=110)
    return path

"""Pictures of the nodal sheets in the Brillouin zone, coloured by frequency (docs/model.md §9).

The sheets are known in closed form (:mod:`slabmodes.analysis.sheets`): bands
2j-1 and 2j meet where ``mu_j(k) = 0``, at ``f*(k)``.  The zero set is sampled on a
cubic grid over the first FCC zone (``|k_i| <= 2``, ``|k_x| + |k_y| + |k_z| <= 3`` in
pi/a): every grid edge whose end values of ``mu_j`` differ in sign holds one sheet
point, placed by linear interpolation, and drawn coloured by ``f*`` there.  No
marching cubes (no scikit-image dependency): at the default 40^3 grid the points
read as surfaces.

:func:`write_sheets_render` draws the true iso-surfaces ``mu_j = 0`` instead: VTK's
contour filter on a cubic grid, clipped to the zone by its 14 faces, each vertex
coloured by ``f*`` (pyvista, off screen), one panel per band pair.
"""
from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import NDArray

from .._validate import integer
from ..units import KHZ

__all__ = ["sheet_points", "sheets_figure", "sheet_surfaces", "write_sheets_render"]


def _in_zone(k: NDArray) -> NDArray:
    return np.all(np.abs(k) <= 2.0 + 1e-12, axis=-1) & (np.abs(k).sum(axis=-1) <= 3.0 + 1e-12)


def sheet_points(model, pair_index: int, *, n: int = 40) -> tuple[NDArray, NDArray]:
    """Points of the sheet of bands ``2j+1, 2j+2`` (``pair_index = j``) in the first zone.

    Returns
    -------
    k_pi_over_a : ndarray, shape=(n_points, 3)
    frequency_hz : ndarray, shape=(n_points,)
        ``f*`` at each point.
    """
    from ..analysis.sheets import sheet_frequency_hz, sheet_functions

    n = integer("grid size", n, minimum=4)
    j = integer("pair_index", pair_index, minimum=0)
    axis = np.linspace(-2.0, 2.0, n)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    mu = sheet_functions(model, grid.reshape(-1, 3))[:, j].reshape(n, n, n)
    points = []
    for ax in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[ax], b[ax] = slice(0, -1), slice(1, None)
        m0, m1 = mu[tuple(a)], mu[tuple(b)]
        cross = np.sign(m0) * np.sign(m1) < 0
        s = (m0 / np.where(cross, m0 - m1, 1.0))[cross]
        k0, k1 = grid[tuple(a)][cross], grid[tuple(b)][cross]
        points.append(k0 + s[:, None] * (k1 - k0))
    k = np.concatenate(points)
    k = k[_in_zone(k)]
    return k, sheet_frequency_hz(model, k)


def sheets_figure(model=None, *, n: int = 40, figsize=(12.0, 4.2), title: str | None = None):
    """Three 3D panels, the sheets of bands 1-2, 3-4 and 5-6, coloured by frequency (kHz).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..analysis.sheets import SHEET_PAIRS
    from ..model import GranularModel

    model = GranularModel() if model is None else model
    fig = Figure(figsize=figsize, dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    for j, pair in enumerate(SHEET_PAIRS):
        ax = fig.add_subplot(1, 3, j + 1, projection="3d")
        k, f = sheet_points(model, j, n=n)
        if len(k):
            art = ax.scatter(k[:, 0], k[:, 1], k[:, 2], c=f / KHZ, s=1.5, cmap="viridis", linewidths=0,
                             depthshade=False)
            bar = fig.colorbar(art, ax=ax, shrink=0.6, pad=0.08)
            bar.set_label("f* (kHz)", fontsize=8)
            bar.ax.tick_params(labelsize=7)
        for lab, setter in (("$k_x$", ax.set_xlabel), ("$k_y$", ax.set_ylabel), ("$k_z$ ($\\pi/a$)", ax.set_zlabel)):
            setter(lab, fontsize=8)
        ax.set_xlim(-2, 2), ax.set_ylim(-2, 2), ax.set_zlim(-2, 2)
        ax.tick_params(labelsize=6)
        span = f"{f.min() / KHZ:.1f}-{f.max() / KHZ:.1f} kHz" if len(f) else "none"
        ax.set_title(f"bands {pair[0]}-{pair[1]}: {span}", fontsize=9)
    fig.suptitle(title or "Nodal sheets in the first zone (closed form, docs/model.md §9)", fontsize=10)
    return fig


#: The zone's faces: unit normals and distances from Γ (pi/a): six squares at 2, eight hexagons at sqrt 3.
_FACE_NORMALS = np.concatenate([np.vstack([np.eye(3), -np.eye(3)]),
                                np.array([[a, b, c] for a in (1, -1) for b in (1, -1) for c in (1, -1)]) / np.sqrt(3.0)])
_FACE_DISTANCES = np.concatenate([np.full(6, 2.0), np.full(8, np.sqrt(3.0))])


def _onto_sheet(model, k: NDArray, j: int, *, steps: int = 3, h: float = 1e-5) -> NDArray:
    """Newton steps of the grid-interpolated vertices onto ``mu_j = 0`` (so f* is read on the sheet).

    ``k <- k - mu grad(mu) / |grad(mu)|^2``, gradient by central differences of step ``h`` (pi/a);
    a vertex whose step would exceed a grid cell is left where it is.
    """
    from ..analysis.sheets import sheet_functions

    for _ in range(steps):
        mu = sheet_functions(model, k)[:, j]
        grad = np.stack([(sheet_functions(model, k + h * e)[:, j] - sheet_functions(model, k - h * e)[:, j]) / (2 * h)
                         for e in np.eye(3)], axis=1)
        step = -(mu / np.maximum(np.einsum("ni,ni->n", grad, grad), 1e-300))[:, None] * grad
        small = np.linalg.norm(step, axis=1) < _MAX_PROJECTION_STEP
        k = k + np.where(small[:, None], step, 0.0)
    return k


#: A Newton step onto the sheet longer than this (pi/a, about a grid cell of 64^3) is not taken.
_MAX_PROJECTION_STEP = 0.05


def sheet_surfaces(model=None, *, n: int = 64) -> list:
    """The sheets ``mu_j(k) = 0`` of bands 1-2, 3-4, 5-6 as triangulated surfaces in the first zone.

    Parameters
    ----------
    model : GranularModel or None
        Default: the paper's.
    n : int
        Grid points per axis over ``[-2, 2]`` pi/a (default 64).

    Returns
    -------
    list of pyvista.PolyData
        One per band pair; points in pi/a, point data ``"f* (kHz)"``.
    """
    from ..analysis.sheets import SHEET_PAIRS, sheet_frequency_hz, sheet_functions
    from ..model import GranularModel
    from .render import _pyvista

    pv = _pyvista()
    model = GranularModel() if model is None else model
    n = integer("grid size", n, minimum=8)
    step = 4.0 / (n - 1)
    grid = pv.ImageData(dimensions=(n, n, n), spacing=(step, step, step), origin=(-2.0, -2.0, -2.0))
    mu = sheet_functions(model, np.asarray(grid.points))
    out = []
    for j in range(len(SHEET_PAIRS)):
        grid.point_data["mu"] = mu[:, j]
        surface = grid.contour([0.0], scalars="mu")
        for normal, distance in zip(_FACE_NORMALS, _FACE_DISTANCES):
            if surface.n_points:
                surface = surface.clip(normal=tuple(normal), origin=tuple(distance * normal), invert=True)
        with warnings.catch_warnings():  # pyvista announces a change of extract_surface's default
            warnings.simplefilter("ignore", getattr(pv, "PyVistaFutureWarning", FutureWarning))
            surface = surface.extract_surface() if surface.n_points else pv.PolyData()
        if surface.n_points:
            surface.points = _onto_sheet(model, np.asarray(surface.points, dtype=float), j)
            surface.point_data["f* (kHz)"] = sheet_frequency_hz(model, np.asarray(surface.points)) / KHZ
        out.append(surface)
    return out


def write_sheets_render(path, model=None, *, n: int = 64, window_size=(1800, 640), overwrite: bool = True):
    """Off-screen PNG of the three nodal sheets (:func:`sheet_surfaces`) in the zone wireframe.

    Returns
    -------
    Path
    """
    from ..analysis.nodal import zone_wireframe
    from ..analysis.sheets import SHEET_PAIRS
    from ..io._common import check_suffix, screenshot, zone_view
    from .render import _pyvista

    path = check_suffix(path, (".png",), "nodal-sheet render")
    pv = _pyvista()
    surfaces = sheet_surfaces(model, n=n)
    edges = zone_wireframe()
    wire = pv.PolyData(np.concatenate(edges), lines=np.concatenate([[2, 2 * i, 2 * i + 1] for i in range(len(edges))]))
    plotter = pv.Plotter(off_screen=True, shape=(1, len(surfaces)), window_size=tuple(int(x) for x in window_size),
                         border=False)
    plotter.set_background("white")
    for j, (surface, pair) in enumerate(zip(surfaces, SHEET_PAIRS)):
        plotter.subplot(0, j)
        plotter.add_mesh(wire, color="gray", line_width=1.5)
        title = f"bands {pair[0]}-{pair[1]}: no sheet"
        if surface.n_points:
            f = surface.point_data["f* (kHz)"]
            title = f"nodal sheet of bands {pair[0]}-{pair[1]}: f* = {f.min():.1f}-{f.max():.1f} kHz"
            # pyvista keys its colour bars by title: a blank one of its own per sheet (the text above
            # names it), or the three sheets would share one bar and one colour range.
            plotter.add_mesh(surface, scalars="f* (kHz)", cmap="viridis", smooth_shading=True,
                             clim=(float(f.min()), float(f.max())),
                             scalar_bar_args={"title": " " * (j + 1), "color": "black", "vertical": False,
                                              "position_x": 0.2,
                                              "position_y": 0.03, "width": 0.6, "height": 0.06,
                                              "label_font_size": 12, "fmt": "%.1f", "n_labels": 5})
            # The bar's own title sat on its middle tick label: a line of text above the bar instead.
            plotter.add_text(f"f* of bands {pair[0]}-{pair[1]} (kHz)",
                             position=(int(0.36 * window_size[0] / len(surfaces)), int(0.115 * window_size[1])),
                             font_size=9, color="black")
        plotter.add_text(title, font_size=9, color="black", position="upper_edge")
        zone_view(plotter)
    return screenshot(plotter, path, overwrite=overwrite)

"""Pictures of the nodal sheets in the Brillouin zone, coloured by frequency (docs/model.md §9).

The sheets are known in closed form (:mod:`slabmodes.analysis.sheets`): bands
2j-1 and 2j meet where ``mu_j(k) = 0``, at ``f*(k)``.  The zero set is sampled on a
cubic grid over the first FCC zone (``|k_i| <= 2``, ``|k_x| + |k_y| + |k_z| <= 3`` in
pi/a): every grid edge whose end values of ``mu_j`` differ in sign holds one sheet
point, placed by linear interpolation, and drawn coloured by ``f*`` there.  No
marching cubes (no scikit-image dependency): at the default 40^3 grid the points
read as surfaces.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._validate import integer
from ..units import KHZ

__all__ = ["sheet_points", "sheets_figure"]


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

"""Completeness census: every grid minimum of every consecutive gap in the zone, accounted for.

A search that follows seeds can miss a line it never seeded.  The census
samples the irreducible wedge on a cubic grid, refines every local minimum of
each gap and says where each one lies: on a reported ring, on a nodal sheet,
on a symmetry-enforced line, not refined, or on a *new line* the ring search
missed (none, for the paper's parameters).
"""
from __future__ import annotations

import numpy as np

from ..._validate import window as check_window
from ...model.materials import GranularModel
from ...units import KHZ
from . import _core as core
from . import _sheets
from ._grid import PointSet, local_minima, wedge_grid
from ._symmetry import axis_rotations, fold_to_zone, point_group
from ._types import DEFAULT_WINDOW_KHZ, DEGENERACY_RTOL

__all__ = ["degeneracy_census"]

#: The wedge is sampled 1.5 cells beyond its faces, so that a minimum on a face has all its neighbours.
_MARGIN_CELLS = 1.5
#: A refined minimum is kept only if it moved less than 3 grid cells (else it converged to another
#: point than the one the grid saw), and it is on a reported ring within 3 cells of an O_h copy.
_REACH_CELLS = 3


def _wedge(spacing: float):
    """Grid points of the irreducible wedge ``0 <= k_z <= k_y <= k_x``, ``k_x + k_y + k_z <= 3`` (pi/a)."""
    x = wedge_grid(spacing, 2.0)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    margin = _MARGIN_CELLS * spacing
    sampled = (Z <= Y + margin) & (Y <= X + margin) & (X + Y + Z <= 3 + margin) & (Z >= -margin) & (X <= 2 + margin)
    inner = (Z <= Y) & (Y <= X) & (X + Y + Z <= 3) & (Z >= 0) & (X <= 2)
    return np.stack([X, Y, Z], axis=-1), sampled, inner


def _classify_minima(model, seeds, band: int, known: PointSet, spacing: float, rotations, counts: dict,
                     entry: dict) -> None:
    """Refine the grid minima of one pair and count where they lie (fills ``counts`` and ``entry``)."""
    bands = np.full(len(seeds), band)
    k, ok = core.refine_degenerate_points(model, seeds, bands)
    g, f_hz = core.relative_gap(model, k, bands)
    ok &= (np.linalg.norm(k - seeds, axis=1) < _REACH_CELLS * spacing) & (g <= DEGENERACY_RTOL)
    counts["unrefined"] = int((~ok).sum())
    k, f_khz = k[ok], f_hz[ok] / KHZ
    enforced = core.symmetry_enforced(model, k, np.full(len(k), band), *rotations) if len(k) else np.zeros(0, bool)
    sheet = ~enforced & _sheets.on_sheet(model, k, np.full(len(k), band))
    on_ring = ~enforced & ~sheet & (np.atleast_1d(known.distance(fold_to_zone(k))) < _REACH_CELLS * spacing)
    new = ~enforced & ~sheet & ~on_ring
    counts.update(symmetry_enforced=int(enforced.sum()), sheet=int(sheet.sum()), on_reported_ring=int(on_ring.sum()),
                  new_line=int(new.sum()))
    if sheet.any():
        entry["sheet_khz"] = [float(f_khz[sheet].min()), float(f_khz[sheet].max())]
    entry["new_points"] = [{"k_pi_over_a": kk.tolist(), "frequency_khz": float(ff)} for kk, ff in zip(k[new], f_khz[new])]


def degeneracy_census(model: GranularModel, rings, window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ, *,
                      spacing: float = 0.02, threshold_khz: float = 0.3) -> dict:
    """Every grid minimum of every consecutive gap in the zone, refined and accounted for.

    A cubic grid of ``spacing`` (pi/a) covers the irreducible wedge
    ``0 <= k_z <= k_y <= k_x``, ``k_x + k_y + k_z <= 3`` (with a margin; the
    grid offset keeps nodes off the symmetry lines).  Every local minimum (26
    neighbours) of ``f_{n+1} - f_n`` below ``threshold_khz`` with the pair in
    the window is refined by batched minimum-norm Newton
    (:func:`_core.refine_degenerate_points`) and classified: on a reported
    ring (an O_h copy within 3 grid cells), on a nodal sheet
    (:func:`_sheets.on_sheet`), on a symmetry-enforced line (2D irrep), not
    refined, or a *new line* (listed: none means the ring search missed
    nothing a grid of this spacing sees).  A line crossing the grid leaves a
    gap of at most slope x spacing / 2 next to it (0.3 kHz for the steepest
    crossings, 30 kHz per pi/a, at 0.02 pi/a): hence the default threshold.

    Returns
    -------
    dict
        ``spacing``, ``pairs``: ``{"n-(n+1)": {"minima", "counts", "min_gap_khz", "sheet_khz",
        "new_points"}}``.
    """
    lo_khz, hi_khz = check_window("window_khz", window_khz)
    k_all, wedge, inner_wedge = _wedge(spacing)
    f = np.full(wedge.shape + (6,), np.nan)
    f[wedge] = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k_all[wedge]))) / KHZ
    ops = point_group()
    known = PointSet()
    for r in rings:
        known.add(fold_to_zone(np.einsum("oij,nj->oni", ops, r.k_pi_over_a).reshape(-1, 3)))
    rotations = axis_rotations()
    out = {"spacing_pi_over_a": spacing, "threshold_khz": threshold_khz, "pairs": {}}
    for band in range(5):
        gap = np.where(wedge, f[..., band + 1] - f[..., band], np.inf)
        mid = 0.5 * (f[..., band + 1] + f[..., band])
        in_window = inner_wedge & (mid >= lo_khz) & (mid <= hi_khz)
        if not in_window.any():
            continue
        seeds = k_all[in_window & (gap < threshold_khz) & local_minima(gap)]
        counts = {"on_reported_ring": 0, "sheet": 0, "symmetry_enforced": 0, "unrefined": 0, "new_line": 0}
        entry = {"minima": int(len(seeds)), "min_gap_khz": float(gap[in_window].min()), "counts": counts,
                 "sheet_khz": None, "new_points": []}
        if len(seeds):
            _classify_minima(model, seeds, band, known, spacing, rotations, counts, entry)
        out["pairs"][f"{band + 1}-{band + 2}"] = entry
    return out

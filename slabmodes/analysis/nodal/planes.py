"""Nodal rings inside the mirror planes: sign-change contours of ``f_even_i - f_odd_j``.

Inside a mirror plane ``D(k)`` splits into the 3x3 even and odd sectors of
the mirror, and a crossing of an even and an odd band is one condition: a
curve in the plane.  The contours where the difference changes sign are taken
from a grid (marching squares) and every vertex is refined by Newton
projection onto the zero set, then checked on the full 6x6 spectrum.  Double
zeros along symmetry lines (two partners of a 2D irrep, ``f_even - f_odd`` even
in the distance to the line) have a vanishing gradient and are rejected.  The
plane is searched beyond the zone so that rings around zone-boundary points
close; copies related by in-plane reciprocal vectors are merged.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..._validate import real_number, window as check_window
from ...errors import ParameterError
from ...model.materials import GranularModel
from ...units import KHZ
from . import _core as core
from ._grid import offset_grid
from ._symmetry import axis_rotations
from ._types import DEFAULT_WINDOW_KHZ, DEGENERACY_RTOL, MIRROR_PLANES, MirrorPlane, NodalRing

__all__ = ["find_plane_rings", "GRADIENT_FLOOR_KHZ"]

#: Contours of f_even - f_odd whose median gradient is below this (kHz per pi/a) are the double
#: zeros along symmetry lines (rounding turns them into tiny fake contours), not crossings.
#: Genuine crossings here have |grad| of order 1-30 kHz per pi/a.
GRADIENT_FLOOR_KHZ = 0.05
#: A sector band more than this outside the window (kHz) cannot reach it on any contour: skipped.
_BAND_MARGIN_KHZ = 5.0
#: contourpy repeats the first vertex of a closed contour exactly; fewer than 4 vertices (a triangle
#: with its repeat) is a rounding speck, not a ring.
_MIN_CONTOUR_VERTICES, _CLOSED_TOL = 4, 1e-9
#: Pieces of fewer than 8 points (between symmetry-enforced points) are not kept as arcs.
_MIN_PIECE_POINTS = 8
#: Two rings are one copy when their centres, reduced to the cell around Γ, agree to 0.05 pi/a
#: (keys rounded to 0.01, far below the distance between distinct rings, about 1 pi/a).
_CENTRE_DECIMALS, _SAME_CENTRE = 2, 0.05
#: Reciprocal vectors m1 b1 + m2 b2 with |m_i| <= 3 reach every centre of the searched window.
_CELL_RANGE = 3
#: Equally near copies (within 1e-6 pi/a) are told apart by rounding to 1e-6.
_TIE_TOL, _TIE_DECIMALS = 1e-6, 6


def _contours(u: NDArray, v: NDArray, values: NDArray) -> list[NDArray]:
    import contourpy

    gen = contourpy.contour_generator(u, v, values, line_type=contourpy.LineType.Separate)
    return [np.asarray(c) for c in gen.lines(0.0)]


def _split_cyclic(keep: NDArray) -> list[tuple[NDArray, bool]]:
    """Index runs of a closed polyline where ``keep`` holds; ``[(all, True)]`` if nothing is removed."""
    n = len(keep)
    if keep.all():
        return [(np.arange(n), True)]
    if not keep.any():
        return []
    first_removed = int(np.flatnonzero(~keep)[0])
    order = np.roll(np.arange(n), -first_removed)  # start on a removed point so runs do not wrap
    runs, current = [], []
    for i in order:
        if keep[i]:
            current.append(i)
        elif current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    return [(np.array(r), False) for r in runs]


def _reduce_centre(plane: MirrorPlane, c: NDArray) -> NDArray:
    """In-plane reciprocal-lattice vector (in uv) that brings c nearest to Γ (ties broken by order)."""
    n = np.arange(-_CELL_RANGE, _CELL_RANGE + 1)
    m = np.array(np.meshgrid(n, n)).reshape(2, -1).T @ plane.lattice
    d = np.linalg.norm(c[None] - m, axis=1)
    best = np.flatnonzero(d <= d.min() + _TIE_TOL)
    # deterministic choice among equivalent nearest copies: largest (u, v) lexicographically
    choice = max(best, key=lambda i: (round(m[i, 0], _TIE_DECIMALS), round(m[i, 1], _TIE_DECIMALS)))
    return m[choice]


def _plane(plane: str | MirrorPlane) -> MirrorPlane:
    if isinstance(plane, str):
        if plane not in MIRROR_PLANES:
            raise ParameterError(f"plane must be one of {', '.join(MIRROR_PLANES)}; got {plane!r}")
        return MIRROR_PLANES[plane]
    return plane


def _contour_rings(model, plane: MirrorPlane, line: NDArray, i: int, j: int, window_khz, rtol: float,
                   rejected: dict) -> list[NodalRing]:
    """The refined rings (or arcs) of one closed grid contour of ``f_even_i - f_odd_j``."""
    lo_khz, hi_khz = window_khz
    even, odd = plane.sectors()
    uv = line[:-1]
    kk, ok = core.refine_plane_crossings(model, plane.to_k(uv), plane.e1, plane.e2, even, odd, i, j)
    grad = np.linalg.norm(core.plane_crossing_gradient(model, kk, plane.e1, plane.e2, even, odd, i, j),
                          axis=1) / KHZ
    if np.median(grad) < GRADIENT_FLOOR_KHZ:
        rejected["double_zero_symmetry_line"] += 1
        return []
    f_sector = core.omega2_to_hz(core.sector_eigen(model, kk, even)[0][:, i])
    n_band, gap, f_hz = core.degenerate_pair(model, kk, f_sector)
    good = ok & (gap <= rtol)
    rejected["unrefined_points"] += int((~good).sum())
    enforced = core.symmetry_enforced(model, kk, n_band, *axis_rotations())
    rejected["symmetry_enforced_points"] += int(enforced.sum())
    f_khz = f_hz / KHZ
    rings = []
    for piece, closed in _split_cyclic(~enforced):
        piece = piece[good[piece]]
        if len(piece) < _MIN_PIECE_POINTS:
            continue
        if not np.any((f_khz[piece] >= lo_khz) & (f_khz[piece] <= hi_khz)):
            rejected["outside_window"] += 1
            continue
        rings.append(NodalRing(plane.name, kk[piece], f_khz[piece], gap[piece], n_band[piece] + 1, closed, (i, j)))
    return rings


def _distinct_copies(plane: MirrorPlane, found: list[NodalRing], rejected: dict) -> list[NodalRing]:
    """One ring per class of in-plane reciprocal-lattice translations, moved next to Γ."""
    distinct: list[NodalRing] = []
    keys = []
    for ring in found:
        c_uv = plane.to_uv(ring.centre[None])[0]
        shift_uv = _reduce_centre(plane, c_uv)
        key = (ring.sectors, *np.round(c_uv - shift_uv, _CENTRE_DECIMALS))
        if any(key[0] == kk[0] and abs(key[1] - kk[1]) < _SAME_CENTRE and abs(key[2] - kk[2]) < _SAME_CENTRE
               for kk in keys):
            rejected["duplicate_copy"] += 1
            continue
        keys.append(key)
        shift = plane.to_k(shift_uv[None])[0]
        distinct.append(ring.transformed(np.eye(3), -shift))
    return distinct


def find_plane_rings(model: GranularModel, plane: str | MirrorPlane = "(001)",
                     window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ, *, spacing: float = 0.025,
                     extent: float = 3.0, rtol: float = DEGENERACY_RTOL) -> tuple[list, dict]:
    """Nodal rings inside one mirror plane (crossings of opposite-mirror-parity bands).

    Parameters
    ----------
    model : GranularModel
    plane : str or MirrorPlane
        A key of :data:`MIRROR_PLANES`.
    window_khz : (float, float)
        A ring is kept if any of its points lies in the window.
    spacing : float
        Grid spacing in pi/a (sets which small rings are resolved; every point is refined anyway).
    extent : float
        The plane is searched over ``|u|, |v| <= extent`` (pi/a); rings that reach the edge are dropped,
        their copies translated by in-plane reciprocal vectors lie inside.
    rtol : float
        Degeneracy tolerance of the full 6x6 spectrum at every point.

    Returns
    -------
    rings : list of NodalRing
        Distinct modulo in-plane reciprocal vectors (closed rings, and arcs cut at symmetry-enforced points).
    rejected : dict
        Counts of contours dropped and why.
    """
    plane = _plane(plane)
    window_khz = check_window("window_khz", window_khz)
    spacing = real_number("spacing", spacing, positive=True)
    extent = real_number("extent", extent, positive=True)
    even, odd = plane.sectors()
    u = offset_grid(extent, spacing)
    uu, vv = np.meshgrid(u, u, indexing="xy")
    k = plane.to_k(np.stack([uu.ravel(), vv.ravel()], axis=1))
    f_even = core.omega2_to_hz(np.linalg.eigvalsh(even.T @ core.dynamical(model, k) @ even)) / KHZ
    f_odd = core.omega2_to_hz(np.linalg.eigvalsh(odd.T @ core.dynamical(model, k) @ odd)) / KHZ
    rejected = {"open_at_search_edge": 0, "double_zero_symmetry_line": 0, "outside_window": 0,
                "unrefined_points": 0, "duplicate_copy": 0, "symmetry_enforced_points": 0}
    found = []
    for i in range(3):
        for j in range(3):
            diff = (f_even[:, i] - f_odd[:, j]).reshape(uu.shape)
            band = f_even[:, i].reshape(uu.shape)
            if band.min() > window_khz[1] + _BAND_MARGIN_KHZ or band.max() < window_khz[0] - _BAND_MARGIN_KHZ:
                continue
            for line in _contours(u, u, diff):
                if len(line) < _MIN_CONTOUR_VERTICES or np.linalg.norm(line[0] - line[-1]) > _CLOSED_TOL:
                    rejected["open_at_search_edge"] += 1
                    continue
                found += _contour_rings(model, plane, line, i, j, window_khz, rtol, rejected)
    return _distinct_copies(plane, found, rejected), rejected

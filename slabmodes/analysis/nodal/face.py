"""Sheet sections of the hexagonal (111) zone face around L.

Where two bands do not couple they are degenerate on a surface (a nodal
sheet), and a plane cuts that surface along a curve.  The face through L,
normal to [111], is mapped onto itself by ``k -> 2L - k`` (inversion and a
reciprocal-lattice translation), the natural section of a sheet wrapped
around the Γ–L axis.  For the paper's parameters bands 5-6 give one closed
curve at 157.36-157.39 kHz, radius 0.587 pi/a, concentric with the PT ring of
bands 4-5 around L: the paper's two rings near (111).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..._validate import window as check_window
from ...model.materials import GranularModel
from ...units import KHZ
from . import _core as core
from . import _sheets
from ._symmetry import in_zone
from ._types import DEFAULT_WINDOW_KHZ, DEGENERACY_RTOL, NodalRing

__all__ = ["find_face_sections", "L_POINT"]

#: L in pi/a: the centre of the hexagonal (111) zone face.
L_POINT = np.array([1.0, 1.0, 1.0])
L_POINT.flags.writeable = False
#: Pairs whose mean frequency is within 1 kHz of the window are sampled (the refined ring is then
#: kept only if it reaches the window).
_WINDOW_MARGIN_KHZ = 1.0
#: Rays end at the hexagon's corners, sqrt(2) pi/a from L (sampling stops at the zone's edge).
_RAY_LENGTH = np.sqrt(2.0)
#: Points of the face are inside the zone to this (pi/a): the face itself belongs to it.
_ZONE_TOL = 1e-9


def _face_frame() -> tuple[NDArray, NDArray, NDArray]:
    normal = L_POINT / np.linalg.norm(L_POINT)
    e1 = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    return normal, e1, np.cross(normal, e1)


def _ray_minima(gap: NDArray, mid: NDArray, window_khz, threshold_khz: float) -> NDArray:
    """Samples along each ray (rows) where the gap has a minimum below the threshold, shape of gap[:, 1:-1].

    Strict on the inner side and not on the outer: two equal samples (a flat
    bottom) count once, so a ray that crosses the sheet once has one minimum.
    """
    return ((gap[:, 1:-1] < gap[:, :-2]) & (gap[:, 1:-1] <= gap[:, 2:]) & (gap[:, 1:-1] < threshold_khz)
            & (mid[:, 1:-1] >= window_khz[0] - _WINDOW_MARGIN_KHZ) & (mid[:, 1:-1] <= window_khz[1] + _WINDOW_MARGIN_KHZ))


def find_face_sections(model: GranularModel, window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ, *,
                       n_angles: int = 256, radial_step: float = 0.005, threshold_khz: float = 0.1,
                       rtol: float = DEGENERACY_RTOL) -> tuple[list, dict]:
    """Closed curves where a nodal sheet cuts the hexagonal (111) zone face around L.

    Along ``n_angles`` rays from L in the face the gap of each consecutive pair
    is sampled every ``radial_step`` (pi/a) out to the hexagon's edge; grid
    minima below ``threshold_khz`` are refined by Newton on the signed
    two-band difference (:func:`_core.crossing_on_rays`).  A pair whose
    crossing is found on every ray, once per ray, on a sheet, gives one ordered
    closed ring.  The defaults put 256 points on the ring (0.014 pi/a apart on
    the 0.59 pi/a ring, finer than the 0.02 trace step of the other rings),
    sample each ray every 0.005 pi/a, and take minima below 0.1 kHz (the
    crossing's gap on that grid is at most slope x step / 2 ~ 0.05 kHz).

    Returns
    -------
    rings : list of NodalRing
        ``plane="(111) face"``, ``kind="sheet section"``, ``radius_range`` around L.
    rejected : dict
    """
    window_khz = check_window("window_khz", window_khz)
    normal, e1, e2 = _face_frame()
    angles = 2 * np.pi * np.arange(n_angles) / n_angles
    directions = np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
    radii = np.arange(radial_step, _RAY_LENGTH, radial_step)
    k = L_POINT + radii[None, :, None] * directions[:, None, :]
    inside = in_zone(k.reshape(-1, 3), _ZONE_TOL).reshape(k.shape[:2])
    f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k.reshape(-1, 3)))).reshape(*k.shape[:2], 6) / KHZ
    rejected = {"not_on_every_ray": 0, "several_per_ray": 0, "unrefined": 0, "not_a_sheet": 0, "outside_window": 0}
    rings = []
    for band in range(5):
        gap = np.where(inside, f[..., band + 1] - f[..., band], np.inf)
        mid = 0.5 * (f[..., band + 1] + f[..., band])
        is_min = _ray_minima(gap, mid, window_khz, threshold_khz)
        count = is_min.sum(axis=1)
        if not count.any():
            continue
        if (count == 0).any():
            rejected["not_on_every_ray"] += 1
            continue
        if (count > 1).any():
            rejected["several_per_ray"] += 1
            continue
        r0 = radii[np.argmax(is_min, axis=1) + 1]
        t, kk, ok = core.crossing_on_rays(model, np.tile(L_POINT, (n_angles, 1)), directions, r0,
                                          np.full(n_angles, band), reference_offset=2 * radial_step)
        n_band, gaps, f_hz = core.degenerate_pair(model, kk, core.relative_gap(model, kk, np.full(n_angles, band))[1])
        if not (ok.all() and np.all(gaps <= rtol) and np.all(n_band == band)):
            rejected["unrefined"] += 1
            continue
        if not _sheets.on_sheet(model, kk, np.full(n_angles, band)).all():
            rejected["not_a_sheet"] += 1  # a ray meets an isolated line only by accident
            continue
        f_khz = f_hz / KHZ
        if not np.any((f_khz >= window_khz[0]) & (f_khz <= window_khz[1])):
            rejected["outside_window"] += 1
            continue
        rings.append(NodalRing("(111) face", kk, f_khz, gaps, np.full(n_angles, band + 1), True,
                               kind="sheet section", sheet_fraction=1.0, normal=normal,
                               radius_range=(float(t.min()), float(t.max()))))
    return rings, rejected

"""PT-protected nodal rings off the mirror planes, traced in 3D.

Off the mirror planes only PT symmetry (a real ``D(k)``) protects a crossing:
the 2x2 real two-band Hamiltonian needs ``dz = dx = 0``, two conditions in 3D,
so crossings form lines.  A line crosses a generic plane at isolated points:
seeds are grid minima of the consecutive gaps on slicing planes, refined by
minimum-norm Newton on ``(dz, dx)``; each new seed is followed by
predictor-corrector along ``grad dz x grad dx`` until the curve closes.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..._validate import window as check_window
from ...model.materials import GranularModel
from ...units import KHZ
from . import _core as core
from . import _sheets
from ._grid import PointSet, local_minima, offset_grid
from ._symmetry import axis_rotations, fold_to_zone, point_group
from ._types import DEFAULT_WINDOW_KHZ, DEGENERACY_RTOL, NodalRing

__all__ = ["find_offplane_rings", "OFFPLANE_SLICES"]

#: Slices searched for PT lines off the mirror planes: planes normal to [111] from Γ to beyond L
#: (the paper's rings "near the (111) plane").  Offsets in pi/a along the unit normal; L is at 3**0.5.
OFFPLANE_SLICES = tuple((np.array([1.0, 1.0, 1.0]), c) for c in (0.8, 1.2, 1.5, 1.7, 1.9))
#: Each slice is searched over |u|, |v| <= 2.6 pi/a: it then covers the zone's cross-section.
_SLICE_EXTENT = 2.6
#: Grid minima of a gap below 0.5 kHz are seeds: a line crossing the slice leaves a gap of order
#: slope (1-30 kHz per pi/a) times half the spacing next to its piercing point.
_SEED_GAP_KHZ = 0.5
#: A seed within 2.5 trace steps of an image of a known ring is on that ring (the chord error is
#: ~1e-4 pi/a; distinct lines of one pair pass 0.2 pi/a or more apart).
_KNOWN_RING_STEPS = 2.5
#: A third band within 1e-3 (relative) of the pair: a multiple point (a chain link), not a line start.
_MULTIPLE_POINT_RTOL = 1e-3


def _slice_seeds(model, normal: NDArray, offset: float, window_khz, spacing: float) -> list[tuple[NDArray, int]]:
    """Grid local minima of every consecutive gap on the plane ``k.normal = offset`` (seeds of PT lines)."""
    n = normal / np.linalg.norm(normal)
    a, b = core.plane_axes(n)
    u = offset_grid(_SLICE_EXTENT, spacing)
    uu, vv = np.meshgrid(u, u, indexing="xy")
    k = offset * n + uu.reshape(-1, 1) * a + vv.reshape(-1, 1) * b
    f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k))) / KHZ
    seeds = []
    for band in range(5):
        gap = (f[:, band + 1] - f[:, band]).reshape(uu.shape)
        mid = (0.5 * (f[:, band + 1] + f[:, band])).reshape(uu.shape)
        is_min = local_minima(gap) & (gap < _SEED_GAP_KHZ) & (mid >= window_khz[0]) & (mid <= window_khz[1])
        for r, c in zip(*np.nonzero(is_min)):
            seeds.append((k.reshape(*uu.shape, 3)[r, c], band))
    return seeds


class _Images:
    """Every O_h image (folded into the zone) of what has been traced or refined: never traced twice."""

    def __init__(self, rings):
        self._ops = point_group()
        self.points = PointSet()
        for r in rings:
            self.add(r.k_pi_over_a)

    def add(self, k: NDArray) -> None:
        self.points.add(fold_to_zone(np.einsum("oij,nj->oni", self._ops, np.atleast_2d(k)).reshape(-1, 3)))

    def distance(self, k: NDArray) -> float:
        return self.points.distance(fold_to_zone(k[None])[0])


def _refined_seed(model, seed: NDArray, band: int, images: _Images, step: float, spacing: float,
                  rotations) -> tuple[NDArray | None, str]:
    """The seed refined onto an isolated, new PT line, or None and why it was dropped."""
    if images.distance(seed) < _KNOWN_RING_STEPS * step + spacing:
        return None, "seed_on_known_ring"  # cheap test before refining: most seeds are here
    k0, _, ok = core.refine_line_point(model, seed, band)
    if not ok:
        return None, "seed_unrefined"
    if images.distance(k0) < _KNOWN_RING_STEPS * step:
        return None, "seed_on_known_ring"
    images.add(k0)
    if core.symmetry_enforced(model, k0[None], np.array([band]), *rotations)[0]:
        return None, "symmetry_enforced"  # on Γ–L / Γ–X: a 2D irrep, degenerate along the whole line
    f_all = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k0[None])[0]))
    others = np.delete(f_all, [band, band + 1])
    if np.min(np.abs(others - f_all[band])) / f_all[band] < _MULTIPLE_POINT_RTOL:
        return None, "seed_not_isolated"
    _, jac, _ = core.d_vector(model, k0, band, None)
    if _sheets.decoupled(np.linalg.svd(jac, compute_uv=False)):
        # h01 does not vary to first order: the pair is decoupled (a codimension-1 crossing of
        # bands of different symmetry), not a PT line with a well-defined tangent
        return None, "decoupled_pair"
    return k0, ""


def _traced_ring(model, k0: NDArray, band: int, images: _Images, window_khz, step: float, rtol: float,
                 rejected: dict) -> NodalRing | None:
    """Follow the line through k0 until it closes; the ring of its degenerate points, or None."""
    points, closed = core.trace_line(model, k0, band, step=step)
    if not closed:
        rejected["open_trace"] += 1
        images.add(points)
        return None
    n_pts, gap, f_hz = core.degenerate_pair(model, points, core.relative_gap(model, points,
                                                                              np.full(len(points), band))[1])
    good = (gap <= rtol) & (n_pts == band)
    rejected["unrefined_points"] += int((~good).sum())
    f_khz = f_hz / KHZ
    if not np.any((f_khz >= window_khz[0]) & (f_khz <= window_khz[1])):
        rejected["outside_window"] += 1
        return None
    ring = NodalRing("off-plane", points[good], f_khz[good], gap[good], n_pts[good] + 1, True)
    images.add(ring.k_pi_over_a)
    return ring


def _with_normal(ring: NodalRing) -> NodalRing:
    """The ring with the normal of its best-fit plane and that normal's angle to the nearest <111>."""
    centred = ring.k_pi_over_a - ring.centre
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    normal = normal * np.sign(normal[np.argmax(np.abs(normal))])
    cubic = np.abs(normal)
    return replace(ring, normal=normal,
                   angle_to_111_deg=float(np.degrees(np.arccos(min(1.0, cubic.sum() / np.sqrt(3))))))


def find_offplane_rings(model: GranularModel, window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ, *,
                        avoid: list | None = None, slices=OFFPLANE_SLICES, spacing: float = 0.025,
                        step: float = 0.02, rtol: float = DEGENERACY_RTOL) -> tuple[list, dict]:
    """PT-protected nodal rings off the mirror planes, traced in 3D.

    Seeds are grid minima of the consecutive-band gaps on slicing planes
    (a line crosses a generic plane at isolated points), refined by
    minimum-norm Newton on the two-band ``(dz, dx)``; each new seed is followed
    by predictor-corrector until the curve closes.  Seeds on known rings (any
    O_h copy of ``avoid`` or of a ring traced before) are skipped.

    Parameters
    ----------
    avoid : list of NodalRing, optional
        Rings already found (the mirror-plane rings).
    slices : sequence of (normal (3,), offset) pairs
        Planes ``k.normal/|normal| = offset`` (pi/a) searched for seeds.

    Returns
    -------
    rings : list of NodalRing
        With ``normal`` and ``angle_to_111_deg``.
    rejected : dict
    """
    window_khz = check_window("window_khz", window_khz)
    # images of known rings, of seeds already refined and of open traces: one KD-tree over all of
    # them, rebuilt only when a point set is added (most seeds only query it)
    images = _Images(avoid or [])
    rings: list[NodalRing] = []
    rejected = {"seed_unrefined": 0, "seed_on_known_ring": 0, "open_trace": 0, "outside_window": 0,
                "unrefined_points": 0, "seed_not_isolated": 0, "symmetry_enforced": 0, "decoupled_pair": 0}
    rotations = axis_rotations()
    for normal, offset in slices:
        for seed, band in _slice_seeds(model, np.asarray(normal, float), float(offset), window_khz, spacing):
            k0, why = _refined_seed(model, seed, band, images, step, spacing, rotations)
            if k0 is None:
                rejected[why] += 1
                continue
            ring = _traced_ring(model, k0, band, images, window_khz, step, rtol, rejected)
            if ring is not None:
                rings.append(ring)
    return [_with_normal(r) for r in rings], rejected

"""Bulk nodal rings and chains of the FCC granular crystal (the paper's Fig. 1d).

What is a nodal line here, and what is not
------------------------------------------
Two kinds of degeneracy between consecutive bulk bands occur near 150 kHz:

* **Symmetry-enforced** degeneracies: along Γ–X (C4v) and Γ–L (C3v) the
  transverse bands form two-dimensional irreducible representations, so a
  pair of bands is degenerate along the *whole* high-symmetry line for any
  stiffness.  Inside a mirror plane containing such a line the two partners
  have opposite mirror eigenvalues, but a second mirror that maps the line to
  itself (e.g. ``k_x -> -k_x`` for Γ–X along ``k_y``) makes the difference
  ``f_even - f_odd`` even in the distance to the line: it vanishes there
  *without changing sign* (a double zero).  These are not nodal rings.
* **Accidental** crossings (nodal lines): inside a mirror plane, an even and
  an odd band can cross on a curve (codimension 1 in the plane) where
  ``f_even - f_odd`` *changes sign*; off mirror planes, PT symmetry (real
  ``D(k)``) makes crossings codimension 2 in 3D, i.e. lines again.

The criterion used is therefore the sign change: a mirror-plane ring is a
zero contour of ``f_even_i - f_odd_j`` across which the function changes sign
with a non-vanishing gradient (``|grad| >= GRADIENT_FLOOR_KHZ``); double
zeros along symmetry lines have vanishing gradient at the zero and are
rejected.  The Berry phase on a loop linking the ring (π) is checked
independently.

Algorithm
---------
1. **Mirror planes** (``(001)``: ``k_z = 0``; ``(110)``: ``k_y = k_z``): the
   6x6 real-gauge ``D(k)`` splits into the 3x3 even and odd sectors of the
   mirror.  The sign-change contours of ``f_even_i - f_odd_j`` are taken from
   a grid (marching squares) and every vertex is refined by Newton projection
   onto the zero set (quadratic convergence; no grid minimum is trusted),
   then checked on the full 6x6 spectrum: ``|f_{n+1} - f_n| / f_n <= tol``.
   The search window of the plane is larger than the zone so that rings
   around zone-boundary points close; copies related by in-plane reciprocal
   vectors are merged.
2. **Full zone** (PT-protected lines off the mirror planes, e.g. the rings
   near the (111) plane): such a line pierces a mirror plane where two bands
   of the *same* sector touch (an isolated point of the plane).  Those points
   are refined by minimum-norm Newton on the two-band ``(dz, dx)`` and the
   line is followed in 3D by predictor-corrector along
   ``grad dz x grad dx`` until it closes.
3. **Chains**: all O_h copies of the rings with centre in the first zone are
   generated; points where two copies meet, and where rings cross named
   high-symmetry lines, are located and refined on the line.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .._validate import real_number, window as check_window
from ..errors import ParameterError
from ..model.materials import GranularModel
from ..units import KHZ
from . import _nodal_core as core
from ._nodal_symmetry import (axis_rotations, dof_representation, distance_to_segments, fold_to_zone, high_symmetry_segments,
                              in_zone, nearest_translation, point_group)

__all__ = ["MirrorPlane", "MIRROR_PLANES", "NodalRing", "ChainPoint", "NodalReport", "find_nodal_rings",
           "find_plane_rings", "find_offplane_rings", "ring_berry_phases", "ring_copies", "DEFAULT_WINDOW_KHZ", "OFFPLANE_SLICES",
           "DEGENERACY_RTOL"]

#: The paper's window around the accidental crossings (kHz).
DEFAULT_WINDOW_KHZ = (140.0, 160.0)
#: Required relative degeneracy ``|f_{n+1} - f_n| / f_n`` of every reported point.
DEGENERACY_RTOL = 1e-6
#: Contours of f_even - f_odd whose median gradient is below this (kHz per pi/a) are the double
#: zeros along symmetry lines (rounding turns them into tiny fake contours), not crossings.
#: Genuine crossings here have |grad| of order 1-30 kHz per pi/a.
GRADIENT_FLOOR_KHZ = 0.05


@dataclass(frozen=True)
class MirrorPlane:
    """A mirror plane of the FCC zone through Γ and its action on the bead DOF.

    Attributes
    ----------
    name : str
        Miller-type label, ``"(001)"`` or ``"(110)"``.
    equation : str
        The plane in k, e.g. ``"k_z = 0"``.
    e1, e2 : ndarray, shape=(3,)
        Orthonormal in-plane directions; a point is ``u e1 + v e2`` (pi/a).
    normal : ndarray, shape=(3,)
    rotation : ndarray, shape=(3, 3)
        The mirror as a point operation (``R k = k`` in the plane).
    lattice : ndarray, shape=(2, 2)
        In-plane reciprocal-lattice vectors in (u, v) coordinates.
    """

    name: str
    equation: str
    e1: NDArray
    e2: NDArray
    normal: NDArray
    rotation: NDArray
    lattice: NDArray

    def sectors(self) -> tuple[NDArray, NDArray]:
        """Orthonormal bases (6, 3) of the even and odd DOF subspaces of the mirror."""
        w, v = np.linalg.eigh(dof_representation(self.rotation))
        return v[:, w > 0], v[:, w < 0]

    def to_k(self, uv: NDArray) -> NDArray:
        """Plane coordinates (n, 2) to k (n, 3) in pi/a."""
        uv = np.atleast_2d(uv)
        return uv[:, :1] * self.e1 + uv[:, 1:2] * self.e2

    def to_uv(self, k: NDArray) -> NDArray:
        """k (n, 3) in the plane to plane coordinates (n, 2)."""
        k = np.atleast_2d(k)
        return np.stack([k @ self.e1, k @ self.e2], axis=1)


def _mirror(normal) -> NDArray:
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    return np.eye(3) - 2.0 * np.outer(n, n)


_S2 = np.sqrt(2.0)
MIRROR_PLANES: dict[str, MirrorPlane] = {
    "(001)": MirrorPlane("(001)", "k_z = 0", np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]),
                         _mirror([0, 0, 1]), np.array([[4.0, 0.0], [0.0, 4.0]])),
    "(110)": MirrorPlane("(110)", "k_y = k_z", np.array([1.0, 0, 0]), np.array([0, 1.0, 1.0]) / _S2,
                         np.array([0, 1.0, -1.0]) / _S2, _mirror([0, 1, -1]),
                         np.array([[4.0, 0.0], [2.0, 2.0 * _S2]])),
}


@dataclass(frozen=True)
class NodalRing:
    """One nodal ring: an ordered closed curve of degeneracies between consecutive bands.

    Attributes
    ----------
    plane : str
        ``"(001)"``, ``"(110)"`` for mirror-plane rings, ``"off-plane"`` for PT lines.
    k_pi_over_a : ndarray, shape=(n, 3)
        Ordered points (the first is not repeated at the end).
    frequency_khz : ndarray, shape=(n,)
    gap_relative : ndarray, shape=(n,)
        ``|f_{n+1} - f_n| / f_n`` at every point (all <= DEGENERACY_RTOL).
    lower_band : ndarray of int, shape=(n,)
        1-based index n of the lower band of the degenerate pair.
    closed : bool
    sectors : tuple or None
        ``(i_even, j_odd)`` 0-based sector-band indices for mirror-plane rings.
    """

    plane: str
    k_pi_over_a: NDArray
    frequency_khz: NDArray
    gap_relative: NDArray
    lower_band: NDArray
    closed: bool
    sectors: tuple | None = None
    info: dict = field(default_factory=dict)

    @property
    def frequency_range_khz(self) -> tuple[float, float]:
        return float(self.frequency_khz.min()), float(self.frequency_khz.max())

    @property
    def band_pairs(self) -> list[tuple[int, int]]:
        """Distinct 1-based ``(n, n+1)`` pairs met along the ring."""
        return [(int(n), int(n) + 1) for n in np.unique(self.lower_band)]

    @property
    def centre(self) -> NDArray:
        return self.k_pi_over_a.mean(axis=0)

    @property
    def length(self) -> float:
        k = self.k_pi_over_a
        return float(np.linalg.norm(np.roll(k, -1, axis=0) - k, axis=1).sum())

    def tangents(self) -> NDArray:
        """Unit tangents at every point (central differences along the closed curve), shape=(n, 3)."""
        k = self.k_pi_over_a
        t = np.roll(k, -1, axis=0) - np.roll(k, 1, axis=0)
        return t / np.linalg.norm(t, axis=1, keepdims=True)

    def transformed(self, R: NDArray, shift: NDArray | None = None) -> "NodalRing":
        """The image ``R k + shift`` (a symmetry copy with the same spectrum)."""
        k = self.k_pi_over_a @ R.T + (0.0 if shift is None else shift)
        return NodalRing(self.plane, k, self.frequency_khz, self.gap_relative, self.lower_band, self.closed,
                         self.sectors, dict(self.info))


@dataclass(frozen=True)
class ChainPoint:
    """Where a ring meets a high-symmetry line or another ring (a link of a nodal chain).

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(3,)
    frequency_khz : float
    gap_relative : float
        Degeneracy of the refined point.
    line : str
        High-symmetry line through the point ("" if none).
    rings : tuple of int
        Indices (into NodalReport.rings) of the rings that meet there.
    """

    k_pi_over_a: NDArray
    frequency_khz: float
    gap_relative: float
    line: str
    rings: tuple


@dataclass(frozen=True)
class NodalReport:
    """Everything :func:`find_nodal_rings` found.

    Attributes
    ----------
    rings : list of NodalRing
        Distinct rings (one per in-plane reciprocal-lattice class), mirror planes first.
    line_crossings : list of ChainPoint
        Points where each ring crosses a named high-symmetry line (``rings`` = that ring).
    ring_contacts : list of ChainPoint
        Points where symmetry copies of two different rings touch (the chain links).
    berry : list of dict
        Per ring: Berry phase of the lower band on a loop linking the ring and on a loop that does not.
    window_khz : tuple
    """

    rings: list
    line_crossings: list
    ring_contacts: list
    berry: list
    window_khz: tuple
    rejected: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready summary (k in pi/a, frequencies in kHz)."""
        rings = []
        for i, r in enumerate(self.rings):
            rings.append({
                "index": i, "plane": r.plane, "band_pairs": r.band_pairs,
                "frequency_range_khz": list(r.frequency_range_khz), "closed": r.closed,
                "n_points": len(r.k_pi_over_a), "centre_pi_over_a": r.centre.tolist(),
                "length_pi_over_a": r.length, "max_gap_relative": float(r.gap_relative.max()),
                "sectors": list(r.sectors) if r.sectors is not None else None,
                "copies_in_zone": r.info.get("copies_in_zone"), "family": r.info.get("family"),
                "normal": r.info.get("normal"),
                "berry_phase_linking": self.berry[i]["linking"], "berry_phase_unlinked": self.berry[i]["unlinked"],
                "k_pi_over_a": r.k_pi_over_a.tolist(), "frequency_khz": r.frequency_khz.tolist(),
            })

        def point(c: ChainPoint) -> dict:
            return {"k_pi_over_a": c.k_pi_over_a.tolist(), "frequency_khz": c.frequency_khz,
                    "gap_relative": c.gap_relative, "line": c.line, "rings": list(c.rings)}

        return {"window_khz": list(self.window_khz), "degeneracy_rtol": DEGENERACY_RTOL, "rings": rings,
                "line_crossings": [point(c) for c in self.line_crossings],
                "ring_contacts": [point(c) for c in self.ring_contacts],
                "paper_ranges_khz": {"(001)": [148, 152], "(110)": [147, 157], "near (111)": None},
                "rejected": self.rejected}

    def table(self) -> str:
        """A readable table of the rings and their chain points."""
        lines = [f"nodal rings between consecutive bulk bands, window {self.window_khz[0]:g}-"
                 f"{self.window_khz[1]:g} kHz (paper: (001) 148-152 kHz, (110) 147-157 kHz, two near (111))",
                 f"{'#':>2} {'plane':<10} {'bands':<10} {'f_min':>8} {'f_max':>8} {'centre (pi/a)':<22} "
                 f"{'copies':>6} {'pts':>4} {'closed':>6} {'max gap':>8} {'Berry link/free':>15}"]
        for i, r in enumerate(self.rings):
            bands = ",".join(f"{a}-{b}" for a, b in r.band_pairs)
            c = ", ".join(f"{x:5.2f}" for x in r.centre)
            b = self.berry[i]
            lines.append(f"{i:>2} {r.plane:<10} {bands:<10} {r.frequency_range_khz[0]:8.3f} "
                         f"{r.frequency_range_khz[1]:8.3f} ({c:<18}) {r.info.get('copies_in_zone', 0):>6} "
                         f"{len(r.k_pi_over_a):>4} {'yes' if r.closed else 'arc':>6} {r.gap_relative.max():8.1e} "
                         f"{_phase_text(b['linking']):>7}/{_phase_text(b['unlinked']):<7}")
        if self.line_crossings:
            lines.append("where rings cross high-symmetry lines:")
            for c in self.line_crossings:
                k = ", ".join(f"{x:6.3f}" for x in c.k_pi_over_a)
                lines.append(f"   ring {c.rings[0]:>2} on {c.line:<10} at ({k}) pi/a, {c.frequency_khz:8.3f} kHz "
                             f"(gap {c.gap_relative:.1e})")
        if self.ring_contacts:
            lines.append("where rings touch (chain links):")
            for c in self.ring_contacts:
                k = ", ".join(f"{x:6.3f}" for x in c.k_pi_over_a)
                lines.append(f"   rings {c.rings[0]:>2} & {c.rings[1]:>2} at ({k}) pi/a, {c.frequency_khz:8.3f} kHz, "
                             f"on {c.line or 'no named line'}")
        return "\n".join(lines)


def _phase_text(phase) -> str:
    if phase is None:
        return "n/a"
    return "pi" if abs(phase - np.pi) < 1e-9 else "0"


# --------------------------------------------------------------------------- mirror planes
def _grid(extent: float, spacing: float) -> NDArray:
    n = int(np.ceil(2 * extent / spacing)) + 1
    # an irrational offset keeps grid nodes off the high-symmetry lines, where the double zeros live
    return np.linspace(-extent, extent, n) + 0.1234567 * spacing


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
    n = np.arange(-3, 4)
    m = np.array(np.meshgrid(n, n)).reshape(2, -1).T @ plane.lattice
    d = np.linalg.norm(c[None] - m, axis=1)
    best = np.flatnonzero(d <= d.min() + 1e-6)
    # deterministic choice among equivalent nearest copies: largest (u, v) lexicographically
    choice = max(best, key=lambda i: (round(m[i, 0], 6), round(m[i, 1], 6)))
    return m[choice]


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
        Distinct modulo in-plane reciprocal vectors, all closed.
    rejected : dict
        Counts of contours dropped and why.
    """
    if isinstance(plane, str):
        if plane not in MIRROR_PLANES:
            raise ParameterError(f"plane must be one of {', '.join(MIRROR_PLANES)}; got {plane!r}")
        plane = MIRROR_PLANES[plane]
    lo_khz, hi_khz = check_window("window_khz", window_khz)
    spacing = real_number("spacing", spacing, positive=True)
    extent = real_number("extent", extent, positive=True)
    even, odd = plane.sectors()
    u = _grid(extent, spacing)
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
            if band.min() > hi_khz + 5 or band.max() < lo_khz - 5:
                continue
            for line in _contours(u, u, diff):
                if len(line) < 4 or np.linalg.norm(line[0] - line[-1]) > 1e-9:
                    rejected["open_at_search_edge"] += 1
                    continue
                uv = line[:-1]
                kk, ok = core.refine_plane_crossings(model, plane.to_k(uv), plane.e1, plane.e2, even, odd, i, j)
                grad = np.linalg.norm(core.plane_crossing_gradient(model, kk, plane.e1, plane.e2, even, odd, i, j),
                                      axis=1) / KHZ
                if np.median(grad) < GRADIENT_FLOOR_KHZ:
                    rejected["double_zero_symmetry_line"] += 1
                    continue
                f_sector = core.omega2_to_hz(core.sector_eigen(model, kk, even)[0][:, i])
                n_band, gap, f_hz = core.degenerate_pair(model, kk, f_sector)
                good = ok & (gap <= rtol)
                rejected["unrefined_points"] += int((~good).sum())
                enforced = core.symmetry_enforced(model, kk, n_band, *axis_rotations())
                rejected["symmetry_enforced_points"] += int(enforced.sum())
                f_khz = f_hz / KHZ
                for piece, closed in _split_cyclic(~enforced):
                    piece = piece[good[piece]]
                    if len(piece) < 8:
                        continue
                    if not np.any((f_khz[piece] >= lo_khz) & (f_khz[piece] <= hi_khz)):
                        rejected["outside_window"] += 1
                        continue
                    found.append(NodalRing(plane.name, kk[piece], f_khz[piece], gap[piece], n_band[piece] + 1,
                                           closed, (i, j), {"grid_spacing": spacing}))
    # merge copies related by in-plane reciprocal-lattice vectors
    distinct: list[NodalRing] = []
    keys = []
    for ring in found:
        c_uv = plane.to_uv(ring.centre[None])[0]
        shift_uv = _reduce_centre(plane, c_uv)
        key = (ring.sectors, *np.round(c_uv - shift_uv, 2))
        if any(key[0] == kk[0] and abs(key[1] - kk[1]) < 0.05 and abs(key[2] - kk[2]) < 0.05 for kk in keys):
            rejected["duplicate_copy"] += 1
            continue
        keys.append(key)
        shift = plane.to_k(shift_uv[None])[0]
        distinct.append(ring.transformed(np.eye(3), -shift))
    return distinct, rejected


# --------------------------------------------------------------------------- off-plane PT lines
def _sector_touchings(model, plane: MirrorPlane, window_khz, spacing: float, extent: float,
                      threshold_khz: float = 0.4) -> list[tuple[NDArray, int]]:
    """Grid candidates where two bands of the same mirror sector nearly touch (seeds of PT lines)."""
    u = _grid(extent, spacing)
    uu, vv = np.meshgrid(u, u, indexing="xy")
    k = plane.to_k(np.stack([uu.ravel(), vv.ravel()], axis=1))
    D = core.dynamical(model, k)
    seeds = []
    for sector in plane.sectors():
        f = core.omega2_to_hz(np.linalg.eigvalsh(sector.T @ D @ sector)) / KHZ
        for i in range(2):
            gap = (f[:, i + 1] - f[:, i]).reshape(uu.shape)
            mid = (0.5 * (f[:, i + 1] + f[:, i])).reshape(uu.shape)
            inner = gap[1:-1, 1:-1]
            is_min = np.ones_like(inner, dtype=bool)
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    if di or dj:
                        is_min &= inner <= gap[1 + di:gap.shape[0] - 1 + di, 1 + dj:gap.shape[1] - 1 + dj]
            is_min &= (inner < threshold_khz) & (mid[1:-1, 1:-1] >= window_khz[0]) & (mid[1:-1, 1:-1] <= window_khz[1])
            for a, b in zip(*np.nonzero(is_min)):
                seeds.append(np.array([uu[a + 1, b + 1], vv[a + 1, b + 1]]))
    return [plane.to_k(s[None])[0] for s in seeds]


def _slice_seeds(model, normal: NDArray, offset: float, window_khz, spacing: float, extent: float = 2.6,
                 threshold_khz: float = 0.5) -> list[tuple[NDArray, int]]:
    """Grid local minima of every consecutive gap on the plane ``k.normal = offset`` (seeds of PT lines)."""
    n = normal / np.linalg.norm(normal)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    u = _grid(extent, spacing)
    uu, vv = np.meshgrid(u, u, indexing="xy")
    k = offset * n + uu.reshape(-1, 1) * a + vv.reshape(-1, 1) * b
    f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k))) / KHZ
    seeds = []
    for band in range(5):
        gap = (f[:, band + 1] - f[:, band]).reshape(uu.shape)
        mid = (0.5 * (f[:, band + 1] + f[:, band])).reshape(uu.shape)
        inner = gap[1:-1, 1:-1]
        is_min = (inner < threshold_khz) & (mid[1:-1, 1:-1] >= window_khz[0]) & (mid[1:-1, 1:-1] <= window_khz[1])
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                if di or dj:
                    is_min &= inner <= gap[1 + di:gap.shape[0] - 1 + di, 1 + dj:gap.shape[1] - 1 + dj]
        for r, c in zip(*np.nonzero(is_min)):
            seeds.append((k.reshape(*uu.shape, 3)[r + 1, c + 1], band))
    return seeds


#: Slices searched for PT lines off the mirror planes: planes normal to [111] from Γ to beyond L
#: (the paper's rings "near the (111) plane").  Offsets in pi/a along the unit normal; L is at 3**0.5.
OFFPLANE_SLICES = tuple((np.array([1.0, 1.0, 1.0]), c) for c in (0.8, 1.2, 1.5, 1.7, 1.9))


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
    rejected : dict
    """
    lo_khz, hi_khz = check_window("window_khz", window_khz)
    ops = point_group()

    def images(ring):
        return fold_to_zone(np.einsum("oij,nj->oni", ops, ring.k_pi_over_a).reshape(-1, 3))

    known = [images(r) for r in (avoid or [])]
    tried: list[NDArray] = []  # seeds already refined, and images of open traces: never traced twice
    rings: list[NodalRing] = []
    rejected = {"seed_unrefined": 0, "seed_on_known_ring": 0, "open_trace": 0, "outside_window": 0,
                "unrefined_points": 0, "seed_not_isolated": 0, "symmetry_enforced": 0, "decoupled_pair": 0}
    rotations = axis_rotations()
    for normal, offset in slices:
        for seed, band in _slice_seeds(model, np.asarray(normal, float), float(offset), (lo_khz, hi_khz), spacing):
            folded = fold_to_zone(seed[None])[0]
            if any(np.min(np.linalg.norm(p - folded, axis=1)) < 2.5 * step + spacing for p in known + tried):
                rejected["seed_on_known_ring"] += 1  # cheap test before refining: most seeds are here
                continue
            k0, _, ok = core.refine_line_point(model, seed, band)
            if not ok:
                rejected["seed_unrefined"] += 1
                continue
            folded = fold_to_zone(k0[None])[0]
            near = [p for p in known + tried if np.min(np.linalg.norm(p - folded, axis=1)) < 2.5 * step]
            if near:
                rejected["seed_on_known_ring"] += 1
                continue
            tried.append(images(NodalRing("", k0[None], np.zeros(1), np.zeros(1), np.zeros(1, int), False)))
            if core.symmetry_enforced(model, k0[None], np.array([band]), *rotations)[0]:
                rejected["symmetry_enforced"] += 1  # on Γ–L / Γ–X: a 2D irrep, degenerate along the whole line
                continue
            f_all = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k0[None])[0]))
            others = np.delete(f_all, [band, band + 1])
            if np.min(np.abs(others - f_all[band])) / f_all[band] < 1e-3:  # a multiple point: a chain link
                rejected["seed_not_isolated"] += 1
                continue
            _, jac, _ = core.d_vector(model, k0, band, None)
            sv = np.linalg.svd(jac, compute_uv=False)
            if sv[1] < 1e-6 * sv[0]:
                # h01 does not vary to first order: the pair is decoupled (a codimension-1 crossing of
                # bands of different symmetry), not a PT line with a well-defined tangent
                rejected["decoupled_pair"] += 1
                continue
            points, closed = core.trace_line(model, k0, band, step=step)
            if not closed:
                rejected["open_trace"] += 1
                tried.append(images(NodalRing("", points, np.zeros(len(points)), np.zeros(len(points)),
                                              np.zeros(len(points), int), False)))
                continue
            n_pts, gap, f_hz = core.degenerate_pair(model, points, core.relative_gap(model, points,
                                                                                      np.full(len(points), band))[1])
            good = (gap <= rtol) & (n_pts == band)
            rejected["unrefined_points"] += int((~good).sum())
            f_khz = f_hz / KHZ
            if not np.any((f_khz >= lo_khz) & (f_khz <= hi_khz)):
                rejected["outside_window"] += 1
                continue
            ring = NodalRing("off-plane", points[good], f_khz[good], gap[good], n_pts[good] + 1, True, None,
                             {"trace_step": step})
            rings.append(ring)
            known.append(images(ring))
    for ring in rings:
        centred = ring.k_pi_over_a - ring.centre
        normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
        normal = normal * np.sign(normal[np.argmax(np.abs(normal))])
        ring.info["normal"] = normal.tolist()
        cubic = np.abs(normal)
        ring.info["angle_to_111_deg"] = float(np.degrees(np.arccos(min(1.0, cubic.sum() / np.sqrt(3)))))
    return rings, rejected


# --------------------------------------------------------------------------- symmetry copies, chains
def ring_copies(ring: NodalRing, *, tol: float = 0.03) -> list[NodalRing]:
    """All O_h images of a ring, each translated so that its centre lies in the first zone, duplicates removed.

    Rings centred on the zone boundary (e.g. around X) keep one copy per
    inequivalent centre.
    """
    copies, centres = [], []
    for R in point_group():
        image = ring.transformed(R)
        shift = nearest_translation(image.centre)
        image = image.transformed(np.eye(3), -shift)
        c = image.centre
        if not in_zone(c[None], 1e-6)[0]:
            continue
        # another image with the same centre and the same point set is the same ring
        same = False
        for other, oc in zip(copies, centres):
            if np.linalg.norm(oc - c) < tol:
                d = np.min(np.linalg.norm(other.k_pi_over_a[:, None] - image.k_pi_over_a[None, ::4], axis=2), axis=0)
                if np.max(d) < 3 * tol:
                    same = True
                    break
            # a boundary-centred ring and its image across the zone are one ring
            elif np.linalg.norm(nearest_translation(oc - c) - (oc - c)) < tol:
                same = True
                break
        if not same:
            copies.append(image)
            centres.append(c)
    return copies


def _refine_on_segment(model, start, end, t0, dt, lower_band) -> tuple[NDArray, float, float]:
    """The degeneracy of bands n, n+1 on a segment near parameter t0 (bounded minimisation of the gap)."""
    from scipy.optimize import minimize_scalar

    d = end - start

    def gap(t):
        return float(core.relative_gap(model, (start + t * d)[None], np.array([lower_band]))[0][0])

    res = minimize_scalar(gap, bounds=(max(0.0, t0 - dt), min(1.0, t0 + dt)), method="bounded",
                          options={"xatol": 1e-13})
    k = start + res.x * d
    g, f = core.relative_gap(model, k[None], np.array([lower_band]))
    return k, float(g[0]), float(f[0]) / KHZ


def _line_crossings(model, rings, rtol) -> list[ChainPoint]:
    start, end, labels = high_symmetry_segments()
    out = []
    for index, ring in enumerate(rings):
        folded = fold_to_zone(ring.k_pi_over_a)
        dist, t = distance_to_segments(folded, start, end)
        step = np.median(np.linalg.norm(np.diff(ring.k_pi_over_a, axis=0), axis=1))
        near_point, near_seg = np.nonzero(dist < 1.5 * step)
        seen = []
        for p, s in sorted(zip(near_point, near_seg), key=lambda ps: dist[ps[0], ps[1]]):
            length = np.linalg.norm(end[s] - start[s])
            k, g, f = _refine_on_segment(model, start[s], end[s], t[p, s], 3 * step / length,
                                         int(ring.lower_band[p]) - 1)
            if g > rtol or any(np.linalg.norm(k - q) < 3 * step for q in seen):
                continue
            seen.append(k)
            out.append(ChainPoint(k, f, g, labels[s], (index,)))
    return out


def _ring_contacts(model, rings, rtol, tol: float = 0.015) -> list[ChainPoint]:
    """Points where copies of two different rings touch, one per O_h class."""
    from scipy.spatial import cKDTree

    copies = [ring_copies(r) for r in rings]
    start, end, labels = high_symmetry_segments()
    found, classes = [], []
    for a in range(len(rings)):
        for b in range(a + 1, len(rings)):
            pa = np.concatenate([c.k_pi_over_a for c in copies[a]])
            fa = np.concatenate([c.frequency_khz for c in copies[a]])
            for cb in copies[b]:
                dist, idx = cKDTree(pa).query(cb.k_pi_over_a)
                close = np.flatnonzero(dist < tol)
                if not len(close):
                    continue
                # one contact per connected run of close points: take the closest of each run
                runs = np.split(close, np.flatnonzero(np.diff(close) > 1) + 1)
                for run in runs:
                    m = run[np.argmin(dist[run])]
                    if abs(cb.frequency_khz[m] - fa[idx[m]]) > 0.5:  # crossing in k but not in frequency
                        continue
                    k = 0.5 * (cb.k_pi_over_a[m] + pa[idx[m]])
                    canonical = np.sort(np.abs(fold_to_zone(k[None])[0]))
                    if any(np.linalg.norm(canonical - c) < tol and pair == (a, b) for c, pair in classes):
                        continue
                    classes.append((canonical, (a, b)))
                    d_seg, t_seg = distance_to_segments(fold_to_zone(k[None]), start, end)
                    s = int(np.argmin(d_seg[0]))
                    line = labels[s] if d_seg[0, s] < tol else ""
                    g, f = float(max(cb.gap_relative[m], 0.0)), float(cb.frequency_khz[m])
                    if line:
                        kf = fold_to_zone(k[None])[0]
                        length = np.linalg.norm(end[s] - start[s])
                        kr, gr, fr = _refine_on_segment(model, start[s], end[s], t_seg[0, s], 2 * tol / length,
                                                        int(cb.lower_band[m]) - 1)
                        if gr <= rtol:
                            k, g, f = kr + (k - kf), gr, fr
                    found.append(ChainPoint(k, f, g, line, (a, b)))
    return found


def ring_berry_phases(model: GranularModel, ring: NodalRing, *, radii=(0.01, 0.003, 0.001),
                      n_points: int = 256, min_gap: float = 1e-8) -> dict:
    """Berry phase of the lower band on a small loop linking the ring, and on a loop beside it.

    The linking loop is a circle around the ring point where the pair is most
    isolated from the other bands, in the plane orthogonal to the ring; the
    unlinked loop is the same circle moved by 4 radii away from the ring,
    within that plane.  Radii are tried from large to small until no band
    degeneracy of the loop's band lies on the loop (relative gap > min_gap),
    which would make the phase undefined.

    Returns
    -------
    dict
        ``linking``, ``unlinked`` (0.0 or pi, or None if undefined at every radius),
        ``pair_linking`` (the two-band group on the linking loop: 0 expected), ``point``,
        ``band`` (1-based), ``radius``, ``min_gap_relative``.
    """
    k = ring.k_pi_over_a
    f_all = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k)))
    n = ring.lower_band - 1
    rows = np.arange(len(k))
    below = np.where(n > 0, f_all[rows, n] - f_all[rows, np.maximum(n - 1, 0)], np.inf)
    above = np.where(n + 2 < 6, f_all[rows, np.minimum(n + 2, 5)] - f_all[rows, n + 1], np.inf)
    p = int(np.argmax(np.minimum(below, above)))
    tangent = ring.tangents()[p]
    band = int(n[p])
    result = {"linking": None, "unlinked": None, "pair_linking": None, "point": k[p].tolist(), "band": band + 1,
              "radius": None, "min_gap_relative": 0.0}
    for radius in radii:
        linking = core.circle(k[p], tangent, radius, n_points)
        side = np.cross(np.cross(tangent, linking[0] - k[p]), tangent)
        side /= np.linalg.norm(side)
        unlinked = core.circle(k[p], tangent, radius, n_points, offset=4 * radius * side)
        phase_link, gap_link = core.berry_phase(model, linking, [band])
        phase_free, gap_free = core.berry_phase(model, unlinked, [band])
        phase_pair, _ = core.berry_phase(model, linking, [band, band + 1])
        if min(gap_link, gap_free) > min_gap:
            result = {"linking": phase_link, "unlinked": phase_free, "pair_linking": phase_pair, "point": k[p].tolist(),
                      "band": band + 1, "radius": radius, "min_gap_relative": float(min(gap_link, gap_free))}
            if phase_free == 0.0:  # a larger side loop can link a neighbouring line: shrink it then
                return result
    return result


def find_nodal_rings(model: GranularModel | None = None, window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ, *,
                     planes=("(001)", "(110)"), full_zone: bool = True, spacing: float = 0.025,
                     slices=None, rtol: float = DEGENERACY_RTOL) -> NodalReport:
    """Find the nodal rings and chains of the bulk crystal in a frequency window.

    Parameters
    ----------
    model : GranularModel, optional
        Default: the paper's parameters.
    window_khz : (float, float)
        Default ``(140.0, 160.0)``.
    planes : sequence of str
        Mirror planes to search (keys of :data:`MIRROR_PLANES`).
    full_zone : bool
        Also search PT-protected lines off the mirror planes.
    slices : sequence of (normal, offset), optional
        Slicing planes of the off-plane search (default :data:`OFFPLANE_SLICES`).
    spacing : float
        Grid spacing (pi/a) of the plane searches; points are refined anyway.
    rtol : float
        ``|f_{n+1} - f_n| / f_n`` of every reported point (default 1e-6).

    Returns
    -------
    NodalReport
    """
    model = GranularModel() if model is None else model
    window_khz = check_window("window_khz", window_khz)
    rtol = real_number("rtol", rtol, positive=True)
    spacing = real_number("spacing", spacing, positive=True)
    if spacing > 0.2:
        raise ParameterError(f"spacing must be <= 0.2 pi/a to resolve the rings, got {spacing!r}")
    rings, rejected = [], {}
    for name in planes:
        found, why = find_plane_rings(model, name, window_khz, spacing=spacing, rtol=rtol)
        rings += found
        rejected[name] = why
    if full_zone:
        found, why = find_offplane_rings(model, window_khz, avoid=rings, spacing=spacing, rtol=rtol,
                                         slices=OFFPLANE_SLICES if slices is None else slices)
        rings += found
        rejected["off-plane"] = why
    # families: copies of one ring within its plane share band sectors, frequency range and length
    for ring in rings:
        ring.info["copies_in_zone"] = len(ring_copies(ring))
    families: list[tuple] = []
    for ring in rings:
        sig = (ring.plane, ring.sectors, round(ring.frequency_range_khz[0], 1), round(ring.frequency_range_khz[1], 1),
               round(ring.length, 1))
        if sig not in families:
            families.append(sig)
        ring.info["family"] = families.index(sig)
    berry = [ring_berry_phases(model, r) for r in rings]
    crossings = _line_crossings(model, rings, rtol)
    contacts = _ring_contacts(model, rings, rtol)
    return NodalReport(rings, crossings, contacts, berry, window_khz, rejected)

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

* **Nodal sheets.**  For this contact model some pairs of consecutive bands
  do not couple at all over whole regions of the zone: the 2x2 effective
  Hamiltonian keeps ``dx = 0`` and the degeneracy ``dz = 0`` is a *surface*
  (codimension 1).  Bands 3-4 (about 140-148 kHz) and 5-6 (about 148.5-157.4
  kHz) have such sheets in the window; bands 4-5 have none.  A sheet is told
  from a line by the first-order coupling (``coupling_ratio``: 1e-10 on a
  sheet, 0.01-1 on a line).  A mirror plane, or the (111) zone face, cuts a
  sheet along a closed curve that looks like a ring; such curves are reported
  with ``kind = "sheet section"``.  A small loop around them crosses the sheet,
  so their one-band Berry phase is undefined and reported as such.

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
3. **(111) zone face**: rays from L in the hexagonal face; where every ray
   crosses a sheet once, the crossings (Newton on the signed two-band
   difference) form a closed ring around L (``find_face_sections``): bands 5-6 at
   157.36-157.39 kHz, radius 0.587 pi/a, concentric with the PT ring of bands
   4-5 around L (146.89-146.93 kHz): the paper's two rings near (111).
4. **Arcs**: mirror-plane contours cut at symmetry-enforced points end at
   triple points on Γ–L (the A band crosses the E doublet, 143.05 kHz; the
   line changes band pair 4-5 <-> 3-4 there) or at L (zone face).  They are
   joined end to end into closed curves (``join_arcs``); a curve that closes
   only across the zone face carries its reciprocal-lattice ``winding``.
5. **Chains**: all O_h copies of the rings with centre in the first zone are
   generated; points where two copies meet (same band pair), and where rings
   cross named high-symmetry lines, are refined by Newton on the line (or by
   minimum-norm Newton off the lines) and kept only if they lie on both rings.
6. **Census**: every grid minimum of every consecutive gap in the
   irreducible wedge is refined and accounted for (reported ring, sheet,
   symmetry line, or a new line the search missed).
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
           "DEGENERACY_RTOL", "find_face_sections", "degeneracy_census", "arc_junctions", "join_arcs", "classify_ring",
           "line_triple_points", "ring_links", "L_POINT"]

#: The paper's window around the accidental crossings (kHz).
DEFAULT_WINDOW_KHZ = (140.0, 160.0)
#: Required relative degeneracy ``|f_{n+1} - f_n| / f_n`` of every reported point.
DEGENERACY_RTOL = 1e-6
#: A ring contact is *pinned* when its refined point is this close (pi/a) to both rings: about 3 % of a
#: trace step, far above the chord error (~1e-4) and far below the grid spacing.
PINNED_DISTANCE = 1e-3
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
    info : dict
        ``kind`` is ``"line"`` (an isolated nodal line: the pair couples to
        first order, Berry phase pi on a linking loop), ``"sheet section"``
        (every point lies on a nodal *sheet*: the two bands do not couple and
        are degenerate on a surface; this curve is where the sheet cuts the
        plane) or ``"mixed"``; ``sheet_fraction`` is the share of sheet points.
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
    def kind(self) -> str:
        """``"line"``, ``"sheet section"``, ``"mixed"`` (see the class notes), or ``""`` if not classified."""
        return self.info.get("kind", "")

    @property
    def trace_step(self) -> float:
        """Largest distance between consecutive points (pi/a), the closing step included for closed rings."""
        k = self.k_pi_over_a
        steps = np.linalg.norm((self._next_points() - k) if self.closed else np.diff(k, axis=0), axis=1)
        return float(steps.max()) if len(steps) else 0.0

    @property
    def winding(self) -> NDArray:
        """Reciprocal-lattice vector G (pi/a): the curve closes from its last point onto ``k[0] + G``.

        Zero for a curve that closes inside one zone; non-zero for a curve joined across the zone
        face (closed on the zone's torus, see :func:`join_arcs`).
        """
        return np.asarray(self.info.get("winding_G", np.zeros(3)), dtype=float)

    def _next_points(self) -> NDArray:
        """``k[i+1]`` for every i, the closing point being ``k[0] + winding``."""
        k = self.k_pi_over_a
        return np.concatenate([k[1:], k[:1] + self.winding])

    def _previous_points(self) -> NDArray:
        k = self.k_pi_over_a
        return np.concatenate([k[-1:] - self.winding, k[:-1]])

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self._next_points() - self.k_pi_over_a, axis=1).sum())

    def tangents(self) -> NDArray:
        """Unit tangents at every point (central differences along the closed curve), shape=(n, 3)."""
        t = self._next_points() - self._previous_points()
        return t / np.linalg.norm(t, axis=1, keepdims=True)

    def transformed(self, R: NDArray, shift: NDArray | None = None) -> "NodalRing":
        """The image ``R k + shift`` (a symmetry copy with the same spectrum)."""
        k = self.k_pi_over_a @ R.T + (0.0 if shift is None else shift)
        info = dict(self.info)
        if "winding_G" in info:
            info["winding_G"] = (R @ self.winding).tolist()
        return NodalRing(self.plane, k, self.frequency_khz, self.gap_relative, self.lower_band, self.closed,
                         self.sectors, info)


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
    distance_to_rings : tuple of float
        For ring contacts: distance (pi/a) from the refined point to the polyline of each of the two
        rings (both at most their trace step).
    lower_band : int
        1-based n of the degenerate pair (0 if not recorded).
    pinned : bool
        For ring contacts: the refined point lies within ``PINNED_DISTANCE`` of both rings (a
        crossing of the two curves).  False for two curves of one plane that only come close: the
        degenerate point found is on the degenerate set but the two-curve intersection is not
        pinned by a second condition (see the closing note of the search).
    """

    k_pi_over_a: NDArray
    frequency_khz: float
    gap_relative: float
    line: str
    rings: tuple
    distance_to_rings: tuple = ()
    lower_band: int = 0
    pinned: bool = True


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
    rejected : dict
        Counts of candidates dropped and why, per search.
    census : dict
        :func:`degeneracy_census`: every grid minimum of each consecutive gap in the zone, accounted for.
    junctions : list of dict
        Where open arcs end (see :func:`arc_junctions`).
    links : list of dict
        Pairs of closed rings that are linked without touching (Hopf links): Gauss linking number
        (:func:`ring_links`).
    triple_points : list of dict
        Points of the named high-symmetry lines (one representative segment per name) where a band
        crosses a symmetry-enforced doublet inside the window: three bands meet, and rings of
        different planes or band pairs join there (:func:`line_triple_points`).
    """

    rings: list
    line_crossings: list
    ring_contacts: list
    berry: list
    window_khz: tuple
    rejected: dict = field(default_factory=dict)
    census: dict = field(default_factory=dict)
    junctions: list = field(default_factory=list)
    triple_points: list = field(default_factory=list)
    links: list = field(default_factory=list)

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
                "kind": r.kind, "sheet_fraction": r.info.get("sheet_fraction"), "trace_step_pi_over_a": r.trace_step,
                "radius_range_pi_over_a": r.info.get("radius_range"),
                "copies_in_zone": r.info.get("copies_in_zone"), "family": r.info.get("family"),
                "normal": r.info.get("normal"),
                "berry_phase_linking": self.berry[i].get("linking"),
                "berry_phase_unlinked": self.berry[i].get("unlinked"),
                "berry_phase_pair_linking": self.berry[i].get("pair_linking"),
                "berry_note": self.berry[i].get("note", ""),
                "k_pi_over_a": r.k_pi_over_a.tolist(), "frequency_khz": r.frequency_khz.tolist(),
            })

        def point(c: ChainPoint) -> dict:
            return {"k_pi_over_a": c.k_pi_over_a.tolist(), "frequency_khz": c.frequency_khz,
                    "gap_relative": c.gap_relative, "line": c.line, "rings": list(c.rings),
                    "band_pair": [c.lower_band, c.lower_band + 1] if c.lower_band else None, "pinned": c.pinned,
                    "distance_to_rings_pi_over_a": list(c.distance_to_rings)}

        return {"window_khz": list(self.window_khz), "degeneracy_rtol": DEGENERACY_RTOL, "rings": rings,
                "line_crossings": [point(c) for c in self.line_crossings],
                "ring_contacts": [point(c) for c in self.ring_contacts],
                "paper_ranges_khz": {"(001)": [148, 152], "(110)": [147, 157], "near (111)": None},
                "rejected": self.rejected, "census": self.census, "junctions": self.junctions,
                "triple_points": self.triple_points, "links": self.links}

    def table(self) -> str:
        """A readable table of the rings and their chain points."""
        lines = [f"nodal rings between consecutive bulk bands, window {self.window_khz[0]:g}-"
                 f"{self.window_khz[1]:g} kHz (paper: (001) 148-152 kHz, (110) 147-157 kHz, two near (111))",
                 f"{'#':>2} {'plane':<10} {'bands':<10} {'f_min':>8} {'f_max':>8} {'centre (pi/a)':<22} "
                 f"{'copies':>6} {'pts':>4} {'closed':>6} {'max gap':>8} {'kind':<13} {'Berry link/free':>15}"]
        for i, r in enumerate(self.rings):
            bands = ",".join(f"{a}-{b}" for a, b in r.band_pairs)
            c = ", ".join(f"{x:5.2f}" for x in r.centre)
            b = self.berry[i]
            lines.append(f"{i:>2} {r.plane:<10} {bands:<10} {r.frequency_range_khz[0]:8.3f} "
                         f"{r.frequency_range_khz[1]:8.3f} ({c:<18}) {r.info.get('copies_in_zone', 0):>6} "
                         f"{len(r.k_pi_over_a):>4} {'yes' if r.closed else 'arc':>6} {r.gap_relative.max():8.1e} "
                         f"{r.kind or '-':<13} {_phase_text(b.get('linking')):>7}/{_phase_text(b.get('unlinked')):<7}")
        if self.line_crossings:
            lines.append("where rings cross high-symmetry lines:")
            for c in self.line_crossings:
                k = ", ".join(f"{x:6.3f}" for x in c.k_pi_over_a)
                lines.append(f"   ring {c.rings[0]:>2} on {c.line:<10} at ({k}) pi/a, {c.frequency_khz:8.3f} kHz "
                             f"(gap {c.gap_relative:.1e})")
        if self.ring_contacts:
            lines.append("where rings touch (chain links, refined; distance of the point to each ring):")
            for c in self.ring_contacts:
                k = ", ".join(f"{x:6.3f}" for x in c.k_pi_over_a)
                dist = "/".join(f"{d:.0e}" for d in c.distance_to_rings)
                lines.append(f"   rings {c.rings[0]:>2} & {c.rings[1]:>2} bands {c.lower_band}-{c.lower_band + 1} at ({k}) "
                             f"pi/a, {c.frequency_khz:9.4f} kHz (gap {c.gap_relative:.0e}, to rings {dist}), "
                             f"on {c.line or 'no named line'}{'' if c.pinned else ' [not pinned]'}")
        if self.triple_points:
            lines.append("triple points on high-symmetry lines (a band crosses the symmetry-enforced doublet):")
        for q in self.triple_points:
            k = ", ".join(f"{x:6.3f}" for x in q["k_pi_over_a"])
            lines.append(f"   {q['line']:<10} at ({k}) pi/a, {q['frequency_khz']:9.4f} kHz, bands "
                         f"{'-'.join(str(b) for b in q['bands'])} (spread {q['spread_relative']:.0e})")
        if self.links:
            lines.append("linked rings (Hopf links: Gauss linking number of two closed rings that do not touch):")
        for q in self.links:
            c = ", ".join(f"{x:5.2f}" for x in q["copy_centre_pi_over_a"])
            lines.append(f"   rings {q['rings'][0]:>2} & {q['rings'][1]:>2} (copy centred at ({c})): linking number "
                         f"{q['linking_number']:+.3f}, closest approach {q['min_distance_pi_over_a']:.3f} pi/a")
        if self.junctions:
            lines.append("where open arcs ended (joined into closed curves there):")
        for j in self.junctions:
            k = ", ".join(f"{x:6.3f}" for x in j["k_pi_over_a"])
            into = f" -> ring {j['joined_into'][0]}" if j.get("joined_into") else " (not joined)"
            lines.append(f"   arc ends at ({k}) pi/a on {j['line']}, {j['frequency_khz']:.3f} kHz{into}: {j['what']}")
        for pair, c in self.census.get("pairs", {}).items():
            counts = ", ".join(f"{key} {value}" for key, value in c["counts"].items() if value)
            lines.append(f"census bands {pair}: {c['minima']} grid minima of the gap -> {counts}"
                         + (f"; sheet {c['sheet_khz'][0]:.2f}-{c['sheet_khz'][1]:.2f} kHz" if c.get("sheet_khz") else ""))
        return "\n".join(lines)


def _phase_text(phase) -> str:
    if phase is None:
        return "undef"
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


class _PointSet:
    """A growing set of k points with nearest-distance queries.

    Big point sets (ring images) go into a KD-tree; the many small ones added
    while seeds are tried (48 images of one point) are kept in a short list
    searched by brute force and merged into the tree only when it grows long,
    so that most queries do not rebuild the tree.
    """

    def __init__(self, merge_at: int = 20000):
        self._tree_points = np.zeros((0, 3))
        self._pending: list[NDArray] = []
        self._n_pending = 0
        self._tree = None
        self._merge_at = merge_at

    def add(self, points: NDArray) -> None:
        points = np.atleast_2d(points)
        if len(points) > 1000:
            self._tree_points = np.concatenate([self._tree_points, points])
            self._tree = None
        else:
            self._pending.append(points)
            self._n_pending += len(points)
            if self._n_pending > self._merge_at:
                self._tree_points = np.concatenate([self._tree_points, *self._pending])
                self._pending, self._n_pending, self._tree = [], 0, None

    def distance(self, k: NDArray) -> float | NDArray:
        """Distance from one point (3,) or many (n, 3) to the set (inf if empty)."""
        from scipy.spatial import cKDTree

        single = np.ndim(k) == 1
        k = np.atleast_2d(k)
        best = np.full(len(k), np.inf)
        if len(self._tree_points):
            if self._tree is None:
                self._tree = cKDTree(self._tree_points)
            best = self._tree.query(k)[0]
        if self._pending:
            pending = np.concatenate(self._pending)
            best = np.minimum(best, np.sqrt(((k[:, None, :] - pending[None]) ** 2).sum(axis=2)).min(axis=1))
        return float(best[0]) if single else best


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

    # images of known rings, of seeds already refined and of open traces: never traced twice.  One
    # KD-tree over all of them, rebuilt only when a point set is added (most seeds only query it).
    excluded = _PointSet()
    for r in (avoid or []):
        excluded.add(images(r))
    rings: list[NodalRing] = []
    rejected = {"seed_unrefined": 0, "seed_on_known_ring": 0, "open_trace": 0, "outside_window": 0,
                "unrefined_points": 0, "seed_not_isolated": 0, "symmetry_enforced": 0, "decoupled_pair": 0}
    rotations = axis_rotations()
    for normal, offset in slices:
        for seed, band in _slice_seeds(model, np.asarray(normal, float), float(offset), (lo_khz, hi_khz), spacing):
            folded = fold_to_zone(seed[None])[0]
            if excluded.distance(folded) < 2.5 * step + spacing:
                rejected["seed_on_known_ring"] += 1  # cheap test before refining: most seeds are here
                continue
            k0, _, ok = core.refine_line_point(model, seed, band)
            if not ok:
                rejected["seed_unrefined"] += 1
                continue
            folded = fold_to_zone(k0[None])[0]
            if excluded.distance(folded) < 2.5 * step:
                rejected["seed_on_known_ring"] += 1
                continue
            excluded.add(images(NodalRing("", k0[None], np.zeros(1), np.zeros(1), np.zeros(1, int), False)))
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
                excluded.add(images(NodalRing("", points, np.zeros(len(points)), np.zeros(len(points)),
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
            excluded.add(images(ring))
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
            image.info["copy_of"] = (R.tolist(), (-shift).tolist())  # copy = R k + shift
            copies.append(image)
            centres.append(c)
    return copies


def _in_plane_contact(model, ring_a: NodalRing, copy_a: NodalRing, ring_b: NodalRing, copy_b: NodalRing,
                      k0: NDArray, *, iterations: int = 30) -> NDArray | None:
    """Contact of two mirror-plane rings lying in one plane, by 2D Newton in ring a's own frame.

    Different sector pairs: the common root of ``g_a = f_e,ia - f_o,ja`` and
    ``g_b``.  The same sector pair: the two curves are branches of one zero
    set, which can only cross at a saddle of ``g_a``: Newton on ``grad g_a = 0``
    (finite-difference Hessian), accepted only if ``g_a`` vanishes there.
    Returns the contact in the copies' coordinates, or None.
    """
    if ring_a.sectors is None or ring_b.sectors is None or ring_a.plane != ring_b.plane:
        return None
    plane = MIRROR_PLANES.get(ring_a.plane)
    if plane is None or "copy_of" not in copy_a.info or "copy_of" not in copy_b.info:
        return None
    Ra, sa = (np.array(x) for x in copy_a.info["copy_of"])
    Rb, sb = (np.array(x) for x in copy_b.info["copy_of"])
    # ring b's copy seen from ring a's frame: R_a^T (R_b k_b + s_b - s_a); it must lie in a's plane
    to_a = lambda k: (k - sa) @ Ra  # noqa: E731  (R^T applied to row vectors)
    kb_in_a = to_a(copy_b.k_pi_over_a)
    offset = kb_in_a @ plane.normal
    G = nearest_translation(np.mean(offset) * plane.normal) if abs(np.mean(offset)) > 1e-9 else np.zeros(3)
    if np.max(np.abs((kb_in_a - G) @ plane.normal)) > 1e-8:
        return None
    even, odd = plane.sectors()
    (ia, ja), (ib, jb) = ring_a.sectors, ring_b.sectors
    e = np.array([plane.e1, plane.e2])
    k = to_a(np.asarray(k0, dtype=float)[None])[0]
    k = k - (k @ plane.normal) * plane.normal

    def grad(kk, i, j):
        return core.plane_crossing_gradient(model, kk, plane.e1, plane.e2, even, odd, i, j)  # (n, 2) Hz/(pi/a)

    def g(kk, i, j):
        return (core.omega2_to_hz(core.sector_eigen(model, kk, even)[0][:, i])
                - core.omega2_to_hz(core.sector_eigen(model, kk, odd)[0][:, j]))

    same = (ia, ja) == (ib, jb)
    h = 1e-5
    for _ in range(iterations):
        kk = k[None]
        if same:
            F = grad(kk, ia, ja)[0]
            plus = grad(np.array([k + h * plane.e1, k + h * plane.e2]), ia, ja)
            minus = grad(np.array([k - h * plane.e1, k - h * plane.e2]), ia, ja)
            J = ((plus - minus) / (2 * h)).T  # Hessian, rows: d/de1, d/de2
        else:
            F = np.array([g(kk, ia, ja)[0], g(kk, ib, jb)[0]])
            J = np.stack([grad(kk, ia, ja)[0], grad(kk, ib, jb)[0]])
        try:
            step = -np.linalg.solve(J, F)
        except np.linalg.LinAlgError:
            return None
        length = np.linalg.norm(step)
        if length > 0.02:
            step *= 0.02 / length
        k = k + step @ e
        if length < 1e-13:
            break
        if np.linalg.norm(k - to_a(np.asarray(k0, dtype=float)[None])[0]) > 0.05:
            return None  # left the neighbourhood: no crossing of the two curves here
    if abs(g(k[None], ia, ja)[0]) > 1e-6 * abs(core.omega2_to_hz(core.sector_eigen(model, k[None], even)[0][0, ia])):
        return None
    return k @ Ra.T + sa


def _refine_on_segment(model, start, end, t0, dt, lower_band) -> tuple[NDArray, float, float]:
    """Fallback: the degeneracy of bands n, n+1 on a segment near t0 by bounded minimisation of the gap."""
    from scipy.optimize import minimize_scalar

    d = end - start

    def gap(t):
        return float(core.relative_gap(model, (start + t * d)[None], np.array([lower_band]))[0][0])

    res = minimize_scalar(gap, bounds=(max(0.0, t0 - dt), min(1.0, t0 + dt)), method="bounded",
                          options={"xatol": 1e-13})
    k = start + res.x * d
    g, f = core.relative_gap(model, k[None], np.array([lower_band]))
    return k, float(g[0]), float(f[0]) / KHZ


def _refine_on_segments(model, start: NDArray, end: NDArray, t0: NDArray, lower_band: NDArray):
    """Crossings of bands n, n+1 on segments (batched Newton on the signed two-band difference).

    On a high-symmetry line the two bands carry different irreducible
    representations and do not couple, so the signed difference of
    :func:`_nodal_core.crossing_on_rays` applies.  Points where Newton does not
    converge inside the segment fall back to bounded minimisation.

    Returns
    -------
    k : ndarray, shape=(n, 3)
    gap : ndarray, shape=(n,)
    frequency_khz : ndarray, shape=(n,)
    """
    if not len(start):
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    d = end - start
    t, k, ok = core.crossing_on_rays(model, start, d, t0, lower_band, reference_offset=0.01 / np.linalg.norm(d, axis=1),
                                     max_step=0.02)
    ok &= (t >= -1e-9) & (t <= 1 + 1e-9) & (np.abs(t - t0) < 0.2)
    gap, f = core.relative_gap(model, k, lower_band)
    f = f / KHZ
    for i in np.flatnonzero(~ok):
        k[i], gap[i], f[i] = _refine_on_segment(model, start[i], end[i], t0[i], 0.05, int(lower_band[i]))
    return k, gap, f


def _line_crossings(model, rings, rtol) -> list[ChainPoint]:
    """Where each ring crosses a named high-symmetry line, refined on the line (one entry per crossing)."""
    start, end, labels = high_symmetry_segments()
    candidates = []  # (ring, segment, t0, lower band, distance)
    for index, ring in enumerate(rings):
        folded = fold_to_zone(ring.k_pi_over_a)
        dist, t = distance_to_segments(folded, start, end)
        step = max(ring.trace_step, 1e-3)
        near_point, near_seg = np.nonzero(dist < 1.5 * step)
        for p, sg in zip(near_point, near_seg):
            candidates.append((index, sg, t[p, sg], int(ring.lower_band[p]) - 1, dist[p, sg], step))
    if not candidates:
        return []
    ring_i, seg, t0, band, dist, step = (np.array(c) for c in zip(*candidates))
    seg, band, ring_i = seg.astype(int), band.astype(int), ring_i.astype(int)
    # one refinement per (ring, segment, band) and run of nearby points (gaps < 3 steps along the
    # segment): keep the closest point of each run
    along = t0 * np.linalg.norm(end[seg] - start[seg], axis=1)
    order = np.lexsort((along, band, seg, ring_i))
    key = np.stack([ring_i, seg, band], axis=1)[order]
    new_run = np.ones(len(order), dtype=bool)
    new_run[1:] = np.any(key[1:] != key[:-1], axis=1) | (np.diff(along[order]) > 3 * step[order][1:])
    run_id = np.cumsum(new_run) - 1
    best = {}
    for r_id, o in zip(run_id, order):
        if r_id not in best or dist[o] < dist[best[r_id]]:
            best[r_id] = o
    keep = np.array(sorted(best.values()))
    k, gap, f = _refine_on_segments(model, start[seg[keep]], end[seg[keep]], t0[keep], band[keep])
    # on a rotation axis the pair may be the doublet, degenerate along the whole line: not a crossing
    enforced = core.symmetry_enforced(model, k, band[keep], *axis_rotations())
    out, seen = [], []
    for j, o in enumerate(keep):
        if gap[j] > rtol or enforced[j]:
            continue
        if any(np.linalg.norm(k[j] - q) < 3 * step[o] and r == ring_i[o] for q, r in seen):
            continue
        seen.append((k[j], ring_i[o]))
        out.append(ChainPoint(k[j], float(f[j]), float(gap[j]), labels[seg[o]], (int(ring_i[o]),),
                              lower_band=int(band[o]) + 1))
    return out


def _distance_to_polyline(points: NDArray, curve: NDArray, closed: bool) -> NDArray:
    """Distance of each point (m, 3) to a polyline (n, 3), shape=(m,)."""
    a = curve
    b = np.roll(curve, -1, axis=0) if closed else curve[1:]
    a = a if closed else curve[:-1]
    if not len(a):
        return np.linalg.norm(points - curve[0], axis=1)
    d = b - a
    t = np.einsum("mni,ni->mn", points[:, None, :] - a[None], d) / np.maximum(np.einsum("ni,ni->n", d, d), 1e-300)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * d[None]
    return np.linalg.norm(points[:, None, :] - foot, axis=2).min(axis=1)


def _closest_approach(ring_a: NodalRing, i: int, ring_b: NodalRing, j: int, reach: int = 3) -> NDArray:
    """Midpoint of the closest approach of two polylines near their vertices i and j, shape=(3,).

    Segment-to-segment closest points over the ``reach`` segments on each side:
    a far better start for the contact refinement than the midpoint of two
    vertices (which can be half a trace step off).
    """
    def segments(ring, c):
        k = ring.k_pi_over_a
        n = len(k)
        idx = np.arange(c - reach, c + reach)
        if ring.closed and not np.any(ring.winding):
            idx = idx % n
        else:
            idx = idx[(idx >= 0) & (idx + 1 < n)]
        return k[idx], k[(idx + 1) % n]

    p0, p1 = segments(ring_a, i)
    q0, q1 = segments(ring_b, j)
    if not len(p0) or not len(q0):
        return 0.5 * (ring_a.k_pi_over_a[i] + ring_b.k_pi_over_a[j])
    u, v = p1 - p0, q1 - q0  # (m, 3), (l, 3)
    w0 = p0[:, None, :] - q0[None, :, :]
    uu, vv = np.einsum("mi,mi->m", u, u)[:, None], np.einsum("li,li->l", v, v)[None, :]
    uv = u @ v.T
    wu, wv = np.einsum("mli,mi->ml", w0, u), np.einsum("mli,li->ml", w0, v)
    den = uu * vv - uv**2
    s = np.clip(np.where(den > 1e-300, (uv * wv - vv * wu) / np.where(den > 1e-300, den, 1.0), 0.0), 0.0, 1.0)
    t = np.clip((wv + s * uv) / np.maximum(vv, 1e-300), 0.0, 1.0)
    s = np.clip((t * uv - wu) / np.maximum(uu, 1e-300), 0.0, 1.0)  # re-project after clipping t
    pa = p0[:, None, :] + s[..., None] * u[:, None, :]
    pb = q0[None, :, :] + t[..., None] * v[None, :, :]
    d = np.linalg.norm(pa - pb, axis=2)
    a, b = np.unravel_index(np.argmin(d), d.shape)
    return 0.5 * (pa[a, b] + pb[a, b])


def _ring_contacts(model, rings, rtol, copies=None, window_khz=None) -> tuple[list[ChainPoint], dict]:
    """Refined points where two rings (or two O_h copies of one ring) of the same band pair meet.

    Candidates are the closest point pairs of two copies that come within two
    trace steps.  On a named high-symmetry line (where two mirror planes, and
    so two rings, meet) the contact is refined by Newton on the line;
    elsewhere by the batched minimum-norm Newton of the pair.  A refined point
    is a contact only if it is degenerate to ``rtol`` and lies within the trace
    step of *both* rings; near misses are counted, not reported.  One contact
    per O_h class and ring pair.

    Returns
    -------
    contacts : list of ChainPoint
    rejected : dict
    """
    from scipy.spatial import cKDTree

    copies = [ring_copies(r) for r in rings] if copies is None else copies
    start, end, labels = high_symmetry_segments()
    rejected = {"near_miss": 0, "different_band_pair": 0, "unrefined": 0, "symmetry_enforced": 0, "outside_window": 0,
                "closest_miss_pi_over_a": None}
    candidates = []  # (a, ia, b, ib, k_mid, band)
    for a in range(len(rings)):
        for b in range(a, len(rings)):
            tol = 2.0 * max(rings[a].trace_step, rings[b].trace_step)
            for ia, ca in enumerate(copies[a]):
                tree = cKDTree(ca.k_pi_over_a)
                for ib, cb in enumerate(copies[b]):
                    if a == b and ib <= ia:
                        continue
                    dist, idx = tree.query(cb.k_pi_over_a, distance_upper_bound=tol)
                    close = np.flatnonzero(np.isfinite(dist))
                    if not len(close):
                        continue
                    for run in np.split(close, np.flatnonzero(np.diff(close) > 1) + 1):
                        m = run[np.argmin(dist[run])]
                        if cb.lower_band[m] != ca.lower_band[idx[m]]:
                            rejected["different_band_pair"] += 1  # a triple point, not a same-pair link
                            continue
                        candidates.append((a, ia, b, ib, _closest_approach(ca, idx[m], cb, m),
                                           int(cb.lower_band[m]) - 1))
    if not candidates:
        return [], rejected
    # symmetric copies of one contact give the same refined point: refine one candidate per O_h class
    seen_class, unique = set(), []
    for c in candidates:
        canonical = tuple(np.round(np.sort(np.abs(fold_to_zone(c[4][None])[0])), 2))
        key = (c[0], c[2], c[5], canonical)
        if key not in seen_class:
            seen_class.add(key)
            unique.append(c)
    candidates = unique
    mids = np.array([c[4] for c in candidates])
    bands = np.array([c[5] for c in candidates])
    folded = fold_to_zone(mids)
    shift = mids - folded
    d_seg, t_seg = distance_to_segments(folded, start, end)
    seg = np.argmin(d_seg, axis=1)
    rows = np.arange(len(mids))
    on_line = d_seg[rows, seg] < 0.03
    k = mids.copy()
    if on_line.any():
        kl, _, _ = _refine_on_segments(model, start[seg[on_line]], end[seg[on_line]], t_seg[rows[on_line], seg[on_line]],
                                       bands[on_line])
        k[on_line] = kl + shift[on_line]
    if (~on_line).any():
        k[~on_line], _ = core.refine_degenerate_points(model, mids[~on_line], bands[~on_line])
        for j in np.flatnonzero(~on_line):  # two rings of one mirror plane: pin the crossing by a 2D root
            a, ia, b, ib = candidates[j][:4]
            ra, rb = copies[a][ia], copies[b][ib]
            if max(_distance_to_polyline(k[j][None], ra.k_pi_over_a, ra.closed)[0],
                   _distance_to_polyline(k[j][None], rb.k_pi_over_a, rb.closed)[0]) <= PINNED_DISTANCE:
                continue  # already on both curves
            pinned = _in_plane_contact(model, rings[a], ra, rings[b], rb, mids[j])
            if pinned is not None and np.linalg.norm(pinned - mids[j]) < 0.05:
                k[j] = pinned
    gap, f = core.relative_gap(model, k, bands)
    enforced = core.symmetry_enforced(model, k, bands, *axis_rotations())
    found, classes = [], []
    misses = []
    for j, (a, ia, b, ib, _, band) in enumerate(candidates):
        if not gap[j] <= rtol:
            rejected["unrefined"] += 1
            continue
        if enforced[j]:
            rejected["symmetry_enforced"] += 1  # the doublet of a rotation axis, degenerate all along it
            continue
        if window_khz is not None and not window_khz[0] <= f[j] / KHZ <= window_khz[1]:
            rejected["outside_window"] += 1
            continue
        ra, rb = copies[a][ia], copies[b][ib]
        da = float(_distance_to_polyline(k[j][None], ra.k_pi_over_a, ra.closed)[0])
        db = float(_distance_to_polyline(k[j][None], rb.k_pi_over_a, rb.closed)[0])
        # a point of both refined curves is within a chord's sagitta of each polyline: half a step is generous
        if da > 0.5 * ra.trace_step or db > 0.5 * rb.trace_step:
            rejected["near_miss"] += 1
            misses.append(max(da, db))
            continue
        canonical = np.sort(np.abs(fold_to_zone(k[j][None])[0]))
        if any(np.linalg.norm(canonical - c) < 1e-4 and pair == (a, b) for c, pair in classes):
            continue
        classes.append((canonical, (a, b)))
        line = ""
        if on_line[j]:  # name the line through the refined point itself (folding may change the copy)
            d_final, _ = distance_to_segments(fold_to_zone(k[j][None]), start, end)
            s_final = int(np.argmin(d_final[0]))
            line = labels[s_final] if d_final[0, s_final] < 1e-6 else ""
        found.append(ChainPoint(k[j], float(f[j]) / KHZ, float(gap[j]), line, (a, b), (da, db), band + 1,
                                max(da, db) <= PINNED_DISTANCE))
    if misses:
        rejected["closest_miss_pi_over_a"] = float(min(misses))
    return found, rejected


def ring_berry_phases(model: GranularModel, ring: NodalRing, *, radii=(0.01, 0.003, 0.001),
                      n_points: int = 256, min_gap: float = 1e-8) -> dict:
    """Berry phase of the lower band on a small loop linking the ring, and on a loop beside it.

    The linking loop is a circle around the ring point where the pair is most
    isolated from the other bands, in the plane orthogonal to the ring; the
    unlinked loop is the same circle moved by 4 radii away from the ring,
    within that plane.  Radii are tried from large to small until no band
    degeneracy of the loop's band lies on or crosses the loop (relative gap >
    min_gap and no collapse of neighbouring overlaps), which would make the
    phase undefined.  A ring that lies on a nodal sheet has the sheet through
    every small loop around it: its one-band phase is undefined (``None``) at
    every radius, which is reported, not hidden.

    Returns
    -------
    dict
        ``linking``, ``unlinked`` (0.0 or pi, or None if undefined at every radius),
        ``pair_linking`` (the two-band group on the linking loop: 0 expected, None if undefined),
        ``point``, ``band`` (1-based), ``radius``, ``min_gap_relative``, ``note``.
    """
    k = ring.k_pi_over_a
    f_all = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k)))
    n = ring.lower_band - 1
    rows = np.arange(len(k))
    below = np.where(n > 0, f_all[rows, n] - f_all[rows, np.maximum(n - 1, 0)], np.inf)
    above = np.where(n + 2 < 6, f_all[rows, np.minimum(n + 2, 5)] - f_all[rows, n + 1], np.inf)
    isolation = np.minimum(below, above)
    # among well-isolated points, the one whose degeneracy cone is the least anisotropic: where the
    # pair's coupling is weak in one direction the gap on a small loop nearly closes there
    ratio = core.coupling_ratio(model, k, n)
    p = int(np.argmax(np.where(isolation >= 0.5 * isolation.max(), ratio, -1.0)))
    tangent = ring.tangents()[p]
    band = int(n[p])
    result = {"linking": None, "unlinked": None, "pair_linking": None, "point": k[p].tolist(), "band": band + 1,
              "radius": None, "min_gap_relative": 0.0,
              "note": "undefined: a degeneracy of the band crosses every linking loop tried (radii "
                      + ", ".join(f"{r:g}" for r in radii) + " pi/a)"
                      + (", the nodal sheet that contains the ring" if ring.kind == "sheet section" else "")}
    def phase(radius, offset, bands):
        # a collapsed overlap is either a crossing on the loop (stays collapsed) or a fast rotation of
        # the state near an anisotropic cone (resolved by a finer loop): refine the loop to tell
        for refine in (1, 4, 16):
            loop = core.circle(k[p], tangent, radius, n_points * refine, offset=offset)
            value, gap = core.berry_phase(model, loop, bands)
            if gap > min_gap:
                break
        return value, gap

    for radius in radii:
        first = core.circle(k[p], tangent, radius, 4)[0]
        side = np.cross(np.cross(tangent, first - k[p]), tangent)
        side /= np.linalg.norm(side)
        phase_link, gap_link = phase(radius, None, [band])
        phase_free, gap_free = phase(radius, 4 * radius * side, [band])
        phase_pair, gap_pair = phase(radius, None, [band, band + 1])
        if result["pair_linking"] is None and gap_pair > min_gap:
            result["pair_linking"] = phase_pair
        if min(gap_link, gap_free) > min_gap:
            result = {"linking": phase_link, "unlinked": phase_free,
                      "pair_linking": phase_pair if gap_pair > min_gap else None, "point": k[p].tolist(),
                      "band": band + 1, "radius": radius, "min_gap_relative": float(min(gap_link, gap_free)),
                      "note": ""}
            if phase_free == 0.0:  # a larger side loop can link a neighbouring line: shrink it then
                return result
    return result


# --------------------------------------------------------------------------- the (111) zone face
#: L in pi/a: the centre of the hexagonal (111) zone face.
L_POINT = np.array([1.0, 1.0, 1.0])


def _face_frame() -> tuple[NDArray, NDArray, NDArray]:
    normal = L_POINT / np.linalg.norm(L_POINT)
    e1 = np.array([1.0, -1.0, 0.0]) / _S2
    return normal, e1, np.cross(normal, e1)


def find_face_sections(model: GranularModel, window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ, *,
                       n_angles: int = 256, radial_step: float = 0.005, threshold_khz: float = 0.1,
                       rtol: float = DEGENERACY_RTOL) -> tuple[list, dict]:
    """Closed curves where a nodal sheet cuts the hexagonal (111) zone face around L.

    Where two bands do not couple (``coupling_ratio`` ~ 1e-10) they are
    degenerate on a surface, and a plane cuts that surface along a curve.
    The face through L, normal to [111], is mapped onto itself by ``k -> 2L - k``
    (inversion and a reciprocal-lattice translation), the natural section of a
    sheet wrapped around the Γ–L axis.  Along ``n_angles`` rays from L in the
    face the gap of each consecutive pair is sampled every ``radial_step``
    (pi/a) out to the hexagon's edge; grid minima below ``threshold_khz`` are
    refined by Newton on the signed two-band difference
    (:func:`_nodal_core.crossing_on_rays`).  A pair whose crossing is found on
    every ray, once per ray, on a sheet, gives one ordered closed ring.

    Returns
    -------
    rings : list of NodalRing
        ``plane="(111) face"``, ``kind="sheet section"``, ``info["radius_range"]`` around L.
    rejected : dict
    """
    lo_khz, hi_khz = check_window("window_khz", window_khz)
    normal, e1, e2 = _face_frame()
    angles = 2 * np.pi * np.arange(n_angles) / n_angles
    directions = np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
    radii = np.arange(radial_step, np.sqrt(2.0), radial_step)
    k = L_POINT + radii[None, :, None] * directions[:, None, :]
    inside = in_zone(k.reshape(-1, 3), 1e-9).reshape(k.shape[:2])
    f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k.reshape(-1, 3)))).reshape(*k.shape[:2], 6) / KHZ
    rejected = {"not_on_every_ray": 0, "several_per_ray": 0, "unrefined": 0, "not_a_sheet": 0, "outside_window": 0}
    rings = []
    for band in range(5):
        gap = np.where(inside, f[..., band + 1] - f[..., band], np.inf)
        mid = 0.5 * (f[..., band + 1] + f[..., band])
        is_min = ((gap[:, 1:-1] < gap[:, :-2]) & (gap[:, 1:-1] <= gap[:, 2:]) & (gap[:, 1:-1] < threshold_khz)
                  & (mid[:, 1:-1] >= lo_khz - 1) & (mid[:, 1:-1] <= hi_khz + 1))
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
        if np.any(core.coupling_ratio(model, kk, np.full(n_angles, band)) > core.SHEET_RATIO):
            rejected["not_a_sheet"] += 1  # a ray meets an isolated line only by accident
            continue
        f_khz = f_hz / KHZ
        if not np.any((f_khz >= lo_khz) & (f_khz <= hi_khz)):
            rejected["outside_window"] += 1
            continue
        rings.append(NodalRing("(111) face", kk, f_khz, gaps, np.full(n_angles, band + 1), True, None,
                               {"kind": "sheet section", "sheet_fraction": 1.0, "normal": normal.tolist(),
                                "radius_range": [float(t.min()), float(t.max())], "about": "L"}))
    return rings, rejected


# --------------------------------------------------------------------------- completeness census
def degeneracy_census(model: GranularModel, rings, window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ, *,
                      spacing: float = 0.02, threshold_khz: float = 0.3) -> dict:
    """Every grid minimum of every consecutive gap in the zone, refined and accounted for.

    A cubic grid of ``spacing`` (pi/a) covers the irreducible wedge
    ``0 <= k_z <= k_y <= k_x``, ``k_x + k_y + k_z <= 3`` (one cell of margin;
    an irrational offset keeps nodes off the symmetry lines).  Every local
    minimum (26 neighbours) of ``f_{n+1} - f_n`` below ``threshold_khz`` with
    the pair in the window is refined by batched minimum-norm Newton
    (:func:`_nodal_core.refine_degenerate_points`) and classified: on a
    reported ring (an O_h copy within 3 grid cells), on a nodal sheet
    (``coupling_ratio < SHEET_RATIO``), on a symmetry-enforced line (2D irrep),
    not refined, or a *new line* (listed: none means the ring search missed
    nothing a grid of this spacing sees).

    Returns
    -------
    dict
        ``spacing``, ``pairs``: ``{"n-(n+1)": {"minima", "counts", "min_gap_khz", "sheet_khz",
        "new_points"}}``.
    """
    lo_khz, hi_khz = check_window("window_khz", window_khz)
    x = np.arange(-spacing, 2.0 + 2 * spacing, spacing) + 0.1234567 * spacing
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    margin = 1.5 * spacing
    wedge = (Z <= Y + margin) & (Y <= X + margin) & (X + Y + Z <= 3 + margin) & (Z >= -margin) & (X <= 2 + margin)
    k_all = np.stack([X, Y, Z], axis=-1)
    f = np.full(X.shape + (6,), np.nan)
    f[wedge] = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k_all[wedge]))) / KHZ
    inner_wedge = (Z <= Y) & (Y <= X) & (X + Y + Z <= 3) & (Z >= 0) & (X <= 2)
    ops = point_group()
    known = _PointSet()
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
        is_min = in_window & (gap < threshold_khz)
        core_gap = gap[1:-1, 1:-1, 1:-1]
        local = np.ones_like(core_gap, dtype=bool)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for dk in (-1, 0, 1):
                    if di or dj or dk:
                        local &= core_gap <= gap[1 + di:gap.shape[0] - 1 + di, 1 + dj:gap.shape[1] - 1 + dj,
                                                 1 + dk:gap.shape[2] - 1 + dk]
        is_min[1:-1, 1:-1, 1:-1] &= local
        is_min[[0, -1]] = False
        is_min[:, [0, -1]] = False
        is_min[:, :, [0, -1]] = False
        seeds = k_all[is_min]
        counts = {"on_reported_ring": 0, "sheet": 0, "symmetry_enforced": 0, "unrefined": 0, "new_line": 0}
        entry = {"minima": int(len(seeds)), "min_gap_khz": float(gap[in_window].min()), "counts": counts,
                 "sheet_khz": None, "new_points": []}
        if len(seeds):
            bands = np.full(len(seeds), band)
            k, ok = core.refine_degenerate_points(model, seeds, bands)
            g, f_hz = core.relative_gap(model, k, bands)
            ok &= (np.linalg.norm(k - seeds, axis=1) < 3 * spacing) & (g <= DEGENERACY_RTOL)
            counts["unrefined"] = int((~ok).sum())
            k, f_khz = k[ok], f_hz[ok] / KHZ
            enforced = core.symmetry_enforced(model, k, np.full(len(k), band), *rotations) if len(k) else np.zeros(0, bool)
            sheet = ~enforced & (core.coupling_ratio(model, k, np.full(len(k), band)) < core.SHEET_RATIO)
            on_ring = ~enforced & ~sheet & (np.atleast_1d(known.distance(fold_to_zone(k))) < 3 * spacing)
            new = ~enforced & ~sheet & ~on_ring
            counts.update(symmetry_enforced=int(enforced.sum()), sheet=int(sheet.sum()), on_reported_ring=int(on_ring.sum()),
                          new_line=int(new.sum()))
            if sheet.any():
                entry["sheet_khz"] = [float(f_khz[sheet].min()), float(f_khz[sheet].max())]
            entry["new_points"] = [{"k_pi_over_a": kk.tolist(), "frequency_khz": float(ff)} for kk, ff in zip(k[new], f_khz[new])]
        out["pairs"][f"{band + 1}-{band + 2}"] = entry
    return out


# --------------------------------------------------------------------------- where arcs end
def _triple_points(model, a: NDArray, b: NDArray, n_grid: int = 401) -> list[float]:
    """Parameters t in [0, 1] of the segment a->b where a band crosses a symmetry-enforced doublet.

    The doublet's position in the sorted spectrum (bands degenerate to 1e-9)
    changes exactly there; each change between grid points is bisected to 1e-13.
    """
    def doublets(t):
        f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, (a[None] + np.atleast_1d(t)[:, None] * (b - a)))))
        return np.diff(f, axis=1) / np.maximum(np.abs(f[:, :-1]), 1.0) < 1e-9

    t = np.linspace(0.0, 1.0, n_grid)
    pattern = doublets(t)
    out = []
    for m in np.flatnonzero(np.any(pattern[1:] != pattern[:-1], axis=1)):
        lo, hi, p_lo = t[m], t[m + 1], pattern[m]
        if not p_lo.any() and not pattern[m + 1].any():
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if np.array_equal(doublets(mid)[0], p_lo):
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-13:
                break
        out.append(0.5 * (lo + hi))
    return out


def line_triple_points(model: GranularModel, window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ) -> list[dict]:
    """Triple degeneracies on one representative segment of every named high-symmetry line.

    Returns
    -------
    list of dict
        ``line``, ``k_pi_over_a``, ``frequency_khz``, ``bands`` (1-based, the three that meet),
        ``spread_relative`` (``(f_max - f_min)/f_min`` of the three).
    """
    start, end, labels = high_symmetry_segments()
    out = []
    for label in dict.fromkeys(labels):
        s = labels.index(label)
        for t in _triple_points(model, start[s], end[s]):
            k = start[s] + t * (end[s] - start[s])
            f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k[None])[0])) / KHZ
            spread = np.array([(f[j + 2] - f[j]) / max(abs(f[j]), 1e-300) for j in range(4)])
            j = int(np.argmin(spread))
            # pattern changes at a segment's end (a zone point with its own degeneracies) are not triple points
            if spread[j] <= DEGENERACY_RTOL and 1e-9 < t < 1 - 1e-9 and window_khz[0] <= f[j + 1] <= window_khz[1]:
                out.append({"line": label, "k_pi_over_a": k.tolist(), "frequency_khz": float(f[j + 1]),
                            "bands": [j + 1, j + 2, j + 3], "spread_relative": float(spread[j])})
    return out


def arc_junctions(model: GranularModel, rings, *, reach: float = 0.08) -> list[dict]:
    """Where the open arcs of the mirror planes end, and why they do not close there.

    An arc is cut where its points become symmetry-enforced (a 2D irrep on a
    rotation axis).  On Γ–L the transverse doublet E is bands 4-5 below a
    triple point and bands 3-4 above it, where the A band crosses it (t = 0.765,
    143.05 kHz for the paper's parameters): an accidental line arriving there
    changes its band pair (4-5 <-> 3-4).  Near L the arcs meet the zone face
    (their continuation is the folded copy through -L).  Each end is matched
    to the nearest named high-symmetry line; a triple point of that line within
    ``reach`` (pi/a) is refined by bisection on the position of the doublet in
    the sorted spectrum.

    Returns
    -------
    list of dict
        ``arcs`` (ring indices ending there), ``k_pi_over_a``, ``frequency_khz``, ``line``, ``what``.
    """
    start, end, labels = high_symmetry_segments()
    junctions: list[dict] = []
    triples: dict[int, list[float]] = {}
    for i, r in enumerate(rings):
        if r.closed or len(r.k_pi_over_a) < 2:
            continue
        for k, f_end in ((r.k_pi_over_a[0], r.frequency_khz[0]), (r.k_pi_over_a[-1], r.frequency_khz[-1])):
            kf = fold_to_zone(k[None])[0]
            d, t = distance_to_segments(kf[None], start, end)
            s = int(np.argmin(d[0]))
            if d[0, s] > reach:
                continue
            a, b = start[s], end[s]
            foot = a + t[0, s] * (b - a)
            if s not in triples:
                triples[s] = _triple_points(model, a, b)
            near = [a + x * (b - a) for x in triples[s] if np.linalg.norm(a + x * (b - a) - foot) < reach]
            if near:
                point = min(near, key=lambda p: np.linalg.norm(p - foot))
                what = "triple point (a band crosses the symmetry-enforced doublet): the line changes band pair"
            elif np.linalg.norm(b - foot) < reach and np.linalg.norm(b) > 1e-9:
                point, what = b, "zone-face point: the arc leaves the zone; it continues as the copy folded through -k"
            else:
                point, what = foot, "cut where its points became symmetry-enforced"
            point = point + (k - kf)
            f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, point[None])[0])) / KHZ
            folded = fold_to_zone(point[None])[0]
            same = [q for q in junctions if np.linalg.norm(q["_folded"] - folded) < 1e-6]
            if same:
                if i not in same[0]["arcs"]:
                    same[0]["arcs"].append(i)
                continue
            junctions.append({"arcs": [i], "k_pi_over_a": point.tolist(), "frequency_khz": float(f[np.argmin(np.abs(f - f_end))]),
                              "line": labels[s], "what": what, "distance_from_arc_end": float(np.linalg.norm(point - k)),
                              "_folded": folded})
    for q in junctions:
        q.pop("_folded")
    return junctions


def _same_mod_lattice(p: NDArray, q: NDArray, tol: float = 1e-6) -> NDArray | None:
    """The reciprocal-lattice vector G with p = q + G (None if there is none)."""
    G = nearest_translation(p - q)
    return G if np.linalg.norm(p - q - G) < tol else None


def join_arcs(rings, junctions) -> tuple[list[NodalRing], list[list[int]]]:
    """Closed curves made of open arcs that meet at junctions (triple points, zone-face points).

    Each junction joins exactly two arc ends (modulo reciprocal-lattice vectors);
    walking arc -> junction -> the other arc until the first arc comes back
    gives one ordered closed curve.  Each arc is translated by the
    reciprocal-lattice vector that makes it continue where the previous one
    ended, so the curve is continuous in the extended zone; its net
    translation ``info["winding_G"]`` is non-zero for a curve that closes only
    after crossing the zone face (it is closed on the zone's torus).  The
    junction points are inserted (they are degenerate: a triple point, or the
    zone-face point).

    Returns
    -------
    joined : list of NodalRing
        ``closed=True``, ``lower_band`` varies along the curve where it changes band pair.
    members : list of list of int
        The arcs (ring indices) of each joined curve, in order.
    """
    ends = {}  # (arc, 0|1) -> junction index
    for j, q in enumerate(junctions):
        for arc in q["arcs"]:
            r = rings[arc]
            kq = np.asarray(q["k_pi_over_a"])
            for side, k in ((0, r.k_pi_over_a[0]), (1, r.k_pi_over_a[-1])):
                G = nearest_translation(kq - k)
                if np.linalg.norm(kq - G - k) < 0.12:
                    ends.setdefault((arc, side), j)
    at_junction: dict[int, list] = {}
    for (arc, side), j in ends.items():
        at_junction.setdefault(j, []).append((arc, side))
    joined, members, used = [], [], set()
    for first in sorted({a for a, _ in ends}):
        if first in used or (first, 0) not in ends or (first, 1) not in ends:
            continue
        order, pieces, bands, freqs, gaps = [], [], [], [], []
        arc, side, shift = first, 0, np.zeros(3)  # enter the first arc at its start
        ok = False
        while True:
            r = rings[arc]
            idx = slice(None) if side == 0 else slice(None, None, -1)
            pts = r.k_pi_over_a[idx] + shift
            order.append(arc)
            pieces.append(pts)
            bands.append(r.lower_band[idx])
            freqs.append(r.frequency_khz[idx])
            gaps.append(r.gap_relative[idx])
            exit_side = 1 - side
            j = ends.get((arc, exit_side))
            if j is None:
                break
            q = junctions[j]
            kq = np.asarray(q["k_pi_over_a"])
            kq = kq + nearest_translation(pts[-1] - kq)  # the junction next to where this arc ends
            nxt = [(a, sd) for a, sd in at_junction[j] if (a, sd) != (arc, exit_side)]
            if len(nxt) != 1:
                break
            arc, side = nxt[0]
            pieces.append(kq[None])
            f_j = float(q["frequency_khz"])
            bands.append(np.array([bands[-1][-1]]))
            freqs.append(np.array([f_j]))
            gaps.append(np.array([0.0]))
            start = rings[arc].k_pi_over_a[0 if side == 0 else -1]
            shift = nearest_translation(kq - start)
            if arc == first:
                ok = side == 0
                break
            if arc in order:
                break
        if not ok:
            continue
        used.update(order)
        k = np.concatenate(pieces)
        winding = nearest_translation(k[-1] - rings[first].k_pi_over_a[0]) if len(k) else np.zeros(3)
        joined.append(NodalRing(rings[first].plane, k, np.concatenate(freqs), np.concatenate(gaps),
                                np.concatenate(bands), True, None,
                                {"joined_from": order, "winding_G": winding.tolist(), "kind": "mixed"}))
        members.append(order)
    return joined, members


def _gauss_linking(a: NDArray, b: NDArray) -> float:
    """Gauss linking integral of two closed polylines (n, 3), (m, 3), midpoint rule."""
    ma, da = 0.5 * (a + np.roll(a, -1, axis=0)), np.roll(a, -1, axis=0) - a
    mb, db = 0.5 * (b + np.roll(b, -1, axis=0)), np.roll(b, -1, axis=0) - b
    r = ma[:, None, :] - mb[None, :, :]
    triple = np.einsum("ijk,ijk->ij", r, np.cross(da[:, None, :], db[None, :, :]))
    return float((triple / np.linalg.norm(r, axis=2) ** 3).sum() / (4 * np.pi))


def ring_links(rings, copies=None, *, clearance_steps: float = 2.0) -> list[dict]:
    """Closed rings linked with a symmetry copy of another (or the same) ring without touching it.

    For every pair of closed rings (zero winding), ring a against every O_h
    copy of ring b, also translated by nearby reciprocal-lattice vectors,
    whose bounding boxes overlap: the Gauss linking number.  Pairs closer than
    ``clearance_steps`` trace steps touch or nearly touch (chain links, where
    the midpoint rule is not accurate) and are skipped.  One entry per ring
    pair and distinct linking number.

    Returns
    -------
    list of dict
        ``rings``, ``linking_number`` (within 1e-2 of an integer when resolved), ``min_distance_pi_over_a``,
        ``copy_centre_pi_over_a`` (of the linked copy of ring b), ``copies_linked`` (how many copies link).
    """
    from ._nodal_symmetry import _G

    copies = [ring_copies(r) for r in rings] if copies is None else copies
    closed = [i for i, r in enumerate(rings) if r.closed and not np.any(r.winding)]
    shifts = _G[np.linalg.norm(_G, axis=1) < 4.5]
    out: dict[tuple, dict] = {}
    for ia in closed:
        A = rings[ia].k_pi_over_a
        lo, hi = A.min(axis=0), A.max(axis=0)
        for ib in closed:
            if ib < ia:
                continue
            clearance = clearance_steps * max(rings[ia].trace_step, rings[ib].trace_step)
            for cb in copies[ib]:
                for G in shifts:
                    B = cb.k_pi_over_a + G
                    if np.any(B.max(axis=0) < lo) or np.any(B.min(axis=0) > hi):
                        continue
                    if ia == ib and len(B) == len(A) and np.allclose(B, A):
                        continue
                    d = float(np.min(np.linalg.norm(A[:, None] - B[None], axis=2)))
                    if d < clearance:
                        continue
                    number = _gauss_linking(A, B)
                    if abs(number) < 0.5:
                        continue
                    key = (ia, ib, int(round(abs(number))))
                    if key in out:
                        out[key]["copies_linked"] += 1
                        continue
                    out[key] = {"rings": [ia, ib], "linking_number": number, "min_distance_pi_over_a": d,
                                "copy_centre_pi_over_a": (cb.centre + G).tolist(), "copies_linked": 1}
    return list(out.values())


def classify_ring(model: GranularModel, ring: NodalRing) -> None:
    """Set ``ring.info["kind"]`` and ``["sheet_fraction"]``: line or sheet, from the first-order coupling of the
    pair at every point (:func:`_nodal_core.coupling_ratio`; see :class:`NodalRing`)."""
    ratio = core.coupling_ratio(model, ring.k_pi_over_a, ring.lower_band - 1)
    fraction = float(np.mean(ratio < core.SHEET_RATIO))
    ring.info["sheet_fraction"] = fraction
    ring.info["kind"] = "line" if fraction == 0.0 else ("sheet section" if fraction == 1.0 else "mixed")


def find_nodal_rings(model: GranularModel | None = None, window_khz: tuple[float, float] = DEFAULT_WINDOW_KHZ, *,
                     planes=("(001)", "(110)"), full_zone: bool = True, spacing: float = 0.025,
                     slices=None, rtol: float = DEGENERACY_RTOL, census: bool = True) -> NodalReport:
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
        Also search PT-protected lines off the mirror planes and the sheet sections of the (111) face.
    slices : sequence of (normal, offset), optional
        Slicing planes of the off-plane search (default :data:`OFFPLANE_SLICES`).
    spacing : float
        Grid spacing (pi/a) of the plane searches; points are refined anyway.
    rtol : float
        ``|f_{n+1} - f_n| / f_n`` of every reported point (default 1e-6).
    census : bool
        With ``full_zone``: account for every grid minimum of the gaps in the zone
        (:func:`degeneracy_census`, spacing 0.02 pi/a).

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
        found, why = find_face_sections(model, window_khz, rtol=rtol)
        rings += found
        rejected["(111) face"] = why
    junctions = arc_junctions(model, rings)
    joined, members = join_arcs(rings, junctions)
    if joined:
        used = {i for arcs in members for i in arcs}
        kept = [i for i in range(len(rings)) if i not in used]
        for q in junctions:  # arcs -> the joined curve that now holds them
            q["joined_into"] = [len(kept) + m for m, arcs in enumerate(members) if set(q["arcs"]) & set(arcs)]
        rings = [rings[i] for i in kept]
        for ring in joined:
            # junction points are degenerate (triple or zone-face points): their pair is the one met there
            n_pts, gap, f_hz = core.degenerate_pair(model, ring.k_pi_over_a, ring.frequency_khz * KHZ)
            ring.info["kind"] = ""
            rings.append(NodalRing(ring.plane, ring.k_pi_over_a, f_hz / KHZ, gap, n_pts + 1, True, None, ring.info))
    for ring in rings:
        if not ring.info.get("kind"):
            classify_ring(model, ring)
    # families: copies of one ring within its plane share band sectors, frequency range and length
    copies = [ring_copies(r) for r in rings]
    for ring, c in zip(rings, copies):
        ring.info["copies_in_zone"] = len(c)
    families: list[tuple] = []
    for ring in rings:
        sig = (ring.plane, ring.sectors, round(ring.frequency_range_khz[0], 1), round(ring.frequency_range_khz[1], 1),
               round(ring.length, 1))
        if sig not in families:
            families.append(sig)
        ring.info["family"] = families.index(sig)
    berry = [ring_berry_phases(model, r) for r in rings]
    crossings = _line_crossings(model, rings, rtol)
    contacts, why = _ring_contacts(model, rings, rtol, copies, window_khz)
    rejected["contacts"] = why
    census_doc = degeneracy_census(model, rings, window_khz) if (full_zone and census) else {}
    return NodalReport(rings, crossings, contacts, berry, window_khz, rejected, census_doc, junctions,
                       line_triple_points(model, window_khz), ring_links(rings, copies))

"""What the nodal finder returns: mirror planes, rings, chain points and the report (private).

Every result is a frozen dataclass whose arrays are read-only copies: a new
result is built with :func:`dataclasses.replace`, never by changing one.
Objects holding arrays compare by identity (``eq=False``): compare their
arrays explicitly.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from ._symmetry import dof_representation

#: The paper's window around the accidental crossings (kHz).
DEFAULT_WINDOW_KHZ = (140.0, 160.0)
#: Required relative degeneracy ``|f_{n+1} - f_n| / f_n`` of every reported point.
DEGENERACY_RTOL = 1e-6


def _frozen(value, dtype) -> NDArray:
    """A read-only copy (the caller's array is left writable and unshared)."""
    array = np.array(value, dtype=dtype)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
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

    def __post_init__(self):
        for name in ("e1", "e2", "normal", "rotation", "lattice"):
            object.__setattr__(self, name, _frozen(getattr(self, name), float))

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


@dataclass(frozen=True, eq=False)
class NodalRing:
    """One nodal ring: an ordered closed curve of degeneracies between consecutive bands.

    Attributes
    ----------
    plane : str
        ``"(001)"``, ``"(110)"`` for mirror-plane rings, ``"off-plane"`` for PT lines,
        ``"(111) face"`` for sheet sections of the zone face.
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
    kind : str
        ``"line"`` (an isolated nodal line: the pair couples to first order,
        Berry phase pi on a linking loop), ``"sheet section"`` (every point
        lies on a nodal *sheet*: the two bands do not couple and are
        degenerate on a surface; this curve is where the sheet cuts the plane),
        ``"mixed"``, or ``""`` before classification.
    sheet_fraction : float or None
        The share of sheet points (None before classification).
    winding : ndarray, shape=(3,)
        Reciprocal-lattice vector G (pi/a): the curve closes from its last point
        onto ``k[0] + G``.  Zero for a curve that closes inside one zone;
        non-zero for a curve joined across the zone face (closed on the zone's torus).
    normal : ndarray, shape=(3,), or None
        Unit normal of the ring's best-fit plane (off-plane rings, the face ring).
    angle_to_111_deg : float or None
        Off-plane rings: angle between ``normal`` and the nearest <111> axis.
    radius_range : (float, float) or None
        Face rings: smallest and largest distance from L (pi/a).
    copies_in_zone : int or None
        How many O_h copies of the ring have their centre in the first zone.
    family : int or None
        Rings of one family are in-plane copies of each other (same plane,
        sectors, frequency range and length to 0.1).
    joined_from : tuple of int
        For a curve joined from arcs: the arcs' indices among the rings found
        before joining, in order along the curve.
    copy_of : (ndarray (3, 3), ndarray (3,)) or None
        For a symmetry copy made by :func:`ring_copies`: ``(R, shift)`` with
        ``copy = R k + shift`` of the original ring.
    """

    plane: str
    k_pi_over_a: NDArray
    frequency_khz: NDArray
    gap_relative: NDArray
    lower_band: NDArray
    closed: bool
    sectors: tuple | None = None
    kind: str = ""
    sheet_fraction: float | None = None
    winding: NDArray = field(default_factory=lambda: np.zeros(3))
    normal: NDArray | None = None
    angle_to_111_deg: float | None = None
    radius_range: tuple | None = None
    copies_in_zone: int | None = None
    family: int | None = None
    joined_from: tuple = ()
    copy_of: tuple | None = None

    def __post_init__(self):
        for name in ("k_pi_over_a", "frequency_khz", "gap_relative", "winding"):
            object.__setattr__(self, name, _frozen(getattr(self, name), float))
        object.__setattr__(self, "lower_band", _frozen(self.lower_band, int))
        if self.normal is not None:
            object.__setattr__(self, "normal", _frozen(self.normal, float))
        if self.copy_of is not None:
            object.__setattr__(self, "copy_of", tuple(_frozen(x, float) for x in self.copy_of))
        if self.sectors is not None:
            object.__setattr__(self, "sectors", tuple(self.sectors))
        if self.radius_range is not None:
            object.__setattr__(self, "radius_range", tuple(self.radius_range))
        object.__setattr__(self, "joined_from", tuple(self.joined_from))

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
    def trace_step(self) -> float:
        """Largest distance between consecutive points (pi/a), the closing step included for closed rings."""
        k = self.k_pi_over_a
        steps = np.linalg.norm((self._next_points() - k) if self.closed else np.diff(k, axis=0), axis=1)
        return float(steps.max()) if len(steps) else 0.0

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
        """The image ``R k + shift`` (a symmetry copy with the same spectrum); a new ring."""
        k = self.k_pi_over_a @ R.T + (0.0 if shift is None else shift)
        return replace(self, k_pi_over_a=k, winding=R @ self.winding)


@dataclass(frozen=True, eq=False)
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
        pinned by a second condition.
    """

    k_pi_over_a: NDArray
    frequency_khz: float
    gap_relative: float
    line: str
    rings: tuple
    distance_to_rings: tuple = ()
    lower_band: int = 0
    pinned: bool = True

    def __post_init__(self):
        object.__setattr__(self, "k_pi_over_a", _frozen(self.k_pi_over_a, float))
        object.__setattr__(self, "rings", tuple(self.rings))
        object.__setattr__(self, "distance_to_rings", tuple(self.distance_to_rings))


@dataclass(frozen=True)
class NodalReport:
    """Everything :func:`find_nodal_rings` found.

    Attributes
    ----------
    rings : tuple of NodalRing
        Distinct rings (one per in-plane reciprocal-lattice class), mirror planes first.
    line_crossings : tuple of ChainPoint
        Points where each ring crosses a named high-symmetry line (``rings`` = that ring).
    ring_contacts : tuple of ChainPoint
        Points where symmetry copies of two different rings touch (the chain links).
    berry : tuple of dict
        Per ring: Berry phase of the lower band on a loop linking the ring and on a loop that does not.
    window_khz : tuple
    rejected : dict
        Counts of candidates dropped and why, per search.
    census : dict
        :func:`degeneracy_census`: every grid minimum of each consecutive gap in the zone, accounted for.
    junctions : list of dict
        Where open arcs end (see :func:`arc_junctions`).
    triple_points : list of dict
        Points of the named high-symmetry lines (one representative segment per name) where a band
        crosses a symmetry-enforced doublet inside the window: three bands meet, and rings of
        different planes or band pairs join there (:func:`line_triple_points`).
    links : list of dict
        Pairs of closed rings that are linked without touching (Hopf links): Gauss linking number
        (:func:`ring_links`).

    The readable table is :func:`slabmodes.io.nodal_report.report_table`.
    """

    rings: tuple
    line_crossings: tuple
    ring_contacts: tuple
    berry: tuple
    window_khz: tuple
    rejected: dict = field(default_factory=dict)
    census: dict = field(default_factory=dict)
    junctions: list = field(default_factory=list)
    triple_points: list = field(default_factory=list)
    links: list = field(default_factory=list)

    def __post_init__(self):
        for name in ("rings", "line_crossings", "ring_contacts", "berry", "window_khz"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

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
                "kind": r.kind, "sheet_fraction": r.sheet_fraction, "trace_step_pi_over_a": r.trace_step,
                "radius_range_pi_over_a": list(r.radius_range) if r.radius_range is not None else None,
                "copies_in_zone": r.copies_in_zone, "family": r.family,
                "normal": r.normal.tolist() if r.normal is not None else None,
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

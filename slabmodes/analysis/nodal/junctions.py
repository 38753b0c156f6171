"""Where the arcs of the mirror planes end (triple points, zone-face points) and how they join.

A mirror-plane contour is cut where its points become symmetry-enforced (a 2D
irrep on a rotation axis).  On Γ–L the transverse doublet E is bands 4-5 below
a triple point and bands 3-4 above it, where the A band crosses it (143.05 kHz
for the paper's parameters): an accidental line arriving there changes its
band pair.  Near L the arcs meet the zone face and continue as the folded copy
through -L.  Arcs that meet at such junctions are joined end to end into
closed curves; a curve that closes only across the zone face carries its
reciprocal-lattice ``winding``.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ...model.materials import GranularModel
from ...units import KHZ
from . import _core as core
from ._symmetry import distance_to_segments, fold_to_zone, high_symmetry_segments, nearest_translation
from ._types import DEFAULT_WINDOW_KHZ, DEGENERACY_RTOL, NodalRing

__all__ = ["arc_junctions", "join_arcs", "line_triple_points"]

#: Two consecutive bands are a doublet when their relative gap is below 1e-9: symmetry-enforced pairs
#: are degenerate to rounding (1e-15), accidental near-crossings on a 401-point segment grid are not.
_DOUBLET_RTOL = 1e-9
#: Bisection of a change of the doublet pattern stops at 1e-13 of the segment (or after 60 halvings).
_BISECTION_TOL, _BISECTION_STEPS = 1e-13, 60
#: A pattern change within 1e-9 of a segment's end is the end point's own degeneracy, not a triple point.
_END_TOL = 1e-9
#: Arc ends whose folded junction points agree to 1e-6 pi/a meet at one junction.
_SAME_JUNCTION = 1e-6
#: An arc end belongs to a junction within 0.12 pi/a (modulo G): about one and a half of its
#: default reach, since an arc is cut one trace step or so before the symmetry-enforced point.
_END_REACH = 0.12
_TRIPLE = "triple point (a band crosses the symmetry-enforced doublet): the line changes band pair"
_ZONE_FACE = "zone-face point: the arc leaves the zone; it continues as the copy folded through -k"
_CUT = "cut where its points became symmetry-enforced"


def _triple_points(model, a: NDArray, b: NDArray, n_grid: int = 401) -> list[float]:
    """Parameters t in [0, 1] of the segment a->b where a band crosses a symmetry-enforced doublet.

    The doublet's position in the sorted spectrum (bands degenerate to
    ``_DOUBLET_RTOL``) changes exactly there; each change between grid points is
    bisected.  ``n_grid = 401`` samples a segment every 0.25 % (about 0.004 pi/a on Γ–L):
    two triple points closer than that would be missed.
    """
    def doublets(t):
        f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, (a[None] + np.atleast_1d(t)[:, None] * (b - a)))))
        return np.diff(f, axis=1) / np.maximum(np.abs(f[:, :-1]), core.FREQUENCY_FLOOR_HZ) < _DOUBLET_RTOL

    t = np.linspace(0.0, 1.0, n_grid)
    pattern = doublets(t)
    out = []
    for m in np.flatnonzero(np.any(pattern[1:] != pattern[:-1], axis=1)):
        lo, hi, p_lo = t[m], t[m + 1], pattern[m]
        if not p_lo.any() and not pattern[m + 1].any():
            continue
        for _ in range(_BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            if np.array_equal(doublets(mid)[0], p_lo):
                lo = mid
            else:
                hi = mid
            if hi - lo < _BISECTION_TOL:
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
            spread = np.array([(f[j + 2] - f[j]) / max(abs(f[j]), core.FREQUENCY_FLOOR_HZ / KHZ) for j in range(4)])
            j = int(np.argmin(spread))
            # pattern changes at a segment's end (a zone point with its own degeneracies) are not triple points
            if spread[j] <= DEGENERACY_RTOL and _END_TOL < t < 1 - _END_TOL and window_khz[0] <= f[j + 1] <= window_khz[1]:
                out.append({"line": label, "k_pi_over_a": k.tolist(), "frequency_khz": float(f[j + 1]),
                            "bands": [j + 1, j + 2, j + 3], "spread_relative": float(spread[j])})
    return out


def _end_point(model, a: NDArray, b: NDArray, foot: NDArray, triples: list[float], reach: float):
    """The junction of an arc end whose foot on the segment a->b is ``foot``, and what it is."""
    near = [a + x * (b - a) for x in triples if np.linalg.norm(a + x * (b - a) - foot) < reach]
    if near:
        return min(near, key=lambda p: np.linalg.norm(p - foot)), _TRIPLE
    if np.linalg.norm(b - foot) < reach and np.linalg.norm(b) > _END_TOL:
        return b, _ZONE_FACE
    return foot, _CUT


def arc_junctions(model: GranularModel, rings, *, reach: float = 0.08) -> list[dict]:
    """Where the open arcs of the mirror planes end, and why they do not close there.

    Each end is matched to the nearest named high-symmetry line; a triple point
    of that line within ``reach`` (pi/a) is refined by bisection on the
    position of the doublet in the sorted spectrum.  The default 0.08 pi/a is
    three to four trace steps: an arc stops one or two steps short of the
    point where its pair becomes symmetry-enforced.

    Returns
    -------
    list of dict
        ``arcs`` (ring indices ending there), ``k_pi_over_a``, ``frequency_khz``, ``line``, ``what``,
        ``distance_from_arc_end``.
    """
    start, end, labels = high_symmetry_segments()
    junctions: list[dict] = []
    folded_points: list[NDArray] = []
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
            if s not in triples:
                triples[s] = _triple_points(model, a, b)
            point, what = _end_point(model, a, b, a + t[0, s] * (b - a), triples[s], reach)
            point = point + (k - kf)
            folded = fold_to_zone(point[None])[0]
            same = [m for m, q in enumerate(folded_points) if np.linalg.norm(q - folded) < _SAME_JUNCTION]
            if same:
                if i not in junctions[same[0]]["arcs"]:
                    junctions[same[0]]["arcs"].append(i)
                continue
            f = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, point[None])[0])) / KHZ
            junctions.append({"arcs": [i], "k_pi_over_a": point.tolist(), "frequency_khz": float(f[np.argmin(np.abs(f - f_end))]),
                              "line": labels[s], "what": what, "distance_from_arc_end": float(np.linalg.norm(point - k))})
            folded_points.append(folded)
    return junctions


def _arc_ends(rings, junctions) -> tuple[dict, dict]:
    """``(arc, 0 | 1) -> junction`` for both ends of every arc, and ``junction -> [(arc, side)]``."""
    ends = {}
    for j, q in enumerate(junctions):
        for arc in q["arcs"]:
            r = rings[arc]
            kq = np.asarray(q["k_pi_over_a"])
            for side, k in ((0, r.k_pi_over_a[0]), (1, r.k_pi_over_a[-1])):
                G = nearest_translation(kq - k)
                if np.linalg.norm(kq - G - k) < _END_REACH:
                    ends.setdefault((arc, side), j)
    at_junction: dict[int, list] = {}
    for (arc, side), j in ends.items():
        at_junction.setdefault(j, []).append((arc, side))
    return ends, at_junction


def _walk(first: int, rings, junctions, ends: dict, at_junction: dict):
    """Arc -> junction -> the other arc, from ``first`` until it comes back (or the walk breaks).

    Returns the arcs in order, the pieces ``(k, lower_band, frequency_khz, gap)`` of the curve with
    the junction points inserted, and whether the walk closed onto the start of ``first``.
    """
    order, pieces = [], []
    arc, side, shift = first, 0, np.zeros(3)  # enter the first arc at its start
    while True:
        r = rings[arc]
        idx = slice(None) if side == 0 else slice(None, None, -1)
        pts = r.k_pi_over_a[idx] + shift
        order.append(arc)
        pieces.append((pts, r.lower_band[idx], r.frequency_khz[idx], r.gap_relative[idx]))
        exit_side = 1 - side
        j = ends.get((arc, exit_side))
        if j is None:
            return order, pieces, False
        q = junctions[j]
        kq = np.asarray(q["k_pi_over_a"])
        kq = kq + nearest_translation(pts[-1] - kq)  # the junction next to where this arc ends
        nxt = [(a, sd) for a, sd in at_junction[j] if (a, sd) != (arc, exit_side)]
        if len(nxt) != 1:
            return order, pieces, False
        arc, side = nxt[0]
        # the junction is degenerate (a triple or zone-face point): it joins the curve, gap 0 until re-checked
        pieces.append((kq[None], np.array([pieces[-1][1][-1]]), np.array([float(q["frequency_khz"])]), np.array([0.0])))
        start = rings[arc].k_pi_over_a[0 if side == 0 else -1]
        shift = nearest_translation(kq - start)
        if arc == first:
            return order, pieces, side == 0
        if arc in order:
            return order, pieces, False


def join_arcs(rings, junctions) -> tuple[list[NodalRing], list[list[int]]]:
    """Closed curves made of open arcs that meet at junctions (triple points, zone-face points).

    Each junction joins exactly two arc ends (modulo reciprocal-lattice vectors);
    walking arc -> junction -> the other arc until the first arc comes back
    gives one ordered closed curve.  Each arc is translated by the
    reciprocal-lattice vector that makes it continue where the previous one
    ended, so the curve is continuous in the extended zone; its net
    translation ``winding`` is non-zero for a curve that closes only after
    crossing the zone face (it is closed on the zone's torus).  The junction
    points are inserted (they are degenerate: a triple point, or the
    zone-face point).

    Returns
    -------
    joined : list of NodalRing
        ``closed=True``, ``joined_from`` the arcs in order, ``kind=""`` (not classified);
        ``lower_band`` varies along the curve where it changes band pair.
    members : list of list of int
        The arcs (ring indices) of each joined curve, in order.
    """
    ends, at_junction = _arc_ends(rings, junctions)
    joined, members, used = [], [], set()
    for first in sorted({a for a, _ in ends}):
        if first in used or (first, 0) not in ends or (first, 1) not in ends:
            continue
        order, pieces, closed = _walk(first, rings, junctions, ends, at_junction)
        if not closed:
            continue
        used.update(order)
        k, bands, freqs, gaps = (np.concatenate(column) for column in zip(*pieces))
        winding = nearest_translation(k[-1] - rings[first].k_pi_over_a[0]) if len(k) else np.zeros(3)
        joined.append(NodalRing(rings[first].plane, k, freqs, gaps, bands, True, winding=winding,
                                joined_from=tuple(order)))
        members.append(order)
    return joined, members


def joined_report(model, rings: list[NodalRing], junctions: list[dict]) -> tuple[list[NodalRing], list[dict]]:
    """The rings with the arcs replaced by the closed curves they join into, and the junctions saying which.

    Junction points of a joined curve are degenerate (triple or zone-face
    points): their pair and gap are the ones met there.
    """
    joined, members = join_arcs(rings, junctions)
    if not joined:
        return rings, junctions
    used = {i for arcs in members for i in arcs}
    kept = [i for i in range(len(rings)) if i not in used]
    junctions = [{**q, "joined_into": [len(kept) + m for m, arcs in enumerate(members) if set(q["arcs"]) & set(arcs)]}
                 for q in junctions]
    out = [rings[i] for i in kept]
    for ring in joined:
        n_pts, gap, f_hz = core.degenerate_pair(model, ring.k_pi_over_a, ring.frequency_khz * KHZ)
        out.append(replace(ring, frequency_khz=f_hz / KHZ, gap_relative=gap, lower_band=n_pts + 1))
    return out, junctions

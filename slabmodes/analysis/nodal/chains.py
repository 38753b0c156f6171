"""Nodal chains: where rings cross named high-symmetry lines and where rings touch each other.

All O_h copies of the rings with centre in the first zone are generated;
points where two copies meet (same band pair), and where rings cross the named
high-symmetry lines, are refined by Newton on the line (or by minimum-norm
Newton off the lines, or by a 2D root for two rings of one mirror plane) and
kept only if they lie on both rings.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...units import KHZ
from . import _core as core
from ._copies import ring_copies
from ._grid import closest_approach, distance_to_polyline
from ._segments import refine_on_segments
from ._symmetry import axis_rotations, distance_to_segments, fold_to_zone, high_symmetry_segments, nearest_translation
from ._types import MIRROR_PLANES, ChainPoint, NodalRing

__all__ = ["line_crossings", "ring_contacts", "PINNED_DISTANCE"]

#: A ring contact is *pinned* when its refined point is this close (pi/a) to both rings: about 3 % of a
#: trace step, far above the chord error (~1e-4) and far below the grid spacing.
PINNED_DISTANCE = 1e-3
#: Copies whose points come within 2 trace steps of each other are contact candidates.
_CANDIDATE_STEPS = 2.0
#: Candidates whose folded |k| components agree to 0.01 pi/a are one O_h class: refined once.
_CLASS_DECIMALS = 2
#: A candidate within 0.03 pi/a of a named segment is refined on the segment (rings meet there
#: where two mirror planes do); 0.03 is about one trace step.
_ON_LINE = 0.03
#: A 2D-root or on-line refinement that moves the point more than 0.05 pi/a left the candidate.
_PIN_REACH = 0.05
#: A point of both refined curves is within a chord's sagitta of each polyline: half a step is generous.
_NEAR_MISS_STEPS = 0.5
#: Refined contacts within 1e-4 pi/a (canonical folded coordinates) of one ring pair are one contact.
_SAME_CONTACT = 1e-4
#: A refined contact names the segment it is on to 1e-6 pi/a (refined on the line: ~1e-12).
_ON_NAMED_LINE = 1e-6
#: The in-plane 2D Newton: Hessian by central differences of the gradient at 1e-5 pi/a (the
#: gradient is itself a Hellmann-Feynman expression accurate to ~1e-10), steps capped at 0.02 pi/a,
#: stop below 1e-13 pi/a, accept if |g| <= 1e-6 of the frequency.
_HESSIAN_STEP, _NEWTON_CAP, _NEWTON_STOP, _ROOT_RTOL = 1e-5, 0.02, 1e-13, 1e-6
#: Ring b's copy is in ring a's plane if its points are off it by less than 1e-8 pi/a (exact images).
_IN_PLANE_TOL = 1e-8
#: Ring points within 1.5 trace steps of a segment are crossing candidates; runs of candidates
#: less than 3 steps apart along the segment are one crossing; the step is at least 1e-3 pi/a.
_CROSSING_STEPS, _RUN_STEPS, _MIN_STEP = 1.5, 3, 1e-3


# --------------------------------------------------------------------------- rings on named lines
def _crossing_candidates(rings, start, end):
    """Ring points near a named segment, one per (ring, segment, band) and run along the segment.

    Returns arrays ``ring, segment, t0, band (0-based), step`` of the candidates kept (the closest
    point of each run), or None.
    """
    candidates = []  # (ring, segment, t0, lower band, distance, step)
    for index, ring in enumerate(rings):
        folded = fold_to_zone(ring.k_pi_over_a)
        dist, t = distance_to_segments(folded, start, end)
        step = max(ring.trace_step, _MIN_STEP)
        near_point, near_seg = np.nonzero(dist < _CROSSING_STEPS * step)
        for p, sg in zip(near_point, near_seg):
            candidates.append((index, sg, t[p, sg], int(ring.lower_band[p]) - 1, dist[p, sg], step))
    if not candidates:
        return None
    ring_i, seg, t0, band, dist, step = (np.array(c) for c in zip(*candidates))
    seg, band, ring_i = seg.astype(int), band.astype(int), ring_i.astype(int)
    along = t0 * np.linalg.norm(end[seg] - start[seg], axis=1)
    order = np.lexsort((along, band, seg, ring_i))
    key = np.stack([ring_i, seg, band], axis=1)[order]
    new_run = np.ones(len(order), dtype=bool)
    new_run[1:] = np.any(key[1:] != key[:-1], axis=1) | (np.diff(along[order]) > _RUN_STEPS * step[order][1:])
    run_id = np.cumsum(new_run) - 1
    best = {}
    for r_id, o in zip(run_id, order):
        if r_id not in best or dist[o] < dist[best[r_id]]:
            best[r_id] = o
    keep = np.array(sorted(best.values()))
    return ring_i[keep], seg[keep], t0[keep], band[keep], step[keep]


def line_crossings(model, rings, rtol) -> list[ChainPoint]:
    """Where each ring crosses a named high-symmetry line, refined on the line (one entry per crossing)."""
    start, end, labels = high_symmetry_segments()
    candidates = _crossing_candidates(rings, start, end)
    if candidates is None:
        return []
    ring_i, seg, t0, band, step = candidates
    k, gap, f = refine_on_segments(model, start[seg], end[seg], t0, band)
    # on a rotation axis the pair may be the doublet, degenerate along the whole line: not a crossing
    enforced = core.symmetry_enforced(model, k, band, *axis_rotations())
    out, seen = [], []
    for j in range(len(ring_i)):
        if gap[j] > rtol or enforced[j]:
            continue
        if any(np.linalg.norm(k[j] - q) < _RUN_STEPS * step[j] and r == ring_i[j] for q, r in seen):
            continue
        seen.append((k[j], ring_i[j]))
        out.append(ChainPoint(k[j], float(f[j]), float(gap[j]), labels[seg[j]], (int(ring_i[j]),),
                              lower_band=int(band[j]) + 1))
    return out


# --------------------------------------------------------------------------- two rings of one plane
def _in_plane_frame(ring_a: NodalRing, copy_a: NodalRing, ring_b: NodalRing, copy_b: NodalRing):
    """The mirror plane of ring a and the map into ring a's own frame, if copy b lies in that plane too."""
    if ring_a.sectors is None or ring_b.sectors is None or ring_a.plane != ring_b.plane:
        return None
    plane = MIRROR_PLANES.get(ring_a.plane)
    if plane is None or copy_a.copy_of is None or copy_b.copy_of is None:
        return None
    Ra, sa = copy_a.copy_of
    # ring b's copy seen from ring a's frame: R_a^T (R_b k_b + s_b - s_a); it must lie in a's plane
    to_a = lambda k: (k - sa) @ Ra  # noqa: E731  (R^T applied to row vectors)
    kb_in_a = to_a(copy_b.k_pi_over_a)
    offset = kb_in_a @ plane.normal
    G = nearest_translation(np.mean(offset) * plane.normal) if abs(np.mean(offset)) > _IN_PLANE_TOL else np.zeros(3)
    if np.max(np.abs((kb_in_a - G) @ plane.normal)) > _IN_PLANE_TOL:
        return None
    return plane, to_a, Ra, sa


def _in_plane_contact(model, ring_a: NodalRing, copy_a: NodalRing, ring_b: NodalRing, copy_b: NodalRing,
                      k0: NDArray, *, iterations: int = 30) -> NDArray | None:
    """Contact of two mirror-plane rings lying in one plane, by 2D Newton in ring a's own frame.

    Different sector pairs: the common root of ``g_a = f_e,ia - f_o,ja`` and
    ``g_b``.  The same sector pair: the two curves are branches of one zero
    set, which can only cross at a saddle of ``g_a``: Newton on ``grad g_a = 0``
    (finite-difference Hessian), accepted only if ``g_a`` vanishes there.
    Returns the contact in the copies' coordinates, or None.
    """
    frame = _in_plane_frame(ring_a, copy_a, ring_b, copy_b)
    if frame is None:
        return None
    plane, to_a, Ra, sa = frame
    even, odd = plane.sectors()
    (ia, ja), (ib, jb) = ring_a.sectors, ring_b.sectors
    e = np.array([plane.e1, plane.e2])
    k_start = to_a(np.asarray(k0, dtype=float)[None])[0]
    k = k_start - (k_start @ plane.normal) * plane.normal

    def grad(kk, i, j):
        return core.plane_crossing_gradient(model, kk, plane.e1, plane.e2, even, odd, i, j)  # (n, 2) Hz/(pi/a)

    def g(kk, i, j):
        return (core.omega2_to_hz(core.sector_eigen(model, kk, even)[0][:, i])
                - core.omega2_to_hz(core.sector_eigen(model, kk, odd)[0][:, j]))

    same = (ia, ja) == (ib, jb)
    h = _HESSIAN_STEP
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
        if length > _NEWTON_CAP:
            step *= _NEWTON_CAP / length
        k = k + step @ e
        if length < _NEWTON_STOP:
            break
        if np.linalg.norm(k - k_start) > _PIN_REACH:
            return None  # left the neighbourhood: no crossing of the two curves here
    if abs(g(k[None], ia, ja)[0]) > _ROOT_RTOL * abs(core.omega2_to_hz(core.sector_eigen(model, k[None], even)[0][0, ia])):
        return None
    return k @ Ra.T + sa


# --------------------------------------------------------------------------- rings touching rings
def _contact_candidates(rings, copies, rejected: dict) -> list[tuple]:
    """``(a, ia, b, ib, k_mid, band)``: closest approaches of two copies within two trace steps."""
    from scipy.spatial import cKDTree

    candidates = []
    for a in range(len(rings)):
        for b in range(a, len(rings)):
            tol = _CANDIDATE_STEPS * max(rings[a].trace_step, rings[b].trace_step)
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
                        mid = closest_approach(ca.k_pi_over_a, _wraps(ca), idx[m], cb.k_pi_over_a, _wraps(cb), m)
                        candidates.append((a, ia, b, ib, mid, int(cb.lower_band[m]) - 1))
    return candidates


def _wraps(ring: NodalRing) -> bool:
    """The polyline closes onto its own first point (not onto a translated one)."""
    return bool(ring.closed and not np.any(ring.winding))


def _one_per_class(candidates: list[tuple]) -> list[tuple]:
    """Symmetric copies of one contact give the same refined point: one candidate per O_h class."""
    seen_class, unique = set(), []
    for c in candidates:
        canonical = tuple(np.round(np.sort(np.abs(fold_to_zone(c[4][None])[0])), _CLASS_DECIMALS))
        key = (c[0], c[2], c[5], canonical)
        if key not in seen_class:
            seen_class.add(key)
            unique.append(c)
    return unique


def _on_both(k: NDArray, ra: NodalRing, rb: NodalRing) -> tuple[float, float]:
    """Distances (pi/a) of k to the polylines of two copies."""
    return (float(distance_to_polyline(k[None], ra.k_pi_over_a, ra.closed)[0]),
            float(distance_to_polyline(k[None], rb.k_pi_over_a, rb.closed)[0]))


def _refined_points(model, rings, copies, candidates, start, end) -> tuple[NDArray, NDArray]:
    """Refined candidate points, shape=(n, 3), and whether each was refined on a named segment."""
    mids = np.array([c[4] for c in candidates])
    bands = np.array([c[5] for c in candidates])
    folded = fold_to_zone(mids)
    shift = mids - folded
    d_seg, t_seg = distance_to_segments(folded, start, end)
    seg = np.argmin(d_seg, axis=1)
    rows = np.arange(len(mids))
    on_line = d_seg[rows, seg] < _ON_LINE
    k = mids.copy()
    if on_line.any():
        kl, _, _ = refine_on_segments(model, start[seg[on_line]], end[seg[on_line]], t_seg[rows[on_line], seg[on_line]],
                                      bands[on_line])
        k[on_line] = kl + shift[on_line]
    if (~on_line).any():
        k[~on_line], _ = core.refine_degenerate_points(model, mids[~on_line], bands[~on_line])
        for j in np.flatnonzero(~on_line):  # two rings of one mirror plane: pin the crossing by a 2D root
            a, ia, b, ib = candidates[j][:4]
            ra, rb = copies[a][ia], copies[b][ib]
            if max(_on_both(k[j], ra, rb)) <= PINNED_DISTANCE:
                continue  # already on both curves
            pinned = _in_plane_contact(model, rings[a], ra, rings[b], rb, mids[j])
            if pinned is not None and np.linalg.norm(pinned - mids[j]) < _PIN_REACH:
                k[j] = pinned
    return k, on_line


def ring_contacts(model, rings, rtol, copies=None, window_khz=None) -> tuple[list[ChainPoint], dict]:
    """Refined points where two rings (or two O_h copies of one ring) of the same band pair meet.

    Candidates are the closest point pairs of two copies that come within two
    trace steps.  On a named high-symmetry line (where two mirror planes, and
    so two rings, meet) the contact is refined by Newton on the line;
    elsewhere by the batched minimum-norm Newton of the pair.  A refined point
    is a contact only if it is degenerate to ``rtol`` and lies within half the trace
    step of *both* rings; near misses are counted, not reported.  One contact
    per O_h class and ring pair.

    Returns
    -------
    contacts : list of ChainPoint
    rejected : dict
    """
    copies = [ring_copies(r) for r in rings] if copies is None else copies
    start, end, labels = high_symmetry_segments()
    rejected = {"near_miss": 0, "different_band_pair": 0, "unrefined": 0, "symmetry_enforced": 0, "outside_window": 0,
                "closest_miss_pi_over_a": None}
    candidates = _one_per_class(_contact_candidates(rings, copies, rejected))
    if not candidates:
        return [], rejected
    k, on_line = _refined_points(model, rings, copies, candidates, start, end)
    bands = np.array([c[5] for c in candidates])
    gap, f = core.relative_gap(model, k, bands)
    enforced = core.symmetry_enforced(model, k, bands, *axis_rotations())
    found, classes, misses = [], [], []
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
        da, db = _on_both(k[j], ra, rb)
        if da > _NEAR_MISS_STEPS * ra.trace_step or db > _NEAR_MISS_STEPS * rb.trace_step:
            rejected["near_miss"] += 1
            misses.append(max(da, db))
            continue
        canonical = np.sort(np.abs(fold_to_zone(k[j][None])[0]))
        if any(np.linalg.norm(canonical - c) < _SAME_CONTACT and pair == (a, b) for c, pair in classes):
            continue
        classes.append((canonical, (a, b)))
        found.append(ChainPoint(k[j], float(f[j]) / KHZ, float(gap[j]), _line_name(k[j], on_line[j], start, end, labels),
                                (a, b), (da, db), band + 1, max(da, db) <= PINNED_DISTANCE))
    if misses:
        rejected["closest_miss_pi_over_a"] = float(min(misses))
    return found, rejected


def _line_name(k: NDArray, refined_on_line: bool, start, end, labels) -> str:
    """The named line through a contact refined on a segment (folding may change the copy), else ""."""
    if not refined_on_line:
        return ""
    d_final, _ = distance_to_segments(fold_to_zone(k[None]), start, end)
    s_final = int(np.argmin(d_final[0]))
    return labels[s_final] if d_final[0, s_final] < _ON_NAMED_LINE else ""

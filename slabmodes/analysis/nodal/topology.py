"""Berry phases of rings, lines versus sheet sections, and Hopf links between rings.

An isolated nodal line of a real (PT-symmetric) ``D(k)`` carries Berry phase
pi on a small loop that links it, and 0 on a loop that does not.  A curve on a
nodal sheet has the sheet through every small loop around it: its one-band
phase is undefined, and said so.  Two closed rings that do not touch can be
linked (a Hopf link): the Gauss linking number of the two polylines.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ...model.materials import GranularModel
from . import _core as core
from . import _sheets
from ._copies import ring_copies
from ._symmetry import lattice_translations
from ._types import NodalRing

__all__ = ["ring_berry_phases", "classify_ring", "ring_links"]

#: The loop is placed among ring points at least half as isolated from the other bands as the best one.
_ISOLATION_SHARE = 0.5
#: A loop whose neighbouring overlaps collapse is refined 4 and 16 times before the phase is given up.
_LOOP_REFINEMENTS = (1, 4, 16)
#: The unlinked loop is the linking one moved 4 radii sideways: clear of the ring, close enough to
#: stay in the same smooth region.
_UNLINKED_OFFSET_RADII = 4
#: Copies translated by reciprocal vectors shorter than 4.5 pi/a can reach a ring in the first zone.
_LINK_SHIFT_REACH = 4.5
#: |linking number| below one half: not linked (resolved numbers are within 1e-2 of an integer).
_LINKED_MIN = 0.5


def classify_ring(model: GranularModel, ring: NodalRing) -> NodalRing:
    """The ring with ``kind`` and ``sheet_fraction`` set: line or sheet section, from the first-order
    coupling of the pair at every point (:func:`_sheets.kind_of`; see :class:`NodalRing`)."""
    kind, fraction = _sheets.kind_of(model, ring.k_pi_over_a, ring.lower_band - 1)
    return replace(ring, kind=kind, sheet_fraction=fraction)


def _loop_point(model, ring: NodalRing) -> int:
    """Index of the ring point the loops go around.

    Among well-isolated points, the one whose degeneracy cone is the least
    anisotropic: where the pair's coupling is weak in one direction the gap on
    a small loop nearly closes there.
    """
    k = ring.k_pi_over_a
    f_all = core.omega2_to_hz(np.linalg.eigvalsh(core.dynamical(model, k)))
    n = ring.lower_band - 1
    rows = np.arange(len(k))
    below = np.where(n > 0, f_all[rows, n] - f_all[rows, np.maximum(n - 1, 0)], np.inf)
    above = np.where(n + 2 < 6, f_all[rows, np.minimum(n + 2, 5)] - f_all[rows, n + 1], np.inf)
    isolation = np.minimum(below, above)
    ratio = _sheets.coupling_ratio(model, k, n)
    return int(np.argmax(np.where(isolation >= _ISOLATION_SHARE * isolation.max(), ratio, -1.0)))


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

    The radii (pi/a) go from a tenth of the smallest ring's radius down to
    where the cone is still far from rounding; 256 loop points keep neighbouring
    states' overlaps near 1 on the largest loop; ``min_gap`` (relative) is far
    above the gaps' rounding (1e-14) and far below any real gap on a loop.

    Returns
    -------
    dict
        ``linking``, ``unlinked`` (0.0 or pi, or None if undefined at every radius),
        ``pair_linking`` (the two-band group on the linking loop: 0 expected, None if undefined),
        ``point``, ``band`` (1-based), ``radius``, ``min_gap_relative``, ``note``.
    """
    k = ring.k_pi_over_a
    p = _loop_point(model, ring)
    tangent = ring.tangents()[p]
    band = int(ring.lower_band[p] - 1)
    result = {"linking": None, "unlinked": None, "pair_linking": None, "point": k[p].tolist(), "band": band + 1,
              "radius": None, "min_gap_relative": 0.0,
              "note": "undefined: a degeneracy of the band crosses every linking loop tried (radii "
                      + ", ".join(f"{r:g}" for r in radii) + " pi/a)"
                      + (", the nodal sheet that contains the ring" if ring.kind == "sheet section" else "")}

    def phase(radius, offset, bands):
        # a collapsed overlap is either a crossing on the loop (stays collapsed) or a fast rotation of
        # the state near an anisotropic cone (resolved by a finer loop): refine the loop to tell
        for refine in _LOOP_REFINEMENTS:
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
        phase_free, gap_free = phase(radius, _UNLINKED_OFFSET_RADII * radius * side, [band])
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
    the midpoint rule is not accurate: its error grows as the trace step over
    the distance) and are skipped.  One entry per ring pair and distinct linking number.

    Returns
    -------
    list of dict
        ``rings``, ``linking_number`` (within 1e-2 of an integer when resolved), ``min_distance_pi_over_a``,
        ``copy_centre_pi_over_a`` (of the linked copy of ring b), ``copies_linked`` (how many copies link).
    """
    copies = [ring_copies(r) for r in rings] if copies is None else copies
    closed = [i for i, r in enumerate(rings) if r.closed and not np.any(r.winding)]
    shifts = lattice_translations(_LINK_SHIFT_REACH)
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
                    if abs(number) < _LINKED_MIN:
                        continue
                    key = (ia, ib, int(round(abs(number))))
                    if key in out:
                        out[key]["copies_linked"] += 1
                        continue
                    out[key] = {"rings": [ia, ib], "linking_number": number, "min_distance_pi_over_a": d,
                                "copy_centre_pi_over_a": (cb.centre + G).tolist(), "copies_linked": 1}
    return list(out.values())

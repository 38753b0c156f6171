"""Bulk nodal rings and chains of the FCC granular crystal (the paper's Fig. 1d).

What is a nodal line here, and what is not
------------------------------------------
Two kinds of degeneracy between consecutive bulk bands occur near 150 kHz:

* **Symmetry-enforced** degeneracies: along Γ–X (C4v) and Γ–L (C3v) the
  transverse bands form two-dimensional irreducible representations, so a
  pair of bands is degenerate along the *whole* high-symmetry line for any
  stiffness.  Inside a mirror plane containing such a line the two partners
  have opposite mirror eigenvalues, but a second mirror that maps the line to
  itself makes the difference ``f_even - f_odd`` even in the distance to the
  line: it vanishes there *without changing sign* (a double zero).  These are
  not nodal rings.
* **Accidental** crossings (nodal lines): inside a mirror plane, an even and
  an odd band can cross on a curve where ``f_even - f_odd`` *changes sign*;
  off mirror planes, PT symmetry (real ``D(k)``) makes crossings codimension 2
  in 3D, i.e. lines again.
* **Nodal sheets.**  For this contact model some pairs of consecutive bands
  do not couple at all over whole regions of the zone, and their degeneracy
  is a *surface*.  Bands 3-4 (about 140-148 kHz) and 5-6 (about 148.5-157.4
  kHz) have such sheets in the window; bands 4-5 have none.  A mirror plane,
  or the (111) zone face, cuts a sheet along a closed curve that looks like a
  ring; such curves are reported with ``kind = "sheet section"`` and an
  undefined one-band Berry phase.

The package, one concept per module (imports only point down the list):

=================  ==========================================================
``_symmetry``      O_h, the zone, high-symmetry segments, folding
``_types``         :class:`MirrorPlane`, :class:`NodalRing`, :class:`ChainPoint`, :class:`NodalReport`
``_core``          ``D(k)`` on real blocks and the root finders
``_grid``          search grids, the one grid-minimum stencil, point sets, polylines
``_sheets``        sheet or line: the one place the sheet condition is decided
``_copies``        the O_h copies of a ring in the first zone
``_segments``      a crossing refined on a straight segment (a named line)
``planes``         rings in the mirror planes (:func:`find_plane_rings`)
``offplane``       PT rings off the planes (:func:`find_offplane_rings`)
``face``           sheet sections of the (111) face (:func:`find_face_sections`)
``junctions``      where arcs end and how they join (:func:`arc_junctions`, :func:`join_arcs`)
``chains``         crossings of named lines, contacts of rings
``topology``       Berry phases, line or sheet, Hopf links
``census``         every grid minimum of every gap, accounted for
=================  ==========================================================

The readable table of a report is :func:`slabmodes.io.nodal_report.report_table`.
"""
from __future__ import annotations

from dataclasses import replace

from ..._validate import real_number, window as check_window
from ...errors import ParameterError
from ...model.materials import GranularModel
from ._copies import ring_copies
from ._symmetry import fold_to_zone, high_symmetry_segments, in_zone, lattice_translations, point_group, zone_wireframe
from ._types import DEFAULT_WINDOW_KHZ, DEGENERACY_RTOL, MIRROR_PLANES, ChainPoint, MirrorPlane, NodalReport, NodalRing
from .census import degeneracy_census
from .chains import PINNED_DISTANCE, line_crossings, ring_contacts
from .face import L_POINT, find_face_sections
from .junctions import arc_junctions, join_arcs, joined_report, line_triple_points
from .offplane import OFFPLANE_SLICES, find_offplane_rings
from .planes import find_plane_rings
from .topology import classify_ring, ring_berry_phases, ring_links

__all__ = ["MirrorPlane", "MIRROR_PLANES", "NodalRing", "ChainPoint", "NodalReport", "find_nodal_rings",
           "find_plane_rings", "find_offplane_rings", "find_face_sections", "degeneracy_census", "arc_junctions",
           "join_arcs", "classify_ring", "line_triple_points", "ring_links", "ring_berry_phases", "ring_copies",
           "DEFAULT_WINDOW_KHZ", "OFFPLANE_SLICES", "DEGENERACY_RTOL", "PINNED_DISTANCE", "L_POINT", "MAX_SPACING",
           "fold_to_zone", "in_zone", "zone_wireframe", "high_symmetry_segments", "point_group",
           "lattice_translations"]

#: Coarser plane grids than 0.2 pi/a merge or miss the rings (the small rings around Σ are ~0.3 pi/a).
MAX_SPACING = 0.2
#: Rings of one family agree in frequency range and length to 0.1 (kHz, pi/a) after rounding.
_FAMILY_DECIMALS = 1


def _searched_rings(model, window_khz, planes, full_zone: bool, spacing: float, slices, rtol: float):
    """Every ring and arc of the mirror planes, then (full zone) the off-plane lines and the face sections."""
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
    return rings, rejected


def _annotated(model, rings: list[NodalRing]) -> tuple[list[NodalRing], list[list[NodalRing]]]:
    """The rings classified (line or sheet), with their copies in the zone and their family, and the copies."""
    rings = [r if r.kind else classify_ring(model, r) for r in rings]
    copies = [ring_copies(r) for r in rings]
    # families: copies of one ring within its plane share band sectors, frequency range and length
    families: list[tuple] = []
    out = []
    for ring, c in zip(rings, copies):
        lo, hi = ring.frequency_range_khz
        sig = (ring.plane, ring.sectors, round(lo, _FAMILY_DECIMALS), round(hi, _FAMILY_DECIMALS),
               round(ring.length, _FAMILY_DECIMALS))
        if sig not in families:
            families.append(sig)
        out.append(replace(ring, copies_in_zone=len(c), family=families.index(sig)))
    return out, copies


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
    spacing : float
        Grid spacing (pi/a) of the plane searches, at most :data:`MAX_SPACING`; points are refined anyway.
    slices : sequence of (normal, offset), optional
        Slicing planes of the off-plane search (default :data:`OFFPLANE_SLICES`).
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
    if spacing > MAX_SPACING:
        raise ParameterError(f"spacing must be <= {MAX_SPACING} pi/a to resolve the rings, got {spacing!r}")
    rings, rejected = _searched_rings(model, window_khz, planes, full_zone, spacing, slices, rtol)
    rings, junctions = joined_report(model, rings, arc_junctions(model, rings))
    rings, copies = _annotated(model, rings)
    berry = [ring_berry_phases(model, r) for r in rings]
    contacts, rejected["contacts"] = ring_contacts(model, rings, rtol, copies, window_khz)
    census_doc = degeneracy_census(model, rings, window_khz) if (full_zone and census) else {}
    return NodalReport(rings, line_crossings(model, rings, rtol), contacts, berry, window_khz, rejected, census_doc,
                       junctions, line_triple_points(model, window_khz), ring_links(rings, copies))

"""Nodal sheets, the (111)-face ring, refined chain contacts, joined arcs and the zone census.

Physics asserted with the public bulk solver (``bulk_modes``), not with the finder's own numbers:
degeneracy to the reported tolerance, closure of the curves, quantised (or honestly undefined)
Berry phases, contacts that lie on both rings, and a census in which every grid minimum of a
gap is accounted for.
"""
import json
from copy import deepcopy

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from slabmodes.analysis.nodal import (DEGENERACY_RTOL, L_POINT, NodalRing, find_nodal_rings, fold_to_zone,
                                      high_symmetry_segments, ring_copies)
from slabmodes.analysis.nodal import _core as core, _sheets  # kernel tests reach the private kernels directly
from slabmodes.analysis.nodal._grid import distance_to_polyline
from slabmodes.analysis.nodal._symmetry import axis_rotations
from slabmodes.assembly import bulk_dynamical_matrix, bulk_modes
from slabmodes.io.nodal_report import report_table
from slabmodes.model import GranularModel


@pytest.fixture(scope="module")
def _report_once():
    """The default search (paper's parameters, 140-160 kHz), computed once for the module (about 6 s)."""
    return find_nodal_rings()


@pytest.fixture
def report(_report_once):
    """A deep copy per test: rings and chain points are frozen, but the census and junctions are dicts."""
    return deepcopy(_report_once)


def _relative_gap(model, k, lower_band_1based):
    f = bulk_modes(model, k)
    n = np.asarray(lower_band_1based) - 1
    rows = np.arange(len(f))
    return (f[rows, n + 1] - f[rows, n]) / f[rows, n], f[rows, n]


def test_fast_dynamical_matrix_equals_public_assembly():
    model = GranularModel()
    k = np.random.default_rng(8).uniform(-3, 3, (200, 3))
    D = bulk_dynamical_matrix(model, k)
    # the same sum in real arithmetic on precomputed blocks: equal to rounding
    assert np.abs(core.dynamical(model, k) - D).max() <= 1e-14 * np.abs(D).max()


def test_face_ring_is_the_second_ring_around_L(report):
    """The paper's two concentric rings near (111): a PT line at 146.9 kHz and a 5-6 sheet section at 157.4 kHz."""
    model = GranularModel()
    face = [r for r in report.rings if r.plane == "(111) face"]
    assert len(face) == 1
    ring = face[0]
    assert ring.closed and ring.band_pairs == [(5, 6)]
    gap, f = _relative_gap(model, ring.k_pi_over_a, ring.lower_band)
    assert np.all(np.abs(gap) <= DEGENERACY_RTOL)
    assert 157.3 < f.min() / 1e3 and f.max() / 1e3 < 157.4
    # an ordered closed curve: no step (closing step included) longer than 0.02 pi/a
    k = ring.k_pi_over_a
    assert np.linalg.norm(np.roll(k, -1, axis=0) - k, axis=1).max() < 0.02
    # in the hexagonal face around L, radius 0.587 pi/a
    normal = L_POINT / np.linalg.norm(L_POINT)
    assert np.allclose((k - L_POINT) @ normal, 0.0, atol=1e-12)
    radius = np.linalg.norm(k - L_POINT, axis=1)
    assert 0.58 < radius.min() and radius.max() < 0.595
    # concentric with the isolated PT ring of bands 4-5 (centre an L point, larger radius)
    line = [r for r in report.rings if r.plane == "off-plane"]
    assert line and line[0].kind == "line"
    centre = fold_to_zone(line[0].centre[None])[0]
    assert np.isclose(np.abs(centre), 1.0, atol=0.01).all()
    assert np.linalg.norm(line[0].k_pi_over_a - line[0].centre, axis=1).min() > 0.85


def test_sheet_is_a_surface_and_a_line_is_not(report):
    """Off the face the 5-6 degeneracy persists (a surface), with vanishing first-order coupling."""
    model = GranularModel()
    ring = next(r for r in report.rings if r.plane == "(111) face")
    normal = L_POINT / np.linalg.norm(L_POINT)
    directions = ring.k_pi_over_a[::16] - L_POINT
    r0 = np.linalg.norm(directions, axis=1)
    directions /= r0[:, None]
    for offset in (-0.05, 0.05):
        origin = np.tile(L_POINT + offset * normal, (len(directions), 1))
        t, k, ok = core.crossing_on_rays(model, origin, directions, r0, np.full(len(directions), 4))
        assert ok.all()
        gap, _ = _relative_gap(model, k, np.full(len(k), 5))
        assert np.all(gap <= 1e-12)  # exact crossings on a 2D set, not an avoided one
    assert np.all(_sheets.coupling_ratio(model, ring.k_pi_over_a, ring.lower_band - 1) < _sheets.SHEET_RATIO)
    line = next(r for r in report.rings if r.plane == "off-plane")
    assert np.all(_sheets.coupling_ratio(model, line.k_pi_over_a, line.lower_band - 1) > 1e-3)


def test_berry_phases_quantised_or_honestly_undefined(report):
    model = GranularModel()
    for ring, berry in zip(report.rings, report.berry):
        if ring.kind == "line":
            assert berry["linking"] == np.pi and berry["unlinked"] == 0.0, ring.centre
        if ring.kind == "sheet section":
            assert berry["linking"] is None and "undefined" in berry["note"]
    # why undefined: the linking loop around the face ring meets the sheet (an exact 5-6 crossing on it)
    ring = next(r for r in report.rings if r.plane == "(111) face")
    p, tangent = ring.k_pi_over_a[0], ring.tangents()[0]
    a = np.cross(tangent, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(tangent, a)

    def gap(phi):
        k = p + 0.01 * (np.cos(phi) * a + np.sin(phi) * b)
        return float(_relative_gap(model, k[None], [5])[0][0])

    phis = np.linspace(0, 2 * np.pi, 721)
    g = np.array([gap(x) for x in phis])
    m = int(np.argmin(g))
    best = minimize_scalar(gap, bounds=(phis[max(m - 1, 0)], phis[min(m + 1, 720)]), method="bounded",
                           options={"xatol": 1e-14})
    assert best.fun < 1e-9


def test_every_contact_is_degenerate_and_on_both_rings(report):
    model = GranularModel()
    assert report.ring_contacts
    start, end, labels = high_symmetry_segments()
    for c in report.ring_contacts:
        gap, f = _relative_gap(model, c.k_pi_over_a[None], [c.lower_band])
        assert gap[0] <= DEGENERACY_RTOL
        assert report.window_khz[0] <= f[0] / 1e3 <= report.window_khz[1]
        for index in c.rings:
            ring = report.rings[index]
            d = min(distance_to_polyline(c.k_pi_over_a[None], copy.k_pi_over_a, copy.closed)[0]
                    for copy in ring_copies(ring))
            assert d <= ring.trace_step, (c, index)
        if c.line:
            # a contact on a named line really is on it (refined on the line, not near it)
            kf = fold_to_zone(c.k_pi_over_a[None])[0]
            seg = [i for i, label in enumerate(labels) if label == c.line]
            dd = end[seg] - start[seg]
            t = np.clip(np.einsum("si,si->s", kf - start[seg], dd) / np.einsum("si,si->s", dd, dd), 0, 1)
            assert np.min(np.linalg.norm(start[seg] + t[:, None] * dd - kf, axis=1)) < 1e-7
        assert not core.symmetry_enforced(model, c.k_pi_over_a[None], np.array([c.lower_band - 1]),
                                          *axis_rotations())[0]
    # contacts on named lines and the PT ring piercing the (110) ring are pinned crossings of the two curves
    pinned = [c for c in report.ring_contacts if c.pinned]
    assert all(max(c.distance_to_rings) <= 1e-3 for c in pinned)
    assert all(c.pinned for c in report.ring_contacts if c.line.startswith(("Γ–X", "L–U", "L–K")))
    assert any(c.pinned and abs(c.frequency_khz - 146.931) < 1e-3 for c in report.ring_contacts)  # the PT ring around L on the (110) ring
    # the paper's orange square: the (001) ring of bands 3-4 meets its copies on Γ–X at 149.758 kHz
    square = [c for c in report.ring_contacts if c.line.startswith("Γ–X") and abs(c.frequency_khz - 149.758) < 1e-3]
    assert square and all(c.lower_band == 3 for c in square)


def test_line_crossings_are_accidental_degeneracies(report):
    model = GranularModel()
    k = np.array([c.k_pi_over_a for c in report.line_crossings])
    bands = np.array([c.lower_band for c in report.line_crossings])
    gap, _ = _relative_gap(model, k, bands)
    assert np.all(gap <= DEGENERACY_RTOL)
    assert not core.symmetry_enforced(model, k, bands - 1, *axis_rotations()).any()


def test_open_arcs_are_joined_into_a_closed_curve(report):
    model = GranularModel()
    assert not [r for r in report.rings if not r.closed]  # no arcs left
    joined = [r for r in report.rings if r.joined_from]
    assert joined
    for ring in joined:
        k = ring.k_pi_over_a
        steps = np.linalg.norm(np.concatenate([k[1:], k[:1] + ring.winding]) - k, axis=1)
        assert steps.max() < 0.075  # ordered and closed (on the zone's torus: closing step includes G)
        assert np.allclose(ring.winding, fold_to_zone(ring.winding[None])[0] + ring.winding - fold_to_zone(
            ring.winding[None])[0])
        gap, _ = _relative_gap(model, k, ring.lower_band)
        assert np.all(gap <= DEGENERACY_RTOL)
    # the (110) curve changes band pair (4-5 <-> 3-4) at triple points of Γ–L: three bands meet there
    assert any(r.band_pairs == [(3, 4), (4, 5)] for r in joined)
    triples = [j for j in report.junctions if j["what"].startswith("triple point")]
    assert triples
    for j in triples:
        f = bulk_modes(model, np.array(j["k_pi_over_a"]))
        spread = np.sort(f)[2:5]
        assert (spread[2] - spread[0]) / spread[0] < 1e-9
        assert abs(j["frequency_khz"] - 143.05) < 0.01


def test_census_finds_no_line_the_search_missed(report):
    pairs = report.census["pairs"]
    # bands 4-5 have only isolated lines here: every grid minimum is on a reported ring or on Γ–L/Γ–X
    assert pairs["4-5"]["minima"] > 10
    assert pairs["4-5"]["counts"]["new_line"] == 0 and pairs["4-5"]["counts"]["sheet"] == 0
    assert pairs["4-5"]["counts"]["unrefined"] <= 2
    # bands 3-4 and 5-6 carry nodal sheets in the window; their remaining minima are on reported rings
    for pair, (lo, hi) in (("3-4", (140.0, 149.0)), ("5-6", (148.0, 158.0))):
        assert pairs[pair]["counts"]["sheet"] > 10 and pairs[pair]["counts"]["new_line"] == 0
        assert lo <= pairs[pair]["sheet_khz"][0] and pairs[pair]["sheet_khz"][1] <= hi


def test_crossing_on_a_line_matches_bounded_minimisation():
    model = GranularModel()
    start, end = np.array([[0.0, 0.0, 0.0]]), np.array([[2.0, 0.0, 0.0]])
    t, k, ok = core.crossing_on_rays(model, start, end - start, np.array([0.72]), np.array([2]))
    assert ok[0]

    def gap(x):
        return float(_relative_gap(model, np.array([[2.0 * x, 0, 0]]), [3])[0][0])

    ref = minimize_scalar(gap, bounds=(0.70, 0.74), method="bounded", options={"xatol": 1e-14})
    assert abs(t[0] - ref.x) < 1e-7
    assert _relative_gap(model, k, [3])[0][0] < 1e-14


def test_report_json_is_strict(report):
    doc = json.loads(json.dumps(report.to_dict(), allow_nan=False))
    kinds = {r["kind"] for r in doc["rings"]}
    assert {"line", "sheet section"} <= kinds
    assert all(c["band_pair"] and len(c["distance_to_rings_pi_over_a"]) == 2 for c in doc["ring_contacts"])
    assert "(111) face" in report_table(report)
    assert isinstance(NodalRing, type)


def test_triple_points_on_symmetry_lines(report):
    """Γ–X: the A band crosses the doublet at 150.40 and 152.72 kHz; Γ–L at 143.05 kHz (three bands meet)."""
    model = GranularModel()
    found = {(q["line"].split()[0], round(q["frequency_khz"], 2)) for q in report.triple_points}
    assert {("Γ–X", 150.40), ("Γ–X", 152.72), ("Γ–L", 143.05)} <= found
    for q in report.triple_points:
        f = bulk_modes(model, np.array(q["k_pi_over_a"]))[np.array(q["bands"]) - 1]
        assert (f.max() - f.min()) / f.min() <= DEGENERACY_RTOL


def test_hopf_link_between_the_L_ring_and_the_110_ring(report):
    """The PT ring of bands 4-5 around L threads the (110) ring of bands 5-6 around X without touching it."""
    links = [q for q in report.links
             if {report.rings[i].plane for i in q["rings"]} == {"off-plane", "(110)"}]
    assert links
    for q in links:
        assert abs(abs(q["linking_number"]) - 1.0) < 1e-2  # quantised: the midpoint rule resolves it
        assert q["min_distance_pi_over_a"] > 0.2
        pairs = {report.rings[i].band_pairs[0] for i in q["rings"]}
        assert pairs == {(4, 5), (5, 6)}


@pytest.mark.slow
def test_no_second_line_of_bands_4_5_near_the_111_face(report):
    """Dense scan around L (slices parallel to (111), -0.55..+0.25 pi/a from the face, +-1.45 pi/a in the face).

    Away from the reported rings of bands 4-5 and from the C3/C4 axes (where the doublet is degenerate by
    symmetry) the 4-5 gap stays open: no isolated line of that pair was missed.  A missed line would show
    gaps of order slope * spacing / 2 ~ 0.02 kHz on this grid.
    """
    from scipy.spatial import cKDTree

    from slabmodes.analysis.nodal import point_group

    model = GranularModel()
    h = 0.02
    normal = L_POINT / np.linalg.norm(L_POINT)
    e1 = np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
    e2 = np.cross(normal, e1)
    a = np.arange(-1.45, 1.45 + 1e-9, h) + 0.123 * h
    c = np.arange(-0.55, 0.25 + 1e-9, h) + 0.071 * h
    A, B, C = np.meshgrid(a, a, c, indexing="ij")
    k = (L_POINT + A[..., None] * e1 + B[..., None] * e2 + C[..., None] * normal).reshape(-1, 3)
    f = bulk_modes(model, k) / 1e3
    ops = point_group()
    lines = [r for r in report.rings if 4 in r.lower_band]
    tree = cKDTree(np.concatenate([fold_to_zone(np.einsum("oij,nj->oni", ops, r.k_pi_over_a).reshape(-1, 3))
                                   for r in lines]))
    kf = fold_to_zone(k)
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, 1, -1], [1, -1, 1], [-1, 1, 1]], float)
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    d_axis = np.min(np.linalg.norm(kf[:, None, :] - (kf @ axes.T)[:, :, None] * axes[None], axis=2), axis=1)
    gap = f[:, 4] - f[:, 3]
    mid = 0.5 * (f[:, 4] + f[:, 3])
    away = (mid >= 140) & (mid <= 160) & (tree.query(kf)[0] > 0.05) & (d_axis > 0.05)
    assert away.sum() > 100_000
    assert gap[away].min() > 0.02  # kHz

"""Bulk nodal rings: degeneracy to tolerance, closed curves, quantised Berry phases, symmetry copies."""
import json

import numpy as np
import pytest

from slabmodes.analysis.nodal import (DEGENERACY_RTOL, MIRROR_PLANES, NodalReport, classify_ring, find_offplane_rings,
                                      find_plane_rings, fold_to_zone, ring_berry_phases)
from slabmodes.analysis.nodal import _core as core  # kernel tests reach the private kernels directly
from slabmodes.analysis.nodal._symmetry import axis_rotations
from slabmodes.assembly import bulk_modes
from slabmodes.cli import main
from slabmodes.io.nodal_report import report_table
from slabmodes.model import GranularModel

# the default grid: coarser ones merge the small rings around Σ into the Γ ring at chain points
SPACING = 0.025


@pytest.fixture(scope="module")
def _plane_rings_once():
    """Rings of both mirror planes, computed once for the module (read-only rings, in tuples)."""
    model = GranularModel()
    return {name: tuple(find_plane_rings(model, name, spacing=SPACING)[0]) for name in MIRROR_PLANES}


@pytest.fixture
def plane_rings(_plane_rings_once):
    """A fresh dict of fresh lists per test; the rings themselves are frozen, with read-only arrays."""
    return {name: list(rings) for name, rings in _plane_rings_once.items()}


def test_every_point_is_degenerate(plane_rings):
    model = GranularModel()
    for rings in plane_rings.values():
        assert rings
        for ring in rings:
            # independent check with the public bulk solver, not the finder's own numbers
            f = bulk_modes(model, ring.k_pi_over_a)
            n = ring.lower_band - 1
            rows = np.arange(len(f))
            gap = (f[rows, n + 1] - f[rows, n]) / f[rows, n]
            assert np.all(np.abs(gap) <= DEGENERACY_RTOL)
            assert np.allclose(ring.frequency_khz, f[rows, n] / 1e3, rtol=1e-6)


def test_rings_are_closed_ordered_curves(plane_rings):
    for rings in plane_rings.values():
        closed = [r for r in rings if r.closed]
        assert closed
        for ring in closed:
            k = ring.k_pi_over_a
            steps = np.linalg.norm(np.roll(k, -1, axis=0) - k, axis=1)  # includes last -> first
            # ordered: no jump longer than a few grid cells anywhere, including the closing step
            assert steps.max() < 3 * SPACING, ring.centre


def test_paper_rings_are_found(plane_rings):
    # (001): rings around Γ in 148-152 kHz; (110): two rings around X within 147-157 kHz
    r001 = [r for r in plane_rings["(001)"] if r.closed and np.linalg.norm(r.centre) < 0.05]
    assert any(r.band_pairs == [(5, 6)] and 148 < r.frequency_range_khz[1] < 152.5 for r in r001)
    r110 = [r for r in plane_rings["(110)"] if r.closed and np.isclose(abs(r.centre[0]), 2.0, atol=0.05)]
    assert len(r110) == 2
    lo = min(r.frequency_range_khz[0] for r in r110)
    hi = max(r.frequency_range_khz[1] for r in r110)
    assert 146 < lo < 148 and 156 < hi < 158


def _same_curve(a, b, tol=0.03):
    fa, fb = fold_to_zone(a), fold_to_zone(b)
    d = np.min(np.linalg.norm(fa[:, None] - fb[None], axis=2), axis=1)
    return np.max(d) < tol


@pytest.mark.parametrize("name,mirror", [
    ("(001)", np.diag([-1.0, 1.0, 1.0])),           # k_x -> -k_x keeps k_z = 0
    ("(001)", np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, 1.0]])),  # k_x <-> k_y
    ("(110)", np.diag([-1.0, 1.0, 1.0])),           # k_x -> -k_x keeps k_y = k_z
    ("(110)", -np.eye(3)),                          # inversion
])
def test_mirror_copies_are_found(plane_rings, name, mirror):
    rings = plane_rings[name]
    # closed rings only: arcs are the pieces left between symmetry-enforced (Γ–L) points, and the
    # cut points of mirror-image contours need not match
    for ring in (r for r in rings if r.closed):
        image = ring.k_pi_over_a @ mirror.T
        # the image is a nodal line of the same bands (symmetry), and the finder found it
        assert any(_same_curve(image, other.k_pi_over_a) for other in rings if other.sectors == ring.sectors), \
            (name, ring.centre)


def test_berry_phase_is_pi_on_linking_loops_and_zero_elsewhere(plane_rings):
    model = GranularModel()
    rings = [r for r in plane_rings["(001)"] + plane_rings["(110)"] if r.closed]
    lines = 0
    for ring in rings:
        ring = classify_ring(model, ring)
        b = ring_berry_phases(model, ring)
        if ring.kind == "line":
            lines += 1
            assert b["linking"] == pytest.approx(np.pi, abs=0)  # exactly pi: the sign of a real Wilson loop
            assert b["unlinked"] == 0.0
            assert b["pair_linking"] == 0.0  # both bands of the pair together: the two pi cancel
        elif ring.kind == "sheet section":
            # the nodal sheet that contains the ring crosses every small loop around it: undefined, said so
            assert b["linking"] is None and "undefined" in b["note"]
    assert lines >= 2  # the (001) ring around X and the (110) ring around X of bands 4-5


def test_berry_phase_of_symmetry_enforced_line_is_not_a_ring(model):
    # Γ–X along k_y: the transverse doublet is degenerate for every stiffness (2D irrep of C4v)
    k = np.array([[0.0, 1.0, 0.0], [0.0, 0.7, 0.0]])
    f = bulk_modes(model, k)
    doublet = np.argmin(np.diff(f[:, 2:], axis=1), axis=1) + 2
    assert np.all(core.symmetry_enforced(model, k, doublet, *axis_rotations()))


def test_accidental_points_are_not_symmetry_enforced(plane_rings):
    model = GranularModel()
    for ring in plane_rings["(001)"]:
        enforced = core.symmetry_enforced(model, ring.k_pi_over_a, ring.lower_band - 1, *axis_rotations())
        assert not enforced.any()


def test_offplane_ring_near_111_plane(plane_rings):
    model = GranularModel()
    avoid = plane_rings["(001)"] + plane_rings["(110)"]
    rings, _ = find_offplane_rings(model, (145.0, 148.0), avoid=avoid, spacing=SPACING,
                                   slices=[(np.array([1.0, 1.0, 1.0]), 1.7)])
    assert rings
    ring = rings[0]
    assert ring.closed
    assert ring.angle_to_111_deg < 5.0
    f = bulk_modes(model, ring.k_pi_over_a)
    n = ring.lower_band - 1
    rows = np.arange(len(f))
    assert np.all((f[rows, n + 1] - f[rows, n]) / f[rows, n] <= DEGENERACY_RTOL)
    assert ring_berry_phases(model, ring)["linking"] == np.pi


def test_report_json_and_table(plane_rings):
    rings = plane_rings["(001)"]
    model = GranularModel()
    report = NodalReport(rings, [], [], [ring_berry_phases(model, r) for r in rings], (140.0, 160.0))
    doc = json.loads(json.dumps(report.to_dict(), allow_nan=False))
    assert len(doc["rings"]) == len(rings)
    assert all(r["max_gap_relative"] <= DEGENERACY_RTOL for r in doc["rings"])
    assert "(001)" in report_table(report)


def test_vtk_round_trip_and_plane_plot(plane_rings, tmp_path):
    import meshio

    from slabmodes.plots import nodal_plots

    rings = plane_rings["(110)"][:1]
    report = NodalReport(rings, [], [], [{"linking": None, "unlinked": None}], (140.0, 160.0))
    path = nodal_plots.write_vtk(tmp_path / "rings.vtu", report)
    mesh = meshio.read(path)
    copies = nodal_plots.zone_copies(report)
    assert len(mesh.points) == sum(len(c.k_pi_over_a) for _, c in copies)
    assert np.allclose(mesh.point_data["frequency_khz"], np.concatenate([c.frequency_khz for _, c in copies]))
    png = nodal_plots.write_plane_plot(tmp_path / "plane.png", report, "(110)")
    assert png.stat().st_size > 10_000


def test_render_3d(plane_rings, tmp_path):
    from slabmodes.plots import nodal_plots

    try:
        from slabmodes.plots.render import _pyvista

        _pyvista()
    except Exception as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"pyvista off-screen rendering unavailable: {exc}")
    rings = [r for r in plane_rings["(001)"] if r.closed][:1]
    report = NodalReport(rings, [], [], [{}], (140.0, 160.0))
    png = nodal_plots.write_render(tmp_path / "chains.png", report, window_size=(400, 300))
    from slabmodes.io._common import read_png

    image = read_png(png)
    assert image.shape[:2] == (300, 400)
    assert np.ptp(image) > 0  # something was drawn


def test_cli_rejects_bad_window(capsys):
    code = main(["nodal", "--window", "160", "140"])
    assert code == 2
    assert "window" in capsys.readouterr().err

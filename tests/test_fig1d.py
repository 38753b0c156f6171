"""Fig. 1d as the paper draws it: one figure per ring family, the paper's chain-point symbols, the Hopf link,
the nodal sheets as iso-surfaces; figures not blank, of the requested size, with nothing cut off or overlapping.

The report is rebuilt from the stored reference of the default search (tests/data/nodal_reference.json.gz,
bit-identical to what `find_nodal_rings()` returns, tests/test_nodal_reference.py): no 11 s search per run.
"""
from copy import deepcopy
import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from slabmodes.analysis.nodal import ChainPoint, NodalReport, NodalRing, point_group
from slabmodes.assembly import bulk_dynamical_matrix
from slabmodes.plots import bandplot
from slabmodes.plots import nodal_figures as nf
from slabmodes.plots.nodal_plots import plane_figure
from slabmodes.model import GranularModel
from slabmodes.units import omega2_to_hz

REFERENCE = Path(__file__).parent / "data" / "nodal_reference.json.gz"


def _ring(r: dict) -> NodalRing:
    return NodalRing(plane=r["plane"], k_pi_over_a=r["k_pi_over_a"], frequency_khz=r["frequency_khz"],
                     gap_relative=r["gap_relative"], lower_band=r["lower_band"], closed=r["closed"],
                     sectors=r["sectors"], kind=r["kind"], sheet_fraction=r["sheet_fraction"], winding=r["winding"],
                     normal=r["normal"], copies_in_zone=r["copies_in_zone"], family=r["family"])


def _point(c: dict) -> ChainPoint:
    return ChainPoint(c["k_pi_over_a"], c["frequency_khz"], c["gap_relative"], c["line"], tuple(c["rings"]),
                      tuple(c["distance_to_rings_pi_over_a"]), (c["band_pair"] or [0])[0], c["pinned"])


@pytest.fixture(scope="module")
def _report_once() -> NodalReport:
    """The stored reference report, read once for the module."""
    with gzip.open(REFERENCE, "rt", encoding="utf-8") as fh:
        doc = json.load(fh)["default"]
    d = doc["to_dict"]
    rings = [_ring(r) for r in doc["rings"]]
    return NodalReport(rings, [_point(c) for c in d["line_crossings"]], [_point(c) for c in d["ring_contacts"]],
                       [{} for _ in rings], tuple(d["window_khz"]), links=d["links"])


@pytest.fixture
def report(_report_once) -> NodalReport:
    """A deep copy per test (the report holds lists and dicts)."""
    return deepcopy(_report_once)


def _bands_hz(k) -> np.ndarray:
    return omega2_to_hz(np.linalg.eigvalsh(bulk_dynamical_matrix(GranularModel(), np.atleast_2d(k))))


def _texts_inside(fig) -> None:
    """Titles, axis labels, annotations and legends lie inside the canvas: nothing is cut off."""
    renderer = fig.canvas.get_renderer()
    width, height = fig.canvas.get_width_height()
    texts = [fig._suptitle] + [t for legend in fig.legends for t in legend.get_texts()]
    for ax in fig.axes:
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label] + list(ax.texts)
        if hasattr(ax, "zaxis"):
            texts.append(ax.zaxis.label)
    checked = 0
    for t in texts:
        if t is None or not t.get_visible() or not t.get_text().strip():
            continue
        box = t.get_window_extent(renderer)
        assert box.x0 >= -1 and box.y0 >= -1 and box.x1 <= width + 1 and box.y1 <= height + 1, t.get_text()
        checked += 1
    assert checked >= 4


def test_chain_points_carry_the_papers_symbols(report):
    """Square on Γ–X, triangle on Γ–K where the (001) and (110) rings join; diamonds / hexagons on L–U / L–K."""
    points = nf.symbol_points(report)
    by_line = {line: [p for p in points if p.line == line] for line in nf.CHAIN_SYMBOLS}
    # Γ–X: rings 0 ((001)) and 11 ((110)) cross at one point, 149.758 kHz: the chain link (square)
    squares = by_line["Γ–X (Δ)"]
    assert squares and all(p.linked and abs(p.frequency_khz - 149.758) < 1e-3 for p in squares)
    assert {p.ring for p in squares} == {0, 11}
    # Γ–K: the two families join again at 147.600 kHz (triangle, filled); lone crossings stay open
    joined = [p for p in by_line["Γ–K (Σ)"] if abs(p.frequency_khz - 147.600) < 1e-3]
    assert {p.ring for p in joined} == {0, 11} and all(p.linked for p in joined)
    assert any(not p.linked for p in by_line["Γ–K (Σ)"])  # e.g. ring 3 alone at 149.544 kHz
    # L–U and L–K: the (110) ring 8 meets the (111)-face ring 10 at 157.359 kHz
    for line in ("L–U", "L–K"):
        links = [p for p in by_line[line] if p.linked]
        assert links and all(abs(p.frequency_khz - 157.359) < 1e-3 for p in links)
    # every symbol sits on its drawn ring (within a trace step) at a degeneracy of the bulk bands
    for p in points:
        ring = report.rings[p.ring]
        assert np.linalg.norm(ring.k_pi_over_a - p.k_pi_over_a, axis=1).min() <= ring.trace_step
        f = _bands_hz(p.k_pi_over_a)[0]
        assert np.min(np.abs(np.diff(f)) / f[1:]) < 1e-9
        assert np.min(np.abs(f - 1e3 * p.frequency_khz)) < 1e-6 * f.max()


def test_l_points_are_named_from_the_l_point_beside_them(report):
    """L–U and L–K agree modulo G (they lie in faces that are translates of each other): around one L,
    diamonds sit on the three L–U directions and hexagons on the three L–K ones."""
    from slabmodes.lattice import FCC_POINTS_PI_OVER_A

    L = FCC_POINTS_PI_OVER_A["L"]
    near = nf._symbols_near(nf.symbol_points(report), L, 1.0)
    linked = [p for p in near if p.linked]
    assert sorted(p.line for p in linked) == ["L–K"] * 3 + ["L–U"] * 3
    for p in linked:
        end = FCC_POINTS_PI_OVER_A["U" if p.line == "L–U" else "K"]
        images = end @ point_group().transpose(0, 2, 1)
        d = (p.k_pi_over_a - L) / np.linalg.norm(p.k_pi_over_a - L)
        cos = (images - L) @ d / np.linalg.norm(images - L, axis=1)
        assert cos.max() > 1 - 1e-6


@pytest.mark.parametrize("family", list(nf.FAMILIES))
def test_family_figures_are_readable(report, family, tmp_path):
    fig = nf.family_figure(report, family, figsize=(10.0, 5.0))
    image = bandplot.read(bandplot.write(tmp_path / f"{family}.png", fig, dpi=100))
    assert image.shape == (500, 1000, 4)  # the requested size
    assert np.mean(image[..., :3].min(axis=2) < 0.9) > 0.03  # not blank
    _texts_inside(fig)
    # the legend of the symbols sits below both panels: it hides no data
    renderer = fig.canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    for ax in fig.axes[:2]:
        assert legend.y1 <= ax.get_window_extent(renderer).y0 + 1


@pytest.mark.parametrize("plane", ["(001)", "(110)"])
def test_plane_plots_have_whole_titles_and_labels_apart(report, plane, tmp_path):
    fig = plane_figure(report, plane, figsize=(8.0, 8.4))
    image = bandplot.read(bandplot.write(tmp_path / "p.png", fig, dpi=100))
    assert image.shape == (840, 800, 4)
    _texts_inside(fig)
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    labels = [t for t in ax.texts if t.get_text().isdigit()]
    assert len(labels) == sum(r.plane == plane for r in report.rings)
    boxes = [t.get_window_extent(renderer) for t in labels]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), (labels[i].get_text(), labels[j].get_text())
    assert fig.legends[0].get_window_extent(renderer).y1 <= ax.get_window_extent(renderer).y0 + 1


def test_knot_diagram_shows_over_and_under():
    """Two linked circles cross twice in the picture, one over and one under; unlinked ones do not alternate."""
    from matplotlib.figure import Figure

    t = np.linspace(0, 2 * np.pi, 200)
    a = np.column_stack([np.cos(t), np.sin(t), np.zeros_like(t)])  # in the x-y plane, seen from +z
    linked = np.column_stack([1 + np.cos(t), np.zeros_like(t), np.sin(t)])  # x-z plane through a's disc
    stacked = np.column_stack([0.5 + np.cos(t), np.sin(t), np.full_like(t, -1.0)])  # below a, not linked
    ax = Figure().add_subplot()
    assert nf._knot_diagram(ax, [a, linked], ("b", "r")) == 1
    assert nf._knot_diagram(ax, [a, stacked], ("b", "r")) == 2  # a is in front at both crossings


def test_hopf_link_on_its_own(report, tmp_path):
    fig = nf.hopf_figure(report, figsize=(9.0, 4.5))
    image = bandplot.read(bandplot.write(tmp_path / "hopf.png", fig, dpi=100))
    assert image.shape == (450, 900, 4) and np.mean(image[..., :3].min(axis=2) < 0.9) > 0.02
    assert "+1.000" in fig._suptitle.get_text()
    _texts_inside(fig)


def test_sheets_are_iso_surfaces_at_the_degenerate_frequency(tmp_path):
    """Vertices of the drawn sheets: bands 2j-1, 2j degenerate there, at f*, inside the zone."""
    pytest.importorskip("pyvista")
    from slabmodes.plots.sheet_plots import sheet_surfaces, write_sheets_render

    model = GranularModel()
    rng = np.random.default_rng(7)
    for j, surface in enumerate(sheet_surfaces(model, n=20)):
        k = np.asarray(surface.points)
        assert len(k) > 100
        assert np.all(np.abs(k).max(axis=1) <= 2.0 + 0.05) and np.all(np.abs(k).sum(axis=1) <= 3.0 + 0.05)
        pick = rng.choice(len(k), 25, replace=False)
        f = _bands_hz(k[pick])
        pair = f[:, 2 * j:2 * j + 2]
        assert np.all(np.abs(pair[:, 1] - pair[:, 0]) / pair[:, 0] < 1e-6)
        assert np.allclose(pair.mean(axis=1) / 1e3, surface.point_data["f* (kHz)"][pick], rtol=1e-6)
    image = bandplot.read(write_sheets_render(tmp_path / "sheets.png", model, n=16, window_size=(900, 320)))
    assert image.shape[:2] == (320, 900) and np.ptp(image[..., :3]) > 0.5


@pytest.mark.parametrize("render", [True, False])
def test_write_fig1d_writes_every_figure(report, tmp_path, render):
    if render:
        pytest.importorskip("pyvista")
    written = nf.write_fig1d(tmp_path, report, sheet_grid=12, render=render)
    assert [p.name for p in written] == list(nf.FIG1D_FILES)
    assert all(p.stat().st_size > 20_000 for p in written)

"""Band plots (matplotlib Agg): images of the requested size that show something, projected bulk edges, CLI."""
import dataclasses
import json
import importlib

import numpy as np
import pytest

from slabmodes import GranularModel, Slab, solve, solve_path, surface_path
from slabmodes.cli import main
from slabmodes.io import save_result
from slabmodes.plots import bandplot


@pytest.fixture
def bands(rng):
    slab = Slab(16).finalized()
    b = solve_path(slab, surface_path("Γ̄-X̄", n_points=9), (0.0, 200.0))
    classes = np.where(b.weight_top + b.weight_bottom > 0.6, "trivial", "bulk")
    return dataclasses.replace(b, extra={"class": classes})


def not_blank(image):
    """More than a background: several distinct colours covering a real part of the canvas."""
    rgb = image[..., :3]
    ink = np.mean(np.any(rgb < 0.9, axis=2))
    return rgb.std() > 0.05 and ink > 0.02 and len(np.unique((rgb * 255).astype(int).reshape(-1, 3), axis=0)) > 20


def test_projected_gap_at_kx_1_9_matches_the_paper():
    """The bulk gap that hosts the surface state at k_x = 1.9 pi/a: 138.4-145.48 kHz (common notes, Fig. 2)."""
    lo, hi = bandplot.projected_bulk_edges(GranularModel(), [[1.9, 0.0]], n_kz=256)
    top_of_lower, bottom_of_upper = hi[0, 2] / 1e3, lo[0, 3] / 1e3  # between bands 3 and 4
    # Sampled, not refined: a k_z step of 4/256 pi/a moves these edges by far less than 0.05 kHz.
    assert top_of_lower == pytest.approx(138.4, abs=0.05)
    assert bottom_of_upper == pytest.approx(145.48, abs=0.05)


def test_thick_slab_bulk_modes_lie_in_the_projection():
    slab = Slab(40).finalized()
    modes = solve(slab, [1.9, 0.0], (0.0, 250.0))
    lo, hi = bandplot.projected_bulk_edges(slab.model, [[1.9, 0.0]], n_kz=257)
    f = modes.frequencies_hz
    from slabmodes.analysis import surface_weights

    wt, wb = surface_weights(slab, modes.vectors)
    inside = np.any((f[:, None] >= lo[0] * (1 - 1e-3)) & (f[:, None] <= hi[0] * (1 + 1e-3)), axis=1)
    assert np.all(inside | (wt + wb > 0.5))  # what lies outside the projection is surface-localised
    assert np.sum(~inside) >= 4  # and the gap states are there


@pytest.mark.parametrize("dpi", [72, 150])
def test_band_png_has_requested_size_and_content(tmp_path, bands, dpi):
    path = bandplot.write(tmp_path / "bands.png", bands, dpi=dpi, figsize=(4.0, 3.0))
    image = bandplot.read(path)
    assert image.shape == (3 * dpi, 4 * dpi, 4)
    assert not_blank(image)


def test_band_plot_variants_differ(tmp_path, bands):
    plain = dataclasses.replace(bands, extra={})
    images = {}
    for name, b, opts in [("classes", bands, {}), ("plain", plain, {}), ("side", plain, {"colour_by": "side"}),
                          ("noshade", plain, {"projected": False})]:
        images[name] = bandplot.read(bandplot.write(tmp_path / f"{name}.png", b, dpi=60, **opts))
    for name in ("classes", "noshade"):
        assert np.abs(images[name] - images["plain"]).max() > 0.1, name  # markers and shading are drawn
    assert all(not_blank(im) for im in images.values())


def test_pdf_and_bulk_figure(tmp_path):
    pdf = bandplot.write(tmp_path / "bulk.pdf", bandplot.bulk_figure())
    assert pdf.read_bytes()[:5] == b"%PDF-"
    image = bandplot.read(bandplot.write(tmp_path / "bulk.png", bandplot.bulk_figure(), dpi=50))
    assert image.shape == (200, 320, 4) and not_blank(image)


def test_plot_cli_replots_a_saved_result_without_solving(tmp_path, bands, capsys, monkeypatch):
    saved = save_result(tmp_path / "bands.h5", bands)
    solve_module = importlib.import_module("slabmodes.solvers")

    def no_solve(*a, **k):
        raise AssertionError("re-plotting must not solve")

    monkeypatch.setattr(solve_module, "solve_path", no_solve)
    code = main(["plot", str(saved), "--ylim", "50", "160", "--dpi", "50", "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["solved"] is False
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bands.h5", "bands.pdf", "bands.png"]


def test_plot_cli_solves_without_vectors_when_no_weight_is_drawn(tmp_path, capsys, monkeypatch):
    solve_module = importlib.import_module("slabmodes.solvers")

    seen = {}
    real = solve_module.solve_path

    def spy(*args, **kwargs):
        seen["weights"] = kwargs.get("weights")
        return real(*args, **kwargs)

    monkeypatch.setattr(solve_module, "solve_path", spy)
    out = tmp_path / "s.png"
    code = main(["plot", "--layers", "10", "--points", "5", "--colour-by", "none", "--save", str(tmp_path / "s.npz"),
                 "-o", str(out), "--dpi", "40"])
    assert code == 0 and seen["weights"] is False
    assert out.exists() and (tmp_path / "s.npz").exists()
    code = main(["plot", "--bulk", "-o", str(tmp_path / "b.png"), "--dpi", "40"])
    assert code == 0 and (tmp_path / "b.png").exists()


@pytest.mark.parametrize("argv", [["plot"], ["plot", "--bulk", "--layers", "3"], ["plot", "missing.npz"],
                                  ["plot", "--bulk", "-o", "x.svg"]])
def test_plot_cli_rejects_bad_input(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    code = main(argv)
    assert code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def _numbered_axes_and_free_legends(fig):
    """Some axis has numeric tick labels and a label in pi/a; no legend box overlaps a data axes."""
    renderer = fig.canvas.get_renderer()
    fig.canvas.draw()
    numbered = []
    for ax in fig.axes:
        for axis in [ax.xaxis] + [child.xaxis for child in ax.child_axes]:
            texts = [t.get_text().replace("\u2212", "-") for t in axis.get_ticklabels()]
            if sum(t.replace(".", "", 1).lstrip("-").isdigit() for t in texts) >= 3 and "pi/a" in axis.label.get_text():
                numbered.append(axis)
    assert numbered, "no numbered k axis in pi/a"
    data_axes = [ax for ax in fig.axes if ax.get_ylabel()]
    assert all("kHz" in ax.get_ylabel() for ax in data_axes)
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in data_axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), "a legend covers the data"


def test_every_band_plot_has_a_numbered_k_axis_units_and_a_legend_off_the_data(tmp_path, bands):
    """Issue #15 §4: slab bands, the bulk bands (Fig. 1b) and the spectral map."""
    from slabmodes.io import SpectralMap
    from slabmodes.plots._figures import spectral_figure

    _numbered_axes_and_free_legends(bandplot.bands_figure(bands))
    bulk = bandplot.bulk_figure(figsize=(6.4, 4.0))
    _numbered_axes_and_free_legends(bulk)
    assert {line.get_label() for line in bulk.axes[0].lines} >= {"square: Γ–X", "triangle: Γ–K", "diamond: L–U",
                                                                  "hexagon: L–K"}  # the paper's symbols
    path = surface_path("Γ̄-X̄", n_points=5)
    f = np.linspace(60e3, 150e3, 7)
    spectral = SpectralMap(k_pi_over_a=path.k_pi_over_a, distance_pi_over_a=path.distance,
                           tick_distance_pi_over_a=path.tick_distance, tick_labels=tuple(path.tick_labels),
                           frequencies_hz=f, spectral_function_per_hz=np.ones((5, 7)), termination="free",
                           side="top", broadening_khz=0.1, model=GranularModel().to_dict(),
                           surface_state_k_index=np.array([1, 2]), surface_state_frequency_hz=np.array([7e4, 8e4]))
    fig = spectral_figure(spectral)
    _numbered_axes_and_free_legends(fig)
    image = bandplot.read(bandplot.write(tmp_path / "spectral.png", fig, dpi=50))
    assert image.shape == (230, 280, 4) and not_blank(image)


def _spectral(n_k, binding=None):
    from slabmodes.io import SpectralMap

    path = surface_path("Γ̄-X̄", n_points=max(n_k, 2))
    k = path.k_pi_over_a[:n_k]
    idx = np.array([0, 0, 0]) if n_k == 1 else np.array([0, 1, 1])
    labels = {} if binding is None else dict(
        surface_state_sector=np.array(["even", "odd", "even"]), surface_state_binding=np.array(binding),
        surface_state_in_gap=np.array(binding) == "bound")
    return SpectralMap(k_pi_over_a=k, distance_pi_over_a=path.distance[:n_k] if n_k > 1 else np.zeros(1),
                       tick_distance_pi_over_a=path.tick_distance if n_k > 1 else np.zeros(1),
                       tick_labels=tuple(path.tick_labels) if n_k > 1 else ("",),
                       frequencies_hz=np.linspace(60e3, 150e3, 7), spectral_function_per_hz=np.ones((n_k, 7)),
                       termination="free", side="top", broadening_khz=0.1, model=GranularModel().to_dict(),
                       band_min_hz=np.full((n_k, 6), 90e3), band_max_hz=np.full((n_k, 6), 95e3),
                       surface_state_k_index=idx, surface_state_frequency_hz=np.array([7e4, 1.13e5, 1.34e5]),
                       **labels)


@pytest.mark.parametrize("n_k", [5, 1])
def test_spectral_poles_are_drawn_by_binding(n_k):
    """Bound poles, bound-in-continuum poles and resonances get their own marker (map) or line (A(f)) and legend entry."""
    from slabmodes.plots._figures import POLE_STYLES, spectral_figure

    fig = spectral_figure(_spectral(n_k, ["bound", "bound_in_continuum", "resonance"]))
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    for name in POLE_STYLES:
        assert POLE_STYLES[name]["label"] in labels
    lines = {line.get_label(): line for line in fig.axes[0].lines}
    if n_k > 1:  # one marker set per binding, at its poles
        marks = [lines[POLE_STYLES[name]["label"]] for name in POLE_STYLES]
        assert len({m.get_marker() for m in marks}) == 3
        assert [list(m.get_ydata()) for m in marks] == [[70.0], [113.0], [134.0]]
    else:  # one vertical line style per binding
        assert len({lines[POLE_STYLES[name]["label"]].get_linestyle() for name in POLE_STYLES}) == 3
    # A file written before the labels: every pole alike, under one entry.
    old = spectral_figure(_spectral(n_k))
    old_labels = [t.get_text() for t in old.legends[0].get_texts()]
    assert not set(old_labels) & {s["label"] for s in POLE_STYLES.values()}
    assert {"surface states (poles)", "surface-state poles"} & set(old_labels)


def test_plot_of_a_symmetric_slab_colours_by_side_as_the_scenes_do(tmp_path, bands, capsys):
    """`plot RESULT` (colour auto) of a free/free slab: red top / blue bottom / half-and-half pairs, the
    colouring a scene's band plot uses ("side"), not the total surface weight."""
    from slabmodes.plots import result_figure

    assert bands.top == bands.bottom
    legend = lambda fig: {t.get_text() for leg in fig.legends for t in leg.get_texts()}  # noqa: E731
    auto = legend(result_figure(bands, colour_by="auto"))
    assert auto == legend(result_figure(bands, colour_by="side"))
    assert "both surfaces (degenerate or split pair)" in auto
    assert not any(label.startswith("surface (") for label in auto)
    assert any(label.startswith("surface (") for label in legend(result_figure(bands, colour_by="surface")))
    saved = save_result(tmp_path / "sym.npz", bands)
    for name, extra in (("auto.png", []), ("side.png", ["--colour-by", "side"])):
        assert main(["plot", str(saved), "--dpi", "40", "--quiet", "-o", str(tmp_path / name), *extra]) == 0
    assert np.array_equal(bandplot.read(tmp_path / "auto.png"), bandplot.read(tmp_path / "side.png"))

"""Every figure-making command, run small, and what can be checked of its figures mechanically.

Each test runs a real command (``slabmodes run``, ``plot``, ``spectral``, ``sweep``, ``drive``,
``transient``) with ``Figure.savefig`` recorded, then checks every figure it saved: the PNG has the
size its inches and dpi say, no text leaves the canvas, no legend covers data, and every labelled
artist is in a legend (tests/_figure_checks.py).  What the figures mean is tested where they are
made (test_plots, test_sector_plots, test_fig1d, ...); the look is checked by eye.
"""
from __future__ import annotations

import numpy as np
import pytest

from slabmodes.cli import main

from _figure_checks import check_figure, recording_savefig

_SLAB = """[[slab]]
label = "{label}"
layers = 12
top = "{top}"
bottom = "free"
"""

_SCENE = """[scene]
name = "figures"

{slabs}
[analysis]
classify = true

[k]
path = "Γ̄-X̄"
n_points = 9

[window]
f_min_khz = 0.0
f_max_khz = 200.0

[outputs.band_plot]
file = "bands.png"
colour_by = "class"
shade_bulk = true
"""


def _run(monkeypatch, capsys, *argv):
    with recording_savefig(monkeypatch) as saved:
        code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 0, err
    pngs = [(fig, size, dpi) for fig, size, dpi in saved if size is not None]
    assert pngs, "no PNG figure was saved"
    return pngs


def _checked(saved):
    for fig, size, dpi in saved:
        check_figure(fig)
        w, h = fig.get_size_inches() * (dpi or fig.dpi)
        assert size == pytest.approx((w, h), abs=1), fig.axes[0].get_title()
    return saved


def _scene(tmp_path, tops):
    slabs = "\n".join(_SLAB.format(label=t, top=t) for t in tops)
    path = tmp_path / "figures.toml"
    path.write_text(_SCENE.format(slabs=slabs), encoding="utf-8")
    return path


def test_scene_band_plot_of_one_slab_has_the_gap_zoomed_beside_it(tmp_path, monkeypatch, capsys):
    saved = _checked(_run(monkeypatch, capsys, "run", _scene(tmp_path, ["free"]), "--output", tmp_path / "out",
                          "--no-cache", "--quiet"))
    fig = saved[0][0]
    titles = [ax.get_title() for ax in fig.axes]
    assert any("zoomed" in t for t in titles), titles  # the 16-layer free slab has topological states
    legend = {t.get_text() for lg in fig.legends for t in lg.get_texts()}
    assert {"topological surface state", "both surfaces (degenerate or split pair)"} <= legend


def test_scene_band_plot_of_several_slabs_is_one_figure_with_one_legend(tmp_path, monkeypatch, capsys):
    saved = _checked(_run(monkeypatch, capsys, "run", _scene(tmp_path, ["free", "fixed"]), "--output",
                          tmp_path / "out", "--no-cache", "--quiet"))
    assert len(saved) == 1
    fig = saved[0][0]
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    assert len([ax for ax in fig.axes if ax.get_title()]) == 2
    # every label at least 10 px high at the saved resolution (issue 29: Fig. 3's were 7 px)
    dpi = saved[0][2] or fig.dpi
    sizes = [t.get_fontsize() for t in fig.legends[0].get_texts()]
    assert min(sizes) * dpi / 72 >= 10


def test_plot_command_figures_bulk_and_slab(tmp_path, monkeypatch, capsys):
    _checked(_run(monkeypatch, capsys, "plot", "--bulk", "-o", tmp_path / "bulk.png", "--quiet"))
    slab = _checked(_run(monkeypatch, capsys, "plot", "--layers", "10", "--points", "5", "--window", "0", "200",
                         "--colour-by", "side", "-o", tmp_path / "slab.png", "--quiet"))
    # the bulk dots are the legend's grey (issue 29: they were mauve beside a grey legend entry)
    from slabmodes.plots.bandplot import BULK_RGB

    fig = slab[0][0]
    grey = [h for lg in fig.legends for h, t in zip(lg.legend_handles, lg.get_texts()) if t.get_text() == "bulk-like"]
    assert grey and np.allclose(grey[0].get_color(), BULK_RGB)


def test_spectral_maps_along_a_path_at_one_k_and_over_the_zone(tmp_path, monkeypatch, capsys):
    _checked(_run(monkeypatch, capsys, "spectral", "--points", "5", "--nf", "41", "--poles", "-o",
                  tmp_path / "path.npz", "--quiet"))
    one_k = _checked(_run(monkeypatch, capsys, "spectral", "--k", "1.9", "0", "--window", "135", "150", "--nf", "61",
                          "--poles", "-o", tmp_path / "k.npz", "--quiet"))
    assert "1.9" in one_k[0][0].axes[0].get_title()  # the k∥ of the curve is in its title
    # the nodal-ring overlay (a bulk ring search, tested in test_surface_cuts) is left out: seconds here
    _checked(_run(monkeypatch, capsys, "spectral", "--frequency", "141", "--grid", "15", "--ring-window-khz", "0",
                  "-o", tmp_path / "iso.npz", "--quiet"))
    # the map's file is drawn again by plot (it once was 'not a slabmodes result file')
    _checked(_run(monkeypatch, capsys, "plot", tmp_path / "iso.npz", "-o", tmp_path / "iso-again.png", "--quiet"))


def test_sweep_figures_one_and_two_knobs(tmp_path, monkeypatch, capsys):
    one = _checked(_run(monkeypatch, capsys, "sweep", "--vary", "poisson_ratio", "0.1", "0.4", "3", "--k", "1.9", "0",
                        "--plot", tmp_path / "one.png", "--quiet"))
    two = _checked(_run(monkeypatch, capsys, "sweep", "--vary", "bridge_radius", "0.04", "0.1", "3", "--vary",
                        "poisson_ratio", "0.1", "0.4", "3", "--k", "1.9", "0", "--plot", tmp_path / "two.png",
                        "-o", tmp_path / "two.npz", "--quiet"))
    labels = [ax.get_xlabel() + ax.get_ylabel() for fig, _, _ in one + two for ax in fig.axes]
    assert not any("(1)" in text or "(1 (" in text for text in labels), labels  # physicist units: ν, r_s/r_b
    _checked(_run(monkeypatch, capsys, "plot", tmp_path / "two.npz", "-o", tmp_path / "two-again.png", "--quiet"))


def test_driven_field_maps(tmp_path, monkeypatch, capsys):
    saved = _checked(_run(monkeypatch, capsys, "drive", "--layers", "6", "--length", "90", "--margin", "30",
                          "--aperture", "10", "--frequency", "141", "--k", "1.9", "0", "--output", tmp_path / "fig4",
                          "--quiet"))
    for fig, _, _ in saved:
        entries = {t.get_text() for lg in fig.legends for t in lg.get_texts()}
        assert entries, "a field map without a key for its lines and markers"


def test_plot_of_saved_field_maps(tmp_path, monkeypatch, capsys):
    """The scene's launch.npz (FieldMaps) drawn again by plot, with the margins in its key."""
    from slabmodes.io import FieldMaps, save_result
    from slabmodes.model import GranularModel

    rng = np.random.default_rng(29)
    maps = tuple(rng.random((8, 60)) for _ in range(2))
    fields = FieldMaps(tags=("free_140p956kHz", "fixed_145p000kHz"), frequencies_hz=np.array([140956.0, 145e3]),
                       displacement_maps_m=maps, rotation_maps_rad=maps, profiles=tuple(np.full(8, 1 / 8) for _ in maps),
                       model=GranularModel().to_dict(), options={"margin_columns": 10})
    save_result(tmp_path / "launch.npz", fields)
    saved = _checked(_run(monkeypatch, capsys, "plot", tmp_path / "launch.npz", "-o", tmp_path / "launch.png",
                          "--quiet"))
    assert [ax.get_title() for ax in saved[0][0].axes if ax.get_title()] == ["free: 140.956 kHz", "fixed: 145.000 kHz"]


def test_transient_band_diagram(tmp_path, monkeypatch, capsys):
    _run(monkeypatch, capsys, "transient", "--size", "40", "2", "8", "--k-y", "0", "--frequency", "141",
         "--duration-ms", "0.1", "-o", tmp_path / "tr.npz", "--figure", tmp_path / "tr.png", "--quiet")
    _checked(_run(monkeypatch, capsys, "plot", tmp_path / "tr.npz", "-o", tmp_path / "tr-again.png", "--quiet"))


def test_checks_are_not_vacuous():
    """A legend on the data, a label cut off and an unlisted labelled line are each caught."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from _figure_checks import labelled_artists_missing_from_legends, legends_over_data, texts_outside_canvas

    fig = Figure(figsize=(3, 2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(np.arange(3), label="drawn")
    ax.plot(np.arange(3) + 1, label="not in the legend")
    ax.legend(handles=ax.lines[:1], loc="center")
    ax.set_title("a title much too long to fit on a figure only three inches wide, cut off at both ends")
    fig.canvas.draw()
    assert legends_over_data(fig) and texts_outside_canvas(fig)
    assert labelled_artists_missing_from_legends(fig) == ["not in the legend"]


def test_nodal_products_have_one_set_of_names():
    """``nodal --output`` and a scene's ``nodal_lines`` name their files alike (issue 29: the command
    wrote chains_3d.png, nodal.json, rings.vtu beside the scene's nodal_chains_3d.png, ...)."""
    import inspect

    from slabmodes.cli import nodal as nodal_command
    from slabmodes.io.nodal_report import REPORT_FILE, TABLE_FILE
    from slabmodes.plots.nodal_plots import RENDER_FILE, VTK_FILE
    from slabmodes.scene._schema import OUTPUT_KEYS

    scene = OUTPUT_KEYS["nodal_lines"]
    assert (scene["file"].default, scene["table"].default) == (REPORT_FILE, TABLE_FILE)
    source = inspect.getsource(nodal_command)
    for old in ('"nodal.json"', '"nodal.txt"', '"rings.vtu"', '"chains_3d.png"'):
        assert old not in source, old
    assert (VTK_FILE, RENDER_FILE) == ("nodal_rings.vtu", "nodal_chains_3d.png")

"""Band plots on a mirror line: sector shading, markers coloured by surface, a numbered k axis."""
from copy import deepcopy
import dataclasses

import numpy as np
import pytest

from slabmodes import Slab, solve_path, surface_path
from slabmodes.plots import bandplot
from slabmodes.plots.bandplot import BOTTOM_RGB, EVEN_RGB, ODD_RGB


@pytest.fixture(scope="module")
def _fixed_top_bands_once():
    """A 16-layer slab, fixed top, free bottom, along Γ̄-X̄, solved once for the module."""
    slab = Slab(16, top="fixed", bottom="free").finalized()
    path = surface_path("Γ̄-X̄", n_points=7)
    return slab, solve_path(slab, path, (60.0, 160.0))


@pytest.fixture
def fixed_top_bands(_fixed_top_bands_once):
    """The slab (immutable) and a deep copy of its bands per test (arrays a test could change)."""
    slab, bands = _fixed_top_bands_once
    return slab, deepcopy(bands)


def _present(image, rgb, tol=0.02):
    return np.any(np.all(np.abs(image[..., :3] - np.asarray(rgb)) < tol, axis=-1))


def test_mirror_line_plot_shades_each_sector(tmp_path, fixed_top_bands):
    _, b = fixed_top_bands
    image = bandplot.read(bandplot.write(tmp_path / "s.png", b, dpi=80, figsize=(4.0, 5.0)))
    assert image.shape == (400, 320, 4)
    assert _present(image, EVEN_RGB) and _present(image, ODD_RGB)  # even-only and odd-only continua
    grey = bandplot.read(bandplot.write(tmp_path / "g.png", b, dpi=80, figsize=(4.0, 5.0), sectors=False))
    assert not _present(grey, EVEN_RGB) and not _present(grey, ODD_RGB)


def test_markers_say_which_surface_they_belong_to(tmp_path, fixed_top_bands):
    _, b = fixed_top_bands
    side = np.where(b.weight_bottom > 0.6, "bottom", np.where(b.weight_top > 0.6, "top", "none"))
    classes = np.where(side != "none", "trivial", "bulk")
    marked = dataclasses.replace(b, extra={"class": classes, "side": side})
    image = bandplot.read(bandplot.write(tmp_path / "m.png", marked, dpi=100, figsize=(4.0, 5.0), sectors=False))
    assert _present(image, BOTTOM_RGB, tol=0.03)  # the free bottom's states are blue
    # A fixed top has no state below the bulk bands: nothing is marked red there.
    assert "top" not in set(side[b.frequencies_hz < 90e3])


def test_off_mirror_paths_keep_grey_shading(tmp_path):
    slab = Slab(8).finalized()
    path = surface_path("X̄-M̄", n_points=5)
    b = solve_path(slab, path, (60.0, 160.0))
    image = bandplot.read(bandplot.write(tmp_path / "x.png", b, dpi=60, figsize=(3.0, 4.0)))
    assert not _present(image, EVEN_RGB)
    with pytest.raises(ValueError, match="mirror line"):
        bandplot.bands_figure(b, sectors=True)


def test_mode_characters_follow_the_eigenvectors():
    """Near Γ along [010]: two transverse and one longitudinal acoustic band, then rotations."""
    from slabmodes.model import GranularModel

    labels = bandplot.mode_character(GranularModel(), [[0.0, 0.05, 0.0], [0.0, 0.0, 0.0]])
    assert list(labels[0]) == ["TR", "TR", "L", "RT", "RT", "R"]
    assert list(labels[1]) == [""] * 6  # no direction at Γ


def test_bulk_figure_marks_the_crossings(tmp_path):
    fig = bandplot.bulk_figure(figsize=(6.0, 3.5))
    ax = fig.axes[0]
    crossings = [line for line in ax.lines if line.get_label() == "crossing points"][0]
    lo, hi = bandplot.CROSSING_WINDOW_KHZ
    y = crossings.get_ydata()
    assert len(y) >= 5 and np.all((y > lo) & (y < hi))
    assert {"L", "TR", "R", "RT"} <= {t.get_text() for t in ax.texts}
    image = bandplot.read(bandplot.write(tmp_path / "b.png", fig, dpi=50))
    assert image.shape == (175, 300, 4)


def test_nodal_ring_projections_on_the_mirror_line():
    """Even and odd bulk bands cross in the k_y = 0 mirror plane: at Γ̄ the Γ-X chain point 149.758 kHz."""
    from slabmodes.model import GranularModel

    c = bandplot.mirror_plane_crossings(GranularModel(), [[0.0, 0.0], [0.5, 0.0], [0.98, 0.46]],
                                        window_khz=(140.0, 160.0), n_kz=2048)
    at_gamma = c[c[:, 0] == 0]
    assert len(at_gamma) == 2 and np.allclose(at_gamma[:, 2], 149.758e3, atol=5.0)  # +-k_z, one chain point
    ring = np.sort(c[c[:, 0] == 1, 2])
    assert len(ring) == 4 and 146.0e3 < ring[0] < 147.5e3 and 151.0e3 < ring[-1] < 152.0e3
    assert not np.any(c[:, 0] == 2)  # off every mirror line: nothing


def _shading(fig):
    """The images drawn in the first panel (the sector shading) and the figure's legend labels."""
    ax = fig.axes[0]
    images = ax.get_images()
    labels = {t.get_text() for legend in fig.legends for t in legend.get_texts()}
    return images, labels


@pytest.mark.parametrize("cut, spec, off_mirror", [("110", "Γ̄-X̄", "X̄-S̄"), ("111", "Γ̄-M̄", "K̄-M̄")])
def test_mirror_lines_of_every_cut_shade_sectors(cut, spec, off_mirror):
    """(110) and (111) band plots on a mirror line are shaded per sector, as (001) is (issue 26.2)."""
    from slabmodes.analysis import projected_band_ranges

    slab = Slab(8, top="fixed", bottom="free", surface=cut).finalized()
    b = solve_path(slab, surface_path(spec, n_points=5, surface=cut), (60.0, 200.0))
    fig = bandplot.bands_figure(b, zoom=None)
    images, labels = _shading(fig)
    assert len(images) == 1
    rgb = images[0].get_array()[..., :3]
    assert _present(rgb, EVEN_RGB) and _present(rgb, ODD_RGB)
    assert {"bulk: even only", "bulk: odd only", "bulk: both sectors"} <= labels
    # The even-only shade is where the even sector's projected bulk has states and the odd one none.
    lo, hi = projected_band_ranges(slab.model, b.k_pi_over_a, sector="even", surface=cut, n_kz=128)
    column = rgb[:, -1]  # the last k∥ (image rows are frequency, bottom up)
    f = np.linspace(60.0, 200.0, column.shape[0])
    even_only = np.all(np.abs(column - EVEN_RGB) < 1e-9, axis=1)
    inside_even = np.any((f[:, None] >= lo[-1] / 1e3 - 0.3) & (f[:, None] <= hi[-1] / 1e3 + 0.3), axis=1)
    assert even_only.any() and np.all(inside_even[even_only])
    # Off every mirror line of the cut: one grey continuum, no sector image.
    other = solve_path(slab, surface_path(off_mirror, n_points=4, surface=cut), (60.0, 200.0))
    images, labels = _shading(bandplot.bands_figure(other, zoom=None))
    assert not images and "projected bulk" in labels and "bulk: even only" not in labels


def test_nodal_ring_points_of_other_cuts_are_sector_crossings():
    """On (110) Γ̄-X̄ every marked crossing lies in both sectors' continua at once (an even band meets an odd one)."""
    from slabmodes.analysis import projected_band_ranges
    from slabmodes.model import GranularModel

    model = GranularModel()
    k = np.array([[0.3, 0.0], [0.9, 0.0]])
    c = bandplot.mirror_plane_crossings(model, k, window_khz=(60.0, 200.0), surface="110")
    assert len(c) > 0
    ranges = {s: projected_band_ranges(model, k, sector=s, surface="110") for s in ("even", "odd")}
    for i, _, f in c:
        for lo, hi in ranges.values():
            assert np.any((lo[int(i)] - 1.0 <= f) & (f <= hi[int(i)] + 1.0))
    # The (110) normal is another line through the bulk zone than (001)'s k_z: other crossings.
    c001 = bandplot.mirror_plane_crossings(model, k, window_khz=(60.0, 200.0))
    assert c001.shape != c.shape or not np.allclose(c001[:, 2], c[:, 2])

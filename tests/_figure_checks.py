"""What can be checked of a matplotlib figure without looking at it (issue 29's figure tests).

* its PNG has the pixel size of its inches times the dpi it was saved at;
* no text (titles, labels, tick labels, annotations, legend entries) reaches outside the canvas;
* no legend box overlaps an axes that holds data (colour bars are not data);
* every artist drawn with a label (one that does not start with ``_``) has an entry in a legend.

:func:`recording_savefig` wraps ``Figure.savefig`` so that a test can run a real command and check
every figure it saved.
"""
from __future__ import annotations

import contextlib

import numpy as np

#: Text may reach this far (pixels) past the canvas edge: antialiasing of glyphs drawn flush to it.
EDGE_PX = 1.5


def _colourbar(ax) -> bool:
    return ax.get_label() == "<colorbar>" or getattr(ax, "_colorbar", None) is not None


def texts_outside_canvas(fig) -> list[str]:
    """Axes (with their tick labels, labels, titles and texts), legends and figure texts whose drawn
    box leaves the canvas (after a draw): what matplotlib itself counts as drawn, so ticks outside the
    view and clipped artists do not count."""
    renderer = fig.canvas.get_renderer()
    width, height = fig.canvas.get_width_height()
    parts = [(f"axes {ax.get_title()!r}", ax.get_tightbbox(renderer)) for ax in fig.axes if ax.get_visible()]
    parts += [(f"legend {[t.get_text() for t in lg.get_texts()][:2]}", lg.get_window_extent(renderer))
              for lg in fig.legends]
    parts += [(f"text {t.get_text()!r}", t.get_window_extent(renderer))
              for t in list(fig.texts) + ([fig._suptitle] if fig._suptitle is not None else [])
              if t.get_visible() and t.get_text().strip()]
    outside = []
    for what, box in parts:
        if box is None or not np.all(np.isfinite(box.extents)):
            continue
        if box.x0 < -EDGE_PX or box.y0 < -EDGE_PX or box.x1 > width + EDGE_PX or box.y1 > height + EDGE_PX:
            outside.append(f"{what} at {np.round(box.extents, 1).tolist()} on a {width}x{height} canvas")
    return outside


def legends_over_data(fig) -> list[str]:
    """Legends whose box overlaps an axes that holds data."""
    renderer = fig.canvas.get_renderer()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    data_axes = [ax for ax in fig.axes if ax.get_visible() and not _colourbar(ax) and ax.has_data()]
    bad = []
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in data_axes:
            if box.overlaps(ax.get_window_extent(renderer)):
                bad.append(f"legend {[t.get_text() for t in legend.get_texts()][:3]} over axes {ax.get_title()!r}")
    return bad


def labelled_artists_missing_from_legends(fig) -> list[str]:
    """Labels of drawn artists that no legend of the figure names."""
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    entries = {t.get_text() for legend in legends for t in legend.get_texts()}
    missing = []
    for ax in fig.axes:
        for artist in list(ax.lines) + list(ax.collections) + list(ax.patches) + list(ax.images):
            label = artist.get_label()
            if label and not label.startswith("_") and artist.get_visible() and label not in entries:
                missing.append(label)
    return sorted(set(missing))


def check_figure(fig) -> None:
    """Assert the three layout rules on a figure (drawn here)."""
    if not hasattr(fig.canvas, "get_renderer"):  # a Figure saved without an Agg canvas of its own
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    fig.canvas.draw()
    assert texts_outside_canvas(fig) == []
    assert legends_over_data(fig) == []
    assert labelled_artists_missing_from_legends(fig) == []


@contextlib.contextmanager
def recording_savefig(monkeypatch):
    """Record ``(figure, PNG (width, height) or None, dpi)`` of every ``Figure.savefig`` in the block."""
    from matplotlib.figure import Figure

    saved = []
    real = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        out = real(self, fname, *args, **kwargs)
        # the writers save to a temporary name and rename it: read the size now
        png = str(fname).endswith(".png") or kwargs.get("format") == "png"
        saved.append((self, png_size(fname) if png else None, kwargs.get("dpi")))
        return out

    monkeypatch.setattr(Figure, "savefig", savefig)
    yield saved


def png_size(path) -> tuple[int, int]:
    """(width, height) of a PNG from its header."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")

"""A bare Agg figure: the leaf every figure module draws on (no pyplot state, nothing shown)."""
from __future__ import annotations

__all__ = ["_figure"]


def _figure(figsize):
    """A matplotlib ``Figure`` of ``figsize`` inches on its own Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig

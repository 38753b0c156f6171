"""What people look at: band plots, field and spectral maps, nodal-line figures and 3D renders.

The file formats are :mod:`slabmodes.io`'s; this package draws what they hold.

==============  ===================  ==============================================
module          file                 draws
==============  ===================  ==============================================
bandplot        ``.png`` / ``.pdf``  slab bands over projected bulk, bulk bands
render          ``.png``             3D picture of a mode (pyvista, off-screen)
isomap          ``.png``             an iso-frequency surface map over the zone
nodal_figures   ``.png``             Fig. 1d: nodal rings per family, mirror planes
nodal_plots     ``.png``             nodal chains in 3D and on the mirror planes
sheet_plots     ``.png``             nodal sheets (matplotlib slices, pyvista)
sweepplots      ``.png``             design-map / sweep panels
==============  ===================  ==============================================

:func:`result_figure` draws any saved result kind (``slabmodes plot RESULT``).
"""
from __future__ import annotations

from . import bandplot, isomap, nodal_figures, nodal_plots, render, sheet_plots, sweepplots
from ._figures import result_figure

__all__ = ["bandplot", "render", "isomap", "nodal_figures", "nodal_plots", "sheet_plots", "sweepplots",
           "result_figure"]

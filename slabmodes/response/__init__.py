"""Driven response: a ribbon finite along x is driven by a phased source (the paper's Fig. 4).

:class:`Ribbon` (finite x, Bloch-periodic y, N layers, terminations as for
:class:`slabmodes.assembly.Slab`) -> :func:`drive` / :func:`sweep` with a
:class:`PhasedSource` and :class:`AbsorbingMargins` -> :class:`DrivenResponse`,
measured by :func:`penetration_depth`, :func:`surface_fraction`,
:func:`source_confinement` and :func:`margin_reflection`.
"""
from ._ribbon import Ribbon, FinalizedRibbon
from ._damping import AbsorbingMargins
from ._source import PhasedSource, FORCE_COMPONENTS
from ._solver import ForcedSolver, SOLVER_BACKENDS
from .driven import DrivenResponse, drive, sweep, relative_residual
from .depth import (PenetrationDepth, penetration_depth, far_columns, surface_fraction, source_confinement,
                    margin_reflection)

__all__ = [
    "Ribbon", "FinalizedRibbon", "AbsorbingMargins", "PhasedSource", "FORCE_COMPONENTS", "ForcedSolver",
    "SOLVER_BACKENDS", "DrivenResponse", "drive", "sweep", "relative_residual", "PenetrationDepth",
    "penetration_depth", "far_columns", "surface_fraction", "source_confinement", "margin_reflection",
]

"""slabmodes: vibration eigenmodes of finite slabs of FCC granular metamaterials.

The data flow, one subpackage each::

    model     materials, contact law, stiffnesses      (what is simulated)
    lattice   FCC geometry, neighbours, Brillouin-zone paths
    assembly  sparse K(k∥), M, terminations, real gauge, DOF map
    solvers   backends behind one solve()
    analysis  localization, projected bulk, topology, Green's functions
    io        VTK, renders, plots, result files
    scene/cli declarative jobs and the command line

>>> from slabmodes import Slab, solve
>>> modes = solve(Slab(40).finalized(), [1.9, 0.0], (138.5, 145.4))
>>> [round(f, 2) for f in modes.frequencies_khz]
[140.96, 140.96, 141.18, 141.18]
"""
__version__ = "0.1.0"

from ._namespace import lazy_attribute, lazy_dir
from .errors import (BackendUnavailableError, CertificationError, ConvergenceError, OutputError, ParameterError,
                     SceneError, SlabmodesError)

#: Subpackage of every name below that is imported on first use (PEP 562): a command imports what it
#: runs (``slabmodes --version`` no solver, ``slabmodes slab`` no plotting), not every subpackage.
_EXPORTS = {
    **dict.fromkeys(("Bridge", "GranularModel", "Material", "Stiffness", "paper_model"), "model"),
    **dict.fromkeys(("KPath", "fcc_path", "surface_path"), "lattice"),
    **dict.fromkeys(("FinalizedSlab", "Slab", "bulk_dynamical_matrix", "bulk_modes"), "assembly"),
    **dict.fromkeys(("Bands", "Modes", "solve", "solve_path"), "solvers"),
    **dict.fromkeys(("layer_energy", "surface_weights"), "analysis"),
}

__all__ = [
    "__version__",
    # errors
    "SlabmodesError", "ParameterError", "BackendUnavailableError", "ConvergenceError", "CertificationError",
    "SceneError", "OutputError",
    # model
    "Material", "Bridge", "Stiffness", "GranularModel", "paper_model",
    # lattice
    "KPath", "fcc_path", "surface_path",
    # assembly
    "Slab", "FinalizedSlab", "bulk_dynamical_matrix", "bulk_modes",
    # solve
    "Modes", "Bands", "solve", "solve_path",
    # analysis
    "layer_energy", "surface_weights",
]



def __getattr__(name: str):
    return lazy_attribute(__name__, __path__, _EXPORTS, globals(), name)


def __dir__():
    return lazy_dir(globals(), __all__)

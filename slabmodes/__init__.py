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

from .errors import (BackendUnavailableError, CertificationError, ConvergenceError, OutputError, ParameterError,
                     SceneError, SlabmodesError)
from .model import Bridge, GranularModel, Material, Stiffness, paper_model
from .lattice import KPath, fcc_path, surface_path
from .assembly import FinalizedSlab, Slab, bulk_dynamical_matrix, bulk_modes
from .solvers import Bands, Modes, solve, solve_path
from .analysis import layer_energy, surface_weights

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

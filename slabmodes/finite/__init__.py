"""Finite samples of the crystal: boxes with six terminated faces, on one process or over MPI ranks.

:func:`solve_box` returns every mode of a :class:`~slabmodes.assembly.box.Box` in a frequency
window (certified count), with per-mode kinetic-energy shares on the faces, edges, corners and
bulk, residuals and the symmetry sector of every mode.  The ``slepc`` backend splits a
mirror-symmetric box into its exact sectors, assembles each as a (distributed) PETSc matrix, each
rank its own rows, counts by the MUMPS LDL^T inertia at the window edges and finds the pairs by
block Lanczos on one MUMPS shift-invert factor; ``dense`` is the serial reference.  :func:`write_mode` exports one mode over the whole sample as VTU (or a
parallel ``.pvtu`` with one piece per rank).
"""
from ..assembly.box import Box, FinalizedBox, FACES, EDGES, CORNERS
from ._result import FiniteModes
from ._solve import solve_box, FINITE_BACKENDS, DENSE_MAX_DOF
from ._export import box_mode_shape, write_mode

__all__ = ["Box", "FinalizedBox", "FACES", "EDGES", "CORNERS", "FiniteModes", "solve_box", "FINITE_BACKENDS",
           "DENSE_MAX_DOF", "box_mode_shape", "write_mode"]

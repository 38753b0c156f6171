"""Eigen-solvers behind one interface: :func:`solve` (a slab at one k∥) and
:func:`solve_matrix` (any real symmetric K with diagonal M).

Backends: ``"dense"`` (LAPACK reference).  More are registered in
:data:`BACKENDS`.
"""
from ._result import Modes
from ._bands import Bands, solve_path
from ._interface import BACKENDS, residuals, solve, solve_matrix, solve_scaled

__all__ = ["Modes", "Bands", "solve_path", "BACKENDS", "solve", "solve_matrix", "solve_scaled", "residuals"]

"""Surface cuts of the FCC crystal: (001), (110), (111) (docs/model.md §5b).

A cut fixes the surface frame (rows x, y, n in cubic coordinates), the
interlayer spacing h, the 2D cell of one layer (one bead per layer per cell),
the in-plane shift from one layer to the next, the surface zone and its named
points, and the 12 FCC bonds seen in that frame with the layer jump of each
(a bond d couples layer l to layer l + round(d.n / h)).  Lengths are in units
of the cubic lattice constant ``a``, wavevectors in pi/a.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from .fcc import fcc_bonds

__all__ = ["CUTS", "SurfaceCut", "surface_cut"]

#: The surfaces a slab can have, by Miller indices.
CUTS = ("001", "110", "111")

_S2, _S3, _S6 = np.sqrt(2.0), np.sqrt(3.0), np.sqrt(6.0)

# name -> (frame rows x, y, n; spacing h/a; cell rows; layer shift; named points in pi/a)
_GEOMETRY = {
    "001": (np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]), 0.5,
            np.array([[0.5, 0.5], [0.5, -0.5]]), np.array([0.5, 0.0]),
            {"Γ̄": (0.0, 0.0), "X̄": (2.0, 0.0), "Ȳ": (0.0, 2.0), "M̄": (1.0, 1.0)}),
    # Rectangular cell a/sqrt2 x a; X̄ along the close-packed rows [1-10], Ȳ along [001].
    "110": (np.array([[1.0, -1.0, 0] / _S2, [0, 0, 1.0], [1.0, 1.0, 0] / _S2]), _S2 / 4,
            np.array([[1 / _S2, 0.0], [0.0, 1.0]]), np.array([1 / (2 * _S2), 0.5]),
            {"Γ̄": (0.0, 0.0), "X̄": (_S2, 0.0), "Ȳ": (0.0, 1.0), "S̄": (_S2, 1.0)}),
    # Triangular cell of side a/sqrt2, ABC stacking; K̄ a zone corner along x, M̄ an edge midpoint along y.
    "111": (np.array([[1.0, -1.0, 0] / _S2, [1.0, 1.0, -2.0] / _S6, [1.0, 1.0, 1.0] / _S3]), 1 / _S3,
            np.array([[1 / _S2, 0.0], [1 / (2 * _S2), _S6 / 4]]), np.array([0.0, 1 / _S6]),
            {"Γ̄": (0.0, 0.0), "K̄": (4 * _S2 / 3, 0.0), "M̄": (0.0, 2 * _S2 / _S3)}),
}


@dataclass(frozen=True, eq=False)
class SurfaceCut:
    """Geometry of one surface cut (read-only arrays; compare cuts by ``name``).

    Attributes
    ----------
    name : str
        ``"001"``, ``"110"`` or ``"111"``.
    frame : ndarray, shape=(3, 3)
        Rows: unit vectors x, y, n of the surface frame in cubic coordinates.
    spacing_a : float
        Interlayer spacing h / a.
    cell_a : ndarray, shape=(2, 2)
        Rows: in-plane primitive vectors of one layer, surface frame, units of a.
    layer_shift_a : ndarray, shape=(2,)
        In-plane position of the bead of layer l+1 relative to that of layer l (mod the cell).
    reciprocal_pi_over_a : ndarray, shape=(2, 2)
        Rows: reciprocal vectors of ``cell_a`` in pi/a (``cell_a @ reciprocal.T = 2 I``).
    points : dict of str to ndarray of shape (2,)
        Named points of the surface zone in pi/a.
    max_jump : int
        Largest layer jump of a bond (1 for 001 and 111, 2 for 110).
    bonds_a : ndarray, shape=(12, 3)
        The FCC bonds of :func:`~slabmodes.lattice.fcc.fcc_bonds` in the surface frame.
    jumps : ndarray, shape=(12,), int
        Layer jump ``round(d.n / h)`` of each bond.
    """

    name: str
    frame: NDArray[np.float64]
    spacing_a: float
    cell_a: NDArray[np.float64]
    layer_shift_a: NDArray[np.float64]
    reciprocal_pi_over_a: NDArray[np.float64]
    points: dict
    max_jump: int
    bonds_a: NDArray[np.float64]
    jumps: NDArray[np.int64]

    def __repr__(self) -> str:
        return f"SurfaceCut({self.name!r})"


def _readonly(a: NDArray) -> NDArray:
    a = np.array(a)
    a.setflags(write=False)
    return a


@functools.lru_cache(maxsize=None)
def _build(name: str) -> SurfaceCut:
    frame, h, cell, shift, points = _GEOMETRY[name]
    bonds = fcc_bonds() @ frame.T
    jumps = np.rint(bonds[:, 2] / h).astype(np.int64)
    reciprocal = 2.0 * np.linalg.inv(cell).T
    return SurfaceCut(name=name, frame=_readonly(frame), spacing_a=float(h), cell_a=_readonly(cell),
                      layer_shift_a=_readonly(shift), reciprocal_pi_over_a=_readonly(reciprocal),
                      points={k: _readonly(np.array(v, dtype=float)) for k, v in points.items()},
                      max_jump=int(np.abs(jumps).max()), bonds_a=_readonly(bonds), jumps=_readonly(jumps))


def surface_cut(name) -> SurfaceCut:
    """The :class:`SurfaceCut` named ``name`` (one of :data:`CUTS`; a SurfaceCut is returned as is).

    Raises
    ------
    ParameterError
        ``name`` is not one of :data:`CUTS`.
    """
    if isinstance(name, SurfaceCut):
        return name
    if not isinstance(name, str) or name not in CUTS:
        raise ParameterError(f"surface must be one of {', '.join(CUTS)}; got {name!r}")
    return _build(name)

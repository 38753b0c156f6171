"""The modes of a finite box in a window, with their evidence (private)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..units import KHZ

__all__ = ["FiniteModes"]


@dataclass(frozen=True)
class FiniteModes:
    """Every mode of a finite box inside a frequency window.

    Attributes
    ----------
    box : Box
        The description that was solved.
    frequencies_hz : ndarray, shape=(m,), float64
        Ascending, signed (negative for omega^2 < 0).
    residuals : ndarray, shape=(m,)
        ``||K x - omega^2 M x|| / (||K||_1 ||x||)`` of every pair (SI units, real gauge).
    certified_count : int
        Modes in ``(f_min, f_max]`` by Sylvester's inertia (MUMPS LDL^T) or an exact dense count;
        equals ``m``.
    shares : dict of str to ndarray, shape=(m,) each
        Kinetic-energy share of every region (faces, edges, corners, ``bulk``; see
        :meth:`FinalizedBox.regions`).
    cluster : ndarray, shape=(m,), int
        Degenerate-cluster label; inside a cluster the basis diagonalises the top-face share.
    backend : str
    window_hz : (float, float)
    vectors : ndarray, shape=(6 (end_bead - first_bead), m) or None
        Displacements and rotations of the beads ``[first_bead, end_bead)`` (this rank's rows;
        all beads in a serial run), M-orthonormal over the whole box; complex for a y-periodic
        box at k_y != 0 (Bloch amplitudes: the bead at height y moves as ``q exp(i pi k_y y / a)``),
        else real.
    first_bead, end_bead : int
    info : dict
        Ranks, method, timings, peak memory.
    sectors : ndarray of str, shape=(m,)
        The symmetry sector of every mode (``"x+y-"``, ``"z2-d+"``...: the signs of the box's mirror
        operations, see :mod:`slabmodes.finite._sectors`), ``"whole"`` for a box solved unsplit.
    """

    box: object
    frequencies_hz: NDArray[np.float64]
    residuals: NDArray[np.float64]
    certified_count: int
    shares: dict
    cluster: NDArray[np.int64]
    backend: str
    window_hz: tuple
    vectors: NDArray | None = None
    first_bead: int = 0
    end_bead: int = 0
    info: dict = field(default_factory=dict)
    sectors: NDArray | None = None

    def __post_init__(self):
        if self.sectors is None:
            object.__setattr__(self, "sectors", np.full(len(self.frequencies_hz), "whole"))

    @property
    def frequencies_khz(self) -> NDArray[np.float64]:
        """Frequencies in kHz, shape=(m,)."""
        return self.frequencies_hz / KHZ

    def __len__(self) -> int:
        return len(self.frequencies_hz)

    def records(self) -> list[dict]:
        """One dict per mode: ``frequency_khz``, ``residual``, ``cluster``, ``sector`` and every region's share."""
        names = list(self.shares)
        return [{"frequency_khz": float(f), "residual": float(r), "cluster": int(c), "sector": str(self.sectors[i]),
                 **{n: float(self.shares[n][i]) for n in names}}
                for i, (f, r, c) in enumerate(zip(self.frequencies_khz, self.residuals, self.cluster))]

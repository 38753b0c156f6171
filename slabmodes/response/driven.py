"""Frequency-domain forced response of a ribbon to a phased source (the paper's Fig. 4).

Solves ``(K - omega^2 M - i omega C) q = f`` for a slab finite along x (with
absorbing margins), periodic along y (Bloch ``k_y``), N layers along z.  Time
dependence ``exp(-i omega t)``, as everywhere in slabmodes: the bead field at
time t is ``Re(q exp(-i omega t))``, so a source phased as ``exp(i k_x x)``
with ``k_x > 0`` launches waves toward +x.  See
:mod:`slabmodes.response._damping` for the absorbing-margin choice and
:mod:`slabmodes.response._solver` for the sparse direct solvers.
"""
from __future__ import annotations

import resource
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .._validate import real_number
from ..errors import ParameterError
from ._damping import AbsorbingMargins
from ._ribbon import FinalizedRibbon, Ribbon
from ._solver import ForcedSolver
from ._source import PhasedSource

__all__ = ["DrivenResponse", "drive", "sweep", "relative_residual"]


@dataclass(frozen=True)
class DrivenResponse:
    """The steady-state field of a driven ribbon at one frequency.

    Attributes
    ----------
    frequency_hz : float
    field : ndarray, shape=(n_sites, 6), complex128
        Complex amplitudes ``(ux, uy, uz, wx, wy, wz)`` of every site (m and rad), physical gauge;
        the bead at ``y`` carries ``field * exp(i k_y y)``.
    ribbon : FinalizedRibbon
    source : PhasedSource
    margins : AbsorbingMargins
    k_y_pi_over_a : float
    residual : float
        ``||A q - f|| / ||f||`` with the complex system matrix A.
    info : dict
        Solver details: backend, factor/solve/assembly seconds, factor megabytes, peak RSS.
    """

    frequency_hz: float
    field: NDArray[np.complex128]
    ribbon: FinalizedRibbon
    source: PhasedSource
    margins: AbsorbingMargins
    k_y_pi_over_a: float = 0.0
    residual: float = float("nan")
    info: dict = field(default_factory=dict)

    @property
    def frequency_khz(self) -> float:
        return self.frequency_hz / 1e3

    def displacement_map(self) -> NDArray[np.float64]:
        """``|u|`` per site on the (layer, column) grid, shape=(N, n_columns), metres."""
        return self._grid(np.linalg.norm(self.field[:, :3], axis=1))

    def rotation_map(self) -> NDArray[np.float64]:
        """``|w|`` per site on the (layer, column) grid, shape=(N, n_columns), radians."""
        return self._grid(np.linalg.norm(self.field[:, 3:], axis=1))

    def energy_map(self) -> NDArray[np.float64]:
        """Kinetic-energy density ``sum_c m_c |q_c|^2`` per site (common factor omega^2/4 dropped), shape=(N, n_columns)."""
        m = self.ribbon.mass_diagonal[:6]
        return self._grid((np.abs(self.field) ** 2 * m[None, :]).sum(axis=1))

    def _grid(self, per_site):
        return np.asarray(per_site).reshape(self.ribbon.n_columns, self.ribbon.n_layers).T


def relative_residual(solver: ForcedSolver, frequency_hz: float, q: NDArray, f: NDArray) -> float:
    """``||A q - f|| / ||f||`` of the complex system at ``frequency_hz``."""
    a = solver.system_matrix(frequency_hz)
    return float(np.linalg.norm(a @ q - f) / np.linalg.norm(f))


def _prepare(ribbon, source, margins, k_y_pi_over_a, backend):
    if isinstance(ribbon, Ribbon):
        ribbon = ribbon.finalized()
    if not isinstance(ribbon, FinalizedRibbon):
        raise ParameterError(f"ribbon must be a Ribbon or FinalizedRibbon, got {ribbon!r}")
    source = PhasedSource() if source is None else source
    margins = AbsorbingMargins() if margins is None else margins
    margins.check(ribbon)
    k_y = real_number("k_y", k_y_pi_over_a)
    t0 = time.perf_counter()
    stiffness = ribbon.stiffness(k_y)
    loss = np.repeat(margins.site_loss(ribbon), 6)
    solver = ForcedSolver(stiffness, ribbon.mass_diagonal, loss, backend=backend)
    assembly_seconds = time.perf_counter() - t0
    return ribbon, source, margins, k_y, solver, source.force_vector(ribbon), assembly_seconds


def sweep(ribbon, frequencies_hz, source: PhasedSource | None = None, margins: AbsorbingMargins | None = None,
          *, k_y_pi_over_a: float = 0.0, backend: str = "scipy") -> list[DrivenResponse]:
    """Forced responses at several frequencies; assembly and the symbolic analysis are done once.

    Parameters
    ----------
    ribbon : Ribbon or FinalizedRibbon
    frequencies_hz : array_like, shape=(n_f,)
        Driving frequencies in Hz, > 0.
    source : PhasedSource, optional
        Default :class:`PhasedSource()` (k_x = 1.9 pi/a, ante-penultimate layer, f_z).
    margins : AbsorbingMargins, optional
        Default :class:`AbsorbingMargins()` (100 columns, loss 1, quadratic).
    k_y_pi_over_a : float
        Bloch wavevector along y (pi/a), default 0.
    backend : {"scipy", "petsc"}
        Sparse direct solver (default "scipy": faster here, see the module docs).

    Returns
    -------
    list of DrivenResponse
    """
    freqs = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if freqs.ndim != 1 or not np.all(np.isfinite(freqs)) or np.any(freqs <= 0):
        raise ParameterError(f"frequencies must be finite and > 0 Hz, got {frequencies_hz!r}")
    ribbon, source, margins, k_y, solver, f, assembly_seconds = _prepare(ribbon, source, margins, k_y_pi_over_a,
                                                                         backend)
    out = []
    for frequency in freqs:  # one factorization per frequency
        q, info = solver.solve(float(frequency), f)
        info["assembly_seconds"] = assembly_seconds
        info["peak_rss_megabytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        info["n_dof"] = ribbon.n_dof
        residual = relative_residual(solver, float(frequency), q, f)
        out.append(DrivenResponse(frequency_hz=float(frequency), field=q.reshape(-1, 6), ribbon=ribbon,
                                  source=source, margins=margins, k_y_pi_over_a=k_y, residual=residual, info=info))
    return out


def drive(ribbon, frequency_hz: float, source: PhasedSource | None = None, margins: AbsorbingMargins | None = None,
          *, k_y_pi_over_a: float = 0.0, backend: str = "scipy") -> DrivenResponse:
    """Forced response at one frequency; see :func:`sweep` for the parameters.

    Examples
    --------
    >>> from slabmodes.response import Ribbon, PhasedSource, AbsorbingMargins, drive
    >>> r = drive(Ribbon(layers=6, columns=60), 141e3, PhasedSource(aperture_columns=10),
    ...           AbsorbingMargins(columns=20))
    >>> r.field.shape, r.residual < 1e-10
    ((360, 6), True)
    """
    frequency = real_number("frequency (Hz)", frequency_hz, positive=True)
    return sweep(ribbon, [frequency], source, margins, k_y_pi_over_a=k_y_pi_over_a, backend=backend)[0]

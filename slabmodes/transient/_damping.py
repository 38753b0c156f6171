"""Mass-proportional damping of a transient run: uniform, and the absorbing margins ``drive`` uses (private).

``C = (alpha + omega_ref s(x)) M``: a uniform rate ``alpha`` (1/s) and the graded loss factor ``s(x)``
of :class:`slabmodes.response.AbsorbingMargins` at the x ends (and optionally the bottom).  In the
frequency domain ``drive`` uses ``C = omega s M`` at its driving frequency omega; here the rate is
fixed at ``omega_ref = 2 pi margin_frequency_hz``, so a harmonic run at that frequency meets the same
matrix ``K - omega^2 M (1 + i s)``.  The central-difference velocity ``(y+ - y-) / (2 dt)`` of a
harmonic at the (pre-warped, :mod:`._source`) carrier is ``-i omega cos(omega_s dt / 2)`` times y, so
the margins' rate is divided by ``cos(omega_s dt / 2)`` at ``omega_ref``: the discrete steady state at
that frequency is then exactly ``drive``'s, at any stable dt.  Stiffness-proportional damping is left out: it couples the
velocity through H and would cost a second product per step (or an implicit solve).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import real_number
from ..errors import ParameterError

__all__ = ["Damping"]


@dataclass(frozen=True)
class Damping:
    """Damping of a transient run.

    Parameters
    ----------
    mass_rate_per_s : float
        Uniform ``alpha`` >= 0 (1/s); a mode then decays like ``exp(-alpha t / 2)``.
    margins : AbsorbingMargins or None
        Graded margins (default none).
    margin_frequency_hz : float or None
        ``omega_ref / 2 pi`` of the margins' rate; required with margins.
    """

    mass_rate_per_s: float = 0.0
    margins: object = None
    margin_frequency_hz: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "mass_rate_per_s", real_number("damping rate (1/s)", self.mass_rate_per_s,
                                                                 nonnegative=True))
        if self.margins is not None:
            from ..response import AbsorbingMargins

            if not isinstance(self.margins, AbsorbingMargins):
                raise ParameterError(f"margins must be AbsorbingMargins, got {self.margins!r}")
            if self.margin_frequency_hz is None:
                raise ParameterError("absorbing margins need margin_frequency_hz (the rate is omega_ref s(x))")
            object.__setattr__(self, "margin_frequency_hz", real_number("margin frequency (Hz)",
                                                                        self.margin_frequency_hz, positive=True))

    @property
    def active(self) -> bool:
        return self.mass_rate_per_s > 0 or (self.margins is not None and
                                            (self.margins.loss > 0 or self.margins.end_loss > 0))

    def rates(self, sample, beads: NDArray | None = None, dt_s: float | None = None) -> NDArray[np.float64]:
        """``c`` per DOF (1/s) of ``beads`` (default all), shape=(6 n,); ``dt_s``: the margins' rate
        made exact at ``margin_frequency_hz`` for that step (module docstring)."""
        ijl = sample.bead_coordinates(beads)
        c = np.full(len(ijl), self.mass_rate_per_s)
        if self.margins is not None:
            if sample.kind == "slab":
                raise ParameterError("absorbing margins need a sample finite along x (a box or a ribbon)")
            rate = 2 * np.pi * self.margin_frequency_hz
            if dt_s is not None:
                from ._stability import sampled_frequency_hz

                rate /= np.cos(np.pi * sampled_frequency_hz(self.margin_frequency_hz, dt_s) * dt_s)
            c = c + rate * _site_loss(self.margins, sample, ijl)
        return np.repeat(c, 6)

    def to_dict(self) -> dict:
        # the margins as every other record writes them (response/output.py): their fields in order
        return {"mass_rate_per_s": self.mass_rate_per_s, "margin_frequency_hz": self.margin_frequency_hz,
                "margins": None if self.margins is None else asdict(self.margins)}


class _Sites:
    """The attributes :meth:`AbsorbingMargins.site_loss` reads from a ribbon, for any bead set."""

    def __init__(self, sample, ijl):
        self.site_column, self.site_layer = ijl[:, 0], ijl[:, 2]
        self.n_columns, self.n_layers, self.n_sites = sample.n_columns, sample.n_layers, len(ijl)


def _site_loss(margins, sample, ijl) -> NDArray[np.float64]:
    return margins.site_loss(_Sites(sample, ijl))

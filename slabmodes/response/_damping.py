"""Absorbing margins: graded mass-proportional loss at the x ends (and optionally the bottom) (private).

Choice.  In the margins the damping matrix is mass-proportional and scales with
the driving frequency, ``C(x) = omega s(x) M``, so the dynamic matrix is

    K - omega^2 M - i omega C = K - omega^2 M (1 + i s(x)),

(time dependence ``exp(-i omega t)``, the package's one convention)

a complex mass with loss factor ``s(x)``.  A wave crossing a margin decays like
``exp(-s omega x / (2 v_g))`` whatever its frequency, polarisation or branch, and
because ``s`` rises smoothly from 0 (``s = s_max xi^p`` with ``xi`` the depth
into the margin over its width) the impedance changes slowly on the scale of a
wavelength and little is reflected.  It needs no knowledge of the modes (unlike a
perfectly matched layer tuned to one wavevector) and adds only a diagonal, so the
sparsity pattern is K's.  The reflection actually obtained is measured by
:func:`slabmodes.response.margin_reflection` against a much longer ribbon.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import integer, real_number
from ..errors import ParameterError

__all__ = ["AbsorbingMargins"]


@dataclass(frozen=True)
class AbsorbingMargins:
    """Graded loss ``s(x) = loss * xi^power`` over ``columns`` columns at both x ends.

    Parameters
    ----------
    columns : int
        Width of each x margin in columns (a/2 each), >= 0 (default 120, i.e. 60 a; 0: no margin,
        hard free ends).
    loss : float
        Loss factor ``s_max`` reached at the outer edge, >= 0 (default 0.03).
    power : float
        Grading exponent p > 0 (default 3).
    bottom_layers : int
        Also absorb over this many layers at the bottom (default 0: the bottom termination is left
        as it is).  Useful to mimic a semi-infinite crystal below the surface of interest.
    end_loss, end_power : float
        An optional steep second term ``end_loss * xi^end_power`` (default 0, 8) for fast waves
        that cross the gentle ramp without decaying.

    Notes
    -----
    The defaults are a compromise measured with :func:`margin_reflection` against margins four
    times wider and half as lossy (16 layers, 160 interior columns, default source, the four
    Fig. 4 cases at their chosen frequencies).  The surface bands near X̄ are slow and nearly
    flat: they are absorbed within a few columns once ``s`` is nonzero, so what they see is the
    slope of ``s`` where they die, and a steep ramp reflects them (loss 1 over 60 columns reflects
    the topological wave almost completely, although the field at the ends is 1e-30 of the
    interior's).  Fast bulk waves want the opposite.  Measured reflection (energy-norm amplitude):

    ===============  =======================  ====================  ====================
    case             120 columns, loss 0.03   120, loss 0.05        160, loss 0.03
    ===============  =======================  ====================  ====================
    free, 140.96     0.07 %                   0.3 %                 0.02 %
    free, 71.93      1.9 %                    3.9 %                 0.5 %
    fixed, 145.54    0.08 %                   0.16 %                0.08 %
    fixed, 72.0      0.4 %                    0.13 %                0.24 %
    ===============  =======================  ====================  ====================
    """

    columns: int = 120
    loss: float = 0.03
    power: float = 3.0
    bottom_layers: int = 0
    end_loss: float = 0.0
    end_power: float = 8.0

    def __post_init__(self):
        object.__setattr__(self, "columns", integer("margin columns", self.columns, minimum=0))
        object.__setattr__(self, "loss", real_number("margin loss", self.loss, nonnegative=True))
        object.__setattr__(self, "power", real_number("margin power", self.power, positive=True))
        object.__setattr__(self, "bottom_layers", integer("bottom margin layers", self.bottom_layers, minimum=0))
        object.__setattr__(self, "end_loss", real_number("margin end loss", self.end_loss, nonnegative=True))
        object.__setattr__(self, "end_power", real_number("margin end power", self.end_power, positive=True))

    def check(self, ribbon) -> None:
        """Raise ParameterError when the margins leave no interior in ``ribbon``."""
        if 2 * self.columns >= ribbon.n_columns:
            raise ParameterError(f"margins of {self.columns} columns leave no interior in a ribbon of "
                                 f"{ribbon.n_columns} columns; need 2*margin < columns")
        if self.bottom_layers >= ribbon.n_layers:
            raise ParameterError(f"bottom margin of {self.bottom_layers} layers needs fewer than the "
                                 f"{ribbon.n_layers} layers of the ribbon")

    def interior_columns(self, ribbon) -> NDArray[np.int64]:
        """Columns outside the x margins, shape=(n_interior,)."""
        return np.arange(self.columns, ribbon.n_columns - self.columns)

    def site_loss(self, ribbon) -> NDArray[np.float64]:
        """Loss factor ``s`` of every site, shape=(n_sites,), 0 in the interior."""
        self.check(ribbon)
        depth = np.zeros(ribbon.n_sites)
        if self.columns > 0:
            i = ribbon.site_column
            # Depth measured from the last interior column: the first margin column already has s > 0.
            into_left = (self.columns - i) / self.columns
            into_right = (i - (ribbon.n_columns - 1 - self.columns)) / self.columns
            depth = np.maximum(depth, np.maximum(into_left, into_right))
        if self.bottom_layers > 0:
            depth = np.maximum(depth, (self.bottom_layers - ribbon.site_layer) / self.bottom_layers)
        xi = np.clip(depth, 0.0, 1.0)
        return self.loss * xi**self.power + self.end_loss * xi**self.end_power

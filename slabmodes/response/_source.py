"""The phased line source of the paper's Fig. 4 (private).

Beads of one layer over a finite aperture of columns are driven with
``f(x) = amplitude * window(x) * exp(i k_x (x - x_c))`` (``x_c`` the aperture centre); with the y-Bloch reduction
every bead of a driven row along y carries the same force times
``exp(i k_y y)``, i.e. the source is a set of phased lines parallel to y.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._phased_lines import FORCE_COMPONENTS, aperture_columns, aperture_profile, check_aperture_fields, default_layer
from .._validate import real_number
from ..errors import ParameterError

__all__ = ["PhasedSource", "FORCE_COMPONENTS"]


@dataclass(frozen=True)
class PhasedSource:
    """A harmonic source on the beads of one layer with phase profile ``exp(i k_x x)``.

    Parameters
    ----------
    k_x_pi_over_a : float
        Phase gradient in units of pi/a (default 1.9, the paper's).
    layer : int or None
        Driven layer (0 = bottom); None (default) means the ante-penultimate from the top, N - 3.
    aperture_columns : int
        Number of driven columns (a/2 apart), >= 1 (default 40, i.e. 20 a).
    center_column : int or None
        Column at the aperture centre; None (default) means the middle of the ribbon.
    components : tuple of str
        Any of :data:`FORCE_COMPONENTS` (default ``("fz",)``: a force normal to the surface).
    amplitude : float
        Peak force in N (moments in N m), default 1.
    taper : {"hann", "none"}
        Amplitude window over the aperture (default "hann": it suppresses the side lobes of the
        source's k_x spectrum, so the source couples to a narrow band around k_x).
    """

    k_x_pi_over_a: float = 1.9
    layer: int | None = None
    aperture_columns: int = 40
    center_column: int | None = None
    components: tuple = ("fz",)
    amplitude: float = 1.0
    taper: str = "hann"

    def __post_init__(self):
        object.__setattr__(self, "k_x_pi_over_a", real_number("source k_x", self.k_x_pi_over_a))
        check_aperture_fields(self)

    def driven_layer(self, ribbon) -> int:
        """The layer index actually driven in ``ribbon``."""
        layer = default_layer(self, ribbon.n_layers)
        if layer >= ribbon.n_layers:
            raise ParameterError(f"source layer must be < {ribbon.n_layers} (the ribbon's layers), got {layer}")
        return layer

    def driven_columns(self, ribbon) -> NDArray[np.int64]:
        """Columns of the aperture, shape=(aperture_columns,)."""
        return aperture_columns(self, ribbon.n_columns, "ribbon")

    def force_vector(self, ribbon) -> NDArray[np.complex128]:
        """Generalised force of every DOF, shape=(n_dof,), complex (SI: N and N m)."""
        columns = self.driven_columns(ribbon)
        layer = self.driven_layer(ribbon)
        profile = aperture_profile(self, columns, columns)
        f = np.zeros(ribbon.n_dof, dtype=complex)
        sites = ribbon.site_index(columns, layer)
        for c in self.components:  # at most six components, not a loop over beads
            f[6 * sites + FORCE_COMPONENTS.index(c)] = profile
        return f

"""What the driven field tells: penetration depth, surface share, confinement, margin reflection."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import integer
from ..errors import ParameterError

__all__ = ["PenetrationDepth", "penetration_depth", "far_columns", "surface_fraction", "source_confinement",
           "margin_reflection"]


@dataclass(frozen=True)
class PenetrationDepth:
    """How deep the field reaches below the top surface.

    Attributes
    ----------
    decay_length_m : float
        Amplitude e-folding length ``delta`` from a least-squares fit ``E(d) ∝ exp(-2 d / delta)``
        of the layer energy over the layers where it exceeds ``1e-3`` of its maximum (nan if fewer
        than 3 such layers or the energy does not decrease).
    centroid_depth_m : float
        Energy-weighted mean depth of the field below the top layer.
    profile : ndarray, shape=(N,)
        Share of the field's energy per layer, index 0 = top layer (sums to 1).
    fit_layers : int
        Layers used by the fit.
    """

    decay_length_m: float
    centroid_depth_m: float
    profile: NDArray[np.float64]
    fit_layers: int

    def in_units_of_a(self, lattice_constant: float) -> tuple[float, float]:
        """(decay length, centroid depth) in units of the lattice constant a."""
        return self.decay_length_m / lattice_constant, self.centroid_depth_m / lattice_constant


def far_columns(response, guard_columns: int | None = None) -> NDArray[np.int64]:
    """Interior columns at least ``guard_columns`` (default: half the aperture) from the source aperture.

    Outside the source's near field, what is left is what propagates away from it.
    """
    interior = response.margins.interior_columns(response.ribbon)
    src = response.source.driven_columns(response.ribbon)
    guard = len(src) // 2 if guard_columns is None else integer("guard columns", guard_columns, minimum=0)
    keep = (interior < src[0] - guard) | (interior > src[-1] + guard)
    return interior[keep]


def _layer_profile(response, columns) -> NDArray[np.float64]:
    e = response.energy_map()[:, columns].sum(axis=1)[::-1]  # index 0 = top layer
    total = e.sum()
    if not total > 0:
        raise ParameterError("the field has no energy in the chosen columns")
    return e / total


def penetration_depth(response, columns: NDArray | None = None) -> PenetrationDepth:
    """Penetration depth of the field below the top surface.

    Parameters
    ----------
    response : DrivenResponse
    columns : array_like of int, optional
        Columns to average over; default :func:`far_columns` (interior, away from the source).
    """
    columns = far_columns(response) if columns is None else np.asarray(columns, dtype=int)
    if columns.size == 0:
        raise ParameterError("no columns left to measure the penetration depth; use a longer ribbon")
    profile = _layer_profile(response, columns)
    layer_spacing = 0.5 * response.ribbon.model.lattice_constant
    depth = np.arange(len(profile)) * layer_spacing
    centroid = float(np.sum(depth * profile))
    # Fit from the top down to the first layer where the energy is below 1e-3 of the maximum.
    below = np.flatnonzero(profile < 1e-3 * profile.max())
    n_fit = int(below[0]) if below.size else len(profile)
    decay = float("nan")
    if n_fit >= 3:
        slope = np.polyfit(depth[:n_fit], np.log(profile[:n_fit]), 1)[0]
        if slope < 0:
            decay = -2.0 / slope
    return PenetrationDepth(decay_length_m=decay, centroid_depth_m=centroid, profile=profile, fit_layers=n_fit)


def surface_fraction(response, surface_layers: int = 4, columns: NDArray | None = None) -> float:
    """Share of the field's energy in the top ``surface_layers`` layers (default 4, as slab surface weights).

    ``columns`` default: :func:`far_columns`.
    """
    s = integer("surface_layers", surface_layers, minimum=1)
    columns = far_columns(response) if columns is None else np.asarray(columns, dtype=int)
    return float(_layer_profile(response, columns)[:s].sum())


def source_confinement(response, reach_columns: int | None = None) -> float:
    """Share of the interior's field energy within ``reach_columns`` (default: one aperture) of the aperture.

    Close to 1 when nothing propagates away from the source.
    """
    interior = response.margins.interior_columns(response.ribbon)
    src = response.source.driven_columns(response.ribbon)
    reach = len(src) if reach_columns is None else integer("reach columns", reach_columns, minimum=0)
    e = response.energy_map()[:, interior].sum(axis=0)
    near = (interior >= src[0] - reach) & (interior <= src[-1] + reach)
    return float(e[near].sum() / e.sum())


def margin_reflection(response, reference) -> float:
    """Energy of the wave the margins send back, relative to the field, in the interior.

    ``reference`` is the response of the same problem with much wider margins (the interior
    columns and the source in the same place relative to them); the difference of the two
    fields in the interior is what the narrower margins reflect:
    ``sqrt(sum m |q - q_ref|^2 / sum m |q_ref|^2)`` over the interior sites.

    Parameters
    ----------
    response, reference : DrivenResponse
    """
    a_cols = response.margins.interior_columns(response.ribbon)
    b_cols = reference.margins.interior_columns(reference.ribbon)
    if len(a_cols) != len(b_cols) or response.ribbon.n_layers != reference.ribbon.n_layers:
        raise ParameterError("reference must have the same interior (columns and layers) as the response")
    n = response.ribbon.n_layers
    m = response.ribbon.mass_diagonal[:6]
    qa = response.field.reshape(-1, n, 6)[a_cols]
    qb = reference.field.reshape(-1, n, 6)[b_cols]
    diff = (np.abs(qa - qb) ** 2 * m).sum()
    return float(np.sqrt(diff / (np.abs(qb) ** 2 * m).sum()))

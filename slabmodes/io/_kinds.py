"""The result kinds beside Bands and Modes that commands and scenes save (private).

Each is a frozen record of arrays with the unit in every name; the result files
(:mod:`slabmodes.io.npz`, :mod:`slabmodes.io.hdf5`) hold them with the same
schema, metadata and read-time checks as Bands and Modes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["BulkBands", "SpectralMap", "FieldMaps"]


@dataclass(frozen=True)
class _PathFrequencies:
    """Frequencies along a k-path with its tick marks: the fields BulkBands and SpectralMap begin with.

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(n_k, 3) (bulk k) or (n_k, 2) (k∥)
    distance_pi_over_a : ndarray, shape=(n_k,)
        Path length (zeros for a single k∥).
    tick_distance_pi_over_a : ndarray, shape=(n_ticks,)
    tick_labels : tuple of str, length n_ticks
    frequencies_hz : ndarray
    """

    k_pi_over_a: NDArray[np.float64]
    distance_pi_over_a: NDArray[np.float64]
    tick_distance_pi_over_a: NDArray[np.float64]
    tick_labels: tuple
    frequencies_hz: NDArray[np.float64]

    @property
    def path(self):
        """The k-path as a :class:`slabmodes.lattice.KPath`."""
        from ..lattice.paths import KPath

        return KPath(self.k_pi_over_a, self.distance_pi_over_a, self.tick_distance_pi_over_a, tuple(self.tick_labels))


@dataclass(frozen=True)
class BulkBands(_PathFrequencies):
    """The six bulk bands along an FCC path (the paper's Fig. 1b).

    Attributes
    ----------
    k_pi_over_a, distance_pi_over_a, tick_distance_pi_over_a, tick_labels
        The path (as :class:`_PathFrequencies`), k shape=(n_k, 3).
    frequencies_hz : ndarray, shape=(n_k, 6)
    model : dict
        :meth:`GranularModel.to_dict`.
    """

    model: dict


@dataclass(frozen=True)
class SpectralMap(_PathFrequencies):
    """Surface spectral function A(k∥, f) of a semi-infinite crystal.

    Attributes
    ----------
    k_pi_over_a, distance_pi_over_a, tick_distance_pi_over_a, tick_labels
        The k∥ path (as :class:`_PathFrequencies`), k shape=(n_k, 2); the distance is zeros for a single k∥.
    frequencies_hz : ndarray, shape=(n_f,)
    spectral_function_per_hz : ndarray, shape=(n_k, n_f)
        A in 1/Hz, >= 0.
    termination, side : str
    broadening_khz : float
        Lorentzian half-width.
    model : dict
    band_min_hz, band_max_hz : ndarray, shape=(n_k, 6) or None
        Projected bulk band ranges at each k∥, refined off the k_z grid
        (:func:`slabmodes.analysis.projected_band_ranges`).
    surface_state_k_index : ndarray, shape=(n_states,), int, or None
    surface_state_frequency_hz : ndarray, shape=(n_states,) or None
        Exact surface-state poles inside the projected gaps, when computed.
    surface_state_sector : ndarray, shape=(n_states,), str, or None
        Each pole's mirror sector, ``"even"`` / ``"odd"`` on a mirror line of the cut, ``"none"``
        off every mirror line (JSON: null), as :class:`slabmodes.analysis.poles.SurfacePole`.
    surface_state_binding : ndarray, shape=(n_states,), str, or None
        ``"bound"`` (in a gap of the full projection), ``"bound_in_continuum"`` (in its own
        sector's gap only) or ``"resonance"``.
    surface_state_in_gap : ndarray, shape=(n_states,), bool, or None
        Inside a gap of the full projection.
    """

    spectral_function_per_hz: NDArray[np.float64]
    termination: str
    side: str
    broadening_khz: float
    model: dict
    band_min_hz: NDArray[np.float64] | None = None
    band_max_hz: NDArray[np.float64] | None = None
    surface_state_k_index: NDArray[np.int64] | None = None
    surface_state_frequency_hz: NDArray[np.float64] | None = None
    surface_state_sector: NDArray[np.str_] | None = None
    surface_state_binding: NDArray[np.str_] | None = None
    surface_state_in_gap: NDArray[np.bool_] | None = None


@dataclass(frozen=True)
class FieldMaps:
    """Driven-response field maps in the x-z plane, one per (slab, frequency).

    Attributes
    ----------
    tags : tuple of str
        One name per map, e.g. ``"free-140.956kHz"``.
    frequencies_hz : ndarray, shape=(n_maps,)
    displacement_maps_m : tuple of ndarray, each shape=(n_layers, n_columns)
        ``|u|`` per bead, m.
    rotation_maps_rad : tuple of ndarray, each shape=(n_layers, n_columns)
        ``|w|`` per bead, rad.
    profiles : tuple of ndarray, each shape=(n_layers,)
        Layer energy profile away from source and margins, normalised to sum 1.
    model : dict
    options : dict
        The response options (source, margins, k_x ...).
    """

    tags: tuple
    frequencies_hz: NDArray[np.float64]
    displacement_maps_m: tuple
    rotation_maps_rad: tuple
    profiles: tuple
    model: dict
    options: dict = field(default_factory=dict)

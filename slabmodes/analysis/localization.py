"""Layer-resolved kinetic energy, surface weights, decay lengths and participation of slab modes."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import integer, real_number
from ..assembly.energy import EnergySums, energy_sums, layer_energy, surface_weights

__all__ = ["layer_energy", "surface_weights", "decay_lengths", "decay_length_fits", "Localization",
           "localization_metrics"]


def decay_lengths(profile: NDArray, from_top: NDArray, *, floor: float = 1e-12) -> NDArray[np.float64]:
    """Amplitude decay length in layers fitted to layer-energy profiles (:func:`decay_length_fits`)."""
    return decay_length_fits(profile, from_top, floor=floor)[0]


def decay_length_fits(profile: NDArray, from_top: NDArray, *,
                      floor: float = 1e-12) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Amplitude decay length in layers fitted to layer-energy profiles, with its standard error.

    The mode amplitude is taken to decay like ``exp(-d/xi)`` with depth d (layers)
    from its surface, so the energy decays like ``exp(-2 d/xi)``.  Oscillations
    (complex decay constants, the two sublattices of the FCC stacking) are
    smoothed by fitting the tail sum ``S_d = sum_{j >= d} e_j`` instead of ``e_d``;
    the fit is a least-squares line through ``log S_d`` over the depths where
    ``floor < S_d < 1e-2`` (past the surface bump, above rounding), up to mid-slab;
    a mode too deep for three such points is fitted over ``floor < S_d < 0.5``.
    The slowest decay channel the mode couples to dominates there, which is the one
    that says how deep it reaches: for the paper's states on a 60-layer slab the
    fit agrees with a bulk evanescent channel (:func:`evanescent_decay_lengths`)
    to about 1 %.

    Parameters
    ----------
    profile : ndarray, shape=(n_modes, N)
        Layer energies (rows sum to 1), layer 0 at the bottom.
    from_top : ndarray, shape=(n_modes,), bool
        Measure depth from the top (layer N-1) instead of the bottom.
    floor : float
        Tail sums below this are rounding noise (default 1e-12).

    Returns
    -------
    xi : ndarray, shape=(n_modes,)
        ``xi`` in layers; inf when the profile does not decay (bulk-like).
    error : ndarray, shape=(n_modes,)
        Standard error of ``xi`` from the scatter of ``log S_d`` about the fitted line
        (``2 sigma_slope / slope^2``); inf where ``xi`` is, or where fewer than three depths
        were fitted (no scatter to read).  Oscillations of the profile and a second decay
        channel show up here as a larger error.
    """
    e = np.where(np.asarray(from_top, bool)[:, None], profile[:, ::-1], profile)
    n_modes, n = e.shape
    half = max(n // 2, 2)
    tail = np.cumsum(e[:, ::-1], axis=1)[:, ::-1][:, :half]  # S_d, d = 0 .. half-1
    depth = np.arange(half, dtype=float)
    deep = (tail > floor) & (tail < 1e-2)
    use = np.where((deep.sum(axis=1) >= 3)[:, None], deep, (tail > floor) & (tail < 0.5))
    with np.errstate(divide="ignore"):
        y = np.log(np.where(use, tail, 1.0))
    w = use.astype(float)
    count = w.sum(axis=1)
    mean_d = (w * depth).sum(axis=1) / np.maximum(count, 1)
    mean_y = (w * y).sum(axis=1) / np.maximum(count, 1)
    cov = (w * (depth - mean_d[:, None]) * (y - mean_y[:, None])).sum(axis=1)
    var = (w * (depth - mean_d[:, None]) ** 2).sum(axis=1)
    slope = np.where(var > 0, cov / np.where(var > 0, var, 1.0), 0.0)
    residual = np.where(use, y - mean_y[:, None] - slope[:, None] * (depth - mean_d[:, None]), 0.0)
    scatter = (residual ** 2).sum(axis=1) / np.maximum(count - 2, 1)
    slope_error = np.sqrt(scatter / np.where(var > 0, var, 1.0))
    xi = np.full(n_modes, np.inf)
    error = np.full(n_modes, np.inf)
    ok = (count >= 2) & (slope < 0)
    xi[ok] = -2.0 / slope[ok]
    fitted = ok & (count >= 3)
    error[fitted] = 2.0 * slope_error[fitted] / slope[fitted] ** 2
    # A fitted length beyond the slab says "does not decay here".
    far = xi > n
    xi[far], error[far] = np.inf, np.inf
    return xi, error


@dataclass(frozen=True)
class Localization:
    """Where each mode's kinetic energy is.

    Attributes
    ----------
    layer_energy : ndarray, shape=(n_modes, N)
        Kinetic-energy share of every layer (rows sum to 1).
    weight_top, weight_bottom : ndarray, shape=(n_modes,)
        Share in the top / bottom ``surface_layers`` layers.
    side : ndarray, shape=(n_modes,), str
        ``"top"`` or ``"bottom"`` when that side's weight is at least ``surface_weight``
        (and larger than the other side's), else ``"none"``.
    decay_length_layers : ndarray, shape=(n_modes,)
        Amplitude decay length from the side of the heavier half of the slab,
        :func:`decay_length_fits`; inf if it does not decay.
    decay_length_m : ndarray, shape=(n_modes,)
        The same in metres (layer spacing h: a/2 for (001)).
    decay_length_error_layers : ndarray, shape=(n_modes,)
        Standard error of the fitted decay length (:func:`decay_length_fits`).
    half_top : ndarray, shape=(n_modes,)
        Kinetic-energy share in the top half of the slab (the middle layer of an odd slab
        split evenly); the decay length is fitted from the heavier half's side.
    translation_share, rotation_share : ndarray, shape=(n_modes,)
        Kinetic energy in displacements (u) and in rotations (w); they sum to 1.
    inverse_participation : ndarray, shape=(n_modes,)
        ``sum_l e_l^2``: 1 for a mode in one layer, 1/N for a uniform one.
    surface_layers : int
    surface_weight : float
    """

    layer_energy: NDArray[np.float64]
    weight_top: NDArray[np.float64]
    weight_bottom: NDArray[np.float64]
    side: NDArray
    decay_length_layers: NDArray[np.float64]
    decay_length_m: NDArray[np.float64]
    translation_share: NDArray[np.float64]
    rotation_share: NDArray[np.float64]
    inverse_participation: NDArray[np.float64]
    surface_layers: int
    surface_weight: float
    decay_length_error_layers: NDArray[np.float64] | None = None
    half_top: NDArray[np.float64] | None = None


def localization_metrics(slab, vectors: NDArray | None, *, surface_layers: int = 4,
                         surface_weight: float = 0.5, energy: EnergySums | None = None) -> Localization:
    """Localization of every mode (use :func:`separate_surfaces` first on symmetric slabs).

    Parameters
    ----------
    slab : FinalizedSlab
    vectors : ndarray, shape=(6N, n_modes)
        Physical-gauge mode vectors.
    surface_layers : int
        Layers counted as surface on each side (default 4).
    surface_weight : float
        Share of the energy in those layers that makes a mode belong to a side (default 0.5).
    energy : EnergySums, optional
        :func:`~slabmodes.assembly.energy.energy_sums` of the vectors, if already computed
        (``vectors`` is then not read).

    Returns
    -------
    Localization
    """
    s = min(integer("surface_layers", surface_layers, minimum=1), slab.n_layers)
    threshold = real_number("surface_weight", surface_weight, positive=True)
    if energy is None:
        energy = energy_sums(slab, vectors)
    per_component = energy.component  # (6, n_modes)
    total = per_component.sum(axis=0)
    total = np.where(total > 0, total, 1.0)
    translation = per_component[:3].sum(axis=0) / total
    profile = layer_energy(slab, None, energy=energy)
    top, bottom = profile[:, -s:].sum(axis=1), profile[:, :s].sum(axis=1)
    side = np.where((top >= threshold) & (top > bottom), "top",
                    np.where((bottom >= threshold) & (bottom > top), "bottom", "none"))
    n = profile.shape[1]
    half_top = profile[:, n - n // 2:].sum(axis=1) + (0.5 * profile[:, n // 2] if n % 2 else 0.0)
    # Fitted from the side that holds more of the energy: the outer layers of a state that
    # decays over tens of layers hold little of it (docs/model.md §10.5).
    xi, xi_error = decay_length_fits(profile, half_top >= 0.5)
    cut = getattr(slab, "surface", None)  # a cut slab's layers are h apart (docs/model.md §5b), (001)'s a/2
    spacing = slab.model.lattice_constant * (0.5 if cut is None else cut.spacing_a)
    return Localization(layer_energy=profile, weight_top=top, weight_bottom=bottom, side=side,
                        decay_length_layers=xi, decay_length_m=xi * spacing,
                        translation_share=translation, rotation_share=1.0 - translation,
                        inverse_participation=(profile ** 2).sum(axis=1), surface_layers=s,
                        surface_weight=threshold, decay_length_error_layers=xi_error, half_top=half_top)

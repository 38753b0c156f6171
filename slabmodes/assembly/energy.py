"""Where a mode's kinetic energy sits: per layer, and in the surface layers (the DOF map's view of a vector)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import integer

__all__ = ["EnergySums", "energy_sums", "layer_energy", "surface_weights"]


@dataclass(frozen=True)
class EnergySums:
    """The kinetic energy ``m_c |q_lc|^2`` of every mode summed two ways.

    Attributes
    ----------
    layer : ndarray, shape=(N, n_modes)
        Over the six DOFs of each layer.
    component : ndarray, shape=(6, n_modes)
        Over the layers, per DOF component (u_x, u_y, u_z, w_x, w_y, w_z).
    """

    layer: NDArray[np.float64]
    component: NDArray[np.float64]


#: Layers per chunk of :func:`energy_sums` (its temporaries stay small and are reused).
ENERGY_CHUNK_LAYERS = 8192


def energy_sums(slab, vectors: NDArray) -> EnergySums:
    """The one pass over the mode vectors that the layer profile, the surface weights, the
    translation share and the mirror parity of a diagonal mirror are all read from.

    Parameters
    ----------
    slab : FinalizedSlab or FinalizedCutSlab
        Six DOFs per layer, layer-major.
    vectors : ndarray, shape=(6N, n_modes) or (6N,)
        Mode vectors, real or complex (any normalisation).
    """
    q = np.asarray(vectors)
    if q.ndim == 1:
        q = q[:, None]
    n, m = slab.n_layers, q.shape[1]
    mass = np.asarray(slab.mass_diagonal, dtype=float).reshape(n, 6)
    qb = q.reshape(n, 6, m)
    layer = np.empty((n, m))
    component = np.zeros((6, m))
    for start in range(0, n, ENERGY_CHUNK_LAYERS):  # chunks of layers: no (N, 6, m) temporary
        part = qb[start:start + ENERGY_CHUNK_LAYERS]
        power = _squared(part)
        power *= mass[start:start + ENERGY_CHUNK_LAYERS, :, None]
        layer[start:start + ENERGY_CHUNK_LAYERS] = power.sum(axis=1)
        component += power.sum(axis=0)
    return EnergySums(layer, component)


def _squared(q: NDArray) -> NDArray:
    """``|q|^2`` entry by entry (no square root), real or complex."""
    return q.real ** 2 + q.imag ** 2 if np.iscomplexobj(q) else q * q


def layer_energy(slab, vectors: NDArray, *, energy: EnergySums | None = None) -> NDArray[np.float64]:
    """Share of each mode's kinetic energy carried by each layer.

    The kinetic energy of DOF i is proportional to ``m_i |q_i|^2`` at a common
    frequency, so the profile is ``sum_c m_c |q_lc|^2`` normalised per mode.

    Parameters
    ----------
    slab : FinalizedSlab
    vectors : ndarray, shape=(6N, n_modes)
        Physical-gauge mode vectors (any normalisation); ignored when ``energy`` is given.
    energy : EnergySums, optional
        :func:`energy_sums` of the vectors, if already computed.

    Returns
    -------
    ndarray, shape=(n_modes, N), float64
        Rows sum to 1.
    """
    e = (energy_sums(slab, vectors) if energy is None else energy).layer.T
    total = e.sum(axis=1, keepdims=True)
    return e / np.where(total > 0, total, 1.0)


def surface_weights(slab, vectors: NDArray, surface_layers: int = 4, *,
                    mass_normalised: bool = False) -> tuple[NDArray, NDArray]:
    """Fraction of each mode's kinetic energy in the top and the bottom ``surface_layers`` layers.

    Parameters
    ----------
    slab : FinalizedSlab
    vectors : ndarray, shape=(6N, n_modes)
    surface_layers : int
        Layers counted as "surface" on each side (default 4); clipped to N.
    mass_normalised : bool
        The vectors are M-orthonormal (every solver's), so each mode's total is 1: only the surface
        layers are read (no pass over the whole vectors).

    Returns
    -------
    weight_top, weight_bottom : ndarray, shape=(n_modes,)
        For N <= 2 s the two regions overlap.
    """
    s = integer("surface_layers", surface_layers, minimum=1)
    s = min(s, slab.n_layers)
    if mass_normalised:
        q = np.asarray(vectors)
        q = q[:, None] if q.ndim == 1 else q
        mass = np.asarray(slab.mass_diagonal, dtype=float)
        n6 = 6 * s

        def share(rows):
            return mass[rows] @ _squared(q[rows])

        return share(slice(q.shape[0] - n6, None)), share(slice(0, n6))
    e = layer_energy(slab, vectors)
    return e[:, -s:].sum(axis=1), e[:, :s].sum(axis=1)

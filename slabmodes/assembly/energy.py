"""Where a mode's kinetic energy sits: per layer, and in the surface layers (the DOF map's view of a vector)."""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._validate import integer

__all__ = ["component_energy", "layer_energy", "surface_weights"]


def component_energy(slab, vectors: NDArray) -> NDArray[np.float64]:
    """Kinetic energy ``m_c |q_lc|^2`` of every DOF of every mode, shape=(N, 6, n_modes).

    The one pass over the vectors that the layer profile, the surface weights, the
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
    m = np.asarray(slab.mass_diagonal, dtype=float).reshape(slab.n_layers, 6)
    if np.iscomplexobj(q):
        # |q|^2 from the interleaved real view: one pass, no square root, no temporaries
        qv = np.ascontiguousarray(q).view(np.float64).reshape(slab.n_layers, 6, q.shape[1], 2)
        power = np.einsum("lcmk,lcmk->lcm", qv, qv)
    else:
        qb = q.reshape(slab.n_layers, 6, -1)
        power = qb * qb
    power *= m[:, :, None]
    return power


def layer_energy(slab, vectors: NDArray, *, energy: NDArray | None = None) -> NDArray[np.float64]:
    """Share of each mode's kinetic energy carried by each layer.

    The kinetic energy of DOF i is proportional to ``m_i |q_i|^2`` at a common
    frequency, so the profile is ``sum_c m_c |q_lc|^2`` normalised per mode.

    Parameters
    ----------
    slab : FinalizedSlab
    vectors : ndarray, shape=(6N, n_modes)
        Physical-gauge mode vectors (any normalisation); ignored when ``energy`` is given.
    energy : ndarray, shape=(N, 6, n_modes), optional
        :func:`component_energy` of the vectors, if already computed.

    Returns
    -------
    ndarray, shape=(n_modes, N), float64
        Rows sum to 1.
    """
    e = (component_energy(slab, vectors) if energy is None else energy).sum(axis=1).T
    total = e.sum(axis=1, keepdims=True)
    return e / np.where(total > 0, total, 1.0)


def surface_weights(slab, vectors: NDArray, surface_layers: int = 4) -> tuple[NDArray, NDArray]:
    """Fraction of each mode's kinetic energy in the top and the bottom ``surface_layers`` layers.

    Parameters
    ----------
    slab : FinalizedSlab
    vectors : ndarray, shape=(6N, n_modes)
    surface_layers : int
        Layers counted as "surface" on each side (default 4); clipped to N.

    Returns
    -------
    weight_top, weight_bottom : ndarray, shape=(n_modes,)
        For N <= 2 s the two regions overlap.
    """
    s = integer("surface_layers", surface_layers, minimum=1)
    e = layer_energy(slab, vectors)
    s = min(s, slab.n_layers)
    return e[:, -s:].sum(axis=1), e[:, :s].sum(axis=1)

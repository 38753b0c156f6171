"""Basis-independent surface metrics inside (near-)degenerate clusters (docs/model.md §10.4).

A slab with the same termination on both sides pairs a top and a bottom surface
state; their splitting decays like ``exp(-N/xi)`` and can be 1e-12 relative, so
an eigensolver returns an arbitrary orthonormal mixture of the two.  Any
per-mode surface metric is meaningless until the basis inside the cluster is
fixed.  We fix it physically: inside every cluster of modes whose frequencies
agree to ``rtol``, rotate to the eigenbasis of the top-half projector
``W = Q^H M_top Q`` (the kinetic energy in the layers ``l >= N/2``).  Each rotated
mode then lives on the top (W ~ 1), on the bottom (W ~ 0) or in the bulk.  The
rotation is unitary inside the cluster, so the rotated modes stay M-orthonormal
and are eigenvectors to within the cluster width.

The half-slab projector is used instead of the few surface layers of
:func:`surface_weights` because it separates deep surface states (decay length
of several layers) as cleanly as shallow ones.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import real_number
from ..errors import ParameterError

__all__ = ["degenerate_clusters", "separate_surfaces"]


def degenerate_clusters(frequencies_hz: ArrayLike, rtol: float = 1e-8) -> NDArray[np.int64]:
    """Label runs of modes whose consecutive frequencies agree to ``rtol`` (relative).

    Parameters
    ----------
    frequencies_hz : array_like, shape=(n_modes,)
        Ascending.
    rtol : float
        Relative tolerance (default 1e-8: far above the ~1e-12 splitting of a thick
        symmetric slab, far below the spacing of its bulk modes).

    Returns
    -------
    ndarray, shape=(n_modes,), int
        Cluster label of every mode, non-decreasing from 0.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    rtol = real_number("rtol", rtol, nonnegative=True)
    if f.ndim != 1:
        raise ParameterError(f"frequencies_hz must be 1-D, got shape {f.shape}")
    if f.size == 0:
        return np.zeros(0, dtype=np.int64)
    if np.any(np.diff(f) < 0):
        raise ParameterError("frequencies_hz must be ascending")
    scale = np.maximum(np.abs(f[1:]), np.abs(f[:-1]))
    new = np.diff(f) > rtol * np.where(scale > 0, scale, 1.0)
    return np.concatenate([[0], np.cumsum(new)]).astype(np.int64)


def separate_surfaces(slab, frequencies_hz: ArrayLike, vectors: NDArray, rtol: float = 1e-8):
    """Rotate every degenerate cluster onto the eigenbasis of the top-half kinetic-energy projector.

    Parameters
    ----------
    slab : FinalizedSlab
    frequencies_hz : array_like, shape=(n_modes,)
        Ascending (as :func:`slabmodes.solvers.solve` returns them).
    vectors : ndarray, shape=(6N, n_modes)
        M-orthonormal physical-gauge eigenvectors.
    rtol : float
        Cluster tolerance on the frequency (default 1e-8, relative).

    Returns
    -------
    frequencies_hz : ndarray, shape=(n_modes,)
        Rayleigh-quotient frequencies of the rotated modes (equal to the input outside clusters).
    vectors : ndarray, shape=(6N, n_modes), complex128
        Rotated modes, still M-orthonormal; inside a cluster ordered top-most first.
    cluster : ndarray, shape=(n_modes,), int
        Cluster label of every mode.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    q = np.asarray(vectors)
    if q.ndim != 2 or q.shape != (slab.n_dof, f.size):
        raise ParameterError(f"vectors must have shape ({slab.n_dof}, {f.size}), got {q.shape}")
    cluster = degenerate_clusters(f, rtol)
    sizes = np.bincount(cluster)
    q = q.astype(complex, copy=True) if np.any(sizes > 1) or not np.iscomplexobj(q) else q.copy()
    f = f.copy()
    top_rows, top_mass = _top_half(slab)
    omega2 = np.sign(f) * f ** 2
    for c in np.flatnonzero(sizes > 1):
        idx = np.flatnonzero(cluster == c)
        Q = q[:, idx]
        Qt = Q[top_rows]
        W = Qt.conj().T @ (top_mass[:, None] * Qt)
        w, C = np.linalg.eigh(0.5 * (W + W.conj().T))
        C = C[:, ::-1]  # top-most first
        q[:, idx] = Q @ C
        lam = (np.abs(C) ** 2).T @ omega2[idx]
        f[idx] = np.sign(lam) * np.sqrt(np.abs(lam))
    return f, q, cluster


def _top_half(slab):
    """The DOFs of the layers ``l >= N/2`` (a slice when they are the trailing ones) and their masses."""
    mask = slab.dof_layer >= slab.n_layers / 2
    first = int(np.argmax(mask)) if mask.any() else mask.size
    rows = slice(first, None) if mask[first:].all() else np.flatnonzero(mask)
    return rows, np.asarray(slab.mass_diagonal)[rows]

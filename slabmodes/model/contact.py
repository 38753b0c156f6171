"""The linear contact law between two beads (docs/model.md §2, paper eqs. 1-2).

For a contact between beads alpha and beta with unit normal ``n`` (alpha to beta)
and generalised coordinates ``q = (u_a, w_a, u_b, w_b)``:

* relative contact displacement ``delta = u_b - u_a - r_b (w_a + w_b) x n = B q``
* relative rotation ``theta = w_b - w_a = A q``
* energy ``E = 1/2 delta.C.delta + 1/2 theta.G.theta`` with
  ``C = K_N nn + K_S (1 - nn)`` and ``G = G_T nn + G_B (1 - nn)``.

The 12x12 element stiffness is ``B^T C B + A^T G A``.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .materials import Stiffness

__all__ = ["contact_operators", "contact_element"]


def _cross_matrix(n: NDArray) -> NDArray:
    """``[n]_x`` with ``[n]_x v = n x v``; shape (..., 3, 3)."""
    z = np.zeros(n.shape[:-1])
    x, y, w = n[..., 0], n[..., 1], n[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def contact_operators(normals: NDArray, radius: float) -> tuple[NDArray, NDArray]:
    """Kinematic operators ``B`` (delta = B q) and ``A`` (theta = A q).

    Parameters
    ----------
    normals : ndarray, shape=(m, 3)
        Unit contact normals from alpha to beta.
    radius : float
        Bead radius r_b in m.

    Returns
    -------
    B, A : ndarray, shape=(m, 3, 12), float64
    """
    n = np.asarray(normals, dtype=float)
    m = n.shape[0]
    eye = np.broadcast_to(np.eye(3), (m, 3, 3))
    # w x n = -[n]_x w, so -r_b (w_a + w_b) x n = +r_b [n]_x (w_a + w_b).
    rn = radius * _cross_matrix(n)
    B = np.concatenate([-eye, rn, eye, rn], axis=-1)
    zero = np.zeros((m, 3, 3))
    A = np.concatenate([zero, -eye, zero, eye], axis=-1)
    return B, A


def contact_element(normals: NDArray, stiffness: Stiffness, radius: float) -> NDArray[np.float64]:
    """Element stiffness matrices ``B^T C B + A^T G A`` of ``m`` contacts.

    Parameters
    ----------
    normals : ndarray, shape=(m, 3)
        Unit contact normals from alpha to beta.
    stiffness : Stiffness
        K_N, K_S, G_T, G_B in SI units.
    radius : float
        Bead radius r_b in m (the lever arm of the contact point).

    Returns
    -------
    ndarray, shape=(m, 12, 12), float64
        Symmetric positive semi-definite; ordered ``(u_a, w_a, u_b, w_b)``.
        The six rigid motions of the pair lie in its null space.
    """
    n = np.atleast_2d(np.asarray(normals, dtype=float))
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    nn = n[:, :, None] * n[:, None, :]
    tt = np.eye(3) - nn
    C = stiffness.normal * nn + stiffness.shear * tt
    G = stiffness.torsion * nn + stiffness.bending * tt
    B, A = contact_operators(n, radius)
    return np.einsum("mia,mij,mjb->mab", B, C, B) + np.einsum("mia,mij,mjb->mab", A, G, A)

"""Where a mode's kinetic energy lives: faces, edges, corners, bulk; basis fixed inside degenerate clusters (private).

The kinetic energy of a mode ``q`` is ``(omega^2 / 2) q^H M q``, so with mass-scaled vectors
``y = M^1/2 q`` bead ``b`` holds ``sum_c |y_{6b+c}|^2`` of it.  A region's share is the sum over
its beads divided by the total.  Regions (:meth:`FinalizedBox.regions`): each face is its two
outermost bead planes, an edge is where two face regions meet, a corner where three meet, and
the bulk is every bead in no face region; faces overlap at edges, so face shares do not add up.

Inside a cluster of (near-)degenerate modes (a symmetric box has many: mirror partners, and the
top/bottom pairs of a box with equal top and bottom) the eigensolver returns an arbitrary
orthonormal mixture; shares of such modes mean nothing until the basis is fixed.  It is fixed
by diagonalising the top-face projector inside each cluster (the drumhead states live there):
the rotation is orthogonal inside the cluster, so the modes stay eigenvectors to within the
cluster width and stay orthonormal.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["clusters", "fix_cluster_bases", "energy_shares"]

#: Relative frequency tolerance of a degenerate cluster (rounding of the solvers is ~1e-13,
#: the spacing of distinct box modes is 1e-6 and more).
CLUSTER_RTOL = 1e-9


def clusters(omega2: NDArray, rtol: float = CLUSTER_RTOL) -> NDArray[np.int64]:
    """Cluster label of ascending eigenvalues whose frequencies agree to ``rtol``, shape=(m,)."""
    f = np.sqrt(np.abs(np.asarray(omega2, dtype=float)))
    if f.size == 0:
        return np.zeros(0, dtype=np.int64)
    scale = np.maximum(f[1:], f[:-1])
    new = np.diff(f) > rtol * np.where(scale > 0, scale, 1.0)
    return np.concatenate([[0], np.cumsum(new)]).astype(np.int64)


def bead_energy(local_vectors: NDArray) -> NDArray[np.float64]:
    """Kinetic energy per local bead (unnormalised), shape=(n_local_beads, m)."""
    y = np.asarray(local_vectors)
    y = y.reshape(y.shape[0] // 6, 6, y.shape[1])
    return np.einsum("bcm,bcm->bm", y, np.conj(y)).real


def fix_cluster_bases(omega2: NDArray, local_vectors: NDArray, top_mask: NDArray, allreduce=None):
    """Rotate every degenerate cluster onto the eigenbasis of the top-face projector (top-most first).

    Parameters
    ----------
    omega2 : ndarray, shape=(m,)
        Ascending eigenvalues.
    local_vectors : ndarray, shape=(6 n_local_beads, m)
        This rank's rows of orthonormal mass-scaled eigenvectors.
    top_mask : ndarray, shape=(n_local_beads,), bool
        Local beads of the top-face region.
    allreduce : callable or None
        Sum over ranks (None: serial).

    Returns
    -------
    local_vectors : ndarray, shape=(6 n_local_beads, m)
        The eigenvalues are left as they are (the rotated modes are eigenvectors to the cluster width).
    cluster : ndarray, shape=(m,), int
    """
    reduce = allreduce if allreduce is not None else (lambda a: a)
    label = clusters(omega2)
    y = np.array(local_vectors, copy=True)
    weight = np.repeat(np.asarray(top_mask, dtype=float), 6)
    for c in np.unique(label):
        idx = np.flatnonzero(label == c)
        if len(idx) < 2:
            continue
        block = y[:, idx]
        gram = reduce(block.T @ (weight[:, None] * block))
        vals, rot = np.linalg.eigh(0.5 * (gram + gram.T))
        y[:, idx] = block @ rot[:, ::-1]
    return y, label


def energy_shares(local_vectors: NDArray, regions: dict, allreduce=None) -> dict[str, NDArray[np.float64]]:
    """Kinetic-energy share of each region, ``{name: shape=(m,)}``, from this rank's rows and masks."""
    reduce = allreduce if allreduce is not None else (lambda a: a)
    e = bead_energy(local_vectors)
    names = list(regions)
    masks = np.stack([regions[n] for n in names]).astype(float) if names else np.zeros((0, e.shape[0]))
    sums = reduce(np.vstack([e.sum(axis=0)[None], masks @ e]))
    total = np.where(sums[0] > 0, sums[0], 1.0)
    return {n: sums[1 + i] / total for i, n in enumerate(names)}

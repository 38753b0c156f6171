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

__all__ = ["degenerate_clusters", "separate_surfaces", "weighted_gram"]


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


def weighted_gram(A: NDArray, weight: NDArray, B: NDArray | None = None) -> NDArray:
    """``A^H diag(weight) B`` (B defaults to A), real or complex, without a conjugated copy of A.

    A complex matrix is read through its interleaved real view ``[Re a_0, Im a_0, Re a_1, ...]``:
    one real GEMM gives ``Re(A^H W B)`` and ``Im(A^H W B)`` from its four parity blocks.

    Parameters
    ----------
    A : ndarray, shape=(n, m)
    weight : ndarray, shape=(n,), real
    B : ndarray, shape=(n, p), optional

    Returns
    -------
    ndarray, shape=(m, p)
    """
    B = A if B is None else B
    w = np.asarray(weight, dtype=float)[:, None]
    if not (np.iscomplexobj(A) or np.iscomplexobj(B)):
        return A.T @ (w * B)
    Ar = np.ascontiguousarray(A, dtype=complex).view(np.float64)
    Br = Ar if B is A else np.ascontiguousarray(B, dtype=complex).view(np.float64)
    G = Ar.T @ (w * Br)
    return (G[0::2, 0::2] + G[1::2, 1::2]) + 1j * (G[0::2, 1::2] - G[1::2, 0::2])


def hermitian_eigh(W: NDArray):
    """Eigenpairs of the Hermitian part of a small Gram matrix, ascending."""
    return np.linalg.eigh(0.5 * (W + W.conj().T))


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
        Rotated modes, still M-orthonormal; inside a cluster ordered top-most first (a new array).
    cluster : ndarray, shape=(n_modes,), int
        Cluster label of every mode.
    """
    f, q, cluster = rotate_clusters(slab, frequencies_hz, vectors, rtol)
    return f, (q.copy() if q is vectors else q), cluster


def rotate_clusters(slab, frequencies_hz: ArrayLike, vectors: NDArray, rtol: float = 1e-8, line=None, *,
                    overwrite: bool = False):
    """:func:`separate_surfaces` inside each mirror sector of ``line`` (None: no mirror), without copies.

    Inside each cluster the modes are first rotated onto eigenvectors of the mirror ``line``
    (so that the top/bottom rotation never mixes an even mode with an odd one); then every
    run of the cluster's modes of one parity that still agree to ``rtol`` is rotated onto the
    eigenbasis of the top-half projector.  Everything is done on the cluster's small Gram
    matrices (mass, mirror, top half: :class:`_ClusterGrams`, one pass over the cluster's
    vectors) and applied to the vectors once.

    With ``overwrite`` a complex C-contiguous ``vectors`` is rotated in place (in chunks of
    rows, without a second copy of the modes), as scipy's ``overwrite_a``.

    Returns
    -------
    frequencies_hz, vectors, cluster
        As :func:`separate_surfaces`; ``vectors`` is the input array itself (complex) when no
        cluster has two modes, or when it was rotated in place.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    q = np.asarray(vectors)
    if q.ndim != 2 or q.shape != (slab.n_dof, f.size):
        raise ParameterError(f"vectors must have shape ({slab.n_dof}, {f.size}), got {q.shape}")
    cluster = degenerate_clusters(f, rtol)
    sizes = np.bincount(cluster)
    if not np.iscomplexobj(q):
        q = q.astype(complex)
    if not np.any(sizes > 1):
        return f.copy(), q, cluster
    f = f.copy()
    q = np.ascontiguousarray(q)  # (rows contiguous: the per-component Gram matrices read views of it)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    grams = _ClusterGrams(slab, line)
    omega2 = np.sign(f) * f ** 2
    rotations = []
    for c in np.flatnonzero(sizes > 1):
        i0, i1 = int(starts[c]), int(starts[c + 1])
        WM, WT, WP = grams(q, i0, i1)
        if WP is None:
            C = np.eye(i1 - i0, dtype=complex)
            groups = [np.arange(i1 - i0)]
        else:
            _, C = hermitian_eigh(WP)
            num = np.einsum("ij,ik,kj->j", C.conj(), WP, C).real
            den = np.einsum("ij,ik,kj->j", C.conj(), WM, C).real
            parity = num / np.where(den > 0, den, 1.0)
            groups = [np.flatnonzero(parity >= 0), np.flatnonzero(parity < 0)]  # (NaN: left as it is)
        C = C.astype(complex)
        for g in groups:
            if not g.size:
                continue
            sub = degenerate_clusters(f[i0 + g], rtol)
            for s in np.flatnonzero(np.bincount(sub) > 1):
                idx = g[sub == s]
                Cs = C[:, idx]
                _, R = hermitian_eigh(Cs.conj().T @ WT @ Cs)
                R = R[:, ::-1]  # top-most first
                C[:, idx] = Cs @ R
                # Rayleigh quotients of the rotated modes from the cluster's eigenvalues (the mirror
                # rotation may already have mixed modes of slightly different frequency)
                lam = (np.abs(C[:, idx]) ** 2).T @ omega2[i0:i1]
                f[i0 + idx] = np.sign(lam) * np.sqrt(np.abs(lam))
        rotations.append((i0, i1, C))
    if overwrite and q is vectors:
        for start in range(0, q.shape[0], ROTATION_CHUNK_ROWS):
            rows = slice(start, start + ROTATION_CHUNK_ROWS)
            for i0, i1, Ci in rotations:
                q[rows, i0:i1] = q[rows, i0:i1] @ Ci
        return f, q, cluster
    if f.size <= WHOLE_ROTATION_MAX:  # few modes: one GEMM with the block-diagonal rotation writes the result
        C = np.eye(f.size, dtype=complex)
        for i0, i1, Ci in rotations:
            C[i0:i1, i0:i1] = Ci
        return f, q @ C, cluster
    out = q.copy()
    for i0, i1, Ci in rotations:
        out[:, i0:i1] = q[:, i0:i1] @ Ci
    return f, out, cluster


#: Windows of up to this many modes are rotated by one product with the whole (block-diagonal)
#: rotation; more, cluster by cluster.
WHOLE_ROTATION_MAX = 16
#: Rows rotated at a time in place (a small temporary, reused).
ROTATION_CHUNK_ROWS = 1 << 16


class _ClusterGrams:
    """The mass, top-half and mirror Gram matrices of a cluster's vectors: ``Q -> (WM, WT, WP)``.

    With the same bead in every layer (every slab here), each is a combination of the six
    per-component Gram matrices of the bottom and the top half, ``sum_l q_lc^H q_lc``: twelve
    real GEMMs on the interleaved real view of Q read it once, with no copy of them.  ``WP``
    is None without a mirror; a non-diagonal mirror (the zone diagonals) takes ``M P Q``.
    """

    def __init__(self, slab, line):
        self.n = slab.n_layers
        self.first = int(np.ceil(self.n / 2))  # the top half: layers l >= N/2
        mass = np.asarray(slab.mass_diagonal, dtype=float)
        self.mass = mass
        self.layer_mass = mass[:6] if np.all(mass.reshape(self.n, 6) == mass[:6]) else None
        P = None if line is None else line.operator
        self.P = P
        self.p_diag = None if P is None or np.any(P - np.diag(np.diag(P))) else np.diag(P)

    def __call__(self, q, i0: int, i1: int):
        """The Gram matrices of the columns ``i0:i1`` of ``q`` (complex, rows contiguous)."""
        n, first = self.n, self.first
        if self.layer_mass is None or (self.P is not None and self.p_diag is None):
            Q = np.ascontiguousarray(q[:, i0:i1])
            rows, top_mass = slice(6 * first, None), self.mass[6 * first:]
            WM, WT = weighted_gram(Q, self.mass), weighted_gram(Q[rows], top_mass)
            if self.P is None:
                return WM, WT, None
            PQ = np.einsum("ij,ljm->lim", self.P, Q.reshape(n, 6, -1)).reshape(Q.shape)
            return WM, WT, weighted_gram(Q, self.mass, PQ)
        R = q.view(np.float64).reshape(n, 6, -1)[:, :, 2 * i0:2 * i1]  # (interleaved Re, Im; a view)

        def per_component(part):
            G = np.stack([part[:, c].T @ part[:, c] for c in range(6)])  # (6, 2m, 2m)
            return (G[:, 0::2, 0::2] + G[:, 1::2, 1::2]) + 1j * (G[:, 0::2, 1::2] - G[:, 1::2, 0::2])

        bottom, top = per_component(R[:first]), per_component(R[first:])
        WT = np.tensordot(self.layer_mass, top, 1)
        WM = WT + np.tensordot(self.layer_mass, bottom, 1)
        WP = None if self.P is None else np.tensordot(self.layer_mass * self.p_diag, bottom + top, 1)
        return WM, WT, WP

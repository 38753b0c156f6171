"""FCC point group, Brillouin zone and high-symmetry lines for the nodal finder (private; the bottom layer)."""
from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from ...lattice import FCC_POINTS_PI_OVER_A, reciprocal_vectors


def point_group() -> NDArray[np.float64]:
    """The 48 operations of O_h as signed permutation matrices, shape=(48, 3, 3)."""
    ops = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            R = np.zeros((3, 3))
            R[np.arange(3), perm] = signs
            ops.append(R)
    return np.array(ops)


def dof_representation(R: NDArray) -> NDArray:
    """How a point operation R acts on the 6 DOF of a bead: u -> R u, w -> det(R) R w (axial).

    ``D(R k) = S D(k) S^T`` with ``S = diag(R, det(R) R)``; the real gauge
    ``diag(i, i, i, 1, 1, 1)`` commutes with S, so S is the same in both gauges.
    """
    S = np.zeros((6, 6))
    S[:3, :3] = R
    S[3:, 3:] = np.linalg.det(R) * R
    return S


def _lattice_translations(n: int = 2) -> NDArray:
    b = reciprocal_vectors()
    m = np.array(list(itertools.product(range(-n, n + 1), repeat=3)), dtype=float)
    return m @ b


#: Reciprocal-lattice vectors with integer coordinates |m_i| <= 2: enough to fold any point of the
#: searched regions (|k| < 6 pi/a) into the first zone and to hold every G with |G| < 4.5 pi/a.
_G = _lattice_translations(2)
_G_NORM2 = np.einsum("gi,gi->g", _G, _G)


def lattice_translations(max_norm: float) -> NDArray:
    """The stored reciprocal-lattice vectors with ``|G| < max_norm`` (pi/a), shape=(g, 3)."""
    return _G[np.linalg.norm(_G, axis=1) < max_norm]


def axis_rotations() -> tuple[NDArray, NDArray, NDArray]:
    """Proper rotations of order 3 and 4 of O_h, their DOF representation and nearby G vectors.

    Returns
    -------
    rotations : ndarray, shape=(14, 3, 3)
    representations : ndarray, shape=(14, 6, 6)
    translations : ndarray, shape=(g, 3)
    """
    ops = point_group()
    det = np.linalg.det(ops)
    tr = np.trace(ops, axis1=1, axis2=2)
    # proper rotations: order 3 has trace 0, order 4 has trace 1
    pick = (det > 0) & (np.isclose(tr, 0.0) | np.isclose(tr, 1.0))
    rot = ops[pick]
    return rot, np.array([dof_representation(R) for R in rot]), _G


def fold_to_zone(k: NDArray) -> NDArray:
    """Map points to the first Brillouin zone (the G that minimises |k - G|), shape kept."""
    k = np.atleast_2d(k)
    # argmin |k - G|^2 = argmin (|G|^2 - 2 k.G): one matrix product instead of n x g norms
    return k - _G[np.argmin(_G_NORM2[None, :] - 2.0 * (k @ _G.T), axis=1)]


def nearest_translation(c: NDArray) -> NDArray:
    """The reciprocal-lattice vector nearest to one point c, shape=(3,)."""
    return _G[np.argmin(np.linalg.norm(c[None] - _G, axis=1))]


def in_zone(k: NDArray, tol: float = 1e-9) -> NDArray:
    """Whether points lie in the closed first FCC zone (truncated octahedron, pi/a units)."""
    k = np.atleast_2d(np.abs(k))
    return (k.max(axis=1) <= 2 + tol) & (k.sum(axis=1) <= 3 + tol)


#: Images of a segment are one segment when their end points agree to 1e-9 (they are small integers
#: and halves, exact in floating point up to the rotation's rounding).
_SEGMENT_DECIMALS = 9
#: Named high-symmetry segments (Bouckaert-Smoluchowski-Wigner letters where standard).
_SEGMENTS = [("Γ", "X", "Δ"), ("Γ", "K", "Σ"), ("Γ", "L", "Λ"), ("X", "W", "Z"), ("X", "U", "S"),
             ("L", "W", "Q"), ("L", "U", ""), ("L", "K", ""), ("W", "K", ""), ("W", "U", "")]


def high_symmetry_segments() -> tuple[NDArray, NDArray, list[str]]:
    """Every O_h image of the named segments.

    Returns
    -------
    start, end : ndarray, shape=(m, 3)
    labels : list of str, length m, e.g. ``"Γ–X (Δ)"``
    """
    P = FCC_POINTS_PI_OVER_A
    starts, ends, labels = [], [], []
    for a, b, letter in _SEGMENTS:
        label = f"{a}–{b}" + (f" ({letter})" if letter else "")
        pa, pb = P[a] @ point_group().transpose(0, 2, 1), P[b] @ point_group().transpose(0, 2, 1)
        pair = np.round(np.concatenate([pa, pb], axis=1), _SEGMENT_DECIMALS)
        _, unique = np.unique(pair, axis=0, return_index=True)
        starts.append(pa[unique])
        ends.append(pb[unique])
        labels += [label] * len(unique)
    return np.concatenate(starts), np.concatenate(ends), labels


def distance_to_segments(k: NDArray, start: NDArray, end: NDArray) -> tuple[NDArray, NDArray]:
    """Distance of each point to each segment and the segment parameter of the foot.

    Returns
    -------
    distance, t : ndarray, shape=(n, m)
    """
    k = np.atleast_2d(k)
    d = end - start
    t = np.einsum("nmi,mi->nm", k[:, None, :] - start[None], d) / np.einsum("mi,mi->m", d, d)[None]
    t = np.clip(t, 0.0, 1.0)
    foot = start[None] + t[..., None] * d[None]
    return np.linalg.norm(k[:, None, :] - foot, axis=2), t


def zone_wireframe() -> list[NDArray]:
    """Edges of the truncated octahedron (pi/a units): list of (2, 3) arrays.

    The vertices are the W points (all permutations of (0, +-1, +-2)); two are
    joined when they are 2**0.5 apart (the zone's edge length).
    """
    verts = set()
    for perm in itertools.permutations((0.0, 1.0, 2.0)):
        for s in itertools.product((1.0, -1.0), repeat=3):
            verts.add(tuple(np.array(perm) * np.array(s) + 0.0))
    v = np.array(sorted(verts))
    d = np.linalg.norm(v[:, None] - v[None], axis=2)
    i, j = np.nonzero(np.triu(np.isclose(d, np.sqrt(2.0))))
    return [np.array([v[a], v[b]]) for a, b in zip(i, j)]

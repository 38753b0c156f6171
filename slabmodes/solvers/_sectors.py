"""Symmetry sectors: DOF components that the slab matrix does not couple at this k∥.

On a mirror line of the surface Brillouin zone the slab is symmetric under the
mirror, and in the real gauge the mirror acts on every layer by the same sign
pattern of the six components: along Γ̄–X̄ (k_y = 0) the mirror y -> -y keeps
(u_x, u_z, w_y) and flips (u_y, w_x, w_z), so ``H`` falls apart into two
block-tridiagonal matrices with 3x3 blocks.  Each has half the order and a
quarter of the block work, and half the modes of the window.

Nothing here assumes which line k∥ is on: the components are grouped by the
couplings actually present in the block tables (entries below ``rtol`` times
the largest count as absent), so off a mirror line there is one group and
nothing changes.  The sector engine (:mod:`._layered`) splits by these groups and certifies the
split: the sector counts must add up to the count of the whole matrix.
"""
from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from ._inertia import BlockTridiagonal

__all__ = ["decoupled_components"]

#: Block entries below this times the largest entry count as zero couplings (rounding of the gauge).
DECOUPLED_RTOL = 1e-14


def decoupled_components(blocks: BlockTridiagonal, rtol: float = DECOUPLED_RTOL) -> list[NDArray] | None:
    """Groups of block components not coupled to each other by any block (None: one group).

    Parameters
    ----------
    blocks : BlockTridiagonal
        One matrix (``n_batch == 1``) without padding.

    Returns
    -------
    list of ndarray of int, or None
        Component indices of each group (each sorted), when there are at least two.
    """
    if blocks.n_batch != 1 or blocks.padding:
        return None
    b = blocks.block_size
    D, U = blocks.diagonal[0], blocks.upper[0]
    magnitude = np.abs(np.concatenate([D, U]))
    big = magnitude.max(initial=0.0)
    present = (magnitude > rtol * big).any(axis=0)
    coupled = present | present.T | np.eye(b, dtype=bool)
    return _groups(coupled.tobytes(), b)


@functools.lru_cache(maxsize=64)
def _groups(coupled_bytes: bytes, b: int) -> list[NDArray] | None:
    """The connected components of the b-node coupling graph (cached: a k-path meets a few patterns)."""
    coupled = np.frombuffer(coupled_bytes, dtype=bool).reshape(b, b)
    # closure by repeated boolean products
    reach = coupled.copy()
    for _ in range(b):
        reach = (reach.astype(int) @ coupled.astype(int)) > 0
    groups, seen = [], np.zeros(b, dtype=bool)
    for c in range(b):
        if not seen[c]:
            members = np.flatnonzero(reach[c])
            seen[members] = True
            groups.append(members)
    return tuple(groups) if len(groups) > 1 else None

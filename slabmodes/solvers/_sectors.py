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
nothing changes.  The caller certifies the split: the sector counts must add
up to the count of the whole matrix.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._lazy import scipy_sparse as sp
from ._inertia import BlockTridiagonal
from ._window import same_memory

__all__ = ["decoupled_components", "SectorSplit"]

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
    tables = np.concatenate([blocks.diagonal[0], blocks.upper[0], np.swapaxes(blocks.upper[0], -1, -2)])
    big = np.abs(tables).max(initial=0.0)
    coupled = (np.abs(tables) > rtol * big).any(axis=0) | np.eye(b, dtype=bool)
    coupled |= coupled.T
    # connected components of a b-node graph: closure by repeated boolean products
    reach = coupled.copy()
    for _ in range(b):
        reach = (reach.astype(int) @ coupled.astype(int)) > 0
    groups, seen = [], np.zeros(b, dtype=bool)
    for c in range(b):
        if not seen[c]:
            members = np.flatnonzero(reach[c])
            seen[members] = True
            groups.append(members)
    return groups if len(groups) > 1 else None


class SectorSplit:
    """Index maps of the sectors of one CSR pattern (built once, reused at every k∥ and shift).

    Parameters
    ----------
    H : csr_matrix, shape=(n, n)
        Gives the pattern.
    block_size : int
    groups : list of ndarray
        Component groups from :func:`decoupled_components`.
    """

    def __init__(self, H: sp.csr_matrix, block_size: int, groups: list[NDArray]):
        n = H.shape[0]
        self.n = n
        self.block_size = block_size
        self.groups = [np.asarray(g) for g in groups]
        self._pattern = (H.indptr, H.indices)  # references: slabs hand out the same pattern arrays
        sector_of = np.empty(block_size, dtype=np.int8)
        for s, g in enumerate(self.groups):
            sector_of[g] = s
        dof_sector = sector_of[np.arange(n) % block_size]
        counts = np.diff(H.indptr)
        row_sector = np.repeat(dof_sector, counts)            # int8 per nonzero: cheap passes
        col_sector = dof_sector[H.indices]
        same = row_sector == col_sector
        self.dofs, self._data, self._indptr, self._indices = [], [], [], []
        local = np.empty(n, dtype=H.indices.dtype)
        for s in range(len(self.groups)):
            dofs = np.flatnonzero(dof_sector == s)
            local[dofs] = np.arange(len(dofs), dtype=local.dtype)
            keep = np.flatnonzero(same & (row_sector == s))  # CSR order kept
            # nonzeros kept per row: where the row starts fall in the sorted list of kept positions
            per_row = np.diff(np.searchsorted(keep, H.indptr))[dofs]
            self.dofs.append(dofs)
            self._data.append(keep)
            self._indptr.append(np.concatenate([[0], np.cumsum(per_row)]).astype(H.indptr.dtype))
            self._indices.append(local[H.indices[keep]])

    def matches(self, H: sp.csr_matrix, groups: list[NDArray]) -> bool:
        indptr, indices = self._pattern
        if not (H.shape[0] == self.n and len(groups) == len(self.groups)
                and all(np.array_equal(a, b) for a, b in zip(groups, self.groups))):
            return False
        if same_memory(H.indptr, indptr) and same_memory(H.indices, indices):
            return True
        return (len(H.indices) == len(indices) and np.array_equal(H.indptr, indptr)
                and np.array_equal(H.indices, indices))

    def matrices(self, H: sp.csr_matrix) -> list[sp.csr_matrix]:
        """The sector matrices ``H[dofs, dofs]`` (one gather of the nonzeros each)."""
        return [sp.csr_matrix((H.data[d], ind, ptr), shape=(len(dofs), len(dofs)))
                for d, ind, ptr, dofs in zip(self._data, self._indices, self._indptr, self.dofs)]

    def blocks(self, blocks: BlockTridiagonal) -> list[BlockTridiagonal]:
        """The sectors' block tables (the groups' rows and columns of every block)."""
        out = []
        for g in self.groups:
            d = blocks.diagonal[:, :, g][:, :, :, g]
            u = blocks.upper[:, :, g][:, :, :, g]
            out.append(BlockTridiagonal(d, blocks.diagonal_type, u, blocks.link_type, 0, blocks.scale))
        return out

    def scatter(self, parts: list[NDArray]) -> NDArray:
        """Full-length columns from per-sector columns, shape=(n, sum of the parts' columns)."""
        m = sum(p.shape[1] for p in parts)
        out = np.zeros((self.n, m))
        col = 0
        for dofs, p in zip(self.dofs, parts):
            out[dofs, col:col + p.shape[1]] = p
            col += p.shape[1]
        return out

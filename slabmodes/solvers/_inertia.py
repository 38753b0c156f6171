"""Certified eigenvalue counts by Sylvester's law of inertia on block-tridiagonal matrices.

The number of eigenvalues of a Hermitian ``H`` (real symmetric or complex) below a shift ``sigma`` is the
number of negative eigenvalues of ``H - sigma I`` (Sylvester), and by
Haynsworth's inertia additivity that is the sum of the negative counts of the
pivot blocks of any block LDL^H factorization (LDL^T for real ``H``).  We factor by block cyclic
reduction: eliminating the odd layers (mutually uncoupled in a block-tridiagonal
matrix) leaves a block-tridiagonal Schur complement on the even layers, half as
long; repeat until one block is left.

A slab has only a handful of distinct 6x6 blocks (interior, bottom, top
diagonals and one coupling), and cyclic reduction keeps the interior uniform:
every level again has only a few distinct blocks.  We therefore carry integer
*type* arrays (which block each layer / link uses) next to small tables of
distinct blocks, and do the 6x6 algebra once per distinct block per level.  The
integer bookkeeping is O(N) with a tiny constant, the floating-point work is
O(log N) block operations, so counting at N = 1e5 layers costs milliseconds and
is vectorised over any batch of shifts and k∥ at once.  A general banded matrix
(every block distinct) degrades gracefully to ordinary vectorised cyclic
reduction.

Complex Hermitian matrices (the (111) slab, or any slab in its physical gauge)
use the same reduction with conjugate-transposed couplings and complex ``eigh``
pivots (:mod:`._cyclic`); the block size is whatever makes ``H`` block
tridiagonal (6 for one-bead layers coupled to their neighbours, 12 for the
(110) slab's next-nearest layer couplings grouped in pairs, padded when the
layer count is odd).

Each eliminated pivot block is diagonalised (``eigh``), which is as good as
symmetric pivoting inside the block; a pivot block with an eigenvalue within
rounding of zero means the count is ambiguous at that shift, and is reported so
that the caller moves the shift.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._lazy import scipy_linalg as sl
from .._lazy import scipy_sparse as sp
from ._cyclic import SINGULAR_RTOL, plan_for, reduce
from ._plan import DENSE_INERTIA_MAX_DOF

__all__ = ["BlockTridiagonal", "from_layer_blocks", "from_sparse", "counts_below", "window_counts",
           "pivoted_counts_below", "band_of", "COUNT_GROWTH_MAX", "BANDED_COUNT_GROWTH_MAX"]


@dataclass(frozen=True)
class BlockTridiagonal:
    """A batch of Hermitian block-tridiagonal matrices sharing one block pattern.

    Attributes
    ----------
    diagonal : ndarray, shape=(n_batch, n_diag_types, b, b), float64 or complex128
        Distinct diagonal blocks (Hermitian).
    diagonal_type : ndarray, shape=(L,), int
        Index into ``diagonal`` of every block row.
    upper : ndarray, shape=(n_batch, n_link_types, b, b), same dtype
        Distinct couplings: ``A[l, l+1] = upper[:, link_type[l]]`` (and its conjugate transpose below).
    link_type : ndarray, shape=(L-1,), int
    padding : int
        Trailing padded DOFs (diagonal filled so they never count); 0 for slabs.
    scale : ndarray, shape=(n_batch,)
        Size of the entries (max abs), for the singularity test.
    """

    diagonal: NDArray[np.float64]
    diagonal_type: NDArray[np.int64]
    upper: NDArray[np.float64]
    link_type: NDArray[np.int64]
    padding: int
    scale: NDArray[np.float64]

    @property
    def n_batch(self) -> int:
        return self.diagonal.shape[0]

    @property
    def block_size(self) -> int:
        return self.diagonal.shape[-1]

    @property
    def is_complex(self) -> bool:
        """Complex Hermitian tables (real symmetric otherwise)."""
        return np.iscomplexobj(self.diagonal) or np.iscomplexobj(self.upper)

    @property
    def n(self) -> int:
        """Order of each matrix (without padding)."""
        return len(self.diagonal_type) * self.block_size - self.padding

    def take(self, batch_index: ArrayLike) -> "BlockTridiagonal":
        """The sub-batch ``batch_index`` (int array)."""
        i = np.atleast_1d(np.asarray(batch_index, dtype=np.int64))
        return BlockTridiagonal(self.diagonal[i], self.diagonal_type, self.upper[i], self.link_type,
                                self.padding, self.scale[i])


def from_layer_blocks(layer_blocks) -> BlockTridiagonal:
    """The slab's mass-scaled ``H`` from :meth:`FinalizedSlab.layer_blocks` (or any cut's equivalent).

    Parameters
    ----------
    layer_blocks : LayerBlocks
        ``diagonal`` shape=(n_k, T, b, b) and ``layer_type`` shape=(L,): the distinct diagonal
        blocks and which one each block row uses; ``upper`` shape=(n_k, b, b) (one coupling for
        every link) or shape=(n_k, U, b, b) with ``link_type`` shape=(L-1,); optional ``padding``
        (trailing padded DOFs, their diagonal above any shift) and ``scale`` shape=(n_k,) (size of
        the unpadded entries; default the largest entry).  :class:`~slabmodes.assembly.cut.CutLayerBlocks`
        of the (110) and (111) slabs has them all.  Real (the real gauge: kept
        float64) or complex Hermitian (the physical gauge, the (111) slab: kept complex128).
    """
    dtype = float if not (np.iscomplexobj(layer_blocks.diagonal) or np.iscomplexobj(layer_blocks.upper)) else complex
    diag = np.asarray(layer_blocks.diagonal, dtype=dtype)
    upper = np.asarray(layer_blocks.upper, dtype=dtype)
    n_layers = len(layer_blocks.layer_type)
    link_type = getattr(layer_blocks, "link_type", None)
    if upper.ndim == 3:
        upper = upper[:, None]
    if link_type is None:
        link_type = np.zeros(max(n_layers - 1, 0), dtype=np.int64)
    scale = getattr(layer_blocks, "scale", None)  # given by padded blocks (their pad diagonal is huge)
    if scale is None:
        scale = getattr(layer_blocks, "scale", None)  # (with padding: the size of the unpadded entries)
    if scale is None:
        scale = np.maximum(np.abs(diag).max(axis=(1, 2, 3)), np.abs(upper).max(axis=(1, 2, 3), initial=0.0))
    return BlockTridiagonal(diag, np.asarray(layer_blocks.layer_type, dtype=np.int64), upper,
                            np.asarray(link_type, dtype=np.int64), int(getattr(layer_blocks, "padding", 0)), scale)


#: Largest block size :func:`from_sparse` picks by itself (a wider band is "not narrow-banded").
MAX_AUTO_BLOCK = 64


def _block_size(coo: sp.coo_matrix, candidates=None) -> int | None:
    """First b of ``candidates`` making ``H`` block tridiagonal with b x b blocks, or None."""
    if coo.nnz == 0:
        return 1
    if candidates is not None:
        b = int(candidates[0])
        return b if np.all(np.abs(coo.row // b - coo.col // b) <= 1) else None
    bandwidth = int(np.abs(coo.row - coo.col).max())
    for b in (6, 12, max(bandwidth, 1)):
        if b <= MAX_AUTO_BLOCK and np.all(np.abs(coo.row // b - coo.col // b) <= 1):
            return b
    return None


def from_sparse(H, *, block_size: int | None = None) -> BlockTridiagonal | None:
    """Block structure of a Hermitian sparse ``H`` (real or complex); None when it is not narrow-banded.

    Identical blocks are found with :func:`numpy.unique`, so a slab matrix given
    without its layer structure gets the same few block types back.  When the order
    is not a multiple of the block size the last block is padded with DOFs whose
    diagonal is far above any shift (they never count).

    Parameters
    ----------
    H : sparse or ndarray, shape=(n, n), float64 or complex128
    block_size : int, optional
        Any ``b >= 1`` that makes ``H`` block tridiagonal (None otherwise).  Default: the
        first of 6 (one-bead layers), 12 (pairs of layers: the (110) slab) and the
        half-bandwidth that does, up to ``MAX_AUTO_BLOCK``.
    """
    dtype = complex if np.iscomplexobj(H.data if sp.issparse(H) else np.asarray(H)) else float
    H = sp.csr_matrix(H, dtype=dtype)
    n = H.shape[0]
    coo = H.tocoo()
    if block_size is not None and int(block_size) < 1:
        raise ValueError(f"block_size must be >= 1, got {block_size!r}")
    b = _block_size(coo, None if block_size is None else (block_size,))
    if b is None:
        return None
    n_blocks = -(-n // b)
    padding = n_blocks * b - n
    bi, bj = coo.row // b, coo.col // b
    diag = np.zeros((n_blocks, b, b), dtype=dtype)
    upper = np.zeros((max(n_blocks - 1, 0), b, b), dtype=dtype)
    on = bi == bj
    np.add.at(diag, (bi[on], coo.row[on] % b, coo.col[on] % b), coo.data[on])
    up = bj == bi + 1
    np.add.at(upper, (bi[up], coo.row[up] % b, coo.col[up] % b), coo.data[up])
    scale = max(np.abs(coo.data).max() if coo.nnz else 1.0, 1.0e-300)
    if padding:
        # Padded DOFs get +huge on the diagonal: always above any shift, never counted.
        idx = np.arange(b - padding, b)
        diag[-1, idx, idx] = 1.0e30 * scale
    diag_table, diag_type = _unique_blocks(diag.reshape(n_blocks, -1))
    if len(upper):
        upper_table, link_type = _unique_blocks(upper.reshape(len(upper), -1))
    else:
        upper_table, link_type = np.zeros((1, b * b), dtype=dtype), np.zeros(0, dtype=np.int64)
    return BlockTridiagonal(diag_table.reshape(1, -1, b, b), diag_type.reshape(-1).astype(np.int64),
                            upper_table.reshape(1, -1, b, b), link_type.reshape(-1).astype(np.int64),
                            padding, np.array([scale]))


def _unique_blocks(flat: NDArray) -> tuple[NDArray, NDArray]:
    """Distinct rows of ``flat`` (n, b*b) and the inverse map; complex rows compared as (re, im) pairs."""
    if not np.iscomplexobj(flat):
        return np.unique(flat, axis=0, return_inverse=True)
    pairs = np.ascontiguousarray(flat).view(float)  # (n, 2 b^2): re, im interleaved
    table, inverse = np.unique(pairs, axis=0, return_inverse=True)
    return np.ascontiguousarray(table).view(complex), inverse


#: Block cyclic reduction does not pivot between layers: when an entry of its block L factor
#: (``U^H P^-1``) or of a Schur complement (relative to the matrix scale) exceeds this, rounding may
#: have changed the count, and the count is taken from a pivoted LDL^T instead.  Measured: a random
#: complex 12x12-block matrix of 17 layers miscounted (unflagged) at a shift 1e-9 relative from an
#: eigenvalue with growth 6.8e4 under OpenBLAS's Haswell kernels; slab matrices at 3,200 random
#: (k∥, shift) pairs have growth below 5e2 in 99 % of them (tests/test_complex.py, test_solvers.py).
COUNT_GROWTH_MAX = 1e4
#: The compiled banded LDL^T's count (natural order, unpivoted) is taken as it is below this multiplier
#: growth (here and in the sector engine's sector counts).
BANDED_COUNT_GROWTH_MAX = 1e6



def _dense_matrix(blocks: BlockTridiagonal, index: int) -> NDArray:
    """Matrix ``index`` of the batch as a dense array (padding dropped), vectorised over layers."""
    b = blocks.block_size
    L = len(blocks.diagonal_type)
    A = np.zeros((L, b, L, b), dtype=blocks.diagonal.dtype if not blocks.is_complex else complex)
    layers = np.arange(L)
    A[layers, :, layers, :] = blocks.diagonal[index][blocks.diagonal_type]
    if L > 1:
        up = blocks.upper[index][blocks.link_type]
        A[layers[:-1], :, layers[1:], :] = up
        A[layers[1:], :, layers[:-1], :] = np.swapaxes(up, -1, -2).conj()
    n = blocks.n
    return A.reshape(L * b, L * b)[:n, :n]


def pivoted_counts_below(A: NDArray, shifts: ArrayLike) -> NDArray[np.int64]:
    """Eigenvalues of the dense Hermitian ``A`` below each shift by Bunch-Kaufman LDL^T (Sylvester).

    D has 1x1 and 2x2 Hermitian pivots: a 2x2 one with a negative determinant holds one negative
    eigenvalue, one with a positive determinant two of the sign of its diagonal.
    """
    n = A.shape[0]
    out = []
    for sigma in np.atleast_1d(shifts):
        _, d, _ = sl.ldl(A - sigma * np.eye(n), lower=True, hermitian=True, check_finite=False)
        diag, off = np.real(np.diag(d)), np.abs(np.diag(d, -1))
        pair = np.flatnonzero(off != 0.0)  # first rows of the 2x2 pivots (they never overlap)
        single = np.ones(n, dtype=bool)
        single[pair] = single[pair + 1] = False
        a, c = diag[pair], diag[pair + 1]
        det = a * c - off[pair] ** 2
        out.append(int((diag[single] < 0).sum() + (det < 0).sum() + 2 * ((det > 0) & (a < 0)).sum()))
    return np.array(out, dtype=np.int64)


def band_of(blocks: BlockTridiagonal, index: int = 0) -> NDArray:
    """Lower band storage (half-bandwidth 2b - 1) of matrix ``index`` of the batch (real), padding dropped.

    The layout is :func:`_band_layout`'s.  Up to :data:`BAND_MAP_MAX_LAYERS` layers one gather from
    the block tables through an index map made once per block pattern (:func:`_band_map`: a k-path
    builds the same pattern at every point); thicker slabs, built once, by copying the entries in.
    """
    D, U = blocks.diagonal[index], blocks.upper[index]
    b, L = blocks.block_size, len(blocks.diagonal_type)
    if L <= BAND_MAP_MAX_LAYERS:
        take = _band_map(b, D.shape[0], U.shape[0], np.asarray(blocks.diagonal_type, np.int64).tobytes(),
                         np.asarray(blocks.link_type, np.int64).tobytes(), blocks.padding)
        return np.concatenate([D.ravel(), U.ravel(), [0.0]])[take]
    DL, UL = D[blocks.diagonal_type], U[blocks.link_type]  # (L, b, b), (L-1, b, b)
    return _band_layout(b, L, blocks.padding, 0.0, lambda r, c: DL[:, r, c], lambda c, q: UL[:, c, q])


#: Thickest slab whose band is gathered through a cached index map (16 maps of at most 2.4 MB).
BAND_MAP_MAX_LAYERS = 2048


def _band_layout(b: int, L: int, padding: int, zero, diagonal, link) -> NDArray:
    """The band storage of a block-tridiagonal matrix from its entries, shape=(2b, L b - padding).

    Column ``l b + c`` holds ``D_l[c + d, c]`` in row ``d`` for ``c + d < b`` and ``U_l[c, c + d - b]``
    below (the lower coupling block is U^T): ``diagonal(r, c)`` gives ``D_l[r, c]`` over the layers,
    ``link(c, q)`` ``U_l[c, q]`` over the links, ``zero`` (and its type) fills the rest.
    """
    band = np.full((2 * b, L, b), zero)
    for d in range(2 * b):
        for c in range(b):
            r = c + d
            if r < b:
                band[d, :, c] = diagonal(r, c)
            elif r < 2 * b and L > 1:
                band[d, :L - 1, c] = link(c, r - b)
    band = band.reshape(2 * b, L * b)
    n = L * b - padding
    return band if n == L * b else np.ascontiguousarray(band[:, :n])


@functools.lru_cache(maxsize=16)
def _band_map(b: int, n_d: int, n_u: int, dtype_bytes: bytes, ltype_bytes: bytes, padding: int) -> NDArray:
    """Where every entry of :func:`band_of`'s band comes from in ``[D.ravel(), U.ravel(), 0]``, shape=(2b, n)."""
    dtype = np.frombuffer(dtype_bytes, dtype=np.int64)
    ltype = np.frombuffer(ltype_bytes, dtype=np.int64)
    return _band_layout(b, len(dtype), padding, np.int64(n_d * b * b + n_u * b * b),
                        lambda r, c: dtype * b * b + r * b + c, lambda c, q: n_d * b * b + ltype * b * b + c * b + q)


def _safer_count(blocks: BlockTridiagonal, index: int, shifts: NDArray):
    """Counts below ``shifts`` of matrix ``index`` after the cyclic reduction grew, or None for each shift
    that none of the safer counts settles (then the caller flags it).

    First the compiled banded LDL^T in natural order (another elimination order, O(n kd^2); taken when
    its own multipliers stay below the engine's bar), then a pivoted dense LDL^T up to
    ``DENSE_INERTIA_MAX_DOF``.
    """
    out = [None] * len(shifts)
    if not blocks.is_complex:
        from ._native import kernels

        K = kernels()
        if K is not None:
            ab = band_of(blocks, index)
            work = np.empty_like(ab)
            kd = ab.shape[0] - 1
            for j, sigma in enumerate(shifts):
                neg, smallest, growth = K.count_below(ab, kd, float(sigma), work)
                if growth <= BANDED_COUNT_GROWTH_MAX and smallest > SINGULAR_RTOL * max(abs(sigma), blocks.scale[index]):
                    out[j] = int(neg)
    rest = [j for j, c in enumerate(out) if c is None]
    if rest and blocks.n <= DENSE_INERTIA_MAX_DOF:
        for j, c in zip(rest, pivoted_counts_below(_dense_matrix(blocks, index), shifts[rest])):
            out[j] = int(c)
    return out


def counts_below(blocks: BlockTridiagonal, shifts: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Eigenvalues below each shift, for every matrix of the batch.

    Typed block cyclic reduction; a count whose factorization grew beyond :data:`COUNT_GROWTH_MAX`
    is redone by the compiled banded LDL^T in natural order (real matrices) or a pivoted dense LDL^T
    (orders up to :data:`._plan.DENSE_INERTIA_MAX_DOF`); one none of them settles is flagged (the caller
    moves the shift, as for a singular pivot).

    Parameters
    ----------
    blocks : BlockTridiagonal
        ``n_batch`` matrices.
    shifts : array_like, shape=(n_batch, n_shift) or (n_shift,)
        Shifts (omega^2); a 1-D array applies to every matrix.

    Returns
    -------
    count : ndarray, shape=(n_batch, n_shift), int
        Number of eigenvalues ``< shift`` (equal to ``<= shift`` unless flagged).
    ambiguous : ndarray, shape=(n_batch, n_shift), bool
        A pivot was singular to rounding (an eigenvalue may sit on the shift), or the reduction grew
        on a matrix too large for the pivoted count: move the shift.
    """
    P = blocks.n_batch
    s = np.asarray(shifts, dtype=float)
    s = np.broadcast_to(s, (P, s.shape[-1]))  # (one row of shifts applies to every matrix)
    n_shift = s.shape[1]
    b = blocks.block_size
    eye = np.eye(b)  # (real shifts: a complex Hermitian diagonal stays complex Hermitian)
    # Batch = (matrix, shift) pairs, matrix-major.
    diag = blocks.diagonal[:, None] - s[:, :, None, None, None] * eye
    diag = diag.reshape(P * n_shift, *blocks.diagonal.shape[1:])
    upper = np.repeat(blocks.upper, n_shift, axis=0)
    scale = np.maximum(blocks.scale[:, None], np.abs(s)).reshape(-1)
    negative, smallest, growth, _ = reduce(plan_for(blocks.diagonal_type, blocks.link_type), diag, upper, scale)
    count = negative.reshape(P, n_shift)
    ambiguous = (smallest <= SINGULAR_RTOL).reshape(P, n_shift)
    unsafe = (growth > COUNT_GROWTH_MAX).reshape(P, n_shift) & ~ambiguous
    for i in np.flatnonzero(unsafe.any(axis=1)):
        cols = np.flatnonzero(unsafe[i])
        for j, c in zip(cols, _safer_count(blocks, int(i), s[i, cols])):
            if c is None:
                ambiguous[i, j] = True
            else:
                count[i, j] = c
    return count, ambiguous


def window_counts(blocks: BlockTridiagonal, edges: ArrayLike, *, max_moves: int = 8):
    """Certified eigenvalue counts ``#{lambda <= edge}`` at every edge, moving ambiguous edges.

    An edge whose factorization is singular to rounding is moved upwards by a
    relative ``1e-12`` (then 10x more, up to ``max_moves`` times), which counts
    an eigenvalue sitting on the edge as ``<= edge`` (the half-open window
    convention ``(f_min, f_max]``).

    Parameters
    ----------
    blocks : BlockTridiagonal
    edges : array_like, shape=(n_batch, n_edge) or (n_edge,)

    Returns
    -------
    count : ndarray, shape=(n_batch, n_edge), int
    moved : ndarray, shape=(n_batch, n_edge), float
        The edges actually used (equal to ``edges`` unless moved).
    """
    P = blocks.n_batch
    e = np.asarray(edges, dtype=float)
    e = np.array(np.broadcast_to(e, (P, e.shape[-1])))  # (one row of edges applies to every matrix)
    count, ambiguous = counts_below(blocks, e)
    step = 1e-12
    for _ in range(max_moves):
        if not ambiguous.any():
            break
        rows = np.flatnonzero(ambiguous.any(axis=1))
        scale = np.maximum(blocks.scale[rows, None], np.abs(e[rows]))
        e[rows] = np.where(ambiguous[rows], e[rows] + step * scale, e[rows])
        c, a = counts_below(blocks.take(rows), e[rows])
        count[rows] = np.where(ambiguous[rows], c, count[rows])
        ambiguous[rows] = ambiguous[rows] & a
        step *= 10
    return count, e

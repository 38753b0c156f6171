"""Shift-invert of block-tridiagonal slab matrices by typed block cyclic reduction.

A slab matrix ``H - sigma I`` has only a handful of distinct 6x6 blocks, and
block cyclic reduction keeps it that way: eliminating the odd layers leaves a
block-tridiagonal Schur complement on the even layers whose blocks are again of
a few *types* (interior ones stay uniform, only the layers near the two surfaces
differ).  Which type every layer and link has at every level depends on the
layer structure only, never on k∥ or the shift, so it is worked out once
(:class:`CyclicPlan`).  A numeric factorization at a new ``(k∥, sigma)`` is then
``O(log N)`` operations on 6x6 blocks (about a millisecond at N = 1e5 layers),
and it yields the inertia of ``H - sigma I`` on the way (Haynsworth additivity).

The O(N) part is the solve.  Every product of the forward reduction and the
back substitution is "one 6x6 block times many layer vectors of the same type",
so it is a single matrix-matrix product over all layers of the majority type
(plus a few rows of the other types), for a whole block of right-hand sides at
once: no loop over layers, and the cost per extra right-hand side is a memory
pass, not a LAPACK call per column.

Real symmetric and complex Hermitian matrices run through the same code: the
block below the diagonal is the conjugate transpose of the one above
(:func:`adjoint`, a plain transpose for real tables, so the real path does no
extra work), pivot blocks are Hermitian and their ``eigh`` gives real
eigenvalues, hence the inertia (Haynsworth additivity holds for any Hermitian
matrix).  Complex arithmetic costs about 4x real per block operation.

Pivot blocks are inverted through their eigen-decomposition (symmetric
pivoting inside the block); the reduction itself does not pivot between layers,
so a shift on (or within rounding of) an eigenvalue of a pivot block is
reported as singular and the caller moves the shift, and the growth of the factors is
returned so that a count that rounding may have changed is redone with pivoting
(:func:`._inertia.counts_below`).  Callers check the
residual of the solve where accuracy matters.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._window import SingularShiftError

__all__ = ["CyclicPlan", "CyclicFactor", "CyclicShiftInvert", "plan_for", "reduce", "weighted_abs_row_sums",
           "SINGULAR_RTOL", "adjoint", "table_dtype"]

#: A pivot eigenvalue below this times the matrix scale makes the count at that shift ambiguous.
SINGULAR_RTOL = 1e-13


def adjoint(a: NDArray) -> NDArray:
    """Conjugate transpose of the last two axes (a transposed view for real arrays: no copy)."""
    t = np.swapaxes(a, -1, -2)
    return t.conj() if np.iscomplexobj(t) else t


def table_dtype(*arrays) -> np.dtype:
    """complex128 if any of the block tables is complex, else float64."""
    return np.dtype(complex) if any(np.iscomplexobj(a) for a in arrays) else np.dtype(float)


def _unique_rows(*columns: NDArray) -> tuple[NDArray, NDArray]:
    """Distinct rows of stacked integer columns and the inverse map."""
    # One mixed-radix int64 key per row: 1-D unique is far faster than unique(axis=0).
    cols = [np.asarray(c, dtype=np.int64) + 1 for c in columns]  # -1 (absent) -> 0
    radix = [int(c.max()) + 1 if len(c) else 1 for c in cols]
    key = np.zeros(len(cols[0]), dtype=np.int64)
    for c, r in zip(cols, radix):
        key = key * r + c
    unique_key, inverse = np.unique(key, return_inverse=True)
    table = np.empty((len(unique_key), len(cols)), dtype=np.int64)
    rest = unique_key
    for j in range(len(cols) - 1, -1, -1):
        rest, table[:, j] = np.divmod(rest, radix[j])
    return table - 1, inverse.reshape(-1)


class _TypedRows:
    """Rows grouped by block type: the majority type in one product, the others by index.

    Parameters
    ----------
    types : ndarray, shape=(m,), int
        Block type of every row (index into a table of blocks).
    """

    def __init__(self, types: NDArray):
        types = np.asarray(types, dtype=np.int64)
        self.n = len(types)
        if self.n == 0:
            self.major, self.minor = 0, []
            return
        counts = np.bincount(types)
        self.major = int(np.argmax(counts))
        self.minor = [(int(t), np.flatnonzero(types == t)) for t in np.flatnonzero(counts) if t != self.major]

    def apply(self, table: NDArray, x: NDArray) -> NDArray:
        """``out[i] = x[i] @ table[type_i].T`` for x shape=(m, r, b): block times vectors, row by row."""
        m, r, b = x.shape
        out = (np.ascontiguousarray(x).reshape(m * r, b) @ table[self.major].T).reshape(m, r, b)
        for t, idx in self.minor:
            out[idx] = x[idx] @ table[t].T
        return out


@dataclass(frozen=True)
class _Level:
    """Structure of one level of the reduction (integers only)."""

    n_layers: int
    odd_types: NDArray       # distinct diagonal types of the odd rows
    odd_of: NDArray          # odd row -> index into odd_types
    odd_rows: _TypedRows     # the same, grouped
    left_pairs: NDArray      # (link, pivot) of the left corrections of even rows, -1 = none
    right_pairs: NDArray
    triples: NDArray         # new diagonal type -> (old type, left id, right id)
    links: NDArray           # new link type -> (link e, pivot e+1, link e+1)
    # Row groupings for the solve (by link type of the coupling used).
    fwd_left: _TypedRows     # even rows 1.. : U[link(2j-1)]^T z[j-1]
    fwd_right: _TypedRows    # even rows with a right odd neighbour: U[link(2j)] z[j]
    back_left: _TypedRows    # odd rows i: U[link(2i)]^T x_even[i]
    back_right: _TypedRows   # odd rows with a right even neighbour: U[link(2i+1)] x_even[i+1]


class CyclicPlan:
    """The structure-only part of typed block cyclic reduction of one block pattern.

    Parameters
    ----------
    diagonal_type : ndarray, shape=(L,), int
    link_type : ndarray, shape=(L-1,), int
    """

    def __init__(self, diagonal_type: NDArray, link_type: NDArray):
        self.diagonal_type = np.asarray(diagonal_type, dtype=np.int64).copy()
        self.link_type = np.asarray(link_type, dtype=np.int64).copy()
        self.n_layers = len(self.diagonal_type)
        levels = []
        dtype, ltype = self.diagonal_type, self.link_type
        while len(dtype) > 1:
            level, dtype, ltype = self._level(dtype, ltype)
            levels.append(level)
        self.levels = levels
        self.top_type = int(dtype[0])

    @staticmethod
    def _level(dtype: NDArray, ltype: NDArray):
        n = len(dtype)
        odd_types, odd_of = np.unique(dtype[1::2], return_inverse=True)
        odd_of = odd_of.reshape(-1)
        even = np.arange(0, n, 2)
        n_even = len(even)
        has_left = even >= 1
        has_right = even + 1 <= n - 1
        left_pivot = np.full(n_even, -1)
        left_link = np.full(n_even, -1)
        left_pivot[has_left] = odd_of[(even[has_left] - 1) // 2]
        left_link[has_left] = ltype[even[has_left] - 1]
        right_pivot = np.full(n_even, -1)
        right_link = np.full(n_even, -1)
        right_pivot[has_right] = odd_of[(even[has_right] + 1) // 2]
        right_link[has_right] = ltype[even[has_right]]
        left_pairs, lw = _unique_rows(left_link, left_pivot)
        right_pairs, rw = _unique_rows(right_link, right_pivot)
        left_id = np.where(left_pairs[lw, 0] >= 0, lw, -1)
        right_id = np.where(right_pairs[rw, 0] >= 0, rw, -1)
        triples, new_dtype = _unique_rows(dtype[even], left_id, right_id)
        e = even[even + 2 <= n - 1]
        if len(e):
            links, new_ltype = _unique_rows(ltype[e], odd_of[(e + 1) // 2], ltype[e + 1])
        else:
            links, new_ltype = np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
        n_odd = n // 2
        odd = 2 * np.arange(n_odd) + 1
        level = _Level(
            n_layers=n, odd_types=odd_types, odd_of=odd_of, odd_rows=_TypedRows(odd_of),
            left_pairs=left_pairs, right_pairs=right_pairs,
            triples=triples, links=links,
            fwd_left=_TypedRows(ltype[even[has_left] - 1]),
            fwd_right=_TypedRows(ltype[even[has_right]]),
            back_left=_TypedRows(ltype[odd - 1]),
            back_right=_TypedRows(ltype[odd[odd + 1 <= n - 1]]))
        return level, new_dtype, new_ltype


@dataclass
class CyclicFactor:
    """Numeric factorization of ``A = H - sigma I`` for one matrix: tables per level.

    Attributes
    ----------
    negative : int
        Negative eigenvalues of ``A`` (inertia; eigenvalues of ``H`` below sigma).
    smallest_pivot : float
        Smallest |pivot eigenvalue| relative to the matrix scale (how near sigma is to singular).
    """

    plan: CyclicPlan
    pivot_inverse: list   # per level, (n_odd_types, b, b), float64 or complex128
    upper: list           # per level, the link table (n_link_types, b, b)
    top_inverse: NDArray
    negative: int
    smallest_pivot: float

    @property
    def singular(self) -> bool:
        """A pivot block was singular to rounding."""
        return self.smallest_pivot <= SINGULAR_RTOL

    def solve(self, rhs: NDArray) -> NDArray:
        """``A^-1 rhs`` for rhs shape=(n,) or (n, r), n = b * L (complex if ``A`` or ``rhs`` is)."""
        b = self.top_inverse.shape[-1]
        dtype = np.result_type(rhs, self.top_inverse)
        L = self.plan.n_layers
        squeeze = rhs.ndim == 1
        B = rhs.reshape(L, b, -1)
        r = B.shape[2]
        x = np.ascontiguousarray(B.transpose(0, 2, 1), dtype=dtype)  # (L, r, b): one layer's r vectors per row
        saved = []
        for level, pinv, U in zip(self.plan.levels, self.pivot_inverse, self.upper):
            n = level.n_layers
            z = level.odd_rows.apply(pinv, x[1::2])
            even = x[0::2].copy()
            n_left = level.fwd_left.n
            if n_left:
                even[1:1 + n_left] -= level.fwd_left.apply(adjoint(U), z[:n_left])
            n_right = level.fwd_right.n
            if n_right:
                even[:n_right] -= level.fwd_right.apply(U, z[:n_right])
            saved.append((x[1::2], z))
            x = even
        x = x @ self.top_inverse.T
        for level, pinv, U, (b_odd, z) in zip(reversed(self.plan.levels), reversed(self.pivot_inverse),
                                               reversed(self.upper), reversed(saved)):
            n = level.n_layers
            n_odd = n // 2
            t = level.back_left.apply(adjoint(U), x[:n_odd])
            n_right = level.back_right.n
            if n_right:
                t[:n_right] += level.back_right.apply(U, x[1:1 + n_right])
            x_odd = z - level.odd_rows.apply(pinv, t)
            full = np.empty((n, r, b), dtype=dtype)
            full[0::2] = x
            full[1::2] = x_odd
            x = full
        out = x.transpose(0, 2, 1).reshape(L * b, r)
        return out[:, 0].copy() if squeeze else np.ascontiguousarray(out)


def _pivots(blocks: NDArray, scale: NDArray):
    """Inverses, negative counts and near-singularity of Hermitian (real symmetric) pivot blocks.

    blocks shape=(P, T, b, b), scale shape=(P,); returns (P, T, b, b), (P, T) int, (P,) smallest
    |eigenvalue| / scale.
    """
    w, v = np.linalg.eigh(blocks)
    negative = (w < 0).sum(axis=-1)
    floor = SINGULAR_RTOL * scale[:, None, None]
    small = (np.abs(w).min(axis=(1, 2)) / scale) if w.size else np.full(len(scale), np.inf)
    w_safe = np.where(np.abs(w) <= floor, np.where(w < 0, -floor, floor), w)
    return (v / w_safe[..., None, :]) @ adjoint(v), negative, small


def reduce(plan: CyclicPlan, diagonal: NDArray, upper: NDArray, scale: NDArray, *, keep: bool = False):
    """Typed block cyclic reduction of a batch of matrices with one block pattern.

    Parameters
    ----------
    plan : CyclicPlan
    diagonal : ndarray, shape=(P, n_diag_types, b, b), float64 or complex128
        Distinct diagonal blocks of every matrix (shift already subtracted), Hermitian.
    upper : ndarray, shape=(P, n_link_types, b, b)
        ``A[l, l+1]``; the block below is its conjugate transpose.
    scale : ndarray, shape=(P,)
        Size of the entries, for the singularity test.
    keep : bool
        Also return the factor tables (for solves).

    Returns
    -------
    negative : ndarray, shape=(P,), int
        Negative eigenvalues (Haynsworth: the sum over the pivot blocks).
    smallest : ndarray, shape=(P,)
        Smallest |pivot eigenvalue| / scale: below SINGULAR_RTOL the count is ambiguous.
    growth : ndarray, shape=(P,)
        Largest entry of the block L factor (``U^H P^-1``, dimensionless) or of a Schur complement
        (relative to ``scale``): the reduction does not pivot between layers, so a large growth means
        rounding may have changed the count (:data:`._inertia.COUNT_GROWTH_MAX`).
    tables : (pivot inverses per level, links per level, top inverse) or None
    """
    dtype = table_dtype(diagonal, upper)
    D = np.asarray(diagonal, dtype=dtype)
    U = np.asarray(upper, dtype=dtype)
    P, _, b, _ = D.shape
    scale = np.asarray(scale, dtype=float)
    negative = np.zeros(P, dtype=np.int64)
    smallest = np.full(P, np.inf)
    growth = np.zeros(P)
    pivots, links = [], []
    for level in plan.levels:
        inv, neg, small = _pivots(D[:, level.odd_types], scale)
        negative += (neg * np.bincount(level.odd_of, minlength=len(level.odd_types))[None, :]).sum(axis=1)
        smallest = np.minimum(smallest, small)
        if keep:
            pivots.append(inv[0])
            links.append(U[0])

        def corrections(pairs, transpose_first):
            out = np.zeros((P, len(pairs) + 1, b, b), dtype=dtype)  # the extra last row: "no correction" (-1)
            valid = np.flatnonzero(pairs[:, 0] >= 0)
            if len(valid):
                u = U[:, pairs[valid, 0]]
                p = inv[:, pairs[valid, 1]]
                ut = adjoint(u)
                multiplier = ut @ p if transpose_first else u @ p  # the block L factor's entries
                np.maximum(growth, np.abs(multiplier).max(axis=(1, 2, 3)), out=growth)
                out[:, valid] = multiplier @ u if transpose_first else multiplier @ ut
            return out

        left = corrections(level.left_pairs, True)
        right = corrections(level.right_pairs, False)
        t = level.triples
        D = D[:, t[:, 0]] - left[:, t[:, 1]] - right[:, t[:, 2]]
        np.maximum(growth, np.abs(D).max(axis=(1, 2, 3)) / scale, out=growth)  # Schur complements
        if len(level.links):
            lk = level.links
            U = -(U[:, lk[:, 0]] @ inv[:, lk[:, 1]] @ U[:, lk[:, 2]])
        else:
            U = np.zeros((P, 0, b, b), dtype=dtype)
    top, neg, small = _pivots(D[:, [plan.top_type]], scale)
    negative += neg[:, 0]
    smallest = np.minimum(smallest, small)
    np.maximum(growth, np.abs(D).max(axis=(1, 2, 3)) / scale, out=growth)
    return negative, smallest, growth, ((pivots, links, top[0, 0]) if keep else None)


def factor(plan: CyclicPlan, diagonal: NDArray, upper: NDArray, sigma: float, scale: float) -> CyclicFactor:
    """Factor ``H - sigma I`` of one matrix from its block tables.

    Parameters
    ----------
    diagonal : ndarray, shape=(n_diag_types, b, b)
    upper : ndarray, shape=(n_link_types, b, b)
    sigma : float
    scale : float
        Size of the entries, for the singularity test.
    """
    b = diagonal.shape[-1]
    scale = max(float(scale), abs(float(sigma)))
    negative, smallest, _, (pivots, links, top) = reduce(plan, (diagonal - sigma * np.eye(b))[None],
                                                      np.asarray(upper)[None], np.array([scale]), keep=True)
    return CyclicFactor(plan, pivots, links, top, int(negative[0]), float(smallest[0]))


_PLANS: dict = {}


def plan_for(diagonal_type: NDArray, link_type: NDArray) -> CyclicPlan:
    """The plan of a block pattern, cached (a batch over k∥ and shifts reuses one pattern)."""
    key = (len(diagonal_type), hash(np.asarray(diagonal_type).tobytes()), hash(np.asarray(link_type).tobytes()))
    plan = _PLANS.get(key)
    if plan is None or not (np.array_equal(plan.diagonal_type, diagonal_type)
                            and np.array_equal(plan.link_type, link_type)):
        if len(_PLANS) > 16:
            _PLANS.clear()
        plan = _PLANS[key] = CyclicPlan(diagonal_type, link_type)
    return plan


def weighted_abs_row_sums(blocks, weight: NDArray, index: int = 0) -> NDArray:
    """``|H| @ w`` for a weight vector that repeats every layer, from the block tables, shape=(L*b,).

    Parameters
    ----------
    weight : ndarray, shape=(b,)
        The per-layer weights (identical beads: the square roots of one bead's masses).
    """
    D = np.abs(blocks.diagonal[index]) @ weight           # (n_diag_types, b)
    U = np.abs(blocks.upper[index])
    up = U @ weight                                       # (n_link_types, b): coupling to the layer above
    down = np.swapaxes(U, -1, -2) @ weight                # coupling to the layer below (|U^H| = |U|^T)
    L = len(blocks.diagonal_type)
    sums = D[blocks.diagonal_type].copy()
    if L > 1:
        sums[:-1] += up[blocks.link_type]
        sums[1:] += down[blocks.link_type]
    return sums.reshape(-1)


class CyclicShiftInvert:
    """``(H - sigma I)^-1`` of one block-tridiagonal matrix by typed block cyclic reduction.

    The plan (structure) is shared by every matrix of the layer pattern; :meth:`factor`
    at a new shift costs O(log N) block operations.  Same ``factor(H, sigma)`` /
    ``solve(x)`` interface as the banded LU of the scipy backend (``H`` is not read:
    the block tables are the matrix).

    Parameters
    ----------
    blocks : BlockTridiagonal
        One unpadded matrix.
    """

    def __init__(self, blocks):
        if blocks.n_batch != 1 or blocks.padding:
            raise ValueError("cyclic shift-invert needs one unpadded block-tridiagonal matrix")
        self._plan = plan_for(blocks.diagonal_type, blocks.link_type)
        self._blocks = blocks
        self._factor = None

    def factor(self, H, sigma: float, *, allow_singular: bool = False) -> None:
        """Factor ``H - sigma I``; a pivot singular to rounding raises SingularShiftError unless allowed.

        Inverse iteration allows it: the solve then grows along the eigenvector, which is the point.
        """
        blocks = self._blocks
        f = factor(self._plan, blocks.diagonal[0], blocks.upper[0], sigma, blocks.scale[0])
        if (f.singular and not allow_singular) or not np.isfinite(f.top_inverse).all():
            raise SingularShiftError(f"pivot block singular to rounding at shift {sigma!r}")
        self._factor = f

    @property
    def negative(self) -> int:
        """Eigenvalues below the current shift (inertia of the last factorization)."""
        return self._factor.negative

    def solve(self, x: NDArray) -> NDArray:
        x = np.asarray(x)
        return self._factor.solve(x if np.iscomplexobj(x) else np.asarray(x, dtype=float))

"""Windows of layered matrices by symmetry sectors and compiled Sturm/Rayleigh-quotient kernels.

A slab's mass-scaled real-gauge ``H`` is block tridiagonal over layers with a
handful of distinct blocks.  Two exact symmetries shrink every window problem
before any arithmetic:

* **mirror sectors** (:mod:`._sectors`): on a mirror line of the surface zone the
  six components fall apart into groups the blocks never couple (Γ̄–X̄: 3 + 3);
* **the layer-reversal fold**: when the top and bottom terminations are equal, the
  reflection ``l -> N-1-l`` combined with a per-component sign ``S`` (found from
  the blocks, not assumed) maps ``H`` onto itself, so the even and odd
  combinations ``(x_l ± S x_{N-1-l})/sqrt(2)`` decouple into two matrices of half
  the order (for odd N the middle layer joins the sector whose sign it carries).

Each sector is an orthogonal change of basis, so Sylvester counts of the sectors
add up to the count of ``H``; the caller's certified count of the whole matrix is
checked against that sum.  Each sector is a real symmetric banded matrix (lower
band storage, half-bandwidth ``2 b - 1`` for b components per layer), solved by
the compiled kernels of ``_ckernels.c`` (``sm_window_pairs``: bisection by Sturm counts,
safeguarded Rayleigh-quotient iteration), with LAPACK's ``dsbevd`` plus compiled inverse
iteration as the fallback; a package installed without a C compiler solves every sector
by LAPACK's windowed band solver (``dsbevx``, sectors up to ``SECTOR_LAPACK_MAX_ORDER``).  Vectors are scattered back to natural DOF order, and ``H @ y``
for the residuals is recomputed from the layer blocks of the unsplit matrix.
"""
from __future__ import annotations

import contextlib
import functools
import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._inertia import BANDED_COUNT_GROWTH_MAX, BlockTridiagonal, band_of, window_counts
from ._plan import SECTOR_LAPACK_MAX_ORDER
from ._sectors import decoupled_components
from ._window import WindowResult

__all__ = ["Sector", "SurfacePiece", "sectors_of", "surface_pieces", "padded", "band_matmul", "layered_window",
           "layered_result", "layered_spectrum", "block_matmul",
           "FOLD_RTOL", "METHOD"]

#: The reflection symmetry must hold to this relative size of the blocks (rounding of the gauge).
FOLD_RTOL = 1e-13
#: Residual bar of accepted pairs, relative to ||H||_1 (the other backends' bar).
RESIDUAL_RTOL = 1e-13
#: Eigenvalues closer than this times ||H|| are treated as one cluster (orthogonalised together).
CLUSTER_RTOL = 1e-12
#: What ``info["method"]`` says of a window this engine solved.
METHOD = "symmetry sectors + Sturm bisection and Rayleigh-quotient iteration (compiled)"
#: ... and one solved without the compiled kernels (the package installed without a C compiler).
METHOD_LAPACK = "symmetry sectors + LAPACK dsbevx on each (no compiled kernels)"
#: Fixed seed of the start vectors: results are reproducible run to run.
SEED = 20261214
#: Off-diagonal Gram entries above this send a group of vectors through Rayleigh-Ritz.
ORTHOGONALITY_RTOL = 1e-11
#: Below this order the sectors are solved one after the other (thread hand-off costs more).
PARALLEL_MIN_DOF = 20000
# (Not by the window's work: at N = 200 with 177 modes, 59 + 58 + 30 + 30 over four 300-row sectors, two
# threads took 33 ms against 28 ms on one, measured quiet on this 2-core machine.)
#: Slabs of at least this many layers first look for their window's pairs near the surfaces ...
LOCALIZED_MIN_LAYERS = 2000
#: ... in the first this many layers (then 4x as many), :func:`_localized_pairs`.
LOCALIZED_LAYERS = 64
#: Up to this many runs of consecutive sorted columns, sector vectors are scattered into place run by run.
MAX_SCATTER_RUNS = 16


@dataclass(frozen=True)
class Sector:
    """One symmetry sector of a layered matrix.

    Attributes
    ----------
    ab : ndarray, shape=(kd + 1, n_s)
        Lower band storage of the sector matrix.
    kd : int
        Half-bandwidth.
    name : str
        Which sector ("components (0, 2, 4), even under layer reversal", ...).
    group : tuple of int
        The block components the sector is made of.
    blocks : BlockTridiagonal or None
        The sector in block form (its certified inertia counts come from here).
    layout : tuple
        ``(L, b, components, sign S or None, parity, kept middle components or None)``: how
        :meth:`scatter` puts sector vectors back in natural order.
    """

    ab: NDArray[np.float64]
    kd: int
    name: str
    group: tuple = ()
    blocks: BlockTridiagonal | None = None
    layout: tuple = ()

    @property
    def n(self) -> int:
        return self.ab.shape[1]

    def row_components(self) -> NDArray[np.int64]:
        """The block component (0 .. b-1) of every sector row, shape=(n_s,)."""
        L, b, g, S, parity, keep = self.layout
        g = np.asarray(g)
        if S is None:
            return np.tile(g, L)
        rows = np.tile(g, L // 2)
        return np.concatenate([rows, g[keep]]) if keep is not None and len(keep) else rows

    def scatter(self, x: NDArray, out: NDArray, rows: tuple | None = None) -> None:
        """Write the sector vectors ``x`` (n_s, m) into ``out`` (n, m, zero on entry) in natural DOF order.

        Strided copies per layer range (no index arrays): the sector is the components ``g`` of
        every layer, or of layers 0..p-1 combined with their mirror images (and the middle layer).
        ``rows = (first, end)``: ``x`` is zero outside those sector rows (pairs of surface pieces),
        and only the layers they map to are written.
        """
        L, b, g, S, parity, keep = self.layout
        m = x.shape[1]
        out3 = out.reshape(L, b, m)
        g = np.asarray(g)
        bg = len(g)
        p = L // 2 if S is not None else L  # layers (or layer pairs) of the sector's first rows
        l0, l1 = (0, p) if rows is None else (min(rows[0] // bg, p), min(-(-rows[1] // bg), p))
        if S is None:
            out3[l0:l1, g, :] = x[l0 * bg:l1 * bg].reshape(l1 - l0, bg, m)
            return
        inv = 1.0 / np.sqrt(2.0)
        pairs = x[l0 * bg:l1 * bg].reshape(l1 - l0, bg, m)
        out3[l0:l1, g, :] = inv * pairs
        out3[L - l1:L - l0, g, :] = (parity * inv * S[None, :, None] * pairs)[::-1]
        if keep is not None and len(keep) and (rows is None or rows[1] > p * bg):
            out3[p, g[keep], :] = x[p * bg:]


def _mirror_pairs(types: NDArray) -> NDArray:
    """The distinct pairs (type of l, type of its mirror image) of a type sequence, shape=(p, 2)."""
    key = types.tobytes()
    pairs = _MIRROR_PAIRS.get(key)
    if pairs is None:  # (the same few type sequences at every k∥ of a path)
        base = int(types.max()) + 1 if len(types) else 1
        codes = np.unique(types * base + types[::-1])
        pairs = _MIRROR_PAIRS[key] = np.column_stack([codes // base, codes % base]).astype(np.int64)
    return pairs


_MIRROR_PAIRS: dict = {}


def _reflection_sign(D: NDArray, dtype: NDArray, U: NDArray, ltype: NDArray, tol: float) -> NDArray | None:
    """A sign vector S with ``S D_l S = D_{L-1-l}`` and ``S U_l^T S = U_{L-2-l}`` for every layer, or None.

    Every one of the 2^b sign vectors is checked at once against every distinct pair of blocks; the
    sign found last (it holds along a whole k-path) is preferred, then the first in
    ``itertools.product((1, -1), repeat=b)`` order (S and -S act alike: the choice only fixes the
    sectors' sign convention).
    """
    b = D.shape[-1]
    pd, pu = _mirror_pairs(dtype), _mirror_pairs(ltype)
    A = np.concatenate([D[pd[:, 0]], np.swapaxes(U[pu[:, 0]], -1, -2)])  # S A_i S must equal C_i
    C = np.concatenate([D[pd[:, 1]], U[pu[:, 1]]])
    signs = _signs(b)
    err = np.abs(_sign_products(b)[:, None] * A[None] - C[None]).reshape(len(signs), -1).max(axis=1, initial=0.0)
    ok = err <= tol
    last = _LAST_SIGN.get(b)
    if last is not None and ok[_sign_index(last)]:
        return last
    if not ok.any():
        return None
    s = signs[int(np.argmax(ok))]
    _LAST_SIGN[b] = s
    return s


@functools.lru_cache(maxsize=None)
def _signs(b: int) -> NDArray:
    """All 2^b sign vectors, in ``itertools.product((1, -1), repeat=b)`` order, shape=(2^b, b)."""
    return np.array(list(itertools.product((1.0, -1.0), repeat=b)))


@functools.lru_cache(maxsize=None)
def _sign_products(b: int) -> NDArray:
    """``s_i s_j`` of every sign vector of :func:`_signs`, shape=(2^b, b, b)."""
    s = _signs(b)
    return s[:, :, None] * s[:, None, :]


def _sign_index(s: NDArray) -> int:
    """The row of :func:`_signs` holding ``s``."""
    index = 0
    for x in s.tolist():
        index = 2 * index + (x < 0)
    return index


#: The sign found last, per block size: tried first (it holds along a whole k-path).
_LAST_SIGN: dict = {}


def sectors_of(blocks: BlockTridiagonal, *, fold: bool = True) -> list[Sector]:
    """The symmetry sectors of one block-tridiagonal matrix (a single sector when it has no symmetry).

    Parameters
    ----------
    blocks : BlockTridiagonal
        One matrix (``n_batch == 1``), no padding.
    fold : bool
        Use the layer-reversal symmetry when present.
    """
    if blocks.n_batch != 1 or blocks.padding:
        raise ValueError("sectors_of needs one unpadded matrix")
    b = blocks.block_size
    groups = decoupled_components(blocks) or [np.arange(b)]
    L = len(blocks.diagonal_type)
    scale = float(blocks.scale[0])
    out = []
    for g in groups:
        D = blocks.diagonal[0][:, g][:, :, g]
        U = blocks.upper[0][:, g][:, :, g]
        dtype, ltype = blocks.diagonal_type, blocks.link_type
        S = _reflection_sign(D, dtype, U, ltype, FOLD_RTOL * scale) if (fold and L >= 2) else None
        label = f"components {tuple(int(c) for c in g)}"
        if S is None:
            out.append(_sector(D, dtype, U, ltype, 0, scale, label, g, (L, b, g, None, 1.0, None)))
            continue
        for parity in (1.0, -1.0):
            out.append(_folded_sector(D, dtype, U, ltype, S, parity, g, b, L, scale, label))
    return out


def _sector(D, types, U, ltypes, padding, scale, name, g, layout) -> Sector:
    """A sector from its block tables: the block form (for certified counts) and its band storage."""
    blocks = BlockTridiagonal(D[None], np.asarray(types, dtype=np.int64), U[None],
                              np.asarray(ltypes, dtype=np.int64), int(padding), np.array([scale]))
    return Sector(band_of(blocks), 2 * D.shape[-1] - 1, name, tuple(int(x) for x in g),
                  blocks, layout)


def _folded_sector(D, dtype, U, ltype, S, parity, g, b, L, scale, label) -> Sector:
    """One parity of the layer-reversal fold: layers 0..p-1 paired with their mirror images."""
    bg = len(g)
    p = L // 2
    name = f"{label}, {'even' if parity > 0 else 'odd'} under layer reversal"
    if L % 2 == 0:
        # layers 0..p-1; the last couples to its own mirror image: D + parity * U S
        types = dtype[:p].copy()
        last = D[types[-1]] + parity * U[ltype[p - 1]] * S[None, :]
        types[-1] = len(D)
        return _sector(np.concatenate([D, last[None]]), types, U, ltype[:p - 1], 0, scale, name, g,
                       (L, b, g, S, parity, None))
    # odd N: the middle layer p keeps the components whose sign equals the parity (the others are
    # padded with a huge diagonal, so block counts never see them, and left out of the band)
    keep = np.flatnonzero(S == parity)
    k = len(keep)
    middle = np.zeros((bg, bg))
    middle[:k, :k] = D[dtype[p]][np.ix_(keep, keep)]
    middle[k:, k:] = np.eye(bg - k) * 1e30 * scale
    link = np.zeros((bg, bg))
    link[:, :k] = np.sqrt(2.0) * U[ltype[p - 1]][:, keep]  # rows: layer p-1, columns: middle
    types = np.concatenate([dtype[:p], [len(D)]])
    ltypes = np.concatenate([ltype[:p - 1], [len(U)]])
    return _sector(np.concatenate([D, middle[None]]), types, np.concatenate([U, link[None]]), ltypes, bg - k,
                   scale, name, g, (L, b, g, S, parity, keep))


def block_matmul(blocks: BlockTridiagonal, y: NDArray) -> NDArray:
    """``H @ y`` from the layer blocks of one matrix (no sparse matrix formed), y shape=(n, m).

    Layer-major data is viewed as (b, L*m) panels, so each distinct block is one GEMM over
    every layer that uses it.
    """
    b = blocks.block_size
    L = len(blocks.diagonal_type)
    m = y.shape[1]
    Y = np.ascontiguousarray(y.reshape(L, b, m).transpose(1, 0, 2))  # (b, L, m)
    D = blocks.diagonal[0]
    U = blocks.upper[0]
    dtype, ltype = blocks.diagonal_type, blocks.link_type
    common = np.bincount(dtype).argmax()
    out = (D[common] @ Y.reshape(b, -1)).reshape(b, L, m)
    for t in np.unique(dtype):
        if t != common:
            sel = np.flatnonzero(dtype == t)
            out[:, sel] = np.einsum("ij,jlm->ilm", D[t], Y[:, sel])
    if L > 1:
        if np.all(ltype == ltype[0]):
            Ut = U[ltype[0]]
            out[:, :-1] += (Ut @ Y[:, 1:].reshape(b, -1)).reshape(b, L - 1, m)
            out[:, 1:] += (Ut.T @ Y[:, :-1].reshape(b, -1)).reshape(b, L - 1, m)
        else:
            for t in np.unique(ltype):
                sel = np.flatnonzero(ltype == t)
                out[:, sel] += np.einsum("ij,jlm->ilm", U[t], Y[:, sel + 1])
                out[:, sel + 1] += np.einsum("ji,jlm->ilm", U[t], Y[:, sel])
    return out.transpose(1, 0, 2).reshape(-1, m)


def _norm1(ab: NDArray, kd: int) -> float:
    """``||A||_1`` of a symmetric band matrix from its lower band storage."""
    n = ab.shape[1]
    col = np.abs(ab).sum(axis=0)
    for d in range(1, min(kd, n - 1) + 1):
        col[d:] += np.abs(ab[d, :n - d])
    return float(col.max())


def _sector_counts(K, sec: Sector, lo: float, hi: float):
    """Eigenvalues of the sector below ``lo`` and ``hi``, or None when an edge sits on one of them.

    The compiled unpivoted LDL^T count is used when its multipliers stay small (then it is a
    congruence computed stably enough for Sylvester's law); otherwise block cyclic reduction
    with diagonalised pivot blocks.  Either way the caller checks that the sector counts add up
    to the certified count of the whole matrix.
    """
    if K is None:  # (no compiled kernels: block cyclic reduction alone)
        c, used = window_counts(sec.blocks, np.array([[lo, hi]]))
        return None if np.any(used[0] != (lo, hi)) else (int(c[0, 0]), int(c[0, 1]))
    work = np.empty_like(sec.ab)
    out = []
    for edge in (lo, hi):
        neg, smallest, growth = K.count_below(sec.ab, sec.kd, edge, work)
        if growth > BANDED_COUNT_GROWTH_MAX or smallest <= 1e-13 * max(abs(edge), float(sec.blocks.scale[0])):
            (c,), used = window_counts(sec.blocks, np.array([[edge]]))
            if used[0, 0] != edge:
                return None
            neg = int(c[0])
        out.append(int(neg))
    return tuple(out)


class CompiledPairs:
    """The engine's own sector solver: compiled Sturm bisection and safeguarded Rayleigh-quotient
    iteration on a symmetric band matrix (``sm_window_pairs`` of ``_ckernels.c``).

    The protocol of every per-sector solver of :func:`layered_window` (the slepc backend's is
    :class:`._slepc_sectors.SlepcPairs`):

    ``pairs(band, lo, hi, c_lo, c_hi, norm, stats, key)``
        The ``c_hi - c_lo`` eigenpairs in (lo, hi] of a band matrix (a :class:`Sector` or a
        :class:`SurfacePiece`: ``ab``, ``kd``, ``n``) whose Sylvester counts below the edges are
        ``c_lo`` and ``c_hi``; ``norm`` is its ``||A||_1``, ``stats`` the job's counters, ``key``
        ``(sector name, first row of a surface piece or None)``.  Returns ``(lam, V, A V, residuals)``
        (``||A v - lam v||`` of the unit vectors, each at most ``bar * norm``), or None.
    ``K``, ``bar``, ``parallel``, ``fallback``
        The kernels (counts of surface pieces), the residual bar, whether two sectors of a thick
        slab may run on two threads, whether a sector it fails on may go to LAPACK (not when that
        would ignore options the caller gave the solver).
    ``context()``, ``describe(info, busy)``
        Around all sector solves of one window; ``info["method"]`` of a window where ``busy``
        sectors held modes.
    """

    bar = RESIDUAL_RTOL
    parallel = fallback = True

    def __init__(self, K):
        self.K = K

    def context(self):
        return contextlib.nullcontext()

    def pairs(self, band, lo, hi, c_lo, c_hi, norm, stats, key):
        m, n = c_hi - c_lo, band.n
        lam, V, HV, res = np.empty(m), np.empty((n, m)), np.empty((n, m)), np.empty(m)
        status, found = self.K.window_pairs(band.ab, band.kd, lo, hi, c_lo, c_hi, norm, RESIDUAL_RTOL, CLUSTER_RTOL,
                                            SEED, m, lam, V, HV, res, np.empty_like(band.ab), stats["calls"])
        if status != 0 or found != m:
            return None
        if key[1] is None:
            stats["rqi_sectors"] += 1
        return lam, V, HV, res

    def describe(self, info, busy):
        return METHOD


def _sector_window(solver, sec: Sector, lo: float, hi: float, c_lo: int, c_hi: int, stats: dict):
    """Every pair of one sector in (lo, hi] (certified counts ``c_lo``, ``c_hi`` below the edges).

    Thick sectors first on their surface pieces, then the whole sector by ``solver`` (None: no
    compiled kernels); LAPACK when that fails on a small sector; nothing (a count of 0, which the
    caller's sum check turns into a refusal) on a large one.
    """
    m = c_hi - c_lo
    n = sec.n
    if m == 0:
        return np.zeros(0), np.zeros((n, 0)), np.zeros((n, 0)), 0, None
    norm = _norm1(sec.ab, sec.kd)
    if solver is not None:
        if sec.layout and sec.layout[0] >= LOCALIZED_MIN_LAYERS:
            found = _localized_pairs(solver, sec, lo, hi, m, norm, stats)
            if found is not None:
                stats["localized_sectors"] = stats.get("localized_sectors", 0) + 1
                return found
        found = solver.pairs(sec, lo, hi, c_lo, c_hi, norm, stats, (sec.name, None))
        if found is not None:
            return found[0], found[1], found[2], m, found[3]
    if n > SECTOR_LAPACK_MAX_ORDER or (solver is not None and not solver.fallback):
        # LAPACK's band reduction is O(n^2) and its windowed vectors need an n x n transformation.
        stats["failed_sectors"] = stats.get("failed_sectors", 0) + 1
        return np.zeros(0), np.zeros((n, 0)), None, 0, None
    stats["lapack_sectors"] += 1
    return (*_lapack_sector(None if solver is None else solver.K, sec, lo, hi, norm, m), None)


@dataclass(frozen=True)
class SurfacePiece:
    """The principal submatrix of a thick sector's first (or last) layers, deeper layers clamped.

    Attributes
    ----------
    ab, kd : band storage and half-bandwidth of the piece
    start : int
        Its first row in the sector.
    scale : float
        Size of the matrix and window, for trusting an LDL^T count.
    c_lo, c_hi : int
        Its eigenvalues below the window's edges.
    """

    ab: NDArray[np.float64]
    kd: int
    start: int
    scale: float
    c_lo: int
    c_hi: int
    blocks: None = None  # (a piece has no block form: its counts are its own LDL^T's)
    name: str = "surface piece"

    @property
    def n(self) -> int:
        return self.ab.shape[1]


def surface_pieces(K, sec: Sector, lo: float, hi: float, m: int):
    """The surface pieces of a thick sector that count exactly its ``m`` window eigenvalues, size by size.

    A surface state decays into the slab over a few layers, so on a thick slab it is, to
    rounding, an eigenvector of the principal submatrix of the first layers of the sector (the
    layer pairs next to the surfaces when folded; the first and the last layers otherwise): the
    same slab with every deeper layer clamped.  Pieces of :data:`LOCALIZED_LAYERS` layers, then 4x
    as many, are counted at both edges; every size whose pieces hold exactly the ``m`` eigenvalues
    of the whole sector is yielded (a list of :class:`SurfacePiece`).  It stops at a count it cannot
    trust, or when the pieces hold more (a state of the clamped cut).  The callers solve the pieces,
    pad the pairs (:func:`padded`) and accept them only on their residuals in the whole sector,
    whose counts stay the certificate.
    """
    L, b, g, S, parity, keep = sec.layout
    bg, n, kd = len(g), sec.n, sec.kd
    ends = 1 if S is not None else 2  # folded: both surfaces are the head
    scale = max(abs(lo), abs(hi), float(sec.blocks.scale[0]))
    layers = LOCALIZED_LAYERS
    while 4 * layers * bg * ends <= n:
        nt = layers * bg
        pieces = []
        for start in (0, n - nt)[:ends]:
            ab = np.array(sec.ab[:, start:start + nt])
            d, j = np.ogrid[:kd + 1, :nt]
            ab[j + d >= nt] = 0.0  # (entries of rows outside the piece)
            work = np.empty_like(ab)
            counts = []
            for edge in (lo, hi):
                neg, smallest, growth = K.count_below(ab, kd, edge, work)
                if growth > BANDED_COUNT_GROWTH_MAX or smallest <= 1e-13 * scale:
                    return
                counts.append(int(neg))
            pieces.append(SurfacePiece(ab, kd, start, scale, *counts))
        total = sum(p.c_hi - p.c_lo for p in pieces)
        if total > m:
            return
        if total == m:
            yield pieces
        layers *= 4


def padded(sec: Sector, piece: SurfacePiece, V: NDArray):
    """A piece's vectors as vectors of the whole sector on the rows they reach: ``(rows, V rows, A V rows)``.

    The rows are the piece's and ``kd`` more on each side, where its couplings to the clamped
    layers land; the product there is the whole sector's band over those rows.
    """
    a, b = max(piece.start - sec.kd, 0), min(piece.start + piece.n + sec.kd, sec.n)
    ext = np.zeros((b - a, V.shape[1]))
    ext[piece.start - a:piece.start - a + piece.n] = V
    return slice(a, b), ext, band_matmul(np.ascontiguousarray(sec.ab[:, a:b]), sec.kd, ext)


def band_matmul(ab: NDArray, kd: int, V: NDArray) -> NDArray:
    """``A @ V`` for a symmetric band matrix in lower band storage, V shape=(n, m)."""
    n = ab.shape[1]
    out = ab[0][:, None] * V
    for d in range(1, min(kd, n - 1) + 1):
        a = ab[d, :n - d][:, None]
        out[d:] += a * V[:n - d]
        out[:n - d] += a * V[d:]
    return out


def _localized_pairs(solver, sec: Sector, lo: float, hi: float, m: int, norm: float, stats: dict):
    """The ``m`` pairs of a thick sector's window from its surface pieces (:func:`surface_pieces`), or None.

    Each piece is solved by the sector's solver; the padded pairs are accepted only if their
    residuals in the *whole* sector pass its bar (else the next, larger pieces are tried).  The
    iterations then cost O(layers) instead of O(N).
    """
    for pieces in surface_pieces(solver.K, sec, lo, hi, m):
        found = _padded_pairs(solver, sec, pieces, lo, hi, m, norm, stats)
        if found is not None:
            return found
    return None


def _padded_pairs(solver, sec, pieces, lo, hi, m, norm, stats):
    """The pieces' window pairs as vectors of the whole sector, with their products and residuals there."""
    lam, V, HV = np.empty(m), np.zeros((sec.n, m)), np.zeros((sec.n, m))
    col, reach = 0, []
    for piece in pieces:
        k = piece.c_hi - piece.c_lo
        if k == 0:
            continue
        got = solver.pairs(piece, lo, hi, piece.c_lo, piece.c_hi, _norm1(piece.ab, piece.kd), stats,
                           (sec.name, piece.start))
        if got is None:
            return None
        rows, ext, hext = padded(sec, piece, got[1])
        cols = slice(col, col + k)
        lam[cols], V[rows, cols], HV[rows, cols] = got[0], ext, hext
        reach.append((rows.start, rows.stop))
        col += k
    res = np.linalg.norm(HV - V * lam[None, :], axis=0) / np.linalg.norm(V, axis=0)  # (absolute, as the kernels')
    if not np.all(res <= solver.bar * norm) or np.any(lam <= lo) or np.any(lam > hi):
        return None
    if len(reach) == 1:  # one surface: the vectors are zero outside these rows (scatter writes only them)
        stats["rows"] = reach[0]
    order = np.argsort(lam, kind="stable")
    return lam[order], V[:, order], HV[:, order], m, res[order]


def _lapack_sector(K, sec: Sector, lo, hi, norm, m):
    """All eigenvalues by LAPACK (band reduction), window vectors by compiled inverse iteration; without
    the compiled kernels (``K`` None) LAPACK's windowed band solver (``dsbevx``) alone."""
    import scipy.linalg as sl

    if K is None:
        w, v = sl.eig_banded(sec.ab, lower=True, select="v", select_range=(lo, hi), check_finite=False)
        return w, v, None, len(w)
    w = sl.eig_banded(sec.ab, lower=True, eigvals_only=True, check_finite=False)
    lam = np.ascontiguousarray(w[(w > lo) & (w <= hi)])
    n = sec.n
    V = np.zeros((n, len(lam)))
    HV = np.empty((n, len(lam)))
    res = np.empty(len(lam))
    status = K.vectors_for(sec.ab, sec.kd, lam, 1e-3 * norm, norm, 1e3 * RESIDUAL_RTOL, SEED, V, HV, res,
                           np.empty_like(sec.ab),
                           np.zeros(4, np.int64)) if len(lam) else 0
    if status != 0:
        w, v = sl.eig_banded(sec.ab, lower=True, select="v", select_range=(lo, hi), check_finite=False)
        return w, v, None, len(w)
    return lam, V, HV, len(lam)


def _orthogonal_by_residuals(lam, res, lo, hi) -> bool:
    """Whether the unit vectors of a sector window are orthogonal to ORTHOGONALITY_RTOL, from residuals alone.

    By the sin-theta theorem a unit vector with residual ``r = ||A x - rho x||`` makes an angle
    of at most ``r / delta`` with its eigenvector, ``delta`` the distance from ``rho`` to the rest
    of the spectrum: here the other eigenvalues of the window (all of them were computed, the
    count is certified) and the window edges (no other eigenvalue lies inside).  Two vectors of
    distinct eigenvectors then overlap by at most the sum of their two angles.  When that bound
    holds for every vector, the Gram matrix (and the Rayleigh-Ritz step) is not needed.
    """
    order = np.argsort(lam)
    rho = lam[order]
    r = np.asarray(res)[order]
    gap = np.minimum(rho - lo, hi - rho)
    if rho.size > 1:
        d = np.diff(rho)
        gap[:-1] = np.minimum(gap[:-1], d)
        gap[1:] = np.minimum(gap[1:], d)
    if np.any(gap <= 0):
        return False
    angle = r / gap
    return bool(angle.max() * 2.0 <= ORTHOGONALITY_RTOL)


def _orthogonalized(lam, V, HV, m, res=None, lo=None, hi=None):
    """Rayleigh-Ritz inside groups of pairs whose vectors are not orthogonal to rounding.

    Isolated eigenvalues closer than residual / orthogonality (for example the
    nearly degenerate top/bottom pairs of an unfolded slab) get vectors that are
    accurate as subspaces but not mutually orthogonal; the Ritz pairs of each such
    group are.  With the kernels' residuals ``res`` and the window ``(lo, hi]``, the Gram
    matrix is formed only where :func:`_orthogonal_by_residuals` cannot rule this out.
    """
    if m < 2 or HV is None:
        return lam, V, HV, m
    if res is not None and _orthogonal_by_residuals(lam, res, lo, hi):
        return lam, V, HV, m
    G = V.T @ V
    bad = np.abs(G - np.eye(m)) > ORTHOGONALITY_RTOL
    if not bad.any():
        return lam, V, HV, m
    import scipy.linalg as sl

    # one Rayleigh-Ritz over the columns from the first to the last offending one (it costs less than one
    # per cluster, and a superset of a cluster is harmless)
    rows = np.flatnonzero(bad.any(axis=1))
    idx = slice(int(rows[0]), int(rows[-1]) + 1)
    A = V[:, idx].T @ HV[:, idx]
    theta, C = sl.eigh(0.5 * (A + A.T), G[idx, idx], check_finite=False)
    # (in place: the arrays are the sector job's own)
    lam[idx], V[:, idx], HV[:, idx] = theta, V[:, idx] @ C, HV[:, idx] @ C
    return lam, V, HV, m


def _pool():
    """A two-thread pool for the sectors (None on a one-core machine)."""
    global _POOL
    if _POOL is None:
        import concurrent.futures
        import os

        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        _POOL = concurrent.futures.ThreadPoolExecutor(max_workers=2) if cores > 1 else False
    return _POOL or None


_POOL = None


def layered_window(blocks: BlockTridiagonal, lo: float, hi: float, count: int | None, vectors: bool, info: dict,
                   residual_weights=None, complex_buffer: bool = False, sector_solver=None):
    """Every eigenpair of the layered matrix in (lo, hi], or None when the sectors disagree with ``count``.

    ``count`` is the certified count of the whole matrix when known (it is then checked against
    the sum of the sector counts); None certifies the window by the sector counts alone (each a
    Sylvester count of an exact orthogonal block of the matrix), and ``info["certified_count"]``
    says how many that is.

    ``residual_weights = (mass, norm_k)``: the masses of the b block components (the same in
    every layer) and ``||K||_1``.  Then the relative residuals ``||K x - omega^2 M x|| /
    (||K||_1 ||x||)`` of the physical pairs are computed inside the sectors, where the vectors
    and their products already are (the sector maps are orthogonal and keep each DOF's
    component, so the mass-weighted norms are the same), and ``H @ y`` is not assembled.

    ``complex_buffer``: ``y`` is the real part of a zeroed complex array (``y.base``), so that a
    caller who needs complex vectors (a physical gauge) can scale that array in place instead
    of allocating a second copy of the modes.

    ``sector_solver``: what solves each sector and surface piece (the protocol of
    :class:`CompiledPairs`, the default; the slepc backend passes :class:`._slepc_sectors.SlepcPairs`).
    Counts, surface pieces, the LAPACK fallback, orthogonality, scatter and residuals are this
    function's whatever solves the sectors.

    Returns
    -------
    omega2 : ndarray, shape=(m,)
    y : ndarray, shape=(n, m)
    h_times_y : ndarray, shape=(n, m), or None
        From the sector products (the residuals' evidence); None with ``residual_weights``.
    residuals : ndarray, shape=(m,), or None
        With ``residual_weights``.
    """
    from ._native import kernels

    K = kernels()
    solver = sector_solver if sector_solver is not None else (CompiledPairs(K) if K is not None else None)
    secs = sectors_of(blocks)
    # Certified counts of every sector first (block LDL^T by cyclic reduction): they must add up to
    # the whole matrix's count before any pair is computed (and size every allocation).
    # (lo, hi] has the edge rule applied already (_window.apply_edge_rule): an edge within rounding
    # of a sector eigenvalue here is one at 1e-11 from the user's edge; the caller's counts move it.
    pool = _pool() if len(secs) > 1 and blocks.n >= PARALLEL_MIN_DOF else None  # (the counts release the GIL)
    counts = list(pool.map(_sector_counts, [K] * len(secs), secs, [lo] * len(secs), [hi] * len(secs))) \
        if pool is not None else [_sector_counts(K, sec, lo, hi) for sec in secs]
    if any(c is None for c in counts):
        info["sector_count_mismatch"] = "a window edge sits on a sector eigenvalue"
        return None
    if count is None:
        count = sum(b - a for a, b in counts)
        info["certified_count"] = count
        info["inertia"] = "LDL^T inertia of the symmetry sectors"
    if sum(b - a for a, b in counts) != count:
        info["sector_count_mismatch"] = (sum(b - a for a, b in counts), count)
        return None
    # The kernels release the GIL: sectors run side by side on the machine's cores (each job its own counters).
    pool = _pool() if solver is None or solver.parallel else None
    jobs = [(solver, s, lo, hi, c[0], c[1], {"rqi_sectors": 0, "lapack_sectors": 0, "calls": np.zeros(4, np.int64)})
            for s, c in zip(secs, counts)]
    with solver.context() if solver is not None else contextlib.nullcontext():
        if pool is not None and len(secs) > 1 and blocks.n >= PARALLEL_MIN_DOF:
            futures = [pool.submit(_sector_window, *job) for job in jobs]
            parts = [(f.result(), s) for f, s in zip(futures, secs)]
        else:
            parts = [(_sector_window(*job), s) for job, s in zip(jobs, secs)]
    reach = [job[-1].pop("rows", None) for job in jobs]  # (the rows a sector's vectors are nonzero on)
    stats = merged_stats([job[-1] for job in jobs])
    parts = [(_orthogonalized(*p, lo, hi), s) for p, s in parts]
    found = sum(p[0][3] for p in parts)
    info["symmetry_sectors"] = [s.name for s in secs]
    info["symmetry_sector_counts"] = [int(p[0][3]) for p in parts]
    groups = sorted({s.group for s in secs})
    if len(groups) > 1:  # mirror sectors: sizes and counts per component group (both parities)
        info["sectors"] = [len(g) for g in groups]
        info["sector_counts"] = [sum(int(p[0][3]) for p, s in zip(parts, secs) if s.group == g) for g in groups]
    _merge_into(info, {key: value for key, value in stats.items() if key != "calls"})
    info["method"] = (solver.describe(info, sum(p[0][3] > 0 for p in parts)) if solver is not None
                      else METHOD_LAPACK)
    info["factorizations_per_kind"] = {kind: int(c) for kind, c in zip(("bisection", "rayleigh", "inverse"),
                                                                        stats["calls"][:3])}
    if found != count:
        info["sector_count_mismatch"] = (found, count)
        return None
    n = blocks.n
    w = np.concatenate([p[0][0] for p in parts])
    products = all(p[0][2] is not None for p in parts)
    res = None
    if residual_weights is not None and products:
        mass, norm_k = residual_weights
        res = np.concatenate([_sector_residuals(sec, lam, V, HV, np.asarray(mass, dtype=float), norm_k)
                              for (lam, V, HV, m), sec in parts])
    order = np.argsort(w, kind="stable")
    position = np.empty(found, dtype=np.int64)
    position[order] = np.arange(found)
    want_hy = products and res is None
    starts = np.cumsum([0] + [p[3] for p, _ in parts])
    runs = [_runs(position[starts[i]:starts[i + 1]]) for i in range(len(parts))]
    if sum(len(r) for r in runs) <= MAX_SCATTER_RUNS:
        # few runs (a gap window): each sector's vectors go straight to their sorted columns
        y = np.zeros((n, found), dtype=complex).real if complex_buffer else np.zeros((n, found))
        hy = np.zeros((n, found)) if want_hy else None
        for ((lam, V, HV, m), sec), sector_runs, rows in zip(parts, runs, reach):
            for a, b, p in sector_runs:
                sec.scatter(V[:, a:b], y[:, p:p + b - a], rows)
                if hy is not None:
                    sec.scatter(HV[:, a:b], hy[:, p:p + b - a], rows)
    else:  # sectors interleaved (bulk bands): scatter in sector order, then one reordering copy
        y = np.zeros((n, found))
        hy = np.zeros((n, found)) if want_hy else None
        for ((lam, V, HV, m), sec), c in zip(parts, starts):
            if m:
                sec.scatter(V, y[:, c:c + m])
                if hy is not None:
                    sec.scatter(HV, hy[:, c:c + m])
        y = np.take(y, order, axis=1)
        hy = None if hy is None else np.take(hy, order, axis=1)
    w = w[order]
    if res is not None:
        return w, y, None, res[order]
    # H y: the sector products, exact up to the symmetry tolerances the sectors were checked
    # to (DECOUPLED_RTOL, FOLD_RTOL of the largest entry), or recomputed from the blocks.
    hy = block_matmul(blocks, y) if hy is None else hy
    return w, y, hy, None


def _merge_into(info: dict, part: dict) -> None:
    """Add counters (numbers and arrays summed, lists joined; anything else set) of ``part`` into ``info``."""
    for key, value in part.items():
        if isinstance(value, list):
            info.setdefault(key, []).extend(value)
        elif isinstance(value, (int, float, np.ndarray)) and not isinstance(value, bool) and key in info:
            info[key] = info[key] + value
        else:
            info[key] = value


def merged_stats(parts) -> dict:
    """The counters of several sector jobs as one dict (:func:`_merge_into`)."""
    out: dict = {}
    for part in parts:
        _merge_into(out, part)
    return out


def _runs(position: NDArray):
    """``(a, b, p)``: the columns ``a:b`` of a sector go to the result's columns ``p:p + b - a``."""
    if not len(position):
        return []
    cut = np.flatnonzero(np.diff(position) != 1) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut, [len(position)]])
    return [(int(a), int(b), int(position[a])) for a, b in zip(starts, ends)]


def _sector_residuals(sec: Sector, lam, V, HV, mass, norm_k) -> NDArray:
    """``||M^1/2 (H y - lam y)|| / (||K||_1 ||M^-1/2 y||)`` of a sector's pairs, from the sector itself.

    The scatter of a sector is orthogonal and maps each row onto DOFs of one component (a
    folded row onto a layer and its mirror image, 1/sqrt(2) each), so the mass-weighted sums of
    squares are sums over the sector rows with the mass of the row's component.
    """
    if V.shape[1] == 0:
        return np.zeros(0)
    m = mass[sec.row_components()]
    r = HV - V * lam[None, :]
    num = np.sqrt(np.einsum("ij,ij,i->j", r, r, m))
    den = np.sqrt(np.einsum("ij,ij,i->j", V, V, 1.0 / m))
    return num / (norm_k * den)


def layered_result(blocks: BlockTridiagonal, lo: float, hi: float, count: int | None, vectors: bool,
                   info: dict, residual_weights=None, complex_buffer: bool = False,
                   sector_solver=None) -> WindowResult | None:
    """:func:`layered_window` as a backend result (``info`` becomes its stats), or None when it declines."""
    out = layered_window(blocks, lo, hi, count, vectors, info, residual_weights if vectors else None,
                         complex_buffer and vectors, sector_solver)
    if out is None:
        return None
    w, y, hy, res = out
    certified = info["certified_count"] if count is None else count
    return WindowResult(w, y if vectors else None, certified, hy if vectors else None, info,
                        residuals=res if vectors else None)


def layered_spectrum(blocks: BlockTridiagonal, vectors: bool, info: dict, residual_weights=None):
    """The whole spectrum, sector by sector (dense LAPACK on each sector's small matrix).

    Four sectors of N/2 x 3 components cost about 4 x (1/4)^3 = 1/16 of one dense solve of
    the whole matrix; the count of each sector is its order, so the result is complete.
    ``residual_weights``: as :func:`layered_window` (the residuals from the sectors, no ``H y``).

    Returns
    -------
    omega2 : ndarray, shape=(n,)
    y : ndarray, shape=(n, n) or None
    h_times_y : ndarray, shape=(n, n) or None
        None with ``residual_weights``.
    residuals : ndarray, shape=(n,) or None
        With ``residual_weights``.
    """
    import scipy.linalg as sl

    secs = sectors_of(blocks)
    n = blocks.n
    ws, parts = [], []
    for sec in secs:
        A = _dense_of(sec)
        if vectors:
            w, v = sl.eigh(A, check_finite=False, driver="evd")
            parts.append((v, band_matmul(sec.ab, sec.kd, v)))  # (the band product: O(n^2 kd), not O(n^3))
        else:
            w = sl.eigh(A, eigvals_only=True, check_finite=False, driver="evd")
        ws.append(w)
    info["symmetry_sectors"] = [s.name for s in secs]
    info["symmetry_sector_counts"] = [len(w) for w in ws]
    w = np.concatenate(ws)
    order = np.argsort(w, kind="stable")
    if not vectors:
        return w[order], None, None, None
    res = None
    if residual_weights is not None:
        mass, norm_k = residual_weights
        res = np.concatenate([_sector_residuals(sec, lam, v, av, np.asarray(mass, dtype=float), norm_k)
                              for lam, (v, av), sec in zip(ws, parts, secs)])[order]
    y = np.zeros((n, n))
    hy = np.zeros((n, n)) if res is None else None
    col = 0
    for (v, av), sec in zip(parts, secs):
        m = v.shape[1]
        sec.scatter(v, y[:, col:col + m])
        if hy is not None:
            sec.scatter(av, hy[:, col:col + m])
        col += m
    return w[order], np.take(y, order, axis=1), None if hy is None else np.take(hy, order, axis=1), res


def _dense_of(sec: Sector) -> NDArray:
    """The sector matrix as a dense symmetric array (from its band storage)."""
    n, kd = sec.n, sec.kd
    A = np.zeros((n, n))
    for d in range(min(kd, n - 1) + 1):
        idx = np.arange(n - d)
        A[idx + d, idx] = sec.ab[d, :n - d]
        A[idx, idx + d] = sec.ab[d, :n - d]
    return A

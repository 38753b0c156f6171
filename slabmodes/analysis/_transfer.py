"""Bloch solutions that decay into a semi-infinite real chain, batched over chains (private).

A real symmetric layer chain (on-site block ``D0``, coupling ``T`` from a layer to
the next one *outward*) has solutions ``T^T u_{l-1} + (D0 - z) u_l + T u_{l+1} = 0``.
On the pairs ``x_l = (u_{l-1}, u_l)`` they obey the pencil ``A x = lam B x`` with
``x_{l+1} = lam x_l``, ``A = [[0, 1], [-T^T, z - D0]]``, ``B = diag(1, T)``; inside
a projected gap exactly n of its 2n eigenvalues have ``|lam| > 1`` (growth
outward is decay into the crystal), and their real invariant subspace is the
decaying subspace, given here by an orthonormal basis ``Z = [Z_s; Z_out]`` of the
amplitudes on the surface layer and on the (absent) layer outside it
(docs/model.md §10.3).  Two things are read from it without any decimation:

* the clamped-chain states (the crystal with the layer outside the surface
  clamped): zeros of ``det Z_out``, continuous in z when the orientation of the
  basis is carried from sample to sample;
* the inertia of the effective surface matrix ``F(z) = z - eps_s(z)`` of a surface
  block ``D_s``: read as (layer inward, surface layer), ``Y = [Y_in; Y_s]``, the
  same basis gives ``F Y_s = (z - D_s) Y_s - T^T Y_in``, so ``Y_s^T F Y_s``
  (symmetric: the Wronskian of two decaying solutions vanishes) is congruent to F
  wherever ``Y_s`` is invertible and has the same number of negative eigenvalues.  This is the route the pole search takes
  where the decimation does not converge in floating point (next to a
  clamped-chain state, where a doubling step meets a nearly singular block).

Every function takes a batch of chains (one row each: its own blocks and z) so
that the design sweeps evaluate hundreds of designs in one call, and the single
crystal of :mod:`.greens` is a batch of one.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["TRANSFER_COND_MAX", "SUBSPACE_RANK_RTOL", "MIN_SUBSPACE_OVERLAP", "MIN_CLAMPED_SAMPLES",
           "ScaledChains", "decaying_bases", "surface_matrix", "transfer_negative_count", "clamped_states"]

#: Largest condition number of the outward coupling T for which the pencil is reduced to B^-1 A.
TRANSFER_COND_MAX = 1e6
#: The growing eigenvectors must span exactly n real dimensions to this relative singular value.
SUBSPACE_RANK_RTOL = 1e-9
#: Smallest overlap ``|det(Z_a^T Z_b)|`` of the decaying subspaces at two neighbouring samples for
#: which carrying the orientation from one to the other is trusted; below it the step is halved.
MIN_SUBSPACE_OVERLAP = 0.5
#: Samples of the oriented determinant per gap at least, whatever the count grid.
MIN_CLAMPED_SAMPLES = 64
#: Decaying bases found in one batched call of the clamped-chain scan (rows x samples; 2n x 2n pencils).
SCAN_BATCH_BASES = 2048


class ScaledChains:
    """Blocks of a batch of real chains divided by each row's own scale (``max |D0|``).

    The second block row of a bead chain is ~1e12 against 1 in the mass-scaled units: every
    comparison below is made relative to the row's own blocks, never to an absolute number.

    Parameters
    ----------
    surface, bulk, inward : ndarray, shape=(n_rows, n, n), real
        As :class:`.greens.SurfaceBlocks` (``inward``: surface row to the next row inward).
    """

    def __init__(self, surface: NDArray, bulk: NDArray, inward: NDArray):
        self.scale = np.abs(bulk).max(axis=(1, 2))
        s = self.scale[:, None, None]
        self.surface = surface / s
        self.bulk = bulk / s
        self.outward = np.swapaxes(inward, -1, -2) / s  # T: a layer to the next one outward
        self.n = bulk.shape[-1]
        self._companion = None

    def rows(self, index) -> "ScaledChains":
        out = ScaledChains.__new__(ScaledChains)
        out.scale, out.surface, out.bulk, out.outward = (self.scale[index], self.surface[index],
                                                          self.bulk[index], self.outward[index])
        out.n = self.n
        c = self.companion()
        out._companion = (c[0][index], c[1][index], c[2][index])
        return out

    def companion(self):
        """``(regular, M0, T^-1)``: rows whose T is well conditioned, and there ``B^-1 A = M0 + z diag(0, T^-1)``.

        Independent of z, so computed once per batch of chains (every sample of a scan reuses it).
        """
        if self._companion is None:
            n, r = self.n, self.bulk.shape[0]
            regular = np.linalg.cond(self.outward) <= TRANSFER_COND_MAX if r else np.zeros(0, bool)
            Tinv = np.zeros_like(self.outward)
            M0 = _pencil(self.bulk, self.outward, np.zeros(r))
            if regular.any():
                Tinv[regular] = np.linalg.inv(self.outward[regular])
                M0[regular, n:] = Tinv[regular] @ M0[regular, n:]
            self._companion = (regular, M0, Tinv)
        return self._companion


def _pencil(D0: NDArray, T: NDArray, z: NDArray) -> NDArray:
    """``A`` of the transfer pencil, shape=(r, 2n, 2n); z already divided by the row scale."""
    r, n = D0.shape[0], D0.shape[-1]
    A = np.zeros((r, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n] = -np.swapaxes(T, -1, -2)
    A[:, n:, n:] = z[:, None, None] * np.eye(n) - D0
    return A


def _basis_by_qz(A: NDArray, T: NDArray) -> NDArray | None:
    """The decaying basis of one row by scipy's ordered real QZ (no inverse of T); None on the continuum."""
    from scipy.linalg import eig, ordqz

    n = T.shape[0]
    B = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), T]])
    lam = eig(A, B, right=False)
    if int(np.sum(~(np.abs(lam) <= 1.0))) != n or np.any(np.isclose(np.abs(lam), 1.0, rtol=0, atol=1e-12)):
        return None  # a propagating channel: z is on the bulk continuum
    try:
        *_, Z = ordqz(A, B, sort="ouc", output="real")
        return Z[:, :n]
    except ValueError:
        # LAPACK refused to reorder (ill-conditioned swap): span the same real subspace from the
        # eigenvectors instead (complex pairs give their real and imaginary parts).
        lam, vec = eig(A, B)
        grow = vec[:, ~(np.abs(lam) <= 1.0)]
        u, _, _ = np.linalg.svd(np.hstack([grow.real, grow.imag]), full_matrices=False)
        return u[:, :n]


def decaying_bases(chains: ScaledChains, z: NDArray) -> tuple[NDArray, NDArray]:
    """Orthonormal real bases ``[Z_s; Z_out]`` of the decaying solutions, one per row.

    Parameters
    ----------
    chains : ScaledChains
    z : ndarray, shape=(n_rows,)
        omega^2 divided by each row's scale.

    Returns
    -------
    basis : ndarray, shape=(n_rows, 2n, n)
        NaN rows where z is on the bulk continuum (not exactly n growing solutions).
    on_continuum : ndarray of bool, shape=(n_rows,)
    """
    D0, T, n = chains.bulk, chains.outward, chains.n
    z = np.asarray(z, dtype=float)
    r = D0.shape[0]
    basis = np.full((r, 2 * n, n), np.nan)
    done = np.zeros(r, bool)
    # Well-conditioned T: the ordinary eigenproblem of B^-1 A, batched (numpy's eig, no scipy).
    is_regular, M0, Tinv = chains.companion()
    regular = np.flatnonzero(is_regular)
    if regular.size:
        M = M0[regular].copy()
        M[:, n:, n:] += z[regular, None, None] * Tinv[regular]
        lam, vec = np.linalg.eig(M)
        grow = np.abs(lam) > 1.0
        exact = grow.sum(axis=1) == n
        pick = np.argsort(~grow, axis=1, kind="stable")[:, :n]
        V = np.take_along_axis(vec, pick[:, None, :], axis=2)
        u, sv, _ = np.linalg.svd(np.concatenate([V.real, V.imag], axis=2), full_matrices=False)
        ranked = (sv[:, n - 1] > SUBSPACE_RANK_RTOL ** 0.5 * sv[:, 0]) & (sv[:, n] <= SUBSPACE_RANK_RTOL * sv[:, 0])
        good = exact & ranked
        basis[regular[good]] = u[good, :, :n]
        done[regular[good]] = True
    continuum = np.zeros(r, bool)
    for i in np.flatnonzero(~done):  # ill-conditioned T (the (001) zone edge), or eigenvectors too parallel
        b = _basis_by_qz(_pencil(D0[i:i + 1], T[i:i + 1], z[i:i + 1])[0], T[i])
        if b is None:
            continuum[i] = True
        else:
            basis[i] = b
    return basis, continuum


def _orient(basis: NDArray, previous: NDArray) -> tuple[NDArray, NDArray]:
    """Flip column 0 where ``det(previous^T basis) < 0``; also returns ``|det(previous^T basis)|``.

    Rows on the continuum (NaN bases) give NaN overlaps: never trusted, never flipped.
    """
    with np.errstate(invalid="ignore"):
        d = np.linalg.det(np.swapaxes(previous, -1, -2) @ basis)
    flip = d < 0
    basis = basis.copy()
    basis[flip, :, 0] *= -1.0
    return basis, np.abs(d)


def surface_matrix(chains: ScaledChains, z: NDArray, basis: NDArray) -> tuple[NDArray, NDArray]:
    """``(Y_s, F Y_s)`` of every row, F in the row's scaled units (module docstring).

    The pairs of a decaying basis are read as (layer inward, surface layer), ``Y = [Y_in; Y_s]``
    (the decaying subspace is the same for every pair of neighbouring layers): ``F Y_s =
    (z - D_s) Y_s - T^T Y_in``.  In this reading the solutions with infinite transfer factor that
    a singular T adds (the (001) zone edge) are surface-layer amplitudes that do not drive the
    layer inward, so ``Y_s`` has full rank away from the clamped-chain states.
    """
    n = chains.n
    Yin, Ys = basis[:, :n], basis[:, n:]
    FY = np.asarray(z)[:, None, None] * Ys - chains.surface @ Ys - np.swapaxes(chains.outward, -1, -2) @ Yin
    return Ys, FY


def transfer_negative_count(chains: ScaledChains, z: NDArray) -> tuple[NDArray, NDArray]:
    """Negative eigenvalues of ``F(z)`` from the decaying basis, shape=(n_rows,).

    ``Y_s^T F Y_s`` (:func:`surface_matrix`; symmetric: the Wronskian of two decaying solutions
    vanishes) is congruent to F wherever ``Y_s`` is invertible, so it has F's inertia.

    Returns
    -------
    count : ndarray of int
        -1 on the continuum.
    on_continuum : ndarray of bool
    """
    basis, continuum = decaying_bases(chains, z)
    Ys, FY = surface_matrix(chains, z, basis)
    S = np.swapaxes(Ys, -1, -2) @ FY
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    count = np.full(len(z), -1)
    ok = ~continuum
    if ok.any():
        count[ok] = np.sum(np.linalg.eigvalsh(S[ok]) < 0, axis=-1)
    return count, continuum


def _adaptive_scan(chains: ScaledChains, lo: float, hi: float, n_grid: int, rtol: float) -> NDArray:
    """One row's oriented-determinant scan with step halving where neighbouring subspaces overlap poorly."""
    with np.errstate(invalid="ignore"):  # samples on the continuum are NaN: no sign change read there
        return _adaptive_scan_of(chains, lo, hi, n_grid, rtol)


def _adaptive_scan_of(chains: ScaledChains, lo: float, hi: float, n_grid: int, rtol: float) -> NDArray:
    grid = list(np.linspace(lo, hi, n_grid))
    b, _ = decaying_bases(chains, np.array([grid[0]]))
    n = chains.n
    zs, values, bases = [grid[0]], [np.linalg.det(b[0, n:])], [b[0]]
    pending = grid[1:][::-1]
    while pending:
        z = pending.pop()
        b, _ = decaying_bases(chains, np.array([z]))
        b, overlap = _orient(b, bases[-1][None])
        if overlap[0] < MIN_SUBSPACE_OVERLAP and (z - zs[-1]) > rtol * z:
            pending += [z, 0.5 * (zs[-1] + z)]  # halve the step, come back to z afterwards
            continue
        zs.append(z), values.append(np.linalg.det(b[0, n:])), bases.append(b[0])
    zs, values = np.array(zs), np.array(values)
    c = np.flatnonzero(np.sign(values[1:]) * np.sign(values[:-1]) < 0)
    return _bisect_roots(chains.rows(np.zeros(c.size, int)), zs[c], zs[c + 1], np.sign(values[c]),
                         np.array(bases)[c], rtol)


def _bisect_roots(chains: ScaledChains, a: NDArray, b: NDArray, sign_a: NDArray, reference: NDArray,
                  rtol: float) -> NDArray:
    """Bisect every bracket of a sign change of the oriented ``det Z_out`` at once (rows = brackets)."""
    a, b = a.copy(), b.copy()
    n = chains.n
    active = np.flatnonzero((b - a) > rtol * b)
    while active.size:
        mid = 0.5 * (a[active] + b[active])
        basis, _ = decaying_bases(chains.rows(active), mid)
        basis, _ = _orient(basis, reference[active])
        same = np.sign(np.linalg.det(basis[:, n:])) == sign_a[active]
        a[active] = np.where(same, mid, a[active])
        b[active] = np.where(same, b[active], mid)
        active = active[(b[active] - a[active]) > rtol * b[active]]
    return 0.5 * (a + b)


def clamped_states(chains: ScaledChains, lo: NDArray, hi: NDArray, n_grid: int, rtol: float) -> list[NDArray]:
    """Scaled omega^2 of the clamped-chain states of every row in ``(lo_r, hi_r)``.

    Sign changes of the oriented ``det Z_out`` on ``max(n_grid, MIN_CLAMPED_SAMPLES)`` samples per
    row, the orientation carried from sample to sample for all rows at once; a row where two
    neighbouring subspaces overlap by less than :data:`MIN_SUBSPACE_OVERLAP` (so that the carried
    orientation cannot be trusted) is scanned again on its own with step halving.  All brackets of
    all rows are then bisected together.
    """
    n, r = chains.n, len(lo)
    m = max(n_grid, MIN_CLAMPED_SAMPLES)
    grid = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, m)[None, :]
    values = np.empty((r, m))
    bases = np.empty((r, m, 2 * n, n))
    poor = np.zeros(r, bool)
    # The bases at every sample are independent of one another: found for a block of samples of all rows
    # in one batched call; only their orientation is carried from sample to sample.
    block = max(1, SCAN_BATCH_BASES // max(r, 1))
    with np.errstate(invalid="ignore"):  # NaN rows: samples on the continuum, no sign change read there
        for j0 in range(0, m, block):
            cols = np.arange(j0, min(j0 + block, m))
            found, _ = decaying_bases(chains.rows(np.repeat(np.arange(r), cols.size)), grid[:, cols].reshape(-1))
            found = found.reshape(r, cols.size, 2 * n, n)
            for c, j in enumerate(cols):
                b = np.ascontiguousarray(found[:, c])
                if j > 0:
                    b, overlap = _orient(b, bases[:, j - 1])
                    poor |= ~(overlap >= MIN_SUBSPACE_OVERLAP)
                bases[:, j], values[:, j] = b, np.linalg.det(b[:, n:])
    out = [np.zeros(0) for _ in range(r)]
    row, c = np.nonzero((np.sign(values[:, 1:]) * np.sign(values[:, :-1]) < 0) & ~poor[:, None])
    roots = _bisect_roots(chains.rows(row), grid[row, c], grid[row, c + 1], np.sign(values[row, c]),
                          bases[row, c], rtol)
    for i in range(r):
        out[i] = np.sort(roots[row == i])
    for i in np.flatnonzero(poor):
        out[i] = np.sort(_adaptive_scan(chains.rows(np.array([i])), float(lo[i]), float(hi[i]), m, rtol))
    return out

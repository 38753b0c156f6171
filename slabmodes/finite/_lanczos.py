"""Block Lanczos on one shift-invert factor: every eigenpair of a window from block solves (private).

The operator is ``S = (H - c I)^-1`` with ``c`` the centre of the window ``(lo, hi]``: the
window's eigenvalues are exactly those with ``|theta| >= 2 / (hi - lo)``, the extreme ones of
``S``, so no interior Ritz values are wanted and Rayleigh-Ritz on ``S`` has no spurious ones
there.  The basis grows a block at a time (``S`` applied by one MUMPS block solve to all
columns: 5-8x cheaper per column than single solves), is kept orthonormal by classical
Gram-Schmidt twice plus an eigen-decomposition of the block's Gram matrix (rank-deficient
directions dropped), both twice, and ``T = V^T S V`` is read off the coefficients.  The residual of a Ritz
pair of ``S`` comes from the last block's coupling (``||R s||``, no product with H), and bounds
the residual in H: ``||H y - lambda y|| <= ||H - c I|| ||S y - theta y|| / |theta|``.  When the
``count`` largest ``|theta|`` are converged by that bound, their Rayleigh quotients and true
residuals in H are computed once.  A full basis is restarted thick (the ``count + block`` best
Ritz vectors and the last block kept, Krylov-Schur's relation), a limited number of times.

A block of ``b`` columns resolves eigenvalues of multiplicity up to ``b`` (a symmetric box that is
not split into sectors has exactly degenerate pairs).  Collective: every rank holds its rows of
the basis; Gram matrices are summed over ranks.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["KrylovPairs", "block_lanczos", "DEFAULT_BLOCK"]

#: Columns per block solve (at most): 8 needed the least solve time for a 22-mode window of the 20 736-DOF box
#: (168 right-hand sides, 0.70 s; 6: 150 / 0.88 s; 12: 216; 16: 256 / 0.78 s; 30: 390).
DEFAULT_BLOCK = 8
#: Basis columns per wanted mode before a thick restart (that box converged at 7.6 per mode).
BASIS_PER_MODE = 10
#: Thick restarts before giving up.
MAX_RESTARTS = 6
#: Directions of a new block whose Gram eigenvalue is below this fraction of the largest are dropped.
DROP_RTOL = 1e-24


@dataclass(frozen=True)
class KrylovPairs:
    """Ritz pairs of one window: Rayleigh quotients ``omega2`` (m,), this rank's rows of the vectors
    ``vectors`` (n_local, m), residuals ``||H y - omega2 y|| / ||H||_inf`` (m,), and the work:
    right-hand sides solved, basis size, restarts, whether every wanted pair met the bar."""

    omega2: np.ndarray
    vectors: np.ndarray
    residuals: np.ndarray
    rhs: int
    basis: int
    restarts: int
    converged: bool


def _orthonormal(W, allreduce):
    """Orthonormal columns spanning ``W`` (SVQB: eigen-decomposition of the Gram matrix), and ``R``
    with ``W = Q R``; directions with relative Gram eigenvalue below DROP_RTOL are dropped."""
    gram = allreduce(W.T @ W)
    vals, rot = np.linalg.eigh(0.5 * (gram + gram.T))
    keep = vals > DROP_RTOL * max(vals.max(initial=0.0), 1e-300)
    root = np.sqrt(vals[keep])
    Q = W @ (rot[:, keep] / root)
    return np.asfortranarray(Q), (rot[:, keep] * root).T


def _project_out(W, V, allreduce):
    """``W`` minus its components along the orthonormal ``V`` (classical Gram-Schmidt twice); the
    coefficients ``V^T W`` of the first pass plus the second."""
    if V.shape[1] == 0:
        return W, np.zeros((0, W.shape[1]))
    coef = allreduce(V.T @ W)
    W = W - V @ coef
    again = allreduce(V.T @ W)
    return W - V @ again, coef + again


#: The block is projected and orthonormalised a second time when the first pass shrank a direction by
#: more than this factor: the rounding left along the basis (~1e-16 of the block's norm before the
#: projection) is then magnified by the factor in the normalised columns.
REORTH_SHRINK = 1e2


def _extend(W, V, allreduce):
    """``W = V coef + Q R`` with ``Q`` orthonormal and orthogonal to ``V``: projection and SVQB, and
    both again when the projection cancelled most of a direction.  One SVQB of a block whose
    directions span 1e10 in norm (a Krylov block after the converged directions are projected
    out) left its columns orthonormal only to ~1e-6, which capped the residuals of the Ritz pairs
    near 1e-11 ``||H||``; the second pass restores 1e-16.  (Each pass reads the whole basis twice:
    the memory-bound part of the iteration, so it runs only where it is needed.)"""
    before = float(np.sqrt(allreduce(np.einsum("ij,ij->j", W, W)).max(initial=0.0)))
    W, coef = _project_out(W, V, allreduce)
    Q, R = _orthonormal(W, allreduce)
    smallest = np.linalg.svd(R, compute_uv=False)[-1] if R.size else 0.0
    if smallest > 0 and before <= REORTH_SHRINK * smallest:
        return Q, coef, R
    Q, more = _project_out(Q, V, allreduce)
    Q, R2 = _orthonormal(Q, allreduce)
    return Q, coef + more @ R, R2 @ R


def block_lanczos(solve, apply_h, centre: float, lo: float, hi: float, count: int, start: np.ndarray, *,
                  allreduce, norm_h: float, rtol: float, block: int = DEFAULT_BLOCK,
                  max_basis: int | None = None, edge_tol: float = 0.0) -> KrylovPairs:
    """The ``count`` eigenpairs of ``H`` nearest ``centre`` (those of the window ``(lo, hi]``).

    Parameters
    ----------
    solve : callable
        ``X (n_local, r) -> (H - centre I)^-1 X``, one block solve.
    apply_h : callable
        ``Y (n_local, r) -> H Y`` (this rank's rows).
    centre, lo, hi : float
        The factor's shift and the window (omega^2).
    count : int
        Certified number of eigenvalues in the window.
    start : ndarray, shape=(n_local, b0)
        This rank's rows of the starting block, all of it the first block (``b0`` columns; later blocks
        have ``max(block, b0)``).
    allreduce : callable
        Sum over ranks of a small array.
    norm_h : float
        ``||H||_inf``.
    rtol : float
        Bar on ``||H y - lambda y|| / ||H||_inf``.
    block : int
    max_basis : int, optional
        Basis columns before a thick restart (default ``BASIS_PER_MODE * count + 8 * block``).
    edge_tol : float
        Ritz values this close outside the window still count as inside (rounding at the edges).

    Returns
    -------
    KrylovPairs
        ``converged`` False when the restarts ran out: the pairs are the best found.
    """
    n_local = start.shape[0]
    n_total = int(allreduce(np.array([n_local]))[0])
    want = min(count, n_total)
    block = max(1, min(int(block), n_total))
    m_max = max_basis if max_basis is not None else BASIS_PER_MODE * want + 8 * block
    # The whole starting block is the first block (a warm start may hold more than `block` columns).
    Q, _ = _orthonormal(np.asfortranarray(start, dtype=float), allreduce)
    block = max(block, Q.shape[1])
    m_max = int(min(max(m_max, 2 * (want + block) + block), n_total))
    V = np.zeros((n_local, m_max), order="F")
    T = np.zeros((m_max, m_max))
    m, rhs, restarts = 0, 0, 0
    scale = (norm_h + abs(centre)) / norm_h
    best = None
    while True:
        k = Q.shape[1]
        if k == 0:  # an invariant subspace: continue from fresh directions
            fresh = np.random.default_rng(1000 + m + restarts).standard_normal((n_local, block))
            W, _ = _project_out(fresh, V[:, :m], allreduce)
            Q, _ = _orthonormal(W, allreduce)
            k = Q.shape[1]
            if k == 0:
                break
        V[:, m:m + k] = Q
        blk = slice(m, m + k)
        m += k
        W = solve(Q)
        rhs += k
        Qn, coef, R = _extend(W, V[:, :m], allreduce)
        T[:m, blk] = coef
        theta, s = np.linalg.eigh(0.5 * (T[:m, :m] + T[:m, :m].T))
        order = np.argsort(-np.abs(theta))
        theta, s = theta[order], s[:, order]
        nonzero = np.where(theta != 0, theta, np.inf)
        lam = centre + 1.0 / nonzero
        est = scale * np.linalg.norm(R @ s[blk, :], axis=0) / np.abs(nonzero)
        top = slice(0, min(want, m))
        inside = (lam[top] > lo - edge_tol) & (lam[top] <= hi + edge_tol)
        if m >= want and np.all(inside) and np.all(est[top] <= rtol):
            best = _pairs(V[:, :m], s[:, top], apply_h, allreduce, norm_h)
            if np.all(best[2] <= rtol):
                return KrylovPairs(*best, rhs=rhs, basis=m, restarts=restarts, converged=True)
            refined = _rayleigh_ritz_h(V[:, :m], apply_h, allreduce, norm_h, lo - edge_tol, hi + edge_tol, want,
                                       rtol)
            if refined is not None:
                return KrylovPairs(*refined, rhs=rhs, basis=m, restarts=restarts, converged=True)
        if m + Qn.shape[1] > m_max:
            if restarts == MAX_RESTARTS:
                break
            restarts += 1
            # Thick restart: S Y = Y Theta + Qn (R s_blk) keeps the Krylov relation with Y = V s.
            p = min(want + block, m - Qn.shape[1], m)
            Y = V[:, :m] @ s[:, :p]
            V[:, :p] = Y
            T[:] = 0.0
            T[:p, :p] = np.diag(theta[:p])
            T[p:p + Qn.shape[1], :p] = R @ s[blk, :p]
            m = p
        else:
            T[m:m + Qn.shape[1], blk] = R
        Q = Qn
    if best is None:
        top = slice(0, min(want, m))
        best = _pairs(V[:, :m], s[:, top], apply_h, allreduce, norm_h)
    return KrylovPairs(*best, rhs=rhs, basis=m, restarts=restarts, converged=False)


def _pairs(V, s, apply_h, allreduce, norm_h):
    """Ritz vectors ``V s``, their Rayleigh quotients in H and relative residuals."""
    Y = np.asfortranarray(V @ s)
    HY = apply_h(Y)
    sums = allreduce(np.vstack([np.einsum("ij,ij->j", Y, HY), np.einsum("ij,ij->j", Y, Y)]))
    rho = sums[0] / sums[1]
    diff = HY - Y * rho
    res = np.sqrt(allreduce(np.einsum("ij,ij->j", diff, diff)) / sums[1]) / norm_h
    return rho, Y, res


#: Columns of the basis multiplied by H at a time in the Rayleigh-Ritz refinement (bounds its memory).
RR_CHUNK = 64


def _rayleigh_ritz_h(V, apply_h, allreduce, norm_h, lo, hi, want, rtol):
    """Rayleigh-Ritz with H itself on the basis, for pairs that met the S-residual bound but not the bar.

    ``T`` is the projection of the computed (backward-stable, not exact) inverse: its Ritz vectors
    of an eigenvalue far from the shift, relative to the basis's largest ``|theta|``, carry the solve
    error magnified by that ratio (a window-edge pair stalled at 4e-12 ``||H||`` when another
    eigenvalue sat 1/400 of the window from the centre).  ``V^T H V`` has exact products: its pairs
    in the window are as good as the basis, and the spurious interior ones it can also have are
    told apart by their residuals.  Returns ``(omega2, vectors, residuals)`` of ``want`` pairs, or None.
    """
    m = V.shape[1]
    G = np.zeros((m, m))
    for j in range(0, m, RR_CHUNK):
        cols = slice(j, min(m, j + RR_CHUNK))
        G[:, cols] = allreduce(V.T @ apply_h(V[:, cols]))
    w, c = np.linalg.eigh(0.5 * (G + G.T))
    inside = np.flatnonzero((w > lo) & (w <= hi))
    if len(inside) < want:
        return None
    rho, Y, res = _pairs(V, c[:, inside], apply_h, allreduce, norm_h)
    good = np.flatnonzero(res <= rtol)
    if len(good) != want:
        return None
    return rho[good], np.asfortranarray(Y[:, good]), res[good]

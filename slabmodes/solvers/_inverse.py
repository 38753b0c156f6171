"""Few-mode windows of block-tridiagonal matrices: inertia multisection, then shifted block inverse iteration.

With typed block cyclic reduction (:mod:`._cyclic`) a factorization of
``H - sigma I`` costs O(log N) small-block operations and gives the inertia on
the way, while a solve costs O(N).  That reverses the usual economy of
shift-invert Krylov methods, which factor once and solve many times:

1. *Isolate* (no solves at all).  The window is cut into ``sections`` pieces
   and the inertia count at every cut, for every piece still holding modes,
   comes from one vectorised reduction; pieces are cut again until every
   piece is narrower than ``rtol`` (relative).  What is left is a list of
   clusters ``(a, b, c)``: ``c`` eigenvalues certified inside ``(a, b]``,
   ``c > 1`` only for (numerically) degenerate ones such as the top/bottom
   surface pairs of a thick symmetric slab.
2. *Inverse iteration* per cluster with a block of ``c`` vectors, the shift
   moved to the Rayleigh-Ritz values after each step (a block Rayleigh quotient
   iteration; re-factoring is nearly free).  The Ritz values and residuals come
   from Gram matrices of the solve itself; a cluster is done when its ``c`` Ritz
   pairs inside the interval pass that test and then the true residual (one
   product with ``H``).  Usually two or three solves.
3. One Rayleigh-Ritz over all clusters makes the vectors orthonormal.

The result is certified by construction (the clusters' counts add up to the
window count).  The reduction does not pivot between layers: inside a bulk band
its pivots can grow, which caps the residual near 1e-12 (a stalled cluster is
finished on the pivoted banded LU) or, at extreme stiffness ratios, miscounts a
shift within ~1e-8 of an eigenvalue (seen as counts that are not monotone).
Anything not converged or not consistent raises ConvergenceError with the
converged part; the caller falls back to Lanczos.

Complex Hermitian ``H`` (the (111) slab) runs the same steps: the complex typed
cyclic reduction counts and solves, and every Gram matrix uses conjugate transposes.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..errors import ConvergenceError
from ._cyclic import CyclicShiftInvert, adjoint
from ._factorizations import BandedShiftInvert
from ._inertia import window_counts
from ._window import SingularShiftError, WindowResult

__all__ = ["isolate", "inverse_iteration_window"]


def isolate(blocks, lo: float, hi: float, count: int, *, sections: int = 16, rtol: float = 1e-7,
            max_calls: int = 40) -> tuple[list[tuple[float, float, int]], int]:
    """Certified clusters of the eigenvalues in ``(lo, hi]`` by inertia multisection.

    Parameters
    ----------
    blocks : BlockTridiagonal
        One matrix.
    lo, hi : float
        Window in omega^2 (counts at the edges already taken).
    count : int
        Eigenvalues in the window.
    sections : int
        Pieces each interval is cut into per round.
    rtol : float
        Intervals narrower than ``rtol * max(|lo|, |hi|)`` are not cut further (relative to
        the window, not the interval: a cluster at zero, the rigid motions at k∥ = 0, must stop too).

    Returns
    -------
    clusters : list of (a, b, c)
        ``c`` eigenvalues in ``(a, b]``; the ``c`` add up to ``count``.
    calls : int
        Vectorised inertia evaluations used.
    """
    width_floor = rtol * max(abs(lo), abs(hi))
    c_lo, _ = window_counts(blocks, np.array([[lo]]))
    pending = [(lo, hi, count, int(c_lo[0, 0]))]  # (a, b, modes in (a, b], count at a)
    done = []
    calls = 1
    while pending:
        if calls >= max_calls:
            done.extend(p[:3] for p in pending)
            break
        cuts = np.concatenate([np.linspace(a, b, sections + 1)[1:-1] for a, b, _, _ in pending])
        counts, used = window_counts(blocks, cuts[None, :])
        calls += 1
        counts, used = counts[0], used[0]
        next_pending = []
        for j, (a, b, c, ca) in enumerate(pending):
            part = slice(j * (sections - 1), (j + 1) * (sections - 1))
            edges = np.concatenate([[a], used[part], [b]])
            below = np.concatenate([[ca], counts[part], [ca + c]])
            if np.any(np.diff(below) < 0):
                # Counts must grow with the shift; a reduction without pivoting can miscount a shift
                # within ~1e-8 of an eigenvalue when its pivots grow.  No certificate here: give up.
                raise ConvergenceError(f"inertia counts not monotone in ({a:.9e}, {b:.9e}]: {below.tolist()}",
                                       partial=WindowResult.empty(blocks.n, True))
            for s in range(sections):
                m = int(below[s + 1] - below[s])
                if m <= 0:
                    continue
                sa, sb = float(edges[s]), float(edges[s + 1])
                narrow = sb - sa <= width_floor
                (done.append((sa, sb, m)) if narrow else next_pending.append((sa, sb, m, int(below[s]))))
        pending = next_pending
    return sorted(done), calls


def _shifted_ritz(X: NDArray, Y: NDArray, sigma: float):
    """Rayleigh-Ritz of ``H`` on span(Y), where ``(H - sigma I) Y = X``, from Gram matrices alone.

    With ``Y = Q R`` (``R`` from the Cholesky factor of ``Y^H Y``), ``H Q = sigma Q + X R^-1``
    to the solve's backward error, so ``Q^H H Q = sigma I + R^-H (Y^H X) R^-1``.  A Ritz vector
    ``v = Y g`` has ``H v - mu v = X g - (mu - sigma) Y g``, whose norm squared is
    ``g^H X^H X g - (mu - sigma)^2``: a difference of terms of size ``(mu - sigma)^2``, so it
    resolves residuals down to ``sqrt(eps) |mu - sigma|``, far below the tolerance once the shift
    is near the cluster.  No product with ``H``, one pass over the long side per Gram matrix.

    Returns
    -------
    mu : ndarray, shape=(p,)
        Ritz values.
    G : ndarray, shape=(p, p)
        Ritz vectors are ``Y @ G`` (orthonormal).
    residual : ndarray, shape=(p,)
        ``||H v - mu v||`` (implied by the solve).
    """
    Yh = adjoint(Y)
    YY = Yh @ Y
    d = np.sqrt(np.maximum(np.diag(YY).real, 1e-300))
    L = np.linalg.cholesky(YY / np.outer(d, d))
    R_inv = np.linalg.inv(adjoint(L) * d[None, :])
    T = adjoint(R_inv) @ (Yh @ X) @ R_inv
    mu, C = np.linalg.eigh(0.5 * (T + adjoint(T)))
    G = R_inv @ C
    XX = adjoint(G) @ (adjoint(X) @ X) @ G
    residual = np.sqrt(np.maximum(np.diag(XX).real - mu ** 2, 0.0))
    return mu + sigma, G, residual


def inverse_iteration_window(H, blocks, lo: float, hi: float, count: int, *, tol_lo: float = 0.0,
                             tol_hi: float = 0.0, residual_tol: float = 1e-13,
                             max_iterations: int = 6, sections: int = 16, rtol: float = 1e-7,
                             seed: int | None = None, info: dict | None = None):
    """Every eigenpair of ``H`` in ``(lo, hi]`` for windows holding few modes.

    Parameters
    ----------
    H : csr_matrix, shape=(n, n)
        Real symmetric or complex Hermitian; ``blocks`` is its block-tridiagonal structure.
    blocks : BlockTridiagonal
    lo, hi : float
        Window (omega^2).
    count : int
        Certified count of the window.
    tol_lo, tol_hi : float
        Slack at the window edges for Ritz values on an edge (decided by the caller's count).
    residual_tol : float
        ``||H v - mu v|| <= tol * max_row_sum(|H|)`` marks a converged pair, with
        ``tol = max(residual_tol, sqrt(n) * eps)`` (rounding of a length-n product sets a floor).
    max_iterations : int
        Solves per cluster before giving up.

    Returns
    -------
    WindowResult
        ``omega2`` shape=(count,), orthonormal ``vectors`` shape=(n, count), and ``h_times_y``.

    Raises
    ------
    ConvergenceError
        A cluster did not converge; ``partial`` (a WindowResult) holds the converged clusters.
    """
    info = {} if info is None else info
    n = H.shape[0]
    scale = float(np.abs(blocks.diagonal[0]).sum(axis=-1).max() + 2 * np.abs(blocks.upper[0]).sum(axis=-1).max())
    tol = max(residual_tol, np.sqrt(n) * np.finfo(float).eps) * scale
    clusters, calls = isolate(blocks, lo, hi, count, sections=sections, rtol=rtol)
    info["inertia_evaluations"] = info.get("inertia_evaluations", 0) + calls
    info["clusters"] = len(clusters)
    fac = CyclicShiftInvert(blocks)
    rng = np.random.default_rng(n if seed is None else seed)  # deterministic: serial and MPI runs agree
    found_v, found_hv, failed = [], [], []
    counter = {"solves": 0, "products": 0, "pivoted": 0}
    pivoted = None
    for a, b, c in clusters:
        slack = (tol_lo if a == lo else 0.0, tol_hi if b == hi else 0.0)
        X = rng.random((n, c)) - 0.5
        accepted, X, sigma = _converge_cluster(H, fac, X, 0.5 * (a + b), a, b, c, slack, tol, max_iterations,
                                               counter)
        if accepted is None:
            # Inside a bulk band the reduction's pivots can grow and cap the residual near 1e-12:
            # finish this cluster on the pivoted banded LU (backward stable), from where it got to.
            if pivoted is None:
                pivoted = _PerturbedShift(BandedShiftInvert(H))
            counter["pivoted"] += 1
            accepted, _, _ = _converge_cluster(H, pivoted, X, sigma, a, b, c, slack, tol, 3, counter)
        if accepted is None:
            failed.append((a, b, c))
            continue
        found_v.append(accepted[0])
        found_hv.append(accepted[1])
    solves, products = counter["solves"], counter["products"]
    info["inverse_pivoted_clusters"] = info.get("inverse_pivoted_clusters", 0) + counter["pivoted"]
    info["inverse_solves"] = info.get("inverse_solves", 0) + solves
    info["inverse_products"] = info.get("inverse_products", 0) + products
    w, y, hy, true = _final_ritz(found_v, found_hv, n)
    # hy: a true product (per cluster, then transformed), reused for the residuals
    if len(w):
        info["inverse_max_residual"] = float(true.max() / scale)
        if true.max() > 10 * tol:
            raise ConvergenceError(f"inverse iteration: residual {true.max() / scale:.1e} above tolerance",
                                   partial=WindowResult.empty(n, True))
    if failed:
        missing = sum(c for _, _, c in failed)
        raise ConvergenceError(f"inverse iteration: {missing} of {count} modes in {len(failed)} clusters did not "
                               f"converge", partial=WindowResult(w, y, count, hy))
    return WindowResult(w, y, count, hy)


class _PerturbedShift:
    """A factorization that nudges a shift sitting on an eigenvalue (exactly singular) instead of failing."""

    def __init__(self, factorization):
        self.factorization = factorization

    def factor(self, H, sigma: float, allow_singular: bool = True) -> None:
        for attempt in range(6):
            shifted = sigma * (1.0 + 1e-13 * attempt)
            try:
                self.factorization.factor(H, shifted)
                return shifted
            except SingularShiftError:
                continue
        raise SingularShiftError(f"singular at every nudge of the shift {sigma!r}")

    def solve(self, x):
        return self.factorization.solve(x)


def _converge_cluster(H, fac, X, sigma, a, b, c, slack, tol, max_iterations, counter):
    """Shifted block inverse iteration for one cluster of ``c`` eigenvalues in ``(a, b]``.

    Returns ``((V, HV) or None, last vectors, last shift)``.
    """
    for _ in range(max_iterations):
        sigma = fac.factor(H, sigma, allow_singular=True) or sigma  # the shift actually factored
        Y = fac.solve(X)
        counter["solves"] += X.shape[1]
        try:
            mu, G, res = _shifted_ritz(X, Y, sigma)
        except np.linalg.LinAlgError:  # Y numerically rank deficient: no decision possible
            break
        V = Y @ G
        inside = (mu > a - slack[0]) & (mu <= b + slack[1])
        ok = inside & (res <= tol)
        if ok.sum() >= c:
            good = np.flatnonzero(ok)[np.argsort(np.abs(mu[ok] - sigma))[:c]]
            # The implied residuals trust the solve; the true residual (one product with H) decides.
            HV = H @ V[:, good]
            counter["products"] += len(good)
            if np.all(np.linalg.norm(HV - V[:, good] * mu[good][None, :], axis=0) <= tol):
                return (V[:, good], HV), V, sigma
        # Move the shift to the Ritz values of the cluster (block Rayleigh quotient iteration).
        if inside.any():
            sigma = float(np.clip(mu[inside].mean(), a, b))
        X = V
    return None, X, sigma


def _final_ritz(vectors: list, images: list, n: int):
    """One Rayleigh-Ritz over every cluster's vectors: orthonormal across clusters.

    ``images`` are the true products ``H @ vectors``.  Vectors of different clusters
    are orthogonal to ``residual / gap`` already, so ``V = Q R`` by one Cholesky QR
    (R within ~1e-10 of the identity) and ``H Q = (H V) R^-1``.

    Returns values (m,), vectors (n, m), ``H @ vectors`` (n, m) and residual norms (m,).
    """
    if not vectors:
        return np.zeros(0), np.zeros((n, 0)), np.zeros((n, 0)), np.zeros(0)
    V = np.hstack(vectors)
    Vh = adjoint(V)
    try:
        L = np.linalg.cholesky(Vh @ V)
    except np.linalg.LinAlgError:
        # Two clusters converged to the same vector: a count was wrong somewhere.
        raise ConvergenceError("inverse iteration: clusters returned linearly dependent vectors",
                               partial=WindowResult.empty(n, True)) from None
    R_inv = np.linalg.inv(adjoint(L))
    T = adjoint(R_inv) @ (Vh @ np.hstack(images)) @ R_inv
    w, C = np.linalg.eigh(0.5 * (T + adjoint(T)))
    G = R_inv @ C
    y = V @ G
    hy = np.hstack(images) @ G
    return w, y, hy, np.linalg.norm(hy - y * w[None, :], axis=0)

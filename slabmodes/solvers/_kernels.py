"""Compiled kernels for real symmetric banded matrices: Sturm counts, inverse iteration, windows.

Everything here works on LAPACK's lower band storage ``ab[d, j] = A[j + d, j]``
(``d = 0 … kd``) of one real symmetric matrix, and is compiled by numba into its
on-disk cache (``__pycache__``): the first process after a change compiles for a
few seconds, later ones load the machine code.  This module imports numba, so the
package imports it only when a solve needs it and the C build of the same kernels
(``_ckernels.c``, loaded by :mod:`._native`, bit-identical results) is not there.

Why these kernels and not LAPACK's ``dsbevx``: a window of m eigenvalues of a
banded matrix of order n costs LAPACK a band reduction of about ``6 n^2 kd``
flops whatever m is; a Sturm count (unpivoted LDL^T of ``A - sigma I``) costs
``n kd^2`` flops, and a safeguarded Rayleigh-quotient iteration converges in 2-4
factorizations per isolated eigenvalue, so a window costs about ``10 m n kd^2``
flops and returns the vectors with it.  For the slabs' sectors (kd = 5, windows
of a few to a few dozen modes) that is several times less work than the
reduction, and it is O(n) per mode at any thickness.

The factorization is unpivoted (Sylvester's law needs a congruence, and the
count is then exact whenever no pivot is tiny); its element growth is watched,
and every pair is accepted only on its true residual ``||A x - lambda x||``.
A matrix on which any of this fails makes the kernel report failure, and the
caller falls back to LAPACK: nothing is returned uncertified.
"""
from __future__ import annotations

import numpy as np

import numba

__all__ = ["kernels", "count_below", "window_pairs", "vectors_for", "ldl", "ldl_solve", "matvec"]

#: Status codes of :func:`window_pairs`.
OK, FAILED = 0, 1
#: Residual (relative to ||A||) at which a Rayleigh-quotient iterate gets its final inverse-iteration
#: solve on the same factorization (which squares its error); the pair is accepted at ``rtol`` only.
RQI_LOOSE = 1e-8

_jit = numba.njit(cache=True, nogil=True, fastmath=False)


@_jit
def ldl(ab, kd, sigma, work):
    """Unpivoted LDL^T of ``A - sigma I`` into ``work`` (L below, D on row 0).

    ``A`` is block tridiagonal with ``b = (kd + 1) / 2`` components per layer, so column
    ``j`` reaches only ``kd - j mod b`` rows below the diagonal, and LDL^T fills nothing
    outside that profile (a third fewer flops than the full band).

    Returns (number of negative pivots, smallest |pivot|, largest |L| entry).
    """
    n = ab.shape[1]
    for d in range(kd + 1):
        for j in range(n):
            work[d, j] = ab[d, j]
    for j in range(n):
        work[0, j] -= sigma
    neg = 0
    smallest = np.inf
    growth = 0.0
    for j in range(n):
        dj = work[0, j]
        if dj < 0.0:
            neg += 1
        a = abs(dj)
        if a < smallest:
            smallest = a
        if dj == 0.0:
            dj = 1e-300
            work[0, j] = dj
        m = min(kd - j % ((kd + 1) // 2), n - 1 - j)
        for i in range(1, m + 1):
            li = work[i, j] / dj
            if abs(li) > growth:
                growth = abs(li)
            # A[j+p, j+i] -= l_p l_i d_j = t_p l_i, with t_p = work[p, j] still undivided (p >= i)
            for p in range(i, m + 1):
                work[p - i, j + i] -= work[p, j] * li
            work[i, j] = li
    return neg, smallest, growth

@_jit
def ldl_solve(work, kd, x):
    """Solve ``(L D L^T) z = x`` in place."""
    n = work.shape[1]
    for j in range(n):
        m = min(kd - j % ((kd + 1) // 2), n - 1 - j)
        xj = x[j]
        for i in range(1, m + 1):
            x[j + i] -= work[i, j] * xj
    for j in range(n):
        x[j] /= work[0, j]
    for j in range(n - 1, -1, -1):
        m = min(kd - j % ((kd + 1) // 2), n - 1 - j)
        s = x[j]
        for i in range(1, m + 1):
            s -= work[i, j] * x[j + i]
        x[j] = s

@_jit
def matvec(ab, kd, x, y):
    """``y = A x`` for one vector."""
    n = ab.shape[1]
    for j in range(n):
        y[j] = ab[0, j] * x[j]
    for d in range(1, kd + 1):
        for j in range(n - d):
            a = ab[d, j]
            y[j + d] += a * x[j]
            y[j] += a * x[j + d]

@_jit
def count_below(ab, kd, sigma, work):
    neg, smallest, growth = ldl(ab, kd, sigma, work)
    return neg, smallest, growth

@_jit
def _normalize(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    s = np.sqrt(s)
    for i in range(x.shape[0]):
        x[i] /= s
    return s

@_jit
def _orthogonalize(x, V, first, last):
    """Modified Gram-Schmidt of x against columns first..last-1 of V (twice)."""
    for _ in range(2):
        for c in range(first, last):
            s = 0.0
            for i in range(x.shape[0]):
                s += V[i, c] * x[i]
            for i in range(x.shape[0]):
                x[i] -= s * V[i, c]

@_jit
def _residual(ab, kd, x, lam, y):
    matvec(ab, kd, x, y)
    r = 0.0
    for i in range(x.shape[0]):
        t = y[i] - lam * x[i]
        r += t * t
    return np.sqrt(r)

@_jit
def vectors_for(ab, kd, lam, cluster_gap, norm, rtol, seed, V, HV, res, work, calls):
    """Inverse iteration for known eigenvalues ``lam`` (ascending), vectors into V (n, m).

    Eigenvalues closer than ``cluster_gap`` form a cluster whose vectors are kept
    orthogonal (as LAPACK's ``dstein``).  Returns OK or FAILED.
    """
    n = ab.shape[1]
    m = lam.shape[0]
    rng_state = seed
    x = np.empty(n)
    y = np.empty(n)
    first = 0
    for c in range(m):
        if c > 0 and lam[c] - lam[c - 1] > cluster_gap:
            first = c
        # perturb the shift off the eigenvalue by a few ulps of ||A||: keeps the pivots finite
        sigma = lam[c] + (c - first) * 1e-15 * norm
        calls[2] += 1
        neg, smallest, growth = ldl(ab, kd, sigma, work)
        if growth > 1e8:
            return FAILED
        for i in range(n):
            rng_state = (rng_state * 6364136223846793005 + 1442695040888963407) & 0x7FFFFFFFFFFFFFFF
            x[i] = (rng_state >> 11) / 4503599627370496.0 - 1.0
        _orthogonalize(x, V, first, c)
        _normalize(x)
        ok = False
        for it in range(6):
            ldl_solve(work, kd, x)
            _orthogonalize(x, V, first, c)
            s = _normalize(x)
            if not np.isfinite(s):
                return FAILED
            r = _residual(ab, kd, x, lam[c], y)
            if r <= rtol * norm and it >= 1:
                ok = True
                break
        if not ok:
            return FAILED
        for i in range(n):
            V[i, c] = x[i]
            HV[i, c] = y[i]
        res[c] = r
    return OK

@_jit
def _rayleigh(ab, kd, x, y):
    """Rayleigh quotient and residual norm of the unit vector x; y = A x on return."""
    matvec(ab, kd, x, y)
    rho = 0.0
    for i in range(x.shape[0]):
        rho += x[i] * y[i]
    r = 0.0
    for i in range(x.shape[0]):
        t = y[i] - rho * x[i]
        r += t * t
    return rho, np.sqrt(r)


@_jit
def _rqi(ab, kd, a, b, na, norm, rtol, seed, x, y, work, max_steps, calls):
    """One eigenpair in (a, b] (holding exactly one eigenvalue; ``na`` below a): safeguarded RQI.

    Returns (status, eigenvalue, residual); x holds the unit vector, y = A x.
    """
    n = ab.shape[1]
    rng_state = seed
    for i in range(n):
        rng_state = (rng_state * 6364136223846793005 + 1442695040888963407) & 0x7FFFFFFFFFFFFFFF
        x[i] = (rng_state >> 11) / 4503599627370496.0 - 1.0
    _normalize(x)
    sigma = 0.5 * (a + b)
    lo, hi = a, b
    rho = sigma
    r = np.inf
    for step in range(max_steps):
        calls[1] += 1
        neg, smallest, growth = ldl(ab, kd, sigma, work)
        if growth > 1e8:
            # the shift sits on a near-singular leading block: move it inside the interval
            sigma = lo + 0.37 * (hi - lo)
            continue
        ldl_solve(work, kd, x)
        s = _normalize(x)
        if not np.isfinite(s):
            return FAILED, rho, r
        rho, r = _rayleigh(ab, kd, x, y)
        if r <= RQI_LOOSE * norm and lo < rho <= hi:
            # one more solve on the same factorization squares the vector's error, so
            # vectors of close eigenvalues come out orthogonal to rounding
            ldl_solve(work, kd, x)
            _normalize(x)
            rho, r = _rayleigh(ab, kd, x, y)
            if r <= rtol * norm and lo < rho <= hi:
                return OK, rho, r
            sigma = rho if lo < rho < hi else 0.5 * (lo + hi)
            continue
        # the count at sigma halves the bracket around the one eigenvalue
        if neg > na:
            hi = min(hi, sigma)
        else:
            lo = max(lo, sigma)
        if lo < rho < hi:
            sigma = rho
        else:
            sigma = 0.5 * (lo + hi)
    return FAILED, rho, r

@_jit
def window_pairs(ab, kd, lo, hi, c_lo, c_hi, norm, rtol, cluster_rtol, seed, max_modes,
                 lam_out, V, HV, res, work, calls):
    """Every eigenpair with ``lo < lambda <= hi`` (counts ``c_lo``, ``c_hi`` below the edges).

    Bisection by Sturm counts until each interval holds one eigenvalue (then a
    safeguarded Rayleigh-quotient iteration) or is narrower than ``cluster_rtol * norm``
    (then its eigenvalues are the interval's midpoint and their vectors come from
    :func:`vectors_for`).  Returns (status, number found).
    """
    n = ab.shape[1]
    m = c_hi - c_lo
    if m > max_modes:
        return FAILED, 0
    # stack of intervals (a, b, count below a, count below b)
    sa = np.empty(4 * m + 8)
    sb = np.empty(4 * m + 8)
    ca = np.empty(4 * m + 8, dtype=np.int64)
    cb = np.empty(4 * m + 8, dtype=np.int64)
    sa[0], sb[0], ca[0], cb[0] = lo, hi, c_lo, c_hi
    top = 1
    x = np.empty(n)
    y = np.empty(n)
    found = 0
    while top > 0:
        top -= 1
        a, b, na, nb = sa[top], sb[top], ca[top], cb[top]
        k = nb - na
        if k == 0:
            continue
        if k == 1:
            status, rho, r = _rqi(ab, kd, a, b, na, norm, rtol, seed + 7919 * found, x, y, work, 60, calls)
            if status != OK:
                return FAILED, found
            lam_out[found] = rho
            res[found] = r
            for i in range(n):
                V[i, found] = x[i]
                HV[i, found] = y[i]
            found += 1
            continue
        if b - a <= cluster_rtol * norm:
            mid = 0.5 * (a + b)
            lam = np.full(k, mid)
            Vk = np.zeros((n, k))
            HVk = np.empty((n, k))
            rk = np.empty(k)
            status = vectors_for(ab, kd, lam, 2.0 * (b - a) + 1e-300, norm, 1e3 * rtol, seed + found,
                                 Vk, HVk, rk, work, calls)
            if status != OK:
                return FAILED, found
            for c in range(k):
                lam_out[found] = mid
                res[found] = rk[c]
                for i in range(n):
                    V[i, found] = Vk[i, c]
                    HV[i, found] = HVk[i, c]
                found += 1
            continue
        mid = 0.5 * (a + b)
        calls[0] += 1
        nm, smallest, growth = ldl(ab, kd, mid, work)
        if growth > 1e8 or nm < na or nm > nb:
            # an unreliable count: nudge the cut
            mid = a + 0.61803 * (b - a)
            nm, smallest, growth = ldl(ab, kd, mid, work)
            if growth > 1e8 or nm < na or nm > nb:
                return FAILED, found
        if top + 2 > sa.shape[0]:
            return FAILED, found
        sa[top], sb[top], ca[top], cb[top] = mid, b, nm, nb
        top += 1
        sa[top], sb[top], ca[top], cb[top] = a, mid, na, nm
        top += 1
    return OK, found


def kernels():
    """This module's compiled kernels (kept for callers that hold them as one object)."""
    import sys

    return sys.modules[__name__]

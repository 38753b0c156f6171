"""Complex Hermitian eigenproblems on real-only backends, through the real embedding.

``H = A + iB`` (``A`` symmetric, ``B`` antisymmetric) acts on ``y = u + iv`` as
``(A u - B v) + i (B u + A v)``, so the real symmetric matrix ``R = [[A, -B], [B, A]]``
has every eigenvalue of ``H`` twice, with the eigenvectors ``(u, v)`` and ``(-v, u)``.
The real and imaginary part of every DOF are stored next to each other (DOF ``i`` ->
rows ``2i``, ``2i + 1``), so a block-tridiagonal ``H`` with ``b x b`` blocks gives a
block-tridiagonal ``R`` with ``2b x 2b`` blocks and the same block pattern: the
block LDL^T inertia of ``R`` is twice that of ``H``.

The pairs found on ``R`` map back as ``y = u + iv`` over the ``2m`` vectors, which span
the ``m``-dimensional complex eigenspace; an SVD keeps its ``m`` directions and a
Rayleigh-Ritz with ``H`` gives orthonormal eigenvectors.  The cost is the real backend's
at twice the order (a real LU of ``R`` costs what a complex LU of ``H`` does).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._lazy import scipy_sparse as sp
from ._cyclic import adjoint
from ._window import WindowResult

__all__ = ["real_embedding", "embedded_blocks", "embedded_window"]


def _embed_blocks(X: NDArray) -> NDArray:
    """``[[A, -B], [B, A]]`` of complex blocks ``X = A + iB``, interleaved, shape (..., 2b, 2b)."""
    *lead, b, _ = X.shape
    out = np.empty((*lead, b, 2, b, 2))
    out[..., :, 0, :, 0] = X.real
    out[..., :, 0, :, 1] = -X.imag
    out[..., :, 1, :, 0] = X.imag
    out[..., :, 1, :, 1] = X.real
    return out.reshape(*lead, 2 * b, 2 * b)


def real_embedding(H) -> sp.csr_matrix:
    """The real symmetric ``R`` of a complex Hermitian sparse ``H``, shape=(2n, 2n), DOFs interleaved."""
    coo = sp.coo_matrix(H)
    i, j, a, b = coo.row.astype(np.int64), coo.col.astype(np.int64), coo.data.real, coo.data.imag
    rows = np.concatenate([2 * i, 2 * i, 2 * i + 1, 2 * i + 1])
    cols = np.concatenate([2 * j, 2 * j + 1, 2 * j, 2 * j + 1])
    n = 2 * H.shape[0]
    return sp.csr_matrix((np.concatenate([a, -b, b, a]), (rows, cols)), shape=(n, n))


def embedded_blocks(blocks):
    """The :class:`~._inertia.BlockTridiagonal` of ``R`` from that of ``H`` (2b x 2b blocks, same pattern)."""
    return type(blocks)(_embed_blocks(blocks.diagonal), blocks.diagonal_type, _embed_blocks(blocks.upper),
                        blocks.link_type, 2 * blocks.padding, blocks.scale)


def _back(H, result: WindowResult, vectors: bool, count: int) -> WindowResult:
    """The pairs of ``H`` from pairs of ``R`` (eigenvalues twice, vectors (u, v) and (-v, u))."""
    w2 = np.sort(np.asarray(result.omega2, dtype=float))
    m = len(w2) // 2
    stats = {**result.stats, "real_embedding": True}
    if not vectors or result.vectors is None or m == 0:
        return WindowResult(w2[1::2][:m] if m else np.zeros(0), None if not vectors else
                            np.zeros((H.shape[0], 0), dtype=complex), count, None, stats)
    U = np.asarray(result.vectors)
    Z = U[0::2] + 1j * U[1::2]                       # (n, 2m): spans the complex eigenspace (rank m)
    q, s, _ = np.linalg.svd(Z, full_matrices=False)
    q = q[:, :int(np.sum(s > s[0] * 1e-8))]       # its directions: m of them for a complete result
    hq = H @ q
    w, c = np.linalg.eigh(adjoint(q) @ hq)
    return WindowResult(w, q @ c, count, hq @ c, stats)


def embedded_window(backend, H, window_omega2, vectors: bool, *, blocks=None, count=None, shift=None, **options):
    """Run the real-only ``backend`` on the real embedding of the complex Hermitian ``H``.

    Parameters
    ----------
    backend : callable
        ``backend(R, window_omega2, vectors, **options) -> WindowResult`` (the slepc backend).
    H : sparse, shape=(n, n), complex128
    blocks : BlockTridiagonal, optional
        Complex block structure of ``H``; passed on embedded.
    count : int, optional
        Certified count of ``H``'s window (passed on doubled).

    Returns
    -------
    WindowResult
        Of ``H``: eigenvalues once each, complex orthonormal vectors, ``certified_count``
        half of the embedding's.  A ConvergenceError / CertificationError of the backend is
        raised again with its ``partial`` mapped back the same way.
    """
    R = real_embedding(H)
    opts = dict(options)
    if blocks is not None:
        opts["blocks"] = embedded_blocks(blocks)
    if count is not None:
        opts["count"] = 2 * int(count)
    if shift is not None:
        opts["shift"] = shift
    try:
        result = backend(R, window_omega2, vectors, **opts)
    except Exception as exc:
        partial = getattr(exc, "partial", None)
        if isinstance(partial, WindowResult):
            exc.partial = _back(H, partial, vectors, partial.certified_count // 2)
        raise
    return _back(H, result, vectors, result.certified_count // 2)

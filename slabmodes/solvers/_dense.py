"""Dense LAPACK: the reference backend every fast path is tested against, and the dense strategy of the
scipy chain (a window the sector engine declined, solved whole and held to the certified count)."""
from __future__ import annotations

import numpy as np

from .._lazy import scipy_linalg as sl
from .._lazy import scipy_sparse as sp
from ..errors import CertificationError
from ._window import WindowResult, reconcile

__all__ = ["dense_window", "dense_counted"]


def dense_window(H, window_omega2, vectors: bool):
    """All eigenpairs of the Hermitian ``H`` with ``lo < omega^2 <= hi``.

    Parameters
    ----------
    H : sparse or ndarray, shape=(n, n), float64 or complex128
        Mass-scaled Bloch matrix: real symmetric (a real gauge) or complex Hermitian (the (111)
        slab, any slab in its physical gauge; LAPACK ``zheevr``, about 4x the real flops).
    window_omega2 : (float, float) or None
        Half-open interval ``(lo, hi]`` of eigenvalues, solved as given (the entry points have
        applied the edge rule, :func:`~._window.apply_edge_rule`); None for all.
    vectors : bool
        Compute eigenvectors (otherwise eigenvalues only, much cheaper).

    Returns
    -------
    WindowResult
        ``certified_count`` is LAPACK's own count of the eigenvalues in the window; eigenvalues
        real, vectors of ``H``'s dtype.
    """
    A = H.toarray() if sp.issparse(H) else np.asarray(H)
    kwargs = {}
    if window_omega2 is not None:
        kwargs["subset_by_value"] = tuple(map(float, window_omega2))
    if vectors:
        w, v = sl.eigh(A, check_finite=False, **kwargs)
    else:
        w, v = sl.eigh(A, eigvals_only=True, check_finite=False, **kwargs), None
    return WindowResult(w, v, len(w), None, {"method": "dense LAPACK eigh"})


def dense_counted(H, lo: float, hi: float, count: int, vectors: bool, info: dict) -> WindowResult:
    """The ``count`` eigenpairs of ``H`` in ``(lo, hi]`` (an inertia count) by LAPACK on the whole matrix.

    Pairs within rounding of an edge are settled by the count (:func:`~._window.reconcile`); a window
    LAPACK and the count still disagree on raises CertificationError with LAPACK's pairs as ``partial``.
    """
    dense = dense_window(H, (lo, hi), vectors)
    w, v = reconcile(dense.omega2, dense.vectors, lo, hi, count)
    if len(w) != count:
        raise CertificationError(f"dense LAPACK found {len(w)} modes in the window, inertia says {count}",
                                 found=len(w), expected=count, partial=WindowResult(w, v, count, None, info))
    return WindowResult(w, v, count, None, info)

"""Dense LAPACK reference backend: the ground truth every fast path is tested against."""
from __future__ import annotations

import numpy as np
import scipy.linalg as sl
import scipy.sparse as sp

from ._window import WindowResult

__all__ = ["dense_window"]


def dense_window(H, window_omega2, vectors: bool):
    """All eigenpairs of the real symmetric ``H`` with ``lo < omega^2 <= hi``.

    Parameters
    ----------
    H : sparse or ndarray, shape=(n, n), float64
        Mass-scaled real-gauge Bloch matrix.
    window_omega2 : (float, float) or None
        Half-open interval of eigenvalues; None for all.
    vectors : bool
        Compute eigenvectors (otherwise eigenvalues only, much cheaper).

    Returns
    -------
    WindowResult
        ``certified_count`` is LAPACK's own count of the eigenvalues in the window.
    """
    A = H.toarray() if sp.issparse(H) else np.asarray(H)
    kwargs = {} if window_omega2 is None else {"subset_by_value": tuple(window_omega2)}
    if vectors:
        w, v = sl.eigh(A, check_finite=False, **kwargs)
    else:
        w, v = sl.eigh(A, eigvals_only=True, check_finite=False, **kwargs), None
    return WindowResult(w, v, len(w), None, {"method": "dense LAPACK eigh"})

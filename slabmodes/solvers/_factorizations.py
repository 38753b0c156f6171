"""Factorizations of ``H - sigma I`` behind the :class:`~._window.ShiftInvert` protocol.

* :class:`BandedShiftInvert`: LAPACK banded LU (``dgbtrf``/``dgbtrs``, ``zgbtrf``/``zgbtrs``
  for complex Hermitian ``H``) on a fixed CSR pattern, several times faster than SuperLU on
  the slabs' half-bandwidth-11 matrices;
* :class:`SplitShiftInvert`: SuperLU (``splu``) with a chosen column ordering, for
  matrices that are not narrow-banded.

(The typed block cyclic reduction, :class:`._cyclic.CyclicShiftInvert`, and SLEPc's MUMPS
factorization implement the same two hooks.)
"""
from __future__ import annotations

import numpy as np

from .._lazy import scipy_lapack as lapack
from .._lazy import scipy_sparse as sp
from .._lazy import scipy_sparse_linalg as spla
from ._window import SingularShiftError, same_memory

__all__ = ["BandedShiftInvert", "SplitShiftInvert", "FACTORIZATIONS", "make_factorization"]


class BandedShiftInvert:
    """LU of ``H - sigma I`` in LAPACK band storage, for a fixed CSR pattern.

    The map from CSR nonzeros to band storage is built once; a new k∥ costs one
    scatter and one ``dgbtrf`` (``zgbtrf`` when ``H`` is complex: about 4x the flops).

    Parameters
    ----------
    H : csr_matrix, shape=(n, n), float64 or complex128
        Gives the pattern (``indptr``, ``indices``), the half-bandwidth and the arithmetic.
    """

    name = "band"

    def __init__(self, H: sp.csr_matrix):
        n = H.shape[0]
        rows = np.repeat(np.arange(n), np.diff(H.indptr))
        cols = H.indices
        self.n = n
        self.kl = self.ku = int(np.abs(rows - cols).max()) if H.nnz else 0
        self.ldab = 2 * self.kl + self.ku + 1
        # Column-major (ldab, n) storage: A[i, j] -> ab[kl + ku + i - j, j] -> flat j * ldab + row.
        self._flat = cols.astype(np.int64) * self.ldab + (self.kl + self.ku + rows - cols)
        self._diag = np.arange(n, dtype=np.int64) * self.ldab + self.kl + self.ku
        self._pattern = (H.indptr, H.indices)  # references (a slab hands out views of one pattern)
        self.dtype = np.dtype(complex) if np.iscomplexobj(H.data) else np.dtype(float)
        self._buffer = np.zeros(n * self.ldab, dtype=self.dtype)
        self._trf, self._trs = ((lapack.zgbtrf, lapack.zgbtrs) if self.dtype.kind == "c"
                                else (lapack.dgbtrf, lapack.dgbtrs))
        self._lu = self._ipiv = None

    def matches(self, H: sp.csr_matrix) -> bool:
        """Whether ``H`` has the pattern this factorization was built for."""
        indptr, indices = self._pattern
        if np.iscomplexobj(H.data) != (self.dtype.kind == "c"):
            return False
        if H.shape[0] == self.n and same_memory(H.indptr, indptr) and same_memory(H.indices, indices):
            return True
        return (H.shape[0] == self.n and len(H.indices) == len(indices)
                and np.array_equal(H.indptr, indptr) and np.array_equal(H.indices, indices))

    def factor(self, H: sp.csr_matrix, sigma: float) -> None:
        """Factor ``H - sigma I``; raises SingularShiftError on an exactly zero pivot."""
        buf = self._buffer
        buf[:] = 0.0
        buf[self._flat] = H.data
        buf[self._diag] -= sigma
        ab = buf.reshape(self.n, self.ldab).T  # Fortran-ordered view, no copy
        lu, ipiv, info = self._trf(ab, self.kl, self.ku, overwrite_ab=1)
        if info > 0:
            raise SingularShiftError(f"U({info},{info}) = 0 at shift {sigma!r}")
        if info < 0:
            raise ValueError(f"gbtrf: illegal argument {-info}")
        pivots = np.abs(lu[self.kl + self.ku])
        if not np.all(np.isfinite(pivots)) or pivots.min() <= 1e-15 * max(pivots.max(), 1e-300):
            raise SingularShiftError(f"pivot ratio {pivots.min() / pivots.max():.1e} at shift {sigma!r}")
        self._lu, self._ipiv = lu, ipiv

    def solve(self, x: np.ndarray) -> np.ndarray:
        """``(H - sigma I)^-1 x`` for x shape=(n,) or (n, r)."""
        # A copy: dgbtrs overwrites its right-hand side, which must survive (Krylov bases, ARPACK's workd).
        b = np.array(x.reshape(self.n, -1), dtype=np.result_type(x, self.dtype), order="F", copy=True)
        if b.dtype != self.dtype:  # complex right-hand sides of a real matrix: real and imaginary parts
            return self.solve(b.real) + 1j * self.solve(b.imag)
        y, info = self._trs(self._lu, self.kl, self.ku, b, self._ipiv, overwrite_b=1)
        return y.reshape(x.shape)


class SplitShiftInvert:
    """``splu`` of ``H - sigma I`` with a chosen column ordering (for matrices that are not narrow-banded).

    Parameters
    ----------
    H : sparse, shape=(n, n), float64 or complex128
    ordering : {"NATURAL", "COLAMD", "MMD_AT_PLUS_A", "MMD_ATA"}
    """

    def __init__(self, H: sp.csr_matrix, ordering: str = "NATURAL"):
        self.name = f"splu-{ordering.lower()}"
        self.ordering = ordering
        self.n = H.shape[0]
        self.dtype = np.dtype(complex) if np.iscomplexobj(H.data) else np.dtype(float)
        self._lu = None

    def matches(self, H) -> bool:
        return H.shape[0] == self.n and np.iscomplexobj(H.data) == (self.dtype.kind == "c")

    def factor(self, H, sigma: float) -> None:
        A = sp.csc_matrix(H - sigma * sp.identity(self.n, format="csr"))
        try:
            self._lu = spla.splu(A, permc_spec=self.ordering, diag_pivot_thresh=1.0,
                                 options={"SymmetricMode": False})
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise SingularShiftError(str(exc)) from None
        u = np.abs(self._lu.U.diagonal())
        if not np.all(np.isfinite(u)) or u.min() <= 1e-15 * max(u.max(), 1e-300):
            raise SingularShiftError(f"pivot ratio {u.min() / u.max():.1e} at shift {sigma!r}")

    def solve(self, x):
        x = np.asarray(x)
        if np.iscomplexobj(x) and self.dtype.kind != "c":  # complex right-hand sides of a real matrix
            return self._lu.solve(np.ascontiguousarray(x.real)) + 1j * self._lu.solve(np.ascontiguousarray(x.imag))
        return self._lu.solve(np.asarray(x, dtype=self.dtype))



FACTORIZATIONS = {"band": "LAPACK banded LU", "natural": "splu NATURAL", "colamd": "splu COLAMD",
                  "mmd_at_plus_a": "splu MMD_AT_PLUS_A"}


def make_factorization(H, factorization: str):
    """The :class:`~._window.ShiftInvert` named by ``factorization`` (a key of FACTORIZATIONS)."""
    if factorization == "band":
        return BandedShiftInvert(H)
    return SplitShiftInvert(H, factorization.upper())

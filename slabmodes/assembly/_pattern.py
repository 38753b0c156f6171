"""What both finalized slabs ((001) and the other cuts) share: K(k∥) from per-offset block tables, CSR on first use."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._lazy import scipy_sparse as sp
from .._validate import choice, finite_array
from ..errors import ParameterError

__all__ = ["BlockTableSlab"]


class BlockTableSlab:
    """Base of the finalized slabs: ``K(k∥) = sum_d exp(i pi k∥.d) K_d`` by one gather over the nonzeros.

    A subclass sets ``offsets_a`` (the in-plane offsets d, units of a), ``_table`` (per gauge key
    ``"physical"``, ``"real"``, ``"real_scaled"``: the block values per offset), ``is_complex``,
    ``n_dof``, and defines ``_build_pattern()``, which sets ``indices``, ``indptr``, ``_source``
    (the block entry each nonzero takes its value from) and ``nnz``.

    The pattern is built when first read: the layered solvers work from the block tables alone,
    so a slab only they solve never builds it (at 1e5 layers 0.1 s and 130 MB).
    """

    _PATTERN = ("indices", "indptr", "_source", "nnz")

    def __getattr__(self, name):
        # only reached when ``name`` is not set yet; ``_table`` marks a finished ``__init__``
        if name in BlockTableSlab._PATTERN and "_table" in self.__dict__:
            self._build_pattern()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!s} object has no attribute {name!r}")

    def _phases(self, k_pi_over_a: ArrayLike) -> NDArray:
        k = finite_array("k∥", k_pi_over_a, (2,))
        return np.exp(1j * np.pi * np.atleast_2d(k) @ self.offsets_a.T)  # (n_k, n_offsets)

    def _real(self, which: str) -> bool:
        return which.startswith("real") and not self.is_complex

    def _block_values(self, k_pi_over_a, which: str) -> NDArray:
        """Values of every block type at one k∥, flattened, shape=(n_types*36,)."""
        p = self._phases(k_pi_over_a)
        if p.shape[0] != 1:
            raise ParameterError(f"k∥ must be a single point (kx, ky), got shape {np.shape(k_pi_over_a)}")
        values = np.tensordot(p[0], self._table[which], axes=(0, 0)).reshape(-1)
        return values.real if self._real(which) else values

    def _csr(self, values: NDArray) -> sp.csr_matrix:
        return sp.csr_matrix((values[self._source], self.indices, self.indptr), shape=(self.n_dof, self.n_dof))

    def stiffness(self, k_pi_over_a: ArrayLike, *, gauge: str = "real") -> sp.csr_matrix:
        """Stiffness ``K(k∥)`` in SI units, CSR, shape=(6N, 6N).

        ``gauge="real"``: the working gauge (float64 for (001)/(110), complex128 Hermitian for (111),
        where it is the physical gauge); ``"physical"``: complex Hermitian, frame components.
        """
        choice("gauge", gauge, ("real", "physical"))
        return self._csr(self._block_values(k_pi_over_a, gauge))

    def mass_scaled(self, k_pi_over_a: ArrayLike) -> sp.csr_matrix:
        """``H = M^-1/2 K M^-1/2`` in the working gauge, CSR (float64, or complex128 when ``is_complex``);
        eigenvalues omega^2 (rad^2/s^2)."""
        return self._csr(self._block_values(k_pi_over_a, "real_scaled"))

    def offset_matrices(self, *, gauge: str = "physical") -> list[sp.csr_matrix]:
        """The k-independent ``K_d`` with ``K(k∥) = sum_d exp(i pi k∥.d) K_d``, one per row of ``offsets_a``."""
        choice("gauge", gauge, ("real", "physical"))
        return [self._csr(t.reshape(-1)) for t in self._table[gauge]]

"""The CSR sparsity pattern of a finalized slab, built on first use."""
from __future__ import annotations

__all__ = ["LazyPattern"]


class LazyPattern:
    """Mixin: ``indices``, ``indptr``, ``_source`` and ``nnz`` appear when first read.

    The layered solvers work from a slab's block tables alone, so a slab that is only solved
    by them never builds its CSR pattern (at 1e5 layers 0.1 s and 130 MB).  The class defines
    ``_build_pattern()``, which sets the four attributes; ``_table`` marks a finished ``__init__``.
    """

    _PATTERN = ("indices", "indptr", "_source", "nnz")

    def __getattr__(self, name):
        # only reached when ``name`` is not set yet
        if name in LazyPattern._PATTERN and "_table" in self.__dict__:
            self._build_pattern()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!s} object has no attribute {name!r}")

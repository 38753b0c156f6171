"""scipy's modules, imported on first use (a leaf module: imports nothing of the package).

``import scipy.linalg`` costs 60-85 ms and ``scipy.sparse`` another 17 ms of every process's
start-up on this machine, more than numpy itself; a run that never needs them (the sector
engine and the classification of a 1e5-layer slab) should not pay for them.  Modules write
``from .._lazy import scipy_sparse as sp`` and use ``sp.csr_matrix`` as before: the first
attribute access imports the real module.
"""
from __future__ import annotations

import importlib

__all__ = ["LazyModule", "scipy_linalg", "scipy_lapack", "scipy_sparse", "scipy_sparse_linalg"]


class LazyModule:
    """A module imported on first attribute access (then every access is one ``getattr``)."""

    __slots__ = ("_name", "_module")

    def __init__(self, name: str):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_module", None)

    def _load(self):
        module = self._module
        if module is None:
            module = importlib.import_module(self._name)
            object.__setattr__(self, "_module", module)
        return module

    def __getattr__(self, attr: str):
        return getattr(self._load(), attr)

    def __setattr__(self, attr: str, value) -> None:
        raise AttributeError(f"{self._name} is read-only here")

    def __repr__(self) -> str:
        return f"<lazy module {self._name!r} ({'loaded' if self._module is not None else 'not loaded yet'})>"


scipy_linalg = LazyModule("scipy.linalg")
scipy_lapack = LazyModule("scipy.linalg.lapack")
scipy_sparse = LazyModule("scipy.sparse")
scipy_sparse_linalg = LazyModule("scipy.sparse.linalg")

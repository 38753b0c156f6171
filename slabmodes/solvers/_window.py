"""The backend contract and the pieces every backend shares (a leaf module: imports nothing of the package).

* :class:`WindowResult`: what every backend returns, and what a backend's
  :class:`~slabmodes.errors.ConvergenceError` / :class:`~slabmodes.errors.CertificationError`
  carries as ``partial`` (as scipy's ``ArpackNoConvergence`` always carries
  ``.eigenvalues`` / ``.eigenvectors``);
* :class:`ShiftInvert`: the protocol of the factorizations of ``H - sigma I``
  (banded LU, SuperLU, typed cyclic reduction), two hooks in the spirit of
  Kwant's ``SparseSolver``;
* the window-edge rule (:func:`edge_tolerance`, :func:`reconcile`) and the one way
  a singular shift is moved (:func:`moved_shift`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ["WindowResult", "ShiftInvert", "SingularShiftError", "EDGE_RTOL", "edge_tolerance", "reconcile",
           "moved_shift", "SHIFT_STEP_FRACTION", "same_memory"]

#: Eigenvalues within this relative distance of a window edge may fall either side by rounding.
EDGE_RTOL = 1e-11

#: A singular shift moves by this fraction of its scale, alternating sides, growing with the attempt:
#: an irrational-looking fraction so the new shift does not land on another symmetric eigenvalue.
SHIFT_STEP_FRACTION = 0.0137


class SingularShiftError(ArithmeticError):
    """The shifted matrix is singular to working precision at this shift."""


@dataclass(frozen=True)
class WindowResult:
    """Eigenpairs of a mass-scaled ``H y = omega^2 y`` in a window, with their evidence.

    Attributes
    ----------
    omega2 : ndarray, shape=(m,), float64
        Eigenvalues (rad^2/s^2), not necessarily sorted.
    vectors : ndarray, shape=(n, m), float64 (real symmetric H) or complex128 (complex Hermitian H), or None
        Orthonormal eigenvectors ``y`` (None when vectors were not asked for).
    certified_count : int
        Eigenvalues in the window by an inertia count (or LAPACK's exact dense count).
    h_times_y : ndarray, shape=(n, m), or None
        ``H @ y`` computed by the backend as a product (reused for the residuals).
    stats : mapping
        Backend statistics (method, factorizations, timings); read-only.
    residuals : ndarray, shape=(m,), or None
        The relative residuals ``||K x - omega^2 M x|| / (||K||_1 ||x||)`` of the physical pairs,
        when the backend computed them from its own products where they live (the sector
        engine, inside the sectors); then ``h_times_y`` may be None.
    """

    omega2: NDArray[np.float64]
    vectors: NDArray[np.float64] | None
    certified_count: int
    h_times_y: NDArray[np.float64] | None = None
    stats: Mapping = field(default_factory=dict)
    residuals: NDArray[np.float64] | None = None

    def __post_init__(self):
        object.__setattr__(self, "omega2", np.asarray(self.omega2, dtype=float))
        object.__setattr__(self, "certified_count", int(self.certified_count))
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))
        if self.vectors is not None and self.vectors.shape[1] != len(self.omega2):
            raise ValueError(f"{self.vectors.shape[1]} vectors for {len(self.omega2)} eigenvalues")

    def __len__(self) -> int:
        return len(self.omega2)

    @classmethod
    def empty(cls, n: int, vectors: bool, certified_count: int = 0, stats: Mapping | None = None):
        """No pairs (a window with nothing in it, or nothing converged yet)."""
        return cls(np.zeros(0), np.zeros((n, 0)) if vectors else None, certified_count, None, stats or {})


@runtime_checkable
class ShiftInvert(Protocol):
    """A factorization of ``H - sigma I`` applied as ``(H - sigma I)^-1``.

    ``factor`` raises :class:`SingularShiftError` when the shifted matrix is singular
    to working precision; ``solve`` takes shape=(n,) or (n, r).
    """

    def factor(self, H, sigma: float) -> None:
        ...

    def solve(self, x: NDArray) -> NDArray:
        ...


def same_memory(a: NDArray, b: NDArray) -> bool:
    """Whether two arrays are views of the same buffer with the same layout (scipy re-wraps index arrays)."""
    return (a is b) or (a.shape == b.shape and a.dtype == b.dtype and a.strides == b.strides
                        and a.ctypes.data == b.ctypes.data)


def edge_tolerance(lo: float, hi: float) -> float:
    """Absolute omega^2 tolerance at the window edges: rounding of the inertia count and of the Ritz values."""
    return EDGE_RTOL * max(abs(lo), abs(hi), hi - lo)


def moved_shift(sigma: float, attempt: int, scale: float) -> float:
    """The shift to try after ``attempt`` (0, 1, ...) singular factorizations: ``±(attempt+1)`` steps of
    ``SHIFT_STEP_FRACTION * scale``, alternating sides."""
    return sigma + scale * SHIFT_STEP_FRACTION * (attempt + 1) * (-1) ** attempt


def reconcile(w, v, lo: float, hi: float, count: int):
    """Keep the found pairs in ``(lo, hi]``, deciding pairs on an edge (to rounding) by the certified count.

    Parameters
    ----------
    w : ndarray, shape=(m,)
        Found eigenvalues, possibly a little outside the window.
    v : ndarray, shape=(n, m) or None
    count : int
        Certified count of the window.

    Returns
    -------
    w, v
        The pairs in the window; exactly ``count`` of them when rounding explains the difference.
    """
    tol = edge_tolerance(lo, hi)
    sure = (w > lo + tol) & (w <= hi - tol)
    near_hi = (np.abs(w - hi) <= tol)
    near_lo = (np.abs(w - lo) <= tol) & ~near_hi
    keep = sure.copy()
    missing = count - int(sure.sum())
    # (lo, hi] holds its upper edge: fill from there first, then from the lower edge.
    for near in (near_hi, near_lo):
        idx = np.flatnonzero(near)
        take = idx[:max(min(missing, len(idx)), 0)]
        keep[take] = True
        missing -= len(take)
    if missing < 0 or count < 0:
        keep = (w > lo) & (w <= hi)
    return w[keep], (None if v is None else v[:, keep])

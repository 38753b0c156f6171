"""The backend contract and the pieces every backend shares (a leaf module: imports nothing of the package).

* :class:`WindowResult`: what every backend returns, and what a backend's
  :class:`~slabmodes.errors.ConvergenceError` / :class:`~slabmodes.errors.CertificationError`
  carries as ``partial`` (as scipy's ``ArpackNoConvergence`` always carries
  ``.eigenvalues`` / ``.eigenvectors``);
* :class:`ShiftInvert`: the protocol of the factorizations of ``H - sigma I``
  (banded LU, SuperLU, typed cyclic reduction), two hooks in the spirit of
  Kwant's ``SparseSolver``;
* the window-edge rule (:func:`apply_edge_rule`: every entry point applies it once, and every
  strategy then counts and solves the plain half-open interval it returns; :func:`reconcile`
  settles found pairs within rounding of those edges by the certified count;
  :func:`certify`: the number of pairs returned is the certified count, or
  :class:`~slabmodes.errors.CertificationError`) and the one way a singular shift is moved
  (:func:`moved_shift`, for slabs and boxes alike).

Imports only :mod:`slabmodes.errors` (the package's lowest layer), so any solver, the finite-box
solvers included, can use the rule without an import circle.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..errors import CertificationError

__all__ = ["WindowResult", "ShiftInvert", "SingularShiftError", "EDGE_RTOL", "edge_tolerance", "apply_edge_rule",
           "in_window", "reconcile", "certify", "moved_shift", "SHIFT_STEP_FRACTION", "same_memory"]

#: The edge rule: an eigenvalue within this relative distance of a window edge counts as on it (inside
#: at ``f_max``, outside at ``f_min``, a degenerate cluster whole).  Computed eigenvalues and inertia
#: counts are accurate to a few ``eps * ||H||`` (``||H||`` at most about 4x the gap windows' omega^2),
#: so 1e-11 is far above rounding and far below any physical splitting the slabs show.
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


def apply_edge_rule(window_omega2):
    """The edge rule as the interval every strategy counts and solves: ``(lo + tol, hi + tol]``.

    ``tol`` is :func:`edge_tolerance`.  An eigenvalue on the upper edge (to within ``tol``) is then
    clearly inside, one on the lower edge clearly outside, and a degenerate cluster sitting on an edge
    (split by rounding only) falls whole on one side, whatever the CPU's rounding: the counts at
    these edges are far from every eigenvalue that sat on the original ones.  Applied once, where a
    window enters the solvers (:func:`~slabmodes.solvers.solve`, ``solve_matrix``, the batches,
    the distributed and finite-box solvers); a strategy given the result solves ``(a, b]`` exactly.

    Parameters
    ----------
    window_omega2 : (float, float) or None
        The user's window ``(lo, hi]`` in omega^2.

    Returns
    -------
    (float, float) or None
    """
    if window_omega2 is None:
        return None
    lo, hi = map(float, window_omega2)
    tol = edge_tolerance(lo, hi)
    return lo + tol, hi + tol


def in_window(w: NDArray, window_omega2) -> NDArray[np.bool_]:
    """Which eigenvalues the edge rule puts in the user's window ``(lo, hi]``, shape=w.shape."""
    a, b = apply_edge_rule(window_omega2)
    w = np.asarray(w, dtype=float)
    return (w > a) & (w <= b)


def certify(result: "WindowResult", backend: str) -> "WindowResult":
    """``result`` unchanged when it holds exactly ``certified_count`` pairs; else CertificationError.

    The error carries ``result`` as ``partial`` (the pairs found, the count that certifies them).
    """
    if len(result) != result.certified_count:
        raise CertificationError(f"{backend} backend returned {len(result)} modes for a window whose certified "
                                 f"count is {result.certified_count}", found=len(result),
                                 expected=result.certified_count, partial=result)
    return result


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

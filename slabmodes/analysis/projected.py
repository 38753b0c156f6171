"""Bulk bands projected on the (001) surface: band ranges over k_z, refined edges, gaps.

Layers sit ``a/2`` apart, so at fixed k∥ the bulk is a 1-D chain of layers with
period ``4 pi/a`` in k_z:

    D(k∥, k_z) = D0(k∥) + T(k∥) exp(i k_z a/2) + T(k∥)^H exp(-i k_z a/2),

with ``D0`` the slab's interior diagonal block and ``T`` its upward coupling
(checked against :func:`bulk_dynamical_matrix` in the tests).  The projection of
band j is the interval ``[min_kz f_j, max_kz f_j]``; edges are located on a grid
and refined by bounded Brent minimisation of each band (they may sit at a kink
where two bands touch: Brent's golden-section steps still converge there).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array, integer, real_number
from ..errors import ParameterError
from ..units import omega2_to_hz

__all__ = ["KZ_PERIOD_PI_OVER_A", "ProjectedGap", "ProjectedBands", "projected_bands", "projected_band_ranges",
           "gap_of"]

#: Period of the bulk bands along k_z in units of pi/a (one layer, a/2).
KZ_PERIOD_PI_OVER_A = 4.0


@dataclass(frozen=True)
class ProjectedGap:
    """A frequency interval with no bulk state at this k∥.

    Attributes
    ----------
    lower_hz, upper_hz : float
        Edges (``upper_hz = inf`` above the top band; ``lower_hz = 0`` below the lowest).
    bands_below : int
        Bulk bands entirely below the gap (0 ... 6): the band group whose Zak phase
        decides whether the gap hosts topological surface states.
    """

    lower_hz: float
    upper_hz: float
    bands_below: int

    @property
    def width_hz(self) -> float:
        return self.upper_hz - self.lower_hz

    def contains(self, frequency_hz: ArrayLike) -> NDArray[np.bool_]:
        f = np.asarray(frequency_hz, dtype=float)
        return (f > self.lower_hz) & (f < self.upper_hz)


@dataclass(frozen=True)
class ProjectedBands:
    """The six bulk bands over k_z at one k∥ and their projection.

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(2,)
    kz_pi_over_a : ndarray, shape=(n_kz,)
        Sample grid over one period ``[0, 4)``.
    frequencies_hz : ndarray, shape=(n_kz, 6)
        Bulk bands on that grid, ascending per row.
    band_min_hz, band_max_hz : ndarray, shape=(6,)
        Refined extremes of each band over k_z (relative accuracy ~1e-10, far below 1e-6).
    band_min_kz, band_max_kz : ndarray, shape=(6,)
        Where they occur, pi/a.
    gaps : tuple of ProjectedGap
        Ascending; the first is ``[0, band_min[0])``, the last ``(band_max[5], inf)``.
    """

    k_pi_over_a: NDArray[np.float64]
    kz_pi_over_a: NDArray[np.float64]
    frequencies_hz: NDArray[np.float64]
    band_min_hz: NDArray[np.float64]
    band_max_hz: NDArray[np.float64]
    band_min_kz: NDArray[np.float64]
    band_max_kz: NDArray[np.float64]
    gaps: tuple

    def gap_index(self, frequency_hz: ArrayLike) -> NDArray[np.int64]:
        """Index into :attr:`gaps` of each frequency, -1 where it lies on a bulk band, shape of input."""
        return gap_of(self.gaps, frequency_hz)


def gap_of(gaps, frequency_hz: ArrayLike) -> NDArray[np.int64]:
    """Index of the gap (strictly) containing each frequency, -1 if none; shape of ``frequency_hz``."""
    f = np.asarray(frequency_hz, dtype=float)
    out = np.full(f.shape, -1, dtype=np.int64)
    for i, g in enumerate(gaps):
        out[g.contains(f)] = i
    return out


def _bulk_frequencies(model, k_par: NDArray, kz: NDArray) -> NDArray:
    from ..assembly import bulk_dynamical_matrix

    k = np.column_stack([np.broadcast_to(k_par[0], kz.shape), np.broadcast_to(k_par[1], kz.shape), kz])
    return omega2_to_hz(np.linalg.eigvalsh(bulk_dynamical_matrix(model, k)))


def _refine(model, k_par, kz, f, band, sign, step):
    """Extreme of ``sign * f_band`` near every local extreme of the grid, the best one kept."""
    g = sign * f[:, band]
    local = np.flatnonzero((g <= np.roll(g, 1)) & (g <= np.roll(g, -1)))
    # Only candidates that could still beat the best grid value after refinement.
    spread = np.abs(np.diff(g, append=g[:1])).max()
    local = local[g[local] <= g.min() + spread]
    best_kz, best = kz[np.argmin(g)], g.min()
    from scipy.optimize import minimize_scalar  # imported here: it is 0.1 s of every start-up

    for i in local:
        res = minimize_scalar(lambda x: sign * _bulk_frequencies(model, k_par, np.array([x]))[0, band],
                              bounds=(kz[i] - step, kz[i] + step), method="bounded",
                              options={"xatol": 1e-11})
        if res.fun < best:
            best_kz, best = res.x, res.fun
    return best_kz % KZ_PERIOD_PI_OVER_A, sign * best


def projected_bands(model, k_pi_over_a: ArrayLike, *, n_kz: int = 256, gap_rtol: float = 1e-6) -> ProjectedBands:
    """Bulk bands over k_z in ``[0, 4 pi/a)`` at one k∥, with refined edges and the gaps.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
    n_kz : int
        Grid over one period (default 256); edges are refined off the grid.
    gap_rtol : float
        Intervals narrower than ``gap_rtol`` times their upper edge are not reported as gaps
        (default 1e-6, the accuracy promised for edges: where two bands touch at a kink the
        refined edges can disagree by ~1e-9 relative, which must not open a fake gap).

    Returns
    -------
    ProjectedBands
    """
    k = finite_array("k∥", k_pi_over_a, (2,))
    if k.ndim != 1:
        raise ParameterError(f"k∥ must be one point (kx, ky), got shape {k.shape}")
    n_kz = integer("n_kz", n_kz, minimum=8)
    gap_rtol = real_number("gap_rtol", gap_rtol, nonnegative=True)
    kz = np.arange(n_kz) * (KZ_PERIOD_PI_OVER_A / n_kz)
    f = _bulk_frequencies(model, k, kz)
    step = KZ_PERIOD_PI_OVER_A / n_kz
    lo = np.array([_refine(model, k, kz, f, j, +1.0, step) for j in range(6)])
    hi = np.array([_refine(model, k, kz, f, j, -1.0, step) for j in range(6)])
    band_min, band_max = lo[:, 1], hi[:, 1]
    gaps = [ProjectedGap(0.0, float(band_min[0]), 0)]
    for j in range(5):
        if band_min[j + 1] - band_max[j] > gap_rtol * band_min[j + 1]:
            gaps.append(ProjectedGap(float(band_max[j]), float(band_min[j + 1]), j + 1))
    gaps.append(ProjectedGap(float(band_max[5]), np.inf, 6))
    return ProjectedBands(k_pi_over_a=k, kz_pi_over_a=kz, frequencies_hz=f, band_min_hz=band_min,
                          band_max_hz=band_max, band_min_kz=lo[:, 0], band_max_kz=hi[:, 0], gaps=tuple(gaps))


def projected_band_ranges(model, k_pi_over_a: ArrayLike, *, n_kz: int = 128) -> tuple[NDArray, NDArray]:
    """Grid-sampled band ranges at many k∥ (for shading maps; use :func:`projected_bands` for edges).

    Parameters
    ----------
    k_pi_over_a : array_like, shape=(n_k, 2)

    Returns
    -------
    band_min_hz, band_max_hz : ndarray, shape=(n_k, 6)
    """
    k = np.atleast_2d(finite_array("k∥", k_pi_over_a, (2,)))
    n_kz = integer("n_kz", n_kz, minimum=8)
    kz = np.arange(n_kz) * (KZ_PERIOD_PI_OVER_A / n_kz)
    from ..assembly import bulk_dynamical_matrix

    kk = np.concatenate([np.repeat(k, n_kz, axis=0), np.tile(kz, len(k))[:, None]], axis=1)
    f = omega2_to_hz(np.linalg.eigvalsh(bulk_dynamical_matrix(model, kk))).reshape(len(k), n_kz, 6)
    return f.min(axis=1), f.max(axis=1)

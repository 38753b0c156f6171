"""Degeneracies of a band pair on straight segments (high-symmetry lines), refined (private).

On a high-symmetry line the two bands of a crossing carry different
irreducible representations and do not couple, so the signed two-band
difference of :func:`_core.crossing_on_rays` changes sign there: Newton on
it, with bounded minimisation of the gap as the fallback.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...units import KHZ
from . import _core as core

#: Newton on a segment: frame reference 0.01 pi/a off the start, steps of at most 0.02 of the
#: segment, the root within the segment (to 1e-9) and within 0.2 of the start; otherwise bounded
#: minimisation over +-0.05 of the segment, to 1e-13.
_SEGMENT_REFERENCE, _SEGMENT_STEP, _SEGMENT_END_TOL, _SEGMENT_REACH = 0.01, 0.02, 1e-9, 0.2
_FALLBACK_WIDTH, _FALLBACK_XTOL = 0.05, 1e-13


def _refine_on_segment(model, start, end, t0, dt, lower_band) -> tuple[NDArray, float, float]:
    """Fallback: the degeneracy of bands n, n+1 on a segment near t0 by bounded minimisation of the gap."""
    from scipy.optimize import minimize_scalar

    d = end - start

    def gap(t):
        return float(core.relative_gap(model, (start + t * d)[None], np.array([lower_band]))[0][0])

    res = minimize_scalar(gap, bounds=(max(0.0, t0 - dt), min(1.0, t0 + dt)), method="bounded",
                          options={"xatol": _FALLBACK_XTOL})
    k = start + res.x * d
    g, f = core.relative_gap(model, k[None], np.array([lower_band]))
    return k, float(g[0]), float(f[0]) / KHZ


def refine_on_segments(model, start: NDArray, end: NDArray, t0: NDArray, lower_band: NDArray):
    """Crossings of bands n, n+1 on segments (batched Newton on the signed two-band difference).

    On a high-symmetry line the two bands carry different irreducible
    representations and do not couple, so the signed difference of
    :func:`_core.crossing_on_rays` applies.  Points where Newton does not
    converge inside the segment fall back to bounded minimisation.

    Returns
    -------
    k : ndarray, shape=(n, 3)
    gap : ndarray, shape=(n,)
    frequency_khz : ndarray, shape=(n,)
    """
    if not len(start):
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    d = end - start
    t, k, ok = core.crossing_on_rays(model, start, d, t0, lower_band,
                                     reference_offset=_SEGMENT_REFERENCE / np.linalg.norm(d, axis=1),
                                     max_step=_SEGMENT_STEP)
    ok &= (t >= -_SEGMENT_END_TOL) & (t <= 1 + _SEGMENT_END_TOL) & (np.abs(t - t0) < _SEGMENT_REACH)
    gap, f = core.relative_gap(model, k, lower_band)
    f = f / KHZ
    for i in np.flatnonzero(~ok):
        k[i], gap[i], f[i] = _refine_on_segment(model, start[i], end[i], t0[i], _FALLBACK_WIDTH, int(lower_band[i]))
    return k, gap, f

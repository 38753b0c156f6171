"""Nodal sheets: where a degenerate pair does not couple, and a degeneracy is a surface (private).

The one place that decides "sheet or line" for the finder (face sections,
census, ring classification, off-plane seeds).  It used to be numerical:
the first-order coupling of the pair, ``sigma_2 / sigma_1`` of the Jacobian of
the two-band ``(dz, dx)``.  Since the closed form of the sheets is known
(:mod:`slabmodes.analysis.sheets`: bands 2j-1, 2j touch on a sheet where
``mu_j(k) = 0``, at ``f*(k)``), :func:`on_sheet` uses it; the coupling ratio
stays for diagnostics.  Measured before the swap, on the 3,233 ring points of
the default search, the two tests agreed at every point.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..sheets import sheet_frequency_hz
from ._core import dynamical, dynamical_gradient, pair_frames

#: sigma_2 / sigma_1 of the (dz, dx) Jacobian below which a degenerate pair is decoupled to first
#: order (a nodal *sheet*).  Measured: 1e-13 to 1e-9 on sheets (finite-difference noise of dD/dk),
#: 1e-2 to 0.9 on isolated lines.
SHEET_RATIO = 1e-6
#: A degenerate point of a pair 2j-1, 2j this close (relative) to the sheet frequency f*(k) is on the
#: sheet: the points come from a refinement to ~1e-9 in frequency, the next pair is >1e-3 away.
SHEET_FREQUENCY_RTOL = 1e-6
#: Guard of the ratio at a point where the whole Jacobian vanishes (then sigma_2 = 0 as well).
_TINY = 1e-300


def coupling_ratio(model, k: NDArray, lower_band: NDArray) -> NDArray:
    """How strongly a degenerate pair couples to first order: ``sigma_2 / sigma_1`` of d(dz, dx)/dk.

    At an isolated (PT or mirror) nodal line both rows of the 2x3 Jacobian of
    ``(dz, dx)`` are independent (ratio of order 0.01-1).  When the two bands
    do not couple at all, ``dx`` stays zero and the degeneracy set
    ``dz = 0`` is a *surface* (nodal sheet): ratio ~ 1e-10.  The ratio is
    independent of the arbitrary rotation eigh picks inside the pair (that
    rotation only rotates ``(dz, dx)``).

    Parameters
    ----------
    k : ndarray, shape=(n, 3)
        Degenerate points.
    lower_band : ndarray of int, shape=(n,)
        0-based.

    Returns
    -------
    ndarray, shape=(n,)
    """
    k = np.atleast_2d(k)
    lower_band = np.broadcast_to(np.asarray(lower_band, dtype=int), (len(k),))
    _, frame = pair_frames(dynamical(model, k), lower_band)
    dh = np.einsum("nia,nmij,njb->nmab", frame, dynamical_gradient(model, k), frame)  # (n, 3, 2, 2)
    jac = np.stack([0.5 * (dh[:, :, 0, 0] - dh[:, :, 1, 1]), dh[:, :, 0, 1]], axis=1)  # (n, 2, 3)
    sv = np.linalg.svd(jac, compute_uv=False)
    return sv[:, 1] / np.maximum(sv[:, 0], _TINY)


def on_sheet(model, k: NDArray, lower_band: NDArray) -> NDArray:
    """Whether each degenerate point of bands n, n+1 (0-based) lies on a nodal sheet, shape=(n,) bool.

    The closed form (:mod:`slabmodes.analysis.sheets`, docs/model.md §9): only the pairs 2j-1, 2j
    (1-based; ``n`` even) can meet on a sheet, and they do where the pair sits at the sheet
    frequency ``f*(k)``; a degenerate point of such a pair within ``SHEET_FREQUENCY_RTOL`` of
    ``f*`` is on the sheet.  (The first-order coupling test, :func:`coupling_ratio`, agreed with
    this at every ring point of the default search.)
    """
    k = np.atleast_2d(np.asarray(k, dtype=float))
    lower_band = np.broadcast_to(np.asarray(lower_band, dtype=int), (len(k),))
    lam = np.linalg.eigvalsh(dynamical(model, k))
    f = np.sqrt(np.abs(lam[np.arange(len(k)), lower_band])) / (2 * np.pi)
    f_star = np.atleast_1d(sheet_frequency_hz(model, k))
    return (lower_band % 2 == 0) & (np.abs(f - f_star) <= SHEET_FREQUENCY_RTOL * f)


def decoupled(singular_values: NDArray) -> bool:
    """The same test on the singular values (sigma_1 >= sigma_2) of one point's (dz, dx) Jacobian."""
    return bool(singular_values[1] < SHEET_RATIO * singular_values[0])


def kind_of(model, k: NDArray, lower_band: NDArray) -> tuple[str, float]:
    """``("line" | "sheet section" | "mixed", share of sheet points)`` of a curve of degenerate points."""
    fraction = float(np.mean(on_sheet(model, k, lower_band)))
    return ("line" if fraction == 0.0 else ("sheet section" if fraction == 1.0 else "mixed")), fraction

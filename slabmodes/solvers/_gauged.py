"""A complex slab seen in a per-DOF gauge that makes it real at one k∥ (the (111) slab on its mirror line).

The (111) slab is complex Hermitian in every per-bead gauge at a general k∥, but on the line
k_y = 0 the mirror x -> -x with time reversal makes ``U^H H U`` real for a fixed diagonal ``U``
(``FinalizedCutSlab.real_gauge(k)``, docs/model.md §5b).  There the real paths apply, the compiled
sector engine included; the eigenvectors map back as ``y = U y'``.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from numpy.typing import NDArray

from .._lazy import scipy_sparse as sp

__all__ = ["RealGaugeView", "real_gauge_view", "IMAG_RTOL"]

#: The gauged matrix counts as real when its imaginary parts are below this times its largest entry.
IMAG_RTOL = 1e-13


class RealGaugeView:
    """``slab`` with ``mass_scaled`` and ``layer_blocks`` in the gauge ``U = diag(u)`` (real, float64).

    Parameters
    ----------
    slab : finalized slab with complex ``mass_scaled``
    u : ndarray, shape=(n_dof,), complex, |u| = 1, repeating every block row of ``layer_blocks``
    """

    def __init__(self, slab, u: NDArray):
        self._slab = slab
        self._u = u
        for name in ("description", "n_layers", "n_dof", "top", "bottom", "model", "mass_diagonal", "dof_layer",
                     "dof_component", "surface"):
            if hasattr(slab, name):
                setattr(self, name, getattr(slab, name))
        self.gauge = np.asarray(slab.gauge) * u
        self.is_complex = False

    def mass_scaled(self, k) -> sp.csr_matrix:
        H = self._slab.mass_scaled(k)
        rows = np.repeat(np.arange(H.shape[0]), np.diff(H.indptr))
        data = np.conj(self._u[rows]) * H.data * self._u[H.indices]
        return sp.csr_matrix((data.real.copy(), H.indices, H.indptr), shape=H.shape)

    def layer_blocks(self, k, **kwargs):
        lb = self._slab.layer_blocks(k, **kwargs)
        b = lb.diagonal.shape[-1]
        g = self._u[:b]
        diagonal = (np.conj(g)[:, None] * lb.diagonal * g[None, :]).real
        upper = (np.conj(g)[:, None] * lb.upper * g[None, :]).real
        fields = {name: getattr(lb, name) for name in ("layer_type", "link_type", "padding", "scale")
                  if hasattr(lb, name)}
        return SimpleNamespace(diagonal=diagonal, upper=upper, **fields)


def real_gauge_view(slab, k: NDArray):
    """The slab in a gauge that makes it real at ``k``, or None (real already, or no such gauge here).

    Checked, not trusted: the gauged layer blocks must be real to ``IMAG_RTOL`` and the gauge must
    repeat every block row.
    """
    if not getattr(slab, "is_complex", False) or not hasattr(slab, "real_gauge"):
        return None
    u = slab.real_gauge(k)
    if u is None:
        return None
    u = np.asarray(u, dtype=complex)
    lb = slab.layer_blocks(np.asarray(k, dtype=float)[None, :])
    b = lb.diagonal.shape[-1]
    if u.size % b and u.size + getattr(lb, "padding", 0) != len(lb.layer_type) * b:
        return None
    n_rows = -(-u.size // b)
    padded = np.concatenate([u, np.ones(n_rows * b - u.size, dtype=complex)])
    if not np.allclose(padded.reshape(n_rows, b), padded[:b][None, :], rtol=0.0, atol=1e-15):
        return None
    g = u[:b]
    scale = getattr(lb, "scale", None)
    scale = float(np.max(scale)) if scale is not None else float(np.abs(lb.diagonal).max(initial=0.0))
    for table in (lb.diagonal, lb.upper):
        gauged = np.conj(g)[:, None] * table * g[None, :]
        if np.abs(gauged.imag).max(initial=0.0) > IMAG_RTOL * max(scale, 1e-300):
            return None
    return RealGaugeView(slab, u)

"""The bulk crystal under a surface cut at fixed k∥: a chain of layers with one bead each (private).

A bond d couples layer l to layer l + m (m = round(d.n / h)) with the phase
``exp(i pi k∥.d∥)``, so the bulk Bloch matrix at ``k = k∥ + kappa n`` is

    D(k∥, kappa) = sum_m B_m(k∥) exp(i pi kappa h m),   m = -J..J,

with the interior layer couplings ``B_m`` of :func:`slabmodes.assembly.cut.layer_couplings`
(docs/model.md §10.1).  Every layer holds one bead, and the in-plane shift from one
layer to the next is carried by the in-plane part of the bond phases, so the stacking
period of this description is one layer: ``kappa`` has period ``2 / h`` pi/a (4 for
(001), 4 sqrt 2 for (110), 2 sqrt 3 for (111)), and ``D`` is exactly periodic (bond
vectors, the bead is the origin).  Inversion x time reversal makes ``U^H D U`` real
with the bulk gauge ``U = diag(i, i, i, 1, 1, 1)`` in every frame (a rotation acts
on u and w alike and commutes with U).

For (001) the matrices come from :func:`slabmodes.assembly.bulk.bulk_dynamical_matrix`
with ``k_z = kappa``, exactly as before the cuts existed (the frame is the cubic one),
so (001) numbers are unchanged to the last bit; the B_m route agrees to rounding (tested).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array, k_parallel
from ..lattice.cuts import SurfaceCut, surface_cut
from ..units import omega2_to_hz

__all__ = ["BulkChain", "bulk_chain", "normal_period_pi_over_a", "chain_matrices"]


def normal_period_pi_over_a(surface) -> float:
    """Period of the bulk bands along the cut's normal, ``2 / (h/a)`` pi/a (one layer)."""
    return 2.0 / surface_cut(surface).spacing_a


def _real_gauge(B: NDArray) -> NDArray:
    from ..assembly.bulk import BULK_GAUGE

    return np.conj(BULK_GAUGE)[:, None] * B * BULK_GAUGE[None, :]


def chain_matrices(model, surface, k_pi_over_a: ArrayLike, kz_pi_over_a: ArrayLike) -> NDArray[np.float64]:
    """Real-gauge mass-scaled ``D(k∥, kappa)`` for every k∥ and every kappa, shape=(n_k, n_kz, 6, 6).

    Parameters
    ----------
    model : GranularModel
    surface : str or SurfaceCut
    k_pi_over_a : array_like, shape=(n_k, 2) or (2,)
    kz_pi_over_a : array_like, shape=(n_kz,)
        Wavevector along the normal, pi/a.
    """
    cut = surface_cut(surface)
    k = np.atleast_2d(finite_array("k∥", k_pi_over_a, (2,)))
    kz = np.atleast_1d(np.asarray(kz_pi_over_a, dtype=float))
    if cut.name == "001":
        from ..assembly import bulk_dynamical_matrix

        kk = np.concatenate([np.repeat(k, kz.size, axis=0), np.tile(kz, len(k))[:, None]], axis=1)
        return bulk_dynamical_matrix(model, kk).reshape(len(k), kz.size, 6, 6)
    from ..assembly.cut import layer_couplings

    J = cut.max_jump
    B = _real_gauge(layer_couplings(model, cut, k))  # (n_k, 2J+1, 6, 6)
    phase = np.exp(1j * np.pi * cut.spacing_a * kz[:, None] * np.arange(-J, J + 1)[None, :])  # (n_kz, 2J+1)
    return np.einsum("qm,kmij->kqij", phase, B).real  # imaginary part is rounding (tested)


@dataclass(frozen=True, eq=False)
class BulkChain:
    """The bulk along the normal of one cut at one k∥: ``D(kappa)`` cheaply for any kappa.

    Attributes
    ----------
    model : GranularModel
    cut : SurfaceCut
    k_pi_over_a : ndarray, shape=(2,)
    couplings : ndarray, shape=(2J+1, 6, 6) or None
        Real-gauge ``B_m`` (complex128; None for (001), which uses the bulk assembly directly).
    """

    model: object
    cut: SurfaceCut
    k_pi_over_a: NDArray[np.float64]
    couplings: NDArray | None

    @property
    def period_pi_over_a(self) -> float:
        """Period of kappa, pi/a."""
        return 2.0 / self.cut.spacing_a

    def matrices(self, kz_pi_over_a: ArrayLike, projector: NDArray | None = None) -> NDArray[np.float64]:
        """Real symmetric mass-scaled ``D(kappa)``, shape=(n_kz, 6, 6) (or (n_kz, m, m) projected on ``S``)."""
        kz = np.atleast_1d(np.asarray(kz_pi_over_a, dtype=float))
        if self.couplings is None:
            from ..assembly import bulk_dynamical_matrix

            k = np.column_stack([np.broadcast_to(self.k_pi_over_a[0], kz.shape),
                                 np.broadcast_to(self.k_pi_over_a[1], kz.shape), kz])
            D = bulk_dynamical_matrix(self.model, k)
        else:
            J = self.cut.max_jump
            phase = np.exp(1j * np.pi * self.cut.spacing_a * kz[:, None] * np.arange(-J, J + 1)[None, :])
            D = np.einsum("qm,mij->qij", phase, self.couplings).real
        if projector is not None:  # S^T D S: one mirror sector (the mirror commutes with the gauge)
            D = np.einsum("ia,kij,jb->kab", projector, D, projector)
        return D

    def frequencies(self, kz_pi_over_a: ArrayLike, projector: NDArray | None = None) -> NDArray[np.float64]:
        """Bulk bands at every kappa, Hz, ascending, shape=(n_kz, n_bands)."""
        return omega2_to_hz(np.linalg.eigvalsh(self.matrices(kz_pi_over_a, projector)))


def bulk_chain(model, k_pi_over_a: ArrayLike, surface="001") -> BulkChain:
    """The :class:`BulkChain` of ``surface`` at one k∥ (shape=(2,), pi/a)."""
    cut = surface_cut(surface)
    k = k_parallel(k_pi_over_a)
    couplings = None
    if cut.name != "001":
        from ..assembly.cut import layer_couplings

        couplings = _real_gauge(layer_couplings(model, cut, k)[0])
    return BulkChain(model=model, cut=cut, k_pi_over_a=k, couplings=couplings)

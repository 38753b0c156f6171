"""Zak (Berry) phase along the surface normal of the bulk band groups, by a discrete Wilson loop.

At fixed k∥ the bulk under a cut is a chain of layers, one bead each, with period
``2/(h/a)`` pi/a along the normal (``4 pi/a`` in k_z for (001); :mod:`._chain`).  In the
bulk real gauge ``U = diag(i, i, i, 1, 1, 1)`` (inversion x time reversal,
docs/model.md §7; it holds in every frame) the mass-scaled ``D`` is real symmetric,
its eigenvectors are real and the Wilson loop of the lowest ``n`` bands,

    W = prod_j U_j^T U_{j+1},   U_j = eigenvectors of bands 0..n-1 at kappa_j,  U_M = U_0,

has ``det W = +-1``: the Zak phase is quantised to 0 or pi.  Closing the loop with
the same matrix at both ends of the period is exact because the chain uses bond
vectors (the bead is the origin) and ``D`` is exactly periodic.

The origin matters (docs/model.md §10.2): measured from the bead the phase
differs by ``n pi`` from the one measured from the termination plane, half a layer
(``h/2``) outside the surface layer, because shifting the origin by ``dz`` adds
``n G dz = n (2 pi/h)(h/2)``, for every cut.  The termination-plane value is the
one that predicts surface states; it is the default.

The loop is sampled adaptively: an interval whose overlap matrix has a singular
value below ``min_overlap`` is bisected, so avoided crossings with tiny gaps are
resolved; if the direct gap between bands n-1 and n closes somewhere along k_z
(an interval shrinks below ``kz_tol`` without the overlap recovering, or the
sampled gap falls below ``gap_rtol``), the phase of that group is undefined and
reported as ``None``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, integer, k_parallel, real_number
from ..errors import ParameterError

__all__ = ["ZAK_ORIGINS", "ZakPhases", "zak_phases", "zak_phase"]

ZAK_ORIGINS = ("termination", "bead")


@dataclass(frozen=True)
class ZakPhases:
    """Zak phases of the groups of the lowest n bulk bands, n = 0 ... 6, at one k∥.

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(2,)
    phase_pi : tuple of (float or None), length 7
        Zak phase of bands 0..n-1 in units of pi (0.0 or 1.0), None where the gap above
        band n-1 closes along k_z.  n = 0 (no band) and n = 6 (all bands) are 0 by
        definition at the bead; from the termination plane n = 6 gives 6 pi = 0.
    min_direct_gap_hz : ndarray, shape=(7,)
        Smallest sampled ``f_n - f_{n-1}`` along k_z (inf for n = 0 and 6).
    origin : str
        ``"termination"`` (midway between layers, default) or ``"bead"``.
    n_kz : int
        Points of the final adaptive loop.
    surface : str
        The cut whose normal the loop runs along.
    """

    k_pi_over_a: NDArray[np.float64]
    phase_pi: tuple
    min_direct_gap_hz: NDArray[np.float64]
    origin: str
    n_kz: int
    surface: str = "001"

    def below(self, bands_below: int):
        """Zak phase (units of pi, or None) of the group under a gap with ``bands_below`` bands under it."""
        return self.phase_pi[integer("bands_below", bands_below, minimum=0)]


def _eig(chain, kz, projector=None):
    w, v = np.linalg.eigh(chain.matrices(kz, projector))
    return w, v


def zak_phases(model, k_pi_over_a: ArrayLike, *, origin: str = "termination", n_kz: int = 128,
               min_overlap: float = 0.9, kz_tol: float = 1e-7, gap_rtol: float = 1e-7,
               max_points: int = 200_000, sector: str | None = None, surface="001") -> ZakPhases:
    """Zak phases along k_z of every group of lowest bands at one k∥ (module docstring).

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
    origin : {"termination", "bead"}
        Where positions are measured from (default the termination plane, docs/model.md §10.2).
    n_kz : int
        Initial uniform loop (default 128), refined adaptively.
    min_overlap : float
        Smallest singular value of ``U_j^T U_{j+1}`` accepted without bisecting (default 0.9).
    kz_tol : float
        Intervals are not bisected below this width (pi/a); a group still failing
        there has its gap closed (default 1e-7).
    gap_rtol : float
        A sampled direct gap below ``gap_rtol`` times the frequency counts as closed (default 1e-7).
    max_points : int
        Safety bound on the adaptive loop.
    sector : {None, "even", "odd"}
        On a mirror line (:mod:`.sectors`): the three bands of that mirror sector only;
        ``phase_pi`` then has 4 entries (groups of 0 ... 3 bands).  The phases of the two
        sectors add up (mod 2) to the phase of the full group where both are defined.  Every cut.
    surface : {"001", "110", "111"}
        The cut: the loop runs along its normal over one period ``2 / (h/a)`` pi/a (one layer),
        and the termination plane lies h/2 outside the surface layer (default "001").

    Returns
    -------
    ZakPhases
    """
    choice("origin", origin, ZAK_ORIGINS)
    k = k_parallel(k_pi_over_a)
    n_kz = integer("n_kz", n_kz, minimum=8)
    min_overlap = real_number("min_overlap", min_overlap, positive=True)
    kz_tol = real_number("kz_tol", kz_tol, positive=True)
    gap_rtol = real_number("gap_rtol", gap_rtol, nonnegative=True)
    from ._chain import bulk_chain

    chain = bulk_chain(model, k, surface)
    period = chain.period_pi_over_a
    projector = None
    if sector is not None:
        from .sectors import sector_line

        projector = sector_line(k, sector, surface).bases[sector]
    kz = np.arange(n_kz) * (period / n_kz)
    w, v = _eig(chain, kz, projector)
    n_bands = w.shape[1]
    groups = np.arange(1, n_bands)
    from ..units import omega2_to_hz

    def touching(w):
        # Groups whose direct gap closes on a sampled point (at Γ̄ the bands meet exactly at
        # k_z = 0: the triple zero and rotational modes): undefined at once, not refined for ever.
        f = omega2_to_hz(w)
        return (f[:, 1:] - f[:, :-1]).min(axis=0) < gap_rtol * np.abs(f).max()

    def smallest(overlap):
        # Smallest singular value of each group's leading n x n block, per interval.
        return np.stack([np.linalg.svd(overlap[:, :n, :n], compute_uv=False)[:, -1] for n in groups], axis=1)

    closed = touching(w)
    nxt = np.roll(np.arange(len(kz)), -1)
    overlap = np.einsum("kia,kib->kab", v, v[nxt])  # (n_kz, 6, 6), U_j^T U_{j+1}
    smin = smallest(overlap)
    while True:
        width = np.diff(np.append(kz, period))
        bad = (smin < min_overlap) & ~closed[None, :]
        closed |= np.any(bad & (width[:, None] < kz_tol), axis=0)
        refine = np.any(bad & ~closed[None, :], axis=1)
        if not refine.any() or len(kz) > max_points:
            closed |= np.any((smin < min_overlap), axis=0) & (len(kz) > max_points)
            break
        mid = kz[refine] + 0.5 * width[refine]
        w_mid, v_mid = _eig(chain, mid, projector)
        closed |= touching(w_mid)
        # Only the split intervals have new overlaps (j -> mid, mid -> j + 1); the others keep theirs.
        split = np.flatnonzero(refine)
        into = np.einsum("kia,kib->kab", v[split], v_mid)
        out_of = np.einsum("kia,kib->kab", v_mid, v[np.roll(np.arange(len(kz)), -1)[split]])
        overlap[split], smin[split] = into, smallest(into)
        order = np.argsort(np.concatenate([kz, mid]))
        kz = np.concatenate([kz, mid])[order]
        w = np.concatenate([w, w_mid])[order]
        v = np.concatenate([v, v_mid])[order]
        overlap = np.concatenate([overlap, out_of])[order]
        smin = np.concatenate([smin, smallest(out_of)])[order]
    f = omega2_to_hz(w)
    gap = np.concatenate([[np.inf], (f[:, 1:] - f[:, :-1]).min(axis=0), [np.inf]])
    closed |= gap[1:n_bands] < gap_rtol * np.abs(f).max()
    phases = [0.0]
    for i, n in enumerate(groups):
        if closed[i]:
            phases.append(None)
            continue
        # Sign of det W from the signs of the per-step determinants (each ~+-1 after refinement).
        sign = np.prod(np.sign(np.linalg.det(overlap[:, :n, :n])))
        bead = 0.0 if sign > 0 else 1.0
        phases.append(float((bead + (n if origin == "termination" else 0)) % 2))
    phases.append(0.0)
    return ZakPhases(k_pi_over_a=k, phase_pi=tuple(phases), min_direct_gap_hz=gap, origin=origin, n_kz=len(kz),
                     surface=chain.cut.name)


def zak_phase(model, k_pi_over_a: ArrayLike, bands_below: int, **options):
    """Zak phase (units of pi, or None if undefined) of the lowest ``bands_below`` bands; see :func:`zak_phases`."""
    n = integer("bands_below", bands_below, minimum=0)
    if n > 6:
        raise ParameterError(f"bands_below must be between 0 and 6, got {n}")
    return zak_phases(model, k_pi_over_a, **options).phase_pi[n]

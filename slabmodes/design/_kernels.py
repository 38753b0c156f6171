"""Batched kernels of a design sweep: bulk band edges and surface-state poles of many designs at once (private).

A sweep evaluates the same k∥ for hundreds of designs.  The analysis functions
(:func:`slabmodes.analysis.projected_bands`, :func:`~slabmodes.analysis.surface_state_frequencies`)
take one model at a time; here the designs are batched, which is exact because
every 6x6 block is linear in the four stiffnesses at fixed bead radius and mass.
Designs are first brought to a *canonical* form (:func:`canonical_model`: the
paper's bead radius, density and K_N, with the design's three stiffness ratios),
whose spectrum is the design's times one known factor (:mod:`._params`).

* Bulk: at fixed k∥, ``D(k_z) = P0 + C cos(theta) + S sin(theta)``, ``theta = pi k_z / 2``
  (k_z in pi/a; bonds reach one layer, a/2, up or down), with ``P0, C, S`` real
  in the bulk real gauge.  Bands are sampled on a k_z grid and every band
  extreme is refined by a golden-section search on its best grid minima (a
  kink where two bands touch does not stop it), all designs in one batch.
* Surface: the pole search of :func:`slabmodes.analysis.greens.chain_poles`, the
  one :func:`~slabmodes.analysis.surface_state_frequencies` and ``spectral --poles``
  run (the count ``n_-(F) - P`` of docs/model.md §10.3), with one chain per design
  and all designs in one batch.
* Decay: the state's surface-layer vector is the null vector of ``F`` at the pole
  (read from the decaying basis, :func:`_surface_vectors`);
  below the surface it is a sum of the six bulk channels that decay inward
  (``u_l = Phi Lambda^l c``), so its layer-energy profile over 60 layers is built
  exactly and fitted by :func:`slabmodes.analysis.decay_lengths`, the fit the slab
  classification uses.

Tested against the per-model analysis functions and against slab solves.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..analysis._golden import golden_minimize

__all__ = ["CANONICAL", "canonical_model", "canonical_stiffness", "Basis", "band_extremes", "surface_poles",
           "decay_lengths_of_states", "complete_band_ranges"]


@dataclass(frozen=True)
class _Canonical:
    radius: float = 5e-3
    density: float = 7.7e3
    normal: float = 3.9e8  # of the order of the paper's K_N, so the numbers sit where the code is tested


CANONICAL = _Canonical()

#: Reference values of the four stiffnesses for the linear basis (the paper's orders of magnitude).
_REFERENCE = (3.9e8, 1.5e8, 4.7, 6.1)
#: Layers of the profile a decay length is fitted to (the slab thickness the README quotes them for).
PROFILE_LAYERS = 60
#: Condition number above which the interlayer coupling counts as singular (as analysis.greens.evanescent_decay_lengths).
_SINGULAR_COUPLING = 1e12


def canonical_stiffness(ratios) -> NDArray[np.float64]:
    """The four stiffnesses of the canonical design with stiffness ratios ``ratios``, shape=(n, 4)."""
    r = np.atleast_2d(np.asarray(ratios, dtype=float))
    k_n = CANONICAL.normal
    r2 = CANONICAL.radius ** 2
    return np.column_stack([np.full(len(r), k_n), r[:, 0] * k_n, r[:, 1] * k_n * r2, r[:, 2] * k_n * r2])


def canonical_model(ratios):
    """The canonical :class:`GranularModel` of one ratio triple."""
    from ..model import GranularModel, Stiffness

    return GranularModel(radius=CANONICAL.radius, density=CANONICAL.density,
                         stiffness=Stiffness(*canonical_stiffness(ratios)[0]))


def canonical_omega_scale() -> float:
    """``sqrt(K_N / m_b)`` of the canonical design (rad/s)."""
    m = CANONICAL.density * 4.0 / 3.0 * np.pi * CANONICAL.radius ** 3
    return float(np.sqrt(CANONICAL.normal / m))


def _basis_models():
    """Models whose blocks, differenced, give the block of each unit stiffness (linearity)."""
    from ..model import GranularModel, Stiffness

    k_n = _REFERENCE[0]
    models = [GranularModel(radius=CANONICAL.radius, density=CANONICAL.density, stiffness=Stiffness(k_n, 0, 0, 0))]
    for i in range(1, 4):
        s = [k_n, 0.0, 0.0, 0.0]
        s[i] = _REFERENCE[i]
        models.append(GranularModel(radius=CANONICAL.radius, density=CANONICAL.density, stiffness=Stiffness(*s)))
    return models


def _linear(blocks_of) -> NDArray:
    """``(4, ...)`` per-unit-stiffness parts of whatever ``blocks_of(model)`` returns (linear in the stiffnesses)."""
    b = [np.asarray(blocks_of(m)) for m in _basis_models()]
    parts = [b[0] / _REFERENCE[0]] + [(b[i] - b[0]) / _REFERENCE[i] for i in range(1, 4)]
    return np.stack(parts)


class Basis:
    """Per-unit-stiffness blocks of the canonical bead at one k∥ (bulk along k_z, and each termination).

    Parameters
    ----------
    k_pi_over_a : array_like, shape=(2,)
    terminations : sequence of str
    """

    def __init__(self, k_pi_over_a, terminations=()):
        from ..analysis import surface_blocks
        from ..assembly import bulk_dynamical_matrix

        self.k = np.asarray(k_pi_over_a, dtype=float)
        kz = np.array([0.0, 1.0, 2.0])  # theta = 0, pi/2, pi
        kk = np.column_stack([np.full(3, self.k[0]), np.full(3, self.k[1]), kz])
        d = _linear(lambda m: bulk_dynamical_matrix(m, kk))  # (4, 3, 6, 6)
        p0 = 0.5 * (d[:, 0] + d[:, 2])
        self.bulk = np.stack([p0, 0.5 * (d[:, 0] - d[:, 2]), d[:, 1] - p0], axis=1)  # (4, 3: P0, C, S, 6, 6)
        self.surface = {}
        for t in terminations:
            def parts(m, t=t):
                sb = surface_blocks(m, self.k, t, "top")
                return np.stack([sb.surface[0], sb.bulk[0], sb.inward[0]])
            self.surface[t] = _linear(parts)  # (4, 3: surface, bulk, inward, 6, 6)

    def bulk_parts(self, stiffness: NDArray) -> NDArray:
        """``P0, C, S`` of each design, shape=(n, 3, 6, 6)."""
        return np.einsum("ni,ipab->npab", stiffness, self.bulk)

    def surface_parts(self, termination: str, stiffness: NDArray) -> NDArray:
        """Surface block, bulk block, inward coupling of each design, shape=(n, 3, 6, 6)."""
        return np.einsum("ni,ipab->npab", stiffness, self.surface[termination])


def _bulk_omega2(parts: NDArray, kz: NDArray) -> NDArray:
    """Eigenvalues omega^2 of ``D(k_z)``; parts shape=(n, 3, 6, 6), kz shape=(n, m) -> (n, m, 6)."""
    theta = 0.5 * np.pi * kz
    D = (parts[:, None, 0] + np.cos(theta)[..., None, None] * parts[:, None, 1]
         + np.sin(theta)[..., None, None] * parts[:, None, 2])
    return np.linalg.eigvalsh(D)


def band_extremes(parts: NDArray, *, n_kz: int = 256, iterations: int = 48) -> tuple[NDArray, NDArray]:
    """Refined minimum and maximum over k_z of each of the six bulk bands, omega^2, shape=(n, 6) each.

    Parameters
    ----------
    parts : ndarray, shape=(n, 3, 6, 6)
        From :meth:`Basis.bulk_parts`.
    n_kz : int
        Grid over one period (256, as :func:`slabmodes.analysis.projected_bands`: 128 missed the narrow
        peak of a band next to an avoided crossing at nu = -0.69); the three best grid extremes of every
        band are refined.
    iterations : int
        Golden-section steps (48 shrink a bracket of two grid steps below 1e-10 pi/a).
    """
    n = parts.shape[0]
    step = 4.0 / n_kz
    grid = np.arange(n_kz) * step
    lam = _bulk_omega2(parts, np.broadcast_to(grid, (n, n_kz)))  # (n, n_kz, 6)
    out = []
    for sign in (1.0, -1.0):
        g = sign * np.moveaxis(lam, 1, 2)  # (n, 6, n_kz)
        local = (g <= np.roll(g, 1, axis=2)) & (g <= np.roll(g, -1, axis=2))
        spread = np.abs(np.diff(g, axis=2, append=g[..., :1])).max(axis=2)
        ranked = np.argsort(np.where(local, g, np.inf), axis=2)[..., :3]  # the three best local minima
        best = np.take_along_axis(g, ranked, axis=2)
        keep = np.isfinite(best) & (best <= best[..., :1] + spread[..., None])
        keep[..., 0] = True
        p, band, c = np.nonzero(keep)
        centre = grid[ranked[p, band, c]]
        a, b = centre - step, centre + step
        rows = parts[p]
        pick = np.arange(len(p))

        def f(x):
            return sign * _bulk_omega2(rows, x[:, None])[pick, 0, band]

        _, fx = golden_minimize(f, a, b, iterations)
        value = np.minimum(fx, best[p, band, c])  # never worse than the grid
        result = np.full((n, 6), np.inf)
        np.minimum.at(result, (p, band), value)
        out.append(sign * result)
    return tuple(out)


def _chains(blocks: NDArray):
    """The :class:`~slabmodes.analysis.greens.SurfaceBlocks` of a batch of designs (one chain per row)."""
    from ..analysis.greens import SurfaceBlocks

    return SurfaceBlocks(blocks[:, 0], blocks[:, 1], blocks[:, 2])


def surface_poles(blocks: NDArray, gap_omega2: NDArray) -> tuple[list[NDArray], NDArray]:
    """Every surface-state omega^2 strictly inside one gap per design (the poles of ``G_s``).

    The pole search of :func:`slabmodes.analysis.greens.chain_poles` (the one that
    :func:`~slabmodes.analysis.surface_state_frequencies` runs, with its defaults), one chain per
    design, all designs in one batch: the sweep, ``spectral --poles`` and the slab
    classification report the same states.

    Parameters
    ----------
    blocks : ndarray, shape=(n, 3, 6, 6)
        From :meth:`Basis.surface_parts`.
    gap_omega2 : ndarray, shape=(n, 2)
        Gap edges in omega^2; rows with NaN (gap closed) get no states.

    Returns
    -------
    poles : list of ndarray
        Per design, the ascending omega^2 of its states.
    continuum : ndarray of bool, shape=(n,)
        Designs with a propagating bulk channel inside the given gap: bulk states lie there (a band
        extreme the k_z grid missed), so the gap is not a gap and no states are reported.
    """
    from ..analysis.greens import chain_poles

    gap = np.asarray(gap_omega2, dtype=float)
    return chain_poles(_chains(blocks), gap[:, 0], gap[:, 1])


#: Singular values of ``(D0 - D_s) Z_s + T Z_out`` below this fraction of the largest span a state's null space.
_NULL_RTOL = 1e-7


def _surface_vectors(blocks: NDArray, omega2: NDArray, mirror: NDArray | None = None) -> NDArray:
    """The surface-layer amplitude of each state, shape=(n, 6), from the decaying basis (no decimation).

    A decaying solution ``(u_in, u_s) = Y c`` is a state where ``F u_s = (z - D_s) u_s - T^T u_in``
    vanishes (:func:`slabmodes.analysis._transfer.surface_matrix`): ``c`` is a null vector of
    ``F Y_s``.  This holds on the poles of ``eps_s`` too (every fixed state), where ``F`` itself
    cannot be formed.  A degenerate pole (listed once per state, consecutive rows with equal blocks
    and omega^2) has a null space of that dimension: its states take its vectors in turn, rotated
    onto eigenvectors of the per-bead ``mirror`` when given (the pair at X̄ is one even and one odd
    state, as the slab's cluster rotation makes them).
    """
    from ..analysis._transfer import ScaledChains, decaying_bases, surface_matrix

    chains = ScaledChains(blocks[:, 0], blocks[:, 1], blocks[:, 2])
    z = omega2 / chains.scale
    basis, _ = decaying_bases(chains, z)
    Zs, M = surface_matrix(chains, z, basis)
    # Only combinations with a surface-layer amplitude are states (a solution vanishing on the
    # surface layer, at a clamped-chain state, is not).
    _, zs, zt = np.linalg.svd(Zs)
    same = np.zeros(len(omega2), bool)
    same[1:] = (np.abs(np.diff(omega2)) <= 1e-12 * np.abs(omega2[1:])) & np.all(blocks[1:] == blocks[:-1], axis=(1, 2, 3))
    turn = np.zeros(len(omega2), int)
    for i in np.flatnonzero(same):  # degenerate poles only: a few rows
        turn[i] = turn[i - 1] + 1
    # Simple poles with a full-rank Y_s (almost all): the null vector of F Y_s, all states at once.
    _, _, vt = np.linalg.svd(M)
    u = np.einsum("nab,nb->na", Zs, vt[:, -1])
    paired = same | np.append(same[1:], False)
    for i in np.flatnonzero(paired | (zs[:, -1] <= _NULL_RTOL * zs[:, 0])):  # degenerate or rank-deficient: a few
        Q = zt[i, zs[i] > _NULL_RTOL * zs[i, 0]].T  # (6, rank Y_s)
        _, sv, vq = np.linalg.svd(M[i] @ Q)
        d = max(int(np.sum(sv <= _NULL_RTOL * sv[0])), 1) if paired[i] else 1
        U = Zs[i] @ Q @ vq[-d:].T  # (6, d): the null space on the surface layer
        if mirror is not None and d > 1:
            w, c = np.linalg.eig(np.linalg.pinv(U) @ mirror @ U)
            U = U @ c[:, np.argsort(-w.real)].real
        u[i] = U[:, min(turn[i], d - 1)]
    return u


def decay_lengths_of_states(blocks: NDArray, omega2: NDArray, *, layers: int = PROFILE_LAYERS,
                            mirror: NDArray | None = None) -> NDArray:
    """Amplitude decay length (layers) of each surface state, from its exact profile (module docstring).

    Parameters
    ----------
    blocks : ndarray, shape=(n, 3, 6, 6)
        The blocks of each state's design.
    omega2 : ndarray, shape=(n,)
        Each state's pole (a degenerate pole once per state, consecutively).
    mirror : ndarray, shape=(6, 6), optional
        The per-bead mirror at k∥ on a mirror line (:class:`slabmodes.analysis.MirrorLine`): the
        states of a degenerate pole are taken as mirror eigenvectors.

    Returns
    -------
    ndarray, shape=(n,)
        Fitted like a slab mode's (inf if the profile does not decay over ``layers``).
    """
    from ..analysis import decay_lengths

    n = blocks.shape[0]
    if n == 0:
        return np.zeros(0)
    u0 = _surface_vectors(blocks, omega2, mirror)
    D0, V = blocks[:, 1], blocks[:, 2]  # V: layer l (rows) to layer l+1 (columns)
    shifted = D0 - omega2[:, None, None] * np.eye(6)
    # Channels u_l = lambda^l phi of V^T u_{l-1} + (D0 - z) u_l + V u_{l+1} = 0: the pencil
    # A x = lambda B x, x = (u_l, u_{l+1}), B = diag(1, V).  Where V is invertible (k∥ = 1.9 pi/a:
    # cond 60) it is the batched companion matrix; where it is singular (X̄: cond 1e31) the pencil is
    # solved row by row, its infinite eigenvalues (no channel) last and lambda = 0 channels first.
    singular = np.linalg.cond(V) > _SINGULAR_COUPLING
    lam = np.empty((n, 12), complex)
    vec = np.empty((n, 12, 12), complex)
    regular = np.flatnonzero(~singular)
    if regular.size:
        Vinv = np.linalg.inv(V[regular])
        companion = np.zeros((regular.size, 12, 12))
        companion[:, :6, 6:] = np.eye(6)
        companion[:, 6:, :6] = -Vinv @ np.swapaxes(V[regular], -1, -2)
        companion[:, 6:, 6:] = -Vinv @ shifted[regular]
        lam[regular], vec[regular] = np.linalg.eig(companion)
    if singular.any():
        from scipy.linalg import eig

        for i in np.flatnonzero(singular):
            A = np.block([[np.zeros((6, 6)), np.eye(6)], [-V[i].T, -shifted[i]]])
            Bm = np.block([[np.eye(6), np.zeros((6, 6))], [np.zeros((6, 6)), V[i]]])
            w_, v_ = eig(A, Bm)
            lam[i] = np.where(np.isfinite(w_), w_, np.inf)
            vec[i] = v_
    order = np.argsort(np.abs(lam), axis=1)[:, :6]  # the six channels decaying inward
    lam = np.take_along_axis(lam, order, axis=1)
    phi = np.take_along_axis(vec[:, :6, :], order[:, None, :], axis=2)  # (n, 6, 6): u_0 of each channel
    c = np.linalg.solve(phi, u0.astype(complex)[..., None])[..., 0]
    depth = np.arange(layers)
    u = np.einsum("nab,nlb->nla", phi, lam[:, None, :] ** depth[None, :, None] * c[:, None, :])
    energy = np.sum(np.abs(u) ** 2, axis=2)
    profile = energy / energy.sum(axis=1, keepdims=True)
    return decay_lengths(profile, np.zeros(n, bool))


def complete_band_ranges(stiffness: NDArray, *, n_par: int = 12, n_kz: int = 24) -> tuple[NDArray, NDArray]:
    """Band ranges over the whole Brillouin zone (grid-sampled), omega^2, shape=(n, 6) each.

    The grid covers the irreducible wedge of the surface zone (0 <= k_y <= k_x, k_x + k_y <= 2,
    pi/a, the C4v wedge) with ``n_par`` points along k_x and ``n_kz`` along k_z: ranges are
    inner bounds, so a complete gap found here may be slightly too wide (not refined).
    """
    from ..assembly import bulk_dynamical_matrix

    kx, ky = np.meshgrid(np.linspace(0, 2, n_par), np.linspace(0, 2, n_par), indexing="ij")
    wedge = (ky <= kx + 1e-12) & (kx + ky <= 2 + 1e-12)
    kpar = np.column_stack([kx[wedge], ky[wedge]])
    kz = np.arange(n_kz) * (4.0 / n_kz)
    kk = np.column_stack([np.repeat(kpar, n_kz, axis=0), np.tile(kz, len(kpar))])
    basis = _linear(lambda m: bulk_dynamical_matrix(m, kk))  # (4, n_k, 6, 6)
    lo, hi = [], []
    for chunk in np.array_split(np.arange(len(stiffness)), max(1, len(stiffness) // 8)):
        lam = np.linalg.eigvalsh(np.einsum("ni,ikab->nkab", stiffness[chunk], basis))
        lo.append(lam.min(axis=1))
        hi.append(lam.max(axis=1))
    return np.concatenate(lo), np.concatenate(hi)

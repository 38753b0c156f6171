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
* Surface: the semi-infinite decimation of Lopez Sancho, Lopez Sancho and Rubio
  (as in :mod:`slabmodes.analysis.greens`) on the batched blocks.  The number of
  negative eigenvalues of ``F(z) = z - eps_s(z)`` drops by one at each surface
  state, but it also rises by one at each pole of ``eps_s`` (a state of the
  crystal below the surface layer), so it is sampled on a grid and each drop is
  bisected; states whose zero of F coincides with such a pole (all states of the
  fixed termination, whose surface block equals the bulk block, so that
  ``F = G_s^-1``) leave the count unchanged and are found as zeros of
  ``min |eig F|`` instead (:func:`_hidden_zeros`).
* Decay: the state's surface-layer vector is the null vector of ``F`` at the pole;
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
from ..analysis.greens import decimation_rows
from ..errors import ConvergenceError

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
#: Gap edges are pulled in by this relative amount, where the decimation slows down (as in analysis.greens).
EDGE_RTOL = 1e-9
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


def _decimate(blocks: NDArray, z: NDArray, *, tol: float = 1e-14, max_iter: int = 200,
              strict: bool = True) -> NDArray:
    """``eps_s(z)`` of the semi-infinite decimation, one design per row; blocks shape=(n, 3, 6, 6), z (n,) real.

    The recursion of :mod:`slabmodes.analysis.greens`, batched over rows that each have their own
    blocks; converged rows leave the active set.  A row that does not converge has z on the bulk
    continuum: ConvergenceError, or with ``strict=False`` its ``eps_s`` is NaN.
    """
    n = blocks.shape[0]
    eps_s, active = decimation_rows(blocks[:, 0].copy(), blocks[:, 1].copy(), blocks[:, 2].copy(),
                                    np.asarray(z, dtype=float), np.abs(blocks[:, 1]).max(axis=(1, 2)),
                                    tol=tol, max_iter=max_iter)
    if not active.size:
        return eps_s
    if not strict:
        eps_s[active] = np.nan
        return eps_s
    raise ConvergenceError(f"surface decimation did not converge in {max_iter} steps at {active.size} of {n} "
                           "designs (a gap edge too close to the searched frequency?)")


def _f_eigenvalues(blocks: NDArray, z: NDArray) -> NDArray:
    """Eigenvalues of ``F(z) = z - eps_s(z)`` (ascending), shape=(n, 6); NaN where the decimation fails."""
    eps = _decimate(blocks, z, strict=False)
    bad = np.isnan(eps).any(axis=(1, 2))
    F = np.asarray(z)[:, None, None] * np.eye(6) - np.where(bad[:, None, None], 0.0, eps)
    mu = np.linalg.eigvalsh(F)
    mu[bad] = np.nan
    return mu


def _negative_count(blocks: NDArray, z: NDArray) -> NDArray[np.int64]:
    """Surface states below z (negative eigenvalues of ``z - eps_s(z)``), z inside a gap; shape=(n,).

    -1 where the decimation does not converge (z on the bulk continuum).
    """
    eps = _decimate(blocks, z, strict=False)
    bad = np.isnan(eps).any(axis=(1, 2))
    F = np.asarray(z)[:, None, None] * np.eye(6) - np.where(bad[:, None, None], 0.0, eps)
    return np.where(bad, -1, np.sum(np.linalg.eigvalsh(F) < 0, axis=-1))


#: Uniform count samples across a gap (as analysis.greens.surface_state_frequencies) ...
GRID_POINTS = 64
#: ... and samples at these fractions of the gap from each edge (states and poles crowd the edges).
EDGE_FRACTIONS = 10.0 ** -np.arange(2, 10)


def _count_grid(lo: NDArray, hi: NDArray) -> NDArray:
    """Sorted count samples in [lo, hi] per design, shape=(n, GRID_POINTS + 2 len(EDGE_FRACTIONS))."""
    u = np.concatenate([np.linspace(0.0, 1.0, GRID_POINTS), EDGE_FRACTIONS, 1.0 - EDGE_FRACTIONS])
    u = np.sort(u)
    return lo[:, None] + (hi - lo)[:, None] * u[None, :]


def surface_poles(blocks: NDArray, gap_omega2: NDArray, *, rtol: float = 1e-13) -> tuple[list[NDArray], NDArray]:
    """Every surface-state omega^2 strictly inside one gap per design (the poles of ``G_s``).

    Parameters
    ----------
    blocks : ndarray, shape=(n, 3, 6, 6)
        From :meth:`Basis.surface_parts`.
    gap_omega2 : ndarray, shape=(n, 2)
        Gap edges in omega^2; rows with NaN (gap closed) get no states.
    rtol : float
        Relative bisection tolerance on omega^2 (1e-13: half that on the frequency).

    Returns
    -------
    poles : list of ndarray
        Per design, the ascending omega^2 of its states.
    continuum : ndarray of bool, shape=(n,)
        Designs whose decimation did not converge inside the given gap: bulk states lie there (a band
        extreme the k_z grid missed), so the gap is not a gap and no states are reported.
    """
    n = blocks.shape[0]
    out = [np.zeros(0) for _ in range(n)]
    continuum = np.zeros(n, bool)
    ok = np.flatnonzero(np.all(np.isfinite(gap_omega2), axis=1) & (gap_omega2[:, 1] > gap_omega2[:, 0]))
    if ok.size == 0:
        return out, continuum
    lo = gap_omega2[ok, 0] + EDGE_RTOL * gap_omega2[ok, 1]
    hi = gap_omega2[ok, 1] - EDGE_RTOL * gap_omega2[ok, 1]
    good = hi > lo
    ok, lo, hi = ok[good], lo[good], hi[good]
    # The count is not monotone across a gap: it drops by one at each surface state (a zero of F)
    # and rises by one at each pole of eps_s (a state of the crystal below the surface layer), and
    # such a pole can sit just inside a band edge, next to a state (k∥ = (1.99, 0.14) pi/a with
    # random stiffnesses: a state 3.6e-6 and a pole < 1e-7 below the upper edge, relative).  So the
    # count is sampled on a grid (uniform, as analysis.greens, plus points at 10^-2 ... 10^-9 of the
    # gap from each edge) and every drop between neighbours is bisected.
    grid = _count_grid(lo, hi)  # (n_ok, n_grid)
    n_grid = grid.shape[1]
    mu = _f_eigenvalues(np.repeat(blocks[ok], n_grid, axis=0), grid.reshape(-1)).reshape(ok.size, n_grid, 6)
    count = np.where(np.isnan(mu[..., 0]), -1, np.sum(mu < 0, axis=2))
    leak = np.any(count < 0, axis=1)
    continuum[ok[leak]] = True
    drop = np.where(leak[:, None], 0, np.maximum(count[:, :-1] - count[:, 1:], 0))  # (n_ok, n_grid - 1)
    design_of, cell = np.nonzero(drop)
    m = drop[design_of, cell]
    row = np.repeat(design_of, m)
    cell = np.repeat(cell, m)
    j = np.concatenate([np.arange(1, k + 1) for k in m]) if m.size else np.zeros(0, int)
    # One bisection per state: the j-th state of a cell is the smallest z with count <= count(left) - j.
    target = count[row, cell] - j
    left, right = grid[row, cell].copy(), grid[row, cell + 1].copy()
    rows_blocks = blocks[ok[row]]
    active = np.arange(row.size)
    while active.size:
        mid = 0.5 * (left[active] + right[active])
        c = _negative_count(rows_blocks[active], mid)
        if np.any(c < 0):
            continuum[ok[row[active[c < 0]]]] = True
        below = c <= target[active]
        right[active] = np.where(below, mid, right[active])
        left[active] = np.where(below, left[active], mid)
        active = active[(right[active] - left[active]) > rtol * right[active]]
    roots = 0.5 * (left + right)
    hidden_row, hidden = _hidden_zeros(blocks[ok], grid, mu, drop, leak)
    for i in range(ok.size):
        if not continuum[ok[i]]:
            counted, extra = roots[row == i], np.unique(hidden[hidden_row == i])
            # A hidden zero that a bisection also found is that state (a degenerate pair found by the
            # count stays a pair).
            new = [z for z in extra if not np.any(np.abs(counted - z) <= HIDDEN_MERGE_RTOL * z)]
            out[ok[i]] = np.sort(np.concatenate([counted, new]))
    return out, continuum


#: A minimum of min |eig F| below this fraction of omega^2 is a state (F is singular there); the
#: golden-section search ends ~1e-13 from the zero, where min |eig F| ~ 1e-13 omega^2 (dF/dz >= 1).
HIDDEN_ACCEPT = 1e-9
#: Roots closer than this (relative) are one state.
HIDDEN_MERGE_RTOL = 1e-9


def _hidden_zeros(blocks: NDArray, grid: NDArray, mu: NDArray, drop: NDArray, leak: NDArray):
    """States the count cannot see: a zero of F at the same z as a pole of eps_s (net count change 0).

    This is every state of a surface whose block equals the bulk block (the fixed termination: the
    surface crystal is the crystal below it, so F = G_s^-1 and each pole of G_s is also a pole of
    eps_s), and near-coincidences elsewhere.  They are the zeros of h(z) = min_i |eig_i F(z)|: every
    local minimum of h on the grid, away from cells where the count already dropped, is refined by a
    golden-section search and kept if h vanishes there.

    Returns
    -------
    design_index, omega2 : ndarray
    """
    h = np.abs(mu).min(axis=2)  # (n, n_grid)
    n, n_grid = h.shape
    interior = (h[:, 1:-1] <= h[:, :-2]) & (h[:, 1:-1] <= h[:, 2:])
    explained = np.zeros_like(interior)
    explained |= drop[:, :-1] > 0
    explained |= drop[:, 1:] > 0
    d, i = np.nonzero(interior & ~explained & ~leak[:, None])
    i = i + 1
    if d.size == 0:
        return np.zeros(0, int), np.zeros(0)
    rows = blocks[d]
    a, b = grid[d, i - 1].copy(), grid[d, i + 1].copy()

    def hz(z):
        m = _f_eigenvalues(rows, z)
        return np.where(np.isnan(m[:, 0]), np.inf, np.abs(m).min(axis=1))

    z, fz = golden_minimize(hz, a, b, 60)  # 0.618^60 ~ 3e-13 of a cell
    accept = fz < HIDDEN_ACCEPT * np.abs(z)
    return d[accept], z[accept]


def decay_lengths_of_states(blocks: NDArray, omega2: NDArray, *, layers: int = PROFILE_LAYERS) -> NDArray:
    """Amplitude decay length (layers) of each surface state, from its exact profile (module docstring).

    Parameters
    ----------
    blocks : ndarray, shape=(n, 3, 6, 6)
        The blocks of each state's design.
    omega2 : ndarray, shape=(n,)
        Each state's pole.

    Returns
    -------
    ndarray, shape=(n,)
        Fitted like a slab mode's (inf if the profile does not decay over ``layers``).
    """
    from ..analysis import decay_lengths

    n = blocks.shape[0]
    if n == 0:
        return np.zeros(0)
    F = omega2[:, None, None] * np.eye(6) - _decimate(blocks, omega2)
    w, v = np.linalg.eigh(F)
    u0 = v[np.arange(n), :, np.argmin(np.abs(w), axis=1)]  # the surface layer of the state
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

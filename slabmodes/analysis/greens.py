"""Semi-infinite surface Green's function by Sancho-Rubio decimation on the layer blocks of any cut.

The crystal below the top surface (or above the bottom one) is a semi-infinite
chain of identical layers: on-site block ``D0(k∥)`` (the slab's interior
diagonal block), coupling ``T`` to the next layer inward, and a surface block
``D_s`` that carries the termination (docs/model.md §5-§6).  With
``z = omega^2 + i eta`` the decimation of Lopez Sancho, Lopez Sancho and Rubio
(J. Phys. F 15, 851 (1985)) doubles the decimated range each step,

    g = (z - eps)^-1,  eps_s += a g b,  eps += a g b + b g a,  a = a g a,  b = b g b,

and converges quadratically when z is off the bulk continuum (``eta > 0``, or
``eta = 0`` inside a projected gap).  ``G_s = (z - eps_s)^-1`` is the surface
block of the resolvent of the mass-scaled matrix: there are no finite-size
artefacts.

Inside a projected gap with ``eta = 0`` the matrix ``F(z) = z - eps_s(z)`` is
real symmetric and ``dF/dz = 1 + V (z - H_b)^-2 V^T`` is positive definite, so
its eigenvalues increase monotonically with z and each zero crossing is one
surface state (a pole of ``G_s``).  The count of negative eigenvalues of F alone
is *not* a count of surface states (docs/model.md §10.3): ``eps_s`` has poles
of its own, at the states of the crystal below the surface layer with that
layer clamped (the fixed-termination chain, whatever the termination), and at
each one an eigenvalue of F jumps from +inf to -inf, so the count rises by one
with no surface state.  For the fixed termination the surface block equals the
bulk block, the clamped chain *is* the chain, and every surface state sits on
such a pole: the two changes cancel and the count never moves.

The count used here cannot cancel: ``n_-(F(z)) - P(z)``, where ``P(z)`` is the
number of clamped-chain states below z.  Those are found without the
decimation, from the subspace of Bloch solutions that decay into the crystal
(an ordered real QZ of the 12x12 layer-transfer pencil, which needs no inverse
of the interlayer coupling): a clamped-chain state is a decaying solution that
vanishes on the layer above the surface, a zero of the real determinant
``det Z_up(z)`` of an orthonormal basis of that subspace whose orientation is
carried continuously along z.  On a mirror line of the surface zone everything
is done per mirror sector (:mod:`.sectors`, every cut), so states of the two sectors never
share a determinant and each pole is reported with its sector.

Every function takes ``surface="001" | "110" | "111"`` (docs/model.md §10.7): a
block row is J layers (J = ``cut.max_jump``; 12x12 two-layer rows for (110)), and
the complex Hermitian (111) chain is decimated as it is (``beta = alpha^H``) and
counted through its real embedding (:meth:`SurfaceBlocks.real_embedding`), with
its clamped-chain states found on the complex chain (:func:`_clamped_states_complex`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._blas import blas_threads
from .._validate import choice, finite_array, integer, real_number
from ..errors import ConvergenceError, ParameterError
from ..units import TWO_PI, hz_to_omega2, omega2_to_hz
from ._transfer import (MIN_CLAMPED_SAMPLES, MIN_SUBSPACE_OVERLAP, ScaledChains, clamped_states,
                        transfer_negative_count)

__all__ = ["SIDES", "SurfaceBlocks", "surface_blocks", "surface_green", "spectral_function",
           "surface_state_frequencies", "surface_state_sectors", "surface_states_by_terminations", "searchable_gaps",
           "evanescent_decay_lengths"]

SIDES = ("top", "bottom")

# Indices into LayerBlocks.diagonal (interior, bottom, top, single).
_INTERIOR, _BOTTOM, _TOP = 0, 1, 2


@dataclass(frozen=True)
class SurfaceBlocks:
    """The three blocks of a semi-infinite crystal at a batch of k∥.

    One block row is one layer (6 DOFs) for (001) and (111), and ``J = cut.max_jump``
    layers for a cut whose bonds reach J layers ((110): two layers, 12x12 blocks), so
    that only neighbouring block rows couple.  Mass-scaled working gauge of the slab
    (real for (001) and (110), complex Hermitian for (111); eigenvalues omega^2 in
    rad^2/s^2).

    Attributes
    ----------
    surface : ndarray, shape=(n_k, b, b)
        Diagonal block of the surface block row (termination included).
    bulk : ndarray, shape=(n_k, b, b)
        Diagonal block of every deeper block row.
    inward : ndarray, shape=(n_k, b, b)
        Coupling of a block row (rows) to the next one away from the surface (columns).
    outer : slice
        The DOFs of the outermost layer inside a block row (all of them for one layer per row).
    """

    surface: NDArray
    bulk: NDArray
    inward: NDArray
    outer: slice = field(default_factory=lambda: slice(None))

    @property
    def is_complex(self) -> bool:
        return np.iscomplexobj(self.bulk)

    def sector(self, basis: NDArray) -> "SurfaceBlocks":
        """The blocks of one mirror sector, ``S^T X S`` with ``basis`` S of shape=(6, m)."""
        def project(x):
            return np.einsum("ia,kij,jb->kab", basis, x, basis)

        return SurfaceBlocks(project(self.surface), project(self.bulk), project(self.inward))

    def real_embedding(self) -> "SurfaceBlocks":
        """The real chain ``[[Re X, -Im X], [Im X, Re X]]`` of twice the size (an algebra map).

        A complex Hermitian chain and its embedding have the same states, each twice in the
        embedding (the state and its complex conjugate), so every real-arithmetic count of
        this module applies to it unchanged and its roots come in exact pairs.
        """
        def embed(x):
            return np.block([[x.real, -x.imag], [x.imag, x.real]])

        return SurfaceBlocks(embed(self.surface), embed(self.bulk), embed(self.inward))


def surface_blocks(model, k_pi_over_a: ArrayLike, termination: str = "free", side: str = "top",
                   surface="001") -> SurfaceBlocks:
    """Blocks of the semi-infinite crystal under one surface, from the slab's ``layer_blocks``.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(n_k, 2) or (2,)
    termination : {"free", "wall", "fixed"}
    side : {"top", "bottom"}
        ``"top"``: the crystal fills the half-space below the surface; ``"bottom"``: above it.
    surface : {"001", "110", "111"}
        The cut (default "001").  For (110) a block row is two layers.
    """
    from ..assembly import Slab, TERMINATIONS
    from ..lattice.cuts import surface_cut

    choice("termination", termination, TERMINATIONS)
    choice("side", side, SIDES)
    cut = surface_cut(surface)
    k = np.atleast_2d(finite_array("k∥", k_pi_over_a, (2,)))
    if cut.name == "001":
        blocks = Slab(3, top=termination, bottom=termination, model=model).finalized().layer_blocks(k)
        if side == "top":
            # The top layer couples to the layer below it through the transpose of the upward block.
            return SurfaceBlocks(blocks.diagonal[:, _TOP], blocks.diagonal[:, _INTERIOR],
                                 np.swapaxes(blocks.upper, -1, -2))
        return SurfaceBlocks(blocks.diagonal[:, _BOTTOM], blocks.diagonal[:, _INTERIOR], blocks.upper)
    J = cut.max_jump
    # Four block rows of J layers (no padding): rows 1 and 2 are interior, rows 0 and 3 the surfaces.
    slab = Slab(4 * J, top=termination, bottom=termination, model=model, surface=cut.name).finalized()
    blocks = slab.layer_blocks(k)
    diagonal = blocks.diagonal[:, blocks.layer_type]  # (n_k, 4, b, b), one per block row
    upper = blocks.upper
    if side == "top":
        # The outermost layer N-1 is the last of the top block row.
        return SurfaceBlocks(diagonal[:, -1], diagonal[:, 1], np.conj(np.swapaxes(upper, -1, -2)),
                             _outer_layer(cut, side))
    return SurfaceBlocks(diagonal[:, 0], diagonal[:, 1], upper, _outer_layer(cut, side))


def _outer_layer(surface, side: str) -> slice:
    """DOFs of the outermost layer in the surface block row (layers ascend inside a row)."""
    from ..lattice.cuts import surface_cut

    J = surface_cut(surface).max_jump
    return slice(6 * (J - 1), 6 * J) if side == "top" else slice(0, 6)


#: Gap edges are pulled in by this fraction of the upper edge (omega^2) before the pole search.  A state
#: at a relative distance delta from a band edge decays over ~delta^-1/2 layers, and rounding moves its
#: count by ~1e-17/delta (measured: ~1e-9 at delta = 1e-8), so whether a state next to the pulled edge is
#: seen depends on the BLAS kernel: along the (001) zone edge X̄-M̄ states cling to the band edge at
#: 5e-10..7e-9, and Haswell and Sandybridge kernels disagreed on three of them at 1e-9 and on one at 1e-8.
#: At 1e-7 (decay lengths beyond ~3e3 layers are not reported) such a disagreement needs a state within
#: ~1e-10 of the pulled edge.
EDGE_RTOL = 1e-7
#: Couplings this many times the bulk block mean a diverging decimation row (:func:`decimation_rows`).
BLOWUP = 1e8


def decimation_rows(eps_s: NDArray, eps: NDArray, alpha: NDArray, z: NDArray, scale, *, tol: float,
                    max_iter: int) -> tuple[NDArray, NDArray]:
    """The surface decimation recursion on a batch of rows, each with its own blocks and z.

    A row has converged when its remaining couplings are below ``tol`` times its own bulk
    block (``|alpha| + |beta| <= tol * scale``), or when a step no longer changes its
    effective blocks in floating point (the update below machine epsilon times the blocks'
    own size): both are relative to the row's own scale, so the test does not depend on the
    last bits of a BLAS kernel.  A row whose blocks become non-finite (a doubling step met a
    nearly singular ``z - eps``, next to a clamped-chain state) leaves the batch as failed.

    Parameters
    ----------
    eps_s, eps, alpha : ndarray, shape=(n_rows, b, b)
        Surface block, bulk block and inward coupling of each row (changed in place).
    z : ndarray, shape=(n_rows,), real or complex
    scale : float or ndarray, shape=(n_rows,)
        Size of each row's bulk block.

    Returns
    -------
    eps_s : ndarray, shape=(n_rows, b, b)
        The effective surface block ``eps_s(z)``.
    failed : ndarray of int
        Rows not converged after ``max_iter`` steps or gone non-finite (z on the bulk continuum,
        or next to a clamped-chain state: :func:`_negative_count` then counts them through the
        decaying basis).  Converged rows leave the active set, so slow points do not make the
        batch pay.
    """
    beta = np.conj(np.swapaxes(alpha, -1, -2))  # Hermitian chain (a transpose in a real gauge; a copy)
    zz = np.asarray(z)[:, None, None] * np.eye(eps.shape[-1])
    scale = np.broadcast_to(np.asarray(scale, dtype=float), (eps.shape[0],))
    active = np.arange(eps_s.shape[0])
    failed = []
    rounding = np.finfo(float).eps
    with np.errstate(all="ignore"):
        for _ in range(max_iter):
            if active.size == 0:
                break
            g = np.linalg.inv(zz[active] - eps[active])
            a, b = alpha[active], beta[active]
            ag, bg = a @ g, b @ g
            agb, bga = ag @ b, bg @ a
            eps_s[active] += agb
            eps[active] += agb + bga
            alpha[active] = ag @ a
            beta[active] = bg @ b
            size = np.abs(alpha[active]).max(axis=(1, 2)) + np.abs(beta[active]).max(axis=(1, 2))
            update = np.abs(agb).max(axis=(1, 2)) + np.abs(bga).max(axis=(1, 2))
            own = np.abs(eps[active]).max(axis=(1, 2))
            # A row whose couplings have grown past BLOWUP times its bulk block is diverging (a doubling
            # step met a nearly singular block): it leaves now instead of overflowing 200 steps later.
            finite = np.isfinite(size) & np.isfinite(own) & (size <= BLOWUP * scale[active])
            failed.append(active[~finite])
            done = (size <= tol * scale[active]) | (update <= rounding * own)
            active = active[finite & ~done]
    failed.append(active)
    return eps_s, np.sort(np.concatenate(failed)).astype(np.int64)


def _decimate(blocks: SurfaceBlocks, z: NDArray, *, tol: float, max_iter: int, strict: bool = True) -> NDArray:
    """``eps_s(z)`` of the decimation, shape=(n_k, n_z, n, n) for n x n blocks; z has shape (n_k, n_z) (real or complex).

    Converged entries are dropped from the active set so that slow points (near band
    edges) do not make the whole batch pay.
    """
    n_k, n_z = z.shape
    dtype = np.result_type(z.dtype, blocks.surface.dtype)
    n = blocks.surface.shape[-1]
    shape = (n_k, n_z, n, n)
    eps_s = np.broadcast_to(blocks.surface[:, None], shape).astype(dtype).reshape(-1, n, n)
    eps = np.broadcast_to(blocks.bulk[:, None], shape).astype(dtype).reshape(-1, n, n)
    alpha = np.broadcast_to(blocks.inward[:, None], shape).astype(dtype).reshape(-1, n, n)
    scale = np.repeat(np.abs(blocks.bulk).max(axis=(1, 2)), n_z)  # each k∥'s own bulk block
    eps_s, unconverged = decimation_rows(eps_s, eps, alpha, z.reshape(-1), scale, tol=tol, max_iter=max_iter)
    if unconverged.size and strict:
        raise ConvergenceError(f"surface decimation did not converge in {max_iter} steps at "
                               f"{unconverged.size} of {eps_s.shape[0]} points (z on the bulk continuum "
                               "with zero broadening?)")
    return eps_s.reshape(shape)


def surface_green(model, k_pi_over_a: ArrayLike, frequencies_hz: ArrayLike, termination: str = "free", *,
                  side: str = "top", broadening_hz: float = 10.0, tol: float = 1e-13,
                  max_iter: int = 200, surface="001") -> NDArray[np.complex128]:
    """Surface-layer block of the resolvent of the semi-infinite crystal.

    ``G_s(f) = (z - H)^-1`` restricted to the surface layer, with
    ``z = omega^2 + 2 i omega gamma``, ``omega = 2 pi f`` and ``gamma = 2 pi broadening_hz``,
    so that each surface pole is a Lorentzian of half-width ``broadening_hz`` in frequency.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(n_k, 2) or (2,)
    frequencies_hz : array_like, shape=(n_f,)
        Positive frequencies.
    termination : {"free", "wall", "fixed"}
    side : {"top", "bottom"}
    broadening_hz : float
        Lorentzian half-width (default 10 Hz); 0 is allowed only inside projected gaps.
    tol : float
        Decimation stops when the remaining couplings are below ``tol`` times the bulk block.
    max_iter : int
        Doubling steps (each doubles the decimated depth; 200 is far beyond need).
    surface : {"001", "110", "111"}
        The cut (default "001").

    Returns
    -------
    ndarray, shape=(n_k, n_f, b, b), complex128
        Surface block row (b = 6, or 12 for (110): two layers), mass-scaled working gauge
        of the slab (units s^2/rad^2).
    """
    f = np.atleast_1d(finite_array("frequencies_hz", frequencies_hz, ()))
    if f.ndim != 1 or np.any(f <= 0):
        raise ParameterError("frequencies_hz must be a 1-D array of positive frequencies")
    gamma = TWO_PI * real_number("broadening_hz", broadening_hz, nonnegative=True)
    blocks = surface_blocks(model, k_pi_over_a, termination, side, surface)
    omega = TWO_PI * f
    z = np.broadcast_to(omega ** 2 + 2j * omega * gamma, (blocks.surface.shape[0], f.size))
    eps_s = _decimate(blocks, z, tol=tol, max_iter=integer("max_iter", max_iter, minimum=1))
    return np.linalg.inv(z[..., None, None] * np.eye(eps_s.shape[-1]) - eps_s)


def spectral_function(model, k_pi_over_a: ArrayLike, frequencies_hz: ArrayLike, termination: str = "free", *,
                      side: str = "top", broadening_hz: float = 10.0, tol: float = 1e-13,
                      max_iter: int = 200, surface="001") -> NDArray[np.float64]:
    """Surface spectral function ``A(k∥, f) = -(1/pi) Im Tr G_s * d(omega^2)/df`` in 1/Hz.

    The trace is over the six mass-scaled DOFs of the outermost layer (for every cut, also
    (110), whose block rows are two layers), so A is the
    kinetic-energy-weighted local density of states of that layer: a surface state
    whose surface layer carries the energy share w adds a Lorentzian of area w;
    the bulk continuum adds a smooth background.

    Parameters
    ----------
    As :func:`surface_green`.

    Returns
    -------
    ndarray, shape=(n_k, n_f), float64
        Non-negative (to rounding), 1/Hz.
    """
    G = surface_green(model, k_pi_over_a, frequencies_hz, termination, side=side,
                      broadening_hz=broadening_hz, tol=tol, max_iter=max_iter, surface=surface)
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    d_omega2_df = 2.0 * TWO_PI ** 2 * f  # d(omega^2)/df = 2 omega * 2 pi
    outer = _outer_layer(surface, side)
    return -np.trace(G[..., outer, outer], axis1=-2, axis2=-1).imag / np.pi * d_omega2_df[None, :]


def _negative_count(blocks: SurfaceBlocks, omega2: NDArray, *, tol: float, max_iter: int) -> NDArray:
    """Negative eigenvalues of ``z - eps_s(z)`` at real z inside a gap; omega2 shape=(n_k, n_z) (real chains)."""
    n_k, n_z = omega2.shape
    rows = np.repeat(np.arange(n_k), n_z)
    count = _row_counts(blocks, ScaledChains(blocks.surface, blocks.bulk, blocks.inward), rows, omega2.reshape(-1),
                        tol=tol, max_iter=max_iter)
    if np.any(count < 0):
        raise ConvergenceError(f"{int(np.sum(count < 0))} of {count.size} points lie on the bulk continuum "
                               "(a propagating channel: no surface count at zero broadening)")
    return count.reshape(n_k, n_z)


def _row_counts(blocks: SurfaceBlocks, scaled: ScaledChains, rows: NDArray, z: NDArray, *, tol: float,
                max_iter: int) -> NDArray:
    """``n_-(F(z_i))`` of chain ``rows[i]`` for every i, -1 where z_i is on the bulk continuum.

    The decimation answers almost everywhere; where it does not converge in floating point
    (next to a clamped-chain state a doubling step meets a nearly singular block, and which
    points do depends on the BLAS kernel's rounding) the inertia is read from the decaying
    basis instead (:func:`._transfer.transfer_negative_count`, the same matrix up to a
    congruence), and only a point with a propagating channel is on the continuum.
    """
    z = np.asarray(z, dtype=float)
    eps_s, failed = decimation_rows(blocks.surface[rows].copy(), blocks.bulk[rows].copy(),
                                    blocks.inward[rows].copy(), z, scaled.scale[rows], tol=tol, max_iter=max_iter)
    eps_s[failed] = 0.0
    F = z[:, None, None] * np.eye(eps_s.shape[-1]) - eps_s
    count = np.sum(np.linalg.eigvalsh(F) < 0, axis=-1)
    if failed.size:
        count[failed], _ = transfer_negative_count(scaled.rows(rows[failed]), z[failed] / scaled.scale[rows[failed]])
    return count


def _decaying_basis_complex(blocks: SurfaceBlocks, omega2: float, previous: NDArray | None = None) -> NDArray:
    """Orthonormal complex basis of the decaying Bloch solutions of a complex Hermitian chain, shape=(2n, n).

    As :func:`_decaying_basis` (complex QZ; the coupling to the layer inward is ``T^H``), with
    the U(1) freedom of the basis fixed by parallel transport: ``det(previous^H basis)`` is
    made real and positive, so ``det`` of any fixed linear image of it is continuous in z.
    """
    from scipy.linalg import ordqz

    scale = np.abs(blocks.bulk[0]).max()
    D0, T = blocks.bulk[0] / scale, np.conj(np.swapaxes(blocks.inward[0], 0, 1)) / scale  # T: coupling outward
    n = D0.shape[0]
    eye, zero = np.eye(n), np.zeros((n, n))
    A = np.block([[zero, eye], [-np.conj(T.T), (omega2 / scale) * eye - D0]])
    B = np.block([[eye, zero], [zero, T]])
    *_, Z = ordqz(A, B, sort="ouc", output="complex")
    basis = Z[:, :n]
    if previous is not None:
        overlap = np.linalg.det(np.conj(previous.T) @ basis)
        basis = basis.copy()
        basis[:, 0] *= np.conj(overlap) / max(abs(overlap), 1e-300)
    return basis


#: Smallest singular value of the outer half of the orthonormal decaying basis accepted as a zero.
CLAMPED_ZERO_TOL = 1e-6


def _clamped_states_complex(blocks: SurfaceBlocks, lo: float, hi: float, n_grid: int, rtol: float) -> NDArray:
    """omega^2 of the clamped-chain states of a complex Hermitian chain in (lo, hi).

    With the basis carried by parallel transport, ``d(z) = det Z_out(z)`` is a continuous
    complex function; at a clamped-chain state it passes through zero linearly, so its
    phase turns by pi between the two sides.  Steps are halved as in :func:`_clamped_states`
    (neighbouring subspaces overlapping by less than :data:`MIN_SUBSPACE_OVERLAP`); a step
    whose ``Re(d_b conj(d_a)) < 0`` is bisected on that sign, and the root is kept only if
    ``Z_out`` is singular there (smallest singular value below :data:`CLAMPED_ZERO_TOL`), so
    a fast turn of the phase without a zero is not counted.
    """
    n = blocks.bulk.shape[-1]
    grid = list(np.linspace(lo, hi, max(n_grid, MIN_CLAMPED_SAMPLES)))
    basis = _decaying_basis_complex(blocks, grid[0])
    zs, values, bases = [grid[0]], [np.linalg.det(basis[n:])], [basis]
    pending = grid[1:][::-1]
    while pending:
        z = pending.pop()
        b = _decaying_basis_complex(blocks, z, bases[-1])
        if abs(np.linalg.det(np.conj(bases[-1].T) @ b)) < MIN_SUBSPACE_OVERLAP and (z - zs[-1]) > rtol * z:
            pending += [z, 0.5 * (zs[-1] + z)]
            continue
        zs.append(z), values.append(np.linalg.det(b[n:])), bases.append(b)
    values = np.array(values)
    roots = []
    for c in np.flatnonzero((values[1:] * np.conj(values[:-1])).real < 0):
        a, b, da, ref = zs[c], zs[c + 1], values[c], bases[c]
        while (b - a) > rtol * b:
            mid = 0.5 * (a + b)
            basis = _decaying_basis_complex(blocks, mid, ref)
            if (np.linalg.det(basis[n:]) * np.conj(da)).real > 0:
                a = mid
            else:
                b = mid
        basis = _decaying_basis_complex(blocks, 0.5 * (a + b), ref)
        if np.linalg.svd(basis[n:], compute_uv=False)[-1] < CLAMPED_ZERO_TOL:
            roots.append(0.5 * (a + b))
    return np.array(roots)


def surface_state_frequencies(model, k_pi_over_a: ArrayLike, termination: str = "free", *, side: str = "top",
                              gaps_hz=None, n_grid: int = 64, rtol: float = 1e-14, edge_rtol: float = EDGE_RTOL,
                              tol: float = 1e-14, max_iter: int = 200,
                              sector: str | None = None, surface="001") -> list[tuple[float, float, NDArray]]:
    """Every surface-state frequency inside the projected gaps at one k∥ (poles of ``G_s``).

    Counts ``n_-(F(z)) - P(z)`` (module docstring: negative eigenvalues of
    ``F(z) = z - eps_s(z)`` at real z, minus the clamped-chain states below z, a count
    that falls by one at every surface state and never rises) on a grid across each
    gap and bisects every drop: no broadening, no peak fitting, machine-precision
    roots, for free, wall and fixed terminations alike.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
    termination : {"free", "wall", "fixed"}
    side : {"top", "bottom"}
    gaps_hz : sequence of (lower, upper) or None
        Gaps to search; None: every gap of :func:`projected_bands` (the unbounded gap above
        the top band is searched up to twice its lower edge).
    n_grid : int
        Count samples per gap (default 64); two states closer than a grid step are still
        both found (the count changes by 2).
    rtol : float
        Relative bisection tolerance on omega^2 (default 1e-14).
    edge_rtol : float
        Gap edges are pulled in by this fraction of the upper edge (default :data:`EDGE_RTOL`,
        1e-7); a state closer than that to a band edge (decaying over more than ~3e3 layers)
        is not reported.
    sector : {None, "even", "odd"}
        On a mirror line: only the states of that mirror sector (:mod:`.sectors`).  None
        (default) searches each sector separately there and merges them (everywhere
        else, the whole problem).  A gap given in ``gaps_hz`` may be a gap of one sector
        only; then only that sector can be searched in it.  Every cut has its mirror lines
        (:func:`.sectors.mirror_line`).
    surface : {"001", "110", "111"}
        The cut (default "001").  (110) block rows are two layers; the complex Hermitian
        (111) chain is counted through its real embedding (:meth:`SurfaceBlocks.real_embedding`,
        every state twice, the pairs merged).

    Returns
    -------
    list of (lower_hz, upper_hz, frequencies_hz)
        One entry per gap searched, with the surface-state frequencies in it (ascending,
        a degenerate pair repeated).
    """
    return [(lo, hi, f) for lo, hi, f, _ in _surface_states(model, k_pi_over_a, termination, side, gaps_hz,
                                                             n_grid, rtol, edge_rtol, tol, max_iter, sector,
                                                             surface)]


def surface_state_sectors(model, k_pi_over_a: ArrayLike, termination: str = "free", *, side: str = "top",
                          gaps_hz=None, **options) -> list[tuple[float, float, NDArray, NDArray]]:
    """As :func:`surface_state_frequencies`, with the mirror sector of every state.

    Returns
    -------
    list of (lower_hz, upper_hz, frequencies_hz, sectors)
        ``sectors`` is an object array of ``"even"`` / ``"odd"`` (None off mirror lines),
        aligned with ``frequencies_hz``.
    """
    return surface_states_by_terminations(model, k_pi_over_a, (termination,), side=side, gaps_hz=gaps_hz,
                                          **options)[termination]


def surface_states_by_terminations(model, k_pi_over_a: ArrayLike, terminations=None, *, side: str = "top",
                                   gaps_hz=None, **options) -> dict:
    """:func:`surface_state_sectors` for several terminations at once: ``{termination: [...]}``.

    Every chain (termination x mirror sector x gap) is one row of a single batched pole search
    (:func:`chain_poles`), and the clamped-chain scans they share (one per sector and gap: they do
    not depend on the termination) are one batched scan: the same numbers as one call per
    termination, in a third of the time for the three terminations of a persistence check.

    Parameters
    ----------
    terminations : sequence of {"free", "wall", "fixed"} or None
        Default all three.
    side, gaps_hz, options
        As :func:`surface_state_sectors`.
    """
    from ..assembly import TERMINATIONS

    keys = ("n_grid", "rtol", "edge_rtol", "tol", "max_iter", "sector", "surface")
    unknown = set(options) - set(keys)
    if unknown:
        raise ParameterError(f"unknown option(s) {sorted(unknown)}; expected some of {keys}")
    o = {"n_grid": 64, "rtol": 1e-14, "edge_rtol": EDGE_RTOL, "tol": 1e-14, "max_iter": 200, "sector": None,
         "surface": "001", **options}
    terminations = TERMINATIONS if terminations is None else tuple(terminations)
    return _surface_states(model, k_pi_over_a, terminations, side, gaps_hz, *(o[key] for key in keys))


def searchable_gaps(gaps) -> list[tuple[float, float]]:
    """``(lower_hz, upper_hz)`` of projected gaps as the pole search takes them: the unbounded gap above
    the top band up to twice its lower edge."""
    return [(g.lower_hz, g.upper_hz if np.isfinite(g.upper_hz) else 2.0 * g.lower_hz) for g in gaps]


def _surface_states(model, k_pi_over_a, termination, side, gaps_hz, n_grid, rtol, edge_rtol, tol, max_iter,
                    sector, surface="001"):
    """:func:`_surface_states_of` of one termination (a str) or ``{termination: ...}`` of a tuple of them."""
    several = not isinstance(termination, str)
    with blas_threads(1, scipy=False):  # hundreds of batched 6 x 6 (12 x 12) inversions and QZ steps
        found = _surface_states_of(model, k_pi_over_a, tuple(termination) if several else (termination,), side,
                                   gaps_hz, n_grid, rtol, edge_rtol, tol, max_iter, sector, surface)
    return found if several else found[termination]


def _surface_states_of(model, k_pi_over_a, terminations, side, gaps_hz, n_grid, rtol, edge_rtol, tol, max_iter,
                       sector, surface):
    from ..lattice.cuts import surface_cut
    from .projected import projected_bands
    from .sectors import SECTORS, mirror_line, sector_line

    k = finite_array("k∥", k_pi_over_a, (2,))
    if k.ndim != 1:
        raise ParameterError(f"k∥ must be one point (kx, ky), got shape {k.shape}")
    n_grid = integer("n_grid", n_grid, minimum=2)
    cut = surface_cut(surface)
    # On a mirror line of the cut's zone every sector is searched on its own (docs/model.md §8).
    line = mirror_line(k, surface=cut)
    if sector is not None:
        sector_line(k, sector, cut)
    if gaps_hz is None:
        gaps_hz = searchable_gaps(projected_bands(model, k, surface=cut).gaps)
    names = [None] if line is None else list(SECTORS if sector is None else (sector,))
    bases = {s: line.row_basis(s, cut.max_jump) for s in names} if line is not None else {}
    chains = []  # (termination, gap, sector, blocks): the order the results are read in
    for termination in terminations:
        full = surface_blocks(model, k, termination, side, cut)
        parts = [(None, full)] if line is None else [(s, full.sector(bases[s])) for s in names]
        chains += [(termination, g, name, blocks) for g in range(len(gaps_hz)) for name, blocks in parts]
    states = _states_in([blocks for *_, blocks in chains], [gaps_hz[g] for _, g, _, _ in chains], n_grid, rtol,
                        edge_rtol, tol, max_iter)
    out = {}
    for termination in terminations:
        found = []
        for g, (lower, upper) in enumerate(gaps_hz):
            mine = [(name, f) for (t, gi, name, _), f in zip(chains, states) if t == termination and gi == g]
            for name, f in mine:
                if f is None:
                    raise ConvergenceError(f"the gap {lower:.9g}-{upper:.9g} Hz holds a propagating bulk channel (a "
                                           "band extreme inside it): it is not a projected gap, no surface count there")
            f = np.concatenate([f for _, f in mine]) if mine else np.zeros(0)
            labels = [name for name, fs in mine for _ in range(len(fs))]
            order = np.argsort(f, kind="stable")
            found.append((lower, upper, f[order], np.array(labels, dtype=object)[order]))
        out[termination] = found
    return out


#: Largest pull-in of a gap edge (relative) tried where the count cannot be made next to it.
MAX_EDGE_RTOL = 1e-5
#: Cells a surface-state bracket is cut into per step (:func:`chain_poles`).
MULTISECTION = 16
#: A surface block within this fraction of the bulk block's size of the bulk block is the fixed
#: termination (D_s = D0): designs assembled from per-stiffness parts carry rounding of that order.
FIXED_RTOL = 1e-12


def _countable_edges(blocks: SurfaceBlocks, scaled: ScaledChains, lo: NDArray, hi: NDArray, edge_rtol: float,
                     tol: float, max_iter: int) -> tuple[NDArray, NDArray]:
    """Every row's gap ``(lo, hi)`` (omega^2) pulled in by ``edge_rtol``, and further (x10 per try, up to
    :data:`MAX_EDGE_RTOL`) where even the decaying basis finds a propagating channel at the edge (the
    slowest channel's decay length diverges there).  A state closer than that to an edge is not reported."""
    out = []
    for sign, edge in ((1.0, lo), (-1.0, hi)):
        pull = np.full(lo.shape, float(edge_rtol))
        todo = np.arange(lo.size)
        while todo.size:
            bad = _row_counts(blocks, scaled, todo, edge[todo] + sign * pull[todo] * hi[todo], tol=tol,
                              max_iter=max_iter) < 0
            todo = todo[bad]
            todo = todo[pull[todo] * 10.0 < MAX_EDGE_RTOL * (1 + 1e-9)]
            pull[todo] *= 10.0
        out.append(edge + sign * pull * hi)
    return out[0], out[1]


def _clamped_below(clamped: list, rows: NDArray, z: NDArray) -> NDArray:
    """``P(z_i)``: clamped-chain states of chain ``rows[i]`` at or below ``z_i``."""
    out = np.zeros(z.shape, np.int64)
    for i in np.unique(rows):
        mine = rows == i
        out[mine] = np.searchsorted(clamped[i], z[mine], side="right")
    return out


def real_clamped_states(blocks: SurfaceBlocks, lo: NDArray, hi: NDArray, n_grid: int = 64,
                        rtol: float = 1e-14) -> list[NDArray]:
    """omega^2 of the clamped-chain states of every real chain (row) in its ``(lo, hi)``."""
    scaled = ScaledChains(blocks.surface, blocks.bulk, blocks.inward)
    found = clamped_states(scaled, lo / scaled.scale, hi / scaled.scale, n_grid, rtol)
    return [f * s for f, s in zip(found, scaled.scale)]


def chain_poles(blocks: SurfaceBlocks, lo: NDArray, hi: NDArray, *, clamped=None, n_grid: int = 64,
                rtol: float = 1e-14, edge_rtol: float = EDGE_RTOL, tol: float = 1e-14,
                max_iter: int = 200, edges_pulled: bool = False) -> tuple[list[NDArray], NDArray]:
    """Surface states of a batch of real semi-infinite chains, one gap per chain: the pole search.

    This is the one pole finder of the package: :func:`surface_state_frequencies` calls it with
    one chain (one k∥, one sector), the design sweeps (:mod:`slabmodes.design`) with one chain per
    design.  It counts ``n_-(F(z)) - P(z)`` (module docstring) on ``n_grid`` points across every
    gap, all chains in one batched decimation, and multisects every drop of the count, all
    brackets of all chains at once.

    Parameters
    ----------
    blocks : SurfaceBlocks
        Real blocks, one chain per row (``n_rows``).
    lo, hi : ndarray, shape=(n_rows,)
        Gap edges, omega^2 (pulled in by ``edge_rtol`` here, :func:`_countable_edges`).
    clamped : list of ndarray or None
        The clamped-chain states (omega^2) of every row inside its pulled gap, if known (the
        complex (111) chain supplies those of the complex chain for its real embedding); None:
        found here (:func:`real_clamped_states`).
    n_grid, rtol, edge_rtol, tol, max_iter
        As :func:`surface_state_frequencies`.
    edges_pulled : bool
        ``lo``, ``hi`` are already pulled in (:func:`_countable_edges`): use them as given.

    Returns
    -------
    poles : list of ndarray
        Per row, the ascending omega^2 of its surface states (a degenerate pair repeated).
    continuum : ndarray of bool, shape=(n_rows,)
        Rows with a propagating channel inside the given gap (the gap is not a gap there: a band
        extreme was missed); they get no states.
    """
    with blas_threads(1, scipy=False):  # thousands of batched 6 x 6 (12 x 12) inversions and eigenproblems
        return _chain_poles(blocks, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), clamped, n_grid, rtol,
                            edge_rtol, tol, max_iter, edges_pulled)


def _chain_poles(blocks, lo, hi, clamped, n_grid, rtol, edge_rtol, tol, max_iter, edges_pulled):
    r = lo.size
    scaled = ScaledChains(blocks.surface, blocks.bulk, blocks.inward)
    poles = [np.zeros(0) for _ in range(r)]
    continuum = np.zeros(r, bool)
    usable = np.flatnonzero(np.isfinite(lo) & np.isfinite(hi) & (hi > lo))
    if usable.size == 0:
        return poles, continuum
    lo, hi = lo.copy(), hi.copy()
    if not edges_pulled:
        lo[usable], hi[usable] = _countable_edges(blocks, scaled, lo[usable], hi[usable], edge_rtol, tol, max_iter)
    usable = usable[hi[usable] > lo[usable]]
    if clamped is None:
        clamped = [np.zeros(0) for _ in range(r)]
        if usable.size:
            sub = SurfaceBlocks(blocks.surface[usable], blocks.bulk[usable], blocks.inward[usable])
            for i, f in zip(usable, _clamped_cached(_batch_clamped, sub, lo[usable], hi[usable], n_grid, rtol)):
                clamped[i] = f
    # Fixed termination: the chain under the surface layer is the chain itself, so its states are
    # exactly the clamped-chain states (the count would read n_-(F) where its pole and its zero
    # coincide, which rounding splits).
    fixed = np.abs(blocks.surface[usable] - blocks.bulk[usable]).max(axis=(1, 2)) <= FIXED_RTOL * scaled.scale[usable]
    for i in usable[fixed]:
        poles[i] = np.sort(clamped[i])
    idx = usable[~fixed]
    if idx.size == 0:
        return poles, continuum
    grid = lo[idx, None] + (hi - lo)[idx, None] * np.linspace(0.0, 1.0, n_grid)[None, :]
    rows = np.repeat(idx, n_grid)
    raw = _row_counts(blocks, scaled, rows, grid.ravel(), tol=tol, max_iter=max_iter)
    count = (raw - _clamped_below(clamped, rows, grid.ravel())).reshape(idx.size, n_grid)
    leak = np.any(raw.reshape(idx.size, n_grid) < 0, axis=1)
    continuum[idx[leak]] = True
    # A drop of the count by m across a cell is m surface states: one bracket per state, all run at
    # once (target: the smallest z with count <= count_left - j).
    drop = np.where(leak[:, None], 0, np.maximum(count[:, :-1] - count[:, 1:], 0))
    row_of, cell = np.nonzero(drop)
    m = drop[row_of, cell]
    row_of, cell = np.repeat(row_of, m), np.repeat(cell, m)
    j = np.concatenate([np.arange(1, k + 1) for k in m]) if m.size else np.zeros(0, np.int64)
    target = count[row_of, cell] - j
    left, right = grid[row_of, cell].copy(), grid[row_of, cell + 1].copy()
    chain_of = idx[row_of]
    # Multisection: each step counts at MULTISECTION - 1 interior points of every bracket in one
    # batched decimation (whose cost is mostly per call), and keeps the cell where the count first
    # reaches the target: log2(MULTISECTION) bits per step instead of bisection's one.
    frac = np.arange(1, MULTISECTION) / MULTISECTION
    active = np.flatnonzero((right - left) > rtol * right)
    while active.size:
        points = left[active, None] + (right - left)[active, None] * frac[None, :]
        on = np.repeat(chain_of[active], frac.size)
        raw = _row_counts(blocks, scaled, on, points.ravel(), tol=tol, max_iter=max_iter)
        bad = np.any(raw.reshape(points.shape) < 0, axis=1)
        continuum[chain_of[active[bad]]] = True
        below = (raw - _clamped_below(clamped, on, points.ravel())).reshape(points.shape) <= target[active, None]
        first = np.where(below.any(axis=1), np.argmax(below, axis=1), frac.size)  # cell index 0 .. K-1
        edges = np.concatenate([left[active, None], points, right[active, None]], axis=1)
        rows_a = np.arange(active.size)
        left[active], right[active] = edges[rows_a, first], edges[rows_a, first + 1]
        active = active[~bad]
        active = active[(right[active] - left[active]) > rtol * right[active]]
    roots = 0.5 * (left + right)
    for i in idx[~leak]:
        if not continuum[i]:
            poles[i] = np.sort(roots[chain_of == i])
    return poles, continuum


def _states_in(chains: list, gaps_hz: list, n_grid, rtol, edge_rtol, tol, max_iter) -> list:
    """Surface-state frequencies (Hz) of semi-infinite chains, chain i in gap ``gaps_hz[i]`` (lower, upper):
    None for a chain whose gap holds a propagating channel (it is not a gap there).

    The chains of one block size are rows of one batched edge pull-in and pole search, each row's
    arithmetic its own (the same numbers as one chain at a time).  A complex Hermitian chain
    ((111)) is counted through its real embedding, where every state appears twice: its
    clamped-chain states come from the complex chain itself (:func:`_clamped_states_complex`),
    repeated, and the roots found are merged in pairs.
    """
    out = [np.zeros(0) for _ in chains]
    real = [c.real_embedding() if c.is_complex else c for c in chains]
    for size in sorted(set(c.bulk.shape[-1] for c in real)):
        rows = [i for i, c in enumerate(real) if c.bulk.shape[-1] == size]
        chain = SurfaceBlocks(*(np.concatenate([getattr(real[i], part) for i in rows])
                                for part in ("surface", "bulk", "inward")))
        scaled = ScaledChains(chain.surface, chain.bulk, chain.inward)
        edges = np.array([hz_to_omega2([max(gaps_hz[i][0], 0.0), gaps_hz[i][1]]) for i in rows]).reshape(-1, 2)
        low, high = _countable_edges(chain, scaled, edges[:, 0].copy(), edges[:, 1].copy(), edge_rtol, tol, max_iter)
        countable = [j for j in range(len(rows)) if high[j] > low[j]]
        clamped = [np.zeros(0) for _ in rows]
        plain = [j for j in countable if not chains[rows[j]].is_complex]
        for j, f in zip(plain, _clamped_of([chains[rows[j]] for j in plain], [float(low[j]) for j in plain],
                                           [float(high[j]) for j in plain], n_grid, rtol)):
            clamped[j] = f
        for j in countable:
            if chains[rows[j]].is_complex:
                clamped[j] = np.repeat(_clamped_cached(_clamped_states_complex, chains[rows[j]], float(low[j]),
                                                       float(high[j]), n_grid, rtol), 2)
        found, continuum = chain_poles(chain, low, high, clamped=clamped, n_grid=n_grid, rtol=rtol, tol=tol,
                                       max_iter=max_iter, edges_pulled=True)
        for j in countable:
            i = rows[j]
            if continuum[j]:
                out[i] = None
                continue
            f = omega2_to_hz(found[j])
            out[i] = f[::2] if chains[i].is_complex else f
    return out


def _clamped_states(blocks: SurfaceBlocks, lo: float, hi: float, n_grid: int, rtol: float) -> NDArray:
    """omega^2 of the clamped-chain states of one real chain in (lo, hi) (:func:`._transfer.clamped_states`)."""
    return real_clamped_states(blocks, np.array([lo]), np.array([hi]), n_grid, rtol)[0]


#: Clamped-chain states kept (they depend on the bulk chain only, so the free, wall and fixed
#: terminations of one k∥ and gap share them, and so do the terminations of one batch of designs:
#: the scan is two thirds of a persistence check).
CLAMPED_CACHE_SIZE = 32
_CLAMPED: dict = {}


def _clamped_key(scan, blocks: SurfaceBlocks, lo, hi, n_grid: int, rtol: float) -> tuple:
    return (scan.__name__, blocks.bulk.dtype.str, blocks.bulk.shape, blocks.bulk.tobytes(), blocks.inward.tobytes(),
            np.asarray(lo, dtype=float).tobytes(), np.asarray(hi, dtype=float).tobytes(), int(n_grid), float(rtol))


def _remember(key: tuple, found):
    while len(_CLAMPED) >= CLAMPED_CACHE_SIZE:
        _CLAMPED.pop(next(iter(_CLAMPED)))
    _CLAMPED[key] = found


def _recalled(key: tuple):
    found = _CLAMPED[key]
    return [f.copy() for f in found] if isinstance(found, list) else found.copy()


def _clamped_cached(scan, blocks: SurfaceBlocks, lo, hi, n_grid: int, rtol: float):
    """``scan(blocks, lo, hi, n_grid, rtol)`` remembered by the bulk chains and the intervals."""
    key = _clamped_key(scan, blocks, lo, hi, n_grid, rtol)
    if key not in _CLAMPED:
        _remember(key, scan(blocks, lo, hi, n_grid, rtol))
    return _recalled(key)


def _clamped_of(chains: list, lo: list, hi: list, n_grid: int, rtol: float) -> list:
    """:func:`_clamped_states` of every real one-row chain ``chains[i]`` in ``(lo[i], hi[i])``, remembered per
    chain as :func:`_clamped_cached` does; the chains not remembered yet are scanned in one batch (each row's
    numbers its own), a bulk chain shared by several terminations once."""
    keys = [_clamped_key(_clamped_states, c, a, b, n_grid, rtol) for c, a, b in zip(chains, lo, hi)]
    known = {key: _CLAMPED[key] for key in keys if key in _CLAMPED}
    todo = {}
    for i, key in enumerate(keys):
        if key not in known:
            todo.setdefault(key, i)
    if todo:
        rows = list(todo.values())
        batch = SurfaceBlocks(*(np.concatenate([getattr(chains[i], part) for i in rows])
                                for part in ("surface", "bulk", "inward")))
        found = real_clamped_states(batch, np.array([lo[i] for i in rows]), np.array([hi[i] for i in rows]),
                                    n_grid, rtol)
        for key, f in zip(todo, found):
            known[key] = f
            _remember(key, f)
    return [known[key].copy() for key in keys]


def _batch_clamped(blocks: SurfaceBlocks, lo: NDArray, hi: NDArray, n_grid: int, rtol: float) -> list[NDArray]:
    return real_clamped_states(blocks, lo, hi, n_grid, rtol)


def evanescent_decay_lengths(model, k_pi_over_a: ArrayLike, frequencies_hz: ArrayLike, *,
                             sector: str | None = None, surface="001") -> NDArray[np.float64]:
    """Amplitude decay lengths (layers) of the bulk evanescent channels at each frequency.

    Solutions ``u_l = lambda^l u`` of the layer chain obey
    ``T^T u_{l-1} + (D0 - omega^2) u_l + T u_{l+1} = 0``: a 12x12 linear eigenproblem for
    the transfer factor lambda (companion form with ``T^-1``, batched over frequencies).
    Each channel decays over ``1 / |ln |lambda||`` layers; inside a projected gap
    all are finite, and a surface state's tail is made of them.  Where ``T`` is singular
    the generalised pencil is used instead (channels that cannot propagate get length 0).

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
    frequencies_hz : array_like, shape=(n_f,)
    sector : {None, "even", "odd"}
        On a mirror line of the cut: only the channels of that mirror sector (three per layer of a block row).
    surface : {"001", "110", "111"}
        The cut (default "001").  For (110) the chain of two-layer block rows is used and its
        lengths are converted to layers (a block-row factor Lambda = lambda^2).

    Returns
    -------
    ndarray, shape=(n_f, 6 J) (or (n_f, 3) for one sector; J = 2 for (110), else 1)
        The distinct decay lengths per frequency (each |lambda| and 1/|lambda| give the
        same length), longest first; inf for a propagating channel (on a bulk band).
    """
    k = finite_array("k∥", k_pi_over_a, (2,))
    if k.ndim != 1:
        raise ParameterError(f"k∥ must be one point (kx, ky), got shape {k.shape}")
    f = np.atleast_1d(finite_array("frequencies_hz", frequencies_hz, ()))
    from ..lattice.cuts import surface_cut

    cut = surface_cut(surface)
    blocks = surface_blocks(model, k, surface=cut)
    if sector is not None:
        from .sectors import sector_line

        blocks = blocks.sector(sector_line(k, sector, cut).row_basis(sector, cut.max_jump))
    D0, T = blocks.bulk[0], np.conj(np.swapaxes(blocks.inward[0], 0, 1))  # T couples row l to l+1
    n = D0.shape[0]
    z = (TWO_PI * f) ** 2
    if np.linalg.cond(T) > 1e12:
        # Singular coupling (e.g. on the (001) zone edge X̄-M̄): the pencil A x = lambda B x of
        # :func:`_decaying_basis`, which needs no inverse; its infinite and zero lambda are
        # channels that do not propagate at all (length 0).
        from scipy.linalg import eigvals

        scale = np.abs(D0).max()
        eye, zero = np.eye(n), np.zeros((n, n))
        B = np.block([[eye, zero], [zero, T / scale]])
        lam = np.array([eigvals(np.block([[zero, eye], [-np.conj(T.T) / scale, (zi * eye - D0) / scale]]), B)
                        for zi in z])
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.abs(np.log(np.abs(lam)))
        rate[~np.isfinite(rate)] = np.inf
    else:
        Tinv = np.linalg.inv(T)
        companion = np.zeros((f.size, 2 * n, 2 * n), dtype=np.result_type(T, float))
        companion[:, :n, n:] = np.eye(n)
        companion[:, n:, :n] = -Tinv @ np.conj(T.T)
        companion[:, n:, n:] = -(Tinv @ D0)[None] + z[:, None, None] * Tinv[None]
        rate = np.abs(np.log(np.abs(np.linalg.eigvals(companion))))
    rate = np.sort(rate, axis=1)  # pairs lambda, 1/lambda* share a rate
    with np.errstate(divide="ignore"):
        length = cut.max_jump / rate[:, ::2]  # rates per block row of J layers
    length[rate[:, ::2] < 1e-9] = np.inf
    return np.sort(length, axis=1)[:, ::-1]

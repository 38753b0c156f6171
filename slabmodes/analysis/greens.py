"""Semi-infinite surface Green's function by Sancho-Rubio decimation on the 6x6 layer blocks.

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
surface state (a pole of ``G_s``).  The number of negative eigenvalues of F is
therefore a Sylvester-type count of surface states below z, and bisection on
that count finds every surface-state frequency to machine precision.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, finite_array, integer, real_number
from ..errors import ConvergenceError, ParameterError
from ..units import TWO_PI, hz_to_omega2, omega2_to_hz

__all__ = ["SIDES", "SurfaceBlocks", "surface_blocks", "surface_green", "spectral_function",
           "surface_state_frequencies", "evanescent_decay_lengths"]

SIDES = ("top", "bottom")

# Indices into LayerBlocks.diagonal (interior, bottom, top, single).
_INTERIOR, _BOTTOM, _TOP = 0, 1, 2


@dataclass(frozen=True)
class SurfaceBlocks:
    """The three 6x6 blocks of a semi-infinite (001) crystal at a batch of k∥.

    Mass-scaled real gauge (eigenvalues omega^2 in rad^2/s^2).

    Attributes
    ----------
    surface : ndarray, shape=(n_k, 6, 6)
        Diagonal block of the surface layer (termination included).
    bulk : ndarray, shape=(n_k, 6, 6)
        Diagonal block of every deeper layer.
    inward : ndarray, shape=(n_k, 6, 6)
        Coupling of a layer (rows) to the next layer away from the surface (columns).
    """

    surface: NDArray[np.float64]
    bulk: NDArray[np.float64]
    inward: NDArray[np.float64]


def surface_blocks(model, k_pi_over_a: ArrayLike, termination: str = "free", side: str = "top") -> SurfaceBlocks:
    """Blocks of the semi-infinite crystal under one surface, from :meth:`FinalizedSlab.layer_blocks`.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(n_k, 2) or (2,)
    termination : {"free", "wall", "fixed"}
    side : {"top", "bottom"}
        ``"top"``: the crystal fills z below the surface; ``"bottom"``: above it.
    """
    from ..assembly import Slab, TERMINATIONS

    choice("termination", termination, TERMINATIONS)
    choice("side", side, SIDES)
    k = np.atleast_2d(finite_array("k∥", k_pi_over_a, (2,)))
    blocks = Slab(3, top=termination, bottom=termination, model=model).finalized().layer_blocks(k)
    if side == "top":
        # The top layer couples to the layer below it through the transpose of the upward block.
        return SurfaceBlocks(blocks.diagonal[:, _TOP], blocks.diagonal[:, _INTERIOR],
                             np.swapaxes(blocks.upper, -1, -2))
    return SurfaceBlocks(blocks.diagonal[:, _BOTTOM], blocks.diagonal[:, _INTERIOR], blocks.upper)


def _decimate(blocks: SurfaceBlocks, z: NDArray, *, tol: float, max_iter: int) -> NDArray:
    """``eps_s(z)`` of the decimation, shape=(n_k, n_z, 6, 6); z has shape (n_k, n_z) (real or complex).

    Converged entries are dropped from the active set so that slow points (near band
    edges) do not make the whole batch pay.
    """
    n_k, n_z = z.shape
    dtype = np.result_type(z.dtype, blocks.surface.dtype)
    shape = (n_k, n_z, 6, 6)
    eps_s = np.broadcast_to(blocks.surface[:, None], shape).astype(dtype).reshape(-1, 6, 6)
    eps = np.broadcast_to(blocks.bulk[:, None], shape).astype(dtype).reshape(-1, 6, 6)
    alpha = np.broadcast_to(blocks.inward[:, None], shape).astype(dtype).reshape(-1, 6, 6)
    beta = np.swapaxes(alpha, -1, -2).copy()  # Hermitian structure: real gauge, so a transpose
    zz = z.reshape(-1)[:, None, None] * np.eye(6)
    scale = np.abs(blocks.bulk).max()
    active = np.arange(eps_s.shape[0])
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
        active = active[size > tol * scale]
    else:
        if active.size:
            raise ConvergenceError(f"surface decimation did not converge in {max_iter} steps at "
                                   f"{active.size} of {eps_s.shape[0]} points (z on the bulk continuum "
                                   "with zero broadening?)")
    return eps_s.reshape(shape)


def surface_green(model, k_pi_over_a: ArrayLike, frequencies_hz: ArrayLike, termination: str = "free", *,
                  side: str = "top", broadening_hz: float = 10.0, tol: float = 1e-13,
                  max_iter: int = 200) -> NDArray[np.complex128]:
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

    Returns
    -------
    ndarray, shape=(n_k, n_f, 6, 6), complex128
        Mass-scaled real gauge (units s^2/rad^2).
    """
    f = np.atleast_1d(finite_array("frequencies_hz", frequencies_hz, ()))
    if f.ndim != 1 or np.any(f <= 0):
        raise ParameterError("frequencies_hz must be a 1-D array of positive frequencies")
    gamma = TWO_PI * real_number("broadening_hz", broadening_hz, nonnegative=True)
    blocks = surface_blocks(model, k_pi_over_a, termination, side)
    omega = TWO_PI * f
    z = np.broadcast_to(omega ** 2 + 2j * omega * gamma, (blocks.surface.shape[0], f.size))
    eps_s = _decimate(blocks, z, tol=tol, max_iter=integer("max_iter", max_iter, minimum=1))
    return np.linalg.inv(z[..., None, None] * np.eye(6) - eps_s)


def spectral_function(model, k_pi_over_a: ArrayLike, frequencies_hz: ArrayLike, termination: str = "free", *,
                      side: str = "top", broadening_hz: float = 10.0, tol: float = 1e-13,
                      max_iter: int = 200) -> NDArray[np.float64]:
    """Surface spectral function ``A(k∥, f) = -(1/pi) Im Tr G_s * d(omega^2)/df`` in 1/Hz.

    The trace is over the six mass-scaled DOFs of the surface layer, so A is the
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
                      broadening_hz=broadening_hz, tol=tol, max_iter=max_iter)
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    d_omega2_df = 2.0 * TWO_PI ** 2 * f  # d(omega^2)/df = 2 omega * 2 pi
    return -np.trace(G, axis1=-2, axis2=-1).imag / np.pi * d_omega2_df[None, :]


def _negative_count(blocks: SurfaceBlocks, omega2: NDArray, *, tol: float, max_iter: int) -> NDArray:
    """Negative eigenvalues of ``z - eps_s(z)`` at real z inside a gap; omega2 shape=(n_k, n_z)."""
    eps_s = _decimate(blocks, omega2, tol=tol, max_iter=max_iter)
    F = omega2[..., None, None] * np.eye(6) - eps_s
    return np.sum(np.linalg.eigvalsh(F) < 0, axis=-1)


def surface_state_frequencies(model, k_pi_over_a: ArrayLike, termination: str = "free", *, side: str = "top",
                              gaps_hz=None, n_grid: int = 64, rtol: float = 1e-14, edge_rtol: float = 1e-9,
                              tol: float = 1e-14, max_iter: int = 200) -> list[tuple[float, float, NDArray]]:
    """Every surface-state frequency inside the projected gaps at one k∥ (poles of ``G_s``).

    Counts the negative eigenvalues of ``F(z) = z - eps_s(z)`` (real, ``eta = 0``) on a grid
    across each gap and bisects every change of the count (module docstring): no
    broadening, no peak fitting, machine-precision roots.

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
        Gap edges are pulled in by this relative amount, where the decimation slows
        down; a state closer than that to a band edge is not reported.

    Returns
    -------
    list of (lower_hz, upper_hz, frequencies_hz)
        One entry per gap searched, with the surface-state frequencies in it (ascending,
        a degenerate pair repeated).
    """
    from .projected import projected_bands

    k = finite_array("k∥", k_pi_over_a, (2,))
    if k.ndim != 1:
        raise ParameterError(f"k∥ must be one point (kx, ky), got shape {k.shape}")
    n_grid = integer("n_grid", n_grid, minimum=2)
    if gaps_hz is None:
        gaps_hz = [(g.lower_hz, g.upper_hz if np.isfinite(g.upper_hz) else 2.0 * g.lower_hz)
                   for g in projected_bands(model, k).gaps]
    blocks = surface_blocks(model, k, termination, side)
    found = []
    for lower, upper in gaps_hz:
        lo, hi = hz_to_omega2([max(lower, 0.0), upper])
        lo, hi = lo + edge_rtol * hi, hi - edge_rtol * hi
        if not hi > lo:
            found.append((lower, upper, np.zeros(0)))
            continue
        grid = np.linspace(lo, hi, n_grid)
        count = _negative_count(blocks, grid[None], tol=tol, max_iter=max_iter)[0]
        # A drop of the count by m across a cell is m surface states: one bisection per state,
        # all run at once (target: the smallest z with count <= count_left - j).
        left, right, target = [], [], []
        for c in np.flatnonzero(count[1:] < count[:-1]):
            for j in range(1, count[c] - count[c + 1] + 1):
                left.append(grid[c]), right.append(grid[c + 1]), target.append(count[c] - j)
        left, right, target = map(np.array, (left, right, target))
        while left.size and np.max((right - left) / right) > rtol:
            mid = 0.5 * (left + right)
            below = _negative_count(blocks, mid[None], tol=tol, max_iter=max_iter)[0] <= target
            right = np.where(below, mid, right)
            left = np.where(below, left, mid)
        found.append((lower, upper, np.sort(omega2_to_hz(0.5 * (left + right))) if left.size else np.zeros(0)))
    return found


def evanescent_decay_lengths(model, k_pi_over_a: ArrayLike, frequencies_hz: ArrayLike) -> NDArray[np.float64]:
    """Amplitude decay lengths (layers) of the bulk evanescent channels at each frequency.

    Solutions ``u_l = lambda^l u`` of the layer chain obey
    ``T^T u_{l-1} + (D0 - omega^2) u_l + T u_{l+1} = 0``: a 12x12 linear eigenproblem for
    the transfer factor lambda (companion form with ``T^-1``, batched over frequencies).
    Each channel decays over ``1 / |ln |lambda||`` layers; inside a projected gap
    all are finite, and a surface state's tail is made of them.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
    frequencies_hz : array_like, shape=(n_f,)

    Returns
    -------
    ndarray, shape=(n_f, 6)
        The six distinct decay lengths per frequency (each |lambda| and 1/|lambda| give the
        same length), longest first; inf for a propagating channel (on a bulk band).
    """
    k = finite_array("k∥", k_pi_over_a, (2,))
    if k.ndim != 1:
        raise ParameterError(f"k∥ must be one point (kx, ky), got shape {k.shape}")
    f = np.atleast_1d(finite_array("frequencies_hz", frequencies_hz, ()))
    blocks = surface_blocks(model, k)
    D0, T = blocks.bulk[0], np.swapaxes(blocks.inward[0], 0, 1)  # T couples layer l to l+1
    if np.linalg.cond(T) > 1e12:
        raise ParameterError(f"the interlayer coupling is singular at k∥ = {tuple(k)}; "
                             "evanescent channels need an invertible T")
    Tinv = np.linalg.inv(T)
    z = (TWO_PI * f) ** 2
    companion = np.zeros((f.size, 12, 12))
    companion[:, :6, 6:] = np.eye(6)
    companion[:, 6:, :6] = -Tinv @ T.T
    companion[:, 6:, 6:] = -(Tinv @ D0)[None] + z[:, None, None] * Tinv[None]
    rate = np.abs(np.log(np.abs(np.linalg.eigvals(companion))))
    rate = np.sort(rate, axis=1)  # pairs lambda, 1/lambda* share a rate
    with np.errstate(divide="ignore"):
        length = 1.0 / rate[:, ::2]
    length[rate[:, ::2] < 1e-9] = np.inf
    return np.sort(length, axis=1)[:, ::-1]

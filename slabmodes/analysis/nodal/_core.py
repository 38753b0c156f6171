"""Numerical kernels of the nodal-line finder (private).

Everything works on the real-gauge, mass-scaled bulk matrix ``D(k)`` of
:func:`slabmodes.assembly.bulk_dynamical_matrix` (real symmetric), with
eigenvalues ``omega^2``.  Degeneracies are located on
``omega^2`` differences, which are smooth where the frequency differences are;
the tolerance is checked on frequencies at the end.

Why two kinds of root finding:

* inside a mirror plane ``D`` is block-diagonal in the even/odd sectors of the
  mirror, so a crossing of an even and an odd band is one real condition
  ``lambda_even_i(k) - lambda_odd_j(k) = 0`` (codimension 1 in the plane): a
  curve, refined by Newton projection along the in-plane gradient;
* off mirror planes only PT protects a crossing: the 2x2 real effective
  Hamiltonian ``d0 + dz sz + dx sx`` must have ``dz = dx = 0``, two conditions
  in 3D (codimension 2): a line, refined by minimum-norm Newton on
  ``(dz, dx)`` and followed by predictor-corrector along ``grad dz x grad dx``.
"""
from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from ...assembly._bonds import bond_blocks, mass_diagonal
from ...assembly.bulk import BULK_GAUGE
from ...units import omega2_to_hz
from ._symmetry import fold_to_zone

#: Finite-difference step (pi/a) of dD/dk.  D is a trigonometric polynomial with
#: frequencies pi*|d| <= pi/sqrt(2); central differences err by ~ (pi h)^2 / 6 ~ 2e-11
#: relative at h = 1e-6, while rounding costs ~ eps / h ~ 2e-10: far below what
#: Newton needs (its residual is evaluated exactly, the derivative only steers).
_FD_STEP = 1e-6
#: Newton iterations stop at ``rtol``; a point is accepted at ``ACCEPT_FACTOR * rtol``, so that the
#: last step's rounding (a few ulp of omega^2 times the condition of the root) does not reject it.
ACCEPT_FACTOR = 1e3
#: Guard of a division whose numerator is then zero too (a zero-length step or gradient).
_TINY = 1e-300
#: Newton steps of the plane projection are capped at twice the default grid spacing (pi/a): a
#: longer step means the point left the basin of the contour it started on.
_PLANE_STEP_CAP = 0.05
#: Singular values of the (dz, dx) Jacobian below this fraction of the largest are dropped in the
#: pseudo-inverse: far above the finite-difference noise of a sheet's vanishing row (about 1e-10).
_PINV_CUTOFF = 1e-8
#: Frequencies below 1 Hz (the acoustic zero modes at Γ) are not divided by in relative gaps.
FREQUENCY_FLOOR_HZ = 1.0
#: The x axis helps build a frame around a direction unless the direction is within 26 degrees of it.
_HELPER_AXIS_COS = 0.9


@functools.lru_cache(maxsize=16)  # a session compares a handful of models
def _real_blocks(model) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """k-independent parts of the real-gauge mass-scaled ``D(k)``: bonds (12, 3), D_0, C_b, S_b (6, 6).

    ``D(k) = D_0 + sum_b cos(pi k.d_b) C_b + sin(pi k.d_b) S_b`` with real
    blocks: the root finders call D(k) thousands of times, and real
    arithmetic on precomputed blocks is several times cheaper than the complex
    assembly.  Built from the bond blocks that
    :func:`slabmodes.assembly.bulk_dynamical_matrix` sums, so both agree to rounding (tested).
    """
    bonds, k_self, k_pair = bond_blocks(model)
    scale = BULK_GAUGE / np.sqrt(mass_diagonal(model))
    pair = np.conj(scale)[None, :, None] * k_pair * scale[None, None, :]  # (12, 6, 6) complex
    d0 = (np.conj(scale)[:, None] * k_self.sum(axis=0) * scale[None, :]).real
    # Re(e^{i phi} P) = cos(phi) Re P - sin(phi) Im P
    return bonds, d0, np.ascontiguousarray(pair.real), np.ascontiguousarray(-pair.imag)


def dynamical(model, k: NDArray) -> NDArray:
    """Real-gauge mass-scaled ``D(k)``, shape=(n, 6, 6) for k shape=(n, 3).

    Equal to ``bulk_dynamical_matrix(model, k, gauge="real", mass_scaled=True)`` to rounding.
    """
    bonds, d0, cos_part, sin_part = _real_blocks(model)
    phase = np.pi * (np.atleast_2d(np.asarray(k, dtype=float)) @ bonds.T)  # (n, 12)
    D = np.cos(phase) @ cos_part.reshape(12, 36) + np.sin(phase) @ sin_part.reshape(12, 36)
    return D.reshape(-1, 6, 6) + d0


def dynamical_gradient(model, k: NDArray, directions: NDArray | None = None) -> NDArray:
    """``dD/dk`` along ``directions`` (default the three Cartesian axes).

    Parameters
    ----------
    k : ndarray, shape=(n, 3)
    directions : ndarray, shape=(m, 3), optional

    Returns
    -------
    ndarray, shape=(n, m, 6, 6)
    """
    k = np.atleast_2d(k)
    e = np.eye(3) if directions is None else np.atleast_2d(directions)
    shifted = k[:, None, None, :] + np.array([1.0, -1.0])[None, None, :, None] * _FD_STEP * e[None, :, None, :]
    D = dynamical(model, shifted.reshape(-1, 3)).reshape(len(k), len(e), 2, 6, 6)
    return (D[:, :, 0] - D[:, :, 1]) / (2.0 * _FD_STEP)


def relative_gap(model, k: NDArray, lower_band: NDArray) -> tuple[NDArray, NDArray]:
    """Full-spectrum gap ``(f_{n+1} - f_n) / f_n`` and mean frequency of the pair.

    Parameters
    ----------
    k : ndarray, shape=(n, 3)
    lower_band : ndarray of int, shape=(n,)
        0-based index n of the lower band of the pair.

    Returns
    -------
    gap : ndarray, shape=(n,)
    frequency_hz : ndarray, shape=(n,)
    """
    f = omega2_to_hz(np.linalg.eigvalsh(dynamical(model, k)))
    rows = np.arange(len(f))
    lo, hi = f[rows, lower_band], f[rows, lower_band + 1]
    return (hi - lo) / np.abs(lo), 0.5 * (lo + hi)


def degenerate_pair(model, k: NDArray, frequency_hz: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """The consecutive pair with the smallest relative gap at each k (or the pair at a given frequency).

    Parameters
    ----------
    k : ndarray, shape=(n, 3)
    frequency_hz : ndarray, shape=(n,), optional
        Where the crossing is expected (e.g. a mirror-sector band): the pair
        ``n, n+1`` closest to it is taken.  Needed on high-symmetry lines, where
        another pair (e.g. the transverse acoustic doublet) is degenerate too.

    Returns
    -------
    lower_band : ndarray of int, shape=(n,)
    gap : ndarray, shape=(n,)
        Relative gap ``(f_{n+1} - f_n)/f_n`` of that pair.
    frequency_hz : ndarray, shape=(n,)
    """
    f = omega2_to_hz(np.linalg.eigvalsh(dynamical(model, k)))
    # zero modes at Gamma make the relative gap of bands 0-2 meaningless; they are never nodal lines
    gaps = np.diff(f, axis=1) / np.maximum(np.abs(f[:, :-1]), FREQUENCY_FLOOR_HZ)
    if frequency_hz is None:
        n = np.argmin(gaps, axis=1)
    else:
        target = np.asarray(frequency_hz, dtype=float)[:, None]
        n = np.argmin(np.abs(f[:, :-1] - target) + np.abs(f[:, 1:] - target), axis=1)
    rows = np.arange(len(f))
    return n, gaps[rows, n], 0.5 * (f[rows, n] + f[rows, n + 1])


# --------------------------------------------------------------------------- mirror planes
def sector_eigen(model, k: NDArray, sector: NDArray) -> tuple[NDArray, NDArray]:
    """Eigenpairs of ``D`` restricted to a mirror sector.

    Parameters
    ----------
    k : ndarray, shape=(n, 3)
        Points of the mirror plane.
    sector : ndarray, shape=(6, 3)
        Orthonormal basis of the even (or odd) subspace of the mirror.

    Returns
    -------
    omega2 : ndarray, shape=(n, 3)
    vectors : ndarray, shape=(n, 6, 3)
        Sector eigenvectors embedded in the 6-dimensional space.
    """
    D = dynamical(model, k)
    lam, y = np.linalg.eigh(sector.T @ D @ sector)
    return lam, sector @ y


def refine_plane_crossings(model, k0: NDArray, e1: NDArray, e2: NDArray, even: NDArray, odd: NDArray,
                           i_even: int, j_odd: int, *, iterations: int = 12,
                           rtol: float = 1e-12) -> tuple[NDArray, NDArray]:
    """Newton projection onto ``lambda_even_i = lambda_odd_j`` inside a mirror plane.

    Each point moves along the in-plane gradient of the sector difference
    ``g = lambda_e - lambda_o`` (Hellmann-Feynman: ``dg = v_e.dD.v_e - v_o.dD.v_o``),
    ``k <- k - g grad(g)/|grad(g)|^2``: quadratic convergence on the smooth
    curve, no grid minimum is trusted.

    Parameters
    ----------
    k0 : ndarray, shape=(n, 3)
        Starting points in the plane.
    e1, e2 : ndarray, shape=(3,)
        Orthonormal in-plane directions.
    even, odd : ndarray, shape=(6, 3)
        Sector bases.

    Returns
    -------
    k : ndarray, shape=(n, 3)
    converged : ndarray of bool, shape=(n,)
    """
    k = np.array(k0, dtype=float)
    directions = np.array([e1, e2])
    converged = np.zeros(len(k), dtype=bool)
    for _ in range(iterations):
        lam_e, v_e = sector_eigen(model, k, even)
        lam_o, v_o = sector_eigen(model, k, odd)
        g = lam_e[:, i_even] - lam_o[:, j_odd]
        scale = np.abs(lam_e[:, i_even])
        converged = np.abs(g) <= rtol * scale
        dD = dynamical_gradient(model, k, directions)  # (n, 2, 6, 6)
        ve, vo = v_e[:, :, i_even], v_o[:, :, j_odd]
        grad = (np.einsum("ni,nmij,nj->nm", ve, dD, ve) - np.einsum("ni,nmij,nj->nm", vo, dD, vo))
        norm2 = np.einsum("nm,nm->n", grad, grad)
        step = np.where(norm2 > 0, g / np.where(norm2 > 0, norm2, 1.0), 0.0)[:, None] * grad
        # a Newton step longer than the grid spacing means the point left the basin: cap it
        length = np.linalg.norm(step, axis=1)
        cap = np.minimum(1.0, _PLANE_STEP_CAP / np.maximum(length, _TINY))
        step = np.where(converged[:, None], 0.0, step * cap[:, None])
        k = k - step @ directions
        if converged.all():
            break
    lam_e, _ = sector_eigen(model, k, even)
    lam_o, _ = sector_eigen(model, k, odd)
    converged = np.abs(lam_e[:, i_even] - lam_o[:, j_odd]) <= ACCEPT_FACTOR * rtol * np.abs(lam_e[:, i_even])
    return k, converged


def plane_crossing_gradient(model, k: NDArray, e1: NDArray, e2: NDArray, even: NDArray, odd: NDArray,
                            i_even: int, j_odd: int) -> NDArray:
    """In-plane gradient of ``f_even_i - f_odd_j`` in Hz per (pi/a), shape=(n, 2)."""
    lam_e, v_e = sector_eigen(model, k, even)
    lam_o, v_o = sector_eigen(model, k, odd)
    dD = dynamical_gradient(model, k, np.array([e1, e2]))
    ve, vo = v_e[:, :, i_even], v_o[:, :, j_odd]
    # df/dk = dlambda/dk / (8 pi^2 f)
    f_e, f_o = omega2_to_hz(lam_e[:, i_even]), omega2_to_hz(lam_o[:, j_odd])
    d_e = np.einsum("ni,nmij,nj->nm", ve, dD, ve) / (8 * np.pi**2 * f_e[:, None])
    d_o = np.einsum("ni,nmij,nj->nm", vo, dD, vo) / (8 * np.pi**2 * f_o[:, None])
    return d_e - d_o


# --------------------------------------------------------------------------- generic (PT) lines
def _two_band_frame(D: NDArray, lower_band: int, reference: NDArray | None) -> NDArray:
    """Orthonormal basis (6, 2) of bands n, n+1, rotated to be closest to ``reference``.

    The 2x2 effective Hamiltonian is only a smooth function of k in a frame that
    follows the subspace continuously: the Procrustes rotation removes the
    arbitrary rotation ``eigh`` picks inside a (near-)degenerate pair.
    """
    _, vec = np.linalg.eigh(D)
    frame = vec[:, lower_band:lower_band + 2]
    if reference is not None:
        u, _, vt = np.linalg.svd(frame.T @ reference)
        frame = frame @ (u @ vt)
    return frame


def d_vector(model, k: NDArray, lower_band: int, reference: NDArray | None) -> tuple[NDArray, NDArray, NDArray]:
    """``(dz, dx)`` of the two-band real Hamiltonian at one k and its Jacobian.

    Returns
    -------
    d : ndarray, shape=(2,)
        ``((h00 - h11)/2, h01)``: zero exactly at a degeneracy of bands n, n+1.
    jacobian : ndarray, shape=(2, 3)
        ``d d / d k`` (rad^2/s^2 per pi/a).
    frame : ndarray, shape=(6, 2)
    """
    k = np.asarray(k, dtype=float)
    D = dynamical(model, k[None])[0]
    frame = _two_band_frame(D, lower_band, reference)
    h = frame.T @ D @ frame
    dh = np.einsum("ia,mij,jb->mab", frame, dynamical_gradient(model, k[None])[0], frame)
    d = np.array([0.5 * (h[0, 0] - h[1, 1]), h[0, 1]])
    jac = np.stack([0.5 * (dh[:, 0, 0] - dh[:, 1, 1]), dh[:, 0, 1]])
    return d, jac, frame


def refine_line_point(model, k0: NDArray, lower_band: int, reference: NDArray | None = None, *,
                      rtol: float = 1e-13, iterations: int = 30, max_step: float = 0.05):
    """Minimum-norm Newton onto a PT nodal line: ``(dz, dx) = 0`` from ``k0``.

    The minimum-norm step ``-J^T (J J^T)^-1 d`` is orthogonal to the line (the
    null direction of J), so the point lands on the line near ``k0``.

    Returns
    -------
    k : ndarray, shape=(3,)
    frame : ndarray, shape=(6, 2)
    converged : bool
    """
    k = np.array(k0, dtype=float)
    frame = reference
    for _ in range(iterations):
        d, jac, frame = d_vector(model, k, lower_band, frame)
        scale = abs(dynamical(model, k[None])[0].trace()) / 6.0
        if np.hypot(*d) <= rtol * scale:
            return k, frame, True
        try:
            step = -jac.T @ np.linalg.solve(jac @ jac.T, d)
        except np.linalg.LinAlgError:
            return k, frame, False
        length = np.linalg.norm(step)
        if length > max_step:
            step *= max_step / length
        k = k + step
    d, _, frame = d_vector(model, k, lower_band, frame)
    return k, frame, bool(np.hypot(*d) <= ACCEPT_FACTOR * rtol * abs(dynamical(model, k[None])[0].trace()) / 6.0)


def refine_degenerate_points(model, k0: NDArray, lower_band: NDArray, *, rtol: float = 1e-13,
                             iterations: int = 40, max_step: float = 0.05) -> tuple[NDArray, NDArray]:
    """Batched minimum-norm Newton onto ``(dz, dx) = 0``: lines *and* sheets.

    The step is ``-pinv(J) d`` with the pseudo-inverse cut at 1e-8 of the
    largest singular value: at an isolated line it is the minimum-norm step of
    :func:`refine_line_point`; on a nodal sheet (``J`` of rank 1) it is the
    Newton step along ``grad dz`` only, which lands on the sheet instead of
    dividing by a vanishing singular value.

    Parameters
    ----------
    k0 : ndarray, shape=(n, 3)
    lower_band : ndarray of int, shape=(n,)

    Returns
    -------
    k : ndarray, shape=(n, 3)
    converged : ndarray of bool, shape=(n,)
    """
    k = np.array(np.atleast_2d(k0), dtype=float)
    band = np.broadcast_to(np.asarray(lower_band, dtype=int), (len(k),))
    rows = np.arange(len(k))
    frame = None
    converged = np.zeros(len(k), dtype=bool)
    for _ in range(iterations):
        D = dynamical(model, k)
        lam, new_frame = pair_frames(D, band)
        frame = new_frame if frame is None else _procrustes(new_frame, frame)
        h = np.einsum("nia,nij,njb->nab", frame, D, frame)
        d = np.stack([0.5 * (h[:, 0, 0] - h[:, 1, 1]), h[:, 0, 1]], axis=1)
        scale = np.abs(lam).mean(axis=1)
        converged = np.hypot(d[:, 0], d[:, 1]) <= rtol * scale
        if converged.all():
            break
        dh = np.einsum("nia,nmij,njb->nmab", frame, dynamical_gradient(model, k), frame)
        jac = np.stack([0.5 * (dh[:, :, 0, 0] - dh[:, :, 1, 1]), dh[:, :, 0, 1]], axis=1)  # (n, 2, 3)
        u, sv, vt = np.linalg.svd(jac, full_matrices=False)
        inv = np.where(sv > _PINV_CUTOFF * sv[:, :1], 1.0 / np.where(sv > 0, sv, 1.0), 0.0)
        step = -np.einsum("nai,na,nba,nb->ni", vt, inv, u, d)
        length = np.linalg.norm(step, axis=1)
        step *= np.minimum(1.0, max_step / np.maximum(length, _TINY))[:, None]
        k = np.where(converged[:, None], k, k + step)
    del rows
    return k, converged


def line_tangent(jacobian: NDArray) -> NDArray:
    """Unit tangent ``grad dz x grad dx`` of a PT nodal line, shape=(3,)."""
    t = np.cross(jacobian[0], jacobian[1])
    return t / np.linalg.norm(t)


#: A corrected point that moved more than twice or less than a fifth of the predicted step jumped to
#: another branch (or stalled): the step is halved.
_MOVE_MAX, _MOVE_MIN = 2.0, 0.2
#: Halving stops at step/64 (3e-4 pi/a at the default step): below that the line is not followed.
_MIN_STEP_DIVISOR = 64
#: Tangents of consecutive points must agree to 26 degrees (cos 0.9), else the step is halved.
_BEND_COS_MIN = 0.9
#: After a successful step the step grows by half, back to the requested one.
_STEP_GROWTH = 1.5
#: The curve closes when, after 4 steps of travel, a point comes within 3/4 step of the start.
_CLOSE_AFTER_STEPS, _CLOSE_WITHIN_STEP = 4, 0.75


def trace_line(model, start: NDArray, lower_band: int, *, step: float = 0.02, max_points: int = 4000,
               max_radius: float = 6.0):
    """Follow a PT nodal line from ``start`` until it closes (predictor-corrector).

    Returns
    -------
    points : ndarray, shape=(n, 3)
        Ordered points on the line (the first is not repeated at the end).
    closed : bool
    """
    k, frame, ok = refine_line_point(model, start, lower_band)
    if not ok:
        return np.array([k]), False
    points = [k]
    _, jac, frame = d_vector(model, k, lower_band, frame)
    tangent = line_tangent(jac)
    travelled = 0.0
    h = step
    while len(points) < max_points:
        predicted = points[-1] + h * tangent
        k_new, frame_new, ok = refine_line_point(model, predicted, lower_band, frame, max_step=0.5 * h)
        moved = np.linalg.norm(k_new - points[-1])
        if not ok or moved > _MOVE_MAX * h or moved < _MOVE_MIN * h:
            if h < step / _MIN_STEP_DIVISOR:
                return np.array(points), False
            h *= 0.5
            continue
        _, jac, frame_new = d_vector(model, k_new, lower_band, frame_new)
        new_tangent = line_tangent(jac)
        if new_tangent @ tangent < 0:  # the cross product's sign follows the frame: keep the direction
            new_tangent = -new_tangent
        if new_tangent @ tangent < _BEND_COS_MIN:  # bend too sharp for this step: refine the step
            if h < step / _MIN_STEP_DIVISOR:
                return np.array(points), False
            h *= 0.5
            continue
        travelled += moved
        points.append(k_new)
        frame, tangent = frame_new, new_tangent
        h = min(step, _STEP_GROWTH * h)
        if travelled > _CLOSE_AFTER_STEPS * step and np.linalg.norm(k_new - points[0]) < _CLOSE_WITHIN_STEP * step:
            return np.array(points[:-1]), True
        if np.linalg.norm(k_new) > max_radius:
            return np.array(points), False
    return np.array(points), False


# --------------------------------------------------------------------------- pair frames
def pair_frames(D: NDArray, lower_band: NDArray) -> tuple[NDArray, NDArray]:
    """Eigenvalues (n, 6) and the orthonormal frames (n, 6, 2) of bands n, n+1 (0-based per point)."""
    lam, vec = np.linalg.eigh(D)
    rows = np.arange(len(D))
    return lam, np.stack([vec[rows, :, lower_band], vec[rows, :, lower_band + 1]], axis=2)


def _procrustes(frame: NDArray, reference: NDArray) -> NDArray:
    """Rotate each (6, 2) frame inside its plane to be closest to the reference frame, batched."""
    u, _, vt = np.linalg.svd(np.einsum("nia,nib->nab", frame, reference))
    return np.einsum("nia,nab->nib", frame, u @ vt)


def crossing_on_rays(model, origin: NDArray, direction: NDArray, t0: NDArray, lower_band: NDArray, *,
                     reference_offset: float = 0.01, iterations: int = 40, rtol: float = 1e-14,
                     max_step: float = 0.02) -> tuple[NDArray, NDArray, NDArray]:
    """Where bands n, n+1 cross on straight lines ``origin + t direction``, by Newton on a signed function.

    Along a line on which the two bands do not couple (a mirror-plane line
    crossing an opposite-parity ring, a high-symmetry line carrying two
    irreducible representations, any line through a nodal sheet) the
    two-band Hamiltonian in a frame that follows the pair continuously is
    diagonal, and ``dz = (h00 - h11)/2`` changes sign at the crossing.  The
    frame is the Procrustes rotation of the pair eigenvectors onto the pair
    at a reference point ``t0 -+ reference_offset`` (whichever is less
    degenerate), so ``dz`` keeps its sign convention through the crossing.
    The derivative is Hellmann-Feynman, ``d dz/dt = (F^T dD/dt F)_00 - _11) / 2``.

    Parameters
    ----------
    origin, direction : ndarray, shape=(n, 3)
        Lines (direction need not be normalised; t is in its units).
    t0 : ndarray, shape=(n,)
        Start (a grid estimate of the crossing).
    lower_band : ndarray of int, shape=(n,)
        0-based n of the pair.

    Returns
    -------
    t : ndarray, shape=(n,)
    k : ndarray, shape=(n, 3)
    converged : ndarray of bool, shape=(n,)
        ``|dz| <= rtol * omega^2`` and ``|dx| <= 1e3 rtol * omega^2`` (the pair is really decoupled there).
    """
    origin = np.atleast_2d(np.asarray(origin, dtype=float))
    direction = np.broadcast_to(np.atleast_2d(np.asarray(direction, dtype=float)), origin.shape)
    t = np.array(np.broadcast_to(np.asarray(t0, dtype=float), (len(origin),)))
    band = np.broadcast_to(np.asarray(lower_band, dtype=int), (len(origin),))
    rows = np.arange(len(origin))
    # reference frame off the crossing: of t0 -+ offset, the side with the larger gap
    refs = []
    gaps = []
    for sign in (-1.0, 1.0):
        lam, frame = pair_frames(dynamical(model, origin + (t + sign * reference_offset)[:, None] * direction), band)
        refs.append(frame)
        gaps.append(lam[rows, band + 1] - lam[rows, band])
    reference = np.where((gaps[0] >= gaps[1])[:, None, None], refs[0], refs[1])
    converged = np.zeros(len(t), dtype=bool)
    for _ in range(iterations):
        k = origin + t[:, None] * direction
        D = dynamical(model, k)
        lam, frame = pair_frames(D, band)
        frame = _procrustes(frame, reference)
        h = np.einsum("nia,nij,njb->nab", frame, D, frame)
        dz, dx = 0.5 * (h[:, 0, 0] - h[:, 1, 1]), h[:, 0, 1]
        scale = np.abs(lam[rows, band])
        converged = (np.abs(dz) <= rtol * scale) & (np.abs(dx) <= ACCEPT_FACTOR * rtol * scale)
        if converged.all():
            break
        dD = (dynamical(model, k + _FD_STEP * direction) - dynamical(model, k - _FD_STEP * direction)) / (2 * _FD_STEP)
        dh = np.einsum("nia,nij,njb->nab", frame, dD, frame)
        slope = 0.5 * (dh[:, 0, 0] - dh[:, 1, 1])
        step = np.where(np.abs(slope) > 0, -dz / np.where(np.abs(slope) > 0, slope, 1.0), 0.0)
        step = np.clip(step, -max_step, max_step)
        t = np.where(converged, t, t + step)
    return t, origin + t[:, None] * direction, converged


# --------------------------------------------------------------------------- Berry phase
#: |det| of neighbouring loop overlaps is ~1 on a fine loop away from degeneracies and ~0 where the
#: state exchanges character between two loop points: one half separates the two cleanly.
_OVERLAP_COLLAPSE = 0.5
def berry_phase(model, loop_k: NDArray, bands) -> tuple[float, float]:
    """Berry phase of a group of bands around a closed loop (real gauge).

    With a real symmetric ``D(k)`` the discrete Wilson loop
    ``det prod_j <u_j|u_{j+1}>`` is real: its sign is ``exp(i gamma)``,
    so ``gamma`` is 0 or pi.  The loop is small and contractible, so no
    Bloch-periodic gauge fix is needed when closing it.

    Parameters
    ----------
    loop_k : ndarray, shape=(n, 3)
        Loop points (not repeating the first).
    bands : sequence of int
        0-based band indices of the group.

    Returns
    -------
    phase : float
        0.0 or pi.
    min_gap_relative : float
        Smallest relative gap between the group and the other bands on the
        loop: the phase is meaningful only if it is clearly positive.  Set to
        0 when the overlap of neighbouring loop states collapses (|det| < 0.5):
        the loop then crosses a degeneracy between two of its points (a nodal
        sheet), which no pointwise gap sees.
    """
    bands = list(bands)
    lam, vec = np.linalg.eigh(dynamical(model, loop_k))
    u = vec[:, :, bands]  # (n, 6, m)
    overlaps = np.einsum("nia,nib->nab", u, np.roll(u, -1, axis=0))
    dets = np.linalg.det(overlaps)
    sign = float(np.prod(np.sign(dets)))
    f = omega2_to_hz(lam)
    lo, hi = min(bands), max(bands)
    gaps = []
    if lo > 0:
        gaps.append((f[:, lo] - f[:, lo - 1]) / np.abs(f[:, lo]))
    if hi < 5:
        gaps.append((f[:, hi + 1] - f[:, hi]) / np.abs(f[:, hi]))
    min_gap = float(np.min(gaps)) if gaps else np.inf
    # A loop through a nodal sheet has the group's band exchange character between two loop points
    # without any small gap *at* the points: the overlap of neighbouring states collapses there
    # (|det| ~ 0 instead of ~ 1 on a fine loop), and the sign is then meaningless.
    min_overlap = float(np.min(np.abs(dets)))
    if min_overlap < _OVERLAP_COLLAPSE:
        min_gap = 0.0
    return (0.0 if sign > 0 else float(np.pi)), min_gap


def plane_axes(normal: NDArray) -> tuple[NDArray, NDArray]:
    """Orthonormal a, b (each shape=(3,)) spanning the plane orthogonal to ``normal``."""
    n = normal / np.linalg.norm(normal)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < _HELPER_AXIS_COS else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    return a, np.cross(n, a)


def circle(center: NDArray, tangent: NDArray, radius: float, n_points: int = 256,
           offset: NDArray | None = None) -> NDArray:
    """Points of a circle of ``radius`` around ``center`` in the plane orthogonal to ``tangent``.

    ``offset`` (shape=(3,)) moves the circle's centre; used for loops that do not link.
    """
    a, b = plane_axes(tangent)
    phi = 2 * np.pi * np.arange(n_points) / n_points
    c = center + (0.0 if offset is None else offset)
    return c + radius * (np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b)


# --------------------------------------------------------------------------- symmetry-enforced pairs
#: ``|R k - k - G|`` (pi/a) below which R fixes k: the points tested are refined to ~1e-12 on the axis.
_FIXED_POINT_TOL = 1e-6
#: A 2D irrep rotates the pair by 2 pi/3 or pi/2 (|sin| = 0.87 or 1); two 1D irreps give sin = 0.
_ROTATION_SIN_MIN = 0.5
def symmetry_enforced(model, k: NDArray, lower_band: NDArray, rotations: NDArray, representations: NDArray,
                      translations: NDArray) -> NDArray:
    """Whether the degenerate pair n, n+1 at k carries a 2D irreducible representation.

    On a rotation axis (C3 along Γ–L, C4 along Γ–X) a two-dimensional irrep
    is degenerate for every stiffness: the rotation acts inside the pair as a
    genuine rotation by 2 pi/3 or pi/2 (complex eigenvalues).  Two 1D irreps
    that cross accidentally on the axis are acted on by +-1 instead.

    Parameters
    ----------
    k : ndarray, shape=(n, 3)
    lower_band : ndarray of int, shape=(n,)
        0-based.
    rotations : ndarray, shape=(m, 3, 3)
        Proper rotations of order 3 or 4 of the point group.
    representations : ndarray, shape=(m, 6, 6)
        Their action on the bead DOF.
    translations : ndarray, shape=(g, 3)
        Reciprocal-lattice vectors (``R k = k + G`` also fixes k; one bead per cell,
        so ``D(k + G) = D(k)`` with the same eigenvectors).

    Returns
    -------
    ndarray of bool, shape=(n,)
    """
    k = np.atleast_2d(k)
    _, vec = np.linalg.eigh(dynamical(model, k))
    rows = np.arange(len(k))
    V = np.stack([vec[rows, :, lower_band], vec[rows, :, lower_band + 1]], axis=2)  # (n, 6, 2)
    enforced = np.zeros(len(k), dtype=bool)
    kf = fold_to_zone(k)  # same eigenvectors (one bead per cell); keeps the G needed small
    for R, S in zip(rotations, representations):
        moved = kf @ R.T - kf
        dist = np.min(np.linalg.norm(moved[:, None, :] - translations[None], axis=2), axis=1)
        fixed = dist < _FIXED_POINT_TOL
        if not fixed.any():
            continue
        T = np.einsum("nia,ij,njb->nab", V[fixed], S, V[fixed])
        sin = 0.5 * (T[:, 1, 0] - T[:, 0, 1])
        enforced[np.flatnonzero(fixed)[np.abs(sin) > _ROTATION_SIN_MIN]] = True
    return enforced

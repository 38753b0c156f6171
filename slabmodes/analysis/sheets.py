"""The nodal sheets of the bulk bands in closed form (docs/model.md §9).

In the bulk real gauge (``U = diag(i, i, i, 1, 1, 1)``) the Bloch matrix of this
model is ``D = [[A, C], [C^T, B]]`` with

    A = 2 K_S s 1 + 2 (K_N - K_S) N,
    B = 16 l^2 K_S 1 + 2 (G_B - l^2 K_S) s 1 + 2 (l^2 K_S + G_T - G_B) N,
    C = real antisymmetric (+- l K_S [m]_x, m = sum_d sin(k.d) n),

where ``N(k) = sum_d sin^2(k.d/2) n n^T`` over the twelve bonds, ``s = tr N`` and
``l`` is the lever arm of the contact point (the bead radius).  Both diagonal
blocks are affine in the one tensor N.  With

    rho^2 = (l^2 K_S + G_T - G_B) / (K_N - K_S),    T (u, w) = (rho w, -u / rho),  T^2 = -1,

``T^T (D - w^2 M) T = D - w^2 M`` holds at the single frequency

    w*^2(k) = [16 l^2 K_S + 2 (G_B - l^2 K_S - rho^2 K_S) s(k)] / (I_b - rho^2 m_b),

so at ``w*`` the null space of ``D - w*^2 M`` is a complex (T-invariant) space,
of even real dimension.  Rescaled by ``diag(1, 1/rho)``, ``D - w*^2 M`` is the real
form of the 3x3 Hermitian ``H*(k) = A - w*^2 m_b - i C / rho``; its eigenvalues
``mu_1 <= mu_2 <= mu_3`` each appear twice in ``D - w*^2 M``.  Therefore the number
of bands below ``w*`` is even, and bands ``2j-1, 2j`` are degenerate (at ``w*``)
exactly where ``mu_j(k) = 0``: one scalar condition, a surface in 3D.  Only the
pairs 1-2, 3-4 and 5-6 can form sheets; 2-3 and 4-5 cannot.

The structure needs ``rho^2 > 0``, ``I_b != rho^2 m_b`` and isotropic ``M``; it
survives ``G_T = 0``, ``G_B = 0`` and any lever arm, and any second orientation
tensor (anisotropic inertia, bond-dependent stiffnesses, further-neighbour
springs) destroys it (tests/test_sheets.py).

Use in a ring finder: a degeneracy of bands ``2j-1, 2j`` at k is a sheet point iff
``mu_j(k) = 0`` (:func:`sheet_functions`), and then its frequency is
:func:`sheet_frequency_hz`; a "ring" of that pair along which ``mu_j`` vanishes is a
section of a sheet (its Berry phase is undefined), and the sheet sections of a
plane are the zero-level curves of ``mu_j`` on that plane.  No coupling threshold
is needed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array, real_number
from ..errors import ParameterError
from ..units import omega2_to_hz

__all__ = ["SheetStructure", "sheet_structure", "sheet_frequency_hz", "sheet_functions", "sheet_pairs",
           "SHEET_PAIRS"]

#: Band pairs (1-based) that the T-structure makes degenerate on surfaces; 2-3 and 4-5 never.
SHEET_PAIRS = ((1, 2), (3, 4), (5, 6))


@dataclass(frozen=True)
class SheetStructure:
    """The constants of the closed form, SI units.

    Attributes
    ----------
    rho_squared_m2 : float
        ``(l^2 K_S + G_T - G_B) / (K_N - K_S)``, m^2.
    lever_arm_m : float
        ``l``, the distance from a bead's centre to its contact points.
    mass_kg, inertia_kg_m2 : float
    stiffness : tuple of float
        ``(K_N, K_S, G_T, G_B)``.
    """

    rho_squared_m2: float
    lever_arm_m: float
    mass_kg: float
    inertia_kg_m2: float
    stiffness: tuple

    @property
    def rho_m(self) -> float:
        return float(np.sqrt(self.rho_squared_m2))

    def operator(self) -> NDArray[np.float64]:
        """``T`` on ``(u, w)`` in the bulk real gauge, shape=(6, 6), ``T @ T = -1``."""
        r = self.rho_m
        T = np.zeros((6, 6))
        T[:3, 3:] = r * np.eye(3)
        T[3:, :3] = -np.eye(3) / r
        return T


def sheet_structure(model, *, lever_arm_m: float | None = None) -> SheetStructure:
    """The constants of :mod:`.sheets` for a model (lever arm default: the bead radius).

    Raises
    ------
    ParameterError
        Where the structure does not exist: ``rho^2 <= 0`` (then ``T^2 = +1`` and nothing is
        forced) or ``I_b = rho^2 m_b`` (no finite ``w*``).
    """
    kn, ks, gt, gb = model.stiffness.as_tuple()
    lever = model.radius if lever_arm_m is None else real_number("lever_arm_m", lever_arm_m, positive=True)
    if kn == ks:
        raise ParameterError("K_N = K_S: N(k) drops out of the translation block and rho is undefined")
    rho2 = (lever ** 2 * ks + gt - gb) / (kn - ks)
    if not rho2 > 0:
        raise ParameterError(f"rho^2 = (l^2 K_S + G_T - G_B)/(K_N - K_S) = {rho2:.3e} m^2 is not positive: "
                             "this model has no nodal sheets of this kind")
    if abs(model.inertia - rho2 * model.mass) <= 1e-12 * model.inertia:
        raise ParameterError("I_b = rho^2 m_b: the sheet frequency is not finite")
    return SheetStructure(rho_squared_m2=float(rho2), lever_arm_m=float(lever), mass_kg=model.mass,
                          inertia_kg_m2=model.inertia, stiffness=(kn, ks, gt, gb))


def _orientation_tensor(k_pi_over_a: NDArray) -> NDArray:
    """``N(k) = sum_d sin^2(k.d/2) n n^T`` over the 12 bonds, shape=(n_k, 3, 3)."""
    from ..lattice.fcc import fcc_bonds

    bonds = fcc_bonds()
    n = bonds / np.linalg.norm(bonds, axis=1, keepdims=True)
    half_phase = 0.5 * np.pi * k_pi_over_a @ bonds.T  # k.d/2 with k in pi/a and d in a
    return np.einsum("kb,bi,bj->kij", np.sin(half_phase) ** 2, n, n)


def _k_points(k_pi_over_a: ArrayLike) -> tuple[NDArray, bool]:
    """``(k, single)``: the checked k-points as shape=(n_k, 3), and whether one point (3,) was given."""
    k = finite_array("k", k_pi_over_a, (3,))
    return np.atleast_2d(k), k.ndim == 1


def _omega2_star(structure: SheetStructure, trace_n: NDArray) -> NDArray:
    kn, ks, gt, gb = structure.stiffness
    l2, rho2 = structure.lever_arm_m ** 2, structure.rho_squared_m2
    return ((16.0 * l2 * ks + 2.0 * (gb - l2 * ks - rho2 * ks) * trace_n)
            / (structure.inertia_kg_m2 - rho2 * structure.mass_kg))


def sheet_frequency_hz(model, k_pi_over_a: ArrayLike, *, lever_arm_m: float | None = None) -> NDArray[np.float64]:
    """``f*(k) = w*(k) / 2 pi``, the only frequency at which bands can meet on a sheet.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(n_k, 3) or (3,)
    lever_arm_m : float, optional
        ``l``, the distance from a bead's centre to its contact points (default: the bead radius).

    Returns
    -------
    ndarray, shape=(n_k,) (or scalar for one k)
        Signed Hz (negative where ``w*^2 < 0``: no sheet can pass there).
    """
    k, single = _k_points(k_pi_over_a)
    s = np.trace(_orientation_tensor(k), axis1=1, axis2=2)
    f = omega2_to_hz(_omega2_star(sheet_structure(model, lever_arm_m=lever_arm_m), s))
    return f[0] if single else f


def sheet_functions(model, k_pi_over_a: ArrayLike) -> NDArray[np.float64]:
    """``mu_1 <= mu_2 <= mu_3`` of ``H*(k)``: bands 2j-1, 2j touch where ``mu_j = 0``.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(n_k, 3) or (3,)

    Returns
    -------
    ndarray, shape=(n_k, 3) (or (3,) for one k), N/m
        Smooth in k; the number of negative ``mu`` is half the number of bands below ``f*``.
    """
    from ..assembly import bulk_dynamical_matrix

    k, single = _k_points(k_pi_over_a)
    st = sheet_structure(model)  # the model's D(k): its lever arm is the bead radius
    D = bulk_dynamical_matrix(model, k, mass_scaled=False)
    w2 = _omega2_star(st, np.trace(_orientation_tensor(k), axis1=1, axis2=2))
    H = D[:, :3, :3] - (w2 * st.mass_kg)[:, None, None] * np.eye(3) - 1j * D[:, :3, 3:] / st.rho_m
    mu = np.linalg.eigvalsh(H)
    return mu[0] if single else mu


def sheet_pairs(model, k_pi_over_a: ArrayLike) -> NDArray[np.int64]:
    """Number of bands below ``f*(k)`` (always 0, 2, 4 or 6), shape=(n_k,)."""
    mu = np.atleast_2d(sheet_functions(model, k_pi_over_a))
    return 2 * np.sum(mu < 0, axis=1)

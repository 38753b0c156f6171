"""Mirror sectors of the (001) slab and of the bulk chain on mirror lines of the surface zone.

On a line of the surface zone left fixed by a mirror of the slab, the mirror
maps every Bloch mode at k∥ onto a mode at the same k∥, bead by bead (every
bead sits at y = 0 of its cell and its image is a bead of the same layer), so
the Bloch matrices commute with one 6x6 operator ``P`` per bead and split into
its ``+1`` (``"even"``) and ``-1`` (``"odd"``) sectors (docs/model.md §8).
Displacements transform as a polar vector and rotations as an axial one,
``P = diag(R, det(R) R)`` for the in-plane reflection ``R``.  ``P`` is a signed
permutation of the x, y components and leaves z alone, so it commutes with both
real gauges (``diag(i, i, 1, i, i, 1)`` and ``diag(i, i, i, 1, 1, 1)``) and with
the mass matrix: it is the same matrix in every gauge.

Mirror lines through Γ̄ are handled: ``k_y = 0`` (mirror y -> -y, Γ̄-X̄, tried
first), ``k_x = 0`` (x -> -x) and the diagonals ``k_x = +-k_y`` (x <-> +-y).
The zone edge through M̄ is a mirror line too, but there the mirror moves the
odd layers by a lattice vector with Bloch phase -1, which is not a per-bead
operator; it is reported as off any mirror line.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array
from ..assembly.energy import EnergySums, energy_sums

__all__ = ["SECTORS", "MIRROR_LINE_TOL", "MirrorLine", "mirror_line", "sector_line", "mode_parity", "mode_sectors"]

SECTORS = ("even", "odd")

#: |k| distance (pi/a) from a mirror line still counted as on it: rounding of user input only.
MIRROR_LINE_TOL = 1e-12


def _bead_operator(reflection: NDArray) -> NDArray:
    R = np.asarray(reflection, dtype=float)
    P = np.zeros((6, 6))
    P[:3, :3] = R
    P[3:, 3:] = np.linalg.det(R) * R  # axial vector
    return P


@dataclass(frozen=True)
class MirrorLine:
    """A mirror of the slab that fixes k∥, with its per-bead operator and sector bases.

    Attributes
    ----------
    name : str
        ``"y->-y"``, ``"x->-x"``, ``"x<->y"`` or ``"x<->-y"``.
    operator : ndarray, shape=(6, 6)
        ``P`` acting on ``(u_x, u_y, u_z, w_x, w_y, w_z)`` of one bead; symmetric, ``P^2 = 1``.
    bases : dict
        ``{"even": S_e, "odd": S_o}``, each shape=(6, 3), orthonormal columns spanning the
        ``+1`` and ``-1`` eigenspaces of ``P`` (signed unit vectors or ``(e_x +- e_y)/sqrt 2``).
    """

    name: str
    operator: NDArray[np.float64]
    bases: dict

    def project(self, matrices: NDArray, sector: str) -> NDArray:
        """``S^T X S`` for per-bead 6x6 matrices ``X`` (shape=(..., 6, 6)) -> shape=(..., 3, 3)."""
        S = self.bases[sector]
        return np.einsum("ia,...ij,jb->...ab", S, matrices, S)


def _line(name: str, reflection: NDArray) -> MirrorLine:
    P = _bead_operator(reflection)
    w, v = np.linalg.eigh(P)
    # Clean eigenvectors: P is a signed permutation, so the eigenspaces have simple bases.
    v[np.abs(v) < 1e-12] = 0.0
    return MirrorLine(name=name, operator=P, bases={"even": v[:, w > 0], "odd": v[:, w < 0]})


_LINES = (
    (lambda k: abs(k[1]), _line("y->-y", np.diag([1.0, -1.0, 1.0]))),
    (lambda k: abs(k[0]), _line("x->-x", np.diag([-1.0, 1.0, 1.0]))),
    (lambda k: abs(k[0] - k[1]) / np.sqrt(2.0), _line("x<->y", np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, 1]]))),
    (lambda k: abs(k[0] + k[1]) / np.sqrt(2.0), _line("x<->-y", np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, 1]]))),
)


def mirror_line(k_pi_over_a: ArrayLike, tol: float = MIRROR_LINE_TOL) -> MirrorLine | None:
    """The mirror that fixes k∥ (the first of y->-y, x->-x, x<->y, x<->-y), or None.

    Parameters
    ----------
    k_pi_over_a : array_like, shape=(2,)
    tol : float
        Distance from the line (pi/a) still counted as on it (default 1e-12).
    """
    k = finite_array("k∥", k_pi_over_a, (2,))
    for distance, line in _LINES:
        if distance(k) <= tol:
            return line
    return None


def sector_line(k_pi_over_a: ArrayLike, sector: str, surface="001") -> MirrorLine:
    """The mirror line whose ``sector`` ("even" or "odd") is asked for at k∥, checked.

    Raises
    ------
    ParameterError
        ``sector`` is not a sector name, the cut is not (001) (the sectors are those of the (001)
        zone, docs/model.md §8), or k∥ is on no mirror line.
    """
    from ..errors import ParameterError
    from ..lattice.cuts import surface_cut

    if sector not in SECTORS:
        raise ParameterError(f"sector must be one of {SECTORS} or None, got {sector!r}")
    if surface_cut(surface).name != "001":
        raise ParameterError(f"mirror sectors are defined for the (001) surface only, got surface={surface!r}")
    k = finite_array("k∥", k_pi_over_a, (2,))
    line = mirror_line(k)
    if line is None:
        raise ParameterError(f"k∥ = {tuple(k)} pi/a is on no mirror line: it has no sector {sector!r}")
    return line


def mode_parity(slab, vectors: NDArray | None, line: MirrorLine, *, energy: EnergySums | None = None
                ) -> NDArray[np.float64]:
    """Mirror expectation ``<q, P q>_M / <q, q>_M`` of slab modes (physical gauge), shape=(n_modes,).

    +1 / -1 to rounding for an eigenvector of a sector; values in between mean a mixture.
    ``energy`` (:func:`~slabmodes.assembly.energy.energy_sums` of the vectors) is enough for
    the diagonal mirrors y -> -y and x -> -x; the mirrors of the zone's diagonals need the vectors.
    """
    P = line.operator
    if not np.any(P - np.diag(np.diag(P))):
        # A diagonal P: <q, P q>_M = sum_c P_cc sum_l m_lc |q_lc|^2, one pass over |q|^2
        weight = (energy_sums(slab, vectors) if energy is None else energy).component  # (6, n_modes)
        den = weight.sum(axis=0)
        return np.diag(P) @ weight / np.where(den > 0, den, 1.0)
    q = np.asarray(vectors)
    if q.ndim == 1:
        q = q[:, None]
    n = slab.n_layers
    m = slab.mass_diagonal.reshape(n, 6)
    qb = q.reshape(n, 6, -1)
    # <q, P q>_M = sum_l q_l^H (M P) q_l: one (6 x 6) product per layer, all layers in one GEMM
    # (the 6 x 6 mass-weighted operator acts on the component axis; no (n, 6, m) temporaries)
    mq = np.conj(qb) * m[:, :, None]
    panel = qb.transpose(1, 0, 2).reshape(6, -1)
    Pq = (line.operator @ panel).reshape(6, n, -1)
    num = np.einsum("clm,lcm->m", Pq, mq).real
    den = np.einsum("lcm,lcm->m", mq, qb).real
    return num / np.where(den > 0, den, 1.0)


def mode_sectors(parity: ArrayLike, *, min_purity: float = 0.5) -> NDArray:
    """``"even"`` / ``"odd"`` from parities (None where ``|parity| < min_purity``), object array."""
    p = np.asarray(parity, dtype=float)
    out = np.full(p.shape, None, dtype=object)
    out[p >= min_purity] = "even"
    out[p <= -min_purity] = "odd"
    return out

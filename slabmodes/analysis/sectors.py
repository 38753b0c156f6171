"""Mirror sectors of a slab of any cut and of its bulk chain on mirror lines of the surface zone.

A mirror of the crystal whose plane contains the surface normal n and passes
through a bead maps every layer of the slab onto itself (docs/model.md §8).  On
a line of the surface zone that it fixes, ``R k∥ = k∥`` exactly, the image of a
bead is a bead of the same layer displaced by a lattice vector L with
``k∥·L = k∥·(R r - r) = 0``: the mirror maps every Bloch mode at k∥ onto a mode
at the same k∥ bead by bead, with no phase, so the Bloch matrices commute with
one 6x6 operator ``P`` per bead and split into its ``+1`` (``"even"``) and
``-1`` (``"odd"``) sectors.  Displacements transform as a polar vector and
rotations as an axial one, ``P = diag(R, det(R) R)`` for the reflection ``R``
in frame coordinates (``det R = -1`` whatever the handedness of the frame).
``P`` acts on the in-plane components alone and on u and w alike, so it commutes
with the real gauges (``diag(i, i, 1, i, i, 1)``, ``diag(i, i, i, 1, 1, 1)``)
and with the mass matrix: it is the same matrix in every gauge.

The mirrors through Γ̄ of each cut (the site symmetry of a bead that keeps n):

* (001), C4v: ``k_y = 0`` (mirror y -> -y, Γ̄-X̄, tried first), ``k_x = 0``
  (x -> -x) and the diagonals ``k_x = +-k_y`` (x <-> +-y);
* (110), C2v: ``k_y = 0`` (y -> -y, the plane (001): Γ̄-X̄) and ``k_x = 0``
  (x -> -x, the plane (1-10): Γ̄-Ȳ);
* (111), C3v: the three planes {1-10} containing [111], which fix the Γ̄-M̄
  lines: ``k_x = 0`` (x -> -x) and the lines at +-30 degrees from k_x.

Zone-edge mirror lines (through M̄ of (001), X̄-S̄ of (110)) fix k∥ only modulo a
reciprocal vector G, and there the mirror moves beads by lattice vectors with
Bloch phase ``exp(i G·r)`` that differs from layer to layer: not a per-bead
operator, reported as off any mirror line.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array
from ..assembly.energy import EnergySums, energy_sums

__all__ = ["SECTORS", "MIRROR_LINE_TOL", "MirrorLine", "mirror_line", "mirror_lines", "sector_line", "mode_parity",
           "mode_sectors"]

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
        ``"y->-y"``, ``"x->-x"``, ``"x<->y"``, ``"x<->-y"`` or, for (111), ``"mirror fixing +-30 deg"``.
    operator : ndarray, shape=(6, 6)
        ``P`` acting on ``(u_x, u_y, u_z, w_x, w_y, w_z)`` of one bead; symmetric, ``P^2 = 1``.
    bases : dict
        ``{"even": S_e, "odd": S_o}``, each shape=(6, 3), orthonormal columns spanning the
        ``+1`` and ``-1`` eigenspaces of ``P`` (signed unit vectors, or in-plane combinations of e_x, e_y).
    """

    name: str
    operator: NDArray[np.float64]
    bases: dict

    def row_basis(self, sector: str, layers: int = 1) -> NDArray:
        """The sector basis of a block row of ``layers`` layers, ``kron(1, S)``, shape=(6 layers, 3 layers)."""
        return np.kron(np.eye(layers), self.bases[sector])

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


def _reflection_fixing(angle: float) -> NDArray:
    """The in-plane reflection (frame coordinates, n unchanged) that fixes the direction at ``angle`` (rad)."""
    c, s = np.cos(2.0 * angle), np.sin(2.0 * angle)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, 1.0]])


def _fixed_line(angle: float):
    """Distance (pi/a) of k∥ from the line through Γ̄ at ``angle``."""
    return lambda k: abs(-np.sin(angle) * k[0] + np.cos(angle) * k[1])


_SQUARE = (
    (lambda k: abs(k[1]), _line("y->-y", np.diag([1.0, -1.0, 1.0]))),
    (lambda k: abs(k[0]), _line("x->-x", np.diag([-1.0, 1.0, 1.0]))),
    (lambda k: abs(k[0] - k[1]) / np.sqrt(2.0), _line("x<->y", np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, 1]]))),
    (lambda k: abs(k[0] + k[1]) / np.sqrt(2.0), _line("x<->-y", np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, 1]]))),
)
#: Mirror lines through Γ̄ of each cut, in the order they are tried (module docstring).
_LINES = {
    "001": _SQUARE,
    "110": _SQUARE[:2],
    "111": ((lambda k: abs(k[0]), _line("x->-x", np.diag([-1.0, 1.0, 1.0]))),
            (_fixed_line(np.pi / 6), _line("mirror fixing 30 deg", _reflection_fixing(np.pi / 6))),
            (_fixed_line(-np.pi / 6), _line("mirror fixing -30 deg", _reflection_fixing(-np.pi / 6)))),
}


def mirror_lines(surface="001") -> tuple:
    """Every mirror through Γ̄ of the cut's slab, as :class:`MirrorLine` objects (module docstring)."""
    from ..lattice.cuts import surface_cut

    return tuple(line for _, line in _LINES[surface_cut(surface).name])


def mirror_line(k_pi_over_a: ArrayLike, tol: float = MIRROR_LINE_TOL, surface="001") -> MirrorLine | None:
    """The mirror of the cut's slab that fixes k∥ (the first in the order of the module docstring), or None.

    Parameters
    ----------
    k_pi_over_a : array_like, shape=(2,)
    tol : float
        Distance from the line (pi/a) still counted as on it (default 1e-12).
    surface : {"001", "110", "111"}
        The cut (default "001").
    """
    from ..lattice.cuts import surface_cut

    k = finite_array("k∥", k_pi_over_a, (2,))
    for distance, line in _LINES[surface_cut(surface).name]:
        if distance(k) <= tol:
            return line
    return None


def sector_line(k_pi_over_a: ArrayLike, sector: str, surface="001") -> MirrorLine:
    """The mirror line of the cut whose ``sector`` ("even" or "odd") is asked for at k∥, checked.

    Raises
    ------
    ParameterError
        ``sector`` is not a sector name, or k∥ is on no mirror line of the cut.
    """
    from ..errors import ParameterError
    from ..lattice.cuts import surface_cut

    if sector not in SECTORS:
        raise ParameterError(f"sector must be one of {SECTORS} or None, got {sector!r}")
    cut = surface_cut(surface).name
    k = finite_array("k∥", k_pi_over_a, (2,))
    line = mirror_line(k, surface=cut)
    if line is None:
        raise ParameterError(f"k∥ = {tuple(k)} pi/a is on no mirror line of the ({cut}) zone: it has no sector "
                             f"{sector!r}")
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

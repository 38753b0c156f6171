"""Mirror symmetries of a box and the exact symmetry sectors of its matrix (private).

A finite box (not y-periodic) whose bead set and faces are symmetric commutes with these
operations on bead coordinates ``(i, j, l)`` and on the six components ``(u, w)`` of every bead
(``w`` is an axial vector: a mirror ``R`` maps it to ``det(R) R w``):

``x``  (``i -> n_x - 1 - i``): ``n_x`` odd (a mirror with an even count changes the FCC parity
       ``i + j + l``), ``xmin`` and ``xmax`` equal;  ``u -> (-u_x, u_y, u_z)``, ``w -> (w_x, -w_y, -w_z)``.
``y``  (``j -> n_y - 1 - j``): ``n_y`` odd, ``ymin`` and ``ymax`` equal.
``z2`` (the half turn about the vertical axis, both at once): ``n_x + n_y`` even, both face pairs equal;
       only used when ``x`` and ``y`` are not (it is their product otherwise).
``d``  (``i <-> j``): ``n_x = n_y``, ``xmin = ymin`` and ``xmax = ymax``;
       ``u -> (u_y, u_x, u_z)``, ``w -> (-w_y, -w_x, -w_z)``.

``x``, ``y`` and ``z2`` commute with each other; ``d`` commutes with ``z2`` and with ``x y``.  The
sectors are the joint eigenspaces of a set of commuting involutions, one sign each:

* ``x``/``y``/``z2`` without ``d``: 2 or 4 sectors;
* ``z2`` and ``d`` (a square box of even side): 4 sectors ``z2± d±``;
* ``x``, ``y`` and ``d`` (a square box of odd side, the group C4v): ``x+y+`` and ``x-y-`` split by
  ``d`` into 4 sectors; ``x+y-`` and ``x-y+`` are mapped onto each other by ``d``, so they have
  the same spectrum (the two-dimensional representation): ``x+y-`` is solved and its modes are
  copied to ``x-y+`` as ``d y``.  6 sectors, 5 factored.

The basis of a sector is sparse and exactly orthonormal: for every orbit of beads, the columns of
the sector's projector ``P = prod (1 + s g) / 2`` at the orbit's first bead, orthonormalised through
their 6 x 6 Gram block (``P`` is an orthogonal projector, so the Gram block is the block of ``P``).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._lazy import scipy_sparse as sp

__all__ = ["Symmetry", "Sector", "box_symmetries", "box_sectors"]

#: Component maps (6 x 6 signed permutations) of the operations, components (ux, uy, uz, wx, wy, wz).
_COMPONENT_MAPS = {
    "x": np.diag([-1.0, 1, 1, 1, -1, -1]),
    "y": np.diag([1.0, -1, 1, -1, 1, -1]),
    "z2": np.diag([-1.0, -1, 1, -1, -1, 1]),
    "d": np.array([[0.0, 1, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0],
                   [0, 0, 0, 0, -1, 0], [0, 0, 0, -1, 0, 0], [0, 0, 0, 0, 0, -1]]),
}
#: Gram eigenvalues of an orbit's projector block below this are directions outside the sector
#: (they are exactly 0 or at least 1/8, the inverse of the largest orbit).
_BASIS_TOL = 1e-3


@dataclass(frozen=True)
class Symmetry:
    """One operation: its name, the bead permutation ``image`` (shape=(n_beads,)) and the 6 x 6 component map."""

    name: str
    image: NDArray[np.int64]
    components: NDArray[np.float64]

    def operator(self) -> sp.csr_matrix:
        """The orthogonal (signed permutation) matrix on DOF, ``(O q)[image[b]] = components @ q[b]``."""
        n_beads = len(self.image)
        r, c = np.nonzero(self.components)
        rows = (6 * self.image[:, None] + r[None, :]).ravel()
        cols = (6 * np.arange(n_beads)[:, None] + c[None, :]).ravel()
        vals = np.broadcast_to(self.components[r, c], (n_beads, len(r))).ravel()
        return sp.csr_matrix((vals, (rows, cols)), shape=(6 * n_beads, 6 * n_beads))


@dataclass(frozen=True)
class Sector:
    """One symmetry sector: ``label`` (e.g. ``"x+y-"``), its orthonormal ``basis`` (CSR, shape=(n_dof, n_s);
    None for ``"whole"``, the box without a symmetry),
    and ``copies``: the labels and operators of sectors with the same spectrum it stands for
    (``(label, operator)``: the modes there are ``operator @ y``)."""

    label: str
    basis: sp.csr_matrix
    copies: tuple = ()
    groups: NDArray | None = None  # orbit of every basis column (rows eliminated together)

    @property
    def n_dof(self) -> int | None:
        return None if self.basis is None else self.basis.shape[1]


def box_symmetries(fbox) -> dict[str, Symmetry]:
    """The mirror operations of :mod:`this module <._sectors>` that map ``fbox`` onto itself, by name."""
    if fbox.periodic_y:
        return {}
    nx, ny, nz = fbox.size
    xmin, xmax, ymin, ymax = fbox.faces[:4]
    ijl = fbox.bead_coordinates()
    i, j, l = ijl.T
    maps = {}
    if nx % 2 == 1 and xmin == xmax:
        maps["x"] = np.column_stack([nx - 1 - i, j, l])
    if ny % 2 == 1 and ymin == ymax:
        maps["y"] = np.column_stack([i, ny - 1 - j, l])
    if "x" not in maps and "y" not in maps and (nx + ny) % 2 == 0 and xmin == xmax and ymin == ymax:
        maps["z2"] = np.column_stack([nx - 1 - i, ny - 1 - j, l])
    if nx == ny and xmin == ymin and xmax == ymax:
        maps["d"] = np.column_stack([j, i, l])
    out = {}
    for name, target in maps.items():
        image = fbox.bead_index(target)
        if np.any(image < 0):  # not a symmetry of the bead set (cannot happen by the rules above)
            continue
        out[name] = Symmetry(name, image.astype(np.int64), _COMPONENT_MAPS[name])
    return out


def _projector(ops: list[Symmetry], signs: tuple[int, ...]) -> sp.csr_matrix:
    """``prod_k (1 + s_k O_k) / 2`` expanded as the sum over subsets (the operators commute on the sector)."""
    n = 6 * len(ops[0].image)
    mats = [op.operator() for op in ops]
    P = sp.csr_matrix((n, n))
    for choice in itertools.product((0, 1), repeat=len(ops)):
        term = sp.identity(n, format="csr")
        sign = 1.0
        for pick, M, s in zip(choice, mats, signs):
            if pick:
                term = M @ term
                sign *= s
        P = P + sign * term
    return (P / 2 ** len(ops)).tocsr()


def _orbits(ops: list[Symmetry], n_beads: int) -> NDArray[np.int64]:
    """The smallest bead index of every bead's orbit under the operations, shape=(n_beads,)."""
    rep = np.arange(n_beads)
    while True:
        new = rep.copy()
        for op in ops:
            np.minimum.at(new, op.image, new)  # a bead's image takes the smaller representative
            new = np.minimum(new, new[op.image])
        if np.array_equal(new, rep):
            return rep
        rep = new


def _basis(ops: list[Symmetry], signs: tuple[int, ...]) -> sp.csr_matrix:
    """Orthonormal basis of one sector, CSR shape=(n_dof, n_s), columns ordered by orbit, and the orbit
    of every column, shape=(n_s,)."""
    n_beads = len(ops[0].image)
    P = _projector(ops, signs)
    reps = np.flatnonzero(_orbits(ops, n_beads) == np.arange(n_beads))
    cols = (6 * reps[:, None] + np.arange(6)).ravel()
    sub = P[cols][:, cols].tocoo()
    diagonal = sub.row // 6 == sub.col // 6  # the 6 x 6 block of each orbit's representative
    gram = np.zeros((len(reps), 6, 6))
    np.add.at(gram, (sub.row[diagonal] // 6, sub.row[diagonal] % 6, sub.col[diagonal] % 6), sub.data[diagonal])
    vals, vecs = np.linalg.eigh(gram)
    keep = vals > _BASIS_TOL
    # Column (orbit r, direction k) = P[:, 6 r : 6 r + 6] @ vecs[r, :, k] / sqrt(vals[r, k]).
    coef = np.where(keep[:, None, :], vecs / np.sqrt(np.where(keep, vals, 1.0))[:, None, :], 0.0)
    orbit, direction = np.nonzero(keep)
    n_cols = len(orbit)
    C = sp.csr_matrix((coef[orbit, :, direction].ravel(),
                       ((6 * orbit[:, None] + np.arange(6)).ravel(), np.repeat(np.arange(n_cols), 6))),
                      shape=(6 * len(reps), n_cols))
    B = (P[:, cols] @ C).tocsr()
    B.eliminate_zeros()
    return B, orbit


def box_sectors(fbox) -> list[Sector]:
    """The symmetry sectors of a box (one sector, the identity basis, when it has no symmetry)."""
    syms = box_symmetries(fbox)
    if not syms:
        return [Sector("whole", None)]
    names = [k for k in ("x", "y", "z2") if k in syms]
    if "d" in syms and names != ["x", "y"]:
        names.append("d")  # d commutes with z2 (and is alone when neither mirror exists)
    out = []
    for signs in itertools.product((1, -1), repeat=len(names)):
        label = "".join(f"{k}{'+' if s > 0 else '-'}" for k, s in zip(names, signs))
        ops = [syms[k] for k in names]
        if "d" in syms and names == ["x", "y"]:
            if signs[0] == signs[1]:
                for sd in (1, -1):
                    basis, groups = _basis(ops + [syms["d"]], (*signs, sd))
                    out.append(Sector(f"{label}d{'+' if sd > 0 else '-'}", basis, groups=groups))
                continue
            if signs[0] < 0:
                continue  # x-y+ = d (x+y-): solved with it
            twin = "x-y+"
            basis, groups = _basis(ops, signs)
            out.append(Sector(label, basis, ((twin, syms["d"].operator()),), groups=groups))
            continue
        basis, groups = _basis(ops, signs)
        out.append(Sector(label, basis, groups=groups))
    return [s for s in out if s.n_dof > 0]

"""The (x, z) ribbon: a slab finite along x, Bloch-periodic along y (private).

Geometry (docs/model.md §5).  Bead ``(i, j, l)`` sits at
``(i a/2, j a/2, l a/2)`` with ``i + j + l`` even.  At fixed column ``i`` and
layer ``l`` the beads form a row along y, a apart; a Bloch wave
``q(i, j, l) = q_il exp(i k_y y_j)`` reduces the crystal to one *site* per
``(i, l)``: the cross-section is a square grid of spacing a/2 in x and z.
A bond ``d = (a/2)(dx, dy, dz)`` joins site ``(i, l)`` to ``(i + dx, l + dz)``
with phase ``exp(i k_y dy a/2)``, so each site talks to its 8 grid neighbours
(two bonds each to ``(i±1, l)`` and ``(i, l±1)``, one to ``(i±1, l±1)``).

The translation ``(a/2, a/2, 0)`` maps column i onto column i+1, so the
slab's per-offset matrices ``K_d`` (``K(k∥) = Σ_d e^{i k∥·d} K_d``, with its
terminations) are exactly the blocks of the ribbon:

    K_ribbon[(i, .), (i + 2 d_x, .)] = e^{i π k_y d_y} K_d      (d in units of a)

Reusing :meth:`FinalizedSlab.offset_matrices` keeps "free/wall/fixed" meaning
exactly what it means for :class:`slabmodes.assembly.Slab`.  DOF order:
``6 (i N + l) + c`` (layer fastest, then column), ``c`` in
:data:`slabmodes.assembly.COMPONENTS`.  Matrices are in the physical gauge:
for ``k_y = 0`` they are real symmetric, otherwise complex Hermitian.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .._validate import choice, integer, real_number
from ..assembly import TERMINATIONS, Slab
from ..assembly._bonds import bond_blocks
from ..errors import ParameterError
from ..model.materials import GranularModel

__all__ = ["Ribbon", "FinalizedRibbon"]


@dataclass(frozen=True)
class Ribbon:
    """Description of a slab finite along x (``columns`` sites a/2 apart), N layers, periodic along y.

    Parameters
    ----------
    layers : int
        Number of layers N >= 1 (layer 0 is the bottom).
    columns : int
        Number of x-columns (sites a/2 apart along x) >= 1; the ribbon is ``columns * a/2`` long.
    top, bottom : {"free", "wall", "fixed"}
        Terminations, as for :class:`slabmodes.assembly.Slab`.
    model : GranularModel
        Beads and contacts; default the paper's.
    """

    layers: int
    columns: int
    top: str = "free"
    bottom: str = "free"
    model: GranularModel = field(default_factory=GranularModel)

    def __post_init__(self):
        object.__setattr__(self, "layers", integer("layers", self.layers, minimum=1))
        object.__setattr__(self, "columns", integer("columns", self.columns, minimum=1))
        choice("top termination", self.top, TERMINATIONS)
        choice("bottom termination", self.bottom, TERMINATIONS)
        if not isinstance(self.model, GranularModel):
            raise ParameterError(f"model must be a GranularModel, got {self.model!r}")

    def finalized(self) -> "FinalizedRibbon":
        """Build the k-independent triplets once; the description is left unchanged."""
        return FinalizedRibbon(self)


class FinalizedRibbon:
    """An assembled ribbon: produces ``K(k_y)`` with open (or, for tests, Bloch-periodic) x ends.

    Attributes
    ----------
    n_layers, n_columns, n_sites, n_dof : int
    mass_diagonal : ndarray, shape=(n_dof,)
    site_column, site_layer : ndarray, shape=(n_sites,), int
    dof_site, dof_component : ndarray, shape=(n_dof,), int
    slab : FinalizedSlab
        The N-layer slab with the same terminations (the ribbon's Bloch cell).
    """

    def __init__(self, ribbon: Ribbon):
        self.description = ribbon
        self.model = ribbon.model
        self.n_layers = n = ribbon.layers
        self.n_columns = nx = ribbon.columns
        self.top, self.bottom = ribbon.top, ribbon.bottom
        self.n_sites = n * nx
        self.n_dof = 6 * self.n_sites
        self.slab = Slab(n, top=ribbon.top, bottom=ribbon.bottom, model=ribbon.model).finalized()
        self.site_column = np.repeat(np.arange(nx), n)
        self.site_layer = np.tile(np.arange(n), nx)
        self.dof_site = np.repeat(np.arange(self.n_sites), 6)
        self.dof_component = np.tile(np.arange(6), self.n_sites)
        self.mass_diagonal = np.tile(self.slab.mass_diagonal, nx)
        # Per offset d: the slab block's triplets (rows, cols, real values) and the column shift 2 d_x.
        self._offsets_a = self.slab.offsets_a
        self._blocks = []
        for d, k_d in zip(self._offsets_a, self.slab.offset_matrices(gauge="physical")):
            coo = k_d.tocoo()
            keep = coo.data != 0
            # K_d are real: the contact elements are real, only the Bloch phases are complex.
            self._blocks.append((int(round(2 * d[0])), d[1], coo.row[keep], coo.col[keep], coo.data[keep].real))
        self._end_correction = self._free_end_blocks()

    def _free_end_blocks(self) -> dict:
        """Self-stiffness the end columns lose with their outward bonds, per side, shape=(N, 6, 6).

        The slab's diagonal block holds ``K_aa`` of all 12 bonds; a free x face has no neighbour
        beyond it, so ``K_aa`` of the bonds pointing out of the ribbon is removed (bonds to the layer
        above/below only where that layer exists: the top/bottom terminations already handled
        theirs).
        """
        bonds, k_self, _ = bond_blocks(self.model)
        n = self.n_layers
        out = {}
        for side, sign in (("left", -1.0), ("right", 1.0)):
            outward = sign * bonds[:, 0] > 0
            in_layer = k_self[outward & (bonds[:, 2] == 0)].sum(axis=0)
            up = k_self[outward & (bonds[:, 2] > 0)].sum(axis=0)
            down = k_self[outward & (bonds[:, 2] < 0)].sum(axis=0)
            layer = np.arange(n)
            lost = (in_layer[None] + (layer < n - 1)[:, None, None] * up[None]
                    + (layer > 0)[:, None, None] * down[None])
            out[side] = -lost
        return out

    def stiffness(self, k_y_pi_over_a: float = 0.0, *, periodic_k_x_pi_over_a: float | None = None) -> sp.csr_matrix:
        """Stiffness in SI units, CSR, shape=(n_dof, n_dof).

        Parameters
        ----------
        k_y_pi_over_a : float
            Bloch wavevector along y in units of pi/a (default 0).
        periodic_k_x_pi_over_a : float or None
            None (default): open x ends, free x faces (the end columns lose their outward bonds
            together with those bonds' self-stiffness).  A number: Bloch-periodic along x with
            ``q(i + columns) = q(i) e^{i k_x columns a/2}`` -- the ribbon's spectrum is then the
            union of the slab's at ``k_x + 4 m / columns`` (pi/a), m = 0 .. columns-1.

        Returns
        -------
        csr_matrix
            float64 (real symmetric) when the matrix is real, else complex128 Hermitian.
        """
        k_y = real_number("k_y", k_y_pi_over_a)
        n6 = 6 * self.n_layers
        nx = self.n_columns
        column = np.arange(nx)
        rows, cols, vals = [], [], []
        for shift, d_y, r, c, v in self._blocks:
            target = column + shift
            phase = np.full(nx, np.exp(1j * np.pi * k_y * d_y))
            if periodic_k_x_pi_over_a is None:
                inside = (target >= 0) & (target < nx)
                src, target, phase = column[inside], target[inside], phase[inside]
            else:
                k_x = real_number("periodic k_x", periodic_k_x_pi_over_a)
                wraps = np.floor_divide(target, nx)
                phase = phase * np.exp(1j * np.pi * k_x * 0.5 * nx * wraps)
                src, target = column, target - wraps * nx
            rows.append((src[:, None] * n6 + r[None, :]).ravel())
            cols.append((target[:, None] * n6 + c[None, :]).ravel())
            vals.append((phase[:, None] * v[None, :]).ravel())
        if periodic_k_x_pi_over_a is None:
            # Free x faces: remove the self-stiffness of the bonds that leave the ribbon.
            n = self.n_layers
            r6, c6 = np.meshgrid(np.arange(6), np.arange(6), indexing="ij")
            base = 6 * np.arange(n)[:, None, None]
            for column, side in ((0, "left"), (nx - 1, "right")):
                rows.append((column * n6 + base + r6[None]).ravel())
                cols.append((column * n6 + base + c6[None]).ravel())
                vals.append(self._end_correction[side].ravel().astype(complex))
        values = np.concatenate(vals)
        if np.all(values.imag == 0):
            values = values.real
        k = sp.coo_matrix((values, (np.concatenate(rows), np.concatenate(cols))), shape=(self.n_dof, self.n_dof))
        return k.tocsr()

    def site_positions(self) -> NDArray[np.float64]:
        """Position in metres of the bead of each site that lies nearest y = 0, shape=(n_sites, 3).

        Site ``(i, l)`` has beads at ``y = j a/2`` with ``j ≡ i + l (mod 2)``: x = i a/2, z = l a/2,
        y = 0 or a/2.
        """
        half = 0.5 * self.model.lattice_constant
        i, l = self.site_column, self.site_layer
        return np.column_stack([i * half, ((i + l) % 2) * half, l * half])

    def site_index(self, column, layer) -> NDArray[np.int64]:
        """Site index ``column * N + layer`` (array_like, broadcast)."""
        return np.asarray(column) * self.n_layers + np.asarray(layer)

    def __repr__(self) -> str:
        return (f"FinalizedRibbon(layers={self.n_layers}, columns={self.n_columns}, top={self.top!r}, "
                f"bottom={self.bottom!r}, n_dof={self.n_dof})")

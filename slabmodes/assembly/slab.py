"""The N-layer (001) slab: sparse ``K(k∥)``, diagonal ``M``, terminations, DOF map (docs/model.md §5-§7).

Following Kwant's builder/finalized split, :class:`Slab` is the description a
user writes and :meth:`Slab.finalized` turns it once into a
:class:`FinalizedSlab` that holds everything that does not depend on k∥: the
CSR sparsity pattern, the per-offset 6x6 block tables and, for every nonzero,
the index of the block entry it takes its value from.  Every bead of a given
layer type sees the same 12 bond vectors, so the matrix has only six distinct
6x6 blocks (interior, bottom, top and single-layer diagonals, the upward and
the downward coupling):

    K(k∥) = sum_d exp(i k∥.d) K_d,   K_d[nz] = table_d[source[nz]]

and reassembly at a new k∥ is one vectorised gather over the nonzeros.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, integer
from ..errors import ParameterError
from ..model.materials import GranularModel
from ._bonds import bond_blocks, mass_diagonal
from ._gauge import COMPONENTS, SLAB_GAUGE
from ._pattern import BlockTableSlab

__all__ = ["Slab", "FinalizedSlab", "LayerBlocks", "TERMINATIONS", "SLAB_GAUGE", "COMPONENTS"]

TERMINATIONS = ("free", "wall", "fixed")

# Block types of the block-tridiagonal matrix.
INTERIOR, BOTTOM, TOP, SINGLE, UPPER, LOWER = range(6)
_N_TYPES = 6


def _offsets_and_tables(model: GranularModel, top: str, bottom: str) -> tuple[NDArray, NDArray]:
    """The 9 in-plane offsets (units of a) and the SI block table, shape=(9, 6, 6, 6), complex."""
    bonds, k_self, k_pair = bond_blocks(model)
    in_layer = np.flatnonzero(bonds[:, 2] == 0)
    up = np.flatnonzero(bonds[:, 2] > 0)
    down = np.flatnonzero(bonds[:, 2] < 0)
    offsets = np.vstack([[0.0, 0.0], bonds[in_layer, :2], bonds[up, :2]])
    offset_of = {tuple(o): i for i, o in enumerate(offsets)}

    def index(b):
        return offset_of[tuple(bonds[b, :2])]

    table = np.zeros((len(offsets), _N_TYPES, 6, 6), dtype=complex)
    table[0, INTERIOR] = k_self.sum(axis=0)
    for b in in_layer:
        table[index(b), INTERIOR] += k_pair[b]

    def missing(side):
        # Stiffness the surface bead loses with its missing contacts, replaced by what the
        # termination adds: only the K_aa part, since u_b = w_b = 0 (docs/model.md §6).
        lost = k_self[up if side == "top" else down].sum(axis=0)
        term = top if side == "top" else bottom
        if term == "free":
            added = 0.0
        elif term == "fixed":
            added = lost
        else:  # wall: one contact with a rigid plane, normal +-z, contact point at r_b
            normal = np.array([[0.0, 0.0, 0.5 if side == "top" else -0.5]])
            added = bond_blocks(model, normal)[1][0]
        return added - lost

    for t in (BOTTOM, TOP, SINGLE):
        table[:, t] = table[:, INTERIOR]
    table[0, BOTTOM] += missing("bottom")
    table[0, TOP] += missing("top")
    table[0, SINGLE] += missing("bottom") + missing("top")
    for b in up:
        table[index(b), UPPER] += k_pair[b]
    for b in down:
        table[index(b), LOWER] += k_pair[b]
    return offsets, table


@dataclass(frozen=True)
class LayerBlocks:
    """The distinct 6x6 blocks of a slab's Bloch matrix at a batch of k∥.

    Attributes
    ----------
    diagonal : ndarray, shape=(n_k, 4, 6, 6)
        Diagonal blocks by type: interior, bottom (layer 0), top (layer N-1), single (N = 1).
    upper : ndarray, shape=(n_k, 6, 6)
        Coupling of layer l (rows) to layer l+1 (columns); the lower one is its transpose
        (conjugate transpose in the physical gauge).
    layer_type : ndarray, shape=(N,), int
        Index into ``diagonal`` of every layer.
    """

    diagonal: NDArray
    upper: NDArray
    layer_type: NDArray


@dataclass(frozen=True)
class Slab:
    """Description of an N-layer slab of one surface cut; call :meth:`finalized` to assemble.

    Parameters
    ----------
    layers : int
        Number of layers N >= 1; layer 0 is the bottom.
    top, bottom : {"free", "wall", "fixed"}
        Terminations of layer N-1 and layer 0 (docs/model.md §6).
    model : GranularModel
        Beads and contacts; default the paper's.
    surface : {"001", "110", "111"}
        The cut (docs/model.md §5b); "001" is the slab of :class:`FinalizedSlab`.
    """

    layers: int
    top: str = "free"
    bottom: str = "free"
    model: GranularModel = field(default_factory=GranularModel)
    surface: str = "001"

    def __post_init__(self):
        from ..lattice.cuts import surface_cut

        object.__setattr__(self, "layers", integer("layers", self.layers, minimum=1))
        choice("top termination", self.top, TERMINATIONS)
        choice("bottom termination", self.bottom, TERMINATIONS)
        if not isinstance(self.model, GranularModel):
            raise ParameterError(f"model must be a GranularModel, got {self.model!r}")
        object.__setattr__(self, "surface", surface_cut(self.surface).name)

    def finalized(self):
        """Build the k-independent data once; the description is left unchanged.

        Returns a :class:`FinalizedSlab` for the (001) surface and a
        :class:`~slabmodes.assembly.cut.FinalizedCutSlab` for the others (same interface).

        Raises
        ------
        ParameterError
            The slab would not fit in memory (estimated before allocating, :mod:`slabmodes._memory`).
        """
        from .._memory import check_layers_fit

        if self.surface != "001":
            from .cut import FinalizedCutSlab, check_cut_fits

            check_cut_fits(self.layers, self.surface)
            return FinalizedCutSlab(self)
        check_layers_fit(self.layers)
        return FinalizedSlab(self)


class FinalizedSlab(BlockTableSlab):
    """An assembled slab: produces ``K(k∥)`` cheaply for any k∥.

    Matrices are in the real gauge (``U^H K U`` with ``U = diag(i, i, 1, i, i, 1)``
    per bead) unless ``gauge="physical"`` is asked for; DOFs are in natural order,
    index ``6 l + c`` for layer ``l`` and component ``c`` of :data:`COMPONENTS`.
    """

    def __init__(self, slab: Slab):
        from ..lattice.cuts import surface_cut

        self.description = slab
        self.model = slab.model
        self.surface = surface_cut("001")
        self.is_complex = False
        self.n_layers = n = slab.layers
        self.top, self.bottom = slab.top, slab.bottom
        self.n_dof = 6 * n
        self.offsets_a, table = _offsets_and_tables(slab.model, slab.top, slab.bottom)
        bead_mass = mass_diagonal(slab.model)
        self.mass_diagonal = np.tile(bead_mass, n)
        self.gauge = np.tile(SLAB_GAUGE, n)
        self.dof_layer = np.repeat(np.arange(n), 6)
        self.dof_component = np.tile(np.arange(6), n)
        # Tables: physical gauge in SI, and real gauge in SI and mass-scaled.
        g = SLAB_GAUGE
        s = 1.0 / np.sqrt(bead_mass)
        self._table = {"physical": table,
                       "real": np.conj(g)[:, None] * table * g[None, :],
                       "real_scaled": np.conj(g * s)[:, None] * table * (g * s)[None, :]}
        self._layer_type = np.full(n, INTERIOR)
        if n == 1:
            self._layer_type[0] = SINGLE
        else:
            self._layer_type[0], self._layer_type[-1] = BOTTOM, TOP
        # The CSR pattern is built on first use: the sector engine solves windows from the block
        # tables alone, and at 1e5 layers the pattern is 0.1 s and 130 MB.

    def _build_pattern(self):
        # Rows of layer l hold the columns of layers l-1, l, l+1 in ascending order, so the
        # CSR arrays come straight out of broadcasting, with no sort (N = 1e5 in ~0.1 s).
        n = self.n_layers
        c = np.arange(6, dtype=np.int32)
        slots = np.array([-1, 0, 1], dtype=np.int32)
        layer = np.arange(n, dtype=np.int32)
        cols = (6 * (layer[:, None, None, None] + slots[None, None, :, None]) + c[None, None, None, :])
        cols = np.broadcast_to(cols, (n, 6, 3, 6))
        block_type = np.stack([np.full(n, LOWER, np.int32), self._layer_type.astype(np.int32),
                               np.full(n, UPPER, np.int32)], axis=1)
        src = block_type[:, None, :, None] * 36 + (c * 6)[None, :, None, None] + c[None, None, None, :]
        # Drop the neighbour slots that fall outside the slab (below layer 0, above layer N-1).
        keep_first = np.ones((6, 3, 6), bool)
        keep_first[:, 0] = False
        keep_last = np.ones((6, 3, 6), bool)
        keep_last[:, 2] = False
        if n == 1:
            keep_first &= keep_last
            self.indices = cols[0][keep_first]
            self._source = src[0][keep_first]
        else:
            self.indices = np.concatenate([cols[0][keep_first], cols[1:-1].ravel(), cols[-1][keep_last]])
            self._source = np.concatenate([src[0][keep_first], src[1:-1].ravel(), src[-1][keep_last]])
        row_nnz = np.full(self.n_dof, 18, dtype=np.int32)
        row_nnz[:6] -= 6
        row_nnz[-6:] -= 6
        self.indptr = np.concatenate([[0], np.cumsum(row_nnz, dtype=np.int64)]).astype(np.int32)
        self.nnz = len(self.indices)

    # ------------------------------------------------------------------ k-dependence (BlockTableSlab)
    def layer_blocks(self, k_pi_over_a: ArrayLike, *, mass_scaled: bool = True, gauge: str = "real") -> LayerBlocks:
        """The distinct 6x6 blocks at a batch of k∥ (shape=(n_k, 2)), for layer recursions."""
        choice("gauge", gauge, ("real", "physical"))
        which = "physical" if gauge == "physical" else ("real_scaled" if mass_scaled else "real")
        table = self._table[which]
        if gauge == "physical" and mass_scaled:
            s = 1.0 / np.sqrt(mass_diagonal(self.model))
            table = s[:, None] * table * s[None, :]
        blocks = np.einsum("kd,dtij->ktij", self._phases(k_pi_over_a), table)
        if gauge == "real":
            blocks = blocks.real
        return LayerBlocks(diagonal=blocks[:, :4], upper=blocks[:, UPPER], layer_type=self._layer_type.copy())

    # ------------------------------------------------------------------ maps
    def to_physical(self, vectors_real_scaled: NDArray) -> NDArray[np.complex128]:
        """Map eigenvectors ``y`` of ``H`` (real gauge, mass-scaled) to displacements ``q = U M^-1/2 y``.

        Orthonormal ``y`` become M-orthonormal ``q``; shape is kept, (6N,) or (6N, n_modes).
        """
        y = np.asarray(vectors_real_scaled)
        f = self.gauge / np.sqrt(self.mass_diagonal)
        return f[:, None] * y if y.ndim == 2 else f * y

    def bead_positions(self) -> NDArray[np.float64]:
        """Positions of the reference bead of each layer in metres, shape=(N, 3).

        Layer ``l`` sits at ``((l mod 2) a/2, 0, l a/2)``.
        """
        layer = np.arange(self.n_layers)
        a = self.model.lattice_constant
        return np.column_stack([(layer % 2) * 0.5 * a, np.zeros(self.n_layers), 0.5 * a * layer])

    def __repr__(self) -> str:
        return f"FinalizedSlab(layers={self.n_layers}, top={self.top!r}, bottom={self.bottom!r}, nnz={self.nnz})"

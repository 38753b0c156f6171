"""Bond blocks of a surface cut in its frame, and the interior layer couplings B_m(k∥) (docs/model.md §5b).

Displacements and rotations are expressed in the surface frame: ``u_frame = R u``
and ``w_frame = R w`` with ``R = cut.frame`` (the rows x, y, n), so every 6x6
contact block becomes ``R6 K R6^T`` with ``R6 = diag(R, R)``.  (The contact law
is isotropic, so this is also the element of the rotated bond; the (110) frame
of the issue is left-handed, x × y = -n, and rotating the blocks, rather than
re-evaluating the contact law in frame coordinates, keeps ``w`` the physical
rotation vector there too.)
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, finite_array
from ..errors import ParameterError
from ..lattice.cuts import SurfaceCut, surface_cut
from ..model.materials import GranularModel
from ._bonds import bond_blocks, mass_diagonal
from ._gauge import SLAB_GAUGE
from ._pattern import BlockTableSlab

__all__ = ["cut_bond_blocks", "wall_block", "layer_couplings", "FinalizedCutSlab", "CutLayerBlocks", "check_cut_fits",
           "MIRROR_X_GAUGE"]


def _rotation6(cut: SurfaceCut) -> NDArray:
    r6 = np.zeros((6, 6))
    r6[:3, :3] = r6[3:, 3:] = cut.frame
    return r6


@functools.lru_cache(maxsize=64)
def _cached_blocks(model: GranularModel, name: str) -> tuple[NDArray, NDArray, NDArray]:
    cut = surface_cut(name)
    _, k_self, k_pair = bond_blocks(model)
    r6 = _rotation6(cut)
    out = (np.asarray(cut.bonds_a), np.einsum("ia,mab,jb->mij", r6, k_self, r6),
           np.einsum("ia,mab,jb->mij", r6, k_pair, r6))
    for b in out[1:]:
        b.setflags(write=False)
    return out


def cut_bond_blocks(model: GranularModel, cut) -> tuple[NDArray, NDArray, NDArray]:
    """The 12 bonds and their contact blocks in the surface frame of ``cut``.

    Returns
    -------
    bonds_a : ndarray, shape=(12, 3)
        Bond vectors in the frame, units of a (``cut.bonds_a``).
    k_self, k_pair : ndarray, shape=(12, 6, 6), float64
        ``K_aa`` and ``K_ab`` of each bond, frame components, SI; cached and read-only.
    """
    return _cached_blocks(model, surface_cut(cut).name)


def wall_block(model: GranularModel, cut, side: str) -> NDArray[np.float64]:
    """``K_aa`` of a contact with a rigid plane of normal ``+n`` (top) or ``-n`` (bottom) at r_b, frame, shape=(6, 6)."""
    cut = surface_cut(cut)
    normal = cut.frame[2] * (0.5 if side == "top" else -0.5)
    r6 = _rotation6(cut)
    return r6 @ bond_blocks(model, normal[None, :])[1][0] @ r6.T


def layer_couplings(model: GranularModel, cut, k_pi_over_a: ArrayLike, *, mass_scaled: bool = True) -> NDArray:
    """Interior layer couplings ``B_m(k∥)``, m = -J..J (J = ``cut.max_jump``), physical gauge, frame components.

    ``B_m = delta_m0 sum_bonds K_aa + sum_{bonds with jump m} K_ab exp(i pi k∥.d∥)``, so that
    ``sum_m B_m exp(i q m)`` is the bulk Bloch matrix of :func:`~slabmodes.assembly.bulk.bulk_dynamical_matrix`
    (physical gauge) at the cubic wavevector ``frame.T @ (k_x, k_y, q / (pi h))`` (pi/a), rotated into the frame.
    Rows of an interior layer only: no terminations.

    Parameters
    ----------
    model : GranularModel
    cut : str or SurfaceCut
        ``"001"``, ``"110"`` or ``"111"``.
    k_pi_over_a : array_like, shape=(n_k, 2) or (2,)
        In-plane wavevectors (k_x, k_y) in pi/a along the frame's x and y (a single point counts as n_k = 1).
    mass_scaled : bool
        Return ``M^-1/2 B_m M^-1/2`` (rad^2/s^2) instead of SI stiffness.

    Returns
    -------
    ndarray, shape=(n_k, 2J+1, 6, 6), complex128
        ``B[:, J + m]`` couples layer l (rows) to layer l + m (columns); ``B_{-m} = B_m^H``.
    """
    cut = surface_cut(cut)
    k = np.atleast_2d(finite_array("k∥", k_pi_over_a, (2,)))
    bonds, k_self, k_pair = cut_bond_blocks(model, cut)
    J = cut.max_jump
    phase = np.exp(1j * np.pi * k @ bonds[:, :2].T)  # (n_k, 12)
    onehot = (cut.jumps[:, None] == np.arange(-J, J + 1)[None, :]).astype(float)  # (12, 2J+1)
    B = np.einsum("kb,bm,bij->kmij", phase, onehot, k_pair)
    B[:, J] += k_self.sum(axis=0)
    if mass_scaled:
        s = 1.0 / np.sqrt(mass_diagonal(model))
        B = B * (s[:, None] * s[None, :])
    return B


# ---------------------------------------------------------------------------- the finalized cut slab

def _diagonal_type(depth_bottom, depth_top, J):
    """Index of the diagonal block of a layer ``depth_bottom`` layers above layer 0 and ``depth_top`` below
    layer N-1 (both clipped at J): 0 is the interior; for J = 1 the order is interior, bottom, top, single
    as in :class:`~slabmodes.assembly.slab.FinalizedSlab`."""
    return (J - np.minimum(depth_top, J)) * (J + 1) + (J - np.minimum(depth_bottom, J))


def _cut_tables(model: GranularModel, cut: SurfaceCut, top: str, bottom: str) -> tuple[NDArray, NDArray]:
    """In-plane offsets (units of a) and block table (physical gauge, SI), complex.

    Returns
    -------
    offsets_a : ndarray, shape=(n_off, 2)
    table : ndarray, shape=(n_off, (J+1)^2 + 2J+1, 6, 6)
        Types ``< (J+1)^2``: diagonal blocks by distance to the two surfaces (:func:`_diagonal_type`);
        type ``(J+1)^2 + J + m``: the coupling of layer l to layer l+m (m != 0; the m = 0 slot stays zero).
    """
    bonds, k_self, k_pair = cut_bond_blocks(model, cut)
    J, jumps = cut.max_jump, cut.jumps
    n_diag = (J + 1) ** 2
    planar = np.vstack([[0.0, 0.0], bonds[:, :2]])
    _, first, inverse = np.unique(np.round(planar, 12), axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    offsets = planar[first]  # exact representatives (the rounding only groups equal offsets)
    zero, bond_offset = inverse[0], inverse[1:]
    table = np.zeros((len(offsets), n_diag + 2 * J + 1, 6, 6), dtype=complex)
    # Interior diagonal: every bond's K_aa at offset 0, in-layer bonds' K_ab at their offsets.
    in_layer = jumps == 0
    table[zero, :n_diag] += k_self.sum(axis=0)
    np.add.at(table, (bond_offset[in_layer], slice(0, n_diag)), k_pair[in_layer][:, None])
    between = ~in_layer
    np.add.at(table, (bond_offset[between], n_diag + J + jumps[between]), k_pair[between])

    def correction(side: str, depth: int) -> NDArray:
        # A layer `depth` layers inside the surface loses the bonds that would cross it and gets what
        # the termination adds: fixed keeps their K_aa (u_b = w_b = 0 beyond), a wall is one contact
        # with a rigid plane at r_b, touched by the outermost layer only (docs/model.md §5b, §6).
        missing = jumps > depth if side == "top" else jumps < -depth
        term = top if side == "top" else bottom
        lost = k_self[missing].sum(axis=0)
        if term == "fixed":
            return np.zeros((6, 6))
        if term == "wall" and depth == 0:
            return wall_block(model, cut, side) - lost
        return -lost

    depth = np.arange(J + 1)
    for b in depth:  # (J+1)^2 <= 9 small 6x6 sums, once per slab
        for t in depth:
            table[zero, _diagonal_type(b, t, J)] += correction("bottom", b) + correction("top", t)
    return offsets, table


@dataclass(frozen=True)
class CutLayerBlocks:
    """Block-tridiagonal data of a cut slab's ``H`` at a batch of k∥ (for the inertia counts and solvers).

    Layers are grouped ``J`` at a time (J = ``cut.max_jump``) into block rows of size ``b = 6 J``, so
    that only neighbouring block rows couple; the last one is padded when J does not divide N.

    Attributes
    ----------
    diagonal : ndarray, shape=(n_k, T, b, b)
        Distinct diagonal blocks (padded DOFs: :data:`PADDING_VALUE` times ``scale`` on the diagonal,
        uncoupled).
    upper : ndarray, shape=(n_k, b, b), or (n_k, 2, b, b) when padded
        Coupling of block row s (rows) to s+1 (columns), the same for every s (with padding the last
        link, ``link_type`` 1, has the columns of the padded DOFs zeroed).
    layer_type : ndarray, shape=(L,), int
        Index into ``diagonal`` of every block row (L = ceil(N / J)).
    link_type : ndarray, shape=(L-1,), int
        Index into ``upper`` of every link (all zeros without padding).
    padding : int
        Trailing padded DOFs.
    scale : ndarray, shape=(n_k,)
        Largest entry of the unpadded blocks (for singularity tests).
    """

    diagonal: NDArray
    upper: NDArray
    layer_type: NDArray
    link_type: NDArray
    padding: int
    scale: NDArray


def check_cut_fits(layers: int, surface: str) -> None:
    """Refuse a cut slab whose estimated solve memory exceeds what the machine has, naming both numbers.

    The (001) estimate per layer (:data:`slabmodes._memory.BYTES_PER_LAYER`, 18 nonzeros per row) scaled by
    the cut's nonzeros per row (6 (2J+1)) and by 2 for complex values.
    """
    from .._memory import BYTES_PER_LAYER, available_bytes

    cut = surface_cut(surface)
    per_layer = BYTES_PER_LAYER * (2 * cut.max_jump + 1) / 3.0 * (2.0 if cut.name == "111" else 1.0)
    need, have = per_layer * float(layers), available_bytes()
    if need > have:
        raise ParameterError(f"a {layers:g}-layer ({cut.name}) slab needs about {need / 1e9:.3g} GB "
                             f"({per_layer / 1e3:.3g} kB per layer) but {have / 1e9:.3g} GB are available")


#: Mirror x -> -x with time reversal makes the (111) slab real on k_y = 0 with this per-bead gauge
#: (u_x and the in-plane-normal rotations w_y, w_z flip under the mirror: they get the factor i).
MIRROR_X_GAUGE = np.array([1j, 1, 1, 1, 1j, 1j])

_PAD = np.iinfo(np.int32).max  # layer type of a padded slot (sorts after every real type)

#: Diagonal of padded DOFs relative to the largest entry: above any shift, never counted.
PADDING_VALUE = 1.0e30


class FinalizedCutSlab(BlockTableSlab):
    """An assembled slab of any cut: produces ``K(k∥)`` cheaply for any k∥ (docs/model.md §5b).

    ``K(k∥) = sum_d exp(i pi k∥.d) K_d`` over the cut's in-plane bond offsets d, each ``K_d`` gathered
    from a small table of distinct 6x6 blocks through a k-independent CSR pattern.  DOFs are in natural
    order, index ``6 l + c`` for layer l and component c of (u_x, u_y, u_z, w_x, w_y, w_z) in the
    surface frame.  The working gauge (``gauge="real"``) is ``U^H K U`` with ``U = diag(i, i, 1, i, i, 1)``
    per bead for (001) and (110), real symmetric by C2 about the normal with time reversal; the (111)
    slab has no such axis and stays complex Hermitian in the physical gauge (``is_complex``).

    Parameters
    ----------
    slab : Slab
        The description, with ``surface`` one of :data:`~slabmodes.lattice.cuts.CUTS`.
    """

    def __init__(self, slab):
        self.description = slab
        self.model = slab.model
        self.surface = cut = surface_cut(slab.surface)
        self.n_layers = n = slab.layers
        self.top, self.bottom = slab.top, slab.bottom
        self.n_dof = 6 * n
        self.is_complex = cut.name == "111"
        self.max_jump = J = cut.max_jump
        self.offsets_a, table = _cut_tables(slab.model, cut, slab.top, slab.bottom)
        bead_mass = mass_diagonal(slab.model)
        bead_gauge = np.ones(6, dtype=complex) if self.is_complex else SLAB_GAUGE
        self.mass_diagonal = np.tile(bead_mass, n)
        self.gauge = np.tile(bead_gauge, n)
        self.dof_layer = np.repeat(np.arange(n), 6)
        self.dof_component = np.tile(np.arange(6), n)
        g, s = bead_gauge, 1.0 / np.sqrt(bead_mass)
        self._table = {"physical": table,
                       "physical_scaled": s[:, None] * table * s[None, :],
                       "real": np.conj(g)[:, None] * table * g[None, :],
                       "real_scaled": np.conj(g * s)[:, None] * table * (g * s)[None, :]}
        layer = np.arange(n)
        self._layer_type = _diagonal_type(layer, n - 1 - layer, J).astype(np.int32)
        # The CSR pattern is built on first use, as in FinalizedSlab: the layered solvers work from
        # the block tables alone.

    def _build_pattern(self):
        # Rows of layer l hold the columns of layers l-J..l+J inside the slab, in ascending order,
        # so the CSR arrays come straight out of broadcasting (no sort): the interior layers all have
        # the same row of blocks, shifted by 6 per layer; the <= 2J layers near a surface are masked.
        n, J = self.n_layers, self.max_jump
        n_diag = (J + 1) ** 2
        c = np.arange(6, dtype=np.int32)
        jump = np.arange(-J, J + 1, dtype=np.int32)
        offsets = (6 * jump[None, None, :, None] + c[None, None, None, :]).astype(np.int32)  # (1, 1, 2J+1, 6)

        def rows(layer):
            layer = layer.astype(np.int32)
            block = np.where(jump[None, :] == 0, self._layer_type[layer][:, None], n_diag + J + jump[None, :])
            src = (block[:, None, :, None] * 36 + (6 * c)[None, :, None, None] + c[None, None, None, :]).astype(np.int32)
            cols = np.broadcast_to(6 * layer[:, None, None, None] + offsets, src.shape)
            inside = (layer[:, None] + jump[None, :] >= 0) & (layer[:, None] + jump[None, :] < n)
            mask = np.broadcast_to(inside[:, None, :, None], src.shape)
            return cols[mask], src[mask], 6 * inside.sum(axis=1)

        layer = np.arange(n)
        edge = (layer < J) | (layer > n - 1 - J)
        lo, hi = rows(layer[edge & (layer < J)]), rows(layer[edge & (layer >= J)])
        interior = layer[~edge].astype(np.int32)
        cols = (6 * interior[:, None, None, None] + offsets + np.zeros((1, 6, 1, 1), np.int32)).reshape(-1)
        src0 = (np.where(jump == 0, 0, n_diag + J + jump)[None, :, None] * 36 + (6 * c)[:, None, None]
                + c[None, None, :]).astype(np.int32)  # (6, 2J+1, 6): interior type 0
        src = np.broadcast_to(src0, (len(interior),) + src0.shape).reshape(-1)
        self.indices = np.concatenate([lo[0], cols, hi[0]])
        self._source = np.concatenate([lo[1], src, hi[1]])
        per_layer = np.concatenate([lo[2], np.full(len(interior), 6 * (2 * J + 1)), hi[2]])
        row_nnz = np.repeat(per_layer.astype(np.int64), 6)
        self.indptr = np.concatenate([[0], np.cumsum(row_nnz)]).astype(np.int64 if row_nnz.sum() >= 2**31 else np.int32)
        self.nnz = len(self.indices)

    # ------------------------------------------------------------------ k-dependence (BlockTableSlab)
    def layer_blocks(self, k_pi_over_a: ArrayLike, *, mass_scaled: bool = True, gauge: str = "real") -> CutLayerBlocks:
        """Block rows of ``J`` layers at a batch of k∥ (shape=(n_k, 2)), for inertia counts and layer recursions."""
        choice("gauge", gauge, ("real", "physical"))
        which = gauge + ("_scaled" if mass_scaled else "")
        blocks = np.einsum("kd,dtij->ktij", self._phases(k_pi_over_a), self._table[which])  # (n_k, types, 6, 6)
        if self._real(which):
            blocks = blocks.real
        n, J = self.n_layers, self.max_jump
        n_diag = (J + 1) ** 2
        n_rows = -(-n // J)
        padding = 6 * (n_rows * J - n)
        per_layer = np.concatenate([self._layer_type, np.full(n_rows * J - n, _PAD, np.int32)]).reshape(n_rows, J)
        # Only the block rows within J layers of a surface differ from the interior (kind 0, all zeros).
        edge = np.flatnonzero(per_layer.any(axis=1))
        row_kinds, inverse = np.unique(np.vstack([np.zeros((1, J), np.int32), per_layer[edge]]), axis=0,
                                       return_inverse=True)
        layer_type = np.zeros(n_rows, dtype=np.int64)
        layer_type[edge] = inverse.reshape(-1)[1:]
        row_kinds = np.where(row_kinds == _PAD, -1, row_kinds)
        b = 6 * J
        n_k = blocks.shape[0]
        scale = np.abs(blocks).max(axis=(1, 2, 3))
        diagonal = np.zeros((n_k, len(row_kinds), b, b), dtype=blocks.dtype)
        upper = np.zeros((n_k, b, b), dtype=blocks.dtype)
        for i in range(J):  # J^2 <= 4 sub-blocks of the grouped rows
            for j in range(J):
                m = j - i
                if m:
                    present = (row_kinds[:, i] >= 0) & (row_kinds[:, j] >= 0)
                    diagonal[:, present, 6 * i:6 * i + 6, 6 * j:6 * j + 6] = blocks[:, n_diag + J + m][:, None]
                if J + j - i <= J:
                    upper[:, 6 * i:6 * i + 6, 6 * j:6 * j + 6] = blocks[:, n_diag + J + (J + j - i)]
            kind = row_kinds[:, i]
            diagonal[:, kind >= 0, 6 * i:6 * i + 6, 6 * i:6 * i + 6] = blocks[:, kind[kind >= 0]]
            pad = np.flatnonzero(kind < 0)
            if len(pad):
                idx = np.arange(6 * i, 6 * i + 6)
                diagonal[:, pad[:, None], idx, idx] = PADDING_VALUE * scale[:, None, None]
        link_type = np.zeros(max(n_rows - 1, 0), dtype=np.int64)
        if padding:  # the last link must not reach the padded DOFs: a second coupling type
            last = upper.copy()
            last[:, :, b - padding:] = 0.0
            upper = np.stack([upper, last], axis=1)
            link_type[-1:] = 1
        return CutLayerBlocks(diagonal=diagonal, upper=upper, layer_type=layer_type.reshape(-1).astype(np.int64),
                              link_type=link_type, padding=padding, scale=scale)

    def real_gauge(self, k_pi_over_a: ArrayLike) -> NDArray | None:
        """A per-DOF gauge ``U`` (shape=(6N,)) making ``U^H K(k∥) U`` real at this k∥, or None.

        (001) and (110): :attr:`gauge` at every k∥.  (111): on the line k_y = 0 (Γ̄–K̄) the mirror
        x -> -x, which maps every layer onto itself, with time reversal makes the slab real with
        ``U = diag(i, 1, 1, 1, i, i)`` per bead (docs/model.md §5b); None elsewhere.
        """
        k = finite_array("k∥", k_pi_over_a, (2,))
        if not self.is_complex:
            return self.gauge
        if k.ndim == 1 and abs(k[1]) <= 1e-12:
            return np.tile(MIRROR_X_GAUGE, self.n_layers)
        return None

    # ------------------------------------------------------------------ maps
    def to_physical(self, vectors_real_scaled: NDArray) -> NDArray[np.complex128]:
        """Map eigenvectors ``y`` of ``H`` (working gauge, mass-scaled) to displacements ``q = U M^-1/2 y``."""
        y = np.asarray(vectors_real_scaled)
        f = self.gauge / np.sqrt(self.mass_diagonal)
        return f[:, None] * y if y.ndim == 2 else f * y

    def bead_positions(self) -> NDArray[np.float64]:
        """Positions of the reference bead of each layer in metres, surface frame, shape=(N, 3).

        Layer l sits at ``(l * layer_shift folded into the cell, l h)``.
        """
        cut = self.surface
        layer = np.arange(self.n_layers)
        planar = layer[:, None] * cut.layer_shift_a[None, :]
        frac = planar @ np.linalg.inv(cut.cell_a)
        planar = (frac - np.floor(frac + 1e-9)) @ cut.cell_a
        return self.model.lattice_constant * np.column_stack([planar, cut.spacing_a * layer])

    def __repr__(self) -> str:
        return (f"FinalizedCutSlab(surface={self.surface.name!r}, layers={self.n_layers}, top={self.top!r}, "
                f"bottom={self.bottom!r}, nnz={self.nnz})")

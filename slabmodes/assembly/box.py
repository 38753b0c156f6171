"""Finite boxes of the FCC crystal: geometry, per-face terminations, vectorised COO assembly by row range.

Beads sit at ``(i, j, l) a/2`` with ``i + j + l`` even, ``0 <= i < n_x``, ``0 <= j < n_y``,
``0 <= l < n_z`` (cubic axes; ``l = 0`` is the bottom, as in :class:`~slabmodes.assembly.Slab`).
Beads ``a/sqrt(2)`` apart are in contact (the 12 FCC bonds).  Each of the six faces
``xmin xmax ymin ymax bottom top`` has its own termination, with the slab's meaning:

``free``
    nothing added;
``wall``
    every bead of the face's outermost plane touches a rigid plane of the face's outward normal
    (contact point at ``r_b``, the same contact law);
``fixed``
    every bond to a missing bead beyond the face keeps its ``K_aa`` part (an immovable crystal
    continues beyond the face).  A bond leaving through an edge (beyond two faces at once)
    is kept when either face is fixed: this is what the ribbon code does at its free x ends
    under a fixed bottom.

With ``k_y_pi_over_a`` given, the box is Bloch-periodic along y instead (no ymin/ymax faces): a
bond leaving through ``y = n_y a/2`` re-enters at ``y = 0`` with the phase of its actual length.
The matrices are then complex Hermitian in the physical gauge; the mirror ``y -> -y`` combined
with time reversal makes them real after ``U = diag(1, i, 1, i, 1, i)`` per bead when ``n_y = 2``
(one period ``a``: the Bloch cell of :mod:`slabmodes.response._ribbon`), and without any gauge when
the supercell phase ``exp(i pi k_y n_y / 2)`` is +-1.  Other supercells fold onto ``n_y = 2`` at
``k_y + 4 m / n_y`` and are refused with that advice.

DOF order: bead ``b`` has rows ``6 b + c`` (``c`` in :data:`~slabmodes.assembly.COMPONENTS`);
beads are ordered by ``i`` (slowest), then ``j``, then ``l`` (fastest), so a contiguous range of
beads is a stack of x-planes and the ranks of a distributed run share only plane interfaces.
Every rank can build its own rows (:meth:`FinalizedBox.rows`) from its bead range alone: no
global matrix is ever formed unless asked for (:meth:`FinalizedBox.stiffness`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .._lazy import scipy_sparse as sp
from .._validate import choice, integer, real_number
from ..errors import ParameterError
from ..model.materials import GranularModel
from ._bonds import bond_blocks, mass_diagonal
from .slab import TERMINATIONS

__all__ = ["Box", "FinalizedBox", "FACES", "EDGES", "CORNERS", "MIRROR_GAUGE"]

#: Face names, in the order of ``Box.faces``: (axis, side) = (0, -), (0, +), (1, -), (1, +), (2, -), (2, +).
FACES = ("xmin", "xmax", "ymin", "ymax", "bottom", "top")
#: The 12 edges: pairs of faces on different axes.
EDGES = tuple(f"{a}/{b}" for ia, a in enumerate(FACES) for b in FACES[ia + 1:]
              if FACES.index(a) // 2 != FACES.index(b) // 2)
#: The 8 corners: one face per axis.
CORNERS = tuple(f"{x}/{y}/{z}" for x in FACES[0:2] for y in FACES[2:4] for z in FACES[4:6])
#: Mirror y -> -y times time reversal: real Bloch matrices of a one-period (n_y = 2) y-periodic box.
MIRROR_GAUGE = np.array([1, 1j, 1, 1j, 1, 1j])
#: Width (bead layers) of the region of a face whose kinetic energy counts as the face's.
FACE_DEPTH = 2


def _faces(faces) -> tuple[str, ...]:
    """Six terminations from a mapping ``{face: termination}`` (missing: free) or a 6-sequence."""
    if faces is None:
        return ("free",) * 6
    if isinstance(faces, dict):
        for name in faces:
            choice("face", name, FACES)
        out = tuple(faces.get(f, "free") for f in FACES)
    else:
        out = tuple(faces)
        if len(out) != 6:
            raise ParameterError(f"faces must give 6 terminations ({' '.join(FACES)}), got {len(out)}")
    for name, term in zip(FACES, out):
        choice(f"{name} termination", term, TERMINATIONS)
    return out


@dataclass(frozen=True)
class Box:
    """Description of a finite FCC box; call :meth:`finalized` to build its DOF map.

    Parameters
    ----------
    size : (int, int, int)
        ``(n_x, n_y, n_z)``: bead planes along x, y and z (a/2 apart); each >= 2 (>= 1 along a
        periodic y).  The box holds about ``n_x n_y n_z / 2`` beads.
    faces : dict or sequence of 6 str, optional
        Termination of each face (:data:`FACES`), ``"free"`` where not given.
    model : GranularModel
        Beads and contacts; default the paper's.
    k_y_pi_over_a : float or None
        None (default): finite along y.  A number: Bloch-periodic along y with this k_y (pi/a);
        ``n_y`` must then be even, and the ymin/ymax faces must be left free.
    """

    size: tuple
    faces: tuple = None
    model: GranularModel = field(default_factory=GranularModel)
    k_y_pi_over_a: float | None = None

    def __post_init__(self):
        try:
            size = tuple(self.size)
        except TypeError:
            raise ParameterError(f"size must be (n_x, n_y, n_z), got {self.size!r}") from None
        if len(size) != 3:
            raise ParameterError(f"size must be (n_x, n_y, n_z), got {self.size!r}")
        size = tuple(integer(f"size n_{a}", n, minimum=1) for a, n in zip("xyz", size))
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "faces", _faces(self.faces))
        if not isinstance(self.model, GranularModel):
            raise ParameterError(f"model must be a GranularModel, got {self.model!r}")
        if self.k_y_pi_over_a is not None:
            k_y = real_number("k_y", self.k_y_pi_over_a)
            object.__setattr__(self, "k_y_pi_over_a", k_y)
            if size[1] % 2:
                raise ParameterError(f"a box periodic along y needs an even n_y (the lattice repeats every 2 "
                                     f"planes), got n_y={size[1]}")
            if self.faces[2] != "free" or self.faces[3] != "free":
                raise ParameterError("a box periodic along y has no ymin/ymax faces; got terminations "
                                     f"ymin={self.faces[2]!r}, ymax={self.faces[3]!r}")
            supercell = 0.5 * k_y * size[1]
            if size[1] != 2 and abs(supercell - round(supercell)) > 1e-12:
                raise ParameterError(
                    f"k_y={k_y!r} with n_y={size[1]}: the y-periodic matrices are real only for n_y = 2 or "
                    f"k_y n_y / 2 integer; a supercell of n_y planes folds onto n_y = 2 at k_y + 4 m / n_y, "
                    f"m = 0 .. n_y/2 - 1: solve those instead")
        else:
            for a, n in zip("xyz", size):
                if n < 2:
                    raise ParameterError(f"size n_{a} must be >= 2 (a single plane has no FCC bonds along "
                                         f"{a}), got {n}")
        if size[0] < 2 or size[2] < 2:
            raise ParameterError(f"size n_x and n_z must be >= 2, got {size}")

    @property
    def periodic_y(self) -> bool:
        return self.k_y_pi_over_a is not None

    def finalized(self) -> "FinalizedBox":
        """Build the bead map and block tables once; the description is left unchanged."""
        return FinalizedBox(self)


class FinalizedBox:
    """A box ready for assembly: bead enumeration, block tables, regions.

    Attributes
    ----------
    n_beads, n_dof : int
    size : (int, int, int)
    faces : tuple of 6 str
    column_offset : ndarray, shape=(n_x n_y + 1,), int64
        First bead of each (i, j) column (columns ordered i slowest).
    gauge : ndarray, shape=(6,), complex
        Per-bead gauge ``U`` of the real matrices (ones for a finite box).
    """

    def __init__(self, box: Box):
        self.description = box
        self.model = box.model
        self.size = nx, ny, nz = box.size
        self.faces = box.faces
        self.periodic_y = box.periodic_y
        self.k_y_pi_over_a = box.k_y_pi_over_a
        column_parity = (np.arange(nx)[:, None] + np.arange(ny)[None, :]).ravel() % 2
        # A column of parity p holds the layers l = p, p + 2, ... < n_z.
        per_column = np.where(column_parity == 0, (nz + 1) // 2, nz // 2)
        self.column_offset = np.concatenate([[0], np.cumsum(per_column)]).astype(np.int64)
        self.n_beads = int(self.column_offset[-1])
        self.n_dof = 6 * self.n_beads
        bonds, self._k_self, self._k_pair = bond_blocks(self.model)
        self._bond_steps = np.rint(2 * bonds).astype(np.int64)  # (12, 3), units of a/2
        self._wall_blocks = self._walls()
        self.bead_mass = mass_diagonal(self.model)
        self.gauge = self._gauge()

    # ------------------------------------------------------------------ geometry
    def bead_coordinates(self, beads: NDArray | slice | None = None) -> NDArray[np.int64]:
        """Integer coordinates ``(i, j, l)`` (units of a/2) of beads, shape=(n, 3).

        Parameters
        ----------
        beads : ndarray of int, slice or None
            Bead indices (default: all).
        """
        if beads is None:
            beads = np.arange(self.n_beads)
        elif isinstance(beads, slice):
            beads = np.arange(self.n_beads)[beads]
        beads = np.asarray(beads, dtype=np.int64)
        nx, ny, nz = self.size
        column = np.searchsorted(self.column_offset, beads, side="right") - 1
        i, j = np.divmod(column, ny)
        parity = (i + j) % 2
        l = parity + 2 * (beads - self.column_offset[column])
        return np.column_stack([i, j, l])

    def bead_index(self, ijl: NDArray) -> NDArray[np.int64]:
        """Bead index of coordinates ``(i, j, l)`` (shape=(n, 3)); -1 outside the box or off-lattice."""
        ijl = np.asarray(ijl, dtype=np.int64)
        i, j, l = ijl[..., 0], ijl[..., 1], ijl[..., 2]
        nx, ny, nz = self.size
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny) & (l >= 0) & (l < nz) & ((i + j + l) % 2 == 0)
        column = np.where(inside, i * ny + j, 0)
        return np.where(inside, self.column_offset[column] + l // 2, -1)

    def bead_positions(self, beads=None) -> NDArray[np.float64]:
        """Bead centres in metres, shape=(n, 3)."""
        return 0.5 * self.model.lattice_constant * self.bead_coordinates(beads).astype(float)

    def face_regions(self, beads=None) -> dict[str, NDArray[np.bool_]]:
        """For every face that exists, which beads lie in its outermost two bead planes, shape=(n,) each."""
        ijl = self.bead_coordinates(beads)
        out = {}
        for f, name in enumerate(FACES):
            axis, upper = divmod(f, 2)
            if axis == 1 and self.periodic_y:
                continue
            n = self.size[axis]
            c = ijl[:, axis]
            out[name] = c >= n - FACE_DEPTH if upper else c < FACE_DEPTH
        return out

    def regions(self, beads=None) -> dict[str, NDArray[np.bool_]]:
        """Regions of beads, ``{name: shape=(n,) bool}``.

        Every face that exists (:data:`FACES`, its two outermost bead planes), every edge
        (``"xmin/bottom"``: where two face regions meet) and corner (``"xmin/ymin/bottom"``), their
        unions ``"edges"`` (beads in two or more face regions) and ``"corners"`` (three), and
        ``"bulk"`` (beads in no face region).
        """
        face = self.face_regions(beads)
        out = dict(face)
        for name in EDGES:
            a, b = name.split("/")
            if a in face and b in face:
                out[name] = face[a] & face[b]
        for name in CORNERS:
            x, y, z = name.split("/")
            if x in face and y in face and z in face:
                out[name] = face[x] & face[y] & face[z]
        n_faces = np.sum([mask for mask in face.values()], axis=0)
        out["edges"] = n_faces >= 2  # every edge region together (corners included)
        out["corners"] = n_faces >= 3
        out["bulk"] = n_faces == 0
        return out

    # ------------------------------------------------------------------ blocks
    def _walls(self) -> NDArray:
        """``K_aa`` of a contact with a rigid plane of each face's outward normal, shape=(6, 6, 6)."""
        normals = np.zeros((6, 3))
        for f in range(6):
            normals[f, f // 2] = 0.5 if f % 2 else -0.5
        return bond_blocks(self.model, normals)[1]

    def _gauge(self) -> NDArray:
        if self.periodic_y and self.size[1] == 2 and self.k_y_pi_over_a != 0:
            return MIRROR_GAUGE.astype(complex)
        return np.ones(6, dtype=complex)

    # ------------------------------------------------------------------ assembly
    def rows(self, first_bead: int, end_bead: int, *, mass_scaled: bool = True) -> sp.csr_matrix:
        """Rows of the beads ``[first_bead, end_bead)`` of the real stiffness (or ``H = M^-1/2 K M^-1/2``).

        Built from the bead range alone (vectorised over beads and the 12 bonds; no global
        matrix), so every MPI rank can assemble exactly the rows it owns.

        Parameters
        ----------
        first_bead, end_bead : int
        mass_scaled : bool
            True (default): ``H`` (eigenvalues omega^2, rad^2/s^2); False: K in SI units.

        Returns
        -------
        csr_matrix, shape=(6 (end_bead - first_bead), n_dof), float64
            Global column indices, sorted, duplicates summed.
        """
        first_bead = integer("first_bead", first_bead, minimum=0)
        end_bead = integer("end_bead", end_bead, minimum=first_bead)
        if end_bead > self.n_beads:
            raise ParameterError(f"end_bead must be <= n_beads={self.n_beads}, got {end_bead}")
        return self.bead_rows(np.arange(first_bead, end_bead, dtype=np.int64), mass_scaled=mass_scaled)

    def bead_rows(self, beads: NDArray, *, mass_scaled: bool = True) -> sp.csr_matrix:
        """Rows of any set of beads (row block ``r`` is bead ``beads[r]``), as :meth:`rows` builds them.

        Parameters
        ----------
        beads : ndarray of int, shape=(n,)
            Bead indices, each in ``[0, n_beads)`` (the symmetry sectors of a box need the rows of
            mirror-image beads, which are not one contiguous range).

        Returns
        -------
        csr_matrix, shape=(6 n, n_dof), float64
        """
        beads = np.asarray(beads, dtype=np.int64)
        if beads.size and (beads.min() < 0 or beads.max() >= self.n_beads):
            raise ParameterError(f"bead indices must lie in [0, {self.n_beads}), got {beads.min()}..{beads.max()}")
        n_local = len(beads)
        ijl = self.bead_coordinates(beads)
        nx, ny, nz = self.size
        gauge = self.gauge
        scale = 1.0 / np.sqrt(self.bead_mass) if mass_scaled else np.ones(6)
        g_row, g_col = np.conj(gauge * scale), gauge * scale
        k_y = self.k_y_pi_over_a or 0.0

        complex_values = self.periodic_y and k_y != 0
        self_weight = np.zeros((n_local, 12))  # which bonds put their K_aa on the diagonal block
        rows, cols, vals = [], [], []
        r6, c6 = np.meshgrid(np.arange(6), np.arange(6), indexing="ij")
        for b, step in enumerate(self._bond_steps):
            target = ijl + step
            phase = np.ones(n_local, dtype=complex)
            if self.periodic_y:
                wraps = np.floor_divide(target[:, 1], ny)
                target[:, 1] -= wraps * ny
                # Actual bond length along y: exp(i k_y d_y) with d_y = step_y a/2.
                phase = np.full(n_local, np.exp(0.5j * np.pi * k_y * step[1]))
                if ny != 2:  # cell convention: only wrapping bonds carry the (+-1) supercell phase
                    phase = np.exp(0.5j * np.pi * k_y * ny * wraps).astype(complex)
            neighbour = self.bead_index(target)
            present = neighbour >= 0
            self_weight[:, b] = present | self._fixed_beyond(target[~present], present)
            if np.any(present):
                block = g_row[:, None] * self._k_pair[b] * g_col[None, :]  # (6, 6)
                src, dst = beads[present], neighbour[present]
                rows.append((np.flatnonzero(present)[:, None, None] * 6 + r6[None]).ravel())
                cols.append((dst[:, None, None] * 6 + c6[None]).ravel())
                if complex_values:
                    # Real by the mirror x time-reversal gauge (module text) once the two bonds
                    # joining the same pair of a one-period box are summed: keep the real part.
                    vals.append((phase[present][:, None, None] * block[None]).real.ravel())
                else:
                    vals.append(np.broadcast_to(block.real, (len(src), 6, 6)).ravel())
        diagonal = np.einsum("nb,bij->nij", self_weight, self._k_self)
        on_wall = self._on_wall(ijl)
        if on_wall.any():
            diagonal = diagonal + np.einsum("nf,fij->nij", on_wall.astype(float), self._wall_blocks)
        diagonal = (g_row[None, :, None] * diagonal * g_col[None, None, :]).real
        rows.append((np.arange(n_local)[:, None, None] * 6 + r6[None]).ravel())
        cols.append((beads[:, None, None] * 6 + c6[None]).ravel())
        vals.append(diagonal.ravel())
        index = np.int32 if self.n_dof < 2**31 else np.int64
        out = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows).astype(index),
                                                    np.concatenate(cols).astype(index))),
                            shape=(6 * n_local, self.n_dof)).tocsr()
        out.sum_duplicates()
        out.eliminate_zeros()
        return out

    def _fixed_beyond(self, target: NDArray, present: NDArray) -> NDArray[np.bool_]:
        """For bonds to missing beads (``target``, shape=(m, 3)): whether a face they cross is fixed."""
        out = np.zeros(len(present), bool)
        if len(target) == 0:
            return out
        fixed = np.zeros(len(target), bool)
        for f, term in enumerate(self.faces):
            if term != "fixed":
                continue
            axis, upper = divmod(f, 2)
            c = target[:, axis]
            fixed |= (c >= self.size[axis]) if upper else (c < 0)
        out[~present] = fixed
        return out

    def _on_wall(self, ijl: NDArray) -> NDArray[np.bool_]:
        """Which beads lie on the outermost plane of each wall face, shape=(n, 6)."""
        out = np.zeros((len(ijl), 6), bool)
        for f, term in enumerate(self.faces):
            if term == "wall":
                axis, upper = divmod(f, 2)
                out[:, f] = ijl[:, axis] == (self.size[axis] - 1 if upper else 0)
        return out

    def stiffness(self, *, mass_scaled: bool = False) -> sp.csr_matrix:
        """The whole real stiffness K (SI) or, with ``mass_scaled``, H; CSR, shape=(n_dof, n_dof)."""
        return self.rows(0, self.n_beads, mass_scaled=mass_scaled)

    @property
    def mass_diagonal(self) -> NDArray[np.float64]:
        """``(m, m, m, I, I, I)`` per bead, shape=(n_dof,)."""
        return np.tile(self.bead_mass, self.n_beads)

    def bead_range(self, rank: int, size: int) -> tuple[int, int]:
        """The contiguous beads ``[first, end)`` rank ``rank`` of ``size`` owns (whole x-planes where possible)."""
        rank = integer("rank", rank, minimum=0)
        size = integer("size", size, minimum=1)
        if rank >= size:
            raise ParameterError(f"rank must be < size={size}, got {rank}")
        # Cut at x-plane boundaries when there are at least as many planes as ranks: plane
        # interfaces are the smallest cuts of the i-slowest order.
        nx, ny = self.size[0], self.size[1]
        if nx >= size:
            planes = self.column_offset[::ny]
            return int(planes[nx * rank // size]), int(planes[nx * (rank + 1) // size])
        return self.n_beads * rank // size, self.n_beads * (rank + 1) // size

    def to_physical(self, vectors_real_scaled: NDArray) -> NDArray:
        """Eigenvectors ``y`` of H (real gauge, mass-scaled) as displacements ``q = U M^-1/2 y`` (rows: DOF)."""
        y = np.asarray(vectors_real_scaled)
        n_rows = y.shape[0]
        f = np.tile(self.gauge / np.sqrt(self.bead_mass), n_rows // 6)
        q = f[:, None] * y if y.ndim == 2 else f * y
        return q if np.any(self.gauge.imag) else q.real

    def __repr__(self) -> str:
        per = f", k_y={self.k_y_pi_over_a:g} (periodic y)" if self.periodic_y else ""
        return (f"FinalizedBox(size={self.size}, faces={dict(zip(FACES, self.faces))}{per}, "
                f"n_dof={self.n_dof})")

"""The samples a transient run integrates: a finite box, a ribbon periodic along y, a slab at one k∥ (private).

Every sample is reduced to the same three things: the mass-scaled real-gauge matrix
``H = M^-1/2 U^H K U M^-1/2`` (rows assembled by bead range, so MPI ranks build only their own),
the per-bead gauge ``U`` and masses, and integer bead coordinates ``(i, j, l)`` (units of a/2:
``i`` the x column, ``l`` the layer) from which sources and recordings are chosen.

* box: :class:`slabmodes.assembly.box.Box` as ``slabmodes finite`` builds it (gauge 1, real).
* ribbon: the box of one y period (``n_y = 2``) Bloch-periodic along y -- the cell of
  :class:`slabmodes.response.Ribbon` (the same matrix up to the DOF order; real at k_y = 0, real
  after the mirror x time-reversal gauge otherwise).
* slab: :class:`slabmodes.assembly.Slab` at one k∥ in its real gauge (docs/model.md §7); one bead
  per layer, the Bloch phase carries the in-plane dependence.

For the Bloch samples with a nontrivial gauge (slab, ribbon with k_y != 0) the integrated field is
the real field of the gauged system: sources and recordings are in the gauge's components.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .._lazy import scipy_sparse as sp
from .._validate import finite_array, integer
from ..errors import ParameterError

__all__ = ["TransientSample", "box_sample", "ribbon_sample", "slab_sample", "SAMPLE_KINDS"]

SAMPLE_KINDS = ("box", "ribbon", "slab")

#: Beads per assembly chunk: bounds the COO triplets of one call of ``FinalizedBox.rows`` (about
#: 12 bonds x 36 entries x 20 B per bead, i.e. 0.9 GB for 1e5 beads) so that a 1e6-DOF sample
#: assembles in a few hundred MB above its CSR matrix.
ASSEMBLY_CHUNK_BEADS = 20_000


@dataclass(frozen=True)
class TransientSample:
    """A finalized sample ready for explicit time stepping.

    Attributes
    ----------
    kind : {"box", "ribbon", "slab"}
    finalized : FinalizedBox or FinalizedSlab
    n_beads, n_dof : int
    n_columns, n_layers : int
        Bead planes along x and along z (a/2 apart); a slab has one column.
    bead_mass : ndarray, shape=(6,)
        ``(m, m, m, I, I, I)`` of every bead (kg, kg m^2).
    gauge : ndarray, shape=(6,), complex
        Per-bead ``U``: physical components ``q = U M^-1/2 y``.
    k_pi_over_a : tuple of float or None
        The Bloch k∥ of a slab, ``(None, k_y)`` of a ribbon, None for a box.
    metadata : dict
        What the sample is, JSON-ready (size, faces/terminations, k, model).
    """

    kind: str
    finalized: object
    n_beads: int
    n_dof: int
    n_columns: int
    n_layers: int
    bead_mass: NDArray[np.float64]
    gauge: NDArray[np.complex128]
    k_pi_over_a: tuple | None
    metadata: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ geometry
    def bead_coordinates(self, beads=None) -> NDArray[np.int64]:
        """``(i, j, l)`` of beads (units of a/2), shape=(n, 3); a slab's bead l is ``(l mod 2, 0, l)``."""
        if self.kind == "slab":
            layer = np.arange(self.n_beads) if beads is None else np.asarray(np.arange(self.n_beads)[beads])
            return np.column_stack([layer % 2, np.zeros_like(layer), layer]).astype(np.int64)
        return self.finalized.bead_coordinates(beads)

    def bead_positions(self, beads=None) -> NDArray[np.float64]:
        """Rest positions in metres, shape=(n, 3)."""
        return 0.5 * self.finalized.model.lattice_constant * self.bead_coordinates(beads).astype(float)

    @property
    def model(self):
        return self.finalized.model

    @property
    def is_gauged(self) -> bool:
        """True when the real gauge is not the physical frame (the recorded components are gauged)."""
        return bool(np.any(self.gauge.imag))

    # ------------------------------------------------------------------ matrices
    def bead_range(self, rank: int, size: int) -> tuple[int, int]:
        """The beads ``[first, end)`` rank ``rank`` of ``size`` owns (whole x planes where possible)."""
        if self.kind == "slab":
            return self.n_beads * rank // size, self.n_beads * (rank + 1) // size
        return self.finalized.bead_range(rank, size)

    def rows(self, first_bead: int, end_bead: int) -> sp.csr_matrix:
        """Rows of ``H`` (rad^2/s^2) of the beads ``[first_bead, end_bead)``, CSR, global columns, float64."""
        if self.kind == "slab":
            h = self._slab_matrix()
            return h[6 * first_bead:6 * end_bead]
        pieces = [self.finalized.rows(a, min(a + ASSEMBLY_CHUNK_BEADS, end_bead), mass_scaled=True)
                  for a in range(first_bead, end_bead, ASSEMBLY_CHUNK_BEADS)]
        if not pieces:
            return sp.csr_matrix((0, self.n_dof))
        return _stack_rows(pieces, self.n_dof)

    def matrix(self) -> sp.csr_matrix:
        """The whole ``H``, CSR, shape=(n_dof, n_dof), float64."""
        return self.rows(0, self.n_beads)

    def _slab_matrix(self) -> sp.csr_matrix:
        h = self.finalized.mass_scaled(self.k_pi_over_a)
        if np.iscomplexobj(h.data):
            raise ParameterError(f"the {self.finalized.surface.name} slab is complex Hermitian in every gauge; "
                                 "the transient solver integrates real matrices ((001) and (110) slabs)")
        return h


def _stack_rows(pieces, n_cols: int) -> sp.csr_matrix:
    """Row blocks into one CSR without a COO round trip (vstack would re-sort and copy twice)."""
    index = np.int32 if sum(p.nnz for p in pieces) < 2**31 else np.int64
    indptr = [np.zeros(1, dtype=np.int64)]
    offset = 0
    for p in pieces:
        indptr.append(p.indptr[1:].astype(np.int64) + offset)
        offset += p.nnz
    out = sp.csr_matrix((np.concatenate([p.data for p in pieces]),
                         np.concatenate([p.indices for p in pieces]).astype(index, copy=False),
                         np.concatenate(indptr).astype(index)),
                        shape=(sum(p.shape[0] for p in pieces), n_cols))
    out.has_sorted_indices = True
    return out


def _model_dict(model):
    return model.to_dict()


def box_sample(box) -> TransientSample:
    """A finite (or y-periodic) box: a :class:`~slabmodes.assembly.box.Box` or its finalized form."""
    from ..assembly.box import FACES, Box, FinalizedBox

    fbox = box.finalized() if isinstance(box, Box) else box
    if not isinstance(fbox, FinalizedBox):
        raise ParameterError(f"box must be a Box or FinalizedBox, got {box!r}")
    nx, ny, nz = fbox.size
    meta = {"sample": "box", "size": list(fbox.size), "faces": dict(zip(FACES, fbox.faces)),
            "k_y_pi_over_a": fbox.k_y_pi_over_a, "model": _model_dict(fbox.model)}
    return TransientSample(kind="box", finalized=fbox, n_beads=fbox.n_beads, n_dof=fbox.n_dof, n_columns=nx,
                           n_layers=nz, bead_mass=np.asarray(fbox.bead_mass, float), gauge=np.asarray(fbox.gauge),
                           k_pi_over_a=None if fbox.k_y_pi_over_a is None else (None, fbox.k_y_pi_over_a),
                           metadata=meta)


def ribbon_sample(layers: int, columns: int, *, top: str = "free", bottom: str = "free",
                  k_y_pi_over_a: float = 0.0, model=None) -> TransientSample:
    """A slab of ``layers`` layers finite along x (``columns`` sites a/2 apart, free x ends), periodic along y.

    The Fig. 4 geometry of :class:`slabmodes.response.Ribbon`, built as the one-period box
    ``Box((columns, 2, layers), k_y_pi_over_a=k_y)``.
    """
    from ..assembly.box import Box
    from ..model.materials import GranularModel

    layers = integer("layers", layers, minimum=2)
    columns = integer("columns", columns, minimum=2)
    box = Box((columns, 2, layers), faces={"top": top, "bottom": bottom}, k_y_pi_over_a=k_y_pi_over_a,
              model=GranularModel() if model is None else model)
    s = box_sample(box)
    meta = {"sample": "ribbon", "layers": layers, "columns": columns, "top": top, "bottom": bottom,
            "k_y_pi_over_a": box.k_y_pi_over_a, "model": _model_dict(box.model)}
    return TransientSample(kind="ribbon", finalized=s.finalized, n_beads=s.n_beads, n_dof=s.n_dof,
                           n_columns=columns, n_layers=layers, bead_mass=s.bead_mass, gauge=s.gauge,
                           k_pi_over_a=(None, box.k_y_pi_over_a), metadata=meta)


def slab_sample(slab, k_pi_over_a) -> TransientSample:
    """A :class:`~slabmodes.assembly.Slab` (or finalized) at one k∥ (pi/a), in its real gauge."""
    from ..assembly import Slab

    fslab = slab.finalized() if isinstance(slab, Slab) else slab
    if not hasattr(fslab, "mass_scaled") or not hasattr(fslab, "n_layers"):
        raise ParameterError(f"slab must be a Slab or a finalized slab, got {slab!r}")
    k = tuple(float(x) for x in finite_array("k∥", k_pi_over_a, (2,)))
    n = fslab.n_layers
    d = fslab.description
    meta = {"sample": "slab", "layers": n, "top": d.top, "bottom": d.bottom, "surface": fslab.surface.name,
            "k_pi_over_a": list(k), "model": _model_dict(fslab.model)}
    sample = TransientSample(kind="slab", finalized=fslab, n_beads=n, n_dof=6 * n, n_columns=1, n_layers=n,
                             bead_mass=np.asarray(fslab.mass_diagonal[:6], float),
                             gauge=np.asarray(fslab.gauge[:6], dtype=complex), k_pi_over_a=k, metadata=meta)
    sample._slab_matrix()  # refuse a complex cut now, not at the first step
    return sample

"""One mode of a finite box over the whole sample: a ModeShape per rank, VTU or parallel VTU (private).

The box mode becomes a :class:`~slabmodes.io.ModeShape` (the type the VTU writer and the 3D
renderer draw): one point per bead at its rest position, ``layer = l``, ``cell = (i, j)`` (the
bead's x and y plane indices, units of a/2), the kinetic-energy share of every bead of the
whole sample, and the amplitude scaled so that the largest ``max(|u|, r_b |w|)`` over the
sample is ``amplitude_m``.  Under several ranks each rank writes its own beads as one piece and
rank 0 writes the ``.pvtu`` index (:mod:`slabmodes.io.pvtu`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .._validate import integer, real_number
from ..assembly.box import FACES
from ..errors import OutputError, ParameterError
from ..io import ModeShape, pvtu, vtu

__all__ = ["box_mode_shape", "write_mode"]


def box_mode_shape(modes, index: int = 0, *, amplitude_m: float | None = None, allreduce_max=None,
                   allreduce_sum=None):
    """Mode ``index`` of a :class:`FiniteModes` on this rank's beads as a ModeShape.

    Parameters
    ----------
    modes : FiniteModes
        With vectors.
    index : int
    amplitude_m : float, optional
        Largest bead amplitude ``max(|u|, r_b |w|)`` over the sample, metres (default 0.4 r_b).
    allreduce_max, allreduce_sum : callable, optional
        Reductions over ranks (None: serial).
    """
    if modes.vectors is None:
        raise ParameterError("the modes were solved without vectors; solve again with vectors=True to export a mode")
    index = integer("mode index", index, minimum=0)
    if index >= len(modes):
        raise ParameterError(f"mode index must be < {len(modes)} (modes found), got {index}")
    rmax = allreduce_max or (lambda x: x)
    rsum = allreduce_sum or (lambda x: x)
    fbox = modes.box.finalized()
    model = fbox.model
    r_b = model.radius
    amplitude_m = 0.4 * r_b if amplitude_m is None else real_number("amplitude_m", amplitude_m, positive=True)
    q = np.asarray(modes.vectors[:, index]).reshape(-1, 6).astype(complex)
    beads = slice(modes.first_bead, modes.end_bead)
    ijl = fbox.bead_coordinates(beads)
    largest = rmax(float(max(np.max(np.linalg.norm(q[:, :3], axis=1), initial=0.0),
                             r_b * np.max(np.linalg.norm(q[:, 3:], axis=1), initial=0.0))))
    scale = amplitude_m / max(largest, np.finfo(float).tiny)
    energy = (fbox.bead_mass[None, :] * np.abs(q) ** 2).sum(axis=1)
    total = rsum(float(energy.sum()))
    k_y = modes.box.k_y_pi_over_a
    info = {"kind": "slabmodes.finite", "mode_index": index, "backend": modes.backend,
            "residual": float(modes.residuals[index]), "window_hz": [float(x) for x in modes.window_hz],
            "size": list(fbox.size), "faces": dict(zip(FACES, fbox.faces)), "k_y_pi_over_a": k_y,
            "beads": [modes.first_bead, modes.end_bead], "n_beads": fbox.n_beads,
            "shares": {name: float(v[index]) for name, v in modes.shares.items()},
            "cell_means": "(i, j) plane indices of the bead, units of a/2 (not conventional cells)"}
    return ModeShape(positions_m=fbox.bead_positions(beads), displacement_m=scale * q[:, :3],
                     rotation_rad=scale * q[:, 3:], layer=ijl[:, 2].astype(np.int32),
                     cell=ijl[:, :2].astype(np.int32), kinetic_energy_share=energy / max(total, np.finfo(float).tiny),
                     frequency_hz=float(modes.frequencies_hz[index]),
                     k_pi_over_a=np.array([0.0, k_y or 0.0]), layers=fbox.size[2], top=fbox.faces[5],
                     bottom=fbox.faces[4], model=model.to_dict(), cells=(fbox.size[0], fbox.size[1]),
                     amplitude_m=amplitude_m, info=info)


def write_mode(path, modes, index: int = 0, *, comm=None, amplitude_m: float | None = None,
               overwrite: bool = True) -> Path:
    """Write mode ``index`` over the whole sample: ``.vtu`` (one process) or ``.pvtu`` + one piece per rank.

    Collective when ``comm`` (a petsc4py communicator) has several ranks: every rank writes its
    piece, then rank 0 writes the index.  A ``.pvtu`` path in a serial run gives one piece.

    Returns
    -------
    Path
        The file to open in ParaView.
    """
    path = Path(path)
    size = 1 if comm is None else comm.getSize()
    rank = 0 if comm is None else comm.getRank()
    if size > 1:
        mpi = comm.tompi4py()
        from mpi4py import MPI

        shape = box_mode_shape(modes, index, amplitude_m=amplitude_m,
                               allreduce_max=lambda x: mpi.allreduce(x, op=MPI.MAX), allreduce_sum=mpi.allreduce)
    else:
        shape = box_mode_shape(modes, index, amplitude_m=amplitude_m)
    if path.suffix.lower() == ".vtu":
        if size > 1:
            raise ParameterError(f"{size} ranks write a parallel .pvtu (one piece each), got {str(path)!r}")
        return vtu.write(path, shape, overwrite=overwrite)
    pieces = pvtu.piece_paths(path, size)
    if rank == 0 and not overwrite and path.exists():
        raise OutputError(f"output {str(path)!r} exists (pass overwrite=True to replace it)")
    vtu.write(pieces[rank], shape, overwrite=True)
    if size > 1:
        comm.tompi4py().Barrier()
    if rank == 0:
        pvtu.write_index(path, shape, size, overwrite=True)
    if size > 1:
        comm.tompi4py().Barrier()
    return path

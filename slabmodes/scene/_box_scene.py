"""``[box]`` scenes: a finite sample of beads, its modes in the scene window, a table and a mode in 3D (private).

The box is solved once, by the first output that needs it (the scene's backend when it is one of
:data:`slabmodes.finite.FINITE_BACKENDS`, else ``auto``); the solve runs on the writing rank
alone (``COMM_SELF``): a box that needs several ranks runs with ``mpiexec -n P slabmodes finite``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..assembly.box import FACES, Box
from ..errors import SceneError
from ..finite import DENSE_MAX_DOF, FINITE_BACKENDS, box_mode_shape, solve_box, write_mode
from ..io._common import atomic_path, dumps

__all__ = ["BoxSpec", "BOX_WRITERS", "box_modes"]


class BoxSpec:
    """A validated ``[box]`` table: ``size`` (3 ints), ``faces`` (dict face -> termination), ``k_y_pi_over_a``."""

    def __init__(self, size, faces, k_y_pi_over_a):
        self.size, self.faces, self.k_y_pi_over_a = tuple(size), dict(faces), k_y_pi_over_a

    def box(self, model):
        return Box(self.size, faces=self.faces, model=model, k_y_pi_over_a=self.k_y_pi_over_a)

    def __repr__(self) -> str:
        return f"BoxSpec(size={self.size}, faces={self.faces}, k_y_pi_over_a={self.k_y_pi_over_a})"


def box_modes(ctx):
    """The scene's box modes (solved on first use, kept on the writers' context)."""
    found = ctx.__dict__.get("_finite_modes")
    if found is not None:
        return found
    scene = ctx.scene
    box = scene.box.box(scene.model)
    backend = scene.backend if scene.backend in FINITE_BACKENDS else "auto"
    comm = None
    if backend == "slepc" or (backend == "auto" and box.finalized().n_dof > DENSE_MAX_DOF):
        from ..finite._petsc import petsc_modules

        backend, comm = "slepc", petsc_modules()[0].COMM_SELF
    found = solve_box(box, scene.window_khz, backend=backend, comm=comm, vectors=True)
    ctx.__dict__["_finite_modes"] = found
    ctx.response_summary.append(f"box {' x '.join(map(str, box.size))} planes: {found.certified_count} modes in "
                                f"{scene.window_khz[0]:g}-{scene.window_khz[1]:g} kHz ({found.backend}, "
                                f"{found.info['seconds']:.1f} s)")
    return found


def write_finite_table(ctx, options, folder: Path) -> list[Path]:
    modes = box_modes(ctx)
    box = modes.box
    data = {"kind": "slabmodes.finite", "size": list(box.size), "faces": dict(zip(FACES, box.faces)),
            "k_y_pi_over_a": box.k_y_pi_over_a, "window_khz": list(ctx.scene.window_khz),
            "certified_count": modes.certified_count, "backend": modes.backend,
            "method": modes.info.get("method"), "model": box.model.to_dict(), "modes": modes.records(),
            "units": {"frequency_khz": "kHz", "shares": "fraction of the mode's kinetic energy"}}
    path = folder / options["file"]
    with atomic_path(path) as tmp:
        tmp.write_text(dumps(data) + "\n", encoding="utf-8")
    return [path]


def write_finite_mode(ctx, options, folder: Path) -> list[Path]:
    modes = box_modes(ctx)
    if len(modes) == 0:
        raise SceneError(f"{ctx.scene.source}: outputs.finite_mode: the window holds no mode of the box")
    index = options["index"]
    if index is None:
        index = int(np.argmax(modes.shares["top"]))  # the most top-localised mode: a drumhead state
    if index >= len(modes):
        raise SceneError(f"{ctx.scene.source}: outputs.finite_mode.index: got {index}; the window holds "
                         f"{len(modes)} modes")
    files = [write_mode(folder / options["vtk"], modes, index)]
    if options["render"]:
        from ..plots import render

        shape = box_mode_shape(modes, index)
        share = modes.shares["top"][index]
        files.append(render.write(folder / options["render"], shape, surface=options["surface"],
                                  depth_layers=options["depth_layers"],
                                  title=f"{' x '.join(map(str, modes.box.size))} box, "
                                        f"{modes.frequencies_khz[index]:.3f} kHz, top share {share:.2f}"))
    return files


BOX_WRITERS = {"finite_table": write_finite_table, "finite_mode": write_finite_mode}

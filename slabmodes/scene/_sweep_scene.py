"""The ``[sweep]`` section of scenes: running the design sweep (:func:`slabmodes.design.sweep`) and writing
its outputs (private; the keys are validated with the rest of the scene in :mod:`._schema`).

Keys (a sweep scene has ``[sweep]`` instead of ``[slab]`` or ``[bulk]``; its
fixed knobs are ``sweep.fixed``, not ``[model]``)::

    [sweep]       k_pi_over_a ([1.9, 0.0]), terminations (["free"]),
                  outputs (["gap", "states", "decay", "class"]; also "complete_gap"),
                  gap_above_band (default: the gap open at most points)
    [[sweep.vary]]  name, start, stop, count, log (false)   (once or twice)
    [sweep.fixed]   NAME = value, ...  (slabmodes.design.PARAMETERS)
    [outputs.sweep_result]  file (.npz, .h5)
    [outputs.sweep_plot]    file (.png, .pdf, .svg), termination, state_index
    [outputs.sweep_table]   file (.json): the records of ``slabmodes sweep --json``
"""
from __future__ import annotations

import json
import time
from pathlib import Path

__all__ = ["compute_sweep", "SWEEP_WRITERS"]


def compute_sweep(spec, cache_root, progress: bool):
    """The Sweep of a scene (on this process: the scene pipeline runs it on rank 0), and its seconds."""
    from .._status import Stages
    from ..design import sweep

    t0 = time.perf_counter()
    with Stages(progress) as report:  # one bar or status line per stage of the sweep (slabmodes._status)
        result = sweep(spec.axes, spec.k_pi_over_a, terminations=spec.terminations, outputs=spec.outputs,
                       fixed=spec.fixed, gap_above_band=spec.gap_above_band, cache_dir=cache_root, comm=None,
                       progress=report)
    return result, time.perf_counter() - t0


def _write_result(ctx, options, folder: Path):
    from ..io import sweepfile

    return [sweepfile.write(folder / options["file"], ctx.sweep)]


def _write_plot(ctx, options, folder: Path):
    from ..plots import sweepplots

    return [sweepplots.write(folder / options["file"], ctx.sweep, termination=options["termination"],
                             state_index=options["state_index"])]


def _write_table(ctx, options, folder: Path):
    path = folder / options["file"]
    path.write_text(json.dumps({"points": ctx.sweep.records()}, indent=1) + "\n", encoding="utf-8")
    return [path]


SWEEP_WRITERS = {"sweep_result": _write_result, "sweep_plot": _write_plot, "sweep_table": _write_table}

"""What a transient run records, and what it costs in memory (private).

``line`` (default): the beads of one layer (default the top) along x at the middle of y -- one bead
per column, a zig-zag between two neighbouring y rows of the FCC lattice -- the line a vibrometer
scans and the paper Fourier-transforms.  ``layer``: every bead of that layer.  ``all``: every bead.
All six components of the chosen beads are kept every ``every`` steps from ``start_s`` on (the first
sample is the first step at or after it; t = 0 by default).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._memory import available_bytes
from .._validate import choice, integer, real_number
from ..errors import ParameterError

__all__ = ["Recording", "RECORD_KINDS", "memory_estimate"]

RECORD_KINDS = ("line", "layer", "all")
#: Fraction of the available memory a run may plan to use (the rest: the interpreter, plots, other jobs).
MEMORY_FRACTION = 0.8


@dataclass(frozen=True)
class Recording:
    """Which beads a run records and how often.

    Parameters
    ----------
    what : {"line", "layer", "all"}
    layer : int or None
        Layer of ``line``/``layer`` (0 = bottom); None: the top layer.
    every : int
        Record every ``every`` steps, >= 1 (default 1).
    start_s : float
        Record from this time on (s, default 0): a steady state without its ramp.
    """

    what: str = "line"
    layer: int | None = None
    every: int = 1
    start_s: float = 0.0

    def __post_init__(self):
        choice("record", self.what, RECORD_KINDS)
        if self.layer is not None:
            object.__setattr__(self, "layer", integer("record layer", self.layer, minimum=0))
        object.__setattr__(self, "every", integer("record every (steps)", self.every, minimum=1))
        object.__setattr__(self, "start_s", real_number("record start (s)", self.start_s, nonnegative=True))

    def recorded_layer(self, sample) -> int:
        layer = sample.n_layers - 1 if self.layer is None else self.layer
        if layer >= sample.n_layers:
            raise ParameterError(f"record layer must be < {sample.n_layers} (the sample's layers 0..{sample.n_layers - 1}),"
                                 f" got {layer}")
        return layer

    def beads(self, sample) -> NDArray[np.int64]:
        """Recorded beads (global indices, ascending), shape=(n_recorded,)."""
        if self.what == "all":
            return np.arange(sample.n_beads, dtype=np.int64)
        layer = self.recorded_layer(sample)
        ijl = sample.bead_coordinates()
        on_layer = ijl[:, 2] == layer
        if self.what == "line" and sample.kind == "box" and not sample.finalized.periodic_y:
            row = (sample.finalized.size[1] - 1) // 2
            on_layer &= (ijl[:, 1] == row) | (ijl[:, 1] == row + 1)
        beads = np.flatnonzero(on_layer)
        if len(beads) == 0:
            raise ParameterError(f"no bead to record on layer {layer}")
        return beads

    def first_step(self, dt_s: float) -> int:
        return int(np.ceil(self.start_s / dt_s - 1e-9))

    def n_samples(self, steps: int, dt_s: float = 1.0) -> int:
        first = self.first_step(dt_s)
        return 0 if first > steps else (steps - first) // self.every + 1

    def to_dict(self) -> dict:
        return {"what": self.what, "layer": self.layer, "every": self.every, "start_s": self.start_s}


def memory_estimate(n_dof: int, nnz: int, n_recorded_dof: int, n_samples: int, *, snapshots_dof: int = 0) -> dict:
    """Bytes a run needs: the CSR matrix (12 B per nonzero + rows), four state vectors, the record."""
    matrix = 12.0 * nnz + 8.0 * (n_dof + 1)
    vectors = 4 * 8.0 * n_dof
    record = 8.0 * n_recorded_dof * n_samples
    return {"matrix_bytes": matrix, "vector_bytes": vectors, "record_bytes": record,
            "snapshot_bytes": 8.0 * snapshots_dof, "total_bytes": matrix + vectors + record + 8.0 * snapshots_dof}


def check_fits(estimate: dict, what: str) -> None:
    """Refuse, with the estimate, a run whose memory would not fit."""
    have = available_bytes()
    need = estimate["total_bytes"]
    if need > MEMORY_FRACTION * have:
        parts = ", ".join(f"{k.replace('_bytes', '')} {v / 1e9:.3g} GB" for k, v in estimate.items()
                          if k != "total_bytes" and v)
        raise ParameterError(f"{what} needs about {need / 1e9:.3g} GB ({parts}) but {have / 1e9:.3g} GB are "
                             f"available (at most {MEMORY_FRACTION:.0%} may be planned); record fewer beads, "
                             f"less often (--record-every) or for a shorter time")

"""Per-design cache of canonical evaluations (private).

One small NPZ per (stiffness ratios, k∥): the band extremes, the surface-state
poles of each termination and gap, decay lengths, Zak phases.  Designs that
differ only by a scale (Young's modulus, density, ...) share one file, and a
sweep stopped halfway keeps every chunk it finished.  Files are replaced
atomically; a truncated or unreadable file is recomputed.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["DesignCache", "RECORD_VERSION"]

#: Bumped when the meaning of a record changes.
RECORD_VERSION = 1


class DesignCache:
    """A folder of per-design records at one k∥; ``root=None`` keeps them in memory only."""

    def __init__(self, root, k_pi_over_a):
        from .. import __version__

        k = [float(x).hex() for x in np.asarray(k_pi_over_a, dtype=float)]
        key = hashlib.sha256(json.dumps({"k": k, "version": __version__, "record": RECORD_VERSION}).encode()).hexdigest()
        self.folder = None if root is None else Path(root) / "design" / key[:24]
        self._memory: dict = {}

    def _file(self, ratios) -> Path:
        name = hashlib.sha256(json.dumps([float(r).hex() for r in ratios]).encode()).hexdigest()[:24]
        return self.folder / f"{name}.npz"

    def load(self, ratios) -> dict:
        """The record of one ratio triple (empty if none)."""
        key = tuple(ratios)
        if key in self._memory:
            return self._memory[key]
        rec = {}
        if self.folder is not None:
            try:
                with np.load(self._file(ratios), allow_pickle=False) as z:
                    rec = {name: z[name] for name in z.files}
            except (OSError, ValueError, EOFError, KeyError):
                rec = {}
        self._memory[key] = rec
        return rec

    def remember(self, ratios, record: dict) -> None:
        """Hold a record computed elsewhere (another MPI rank, which wrote the file) in memory."""
        self._memory[tuple(ratios)] = record

    def update(self, ratios, fields: dict) -> None:
        """Add ``fields`` to a record and write it (temporary file, then rename)."""
        rec = dict(self.load(ratios))
        rec.update(fields)
        self._memory[tuple(ratios)] = rec
        if self.folder is None:
            return
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=".tmp-", suffix=".npz")
            try:
                with os.fdopen(fd, "wb") as fh:
                    np.savez(fh, **rec)
                os.replace(tmp, self._file(ratios))
            except BaseException:
                if os.path.exists(tmp):
                    os.unlink(tmp)
                raise
        except OSError:
            self.folder = None  # an unwritable cache only costs the resume

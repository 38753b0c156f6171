"""Per-design cache of canonical evaluations (private).

One record per (stiffness ratios, k∥): the band extremes, the surface-state
poles of each termination and gap, decay lengths, Zak phases.  Designs that
differ only by a scale (Young's modulus, density, ...) share one record, and a
sweep stopped halfway keeps every chunk it finished.  The record format, its
atomic writes and the damage rule (an unreadable record is deleted with a
warning and computed again) are :mod:`slabmodes.io._cache`'s.
"""
from __future__ import annotations

import numpy as np

from ..io._cache import RecordStore

__all__ = ["DesignCache", "RECORD_VERSION"]

#: Bumped when the meaning of a record changes.
RECORD_VERSION = 1


class DesignCache:
    """A folder of per-design records at one k∥; ``root=None`` keeps them in memory only."""

    def __init__(self, root, k_pi_over_a):
        from .. import __version__

        k = [float(x).hex() for x in np.asarray(k_pi_over_a, dtype=float)]
        self._store = RecordStore(root, "design", {"k": k, "version": __version__, "record": RECORD_VERSION})
        self._memory: dict = {}

    @property
    def folder(self):
        """The records' folder (None: in memory only)."""
        return self._store.folder

    @staticmethod
    def _item(ratios) -> list:
        return [float(r).hex() for r in ratios]

    def load(self, ratios) -> dict:
        """The record of one ratio triple (empty if none)."""
        key = tuple(ratios)
        if key not in self._memory:
            found = self._store.load(self._item(ratios))
            self._memory[key] = {} if found is None else found[0]
        return self._memory[key]

    def remember(self, ratios, record: dict) -> None:
        """Hold a record computed elsewhere (another MPI rank, which wrote the file) in memory."""
        self._memory[tuple(ratios)] = record

    def update(self, ratios, fields: dict) -> None:
        """Add ``fields`` to a record and write it (atomically; an unwritable cache only costs the resume)."""
        rec = dict(self.load(ratios))
        rec.update(fields)
        self._memory[tuple(ratios)] = rec
        self._store.store(self._item(ratios), rec)

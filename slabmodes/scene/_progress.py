"""The scene pipeline's name for the one status reporter, :class:`slabmodes._status.Progress` (private)."""
from __future__ import annotations

from .._status import Progress

__all__ = ["Progress"]

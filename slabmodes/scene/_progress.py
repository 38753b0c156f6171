"""A minimal per-stage progress bar on stderr (private).

Drawn only when asked for and stderr is a terminal, so logs and pipes stay
clean; rewritten at most ten times a second.
"""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``with Progress("solve", total, enabled) as bar: bar.advance()``."""

    def __init__(self, stage: str, total: int, enabled: bool, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = bool(enabled) and total > 0 and getattr(self.stream, "isatty", lambda: False)()
        self.stage, self.total, self.done = stage, total, 0
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._drawn = -1

    def __enter__(self) -> "Progress":
        self._draw(force=True)
        return self

    def advance(self, n: int = 1) -> None:
        self.done += n
        self._draw()

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._drawn == self.done or (not force and now - self._last < 0.1 and self.done < self.total):
            return
        self._last, self._drawn = now, self.done
        width = 30
        filled = int(width * self.done / self.total)
        self.stream.write(f"\r{self.stage:<12} [{'#' * filled}{'.' * (width - filled)}] "
                          f"{self.done}/{self.total} {now - self.t0:6.1f} s")
        self.stream.flush()

    def __exit__(self, *exc) -> None:
        if self.enabled:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()

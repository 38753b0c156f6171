"""Progress of long jobs on stderr (private).

On a terminal a bar per stage, redrawn at most ten times a second; anywhere
else (logs, pipes) one status line per stage when it ends, so a log says what
ran and how long it took without carriage-return noise.  ``enabled=False``
(``--quiet``) prints nothing.
"""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``with Progress("solve", total, enabled) as bar: bar.advance()``."""

    def __init__(self, stage: str, total: int, enabled: bool, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = bool(enabled) and total > 0
        self.tty = self.enabled and getattr(self.stream, "isatty", lambda: False)()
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
        if not self.tty:
            return
        now = time.perf_counter()
        if self._drawn == self.done or (not force and now - self._last < 0.1 and self.done < self.total):
            return
        self._last, self._drawn = now, self.done
        width = 30
        filled = int(width * min(self.done, self.total) / self.total)
        self.stream.write(f"\r{self.stage:<12} [{'#' * filled}{'.' * (width - filled)}] "
                          f"{self.done}/{self.total} {now - self.t0:6.1f} s")
        self.stream.flush()

    def __exit__(self, exc_type, *exc) -> None:
        if self.tty:
            self._draw(force=True)
            self.stream.write("\n")
        elif self.enabled and exc_type is None:  # a failed stage is reported by its error line alone
            self.stream.write(f"{self.stage}: {self.done}/{self.total} done in {time.perf_counter() - self.t0:.1f} s\n")
        if self.enabled:
            self.stream.flush()

"""Status of long jobs on stderr: the one reporter of every command, scene and batch (private).

On a terminal each stage is a bar, redrawn in place at most ten times a second
(and once a second while nothing advances, so the clock shows the job is alive).
Anywhere else (a log, a pipe) there are no carriage-return frames: a stage that
ends within :data:`FIRST_LINE_S` says so in one line when it ends; a longer one
says that it runs when that time has passed, then every :data:`HEARTBEAT_S`
with its count, and once more when it ends.  ``enabled=False`` (``--quiet``, an
MPI rank other than 0) prints nothing; ``only_if_slow=True`` (``slab``, ``thickness``)
prints nothing for a stage that ends within :data:`FIRST_LINE_S`.  A computation that
holds the GIL (compiled kernels) delays the clock's lines until it lets go.

The library never prints by itself: it takes a ``progress`` flag or callback
and this module draws it on the caller's stream.
"""
from __future__ import annotations

import sys
import threading
import time

__all__ = ["Progress", "Stages", "FIRST_LINE_S", "HEARTBEAT_S"]

#: Off a terminal, a stage still running after this many seconds prints its first line (a job longer
#: than about two seconds says what it does; shorter stages print only their closing line).
FIRST_LINE_S = 2.0

#: Off a terminal, a running stage prints a line this often: a log shows progress without flooding.
HEARTBEAT_S = 30.0

#: On a terminal, the bar is redrawn at most this often (s) and at least once a second.
_REDRAW_S = 0.1
_TICK_S = 1.0
_BAR_WIDTH = 30


class Progress:
    """``with Progress("solve", total, enabled) as bar: bar.advance()``.

    Parameters
    ----------
    stage : str
        What runs, as the first word of every line (``solve``, ``write``, ``sweep``).
    total : int
        Units of work the stage will do; ``advance`` counts them.
    enabled : bool
        False prints nothing.
    stream : file-like, optional
        Default ``sys.stderr``; a terminal (``isatty()``) gets the bar.
    only_if_slow : bool
        Say nothing about a stage that ends within :data:`FIRST_LINE_S` (a quick command such as
        ``slab`` stays silent; the same command on a thick slab shows its status).
    """

    def __init__(self, stage: str, total: int, enabled: bool, stream=None, *, only_if_slow: bool = False):
        self.stream = stream if stream is not None else sys.stderr
        self.stage, self.total, self.done = stage, max(int(total), 0), 0
        self.enabled = bool(enabled) and self.total > 0 and self.stream is not None  # None: started with 2>&-
        isatty = getattr(self.stream, "isatty", None)
        self.tty = self.enabled and bool(isatty and isatty())
        self.t0 = time.perf_counter()
        self._last_draw = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        self.only_if_slow = only_if_slow
        self._shown = False  # a line or a frame has been written

    # ------------------------------------------------------------------ the context
    def __enter__(self) -> "Progress":
        self.t0 = time.perf_counter()
        if self.tty and not self.only_if_slow:
            self._draw(force=True)
        if self.enabled:
            self._thread = threading.Thread(target=self._tick, name=f"slabmodes-status-{self.stage}", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(failed=exc_type is not None)

    def advance(self, n: int = 1) -> None:
        """``n`` more units done."""
        self.done += n
        if self.tty and (self._shown or not self.only_if_slow):
            self._draw()

    def close(self, failed: bool = False) -> None:
        """End the stage: the bar's last frame and a newline, or the closing line (none when it failed:
        the error line says it)."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
        if not self.enabled:
            return
        self.enabled = False  # close once
        if self.only_if_slow and not self._shown and self._elapsed() < FIRST_LINE_S:
            return  # quick: nothing to say (a computation holding the GIL may have kept the clock from ticking)
        with self._lock:
            try:
                if self.tty:
                    self._frame()
                    self.stream.write("\n")
                elif not failed:
                    self.stream.write(f"{self.stage}: {self.done}/{self.total} done in {self._elapsed():.1f} s\n")
                self.stream.flush()
            except (OSError, ValueError):  # stderr gone (a closed pipe or descriptor): nothing to tell
                pass

    # ------------------------------------------------------------------ drawing
    def _elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def _frame(self) -> None:
        done = min(self.done, self.total)
        filled = int(_BAR_WIDTH * done / self.total)
        elapsed = self._elapsed()
        left = f", {elapsed / done * (self.total - done):.0f} s left" if 0 < done < self.total else ""
        self.stream.write(f"\r{self.stage:<12} [{'#' * filled}{'.' * (_BAR_WIDTH - filled)}] "
                          f"{self.done}/{self.total} {elapsed:6.1f} s{left}\033[K")

    def _draw(self, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last_draw < _REDRAW_S and self.done < self.total:
            return
        with self._lock:
            self._last_draw = now
            self._shown = True
            try:
                self._frame()
                self.stream.flush()
            except (OSError, ValueError):
                pass

    def _line(self) -> None:
        elapsed = self._elapsed()
        left = (f", about {elapsed / self.done * (self.total - self.done):.0f} s left"
                if 0 < self.done < self.total else "")
        with self._lock:
            self._shown = True
            try:
                self.stream.write(f"{self.stage}: running, {self.done}/{self.total} after {elapsed:.0f} s{left}\n")
                self.stream.flush()
            except (OSError, ValueError):
                pass

    def _tick(self) -> None:
        """The clock of a running stage: the bar's redraw, or the log's first line and heartbeats."""
        if self.tty:
            if self.only_if_slow and self._stop.wait(FIRST_LINE_S):
                return
            while not self._stop.wait(_TICK_S):
                self._draw(force=True)
            return
        wait = FIRST_LINE_S
        while not self._stop.wait(wait):
            self._line()
            wait = HEARTBEAT_S


class Stages:
    """A ``progress(stage, done, total)`` callback (the library's batches) drawing one :class:`Progress` per stage.

    ``with Stages(enabled) as progress: sweep(..., progress=progress)``; a new stage name closes the
    previous stage's bar.
    """

    def __init__(self, enabled: bool, stream=None):
        self.enabled, self.stream = bool(enabled), stream
        self.bar: Progress | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.bar is None or stage != self.bar.stage or total != self.bar.total:
            self.close()
            self.bar = Progress(stage, total, self.enabled, stream=self.stream).__enter__()
        self.bar.advance(done - self.bar.done)

    def close(self, failed: bool = False) -> None:
        if self.bar is not None:
            self.bar.close(failed)
            self.bar = None

    def __enter__(self) -> "Stages":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(failed=exc_type is not None)

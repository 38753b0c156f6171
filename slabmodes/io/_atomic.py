"""Outputs that appear whole or not at all, what killed writers leave behind, and locks (private).

A file is written under a hidden staging name beside its destination and
renamed onto it (``os.replace`` is atomic within a folder), so a reader sees the
old file or the new one, never half of one.  The staging name carries the
writer's process id, ``.NAME.partial-PID-XXXX.SUFFIX``: a later writer of the same
destination removes the staging files of processes that no longer run (a kill
leaves one behind), and never those of a writer still at work.

NumPy archives are serialised in memory and written with one ``write``: when the
disk is full, ``np.savez`` into a file leaves a half-closed ``ZipFile`` whose
``__del__`` prints ``Exception ignored`` after the real error.

Locks are advisory ``flock`` locks on a lock file (POSIX; elsewhere there is no
locking and concurrent writers are not detected).  The kernel drops a lock when
its process dies, so a killed run never leaves a lock that blocks the next one.
"""
from __future__ import annotations

import contextlib
import errno
import io
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import OutputBusyError, OutputError

__all__ = ["file_mode", "folder_mode", "atomic_file", "write_bytes", "npz_bytes", "savez", "named_error",
           "remove_stale_staging", "staging_prefix", "FileLock", "new_outputs_removed_on_error"]

#: Between a destination's hidden name and the writer's pid in a staging name.
STAGING_TAG = ".partial-"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode an ordinary new file gets under the current umask (``mkstemp`` makes 0600)."""
    return 0o666 & ~_umask()


def folder_mode() -> int:
    """The mode an ordinary new folder gets under the current umask (``mkdtemp`` makes 0700)."""
    return 0o777 & ~_umask()


def named_error(exc: OSError, path) -> OutputError:
    """An :class:`OutputError` that names the file an OS error (e.g. a full disk) hit."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    code = f"[Errno {exc.errno}] " if exc.errno else ""
    return OutputError(f"cannot write {str(path)!r}: {code}{reason}")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_staging(path) -> list[Path]:
    """Remove ``path``'s staging files and folders left by processes that no longer run; return them."""
    path = Path(path)
    removed = []
    try:
        siblings = list(path.parent.glob(f".{path.name}{STAGING_TAG}*"))
    except OSError:
        return removed
    for p in siblings:
        pid = p.name[len(path.name) + 1 + len(STAGING_TAG):].split("-", 1)[0]
        if not pid.isdigit() or _alive(int(pid)):
            continue
        with contextlib.suppress(OSError):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
    return removed


def staging_prefix(path) -> str:
    """Hidden staging prefix of ``path`` for this process: ``.NAME.partial-PID-``."""
    return f".{Path(path).name}{STAGING_TAG}{os.getpid()}-"


@contextlib.contextmanager
def atomic_file(path):
    """Yield a staging path beside ``path``; on success rename it onto ``path`` with the umask's mode.

    The staging name keeps the suffix (writers such as meshio and matplotlib
    choose the format by it).  An exception removes the staging file; an OS error
    (a full disk, a read-only folder) becomes an :class:`OutputError` naming ``path``.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    remove_stale_staging(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=staging_prefix(path), suffix=path.suffix, dir=folder)
    except OSError as exc:
        raise named_error(exc, path) from exc
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise named_error(exc, path) from exc
        raise


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_file`)."""
    with atomic_file(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return Path(path)


def npz_bytes(arrays: dict, *, compressed: bool = False) -> bytes:
    """The ``.npz`` archive of ``arrays`` (name to array), built in memory."""
    buffer = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buffer, **arrays)
    return buffer.getvalue()


def savez(file, *, compressed: bool = False, **arrays) -> None:
    """``np.savez`` (or ``savez_compressed``) that writes the finished archive in one piece.

    ``file`` is a path or an open binary file.  A failed write raises one
    ``OSError`` and leaves no half-closed ``ZipFile`` behind.
    """
    data = npz_bytes(arrays, compressed=compressed)
    if hasattr(file, "write"):
        file.write(data)
        return
    with open(file, "wb") as fh:
        fh.write(data)


@contextlib.contextmanager
def new_outputs_removed_on_error(paths):
    """Undo a set of outputs that failed halfway: on an exception, remove those of ``paths`` it created.

    For commands that write several files (``export``): each file is atomic on
    its own, and this keeps a failed command (a full disk at the third file) from
    leaving the first two as a partial set.  Files that existed before are left
    as they are (when replacing, the earlier ones already hold the new version).
    """
    paths = [Path(p) for p in paths]
    existed = {p: p.exists() for p in paths}
    try:
        yield
    except BaseException:
        for p in paths:
            if existed[p] or not p.exists():
                continue
            with contextlib.suppress(OSError):
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        raise


class FileLock:
    """An exclusive lock held through a lock file, for one writer of an output at a time.

    Parameters
    ----------
    path : path
        The lock file (created; removed again by :meth:`release`).
    what : str
        What is locked, for the message when another process holds it.
    blocking : bool
        Wait for the lock (cache records: a short write) instead of refusing at once.
    """

    def __init__(self, path, what: str, *, blocking: bool = False):
        self.path = Path(path)
        self.what = what
        self.blocking = blocking
        self._fd = None

    def acquire(self) -> "FileLock":
        try:
            import fcntl
        except ImportError:  # not POSIX: no locking
            return self
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, file_mode())
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if self.blocking else fcntl.LOCK_NB))
            except OSError as exc:
                holder = os.read(fd, 64).decode(errors="replace").strip()
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    who = f" (pid {holder})" if holder.isdigit() else ""
                    raise OutputBusyError(f"{self.what} is being written by another slabmodes process{who}; "
                                          "wait for it to finish or write elsewhere") from None
                raise
            # The previous holder may have removed the file between our open and our lock:
            # then we hold a lock on a file nobody else can see; start again.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self, *, remove: bool = True) -> None:
        """Drop the lock; ``remove`` also deletes the lock file (while still holding it)."""
        if self._fd is None:
            return
        if remove:
            with contextlib.suppress(OSError):
                os.unlink(self.path)
        os.close(self._fd)
        self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release(remove=not self.blocking)

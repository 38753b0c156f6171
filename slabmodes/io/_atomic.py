"""Outputs that appear whole or not at all, what killed writers leave behind, and locks (private).

Every file and folder slabmodes writes goes through this module (result files,
plots, renders, VTK, scene folders, cache records, manifests).

Files
    A file is written under a hidden staging name beside its destination,
    flushed to disk (``fsync``) and renamed onto it (``os.replace`` is atomic
    within a folder), so a reader sees the old file or the new one, never half of
    one.  The staging name carries the writer's process id,
    ``.NAME.partial-PID-XXXX.SUFFIX``, and is created with ``O_EXCL`` (never
    through a planted link): a later writer of the same destination removes the
    staging files of processes that no longer run (a kill leaves one behind), and
    never those of a writer still at work.

Folders
    A folder is staged the same way (``.NAME.partial-PID-XXXX``) and swapped
    with the previous one in one ``renameat2(RENAME_EXCHANGE)`` where Linux
    offers it, else by two renames.

Output sets
    Inside :func:`output_set` the renames are held back until every file of the
    set is written: a command that writes several files (a PNG and a PDF, a map
    and its picture, a JSON report and its VTU) leaves the previous files, not a
    mixture, when one of them fails (a full disk); the renames themselves need no
    space.

NumPy archives are serialised in memory and written with one ``write``: when the
disk is full, ``np.savez`` into a file leaves a half-closed ``ZipFile`` whose
``__del__`` prints ``Exception ignored`` after the real error.

Locks are advisory ``flock`` locks on a lock file (POSIX; elsewhere there is no
locking and concurrent writers are not detected).  The kernel drops a lock when
its process dies, so a killed run never leaves a lock that blocks the next one.
A lock file is opened with ``O_NOFOLLOW`` and must be a regular file of the
current user with one link before anything is written into it: a planted
symbolic or hard link is refused, never written through.
"""
from __future__ import annotations

import contextlib
import contextvars
import ctypes
import errno
import io
import os
import shutil
import stat
import tempfile
from pathlib import Path

import numpy as np

from ..errors import OutputBusyError, OutputError

__all__ = ["file_mode", "folder_mode", "atomic_file", "atomic_folder", "write_bytes", "npz_bytes", "savez",
           "named_error", "remove_stale_staging", "remove_dead_staging_in", "staging_prefix", "FileLock",
           "output_set", "direct_writes", "exchange", "path_component_problem"]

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


def _os_error_of(exc: BaseException) -> OSError | None:
    """The OS error behind ``exc``: itself, or one it was raised while handling.

    A compressor whose output failed (``zlib.error`` from a PDF stream after the
    disk filled) raises its own error in the middle of the ``OSError``; the file
    and the reason are the OS error's.
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def path_component_problem(name) -> str | None:
    """What keeps ``name`` from being one folder or file name inside an output folder, or None.

    One component: not empty, not ``.`` or ``..``, no ``/`` (or the platform's
    separator), no NUL, and so never absolute.
    """
    if not isinstance(name, str) or not name.strip():
        return "must be a non-empty name"
    if "\0" in name:
        return "must not contain a NUL character"
    seps = {"/", os.sep} | ({os.altsep} if os.altsep else set())
    if any(s in name for s in seps):
        return "must be one name, without a path separator"
    if name in (".", ".."):
        return "must not be . or .."
    return None


# ----------------------------------------------------------------------------- staging leftovers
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


def _remove(p: Path) -> None:
    """Remove a file, a link (never what it points to) or a folder."""
    with contextlib.suppress(OSError):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


def _dead_writer(name: str, prefix: str) -> bool:
    pid = name[len(prefix):].split("-", 1)[0]
    return pid.isdigit() and not _alive(int(pid))


def remove_stale_staging(path) -> list[Path]:
    """Remove ``path``'s staging files, folders and links left by processes that no longer run; return them."""
    path = Path(path)
    prefix = f".{path.name}{STAGING_TAG}"
    try:
        siblings = list(path.parent.glob(f"{prefix}*"))
    except OSError:
        return []
    removed = []
    for p in siblings:
        if _dead_writer(p.name, prefix):
            _remove(p)
            removed.append(p)
    return removed


def remove_dead_staging_in(folder) -> list[Path]:
    """Remove every dead writer's staging entry in ``folder`` (a cache folder: many destinations)."""
    removed = []
    try:
        entries = list(Path(folder).glob(f".*{STAGING_TAG}*"))
    except OSError:
        return removed
    for p in entries:
        head, _, _ = p.name.partition(STAGING_TAG)
        if _dead_writer(p.name, head + STAGING_TAG):
            _remove(p)
            removed.append(p)
    return removed


def staging_prefix(path) -> str:
    """Hidden staging prefix of ``path`` for this process: ``.NAME.partial-PID-``."""
    return f".{Path(path).name}{STAGING_TAG}{os.getpid()}-"


def _fsync(path, *, folder: bool = False) -> None:
    fd = os.open(path, (os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)) if folder else os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError as exc:
        if not folder or exc.errno not in (errno.EINVAL, errno.EBADF):  # some file systems cannot sync folders
            raise
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------- output sets
class _OutputSet:
    """Renames held back until every output of a command is written (see :func:`output_set`)."""

    def __init__(self):
        self.pending: dict[Path, tuple[Path, str]] = {}  # destination -> (staged path, "file" or "folder")

    def add(self, staged: Path, final: Path, kind: str) -> None:
        previous = self.pending.pop(final, None)
        if previous is not None:  # the same destination written twice: the last one counts
            _remove(previous[0])
        self.pending[final] = (staged, kind)

    def discard(self) -> None:
        for staged, _ in self.pending.values():
            _remove(staged)
        self.pending.clear()

    def commit(self) -> None:
        try:
            for final, (staged, kind) in list(self.pending.items()):
                _place(staged, final, kind)
                del self.pending[final]
        finally:
            self.discard()


_CURRENT_SET: contextvars.ContextVar = contextvars.ContextVar("slabmodes_output_set", default=None)


@contextlib.contextmanager
def output_set():
    """Write every output inside the block, then put them all in place; on an error, none of them.

    Files and folders written through :func:`atomic_file` and :func:`atomic_folder`
    inside the block stay under their staging names until the block ends.  An
    exception removes them and leaves every destination as it was.  Nested sets
    join the outer one.
    """
    if _CURRENT_SET.get() is not None:
        yield _CURRENT_SET.get()
        return
    current = _OutputSet()
    token = _CURRENT_SET.set(current)
    try:
        yield current
    except BaseException:
        _CURRENT_SET.reset(token)
        current.discard()
        raise
    _CURRENT_SET.reset(token)
    current.commit()


@contextlib.contextmanager
def direct_writes():
    """Renames happen at once inside this block, even within an :func:`output_set` (a scene run writes
    into its own staging folder and swaps that whole folder in)."""
    token = _CURRENT_SET.set(None)
    try:
        yield
    finally:
        _CURRENT_SET.reset(token)


def _place(staged: Path, final: Path, kind: str) -> None:
    """Rename a staged file, or swap a staged folder, onto ``final``."""
    try:
        if kind == "file":
            os.replace(staged, final)
        elif final.is_dir() and not final.is_symlink():
            if not exchange(staged, final):
                old = Path(tempfile.mkdtemp(prefix=staging_prefix(final), dir=final.parent))
                os.replace(final, old / "previous")
                try:
                    os.replace(staged, final)
                except BaseException:
                    os.replace(old / "previous", final)
                    raise
                staged = old
            _remove(staged)  # now holds the previous folder
        else:
            os.replace(staged, final)
    except OSError as exc:
        raise named_error(exc, final) from exc


# ----------------------------------------------------------------------------- files and folders
@contextlib.contextmanager
def atomic_file(path):
    """Yield a staging path beside ``path``; on success sync it and rename it onto ``path`` with the umask's mode.

    The staging name keeps the suffix (writers such as meshio and matplotlib
    choose the format by it).  An exception removes the staging file; an OS error
    (a full disk, a read-only folder), or an error raised while handling one,
    becomes an :class:`OutputError` naming ``path``.  Inside :func:`output_set`
    the rename waits for the end of the set.
    """
    with _staged(path, "file") as tmp:
        yield tmp


@contextlib.contextmanager
def atomic_folder(path):
    """Yield an empty staging folder beside ``path``; on success swap it in for ``path`` (the previous
    folder, if any, is removed).  An exception removes the staging folder and leaves ``path`` alone."""
    with _staged(path, "folder") as staging:
        yield staging


@contextlib.contextmanager
def _staged(path, kind: str):
    """The staging file or folder of ``path`` (see :func:`atomic_file`, :func:`atomic_folder`)."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    remove_stale_staging(path)
    try:
        if kind == "file":
            fd, tmp = tempfile.mkstemp(prefix=staging_prefix(path), suffix=path.suffix, dir=parent)
            os.close(fd)
        else:
            tmp = tempfile.mkdtemp(prefix=staging_prefix(path), dir=parent)
            os.chmod(tmp, folder_mode())
    except OSError as exc:
        raise named_error(exc, path) from exc
    tmp = Path(tmp)
    try:
        if kind == "file":
            yield tmp
            _fsync(tmp)
            os.chmod(tmp, file_mode())
        else:
            with direct_writes():  # what goes into the staging folder is in place there at once
                yield tmp
        current = _CURRENT_SET.get()
        if current is not None:
            current.add(tmp, path, kind)
        else:
            _place(tmp, path, kind)
    except BaseException as exc:
        _remove(tmp)
        if isinstance(exc, OutputError):
            raise
        cause = _os_error_of(exc)
        if cause is not None:
            raise named_error(cause, path) from exc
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


def exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux ``renameat2`` with ``RENAME_EXCHANGE``); False where unavailable."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0
    # (EINVAL on a file system without it: the callers fall back to two renames)


# ----------------------------------------------------------------------------- locks
class FileLock:
    """An exclusive lock held through a lock file, for one writer of an output at a time.

    The lock file is opened without following links (``O_NOFOLLOW``) and must be
    a regular file, owned by the current user, with one link, before the pid is
    written into it; a lock file this process created is removed on every exit
    path of :meth:`acquire` that does not end holding the lock.

    Parameters
    ----------
    path : path
        The lock file (created; removed again by :meth:`release`).
    what : str
        What is locked, for the message when another process holds it (a second writer is refused at once).
    """

    def __init__(self, path, what: str):
        self.path = Path(path)
        self.what = what
        self._fd = None

    def _open(self) -> tuple[int, bool]:
        """The lock file's descriptor, and whether this call created the file."""
        nofollow = getattr(os, "O_NOFOLLOW", 0)
        for _ in range(8):  # created or removed by another process between the two opens: try again
            try:
                return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL | nofollow, file_mode()), True
            except FileExistsError:
                pass
            try:
                return os.open(self.path, os.O_RDWR | nofollow), False
            except FileNotFoundError:
                continue
            except OSError as exc:
                if exc.errno == errno.ELOOP or os.path.islink(self.path):
                    raise OutputError(f"lock file {str(self.path)!r} of {self.what} is a symbolic link; "
                                      "refusing to follow it (remove it if you did not make it)") from None
                raise named_error(exc, self.path) from None
        raise OutputError(f"lock file {str(self.path)!r} of {self.what} keeps changing; try again")

    def _check(self, fd: int) -> None:
        st = os.fstat(fd)
        problem = None
        if not stat.S_ISREG(st.st_mode):
            problem = "is not a regular file"
        elif hasattr(os, "geteuid") and st.st_uid != os.geteuid():
            problem = f"belongs to another user (uid {st.st_uid})"
        elif st.st_nlink != 1:
            problem = f"has {st.st_nlink} links (a planted hard link?)"
        if problem:
            raise OutputError(f"lock file {str(self.path)!r} of {self.what} {problem}; refusing to use it "
                              "(remove it if you did not make it)")

    def acquire(self) -> "FileLock":
        try:
            import fcntl
        except ImportError:  # not POSIX: no locking
            return self
        while True:
            fd, created = self._open()
            try:
                self._check(fd)
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError as exc:
                    if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                        holder = os.read(fd, 64).decode(errors="replace").strip()
                        who = f" (pid {holder})" if holder.isdigit() else ""
                        raise OutputBusyError(f"{self.what} is being written by another slabmodes process{who}; "
                                              "wait for it to finish or write elsewhere") from None
                    raise named_error(exc, self.path) from None
                # The previous holder may have removed the file between our open and our lock:
                # then we hold a lock on a file nobody else can see; start again.
                try:
                    same = os.path.samestat(os.fstat(fd), os.lstat(self.path))
                except FileNotFoundError:
                    same = False
            except BaseException:
                os.close(fd)
                if created:
                    with contextlib.suppress(OSError):
                        os.unlink(self.path)
                raise
            if same:
                break
            os.close(fd)
        with contextlib.suppress(OSError):  # the pid is for the message of a refused run only; a full disk
            os.ftruncate(fd, 0)            # must not stop the run here
            os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self, *, remove: bool = True) -> None:
        """Drop the lock; ``remove`` also deletes the lock file (while still holding it)."""
        if self._fd is None:
            return
        if remove:
            with contextlib.suppress(OSError):
                if os.path.samestat(os.fstat(self._fd), os.lstat(self.path)):
                    os.unlink(self.path)
        os.close(self._fd)
        self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()

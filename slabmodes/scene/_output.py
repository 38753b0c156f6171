"""The output folder of a scene run: lock, staging, the swap into place, recovery (private).

A run writes into a hidden staging folder ``.NAME.partial-PID-XXXX`` beside the
output ``NAME`` and swaps it in at the end, so the output folder is always a
complete run's.  While it works it holds ``.NAME.lock`` (see
:class:`slabmodes.io._atomic.FileLock`): a second run into the same folder is
refused at once instead of both finishing and one silently losing its files.

The swap
    With an existing folder (a rerun, or ``--overwrite``) the staging folder and
    the old one are exchanged in one ``renameat2(RENAME_EXCHANGE)`` where Linux
    offers it; otherwise two renames, ``NAME -> .NAME.old-PID`` then staging ->
    ``NAME``.  A kill between those two leaves no ``NAME``: the next run into it
    (holding the lock, so nobody else is mid-swap) finishes the swap from the
    complete staging folder, or puts the old folder back.  A staging folder is
    complete once it holds the marker, which is written last.

Leftovers
    Under the lock every ``.NAME.partial-*`` and ``.NAME.old-*`` belongs to a dead
    run: they are removed (after the recovery above) before new work starts;
    links of those names (never made by slabmodes) are unlinked, never followed.

Reruns
    The marker names the scene that wrote the folder and, one per line, the
    entries it wrote (its products).  Running that scene again into it replaces
    its own earlier products; a folder another scene wrote needs ``overwrite``; a
    non-empty folder without the marker is never replaced.  Everything else in
    the folder (a user's ``notes.txt``, ``mydata/``) is moved into the new folder
    as it is; an entry of the user's that a new product would replace is refused
    unless ``overwrite``.  A kill between the swap and that move is repaired by
    the next run (:func:`recover` moves them from the previous folder).

An output folder that is a symbolic link to a folder is written where it points
(the link stays); the lock and the staging folder are made beside the target.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import OutputError
from ..io._atomic import STAGING_TAG, FileLock, exchange, folder_mode, named_error, staging_prefix

__all__ = ["MARKER", "Staging", "prepare_output", "commit", "abort", "recover", "scene_identity"]

#: Written last into every output folder; names the scene that wrote it.
MARKER = ".slabmodes-scene"
_OLD_TAG = ".old-"


@dataclass
class Staging:
    """An output folder being written: where it goes, where it is staged, what was created for it."""

    final: Path
    folder: Path
    created: list = field(default_factory=list)
    lock: FileLock | None = None
    overwrite: bool = False


def scene_identity(scene) -> str:
    """What the marker records: the scene file's absolute path, or the built-in scene's name."""
    source = Path(scene.source)
    return str(source.resolve()) if source.is_file() else str(scene.source)


def _marker_lines(folder: Path) -> list[str] | None:
    marker = folder / MARKER
    if marker.is_symlink():
        return None
    try:
        lines = marker.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return None
    return lines or None


def _marker_owner(folder: Path) -> str | None:
    lines = _marker_lines(folder)
    return None if lines is None else lines[0].strip()


def _marker_products(folder: Path) -> set | None:
    """The entries the run that wrote ``folder`` made, or None (no marker, or one from before the list)."""
    lines = _marker_lines(folder)
    if lines is None or len(lines) < 2 or lines[1] != "products:":
        return None
    return set(lines[2:])


def _siblings(final: Path, tag: str) -> list[Path]:
    try:
        found = [p for p in final.parent.glob(f".{final.name}{tag}*") if p.is_dir() and not p.is_symlink()]
    except OSError:
        return []
    return sorted(found, key=lambda p: p.stat().st_mtime)


def _unlink_planted_links(final: Path) -> None:
    """Links named like staging or old folders: never made by slabmodes; unlinked, not followed."""
    with contextlib.suppress(OSError):
        for tag in (STAGING_TAG, _OLD_TAG):
            for p in final.parent.glob(f".{final.name}{tag}*"):
                if p.is_symlink():
                    p.unlink()


def _dispose(folder: Path, final: Path) -> None:
    """Remove a staging or previous folder; first move into ``final`` the user's entries it still holds
    (a previous folder whose entries a killed or failed run had not moved yet)."""
    products = _marker_products(folder)
    if products is not None and final.is_dir() and folder != final:
        with contextlib.suppress(OSError):
            _carry_user_entries(folder, final, [q.name for q in folder.iterdir()
                                                if q.name != MARKER and q.name not in products])
    shutil.rmtree(folder, ignore_errors=True)


def _carry_user_entries(previous: Path, final: Path, names) -> None:
    """Move the user's entries ``names`` from the previous folder into the new one."""
    for name in names:
        source, target = previous / name, final / name
        if (source.exists() or source.is_symlink()) and not (target.exists() or target.is_symlink()):
            os.replace(source, target)


def recover(final: Path) -> str | None:
    """Finish or undo a swap a killed run left half done, then remove dead runs' staging and old folders.

    Call only while holding the folder's lock.  Returns what was done to ``final``
    (``"finished"``, ``"restored"``) or None.
    """
    final = Path(final)
    olds, partials = _siblings(final, _OLD_TAG), _siblings(final, STAGING_TAG)
    done = None
    if not final.exists() and olds:
        complete = [p for p in partials if (p / MARKER).is_file()]
        source = complete[-1] if complete else olds[-1]
        os.replace(source, final)
        done = "finished" if complete else "restored"
    for p in _siblings(final, _OLD_TAG) + _siblings(final, STAGING_TAG):
        _dispose(p, final)
    _unlink_planted_links(final)
    return done


def _remove_created(created: list) -> None:
    for d in reversed(created):
        with contextlib.suppress(OSError):
            d.rmdir()


def prepare_output(final, overwrite: bool, owner: str | None = None) -> Staging:
    """Lock the output folder, repair what a killed run left, check it may be written; make the staging folder.

    Parameters
    ----------
    final : path
        The output folder.
    overwrite : bool
        Replace a folder another scene run wrote.
    owner : str, optional
        :func:`scene_identity` of the scene being run: a folder it wrote itself is replaced without ``overwrite``.

    Raises
    ------
    OutputError
        The folder cannot be written or may not be replaced.
    OutputBusyError
        Another run is writing it.
    """
    final = Path(final).expanduser().absolute()
    if final.is_symlink():  # written where it points: the link stays (the lock and staging go beside the target)
        target = final.resolve()
        if not target.is_dir():
            raise OutputError(f"output folder {final} is a link to {target}, which is not a folder")
        final = target
    parent = final.parent
    missing = []
    while not parent.exists():
        missing.append(parent)
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write output folder {final}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write output folder {final}: {parent} is not writable")
    created = []
    try:
        for m in reversed(missing):
            m.mkdir()
            created.append(m)
    except OSError as exc:
        _remove_created(created)
        raise OutputError(f"cannot write output folder {final}: {exc.strerror or exc}") from None
    lock = FileLock(final.parent / f".{final.name}.lock", f"output folder {final}")
    try:
        lock.acquire()
        recover(final)
        _check_replaceable(final, overwrite, owner)
        staging = Path(tempfile.mkdtemp(dir=final.parent, prefix=staging_prefix(final)))
        os.chmod(staging, folder_mode())
    except BaseException as exc:
        lock.release()
        _remove_created(created)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(f"cannot write output folder {final}: {exc.strerror or exc}") from None
        raise
    return Staging(final, staging, created, lock, overwrite)


def _check_replaceable(final: Path, overwrite: bool, owner: str | None) -> None:
    if not final.exists():
        return
    if not final.is_dir():
        raise OutputError(f"output {final} exists and is not a folder")
    if not any(final.iterdir()):
        return
    written_by = _marker_owner(final)
    if written_by is None:
        # Replacing means removing the whole folder: only ever one that a scene run wrote.
        raise OutputError(f"output folder {final} exists and was not written by slabmodes run; "
                          f"refusing to replace it even with --overwrite (choose another --output DIR)")
    if not overwrite and (owner is None or written_by != owner):
        raise OutputError(f"output folder {final} holds the outputs of another scene ({written_by}); "
                          f"pass --overwrite to replace them or --output DIR")


def _user_entries(st: Staging) -> list[str]:
    """What in the existing output folder this run keeps: entries no slabmodes run wrote there.

    Refuses (unless ``overwrite``) when a new product would replace one of them.
    """
    if not st.final.is_dir():
        return []
    old_products = _marker_products(st.final)
    new_products = {p.name for p in st.folder.iterdir()}
    keep = []
    for entry in sorted(st.final.iterdir()):
        name = entry.name
        if name == MARKER or (old_products is not None and name in old_products):
            continue
        if name in new_products:
            if old_products is not None and not st.overwrite:
                raise OutputError(f"output folder {st.final} holds {name!r}, which no slabmodes run wrote and this "
                                  f"run would replace; move it, or pass --overwrite to replace it")
            continue  # (a folder from before the product list: its outputs had these names)
        keep.append(name)
    return keep


def commit(st: Staging, owner: str = "") -> None:
    """Write the marker, swap the staging folder into place, move the user's entries across, remove the
    old folder, release the lock."""
    keep = _user_entries(st)
    products = sorted(p.name for p in st.folder.iterdir())
    try:
        (st.folder / MARKER).write_text("\n".join([owner, "products:", *products]) + "\n", encoding="utf-8")
    except OSError as exc:
        raise named_error(exc, st.final / MARKER) from exc
    if st.final.exists():
        if exchange(st.folder, st.final):
            old = st.folder  # now holds the previous outputs
        else:
            old = st.final.with_name(f".{st.final.name}{_OLD_TAG}{os.getpid()}")
            os.replace(st.final, old)
            try:
                _between_renames()
                os.replace(st.folder, st.final)
            except BaseException:  # put the old folder back (a kill here is repaired by recover())
                os.replace(old, st.final)
                raise
        _carry_user_entries(old, st.final, keep)  # renames within one folder: no space needed
        _dispose(old, st.final)
    else:
        os.replace(st.folder, st.final)
    release(st)


def _between_renames() -> None:
    """Where a kill leaves no output folder (tests patch this to stop here)."""


def release(st: Staging) -> None:
    if st.lock is not None:
        st.lock.release()
        st.lock = None


def abort(st: Staging) -> None:
    """Remove the staging folder (and folders created for it) and release the lock.

    After the swap the staging path holds the previous folder: the user's entries still in it are moved
    into the new one first."""
    _dispose(st.folder, st.final)
    _remove_created(st.created)
    release(st)


def staged_to_final(st: Staging, path) -> Path:
    """Where a file written into the staging folder ends up."""
    with contextlib.suppress(ValueError):
        return st.final / Path(path).relative_to(st.folder)
    return Path(path)


def write_error(st: Staging, exc: OSError) -> OutputError:
    """An OS error of a writer, naming the output file (not its hidden staging copy)."""
    if isinstance(exc, OutputError):  # already names the file, as written in the staging folder
        return OutputError(str(exc).replace(str(st.folder), str(st.final)))
    target = staged_to_final(st, exc.filename) if exc.filename else st.final
    return named_error(exc, target)

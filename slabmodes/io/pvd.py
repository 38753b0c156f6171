"""Mode animations as ParaView time series (``.pvd`` pointing at one ``.vtu`` per frame).

Frame j of ``n_frames`` holds the field at phase ``phi_j = 2 pi j / n_frames``
(one period, the last frame not repeating the first, so a looped playback is
smooth); its time value is ``j / n_frames`` in periods of the mode.  The frames
go to ``<stem>_frames/`` beside the ``.pvd``; ParaView's *Play* button (with
*Warp By Vector* on ``displacement``) animates the mode.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from .._validate import integer
from ..errors import ParameterError
from . import vtu
from ._atomic import remove_stale_staging, staging_prefix
from ._common import _umask, atomic_path, check_suffix, output_folder
from ._shape import ModeShape

__all__ = ["write", "read"]


def write(path, shape: ModeShape, *, n_frames: int = 24, overwrite: bool = True) -> Path:
    """Write the one-period animation of ``shape`` as ``path`` (``.pvd``) plus its frames.

    The frames are written to a temporary folder first and moved into place, then
    the ``.pvd`` is written atomically: an interrupted write leaves the previous
    series (or nothing) in place.

    Parameters
    ----------
    path : str or Path
        Ends in ``.pvd``.
    shape : ModeShape
    n_frames : int
        Frames per period, >= 2.
    overwrite : bool

    Returns
    -------
    Path
    """
    path = check_suffix(path, (".pvd",), "ParaView series")
    n_frames = integer("n_frames", n_frames, minimum=2)
    if not isinstance(shape, ModeShape):
        raise ParameterError(f"shape must be a ModeShape, got {type(shape).__name__}")
    folder = output_folder(path, overwrite)
    frames_dir = folder / f"{path.stem}_frames"
    remove_stale_staging(frames_dir)  # what a killed writer left (staging and old frames, pid-stamped)
    staging = Path(tempfile.mkdtemp(prefix=staging_prefix(frames_dir), dir=folder))
    root = ElementTree.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ElementTree.SubElement(root, "Collection")
    try:
        for j in range(n_frames):
            name = f"{path.stem}_{j:04d}.vtu"
            vtu.write(staging / name, shape, phase_rad=2.0 * np.pi * j / n_frames)
            ElementTree.SubElement(collection, "DataSet", timestep=repr(j / n_frames), group="", part="0",
                                   file=f"{frames_dir.name}/{name}")
        old = None
        if frames_dir.exists():
            old = Path(tempfile.mkdtemp(prefix=staging_prefix(frames_dir), dir=folder))
            os.replace(frames_dir, old / "frames")
        os.chmod(staging, 0o777 & ~_umask())
        os.replace(staging, frames_dir)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        with contextlib.suppress(OSError):
            shutil.rmtree(staging)
        raise
    ElementTree.indent(root)
    with atomic_path(path) as tmp:
        ElementTree.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=True)
    return path


def read(path) -> list[tuple[float, Path]]:
    """The frames of a ``.pvd``: ``[(time, frame_path), ...]`` in time order.

    Read a frame with :func:`slabmodes.io.vtu.read`.
    """
    path = check_suffix(path, (".pvd",), "ParaView series")
    try:
        tree = ElementTree.parse(path)
    except ElementTree.ParseError as exc:
        raise ParameterError(f"{str(path)!r} is not a ParaView collection: {exc}") from exc
    base = path.parent
    frames = [(float(d.get("timestep", "0")), base / d.get("file")) for d in tree.getroot().iter("DataSet")]
    return sorted(frames, key=lambda item: item[0])

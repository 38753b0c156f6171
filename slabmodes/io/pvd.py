"""Mode animations as ParaView time series (``.pvd`` pointing at one ``.vtu`` per frame).

Frame j of ``n_frames`` holds the field at phase ``phi_j = 2 pi j / n_frames``
(one period, the last frame not repeating the first, so a looped playback is
smooth); its time value is ``j / n_frames`` in periods of the mode.  The frames
go to ``<stem>_frames/`` beside the ``.pvd``; ParaView's *Play* button (with
*Warp By Vector* on ``displacement``) animates the mode.
"""
from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from .._validate import integer
from ..errors import ParameterError
from . import vtu
from ._atomic import atomic_folder
from ._common import atomic_path, check_suffix, output_folder
from ._shape import ModeShape, check_mode_shape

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
        The mode animated, one frame per phase step.
    n_frames : int
        Frames per period, >= 2.
    overwrite : bool

    Returns
    -------
    Path
    """
    path = check_suffix(path, (".pvd",), "ParaView series")
    n_frames = integer("n_frames", n_frames, minimum=2)
    check_mode_shape(shape)
    frames = ((j / n_frames, shape, 2.0 * np.pi * j / n_frames) for j in range(n_frames))
    return write_collection(path, frames, overwrite=overwrite)


def write_collection(path: Path, frames, *, overwrite: bool = True) -> Path:
    """Write ``frames`` as ``<stem>_frames/<stem>_NNNN.vtu`` and the ``.pvd`` at ``path`` that lists them.

    The frames go to a staging folder swapped in whole, then the ``.pvd`` is written atomically: an
    interrupted write leaves the previous series (or nothing) in place.

    Parameters
    ----------
    path : Path
        Already checked to end in ``.pvd`` (:func:`._common.check_suffix`).
    frames : iterable of (float, ModeShape, float)
        ``(time value, shape, phase_rad)`` of each frame in order, consumed while the frames are written.
    overwrite : bool

    Returns
    -------
    Path
    """
    folder = output_folder(path, overwrite)
    frames_dir = folder / f"{path.stem}_frames"
    root = ElementTree.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ElementTree.SubElement(root, "Collection")
    with atomic_folder(frames_dir) as staging:  # swapped in whole, or (inside an output set) with the .pvd
        for j, (time_value, shape, phase_rad) in enumerate(frames):
            name = f"{path.stem}_{j:04d}.vtu"
            vtu.write(staging / name, shape, phase_rad=phase_rad)
            ElementTree.SubElement(collection, "DataSet", timestep=repr(time_value), group="", part="0",
                                   file=f"{frames_dir.name}/{name}")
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

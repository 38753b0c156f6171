"""A mode over a whole finite sample as a parallel VTK grid: ``.pvtu`` index plus one ``.vtu`` piece per rank.

Each piece is an ordinary slabmodes ``.vtu`` (:mod:`slabmodes.io.vtu`: one vertex per bead, the
same point and field data) holding the beads one MPI rank owns; the ``.pvtu`` names the pieces
and declares their point arrays, so ParaView opens the whole sample from the index.  Pieces are
written beside the index in a folder ``<stem>_pieces/``.

:func:`write_index` writes the index (rank 0, after every piece is on disk); :func:`read`
returns the whole sample as one :class:`~slabmodes.io.ModeShape` (pieces in order).
"""
from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from ..errors import ParameterError
from ._common import atomic_path, check_suffix
from ._shape import ModeShape
from . import vtu

__all__ = ["write_index", "read", "piece_paths"]

_TYPES = {"f": "Float64", "i": "Int32", "u": "UInt8"}


def piece_paths(path, n_pieces: int) -> list[Path]:
    """Where the pieces of index ``path`` live: ``<stem>_pieces/<stem>_<rank>.vtu``."""
    path = check_suffix(path, (".pvtu",), "parallel VTK")
    folder = path.parent / f"{path.stem}_pieces"
    return [folder / f"{path.stem}_{p}.vtu" for p in range(n_pieces)]


def write_index(path, shape: ModeShape, n_pieces: int, *, overwrite: bool = True) -> Path:
    """Write the ``.pvtu`` index of ``n_pieces`` pieces whose arrays are those of ``shape`` (one piece of them)."""
    path = check_suffix(path, (".pvtu",), "parallel VTK")
    mesh = vtu.to_mesh(shape)
    root = ElementTree.Element("VTKFile", type="PUnstructuredGrid", version="1.0", byte_order="LittleEndian",
                               header_type="UInt64")
    grid = ElementTree.SubElement(root, "PUnstructuredGrid", GhostLevel="0")
    pdata = ElementTree.SubElement(grid, "PPointData")
    for name, values in mesh.point_data.items():
        values = np.asarray(values)
        comps = 1 if values.ndim == 1 else values.shape[1]
        ElementTree.SubElement(pdata, "PDataArray", type=_TYPES[values.dtype.kind], Name=name,
                               NumberOfComponents=str(comps))
    points = ElementTree.SubElement(grid, "PPoints")
    ElementTree.SubElement(points, "PDataArray", type="Float64", NumberOfComponents="3")
    for piece in piece_paths(path, n_pieces):
        ElementTree.SubElement(grid, "Piece", Source=str(piece.relative_to(path.parent)))
    with atomic_path(path, overwrite=overwrite) as tmp:
        ElementTree.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=True)
    return path


def read(path) -> ModeShape:
    """The whole sample of a ``.pvtu`` written with :func:`write_index` (or a single ``.vtu``)."""
    path = Path(path)
    if path.suffix.lower() == ".vtu":
        return vtu.read(path)
    path = check_suffix(path, (".pvtu",), "parallel VTK")
    grid = ElementTree.parse(path).getroot().find("PUnstructuredGrid")
    if grid is None:
        raise ParameterError(f"{str(path)!r} is not a PUnstructuredGrid .pvtu")
    shapes = [vtu.read(path.parent / p.get("Source")) for p in grid.findall("Piece")]
    if not shapes:
        raise ParameterError(f"{str(path)!r} names no pieces")
    first = shapes[0]

    def cat(name):
        return np.concatenate([getattr(s, name) for s in shapes])

    return ModeShape(positions_m=cat("positions_m"), displacement_m=cat("displacement_m"),
                     rotation_rad=cat("rotation_rad"), layer=cat("layer"), cell=cat("cell"),
                     kinetic_energy_share=cat("kinetic_energy_share"), frequency_hz=first.frequency_hz,
                     k_pi_over_a=first.k_pi_over_a, layers=first.layers, top=first.top, bottom=first.bottom,
                     model=first.model, cells=first.cells, amplitude_m=first.amplitude_m, info=first.info,
                     surface=first.surface)

"""Mode shapes as VTK unstructured grids (``.vtu``, through meshio): one point per bead.

Point data (meshio cannot write complex arrays, so the complex field is stored
as amplitude and phase per component):

========================  ==============  ==========================================
name                      shape           meaning
========================  ==============  ==========================================
displacement              (n, 3) m        ``Re(u exp(-i phi))`` at the file's phase phi
rotation                  (n, 3) rad      ``Re(w exp(-i phi))``
displacement_amplitude    (n, 3) m        ``|u_c|`` per component
displacement_phase        (n, 3) rad      ``arg(u_c)`` (Bloch phase included), in (-pi, pi]
rotation_amplitude        (n, 3) rad      ``|w_c|``
rotation_phase            (n, 3) rad      ``arg(w_c)``
displacement_magnitude    (n,) m          ``|u|`` (complex norm): colour by this
rotation_magnitude        (n,) rad        ``|w|``
kinetic_energy_share      (n,)            share of the patch's kinetic energy (sums to 1)
layer                     (n,) int        layer index, 0 = bottom
cell                      (n, 2) int      conventional cell (i, j) of the patch
========================  ==============  ==========================================

Field data: ``frequency_hz``, ``frequency_khz``, ``k_pi_over_a``, ``phase_rad``,
``layers``, ``cells``, ``top_termination`` / ``bottom_termination`` (codes
0 free, 1 wall, 2 fixed), ``model_si`` (r_b, rho, K_N, K_S, G_T, G_B),
``lattice_constant_m``, ``amplitude_m``, for a (110) or (111) slab ``surface_frame``
(3x3, rows x, y, n of the surface frame in cubic coordinates: points, displacements and
rotations are components in that frame), and ``metadata_json`` (UTF-8 bytes of a
JSON object with everything above by name, the units of every array and the
package versions).  In ParaView: *Warp By Vector* with ``displacement`` and
*Glyph* (sphere, scale radius r_b) shows the beads.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ._common import TERMINATION_CODES, atomic_path, check_suffix, dumps, package_versions
from ._shape import ModeShape, check_mode_shape

__all__ = ["write", "read", "to_mesh", "POINT_DATA_UNITS"]

POINT_DATA_UNITS = {
    "displacement": "m", "rotation": "rad", "displacement_amplitude": "m", "displacement_phase": "rad",
    "rotation_amplitude": "rad", "rotation_phase": "rad", "displacement_magnitude": "m",
    "rotation_magnitude": "rad", "kinetic_energy_share": "1", "layer": "1", "cell": "1",
}


def _metadata(shape: ModeShape, phase_rad: float) -> dict:
    return {"kind": "slabmodes.ModeShape", "frequency_hz": shape.frequency_hz, "k_pi_over_a": shape.k_pi_over_a,
            "phase_rad": phase_rad, "layers": shape.layers, "top": shape.top, "bottom": shape.bottom,
            "model": shape.model, "cells": list(shape.cells), "amplitude_m": shape.amplitude_m, "info": shape.info,
            "time_dependence": "exp(-i omega t); field at phase phi = Re(amplitude exp(i (phase - phi)))",
            "units": {**POINT_DATA_UNITS, "points": "m", "frequency_hz": "Hz", "k_pi_over_a": "pi/a",
                      "phase_rad": "rad", "amplitude_m": "m"},
            "versions": package_versions()} | ({} if shape.surface == "001" else {"surface": shape.surface})


def to_mesh(shape: ModeShape, phase_rad: float = 0.0):
    """The :class:`meshio.Mesh` of a mode shape at phase ``phi = omega t`` (rad)."""
    import meshio

    u, w = shape.at_phase(phase_rad)
    m = shape.model
    point_data = {
        "displacement": u, "rotation": w,
        "displacement_amplitude": np.abs(shape.displacement_m), "displacement_phase": np.angle(shape.displacement_m),
        "rotation_amplitude": np.abs(shape.rotation_rad), "rotation_phase": np.angle(shape.rotation_rad),
        "displacement_magnitude": np.linalg.norm(shape.displacement_m, axis=1),
        "rotation_magnitude": np.linalg.norm(shape.rotation_rad, axis=1),
        "kinetic_energy_share": shape.kinetic_energy_share,
        "layer": shape.layer.astype(np.int32), "cell": shape.cell.astype(np.int32),
    }
    field_data = {
        "frequency_hz": np.array([shape.frequency_hz]), "frequency_khz": np.array([shape.frequency_khz]),
        "k_pi_over_a": np.asarray(shape.k_pi_over_a, dtype=float), "phase_rad": np.array([float(phase_rad)]),
        "layers": np.array([shape.layers], dtype=np.int32), "cells": np.array(shape.cells, dtype=np.int32),
        "top_termination": np.array([TERMINATION_CODES[shape.top]], dtype=np.int32),
        "bottom_termination": np.array([TERMINATION_CODES[shape.bottom]], dtype=np.int32),
        "model_si": np.array([m["radius_m"], m["density_kg_m3"], m["K_N_N_per_m"], m["K_S_N_per_m"],
                              m["G_T_Nm_per_rad"], m["G_B_Nm_per_rad"]]),
        "lattice_constant_m": np.array([2.0 * np.sqrt(2.0) * m["radius_m"]]),
        "amplitude_m": np.array([shape.amplitude_m]),
        "metadata_json": np.frombuffer(dumps(_metadata(shape, phase_rad)).encode("utf-8"), dtype=np.uint8),
    }
    if shape.surface != "001":
        from ..lattice.cuts import surface_cut

        field_data["surface_frame"] = np.asarray(surface_cut(shape.surface).frame, dtype=float)
    cells = [("vertex", np.arange(shape.n_beads, dtype=np.int64)[:, None])]
    return meshio.Mesh(np.asarray(shape.positions_m, dtype=float), cells, point_data=point_data, field_data=field_data)


def write(path, shape: ModeShape, *, phase_rad: float = 0.0, overwrite: bool = True) -> Path:
    """Write a mode shape to ``path`` (``.vtu``), atomically.

    Parameters
    ----------
    path : str or Path
        Ends in ``.vtu``.
    shape : ModeShape
        The mode whose real field at ``phase_rad`` the file holds.
    phase_rad : float
        Phase ``phi = omega t`` of the real ``displacement`` and ``rotation`` arrays.
    overwrite : bool

    Returns
    -------
    Path
    """
    import meshio

    path = check_suffix(path, (".vtu",), "VTK mode shape")
    check_mode_shape(shape)
    mesh = to_mesh(shape, phase_rad)
    field_data, mesh.field_data = mesh.field_data, {}
    with atomic_path(path, overwrite=overwrite) as tmp:
        meshio.write(tmp, mesh, file_format="vtu")
        _insert_field_data(tmp, field_data)
    return path


_VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.int32): "Int32", np.dtype(np.uint8): "UInt8"}


def _insert_field_data(path: Path, field_data: dict) -> None:
    """Add a ``<FieldData>`` block to a .vtu (meshio 5.3 reads field data but does not write it).

    The arrays are written as ASCII with 17 significant digits, so floats round-trip exactly.
    """
    from xml.etree import ElementTree

    tree = ElementTree.parse(path)
    grid = tree.getroot().find("UnstructuredGrid")
    block = ElementTree.Element("FieldData")
    for name, value in field_data.items():
        value = np.asarray(value).reshape(-1)
        da = ElementTree.SubElement(block, "DataArray", type=_VTK_TYPES[value.dtype], Name=name,
                                    NumberOfTuples=str(value.size), format="ascii")
        da.text = " ".join(f"{x:.17g}" for x in value.tolist()) if value.dtype.kind == "f" else \
            " ".join(str(x) for x in value.tolist())
    grid.insert(0, block)
    tree.write(path, encoding="utf-8", xml_declaration=True)


def read(path) -> ModeShape:
    """Read a ``.vtu`` written by :func:`write` back into a :class:`ModeShape`.

    The complex amplitudes are rebuilt from the amplitude and phase arrays
    (equal to the written ones to rounding, ~1e-16 relative).
    """
    import meshio

    path = check_suffix(path, (".vtu",), "VTK mode shape")
    mesh = meshio.read(path)
    if "metadata_json" not in mesh.field_data:
        raise ParameterError(f"{str(path)!r} is not a slabmodes mode shape (no metadata_json field data)")
    meta = json.loads(np.asarray(mesh.field_data["metadata_json"], dtype=np.uint8).tobytes().decode("utf-8"))
    pd = mesh.point_data
    u = pd["displacement_amplitude"] * np.exp(1j * pd["displacement_phase"])
    w = pd["rotation_amplitude"] * np.exp(1j * pd["rotation_phase"])
    return ModeShape(positions_m=np.asarray(mesh.points, dtype=float), displacement_m=u, rotation_rad=w,
                     layer=np.asarray(pd["layer"], dtype=np.int32).reshape(-1),
                     cell=np.asarray(pd["cell"], dtype=np.int32).reshape(-1, 2),
                     kinetic_energy_share=np.asarray(pd["kinetic_energy_share"], dtype=float).reshape(-1),
                     frequency_hz=float(meta["frequency_hz"]), k_pi_over_a=np.asarray(meta["k_pi_over_a"], dtype=float),
                     layers=int(meta["layers"]), top=meta["top"], bottom=meta["bottom"], model=meta["model"],
                     cells=tuple(meta["cells"]), amplitude_m=float(meta["amplitude_m"]), info=meta["info"],
                     surface=str(meta.get("surface", "001")))

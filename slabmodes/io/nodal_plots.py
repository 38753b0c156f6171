"""Pictures of bulk nodal rings: 3D chains in the FCC zone (pyvista, VTK) and one 2D plot per mirror plane.

* :func:`write_vtk` — every zone copy of every ring as VTK poly-lines (meshio),
  point data ``frequency_khz`` and ``ring``; the zone wireframe as a second file.
* :func:`write_render` — off-screen pyvista PNG of the same scene, rings
  coloured by frequency inside the truncated-octahedron wireframe.  The
  off-screen window set-up is :mod:`slabmodes.io.render`'s.
* :func:`write_plane_plot` — matplotlib (Agg) plot of the rings of one mirror
  plane in in-plane coordinates, with the zone cross-section and the
  high-symmetry points.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ._common import atomic_path, check_suffix

__all__ = ["zone_copies", "write_vtk", "write_render", "write_plane_plot"]


def zone_copies(report) -> list[tuple[int, object]]:
    """``(ring index, copy)`` for every O_h copy of every ring with centre in the first zone."""
    from ..analysis.nodal import ring_copies

    return [(i, c) for i, r in enumerate(report.rings) for c in ring_copies(r)]


def _polylines(copies):
    """Points folded into the first zone and the cells (index runs) that draw them.

    A curve that leaves the zone re-enters on the opposite face: folded, it is
    cut into runs wherever consecutive points jump across the zone, so no
    segment crosses the zone's interior.  A closed curve that never jumps
    repeats its first point at the end of its cell.
    """
    from ..analysis.nodal import fold_to_zone

    points, freq, ring_id, cells = [], [], [], []
    start = 0
    for index, ring in copies:
        n = len(ring.k_pi_over_a)
        folded = fold_to_zone(ring.k_pi_over_a)
        points.append(folded)
        freq.append(ring.frequency_khz)
        ring_id.append(np.full(n, index))
        ids = np.arange(start, start + n)
        closing = folded[0] - folded[-1]
        jumps = np.flatnonzero(np.linalg.norm(np.diff(folded, axis=0), axis=1) > 0.5)
        if ring.closed and np.linalg.norm(closing) <= 0.5:
            if len(jumps):  # start the runs after a jump so the closing step joins the last run to the first
                ids = np.roll(ids, -(jumps[0] + 1))
                jumps = np.flatnonzero(np.linalg.norm(np.diff(points[-1][ids - start], axis=0), axis=1) > 0.5)
            else:
                ids = np.append(ids, start)
        runs = np.split(ids, jumps + 1) if len(jumps) else [ids]
        cells += [r for r in runs if len(r) > 1]
        start += n
    return np.concatenate(points), np.concatenate(freq), np.concatenate(ring_id), cells


def write_vtk(path, report, *, overwrite: bool = True) -> Path:
    """Write the rings (all zone copies) as VTK poly-lines; k in pi/a.

    Parameters
    ----------
    path : str or Path
        Ends in ``.vtu`` or ``.vtk``.  Points are folded into the first zone; cells are two-point ``line``
        segments along each curve, cut where it crosses the zone face (closed
        rings include the closing segment); point data
        ``frequency_khz`` (float) and ``ring`` (index into ``report.rings``).

    Returns
    -------
    Path
    """
    import meshio

    path = check_suffix(path, (".vtu", ".vtk"), "nodal-ring VTK")
    copies = zone_copies(report)
    if not copies:
        raise ParameterError("the report holds no rings to write")
    points, freq, ring_id, cells = _polylines(copies)
    # meshio has no poly-line cell: each curve becomes its chain of two-point line cells
    segments = np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in cells])
    mesh = meshio.Mesh(points, [("line", segments)], point_data={"frequency_khz": freq, "ring": ring_id.astype(np.int32)})
    with atomic_path(path, overwrite=overwrite) as tmp:
        mesh.write(tmp)
    return path


def write_render(path, report, *, window_size=(1400, 1200), colormap: str = "viridis",
                 overwrite: bool = True) -> Path:
    """Off-screen 3D PNG of the nodal chains inside the FCC zone wireframe, coloured by frequency."""
    from ..analysis.nodal import zone_wireframe
    from .render import _pyvista

    path = check_suffix(path, (".png",), "nodal-chain render")
    pv = _pyvista()
    copies = zone_copies(report)
    if not copies:
        raise ParameterError("the report holds no rings to render")
    points, freq, _, cells = _polylines(copies)
    lines = np.concatenate([np.concatenate([[len(c)], c]) for c in cells])
    rings = pv.PolyData(points, lines=lines)
    rings.point_data["frequency (kHz)"] = freq
    edges = zone_wireframe()
    wire_points = np.concatenate(edges)
    wire = pv.PolyData(wire_points, lines=np.concatenate([[2, 2 * i, 2 * i + 1] for i in range(len(edges))]))
    plotter = pv.Plotter(off_screen=True, window_size=tuple(int(x) for x in window_size))
    plotter.set_background("white")
    plotter.add_mesh(wire, color="gray", line_width=2)
    plotter.add_mesh(rings.tube(radius=0.025), scalars="frequency (kHz)", cmap=colormap,
                     clim=list(report.window_khz), scalar_bar_args={"title": "frequency (kHz)", "color": "black"})
    plotter.add_axes(color="black", xlabel="kx", ylabel="ky", zlabel="kz")
    plotter.camera_position = [(7.0, 5.0, 4.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)]
    with atomic_path(path, overwrite=overwrite) as tmp:
        plotter.screenshot(str(tmp))
    plotter.close()
    return path


def _plane_zone_section(plane) -> np.ndarray:
    """Boundary of the zone cross-section of a plane through Γ in (u, v), shape=(n, 2)."""
    from ..analysis.nodal import in_zone

    phi = np.linspace(0, 2 * np.pi, 721)
    r = np.linspace(0, 3.5, 3501)
    boundary = []
    for p in phi:
        d = np.cos(p) * plane.e1 + np.sin(p) * plane.e2
        inside = in_zone(r[:, None] * d[None])
        boundary.append(r[np.flatnonzero(inside)[-1]] * np.array([np.cos(p), np.sin(p)]))
    return np.array(boundary)


def write_plane_plot(path, report, plane_name: str, *, overwrite: bool = True) -> Path:
    """2D plot (matplotlib Agg) of the rings of one mirror plane, coloured by frequency.

    Parameters
    ----------
    path : str or Path
        ``.png``, ``.pdf`` or ``.svg``.
    plane_name : str
        A key of :data:`slabmodes.analysis.nodal.MIRROR_PLANES`.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..analysis.nodal import MIRROR_PLANES
    from ..lattice import FCC_POINTS_PI_OVER_A

    if plane_name not in MIRROR_PLANES:
        raise ParameterError(f"plane must be one of {', '.join(MIRROR_PLANES)}; got {plane_name!r}")
    path = check_suffix(path, (".png", ".pdf", ".svg"), "mirror-plane plot")
    plane = MIRROR_PLANES[plane_name]
    fig, ax = plt.subplots(figsize=(7, 6.4))
    section = _plane_zone_section(plane)
    ax.plot(*np.vstack([section, section[:1]]).T, color="0.5", lw=1)
    lo, hi = report.window_khz
    scatter = None
    labels = []
    for index, ring in enumerate(report.rings):
        if ring.plane != plane_name:
            continue
        uv = plane.to_uv(ring.k_pi_over_a)
        # draw every in-plane copy met in the section: mirror images of the plane and the lattice shift
        for R in _plane_symmetries(plane):
            image = uv @ R.T
            close = ring.closed and not np.any(ring.winding)
            if close:
                image = np.vstack([image, image[:1]])
            ax.plot(image[:, 0], image[:, 1], color="0.8", lw=0.5, zorder=1)
            scatter = ax.scatter(image[:, 0], image[:, 1], c=np.append(ring.frequency_khz, ring.frequency_khz[0])
                                 if close else ring.frequency_khz, s=4, cmap="viridis", vmin=lo, vmax=hi,
                                 zorder=2)
        labels.append((index, uv))
    _label_rings(ax, labels)
    for name, k in FCC_POINTS_PI_OVER_A.items():
        if abs(k @ plane.normal) < 1e-9:
            u, v = plane.to_uv(k[None])[0]
            ax.plot(u, v, "k.", ms=4)
            ax.annotate(name, (u, v), textcoords="offset points", xytext=(3, 3), fontsize=9)
    if scatter is not None:
        fig.colorbar(scatter, ax=ax, label="frequency (kHz)")
    ax.set_aspect("equal")
    ax.set_xlabel("k · e1 (π/a), e1 = " + _vec(plane.e1))
    ax.set_ylabel("k · e2 (π/a), e2 = " + _vec(plane.e2))
    # Two lines, so that the title never runs past the figure.
    ax.set_title(f"nodal rings in the {plane.name} mirror plane ({plane.equation})\n{lo:g}-{hi:g} kHz, "
                 "labels: ring index", fontsize=10)
    ax.set_xlim(-3.2, 3.2)
    ax.set_ylim(-3.2, 3.2)
    fig.tight_layout()
    with atomic_path(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def _label_rings(ax, labels, min_separation: float = 0.22) -> None:
    """Ring indices at a point of each ring, moved along the ring until no two labels overlap.

    Concentric rings share a centre, so the mean of the points (the old label position) put
    their labels on top of each other; a point on the curve itself, the first one far enough
    (``min_separation`` pi/a) from every label already placed, keeps them apart.
    """
    placed = []
    for index, uv in labels:
        order = np.argsort(-uv[:, 0] - 0.3 * uv[:, 1])  # start on the right-hand side of the ring
        spot = uv[order[0]]
        for i in order:
            if all(np.linalg.norm(uv[i] - q) >= min_separation for q in placed):
                spot = uv[i]
                break
        placed.append(spot)
        ax.annotate(str(index), spot, textcoords="offset points", xytext=(2, 2), fontsize=7, ha="left",
                    color="0.15", zorder=3)


def _plane_symmetries(plane) -> list[np.ndarray]:
    """Identity only: the finder already returns every in-plane mirror copy as its own ring."""
    return [np.eye(2)]


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in v) + ")"

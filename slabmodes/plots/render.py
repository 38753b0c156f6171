"""3D renders of mode shapes with pyvista, off-screen, to PNG.

Beads are spheres at their displaced positions coloured by the displacement
amplitude ``|u| / max|u|``; arrows show the displacement at the chosen phase,
optional thin arrows show the rotation vectors.  The camera looks obliquely
down at the surface the mode lives on (the side with more kinetic energy,
or the one asked for), showing the top layers and the side faces.

Off-screen rendering: VTK wheels >= 9.4 choose their OpenGL window at run
time; with no display this module asks for the OSMesa window
(``VTK_DEFAULT_OPENGL_WINDOW=vtkOSOpenGLRenderWindow``, needs Debian's
``libosmesa6``, installed by ``scripts/setup.sh``) unless the variable is
already set or a display is present.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .._validate import choice, integer, real_number
from ..errors import BackendUnavailableError, OutputError
from ..io._common import atomic_path, check_suffix, read_png
from ..io._shape import ModeShape, check_mode_shape

__all__ = ["write", "read", "OFFSCREEN_WINDOW"]

OFFSCREEN_WINDOW = "vtkOSOpenGLRenderWindow"


def _pyvista():
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        # Without a display the X window would fail; OSMesa renders in software into memory.
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", OFFSCREEN_WINDOW)
    try:
        import pyvista
    except ImportError as exc:
        raise BackendUnavailableError("3D renders need pyvista and vtk>=9.4: pip install 'slabmodes[render]'") from exc
    return pyvista


def _shown_layers(shape: ModeShape, surface: str, depth: int) -> tuple[NDArray, str]:
    n = shape.layers
    if surface == "auto":
        e = np.bincount(shape.layer, weights=shape.kinetic_energy_share, minlength=n)
        half = n // 2
        surface = "top" if e[n - half:].sum() >= e[:half].sum() else "bottom"
    if surface == "all" or depth >= n:
        return np.arange(n), surface
    return (np.arange(n - depth, n) if surface == "top" else np.arange(depth)), surface


#: Displacement arrows: red, which viridis (the beads' colours) never is; rotations magenta.
ARROW_RGB, ROTATION_RGB = (0.9, 0.05, 0.05), (0.85, 0.0, 0.85)
#: Arrows are drawn on the beads moving with more than this share of the largest amplitude.
ARROW_MIN_SHARE = 0.1
#: Margin of the corner texts from the image edge, as a share of its smaller side.
TEXT_MARGIN = 0.015

#: Where the scene goes in the frame, normalised device coordinates (x, y in [-1, 1]): clear of
#: the title above and the colour bar below.
_FRAME_X = (-0.95, 0.95)
_FRAME_Y = (-0.70, 0.80)


def _frame(plotter, width: int, height: int) -> None:
    """Zoom and shift the camera so the drawn beads fill the free part of the frame.

    A quick render without overlays measures where the scene lands; the zoom scales
    the picture about the centre and the window centre shifts it (exact for a
    parallel projection, close enough for the perspective one at this distance).
    """
    image = np.asarray(plotter.screenshot(return_img=True, window_size=(width, height)), dtype=float)
    ink = np.any(image[..., :3] < 245, axis=2)
    if not ink.any():
        return
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    x0, x1 = 2 * cols[0] / width - 1, 2 * (cols[-1] + 1) / width - 1
    y0, y1 = 1 - 2 * (rows[-1] + 1) / height, 1 - 2 * rows[0] / height  # image rows run downwards
    scale = min((_FRAME_X[1] - _FRAME_X[0]) / (x1 - x0), (_FRAME_Y[1] - _FRAME_Y[0]) / (y1 - y0))
    plotter.camera.zoom(scale)
    centre_x, centre_y = 0.5 * (x0 + x1) * scale, 0.5 * (y0 + y1) * scale
    plotter.camera.SetWindowCenter(centre_x - 0.5 * sum(_FRAME_X), centre_y - 0.5 * sum(_FRAME_Y))


def write(path, shape: ModeShape, *, phase_rad: float = 0.0, window_size=(1600, 1200), surface: str = "auto",
          depth_layers: int = 6, bead_radius: float = 0.55, warp: float = 1.0, arrows: bool = True,
          rotations: bool = False, colormap: str = "viridis", title: str | None = None,
          overwrite: bool = True) -> Path:
    """Render a mode shape to a PNG, off-screen.

    Parameters
    ----------
    path : str or Path
        Ends in ``.png``.
    shape : ModeShape
        The mode drawn as warped beads at ``phase_rad``.
    phase_rad : float
        Phase ``omega t`` of the displacement drawn.
    window_size : (int, int)
        Width and height of the image in pixels.
    surface : {"auto", "top", "bottom", "all"}
        Which surface to show; "auto" picks the side with more kinetic energy.
    depth_layers : int
        Layers shown below that surface (all layers if the slab is thinner).
    bead_radius : float
        Drawn sphere radius in units of the bead radius r_b (< 1 leaves room for arrows).
    warp : float
        Multiplier of the displacement applied to the bead positions (the shape's
        own amplitude, default 0.4 r_b, times ``warp``).
    arrows, rotations : bool
        Draw displacement arrows; rotation-vector arrows.
    colormap : str
        Matplotlib colormap name for ``|u| / max|u|``.
    title : str, optional
        Default: frequency, k∥ and terminations.
    overwrite : bool

    Returns
    -------
    Path
    """
    path = check_suffix(path, (".png",), "render")
    if not overwrite and path.exists():  # before the costly render
        raise OutputError(f"output {str(path)!r} exists (pass overwrite=True to replace it)")
    check_mode_shape(shape)
    width, height = (integer("window width", window_size[0], minimum=16), integer("window height", window_size[1], minimum=16))
    choice("surface", surface, ("auto", "top", "bottom", "all"))
    depth_layers = integer("depth_layers", depth_layers, minimum=1)
    bead_radius = real_number("bead_radius", bead_radius, positive=True)
    warp = real_number("warp", warp, nonnegative=True)
    pv = _pyvista()

    layers, side = _shown_layers(shape, surface, depth_layers)
    keep = np.isin(shape.layer, layers)
    r_b = float(shape.model["radius_m"])
    u, w = shape.at_phase(phase_rad)
    u, w = u[keep], w[keep]
    rest = shape.positions_m[keep]
    amplitude = np.linalg.norm(shape.displacement_m[keep], axis=1)
    amplitude = amplitude / max(amplitude.max(initial=0.0), np.finfo(float).tiny)
    centres = rest + warp * u

    beads = pv.PolyData(centres)
    beads["|u| / max|u|"] = amplitude
    sphere = pv.Sphere(radius=bead_radius * r_b, theta_resolution=28, phi_resolution=20)
    plotter = pv.Plotter(off_screen=True, window_size=(width, height))
    plotter.set_background("white")
    bead_actor = plotter.add_mesh(beads.glyph(geom=sphere, scale=False, orient=False), scalars="|u| / max|u|",
                                  cmap=colormap, clim=(0.0, 1.0), smooth_shading=True, specular=0.3,
                                  show_scalar_bar=False)

    def add_arrows(vectors, length, color):
        norm = np.linalg.norm(vectors, axis=1)
        # Arrows on the beads that move (a forest of stubs on the still ones hides the pattern).
        big = norm > ARROW_MIN_SHARE * max(norm.max(initial=0.0), np.finfo(float).tiny)
        if not np.any(big):
            return
        cloud = pv.PolyData(centres[big])
        cloud["vectors"] = vectors[big] * (length / norm.max())
        glyph = pv.Arrow(tip_length=0.35, tip_radius=0.2, shaft_radius=0.085)
        plotter.add_mesh(cloud.glyph(orient="vectors", scale="vectors", factor=1.0, geom=glyph), color=color,
                         smooth_shading=True)

    legend = []
    if arrows:
        add_arrows(u, 2.2 * r_b, ARROW_RGB)
        legend.append("red arrows: displacement")
    if rotations:
        add_arrows(w, 1.6 * r_b, ROTATION_RGB)
        legend.append("magenta arrows: rotation vector")

    # Oblique view from above the surface (below it for the bottom), off the x axis so the
    # wave fronts along x and the depth profile on the side face are both visible.
    lo, hi = rest.min(axis=0), rest.max(axis=0)
    focus = 0.5 * (lo + hi)
    direction = np.array([0.9, -1.45, 1.0 if side != "bottom" else -1.0])
    distance = 2.6 * np.linalg.norm(hi - lo + 2 * r_b)
    plotter.camera_position = [tuple(focus + distance * direction / np.linalg.norm(direction)), tuple(focus), (0, 0, 1)]
    plotter.reset_camera()
    _frame(plotter, width, height)

    plotter.add_scalar_bar("", mapper=bead_actor.mapper, vertical=False, color="black", n_labels=3, fmt="%.1f",
                           position_x=0.3, position_y=0.02, width=0.4, height=0.07,
                           label_font_size=max(9, height // 60))
    # The bar's own title collides with its labels at small sizes: a separate line above it.
    plotter.add_text("displacement amplitude (relative)", position=(int(0.36 * width), int(0.095 * height)),
                     font_size=max(7, height // 95), color="black")

    if title is None:
        kx, ky = shape.k_pi_over_a
        title = (f"f = {shape.frequency_khz:.3f} kHz,  k = ({kx:.3g}, {ky:.3g}) pi/a\n"
                 f"N = {shape.layers} (top {shape.top}, bottom {shape.bottom}), {side} {len(layers)} layers")
    # Corner texts anchored in pixels with a margin: VTK's "upper_left"/"lower_right" put the glyphs
    # flush with the edge, where the first line and the last characters were cut off (the font has
    # no π: "pi").
    margin = int(TEXT_MARGIN * min(width, height))
    corner = plotter.add_text(title, position=(margin, height - margin), font_size=max(8, height // 80),
                              color="black")
    corner.GetTextProperty().SetVerticalJustificationToTop()  # anchored at its top-left corner
    plotter.add_axes(color="black", line_width=3, labels_off=False)
    if legend:
        key = plotter.add_text("\n".join(legend), position=(width - margin, margin),
                               font_size=max(7, height // 100), color=ARROW_RGB)
        key.GetTextProperty().SetJustificationToRight()  # anchored at its bottom-right corner
        key.GetTextProperty().SetVerticalJustificationToBottom()
    plotter.enable_anti_aliasing("ssaa")
    try:
        with atomic_path(path, overwrite=overwrite) as tmp:
            plotter.screenshot(str(tmp), window_size=(width, height))
    finally:
        plotter.close()
    return path


def read(path) -> NDArray[np.float64]:
    """A rendered PNG as RGBA floats in [0, 1], shape=(height, width, 4)."""
    return read_png(path)

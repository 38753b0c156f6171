"""3D renders with pyvista off-screen (OSMesa): a PNG of the requested size that is not blank."""
import numpy as np
import pytest

from slabmodes import OutputError, ParameterError, Slab
from slabmodes.io import mode_shape, select_mode
from slabmodes.plots import render


def _renderer_or_reason():
    try:
        import pyvista  # noqa: F401
        import vtk  # noqa: F401
    except ImportError as exc:
        return f"pyvista/vtk not installed ({exc}); run sh scripts/setup.sh"
    return None


pytestmark = pytest.mark.skipif(_renderer_or_reason() is not None, reason=str(_renderer_or_reason()))


@pytest.fixture
def shape():
    slab = Slab(12).finalized()
    modes, i = select_mode(slab, [1.9, 0.0], frequency_khz=141.0, surface="top")
    return mode_shape(slab, modes, i, cells=(3, 3))


def test_render_png_is_not_blank_and_has_the_requested_size(tmp_path, shape):
    path = render.write(tmp_path / "mode.png", shape, window_size=(320, 240), rotations=True)
    image = render.read(path)
    assert image.shape == (240, 320, 4)
    rgb = image[..., :3]
    background = np.all(rgb > 0.97, axis=2)
    assert 0.05 < 1 - background.mean() < 0.95  # beads cover part of the frame, not all of it
    colours = np.unique((rgb[~background] * 255).astype(int).reshape(-1, 3), axis=0)
    assert len(colours) > 100  # shaded, colour-mapped spheres, not a flat fill
    # The top layers of a top surface state are coloured at the high end of viridis (yellow).
    yellow = (rgb[..., 0] > 0.8) & (rgb[..., 1] > 0.75) & (rgb[..., 2] < 0.35)
    assert yellow.mean() > 0.002
    assert [p.name for p in tmp_path.iterdir()] == ["mode.png"]


def test_render_options_and_errors(tmp_path, shape):
    a = render.read(render.write(tmp_path / "a.png", shape, window_size=(160, 120), surface="bottom"))
    b = render.read(render.write(tmp_path / "b.png", shape, window_size=(160, 120), surface="top", arrows=False))
    assert a.shape == b.shape == (120, 160, 4) and np.abs(a - b).max() > 0.2
    with pytest.raises(OutputError):
        render.write(tmp_path / "a.png", shape, overwrite=False)
    with pytest.raises(ParameterError):
        render.write(tmp_path / "c.png", shape, surface="side")
    with pytest.raises(ParameterError):
        render.write(tmp_path / "c.jpg", shape)

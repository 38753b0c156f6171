"""Shared pieces of the writers: atomic files, package versions, metadata (private)."""
from __future__ import annotations

import contextlib
import json
import platform
from pathlib import Path

import numpy as np

from ..errors import OutputError, ParameterError

__all__ = ["atomic_path", "package_versions", "to_jsonable", "check_suffix", "TERMINATION_CODES", "read_png",
           "screenshot", "zone_screenshot", "zone_view"]

#: Integer codes of the terminations in VTK field data (VTK field data holds numbers only).
TERMINATION_CODES = {"free": 0, "wall": 1, "fixed": 2}


def output_folder(path: Path, overwrite: bool) -> Path:
    """Refuse an existing ``path`` unless ``overwrite``; create and return its folder.

    Raises
    ------
    OutputError
        ``path`` exists and ``overwrite`` is False, or the folder cannot be created.
    """
    if not overwrite and path.exists():
        raise OutputError(f"output {str(path)!r} exists (pass overwrite=True to replace it)")
    folder = path.parent if str(path.parent) else Path(".")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output folder {str(folder)!r}: {exc.strerror or exc}") from exc
    return folder


@contextlib.contextmanager
def atomic_path(path, *, overwrite: bool = True):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    The temporary name keeps the suffix (writers such as meshio and matplotlib
    choose the format by it) and lives in the same folder, so ``os.replace`` is
    atomic: a reader sees the old file or the new one, never half of one, and an
    exception leaves nothing behind.

    Parameters
    ----------
    path : str or Path
    overwrite : bool
        If False, an existing ``path`` raises :class:`OutputError` before any work.
    """
    from ._atomic import atomic_file

    path = Path(path)
    output_folder(path, overwrite)
    # A hidden staging name with the writer's pid (stale ones are removed), the umask's mode,
    # and an OS error (a full disk) named after ``path``: slabmodes.io._atomic.
    with atomic_file(path) as tmp:
        yield tmp


def check_suffix(path, allowed: tuple[str, ...], what: str) -> Path:
    """``path`` as a Path whose suffix (lower case) is one of ``allowed``."""
    p = Path(path)
    if p.suffix.lower() not in allowed:
        raise ParameterError(f"{what} file name must end in {' or '.join(allowed)}, got {str(p)!r}")
    return p


def package_versions() -> dict:
    """Versions of Python and of the packages that produced a result."""
    from importlib import metadata

    from .. import __version__

    versions = {"slabmodes": __version__, "python": platform.python_version()}
    for name in ("numpy", "scipy", "meshio", "h5py", "matplotlib", "vtk", "pyvista", "petsc4py", "slepc4py"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def to_jsonable(x):
    """Numpy scalars and arrays as plain Python, recursively (for JSON metadata)."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, (str, int, float, bool)) or x is None:
        return x
    return repr(x)


def dumps(metadata: dict) -> str:
    """Metadata as a JSON string (non-finite floats are kept as JSON's NaN/Infinity)."""
    return json.dumps(to_jsonable(metadata), ensure_ascii=False, sort_keys=True)


def read_png(path) -> np.ndarray:
    """A PNG as an RGBA float array in [0, 1], shape=(height, width, 4)."""
    import matplotlib.image

    p = check_suffix(path, (".png",), "image")
    image = np.asarray(matplotlib.image.imread(p), dtype=float)
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    if image.shape[2] == 3:
        image = np.concatenate([image, np.ones(image.shape[:2] + (1,))], axis=2)
    return image


def zone_view(plotter) -> None:
    """Axes in pi/a and the camera every Brillouin-zone render shares, on the current (sub)plot."""
    plotter.add_axes(color="black", xlabel="kx", ylabel="ky", zlabel="kz")
    plotter.camera_position = [(7.0, 5.0, 4.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)]


def screenshot(plotter, path, *, overwrite: bool):
    """The PNG written atomically; closes ``plotter``."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        plotter.screenshot(str(tmp))
    plotter.close()
    return path


def zone_screenshot(plotter, path, *, overwrite: bool):
    """:func:`zone_view`, then :func:`screenshot`."""
    zone_view(plotter)
    return screenshot(plotter, path, overwrite=overwrite)

"""Files: VTK mode shapes and result files (the figures are in :mod:`slabmodes.plots`).

One module per output format, each with the same two verbs ``write(path, obj,
...)`` and ``read(path)``:

=========  ===================  =============================================
module     file                 holds
=========  ===================  =============================================
vtu        ``.vtu``             one mode on an n_x x n_y patch (meshio)
pvd        ``.pvd`` + frames    one period of that mode, a ParaView series
npz        ``.npz``             any result kind with metadata
hdf5       ``.h5`` / ``.hdf5``  any result kind with metadata (h5py)
isomap     ``.npz``             an iso-frequency surface map over the zone
=========  ===================  =============================================

Every result file any command or scene writes has one schema
(``slabmodes-result/1``): the arrays with the unit in each name, and metadata
with the kind (Bands, Modes, :class:`BulkBands`, :class:`SpectralMap`,
:class:`FieldMaps`), the model, the units of every array and the package
versions.  :func:`load_result` reads every kind back and checks the arrays
against each other (shapes, index ranges, finite values) first;
:func:`slabmodes.plots.result_figure` draws any of them (``slabmodes plot RESULT``).

:func:`select_mode` solves only what an export needs (one k∥, a narrow
window); :func:`mode_shape` unfolds a slab mode over the patch with its Bloch
phase.  :func:`save_result` / :func:`load_result` pick NPZ or HDF5 by suffix.
"""
from __future__ import annotations

import importlib
from pathlib import Path

from .._namespace import lazy_attribute
from ..errors import ParameterError

__all__ = ["vtu", "pvd", "npz", "hdf5", "isomap", "ModeShape", "mode_shape", "select_mode",
           "save_result", "load_result", "result_metadata", "slab_from_metadata", "RESULT_FORMATS", "BulkBands",
           "SpectralMap", "FieldMaps"]

#: The format modules and names above, imported on first use (PEP 562): a command that writes no
#: result file (``slabmodes slab``, which only needs :mod:`._atomic`) does not import the VTK writers.
_EXPORTS = {"BulkBands": "_kinds", "FieldMaps": "_kinds", "SpectralMap": "_kinds",
            "slab_from_metadata": "_records", "ModeShape": "_shape", "mode_shape": "_shape", "select_mode": "_shape"}
#: Result-file suffix -> name of its module (``RESULT_FORMATS`` maps to the modules themselves).
_RESULT_SUFFIXES = {".npz": "npz", ".h5": "hdf5", ".hdf5": "hdf5"}


def _format(path):
    suffix = Path(path).suffix.lower()
    if suffix not in _RESULT_SUFFIXES:
        raise ParameterError(f"result file name must end in {', '.join(_RESULT_SUFFIXES)}, got {str(path)!r}")
    return importlib.import_module(f".{_RESULT_SUFFIXES[suffix]}", __name__)


def save_result(path, result, *, slab=None, overwrite: bool = True) -> Path:
    """Save a result (Bands, Modes, BulkBands, SpectralMap, FieldMaps) as NPZ or HDF5, chosen by the suffix."""
    return _format(path).write(path, result, slab=slab, overwrite=overwrite)


def _read(path, verb):
    """Run a format's reader; a file that exists but cannot be parsed is named in one line."""
    from . import isomap

    # An iso-frequency map (`spectral --frequency`) has its own layout in an .npz.
    reader = getattr(isomap if isomap.holds_isomap(path) else _format(path), verb)
    try:
        return reader(path)
    except (FileNotFoundError, IsADirectoryError, PermissionError):
        raise
    except ParameterError as exc:  # a defect the record checks found: said with the file it is in
        if str(path) in str(exc):
            raise
        raise ParameterError(f"{str(path)!r}: {exc}") from exc
    except Exception as exc:  # corrupt archives raise anything from zipfile, numpy, json or h5py
        raise ParameterError(f"{str(path)!r} is not a readable slabmodes result file "
                             f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from exc


def load_result(path):
    """Load the result of a file (NPZ or HDF5): Bands, Modes, BulkBands, SpectralMap, FieldMaps, Sweep,
    TransientResult, or an IsoFrequencyMap (``.npz`` of ``slabmodes spectral --frequency``).

    Raises
    ------
    ParameterError
        The file is not a slabmodes result, or its arrays disagree with each other (named in one line).
    """
    return _read(path, "read")


def result_metadata(path) -> dict:
    """Metadata of a result file: parameters, slab, window, backend, versions, units."""
    return _read(path, "read_metadata")


#: Names that moved to :mod:`slabmodes.plots`, still reachable here for code written against the old
#: paths (looked up lazily: the plots import this package, so an eager import would be a circle).
_MOVED_TO_PLOTS = ("bandplot", "render", "result_figure")


def __getattr__(name):
    if name in _MOVED_TO_PLOTS:
        from .. import plots

        return getattr(plots, name)
    if name == "RESULT_FORMATS":
        value = {suffix: importlib.import_module(f".{module}", __name__) for suffix, module in _RESULT_SUFFIXES.items()}
    elif name in ("vtu", "pvd", "npz", "hdf5", "isomap"):
        value = importlib.import_module(f".{name}", __name__)
    else:  # the names of _EXPORTS, another module not imported yet, or AttributeError
        return lazy_attribute(__name__, __path__, _EXPORTS, globals(), name)
    globals()[name] = value  # looked up once
    return value

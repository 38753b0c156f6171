"""Slab bands over many k∥: a flat, ragged record of every mode found."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .._validate import choice, finite_array, integer, window as check_window
from ..lattice.paths import KPath
from ..units import KHZ
from ._batch import solve_records
from ._interface import BACKENDS, DEFAULT_BACKEND

__all__ = ["Bands", "solve_path"]


@dataclass(frozen=True)
class Bands:
    """Modes of one slab at a sequence of k∥ (a path or a grid).

    Windows hold different numbers of modes at different k∥, so modes are
    stored flat with the index of their k-point.

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(n_k, 2)
    k_index : ndarray, shape=(n_modes,), int
        Which k-point each mode belongs to; non-decreasing.
    frequencies_hz : ndarray, shape=(n_modes,)
        Ascending within each k-point.
    certified_counts : ndarray, shape=(n_k,), int
        Modes the window holds at each k-point (inertia or exact count).
    residuals : ndarray, shape=(n_modes,) or None
    weight_top, weight_bottom : ndarray, shape=(n_modes,) or None
        Kinetic-energy share in the top / bottom ``surface_layers`` layers.
    layers, top, bottom : int, str, str
        The slab.
    model : dict
        :meth:`GranularModel.to_dict` of the model.
    window_hz : tuple or None
    backend : str
    surface_layers : int
    path : KPath or None
        Distances and labels when the k-points form a path.
    extra : dict of str to ndarray
        Further per-mode arrays (shape (n_modes,)) such as a classification.
    surface : str
        The slab's cut, ``"001"``, ``"110"`` or ``"111"`` (k∥ in its surface frame).
    """
    k_pi_over_a: NDArray[np.float64]
    k_index: NDArray[np.int64]
    frequencies_hz: NDArray[np.float64]
    certified_counts: NDArray[np.int64]
    residuals: NDArray[np.float64] | None
    weight_top: NDArray[np.float64] | None
    weight_bottom: NDArray[np.float64] | None
    layers: int
    top: str
    bottom: str
    model: dict
    window_hz: tuple | None
    backend: str
    surface_layers: int = 4
    path: KPath | None = None
    extra: dict = field(default_factory=dict)
    surface: str = "001"

    @property
    def frequencies_khz(self) -> NDArray[np.float64]:
        return self.frequencies_hz / KHZ

    @property
    def n_k(self) -> int:
        return len(self.k_pi_over_a)

    def at(self, i: int) -> NDArray[np.float64]:
        """Frequencies (Hz) at k-point ``i``."""
        return self.frequencies_hz[self.k_index == i]

    @classmethod
    def from_records(cls, slab, records, *, surface_layers: int = 4, path: KPath | None = None,
                     window_hz=None, backend: str = DEFAULT_BACKEND) -> "Bands":
        """Collect per-k records of a batch (:class:`slabmodes.solvers._batch.KRecord`, in k order)."""
        modes = [r.modes for r in records]
        k = np.array([m.k_pi_over_a for m in modes], dtype=float).reshape(-1, 2)
        k_index = np.concatenate([np.full(len(m), i) for i, m in enumerate(modes)] or [np.zeros(0, int)]).astype(np.int64)
        freqs = np.concatenate([m.frequencies_hz for m in modes] or [np.zeros(0)])
        counts = np.array([m.certified_count if m.certified_count is not None else len(m) for m in modes], dtype=np.int64)
        res = wt = wb = None
        if records and all(r.weight_top is not None for r in records):
            res = np.concatenate([m.residuals for m in modes])
            wt = np.concatenate([r.weight_top for r in records])
            wb = np.concatenate([r.weight_bottom for r in records])
        d = slab.description
        return cls(k_pi_over_a=k, k_index=k_index, frequencies_hz=freqs, certified_counts=counts, residuals=res,
                   weight_top=wt, weight_bottom=wb, layers=d.layers, top=d.top, bottom=d.bottom,
                   model=d.model.to_dict(), window_hz=window_hz, backend=backend,
                   surface_layers=surface_layers, path=path, surface=getattr(d, "surface", "001"))


def solve_path(slab, k_points, window_khz=None, *, weights: bool = True, surface_layers: int = 4,
               backend: str = "auto", progress: bool = False, on_result=None, comm="auto", **options) -> Bands:
    """Solve a finalized slab at every k∥ of a path or list.

    Parameters
    ----------
    slab : FinalizedSlab
    k_points : KPath or array_like, shape=(n_k, 2)
        k∥ in pi/a.
    window_khz : (float, float) or None
    weights : bool
        Compute eigenvectors to report surface weights (and residuals); without
        them only frequencies are computed.
    surface_layers : int
    backend : str
    progress : bool
        Draw a progress bar on stderr.
    on_result : callable, optional
        ``on_result(record)`` with a :class:`slabmodes.solvers._batch.KRecord` as soon as each k-point is
        done (streaming: an interrupted batch keeps what it finished).
    comm : "auto", None or mpi4py communicator
        Split the k-points over MPI ranks; ``"auto"`` does so only under ``mpiexec`` with several
        ranks.  Every rank gets the full result, in k order, equal to the serial one.
    **options
        Passed to the backend (solver objects are built once and reused at every k∥).

    Returns
    -------
    Bands
    """
    path = k_points if isinstance(k_points, KPath) else None
    k = finite_array("k-points", path.k_pi_over_a if path else k_points, (2,))
    k = np.atleast_2d(k)
    surface_layers = integer("surface_layers", surface_layers, minimum=1)
    window_khz = check_window("window", window_khz)
    choice("backend", backend, tuple(BACKENDS))
    records = solve_records(slab, k, window_khz, vectors=weights, backend=backend,
                            surface_layers=surface_layers, progress=progress, on_result=on_result, comm=comm,
                            **options)
    window_hz = None if window_khz is None else (window_khz[0] * KHZ, window_khz[1] * KHZ)
    return Bands.from_records(slab, records, surface_layers=surface_layers, path=path, window_hz=window_hz,
                              backend=backend)

"""Iso-frequency surface maps: A(k∥, f) at one frequency over the whole surface zone (docs/model.md §10.7).

Two maps of the same quantity, the kinetic energy a surface holds at one
frequency, resolved over k∥:

* :func:`spectral_map` — the surface spectral function of the semi-infinite
  crystal (:func:`.greens.spectral_function`: trace over the outermost layer,
  Lorentzian broadening ``eta``) on an ``n x n`` grid covering the surface zone,
  all k∥ batched through one vectorised decimation (chunks of
  :data:`CHUNK_K` points bound the memory);
* :func:`slab_map` — the same from an N-layer slab: every slab mode inside a
  projected gap adds its surface weight (energy share in the outer
  ``surface_layers`` layers of the chosen side) times a Lorentzian of width eta
  at ``f - f0``, so in-gap surface states light up and bulk modes do not
  (the slabs' Bloch matrices are batched over k∥ and diagonalised densely).

Drumhead states fill the region of the zone bounded by the projection of a bulk
nodal ring; :func:`projected_rings` projects the rings of
:mod:`slabmodes.analysis.nodal` near the frequency along the normal into the
surface frame (``k∥ = (k.x, k.y)``) and folds them into the first surface zone,
so that they can be drawn over the maps (:mod:`slabmodes.plots.isomap`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, integer, real_number
from ..errors import ParameterError
from ..lattice.cuts import surface_cut

__all__ = ["IsoFrequencyMap", "ISOMAP_KINDS", "CHUNK_K", "zone_grid", "projected_rings", "spectral_map", "slab_map"]

ISOMAP_KINDS = ("green", "slab")

#: k∥ points per batch of the decimation (a few MB per batch even for the 12x12 (110) blocks).
CHUNK_K = 2048

#: Slab Bloch matrices per batch of the dense diagonalisation.
CHUNK_SLAB = 256


@dataclass(frozen=True, eq=False)
class IsoFrequencyMap:
    """A map over the surface zone at one frequency.

    Attributes
    ----------
    kind : str
        ``"green"`` (semi-infinite spectral function) or ``"slab"`` (in-gap slab modes).
    surface : str
    frequency_hz : float
    broadening_hz : float
        Lorentzian half-width eta.
    termination : str
        Termination of the mapped surface.
    side : str
        ``"top"`` or ``"bottom"``.
    kx_pi_over_a, ky_pi_over_a : ndarray, shape=(n,)
        Grid axes; the grid covers the bounding box of the first zone.
    values_per_hz : ndarray, shape=(n, n), float64
        ``[i, j]`` at ``(kx[i], ky[j])``, 1/Hz, non-negative.
    zone_corners_pi_over_a : ndarray, shape=(m, 2)
        The first surface zone (counter-clockwise polygon).
    points : dict of str to ndarray (2,)
        The named points of the zone.
    rings : tuple of ndarray, each shape=(n_i, 2)
        Projected nodal-ring polylines, folded into the zone (may be empty).
    ring_frequency_khz : tuple of (float, float)
        Frequency range of the ring of each polyline.
    layers : int or None
        Slab thickness for ``kind="slab"``.
    elapsed_s : float
        Wall time of the map itself (rings excluded).
    """

    kind: str
    surface: str
    frequency_hz: float
    broadening_hz: float
    termination: str
    side: str
    kx_pi_over_a: NDArray[np.float64]
    ky_pi_over_a: NDArray[np.float64]
    values_per_hz: NDArray[np.float64]
    zone_corners_pi_over_a: NDArray[np.float64]
    points: dict
    rings: tuple = ()
    ring_frequency_khz: tuple = ()
    layers: int | None = None
    elapsed_s: float = 0.0

    def value_at(self, k_pi_over_a: ArrayLike) -> float:
        """The map at the grid point nearest ``k_pi_over_a`` (shape=(2,))."""
        k = np.asarray(k_pi_over_a, dtype=float)
        i = int(np.argmin(np.abs(self.kx_pi_over_a - k[0])))
        j = int(np.argmin(np.abs(self.ky_pi_over_a - k[1])))
        return float(self.values_per_hz[i, j])


def zone_grid(surface, n: int) -> tuple[NDArray, NDArray, NDArray]:
    """Axes and points of the ``n x n`` grid of :func:`slabmodes.lattice.surface.surface_grid` (the zone's bounding box).

    Returns
    -------
    kx, ky : ndarray, shape=(n,)
    k : ndarray, shape=(n*n, 2)
        ``k[i * n + j] = (kx[i], ky[j])``.
    """
    from ..lattice.surface import surface_grid

    n = integer("grid", n, minimum=2)
    k = surface_grid(n, surface=surface_cut(surface).name)
    return k[::n, 0].copy(), k[:n, 1].copy(), k


def _check(frequency_hz, broadening_hz, termination, side):
    from ..assembly import TERMINATIONS
    from .greens import SIDES

    f0 = real_number("frequency_hz", frequency_hz, positive=True)
    eta = real_number("broadening_hz", broadening_hz, positive=True)
    choice("termination", termination, TERMINATIONS)
    choice("side", side, SIDES)
    return f0, eta


def _base(kind, surface, f0, eta, termination, side, kx, ky, values, layers, elapsed) -> IsoFrequencyMap:
    from ..lattice.surface import surface_points, surface_zone_corners

    cut = surface_cut(surface)
    return IsoFrequencyMap(kind=kind, surface=cut.name, frequency_hz=f0, broadening_hz=eta, termination=termination,
                           side=side, kx_pi_over_a=kx, ky_pi_over_a=ky, values_per_hz=values,
                           zone_corners_pi_over_a=surface_zone_corners(cut.name),
                           points={name: np.array(p) for name, p in surface_points(cut.name).items()}, layers=layers,
                           elapsed_s=elapsed)


def spectral_map(model, surface, frequency_hz: float, n_grid: int, termination: str = "free", *,
                 side: str = "top", broadening_hz: float = 100.0) -> IsoFrequencyMap:
    """The semi-infinite surface spectral function at one frequency over the whole zone.

    Parameters
    ----------
    model : GranularModel
    surface : {"001", "110", "111"}
    frequency_hz : float
        Positive.
    n_grid : int
        Points per axis (>= 2); the grid covers the bounding box of the first zone.
    termination : {"free", "wall", "fixed"}
    side : {"top", "bottom"}
    broadening_hz : float
        Lorentzian half-width eta (default 100 Hz), > 0.

    Returns
    -------
    IsoFrequencyMap
        ``values_per_hz`` = A(k∥, f0) in 1/Hz (:func:`.greens.spectral_function`).
    """
    from .greens import spectral_function

    f0, eta = _check(frequency_hz, broadening_hz, termination, side)
    kx, ky, k = zone_grid(surface, n_grid)
    start = time.perf_counter()
    values = np.concatenate([spectral_function(model, k[i:i + CHUNK_K], [f0], termination, side=side,
                                               broadening_hz=eta, surface=surface)[:, 0]
                             for i in range(0, len(k), CHUNK_K)])
    elapsed = time.perf_counter() - start
    return _base("green", surface, f0, eta, termination, side, kx, ky,
                 np.maximum(values, 0.0).reshape(len(kx), len(ky)), None, elapsed)


def _slab_bloch_stack(fslab, k: NDArray) -> NDArray[np.complex128]:
    """Dense mass-scaled physical-gauge ``H(k∥)`` of a slab for a batch of k∥, shape=(n_k, 6N, 6N)."""
    K = np.stack([Kd.toarray() for Kd in fslab.offset_matrices(gauge="physical")])  # (n_off, 6N, 6N)
    s = 1.0 / np.sqrt(fslab.mass_diagonal)
    K = K * (s[None, :, None] * s[None, None, :])
    phase = np.exp(1j * np.pi * k @ fslab.offsets_a.T)  # (n_k, n_off)
    return np.einsum("kd,dij->kij", phase, K)


def slab_map(model, surface, frequency_hz: float, n_grid: int, layers: int, termination: str = "free", *,
             side: str = "top", broadening_hz: float = 100.0, surface_layers: int = 4) -> IsoFrequencyMap:
    """The slab-mode version of :func:`spectral_map`: surface weight of the in-gap modes over the zone.

    At every k∥ of the grid the N-layer slab (``termination`` on both sides) is solved
    densely; each mode inside a projected gap of :func:`.projected.projected_band_ranges`
    (grid-sampled band ranges) adds ``w (eta/pi) / ((f - f0)^2 + eta^2)``, w its kinetic-energy
    share in the outer ``surface_layers`` layers of ``side``.

    Parameters
    ----------
    layers : int
        Slab thickness N (>= 2 surface regions apart: ``layers >= 2 * surface_layers``).
    surface_layers : int
        Layers counted as the surface (default 4).
    Others as :func:`spectral_map`.

    Returns
    -------
    IsoFrequencyMap
        ``values_per_hz`` in 1/Hz (the same units and normalisation as the Green's-function map).
    """
    from ..assembly import Slab
    from ..units import omega2_to_hz
    from .projected import projected_band_ranges

    f0, eta = _check(frequency_hz, broadening_hz, termination, side)
    layers = integer("layers", layers, minimum=2)
    surface_layers = integer("surface_layers", surface_layers, minimum=1)
    if 2 * surface_layers > layers:
        raise ParameterError(f"surface_layers={surface_layers} is more than half of layers={layers}")
    kx, ky, k = zone_grid(surface, n_grid)
    start = time.perf_counter()
    fslab = Slab(layers, termination, termination, model=model, surface=surface_cut(surface).name).finalized()
    near = np.arange(6 * layers) // 6
    outer = near >= layers - surface_layers if side == "top" else near < surface_layers
    values = np.zeros(len(k))
    for i in range(0, len(k), CHUNK_SLAB):
        kk = k[i:i + CHUNK_SLAB]
        lam, y = np.linalg.eigh(_slab_bloch_stack(fslab, kk))
        f = omega2_to_hz(lam)  # (n_k, 6N)
        # kinetic energy of DOF d is m_d |q_d|^2 = |y_d|^2 for the orthonormal y of H = M^-1/2 K M^-1/2
        share = np.einsum("d,kdm->km", outer.astype(float), np.abs(y) ** 2)
        lo, hi = projected_band_ranges(model, kk, n_kz=128, surface=surface, refine=False)  # (n_k, 6), a map: sampled
        on_band = np.any((f[:, :, None] >= lo[:, None, :]) & (f[:, :, None] <= hi[:, None, :]), axis=2)
        lorentz = (eta / np.pi) / ((f - f0) ** 2 + eta ** 2)
        values[i:i + CHUNK_SLAB] = np.sum(np.where(on_band, 0.0, share * lorentz), axis=1)
    elapsed = time.perf_counter() - start
    return _base("slab", surface, f0, eta, termination, side, kx, ky, values.reshape(len(kx), len(ky)), layers,
                 elapsed)


def projected_rings(model, surface, frequency_hz: float, *, window_khz: float = 10.0,
                    spacing: float = 0.1, kinds=("line",)) -> tuple[tuple, tuple]:
    """Bulk nodal rings within ``window_khz`` of the frequency, projected into the surface zone.

    Every ring of :func:`slabmodes.analysis.nodal.find_nodal_rings` (mirror planes, off-plane
    lines and (111)-face sections; search ``spacing`` pi/a) of one of ``kinds`` whose frequency
    range comes within ``window_khz`` of ``frequency_hz``, with all its copies in the bulk zone,
    is projected along the cut's normal, ``k∥ = (k.x, k.y)``, and folded into the first surface
    zone; a polyline is split where the fold jumps.  The default kinds are the isolated nodal
    lines only (Berry phase pi, the ones a drumhead state is bounded by): the sections of nodal
    sheets (``"sheet section"``, ``"mixed"``, docs/model.md §9) are degeneracies over whole
    surfaces, not rings, and would cover the map.

    Returns
    -------
    rings : tuple of ndarray, each shape=(n_i, 2)
    ring_frequency_khz : tuple of (float, float)
        The frequency range of the ring each polyline comes from.
    """
    from ..lattice.surface import fold_to_surface_zone
    from .nodal import find_nodal_rings, ring_copies

    f_khz = real_number("frequency_hz", frequency_hz, positive=True) / 1e3
    w = real_number("window_khz", window_khz, positive=True)
    cut = surface_cut(surface)
    report = find_nodal_rings(model, (max(f_khz - w, 1.0), f_khz + w), spacing=spacing, census=False)
    frame = np.asarray(cut.frame)[:2]  # rows x, y in cubic coordinates
    jump = 0.5 * np.min(np.linalg.norm(cut.reciprocal_pi_over_a, axis=1))
    lines, ranges = [], []
    for ring in report.rings:
        lo, hi = ring.frequency_range_khz
        if hi < f_khz - w or lo > f_khz + w or ring.kind not in kinds:
            continue
        for copy in ring_copies(ring):
            pts = np.asarray(copy.k_pi_over_a)
            if ring.closed:
                pts = np.vstack([pts, pts[:1]])
            folded = fold_to_surface_zone(pts @ frame.T, cut.name)
            breaks = np.flatnonzero(np.linalg.norm(np.diff(folded, axis=0), axis=1) > jump) + 1
            for piece in np.split(folded, breaks):
                if len(piece) > 1:
                    lines.append(piece)
                    ranges.append((float(lo), float(hi)))
    return tuple(lines), tuple(ranges)

"""Bulk, trivial surface or topological surface: a classification of slab modes with its evidence.

A mode is

* ``"bulk"`` unless it is surface-localized: its own side (after the cluster
  rotation of :mod:`.cluster`) holds at least ``surface_weight`` of its kinetic
  energy in ``surface_layers`` layers and its decay length is at most
  ``max_decay_fraction`` of the slab;
* ``"topological"`` if it is surface-localized, lies inside a projected bulk gap
  (:mod:`.projected`) and the band group below that gap has Zak phase pi measured
  from the termination plane (:mod:`.zak`); with ``require_persistence`` it must
  also find a surface state in the same gap for every termination (free, wall,
  fixed), counted exactly by the semi-infinite Green's function (:mod:`.greens`);
* ``"trivial"`` otherwise (surface-localized but outside a gap, or in a gap whose
  group has Zak phase 0).

Persistence is reported as evidence by default and not required, because in
this model the drumhead state at k_x = 1.9 pi/a leaves the gap for the fixed
termination (it becomes a resonance inside the upper band; see
``scripts/settle_fixed_claim.py``).  All thresholds live in :class:`Thresholds`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array, integer, real_number
from ..errors import ParameterError
from .cluster import separate_surfaces
from .localization import Localization, localization_metrics
from .projected import ProjectedBands, projected_bands
from .zak import ZakPhases, zak_phases

__all__ = ["MODE_CLASSES", "Thresholds", "Classification", "classify_modes", "surface_states_by_termination"]

MODE_CLASSES = ("bulk", "trivial", "topological")


@dataclass(frozen=True)
class Thresholds:
    """Every knob of :func:`classify_modes`, with the defaults used throughout.

    Attributes
    ----------
    surface_layers : int
        Layers counted as surface on each side (default 4).
    surface_weight : float
        Kinetic-energy share in those layers that makes a mode surface-localized (default 0.5;
        the paper's states at 72 and 141 kHz carry > 0.99, bulk modes of a 60-layer slab < 0.5).
    max_decay_fraction : float
        Largest decay length, as a fraction of the layer count, of a localized mode (default 0.25).
    cluster_rtol : float
        Relative frequency tolerance of a degenerate cluster (default 1e-8).
    require_persistence : bool
        Also require an in-gap surface state for all three terminations (default False).
    """

    surface_layers: int = 4
    surface_weight: float = 0.5
    max_decay_fraction: float = 0.25
    cluster_rtol: float = 1e-8
    require_persistence: bool = False

    def __post_init__(self):
        integer("surface_layers", self.surface_layers, minimum=1)
        w = real_number("surface_weight", self.surface_weight, positive=True)
        if w > 1:
            raise ParameterError(f"surface_weight must be in (0, 1], got {w!r}")
        real_number("max_decay_fraction", self.max_decay_fraction, positive=True)
        real_number("cluster_rtol", self.cluster_rtol, nonnegative=True)


@dataclass(frozen=True)
class Classification:
    """Per-mode class and its evidence (all arrays shape=(n_modes,), in the order of the input).

    Attributes
    ----------
    mode_class : ndarray of str
        ``"bulk"``, ``"trivial"`` or ``"topological"``.
    side : ndarray of str
        ``"top"``, ``"bottom"`` or ``"none"``.
    frequencies_hz : ndarray
        Rayleigh-quotient frequencies after the cluster rotation (equal to the input to
        within ``cluster_rtol``).
    vectors : ndarray, shape=(6N, n_modes)
        The rotated modes.
    localization : Localization
        Profiles, weights, decay lengths, translation/rotation shares, IPR of the rotated modes.
    in_gap : ndarray of bool
    gap_index : ndarray of int
        Index into ``projected.gaps``, -1 on a bulk band.
    zak_phase_pi : ndarray of object
        Zak phase (0.0 / 1.0, units of pi) of the band group below the mode's gap; None
        outside gaps or where undefined.
    persistence : dict or None
        ``{termination: {gap_index: surface-state frequencies (Hz)}}`` of a semi-infinite
        crystal (Green's function poles), for the gaps that hold localized modes.
    projected : ProjectedBands
    zak : ZakPhases
    thresholds : Thresholds
    """

    mode_class: NDArray
    side: NDArray
    frequencies_hz: NDArray[np.float64]
    vectors: NDArray[np.complex128]
    localization: Localization
    in_gap: NDArray[np.bool_]
    gap_index: NDArray[np.int64]
    zak_phase_pi: NDArray
    persistence: dict | None
    projected: ProjectedBands
    zak: ZakPhases
    thresholds: Thresholds = field(default_factory=Thresholds)

    @property
    def decay_length_layers(self) -> NDArray[np.float64]:
        return self.localization.decay_length_layers

    def records(self) -> list[dict]:
        """JSON-ready per-mode evidence (inf decay lengths become None)."""
        loc = self.localization
        out = []
        for i in range(len(self.mode_class)):
            xi = loc.decay_length_layers[i]
            g = int(self.gap_index[i])
            # Terminations whose semi-infinite surface has a state in this mode's gap (evidence of
            # robustness), for localized in-gap modes when persistence was computed.
            persists = None
            if self.persistence is not None and self.side[i] != "none" and g >= 0:
                persists = [t for t, by_gap in self.persistence.items() if len(by_gap.get(g, ())) > 0]
            out.append({"class": str(self.mode_class[i]), "side": str(self.side[i]),
                        "decay_length_layers": float(xi) if np.isfinite(xi) else None,
                        "decay_length_m": float(loc.decay_length_m[i]) if np.isfinite(xi) else None,
                        "in_gap": bool(self.in_gap[i]),
                        "zak_phase": self.zak_phase_pi[i], "gap_terminations": persists,
                        "weight_top": float(loc.weight_top[i]), "weight_bottom": float(loc.weight_bottom[i]),
                        "translation_share": float(loc.translation_share[i]),
                        "inverse_participation": float(loc.inverse_participation[i])})
        return out


def surface_states_by_termination(model, k_pi_over_a: ArrayLike, gaps, *, side: str = "top") -> dict:
    """Surface-state frequencies (Hz) in each gap for every termination, by the Green's function.

    Parameters
    ----------
    gaps : sequence of ProjectedGap
    side : {"top", "bottom"}

    Returns
    -------
    dict
        ``{termination: [ndarray of frequencies per gap]}``.
    """
    from ..assembly import TERMINATIONS
    from .greens import surface_state_frequencies

    bounded = [(g.lower_hz, g.upper_hz if np.isfinite(g.upper_hz) else 2.0 * g.lower_hz) for g in gaps]
    return {t: [f for _, _, f in surface_state_frequencies(model, k_pi_over_a, t, side=side, gaps_hz=bounded)]
            for t in TERMINATIONS}


def classify_modes(slab, k_pi_over_a: ArrayLike, frequencies_hz: ArrayLike, vectors: NDArray, *,
                   thresholds: Thresholds | None = None, persistence: bool = True,
                   projected: ProjectedBands | None = None, zak: ZakPhases | None = None) -> Classification:
    """Classify the modes of a slab at one k∥ (module docstring for the rules).

    Parameters
    ----------
    slab : FinalizedSlab
    k_pi_over_a : array_like, shape=(2,)
    frequencies_hz : array_like, shape=(n_modes,)
        Ascending (as :func:`slabmodes.solvers.solve` returns them).
    vectors : ndarray, shape=(6N, n_modes)
        M-orthonormal physical-gauge eigenvectors.
    thresholds : Thresholds or None
        Default ``Thresholds()``.
    persistence : bool
        Count the surface states of every termination in the gaps that hold modes (default True;
        about 0.1 s per gap and termination).
    projected, zak : optional
        Precomputed :func:`projected_bands` / :func:`zak_phases` at this k∥.

    Returns
    -------
    Classification
    """
    th = Thresholds() if thresholds is None else thresholds
    if not isinstance(th, Thresholds):
        raise ParameterError(f"thresholds must be a Thresholds, got {th!r}")
    k = finite_array("k∥", k_pi_over_a, (2,))
    f, q, _ = separate_surfaces(slab, frequencies_hz, vectors, th.cluster_rtol)
    loc = localization_metrics(slab, q, surface_layers=th.surface_layers, surface_weight=th.surface_weight)
    pb = projected_bands(slab.model, k) if projected is None else projected
    zk = zak_phases(slab.model, k) if zak is None else zak
    gap = pb.gap_index(f)
    in_gap = gap >= 0
    zak_of_mode = np.array([zk.below(pb.gaps[g].bands_below) if g >= 0 else None for g in gap], dtype=object)
    localized = (loc.side != "none") & (loc.decay_length_layers <= th.max_decay_fraction * slab.n_layers)
    side = np.where(localized, loc.side, "none")

    evidence = None
    persists = np.ones(f.size, bool)
    if persistence or th.require_persistence:
        used = sorted(set(int(g) for g in gap[localized & in_gap]))
        # One side suffices: the top and bottom surfaces of a termination are mirror images with
        # the same surface states (tests/test_greens.py).
        states = surface_states_by_termination(slab.model, k, [pb.gaps[g] for g in used], side="top")
        evidence = {t: {g: states[t][i] for i, g in enumerate(used)} for t in states}
        for i in np.flatnonzero(localized & in_gap):
            persists[i] = all(len(evidence[t][int(gap[i])]) > 0 for t in evidence)
    topo = localized & in_gap & np.array([z == 1.0 for z in zak_of_mode], bool)
    if th.require_persistence:
        topo &= persists
    mode_class = np.where(topo, "topological", np.where(localized, "trivial", "bulk"))
    return Classification(mode_class=mode_class, side=side, frequencies_hz=f, vectors=q, localization=loc,
                          in_gap=in_gap, gap_index=gap, zak_phase_pi=zak_of_mode, persistence=evidence,
                          projected=pb, zak=zk, thresholds=th)

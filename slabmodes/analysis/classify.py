"""Bulk, surface (trivial or topological) or thickness-limited: a classification of slab modes from its evidence.

The rule (docs/model.md §10.5), applied after the cluster rotation of :mod:`.cluster`:

* a mode is a **surface state** when it lies in a gap of the projected bulk that is
  open to it -- a gap of the full projection (:mod:`.projected`), or on a mirror
  line of the cut a gap of its own mirror sector's projection (:mod:`.sectors`,
  docs/model.md §8) -- and its profile decays into the slab: the decay length
  fitted to its layer-energy profile from the side of its heavier half, plus twice
  the fit's standard error, is at most ``max_decay_fraction`` of the layer count.
  Its side, decay length (with the error) and depth (the layers from its side that
  hold 99 % of its energy) are reported however deep it is.  It is
  ``"topological"`` if the band group below its gap has Zak phase pi measured from
  the termination plane (:mod:`.zak`; for a state outside every full gap, inside
  its own sector's gap, the sector's group decides), else ``"trivial"``; with
  ``require_persistence`` it must also find a surface state in the same gap for
  every termination (free, wall, fixed), counted exactly by the semi-infinite
  Green's function (:mod:`.greens`).  Two modes closer than ``pair_rtol`` that
  rotate into one decaying top and one decaying bottom state (the bonding and
  antibonding combinations of a thin slab) are a hybridised surface pair, side
  ``"both"``;
* it is ``"thickness_limited"`` when it lies in such a gap but does not decay within
  the slab: the slab is too thin to hold it.  The evidence says how many layers
  it needs (``layers_needed``: the slowest evanescent bulk channel of its sector at
  the nearest pole of the semi-infinite crystal with that side's termination, when
  the poles were computed, else at its own frequency,
  :func:`.greens.evanescent_decay_lengths`, divided by ``max_decay_fraction``);
* it is ``"bulk"`` inside the continuum of its sector (of the full projection off
  mirror lines).  A bulk mode whose energy nevertheless sits at one surface (at
  least ``surface_weight`` in ``surface_layers`` layers, and short-ranged or
  empty far from it: ``far_share``) is reported with that side and binding
  ``"resonance"``: it leaks into the continuum, only a finite slab holds it.

Every mode says how it is bound (``binding``): ``"bound"`` inside a gap of the full
projection, ``"bound_in_continuum"`` inside a gap of its own sector but in the other
sector's continuum (a symmetry-protected bound state in the continuum: the mirror
forbids the leak), ``"resonance"`` as above, None for the other bulk modes.  And
every label carries the evidence it rests on (:meth:`Classification.evidence`:
which rule, the gap, the fitted decay length and its error against the bound, the
depth, the evanescent channel, the semi-infinite pole), as ``topology_evidence``
names the Zak phase the topological label rests on.

Persistence is reported as evidence by default and not required, because in
this model the drumhead state at k_x = 1.9 pi/a leaves the gap for the fixed
termination (see ``examples/settle_fixed_claim.py``).  All thresholds live in
:class:`Thresholds`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._blas import blas_threads
from .._validate import finite_array, integer, real_number
from ..errors import ParameterError, SlabmodesError
from ..assembly.energy import energy_sums
from .cluster import hermitian_eigh, rotate_clusters, weighted_gram
from .greens import evanescent_decay_lengths, searchable_gaps, surface_states_by_terminations
from .localization import Localization, localization_metrics
from .projected import ProjectedBands, projected_band_set, projected_bands, sector_projected_bands
from .sectors import SECTORS, mirror_line, mode_parity, mode_sectors
from .zak import ZakPhases, zak_phases

__all__ = ["MODE_CLASSES", "BINDINGS", "DEPTH_SHARE", "DECAY_ERROR_SIGMAS", "Thresholds", "Classification", "BulkEvidence", "bulk_evidence",
           "classify_modes",
           "surface_states_by_termination"]

MODE_CLASSES = ("bulk", "trivial", "topological", "thickness_limited")

#: Energy share that defines a surface state's depth: the layers from its side holding this much.
DEPTH_SHARE = 0.99
#: A surface state's fitted decay length plus this many standard errors must be within the bound.
DECAY_ERROR_SIGMAS = 2.0

#: How a mode is held at its surface (module docstring); None for bulk modes at no surface.
BINDINGS = ("bound", "bound_in_continuum", "resonance")


@dataclass(frozen=True)
class Thresholds:
    """Every knob of :func:`classify_modes`, with the defaults used throughout.

    Attributes
    ----------
    surface_layers : int
        Layers counted as surface on each side by the resonance test and the reported weights (default 4).
    surface_weight : float
        Kinetic-energy share in those layers that makes a mode in the continuum a resonance
        (default 0.5; the paper's states at 72 and 141 kHz carry > 0.99, bulk modes of a 60-layer slab < 0.5).
    max_decay_fraction : float
        Largest fitted decay length (plus twice its standard error), as a fraction of the layer count,
        of a surface state (default 0.25: the state then has e^-2 of its amplitude, e^-4 of its
        energy density, at a quarter of the slab, and its top/bottom splitting ~e^-N/xi is below
        e^-4 of the gap scale; a deeper in-gap mode is thickness-limited).
    cluster_rtol : float
        Relative frequency tolerance of a degenerate cluster (default 1e-8).
    require_persistence : bool
        Also require an in-gap surface state for all three terminations (default False).
    far_share : float
        A mode in the continuum with less than this share of its energy in the half of the slab
        away from its side is a resonance whatever its fitted decay length (default 1e-3: the 137.637
        kHz resonance of a 60-layer fixed/free slab at (2.123609, 0.616734) pi/a has 3e-3
        outside its 4 surface layers and ~1e-6 in the far half; a bulk mode has ~1/2).
    pair_rtol : float
        Relative splitting below which two modes of one sector can be a hybridised
        top/bottom surface pair (default 1e-3: the 140.95 kHz pair of a 10-layer slab is
        split by 7e-5, neighbouring bulk modes of thin slabs by more than 1e-2).
    """

    surface_layers: int = 4
    surface_weight: float = 0.5
    max_decay_fraction: float = 0.25
    cluster_rtol: float = 1e-8
    require_persistence: bool = False
    far_share: float = 1e-3
    pair_rtol: float = 1e-3

    def __post_init__(self):
        integer("surface_layers", self.surface_layers, minimum=1)
        w = real_number("surface_weight", self.surface_weight, positive=True)
        if w > 1:
            raise ParameterError(f"surface_weight must be in (0, 1], got {w!r}")
        real_number("max_decay_fraction", self.max_decay_fraction, positive=True)
        real_number("cluster_rtol", self.cluster_rtol, nonnegative=True)
        real_number("far_share", self.far_share, nonnegative=True)
        real_number("pair_rtol", self.pair_rtol, nonnegative=True)


@dataclass(frozen=True)
class Classification:
    """Per-mode class and its evidence (all arrays shape=(n_modes,), in the order of the input).

    Attributes
    ----------
    mode_class : ndarray of str
        ``"bulk"``, ``"trivial"``, ``"topological"`` or ``"thickness_limited"`` (module docstring).
    side : ndarray of str
        ``"top"``, ``"bottom"``, ``"both"`` (a hybridised surface pair) or ``"none"``: the side of
        a surface state, a thickness-limited mode or a resonance.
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
        crystal (Green's function poles), for the gaps that hold localized modes; for bound
        states in the continuum also ``{(sector, sector gap index): frequencies}`` of that
        sector's chain.
    projected : ProjectedBands
    zak : ZakPhases
    thresholds : Thresholds
    mirror : str or None
        The mirror that fixes k∥ (:func:`.sectors.mirror_line`), None off mirror lines.
    parity : ndarray of float
        ``<q, P q>_M`` of every mode (+-1 to rounding), NaN off mirror lines.
    sector : ndarray of object
        ``"even"`` / ``"odd"``, None off mirror lines.
    in_sector_gap : ndarray of object
        Inside a gap of the projection of the mode's own sector (None off mirror lines).
    sector_zak_phase_pi : ndarray of object
        Zak phase of the mode's sector's bands below that gap (None where undefined).
    binding : ndarray of object
        ``"bound"``, ``"bound_in_continuum"`` for modes in a gap open to them, ``"resonance"`` for
        a bulk mode held at a surface, else None.
    sector_projected : dict or None
        ``{"even": ProjectedBands, "odd": ProjectedBands}`` on mirror lines.
    rule : ndarray of str
        The rule each label follows (:meth:`evidence`).
    depth_layers : ndarray of int
        Layers from the mode's side (or heavier half) holding :data:`DEPTH_SHARE` of its energy.
    channel_decay_layers : ndarray of float
        Slowest evanescent bulk channel of the mode's sector at its frequency (layers), for modes
        in a gap open to them (for a thickness-limited mode with a known pole, at the pole); NaN elsewhere.
    pole_hz : ndarray of float
        Nearest surface pole of the semi-infinite crystal with the termination of the mode's side,
        in the mode's gap (from ``persistence``); NaN where not computed or none.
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
    mirror: str | None = None
    parity: NDArray | None = None
    sector: NDArray | None = None
    in_sector_gap: NDArray | None = None
    sector_zak_phase_pi: NDArray | None = None
    binding: NDArray | None = None
    sector_projected: dict | None = None
    rule: NDArray | None = None
    depth_layers: NDArray | None = None
    channel_decay_layers: NDArray | None = None
    pole_hz: NDArray | None = None

    @property
    def decay_length_layers(self) -> NDArray[np.float64]:
        return self.localization.decay_length_layers

    def topology_evidence(self, i: int) -> str | None:
        """Which Zak phase the class of mode ``i`` rests on (docs/model.md §13), None for bulk modes.

        ``"full_gap"``: the mode lies in a gap of the full projection and that gap's band group
        decides (off mirror lines the only invariant there is); ``"full_gap_and_own_sector"``: on
        a mirror line its own sector's group has the same phase; ``"full_gap_not_own_sector"``:
        its own sector's phase differs (the odd 141.18 kHz state at (1.9, 0) pi/a: its sector's
        group has phase 0; it is exchanged with the even drumhead state by the symmetry that makes
        the two degenerate at X̄, and the termination-plane sector phases of two such partners differ
        by the parity of their band counts, 1 and 2); ``"own_sector"``: outside every full gap, inside
        its own sector's gap, its sector's group decides (a bound state in the continuum).
        """
        if self.mode_class[i] not in ("trivial", "topological"):
            return None
        if self.in_gap[i]:
            if self.sector is None or self.sector[i] is None or self.sector_zak_phase_pi[i] is None:
                return "full_gap"
            same = self.sector_zak_phase_pi[i] == self.zak_phase_pi[i]
            return "full_gap_and_own_sector" if same else "full_gap_not_own_sector"
        if self.in_sector_gap is not None and self.in_sector_gap[i]:
            return "own_sector"
        return None

    def evidence(self, i: int) -> dict:
        """What the label of mode ``i`` rests on (module docstring), JSON-ready.

        ``rule``: ``"in_gap_decays"`` / ``"in_sector_gap_decays"`` (surface state: in a gap of the
        full / own-sector projection, fitted decay length plus twice its error at most
        ``max_decay_layers``), ``"hybridised_pair"``, ``"in_gap_too_thin"`` /
        ``"in_sector_gap_too_thin"`` (thickness-limited), ``"continuum"`` (bulk),
        ``"continuum_resonance"`` (bulk, held at a surface).
        """
        loc, th = self.localization, self.thresholds
        n = loc.layer_energy.shape[1]

        def number(x):
            return float(x) if x is not None and np.isfinite(x) else None

        err = None if loc.decay_length_error_layers is None else number(loc.decay_length_error_layers[i])
        out = {"rule": str(self.rule[i]), "decay_length_layers": number(loc.decay_length_layers[i]),
               "decay_length_error_layers": err, "max_decay_layers": th.max_decay_fraction * n,
               "depth_layers": int(self.depth_layers[i]),
               "channel_decay_length_layers": number(self.channel_decay_layers[i]),
               "pole_khz": number(self.pole_hz[i] / 1e3)}
        if self.mode_class[i] == "thickness_limited":
            xi = self.channel_decay_layers[i]
            out["layers_needed"] = int(np.ceil(xi / th.max_decay_fraction)) if np.isfinite(xi) else None
        return out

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
            if self.sector_projected is not None and g < 0 and self.in_sector_gap[i]:
                g = (self.sector[i], int(self.sector_projected[self.sector[i]].gap_index(self.frequencies_hz[i])))
            if self.persistence is not None and self.binding[i] in ("bound", "bound_in_continuum") \
                    and g in self.persistence.get("free", {}):
                persists = [t for t, by_gap in self.persistence.items() if len(by_gap.get(g, ())) > 0]
            out.append({"class": str(self.mode_class[i]), "side": str(self.side[i]),
                        "decay_length_layers": float(xi) if np.isfinite(xi) else None,
                        "decay_length_m": float(loc.decay_length_m[i]) if np.isfinite(xi) else None,
                        "depth_layers": int(self.depth_layers[i]),
                        "in_gap": bool(self.in_gap[i]),
                        "sector": self.sector[i], "mirror": self.mirror,
                        "parity": None if self.mirror is None else float(self.parity[i]),
                        "in_sector_gap": None if self.in_sector_gap[i] is None else bool(self.in_sector_gap[i]),
                        "binding": self.binding[i],
                        "zak_phase": self.zak_phase_pi[i], "sector_zak_phase": self.sector_zak_phase_pi[i],
                        "topology_evidence": self.topology_evidence(i),
                        "evidence": self.evidence(i),
                        "gap_terminations": persists,
                        "weight_top": float(loc.weight_top[i]), "weight_bottom": float(loc.weight_bottom[i]),
                        "translation_share": float(loc.translation_share[i]),
                        "inverse_participation": float(loc.inverse_participation[i])})
        return out


def surface_states_by_termination(model, k_pi_over_a: ArrayLike, gaps, *, side: str = "top",
                                  surface="001") -> dict:
    """Surface-state frequencies (Hz) in each gap for every termination, by the Green's function.

    Parameters
    ----------
    gaps : sequence of ProjectedGap
    side : {"top", "bottom"}
    surface : {"001", "110", "111"}

    Returns
    -------
    dict
        ``{termination: [ndarray of frequencies per gap]}``.
    """
    found = surface_states_by_terminations(model, k_pi_over_a, side=side, gaps_hz=searchable_gaps(gaps),
                                           surface=surface)
    return {t: [f for _, _, f, _ in states] for t, states in found.items()}


@dataclass(frozen=True)
class BulkEvidence:
    """What the classification reads of the bulk at one k∥: it depends on the model, k∥ and the cut only.

    Attributes
    ----------
    projected : ProjectedBands
    zak : ZakPhases
    sector_projected, sector_zak : dict or None
        ``{"even": ..., "odd": ...}`` of the mirror sectors on a mirror line of the cut's zone, else None.
    """

    projected: ProjectedBands
    zak: ZakPhases
    sector_projected: dict | None = None
    sector_zak: dict | None = None


def bulk_evidence(model, k_pi_over_a: ArrayLike, surface="001") -> BulkEvidence:
    """The projected bulk bands and Zak phases at one k∥ (and per mirror sector on a mirror line).

    Independent of the slab: computed once, it serves the classification of every slab at this
    k∥ and cut (other thicknesses, other terminations) as :func:`classify_modes`'s ``bulk``.
    """
    from ..lattice.cuts import surface_cut

    k = finite_array("k∥", k_pi_over_a, (2,))
    cut = surface_cut(surface).name
    with blas_threads(1, scipy=False):
        if mirror_line(k, surface=cut) is None:
            return BulkEvidence(projected_bands(model, k, surface=cut), zak_phases(model, k, surface=cut))
        pb, *sectors = projected_band_set(model, k, (None, *SECTORS), surface=cut)  # one pass for all three
        sector_pb = dict(zip(SECTORS, sectors))
        return BulkEvidence(pb, zak_phases(model, k, surface=cut), sector_pb,
                            {s: zak_phases(model, k, sector=s, surface=cut) for s in sector_pb})


def classify_modes(slab, k_pi_over_a: ArrayLike, frequencies_hz: ArrayLike, vectors: NDArray, *,
                   thresholds: Thresholds | None = None, persistence: bool = True,
                   projected: ProjectedBands | None = None, zak: ZakPhases | None = None,
                   bulk: BulkEvidence | None = None, overwrite_vectors: bool = False) -> Classification:
    """Classify the modes of a slab at one k∥ (module docstring for the rules).

    Parameters
    ----------
    slab : FinalizedSlab or FinalizedCutSlab
        Its ``surface`` decides the projected bulk, the Zak phases, the Green's function and the
        mirror sectors used (those of the cut's zone, :func:`.sectors.mirror_line`).
    k_pi_over_a : array_like, shape=(2,)
    frequencies_hz : array_like, shape=(n_modes,)
        Ascending (as :func:`slabmodes.solvers.solve` returns them).
    vectors : ndarray, shape=(6N, n_modes)
        M-orthonormal physical-gauge eigenvectors.
    thresholds : Thresholds or None
        Default ``Thresholds()``.
    persistence : bool
        Count the surface states of every termination in the gaps that hold modes (default True;
        about 0.1 s per gap and termination); the nearest pole of each mode's own side is read
        from them.
    projected, zak : optional
        Precomputed :func:`projected_bands` / :func:`zak_phases` at this k∥.
    bulk : BulkEvidence, optional
        All of the bulk evidence at this k∥ (:func:`bulk_evidence`), sectors included.
    overwrite_vectors : bool
        Rotate ``vectors`` in place (when complex and row-contiguous, as :func:`slabmodes.solvers.solve`
        returns them): saves a copy of every mode when the caller has no further use for them.

    Returns
    -------
    Classification
    """
    with blas_threads(1, scipy=False):  # thousands of 6 x 6 .. 12 x 12 LAPACK calls, Gram matrices of a few modes
        return _classify(slab, k_pi_over_a, frequencies_hz, vectors, thresholds, persistence, projected, zak,
                         bulk, overwrite_vectors)


def _classify(slab, k_pi_over_a, frequencies_hz, vectors, thresholds, persistence, projected, zak, bulk,
              overwrite_vectors) -> Classification:
    th = Thresholds() if thresholds is None else thresholds
    if not isinstance(th, Thresholds):
        raise ParameterError(f"thresholds must be a Thresholds, got {th!r}")
    k = finite_array("k∥", k_pi_over_a, (2,))
    cut = getattr(slab, "surface", None)
    cut = "001" if cut is None else cut.name
    line = mirror_line(k, surface=cut)
    if bulk is not None:
        if not isinstance(bulk, BulkEvidence):
            raise ParameterError(f"bulk must be a BulkEvidence, got {type(bulk).__name__}")
        if not np.array_equal(bulk.projected.k_pi_over_a, k) or bulk.projected.surface != cut:
            raise ParameterError(f"bulk evidence is for k∥ = {tuple(bulk.projected.k_pi_over_a)} on "
                                 f"({bulk.projected.surface}), the slab's modes for k∥ = {tuple(k)} on ({cut})")
        projected, zak = bulk.projected, bulk.zak
    checking = persistence or th.require_persistence

    def bulk_side():
        """The bulk evidence at this k∥ (it needs no mode), and the surface states of every termination
        in the gaps that hold the given frequencies (those the rotated modes use, but for a mode within
        ``cluster_rtol`` of a gap edge, which the persistence check below then completes)."""
        pb, zk, spb, szk = projected, zak, None, None
        if line is not None:
            if bulk is not None and bulk.sector_projected is not None:
                spb, szk = bulk.sector_projected, bulk.sector_zak
            elif pb is None:
                pb, *sectors = projected_band_set(slab.model, k, (None, *SECTORS), surface=cut)  # one pass
                spb = dict(zip(SECTORS, sectors))
            else:
                spb = sector_projected_bands(slab.model, k, surface=cut)
        pb = projected_bands(slab.model, k, surface=cut) if pb is None else pb
        zk = zak_phases(slab.model, k, surface=cut) if zk is None else zk
        if spb is not None and szk is None:
            szk = {s: zak_phases(slab.model, k, sector=s, surface=cut) for s in spb}
        early = {}
        if checking:
            g0 = sorted(set(int(g) for g in pb.gap_index(np.asarray(frequencies_hz, dtype=float)).ravel() if g >= 0))
            try:
                found = surface_states_by_termination(slab.model, k, [pb.gaps[g] for g in g0], side="top",
                                                      surface=cut)
                early = {t: dict(zip(g0, found[t])) for t in found}
            except SlabmodesError:  # said again below if a gap the modes use raises it
                early = {}
        return pb, zk, spb, szk, early

    # The bulk side is small dense algebra in Python; the modes' side below streams 6N x n_modes vectors
    # through numpy calls that release the GIL: on a thick slab they run side by side on two cores.
    beside = _Beside(bulk_side) if np.asarray(vectors).size >= OVERLAP_MIN_VECTOR_ENTRIES else None
    try:
        f, q, _ = rotate_clusters(slab, frequencies_hz, vectors, th.cluster_rtol, line,
                                  overwrite=overwrite_vectors)
        energy = energy_sums(slab, q)  # the one pass the metrics and the parities are read from
        loc = localization_metrics(slab, None, surface_layers=th.surface_layers, surface_weight=th.surface_weight,
                                   energy=energy)
        parity = np.full(f.size, np.nan) if line is None else mode_parity(slab, q, line, energy=energy)
    except BaseException:
        if beside is not None:
            beside.wait()  # no thread left running after the error
        raise
    pb, zk, sector_pb, sector_zk, early = bulk_side() if beside is None else beside.result()
    gap = pb.gap_index(f)
    in_gap = gap >= 0
    zak_of_mode = np.array([zk.below(pb.gaps[g].bands_below) if g >= 0 else None for g in gap], dtype=object)

    sector = np.full(f.size, None, dtype=object)
    in_sector_gap = np.full(f.size, None, dtype=object)
    sector_gap = np.full(f.size, -1)
    sector_zak = np.full(f.size, None, dtype=object)
    if line is not None:
        sector = mode_sectors(parity)
        for i, s in enumerate(sector):
            if s is None:
                continue
            g = int(sector_pb[s].gap_index(f[i]))
            sector_gap[i] = g
            in_sector_gap[i] = g >= 0
            if g >= 0:
                sector_zak[i] = sector_zk[s].below(sector_pb[s].gaps[g].bands_below)
    own_gap = in_sector_gap == True  # noqa: E712 - an object array of True / False / None
    gapped = in_gap | own_gap  # in a gap open to the mode: it cannot propagate into the bulk

    # The profile decays into the slab: fitted length plus twice its error within the bound.
    n = slab.n_layers
    bound_layers = th.max_decay_fraction * n
    xi, xi_error = loc.decay_length_layers, loc.decay_length_error_layers
    decays = np.isfinite(xi) & (xi + DECAY_ERROR_SIGMAS * np.where(np.isfinite(xi_error), xi_error, np.inf)
                                <= bound_layers)
    heavy = np.where(loc.half_top >= 0.5, "top", "bottom")
    surface = gapped & decays
    side = np.where(surface, heavy, "none")
    rule = np.where(surface, np.where(in_gap, "in_gap_decays", "in_sector_gap_decays"),
                    np.where(gapped, np.where(in_gap, "in_gap_too_thin", "in_sector_gap_too_thin"), "continuum"))
    side, rule = _hybridised_pairs(slab, f, q, side, rule, gapped, th, None if line is None else parity)
    surface = np.isin(rule, ("in_gap_decays", "in_sector_gap_decays", "hybridised_pair"))
    thin = gapped & ~surface
    side = np.where(thin, heavy, side)
    resonance = ~gapped & _localized(slab, loc, th)
    side = np.where(resonance, loc.side, side)
    rule = np.where(resonance, "continuum_resonance", rule)
    binding = np.full(f.size, None, dtype=object)
    binding[gapped & in_gap] = "bound"
    binding[gapped & ~in_gap] = "bound_in_continuum"
    binding[resonance] = "resonance"

    channel = np.full(f.size, np.nan)
    for s in (set(sector[gapped]) if line is not None else {None}):
        mine = np.flatnonzero(gapped & (sector == s)) if s is not None else np.flatnonzero(gapped)
        if mine.size:
            channel[mine] = evanescent_decay_lengths(slab.model, k, f[mine], sector=s, surface=cut)[:, 0]

    evidence = None
    persists = np.ones(f.size, bool)
    pole = np.full(f.size, np.nan)
    if checking:
        used = sorted(set(int(g) for g in gap[gapped & in_gap]))
        # One side suffices: the top and bottom surfaces of a termination are mirror images with
        # the same surface states (tests/test_greens.py).  Each gap's states are its own: those found
        # beside the modes' work are the ones a search of the used gaps alone finds.
        rest = [g for g in used if not early or g not in early["free"]]
        states = surface_states_by_termination(slab.model, k, [pb.gaps[g] for g in rest], side="top", surface=cut)
        evidence = {t: {g: early[t][g] if g not in rest else states[t][rest.index(g)] for g in used} for t in states}
        # Bound states in the continuum: the same evidence in their own sector's gap, keyed
        # (sector, sector gap index), from the sector's semi-infinite chain.
        bic = np.flatnonzero(gapped & ~in_gap)
        for s, g in sorted(set((sector[i], int(sector_gap[i])) for i in bic)):
            own = surface_states_by_terminations(slab.model, k, tuple(evidence), side="top",
                                                 gaps_hz=searchable_gaps([sector_pb[s].gaps[g]]), sector=s, surface=cut)
            for term in evidence:
                evidence[term][(s, g)] = own[term][0][2]
        termination = {"top": slab.description.top, "bottom": slab.description.bottom} \
            if hasattr(slab, "description") else {"top": "free", "bottom": "free"}
        for i in np.flatnonzero(gapped):
            key = int(gap[i]) if in_gap[i] else (sector[i], int(sector_gap[i]))
            persists[i] = all(len(evidence[t][key]) > 0 for t in evidence)
            own = evidence[termination[heavy[i]]][key]
            if len(own):
                pole[i] = own[np.argmin(np.abs(own - f[i]))]
        # A thickness-limited mode sits off its pole (the slab shifts it towards a band edge, where the
        # channels decay more slowly): the layers it needs are read from the channel at the pole.
        for i in np.flatnonzero(gapped & ~surface & np.isfinite(pole)):
            channel[i] = evanescent_decay_lengths(slab.model, k, [pole[i]], sector=sector[i], surface=cut)[0, 0]
    zak_decides = np.where(in_gap, zak_of_mode, sector_zak)
    topo = surface & np.array([z == 1.0 for z in zak_decides], bool)
    if th.require_persistence:
        topo &= persists & in_gap
    mode_class = np.where(topo, "topological", np.where(surface, "trivial", np.where(thin, "thickness_limited", "bulk")))
    depth = _depth(loc, np.where(side == "top", True, np.where(side == "bottom", False, loc.half_top >= 0.5)))
    return Classification(mode_class=mode_class, side=side, frequencies_hz=f, vectors=q, localization=loc,
                          in_gap=in_gap, gap_index=gap, zak_phase_pi=zak_of_mode, persistence=evidence,
                          projected=pb, zak=zk, thresholds=th, mirror=None if line is None else line.name,
                          parity=parity, sector=sector,
                          in_sector_gap=in_sector_gap, sector_zak_phase_pi=sector_zak, binding=binding,
                          sector_projected=sector_pb, rule=rule, depth_layers=depth, channel_decay_layers=channel,
                          pole_hz=pole)


#: Vector entries (6N x n_modes) from which the bulk evidence is computed on a thread beside the modes'
#: metrics (:class:`_Beside`); below, one after the other (the modes' side is then too short to hide it).
OVERLAP_MIN_VECTOR_ENTRIES = 1 << 20


class _Beside:
    """``fn()`` on a thread while the caller goes on; :meth:`result` waits for it (and re-raises its error)."""

    def __init__(self, fn):
        import threading

        self._out = None
        self._errors = np.geterr()  # numpy's floating-point error handling is per thread: the caller's applies
        self._thread = threading.Thread(target=self._run, args=(fn,), name="slabmodes-bulk-evidence", daemon=True)
        self._thread.start()

    def _run(self, fn):
        try:
            with np.errstate(**self._errors):
                self._out = (True, fn())
        except BaseException as exc:  # handed to the caller
            self._out = (False, exc)

    def wait(self) -> None:
        self._thread.join()

    def result(self):
        self._thread.join()
        ok, value = self._out
        if not ok:
            raise value
        return value


def _depth(loc: Localization, from_top: NDArray) -> NDArray[np.int64]:
    """Layers from each mode's side that hold :data:`DEPTH_SHARE` of its energy.

    The running sum from the side is taken in stretches (64 layers, then doubling), each continued
    from the last sum of the one before, until it reaches the share: the same sequential sums as one
    cumulative sum over the whole slab, without summing the layers past a shallow mode's depth.
    """
    e = np.where(from_top[:, None], loc.layer_energy[:, ::-1], loc.layer_energy)
    bound = DEPTH_SHARE * e.sum(axis=1)
    out = np.ones(e.shape[0], np.int64)  # (1 + argmax of an all-False row, as before)
    for i in range(e.shape[0]):
        start, carry, size = 0, None, 64
        while start < e.shape[1]:
            part = e[i, start:start + size]
            run = np.cumsum(part) if carry is None else np.cumsum(np.concatenate([[carry], part]))[1:]
            reached = np.flatnonzero(run >= bound[i])
            if reached.size:
                out[i] = 1 + start + reached[0]
                break
            start, carry, size = start + part.size, run[-1], 2 * size
    return out


def _localized(slab, loc: Localization, th: Thresholds) -> NDArray[np.bool_]:
    """Surface-localized: heavy on its side and either short-ranged or empty far from it."""
    n = slab.n_layers
    half = n // 2
    far = np.where(loc.side == "top", loc.layer_energy[:, :half].sum(axis=1),
                   loc.layer_energy[:, n - half:].sum(axis=1))
    short = loc.decay_length_layers <= th.max_decay_fraction * n
    return (loc.side != "none") & (short | ((far < th.far_share) & (n >= 4 * th.surface_layers)))


def _hybridised_pairs(slab, f, q, side, rule, gapped, th, parity):
    """Mark adjacent in-gap modes that do not decay but rotate into one decaying top and one decaying
    bottom state as a hybridised surface pair (side ``"both"``, rule ``"hybridised_pair"``).

    ``parity`` (on mirror lines, else None): the modes' mirror parities; pairs of opposite parity are skipped.
    """
    side, rule = side.copy(), rule.copy()
    top = (slab.dof_layer >= slab.n_layers / 2) * slab.mass_diagonal
    bound_layers = th.max_decay_fraction * slab.n_layers
    for i in range(f.size - 1):
        j = i + 1
        if not (gapped[i] and gapped[j]) or side[i] != "none" or side[j] != "none":
            continue
        if abs(f[j] - f[i]) > th.pair_rtol * max(abs(f[i]), abs(f[j])):
            continue
        if parity is not None and parity[i] * parity[j] < 0:
            continue  # different sectors: not one hybridised state
        Q = q[:, [i, j]]
        _, C = hermitian_eigh(weighted_gram(Q, top))
        rotated = localization_metrics(slab, Q @ C, surface_layers=th.surface_layers,
                                       surface_weight=th.surface_weight)
        error = np.where(np.isfinite(rotated.decay_length_error_layers), rotated.decay_length_error_layers, np.inf)
        decays = np.isfinite(rotated.decay_length_layers) & (rotated.decay_length_layers + DECAY_ERROR_SIGMAS * error
                                                             <= bound_layers)
        if set(np.where(rotated.half_top >= 0.5, "top", "bottom")) == {"top", "bottom"} and decays.all():
            side[i] = side[j] = "both"
            rule[i] = rule[j] = "hybridised_pair"
    return side, rule

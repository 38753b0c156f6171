"""Design sweeps: where the projected gap and its surface states sit as beads, bridges and material change.

:func:`sweep` evaluates a grid of one or two design knobs (:mod:`._params`) at
one k∥, computing per point only the outputs asked for:

=================  ==============================================================
output             what (per point)
=================  ==============================================================
``gap``            edges of one projected bulk gap at k∥ (the gap above band n)
``states``         surface-state frequencies in that gap, per termination
                   (poles of the semi-infinite surface Green's function)
``decay``          their amplitude decay lengths (layers)
``class``          topological / trivial, from the Zak phase of the bands below
``complete_gap``   the widest gap over the whole Brillouin zone (grid-sampled)
=================  ==============================================================

Nothing is solved on a slab: gap edges come from the bulk bands along k_z at
k∥, surface states from the exact poles of the semi-infinite crystal (which
agree with thick slabs to 1e-11, README), both batched over designs
(:mod:`._kernels`).  Designs that differ only by a scale of the spectrum
(Young's modulus, density, bead radius, bridge length, a common stiffness
factor) share one evaluation, because every frequency is
``sqrt(K_N/m_b)`` times a function of three stiffness ratios.  Every
evaluation is cached per design (``cache_dir``), so a stopped sweep resumes,
and under ``mpiexec -n P`` the designs are split over the ranks.

The surface states are those of a top surface; the bottom surface of the same
termination is its mirror image with the same states.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, integer, k_parallel
from ..errors import ParameterError
from .._mpi import agree, world_communicator
from ..analysis.sectors import mirror_line
from ..units import KHZ, omega2_to_hz
from . import _kernels
from ._cache import DesignCache
from ._params import PARAMETERS, check_names, check_value, grid_values, model_of, reduced_form

__all__ = ["OUTPUTS", "DEFAULT_OUTPUTS", "Axis", "SurfaceState", "PointResult", "Evaluator", "Sweep", "sweep"]

OUTPUTS = ("gap", "states", "decay", "class", "complete_gap")
#: What ``slabmodes sweep`` computes unless told otherwise (everything its JSON holds).
DEFAULT_OUTPUTS = ("gap", "states", "decay", "class")
_TERMINATIONS = ("free", "wall", "fixed")
#: Designs per batch: the unit a stopped sweep loses at most, and of the progress bar.
CHUNK = 64


@dataclass(frozen=True)
class Axis:
    """One swept knob and its values (ascending or descending, as given)."""

    name: str
    values: NDArray[np.float64]
    log: bool = False

    @classmethod
    def grid(cls, name: str, start: float, stop: float, count: int, log: bool = False) -> "Axis":
        """``count`` values from ``start`` to ``stop``, linear or geometric (``log``); checked."""
        return cls(name, grid_values(name, start, stop, count, log), bool(log))

    @property
    def unit(self) -> str:
        return PARAMETERS[self.name].unit


@dataclass(frozen=True)
class SurfaceState:
    """One surface state of a design at k∥ (top surface of a semi-infinite crystal)."""

    frequency_hz: float
    termination: str
    side: str
    mode_class: str | None
    decay_length_layers: float | None

    def record(self) -> dict:
        return {"frequency_khz": self.frequency_hz / KHZ, "termination": self.termination, "side": self.side,
                "class": self.mode_class, "decay_length_layers": self.decay_length_layers}


@dataclass(frozen=True)
class PointResult:
    """What one design gives at k∥.

    Attributes
    ----------
    params : dict
        The knobs of this point (swept and fixed).
    gap_hz : (float, float) or None
        The projected gap above band ``bands_below`` at k∥; None where it is closed.
    bands_below : int or None
    band_min_hz, band_max_hz : ndarray, shape=(6,)
        Projection of the six bulk bands at k∥ (Hz).
    states : tuple of SurfaceState
        Inside ``gap_hz``, by termination then frequency.
    zak_phase_pi : float or None
        Of the bands below the gap (termination-plane origin), when ``class`` was asked for.
    complete_gap_hz : (float, float) or None
        The widest gap over the whole zone, when asked for.
    """

    params: dict
    gap_hz: tuple | None
    bands_below: int | None
    band_min_hz: NDArray[np.float64]
    band_max_hz: NDArray[np.float64]
    states: tuple
    zak_phase_pi: float | None = None
    complete_gap_hz: tuple | None = None
    outputs: tuple = DEFAULT_OUTPUTS

    def record(self) -> dict:
        """The JSON record of ``slabmodes sweep --json``."""
        # Every state is a pole of the semi-infinite crystal inside the gap above ``bands_below`` bands
        # (bound), and its class is the Zak phase of those bands: the evidence its label rests on.
        evidence = {"rule": "pole_in_gap", "bands_below": self.bands_below}
        if "class" in self.outputs:
            evidence["zak_phase"] = self.zak_phase_pi
        rec = {"params": dict(self.params),
               "gap_khz": None if self.gap_hz is None else [self.gap_hz[0] / KHZ, self.gap_hz[1] / KHZ],
               "surface_states": [{**s.record(), "binding": "bound", "evidence": dict(evidence)} for s in self.states]}
        if "complete_gap" in self.outputs:
            rec["complete_gap_khz"] = (None if self.complete_gap_hz is None
                                       else [self.complete_gap_hz[0] / KHZ, self.complete_gap_hz[1] / KHZ])
        return rec


def _world(comm):
    """The communicator to split over: ``"auto"`` = COMM_WORLD under mpiexec with > 1 rank, else None.

    One launcher detector for the whole package: :func:`slabmodes._mpi.world_communicator`
    (which also sets Open MPI's single-node start-up defaults before MPI_Init).
    """
    return world_communicator(comm)


def _nan_to_none(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


class Evaluator:
    """Evaluates designs at one k∥ through the per-design cache (shared by sweeps and inverse design).

    Parameters
    ----------
    k_pi_over_a : array_like, shape=(2,)
    terminations : sequence of {"free", "wall", "fixed"}
    outputs : sequence of str
        A subset of :data:`OUTPUTS`; ``states`` implies ``gap``, ``decay`` and ``class`` imply ``states``.
    fixed : dict, optional
        Knobs held fixed (others take the paper's values).
    gap_above_band : int or None
        Which projected gap (bands below it, 0 ... 5); None: chosen at the first evaluation as the
        bounded gap open at most of its designs (ties: the wider one).
    cache_dir : path or None
        Per-design cache folder (None: in memory only).
    comm : "auto", None or an mpi4py communicator
        Designs are split over its ranks; every rank gets every result.
    progress : callable, optional
        ``progress(stage, done, total)`` after every chunk (stages: bands, complete, states, zak).
    """

    def __init__(self, k_pi_over_a: ArrayLike, terminations=("free",), outputs=DEFAULT_OUTPUTS, *, fixed=None,
                 gap_above_band: int | None = None, cache_dir=None, comm="auto", progress=None):
        k = k_parallel(k_pi_over_a)
        self.k = k
        terminations = tuple(terminations)
        if not terminations:
            raise ParameterError("terminations must name at least one of free, wall, fixed")
        for t in terminations:
            choice("termination", t, _TERMINATIONS)
        self.terminations = tuple(dict.fromkeys(terminations))
        outputs = tuple(outputs)
        for o in outputs:
            choice("output", o, OUTPUTS)
        wanted = set(outputs)
        if wanted & {"decay", "class"}:
            wanted.add("states")
        if "states" in wanted:
            wanted.add("gap")
        self.outputs = tuple(o for o in OUTPUTS if o in wanted)
        self.fixed = {name: check_value(name, v) for name, v in (fixed or {}).items()}
        check_names(self.fixed)
        self.gap_above_band = None if gap_above_band is None else integer("gap_above_band", gap_above_band, minimum=0)
        if self.gap_above_band is not None and self.gap_above_band > 5:
            raise ParameterError(f"gap_above_band must be between 0 and 5, got {self.gap_above_band}")
        self.cache = DesignCache(cache_dir, k)
        self.comm = _world(comm)
        self.rank = 0 if self.comm is None else self.comm.Get_rank()
        self.progress = progress
        self.basis = _kernels.Basis(k, self.terminations if "states" in self.outputs else ())
        line = mirror_line(k)
        self.mirror = None if line is None else line.operator  # degenerate states split by parity
        self._computed: set = set()  # distinct designs (ratio triples) computed, not loaded, by this evaluator
        self.loaded = 0

    @property
    def evaluated(self) -> int:
        """Distinct designs (up to a scale) computed by this evaluator; the others came from the cache."""
        return len(self._computed)

    # ------------------------------------------------------------------ stages
    def _stage(self, name: str, ratios: list, missing, compute) -> None:
        """Compute ``compute(chunk_of_ratios) -> list of field dicts`` where ``missing(rec)``; cache it."""
        todo = [r for r in ratios if missing(self.cache.load(r))]
        rank, size = (0, 1) if self.comm is None else (self.comm.Get_rank(), self.comm.Get_size())
        mine = todo[rank::size]
        done = 0
        report = self.progress if rank == 0 else None
        if report is not None and todo:
            report(name, 0, len(mine))
        error = None
        try:
            for start in range(0, len(mine), CHUNK):
                chunk = mine[start:start + CHUNK]
                for r, fields in zip(chunk, compute(chunk)):
                    self.cache.update(r, fields)
                done += len(chunk)
                if report is not None:
                    report(name, done, len(mine))
        except BaseException as exc:  # noqa: BLE001 - re-raised on every rank below
            error = exc
        agree(self.comm, error)  # every rank raises the same error (MPIRankError), printed once by rank 0
        if self.comm is not None:
            shared = self.comm.allgather({tuple(r): self.cache.load(r) for r in mine})
            for part in shared:
                for r, rec in part.items():
                    self.cache.remember(r, rec)
        self._computed.update(tuple(r) for r in todo)

    def _bands(self, chunk):
        s = _kernels.canonical_stiffness(chunk)
        lo, hi = _kernels.band_extremes(self.basis.bulk_parts(s))
        return [{"band_min_omega2": a, "band_max_omega2": b} for a, b in zip(lo, hi)]

    def _complete(self, chunk):
        lo, hi = _kernels.complete_band_ranges(_kernels.canonical_stiffness(chunk))
        return [{"complete_min_omega2": a, "complete_max_omega2": b} for a, b in zip(lo, hi)]

    def _gap_omega2(self, rec, n: int):
        lower = 0.0 if n == 0 else float(rec["band_max_omega2"][n - 1])
        upper = float(rec["band_min_omega2"][n])
        return (lower, upper) if upper > lower * (1 + 1e-9) and upper > 0 else None

    def _states(self, termination: str, n: int, decay: bool):
        def compute(chunk):
            s = _kernels.canonical_stiffness(chunk)
            blocks = self.basis.surface_parts(termination, s)
            gaps = np.array([self._gap_omega2(self.cache.load(r), n) or (np.nan, np.nan) for r in chunk])
            poles, continuum = _kernels.surface_poles(blocks, gaps)
            out = [{f"poles_{termination}_{n}": p, f"continuum_{termination}_{n}": np.bool_(c)}
                   for p, c in zip(poles, continuum)]
            if decay:
                rows = np.repeat(np.arange(len(chunk)), [len(p) for p in poles])
                xi = _kernels.decay_lengths_of_states(blocks[rows], np.concatenate(poles), mirror=self.mirror)
                for i, rec in enumerate(out):
                    rec[f"decay_{termination}_{n}"] = xi[rows == i]
            return out
        return compute

    def _zak(self, chunk):
        from ..analysis import zak_phases

        out = []
        for r in chunk:
            z = zak_phases(_kernels.canonical_model(r), self.k).phase_pi
            out.append({"zak_phase_pi": np.array([np.nan if p is None else p for p in z], dtype=float)})
        return out

    def _choose_gap(self, ratios) -> int | None:
        width = np.zeros((len(ratios), 5))
        for i, r in enumerate(ratios):
            rec = self.cache.load(r)
            for n in range(1, 6):
                g = self._gap_omega2(rec, n)
                width[i, n - 1] = 0.0 if g is None else (np.sqrt(g[1]) - np.sqrt(g[0])) / np.sqrt(g[1])
        open_count = (width > 0).sum(axis=0)
        if open_count.max() == 0:
            return None
        best = np.flatnonzero(open_count == open_count.max())
        return int(1 + best[np.argmax(width[:, best].mean(axis=0))])

    # ------------------------------------------------------------------ public
    def evaluate(self, designs) -> list[PointResult]:
        """Results of many designs (a list of ``{knob: value}``, the fixed knobs added)."""
        values = [{**self.fixed, **{name: check_value(name, x) for name, x in d.items()}} for d in designs]
        reduced = [reduced_form(model_of(v)) for v in values]
        ratios = list(dict.fromkeys(r for r, _ in reduced))
        before = set(self._computed)
        self._stage("bands", ratios, lambda rec: "band_min_omega2" not in rec, self._bands)
        if "complete_gap" in self.outputs:
            self._stage("complete", ratios, lambda rec: "complete_min_omega2" not in rec, self._complete)
        if self.gap_above_band is None:
            self.gap_above_band = self._choose_gap(ratios)
        n = self.gap_above_band
        decay = "decay" in self.outputs
        if "states" in self.outputs and n is not None:
            for t in self.terminations:
                self._stage(f"states {t}", ratios, lambda rec, t=t: f"poles_{t}_{n}" not in rec
                            or (decay and f"decay_{t}_{n}" not in rec), self._states(t, n, decay))
        if "class" in self.outputs and n is not None:
            self._stage("zak", ratios, lambda rec: "zak_phase_pi" not in rec, self._zak)
        self.loaded += sum(1 for r in ratios if r not in self._computed and r not in before)
        omega0 = _kernels.canonical_omega_scale()
        return [self._result(v, r, w / omega0) for v, (r, w) in zip(values, reduced)]

    def _result(self, params: dict, ratios, factor: float) -> PointResult:
        rec = self.cache.load(ratios)
        n = self.gap_above_band
        to_hz = lambda lam: factor * omega2_to_hz(lam)  # noqa: E731 - frequencies scale by one factor
        gap = None if n is None else self._gap_omega2(rec, n)
        if gap is not None and any(bool(rec.get(f"continuum_{t}_{n}", False)) for t in self.terminations):
            gap = None  # the decimation met bulk states inside: a band extreme the k_z grid missed
        gap_hz = None if gap is None or "gap" not in self.outputs else (float(to_hz(gap[0])), float(to_hz(gap[1])))
        zak = None
        if "class" in self.outputs and n is not None:
            zak = _nan_to_none(rec["zak_phase_pi"][n])
        states = []
        if "states" in self.outputs and n is not None:
            for t in self.terminations:
                poles = rec[f"poles_{t}_{n}"]
                xi = rec.get(f"decay_{t}_{n}")
                for i, p in enumerate(poles):
                    cls = None
                    if "class" in self.outputs:
                        cls = None if zak is None else ("topological" if zak == 1.0 else "trivial")
                    states.append(SurfaceState(float(to_hz(p)), t, "top", cls,
                                               None if xi is None else _nan_to_none(xi[i])))
        complete = None
        if "complete_gap" in self.outputs:
            lo = np.maximum(rec["complete_max_omega2"], rec["band_max_omega2"])
            hi = np.minimum(rec["complete_min_omega2"], rec["band_min_omega2"])
            widths = [(np.sqrt(max(hi[j + 1], 0)) - np.sqrt(max(lo[j], 0)), j) for j in range(5)]
            w, j = max(widths)
            if w > 0:
                complete = (float(to_hz(lo[j])), float(to_hz(hi[j + 1])))
        return PointResult(params={k: float(v) for k, v in params.items()}, gap_hz=gap_hz, bands_below=n,
                           band_min_hz=to_hz(rec["band_min_omega2"]), band_max_hz=to_hz(rec["band_max_omega2"]),
                           states=tuple(states), zak_phase_pi=zak, complete_gap_hz=complete, outputs=self.outputs)


@dataclass(frozen=True)
class Sweep:
    """A grid of design points and what each gives (arrays shaped like the grid, ``G = (n_1[, n_2])``).

    Attributes
    ----------
    axes : tuple of Axis
    k_pi_over_a : ndarray, shape=(2,)
    terminations : tuple of str
    outputs : tuple of str
    fixed : dict
    bands_below : int or None
        The gap followed: the one above this many bulk bands.
    points : list of PointResult
        In C order over the grid (last axis fastest).
    evaluated, loaded : int
        Distinct designs computed now and found in the cache.
    mpi_rank : int
        This process's rank when the designs were split over MPI ranks (0 otherwise): every rank
        holds the whole result, rank 0 is the one that writes.
    """

    axes: tuple
    k_pi_over_a: NDArray[np.float64]
    terminations: tuple
    outputs: tuple
    fixed: dict
    bands_below: int | None
    points: list = field(repr=False)
    evaluated: int = 0
    loaded: int = 0
    mpi_rank: int = 0

    @property
    def shape(self) -> tuple:
        return tuple(len(a.values) for a in self.axes)

    def records(self) -> list[dict]:
        """Per point, the JSON record of ``slabmodes sweep --json``."""
        return [p.record() for p in self.points]

    def gap_edges_hz(self) -> tuple[NDArray, NDArray]:
        """Lower and upper gap edge, shape=G each, NaN where the gap is closed."""
        lo = np.array([np.nan if p.gap_hz is None else p.gap_hz[0] for p in self.points]).reshape(self.shape)
        hi = np.array([np.nan if p.gap_hz is None else p.gap_hz[1] for p in self.points]).reshape(self.shape)
        return lo, hi

    def gap_width_hz(self) -> NDArray:
        """Gap width, shape=G, 0 where closed."""
        lo, hi = self.gap_edges_hz()
        return np.nan_to_num(hi - lo, nan=0.0)

    def max_states(self) -> int:
        counts = [sum(s.termination == t for s in p.states) for p in self.points for t in self.terminations]
        return max(counts, default=0)

    def state_array(self, attribute: str = "frequency_hz") -> NDArray:
        """``attribute`` of each state, shape=G + (n_terminations, max_states), NaN where absent."""
        m = self.max_states()
        out = np.full((len(self.points), len(self.terminations), m), np.nan)
        for i, p in enumerate(self.points):
            for j, t in enumerate(self.terminations):
                vals = [getattr(s, attribute) for s in p.states if s.termination == t]
                out[i, j, :len(vals)] = [np.nan if v is None else v for v in vals]
        return out.reshape(self.shape + (len(self.terminations), m))

    def state_position(self, termination: str | None = None, index: int = 0) -> NDArray:
        """Where a state sits in the gap, ``(f - lower) / (upper - lower)``, shape=G; NaN without it."""
        j = self.terminations.index(termination or self.terminations[0])
        f = self.state_array()[..., j, index] if self.max_states() > index else np.full(self.shape, np.nan)
        lo, hi = self.gap_edges_hz()
        return (f - lo) / (hi - lo)

    def transitions(self) -> list[dict]:
        """Along a 1-D sweep: where the gap opens or closes and where the number of states in it changes.

        Each event gives the two neighbouring grid values and a linear estimate of the crossing
        (the gap width, or the distance of the state to the nearer edge, interpolated to zero).
        """
        if len(self.axes) != 1:
            raise ParameterError(f"transitions are defined along a 1-D sweep, this one has {len(self.axes)} axes")
        x = self.axes[0].values
        width = self.gap_width_hz()
        events = []
        for i in range(len(x) - 1):
            if (width[i] > 0) != (width[i + 1] > 0):
                lo_w, hi_w = self._signed_width(i), self._signed_width(i + 1)
                events.append({"event": "gap closes" if width[i] > 0 else "gap opens", "between": [x[i], x[i + 1]],
                               "estimate": _zero(x[i], x[i + 1], lo_w, hi_w)})
            for t in self.terminations:
                a = sum(s.termination == t for s in self.points[i].states)
                b = sum(s.termination == t for s in self.points[i + 1].states)
                if a != b and width[i] > 0 and width[i + 1] > 0:
                    events.append({"event": f"{t}: state {'leaves' if b < a else 'enters'} the gap",
                                   "between": [x[i], x[i + 1]], "estimate": None})
        return events

    def _signed_width(self, i: int) -> float:
        p = self.points[i]
        n = self.bands_below
        if n is None:
            return 0.0
        lower = 0.0 if n == 0 else p.band_max_hz[n - 1]
        return float(p.band_min_hz[n] - lower)


def _zero(x0, x1, y0, y1):
    return float(x0 + (x1 - x0) * y0 / (y0 - y1)) if y0 != y1 else None


def sweep(axes, k_pi_over_a: ArrayLike = (1.9, 0.0), *, terminations=("free",), outputs=DEFAULT_OUTPUTS,
          fixed=None, gap_above_band: int | None = None, cache_dir=None, comm="auto", progress=None) -> Sweep:
    """Evaluate a grid of one or two design knobs at one k∥ (module docstring).

    Parameters
    ----------
    axes : sequence of Axis
        One or two swept knobs; the grid is their product.
    k_pi_over_a : array_like, shape=(2,)
        Default (1.9, 0), the paper's launching wavevector.
    terminations, outputs, fixed, gap_above_band, cache_dir, comm, progress
        As :class:`Evaluator`.

    Returns
    -------
    Sweep
    """
    axes = tuple(axes)
    if not 1 <= len(axes) <= 2:
        raise ParameterError(f"a sweep varies one or two parameters, got {len(axes)}")
    for a in axes:
        if not isinstance(a, Axis):
            raise ParameterError(f"axes must be Axis objects, got {a!r}")
    check_names([a.name for a in axes] + [n for n in (fixed or {}) if n not in {a.name for a in axes}])
    clash = [a.name for a in axes if a.name in (fixed or {})]
    if clash:
        raise ParameterError(f"{clash[0]} is both swept and fixed")
    ev = Evaluator(k_pi_over_a, terminations, outputs, fixed=fixed, gap_above_band=gap_above_band,
                   cache_dir=cache_dir, comm=comm, progress=progress)
    designs = [dict(zip([a.name for a in axes], combo)) for combo in itertools.product(*[a.values for a in axes])]
    points = ev.evaluate(designs)
    return Sweep(axes=axes, k_pi_over_a=ev.k, terminations=ev.terminations, outputs=ev.outputs, fixed=ev.fixed,
                 bands_below=ev.gap_above_band, points=points, evaluated=ev.evaluated, loaded=ev.loaded,
                 mpi_rank=ev.rank)

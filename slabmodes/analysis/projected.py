"""Bulk bands projected on a surface: band ranges along the normal, refined edges, gaps.

At fixed k∥ the bulk under a cut is a 1-D chain of layers, one bead each
(:mod:`._chain`, docs/model.md §10.1):

    D(k∥, kappa) = sum_m B_m(k∥) exp(i pi kappa h m),   period 2/(h/a) pi/a in kappa,

which for (001) (layers a/2 apart, period ``4 pi/a`` in k_z) is
``D0(k∥) + T(k∥) exp(i k_z a/2) + T(k∥)^H exp(-i k_z a/2)``, with ``D0`` the slab's
interior diagonal block and ``T`` its upward coupling (checked against
:func:`bulk_dynamical_matrix` in the tests).  The projection of band j is the
interval ``[min f_j, max f_j]`` over kappa; edges are located on a grid and refined
by a batched golden-section search (they may sit at a kink where two bands touch:
golden-section steps still converge there).

On a mirror line of the surface zone (:mod:`.sectors`) the bulk chain splits into
an ``"even"`` and an ``"odd"`` sector of three bands each, and ``sector=`` projects
one of them (docs/model.md §8, §10.1): a gap of one sector may lie inside the
other sector's continuum, and a surface state of that sector there is bound.
The full projection is the union of the two sector projections.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_array, integer, k_parallel, real_number
from ..errors import ParameterError
from ..units import omega2_to_hz
from ._golden import golden_minimize

__all__ = ["KZ_PERIOD_PI_OVER_A", "ProjectedGap", "ProjectedBands", "projected_bands", "projected_band_set",
           "projected_band_ranges", "gap_of", "sector_projected_bands"]

#: Period of the bulk bands along k_z in units of pi/a (one layer, a/2).
KZ_PERIOD_PI_OVER_A = 4.0


@dataclass(frozen=True)
class ProjectedGap:
    """A frequency interval with no bulk state at this k∥.

    Attributes
    ----------
    lower_hz, upper_hz : float
        Edges (``upper_hz = inf`` above the top band; ``lower_hz = 0`` below the lowest).
    bands_below : int
        Bulk bands entirely below the gap (0 ... 6, or 0 ... 3 in one sector): the band
        group whose Zak phase decides whether the gap hosts topological surface states.
    """

    lower_hz: float
    upper_hz: float
    bands_below: int

    @property
    def width_hz(self) -> float:
        return self.upper_hz - self.lower_hz

    def contains(self, frequency_hz: ArrayLike) -> NDArray[np.bool_]:
        f = np.asarray(frequency_hz, dtype=float)
        return (f > self.lower_hz) & (f < self.upper_hz)


@dataclass(frozen=True)
class ProjectedBands:
    """The six bulk bands over k_z at one k∥ and their projection.

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(2,)
    kz_pi_over_a : ndarray, shape=(n_kz,)
        Sample grid over one period along the normal, ``[0, 2 / (h/a))`` (``[0, 4)`` for (001)).
    frequencies_hz : ndarray, shape=(n_kz, n_bands)
        Bulk bands on that grid, ascending per row (6 bands, or 3 in one sector).
    band_min_hz, band_max_hz : ndarray, shape=(n_bands,)
        Refined extremes of each band over k_z (relative accuracy ~1e-10, far below 1e-6).
    band_min_kz, band_max_kz : ndarray, shape=(n_bands,)
        Where they occur, pi/a.
    gaps : tuple of ProjectedGap
        Ascending; the first is ``[0, band_min[0])``, the last ``(band_max[-1], inf)``.
    sector : str or None
        ``"even"`` / ``"odd"`` for a sector projection (:mod:`.sectors`), None for all six bands.
    mirror : str or None
        Name of the mirror whose sector this is.
    surface : str
        The cut (``"001"``, ``"110"``, ``"111"``); ``kz_pi_over_a`` runs along its normal.
    """

    k_pi_over_a: NDArray[np.float64]
    kz_pi_over_a: NDArray[np.float64]
    frequencies_hz: NDArray[np.float64]
    band_min_hz: NDArray[np.float64]
    band_max_hz: NDArray[np.float64]
    band_min_kz: NDArray[np.float64]
    band_max_kz: NDArray[np.float64]
    gaps: tuple
    sector: str | None = None
    mirror: str | None = None
    surface: str = "001"

    def gap_index(self, frequency_hz: ArrayLike) -> NDArray[np.int64]:
        """Index into :attr:`gaps` of each frequency, -1 where it lies on a bulk band, shape of input."""
        return gap_of(self.gaps, frequency_hz)


def gap_of(gaps, frequency_hz: ArrayLike) -> NDArray[np.int64]:
    """Index of the gap (strictly) containing each frequency, -1 if none; shape of ``frequency_hz``."""
    f = np.asarray(frequency_hz, dtype=float)
    out = np.full(f.shape, -1, dtype=np.int64)
    for i, g in enumerate(gaps):
        out[g.contains(f)] = i
    return out


#: Golden-section steps of the edge refinement: the bracket of 2 grid steps shrinks by 0.618 each,
#: to below 1e-11 pi/a (the former bounded Brent search's tolerance) for grids of 8 points or more.
_GOLDEN_STEPS = 56


def _refine_edges(chain, kz, f, sign, step, projector=None):
    """Extremes of ``sign * f_band`` for every band: each local extreme of the grid refined, the best kept.

    All candidates of all bands are refined together by golden-section search (:mod:`._golden`, one batched
    ``eigvalsh`` per step), so the cost is ~56 small batched eigen-solves whatever the number of
    candidates.  Returns shape=(n_bands, 2): (k_z of the extreme mod the period, frequency).
    """
    return _refine_all(chain, kz, [(f, sign, projector)], step)[0]


def _edge_candidates(kz, f, sign):
    """``(best_at, best, at, band)``: the grid's best ``sign * f`` per band and the local extremes worth refining."""
    g = sign * f
    best_at, best = kz[np.argmin(g, axis=0)], g.min(axis=0)
    local = (g <= np.roll(g, 1, axis=0)) & (g <= np.roll(g, -1, axis=0))
    # Only candidates that could still beat the best grid value after refinement.
    spread = np.abs(np.diff(g, axis=0, append=g[:1])).max(axis=0)
    local &= g <= (g.min(axis=0) + spread)[None, :]
    at, band = np.nonzero(local)
    return best_at, best, at, band


def _refine_all(chain, kz, jobs, step) -> list:
    """:func:`_refine_edges` of every ``(f, sign, projector)`` of ``jobs`` on one chain, in one golden search.

    Each step builds ``D(kappa)`` once for the candidates of every job and projects it per sector
    (one ``eigvalsh`` per run of jobs with the same projector): every candidate's arithmetic is its
    own, so the edges are those of one search per job, at a sixth of the steps for the lower and
    upper edges of the full projection and its two mirror sectors.
    """
    found = [_edge_candidates(kz, f, sign) for f, sign, _ in jobs]
    sizes = [at.size for _, _, at, _ in found]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    if starts[-1]:
        at = np.concatenate([c[2] for c in found])
        band = np.concatenate([c[3] for c in found])
        sign = np.concatenate([np.full(n, s) for n, (_, s, _) in zip(sizes, jobs)])
        groups = []  # (candidates, projector): consecutive jobs with one projector share an eigvalsh
        for j, (_, _, projector) in enumerate(jobs):
            if groups and groups[-1][1] is projector:
                groups[-1] = (slice(groups[-1][0].start, starts[j + 1]), projector)
            else:
                groups.append((slice(starts[j], starts[j + 1]), projector))

        def values(x):
            D = chain.matrices(x)
            out = np.empty(x.size)
            for part, projector in groups:
                n = part.stop - part.start
                if n == 0:
                    continue
                Dp = D[part] if projector is None else np.einsum("ia,kij,jb->kab", projector, D[part], projector)
                out[part] = sign[part] * omega2_to_hz(np.linalg.eigvalsh(Dp))[np.arange(n), band[part]]
            return out

        x, fx = golden_minimize(values, kz[at] - step, kz[at] + step, _GOLDEN_STEPS)
    out = []
    for j, ((f, s, _), (best_at, best, _, band_j)) in enumerate(zip(jobs, found)):
        if sizes[j]:
            xj, fj = x[starts[j]:starts[j + 1]], fx[starts[j]:starts[j + 1]]
            for b in range(f.shape[1]):
                mine = np.flatnonzero(band_j == b)
                if mine.size:
                    i = mine[np.argmin(fj[mine])]
                    if fj[i] < best[b]:
                        best_at[b], best[b] = xj[i], fj[i]
        out.append(np.column_stack([best_at % chain.period_pi_over_a, s * best]))
    return out


def projected_bands(model, k_pi_over_a: ArrayLike, *, n_kz: int = 256, gap_rtol: float = 1e-6,
                    sector: str | None = None, surface="001") -> ProjectedBands:
    """Bulk bands over the normal wavevector (one period) at one k∥, with refined edges and the gaps.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
    n_kz : int
        Grid over one period (default 256); edges are refined off the grid.
    gap_rtol : float
        Intervals narrower than ``gap_rtol`` times their upper edge are not reported as gaps
        (default 1e-6, the accuracy promised for edges: where two bands touch at a kink the
        refined edges can disagree by ~1e-9 relative, which must not open a fake gap).
    sector : {None, "even", "odd"}
        Project only the bands of one mirror sector (k∥ must lie on a mirror line,
        :func:`slabmodes.analysis.sectors.mirror_line` of the cut); default all six bands.
    surface : {"001", "110", "111"}
        The cut whose normal the bands are projected along (default "001"; docs/model.md §10.1):
        the period is ``2 / (h/a)`` pi/a, one layer.

    Returns
    -------
    ProjectedBands
    """
    return projected_band_set(model, k_pi_over_a, (sector,), n_kz=n_kz, gap_rtol=gap_rtol, surface=surface)[0]


def projected_band_set(model, k_pi_over_a: ArrayLike, sectors=(None,), *, n_kz: int = 256, gap_rtol: float = 1e-6,
                       surface="001") -> tuple:
    """:func:`projected_bands` of every entry of ``sectors`` (None: all six bands) at one k∥, in one pass.

    The grid ``D(kappa)`` is built once and the edges of every projection are refined in one
    golden-section search (:func:`_refine_all`); each projection is the one :func:`projected_bands`
    returns for it, to the bit.  The classification needs the full projection and both mirror
    sectors: ``sectors=(None, "even", "odd")``.

    Returns
    -------
    tuple of ProjectedBands
        In the order of ``sectors``.
    """
    from ._chain import bulk_chain
    from .sectors import sector_line

    k = k_parallel(k_pi_over_a)
    n_kz = integer("n_kz", n_kz, minimum=8)
    gap_rtol = real_number("gap_rtol", gap_rtol, nonnegative=True)
    projections = []  # (sector, projector, mirror)
    for sector in sectors:
        if sector is None:
            projections.append((None, None, None))
        else:
            line = sector_line(k, sector, surface)
            projections.append((sector, line.bases[sector], line.name))
    chain = bulk_chain(model, k, surface)
    period = chain.period_pi_over_a
    kz = np.arange(n_kz) * (period / n_kz)
    D = chain.matrices(kz)
    grid = [omega2_to_hz(np.linalg.eigvalsh(D if P is None else np.einsum("ia,kij,jb->kab", P, D, P)))
            for _, P, _ in projections]
    step = period / n_kz
    edges = _refine_all(chain, kz, [(f, sign, P) for f, (_, P, _) in zip(grid, projections) for sign in (+1.0, -1.0)],
                        step)
    out = []
    for i, (f, (sector, _, mirror)) in enumerate(zip(grid, projections)):
        lo, hi = edges[2 * i], edges[2 * i + 1]
        n_bands = f.shape[1]
        band_min, band_max = lo[:, 1], hi[:, 1]
        gaps = [ProjectedGap(0.0, float(band_min[0]), 0)]
        for j in range(n_bands - 1):
            if band_min[j + 1] - band_max[j] > gap_rtol * band_min[j + 1]:
                gaps.append(ProjectedGap(float(band_max[j]), float(band_min[j + 1]), j + 1))
        gaps.append(ProjectedGap(float(band_max[-1]), np.inf, n_bands))
        out.append(ProjectedBands(k_pi_over_a=k, kz_pi_over_a=kz, frequencies_hz=f, band_min_hz=band_min,
                                  band_max_hz=band_max, band_min_kz=lo[:, 0], band_max_kz=hi[:, 0], gaps=tuple(gaps),
                                  sector=sector, mirror=mirror, surface=chain.cut.name))
    return tuple(out)


def sector_projected_bands(model, k_pi_over_a: ArrayLike, **options) -> dict | None:
    """``{"even": ProjectedBands, "odd": ProjectedBands}`` on a mirror line, None off mirror lines.

    Options as :func:`projected_bands`.
    """
    from .sectors import SECTORS, mirror_line

    if mirror_line(finite_array("k∥", k_pi_over_a, (2,)), surface=options.get("surface", "001")) is None:
        return None
    return dict(zip(SECTORS, projected_band_set(model, k_pi_over_a, SECTORS, **options)))


def projected_band_ranges(model, k_pi_over_a: ArrayLike, *, n_kz: int = 256, sector: str | None = None,
                          surface="001", refine: bool = True) -> tuple[NDArray, NDArray]:
    """Projected band ranges at many k∥: what result files store and band plots shade.

    Every k∥ is sampled on ``n_kz`` points over one period of the normal wavevector, all k∥ in
    one batch, and (``refine``, the default) every candidate extreme is refined by the batched
    golden-section search of :func:`projected_bands`, all candidates of all k∥ together, so the
    edges are those :func:`projected_bands` finds (to ~1e-10 relative) and not the grid's (which
    can be short by 3e-5 relative under a gap: (110) at (1.2, 0) pi/a, band 2).

    Parameters
    ----------
    k_pi_over_a : array_like, shape=(n_k, 2)
    n_kz : int
        Grid over one period (default 256, as :func:`projected_bands`).
    sector : {None, "even", "odd"}
        Only that mirror sector's three bands; every k∥ must lie on one mirror line of the cut
        (the one of the first point).
    surface : {"001", "110", "111"}
        The cut (default "001").
    refine : bool
        Refine the extremes off the grid (default True); False: grid-sampled inner bounds, for
        maps of thousands of k∥ that only shade.

    Returns
    -------
    band_min_hz, band_max_hz : ndarray, shape=(n_k, 6) (or (n_k, 3) for a sector)
    """
    from ._chain import normal_period_pi_over_a
    from .sectors import sector_line

    k = np.atleast_2d(finite_array("k∥", k_pi_over_a, (2,)))
    n_kz = integer("n_kz", n_kz, minimum=8)
    period = normal_period_pi_over_a(surface)
    S = None
    if sector is not None:
        lines = [sector_line(p, sector, surface) for p in k]
        if any(line.name != lines[0].name for line in lines):
            raise ParameterError("sector band ranges need every k∥ on one mirror line")
        S = lines[0].bases[sector]
    lo, hi = [], []
    for start in range(0, len(k), _RANGE_CHUNK):
        part = k[start:start + _RANGE_CHUNK]
        matrices = _pair_matrices(model, surface, part, S)
        kz = np.arange(n_kz) * (period / n_kz)
        f = omega2_to_hz(np.linalg.eigvalsh(matrices(np.repeat(np.arange(len(part)), n_kz), np.tile(kz, len(part)))))
        f = f.reshape(len(part), n_kz, -1)
        if not refine:
            lo.append(f.min(axis=1)), hi.append(f.max(axis=1))
            continue
        lo.append(_refined_extremes(matrices, kz, f, +1.0, period / n_kz))
        hi.append(_refined_extremes(matrices, kz, f, -1.0, period / n_kz))
    return np.concatenate(lo), np.concatenate(hi)


#: k∥ per batch of :func:`projected_band_ranges` (256 x 256 samples of 6 x 6 matrices: 19 MB).
_RANGE_CHUNK = 256


def _pair_matrices(model, surface, k: NDArray, projector: NDArray | None):
    """``matrices(i, kappa)``: the real-gauge mass-scaled ``D(k_i, kappa_j)`` for pairs, shape=(n, m, m)."""
    from ._chain import _real_gauge
    from ..lattice.cuts import surface_cut

    cut = surface_cut(surface)
    if cut.name == "001":
        from ..assembly import bulk_dynamical_matrix

        def full(i, kz):
            return bulk_dynamical_matrix(model, np.column_stack([k[i], kz]))
    else:
        from ..assembly.cut import layer_couplings

        J = cut.max_jump
        B = _real_gauge(layer_couplings(model, cut, k))  # (n_k, 2J+1, 6, 6)

        def full(i, kz):
            phase = np.exp(1j * np.pi * cut.spacing_a * kz[:, None] * np.arange(-J, J + 1)[None, :])
            return np.einsum("pm,pmij->pij", phase, B[i]).real

    if projector is None:
        return full
    return lambda i, kz: np.einsum("ia,pij,jb->pab", projector, full(i, kz), projector)


def _refined_extremes(matrices, kz: NDArray, f: NDArray, sign: float, step: float) -> NDArray:
    """Per k∥ and band the extreme of ``sign * f`` over kappa: grid extremes refined as in :func:`_refine_edges`."""
    g = sign * f  # (n_k, n_kz, n_bands)
    best = g.min(axis=1)
    local = (g <= np.roll(g, 1, axis=1)) & (g <= np.roll(g, -1, axis=1))
    spread = np.abs(np.diff(g, axis=1, append=g[:, :1])).max(axis=1)
    local &= g <= (best + spread)[:, None, :]
    ik, iq, band = np.nonzero(local)
    if ik.size:
        _, fx = golden_minimize(lambda x: sign * omega2_to_hz(np.linalg.eigvalsh(matrices(ik, x)))[np.arange(x.size), band],
                                kz[iq] - step, kz[iq] + step, _GOLDEN_STEPS)
        np.minimum.at(best, (ik, band), fx)
    return sign * best

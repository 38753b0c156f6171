"""Surface poles of a semi-infinite crystal at one k∥, each with its mirror sector and binding.

The poles are those of :func:`.greens.surface_state_frequencies` (docs/model.md
§10.3).  Off a mirror line they are searched in the gaps of the full projection.
On a mirror line (docs/model.md §8) every sector is searched in the gaps of its
*own* projection (§10.1), so a state bound in its sector's gap while the other
sector's continuum covers its frequency (a bound state in the continuum) is found
too.  Every pole then carries the same labels as a mode of ``slabmodes slab
--json`` (:meth:`.classify.Classification.records`):

* ``sector``: ``"even"`` / ``"odd"`` on a mirror line, None off it;
* ``in_sector_gap``: inside a gap of its own sector's projection (always true for a
  pole on a mirror line, since that is where it is searched; None off mirror lines);
* ``in_gap``: inside a gap of the full projection;
* ``binding``: ``"bound"`` (full gap) or ``"bound_in_continuum"`` (own-sector gap
  inside the other sector's continuum).
"""
from __future__ import annotations

from dataclasses import dataclass

from numpy.typing import ArrayLike

from .._validate import finite_array

__all__ = ["SurfacePole", "labelled_surface_poles"]


@dataclass(frozen=True)
class SurfacePole:
    """One surface state of a semi-infinite crystal (a real pole of the surface Green's function).

    Attributes
    ----------
    frequency_hz : float
    sector : str or None
        ``"even"`` / ``"odd"`` on a mirror line, None off mirror lines.
    in_sector_gap : bool or None
        Inside a projected gap of its own sector (None off mirror lines).
    in_gap : bool
        Inside a projected gap of the full projection.
    binding : str
        ``"bound"`` or ``"bound_in_continuum"``.
    """

    frequency_hz: float
    sector: str | None
    in_sector_gap: bool | None
    in_gap: bool
    binding: str

    def record(self) -> dict:
        """JSON-ready fields (frequency in kHz), the names ``slab --json`` uses."""
        return {"frequency_khz": self.frequency_hz / 1e3, "sector": self.sector,
                "in_sector_gap": self.in_sector_gap, "in_gap": self.in_gap, "binding": self.binding}


def labelled_surface_poles(model, k_pi_over_a: ArrayLike, termination: str = "free", *, side: str = "top",
                           window_hz: tuple[float, float] | None = None, surface="001") -> list[SurfacePole]:
    """Every surface pole at one k∥ with its sector, ``in_sector_gap``, ``in_gap`` and binding.

    Parameters
    ----------
    model, k_pi_over_a, termination, side, surface
        As :func:`.greens.surface_state_frequencies` (the cut's own mirror lines decide the sectors).
    window_hz : (float, float) or None
        Keep only poles with ``lo <= f <= hi`` (None: all).

    Returns
    -------
    list of SurfacePole
        Ascending in frequency.
    """
    from .greens import searchable_gaps, surface_state_frequencies
    from .projected import projected_bands, sector_projected_bands
    from .sectors import mirror_line

    k = finite_array("k∥", k_pi_over_a, (2,))
    full = projected_bands(model, k, surface=surface)
    if mirror_line(k, surface=surface) is None:
        found = [(f, None) for _, _, fs in surface_state_frequencies(model, k, termination, side=side,
                                                                     surface=surface)
                 for f in fs]
    else:
        found = []
        for sector, pb in sector_projected_bands(model, k, surface=surface).items():
            for _, _, fs in surface_state_frequencies(model, k, termination, side=side,
                                                      gaps_hz=searchable_gaps(pb.gaps), sector=sector, surface=surface):
                found += [(f, sector) for f in fs]
    poles = []
    for f, sector in sorted(found, key=lambda item: item[0]):
        if window_hz is not None and not window_hz[0] <= f <= window_hz[1]:
            continue
        in_gap = bool(full.gap_index(f) >= 0)
        poles.append(SurfacePole(frequency_hz=float(f), sector=sector,
                                 in_sector_gap=None if sector is None else True, in_gap=in_gap,
                                 binding="bound" if in_gap else "bound_in_continuum"))
    return poles

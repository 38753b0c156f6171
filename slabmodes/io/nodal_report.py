"""The readable text table of a nodal-ring search (:class:`slabmodes.analysis.nodal.NodalReport`).

``slabmodes nodal`` prints it; ``nodal --output`` and a scene's ``outputs.nodal_lines`` write it as
:data:`TABLE_FILE` beside the JSON form ``NodalReport.to_dict()`` (:data:`REPORT_FILE`).
"""
from __future__ import annotations

import numpy as np

__all__ = ["report_table", "REPORT_FILE", "TABLE_FILE"]

#: File names of the report, the same whichever command writes it (``nodal --output``, a scene).
REPORT_FILE, TABLE_FILE = "nodal_rings.json", "nodal_rings.txt"

#: A Berry phase is printed "pi" within this of pi (phases are exactly 0.0 or pi by construction).
_PI_TOLERANCE = 1e-9


def _phase_text(phase) -> str:
    if phase is None:
        return "undef"
    return "pi" if abs(phase - np.pi) < _PI_TOLERANCE else "0"


def _ring_rows(report) -> list[str]:
    lines = []
    for i, r in enumerate(report.rings):
        bands = ",".join(f"{a}-{b}" for a, b in r.band_pairs)
        c = ", ".join(f"{x:5.2f}" for x in r.centre)
        b = report.berry[i]
        lines.append(f"{i:>2} {r.plane:<10} {bands:<10} {r.frequency_range_khz[0]:8.3f} "
                     f"{r.frequency_range_khz[1]:8.3f} ({c:<18}) {r.copies_in_zone or 0:>6} "
                     f"{len(r.k_pi_over_a):>4} {'yes' if r.closed else 'arc':>6} {r.gap_relative.max():8.1e} "
                     f"{r.kind or '-':<13} {_phase_text(b.get('linking')):>7}/{_phase_text(b.get('unlinked')):<7}")
    return lines


def _section(heading: str, items, row) -> list[str]:
    """``heading`` and one ``row(item)`` a line, or nothing where there are no items."""
    return [heading, *map(row, items)] if items else []


def _k_text(k) -> str:
    return ", ".join(f"{x:6.3f}" for x in k)


def _crossing_row(c) -> str:
    return (f"   ring {c.rings[0]:>2} on {c.line:<10} at ({_k_text(c.k_pi_over_a)}) pi/a, {c.frequency_khz:8.3f} kHz "
            f"(gap {c.gap_relative:.1e})")


def _contact_row(c) -> str:
    dist = "/".join(f"{d:.0e}" for d in c.distance_to_rings)
    return (f"   rings {c.rings[0]:>2} & {c.rings[1]:>2} bands {c.lower_band}-{c.lower_band + 1} at "
            f"({_k_text(c.k_pi_over_a)}) pi/a, {c.frequency_khz:9.4f} kHz (gap {c.gap_relative:.0e}, to rings {dist}), "
            f"on {c.line or 'no named line'}{'' if c.pinned else ' [not pinned]'}")


def _chain_rows(report) -> list[str]:
    return (_section("where rings cross high-symmetry lines:", report.line_crossings, _crossing_row)
            + _section("where rings touch (chain links, refined; distance of the point to each ring):",
                       report.ring_contacts, _contact_row))


def _triple_row(q) -> str:
    return (f"   {q['line']:<10} at ({_k_text(q['k_pi_over_a'])}) pi/a, {q['frequency_khz']:9.4f} kHz, bands "
            f"{'-'.join(str(b) for b in q['bands'])} (spread {q['spread_relative']:.0e})")


def _link_row(q) -> str:
    c = ", ".join(f"{x:5.2f}" for x in q["copy_centre_pi_over_a"])
    return (f"   rings {q['rings'][0]:>2} & {q['rings'][1]:>2} (copy centred at ({c})): linking number "
            f"{q['linking_number']:+.3f}, closest approach {q['min_distance_pi_over_a']:.3f} pi/a")


def _junction_row(j) -> str:
    into = f" -> ring {j['joined_into'][0]}" if j.get("joined_into") else " (not joined)"
    return (f"   arc ends at ({_k_text(j['k_pi_over_a'])}) pi/a on {j['line']}, {j['frequency_khz']:.3f} kHz{into}: "
            f"{j['what']}")


def _topology_rows(report) -> list[str]:
    return (_section("triple points on high-symmetry lines (a band crosses the symmetry-enforced doublet):",
                     report.triple_points, _triple_row)
            + _section("linked rings (Hopf links: Gauss linking number of two closed rings that do not touch):",
                       report.links, _link_row)
            + _section("where open arcs ended (joined into closed curves there):", report.junctions, _junction_row))


def _census_rows(report) -> list[str]:
    lines = []
    for pair, c in report.census.get("pairs", {}).items():
        counts = ", ".join(f"{key} {value}" for key, value in c["counts"].items() if value)
        lines.append(f"census bands {pair}: {c['minima']} grid minima of the gap -> {counts}"
                     + (f"; sheet {c['sheet_khz'][0]:.2f}-{c['sheet_khz'][1]:.2f} kHz" if c.get("sheet_khz") else ""))
    return lines


def report_table(report) -> str:
    """A readable table of the rings, their chain points, triple points, links, junctions and the census."""
    window = report.window_khz
    lines = [f"nodal rings between consecutive bulk bands, window {window[0]:g}-"
             f"{window[1]:g} kHz (paper: (001) 148-152 kHz, (110) 147-157 kHz, two near (111))",
             f"{'#':>2} {'plane':<10} {'bands':<10} {'f_min':>8} {'f_max':>8} {'centre (pi/a)':<22} "
             f"{'copies':>6} {'pts':>4} {'closed':>6} {'max gap':>8} {'kind':<13} {'Berry link/free':>15}"]
    return "\n".join(lines + _ring_rows(report) + _chain_rows(report) + _topology_rows(report) + _census_rows(report))

"""The nodal finder reproduces a stored reference of its own output, to the last printed digit.

``tests/data/nodal_reference.json.gz`` was written by the single-module finder
(``slabmodes/analysis/nodal.py`` at commit 66d3330) before it was split into a
package, with the settings the tests, the CLI default and the fig1d scene use:
the full default search (census, rings, chain points, junctions, triple points,
Hopf link), the mirror-plane-only search of the scene test, the coarse CLI case,
the per-plane rings of ``test_nodal.py`` and its off-plane ring near (111).

Regenerate (``python tests/test_nodal_reference.py``) only for a change that
is meant to change the results, and say so in the commit.
"""
import gzip
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from slabmodes.analysis.nodal import MIRROR_PLANES, find_nodal_rings, find_offplane_rings, find_plane_rings
from slabmodes.io.nodal_report import report_table
from slabmodes.model import GranularModel

REFERENCE = Path(__file__).parent / "data" / "nodal_reference.json.gz"
# On the machine that wrote the reference the output is bit-identical (measured: every number equal).
# The tolerance only absorbs last-digit rounding of another BLAS/LAPACK: 1e-9 relative is far below
# every printed digit (the table, compared exactly, prints at most 7 significant digits), and 1e-12
# absolute covers gaps of order 1e-16 and coordinates that are zero by symmetry.
RTOL, ATOL = 1e-9, 1e-12


def _ring(r) -> dict:
    return {"plane": r.plane, "closed": bool(r.closed),
            "sectors": None if r.sectors is None else [int(x) for x in r.sectors],
            "k_pi_over_a": r.k_pi_over_a.tolist(), "frequency_khz": r.frequency_khz.tolist(),
            "gap_relative": r.gap_relative.tolist(), "lower_band": [int(x) for x in r.lower_band],
            "kind": r.kind, "winding": r.winding.tolist(), "sheet_fraction": r.sheet_fraction,
            "normal": None if r.normal is None else r.normal.tolist(), "family": r.family,
            "copies_in_zone": r.copies_in_zone,
            "radius_range": None if r.radius_range is None else list(r.radius_range),
            "angle_to_111_deg": r.angle_to_111_deg, "joined_from": list(r.joined_from) or None}


#: Keys of the reference's ring records that echoed search settings in the old ``info`` dict (the grid
#: spacing of plane rings, the trace step of off-plane rings, "about": "L" of the face ring): settings,
#: not results, and no longer stored on the ring.
_SETTINGS_ECHOED = ("grid_spacing", "trace_step", "about")


def _without_settings(doc):
    if isinstance(doc, dict):
        return {key: _without_settings(value) for key, value in doc.items()
                if not (key in _SETTINGS_ECHOED and "k_pi_over_a" in doc and "lower_band" in doc)}
    if isinstance(doc, list):
        return [_without_settings(x) for x in doc]
    return doc


def _report(report) -> dict:
    return {"to_dict": report.to_dict(), "table": report_table(report), "rings": [_ring(r) for r in report.rings]}


def _plane_and_offplane(model) -> tuple[dict, dict]:
    planes, avoid = {}, []
    for name in MIRROR_PLANES:
        rings, rejected = find_plane_rings(model, name, spacing=0.025)
        planes[name] = {"rings": [_ring(r) for r in rings], "rejected": rejected}
        avoid += rings
    rings, rejected = find_offplane_rings(model, (145.0, 148.0), avoid=avoid, spacing=0.025,
                                          slices=[(np.array([1.0, 1.0, 1.0]), 1.7)])
    return planes, {"rings": [_ring(r) for r in rings], "rejected": rejected}


def _documents() -> dict:
    model = GranularModel()
    planes, offplane = _plane_and_offplane(model)
    return {"default": _report(find_nodal_rings()),
            "planes_only": _report(find_nodal_rings(full_zone=False)),
            "cli_small": _report(find_nodal_rings(model, (149.0, 150.0), spacing=0.2, full_zone=False)),
            "plane_rings": planes, "offplane_111": offplane}


def _json(doc):
    """What a JSON reader sees (tuples -> lists, numpy scalars -> float)."""
    return json.loads(json.dumps(doc, allow_nan=False, default=float, ensure_ascii=False))


def _assert_same(new, ref, where="") -> None:
    """Same structure, keys, strings and booleans; numbers within RTOL/ATOL."""
    if isinstance(ref, dict):
        assert isinstance(new, dict) and list(new) == list(ref), (where, sorted(set(new) ^ set(ref)))
        for key in ref:
            _assert_same(new[key], ref[key], f"{where}.{key}")
    elif isinstance(ref, list):
        assert isinstance(new, list) and len(new) == len(ref), (where, len(new), len(ref))
        if ref and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in ref) and \
                all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in new):
            assert np.allclose(new, ref, rtol=RTOL, atol=ATOL), (where, np.max(np.abs(np.subtract(new, ref))))
            return
        for i, (a, b) in enumerate(zip(new, ref)):
            _assert_same(a, b, f"{where}[{i}]")
    elif isinstance(ref, float) and not isinstance(new, bool) and isinstance(new, (int, float)):
        assert abs(new - ref) <= ATOL + RTOL * abs(ref), (where, new, ref)
    else:
        assert type(new) is type(ref) and new == ref, (where, new, ref)


@pytest.fixture(scope="module")
def reference() -> dict:
    """Read-only: JSON data loaded once (each test compares, none modifies it)."""
    with gzip.open(REFERENCE, "rt", encoding="utf-8") as fh:
        return _without_settings(json.load(fh))


@pytest.mark.parametrize("case", ["default", "planes_only"])
def test_report_equals_the_stored_reference(reference, case):
    report = find_nodal_rings() if case == "default" else find_nodal_rings(full_zone=False)
    new = _json(_report(report))
    assert new["table"] == reference[case]["table"]  # the printed digits, exactly
    _assert_same(new, reference[case], case)


def test_small_cli_search_equals_the_stored_reference(reference):
    report = find_nodal_rings(GranularModel(), (149.0, 150.0), spacing=0.2, full_zone=False)
    new = _json(_report(report))
    assert new["table"] == reference["cli_small"]["table"]
    _assert_same(new, reference["cli_small"], "cli_small")


def test_plane_and_offplane_rings_equal_the_stored_reference(reference):
    planes, offplane = _json(_plane_and_offplane(GranularModel()))
    _assert_same(planes, reference["plane_rings"], "plane_rings")
    _assert_same(offplane, reference["offplane_111"], "offplane_111")


def test_comparison_is_not_vacuous(reference):
    """The checker fails on a changed last digit, a changed key and a changed string."""
    ref = reference["default"]["to_dict"]
    ring = dict(ref["rings"][0], length_pi_over_a=ref["rings"][0]["length_pi_over_a"] * (1 + 1e-7))
    with pytest.raises(AssertionError):
        _assert_same(ring, ref["rings"][0])
    with pytest.raises(AssertionError):
        _assert_same({**ref["census"], "extra": 1}, ref["census"])
    with pytest.raises(AssertionError):
        _assert_same(dict(ref["rings"][0], kind="line"), ref["rings"][0])
    assert ref["links"] and ref["ring_contacts"] and ref["census"]["pairs"]


if __name__ == "__main__":  # pragma: no cover - regenerates the reference (see the module text)
    text = json.dumps(_documents(), allow_nan=False, default=float, ensure_ascii=False)
    with gzip.open(sys.argv[1] if len(sys.argv) > 1 else REFERENCE, "wt", encoding="utf-8") as fh:
        fh.write(text)

"""The nodal finder reproduces a stored reference of its own output, to justified tolerances.

``tests/data/nodal_reference.json.gz`` was written by the single-module finder
(``slabmodes/analysis/nodal.py`` at commit 66d3330) before it was split into a
package, with the settings the tests, the CLI default and the fig1d scene use:
the full default search (census, rings, chain points, junctions, triple points,
Hopf link), the mirror-plane-only search of the scene test, the coarse CLI case,
the per-plane rings of ``test_nodal.py`` and its off-plane ring near (111).

The comparison is of numbers at tolerances set by how each is computed, never of
printed digits: another CPU's BLAS kernels (``OPENBLAS_CORETYPE=Haswell``,
``Sandybridge``) change the last bits of every eigenvalue, which moves points on
rings by up to 3e-9 pi/a, turns a relative gap of 0 into 2e-16 in the table, and
lets the adaptive tracer of an off-plane ring take other steps (315 instead of 316
points on the same curve).  What the search only tallies on the way (rejected
seeds, census minima, where rings touch or cross lines: decisions at ties of
rounding-level gaps, which differed by 1-4 entries between core types) is not
part of the reference.

Regenerate (``python tests/test_nodal_reference.py``) only for a change that
is meant to change the results, and say so in the commit.
"""
from copy import deepcopy
import gzip
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from slabmodes.analysis.nodal import MIRROR_PLANES, find_nodal_rings, find_offplane_rings, find_plane_rings
from slabmodes.io.nodal_report import report_table
from slabmodes.model import GranularModel

REFERENCE = Path(__file__).parent / "data" / "nodal_reference.json.gz"
#: Points on rings and lines are Newton roots accepted at a splitting of ACCEPT_FACTOR * rtol = 1e-10
#: of omega^2 (analysis/nodal/_core.py); a conical splitting grows by O(1) relative per pi/a, so they
#: sit within about 1e-9 pi/a (measured: 2.9e-9 between core types): 1e-8 pi/a.
K_ATOL = 1e-8
#: Frequencies at those points: the same 1e-10 relative of omega^2 (measured 5e-10 in kHz): 1e-8.
FREQUENCY_RTOL = 1e-8
ANGLE_ATOL_DEG = 5e-6
#: A link's closest approach and copy centre are taken over the two rings' polylines: resampled by the
#: tracer (steps up to 0.035 pi/a in the reference) they move by O(h^2) and O(h) (measured 9e-5, 1.5e-3).
LINK_SAMPLING_ATOL = 5e-3
#: Other numbers (lengths, phases, angles, distances): 1e-9 relative, and 1e-12 absolute for relative
#: gaps of order 1e-16 and coordinates that are zero by symmetry.
RTOL, ATOL = 1e-9, 1e-12
#: What the search tallies on the way (see the module text): not results.
_SEARCH_TALLIES = ("line_crossings", "ring_contacts", "rejected", "minima", "counts", "new_points", "min_gap_khz")
#: Fields of a traced ring that depend on where its tracer put its points (compared as a curve instead).
_SAMPLED = ("n_points", "k_pi_over_a", "frequency_khz", "gap_relative", "lower_band", "sectors", "winding",
            "centre_pi_over_a", "normal", "length_pi_over_a", "trace_step_pi_over_a", "angle_to_111_deg",
            "max_gap_relative", "frequency_range_khz", "copy_centre_pi_over_a", "min_distance_pi_over_a")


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


def _tolerance(where: str) -> tuple[float, float]:
    """(rtol, atol) of the number at ``where`` (its key path)."""
    key = where.rsplit(".", 1)[-1].split("[", 1)[0]
    if key.endswith("_pi_over_a") or "distance" in key:  # positions and distances in k (pi/a)
        return 0.0, K_ATOL
    if key.endswith("_khz"):
        return FREQUENCY_RTOL, ATOL
    if key.endswith("_deg"):  # directions of rings: K_ATOL over radii above 1/8 pi/a, 8e-8 rad
        return 0.0, ANGLE_ATOL_DEG
    return RTOL, ATOL


def _numbers(x) -> bool:
    return isinstance(x, list) and bool(x) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x)


def _assert_same(new, ref, where="") -> None:
    """Same structure, keys, strings and booleans; numbers within their tolerance (:func:`_tolerance`)."""
    if isinstance(ref, dict):
        assert isinstance(new, dict) and list(new) == list(ref), (where, sorted(set(new) ^ set(ref)))
        if "frequency_khz" in ref and _numbers(ref.get("k_pi_over_a", [[0]])[0]) \
                and len(new.get("k_pi_over_a", ())) != len(ref["k_pi_over_a"]):
            _assert_same_curve(new, ref, where)  # the tracer took other steps along the same ring
            return
        if "linking_number" in ref:  # a link: its closest approach and copy centre come from the polylines
            for key in ("min_distance_pi_over_a", "copy_centre_pi_over_a"):
                assert np.allclose(new[key], ref[key], rtol=0, atol=LINK_SAMPLING_ATOL), (where, key)
        for key in ref:
            if key not in _SEARCH_TALLIES and not ("linking_number" in ref and key in _SAMPLED):
                _assert_same(new[key], ref[key], f"{where}.{key}")
    elif isinstance(ref, list):
        assert isinstance(new, list) and len(new) == len(ref), (where, len(new), len(ref))
        if _numbers(ref) and _numbers(new):
            rtol, atol = _tolerance(where)
            assert np.allclose(new, ref, rtol=rtol, atol=atol), (where, np.max(np.abs(np.subtract(new, ref))))
            return
        for i, (a, b) in enumerate(zip(new, ref)):
            _assert_same(a, b, f"{where}[{i}]")
    elif isinstance(ref, float) and not isinstance(new, bool) and isinstance(new, (int, float)):
        if where.endswith("linking_number"):
            # a Gauss integral over the polylines: an integer up to their discretisation (1.4e-4 here),
            # its sign the choice of the two orientations
            assert round(abs(new)) == round(abs(ref)) and abs(abs(new) - round(abs(new))) <= 1e-2, (where, new, ref)
            return
        rtol, atol = _tolerance(where)
        assert abs(new - ref) <= atol + rtol * abs(ref), (where, new, ref)
    else:
        assert type(new) is type(ref) and new == ref, (where, new, ref)


def _assert_same_curve(new: dict, ref: dict, where: str) -> None:
    """A traced ring sampled at other points: the same curve, and the same of everything else.

    A chord of length h lies within h^2 / (8 R) of a curve of radius R; with the reference's step
    (about 0.02 pi/a) and radii above 1/8 pi/a, h^2 bounds the distance of every point of one polyline
    to the other.  Vertex means (centre, normal) move by O(h) with the sampling; the length by O(h^2).
    """
    a, b = np.asarray(new["k_pi_over_a"]), np.asarray(ref["k_pi_over_a"])
    closed = bool(ref["closed"])
    h = float(np.linalg.norm(np.diff(np.vstack([b, b[:1]]) if closed else b, axis=0), axis=1).max())  # longest chord
    for p, q in ((a, b), (b, a)):
        assert _distance_to_polyline(p, q, closed=closed).max() <= h ** 2, (where, "curve")
    if "length_pi_over_a" in ref:
        assert abs(new["length_pi_over_a"] - ref["length_pi_over_a"]) <= h ** 2 * ref["length_pi_over_a"], where
    for key in ("centre_pi_over_a", "normal"):
        if ref.get(key) is not None:
            assert np.allclose(new[key], ref[key], atol=h), (where, key)
    f_new, f_ref = (np.asarray(new.get("frequency_range_khz") or [min(x["frequency_khz"]), max(x["frequency_khz"])])
                    for x in (new, ref))
    assert np.allclose(f_new, f_ref, rtol=h ** 2), where
    for key in ref:
        if key not in _SAMPLED and key not in _SEARCH_TALLIES:
            _assert_same(new[key], ref[key], f"{where}.{key}")


def _distance_to_polyline(points: np.ndarray, vertices: np.ndarray, closed: bool) -> np.ndarray:
    """Distance of every point (m, 3) to the polyline through ``vertices`` (n, 3), vectorised."""
    ends = np.roll(vertices, -1, axis=0) if closed else vertices[1:]
    starts = vertices if closed else vertices[:-1]
    d = ends - starts
    t = np.einsum("msk,sk->ms", points[:, None, :] - starts[None], d) / np.maximum(np.einsum("sk,sk->s", d, d), 1e-300)
    foot = starts[None] + np.clip(t, 0.0, 1.0)[..., None] * d[None]
    return np.linalg.norm(points[:, None, :] - foot, axis=2).min(axis=1)


def _table_rings(table: str) -> list[str]:
    """The ring rows of a printed report (what follows lists the tallied line crossings and contacts)."""
    lines = table.splitlines()
    end = next((i for i, line in enumerate(lines) if line.startswith("where ")), len(lines))
    return lines[:end]


_NUMBER = re.compile(r"[-+]?\d+\.?\d*(?:e[-+]\d+)?")


def _assert_same_rows(new: list[str], ref: list[str]) -> None:
    """Same words and layout; every printed number within one unit of its last printed digit (a value
    at a rounding boundary prints either way), or within ATOL for relative gaps of rounding size."""
    assert len(new) == len(ref), (len(new), len(ref))
    for a, b in zip(new, ref):
        assert _NUMBER.sub("#", a) == _NUMBER.sub("#", b), (a, b)
        for x, y in zip(_NUMBER.findall(a), _NUMBER.findall(b)):
            mantissa, _, exponent = y.partition("e")
            decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
            unit = 10.0 ** (-decimals + (int(exponent) if exponent else 0))
            assert abs(float(x) - float(y)) <= max(unit, ATOL) * (1 + 1e-9), (a, b, x, y)


@pytest.fixture(scope="module")
def _reference_once() -> dict:
    """The stored JSON reference, loaded once for the module."""
    with gzip.open(REFERENCE, "rt", encoding="utf-8") as fh:
        return _without_settings(json.load(fh))


@pytest.fixture
def reference(_reference_once) -> dict:
    """A deep copy per test: a test that changed the nested dicts would change the others' reference."""
    return deepcopy(_reference_once)


@pytest.mark.parametrize("case", ["default", "planes_only"])
def test_report_equals_the_stored_reference(reference, case):
    report = find_nodal_rings() if case == "default" else find_nodal_rings(full_zone=False)
    new = _json(_report(report))
    # the table prints the report compared below; its ring section has the same rows
    _assert_same_rows(_table_rings(new["table"]), _table_rings(reference[case]["table"]))
    _assert_same({k: v for k, v in new.items() if k != "table"},
                 {k: v for k, v in reference[case].items() if k != "table"}, case)


def test_small_cli_search_equals_the_stored_reference(reference):
    report = find_nodal_rings(GranularModel(), (149.0, 150.0), spacing=0.2, full_zone=False)
    new = _json(_report(report))
    _assert_same_rows(_table_rings(new["table"]), _table_rings(reference["cli_small"]["table"]))
    _assert_same({k: v for k, v in new.items() if k != "table"},
                 {k: v for k, v in reference["cli_small"].items() if k != "table"}, "cli_small")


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
    ring = ref["rings"][9]  # a traced ring: a point moved off the curve by more than the chord bound
    k = np.array(ring["k_pi_over_a"])
    k[5] += 2 * np.linalg.norm(np.diff(k, axis=0), axis=1).max() ** 2
    with pytest.raises(AssertionError):
        _assert_same(dict(ring, k_pi_over_a=k[:-1].tolist(), n_points=ring["n_points"] - 1), ring)
    assert ref["links"] and ref["ring_contacts"] and ref["census"]["pairs"]


if __name__ == "__main__":  # pragma: no cover - regenerates the reference (see the module text)
    text = json.dumps(_documents(), allow_nan=False, default=float, ensure_ascii=False)
    with gzip.open(sys.argv[1] if len(sys.argv) > 1 else REFERENCE, "wt", encoding="utf-8") as fh:
        fh.write(text)

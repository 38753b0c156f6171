"""Nodal results are immutable, built anew with dataclasses.replace; the one grid-minimum stencil."""
import dataclasses
import itertools

import numpy as np
import pytest

from slabmodes.analysis.nodal import ChainPoint, NodalReport, NodalRing, classify_ring, ring_copies
from slabmodes.analysis.nodal._grid import local_minima
from slabmodes.io.nodal_report import report_table


def _ring(**fields) -> NodalRing:
    """A small closed ring around X in the (001) plane (made-up frequencies: the checks are on the object)."""
    phi = 2 * np.pi * np.arange(16) / 16
    k = np.stack([2.0 + 0.1 * np.cos(phi), 0.1 * np.sin(phi), np.zeros(16)], axis=1)
    return NodalRing("(001)", k, np.full(16, 150.0), np.zeros(16), np.full(16, 5), True, (1, 2), **fields)


def test_ring_arrays_are_read_only_copies():
    k = np.zeros((4, 3))
    ring = NodalRing("(001)", k, np.zeros(4), np.zeros(4), np.full(4, 5), True)
    k[0, 0] = 1.0  # the caller's array stays the caller's
    assert ring.k_pi_over_a[0, 0] == 0.0
    for name in ("k_pi_over_a", "frequency_khz", "gap_relative", "lower_band", "winding"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(ring, name)[0] = 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        ring.kind = "line"
    assert not hasattr(ring, "info")


def test_new_rings_by_replace_leave_the_original_alone():
    ring = _ring()
    moved = ring.transformed(np.diag([-1.0, 1.0, 1.0]), np.array([4.0, 0.0, 0.0]))
    assert np.allclose(moved.centre, [2.0, 0.0, 0.0]) and np.allclose(ring.centre, [2.0, 0.0, 0.0])
    assert moved.k_pi_over_a[0, 0] == pytest.approx(1.9) and ring.k_pi_over_a[0, 0] == pytest.approx(2.1)
    tagged = dataclasses.replace(ring, kind="line", family=3)
    assert (tagged.kind, tagged.family) == ("line", 3) and (ring.kind, ring.family) == ("", None)
    copies = ring_copies(ring)
    assert copies and all(c.copy_of is not None for c in copies) and ring.copy_of is None
    R, shift = copies[-1].copy_of
    assert np.allclose(ring.k_pi_over_a @ R.T + shift, copies[-1].k_pi_over_a)


def test_classify_ring_returns_a_new_ring(model):
    ring = _ring()
    classified = classify_ring(model, ring)
    assert classified is not ring and ring.kind == "" and ring.sheet_fraction is None
    assert classified.kind in ("line", "sheet section", "mixed") and 0.0 <= classified.sheet_fraction <= 1.0


def test_report_holds_tuples_and_prints_its_table():
    ring = _ring(kind="line", copies_in_zone=3)
    point = ChainPoint(np.array([2.1, 0.0, 0.0]), 150.0, 0.0, "X–W (Z)", [0], lower_band=5)
    report = NodalReport([ring], [point], [], [{"linking": np.pi, "unlinked": 0.0}], [140.0, 160.0])
    assert isinstance(report.rings, tuple) and isinstance(point.rings, tuple)
    with pytest.raises(ValueError, match="read-only"):
        point.k_pi_over_a[0] = 0.0
    table = report_table(report)
    assert " 0 (001)      5-6 " in table and "pi/0" in table and "ring  0 on X–W (Z)" in table
    assert report.to_dict()["rings"][0]["kind"] == "line"


def _brute_minima(values):
    out = np.zeros(values.shape, dtype=bool)
    for idx in itertools.product(*(range(1, n - 1) for n in values.shape)):
        out[idx] = all(values[idx] <= values[tuple(i + o for i, o in zip(idx, off))]
                       for off in itertools.product((-1, 0, 1), repeat=values.ndim) if any(off))
    return out


@pytest.mark.parametrize("shape", [(9, 11), (6, 7, 5)])
def test_local_minima_stencil_matches_brute_force(rng, shape):
    values = rng.integers(0, 4, size=shape).astype(float)  # few levels: many ties (<= counts them)
    values[(0,) * len(shape)] = np.inf  # unsampled points, as in the census wedge
    expected = _brute_minima(values)
    assert expected.any() and not expected.all()
    assert np.array_equal(local_minima(values), expected)

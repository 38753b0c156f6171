"""classify_modes of a thick slab computes the bulk evidence (projected bands, Zak phases, the surface
states of the gaps its modes are in) on a thread beside the modes' metrics
(:data:`slabmodes.analysis.classify.OVERLAP_MIN_VECTOR_ENTRIES`): the records are those of the serial order."""
import json
import threading

import numpy as np
import pytest

from slabmodes.analysis import Thresholds, bulk_evidence, classify as C
from slabmodes.assembly import Slab
from slabmodes.errors import ParameterError
from slabmodes.solvers import solve

CASES = [  # (layers, k∥, window kHz, top, bottom, cut): a mirror line, off one, fixed/wall, (110), (111)
    (60, (1.9, 0.0), (138.5, 145.4), "free", "free", "001"),
    (40, (1.2, 0.3), (120.0, 150.0), "fixed", "free", "001"),
    (30, (1.2, 0.0), (110.0, 150.0), "free", "wall", "110"),
    (25, (0.5, 0.0), (100.0, 150.0), "free", "free", "111"),
]


def _records(slab, k, modes, threshold, monkeypatch, **options):
    monkeypatch.setattr(C, "OVERLAP_MIN_VECTOR_ENTRIES", threshold)
    out = C.classify_modes(slab, k, modes.frequencies_hz, modes.vectors.copy(), **options).records()
    return json.dumps(out, default=str)  # NaN and None spelt out: compared exactly


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[5]}-{c[3]}-{c[4]}-{c[1][0]}-{c[1][1]}")
def test_beside_equals_serial(case, monkeypatch):
    n, k, window, top, bottom, cut = case
    slab = Slab(n, top=top, bottom=bottom, surface=cut).finalized()
    modes = solve(slab, k, window, vectors=True)
    serial = _records(slab, k, modes, 1 << 62, monkeypatch)
    assert _records(slab, k, modes, 0, monkeypatch) == serial
    # With the bulk evidence given (only the persistence check runs beside the modes).
    bulk = bulk_evidence(slab.model, k, surface=cut)
    assert _records(slab, k, modes, 0, monkeypatch, bulk=bulk) == serial
    assert _records(slab, k, modes, 0, monkeypatch, persistence=False,
                    thresholds=Thresholds(require_persistence=False)) == \
        _records(slab, k, modes, 1 << 62, monkeypatch, persistence=False)


def test_beside_error_leaves_no_thread(monkeypatch):
    monkeypatch.setattr(C, "OVERLAP_MIN_VECTOR_ENTRIES", 0)
    slab = Slab(20).finalized()
    with pytest.raises(ParameterError, match="vectors must have shape"):
        C.classify_modes(slab, [1.9, 0.0], [140e3, 141e3], np.zeros((slab.n_dof + 6, 2)))
    assert not any(t.name == "slabmodes-bulk-evidence" and t.is_alive() for t in threading.enumerate())


def test_gaps_not_searched_beside_are_searched_after(monkeypatch):
    """The search beside the modes covers the gaps of the given frequencies; a gap it did not settle
    (here: it failed) is searched once the rotated modes say which gaps they use."""
    from slabmodes.errors import ConvergenceError

    slab = Slab(60).finalized()
    k = (1.9, 0.0)
    modes = solve(slab, k, (138.5, 145.4), vectors=True)
    serial = _records(slab, k, modes, 1 << 62, monkeypatch)
    real, calls = C.surface_states_by_termination, []

    def first_fails(*args, **kwargs):
        calls.append(threading.current_thread().name)
        if len(calls) == 1:
            raise ConvergenceError("a gap the search beside could not settle")
        return real(*args, **kwargs)

    monkeypatch.setattr(C, "surface_states_by_termination", first_fails)
    assert _records(slab, k, modes, 0, monkeypatch) == serial
    assert calls == ["slabmodes-bulk-evidence", threading.current_thread().name]

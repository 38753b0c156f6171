"""The planner (:func:`slabmodes.solvers._plan.route`) and the strategies of the scipy chain it picks.

The route table is checked answer by answer; then the two routes that only run when the sector engine
declines a window (an edge within rounding of a sector eigenvalue: dense LAPACK up to
``DENSE_FALLBACK_MAX_DOF``, ARPACK on the whole matrix above) are forced and compared with dense LAPACK.
"""
import numpy as np
import pytest

from slabmodes.assembly import Slab
from slabmodes.errors import ParameterError
from slabmodes.solvers import _plan, solve
from slabmodes.solvers._plan import (DENSE_FALLBACK_MAX_DOF, DENSE_MAX_DOF, DENSE_SLICE_MAX_DOF, DENSE_WIDE_MAX_DOF,
                                     INVERSE_MAX_MODES, INVERSE_MIN_DOF, ROUTES, route)


def test_route_table_of_the_scipy_chain():
    real = dict(window=True, layered=True)
    assert route("scipy", 60, **real) == route("scipy", 10 ** 6, **real) == "engine"
    assert route("scipy", 60, window=False, layered=True) == "engine"  # (the whole spectrum: LAPACK per sector)
    assert route("scipy", 600, window=False, layered=True, complex_=True) == "dense"
    # the engine declined: dense LAPACK while it is affordable, then ARPACK (or inverse iteration) on the whole
    assert route("scipy", DENSE_FALLBACK_MAX_DOF, **real, engine_declined=True) == "dense"
    big = DENSE_FALLBACK_MAX_DOF + 6
    assert route("scipy", big, **real, engine_declined=True, method="layered", count=4) == "arpack"
    assert route("scipy", big, **real, engine_declined=True, count=4) == "inverse"
    assert route("scipy", big, **real, engine_declined=True, count=INVERSE_MAX_MODES + 1) == "arpack"
    # complex Hermitian (111) windows: inverse iteration for few modes in a long slab, else ARPACK
    cplx = dict(window=True, layered=True, complex_=True)
    assert route("scipy", INVERSE_MIN_DOF, **cplx) == "count"  # (the inverse rule needs the count)
    assert route("scipy", INVERSE_MIN_DOF, **cplx, count=INVERSE_MAX_MODES) == "inverse"
    assert route("scipy", INVERSE_MIN_DOF - 6, **cplx, count=2) == "arpack"
    assert route("scipy", INVERSE_MIN_DOF - 6, **cplx, count=2, inverse_min_dof=600) == "inverse"
    assert route("scipy", DENSE_SLICE_MAX_DOF + 6, **cplx, method="inverse") == "inverse"
    assert route("scipy", 10 ** 5, window=True, layered=False, count=2) == "arpack"  # (no blocks: no cyclic reduction)
    # a forced method is what runs
    assert route("scipy", 10 ** 5, **real, method="arpack", count=2) == "arpack"
    assert route("scipy", 600, **real, method="inverse") == "inverse"
    for answer in ("engine", "dense", "arpack", "inverse", "count"):
        assert answer in ROUTES


def test_route_table_of_auto():
    assert route("auto", DENSE_MAX_DOF, window=True, layered=True) == "dense"
    assert route("auto", DENSE_MAX_DOF + 6, window=False, layered=True) == "engine"
    assert route("auto", 10 ** 4, window=False, layered=True, complex_=True) == "dense"
    # up to DENSE_WIDE_MAX_DOF the share of the spectrum decides: the count first
    assert route("auto", DENSE_WIDE_MAX_DOF, window=True, layered=True) == "count"
    assert route("auto", DENSE_WIDE_MAX_DOF, window=True, layered=True, count=DENSE_WIDE_MAX_DOF // 2) == "dense"
    assert route("auto", DENSE_WIDE_MAX_DOF, window=True, layered=True, count=4) == "engine"
    assert route("auto", DENSE_WIDE_MAX_DOF + 6, window=True, layered=True) == "engine"
    assert route("auto", DENSE_WIDE_MAX_DOF + 6, window=True, layered=True, complex_=True) == "arpack"


def _declining(monkeypatch):
    """The sector engine declines every window (as it does for an edge on a sector eigenvalue)."""
    import slabmodes.solvers._interface as interface
    import slabmodes.solvers._scipy as scipy_backend

    for module in (interface, scipy_backend):
        monkeypatch.setattr(module, "layered_result", lambda *args, **kwargs: None)


@pytest.mark.parametrize("fallback_max_dof,strategy", [(DENSE_FALLBACK_MAX_DOF, "dense LAPACK"),
                                                       (0, "ARPACK")])
def test_a_window_the_engine_declines_is_solved_whole(monkeypatch, fallback_max_dof, strategy):
    _declining(monkeypatch)
    monkeypatch.setattr(_plan, "DENSE_FALLBACK_MAX_DOF", fallback_max_dof)
    slab = Slab(40, "wall", "free").finalized()
    for k, window in (((1.9, 0.0), (138.5, 145.4)), ((0.7, 0.4), (120.0, 150.0))):
        got = solve(slab, k, window, backend="scipy")
        ref = solve(slab, k, window, backend="dense")
        assert got.info["layered_fallbacks"] == 1 and strategy in got.info["method"]
        assert got.certified_count == len(got) == len(ref)
        np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=1e-10)
        assert got.residuals.max() <= 1e-10


def test_odd_110_slab_above_the_wide_limit_without_vectors():
    """Its block tables are padded (two-layer blocks, odd N): not the engine's; the ARPACK strategy solves it."""
    slab = Slab(101, "free", "fixed", surface="110").finalized()
    assert slab.n_dof > DENSE_WIDE_MAX_DOF
    for backend in ("auto", "scipy"):
        got = solve(slab, (0.5, 0.3), (120.0, 140.0), backend=backend, vectors=False)
        ref = solve(slab, (0.5, 0.3), (120.0, 140.0), backend="dense", vectors=False)
        assert got.certified_count == len(got) == len(ref) > 0
        np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=1e-10)


def test_retired_option_is_refused():
    with pytest.raises(ParameterError, match="split_sectors"):
        solve(Slab(30).finalized(), (1.9, 0.0), (138.5, 145.4), backend="scipy", split_sectors=False)


@pytest.mark.parametrize("complex_", [False, True])
def test_a_matrix_without_a_narrow_band_is_counted_by_pivoted_ldl(complex_):
    import scipy.sparse as sp

    from slabmodes.solvers import solve_matrix
    from slabmodes.solvers._arpack import certified_counts

    rng = np.random.default_rng(5)
    A = rng.standard_normal((200, 200)) + (1j * rng.standard_normal((200, 200)) if complex_ else 0.0)
    A = A + A.conj().T
    A += (abs(np.linalg.eigvalsh(A)[0]) + 1.0) * np.eye(200)  # positive: real frequencies
    w = np.linalg.eigvalsh(A)
    edges = [0.5 * (w[40] + w[41]), 0.5 * (w[60] + w[61])]
    counts, _, how = certified_counts(sp.csr_matrix(A), edges)
    assert "dense LDL^T" in how and counts.tolist() == [41, 61]
    window_hz = tuple(np.sqrt(edges) / (2 * np.pi))
    got = solve_matrix(sp.csr_matrix(A), np.ones(200), window_hz, backend="scipy")
    ref = solve_matrix(sp.csr_matrix(A), np.ones(200), window_hz, backend="dense")
    assert got[3] == len(got[0]) == len(ref[0]) == 20
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-10)

"""The slepc backend's sector route (SLEPc per symmetry sector: inverse + Rayleigh-quotient iteration for isolated
eigenvalues, Krylov-Schur for clusters, compiled or PETSc LDL^T) against dense."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

from _adapters import assert_same_window, slab_windows

from slabmodes.assembly import Slab
from slabmodes.errors import ParameterError
from slabmodes.solvers import solve, solve_path

from slabmodes.solvers._slepc import available

pytestmark = pytest.mark.skipif(not available(), reason="petsc4py/slepc4py not installed")

TERMS = ("free", "wall", "fixed")
RTOL = 1e-10
SECTOR_METHOD = "symmetry sectors"


def _check(slab, k, window_khz, **options):
    """slepc (sector route) and dense agree: frequencies, counts, residuals, M-orthonormal vectors, subspace."""
    from slabmodes.solvers._plan import SLEPC_DENSE_MAX_DOF

    got = solve(slab, k, window_khz, backend="slepc", **options)
    ref = solve(slab, k, window_khz, backend="dense")
    if slab.n_dof <= SLEPC_DENSE_MAX_DOF:
        assert "dense LAPACK" in got.info["method"], got.info
    elif len(ref):
        assert SECTOR_METHOD in got.info["method"], got.info
    assert_same_window(got, ref, slab, RTOL)
    return got


@pytest.mark.parametrize("top", TERMS)
@pytest.mark.parametrize("bottom", TERMS)
def test_every_termination_pair_against_dense(top, bottom):
    slab = Slab(61, top, bottom).finalized()
    for k in ((1.9, 0.0), (0.7, 0.3)):
        _check(slab, k, (120.0, 150.0))


@pytest.mark.parametrize("layers", [1, 2, 3, 8, 40, 61, 80])
def test_thin_and_thick_slabs_odd_and_even_folds(layers):
    slab = Slab(layers, "fixed", "fixed").finalized()
    for k in ((1.0, 0.0), (0.4, 0.9)):
        _check(slab, k, (130.0, 150.0))  # (sectors of at most 200 DOF holding 20 % of the window: LAPACK)
        if layers >= 61:  # sectors above SLEPC_LAPACK_MAX_ORDER, few modes each: SLEPc's iterations ran
            got = _check(slab, k, (138.5, 145.4))
            assert got.info["iterations"] > 0 and "SLEPc" in got.info["method"]


def test_many_modes_per_sector_are_sliced_by_inertia():
    """91 modes at N = 200 (37 per large sector): by default every eigenvalue is isolated by Sylvester counts
    and solved by RQI; with -eps_* options (the Krylov-Schur route) the sectors are cut into slices of at most
    max_slice_modes modes."""
    from slabmodes.solvers._slepc import petsc_modules

    slab = Slab(200).finalized()
    got = _check(slab, (1.0, 0.0), (138.5, 145.4))
    assert got.info["symmetry_sector_counts"] == [37, 37, 9, 8]
    assert got.info["slices"] == got.info["rqi_solves"] == 91 and "rqi_to_krylov_schur" not in got.info
    PETSc, _ = petsc_modules()
    opts = PETSc.Options()
    opts["eps_tol"] = 1e-13
    try:
        ks = _check(slab, (1.0, 0.0), (138.5, 145.4))
        small = solve(slab, (1.0, 0.0), (138.5, 145.4), backend="slepc", max_slice_modes=5)
    finally:
        opts.delValue("-eps_tol")
    assert ks.info["slices"] >= 2 + 2 * 2 and "rqi_solves" not in ks.info  # the 37-mode sectors: two slices or more
    assert small.info["slices"] > ks.info["slices"] and small.residuals.max() <= 1e-12
    np.testing.assert_allclose(small.frequencies_hz, got.frequencies_hz, rtol=RTOL)


@pytest.mark.parametrize("layers", [24, 30, 60])
def test_near_degenerate_surface_pairs_in_one_sector(layers, monkeypatch):
    """Without the layer-reversal fold, a sector holds both surfaces: their surface states form pairs split by
    1e-8 (N = 24), 3e-10 (N = 30) or nothing (N = 60, one cluster).  Pairs apart by more than CLUSTER_RTOL are
    cut apart by Sylvester counts and each solved by the varying-shift RQI, which must land on its own member;
    closer ones are one Krylov-Schur slice.  Either way: exactly the window's modes, orthonormal, as dense."""
    import functools

    from slabmodes.solvers import _layered

    monkeypatch.setattr(_layered, "sectors_of", functools.partial(_layered.sectors_of, fold=False))
    slab = Slab(layers).finalized()
    ref = solve(slab, (1.9, 0.0), (138.5, 145.4), backend="dense")
    split = np.diff(ref.frequencies_hz).min() / ref.frequencies_hz.max()
    got = _check(slab, (1.9, 0.0), (138.5, 145.4))
    assert got.info["symmetry_sector_counts"] == [2, 2]
    if split > 1e-10:
        assert got.info["rqi_solves"] == 4 and "rqi_to_krylov_schur" not in got.info
    else:
        assert "Krylov-Schur" in got.info["method"]


def test_python_shell_apply_agrees_with_dense(monkeypatch):
    """The PCPYTHON apply (sectors above COMPILED_SHELL_MAX_ORDER, or no C build) gives the same windows."""
    from slabmodes.solvers import _slepc_sectors
    from slabmodes.solvers._slepc import SlepcWindowSolver

    monkeypatch.setattr(_slepc_sectors, "COMPILED_SHELL_MAX_ORDER", 0)
    slab = Slab(80, "free", "wall").finalized()
    for window in ((138.5, 145.4), (120.0, 150.0)):
        got = _check(slab, (1.9, 0.0), window, solver=SlepcWindowSolver())
        assert got.info["ldl_solves"] > 0


def test_bulk_modes_of_a_thick_slab_on_two_threads():
    """Bulk modes of a 3400-layer slab (20400 DOF: sectors two at a time, PCPYTHON applies; no surface piece
    holds them) against the sector engine, which the other tests hold to dense."""
    slab = Slab(3400).finalized()
    for window in ((100.0, 100.01), (120.0, 120.02)):
        ref = solve(slab, (1.9, 0.0), window, backend="auto")
        got = solve(slab, (1.9, 0.0), window, backend="slepc")
        assert got.certified_count == len(got) == len(ref) >= 2 and "localized_sectors" not in got.info
        np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=RTOL)
        assert got.residuals.max() <= 1e-12


@settings(max_examples=12, deadline=None)
@given(case=slab_windows(max_layers=90))
def test_property_random_stiffness_k_and_window(case):
    _check(*case)


def test_sector_route_and_mumps_agree():
    slab = Slab(50, "free", "fixed").finalized()
    ref = _check(slab, (1.2, 0.0), (130.0, 150.0))
    assert "PCSHELL" in ref.info["factorization"]
    mumps = solve(slab, (1.2, 0.0), (130.0, 150.0), backend="slepc", sectors=False)
    assert "MUMPS" in mumps.info["factorization"] and mumps.certified_count == len(mumps) == len(ref)
    np.testing.assert_allclose(mumps.frequencies_hz, ref.frequencies_hz, rtol=RTOL)


def test_path_reuses_the_sector_solvers_and_agrees_with_dense():
    slab = Slab(30, "free", "free").finalized()
    k = np.column_stack([np.linspace(0.2, 2.0, 6), np.zeros(6)])
    bands = solve_path(slab, k, (130.0, 150.0), backend="slepc", comm=None)
    for i in range(len(k)):
        ref = solve(slab, k[i], (130.0, 150.0), backend="dense")
        assert bands.certified_counts[i] == len(bands.at(i)) == len(ref)
        np.testing.assert_allclose(bands.at(i), ref.frequencies_hz, rtol=RTOL)


def test_whole_spectrum_by_sectors():
    slab = Slab(12).finalized()
    got = solve(slab, (1.9, 0.0), None, backend="slepc")
    ref = solve(slab, (1.9, 0.0), None, backend="dense")
    assert got.certified_count == len(got) == slab.n_dof
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=1e-9, atol=1e-3)
    assert got.residuals.max() <= 1e-12


def test_options_database_is_honoured():
    """-eps_* options reach the sector solves: with any in the database every slice is a Krylov-Schur solve
    configured from it (-eps_ncv 3: more restarts than -eps_ncv 12); without, isolated eigenvalues go to RQI."""
    from slabmodes.solvers._slepc import petsc_modules

    PETSc, _ = petsc_modules()
    slab = Slab(300).finalized()
    base = solve(slab, (1.9, 0.0), (138.5, 145.4), backend="slepc")
    assert base.info["rqi_solves"] == 4 and "RQI" in base.info["method"]
    opts = PETSc.Options()
    runs = {}
    try:
        for ncv in (12, 3):
            opts["eps_ncv"] = ncv
            runs[ncv] = solve(slab, (1.9, 0.0), (138.5, 145.4), backend="slepc")
    finally:
        opts.delValue("-eps_ncv")
    assert runs[3].info["iterations"] > runs[12].info["iterations"]
    for got in runs.values():
        assert "rqi_solves" not in got.info and "Krylov-Schur" in got.info["method"]
        np.testing.assert_allclose(got.frequencies_hz, base.frequencies_hz, rtol=RTOL)
    again = solve(slab, (1.9, 0.0), (138.5, 145.4), backend="slepc")  # the options do not stick
    assert again.info["rqi_solves"] == 4 and again.info["iterations"] == base.info["iterations"]


def test_an_option_the_sectors_cannot_take_falls_back_to_mumps():
    from slabmodes.solvers._slepc import petsc_modules

    PETSc, _ = petsc_modules()
    slab = Slab(80).finalized()  # sectors of 120 DOF: SLEPc's (smaller ones go to LAPACK)
    opts = PETSc.Options()
    opts["st_pc_type"] = "lu"  # PETSc has no LU for its symmetric (SBAIJ) sector matrices
    try:
        got = solve(slab, (1.9, 0.0), (138.5, 145.4), backend="slepc")
    finally:
        opts.delValue("-st_pc_type")
    ref = solve(slab, (1.9, 0.0), (138.5, 145.4), backend="dense")
    assert "sector_route_declined" in got.info and "MUMPS" in got.info["factorization"]
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=RTOL)
    again = solve(slab, (1.9, 0.0), (138.5, 145.4), backend="slepc")  # the option does not stick
    assert SECTOR_METHOD in again.info["method"]


@pytest.mark.parametrize("bad, named", [(dict(max_slice_modez=3), "max_slice_modez"),
                                        (dict(max_slice_modes=0), "max_slice_modes must be >= 1"),
                                        (dict(tol=-1.0), "tol must be > 0"),
                                        (dict(factorization="petsc"), "factorization")])
def test_misspelt_option_or_value_is_a_parameter_error(bad, named):
    with pytest.raises(ParameterError) as caught:
        solve(Slab(20).finalized(), [1.9, 0.0], (138.5, 145.4), backend="slepc", **bad)
    assert named in str(caught.value)


def test_sectors_too_small_for_slepc_go_to_the_compiled_engine():
    """A 30-layer slab's four 45-DOF sectors: the window comes from the sector engine's compiled kernels (the
    scipy backend's path), equal to dense; with -eps_* options in the database SLEPc itself runs every sector
    whose window leaves room for a Krylov basis."""
    from slabmodes.solvers._slepc import petsc_modules

    slab = Slab(30).finalized()
    window = (130.0, 150.0)
    ref = solve(slab, (1.9, 0.0), window, backend="dense")
    got = solve(slab, (1.9, 0.0), window, backend="slepc")
    assert "sector engine" in got.info["method"] and got.certified_count == len(ref) == 66
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=RTOL)
    assert got.residuals.max() <= 1e-12
    PETSc, _ = petsc_modules()
    opts = PETSc.Options()
    try:
        opts["eps_ncv"] = 12
        told = solve(slab, (1.9, 0.0), window, backend="slepc")
    finally:
        opts.delValue("-eps_ncv")
    assert "Krylov-Schur" in told.info["method"]  # (SLEPc on every sector a Krylov basis fits, options honoured)
    np.testing.assert_allclose(told.frequencies_hz, ref.frequencies_hz, rtol=RTOL)


@pytest.mark.parametrize("layers", [10, 300])
def test_an_option_slepc_rejects_is_a_one_line_error_with_exit_status_2(layers):
    """PETSC_OPTIONS="-eps_type bogus" crashed the sector route (SEGV destroying the EPS that had read it):
    the CLI must say what PETSc said, in one line, and exit 2, for small and large slabs alike."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "PETSC_OPTIONS": "-eps_type bogus"}
    run = subprocess.run([sys.executable, "-m", "slabmodes.cli", "slab", "--layers", str(layers), "--k", "1.9", "0",
                          "--window", "138.5", "145.4", "--backend", "slepc"], env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 2, run.stderr
    message = run.stderr.strip().splitlines()
    assert len(message) == 1 and "Unknown EPS type given: bogus" in message[0], run.stderr


def test_options_a_small_slab_cannot_honour_are_refused():
    """Up to SLEPC_DENSE_MAX_DOF the slepc backend solves by dense LAPACK, which cannot honour -eps_* options:
    with one in the database the solve is refused, naming it, instead of quietly ignoring it."""
    from slabmodes.solvers._slepc import petsc_modules

    PETSc, _ = petsc_modules()
    opts = PETSc.Options()
    opts["eps_ncv"] = 12
    try:
        with pytest.raises(ParameterError, match=r"-eps_ncv 12.*cannot be honoured for a 60-DOF"):
            solve(Slab(10).finalized(), (1.9, 0.0), (138.5, 145.4), backend="slepc")
    finally:
        opts.delValue("-eps_ncv")
    assert len(solve(Slab(10).finalized(), (1.9, 0.0), (138.5, 145.4), backend="slepc")) == 4  # (the option gone)


def test_options_the_mumps_route_cannot_honour_are_refused():
    """A window holding most of a matrix's spectrum goes to dense LAPACK on the MUMPS route too: with -eps_*
    options in the database that is refused, naming them, instead of quietly ignoring them."""
    from slabmodes.solvers._slepc import petsc_modules

    PETSc, _ = petsc_modules()
    slab = Slab(30).finalized()  # 180 DOF: above the small-dense bar, so the MUMPS route itself decides
    opts = PETSc.Options()
    opts["eps_ncv"] = 12
    try:
        with pytest.raises(ParameterError, match=r"-eps_ncv 12.*the window holds 180 of the 180 eigenvalues"):
            solve(slab, (1.9, 0.0), (0.0, 1000.0), backend="slepc", sectors=False)
    finally:
        opts.delValue("-eps_ncv")
    got = solve(slab, (1.9, 0.0), (0.0, 1000.0), backend="slepc", sectors=False)
    assert got.certified_count == len(got) == 180 and "dense" in got.info["method"]

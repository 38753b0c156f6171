"""Sparse backends against the dense reference: counts by inertia, frequencies, vectors, robustness, batches.

Tolerances: frequencies agree with dense LAPACK to 1e-10 relative (the issue's
bound; both are backward stable, so the difference is ~1e-14 in practice);
residuals ``||Kx - w^2 Mx|| / (||K|| ||x||)`` below 1e-11 (a few hundred ulps:
shift-invert Lanczos at tol=0 plus a Rayleigh-Ritz step).
"""
import sys

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings, strategies as st

from slabmodes.assembly import TERMINATIONS, Slab
from slabmodes.errors import BackendUnavailableError, ConvergenceError, ParameterError
from slabmodes.model import GranularModel, Stiffness
from slabmodes.solvers import BACKENDS, solve, solve_matrix, solve_path
from slabmodes.solvers._inertia import counts_below, from_layer_blocks, from_sparse, window_counts
from slabmodes.units import hz_to_omega2

#: The sparse backends (the conftest ``backend`` fixture skips slepc only when it is absent).
SPARSE = ["scipy", "auto", "slepc"]
PAIRS = [(t, b) for t in TERMINATIONS for b in TERMINATIONS]
RTOL = 1e-10
RESIDUAL_MAX = 1e-11


def _dense_all(slab, k):
    return np.linalg.eigvalsh(slab.mass_scaled(k).toarray())


def _compare(slab, k, window, backend, **options):
    ref = solve(slab, k, window, backend="dense")
    got = solve(slab, k, window, backend=backend, **options)
    assert got.certified_count == len(got) == len(ref)
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=RTOL)
    if len(got):
        assert got.residuals.max() < RESIDUAL_MAX
        q = got.vectors
        gram = q.conj().T @ (slab.mass_diagonal[:, None] * q)
        np.testing.assert_allclose(gram, np.eye(len(got)), atol=1e-9)
    return got


# ---------------------------------------------------------------------------------------------- inertia
@pytest.mark.parametrize("top,bottom", PAIRS)
def test_inertia_counts_equal_dense_counts_for_every_termination_pair(top, bottom, rng):
    slab = Slab(int(rng.integers(1, 24)), top, bottom).finalized()
    k = np.vstack([[0.0, 0.0], [1.9, 0.0], rng.uniform(-2, 2, size=(3, 2))])
    edges = hz_to_omega2(np.array([-1.0, 1.0, 50e3, 72e3, 138.5e3, 141e3, 145.4e3, 190e3, 300e3]))
    counts, ambiguous = counts_below(from_layer_blocks(slab.layer_blocks(k)), edges)
    for i, kk in enumerate(k):
        lam = _dense_all(slab, kk)
        # k=0 zero modes sit at +-1e-5 rad^2/s^2 by rounding: the edges at +-1 kHz are far from them.
        np.testing.assert_array_equal(counts[i], (lam[None, :] < edges[:, None]).sum(axis=1))


def test_generic_matrix_gets_its_block_structure_back(rng):
    """solve_matrix without layers: 6x6 blocks found from the pattern, and any other narrow band (padded)."""
    slab = Slab(13, "wall", "free").finalized()
    H = slab.mass_scaled([0.7, -0.2])
    lam = _dense_all(slab, [0.7, -0.2])
    edges = np.quantile(lam, [0.1, 0.37, 0.5, 0.93]) + 1.0
    for b in (None, 12, 17):
        blocks = from_sparse(H, block_size=b)
        assert blocks is not None
        counts, _ = counts_below(blocks, edges)
        np.testing.assert_array_equal(counts[0], (lam[None, :] < edges[:, None]).sum(axis=1))
    assert from_sparse(H, block_size=5) is None  # not block tridiagonal in 5x5 blocks
    assert from_sparse(H).diagonal.shape[1] == 3  # bottom, interior, top: the slab's own block types


def test_edge_exactly_on_an_eigenvalue_is_counted_inside():
    """(lo, hi]: an eigenvalue on hi counts, on lo does not; the singular factorization is moved, not trusted."""
    lam = np.arange(1.0, 41.0)
    H = sp.diags(lam).tocsr()
    counts, used = window_counts(from_sparse(H), np.array([[5.0, 17.0]]))
    assert counts.tolist() == [[5, 17]]
    assert np.all(used > [5.0, 17.0])


# ---------------------------------------------------------------------------------------------- backends
@pytest.mark.parametrize("backend", SPARSE, indirect=True)
@pytest.mark.parametrize("top,bottom", PAIRS)
def test_backend_equals_dense_at_random_k_for_every_termination_pair(backend, top, bottom, rng):
    slab = Slab(42, top, bottom).finalized()
    _compare(slab, [1.9, 0.0], (138.5, 145.4), backend)  # the gap: surface states only
    _compare(slab, [1.9, 0.0], (69.0, 73.0), backend)  # trivial surface states among bulk bands
    _compare(slab, rng.uniform(-2, 2, size=2), (138.5, 145.4), backend)


@pytest.mark.parametrize("backend", SPARSE, indirect=True)
def test_wide_window_is_sliced_and_complete(backend):
    slab = Slab(60, "fixed", "free").finalized()
    arpack = {"method": "arpack"} if backend in ("scipy", "auto") else {}  # (their default, the engine, takes no slices)
    got = _compare(slab, [0.4, 0.1], (120.0, 160.0), backend, max_slice_modes=16, **arpack)
    assert len(got) > 60
    if arpack:
        assert got.info["slices"] >= 2


@given(kn=st.floats(0.5e8, 8e8), ks_ratio=st.floats(0.2, 0.9), gt=st.floats(0.5, 20.0), gb=st.floats(0.5, 20.0),
       kx=st.floats(-2, 2), ky=st.floats(-2, 2), lo_q=st.floats(0.05, 0.9), width_q=st.floats(0.005, 0.08),
       pair=st.sampled_from(PAIRS))
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_scipy_equals_dense_for_random_stiffness_sets(kn, ks_ratio, gt, gb, kx, ky, lo_q, width_q, pair):
    model = GranularModel(stiffness=Stiffness(kn, ks_ratio * kn, gt, gb))
    slab = Slab(30, *pair, model=model).finalized()
    f = np.sort(solve(slab, [kx, ky], vectors=False).frequencies_khz)
    f = f[np.concatenate([[True], np.diff(f) > 1e-6 * np.abs(f).max()])]  # clusters (degenerate pairs) once
    # Edges midway between distinct frequencies: an edge on an eigenvalue may fall either side by rounding
    # (that case has its own test).
    i = int(lo_q * (len(f) - 2))
    j = min(max(int(np.searchsorted(f, f[i] + width_q * (f[-1] - f[0]))), i + 1), len(f) - 2)
    _compare(slab, [kx, ky], (0.5 * (f[i] + f[i + 1]), 0.5 * (f[j] + f[j + 1])), "scipy")


@pytest.mark.parametrize("backend", SPARSE, indirect=True)
def test_empty_window_returns_no_modes(backend):
    slab = Slab(40).finalized()
    got = solve(slab, [1.9, 0.0], (142.0, 145.0), backend=backend)
    assert len(got) == got.certified_count == 0
    assert got.vectors.shape == (slab.n_dof, 0) and got.residuals.shape == (0,)


@pytest.mark.parametrize("backend", SPARSE, indirect=True)
def test_zero_modes_at_gamma_with_a_window_including_zero(backend):
    """k∥ = 0: three rigid translations; the window centre (0) is a (numerically) singular shift."""
    slab = Slab(40, "free", "free").finalized()
    got = solve(slab, [0.0, 0.0], (-0.5, 0.5), backend=backend)
    ref = solve(slab, [0.0, 0.0], (-0.5, 0.5), backend="dense")
    assert got.certified_count == len(got) == len(ref) == 3
    # Exact zeros come out as +-mHz of rounding (omega^2 ~ 1e-16 ||H||): compare in absolute terms.
    assert np.abs(got.frequencies_hz).max() < 1.0
    assert got.residuals.max() < RESIDUAL_MAX


def test_shift_exactly_on_an_eigenvalue_is_moved():
    lam = (2 * np.pi * 100.0 * np.arange(1, 301)) ** 2
    f, x, res, count, info = solve_matrix(sp.diags(lam).tocsr(), np.ones(300), (450.0, 1050.0), backend="scipy",
                                          shift=lam[6])
    np.testing.assert_allclose(f, [500, 600, 700, 800, 900, 1000], rtol=1e-12)
    assert count == 6 and info["shift_moves"] >= 1 and res.max() < 1e-12


def test_identical_terminations_keep_both_members_of_each_degenerate_pair():
    slab = Slab(120, "wall", "wall").finalized()
    got = solve(slab, [1.9, 0.0], (138.5, 145.4), backend="scipy")
    ref = solve(slab, [1.9, 0.0], (138.5, 145.4), backend="dense", vectors=False)
    assert got.certified_count == len(got) == len(ref) and len(got) % 2 == 0
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=RTOL)
    np.testing.assert_allclose(got.frequencies_hz[0::2], got.frequencies_hz[1::2], rtol=1e-12)


def test_non_convergence_raises_with_the_converged_part():
    slab = Slab(60).finalized()
    with pytest.raises(ConvergenceError) as caught:
        solve(slab, [0.3, 0.1], (130, 150), backend="scipy", method="arpack", maxiter=1, max_depth=0,
              ncv_min=4, ncv_factor=1)
    partial = caught.value.partial
    assert 0 < len(partial) < partial.certified_count
    assert partial.residuals.max() < RESIDUAL_MAX  # what it hands back is converged
    ref = solve(slab, [0.3, 0.1], (130, 150), backend="dense", vectors=False).frequencies_hz
    assert np.all(np.min(np.abs(partial.frequencies_hz[:, None] / ref[None, :] - 1), axis=1) < 1e-10)


def test_general_matrix_without_layer_structure_is_counted_and_solved(rng):
    """A random banded SPD-shifted matrix: block inertia over its own band, scipy vs dense."""
    n, b = 500, 4
    diagonals = [rng.standard_normal(n - abs(d)) for d in range(-b, b + 1)]
    A = sp.diags(diagonals, range(-b, b + 1)).tocsr()
    K = (A + A.T) * 1e9 + sp.identity(n) * 1e10
    m = rng.uniform(1, 2, n)
    f_all = solve_matrix(K, m, None, backend="dense", vectors=False)[0]
    lo, hi = np.quantile(np.abs(f_all), [0.4, 0.45])
    ref = solve_matrix(K, m, (lo, hi), backend="dense")
    got = solve_matrix(K, m, (lo, hi), backend="scipy")
    assert got[3] == len(got[0]) == len(ref[0])
    np.testing.assert_allclose(got[0], ref[0], rtol=RTOL)
    assert "block LDL^T" in got[4]["inertia"]


def test_options_the_chosen_strategy_would_ignore_are_refused():
    """ARPACK's options with a window the planner gives to the sector engine (scipy, auto) or to dense
    LAPACK (auto on a small slab) are a ParameterError naming them, never silently ignored; with
    method='arpack' they are honoured, and method= given to auto is honoured on a small slab too."""
    for layers, backend in ((50, "scipy"), (50, "auto"), (10, "auto")):
        with pytest.raises(ParameterError, match="max_slice_modes tune ARPACK"):
            solve(Slab(layers).finalized(), [1.9, 0.0], (138.5, 145.4), backend=backend, max_slice_modes=4)
    k = np.array([[1.9, 0.0], [1.8, 0.0]])
    for window in ((138.5, 145.4), None):  # a batch's one solver refuses them too, window or whole spectrum
        with pytest.raises(ParameterError, match="max_slice_modes tune ARPACK"):
            solve_path(Slab(200).finalized(), k, window, backend="scipy", comm=None, max_slice_modes=4)
    small = solve(Slab(10).finalized(), [0.4, 0.1], (120.0, 160.0), backend="auto", method="arpack")
    assert "ARPACK" in small.info["method"] or "dense LAPACK on the slices" in small.info["method"]
    ref = solve(Slab(10).finalized(), [0.4, 0.1], (120.0, 160.0), backend="dense")
    np.testing.assert_allclose(small.frequencies_hz, ref.frequencies_hz, rtol=RTOL)


def test_splu_orderings_and_sliced_arpack_agree_with_the_default():
    slab = Slab(50).finalized()
    for factorization in ("natural", "colamd"):
        got = _compare(slab, [1.9, 0.0], (138.5, 145.4), "scipy", factorization=factorization, method="arpack")
        assert got.info["factorization"].lower().startswith("splu"), got.info["factorization"]
    _compare(slab, [0.4, 0.1], (130.0, 140.0), "scipy", method="arpack", max_slice_modes=12)


def test_slepc_without_petsc_says_how_to_install(monkeypatch):
    from slabmodes.solvers import _slepc

    monkeypatch.setitem(sys.modules, "petsc4py", None)  # import petsc4py -> ImportError
    with pytest.raises(BackendUnavailableError, match="setup.sh"):
        _slepc.petsc_modules()
    with pytest.raises(BackendUnavailableError, match="petsc4py"):
        solve(Slab(30).finalized(), [1.9, 0.0], (138.5, 145.4), backend="slepc")


def test_registry_names_every_backend():
    assert set(BACKENDS) >= {"dense", "scipy", "slepc", "auto"}


# ---------------------------------------------------------------------------------------------- batches
@pytest.mark.parametrize("backend", SPARSE, indirect=True)
def test_path_batch_equals_dense_and_streams_in_order(backend, capsys):
    slab = Slab(40, "free", "fixed").finalized()
    k = np.column_stack([np.linspace(0, 2, 7), np.zeros(7)])
    seen = []
    got = solve_path(slab, k, (138.5, 145.4), backend=backend, on_result=lambda r: seen.append(r.index),
                     progress=True, comm=None)
    ref = solve_path(slab, k, (138.5, 145.4), backend="dense", comm=None)
    assert seen == list(range(7))
    np.testing.assert_array_equal(got.certified_counts, ref.certified_counts)
    np.testing.assert_array_equal(got.k_index, ref.k_index)
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=RTOL)
    # Surface weights summed over a k-point do not depend on the basis inside degenerate pairs.
    for i in range(7):
        sel = got.k_index == i
        np.testing.assert_allclose(got.weight_top[sel].sum(), ref.weight_top[sel].sum(), atol=1e-8)
    assert got.residuals.max() < RESIDUAL_MAX
    assert "7/7" in capsys.readouterr().err


def test_path_without_weights_gives_frequencies_only():
    slab = Slab(40).finalized()
    got = solve_path(slab, [[1.9, 0.0], [2.0, 0.0]], (138.5, 145.4), weights=False, backend="scipy", comm=None)
    assert got.weight_top is None and got.residuals is None
    assert got.certified_counts.tolist() == [4, 4]


# ---------------------------------------------------------------------------------------------- the edge rule
def _edge_rule_cases():
    """(cut, layers, top, bottom, k, kind) drawn once from a fixed seed: every cut, sizes on both sides of the
    sector engine's threshold (600 DOF) for the (001) slab."""
    rng = np.random.default_rng(25)
    cases = []
    for cut, sizes in (("001", (14, 110)), ("110", (17, 40)), ("111", (13, 36))):
        for layers in sizes:
            top, bottom = (str(t) for t in rng.choice(TERMINATIONS, 2))
            k = tuple(float(x) for x in np.round(rng.uniform(-2, 2, 2), 4))
            for kind in ("on", "1e-9 off"):
                cases.append((cut, layers, top, bottom, k, kind))
    return cases


@pytest.mark.parametrize("cut,layers,top,bottom,k,kind", _edge_rule_cases())
def test_window_edges_on_and_next_to_eigenvalues_follow_the_edge_rule_on_every_backend(
        backend, cut, layers, top, bottom, k, kind):
    """Edges exactly on (and 1e-9 relative from) eigenvalues of a random slab: every backend returns the modes
    the rule puts in (f_min, f_max] (within 1e-11 relative of an edge: inside at f_max, outside at f_min, a
    degenerate cluster whole), counted from an independent dense eigvalsh, and certifies that many."""
    slab = Slab(layers, top, bottom, surface=cut).finalized()
    lam = np.linalg.eigvalsh(slab.mass_scaled(k).toarray())
    f_khz = np.sqrt(np.abs(lam)) / (2e3 * np.pi)
    rng = np.random.default_rng(layers)
    first = int(rng.integers(len(lam) // 3, len(lam) // 2))
    pairs = [(first, first + int(rng.integers(1, 9))) for _ in range(2)]
    for i, j in pairs:
        if kind == "on":
            windows = [(f_khz[i], f_khz[j])]
        else:  # 1e-9 relative in omega^2 on either side of each edge
            windows = [(f_khz[i] * np.sqrt(1 + s * 1e-9), f_khz[j] * np.sqrt(1 + t * 1e-9))
                       for s in (-1, 1) for t in (-1, 1)]
        for window in windows:
            lo, hi = hz_to_omega2(np.array(window) * 1e3)
            # the rule, on the reference spectrum: within 1e-11 relative of an edge is on it
            tol = 1e-11 * max(abs(lo), abs(hi), hi - lo)
            expected = lam[(lam > lo + tol) & (lam <= hi + tol)]
            got = solve(slab, k, window, backend=backend, vectors=False)
            assert got.certified_count == len(got) == len(expected), (window, got.info.get("method"))
            # eigenvalues to a few eps * ||H|| (||H|| is lam[-1]): 1e-12 of it is far above rounding
            np.testing.assert_allclose(hz_to_omega2(got.frequencies_hz), expected, rtol=0,
                                       atol=1e-12 * lam[-1])


def test_a_method_the_matrix_cannot_take_is_refused_in_one_line():
    """The sector engine is real-only and inverse iteration needs layer blocks: asked for where they cannot
    run, the solver names the method and the reason instead of quietly solving another way."""
    from slabmodes.errors import ParameterError

    complex_slab = Slab(110, surface="111").finalized()  # (111): complex Hermitian off the mirror line
    with pytest.raises(ParameterError, match=r"method='layered'.*complex Hermitian"):
        solve(complex_slab, (0.4, 0.3), (138.5, 145.4), backend="scipy", method="layered")
    slab = Slab(20).finalized()
    K = slab.stiffness([1.9, 0.0])
    with pytest.raises(ParameterError, match=r"method='inverse'.*layer blocks"):
        solve_matrix(K, slab.mass_diagonal, (138.5e3, 145.4e3), backend="scipy", method="inverse")
    with pytest.raises(ParameterError, match=r"method='layered'.*layer blocks"):
        solve_matrix(K, slab.mass_diagonal, (138.5e3, 145.4e3), backend="scipy", method="layered")

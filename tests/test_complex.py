"""Complex Hermitian matrices: certified block LDL^H counts and every backend against dense LAPACK.

The test vehicle is the (001) slab in its physical gauge (complex Hermitian, the same spectrum as
the real gauge: docs/model.md §7) and random complex Hermitian block-tridiagonal matrices; the
(111) slab is complex in every gauge and takes the same paths.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.sparse as sp

from _adapters import PhysicalGauge

from slabmodes.assembly import Slab
from slabmodes.solvers import iter_solve, solve, solve_matrix, solve_path
from slabmodes.solvers._cyclic import CyclicShiftInvert
from slabmodes.solvers._embedding import embedded_blocks, real_embedding
from slabmodes.solvers._inertia import counts_below, from_layer_blocks, from_sparse, window_counts
from slabmodes.units import hz_to_omega2

RTOL = 1e-10


def _random_block_tridiagonal(rng, L, b, *, complex_=True, degenerate=False):
    """A random Hermitian block-tridiagonal matrix, dense, shape (L*b, L*b)."""
    def rand(*shape):
        x = rng.standard_normal(shape)
        return x + 1j * rng.standard_normal(shape) if complex_ else x
    n = L * b
    A = np.zeros((n, n), dtype=complex if complex_ else float)
    for layer in range(L):
        D = rand(b, b)
        A[layer * b:(layer + 1) * b, layer * b:(layer + 1) * b] = D + D.conj().T
        if layer + 1 < L:
            A[layer * b:(layer + 1) * b, (layer + 1) * b:(layer + 2) * b] = 0.5 * rand(b, b)
    A = np.triu(A) + np.triu(A, 1).conj().T
    if degenerate:  # two uncoupled copies: every eigenvalue exactly twice
        A = np.kron(np.eye(2), A)
    return A


def _same_modes(got, ref, mass):
    """Same frequencies, same M-orthogonal projector (basis-free inside degenerate clusters)."""
    assert got.certified_count == len(got) == len(ref) == ref.certified_count
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=RTOL, atol=1e-6)
    if len(got) and got.vectors is not None:
        assert got.residuals.max() <= 1e-12
        gram = (got.vectors.conj().T * mass) @ got.vectors
        np.testing.assert_allclose(gram, np.eye(len(got)), atol=1e-10)
        p_got = got.vectors @ (got.vectors.conj().T * mass)
        p_ref = ref.vectors @ (ref.vectors.conj().T * mass)
        assert np.abs(p_got - p_ref).max() <= 1e-8 * max(np.abs(p_ref).max(), 1.0)


# ------------------------------------------------------------------ certified counts
@pytest.mark.parametrize("b", [1, 3, 6, 12])
def test_complex_counts_equal_lapack_at_random_shifts_and_on_eigenvalues(b):
    rng = np.random.default_rng(b)
    for L in (1, 2, 5, 17):
        A = _random_block_tridiagonal(rng, L, b)
        w = np.linalg.eigvalsh(A)
        blocks = from_sparse(sp.csr_matrix(A), block_size=b)
        assert blocks.is_complex and blocks.block_size == b
        scale = np.abs(w).max()
        shifts = np.concatenate([rng.uniform(w[0] - 1, w[-1] + 1, 40), w, w + 1e-9 * scale, w - 1e-9 * scale])
        count, ambiguous = counts_below(blocks, shifts)
        below = (w[None, :] < shifts[:, None]).sum(axis=1)
        # a shift on an eigenvalue (to rounding: LAPACK's w is itself rounded) may count it either side
        # or be flagged; any other unflagged count is exact, down to 1e-9 relative from an eigenvalue
        tie = (np.abs(w[None, :] - shifts[:, None]) <= 1e-12 * scale).sum(axis=1)
        wrong = ~ambiguous[0] & ((count[0] < below) | (count[0] > below + tie))
        assert not wrong.any(), (L, shifts[wrong], count[0][wrong], below[wrong])
        assert not ambiguous[0][tie == 0].any()
        # window_counts moves flagged edges and then counts #{lambda <= edge}
        c, used = window_counts(blocks, shifts[None, :])
        assert np.all(used[0] >= shifts) and np.all(used[0] - shifts <= 1e-4 * scale)
        lo_edge, hi_edge = shifts - 1e-12 * scale, used[0] + 1e-12 * scale  # a moved edge: in between
        below = (w[None, :] < lo_edge[:, None]).sum(axis=1)
        tie = ((w[None, :] >= lo_edge[:, None]) & (w[None, :] <= hi_edge[:, None])).sum(axis=1)
        assert np.all((c[0] >= below) & (c[0] <= below + tie))
        assert np.array_equal(c[0][tie == 0], below[tie == 0])


def test_singular_pivot_is_reported_not_miscounted():
    """Uncoupled layers: the pivots are the diagonal blocks, so a shift on one of their eigenvalues is
    exactly singular; it must be flagged, and moving it must count the eigenvalue as <= the edge."""
    rng = np.random.default_rng(3)
    D = rng.standard_normal((6, 6)) + 1j * rng.standard_normal((6, 6))
    D = D + D.conj().T
    A = sp.block_diag([D] * 9, format="csr")
    lam = np.linalg.eigvalsh(D)
    blocks = from_sparse(A, block_size=6)
    count, ambiguous = counts_below(blocks, lam[2:3])
    assert ambiguous[0, 0]
    c, used = window_counts(blocks, lam[None, 2:3])
    assert c[0, 0] == 3 * 9 and used[0, 0] >= lam[2]


def test_110_like_band_in_12x12_blocks_with_padding():
    """Layers coupled to l +- 2 (the (110) slab's pattern): 12x12 blocks, the last one padded for odd N."""
    rng = np.random.default_rng(110)
    for L in (7, 8):
        n = 6 * L
        A = np.zeros((n, n), dtype=complex)
        for jump in (0, 1, 2):
            for layer in range(L - jump):
                X = rng.standard_normal((6, 6)) + 1j * rng.standard_normal((6, 6))
                A[6 * layer:6 * layer + 6, 6 * (layer + jump):6 * (layer + jump) + 6] = X
        A = A + A.conj().T
        blocks = from_sparse(sp.csr_matrix(A))
        assert blocks.block_size == 12 and blocks.padding == (6 if L % 2 else 0)
        w = np.linalg.eigvalsh(A)
        shifts = np.linspace(w[0] - 1, w[-1] + 1, 101)
        count, ambiguous = counts_below(blocks, shifts)
        assert not ambiguous.any()
        assert np.array_equal(count[0], (w[None, :] < shifts[:, None]).sum(axis=1))
        # and the real part alone (a real banded matrix) in the same blocks
        real = from_sparse(sp.csr_matrix(A.real), block_size=12)
        assert not real.is_complex
        count, _ = counts_below(real, shifts)
        assert np.array_equal(count[0], (np.linalg.eigvalsh(A.real)[None, :] < shifts[:, None]).sum(axis=1))


def test_physical_gauge_counts_equal_real_gauge_counts():
    slab = Slab(300, "free", "wall").finalized()
    k = np.array([[0.7, 0.3], [1.9, 0.0], [0.0, 0.0]])
    shifts = hz_to_omega2(np.linspace(0.0, 260e3, 97))
    real, _ = counts_below(from_layer_blocks(slab.layer_blocks(k)), shifts)
    physical_blocks = from_layer_blocks(slab.layer_blocks(k, gauge="physical"))
    assert physical_blocks.is_complex
    physical, _ = counts_below(physical_blocks, shifts)
    assert np.array_equal(real, physical)


def test_complex_cyclic_solve_and_inertia():
    slab = PhysicalGauge(Slab(40, "wall", "fixed").finalized())
    k = np.array([0.4, 0.9])
    H = slab.mass_scaled(k)
    blocks = from_layer_blocks(slab.layer_blocks(k[None]))
    sigma = float(hz_to_omega2(141e3))
    f = CyclicShiftInvert(blocks)
    f.factor(None, sigma)
    assert f.negative == int((np.linalg.eigvalsh(H.toarray()) < sigma).sum())
    rng = np.random.default_rng(0)
    x = rng.standard_normal((H.shape[0], 3)) + 1j * rng.standard_normal((H.shape[0], 3))
    y = f.solve(x)
    r = H @ y - sigma * y - x
    assert np.abs(r).max() <= 1e-9 * np.abs(x).max()


def test_real_embedding_doubles_every_eigenvalue():
    rng = np.random.default_rng(7)
    A = _random_block_tridiagonal(rng, 6, 4)
    R = real_embedding(sp.csr_matrix(A))
    w = np.linalg.eigvalsh(A)
    np.testing.assert_allclose(np.linalg.eigvalsh(R.toarray()), np.repeat(w, 2), atol=1e-12 * np.abs(w).max())
    blocks = embedded_blocks(from_sparse(sp.csr_matrix(A), block_size=4))
    assert not blocks.is_complex and blocks.block_size == 8
    c, _ = counts_below(blocks, w[3:4] + 1e-6)
    assert c[0, 0] == 8


# ------------------------------------------------------------------ solves
@pytest.mark.parametrize("terms,k,window", [(("free", "wall"), (0.7, 0.3), (138.5, 145.4)),
                                            (("wall", "wall"), (1.9, 0.0), (138.5, 145.4)),
                                            (("fixed", "free"), (0.0, 0.0), (-1.0, 60.0))])
def test_physical_gauge_slab_against_real_gauge_dense(backend, terms, k, window):
    real = Slab(80, *terms).finalized()
    complex_slab = PhysicalGauge(real)
    ref = solve(real, k, window, backend="dense")
    got = solve(complex_slab, k, window, backend=backend)
    _same_modes(got, ref, real.mass_diagonal)
    assert not any(word in got.info.get("method", "") for word in ("Rayleigh-quotient", "symmetry sectors +"))


@pytest.mark.parametrize("method", ["arpack", "inverse"])
def test_every_scipy_method_on_complex_h(method):
    real = Slab(120, "wall", "wall").finalized()  # exactly degenerate top/bottom pairs at (1.9, 0)
    complex_slab = PhysicalGauge(real)
    for k, window in (((1.9, 0.0), (138.5, 145.4)), ((0.3, 0.2), (120.0, 135.0))):
        ref = solve(real, k, window, backend="dense")
        got = solve(complex_slab, k, window, backend="scipy", method=method)
        _same_modes(got, ref, real.mass_diagonal)
        if method == "arpack":  # znaupd's Ritz values of a Hermitian operator: real to rounding
            assert got.info["arpack_max_imag"] <= 1e-12


def test_complex_never_reaches_the_sector_engine(monkeypatch):
    import slabmodes.solvers._interface as interface
    import slabmodes.solvers._scipy as scipy_backend

    def refuse(*args, **kwargs):
        raise AssertionError("complex matrix handed to the real-only sector engine")

    for module in (interface, scipy_backend):
        monkeypatch.setattr(module, "layered_result", refuse)
    monkeypatch.setattr(scipy_backend, "layered_spectrum", refuse)
    real = Slab(150, "free", "fixed").finalized()  # 900 DOF: above the dense-wide limit of auto
    complex_slab = PhysicalGauge(real)
    for window in ((138.5, 145.4), None):
        got = solve(complex_slab, (1.9, 0.0), window, backend="auto", vectors=False)
        ref = solve(real, (1.9, 0.0), window, backend="dense", vectors=False)
        np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=RTOL, atol=1e-6)


def test_window_edge_on_a_degenerate_complex_eigenvalue_is_half_open(backend):
    real = Slab(60, "wall", "wall").finalized()
    complex_slab = PhysicalGauge(real)
    k = (1.9, 0.0)
    ref = solve(real, k, (138.5, 145.4), backend="dense")
    f_pair = ref.frequencies_khz[1]  # an exactly degenerate pair
    upper = solve(complex_slab, k, (138.5, f_pair), backend=backend)
    lower = solve(complex_slab, k, (f_pair, 145.4), backend=backend)
    assert len(upper) == upper.certified_count and len(lower) == lower.certified_count
    assert len(upper) + len(lower) == len(ref) and len(upper) % 2 == 0
    np.testing.assert_allclose(np.concatenate([upper.frequencies_hz, lower.frequencies_hz]), ref.frequencies_hz,
                               rtol=RTOL)


def test_random_complex_matrices_every_backend_against_dense(backend):
    rng = np.random.default_rng(11)
    for trial in range(4) if backend != "slepc" else (0, 3):  # (SLEPc's set-up costs seconds per solve)
        b, L = (6, 60) if trial % 2 == 0 else (4, 90)
        A = _random_block_tridiagonal(rng, L, b, degenerate=trial == 3)
        A += (abs(np.linalg.eigvalsh(A)[0]) + 1.0) * np.eye(len(A))  # positive: frequencies are real
        K = sp.csr_matrix(A)
        m = rng.uniform(0.5, 2.0, len(A))
        w = sl.eigh(A, np.diag(m), eigvals_only=True)
        f = np.sqrt(w) / (2 * np.pi)
        lo, hi = np.sort(rng.uniform(f[0], f[-1], 2))
        ref = solve_matrix(K, m, (lo, hi), backend="dense")
        got = solve_matrix(K, m, (lo, hi), backend=backend)
        assert got[3] == len(got[0]) == len(ref[0]), (trial, backend)
        np.testing.assert_allclose(got[0], ref[0], rtol=1e-10)
        if len(got[0]):
            assert got[2].max() <= 1e-12
            x = got[1]
            np.testing.assert_allclose((x.conj().T * m) @ x, np.eye(x.shape[1]), atol=1e-10)
        # an edge on an eigenvalue (to rounding): either side, decided once by the count, so the two
        # windows it separates partition the spectrum of their union exactly
        edge, outer = f[12], (0.5 * f[0], 0.5 * (f[30] + f[31]))
        whole = solve_matrix(K, m, outer, backend="dense", vectors=False)[0]
        parts = [solve_matrix(K, m, window, backend=backend) for window in ((outer[0], edge), (edge, outer[1]))]
        assert all(p[3] == len(p[0]) for p in parts)
        np.testing.assert_allclose(np.concatenate([parts[0][0], parts[1][0]]), whole, rtol=1e-10)


def test_batch_paths_on_complex_h():
    real = Slab(70, "free", "wall").finalized()
    complex_slab = PhysicalGauge(real)
    k = np.column_stack([np.linspace(0.0, 2.0, 5), np.linspace(0.0, 0.4, 5)])
    window = (130.0, 150.0)
    bands = solve_path(complex_slab, k, window, comm=None)
    for i, modes, _ in iter_solve(complex_slab, k, window, backend="scipy"):
        ref = solve(real, k[i], window, backend="dense")
        _same_modes(modes, ref, real.mass_diagonal)
        np.testing.assert_allclose(bands.at(i), ref.frequencies_hz, rtol=RTOL)
        assert bands.certified_counts[i] == len(ref)


def test_solve_matrix_keeps_the_imaginary_part():
    """A complex K is not cast to real anywhere (the real part alone has another spectrum)."""
    slab = Slab(30, "free", "free").finalized()
    k = np.array([0.7, 0.3])
    K = slab.stiffness(k, gauge="physical")
    assert np.abs(K.data.imag).max() > 1e-3 * np.abs(K.data).max()
    ref = solve(slab, k, (100.0, 150.0), backend="dense")
    for backend in ("dense", "scipy", "auto"):
        f, x, res, count, _ = solve_matrix(K, slab.mass_diagonal, (100e3, 150e3), backend=backend)
        assert count == len(f) == len(ref)
        np.testing.assert_allclose(f, ref.frequencies_hz, rtol=RTOL)


# ------------------------------------------------------------------ the cut slabs
@pytest.mark.parametrize("surface,layers", [("111", 25), ("111", 26), ("110", 25), ("110", 26)])
def test_cut_slab_counts_equal_lapack(surface, layers):
    """(111): complex 6x6 blocks; (110): real 12x12 two-layer blocks, padded for odd N."""
    slab = Slab(layers, "free", "wall", surface=surface).finalized()
    k = np.array([[0.5, 0.3], [1.81, 0.065], [0.0, 0.0]])
    blocks = from_layer_blocks(slab.layer_blocks(k))
    assert blocks.is_complex == (surface == "111")
    assert blocks.padding == (6 if surface == "110" and layers % 2 else 0)
    shifts = hz_to_omega2(np.linspace(1e3, 260e3, 61))
    count, ambiguous = counts_below(blocks, shifts)
    assert not ambiguous.any()
    for i in range(len(k)):
        w = np.linalg.eigvalsh(slab.mass_scaled(k[i]).toarray())
        assert np.array_equal(count[i], (w[None, :] < shifts[:, None]).sum(axis=1))


@pytest.mark.parametrize("terms", [("free", "free"), ("wall", "fixed")])
def test_111_slab_every_backend_against_dense(backend, terms):
    slab = Slab(40, *terms, surface="111").finalized()
    assert slab.is_complex
    for k, window in (((1.81, 0.065), (134.0, 142.5)), ((0.5, 0.3), (120.0, 135.0))):
        ref = solve(slab, k, window, backend="dense")
        got = solve(slab, k, window, backend=backend)
        _same_modes(got, ref, slab.mass_diagonal)


def test_111_gap_pair_by_inverse_iteration_on_the_complex_cyclic_reduction():
    """A 1200-layer (111) slab: the topological pair near 141.3 kHz found by the complex typed cyclic
    reduction (inverse iteration), certified by the complex block count, equal to the degenerate pair
    of a thinner slab's dense solve (the surface states have converged in N)."""
    k, window = (1.81, 0.065), (134.0, 142.5)
    thick = Slab(1200, surface="111").finalized()
    got = solve(thick, k, window, backend="scipy", method="inverse")
    assert "inverse iteration" in got.info["method"]
    assert got.certified_count == len(got) == 2 and got.residuals.max() <= 1e-12
    ref = solve(Slab(120, surface="111").finalized(), k, window, backend="dense")
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=1e-9)


def test_111_path_counts_every_k_and_agrees_with_dense():
    slab = Slab(30, "free", "fixed", surface="111").finalized()
    k = np.column_stack([np.linspace(0.0, 1.9, 4), np.linspace(0.0, 0.3, 4)])
    window = (130.0, 145.0)
    bands = solve_path(slab, k, window, comm=None)
    for i in range(len(k)):
        ref = solve(slab, k[i], window, backend="dense", vectors=False)
        assert bands.certified_counts[i] == len(ref)
        np.testing.assert_allclose(bands.at(i), ref.frequencies_hz, rtol=RTOL)


@pytest.mark.parametrize("terms", [("free", "free"), ("wall", "fixed")])
def test_111_on_its_mirror_line_is_solved_in_its_real_gauge(terms):
    """On k_y = 0 a per-bead gauge makes the (111) slab real: the real paths (sector engine) solve it, and
    the physical vectors equal LAPACK's on the complex matrix; off the line the complex path stays."""
    slab = Slab(150, *terms, surface="111").finalized()
    mass = slab.mass_diagonal
    for k, window in (((1.2, 0.0), (134.0, 142.5)), ((1.81, 0.0), (134.0, 142.5)), ((1.81, 0.065), (134.0, 142.5))):
        got = solve(slab, k, window)
        H = slab.mass_scaled(np.array(k))
        assert np.iscomplexobj(H.data)
        lo, hi = hz_to_omega2(np.array(window) * 1e3)
        w, y = sl.eigh(H.toarray(), subset_by_value=(lo, hi))
        q = y / np.sqrt(mass)[:, None]  # physical displacements (the (111) gauge is all ones)
        assert got.certified_count == len(got) == len(w)
        np.testing.assert_allclose(hz_to_omega2(got.frequencies_hz), w, rtol=1e-10)
        p_got = got.vectors @ (got.vectors.conj().T * mass)
        p_ref = q @ (q.conj().T * mass)
        assert np.abs(p_got - p_ref).max() <= 1e-8 * np.abs(p_ref).max()
        assert got.residuals.max() <= 1e-12
        on_line = k[1] == 0.0
        assert ("gauge" in got.info) == on_line
        if on_line:
            assert "Rayleigh-quotient" in got.info["method"]

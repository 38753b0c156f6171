"""Typed block cyclic reduction and the inertia-multisection + inverse-iteration solver, against dense LAPACK.

The cyclic solve must invert ``H - sigma I`` to rounding and give Sylvester's
count on the way; the few-mode solver must return exactly the modes the dense
reference finds, with small residuals, for every termination pair, at random
k∥ and stiffness, and for the hard cases: exactly degenerate top/bottom pairs,
the rigid motions at k∥ = 0, a window edge on an eigenvalue.
"""
import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import HealthCheck, given, settings, strategies as st

from slabmodes.assembly import TERMINATIONS, Slab
from slabmodes.model import GranularModel, Stiffness
from slabmodes.solvers import solve
from slabmodes.solvers._cyclic import CyclicShiftInvert
from slabmodes.solvers._inertia import counts_below, from_layer_blocks
from slabmodes.solvers._inverse import inverse_iteration_window, isolate
from slabmodes.units import hz_to_omega2

GAP_KHZ = (138.5, 145.4)


def _setup(layers, top="free", bottom="free", k=(1.9, 0.0), model=None):
    slab = Slab(layers, top, bottom, **({} if model is None else {"model": model})).finalized()
    k = np.asarray(k, dtype=float)
    return slab, k, slab.mass_scaled(k), from_layer_blocks(slab.layer_blocks(k[None]))


@pytest.mark.parametrize("top,bottom", [("free", "free"), ("wall", "fixed"), ("fixed", "free")])
@pytest.mark.parametrize("layers", [1, 2, 7, 64])
def test_cyclic_solve_inverts_and_counts(layers, top, bottom):
    _, _, H, blocks = _setup(layers, top, bottom, k=(0.7, 0.3))
    sigma = float(hz_to_omega2(141.9e3))
    fac = CyclicShiftInvert(blocks)
    fac.factor(H, sigma)
    rhs = np.random.default_rng(layers).standard_normal((H.shape[0], 3))
    x = fac.solve(rhs)
    # Backward error of the solve at rounding level (not a fixed tolerance on x: H - sigma I is indefinite).
    scale = abs(H).sum(axis=1).max()
    assert np.linalg.norm(H @ x - sigma * x - rhs) <= 1e-12 * scale * np.linalg.norm(x)
    np.testing.assert_allclose(fac.solve(rhs[:, 0]), x[:, 0], rtol=0, atol=1e-12 * np.abs(x[:, 0]).max())
    # Inertia of the factorization = eigenvalues below the shift (Sylvester), and = the counting code's.
    w = sl.eigvalsh(H.toarray())
    assert fac.negative == int((w < sigma).sum()) == counts_below(blocks, [sigma])[0][0, 0]


def test_isolated_clusters_hold_the_eigenvalues():
    _, _, H, blocks = _setup(40)
    lo, hi = hz_to_omega2(np.array(GAP_KHZ) * 1e3)
    w = sl.eigvalsh(H.toarray())
    inside = w[(w > lo) & (w <= hi)]
    clusters, _ = isolate(blocks, lo, hi, len(inside))
    assert sum(c for _, _, c in clusters) == len(inside) == 4
    for a, b, c in clusters:
        assert ((inside > a) & (inside <= b)).sum() == c
        assert b - a <= 1e-7 * hi
    # identical terminations: the top/bottom pairs are degenerate to rounding, two clusters of two
    assert [c for _, _, c in clusters] == [2, 2]


def _dense_window(H, lo, hi):
    w, v = sl.eigh(H.toarray())
    keep = (w > lo) & (w <= hi)
    return w[keep], v[:, keep]


@pytest.mark.parametrize("top,bottom", [(t, b) for t in TERMINATIONS for b in TERMINATIONS])
def test_inverse_iteration_matches_dense_every_termination(top, bottom):
    _, _, H, blocks = _setup(30, top, bottom)
    lo, hi = hz_to_omega2(np.array([60.0, 150.0]) * 1e3)
    w_ref, v_ref = _dense_window(H, lo, hi)
    found = inverse_iteration_window(H, blocks, lo, hi, len(w_ref))
    w, y = found.omega2, found.vectors
    np.testing.assert_allclose(w, w_ref, rtol=1e-11)
    # same invariant subspace (orthonormal bases: all singular values of y^T v_ref are 1)
    s = np.linalg.svd(y.T @ v_ref, compute_uv=False)
    np.testing.assert_allclose(s, 1.0, atol=1e-8)
    np.testing.assert_allclose(y.T @ y, np.eye(len(w)), atol=1e-12)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(logs=st.tuples(st.floats(-1, 1), st.floats(-2, 0), st.floats(-2, 2), st.floats(-2, 2)),
       k=st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
       terms=st.tuples(st.sampled_from(TERMINATIONS), st.sampled_from(TERMINATIONS)),
       layers=st.integers(41, 60), quantile=st.floats(0.05, 0.9))
def test_solve_with_inverse_method_matches_dense(logs, k, terms, layers, quantile):
    stiffness = Stiffness(3.9e8 * 10 ** logs[0], 3.9e8 * 10 ** (logs[0] + logs[1]), 4.7 * 10 ** logs[2],
                          6.1 * 10 ** logs[3])
    slab = Slab(layers, *terms, model=GranularModel(stiffness=stiffness)).finalized()
    H = slab.mass_scaled(np.array(k))
    lam = sl.eigvalsh(H.toarray())
    # a window of about 10 modes with both edges in the middle of resolvable gaps
    j = int(quantile * (len(lam) - 12))
    lo, hi = 0.5 * (lam[j] + lam[j + 1]), 0.5 * (lam[j + 10] + lam[j + 11])
    if min(lam[j + 1] - lam[j], lam[j + 11] - lam[j + 10]) < 1e-9 * np.abs(lam).max():
        return  # edges within rounding of an eigenvalue: the count is legitimately ambiguous
    window_khz = tuple(np.sqrt(np.array([lo, hi])) / (2e3 * np.pi))
    modes = solve(slab, k, window_khz, backend="scipy", method="inverse")
    assert modes.certified_count == len(modes) == 10
    # Either inverse iteration succeeded, or it gave up (a miscount next to an eigenvalue, a cluster that
    # would not converge) and said so, and Lanczos did the window: the answer is right either way.
    assert "inverse" in modes.info["method"] or modes.info.get("inverse_fallbacks", 0) >= 1
    np.testing.assert_allclose(hz_to_omega2(modes.frequencies_hz), lam[j + 1:j + 11], rtol=1e-9,
                               atol=1e-12 * np.abs(lam).max())
    assert modes.residuals.max() <= 1e-10


def test_rigid_motions_at_gamma():
    slab, k, H, _ = _setup(25, k=(0.0, 0.0))
    modes = solve(slab, k, (-1.0, 10.0), backend="scipy", method="inverse")
    ref = solve(slab, k, (-1.0, 10.0), backend="dense")
    assert "inverse" in modes.info["method"]
    assert modes.certified_count == len(modes) == len(ref) == 5
    # the three rigid translations (omega^2 = 0 to rounding), then the lowest flexural pair at 7.34 kHz
    assert np.abs(modes.frequencies_hz[:3]).max() < 0.1
    np.testing.assert_allclose(modes.frequencies_hz[3:], ref.frequencies_hz[3:], rtol=1e-10)
    assert modes.residuals.max() <= 1e-10


def test_window_edge_on_an_eigenvalue():
    slab, k, H, _ = _setup(30, "wall", "free")
    w = sl.eigvalsh(H.toarray())
    edge = np.sqrt(w[100]) / (2e3 * np.pi)
    lo = np.sqrt(w[96]) / (2e3 * np.pi) * 0.5 + np.sqrt(w[95]) / (2e3 * np.pi) * 0.5
    modes = solve(slab, k, (lo, edge), backend="scipy", method="inverse")
    # (lo, edge] holds its upper edge: the eigenvalue on it belongs to the window
    assert modes.certified_count == len(modes) == 5
    assert modes.residuals.max() <= 1e-10


def test_thick_slab_surface_pairs():
    """2000 layers: the window holds only the two degenerate surface pairs of the paper (140.956 / 141.182 kHz)."""
    slab = Slab(2000).finalized()
    modes = solve(slab, [1.9, 0.0], GAP_KHZ, backend="scipy")
    assert "Rayleigh-quotient" in modes.info["method"]  # the auto rule picks the compiled sector kernels
    assert modes.certified_count == len(modes) == 4
    np.testing.assert_allclose(modes.frequencies_khz, [140.9558, 140.9558, 141.1824, 141.1824], atol=1e-4)
    assert modes.residuals.max() <= 1e-12


def test_fallback_to_lanczos_when_inverse_iteration_fails(monkeypatch):
    import slabmodes.solvers._arpack as arpack_strategy
    from slabmodes.errors import ConvergenceError
    from slabmodes.solvers._window import WindowResult

    def gives_up(H, *args, **kwargs):
        raise ConvergenceError("inertia counts not monotone", partial=WindowResult.empty(H.shape[0], True))

    slab = Slab(40).finalized()
    ref = solve(slab, [1.9, 0.0], GAP_KHZ, backend="dense")
    monkeypatch.setattr(arpack_strategy, "inverse_iteration_window", gives_up)
    modes = solve(slab, [1.9, 0.0], GAP_KHZ, backend="scipy", method="inverse")
    assert modes.info["inverse_fallbacks"] == 1 and "ARPACK" in modes.info["method"]
    assert modes.certified_count == len(modes) == 4
    np.testing.assert_allclose(modes.frequencies_hz, ref.frequencies_hz, rtol=1e-11)


def test_pivoted_finish_of_a_stalled_cluster():
    """A cluster that the cyclic solve cannot converge (0 iterations allowed) is finished on the banded LU."""
    _, _, H, blocks = _setup(30, "free", "fixed")
    lo, hi = hz_to_omega2(np.array(GAP_KHZ) * 1e3)
    w_ref, _ = _dense_window(H, lo, hi)
    info = {}
    w = inverse_iteration_window(H, blocks, lo, hi, len(w_ref), max_iterations=0, info=info).omega2
    assert info["inverse_pivoted_clusters"] == info["clusters"] >= 1
    np.testing.assert_allclose(w, w_ref, rtol=1e-11)


@pytest.mark.parametrize("k,sectors", [((1.9, 0.0), [3, 3]), ((0.0, 1.1), [3, 3]), ((0.0, 0.0), None),
                                       ((1.0, 0.4), None)])
def test_mirror_sectors_split_and_agree(k, sectors):
    """On Γ̄-X̄ (and its C4 image) the mirror splits the six components 3 + 3 (the sector engine); off mirror
    lines nothing splits; ARPACK on the whole matrix finds the same modes."""
    slab = Slab(50, "wall", "free").finalized()
    window = (60.0, 150.0)
    split = solve(slab, k, window, backend="scipy")
    whole = solve(slab, k, window, backend="scipy", method="arpack")
    ref = solve(slab, k, window, backend="dense")
    if sectors is not None:
        assert split.info["sectors"] == sectors
        assert sum(split.info["sector_counts"]) == split.certified_count
    elif k != (0.0, 0.0):
        assert "sectors" not in split.info
    for m in (split, whole):
        assert m.certified_count == len(m) == len(ref)
        np.testing.assert_allclose(m.frequencies_hz, ref.frequencies_hz, rtol=1e-10)
        assert m.residuals.max() <= 1e-10
    # the split eigenvectors are eigenvectors of the whole matrix, M-orthonormal
    mass = slab.mass_diagonal
    np.testing.assert_allclose((split.vectors.conj().T * mass) @ split.vectors, np.eye(len(split)), atol=1e-10)


@pytest.mark.parametrize("top,bottom", [("free", "free"), ("wall", "fixed")])
def test_residual_norm_from_blocks_equals_the_sparse_one(top, bottom):
    """||K||_1 of the residual definition from the slab's few blocks equals the one read off |H|."""
    from slabmodes.solvers._interface import _norm_k

    slab, _, H, blocks = _setup(12, top, bottom, k=(0.9, -0.2))
    sq = np.sqrt(slab.mass_diagonal)
    expected = np.max(sq * (abs(H) @ sq))
    np.testing.assert_allclose(_norm_k(slab, blocks), expected, rtol=1e-13)

import itertools

import numpy as np
import pytest
import scipy.linalg as sl

from slabmodes.analysis import surface_weights
from slabmodes.assembly import TERMINATIONS, Slab, bulk_modes
from slabmodes.errors import ParameterError
from slabmodes.lattice import fold_to_surface_zone
from slabmodes.solvers import solve
from slabmodes.units import omega2_to_hz

PAIRS = list(itertools.product(TERMINATIONS, TERMINATIONS))


@pytest.mark.parametrize("top,bottom", PAIRS)
def test_real_gauge_symmetric_for_every_termination(top, bottom, rng):
    slab = Slab(5, top, bottom).finalized()
    for k in rng.uniform(-3, 3, size=(3, 2)):
        Kp = slab.stiffness(k, gauge="physical").toarray()
        scale = np.abs(Kp).max()
        assert np.abs(Kp - Kp.conj().T).max() <= 1e-15 * scale
        U = slab.gauge
        np.testing.assert_allclose((np.conj(U)[:, None] * Kp * U[None, :]).imag, 0, atol=1e-15 * scale)
        Kr = slab.stiffness(k)
        assert Kr.dtype == np.float64
        assert abs(Kr - Kr.T).max() <= 1e-15 * scale
        # same spectrum in both gauges
        np.testing.assert_allclose(sl.eigvalsh(Kr.toarray()), sl.eigvalsh(Kp), atol=1e-12 * scale)


def test_sum_over_offsets_reproduces_k(rng):
    slab = Slab(6, "wall", "fixed").finalized()
    Kd = slab.offset_matrices()
    assert len(Kd) == 9 and len(slab.offsets_a) == 9
    k = rng.uniform(-2, 2, size=2)
    total = sum(np.exp(1j * np.pi * k @ d) * K for d, K in zip(slab.offsets_a, Kd))
    np.testing.assert_allclose(total.toarray(), slab.stiffness(k, gauge="physical").toarray(), rtol=0, atol=1e-6)


def test_pattern_is_block_tridiagonal_with_half_bandwidth_11():
    slab = Slab(8).finalized()
    K = slab.stiffness([0.3, 0.1]).tocoo()
    assert np.abs(K.row - K.col).max() == 11
    assert slab.nnz == 36 * (3 * 8 - 2)


def test_free_slab_at_gamma_has_three_zero_modes(model):
    slab = Slab(12).finalized()
    lam = sl.eigvalsh(slab.mass_scaled([0.0, 0.0]).toarray())
    f = omega2_to_hz(lam)
    scale = np.abs(f).max()
    assert np.sum(np.abs(f) < 1e-4 * scale) == 3
    assert np.sum(np.abs(f) < 1e-2 * scale) >= 3


@pytest.mark.parametrize("term", ["wall", "fixed"])
def test_supported_slab_has_no_zero_modes(term):
    lam = sl.eigvalsh(Slab(6, top=term).finalized().mass_scaled([0.0, 0.0]).toarray())
    assert lam.min() > 0


def test_slab_periodic_in_surface_reciprocal_lattice(rng):
    slab = Slab(5, "wall", "free").finalized()
    k = np.array([2.3, 0.7])
    f1 = solve(slab, k, vectors=False).frequencies_hz
    f2 = solve(slab, fold_to_surface_zone(k), vectors=False).frequencies_hz
    f3 = solve(slab, k + [2.0, -2.0], vectors=False).frequencies_hz
    np.testing.assert_allclose(f1, f2, rtol=1e-10)
    np.testing.assert_allclose(f1, f3, rtol=1e-10)


def test_single_layer_slab():
    slab = Slab(1, "wall", "fixed").finalized()
    assert slab.n_dof == 6
    K = slab.stiffness([0.2, 0.4]).toarray()
    np.testing.assert_allclose(K, K.T, atol=1e-15 * np.abs(K).max())


def _projected_ranges(model, k, n_kz=801):
    kz = np.linspace(0, 4, n_kz, endpoint=False)
    f = bulk_modes(model, np.column_stack([np.full_like(kz, k[0]), np.full_like(kz, k[1]), kz]))
    return f.min(axis=0), f.max(axis=0)


def _inside(f, lo, hi, tol):
    return np.any((f[:, None] >= lo[None] - tol) & (f[:, None] <= hi[None] + tol), axis=1)


def test_thick_slab_spectrum_lies_in_projected_bulk_bands(model):
    k = np.array([1.3, 0.4])
    slab = Slab(40).finalized()
    modes = solve(slab, k)
    top, bottom = surface_weights(slab, modes.vectors, 4)
    lo, hi = _projected_ranges(model, k)
    bulk_like = (top + bottom) < 0.5
    assert bulk_like.sum() > 0.9 * len(modes)
    assert np.all(_inside(modes.frequencies_hz[bulk_like], lo, hi, tol=2e-3 * hi.max()))


def test_paper_numbers_at_kx_1p9():
    """Fig. 2: projected gap about 138-146 kHz hosting a surface state at 141 kHz; trivial ones near 72 kHz."""
    slab = Slab(60).finalized()
    model = slab.model
    lo, hi = _projected_ranges(model, [1.9, 0.0], 2001)
    # Union of the band ranges; find the gap that contains 141 kHz.
    edges = sorted(zip(lo, hi))
    below = max(h for l, h in edges if h < 141e3)
    above = min(l for l, h in edges if l > 141e3)
    assert not any(l < 141e3 < h for l, h in edges)
    # The paper prints integers; this model gives 138.4 and 145.5 (see README).
    assert abs(below / 1e3 - 138) < 1.0 and abs(above / 1e3 - 146) < 1.0
    modes = solve(slab, [1.9, 0.0], (below / 1e3, above / 1e3))
    top, bottom = surface_weights(slab, modes.vectors)
    assert len(modes) >= 2
    assert np.all(top + bottom > 0.9)
    assert np.all(np.abs(modes.frequencies_khz - 141) < 0.5)
    low = solve(slab, [1.9, 0.0], (60, 80))
    t2, b2 = surface_weights(slab, low.vectors)
    surf = (t2 + b2) > 0.9
    assert surf.sum() >= 2
    assert np.all(np.abs(low.frequencies_khz[surf] - 72) < 4)


@pytest.mark.parametrize("kwargs,name", [({"layers": 0}, "layers"), ({"layers": 2.5}, "layers"),
                                         ({"layers": 3, "top": "glue"}, "top"),
                                         ({"layers": 3, "bottom": None}, "bottom")])
def test_slab_validation(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        Slab(**kwargs)


def test_bad_k_rejected():
    slab = Slab(3).finalized()
    with pytest.raises(ParameterError, match="k"):
        slab.stiffness([np.nan, 0])
    with pytest.raises(ParameterError, match="k"):
        solve(slab, [1.0, 2.0, 3.0])


def test_finalized_leaves_description_alone():
    s = Slab(4, "wall")
    f1, f2 = s.finalized(), s.finalized()
    assert f1 is not f2 and f1.description is s and s.layers == 4

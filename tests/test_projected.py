"""Projected bulk bands over k_z: phase convention, refined edges, gaps, slab modes in gaps."""
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from slabmodes.analysis import gap_of, projected_band_ranges, projected_bands
from slabmodes.assembly import Slab, bulk_dynamical_matrix, bulk_modes
from slabmodes.solvers import solve

K_LAUNCH = [1.9, 0.0]


@pytest.mark.parametrize("mass_scaled", [True, False])
def test_layer_blocks_rebuild_the_bulk_matrix(model, rng, mass_scaled):
    """D(k∥, k_z) = D0 + T exp(i pi k_z/2) + T^H exp(-i pi k_z/2): pins the phase convention."""
    slab = Slab(4, model=model).finalized()
    k_par = rng.uniform(-2, 2, size=(5, 2))
    blocks = slab.layer_blocks(k_par, gauge="physical", mass_scaled=mass_scaled)
    for kz in rng.uniform(-4, 4, size=4):
        phase = np.exp(0.5j * np.pi * kz)
        D = (blocks.diagonal[:, 0] + blocks.upper * phase + np.conj(np.swapaxes(blocks.upper, 1, 2)) / phase)
        ref = bulk_dynamical_matrix(model, np.column_stack([k_par, np.full(5, kz)]), gauge="physical",
                                    mass_scaled=mass_scaled)
        np.testing.assert_allclose(D, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_bands_are_periodic_in_kz_with_4_pi_over_a(model, rng):
    k = rng.uniform(-2, 2, size=(6, 3))
    np.testing.assert_allclose(bulk_modes(model, k), bulk_modes(model, k + [0, 0, 4.0]), rtol=1e-12)


def test_gap_edges_at_the_launching_wavevector_match_the_paper(model):
    pb = projected_bands(model, K_LAUNCH)
    gap = [g for g in pb.gaps if g.bands_below == 3][0]
    lower, upper = gap.lower_hz / 1e3, gap.upper_hz / 1e3
    # The paper prints "138 to 146 kHz" (integer kHz, so +-0.5 kHz).  The lower edge matches;
    # the upper edge of this model, 145.476 kHz, is 0.52 kHz below the printed 146: it would
    # print as 145.  Both recorded here at the 1e-6 relative accuracy of the refinement.
    assert round(lower) == 138
    assert abs(upper - 146) < 0.53 and round(upper) == 145
    np.testing.assert_allclose([lower, upper], [138.382806, 145.475783], rtol=1e-6)
    assert [(g.bands_below) for g in pb.gaps] == [0, 3, 6]


def test_refined_edges_are_extremes_to_1e_6(model):
    """Independent check: a 20 001-point grid plus golden section cannot beat the refined edges."""
    pb = projected_bands(model, K_LAUNCH, n_kz=64)
    kz = np.linspace(0, 4, 20001)
    f = bulk_modes(model, np.column_stack([np.full_like(kz, 1.9), 0 * kz, kz]))
    for j in range(6):
        for sign, edge in ((1, pb.band_min_hz[j]), (-1, pb.band_max_hz[j])):
            i = np.argmin(sign * f[:, j])
            res = minimize_scalar(lambda x: sign * bulk_modes(model, [1.9, 0, x])[j],
                                  bracket=(kz[i] - 2e-4, kz[i], kz[i] + 2e-4), method="golden", tol=1e-9)
            best = sign * min(sign * f[i, j], res.fun)
            assert sign * edge <= sign * best + 1e-9 * abs(best)
            assert abs(edge - best) <= 1e-6 * abs(best)


def test_ranges_on_a_path_bracket_the_refined_edges(model):
    lo, hi = projected_band_ranges(model, [[1.9, 0.0], [0.5, 0.2]], n_kz=64)
    pb = projected_bands(model, [1.9, 0.0])
    assert np.all(lo[0] >= pb.band_min_hz - 1e-6) and np.all(hi[0] <= pb.band_max_hz + 1e-6)


def test_slab_modes_outside_the_bulk_projection_are_the_surface_states(model):
    """Only the surface states of a 60-layer free slab fall in projected gaps (docs/model.md §12)."""
    slab = Slab(60, model=model).finalized()
    modes = solve(slab, K_LAUNCH, (1.0, 170.0), vectors=False)
    pb = projected_bands(model, K_LAUNCH)
    gap = pb.gap_index(modes.frequencies_hz)
    in_gap = modes.frequencies_khz[gap >= 0]
    np.testing.assert_allclose(in_gap, [69.4517, 69.4517, 71.9289, 71.9289, 72.3055, 72.3055,
                                        140.9558, 140.9558, 141.1824, 141.1824], atol=1e-4)
    assert list(gap[gap >= 0]) == [0] * 6 + [1] * 4
    np.testing.assert_array_equal(gap_of(pb.gaps, [50e3, 100e3, 142e3, 1e6]), [0, -1, 1, 2])

"""Surface analyses of every cut: projected bulk, Zak phase, Green's function poles, iso-frequency maps.

The (110) and (111) results are checked against independent references: the rotated bulk
Bloch problem (:func:`bulk_modes` at ``frame.T @ (k_x, k_y, kappa)``), thick slabs solved by
the package's eigen-solvers, and the (001) code path, which must not move.
"""
from __future__ import annotations

import numpy as np
import pytest

from slabmodes import GranularModel
from slabmodes.analysis import (classify_modes, evanescent_decay_lengths, projected_bands, spectral_function,
                                surface_state_frequencies, zak_phases)
from slabmodes.analysis._chain import BulkChain, bulk_chain, normal_period_pi_over_a
from slabmodes.analysis.isofrequency import slab_map, spectral_map, zone_grid
from slabmodes.assembly import Slab, bulk_modes
from slabmodes.assembly.cut import layer_couplings
from slabmodes.lattice.cuts import surface_cut
from slabmodes.solvers import solve

MODEL = GranularModel()
K_RANDOM = np.random.default_rng(16).uniform(-1.5, 1.5, (3, 2))


@pytest.mark.parametrize("cut", ["001", "110", "111"])
def test_projected_bulk_is_the_rotated_bulk_along_the_normal(cut):
    frame = np.asarray(surface_cut(cut).frame)
    for k in K_RANDOM:
        pb = projected_bands(MODEL, k, surface=cut)
        assert pb.surface == cut
        n = len(pb.kz_pi_over_a)
        cubic = np.column_stack([np.full(n, k[0]), np.full(n, k[1]), pb.kz_pi_over_a]) @ frame
        reference = bulk_modes(MODEL, cubic)
        np.testing.assert_allclose(pb.frequencies_hz, reference, rtol=1e-10, atol=1e-6)
        # The refined edges bound a dense sampling of the same line and are attained on it.
        dense = bulk_modes(MODEL, np.column_stack([np.full(4001, k[0]), np.full(4001, k[1]),
                                                   np.linspace(0, normal_period_pi_over_a(cut), 4001)]) @ frame)
        assert np.all(pb.band_min_hz <= dense.min(axis=0) * (1 + 1e-12))
        assert np.all(pb.band_max_hz >= dense.max(axis=0) * (1 - 1e-12))
        for edge, at in ((pb.band_min_hz, pb.band_min_kz), (pb.band_max_hz, pb.band_max_kz)):
            # attained where reported (a kink where two bands touch can sit between dense samples)
            line = np.column_stack([np.full(6, k[0]), np.full(6, k[1]), at]) @ frame
            np.testing.assert_allclose(np.diag(bulk_modes(MODEL, line)), edge, rtol=1e-10)
            np.testing.assert_allclose(edge, dense.min(axis=0) if edge is pb.band_min_hz else dense.max(axis=0),
                                       rtol=1e-4)


def test_the_001_chain_from_layer_couplings_equals_the_bulk_route():
    """(001) keeps the bulk-assembly route (unchanged bit for bit); the B_m route agrees to rounding."""
    from slabmodes.analysis._chain import _real_gauge

    for k in K_RANDOM:
        old = bulk_chain(MODEL, k, "001")
        assert old.couplings is None
        new = BulkChain(MODEL, surface_cut("001"), k, _real_gauge(layer_couplings(MODEL, "001", k)[0]))
        kz = np.linspace(0, 4, 37)
        D_old, D_new = old.matrices(kz), new.matrices(kz)
        assert np.abs(D_new - D_old).max() <= 1e-12 * np.abs(D_old).max()


def test_001_results_are_unchanged():
    """The paper's launching wavevector: the README's gap and Zak phase, and its free-surface poles."""
    k = (1.9, 0.0)
    pb = projected_bands(MODEL, k)
    gap = [g for g in pb.gaps if g.lower_hz < 141e3 < g.upper_hz][0]
    assert (round(gap.lower_hz / 1e3, 3), round(gap.upper_hz / 1e3, 3)) == (138.383, 145.476)
    assert zak_phases(MODEL, k).below(gap.bands_below) == 1.0
    poles = surface_state_frequencies(MODEL, k, "free", gaps_hz=[(gap.lower_hz, gap.upper_hz)])[0][2]
    np.testing.assert_allclose(poles / 1e3, [140.9558, 141.1824], atol=5e-5)


@pytest.mark.parametrize("cut", ["110", "111"])
def test_zak_phases_are_quantised_and_the_origin_shift_is_n_pi(cut):
    for k in K_RANDOM:
        term = zak_phases(MODEL, k, surface=cut)
        bead = zak_phases(MODEL, k, surface=cut, origin="bead")
        assert term.surface == cut
        for n, (t, b) in enumerate(zip(term.phase_pi, bead.phase_pi)):
            assert (t is None) == (b is None)
            if t is not None:
                assert t in (0.0, 1.0) and (t - b - n) % 2 == 0


@pytest.mark.parametrize("cut, k, termination, pole_khz, layers", [
    ("111", (1.2, 0.3), "wall", 123.258797, 200),
    ("110", (1.2, 0.7), "free", 121.247706, 120),
])
def test_green_poles_agree_with_thick_slabs(cut, k, termination, pole_khz, layers):
    pb = projected_bands(MODEL, k, surface=cut)
    gap = [g for g in pb.gaps if g.lower_hz < pole_khz * 1e3 < g.upper_hz][0]
    bounded = [(gap.lower_hz, gap.upper_hz)]
    for side in ("top", "bottom"):  # the two surfaces of a cut are images under inversion x time reversal
        poles = surface_state_frequencies(MODEL, k, termination, side=side, surface=cut, gaps_hz=bounded)[0][2]
        np.testing.assert_allclose(poles / 1e3, [pole_khz], rtol=1e-8)
    slab = Slab(layers, termination, termination, model=MODEL, surface=cut).finalized()
    f = solve(slab, k, (gap.lower_hz / 1e3, gap.upper_hz / 1e3), vectors=False).frequencies_hz
    assert len(f) == 2  # the top and the bottom state, split by their overlap
    assert f[0] < poles[0] < f[1]
    assert abs(f.mean() - poles[0]) / poles[0] < 1e-6
    # The split decays with the slowest bulk channel at the pole, which is finite in the gap.
    assert np.all(np.isfinite(evanescent_decay_lengths(MODEL, k, poles, surface=cut)))


@pytest.mark.parametrize("cut", ["110", "111"])
def test_large_slab_spectra_lie_in_the_projected_bulk_except_surface_states(cut):
    k = (1.2, 0.3)
    slab = Slab(60, "free", "free", model=MODEL, surface=cut).finalized()
    modes = solve(slab, k, (60.0, 160.0), vectors=True)
    c = classify_modes(slab, k, modes.frequencies_hz, modes.vectors, persistence=False)
    in_gap = c.in_gap
    assert in_gap.any() and (~in_gap).sum() > 100
    # Every mode outside the projected bulk is a surface state: next to a pole of the semi-infinite
    # surface (within the finite-size shift), and flagged localized unless that pole is so close to
    # its gap edge that its tail reaches across the slab.
    gaps = [(c.projected.gaps[g].lower_hz, c.projected.gaps[g].upper_hz) for g in sorted(set(c.gap_index[in_gap]))]
    poles = np.concatenate([f for _, _, f in surface_state_frequencies(MODEL, k, "free", surface=cut, gaps_hz=gaps)])
    for f, side in zip(c.frequencies_hz[in_gap], c.side[in_gap]):
        nearest = poles[np.argmin(np.abs(poles - f))]
        assert abs(f - nearest) < 1e-3 * nearest, (f, poles)
        tail = evanescent_decay_lengths(MODEL, k, [nearest], surface=cut)[0, 0]
        assert side != "none" or tail > 60 / 8, (f, tail)
    assert np.sum(c.side[in_gap] != "none") >= 2


def test_iso_maps_are_positive_and_peak_at_a_surface_state():
    """(111) free at the K̄ state of 141.86 kHz: both maps peak on the K̄ points of a 9 x 9 grid."""
    k_bar = np.array([-1.8856180831641267, 0.0])
    pole = surface_state_frequencies(MODEL, k_bar, "free", surface="111", gaps_hz=[(129.07e3, 143.29e3)])[0][2]
    f0 = float(pole[np.argmin(np.abs(pole - 141.86e3))])
    kx, ky, _ = zone_grid("111", 9)
    assert np.isclose(kx[0], k_bar[0]) and np.isclose(ky[4], 0.0)
    for m in (spectral_map(MODEL, "111", f0, 9, broadening_hz=20.0),
              slab_map(MODEL, "111", f0, 9, 24, broadening_hz=20.0)):
        v = m.values_per_hz
        assert v.shape == (9, 9) and np.all(np.isfinite(v)) and np.all(v >= 0.0)
        assert v[0, 4] >= 0.5 * v.max() and v[0, 4] > 100 * np.median(v)
        assert np.isclose(m.value_at(k_bar), v[0, 4])
    # The map is the spectral function, batched: the same value computed on its own.
    single = spectral_function(MODEL, k_bar, [f0], "free", surface="111", broadening_hz=20.0)[0, 0]
    np.testing.assert_allclose(spectral_map(MODEL, "111", f0, 9, broadening_hz=20.0).values_per_hz[0, 4], single,
                               rtol=1e-10)


def test_iso_map_npz_round_trip(tmp_path):
    from slabmodes.io import isomap

    m = spectral_map(MODEL, "110", 141e3, 5)
    ring = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.1]])
    from dataclasses import replace

    m = replace(m, rings=(ring,), ring_frequency_khz=((146.8, 148.2),))
    isomap.write(tmp_path / "m.npz", m)
    back = isomap.read(tmp_path / "m.npz")
    assert (back.kind, back.surface, back.frequency_hz, back.termination) == ("green", "110", 141e3, "free")
    np.testing.assert_array_equal(back.values_per_hz, m.values_per_hz)
    np.testing.assert_array_equal(back.rings[0], ring)
    assert list(back.points) == list(m.points)
    from slabmodes.plots import isomap as isomap_plot

    isomap_plot.write_png(tmp_path / "m.png", back)
    assert (tmp_path / "m.png").stat().st_size > 1000


@pytest.mark.parametrize("argv, bad", [
    (["--frequency", "141", "--grid", "1"], "1"),
    (["--frequency", "-3"], "-3"),
    (["--frequency", "141", "--grid", "5", "--broadening-khz", "0"], "0"),
    (["--frequency", "141", "--grid", "5", "--slab-layers", "4"], "4"),
    (["--frequency", "141", "--grid", "5", "-o", "map.h5"], "map.h5"),
])
def test_bad_isomap_input_exits_2_with_one_line(argv, bad, tmp_path, monkeypatch, capsys):
    from slabmodes.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["spectral", "--surface", "111", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and bad in err
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_isomap_cli_writes_npz_and_png(tmp_path, monkeypatch, capsys):
    from slabmodes.cli import main
    from slabmodes.io import isomap

    monkeypatch.chdir(tmp_path)
    assert main(["spectral", "--surface", "111", "--frequency", "141", "--grid", "7", "--slab-layers", "8",
                 "--ring-window-khz", "0", "--json"]) == 0
    for name in ("spectral.npz", "spectral.png", "spectral_slab.npz", "spectral_slab.png"):
        assert (tmp_path / name).is_file(), name
    assert isomap.read(tmp_path / "spectral_slab.npz").layers == 8


def test_thickness_cli_on_a_111_surface(capsys):
    """``thickness --surface 111``: the slab it picks meets the target against the (111) pole."""
    import json

    from slabmodes.analysis.thickness import surface_state_error
    from slabmodes.cli import main

    assert main(["thickness", "--surface", "111", "--k", "1.2", "0.3", "--frequency", "123.26", "--top", "wall",
                 "--bottom", "wall", "--rtol", "1e-6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["surface"] == "111"
    assert abs(out["reference_khz"] - 123.258797) < 1e-6
    ref = out["reference_khz"] * 1e3
    poles = [ref, ref]  # the top and the bottom wall surface: one level
    err = surface_state_error(MODEL, (1.2, 0.3), out["layers"], ref, poles, tuple(g * 1e3 for g in out["gap_khz"]),
                              top="wall", bottom="wall", surface="111")
    assert err <= 1e-6 * 1.5  # the prediction (the check is off), within its calibrated model


def test_thickness_follows_the_envelope_of_an_oscillating_decay():
    """At K̄ of (111) the slab error is ~1e3 larger for N = 2 mod 3 (ABC stacking): the envelope is calibrated."""
    from slabmodes.analysis import choose_thickness

    k_bar = (4 * np.sqrt(2) / 3, 0.0)
    choice = choose_thickness(MODEL, k_bar, 141.86e3, 1e-10, surface="111", check=True)
    assert choice.envelope_layers == 3
    e = choice.measured_rtol
    assert e[choice.layers] <= 1e-10 < e[choice.layers - 1]
    assert all(e[n] <= 1e-10 for n in e if n >= choice.layers)

"""Mirror sectors (docs/model.md §8): projections, parities, bound states in the continuum, poles."""
from copy import deepcopy
import json
import time

import numpy as np
import pytest

from slabmodes.analysis import classify_modes, evanescent_decay_lengths, projected_bands, zak_phases
from slabmodes.analysis.greens import surface_blocks, surface_state_frequencies, surface_state_sectors
from slabmodes.analysis.projected import projected_band_ranges, sector_projected_bands
from slabmodes.analysis.sectors import mirror_line
from slabmodes.assembly import Slab, bulk_dynamical_matrix
from slabmodes.errors import ParameterError
from slabmodes.solvers import solve

K_LAUNCH = [1.9, 0.0]
ON_LINES = ([1.9, 0.0], [0.7, 0.0], [0.0, 1.2], [0.4, 0.4], [0.6, -0.6])


@pytest.mark.parametrize("k", ON_LINES)
def test_mirror_commutes_with_bulk_and_slab_blocks_on_its_line(model, k, rng):
    line = mirror_line(k)
    P = line.operator
    assert np.allclose(P @ P, np.eye(6)) and np.allclose(P, P.T)
    D = bulk_dynamical_matrix(model, np.column_stack([np.full(5, k[0]), np.full(5, k[1]), rng.uniform(0, 4, 5)]))
    assert np.abs(P @ D - D @ P).max() <= 1e-14 * np.abs(D).max()
    for term in ("free", "wall", "fixed"):
        b = surface_blocks(model, k, term)
        for block in (b.surface[0], b.bulk[0], b.inward[0]):
            assert np.abs(P @ block - block @ P).max() <= 1e-14 * np.abs(b.bulk).max()


def test_off_mirror_lines_there_is_no_sector(model):
    k = [0.984077, 0.457883]
    assert mirror_line(k) is None
    assert sector_projected_bands(model, k) is None
    with pytest.raises(ParameterError, match="no mirror line"):
        projected_bands(model, k, sector="even")
    # ... and the mirror does not commute there.
    D = bulk_dynamical_matrix(model, [k[0], k[1], 0.3])
    P = mirror_line([0.3, 0.0]).operator
    assert np.abs(P @ D - D @ P).max() > 1e-3 * np.abs(D).max()


@pytest.mark.parametrize("k", ON_LINES)
def test_the_two_sector_projections_are_the_full_projection(model, k):
    """Every sector band is a full band, and the six sector bands are the six full bands."""
    full = projected_bands(model, k)
    sectors = sector_projected_bands(model, k)
    assert all(s.frequencies_hz.shape[1] == 3 for s in sectors.values())
    merged = np.sort(np.hstack([sectors["even"].frequencies_hz, sectors["odd"].frequencies_hz]), axis=1)
    assert np.allclose(merged, full.frequencies_hz, rtol=1e-12, atol=1e-6)
    # A frequency is in a gap of the full projection iff it is in a gap of both sectors.
    f = np.linspace(1e3, 200e3, 4001)
    in_full = full.gap_index(f) >= 0
    in_both = (sectors["even"].gap_index(f) >= 0) & (sectors["odd"].gap_index(f) >= 0)
    edges = np.concatenate([full.band_min_hz, full.band_max_hz])
    clear = np.min(np.abs(f[:, None] - edges[None]), axis=1) > 1.0  # off the refined edges
    assert np.array_equal(in_full[clear], in_both[clear])
    lo, hi = projected_band_ranges(model, [k], sector="even")
    assert lo.shape == (1, 3) and np.all(lo[0] >= sectors["even"].band_min_hz - 1e-6)


def test_sector_zak_phases_add_up_to_the_full_one(model):
    # k_x = 1.9: the 138.4-145.5 kHz gap has 1 even and 2 odd bands below it.
    full = zak_phases(model, K_LAUNCH).below(3)
    even = zak_phases(model, K_LAUNCH, sector="even").below(1)
    odd = zak_phases(model, K_LAUNCH, sector="odd").below(2)
    assert (even + odd) % 2 == full == 1.0
    assert (even, odd) == (1.0, 0.0)


def test_zak_phases_at_gamma_bar_are_cheap(model):
    t = time.perf_counter()
    z = zak_phases(model, [0.0, 0.0])
    assert time.perf_counter() - t < 2.0  # was 20-35 s: bands that touch at k_z = 0 are undefined at once
    assert z.phase_pi[1] is None and z.n_kz < 5000


@pytest.fixture(scope="module")
def _free_60_launch_once():
    """A 60-layer free slab at the launching k∥, solved and classified once for the module."""
    slab = Slab(60).finalized()
    modes = solve(slab, K_LAUNCH, (60.0, 150.0))
    return slab, classify_modes(slab, K_LAUNCH, modes.frequencies_hz, modes.vectors, persistence=False)


@pytest.fixture
def free_60_launch(_free_60_launch_once):
    """The slab (immutable) and a deep copy of its classification per test (arrays a test could change)."""
    slab, classification = _free_60_launch_once
    return slab, deepcopy(classification)


def test_every_classified_mode_has_a_parity(free_60_launch):
    _, c = free_60_launch
    assert c.mirror == "y->-y"
    assert np.all(np.abs(np.abs(c.parity) - 1.0) < 1e-10)
    assert set(c.sector) == {"even", "odd"}
    # The paper's states: 140.956 kHz even, 141.182 kHz odd; 71.93 even, 69.45 and 72.31 odd.
    f = c.frequencies_hz / 1e3
    for target, sector in ((140.9558, "even"), (141.1824, "odd"), (71.9289, "even"), (69.4517, "odd"),
                           (72.3055, "odd")):
        near = np.abs(f - target) < 1e-3
        assert near.sum() == 2 and set(c.sector[near]) == {sector}
        assert all(c.binding[near] == "bound") and all(c.in_sector_gap[near])


def test_free_band_below_1_74_is_bound_in_its_sector_continuum_of_the_other(model):
    """At k_x = 1.5 pi/a there is no full gap near 138 kHz, but the even sector has one."""
    k = [1.5, 0.0]
    slab = Slab(40, model=model).finalized()
    modes = solve(slab, k, (125.0, 150.0))
    c = classify_modes(slab, k, modes.frequencies_hz, modes.vectors, persistence=False)
    states = np.flatnonzero(c.side != "none")
    assert len(states) == 2
    for i in states:
        assert c.sector[i] == "even" and not c.in_gap[i] and c.in_sector_gap[i]
        assert c.binding[i] == "bound_in_continuum"
        assert c.mode_class[i] == "topological" and c.sector_zak_phase_pi[i] == 1.0
        # in the odd sector's continuum:
        assert c.sector_projected["odd"].gap_index(c.frequencies_hz[i]) == -1
    # The semi-infinite even sector holds the same state (an exact pole in the even gap).
    even = sector_projected_bands(model, k)["even"]
    gaps = [(g.lower_hz, g.upper_hz) for g in even.gaps if np.isfinite(g.upper_hz)]
    poles = np.concatenate([f for _, _, f in surface_state_frequencies(model, k, "free", gaps_hz=gaps,
                                                                       sector="even")])
    assert np.min(np.abs(poles - c.frequencies_hz[states[0]])) < 1e-8 * poles.max()


def test_fixed_pole_at_145_92_is_an_even_bound_state_in_the_odd_continuum(model):
    even = sector_projected_bands(model, K_LAUNCH)["even"]
    odd = sector_projected_bands(model, K_LAUNCH)["odd"]
    gap = [g for g in even.gaps if g.bands_below == 2][0]
    assert 145.869e3 < gap.lower_hz < gap.upper_hz < 145.924e3
    (_, _, poles), = surface_state_frequencies(model, K_LAUNCH, "fixed", gaps_hz=[(gap.lower_hz, gap.upper_hz)],
                                               sector="even")
    assert len(poles) == 1 and abs(poles[0] - 145921.75) < 0.01
    assert odd.gap_index(poles[0]) == -1  # inside the odd continuum
    assert projected_bands(model, K_LAUNCH).gap_index(poles[0]) == -1  # so no full gap holds it
    (_, _, none), = surface_state_frequencies(model, K_LAUNCH, "fixed", gaps_hz=[(gap.lower_hz, gap.upper_hz)],
                                              sector="odd")
    assert len(none) == 0  # not an odd state
    # Weakly bound: 1.44 Hz below its sector's band edge, it decays over ~120 layers, as a state
    # bound at a band edge must (xi ~ delta^-1/2: xi sqrt(delta) is the same at k_x = 1.84).
    delta = gap.upper_hz - poles[0]
    xi = evanescent_decay_lengths(model, K_LAUNCH, poles, sector="even")[0, 0]
    assert 1.3 < delta < 1.6 and 110 < xi < 130
    k2 = [1.84, 0.0]
    g2 = [g for g in sector_projected_bands(model, k2)["even"].gaps if g.bands_below == 2][0]
    (_, _, p2), = surface_state_frequencies(model, k2, "fixed", gaps_hz=[(g2.lower_hz, g2.upper_hz)], sector="even")
    xi2 = evanescent_decay_lengths(model, k2, p2, sector="even")[0, 0]
    assert xi2 * np.sqrt(g2.upper_hz - p2[0]) == pytest.approx(xi * np.sqrt(delta), rel=0.02)


def test_fixed_termination_poles_are_found_and_agree_with_a_thick_slab(model):
    """The fixed state in the 2-3 gap at (0.984077, 0.457883) pi/a: its pole and its crossing count cancel."""
    k = [0.984077, 0.457883]
    (_, _, poles), = surface_state_frequencies(model, k, "fixed", gaps_hz=[(119.6e3, 124e3)])
    assert len(poles) == 1
    slab = Slab(120, top="fixed", bottom="fixed", model=model).finalized()
    modes = solve(slab, k, (120.3, 120.5), vectors=False)
    assert len(modes.frequencies_hz) == 2  # the top/bottom pair, split far below 1e-9
    assert np.allclose(modes.frequencies_hz, poles[0], rtol=1e-10)
    assert abs(poles[0] - 120404.0) < 0.5


def test_poles_carry_their_sector(model):
    rows = surface_state_sectors(model, K_LAUNCH, "free")
    gap = [r for r in rows if r[0] > 130e3 and r[1] < 150e3][0]
    assert np.allclose(gap[2] / 1e3, [140.95583, 141.18238], atol=1e-5)
    assert list(gap[3]) == ["even", "odd"]
    with pytest.raises(ParameterError, match="unknown option"):
        surface_state_sectors(model, K_LAUNCH, "free", grid=3)


def test_thin_slab_hybridised_pair_is_a_surface_pair(model):
    slab = Slab(10, model=model).finalized()
    modes = solve(slab, K_LAUNCH, (140.9, 141.0))
    c = classify_modes(slab, K_LAUNCH, modes.frequencies_hz, modes.vectors, persistence=False)
    assert len(c.frequencies_hz) == 2 and 5.0 < np.ptp(c.frequencies_hz) < 20.0  # split by ~10 Hz
    assert np.allclose(c.localization.weight_top, 0.5, atol=0.01)
    assert list(c.side) == ["both", "both"]
    assert list(c.mode_class) == ["topological", "topological"]


def test_one_sided_resonance_is_bulk_held_at_its_side(model):
    """A mode inside the continuum is bulk (it leaks), and one held at a surface says where and how."""
    k = [2.123609, 0.616734]
    slab = Slab(60, top="fixed", bottom="free", model=model).finalized()
    modes = solve(slab, k, (137.6, 137.7))
    c = classify_modes(slab, k, modes.frequencies_hz, modes.vectors, persistence=False)
    i = int(np.argmin(np.abs(c.frequencies_hz - 137.637e3)))
    assert c.localization.weight_bottom[i] > 0.99
    assert c.side[i] == "bottom" and c.mode_class[i] == "bulk" and c.binding[i] == "resonance"
    assert c.evidence(i)["rule"] == "continuum_resonance" and not c.in_gap[i]
    assert c.sector[i] is None and c.in_sector_gap[i] is None  # off every mirror line


def test_slab_json_reports_sector_and_sector_gap(capsys):
    from slabmodes.cli import main

    assert main(["slab", "--layers", "30", "--k", "1.5", "0", "--window", "130", "145", "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)["modes"]
    assert all(m["sector"] in ("even", "odd") and isinstance(m["in_sector_gap"], bool) for m in modes)
    bic = [m for m in modes if m["binding"] == "bound_in_continuum"]
    assert len(bic) == 2 and all(m["sector"] == "even" and not m["in_gap"] for m in bic)
    # Evidence from the even sector's semi-infinite chain: free and wall keep a state in that
    # sector gap (137.860 and 138.704 kHz), fixed does not.
    assert all(m["gap_terminations"] == ["free", "wall"] for m in bic)
    assert main(["slab", "--layers", "12", "--k", "1.0", "0.3", "--window", "130", "145", "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)["modes"]
    assert all(m["sector"] is None and m["in_sector_gap"] is None for m in modes)


def test_a_wall_state_sharing_a_count_cell_with_a_clamped_pole_is_found(model):
    """Wall state 119.79 kHz and the clamped-chain pole 120.404 kHz in one cell: the old count cancelled."""
    from slabmodes.analysis.greens import _negative_count
    from slabmodes.units import hz_to_omega2

    k = [0.984077, 0.457883]
    gap = [(119.5334e3, 124.1163e3)]
    (_, _, fine), = surface_state_frequencies(model, k, "wall", gaps_hz=gap, n_grid=64)
    (_, _, one_cell), = surface_state_frequencies(model, k, "wall", gaps_hz=gap, n_grid=2)
    assert len(fine) == 1 and np.allclose(one_cell, fine, rtol=1e-12)
    # The bare count of F's negative eigenvalues does not move across that cell:
    ends = hz_to_omega2(np.array([119.54e3, 124.11e3]))[None]
    n_minus = _negative_count(surface_blocks(model, k, "wall"), ends, tol=1e-14, max_iter=200)[0]
    assert n_minus[0] == n_minus[1]
    # A 120-layer wall/wall slab: the top/bottom pair, split by 0.7 mHz, centred on the pole.
    slab = Slab(120, top="wall", bottom="wall", model=model).finalized()
    modes = solve(slab, k, (119.7, 119.9), vectors=False)
    assert len(modes.frequencies_hz) == 2 and np.allclose(modes.frequencies_hz, fine[0], rtol=1e-8)
    assert abs(modes.frequencies_hz.mean() - fine[0]) < 1e-10 * fine[0]


def test_spectral_poles_carry_the_labels_of_slab_json(tmp_path, capsys):
    """`spectral --poles` labels every pole as `slab --json` labels the modes (docs/model.md §10.3, §10.5)."""
    from slabmodes.cli import main

    def poles(*args):
        assert main(["spectral", "--quiet", "--json", "--poles", "--nf", "41", "-o", str(tmp_path / "s.npz"),
                     "--overwrite", *args]) == 0
        return json.loads(capsys.readouterr().out)["surface_states"]

    free = poles("--k", "1.9", "0", "--window", "135", "150")
    assert np.allclose([p["frequency_khz"] for p in free], [140.95583, 141.18238], atol=1e-5)
    assert main(["slab", "--layers", "30", "--k", "1.9", "0", "--window", "138.5", "145.4", "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)["modes"]
    for p in free:
        same = [m for m in modes if abs(m["frequency_khz"] - p["frequency_khz"]) < 1e-3]
        assert same and all(m["sector"] == p["sector"] and m["in_sector_gap"] == p["in_sector_gap"]
                            and m["in_gap"] == p["in_gap"] and m["binding"] == p["binding"] for m in same)
    # The fixed surface's even state inside the odd continuum is found (its own sector's gap is searched)
    (bic,) = poles("--termination", "fixed", "--k", "1.9", "0", "--window", "135", "150")
    assert abs(bic["frequency_khz"] - 145.9217) < 1e-4
    assert (bic["sector"], bic["in_sector_gap"], bic["in_gap"], bic["binding"]) == \
        ("even", True, False, "bound_in_continuum")
    # Off every mirror line: no sector, as in slab --json.
    (off,) = poles("--termination", "fixed", "--k", "0.984077", "0.457883", "--window", "119.6", "124")
    assert (off["sector"], off["in_sector_gap"], off["in_gap"], off["binding"]) == (None, None, True, "bound")


def test_the_odd_drumhead_state_rests_on_the_full_gap_and_is_the_x_bar_partner_of_the_even_one(model):
    """docs/model.md §13: at (1.9, 0) pi/a the odd 141.18 kHz state's own sector has phase 0; it is
    topological by the full gap, and the JSON says so.  Evidence that the sector phase cannot overrule
    the full gap here: at X̄ the even and odd states are one degenerate pair (free and wall), the two
    sector projections coincide, and the bead-origin phases (the bulk polarisation, which the slab's
    mode count measures) of the even 1-band and the odd 2-band groups are equal; their
    termination-plane values differ only by the parity of the band count."""
    from slabmodes.analysis.poles import labelled_surface_poles
    from slabmodes.analysis.sectors import mode_parity, mode_sectors

    slab = Slab(40, model=model).finalized()
    modes = solve(slab, K_LAUNCH, (140.5, 141.5))
    c = classify_modes(slab, K_LAUNCH, modes.frequencies_hz, modes.vectors, persistence=False)
    rec = {(round(r["frequency_khz"], 3), r["sector"]): r for r in
           [dict(m, frequency_khz=f / 1e3) for m, f in zip(c.records(), c.frequencies_hz)]}
    even, odd = rec[(140.956, "even")], rec[(141.182, "odd")]
    assert even["class"] == odd["class"] == "topological"
    assert (even["sector_zak_phase"], even["topology_evidence"]) == (1.0, "full_gap_and_own_sector")
    assert (odd["sector_zak_phase"], odd["topology_evidence"]) == (0.0, "full_gap_not_own_sector")
    # at X̄: one degenerate even/odd pair of surface states, and one projected gap for both sectors
    for term in ("free", "wall"):
        p = [q for q in labelled_surface_poles(model, [2.0, 0.0], term, window_hz=(138e3, 145e3))]
        assert sorted(q.sector for q in p) == ["even", "odd"]
        assert abs(p[0].frequency_hz - p[1].frequency_hz) < 1e-9 * p[0].frequency_hz
    sectors = sector_projected_bands(model, [2.0, 0.0])
    gaps = [[(g.lower_hz, g.upper_hz) for g in sectors[s].gaps] for s in ("even", "odd")]
    assert np.allclose(gaps[0], gaps[1], rtol=1e-9)
    # bead-origin phases at (1.9, 0): equal (0) for the two groups below the drumhead gaps ...
    bead = {s: zak_phases(model, K_LAUNCH, sector=s, origin="bead").phase_pi for s in ("even", "odd")}
    assert bead["even"][1] == bead["odd"][2] == 0.0
    # ... and they are the parity of the slab's mode count below each sector gap, minus n N (free and fixed)
    sectors = sector_projected_bands(model, K_LAUNCH)
    for top in ("free", "fixed"):
        slab = Slab(40, top=top, bottom=top, model=model).finalized()
        full = solve(slab, K_LAUNCH, (1.0, 250.0))
        kind = mode_sectors(mode_parity(slab, full.vectors, mirror_line(K_LAUNCH)))
        for s in ("even", "odd"):
            for g in sectors[s].gaps[1:3]:
                if not g.upper_hz > g.lower_hz:
                    continue
                mid = 0.5 * (g.lower_hz + g.upper_hz)
                excess = int(np.sum(full.frequencies_hz[kind == s] < mid)) - g.bands_below * 40
                assert excess % 2 == bead[s][g.bands_below], (top, s, g.bands_below, excess)


@pytest.mark.parametrize("cut,k", [("110", (1.4142, 0.0)), ("110", (0.0, 0.6)), ("111", (0.0, 0.9)),
                                   ("111", (0.9 * np.cos(np.pi / 6), 0.9 * np.sin(np.pi / 6)))])
def test_sector_labels_of_cut_slabs_are_the_mirror_eigenvalues_of_their_vectors(model, cut, k):
    """On a mirror line of a (110) or (111) zone every mode's ``sector`` is the eigenvalue of the mirror
    applied to its (cluster-rotated) vector, ||P q - s q||_M ~ rounding, and the mirror commutes with K."""
    slab = Slab(16, top="free", bottom="fixed", model=model, surface=cut).finalized()
    line = mirror_line(k, surface=cut)
    assert line is not None
    P = np.kron(np.eye(slab.n_layers), line.operator)
    K = slab.stiffness(k, gauge="physical").toarray()
    assert np.abs(P @ K @ P - K).max() <= 1e-13 * np.abs(K).max()
    modes = solve(slab, k, (60.0, 150.0))
    c = classify_modes(slab, k, modes.frequencies_hz, modes.vectors, persistence=False)
    m = slab.mass_diagonal
    for i, s in enumerate(c.sector):
        q = c.vectors[:, i]
        sign = {"even": 1.0, "odd": -1.0}[s]
        assert np.sqrt(np.sum(m * np.abs(P @ q - sign * q) ** 2) / np.sum(m * np.abs(q) ** 2)) < 1e-6, (i, s)
    assert set(c.sector) == {"even", "odd"}


def test_a_110_state_bound_in_its_sector_gap_is_a_bic(model):
    """Issue 26: the (110) free-surface state at 140.932768 kHz, k∥ = (1.4142, 0) pi/a, lies in the even
    sector's gap inside the odd continuum: bound in the continuum, at the semi-infinite even pole, with a
    frequency independent of the thickness (its tail is ~2 layers)."""
    found = []
    for layers in (60, 120):
        slab = Slab(layers, top="free", bottom="fixed", model=model, surface="110").finalized()
        modes = solve(slab, (1.4142, 0.0), (140.90, 140.96))
        c = classify_modes(slab, (1.4142, 0.0), modes.frequencies_hz, modes.vectors)
        (i,) = np.flatnonzero(c.side == "top")
        assert c.sector[i] == "even" and c.in_sector_gap[i] and not c.in_gap[i]
        assert c.binding[i] == "bound_in_continuum" and c.evidence(i)["rule"] == "in_sector_gap_decays"
        found.append(c.frequencies_hz[i])
        pole = c.evidence(i)["pole_khz"] * 1e3
        assert abs(c.frequencies_hz[i] / pole - 1) < 1e-10
    assert abs(found[0] / found[1] - 1) < 1e-12
    assert abs(found[1] / 1e3 - 140.932768) < 1e-6

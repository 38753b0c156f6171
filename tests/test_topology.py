"""Zak phases along k_z and the bulk / trivial / topological classification."""
import numpy as np
import pytest

from slabmodes.analysis import Thresholds, classify_modes, zak_phase, zak_phases
from slabmodes.assembly import Slab
from slabmodes.errors import ParameterError
from slabmodes.solvers import solve

K_LAUNCH = [1.9, 0.0]


def test_zak_phase_is_quantised_where_defined(model, rng):
    for k in np.vstack([rng.uniform(0, 2, size=(4, 2)), [K_LAUNCH, [0.5, 0.05]]]):
        z = zak_phases(model, k)
        assert z.phase_pi[0] == 0.0 and z.phase_pi[6] == 0.0
        for n, p in enumerate(z.phase_pi):
            assert p is None or p in (0.0, 1.0)
            # Defined only where the direct gap above the group stays open along k_z (avoided
            # crossings down to ~1 Hz are resolved by the adaptive loop, true nodes are not).
            if 0 < n < 6 and p is not None:
                assert z.min_direct_gap_hz[n] > 1e-7 * 150e3


def test_termination_origin_adds_n_pi(model):
    for k in ([1.9, 0.0], [0.95, 0.05], [1.05, 0.05]):
        plane = zak_phases(model, k).phase_pi
        bead = zak_phases(model, k, origin="bead").phase_pi
        for n in range(7):
            if plane[n] is not None:
                assert plane[n] == (bead[n] + n) % 2


def test_drumhead_group_has_zak_phase_pi_at_the_launching_wavevector(model):
    # Three bands below the 138.4-145.5 kHz gap: pi from the termination plane, 0 from the bead.
    assert zak_phase(model, K_LAUNCH, 3) == 1.0
    assert zak_phase(model, K_LAUNCH, 3, origin="bead") == 0.0
    assert zak_phase(model, K_LAUNCH, 0) == 0.0  # below every band: trivial


def test_zak_phase_flips_across_a_projected_nodal_line(model):
    """The group of the two lowest bands flips from pi to 0 across a nodal line near k_x = pi/a.

    On Γ̄-X̄ itself (k_y = 0) the mirror y -> -y protects crossings of bands 2 and 3 along a
    whole curve of the k_y = 0 plane for k_x >= pi/a, so the phase is undefined there; the line
    k_y = 0.05 pi/a parallel to Γ̄-X̄ crosses the projected nodal line once, at k_x ≈ 0.997.
    """
    ky = 0.05
    left, right = zak_phases(model, [0.95, ky]), zak_phases(model, [1.05, ky])
    assert left.phase_pi[2] == 1.0 and right.phase_pi[2] == 0.0
    # Bisect on the phase; the direct gap between bands 2 and 3 closes where it flips.
    a, b = 0.95, 1.05
    for _ in range(12):
        mid = 0.5 * (a + b)
        p = zak_phases(model, [mid, ky]).phase_pi[2]
        if p is None:
            break
        a, b = (mid, b) if p == 1.0 else (a, mid)
    gap_a = zak_phases(model, [a, ky]).min_direct_gap_hz[2]
    gap_b = zak_phases(model, [b, ky]).min_direct_gap_hz[2]
    assert 0.99 < a < 1.0 and b - a < 1e-3 or p is None
    # The gap at the two ends of the final bracket is small: a node sits in between
    # (it closes linearly, ~3e5 Hz per pi/a; 1e-3 pi/a gives < 0.5 kHz).
    assert min(gap_a, gap_b) < 500.0
    # On Γ̄-X̄ itself the phase of this group is undefined past k_x = pi/a.
    assert zak_phases(model, [1.1, 0.0]).phase_pi[2] is None
    assert zak_phases(model, [0.9, 0.0]).phase_pi[2] == 1.0


@pytest.fixture
def free_classification(model):
    slab = Slab(60, model=model).finalized()
    modes = solve(slab, K_LAUNCH, (60.0, 150.0))
    return classify_modes(slab, K_LAUNCH, modes.frequencies_hz, modes.vectors), modes


def test_paper_states_on_a_free_surface(free_classification, model):
    c, modes = free_classification
    f = c.frequencies_hz / 1e3
    near_141 = np.abs(f - 141.07) < 0.2
    near_72 = np.abs(f - 71.0) < 2.0
    assert near_141.sum() == 4 and near_72.sum() == 6
    assert set(c.mode_class[near_141]) == {"topological"}
    assert set(c.mode_class[near_72]) == {"trivial"}
    assert sorted(c.side[near_141]) == ["bottom", "bottom", "top", "top"]
    assert all(z == 1.0 for z in c.zak_phase_pi[near_141])
    assert all(z == 0.0 for z in c.zak_phase_pi[near_72])
    assert set(c.mode_class[~(near_141 | near_72)]) == {"bulk"}
    rec = c.records()[int(np.flatnonzero(near_141)[0])]
    assert rec["class"] == "topological" and rec["in_gap"] and rec["zak_phase"] == 1.0
    assert 1.0 < rec["decay_length_layers"] < 2.5

    # Evidence by the semi-infinite Green's function: free and wall keep two states each in the
    # 138.4-145.5 kHz gap; the fixed termination keeps none at this k∥.
    gap = int(c.gap_index[np.argmax(c.mode_class == "topological")])
    counts = {t: len(c.persistence[t][gap]) for t in ("free", "wall", "fixed")}
    assert counts == {"free": 2, "wall": 2, "fixed": 0}
    slab = Slab(60, model=model).finalized()
    strict = classify_modes(slab, K_LAUNCH, modes.frequencies_hz, modes.vectors,
                            thresholds=Thresholds(require_persistence=True), projected=c.projected, zak=c.zak)
    assert "topological" not in set(strict.mode_class)


def test_fixed_termination_has_no_in_gap_surface_state(model):
    slab = Slab(40, top="fixed", bottom="fixed", model=model).finalized()
    modes = solve(slab, K_LAUNCH, (60.0, 150.0))
    c = classify_modes(slab, K_LAUNCH, modes.frequencies_hz, modes.vectors)
    assert not np.any(c.in_gap)
    # The one mode in a gap open to it is the even state 1.44 Hz under the top of the 54 Hz even gap
    # (docs/model.md §13): it decays over ~50-120 layers, so 40 layers cannot hold it, and the label
    # says so, with the semi-infinite pole it tends to and the layers it needs.
    held = c.mode_class != "bulk"
    assert list(c.mode_class[held]) == ["thickness_limited"] and list(c.binding[held]) == ["bound_in_continuum"]
    ev = c.evidence(int(np.flatnonzero(held)[0]))
    assert ev["rule"] == "in_sector_gap_too_thin" and abs(ev["pole_khz"] - 145.9217476) < 1e-6
    assert ev["layers_needed"] > 4 * slab.n_layers


def test_thresholds_are_checked():
    with pytest.raises(ParameterError, match="surface_weight"):
        Thresholds(surface_weight=1.5)
    with pytest.raises(ParameterError, match="origin"):
        zak_phases(None, [1.9, 0.0], origin="centre")


def test_slab_json_carries_the_classification(capsys):
    import json

    from slabmodes.cli import main

    assert main(["slab", "--layers", "30", "--k", "1.9", "0", "--window", "60", "142", "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)["modes"]
    for m in modes:
        assert m["class"] in ("bulk", "trivial", "topological", "thickness_limited")
        assert m["side"] in ("top", "bottom", "none") and m["evidence"]["rule"]
        assert isinstance(m["in_gap"], bool)
        assert m["zak_phase"] in (0.0, 1.0, None)
        assert m["decay_length_layers"] is None or m["decay_length_layers"] > 0
    surface = [m for m in modes if m["class"] != "bulk"]
    assert [m["class"] for m in surface] == ["trivial"] * 6 + ["topological"] * 4
    assert [m["side"] for m in surface] == ["top", "bottom"] * 5
    # Robustness evidence: free and wall surfaces keep states in both gaps, fixed in neither.
    assert all(m["gap_terminations"] == ["free", "wall"] for m in surface)


def test_bulk_evidence_computed_apart_gives_the_same_classification():
    """The k∥-only evidence (projected bands, Zak phases, both per sector) handed in equals computing it inside;
    evidence for another k∥ or cut is refused by name."""
    from slabmodes.analysis import bulk_evidence

    slab = Slab(40).finalized()
    modes = solve(slab, (1.9, 0.0), (60.0, 150.0))
    inside = classify_modes(slab, (1.9, 0.0), modes.frequencies_hz, modes.vectors)
    bulk = bulk_evidence(slab.model, (1.9, 0.0))
    assert bulk.sector_projected is not None and set(bulk.sector_zak) == {"even", "odd"}
    apart = classify_modes(slab, (1.9, 0.0), modes.frequencies_hz, modes.vectors, bulk=bulk)
    assert apart.records() == inside.records()
    assert bulk_evidence(slab.model, (0.7, 0.3)).sector_projected is None  # off the mirror lines
    with pytest.raises(ParameterError, match="bulk evidence is for"):
        classify_modes(slab, (1.9, 0.0), modes.frequencies_hz, modes.vectors, bulk=bulk_evidence(slab.model, (1.8, 0.0)))


DEEP_K = (1.03017, 0.74638)  # issue 26: fixed-top state 119.81002 kHz decaying over ~24 layers


def test_deep_in_gap_states_are_surface_states_at_any_depth(model):
    """A fixed top and a free bottom state decay over 24 and 40 layers: a 200-layer slab holds both as
    surface states (their energy is nowhere near the outer 4 layers), at the semi-infinite poles, with the
    fitted decay length of the slowest bulk channel; a slab of 60 layers cannot hold them and says so."""
    slab = Slab(200, top="fixed", bottom="free", model=model).finalized()
    modes = solve(slab, DEEP_K, (119.5, 120.0))
    c = classify_modes(slab, DEEP_K, modes.frequencies_hz, modes.vectors)
    held = np.flatnonzero(c.in_gap)
    assert list(c.side[held]) == ["bottom", "top"]
    assert all(c.mode_class[i] in ("trivial", "topological") and c.binding[i] == "bound" for i in held)
    for i in held:
        ev = c.evidence(i)
        xi = ev["decay_length_layers"]
        assert ev["rule"] == "in_gap_decays" and xi + 2 * ev["decay_length_error_layers"] <= ev["max_decay_layers"]
        assert c.localization.weight_top[i] + c.localization.weight_bottom[i] < 0.5  # not in 4 layers: deep
        # The tail is the slowest evanescent channel: the fit agrees with it to a few per cent.
        assert abs(xi / ev["channel_decay_length_layers"] - 1) < 0.05
        # Slab against semi-infinite pole: the tail's energy at the far side, exp(-2 N / xi).
        assert abs(c.frequencies_hz[i] / (ev["pole_khz"] * 1e3) - 1) < np.exp(-2 * slab.n_layers / xi)
    thin = Slab(60, top="fixed", bottom="free", model=model).finalized()
    modes = solve(thin, DEEP_K, (119.5, 120.0))
    t = classify_modes(thin, DEEP_K, modes.frequencies_hz, modes.vectors)
    limited = np.flatnonzero(t.mode_class == "thickness_limited")
    assert limited.size >= 1 and set(t.binding[limited]) == {"bound"}
    for i in limited:  # each tends to one of the poles the 200-layer slab holds
        ev = t.evidence(int(i))
        assert thin.n_layers < ev["layers_needed"] <= slab.n_layers
        assert np.min(np.abs([c.evidence(j)["pole_khz"] / ev["pole_khz"] - 1 for j in held])) < 1e-12

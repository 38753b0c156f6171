"""Design sweeps and inverse design: scaling identities, agreement with single evaluations and slab solves,
resume after a stop, closed-form inverse targets, files, plots and bad input."""
import json

import numpy as np
import pytest

from slabmodes.analysis import projected_bands, surface_state_frequencies
from slabmodes.design import Axis, Evaluator, design, model_of, reduced_form, scaling_exponent, sweep
from slabmodes.errors import ParameterError

K = (1.9, 0.0)
# Paper design at k∥ = 1.9 pi/a, free top: the two topological states (README, 1e-11 against slabs).
PAPER_STATES_HZ = (140955.82864586, 141182.3828044)


def _free_states(points):
    return [[s.frequency_hz for s in p.states if s.termination == "free"] for p in points]


# ----------------------------------------------------------------------------- scaling identities
def test_uniform_stiffness_scaling_moves_every_frequency_by_sqrt_s():
    # Independent of the sweep kernels: the analysis functions on the two models.
    base, scaled = model_of({}), model_of({"stiffness_scale": 4.0})
    f0 = surface_state_frequencies(base, K, "free")
    f1 = surface_state_frequencies(scaled, K, "free")
    for (lo0, hi0, s0), (lo1, hi1, s1) in zip(f0, f1):
        assert lo1 == pytest.approx(2 * lo0, rel=1e-9)
        np.testing.assert_allclose(s1, 2 * s0, rtol=1e-12)
    # The sweep shares one evaluation between the two and scales it.
    s = sweep([Axis("stiffness_scale", np.array([1.0, 4.0, 0.25]))], K, outputs=("gap", "states"))
    assert s.evaluated == 1
    f = np.array(_free_states(s.points))
    np.testing.assert_allclose(f[1], 2 * f[0], rtol=1e-14)
    np.testing.assert_allclose(f[2], 0.5 * f[0], rtol=1e-14)


@pytest.mark.parametrize("name, factor, exponent", [("bead_radius", 2.0, -1.0), ("youngs_modulus", 3.0, 0.5),
                                                    ("density", 0.5, -0.5), ("bridge_length", 4.0, -0.5)])
def test_scale_knobs_follow_the_stiffness_formulas(name, factor, exponent):
    from slabmodes.design import default_values

    x0 = default_values()[name]
    m0, m1 = model_of({}), model_of({name: factor * x0})
    assert reduced_form(m0)[0] == reduced_form(m1)[0]  # the shape of the spectrum is unchanged
    assert scaling_exponent(name, {}) == exponent
    pb0, pb1 = projected_bands(m0, K), projected_bands(m1, K)
    np.testing.assert_allclose(pb1.band_min_hz, factor ** exponent * pb0.band_min_hz, rtol=1e-9)
    assert m1.rotational_gamma_hz == pytest.approx(factor ** exponent * m0.rotational_gamma_hz, rel=1e-13)


def test_bridge_radius_and_poisson_ratio_change_the_shape():
    r0 = reduced_form(model_of({}))[0]
    assert reduced_form(model_of({"bridge_radius": 0.06}))[0] != r0
    assert reduced_form(model_of({"poisson_ratio": 0.2}))[0] != r0
    assert scaling_exponent("bridge_radius", {}) is None and scaling_exponent("poisson_ratio", {}) is None
    # With stiffnesses given directly the bead radius changes the lever arm: not a pure scale.
    assert scaling_exponent("bead_radius", {"kn": 3.9e8}) is None


# ----------------------------------------------------------------------------- points equal single evaluations
def test_sweep_points_equal_the_analysis_functions():
    s = sweep([Axis.grid("bridge_radius", 0.04, 0.06, 3)], K, terminations=("free", "wall", "fixed"),
              outputs=("gap", "states"))
    assert s.bands_below == 3
    for p in s.points:
        m = model_of(p.params)
        pb = projected_bands(m, K)
        gap = next(g for g in pb.gaps if g.bands_below == 3)
        assert p.gap_hz[0] == pytest.approx(gap.lower_hz, rel=1e-8)  # both refine the same extremes
        assert p.gap_hz[1] == pytest.approx(gap.upper_hz, rel=1e-8)
        np.testing.assert_allclose(p.band_min_hz, pb.band_min_hz, rtol=1e-8)
        for t in ("free", "wall", "fixed"):
            ref = surface_state_frequencies(m, K, t, gaps_hz=[p.gap_hz])[0][2]
            mine = [x.frequency_hz for x in p.states if x.termination == t]
            np.testing.assert_allclose(mine, ref, rtol=1e-12)
    paper = s.points[1]
    np.testing.assert_allclose(_free_states([paper])[0], PAPER_STATES_HZ, rtol=1e-11)
    assert [x.frequency_hz for x in paper.states if x.termination == "fixed"] == []  # no bound state (README)


def test_random_stiffness_sets_equal_the_analysis_functions(rng):
    """The batched kernels are linear in the four stiffnesses: any set, given directly, at any k∥, and the
    sweep's states are the poles of ``surface_state_frequencies`` (one pole finder) for every termination."""
    from slabmodes.design import PointResult  # noqa: F401 - the type the evaluator returns

    base = np.array(model_of({}).stiffness.as_tuple())
    terminations = ("free", "wall", "fixed")
    compared = 0
    for _ in range(4):
        kn, ks, gt, gb = base * rng.uniform(0.5, 1.5, 4)
        k = (rng.uniform(1.6, 2.0), rng.uniform(0.0, 0.2))
        ev = Evaluator(k, terminations, ("gap", "states"), comm=None)
        p = ev.evaluate([{"kn": kn, "ks": ks, "gt": gt, "gb": gb, "density": rng.uniform(5e3, 9e3)}])[0]
        m = model_of(p.params)
        pb = projected_bands(m, k)
        np.testing.assert_allclose(p.band_min_hz, pb.band_min_hz, rtol=1e-8)
        np.testing.assert_allclose(p.band_max_hz, pb.band_max_hz, rtol=1e-8)
        if p.gap_hz is not None:
            for t in terminations:
                ref = surface_state_frequencies(m, k, t, gaps_hz=[p.gap_hz])[0][2]
                mine = [x.frequency_hz for x in p.states if x.termination == t]
                # 1e-9: the same search on the same chain; the sweep's blocks are the canonical design's
                # (a common factor differs), so roots agree to the bisection's 1e-14 times a few.
                assert len(mine) == len(ref), (k, t)
                np.testing.assert_allclose(mine, ref, rtol=1e-9)
                compared += len(ref)
    assert compared > 0


def test_the_sweep_finds_the_fixed_state_a_thick_slab_holds():
    """Issue 26's stiffness set: the old design kernels missed this fixed-surface state (its zero of F sits on
    a pole of eps_s); the one pole finder reports it, and a thick fixed/free slab holds it at the top."""
    from slabmodes.analysis import classify_modes
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve

    k = (1.657, 0.1098)
    d = {"kn": 370225250.5061133, "ks": 192744874.18275955, "gt": 5.2723538417959865, "gb": 8.62392089577894}
    p = Evaluator(k, ("fixed",), ("gap", "states", "decay"), comm=None).evaluate([d])[0]
    (state,) = p.states
    assert abs(state.frequency_hz / 1e3 - 138.59537) < 1e-5
    m = model_of(p.params)
    np.testing.assert_allclose(state.frequency_hz, surface_state_frequencies(m, k, "fixed", gaps_hz=[p.gap_hz])[0][2],
                               rtol=1e-9)
    f0 = state.frequency_hz / 1e3
    labels = {}
    for layers in (120, 400):  # it decays over ~75 layers: 120 are too few, 400 hold it (the check)
        slab = Slab(layers, top="fixed", bottom="free", model=m).finalized()
        modes = solve(slab, k, (f0 - 0.01, f0 + 0.01), vectors=True)
        c = classify_modes(slab, k, modes.frequencies_hz, modes.vectors)
        (top,) = np.flatnonzero(c.side == "top")
        labels[layers] = c.mode_class[top], c.evidence(top)
    assert labels[120][0] == "thickness_limited" and 120 < labels[120][1]["layers_needed"] <= 400
    cls, ev = labels[400]
    assert cls in ("trivial", "topological") and abs(ev["pole_khz"] * 1e3 / state.frequency_hz - 1) < 1e-12
    # The slab's error is its tail's overlap with the far side, ~exp(-2 N / xi) in energy.
    assert abs(c.frequencies_hz[top] / state.frequency_hz - 1) < np.exp(-2 * 400 / ev["channel_decay_length_layers"])


@pytest.mark.parametrize("k", [K, (2.0, 0.0)])  # at X̄ the interlayer coupling is singular
def test_sweep_point_equals_a_slab_solve(k):
    from slabmodes.analysis import classify_modes, localization_metrics, separate_surfaces
    from slabmodes.assembly import Slab
    from slabmodes.solvers import solve

    p = sweep([Axis("poisson_ratio", np.array([0.35]))], k).points[0]
    slab = Slab(60, model=model_of(p.params)).finalized()
    lo, hi = p.gap_hz
    modes = solve(slab, k, (lo / 1e3, hi / 1e3), vectors=True, backend="dense")  # 360 DOF
    f, q, _ = separate_surfaces(slab, modes.frequencies_hz, modes.vectors)
    loc = localization_metrics(slab, q)
    top = loc.side == "top"
    order = np.argsort(f[top])
    assert top.sum() == len(p.states) == 2
    np.testing.assert_allclose(f[top][order], [s.frequency_hz for s in p.states], rtol=1e-10)
    # Decay lengths: the same fit on the exact semi-infinite profile and on the slab mode.
    np.testing.assert_allclose([s.decay_length_layers for s in p.states], loc.decay_length_layers[top][order],
                               rtol=0.03)
    assert all(s.mode_class == "topological" for s in p.states)
    if k == K:  # the slab's own classification (its Zak phases at X̄ take seconds: not repeated there)
        c = classify_modes(slab, k, modes.frequencies_hz, modes.vectors, persistence=False)
        assert set(c.mode_class[c.side == "top"]) == {"topological"}


# ----------------------------------------------------------------------------- cache and resume
def test_a_stopped_sweep_resumes_from_the_cache(tmp_path, monkeypatch):
    import sys

    import slabmodes.design._kernels as kernels

    monkeypatch.setattr(sys.modules["slabmodes.design._sweep"], "CHUNK", 3)
    sizes = []
    real = kernels.band_extremes
    monkeypatch.setattr(kernels, "band_extremes", lambda parts, **kw: sizes.append(len(parts)) or real(parts, **kw))
    axes = [Axis.grid("poisson_ratio", 0.2, 0.45, 10)]

    def stop_after_two_chunks(stage, done, total):
        if stage == "bands" and done >= 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(axes, K, outputs=("gap", "states"), cache_dir=tmp_path, progress=stop_after_two_chunks)
    assert sizes == [3, 3]
    resumed = sweep(axes, K, outputs=("gap", "states"), cache_dir=tmp_path)
    assert sizes[2:] == [3, 1]  # only the 4 designs the stopped run had not reached
    assert resumed.evaluated == 10 and resumed.loaded == 0  # their states were all still missing
    again = sweep(axes, K, outputs=("gap", "states"), cache_dir=tmp_path)
    assert again.evaluated == 0 and again.loaded == 10 and len(sizes) == 4
    fresh = sweep(axes, K, outputs=("gap", "states"))
    assert again.records() == fresh.records() == resumed.records()


def test_resume_recomputes_only_the_missing_stage(tmp_path, monkeypatch):
    import slabmodes.design._kernels as kernels

    axes = [Axis.grid("poisson_ratio", 0.25, 0.4, 4)]
    sweep(axes, K, outputs=("gap",), cache_dir=tmp_path)
    counted = []
    real = kernels.band_extremes
    monkeypatch.setattr(kernels, "band_extremes", lambda *a, **k: counted.append(1) or real(*a, **k))
    s = sweep(axes, K, outputs=("gap", "states"), cache_dir=tmp_path)
    assert counted == []  # the band edges came from the cache, only the states were computed
    assert all(len(p.states) == 2 for p in s.points)


# ----------------------------------------------------------------------------- inverse design
def test_inverse_design_reaches_the_closed_form_target():
    f0 = PAPER_STATES_HZ[0]
    target = 120e3
    r = design([("stiffness_scale", 0.3, 2.0)], K, target_frequency_hz=target)
    exact = (target / f0) ** 2  # f ~ sqrt(s)
    assert r.values["stiffness_scale"] == pytest.approx(exact, rel=1e-10)
    assert abs(r.residual_hz) < 1e-9 * target
    s = r.sensitivity["stiffness_scale"]
    assert s["exact_log_derivative"] == 0.5 and s["log_derivative"] == pytest.approx(0.5, rel=1e-6)
    r = design([("youngs_modulus", 50e9, 400e9)], K, target_frequency_hz=target, state_index=1)
    assert r.values["youngs_modulus"] == pytest.approx(200e9 * (target / PAPER_STATES_HZ[1]) ** 2, rel=1e-10)


def test_inverse_design_centre_and_widest_gap():
    r = design([("poisson_ratio", 0.2, 0.49)], K, centre=True)
    assert r.position_in_gap == pytest.approx(0.5, abs=1e-9)
    w = design([("poisson_ratio", 0.2, 0.45)], K, maximize_gap=True)
    width = lambda nu: (lambda p: (p.gap_hz[1] - p.gap_hz[0]) / p.gap_hz[1])(  # noqa: E731
        sweep([Axis("poisson_ratio", np.array([nu]))], K, outputs=("gap",)).points[0])
    nu = w.values["poisson_ratio"]
    assert width(nu) >= max(width(min(nu + 1e-3, 0.45)), width(max(nu - 1e-3, 0.2)))
    assert nu == 0.45  # the gap at 1.9 pi/a widens with Poisson's ratio all the way to the bound


def test_two_knobs_meet_two_conditions():
    r = design([("bridge_radius", 0.03, 0.08), ("poisson_ratio", 0.2, 0.49)], K, target_frequency_hz=120e3,
               centre=True)
    assert abs(r.residual_hz) < 1e-9 * 120e3
    assert r.position_in_gap == pytest.approx(0.5, abs=1e-8)
    p = sweep([Axis("bridge_radius", np.array([r.values["bridge_radius"]]))], K, outputs=("gap", "states"),
              fixed={"poisson_ratio": r.values["poisson_ratio"]}).points[0]
    assert p.states[0].frequency_hz == pytest.approx(120e3, rel=1e-9)


def test_unreachable_target_is_an_error_naming_the_range():
    with pytest.raises(ParameterError, match="not reached.*spans"):
        design([("stiffness_scale", 0.9, 1.1)], K, target_frequency_hz=100e3)


# ----------------------------------------------------------------------------- files and plots
@pytest.mark.parametrize("suffix", [".npz", ".h5"])
def test_sweep_files_round_trip(tmp_path, suffix):
    if suffix == ".h5":
        pytest.importorskip("h5py")
    from slabmodes.io import sweepfile

    s = sweep([Axis.grid("poisson_ratio", 0.25, 0.4, 2), Axis.grid("bridge_radius", 0.04, 0.05, 2, log=True)], K,
              terminations=("free", "wall"), outputs=("gap", "states", "decay", "class", "complete_gap"))
    before = json.dumps(s.records())
    path = sweepfile.write(tmp_path / f"s{suffix}", s)
    back = sweepfile.read(path)
    assert json.dumps(back.records()) == before == json.dumps(s.records())  # input unchanged too
    meta = sweepfile.read_metadata(path)
    assert [a["name"] for a in meta["axes"]] == ["poisson_ratio", "bridge_radius"] and meta["axes"][1]["log"]
    assert meta["units"]["axis_1"] == "1 (r_s / r_b)" and meta["units"]["gap_lower_hz"] == "Hz"
    assert back.shape == (2, 2)
    from slabmodes.io import load_result
    from slabmodes.plots import result_figure

    assert json.dumps(load_result(path).records()) == before  # the one result schema, kind Sweep
    assert meta["schema"] == "slabmodes-result/1" and meta["kind"] == "Sweep"
    assert result_figure(load_result(path)).axes  # slabmodes plot FILE draws it


def test_plots_are_written(tmp_path):
    from slabmodes.plots import sweepplots

    one = sweep([Axis.grid("poisson_ratio", 0.0, 0.4, 5)], K, outputs=("gap", "states"))
    two = sweep([Axis.grid("poisson_ratio", 0.0, 0.4, 3), Axis.grid("bridge_radius", 0.04, 0.06, 3)], K,
                outputs=("gap", "states"))
    for name, s in (("one.png", one), ("two.png", two)):
        path = sweepplots.write(tmp_path / name, s)
        assert path.stat().st_size > 10_000


def test_transitions_find_where_the_gap_closes():
    s = sweep([Axis.grid("poisson_ratio", -0.2, 0.4, 7)], K, outputs=("gap", "states"))
    events = s.transitions()
    kinds = [e["event"] for e in events]
    assert "gap opens" in kinds
    opens = next(e for e in events if e["event"] == "gap opens")
    assert opens["between"][0] < opens["estimate"] < opens["between"][1]
    from slabmodes.design import locate_transitions

    located = locate_transitions(s, xtol=1e-8)
    at = next(e["at"] for e in located if e["event"] == "gap opens")
    near = sweep([Axis("poisson_ratio", np.array([at * (1 - 1e-6), at * (1 + 1e-6)]))], K, outputs=("gap",),
                 gap_above_band=3)
    assert [p.gap_hz is None for p in near.points] == [True, False]  # closed just below, open just above
    enters = [e["at"] for e in located if "enters" in e["event"]]
    assert len(enters) == 2 and all(0.1 < x < 0.3 for x in enters)


# ----------------------------------------------------------------------------- CLI
def _cli(argv, capsys, monkeypatch, tmp_path):
    from slabmodes.cli import main

    monkeypatch.setenv("SLABMODES_CACHE", str(tmp_path / "cache"))
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_sweep_json_shape(capsys, monkeypatch, tmp_path):
    code, out, _ = _cli(["sweep", "--vary", "bridge_radius", "0.04", "0.05", "2", "--k", "1.9", "0",
                         "--terminations", "free,fixed", "--json"], capsys, monkeypatch, tmp_path)
    assert code == 0
    doc = json.loads(out)
    assert list(doc) == ["points"] and len(doc["points"]) == 2
    p = doc["points"][1]
    assert set(p) == {"params", "gap_khz", "surface_states"}
    assert p["params"] == {"bridge_radius": 0.05}
    assert p["gap_khz"][0] == pytest.approx(138.3828, abs=1e-4)
    assert [set(s) for s in p["surface_states"]] == [{"frequency_khz", "termination", "side", "class", "binding",
                                                     "decay_length_layers", "evidence"}] * 2
    assert p["surface_states"][0]["evidence"] == {"rule": "pole_in_gap", "bands_below": 3, "zak_phase": 1.0}
    assert p["surface_states"][0]["frequency_khz"] == pytest.approx(140.9558286, abs=1e-6)
    assert {s["termination"] for s in p["surface_states"]} == {"free"}
    assert p["surface_states"][0]["class"] == "topological"


def test_cli_design_json(capsys, monkeypatch, tmp_path):
    code, out, _ = _cli(["design", "--target-frequency", "150", "--vary", "stiffness_scale", "0.5", "2", "--json"],
                        capsys, monkeypatch, tmp_path)
    assert code == 0
    doc = json.loads(out)
    assert doc["values"]["stiffness_scale"] == pytest.approx((150e3 / PAPER_STATES_HZ[0]) ** 2, rel=1e-10)
    assert doc["sensitivity"]["stiffness_scale"]["exact_log_derivative"] == 0.5


@pytest.mark.parametrize("argv, needle", [
    (["--vary", "bridge_radus", "0.04", "0.05", "2"], "'bridge_radus'"),
    (["--vary", "bridge_radius", "-0.04", "0.05", "2"], "-0.04"),
    (["--vary", "youngs_modulus", "0", "1e11", "2"], "0.0"),
    (["--vary", "bridge_radius", "0.04", "0.05", "0"], "'0'"),
    (["--vary", "bridge_radius", "0.04", "0.05", "-3"], "'-3'"),
    (["--vary", "bridge_radius", "0.04", "0.05", "two"], "'two'"),
    (["--vary", "poisson_ratio", "0.3", "0.6", "2"], "0.6"),
    (["--vary", "kn", "1e8", "2e8", "2", "--set", "youngs_modulus", "1e11"], "not both"),
    (["--vary", "bridge_radius", "0.04", "0.05", "2", "--set", "densty", "7000"], "'densty'"),
    (["--vary", "bridge_radius", "0.04", "0.05", "2", "--terminations", "free,walls"], "'walls'"),
])
def test_cli_bad_input_is_one_line_exit_2(argv, needle, capsys, monkeypatch, tmp_path):
    code, out, err = _cli(["sweep", *argv, "--k", "1.9", "0"], capsys, monkeypatch, tmp_path)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and needle in err, err


def test_library_bad_input_names_the_value():
    with pytest.raises(ParameterError, match="COUNT of bridge_radius must be an integer >= 1, got 0"):
        Axis.grid("bridge_radius", 0.04, 0.05, 0)
    with pytest.raises(ParameterError, match="density must be > 0, got -1.0"):
        model_of({"density": -1.0})
    with pytest.raises(ParameterError, match="one or two"):
        sweep([Axis.grid("density", 1e3, 2e3, 2)] * 3, K)
    with pytest.raises(ParameterError, match="both swept and fixed"):
        sweep([Axis.grid("density", 1e3, 2e3, 2)], K, fixed={"density": 1e3})
    with pytest.raises(ParameterError, match="termination"):
        Evaluator(K, ("rigid",))


def test_public_names_exist():
    import slabmodes.design as d

    for name in d.__all__:
        assert hasattr(d, name), name
    assert callable(d.sweep) and callable(d.design)


@pytest.mark.mpi
def test_two_mpi_ranks_split_the_designs_and_equal_the_serial_sweep(tmp_path):
    import os
    import shutil
    import subprocess
    import sys

    if shutil.which("mpiexec") is None:
        pytest.skip("mpiexec not installed (openmpi-bin)")
    pytest.importorskip("mpi4py")
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1", OPENBLAS_NUM_THREADS="1", SLABMODES_CACHE=str(tmp_path))
    argv = ["sweep", "--vary", "poisson_ratio", "0.25", "0.45", "3", "--vary", "bridge_radius", "0.04", "0.06", "2",
            "--k", "1.9", "0", "--outputs", "gap,states,decay", "--json"]
    done = subprocess.run(["mpiexec", "-n", "2", "--oversubscribe", sys.executable, "-m", "slabmodes.cli", *argv],
                          env=env, capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    assert len(lines) == 1  # rank 0 prints
    serial = sweep([Axis.grid("poisson_ratio", 0.25, 0.45, 3), Axis.grid("bridge_radius", 0.04, 0.06, 2)], K,
                   outputs=("gap", "states", "decay"), comm=None)
    got, want = json.loads(lines[0])["points"], serial.records()
    assert [p["params"] for p in got] == [p["params"] for p in want]
    # Same numbers up to rounding (the subprocess runs BLAS on one thread, this process may not).
    np.testing.assert_allclose([p["gap_khz"] for p in got], [p["gap_khz"] for p in want], rtol=1e-12)
    for p, q in zip(got, want):
        assert [s["frequency_khz"] for s in p["surface_states"]] == pytest.approx(
            [s["frequency_khz"] for s in q["surface_states"]], rel=1e-12)
        assert [s["decay_length_layers"] for s in p["surface_states"]] == pytest.approx(
            [s["decay_length_layers"] for s in q["surface_states"]], rel=1e-8)


# ----------------------------------------------------------------------------- [sweep] scenes
SWEEP_SCENE = """
[scene]
name = "tiny-sweep"

[sweep]
terminations = ["free", "wall"]
outputs = ["gap", "states"]

[[sweep.vary]]
name = "poisson_ratio"
start = 0.25
stop = 0.4
count = 3

[sweep.fixed]
bridge_radius = 0.05

[outputs.sweep_result]
file = "s.npz"

[outputs.sweep_plot]
file = "s.png"

[outputs.sweep_table]
file = "s.json"
"""


def test_a_sweep_scene_runs_and_equals_the_library(tmp_path):
    from slabmodes.io import load_result
    from slabmodes.scene import parse_scene, run_scene

    scene = parse_scene(SWEEP_SCENE, "tiny.toml")
    assert scene.sweep.axes[0].name == "poisson_ratio" and scene.sweep.fixed == {"bridge_radius": 0.05}
    result = run_scene(scene, tmp_path / "out", cache_dir=tmp_path / "cache")
    names = sorted(p.name for p in result.files)
    assert names == ["s.json", "s.npz", "s.png"]
    direct = sweep([Axis.grid("poisson_ratio", 0.25, 0.4, 3)], K, terminations=("free", "wall"),
                   outputs=("gap", "states"), fixed={"bridge_radius": 0.05})
    doc = json.loads((tmp_path / "out" / "s.json").read_text())
    assert doc == json.loads(json.dumps({"points": direct.records()}))
    assert load_result(tmp_path / "out" / "s.npz").records() == direct.records()
    again = run_scene(scene, tmp_path / "out2", cache_dir=tmp_path / "cache")
    assert any("3 from the cache" in n for n in again.notes)


@pytest.mark.parametrize("old, new, needles", [
    ('name = "poisson_ratio"', 'name = "poisson"', ["sweep.vary", "'poisson'", "did you mean 'poisson_ratio'"]),
    ("count = 3", "count = 0", ["sweep.vary", "count", "0"]),
    ("stop = 0.4", "stop = 0.7", ["poisson_ratio", "0.7"]),
    ("bridge_radius = 0.05", "kn = 3e8", ["not both"]),
    ("[sweep.fixed]", "[model]\nradius_m = 0.004\n[sweep.fixed]", ["model", "sweep.fixed"]),
    ('file = "s.png"', 'file = "s.png"\n[outputs.band_plot]', ["band_plot", "not available for [sweep] scenes"]),
])
def test_bad_sweep_scenes_name_the_key(old, new, needles):
    from slabmodes.errors import SceneError
    from slabmodes.scene import parse_scene

    assert old in SWEEP_SCENE
    with pytest.raises(SceneError) as info:
        parse_scene(SWEEP_SCENE.replace(old, new, 1), "tiny.toml")
    message = str(info.value)
    assert "\n" not in message
    for n in needles:
        assert n in message, message

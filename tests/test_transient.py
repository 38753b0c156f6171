"""The time-domain solver (slabmodes.transient): energy, stability, the drive steady state, the paper's FFT question,
group velocity, MPI, files and bad input.

References first: the discrete energy the leapfrog scheme conserves (exactly, so the bar is rounding), the
stability limit against dense eigenvalues, the space-time FFT of an analytic plane wave; then agreement with the
frequency-domain ``drive`` and with the slab's eigen bands (the paper's Fig. 4b/4c question answered by its method).
"""
import copy
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import hilbert

from slabmodes.assembly import Slab
from slabmodes.assembly.box import Box
from slabmodes.errors import ParameterError
from slabmodes.io import load_result, save_result
from slabmodes.response import AbsorbingMargins, PhasedSource, Ribbon, drive
from slabmodes.solvers import solve
from slabmodes.transient import (Damping, LineSource, Recording, TimeProfile, box_sample, ribbon_sample, simulate,
                                 slab_sample, space_time_spectrum, stability_limit)
from slabmodes.transient._stability import sampled_frequency_hz, true_frequency_hz

# The bound of issue 28 on the relative drift of the undamped discrete energy.
ENERGY_DRIFT_BAR = 1e-6


def _small_ribbon(**kw):
    return ribbon_sample(6, 60, **kw)


# ----------------------------------------------------------------------------- energy and stability
@pytest.mark.parametrize("profile", [TimeProfile("burst", 141e3, cycles=3),
                                     TimeProfile("pulse", 100e3, bandwidth_hz=120e3)])
def test_undamped_discrete_energy_is_conserved(profile):
    r = simulate(_small_ribbon(), LineSource(profile, aperture_columns=10), 0.4e-3)
    assert r.energy_drift <= ENERGY_DRIFT_BAR
    # after the source has stopped, E(n+1/2) is constant and equals the work the source did
    after = r.energy_time_s > profile.end_time_s(r.dt_s) + 2 * r.dt_s
    assert after.sum() > 10 and r.energy_j[after].min() > 0
    np.testing.assert_allclose(r.energy_j[after], r.work_j[after][-1], rtol=1e-12)


def test_energy_balance_holds_with_damping_and_a_harmonic_source():
    damping = Damping(2e3, AbsorbingMargins(columns=15, loss=0.3), 141e3)
    r = simulate(_small_ribbon(), LineSource(TimeProfile("harmonic", 141e3, ramp_cycles=4), aperture_columns=10),
                 0.3e-3, damping=damping)
    assert r.energy_drift <= ENERGY_DRIFT_BAR
    assert r.work_j[-1] < np.max(r.work_j)  # the dissipation term is really active


def test_stability_limit_brackets_the_largest_eigenvalue():
    s = _small_ribbon(top="fixed")
    h = s.matrix()
    lam = np.linalg.eigvalsh(h.toarray())[-1]
    limit = stability_limit(h)
    # Lanczos + residual bound within 1e-3 of the top (measured 4e-4 here) and never above Gershgorin
    assert lam * (1 - 1e-3) <= limit.lambda_max <= limit.gershgorin_bound
    assert limit.dt_s == pytest.approx(0.9 * 2 / np.sqrt(limit.lambda_max))
    with pytest.raises(ParameterError, match="stability limit"):
        simulate(s, LineSource(aperture_columns=10), 1e-4, dt_s=1.01 * limit.dt_limit_s)


def test_frequency_maps_of_the_scheme_are_inverse():
    dt = 1.5e-6
    f = np.linspace(0, 0.999 / (np.pi * dt), 50)
    np.testing.assert_allclose(true_frequency_hz(sampled_frequency_hz(f, dt), dt), f, rtol=1e-12, atol=1e-9)
    with pytest.raises(ParameterError, match="resolves"):
        sampled_frequency_hz(1.01 / (np.pi * dt), dt)


# ----------------------------------------------------------------------------- the FFT
def test_plane_wave_peaks_at_plus_k_and_plus_f():
    """Re(exp(i (k x - omega t))) travels to +x: it must appear at (+k, +f) (the package's time dependence)."""
    dt, k, f = 1e-6, 1.25, 120e3
    x = 0.5 * np.arange(128)
    t = dt * np.arange(1024)
    a = 1.0  # x in units of a
    u = np.cos(np.pi * k * x[None, :] / a - 2 * np.pi * f * t[:, None])
    d = space_time_spectrum(u, dt, x)
    i, j = np.unravel_index(np.argmax(d.amplitude), d.amplitude.shape)
    assert abs(d.k_pi_over_a[i] - k) <= d.k_bin_pi_over_a and abs(d.frequency_hz[j] - f) <= d.frequency_bin_hz


def test_slab_time_spectrum_peaks_on_its_eigenfrequencies_at_the_default_step():
    """At 0.9 of the stability limit the scheme's frequencies are ~9 % off at 141 kHz; the true axis removes it."""
    slab = Slab(12).finalized()
    r = simulate(slab_sample(slab, (1.9, 0.0)), LineSource(TimeProfile("pulse", 141e3, bandwidth_hz=8e3)), 4e-3)
    modes = solve(slab, (1.9, 0.0), (138.5, 145.3), vectors=False).frequencies_hz
    peak = r.dispersion.peak_frequency_hz(1.9, (138.5e3, 145.3e3))
    assert np.min(np.abs(modes - peak)) <= r.dispersion.frequency_bin_hz
    sampled = r.dispersion.sampled_frequency_hz[np.argmin(np.abs(r.dispersion.frequency_hz - peak))]
    assert sampled > 1.05 * peak  # the raw FFT axis alone would be off by more than 5 %


@pytest.mark.parametrize("top,on_band", [("free", True), ("fixed", False)])
def test_fig4_question_answered_in_the_time_domain(top, on_band):
    """k_x = 1.9 pi/a, source at the ante-penultimate layer: a free top's FFT peaks on the 140.96-141.18 kHz
    surface band within one bin, a fixed top's does not (bottom fixed in both, so no bottom state competes)."""
    s = ribbon_sample(16, 200, top=top, bottom="fixed")
    r = simulate(s, LineSource(TimeProfile("pulse", 141e3, bandwidth_hz=6e3), k_x_pi_over_a=1.9), 2.5e-3)
    d = r.dispersion
    peak = d.peak_frequency_hz(1.9, (130e3, 150e3))
    distance = max(140.956e3 - peak, peak - 141.182e3, 0.0)
    assert (distance <= d.frequency_bin_hz) == on_band, (top, peak, d.frequency_bin_hz)
    if not on_band:  # what a fixed top shows instead: its own state at the bulk edge (the paper's 145 kHz)
        modes = solve(Slab(16, top="fixed", bottom="fixed").finalized(), (1.9, 0), (130, 150), vectors=False)
        assert np.min(np.abs(modes.frequencies_hz - peak)) <= 3 * d.frequency_bin_hz


# ----------------------------------------------------------------------------- drive and group velocity
def test_damped_harmonic_steady_state_equals_drive():
    """Margins as drive's; the carrier is pre-warped and the margins' rate made exact at the frequency, so the
    discrete steady state is the frequency-domain response whatever dt.  50 kHz: every wave reaches the margins
    within the run (at 60 kHz a slow branch still rings at 2e-3 after 4 ms)."""
    layers, columns, f0 = 8, 200, 50e3
    margins = AbsorbingMargins(columns=60, loss=0.3)
    reference = drive(Ribbon(layers, columns), f0, PhasedSource(aperture_columns=20), margins)
    sample = ribbon_sample(layers, columns)
    duration = 3e-3
    r = simulate(sample, LineSource(TimeProfile("harmonic", f0, ramp_cycles=30), aperture_columns=20), duration,
                 recording=Recording("all", start_s=duration - 0.1e-3), damping=Damping(margins=margins,
                                                                                       margin_frequency_hz=f0))
    omega_s = 2 * np.pi * sampled_frequency_hz(f0, r.dt_s)
    basis = np.column_stack([np.cos(omega_s * r.time_s), np.sin(omega_s * r.time_s)])
    coef, *_ = np.linalg.lstsq(basis, r.recorded_field.reshape(len(r.time_s), -1), rcond=None)
    q = (coef[0] + 1j * coef[1]).reshape(-1, 6)  # u(t) = Re(q exp(-i omega t))
    ijl = sample.bead_coordinates(r.recorded_beads)
    expected = reference.field[ijl[:, 0] * layers + ijl[:, 2]]  # ribbon site (column, layer)
    assert np.linalg.norm(q - expected) / np.linalg.norm(expected) < 1e-3


def test_burst_group_velocity_equals_the_band_slope():
    """Time of flight of an 8-cycle burst on the lowest (Rayleigh-like) surface band at k_x = pi/a between two
    columns 22.5 a apart, against d omega / d k of the eigen band.  dt = a quarter of the default: the
    scheme's own group velocity is v_g / cos(omega_s dt / 2) (0.2 % here, 4 % at the default step)."""
    layers, k0, dk = 10, 1.0, 0.01
    slab = Slab(layers).finalized()
    a = slab.model.lattice_constant

    def lowest(k):
        return solve(slab, (k, 0.0), (1.0, 120.0), vectors=False).frequencies_hz[0]

    f0 = lowest(k0)
    v_band = 2 * np.pi * (lowest(k0 + dk) - lowest(k0 - dk)) / (2 * dk * np.pi / a)
    sample = ribbon_sample(layers, 240)
    dt = 0.25 * stability_limit(sample.matrix()).dt_s
    source = LineSource(TimeProfile("burst", f0, cycles=8), k_x_pi_over_a=k0, aperture_columns=40, center_column=60)
    r = simulate(sample, source, 0.65e-3, dt_s=dt)
    u = r.recorded_field[:, :, 2]

    def arrival(column):  # envelope peak, refined by a parabola through its three samples
        env = np.abs(hilbert(u[:, column]))
        i = int(np.argmax(env))
        y0, y1, y2 = env[i - 1:i + 2]
        return r.time_s[i] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * (r.time_s[1] - r.time_s[0])

    x = r.recorded_positions_m[:, 0]
    v = (x[135] - x[90]) / (arrival(135) - arrival(90))
    theta = np.pi * sampled_frequency_hz(f0, r.dt_s) * r.dt_s
    # 3 %: the envelope peak of a finite dispersive packet (measured 1.0 %)
    assert v == pytest.approx(v_band / np.cos(theta), rel=0.03)


# ----------------------------------------------------------------------------- samples, files, CLI
def test_ribbon_sample_is_drives_ribbon_up_to_the_dof_order():
    s = ribbon_sample(5, 12, top="fixed")
    k = Ribbon(5, 12, top="fixed").finalized().stiffness(0.0)
    ijl = s.bead_coordinates()
    perm = (6 * (ijl[:, 0] * 5 + ijl[:, 2])[:, None] + np.arange(6)).ravel()
    m = np.tile(s.bead_mass, s.n_beads)
    h = s.matrix().toarray()
    expected = (k[perm][:, perm].toarray() / np.sqrt(m)[:, None]) / np.sqrt(m)[None, :]
    np.testing.assert_allclose(h, expected, rtol=0, atol=1e-13 * np.abs(expected).max())


def test_box_line_source_and_line_record():
    s = box_sample(Box((12, 6, 6), faces={"bottom": "fixed"}))
    src = LineSource(aperture_columns=3)
    dofs, force = src.spatial_profile(s)
    ijl = s.bead_coordinates(dofs // 6)
    assert set(ijl[:, 2]) == {3} and set(ijl[:, 0]) == {5, 6, 7}  # layer N-3, three columns, every y row
    assert len(dofs) == 3 * 3  # 3 beads of layer 3 along y per column (j of the right parity)
    line = Recording().beads(s)
    lc = s.bead_coordinates(line)
    assert np.array_equal(lc[:, 0], np.arange(12)) and set(lc[:, 2]) == {5}


def test_result_file_round_trip_and_plot_kind(tmp_path):
    r = simulate(_small_ribbon(), LineSource(aperture_columns=10), 0.1e-3)
    before = copy.deepcopy(r.recorded_field)
    path = save_result(tmp_path / "t.npz", r)
    back = load_result(path)
    np.testing.assert_array_equal(r.recorded_field, before)
    for name in ("recorded_field", "time_s", "energy_j", "recorded_beads"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name))
    np.testing.assert_array_equal(back.dispersion.amplitude, r.dispersion.amplitude)
    np.testing.assert_array_equal(back.dispersion.frequency_hz, r.dispersion.frequency_hz)
    assert back.summary()["energy_drift"] == r.energy_drift and back.dt_s == r.dt_s


def test_interrupted_writes_leave_no_half_result(tmp_path, monkeypatch):
    import slabmodes.io._atomic as atomic
    from slabmodes.transient import write_series

    s = _small_ribbon()
    r = simulate(s, LineSource(aperture_columns=10), 0.1e-3, snapshots=3)

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic, "npz_bytes", killed)
    with pytest.raises(KeyboardInterrupt):
        save_result(tmp_path / "t.npz", r)
    monkeypatch.undo()
    import slabmodes.io.vtu as vtu

    calls = {"n": 0}
    real = vtu.write

    def dies_at_the_second_frame(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(vtu, "write", dies_at_the_second_frame)
    with pytest.raises(KeyboardInterrupt):
        write_series(tmp_path / "burst.pvd", r, s)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_library_refuses_bad_input_naming_it():
    s = _small_ribbon()
    with pytest.raises(ParameterError, match="source layer must be < 6"):
        simulate(s, LineSource(layer=6, aperture_columns=10), 1e-4)
    with pytest.raises(ParameterError, match=r"source k_x must lie in \[-2, 2\]"):
        LineSource(k_x_pi_over_a=-2.2)
    with pytest.raises(ParameterError, match="columns 0..59"):
        simulate(s, LineSource(aperture_columns=10, center_column=58), 1e-4)
    with pytest.raises(ParameterError, match="GB"):
        simulate(s, LineSource(aperture_columns=10), 1e6, recording=Recording("all"))
    with pytest.raises(ParameterError, match="source k_x must be 1.9"):
        simulate(slab_sample(Slab(6), (1.9, 0.0)), LineSource(k_x_pi_over_a=1.0), 1e-4)
    with pytest.raises(ParameterError, match="bandwidth"):
        TimeProfile("pulse", 141e3)


def test_cli_json_and_result_file(tmp_path, capsys):
    from slabmodes.cli import main

    out = tmp_path / "run.npz"
    code = main(["transient", "--size", "40", "2", "6", "--k-y", "0", "--aperture", "8", "--duration-ms", "0.1",
                 "--json", "--quiet", "-o", str(out)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"dof", "steps", "dt_s", "steps_per_s", "energy_drift"} <= set(doc)
    assert doc["dof"] == 6 * (40 * 2 * 6 // 2) and doc["energy_drift"] <= ENERGY_DRIFT_BAR
    back = load_result(out)
    assert back.steps == doc["steps"] and back.dt_s == doc["dt_s"]


# ----------------------------------------------------------------------------- MPI
MPIEXEC = shutil.which("mpiexec")


@pytest.mark.mpi
@pytest.mark.slow
def test_two_ranks_equal_the_serial_run(tmp_path):
    if MPIEXEC is None:
        pytest.skip("mpiexec not installed (openmpi-bin)")
    pytest.importorskip("petsc4py")
    args = ["--size", "60", "2", "8", "--k-y", "0", "--aperture", "10", "--duration-ms", "0.3", "--margin", "10",
            "--quiet", "--json"]
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OPENBLAS_NUM_THREADS="1")
    done = subprocess.run([MPIEXEC, "-n", "2", "--oversubscribe", sys.executable, "-m", "slabmodes.cli", "transient",
                           *args, "-o", str(tmp_path / "mpi.npz")], env=env, capture_output=True, text=True,
                          timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads(done.stdout)["ranks"] == 2
    from slabmodes.cli import main

    assert main(["transient", *args, "-o", str(tmp_path / "serial.npz")]) == 0
    mpi, serial = load_result(tmp_path / "mpi.npz"), load_result(tmp_path / "serial.npz")
    assert mpi.dt_s == serial.dt_s and mpi.steps == serial.steps
    scale = np.abs(serial.recorded_field).max()
    assert np.abs(mpi.recorded_field - serial.recorded_field).max() <= 1e-12 * scale


def test_public_names_exist():
    import slabmodes.transient as transient

    ns = {}
    exec("from slabmodes.transient import *", ns)
    assert {k for k in ns if k != "__builtins__"} == set(transient.__all__)
    for name in transient.__all__:
        assert hasattr(transient, name), name


def test_default_time_step_is_rounded_down_to_four_digits():
    from slabmodes.transient._run import _rounded_down

    assert _rounded_down(1.4719949781381943e-06) == 1.471e-06 and repr(_rounded_down(1.4719949e-06)) == "1.471e-06"
    assert _rounded_down(0.9999) == 0.9999 and _rounded_down(2.0) == 2.0


def test_png_frames_of_the_snapshots(tmp_path):
    from slabmodes.transient import write_png_frames

    s = _small_ribbon()
    r = simulate(s, LineSource(aperture_columns=10), 0.1e-3, snapshots=3)
    frames = write_png_frames(tmp_path / "frames", r, s)
    assert [p.name for p in frames] == ["frame_0000.png", "frame_0001.png", "frame_0002.png"]
    assert all(p.stat().st_size > 1000 for p in frames)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]  # no staging folder left


TINY_SCENE = """
[scene]
name = "tiny-transient"
[slab]
layers = 6
top = "free"
bottom = "fixed"
[outputs.transient]
columns = 40
duration_ms = 0.1
burst_frequency_khz = 141.0
burst_aperture_columns = 10
burst_duration_ms = 0.05
snapshots = 3
"""


def test_scene_transient_output(tmp_path):
    from slabmodes.errors import SceneError
    from slabmodes.scene import parse_scene, run_scene

    run_scene(parse_scene(TINY_SCENE), tmp_path / "out", cache_dir=None)
    out = tmp_path / "out"
    names = sorted(p.name for p in out.iterdir())
    assert {"transient.npz", "transient.png", "burst.pvd", "burst.npz", "burst_frames", "burst-png"} <= set(names)
    r = load_result(out / "transient.npz")
    assert r.sample["layers"] == 6 and r.sample["bottom"] == "fixed" and r.source["layer"] == 3
    assert len(list((out / "burst_frames").glob("*.vtu"))) == 3
    with pytest.raises(SceneError, match="transient.columns"):
        parse_scene(TINY_SCENE.replace("columns = 40", "columns = 2"))
    with pytest.raises(SceneError, match="transient.burst_k_x_pi_over_a"):
        parse_scene(TINY_SCENE + "burst_k_x_pi_over_a = 2.5\n")


def test_layer_and_all_records_hold_the_line_and_its_spectrum():
    s = _small_ribbon()
    src = LineSource(aperture_columns=10)
    line = simulate(s, src, 0.1e-3, recording=Recording("line", every=2))
    for what in ("layer", "all"):
        r = simulate(s, src, 0.1e-3, recording=Recording(what, every=2))
        pick = np.searchsorted(r.recorded_beads, line.recorded_beads)
        np.testing.assert_array_equal(r.recorded_field[:, pick], line.recorded_field)
        np.testing.assert_array_equal(r.dispersion.amplitude, line.dispersion.amplitude)
    assert line.time_s[1] == pytest.approx(2 * line.dt_s)


def test_cli_writes_the_vtu_series_and_png_frames_as_one_set(tmp_path, capsys):
    from slabmodes.cli import main

    code = main(["transient", "--size", "30", "2", "6", "--k-y", "0", "--aperture", "8", "--duration-ms", "0.05",
                 "--snapshots", "3", "--vtu", str(tmp_path / "b.pvd"), "--png-frames", str(tmp_path / "png"),
                 "-o", str(tmp_path / "b.npz"), "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.npz", "b.pvd", "b_frames", "png"]
    assert len(list((tmp_path / "b_frames").glob("b_*.vtu"))) == 3 and len(list((tmp_path / "png").iterdir())) == 3
    code = main(["transient", "--size", "30", "2", "6", "--k-y", "0", "--aperture", "8", "--duration-ms", "0.05",
                 "--snapshots", "3", "--vtu", str(tmp_path / "b.pvd"), "--quiet"])
    assert code == 2 and "--overwrite" in capsys.readouterr().err

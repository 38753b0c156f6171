"""Semi-infinite surface Green's function (Sancho-Rubio decimation) against thick slabs."""
import numpy as np
import pytest

from slabmodes.analysis import spectral_function, surface_blocks, surface_green, surface_state_frequencies
from slabmodes.assembly import Slab
from slabmodes.errors import ParameterError
from slabmodes.solvers import solve
from slabmodes.units import TWO_PI

K_LAUNCH = [1.9, 0.0]
GAP_KHZ = (138.3828, 145.4758)


@pytest.mark.parametrize("termination,layers", [("free", 200), ("wall", 100)])
def test_surface_states_agree_with_a_thick_slab(model, termination, layers):
    # A thick slab with the same termination on both sides: each surface state appears as a
    # top/bottom pair split by ~exp(-N/1.7), far below 1e-6 (the wall case uses 100 layers
    # only to keep the suite fast).
    slab = Slab(layers, top=termination, bottom=termination, model=model).finalized()
    slab_f = solve(slab, K_LAUNCH, GAP_KHZ, vectors=False).frequencies_hz
    gaps = surface_state_frequencies(model, K_LAUNCH, termination)  # every projected gap
    (_, _, green_f), = [g for g in gaps if g[0] > 130e3 and g[0] < 140e3]
    assert len(green_f) == 2 and len(slab_f) == 4
    np.testing.assert_allclose(slab_f[::2], green_f, rtol=1e-6)
    np.testing.assert_allclose(slab_f[1::2], green_f, rtol=1e-6)
    # In fact they agree to rounding.
    np.testing.assert_allclose(slab_f[::2], green_f, rtol=1e-11)


def test_top_and_bottom_surfaces_are_mirror_images(model):
    gaps = [(1e3, 97.0e3), (138.4e3, 145.4e3)]
    for term in ("free", "wall", "fixed"):
        top = surface_state_frequencies(model, K_LAUNCH, term, side="top", gaps_hz=gaps)
        bottom = surface_state_frequencies(model, K_LAUNCH, term, side="bottom", gaps_hz=gaps)
        for (_, _, a), (_, _, b) in zip(top, bottom):
            np.testing.assert_allclose(a, b, rtol=1e-12)


def test_decimation_equals_the_resolvent_of_a_thick_slab_in_the_gap(model):
    """At a real frequency inside the gap the slab resolvent's surface block converges exponentially."""
    f = np.array([139.0e3, 143.0e3])
    z = (TWO_PI * f) ** 2
    G = surface_green(model, K_LAUNCH, f, "wall", broadening_hz=0.0)[0]
    slab = Slab(80, top="wall", bottom="free", model=model).finalized()
    H = slab.mass_scaled(K_LAUNCH).toarray()
    G_bottom = surface_green(model, K_LAUNCH, f, "fixed", side="bottom", broadening_hz=0.0)[0]
    flipped = Slab(80, top="free", bottom="fixed", model=model).finalized().mass_scaled(K_LAUNCH).toarray()
    for i, zi in enumerate(z):
        R = np.linalg.inv(zi * np.eye(slab.n_dof) - H)
        np.testing.assert_allclose(G[i], R[-6:, -6:], atol=1e-10 * np.abs(G[i]).max())
        R = np.linalg.inv(zi * np.eye(slab.n_dof) - flipped)
        np.testing.assert_allclose(G_bottom[i], R[:6, :6], atol=1e-10 * np.abs(G_bottom[i]).max())


def test_vectorised_over_frequencies_and_k(model):
    f = np.linspace(130e3, 150e3, 7)
    k = np.array([[1.9, 0.0], [1.7, 0.1]])
    A = spectral_function(model, k, f, "free", broadening_hz=50.0)
    assert A.shape == (2, 7) and np.all(A > 0)
    one = np.array([spectral_function(model, k[1], [fi], "free", broadening_hz=50.0)[0, 0] for fi in f])
    np.testing.assert_allclose(A[1], one, rtol=1e-12)


def test_spectral_peak_sits_on_the_pole(model):
    (_, _, poles), = surface_state_frequencies(model, K_LAUNCH, "free", gaps_hz=[(138.4e3, 145.4e3)])
    f = poles[0] + np.linspace(-20.0, 20.0, 401)
    A = spectral_function(model, K_LAUNCH, f, "free", broadening_hz=2.0)[0]
    assert abs(f[np.argmax(A)] - poles[0]) <= 0.1  # the grid step
    # Lorentzian of half-width 2 Hz and area w (the surface-layer energy share, < 1).
    w = A.max() * np.pi * 2.0
    assert 0.1 < w < 1.0


def test_blocks_and_errors(model):
    b = surface_blocks(model, K_LAUNCH, "fixed", "bottom")
    assert b.surface.shape == b.bulk.shape == b.inward.shape == (1, 6, 6)
    with pytest.raises(ParameterError, match="side"):
        surface_blocks(model, K_LAUNCH, "free", "left")
    with pytest.raises(ParameterError, match="frequencies_hz"):
        surface_green(model, K_LAUNCH, [-1.0])


def test_spectral_command_writes_npz_and_png(tmp_path, capsys):
    from slabmodes.cli import main
    from slabmodes.io import SpectralMap, load_result

    result = tmp_path / "out" / "fixed.npz"
    result.parent.mkdir()  # the CLI writes into existing folders only
    assert main(["spectral", "--k", "1.9", "0", "--termination", "fixed", "--window", "138", "147",
                 "--nf", "91", "--broadening-khz", "0.02", "--poles", "-o", str(result), "--json"]) == 0
    data = load_result(result)
    assert isinstance(data, SpectralMap) and data.termination == "fixed" and data.broadening_khz == 0.02
    assert data.spectral_function_per_hz.shape == (1, 91) and np.all(data.spectral_function_per_hz > 0)
    # No state in the full gap (fixed); the one pole is the even state bound in its own sector's gap
    # inside the odd continuum (each sector is searched in its own gaps on a mirror line).
    assert np.allclose(data.surface_state_frequency_hz, [145921.7476], atol=1e-3)
    png = (tmp_path / "out" / "fixed.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["spectral", "--k", "1.9", "0", "--broadening-khz", "-1", "-o", str(tmp_path / "bad.npz")]) == 2
    assert not (tmp_path / "bad.npz").exists()


def test_decaying_basis_from_numpy_is_the_ordered_qz_one(model):
    """Inside every projected gap the decaying-solution subspace read from numpy's batched eigenvectors
    equals scipy's ordered-QZ one (principal angles ~ 0); an ill-conditioned coupling takes the QZ route."""
    from scipy.linalg import ordqz, subspace_angles

    from slabmodes.analysis import projected_bands
    from slabmodes.analysis._transfer import ScaledChains, decaying_bases
    from slabmodes.analysis.greens import surface_blocks
    from slabmodes.units import hz_to_omega2

    checked = 0
    for k in [(1.9, 0.0), (1.95, 0.1), (2.0, 1.0), (1.0, 0.5)]:
        blocks = surface_blocks(model, k)
        gaps = [g for g in projected_bands(model, k).gaps if g.lower_hz > 0 and np.isfinite(g.upper_hz)]
        f = np.array([g.lower_hz + x * (g.upper_hz - g.lower_hz) for g in gaps for x in (0.01, 0.5, 0.99)])
        if f.size == 0:
            continue
        rows = np.zeros(f.size, int)
        chains = ScaledChains(blocks.surface[rows], blocks.bulk[rows], blocks.inward[rows])
        mine, continuum = decaying_bases(chains, hz_to_omega2(f) / chains.scale)
        assert not continuum.any()
        D0, T = chains.bulk[0], chains.outward[0]
        n = D0.shape[0]
        eye, zero = np.eye(n), np.zeros((n, n))
        for basis, z in zip(mine, hz_to_omega2(f) / chains.scale):
            A = np.block([[zero, eye], [-T.T, z * eye - D0]])
            *_, Z = ordqz(A, np.block([[eye, zero], [zero, T]]), sort="ouc", output="real")
            assert np.allclose(basis.T @ basis, np.eye(n), atol=1e-12)
            assert np.max(subspace_angles(basis, Z[:, :n])) < 1e-9, (k, z)
            checked += 1
    assert checked >= 12


def test_decimation_failures_are_counted_through_the_decaying_basis(model):
    """Where the doubling cannot converge in floating point (it is stopped after one step here) the count
    of negative eigenvalues of F comes from the decaying basis, and equals the decimation's own count."""
    from slabmodes.analysis import projected_bands
    from slabmodes.analysis.greens import _negative_count, surface_blocks
    from slabmodes.units import hz_to_omega2

    for k, term in [((1.9, 0.0), "free"), ((1.0, 0.5), "wall"), ((1.2222, 0.7778), "free")]:
        blocks = surface_blocks(model, k, term)
        g = [g for g in projected_bands(model, k).gaps if np.isfinite(g.upper_hz)][-1]
        z = hz_to_omega2(np.linspace(g.lower_hz, g.upper_hz, 41)[1:-1])[None]
        full = _negative_count(blocks, z, tol=1e-14, max_iter=200)
        transfer = _negative_count(blocks, z, tol=1e-14, max_iter=1)  # every point "fails": basis route
        assert np.array_equal(full, transfer), (k, term)
        assert full.max() > 0  # the grid crosses states: the comparison is not vacuous


@pytest.mark.parametrize("coretype", ["Haswell", pytest.param("Sandybridge", marks=pytest.mark.slow)])
def test_pole_search_on_the_zone_edge_is_the_same_with_other_blas_kernels(coretype):
    """Issue 26: at (1.2222, 0.7778) pi/a (X̄-M̄) the decimation met a nearly singular step under Haswell
    kernels and the pole search raised; counted through the decaying basis there, every kernel gives the
    same poles (to the bisection's tolerance, 1e-14 in omega^2, times rounding)."""
    import json
    import os
    import subprocess
    import sys

    from slabmodes.model import GranularModel

    code = ("import json; from slabmodes import GranularModel; from slabmodes.analysis import surface_state_frequencies;"
            "print(json.dumps([list(f) for _, _, f in surface_state_frequencies(GranularModel(), (1.2222, 0.7778), 'free')]))")
    env = {**os.environ, "OPENBLAS_CORETYPE": coretype}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    theirs = json.loads(out.stdout)
    found = surface_state_frequencies(GranularModel(), (1.2222, 0.7778), "free")
    assert [len(f) for f in theirs] == [len(f) for _, _, f in found] and sum(len(f) for _, _, f in found) >= 4
    for a, (lo, hi, b) in zip(theirs, found):
        # States closer than EDGE_RTOL to a band edge (one sits 2e-9 above 119.4986448 kHz here, decaying
        # over ~1e4 layers) are not reported: rounding would decide whether the count sees them.
        np.testing.assert_allclose(a, b, rtol=1e-12)

"""Numerical stress tests (issue 9): every registered backend, at the edges of parameter space.

Every solve must return finite frequencies, exactly the modes the dense
reference finds in the window (certified count), and residuals <= 1e-10.
Backends are read from the registry at collection time, so new ones are
stress-tested as soon as they are registered.
"""
import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import HealthCheck, given, settings, strategies as st

from slabmodes.assembly import TERMINATIONS, Slab
from slabmodes.model import GranularModel, Stiffness
from slabmodes.solvers import BACKENDS, solve
from slabmodes.units import hz_to_omega2, omega2_to_hz

BACKEND_NAMES = sorted(BACKENDS)
RESIDUAL_MAX = 1e-10


def _all_frequencies(slab, k):
    return np.sort(omega2_to_hz(sl.eigvalsh(slab.mass_scaled(k).toarray())))


def _check_against_reference(slab, k, window_khz, backend):
    ref = _all_frequencies(slab, k) / 1e3
    lo, hi = window_khz
    expected = ref[(ref > lo) & (ref <= hi)]
    modes = solve(slab, k, window_khz, vectors=True, backend=backend)
    assert np.all(np.isfinite(modes.frequencies_hz))
    assert modes.certified_count == len(expected) == len(modes), (modes.certified_count, len(expected), len(modes))
    # Compare omega^2: rounding of order eps*||H|| in omega^2 is amplified by the square root near f = 0.
    lam, lam_ref = hz_to_omega2(modes.frequencies_hz), hz_to_omega2(expected * 1e3)
    scale = np.abs(hz_to_omega2(ref * 1e3)).max()
    np.testing.assert_allclose(lam, lam_ref, rtol=1e-9, atol=1e-12 * scale)
    if len(modes):
        assert modes.residuals.max() <= RESIDUAL_MAX
        assert np.all(np.isfinite(modes.vectors))
    return modes


def _window_around(freqs_khz, lo_q=0.45, hi_q=0.55):
    """A window near the given quantiles whose edges sit in the middle of a real spectral gap.

    An edge closer to an eigenvalue than rounding (eps ||H||) could put it on
    either side depending on the algorithm, so edges go into gaps wider than
    1e-9 ||H|| in omega^2.
    """
    f = np.sort(freqs_khz)
    lam = hz_to_omega2(f * 1e3)
    wide = np.flatnonzero(np.diff(lam) > 1e-9 * np.abs(lam).max())
    assert len(wide) >= 2, "spectrum has no resolvable gaps"

    def edge(q):
        j = wide[np.argmin(np.abs(wide - q * len(f)))]
        return 0.5 * (f[j] + f[j + 1])

    lo, hi = edge(lo_q), edge(hi_q)
    if lo == hi:
        lo, hi = edge(0.0), edge(1.0)
    return lo, hi


@pytest.mark.parametrize("backend", BACKEND_NAMES)
@pytest.mark.parametrize("stiffness", [
    Stiffness(3.9e8, 1.5e8, 1e-12, 1e-12),      # G_T, G_B towards 0: 20 orders below K r^2
    Stiffness(3.9e8, 3.9e2, 4.7, 6.1),          # K_S / K_N = 1e-6
    Stiffness(3.9e8, 1.5e8, 4.7e6, 6.1e6),      # stiff rolling/twisting, 12 orders above the soft case
], ids=["G-to-zero", "KS-over-KN-1e-6", "stiff-rotation"])
def test_stiffness_contrasts(backend, stiffness):
    slab = Slab(12, "free", "wall", model=GranularModel(stiffness=stiffness)).finalized()
    k = np.array([1.3, 0.2])
    window = _window_around(_all_frequencies(slab, k) / 1e3)
    _check_against_reference(slab, k, window, backend)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_results_invariant_under_change_of_units(backend):
    """mm-kg-s instead of m-kg-s: K in kg/s^2 is unchanged, G gains 1e6, radius 1e3, density 1e-9."""
    si = GranularModel()
    k_n, k_s, g_t, g_b = si.stiffness.as_tuple()
    mm = GranularModel(radius=si.radius * 1e3, density=si.density * 1e-9,
                       stiffness=Stiffness(k_n, k_s, g_t * 1e6, g_b * 1e6))
    f_si = solve(Slab(16).finalized(), [1.9, 0.0], (60, 150), backend=backend, vectors=False).frequencies_hz
    f_mm = solve(Slab(16, model=mm).finalized(), [1.9, 0.0], (60, 150), backend=backend, vectors=False).frequencies_hz
    np.testing.assert_allclose(f_mm, f_si, rtol=1e-10)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
@pytest.mark.parametrize("layers", [1, 2, 3])
@pytest.mark.parametrize("top,bottom", [("free", "free"), ("wall", "fixed"), ("fixed", "fixed")])
def test_thinnest_slabs(backend, layers, top, bottom):
    slab = Slab(layers, top, bottom).finalized()
    f = _all_frequencies(slab, [0.7, 0.3]) / 1e3
    _check_against_reference(slab, [0.7, 0.3], (f.min() - 1.0, f.max() + 1.0), backend)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
@pytest.mark.parametrize("k", [(0.0, 0.0), (2.0, 0.0), (0.0, 2.0), (1.0, 1.0), (-1.0, 1.0), (1.5, 0.5)],
                         ids=["Gamma", "X-corner", "Y-corner", "M-edge", "M-edge-2", "edge"])
def test_zone_corners_and_edges(backend, k):
    slab = Slab(10, "fixed", "free").finalized()
    _check_against_reference(slab, np.array(k), (120.0, 150.0), backend)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_k_outside_first_zone_is_periodic(backend):
    slab = Slab(10, "wall", "free").finalized()
    k = np.array([0.6, 0.3])
    base = solve(slab, k, (100, 150), backend=backend, vectors=False).frequencies_hz
    for G in ([2.0, 2.0], [2.0, -2.0], [4.0, 0.0], [-6.0, 2.0]):
        shifted = solve(slab, k + G, (100, 150), backend=backend, vectors=False).frequencies_hz
        np.testing.assert_allclose(shifted, base, rtol=1e-10)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_window_straddling_zero_at_gamma(backend):
    slab = Slab(12).finalized()
    modes = _check_against_reference(slab, np.zeros(2), (-5.0, 5.0), backend)
    assert len(modes) == 3  # rigid translations of a free slab


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_window_edge_exactly_on_an_eigenvalue(backend):
    """Windows are half-open (f_min, f_max]: an edge on an eigenvalue includes it at f_max only."""
    slab = Slab(14, "wall", "wall").finalized()
    k = np.array([1.9, 0.0])
    f = _all_frequencies(slab, k) / 1e3
    inner = f[(f > 130) & (f < 150)]
    lo, hi = inner[2], inner[-3]
    modes = solve(slab, k, (lo, hi), backend=backend, vectors=True)
    expected = f[(f > lo) & (f <= hi)]
    assert modes.certified_count == len(modes)
    # an eigenvalue on an edge may fall either side by rounding; no mode in the open interior is lost
    interior = f[(f > lo * (1 + 1e-12)) & (f < hi * (1 - 1e-12))]
    assert len(interior) <= len(modes) <= len(interior) + 2
    assert abs(len(modes) - len(expected)) <= 1
    assert modes.residuals.max() <= RESIDUAL_MAX


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_near_degenerate_pairs_all_returned(backend):
    """Identical terminations: top/bottom surface states come in pairs split by ~e^(-N/xi) (2.6e-12 here)."""
    slab = Slab(40).finalized()
    modes = _check_against_reference(slab, np.array([1.9, 0.0]), (138.5, 145.4), backend)
    f = modes.frequencies_khz
    assert len(f) == 4
    np.testing.assert_allclose(f[0], f[1], rtol=1e-10)
    np.testing.assert_allclose(f[2], f[3], rtol=1e-10)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(logs=st.tuples(st.floats(-1, 1), st.floats(-3, 0), st.floats(-3, 3), st.floats(-3, 3)),
       k=st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
       terms=st.tuples(st.sampled_from(TERMINATIONS), st.sampled_from(TERMINATIONS)),
       layers=st.integers(1, 9))
def test_random_parameters(backend, logs, k, terms, layers):
    stiffness = Stiffness(3.9e8 * 10 ** logs[0], 3.9e8 * 10 ** (logs[0] + logs[1]), 4.7 * 10 ** logs[2], 6.1 * 10 ** logs[3])
    slab = Slab(layers, *terms, model=GranularModel(stiffness=stiffness)).finalized()
    f = _all_frequencies(slab, np.array(k)) / 1e3
    window = _window_around(f, 0.3, 0.7) if len(f) >= 12 else (f.min() - 1.0, f.max() + 1.0)
    _check_against_reference(slab, np.array(k), window, backend)


@pytest.mark.slow
@pytest.mark.parametrize("backend", [b for b in BACKEND_NAMES if b != "dense"])
def test_very_thick_slab(backend):
    slab = Slab(20000).finalized()
    modes = solve(slab, [1.9, 0.0], (138.5, 145.4), backend=backend)
    assert modes.certified_count == len(modes) == 4
    assert modes.residuals.max() <= RESIDUAL_MAX


# ---------------------------------------------------------------------------------------------- issue 9 additions
from slabmodes.errors import CertificationError, ConvergenceError  # noqa: E402

SHIFT_BACKENDS = [b for b in BACKEND_NAMES if b != "dense"]  # shift-invert backends take a `shift` option


def _shift_marks(backend):
    return []


@pytest.mark.parametrize("backend", [pytest.param(b, marks=_shift_marks(b)) for b in SHIFT_BACKENDS])
@pytest.mark.parametrize("which", [0, 3], ids=["lowest-of-pair", "highest-of-pair"])
def test_shift_exactly_on_an_eigenvalue(backend, which):
    """The shift-invert target put on an eigenvalue (to rounding): H - sigma I is singular.

    N = 60 (6N = 360 > the scipy backend's dense cut-off) so the Krylov path runs.
    """
    slab = Slab(60).finalized()
    k = np.array([1.9, 0.0])
    lam = np.sort(sl.eigvalsh(slab.mass_scaled(k).toarray()))
    f = omega2_to_hz(lam) / 1e3
    in_gap = lam[(f > 138.5) & (f <= 145.4)]
    modes = solve(slab, k, (138.5, 145.4), backend=backend, shift=float(in_gap[which]))
    assert modes.certified_count == len(modes) == 4
    assert modes.residuals.max() <= RESIDUAL_MAX
    np.testing.assert_allclose(hz_to_omega2(modes.frequencies_hz), in_gap, rtol=1e-12)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
@pytest.mark.parametrize("window", [(97.70, 97.72), (145.79, 145.80)], ids=["97.7kHz", "145.8kHz"])
def test_exactly_degenerate_cluster_all_returned(backend, window):
    """At X̄ two flat bands are (N-2)-fold degenerate to rounding: 28 copies for N = 30.

    A single-vector Krylov method sees one direction of such a cluster per start
    vector; every copy must come back, M-orthonormal, with a small residual.  The
    cluster is larger than the scipy backend's slice size (24) and cannot be bisected.
    """
    slab = Slab(30).finalized()
    k = np.array([2.0, 0.0])
    modes = _check_against_reference(slab, k, window, backend)
    lam = hz_to_omega2(modes.frequencies_hz)
    assert np.sum(np.abs(lam - np.median(lam)) <= 1e-13 * lam.max()) >= 28
    q = modes.vectors
    gram = q.conj().T @ (slab.mass_diagonal[:, None] * q)
    np.testing.assert_allclose(gram, np.eye(len(modes)), atol=1e-10)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_shift_on_the_rigid_body_zero_modes(backend):
    """Window (-5, 5] kHz at Γ̄ centres the shift on omega^2 = 0, the threefold rigid translation."""
    modes = _check_against_reference(Slab(30).finalized(), np.zeros(2), (-5.0, 5.0), backend)
    assert len(modes) == 3
    assert np.all(np.abs(modes.frequencies_hz) < 1.0)  # rounding: |omega^2| ~ eps ||H|| -> f ~ 1e-3 Hz


@pytest.mark.parametrize("backend", BACKEND_NAMES)
@pytest.mark.parametrize("window", [(-50.0, -10.0), (400.0, 500.0)], ids=["negative", "above-spectrum"])
def test_empty_windows_return_nothing_not_nan(backend, window):
    modes = solve(Slab(30).finalized(), [1.9, 0.0], window, backend=backend)
    assert len(modes) == 0 and modes.certified_count == 0
    assert modes.vectors is None or modes.vectors.shape == (180, 0)


@pytest.mark.parametrize("backend", BACKEND_NAMES)
@settings(max_examples=12, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(layers=st.integers(1, 40), k=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
       terms=st.tuples(st.sampled_from(TERMINATIONS), st.sampled_from(TERMINATIONS)),
       edges=st.tuples(st.floats(0, 1), st.floats(0, 1)), on_eigenvalue=st.booleans())
def test_never_nan_never_drops_a_mode(backend, layers, k, terms, edges, on_eigenvalue):
    """Any window (edges possibly exactly on eigenvalues): the solve raises, or returns every mode.

    "Every mode": all reference eigenvalues clearly inside the window are returned, nothing
    clearly outside is, the count is certified, nothing is NaN and residuals are <= 1e-10.
    Only eigenvalues within rounding of an edge may fall either side.
    """
    slab = Slab(layers, *terms).finalized()
    k = np.array(k)
    f_ref = _all_frequencies(slab, k) / 1e3
    i, j = sorted(int(e * (len(f_ref) - 1)) for e in edges)
    if on_eigenvalue:
        lo, hi = f_ref[i], f_ref[j]
    else:
        lo, hi = f_ref[i] - 1.0, f_ref[j] + 1.0
    if not lo < hi:
        hi = lo + 1.0
    try:
        modes = solve(slab, k, (lo, hi), backend=backend)
    except (ConvergenceError, CertificationError):
        return  # an honest failure is allowed; a silent one is not
    f = modes.frequencies_khz
    assert np.all(np.isfinite(f)) and len(f) == modes.certified_count
    # Rounding of an eigenvalue on an edge is about eps ||H|| in omega^2 (not in f: near f = 0 the
    # square root amplifies it); 1e-11 ||H|| is generous.
    lam, lam_ref = hz_to_omega2(f * 1e3), hz_to_omega2(f_ref * 1e3)
    lam_lo, lam_hi = hz_to_omega2(np.array([lo, hi]) * 1e3)
    edge = 1e-11 * np.abs(lam_ref).max()
    inside = lam_ref[(lam_ref > lam_lo + edge) & (lam_ref < lam_hi - edge)]
    maybe = lam_ref[(lam_ref > lam_lo - edge) & (lam_ref <= lam_hi + edge)]
    assert len(inside) <= len(f) <= len(maybe)
    assert np.all((lam > lam_lo - edge) & (lam <= lam_hi + edge))
    if len(f):
        assert modes.residuals.max() <= RESIDUAL_MAX


def _edge_case_marks(backend, case):
    bugs = {}
    reason = bugs.get((backend, case))
    return [pytest.mark.xfail(strict=True, reason=reason)] if reason else []


#: One-layer free slab: lower window edges exactly on a degenerate pair or on the rigid-body zero modes.
EDGE_CASES = {"above-top-pair": ((0.0, 2.0), -1), "above-low-pair": ((0.0, 2.0), 0), "zero-modes": ((0.0, 0.0), 0)}


@pytest.mark.parametrize("backend,case", [pytest.param(b, c, marks=_edge_case_marks(b, c))
                                          for b in BACKEND_NAMES for c in EDGE_CASES])
def test_lower_edge_on_a_degenerate_eigenvalue(backend, case):
    """Window (f_i, f_i + 1 kHz] with f_i an eigenvalue of a one-layer slab (found by hypothesis).

    The eigenvalue on the edge (and its degenerate partners) may fall either side by
    rounding; everything clearly inside must come back, consistently counted.
    """
    k, i = EDGE_CASES[case]
    slab = Slab(1).finalized()
    f_ref = _all_frequencies(slab, np.array(k)) / 1e3
    lo = f_ref[i]
    modes = solve(slab, np.array(k), (lo, lo + 1.0), backend=backend)
    assert len(modes) == modes.certified_count
    lam_ref, lam_lo, lam_hi = hz_to_omega2(f_ref * 1e3), *hz_to_omega2(np.array([lo, lo + 1.0]) * 1e3)
    edge = 1e-11 * np.abs(lam_ref).max()
    assert np.sum((lam_ref > lam_lo + edge) & (lam_ref < lam_hi - edge)) <= len(modes)
    assert len(modes) <= np.sum((lam_ref > lam_lo - edge) & (lam_ref <= lam_hi + edge))
    if len(modes):
        assert modes.residuals.max() <= RESIDUAL_MAX


@pytest.mark.slow
@pytest.mark.parametrize("backend", [b for b in BACKEND_NAMES if b != "dense"])
def test_hundred_thousand_layers(backend, model):
    """N = 1e5 (6e5 DOF): the four gap states equal the semi-infinite ones (finite-size shift ~ e^-60000)."""
    from slabmodes.analysis import surface_state_frequencies

    modes = solve(Slab(100_000).finalized(), [1.9, 0.0], (138.5, 145.4), backend=backend)
    assert modes.certified_count == len(modes) == 4
    assert modes.residuals.max() <= RESIDUAL_MAX
    poles = surface_state_frequencies(model, [1.9, 0.0], "free", gaps_hz=[(138.4e3, 145.47e3)])[0][2]
    np.testing.assert_allclose(modes.frequencies_hz, np.repeat(poles, 2), rtol=1e-12)

import numpy as np
import pytest
import scipy.linalg as sl

from slabmodes.assembly import Slab
from slabmodes.errors import ParameterError
from slabmodes.solvers import solve, solve_matrix
from slabmodes.units import omega2_to_hz


def _reference(slab, k):
    Kp = slab.stiffness(k, gauge="physical").toarray()
    lam = sl.eigvalsh(Kp, np.diag(slab.mass_diagonal))
    return omega2_to_hz(np.sort(lam))


@pytest.mark.parametrize("top,bottom", [("free", "free"), ("wall", "fixed"), ("fixed", "free")])
def test_window_matches_complex_generalized_reference(top, bottom, rng):
    slab = Slab(20, top, bottom).finalized()
    k = rng.uniform(-2, 2, size=2)
    ref = _reference(slab, k)
    lo, hi = 120e3, 150e3
    inside = ref[(ref > lo) & (ref <= hi)]
    modes = solve(slab, k, (lo / 1e3, hi / 1e3))
    assert modes.certified_count == len(inside) == len(modes)
    np.testing.assert_allclose(modes.frequencies_hz, inside, rtol=1e-10)
    assert modes.residuals.max() < 1e-12
    q = modes.vectors
    np.testing.assert_allclose(q.conj().T @ (slab.mass_diagonal[:, None] * q), np.eye(len(modes)), atol=1e-10)
    # physical gauge: K q = omega^2 M q with the complex Hermitian K
    Kp = slab.stiffness(k, gauge="physical")
    r = Kp @ q - slab.mass_diagonal[:, None] * q * (2 * np.pi * modes.frequencies_hz) ** 2
    assert np.linalg.norm(r, axis=0).max() < 1e-9 * np.abs(Kp).max()


def test_eigenvalues_only_and_empty_window():
    slab = Slab(10).finalized()
    m = solve(slab, [1.9, 0], (142, 145), vectors=False)
    assert m.vectors is None and m.residuals is None
    assert len(m) == m.certified_count == 0
    full = solve(slab, [1.9, 0], vectors=False)
    assert len(full) == 60


def test_window_straddling_zero_finds_zero_modes():
    slab = Slab(10).finalized()
    m = solve(slab, [0.0, 0.0], (-1.0, 1.0))
    assert len(m) == 3
    assert np.all(np.isfinite(m.frequencies_hz))


def test_solve_matrix_accepts_plain_k_and_m():
    slab = Slab(8, "wall").finalized()
    f, x, res, count, info = solve_matrix(slab.stiffness([0.5, 0.5]), slab.mass_diagonal, (50e3, 150e3))
    ref = solve(slab, [0.5, 0.5], (50, 150))
    np.testing.assert_allclose(f, ref.frequencies_hz, rtol=1e-12)
    assert count == len(f) and res.max() < 1e-12


@pytest.mark.parametrize("window", [(5, 1), (1, 1), (float("nan"), 3), "abc"])
def test_bad_window(window):
    with pytest.raises(ParameterError, match="window"):
        solve(Slab(3).finalized(), [0, 0], window)


def test_unknown_backend():
    with pytest.raises(ParameterError, match="backend"):
        solve(Slab(3).finalized(), [0, 0], backend="magic")

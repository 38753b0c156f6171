"""The nodal sheets in closed form (docs/model.md §9): the identity, its predictions, what removes it."""
import numpy as np
import pytest

from slabmodes.analysis.sheets import (SHEET_PAIRS, sheet_frequency_hz, sheet_functions, sheet_pairs,
                                       sheet_structure)
from slabmodes.assembly import bulk_dynamical_matrix
from slabmodes.errors import ParameterError
from slabmodes.lattice.fcc import fcc_bonds
from slabmodes.model import GranularModel
from slabmodes.model.contact import contact_element
from slabmodes.model.materials import Stiffness

GAUGE = np.array([1j, 1j, 1j, 1, 1, 1])  # bulk real gauge


def bulk_matrix(model, k, *, lever=None, bond_scale=None, nnn=0.0):
    """SI real-gauge D(k), shape=(n_k, 6, 6), built bond by bond (variants the package does not offer).

    lever: contact lever arm (default the radius); bond_scale: per-bond factor on all four
    stiffnesses, shape=(12,); nnn: central spring (N/m) to the 6 second neighbours at (a, 0, 0).
    """
    bonds = fcc_bonds()
    el = contact_element(bonds, model.stiffness, model.radius if lever is None else lever)
    if bond_scale is not None:
        el = el * np.asarray(bond_scale)[:, None, None]
    phase = np.exp(1j * np.pi * np.atleast_2d(k) @ bonds.T)
    D = el[:, :6, :6].sum(0)[None] + np.einsum("kb,bij->kij", phase, el[:, :6, 6:])
    if nnn:
        second = np.vstack([np.eye(3), -np.eye(3)])  # units of a
        ph2 = np.exp(1j * np.pi * np.atleast_2d(k) @ second.T * 2.0 / 2.0)
        for d, p in zip(second, ph2.T):
            D[:, :3, :3] += nnn * (1 - p)[:, None, None] * np.outer(d, d)[None]
    return (np.conj(GAUGE)[:, None] * D * GAUGE[None, :]).real


def mass(model, inertia=None):
    return np.array([model.mass] * 3 + list(np.broadcast_to(model.inertia if inertia is None else inertia, 3)))


def omega2_star(st, k):
    from slabmodes.analysis.sheets import _omega2_star, _orientation_tensor
    return _omega2_star(st, np.trace(_orientation_tensor(np.atleast_2d(k)), axis1=1, axis2=2))


def identity_residual(D, m, st, w2):
    """max_k || M^-1/2 (T^T X T - X) M^-1/2 || / || M^-1/2 D M^-1/2 ||, X = D - w*^2 M."""
    T = st.operator()
    X = D - w2[:, None, None] * np.diag(m)[None]
    s = 1 / np.sqrt(m)
    R = s[:, None] * (T.T @ X @ T - X) * s[None, :]
    H = s[:, None] * D * s[None, :]
    return np.max(np.abs(R).max(axis=(1, 2)) / np.abs(H).max(axis=(1, 2)))


def test_identity_holds_at_random_k(model, rng):
    k = rng.uniform(-2, 2, (500, 3))
    st = sheet_structure(model)
    assert st.rho_squared_m2 == pytest.approx(1.5619e-5, rel=1e-4)  # 0.6248 r_b^2
    D = bulk_dynamical_matrix(model, k, mass_scaled=False)
    assert identity_residual(D, mass(model), st, omega2_star(st, k)) < 1e-12
    T = st.operator()
    assert np.allclose(T @ T, -np.eye(6))
    # ... and at no other frequency: 1 % off w* it fails at order one.
    assert identity_residual(D, mass(model), st, 1.01 * omega2_star(st, k)) > 1e-3


def test_an_even_number_of_bands_lies_below_the_sheet_frequency(model, rng):
    k = rng.uniform(-2, 2, (3000, 3))
    f = np.sort(np.abs(np.linalg.eigvalsh(bulk_dynamical_matrix(model, k))), axis=1)
    below = np.sum(np.sqrt(f) / (2 * np.pi) < sheet_frequency_hz(model, k)[:, None], axis=1)
    assert set(below) <= {0, 2, 4, 6}
    assert np.array_equal(below, sheet_pairs(model, k))
    assert {2, 4} <= set(below)  # w* sits in the 2-3 and in the 4-5 direct gaps somewhere


def _sheet_crossings(model, rng, pair_index, n=40):
    """Points where mu_j changes sign along random segments, refined by bisection."""
    out = []
    while len(out) < n:
        a, b = rng.uniform(-2, 2, (2, 3))
        t = np.linspace(0, 1, 65)
        mu = sheet_functions(model, a + t[:, None] * (b - a))[:, pair_index]
        for i in np.flatnonzero(np.sign(mu[1:]) != np.sign(mu[:-1])):
            lo, hi = t[i], t[i + 1]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                m = sheet_functions(model, a + mid * (b - a))[pair_index]
                lo, hi = (mid, hi) if np.sign(m) == np.sign(mu[i]) else (lo, mid)
            out.append(a + 0.5 * (lo + hi) * (b - a))
    return np.array(out)


@pytest.mark.parametrize("j", [0, 1, 2])
def test_sheets_of_pairs_1_2_3_4_5_6_are_where_mu_vanishes(model, rng, j):
    k = _sheet_crossings(model, rng, j)
    f = np.sqrt(np.linalg.eigvalsh(bulk_dynamical_matrix(model, k))) / (2 * np.pi)
    lo, hi = SHEET_PAIRS[j][0] - 1, SHEET_PAIRS[j][1] - 1
    # Degenerate to the bisection accuracy, at the closed-form frequency; the neighbours are not.
    assert np.max(np.abs(f[:, hi] - f[:, lo]) / f[:, hi]) < 1e-7
    assert np.allclose(0.5 * (f[:, lo] + f[:, hi]), sheet_frequency_hz(model, k), rtol=1e-7)
    others = [(a, a + 1) for a in range(5) if a != lo]
    gaps = np.min([np.abs(f[:, b] - f[:, a]) / f[:, b] for a, b in others], axis=0)
    assert np.median(gaps) > 1e-3


def _min_gap(D_of, m, pair, a, b):
    """Smallest relative gap of a band pair along the segment a-b, for a D(k) builder."""
    from scipy.optimize import minimize_scalar

    def gap(t):
        k = a + np.atleast_1d(t)[:, None] * (b - a)
        s = 1 / np.sqrt(m)
        f = np.sqrt(np.abs(np.linalg.eigvalsh(s[:, None] * D_of(k) * s[None, :])))
        return (f[:, pair[1]] - f[:, pair[0]]) / f[:, pair[1]]

    t = np.linspace(0, 1, 401)
    g = gap(t)
    i = int(np.argmin(g))
    res = minimize_scalar(lambda x: gap(x)[0], bounds=(t[max(i - 1, 0)], t[min(i + 1, 400)]), method="bounded",
                          options={"xatol": 1e-12})
    return min(res.fun, g.min())


@pytest.fixture(scope="module")
def crossing_segment():
    """A segment that crosses the 1-2 sheet once (mu_1 changes sign along it)."""
    model = GranularModel()
    rng = np.random.default_rng(7)
    while True:
        a, b = rng.uniform(-2, 2, (2, 3))
        mu = sheet_functions(model, a + np.linspace(0, 1, 65)[:, None] * (b - a))[:, 0]
        if np.sum(np.sign(mu[1:]) != np.sign(mu[:-1])) == 1:
            return a, b


def test_helper_matrix_is_the_package_matrix(model, rng):
    k = rng.uniform(-2, 2, (20, 3))
    D = bulk_dynamical_matrix(model, k, mass_scaled=False)
    assert np.abs(bulk_matrix(model, k) - D).max() < 1e-12 * np.abs(D).max()


def test_a_second_orientation_tensor_removes_the_sheets(model, crossing_segment):
    a, b = crossing_segment
    m = mass(model)
    # Exactly on the sheet where mu_1 = 0 (bisection): bands 1 and 2 meet there.
    lo, hi = 0.0, 1.0
    sign_lo = np.sign(sheet_functions(model, a)[0])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.sign(sheet_functions(model, a + mid * (b - a))[0]) == sign_lo else (lo, mid)
    f = np.sqrt(np.linalg.eigvalsh(bulk_dynamical_matrix(model, a + lo * (b - a))))
    assert (f[1] - f[0]) / f[1] < 1e-9
    scale = np.where(fcc_bonds()[:, 2] == 0, 1.1, 1.0)  # in-layer bonds 10 % stiffer
    variants = {
        "anisotropic inertia": (lambda k: bulk_matrix(model, k),
                                mass(model, model.inertia * np.array([1.0, 1.1, 0.9]))),
        "bond-dependent stiffness": (lambda k: bulk_matrix(model, k, bond_scale=scale), m),
        "second-neighbour spring": (lambda k: bulk_matrix(model, k, nnn=0.05 * model.stiffness.normal), m),
    }
    for name, (D_of, mm) in variants.items():
        assert _min_gap(D_of, mm, (0, 1), a, b) > 1e-4, name


@pytest.mark.parametrize("change", ["G_T = 0", "G_B = 0", "lever arm 0.8 r_b"])
def test_sheets_survive_changes_that_keep_one_tensor(model, rng, crossing_segment, change):
    """G_T = 0, G_B = 0, another lever arm: rho^2 and w* change, the T-structure stays."""
    kn, ks, gt, gb = model.stiffness.as_tuple()
    lever = model.radius
    if change == "G_T = 0":
        model = GranularModel(stiffness=Stiffness(kn, ks, 0.0, gb))
    elif change == "G_B = 0":
        model = GranularModel(stiffness=Stiffness(kn, ks, gt, 0.0))
    else:
        lever = 0.8 * model.radius
    st = sheet_structure(model, lever_arm_m=lever)
    k = rng.uniform(-2, 2, (300, 3))
    D = bulk_matrix(model, k, lever=lever)
    assert identity_residual(D, mass(model), st, omega2_star(st, k)) < 1e-12
    # The sheet is still there: the 1-2 gap along a crossing segment closes (a 1-2 sheet
    # moves but a long random segment through the zone still crosses it).
    # The sheet is still there: wherever H*(k) of the changed model is singular, bands 1 and 2 of
    # the changed D(k) meet at the changed w*(k).
    a, b = crossing_segment
    t = np.linspace(0, 1, 257)
    kk = a + t[:, None] * (b - a)

    def mu1(kk):
        D = bulk_matrix(model, kk, lever=lever)
        w2 = omega2_star(st, kk)
        H = D[:, :3, :3] - (w2 * st.mass_kg)[:, None, None] * np.eye(3) - 1j * D[:, :3, 3:] / st.rho_m
        return np.linalg.eigvalsh(H)[:, 0]

    mu = mu1(kk)
    change_at = np.flatnonzero(np.sign(mu[1:]) != np.sign(mu[:-1]))
    assert change_at.size >= 1
    lo, hi = t[change_at[0]], t[change_at[0] + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.sign(mu1(a + mid * (b - a))[0]) == np.sign(mu[change_at[0]]) else (lo, mid)
    D = bulk_matrix(model, a + lo * (b - a), lever=lever)[0]
    s = 1 / np.sqrt(mass(model))
    w2 = np.linalg.eigvalsh(s[:, None] * D * s[None, :])
    assert (w2[1] - w2[0]) / w2[1] < 1e-9
    assert w2[0] == pytest.approx(omega2_star(st, a + lo * (b - a))[0], rel=1e-9)


def test_no_structure_without_positive_rho_squared():
    with pytest.raises(ParameterError, match="not positive"):
        sheet_structure(GranularModel(stiffness=Stiffness(3.9e8, 1.5e8, 0.0, 1e4)))


def test_sheet_points_lie_on_the_sheets_and_the_figure_is_drawn(model, tmp_path):
    from slabmodes.plots import bandplot
    from slabmodes.plots.sheet_plots import sheet_points, sheets_figure

    for j in range(3):
        k, f = sheet_points(model, j, n=16)
        assert len(k) > 50
        assert np.all(np.abs(k) <= 2 + 1e-9) and np.all(np.abs(k).sum(axis=1) <= 3 + 1e-9)
        # Linear interpolation on a 16^3 grid: the bands 2j+1, 2j+2 nearly meet there, at f*.
        w = np.sqrt(np.linalg.eigvalsh(bulk_dynamical_matrix(model, k))) / (2 * np.pi)
        assert np.median((w[:, 2 * j + 1] - w[:, 2 * j]) / w[:, 2 * j + 1]) < 2e-2
    image = bandplot.read(bandplot.write(tmp_path / "sheets.png", sheets_figure(model, n=12, figsize=(9, 3)),
                                         dpi=40))
    assert image.shape == (120, 360, 4) and image[..., :3].std() > 0.05

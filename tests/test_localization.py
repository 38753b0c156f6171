"""Localization metrics and the cluster rotation that makes them basis-independent."""
import numpy as np
import pytest

from slabmodes.analysis import (decay_lengths, degenerate_clusters, localization_metrics, separate_surfaces,
                                surface_weights)
from slabmodes.assembly import Slab
from slabmodes.errors import ParameterError
from slabmodes.solvers import solve

K_LAUNCH = [1.9, 0.0]  # the paper's k_x = 1.9 pi/a


@pytest.fixture
def free_slab_gap_modes():
    """The four in-gap surface modes (two top/bottom pairs) of a 40-layer free slab."""
    slab = Slab(40).finalized()
    return slab, solve(slab, K_LAUNCH, (138.5, 145.4))


def _random_unitary(rng, n):
    z = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    q, r = np.linalg.qr(z)
    return q * (np.diag(r) / np.abs(np.diag(r)))


def test_degenerate_pair_under_random_rotation_comes_out_separated(free_slab_gap_modes, rng):
    slab, modes = free_slab_gap_modes
    assert len(modes) == 4
    labels = degenerate_clusters(modes.frequencies_hz)
    assert list(np.bincount(labels)) == [2, 2]  # two exactly-degenerate pairs (splitting ~1e-15)
    for _ in range(5):
        q = modes.vectors.copy()
        for c in range(2):
            idx = np.flatnonzero(labels == c)
            q[:, idx] = q[:, idx] @ _random_unitary(rng, 2)
        mixed_top, _ = surface_weights(slab, q)
        f, rotated, _ = separate_surfaces(slab, modes.frequencies_hz, q)
        top, bottom = surface_weights(slab, rotated)
        loc = localization_metrics(slab, rotated)
        for c in range(2):
            idx = np.flatnonzero(labels == c)
            # Top-most first inside each cluster: weights near 1 and near 0 on each side.
            assert top[idx[0]] > 0.99 and bottom[idx[0]] < 0.01
            assert bottom[idx[1]] > 0.99 and top[idx[1]] < 0.01
            assert list(loc.side[idx]) == ["top", "bottom"]
        # Still M-orthonormal and still eigenpairs (the cluster width is ~1e-15 relative).
        gram = rotated.conj().T @ (slab.mass_diagonal[:, None] * rotated)
        np.testing.assert_allclose(gram, np.eye(4), atol=1e-12)
        # Rayleigh quotients move by at most the pair splitting (~1e-12 relative at N = 40).
        np.testing.assert_allclose(f, modes.frequencies_hz, rtol=1e-10)
        y = np.sqrt(slab.mass_diagonal)[:, None] * np.conj(slab.gauge)[:, None] * rotated  # back to H's basis
        omega2 = (2 * np.pi * f) ** 2
        H = slab.mass_scaled(K_LAUNCH)
        res = np.linalg.norm(H @ y - y * omega2, axis=0) / (abs(H).sum(axis=0).max() * np.linalg.norm(y, axis=0))
        assert res.max() < 1e-10  # bounded by the pair splitting, not by rounding
    assert np.any((mixed_top > 0.05) & (mixed_top < 0.95))  # the random mixtures really were mixed


def test_distinct_frequencies_are_left_alone(free_slab_gap_modes):
    slab, modes = free_slab_gap_modes
    f, q, labels = separate_surfaces(slab, modes.frequencies_hz, modes.vectors, rtol=0.0)
    assert len(set(labels)) == 4 or np.any(np.diff(modes.frequencies_hz) == 0)
    for c in np.flatnonzero(np.bincount(labels) == 1):
        i = np.flatnonzero(labels == c)[0]
        np.testing.assert_array_equal(q[:, i], modes.vectors[:, i])


def test_decay_length_of_a_pure_exponential():
    n, xi = 60, 3.0
    depth = np.arange(n)
    e = np.exp(-2.0 * depth / xi)
    profile = np.stack([e / e.sum(), (e / e.sum())[::-1]])
    got = decay_lengths(profile, np.array([False, True]))
    np.testing.assert_allclose(got, [xi, xi], rtol=1e-9)
    flat = np.full((1, n), 1.0 / n)
    assert np.isinf(decay_lengths(flat, np.array([True]))[0])


def test_metrics_of_the_paper_states(free_slab_gap_modes):
    slab, modes = free_slab_gap_modes
    f, q, _ = separate_surfaces(slab, modes.frequencies_hz, modes.vectors)
    loc = localization_metrics(slab, q)
    np.testing.assert_allclose(loc.layer_energy.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(loc.translation_share + loc.rotation_share, 1.0, rtol=1e-12)
    # Drumhead states reach 1.5-1.8 layers (amplitude), far less than the slab.
    assert np.all((loc.decay_length_layers > 1.0) & (loc.decay_length_layers < 2.5))
    np.testing.assert_allclose(loc.decay_length_m, loc.decay_length_layers * slab.model.lattice_constant / 2)
    # Mostly translational (the rotational bands sit far higher, ~195 kHz at Gamma).
    assert np.all(loc.translation_share > 0.7)
    assert np.all((loc.inverse_participation > 1 / slab.n_layers) & (loc.inverse_participation <= 1))


def test_inverse_participation_limits():
    slab = Slab(10).finalized()
    one_layer = np.zeros((slab.n_dof, 1))
    one_layer[6 * 3 + 2] = 1.0
    uniform = np.ones((slab.n_dof, 1))
    loc = localization_metrics(slab, np.hstack([one_layer, uniform]))
    np.testing.assert_allclose(loc.inverse_participation, [1.0, 0.1])
    # A uniform unit vector carries 3m in translations and 3I in rotations.
    np.testing.assert_allclose(loc.translation_share, [1.0, 1 / (1 + slab.model.inertia / slab.model.mass)],
                               rtol=1e-12)


def test_bad_input_is_named():
    slab = Slab(4).finalized()
    with pytest.raises(ParameterError, match="vectors"):
        separate_surfaces(slab, [1.0, 2.0], np.zeros((slab.n_dof, 3)))
    with pytest.raises(ParameterError, match="ascending"):
        degenerate_clusters([2.0, 1.0])
    with pytest.raises(ParameterError, match="surface_weight"):
        localization_metrics(slab, np.ones((slab.n_dof, 1)), surface_weight=0)


def test_fitted_decay_length_is_a_bulk_evanescent_channel(model):
    """The tail of each surface state of a thick slab decays like one bulk evanescent channel.

    Which channel depends on the state's mirror parity (the 140.96 kHz state does not couple to
    the slowest, 1.83-layer channel, and decays over the next one, 1.62 layers).
    """
    from slabmodes.analysis import evanescent_decay_lengths

    slab = Slab(60, model=model).finalized()
    modes = solve(slab, K_LAUNCH, (60.0, 145.0))
    f, q, _ = separate_surfaces(slab, modes.frequencies_hz, modes.vectors)
    loc = localization_metrics(slab, q)
    surface = np.flatnonzero(loc.side != "none")
    assert len(surface) == 10
    channels = evanescent_decay_lengths(model, K_LAUNCH, f[surface])
    assert np.all(np.isfinite(channels))  # in a gap: no propagating channel
    for xi, lengths in zip(loc.decay_length_layers[surface], channels):
        # Closest channel within 5 %: the fit window still carries a little of the faster channels
        # (worst for the 69.45 kHz state, whose two slowest channels, 0.757 and 0.739 layers, beat).
        assert np.min(np.abs(lengths - xi) / lengths) < 0.05
    # On a bulk band a propagating channel appears.
    assert np.isinf(evanescent_decay_lengths(model, K_LAUNCH, [120e3])[0, 0])


def test_weighted_gram_is_the_conjugated_product(rng):
    """A^H diag(w) B from the interleaved real view equals the plain complex product (and the real one)."""
    from slabmodes.analysis.cluster import weighted_gram

    A = rng.normal(size=(50, 3)) + 1j * rng.normal(size=(50, 3))
    B = rng.normal(size=(50, 2)) + 1j * rng.normal(size=(50, 2))
    w = rng.uniform(0.5, 2.0, 50)
    assert np.allclose(weighted_gram(A, w), A.conj().T @ (w[:, None] * A), rtol=0, atol=1e-13)
    assert np.allclose(weighted_gram(A, w, B), A.conj().T @ (w[:, None] * B), rtol=0, atol=1e-13)
    assert np.allclose(weighted_gram(A.real, w), A.real.T @ (w[:, None] * A.real), rtol=0, atol=1e-13)


@pytest.mark.parametrize("top,bottom,k", [("free", "free", (1.9, 0.0)), ("free", "wall", (1.9, 0.0)),
                                          ("free", "free", (1.2, 1.2)), ("wall", "wall", (2.0, 0.0))])
def test_rotated_modes_keep_their_rayleigh_quotients(top, bottom, k):
    """After the cluster rotations each reported frequency is the Rayleigh quotient of its rotated vector.

    Near-degenerate pairs of a thin slab (splitting 1e-10..1e-8) are mixed first by the mirror and then
    by the top-half rotation; the frequency must follow the vector (it was off by up to 5e-9 when only
    the second rotation was counted).  Vectors stay M-orthonormal.
    """
    from slabmodes.analysis import classify_modes

    slab = Slab(30, top, bottom).finalized()
    modes = solve(slab, k, (60.0, 150.0))
    c = classify_modes(slab, k, modes.frequencies_hz, modes.vectors, persistence=False)
    x = c.vectors / slab.gauge[:, None]  # the slab's working gauge, where K is the stiffness matrix
    K = slab.stiffness(k)
    kx = np.einsum("ij,ij->j", x.conj(), K @ x).real
    mx = np.einsum("ij,ij->j", x.conj(), slab.mass_diagonal[:, None] * x).real
    rq = np.sqrt(kx / mx) / (2 * np.pi)
    assert np.max(np.abs(rq - c.frequencies_hz) / rq) < 1e-12
    gram = (c.vectors.conj().T * slab.mass_diagonal) @ c.vectors
    assert np.abs(gram - np.eye(len(modes))).max() < 1e-10

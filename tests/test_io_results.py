"""Result files: Bands and Modes through NPZ and HDF5 come back unchanged, with their metadata."""
import dataclasses

import numpy as np
import pytest

from slabmodes import OutputError, ParameterError, Slab, solve, solve_path, surface_path
from slabmodes.io import RESULT_FORMATS, load_result, result_metadata, save_result, slab_from_metadata

from _roundtrip import write_read

SUFFIXES = sorted(RESULT_FORMATS)


def assert_same(a, b):
    """Field-by-field equality of two Bands/Modes: arrays bit for bit, including dtype kind and shape."""
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            x, y = np.asarray(x), np.asarray(y)
            assert x.shape == y.shape and x.dtype.kind == y.dtype.kind, f.name
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        elif f.name == "path" and x is not None:
            for g in ("k_pi_over_a", "distance", "tick_distance"):
                np.testing.assert_array_equal(getattr(x, g), getattr(y, g))
            assert x.tick_labels == y.tick_labels
        elif f.name == "extra":
            assert sorted(x) == sorted(y)
            for key in x:
                np.testing.assert_array_equal(np.asarray(x[key]), y[key])
        else:
            assert x == y, f.name


@pytest.fixture
def slab():
    return Slab(8, top="fixed", bottom="free").finalized()


@pytest.fixture
def bands(slab, rng):
    b = solve_path(slab, surface_path("Γ̄-X̄-M̄", n_points=7), (20.0, 160.0))
    classes = rng.choice(["bulk", "trivial", "topological"], size=len(b.frequencies_hz))
    return dataclasses.replace(b, extra={"class": classes, "decay_length_layers": rng.random(len(b.frequencies_hz))})


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_bands_round_trip(tmp_path, bands, suffix):
    path = tmp_path / f"bands{suffix}"
    back = write_read(save_result, load_result, bands, path)
    assert_same(bands, back)
    assert back.extra["class"].dtype.kind == "U"
    meta = result_metadata(path)
    assert (meta["layers"], meta["top"], meta["bottom"], meta["backend"]) == (8, "fixed", "free", "auto")  # the default backend
    assert meta["model"] == bands.model and meta["window_hz"] == list(bands.window_hz)
    assert {"slabmodes", "numpy", "python"} <= set(meta["versions"])
    assert set(meta["units"]) == set(meta["arrays"])  # every array has its unit
    assert meta["units"]["frequencies_hz"] == "Hz" and meta["units"]["k_pi_over_a"] == "pi/a"


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_bands_without_vectors_round_trip(tmp_path, slab, suffix):
    bands = solve_path(slab, [[0.3, 0.0], [1.0, 0.5]], None, weights=False)
    assert bands.weight_top is None and bands.path is None
    back = write_read(save_result, load_result, bands, tmp_path / f"plain{suffix}")
    assert_same(bands, back)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_modes_round_trip_and_slab_rebuilt(tmp_path, slab, suffix):
    modes = solve(slab, [1.9, 0.2], (60.0, 150.0))
    path = tmp_path / f"modes{suffix}"
    back = write_read(save_result, load_result, modes, path, slab=slab)
    assert_same(modes, back)
    assert back.vectors.dtype == np.complex128
    rebuilt = slab_from_metadata(result_metadata(path))
    assert rebuilt == slab.description
    # The reloaded vectors are still eigenvectors of the rebuilt slab: nothing was lost.
    K = rebuilt.finalized().stiffness([1.9, 0.2], gauge="physical")
    omega2 = (2 * np.pi * back.frequencies_hz) ** 2
    r = K @ back.vectors - slab.mass_diagonal[:, None] * back.vectors * omega2
    assert np.max(np.linalg.norm(r, axis=0) / np.linalg.norm(K @ back.vectors, axis=0)) < 1e-12


def test_both_formats_hold_the_same_record(tmp_path, bands):
    a = load_result(save_result(tmp_path / "b.npz", bands))
    b = load_result(save_result(tmp_path / "b.h5", bands))
    assert_same(a, b)


def test_bad_result_files(tmp_path, bands, slab):
    with pytest.raises(ParameterError, match="end in"):
        save_result(tmp_path / "b.json", bands)
    with pytest.raises(ParameterError, match="slab"):
        save_result(tmp_path / "m.npz", solve(slab, [1.0, 0.0], (50.0, 60.0)))  # Modes need their slab
    save_result(tmp_path / "b.npz", bands)
    with pytest.raises(OutputError):
        save_result(tmp_path / "b.npz", bands, overwrite=False)
    np.savez(tmp_path / "other.npz", x=np.arange(3))
    with pytest.raises(ParameterError, match="not a slabmodes result"):
        load_result(tmp_path / "other.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.npz", "other.npz"]  # no temporary leftovers


def test_interrupted_write_leaves_the_old_file(tmp_path, bands, monkeypatch):
    path = save_result(tmp_path / "b.npz", bands)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(KeyboardInterrupt):
        save_result(path, dataclasses.replace(bands, backend="other"))
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["b.npz"]


def test_inconsistent_result_file_is_named_in_the_error(tmp_path, bands):
    path = save_result(tmp_path / "b.npz", bands)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["frequencies_hz"] = arrays["frequencies_hz"][:-1]  # a damaged file that still reads as an archive
    np.savez(path, **arrays)
    with pytest.raises(ParameterError, match=rf"^'{tmp_path}/b\.npz': inconsistent Bands result file"):
        load_result(path)


def _spectral_map_with_poles():
    from slabmodes.io import SpectralMap
    from slabmodes.model import GranularModel

    path = surface_path("Γ̄-X̄", n_points=4)
    rng = np.random.default_rng(26)
    return SpectralMap(k_pi_over_a=path.k_pi_over_a, distance_pi_over_a=path.distance,
                       tick_distance_pi_over_a=path.tick_distance, tick_labels=tuple(path.tick_labels),
                       frequencies_hz=np.linspace(60e3, 160e3, 5), spectral_function_per_hz=rng.random((4, 5)),
                       termination="free", side="top", broadening_khz=0.1, model=GranularModel().to_dict(),
                       band_min_hz=rng.random((4, 6)), band_max_hz=rng.random((4, 6)),
                       surface_state_k_index=np.array([0, 1, 1, 3]),
                       surface_state_frequency_hz=np.array([7.0e4, 1.13e5, 1.336e5, 1.41e5]),
                       surface_state_sector=np.array(["even", "odd", "even", "none"]),
                       surface_state_binding=np.array(["bound", "bound_in_continuum", "bound_in_continuum", "bound"]),
                       surface_state_in_gap=np.array([True, False, False, True]))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_spectral_map_poles_keep_their_labels(tmp_path, suffix):
    """Each pole's sector, binding and in_gap survive the file (issue 26.2), the input unchanged."""
    from _roundtrip import assert_equal_objects

    spectral = _spectral_map_with_poles()
    back = write_read(save_result, load_result, spectral, tmp_path / f"s{suffix}")
    assert_equal_objects(back, spectral, "read back")
    assert back.surface_state_in_gap.dtype == bool and back.surface_state_binding.dtype.kind == "U"
    meta = result_metadata(tmp_path / f"s{suffix}")
    assert meta["units"]["surface_state_binding"].startswith("1 (bound")


def test_spectral_map_pole_labels_are_checked_on_read(tmp_path):
    good = _spectral_map_with_poles()
    bad_binding = dataclasses.replace(good, surface_state_binding=np.array(["bound", "bound", "leaky", "bound"]))
    save_result(tmp_path / "b.npz", bad_binding)
    with pytest.raises(ParameterError, match="surface_state_binding holds 'leaky'"):
        load_result(tmp_path / "b.npz")
    short = dataclasses.replace(good, surface_state_in_gap=np.array([True, False]))
    save_result(tmp_path / "s.npz", short)
    with pytest.raises(ParameterError, match=r"surface_state_in_gap has shape \(2,\), expected \(4,\)"):
        load_result(tmp_path / "s.npz")
    alone = dataclasses.replace(good, surface_state_sector=None)
    save_result(tmp_path / "a.npz", alone)
    with pytest.raises(ParameterError, match="come together"):
        load_result(tmp_path / "a.npz")


def test_spectral_command_stores_the_labels_of_its_json(tmp_path, capsys):
    """`spectral --poles -o` writes per pole what its JSON summary says (free top at (1.2, 0): bound and BIC)."""
    import json

    from slabmodes.cli import main

    out = tmp_path / "p.npz"
    assert main(["spectral", "--k", "1.2", "0", "--window", "60", "160", "--nf", "21", "--poles", "--quiet",
                 "-o", str(out), "--json"]) == 0
    states = json.loads(capsys.readouterr().out)["surface_states"]
    data = load_result(out)
    assert {s["binding"] for s in states} == {"bound", "bound_in_continuum"}
    assert list(data.surface_state_sector) == [s["sector"] or "none" for s in states]
    assert list(data.surface_state_binding) == [s["binding"] for s in states]
    assert list(data.surface_state_in_gap) == [s["in_gap"] for s in states]
    np.testing.assert_allclose(data.surface_state_frequency_hz, [1e3 * s["frequency_khz"] for s in states], rtol=1e-15)

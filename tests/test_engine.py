"""The solver engine: compiled sector kernels against dense LAPACK, the typed backend contract, the import graph."""
from __future__ import annotations

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import given, settings

from _adapters import assert_same_window, slab_windows

from slabmodes.assembly import Slab
from slabmodes.errors import ConvergenceError, ParameterError
from slabmodes.solvers import (DEFAULT_BACKEND, WindowResult, accepted_options, iter_solve, solve, solve_matrix,
                               solve_path)
from slabmodes.solvers._inertia import from_layer_blocks, window_counts
from slabmodes.solvers._layered import layered_window, sectors_of
from slabmodes.units import KHZ, hz_to_omega2

TERMS = ("free", "wall", "fixed")
RTOL = 1e-10


def _dense(slab, k, window_khz):
    H = slab.mass_scaled(np.asarray(k, float)).toarray()
    lo, hi = hz_to_omega2(np.array(window_khz) * KHZ)
    w, v = sl.eigh(H, subset_by_value=(lo, hi))
    return H, w, v


def _check_against_dense(slab, k, window_khz):
    modes = solve(slab, k, window_khz, backend="scipy", method="layered")
    ref = solve(slab, k, window_khz, backend="dense")
    if len(ref):  # an empty window is settled by the inertia count alone
        assert "Rayleigh-quotient" in modes.info["method"], modes.info
    assert_same_window(modes, ref, slab, RTOL)
    return modes


@pytest.mark.parametrize("top", TERMS)
@pytest.mark.parametrize("bottom", TERMS)
def test_every_termination_pair_against_dense(top, bottom):
    slab = Slab(31, top, bottom).finalized()
    for k in ((1.9, 0.0), (0.0, 1.3), (0.7, 0.3)):
        _check_against_dense(slab, k, (120.0, 150.0))


@pytest.mark.parametrize("layers", [1, 2, 3, 4, 7, 8])
@pytest.mark.parametrize("terms", [("free", "free"), ("fixed", "fixed"), ("wall", "free")])
def test_thin_slabs_odd_and_even_folds(layers, terms):
    slab = Slab(layers, *terms).finalized()
    for k in ((1.0, 0.0), (0.4, 0.9), (0.0, 0.0)):
        _check_against_dense(slab, k, (50.0, 220.0))


def test_sectors_mirror_and_fold():
    """Γ̄-X̄ with equal terminations: 2 mirror groups x 2 layer parities; unequal: 2; off the lines: 2 or 1."""
    lo_hi = hz_to_omega2(np.array([138.5e3, 145.4e3]))
    cases = [(Slab(40, "free", "free"), (1.9, 0.0), 4), (Slab(41, "wall", "wall"), (1.9, 0.0), 4),
             (Slab(40, "fixed", "free"), (1.9, 0.0), 2), (Slab(40, "free", "free"), (0.7, 0.3), 2),
             (Slab(40, "fixed", "free"), (0.7, 0.3), 1)]
    for desc, k, n_sectors in cases:
        slab = desc.finalized()
        blocks = from_layer_blocks(slab.layer_blocks(np.array([k])))
        secs = sectors_of(blocks)
        assert len(secs) == n_sectors, (desc, k, [s.name for s in secs])
        assert sum(s.n for s in secs) == slab.n_dof
        # the sectors are an orthonormal change of basis: counts add up to the whole matrix's
        (c,), _ = window_counts(blocks, lo_hi)
        info = {}
        out = layered_window(blocks, *lo_hi, int(c[1] - c[0]), True, info)
        assert out is not None and sum(info["symmetry_sector_counts"]) == c[1] - c[0]


@pytest.mark.parametrize("n_layers,top,bottom,k", [(40, "free", "free", (1.9, 0.0)), (41, "wall", "wall", (1.9, 0.0)),
                                                   (40, "fixed", "free", (0.7, 0.3))])
def test_residuals_inside_the_sectors_equal_the_physical_ones(n_layers, top, bottom, k, rng):
    """The mass-weighted residual norms read in a sector equal those of the scattered physical vectors.

    Random (non-eigen) sector vectors and arbitrary "eigenvalues" give O(1) residuals, so the identity
    is tested far above rounding: the scatter is orthogonal and keeps every DOF's component.
    """
    from slabmodes.solvers._interface import residuals
    from slabmodes.solvers._layered import _dense_of, _sector_residuals

    slab = Slab(n_layers, top, bottom).finalized()
    blocks = from_layer_blocks(slab.layer_blocks(np.array([k])))
    m = np.asarray(slab.mass_diagonal)
    norm_k = 3.7
    for sec in sectors_of(blocks):
        V = rng.normal(size=(sec.n, 3))
        HV = _dense_of(sec) @ V
        lam = rng.uniform(0.5, 2.0, 3) * float(np.abs(sec.ab).max())
        y, hy = np.zeros((blocks.n, 3)), np.zeros((blocks.n, 3))
        sec.scatter(V, y)
        sec.scatter(HV, hy)
        full = residuals(None, m, lam, y, h_times_y=hy, norm_k=norm_k)
        inside = _sector_residuals(sec, lam, V, HV, m[:6], norm_k)
        assert np.allclose(inside, full, rtol=1e-12, atol=0), sec.name
        assert np.all(full > 1e-3)


def test_count_mismatch_is_refused_not_returned():
    """A wrong certified count handed in makes the engine decline (the caller then falls back)."""
    slab = Slab(40).finalized()
    blocks = from_layer_blocks(slab.layer_blocks(np.array([[1.9, 0.0]])))
    lo, hi = hz_to_omega2(np.array([138.5e3, 145.4e3]))
    info = {}
    assert layered_window(blocks, lo, hi, 5, True, info) is None
    assert info["sector_count_mismatch"] == (4, 5)


@pytest.mark.parametrize("backend", ["scipy", "slepc"], indirect=True)
def test_window_edge_on_an_eigenvalue_is_half_open(backend):
    """(lo, hi] with hi exactly on an eigenvalue of a degenerate pair: both members in, at lo: both out
    (the sector engine of scipy and slepc's sector route)."""
    options = {"method": "layered"} if backend == "scipy" else {}
    slab = Slab(60, "wall", "wall").finalized()
    k = (1.9, 0.0)
    ref = solve(slab, k, (138.5, 145.4), backend="dense")
    f_pair = ref.frequencies_khz[1]  # an exactly degenerate top/bottom pair (identical terminations)
    upper = solve(slab, k, (138.5, f_pair), backend=backend, **options)
    lower = solve(slab, k, (f_pair, 145.4), backend=backend, **options)
    assert len(upper) + len(lower) == len(ref)
    assert len(upper) == upper.certified_count and len(lower) == lower.certified_count
    np.testing.assert_allclose(np.concatenate([upper.frequencies_hz, lower.frequencies_hz]), ref.frequencies_hz,
                               rtol=RTOL)


def test_rigid_motions_at_gamma():
    slab = Slab(24).finalized()
    modes = solve(slab, (0.0, 0.0), (-1.0, 1.0), backend="scipy", method="layered")
    assert modes.certified_count == len(modes) == 3
    assert np.abs(modes.frequencies_hz).max() < 1.0  # Hz, against ~1e5 Hz for the bands
    assert modes.residuals.max() <= 1e-12


@pytest.mark.parametrize("backend", ["auto", "slepc"], indirect=True)
def test_paper_pairs_at_2000_layers(backend):
    """The paper's two surface pairs of a thick slab, by the default route and by slepc's sector route
    (its own factorizations, not MUMPS)."""
    slab = Slab(2000).finalized()
    modes = solve(slab, [1.9, 0.0], (138.5, 145.4), backend=backend)
    if backend == "slepc":
        assert "symmetry sectors" in modes.info["method"] and "MUMPS" not in modes.info["factorization"]
    else:
        assert "Rayleigh-quotient" in modes.info["method"]
    assert modes.certified_count == len(modes) == 4
    np.testing.assert_allclose(modes.frequencies_khz, [140.9558, 140.9558, 141.1824, 141.1824], atol=1e-4)
    assert modes.residuals.max() <= 1e-12


@settings(max_examples=25, deadline=None)
@given(case=slab_windows(max_layers=48))
def test_property_random_stiffness_k_and_window(case):
    _check_against_dense(*case)


def test_path_agrees_with_dense_and_certifies_each_k():
    slab = Slab(30, "free", "fixed").finalized()
    k = np.column_stack([np.linspace(0, 2, 9), np.zeros(9)])
    bands = solve_path(slab, k, (130.0, 150.0), comm=None)
    for i in range(len(k)):
        _, w, _ = _dense(slab, k[i], (130.0, 150.0))
        got = hz_to_omega2(bands.at(i))
        assert len(got) == len(w) == bands.certified_counts[i]
        np.testing.assert_allclose(got, w, rtol=1e-12)


# ------------------------------------------------------------------ the contract
def test_every_entry_point_defaults_to_auto():
    assert DEFAULT_BACKEND == "auto"
    for fn in (solve, solve_matrix, solve_path, iter_solve):
        assert inspect.signature(fn).parameters["backend"].default == "auto", fn.__name__


@pytest.mark.parametrize("backend", ["dense", "scipy", "auto", "slepc"])
def test_misspelt_option_names_itself_and_the_accepted_ones(backend):
    slab = Slab(20).finalized()
    with pytest.raises(ParameterError) as caught:
        solve(slab, [1.9, 0.0], (138.5, 145.4), backend=backend, max_slice_modez=3)
    text = str(caught.value)
    assert "max_slice_modez" in text and backend in text
    if backend != "dense":
        assert "max_slice_modes" in text or "max_it" in text
    assert "max_slice_modes" in accepted_options("scipy") and "method" in accepted_options("auto")


def test_backend_failure_carries_a_window_result_and_solve_a_modes():
    slab = Slab(60).finalized()
    H, m = slab.mass_scaled(np.array([0.3, 0.1])), slab.mass_diagonal
    opts = dict(backend="scipy", method="arpack", maxiter=1, max_depth=0, ncv_min=4, ncv_factor=1)
    from slabmodes.solvers import solve_scaled

    with pytest.raises(ConvergenceError) as caught:
        solve_scaled(H, m, (130e3, 150e3), vectors=True, **opts)
    partial = caught.value.partial
    assert isinstance(partial, WindowResult) and partial.certified_count > len(partial)
    with pytest.raises(ConvergenceError) as caught:
        solve(slab, [0.3, 0.1], (130, 150), **opts)
    assert type(caught.value.partial).__name__ == "Modes"
    with pytest.raises(TypeError):
        partial.stats["x"] = 1  # read-only evidence


def _imports(path: Path, package: str) -> set[str]:
    """Every module a file imports (top level or inside functions), as absolute names."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = package.split(".")
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
                names = [mod] if node.module else [f"{mod}.{a.name}" for a in node.names]
            else:
                names = [node.module]
            out.update(names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_solver_imports_point_down():
    """No import cycle inside slabmodes.solvers, and nothing there imports slabmodes.analysis."""
    root = Path(__file__).resolve().parents[1] / "slabmodes" / "solvers"
    graph = {}
    for f in root.glob("*.py"):
        name = f"slabmodes.solvers.{f.stem}" if f.stem != "__init__" else "slabmodes.solvers"
        deps = _imports(f, "slabmodes.solvers")
        assert not any(d.startswith("slabmodes.analysis") for d in deps), (f.name, deps)
        graph[name] = {d for d in deps if d.startswith("slabmodes.solvers.")}
    state = {}

    def visit(node, stack):
        state[node] = "open"
        for dep in graph.get(node, ()):
            if state.get(dep) == "open":
                raise AssertionError(f"import cycle: {' -> '.join(stack + [dep])}")
            if dep not in state:
                visit(dep, stack + [dep])
        state[node] = "done"

    for node in graph:
        if node not in state and node != "slabmodes.solvers":
            visit(node, [node])


@pytest.mark.parametrize("terms,k", [(("free", "free"), (1.9, 0.0)), (("wall", "fixed"), (0.3, 0.8)),
                                     (("fixed", "fixed"), (0.0, 0.0))])
def test_whole_spectrum_by_sectors_equals_dense(terms, k):
    slab = Slab(45, *terms).finalized()
    got = solve(slab, k, None)
    ref = solve(slab, k, None, backend="dense")
    assert "sectors" in got.info["method"] and len(got) == got.certified_count == slab.n_dof
    np.testing.assert_allclose(got.frequencies_hz, ref.frequencies_hz, rtol=1e-10, atol=1e-3)
    assert got.residuals.max() <= 1e-12
    gram = (got.vectors.conj().T * slab.mass_diagonal) @ got.vectors
    np.testing.assert_allclose(gram, np.eye(slab.n_dof), atol=1e-10)


@pytest.mark.parametrize("backend", ["dense", "scipy", "auto", "slepc"])
def test_degenerate_cluster_on_a_window_edge_is_whole_in_every_backend(backend):
    """A 108-fold flat band at k∥ = (0, 2) whose frequency is the window edge: in whole at the upper
    edge, out whole at the lower one, the same for every backend (the edge rule of _window)."""
    slab = Slab(110, "free", "wall").finalized()
    edge = 97.71127875477268
    below = solve(slab, [0.0, 2.0], (0.0, edge), backend=backend, vectors=False)
    above = solve(slab, [0.0, 2.0], (edge, 120.0), backend=backend, vectors=False)
    everything = solve(slab, [0.0, 2.0], (0.0, 120.0), backend="dense", vectors=False)
    assert len(below) == below.certified_count == 114
    assert len(below) + len(above) == len(everything) and len(above) == above.certified_count
    assert np.all(above.frequencies_khz > edge * (1 + 1e-12))


@pytest.mark.slow
def test_slepc_refuses_a_huge_flat_cluster_without_crashing():
    """600 layers, ~300 eigenvalues within 1e-8 relative: SLEPc 3.18's slicing crashed (SEGV, exit 59)."""
    import subprocess
    import sys

    from slabmodes.solvers._slepc import available

    if not available():
        pytest.skip("PETSc/SLEPc not installed")
    cmd = [sys.executable, "-m", "slabmodes.cli", "slab", "--layers", "600", "--k", "-1", "-1", "--top", "free",
           "--bottom", "fixed", "--window", "5877.490742860155", "5877.49079632848", "--stiffness",
           "7703072.103672637", "151038108.3456631", "170249.94816479628", "5462042.084469994", "--backend", "slepc",
           "--quiet"]  # the status line of a solve past 2 s is not part of the error
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode in (0, 2), out.stderr[-2000:]
    assert "SEGV" not in out.stderr
    if out.returncode == 2:
        assert len(out.stderr.strip().splitlines()) == 1  # one line, naming what went wrong


@pytest.mark.parametrize("also_inverse_iteration_fails", [False, True])
def test_lapack_fallback_of_a_sector_agrees_with_dense(monkeypatch, also_inverse_iteration_fails):
    """When the compiled window kernel gives up, LAPACK (band reduction, then compiled inverse iteration
    or LAPACK's own vectors with H y recomputed from the blocks) finishes the sector."""
    from slabmodes.solvers._native import kernels as compiled

    kernels = compiled()
    if kernels is None:
        pytest.skip("the package was installed without its compiled kernels")
    monkeypatch.setattr(kernels, "window_pairs", lambda *args: (kernels.FAILED, 0))
    if also_inverse_iteration_fails:
        monkeypatch.setattr(kernels, "vectors_for", lambda *args: kernels.FAILED)
    slab = Slab(40, "wall", "free").finalized()
    modes = _check_against_dense(slab, (1.2, 0.0), (130.0, 150.0))
    assert modes.info["lapack_sectors"] == 2 and modes.info["rqi_sectors"] == 0


@pytest.mark.parametrize("top,bottom", [("free", "free"), ("wall", "fixed")])
def test_without_the_compiled_kernels_each_sector_is_solved_by_lapack(monkeypatch, top, bottom):
    """A package installed without a C compiler has no _ckernels build: the sector engine still splits the
    slab into its symmetry sectors and certifies them, solving each by LAPACK's windowed band solver;
    the modes are dense LAPACK's."""
    from slabmodes.solvers import _native

    monkeypatch.setattr(_native, "library_path", lambda: None)
    _native.library.cache_clear()
    _native.kernels.cache_clear()
    try:
        assert _native.kernels() is None
        slab = Slab(120, top, bottom).finalized()
        for k, window in (((1.9, 0.0), (138.5, 145.4)), ((0.7, 0.4), (120.0, 150.0))):
            modes = solve(slab, k, window, backend="scipy", method="layered")
            assert_same_window(modes, solve(slab, k, window, backend="dense"), slab, RTOL)
            assert "LAPACK" in modes.info["method"] and modes.info["lapack_sectors"] >= 1
    finally:
        monkeypatch.undo()
        _native.library.cache_clear()
        _native.kernels.cache_clear()
    assert _native.kernels() is not None or _native.library_path() is None


def test_window_edge_on_a_flat_band_is_kept_in_the_sector_engine():
    """At X̄ the lower edge of the projected gap is a flat bulk band: a whole cluster of slab
    eigenvalues sits on the window's edge.  The edge rule (cluster on hi inside, on lo outside) holds
    and the engine certifies the window itself, equal to dense, instead of handing it to LAPACK."""
    from slabmodes.analysis.projected import projected_bands

    slab = Slab(120).finalized()
    gap = next(g for g in projected_bands(slab.model, (2.0, 0.0)).gaps if g.lower_hz < 141e3 < g.upper_hz)
    for window in ((gap.lower_hz / 1e3, gap.upper_hz / 1e3), (130.0, gap.lower_hz / 1e3)):
        fast = solve(slab, (2.0, 0.0), window)
        ref = solve(slab, (2.0, 0.0), window, backend="dense")
        assert "compiled" in fast.info["method"]
        assert fast.certified_count == ref.certified_count == len(fast)
        np.testing.assert_allclose(fast.frequencies_hz, ref.frequencies_hz, rtol=1e-11)


def test_no_import_cycle_between_modules_of_the_package():
    """No module of slabmodes reaches itself through its imports (function-local ones included);
    package ``__init__`` files, which only re-export, are not counted as modules."""
    root = Path(__file__).resolve().parents[1] / "slabmodes"
    modules = {}
    for f in root.rglob("*.py"):
        if f.name == "__init__.py":
            continue
        parts = f.relative_to(root.parent).with_suffix("").parts
        modules[".".join(parts)] = f
    graph = {}
    for name, f in modules.items():
        deps = _imports(f, name.rsplit(".", 1)[0])
        graph[name] = {d for d in deps if d in modules and d != name}
    state = {}

    def visit(node, stack):
        state[node] = "open"
        for dep in sorted(graph[node]):
            if state.get(dep) == "open":
                raise AssertionError(f"import cycle: {' -> '.join(stack[stack.index(dep):] + [dep])}")
            if dep not in state:
                visit(dep, stack + [dep])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])


@pytest.mark.parametrize("top,bottom,k", [("free", "free", (1.9, 0.0)), ("free", "wall", (1.9, 0.0)),
                                          ("wall", "wall", (1.95, 0.1))])
def test_surface_window_of_a_thick_slab_from_its_surface_layers(top, bottom, k, monkeypatch):
    """On 2400 layers the gap window's surface states come from the first layers of each sector (the
    deeper ones clamped), accepted on their residuals in the whole sector: the same modes as the
    whole-sector solve, certified by the same whole-sector counts; a window of bulk modes falls back."""
    import slabmodes.solvers._layered as layered

    slab = Slab(2400, top, bottom).finalized()
    monkeypatch.setattr(layered, "LOCALIZED_MIN_LAYERS", 2000)
    local = solve(slab, k, (138.5, 145.4), backend="auto")
    assert local.info.get("localized_sectors", 0) > 0
    monkeypatch.setattr(layered, "LOCALIZED_MIN_LAYERS", 10 ** 9)
    whole = solve(slab, k, (138.5, 145.4), backend="auto")
    assert "localized_sectors" not in whole.info
    assert len(local) == len(whole) == local.certified_count > 0
    assert np.allclose(local.frequencies_hz, whole.frequencies_hz, rtol=1e-13, atol=0)
    assert local.residuals.max() < 1e-13
    # the same subspace (degenerate top/bottom pairs may come in another basis)
    overlap = (local.vectors.conj().T * slab.mass_diagonal) @ whole.vectors
    assert np.allclose(np.linalg.svd(overlap, compute_uv=False), 1.0, atol=1e-10)
    monkeypatch.setattr(layered, "LOCALIZED_MIN_LAYERS", 2000)
    bulk = solve(slab, (1.9, 0.0), (100.0, 100.5), backend="auto")  # a bulk band: 78 modes through the slab
    assert "localized_sectors" not in bulk.info and len(bulk) == bulk.certified_count > 50


def test_a_thick_slab_surface_window_runs_without_scipy():
    """`slabmodes slab` on a thick slab's gap window (sector engine, classification, Green's-function
    evidence) never imports scipy: its import is 80-100 ms of a process's start-up (slabmodes._lazy)."""
    import subprocess
    import sys

    code = ("import contextlib, io, json, sys\n"
            "from slabmodes.cli import main\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out):\n"
            "    main(['slab', '--layers', '3000', '--k', '1.9', '0', '--window', '138.5', '145.4', '--json'])\n"
            "modes = json.loads(out.getvalue())['modes']\n"
            "print(len(modes), sorted({m['class'] for m in modes}), "
            "sorted(name for name in sys.modules if name.split('.')[0] == 'scipy'))\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.split("\n")[0] == "4 ['topological'] []", run.stdout + run.stderr

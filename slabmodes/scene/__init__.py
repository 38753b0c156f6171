"""Scenes: one computation a user wants, written down in TOML, run by a lazy pipeline.

A scene names the beads (``[model]``), one or several slabs (``[slab]`` or
``[[slab]]`` tables, or ``[bulk]`` for bulk bands), the k∥ points (``[k]``),
the frequency window (``[window]``), the solver (``[solver]``) and the
outputs (``[outputs.<name>]``).  It is validated completely before any work,
and the pipeline computes only what its outputs read, caching every k-point
so that an interrupted run resumes where it stopped.

Keys (units in the names; every key but ``slab.layers`` has a default)::

    [scene]     name, description
    [model]     radius_m, density_kg_m3, and either
                [model.stiffness] K_N, K_S (N/m), G_T, G_B (N m/rad)
                or [model.material] young_modulus_pa, poisson_ratio,
                bridge_radius_ratio, bridge_length_ratio (default: the paper)
    [slab]      layers, top, bottom ("free", "wall", "fixed"), label, surface
                ("001", "110", "111": the cut, docs/model.md §5b; one per scene);
                several [[slab]] tables are computed and plotted side by side
    [bulk]      path (FCC points, default the standard path), points_per_pi_over_a
    [k]         path ("Γ̄-X̄", ASCII "G-X" works; the cut's points, 111: "G-K-M-G") with n_points or
                points_per_pi_over_a; or points = [[kx, ky], ...]; or
                grid = {n, extent_pi_over_a}  (k in pi/a)
    [window]    f_min_khz, f_max_khz (absent: every mode)
    [analysis]  surface_layers (4), surface_threshold (0.5), classify (false)
    [solver]    backend (a key of slabmodes.solvers.BACKENDS, default "auto"),
                threads (BLAS threads while solving; 0 = automatic)
    [outputs.band_plot]           file (.png/.pdf/.svg), colour_by ("auto", "side",
                                  "surface", "none", "class"), shade_bulk, ylim_khz
    [outputs.result]              file (.npz, .h5), weights
    [outputs.localization_table]  file (.csv), min_surface_weight
    [outputs.modes]               k, window_khz, select ("surface", "all"), vtk,
                                  render, cells, folder
    [outputs.spectral_map]        file, data (.npz), termination, side, window_khz,
                                  broadening_khz, n_frequencies
    [outputs.nodal_lines]         ([bulk] scenes) file (.json), table (.txt),
                                  window_khz, full_zone, vtk, plane_plots, render

    [sweep]     instead of [slab]/[bulk] (slabmodes.design): k_pi_over_a ([1.9, 0]),
                terminations (["free"]), outputs (["gap", "states", "decay", "class"],
                also "complete_gap"), gap_above_band; [[sweep.vary]] name, start,
                stop, count, log (once or twice); [sweep.fixed] NAME = value
    [outputs.sweep_result] file (.npz, .h5)   [outputs.sweep_table] file (.json)
    [outputs.sweep_plot]   file (.png, .pdf, .svg), termination, state_index

    [box]       instead of [slab]/[bulk]/[sweep] (slabmodes.finite): size = [NX, NY, NZ] (bead
                planes), faces = {xmin, xmax, ymin, ymax, bottom, top = "free"/"wall"/"fixed"},
                k_y_pi_over_a (Bloch-periodic along y); needs a [window]
    [outputs.finite_table] file (.json)   [outputs.finite_mode] vtk (.vtu, .pvtu), render (.png),
                                          index (default: the largest top share), surface, depth_layers

    [outputs.response]            frequencies_khz (required), columns, k_x_pi_over_a,
                                  k_y_pi_over_a, source_depth_layers, aperture_columns,
                                  components, margin_columns, margin_loss, backend,
                                  folder, data (.npz), vtk, log_scale

An output that needs an optional package which is not installed (h5py for .h5
results, pyvista for renders) is refused at validation, naming the package.
A rerun into a folder the scene wrote remakes only the outputs whose inputs
changed (the others are taken over from the previous run; ``--no-cache`` remakes
everything).

Examples
--------
>>> from slabmodes.scene import builtin_scenes, load_scene
>>> "quick" in builtin_scenes()
True
>>> load_scene("quick").slabs[0].layers
30
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..errors import SceneError
from ._cache import default_cache_dir
from ._pipeline import RunResult, default_output_dir, run_scene
from ._schema import ModeExport, Scene, SlabSpec, parse_scene

__all__ = ["Scene", "SlabSpec", "ModeExport", "parse_scene", "load_scene", "builtin_scenes", "run_scene",
           "RunResult", "default_output_dir", "default_cache_dir", "DEFAULT_SCENE"]

#: The scene ``slabmodes run`` runs without an argument: seconds, a band plot and an NPZ result.
DEFAULT_SCENE = "quick"


def builtin_scenes() -> dict[str, str]:
    """``{name: description}`` of the scenes shipped as package data (``slabmodes/scenes/*.toml``)."""
    from ._toml import parse_toml

    found = {}
    for entry in sorted(resources.files("slabmodes.scenes").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            raw = parse_toml(entry.read_text(encoding="utf-8"), entry.name)
            found[entry.name[:-5]] = raw.get("scene", {}).get("description", "")
    return found


def load_scene(path_or_name) -> Scene:
    """Read and validate a scene file, or a built-in scene by name.

    Raises
    ------
    SceneError
        The file is missing or unreadable, or the scene is invalid; the message
        names the key, its line, the bad value and what is allowed.
    """
    name = str(path_or_name)
    path = Path(name).expanduser()
    if not path.is_file():
        entry = resources.files("slabmodes.scenes") / f"{name}.toml"
        if "/" not in name and not name.endswith(".toml") and entry.is_file():
            return parse_scene(entry.read_text(encoding="utf-8"), name)
        if path.exists():
            raise SceneError(f"scene {name}: not a file")
        from difflib import get_close_matches

        names = list(builtin_scenes())
        close = [n for n in names if n.startswith(name)][:1] or get_close_matches(name, names, n=1, cutoff=0.6)
        hint = f"; did you mean the built-in scene {close[0]!r}?" if close else ""
        raise SceneError(f"scene {name}: no such file and no built-in scene of that name{hint} "
                         f"(built-in: {', '.join(builtin_scenes())})")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"scene {name}: cannot read it: {exc}") from None
    return parse_scene(text, name)

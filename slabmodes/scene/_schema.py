"""Scene files: the schema, validation before any work, and the validated :class:`Scene` (private).

Every check names the key (``slab.layers``, ``slab[2].top``), the TOML line
where it is written, the bad value and what is allowed; an unknown key gets a
did-you-mean from :mod:`difflib`.  Outputs that need an optional package which is
not installed (h5py, pyvista) fail here, naming it, instead of being silently skipped.
"""
from __future__ import annotations

import difflib
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._memory import check_layers_fit
from ..errors import ParameterError, SceneError
from ._toml import key_lines, parse_toml

__all__ = ["Scene", "SlabSpec", "ModeExport", "parse_scene", "SCHEMA_VERSION"]

#: Bumped when the meaning of a cached per-k record changes.
SCHEMA_VERSION = 1


# ----------------------------------------------------------------------------- locating keys
class Where:
    """A key path inside one scene file, able to say where it is written."""

    def __init__(self, source: str, lines: dict, path: tuple = ()):
        self.source, self.lines, self.path = source, lines, path

    def child(self, key) -> "Where":
        return Where(self.source, self.lines, self.path + (key,))

    @property
    def name(self) -> str:
        out = ""
        for p in self.path:
            out += f"[{p + 1}]" if isinstance(p, int) else (f".{p}" if out else p)
        return out or "(top level)"

    @property
    def line(self) -> int | None:
        for n in range(len(self.path), 0, -1):
            if self.path[:n] in self.lines:
                return self.lines[self.path[:n]]
        return None

    def error(self, message: str) -> SceneError:
        at = f"{self.source} line {self.line}" if self.line else self.source
        return SceneError(f"{at}: {self.name}: {message}")

    def bad(self, value, allowed: str) -> SceneError:
        return self.error(f"got {_show(value)}; {allowed}")


def _show(value) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, str):
        return repr(value)
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ----------------------------------------------------------------------------- field checkers
Check = Callable[[Any, Where], Any]


def real(*, minimum: float | None = None, maximum: float | None = None, positive: bool = False) -> Check:
    def check(value, where):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise where.bad(value, "must be a number")
        x = float(value)
        if not math.isfinite(x):
            raise where.bad(value, "must be finite")
        if positive and not x > 0:
            raise where.bad(value, "must be > 0")
        if minimum is not None and x < minimum:
            raise where.bad(value, f"must be >= {minimum:g}")
        if maximum is not None and x > maximum:
            raise where.bad(value, f"must be <= {maximum:g}")
        return x
    return check


def integer(*, minimum: int | None = None, maximum: int | None = None) -> Check:
    def check(value, where):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise where.bad(value, "must be an integer" + (f" >= {minimum}" if minimum is not None else ""))
        if minimum is not None and value < minimum:
            raise where.bad(value, f"must be an integer >= {minimum}")
        if maximum is not None and value > maximum:
            raise where.bad(value, f"must be an integer <= {maximum}")
        return int(value)
    return check


def _of_type(kind: type, message: str) -> Check:
    def check(value, where):
        if not isinstance(value, kind):
            raise where.bad(value, message)
        return value
    return check


def text() -> Check:
    return _of_type(str, "must be a string")


def boolean() -> Check:
    return _of_type(bool, "must be true or false")


def filename(suffixes: tuple[str, ...]) -> Check:
    def check(value, where):
        if not isinstance(value, str) or not value.strip():
            raise where.bad(value, "must be a file name")
        p = Path(value)
        if p.is_absolute() or ".." in p.parts:
            raise where.bad(value, "must be a relative name inside the output folder")
        if p.suffix.lower() not in suffixes:
            raise where.bad(value, f"must end in {' or '.join(suffixes)}")
        return value
    return check


def one_of(options: tuple[str, ...]) -> Check:
    def check(value, where):
        if value not in options:
            hint = _did_you_mean(value, options) if isinstance(value, str) else ""
            raise where.bad(value, f"allowed: {', '.join(map(repr, options))}{hint}")
        return value
    return check


def real_pair(*, ordered: bool = False, minimum: float | None = None) -> Check:
    def check(value, where):
        if not isinstance(value, list) or len(value) != 2:
            raise where.bad(value, "must be a pair [a, b] of numbers")
        a, b = (real(minimum=minimum)(v, where) for v in value)
        if ordered and not a < b:
            raise where.bad(value, "needs the first number < the second")
        return (a, b)
    return check


def int_pair(minimum: int) -> Check:
    def check(value, where):
        if not isinstance(value, list) or len(value) != 2:
            raise where.bad(value, f"must be a pair [nx, ny] of integers >= {minimum}")
        return tuple(integer(minimum=minimum)(v, where) for v in value)
    return check


def k_points() -> Check:
    def check(value, where):
        if not isinstance(value, list) or not value:
            raise where.bad(value, "must be a non-empty list of [kx, ky] pairs (pi/a)")
        return np.array([real_pair()(v, where.child(i)) for i, v in enumerate(value)], dtype=float)
    return check


def frequencies_per_slab() -> Check:
    """kHz values, or "topological" / "trivial": the slab mode of that state at k_x (slabmodes.response.cases)."""
    def one_list(value, where):
        if not isinstance(value, list) or not value:
            raise where.bad(value, 'must be a non-empty list of frequencies (kHz) or "topological" / "trivial"')
        return [one_of(("topological", "trivial"))(v, where) if isinstance(v, str) else real(positive=True)(v, where)
                for v in value]

    def check(value, where):
        if isinstance(value, dict):
            return {label: one_list(v, where.child(label)) for label, v in value.items()}
        return one_list(value, where)
    return check


def text_list(options: tuple[str, ...]) -> Check:
    def check(value, where):
        if not isinstance(value, list) or not value:
            raise where.bad(value, f"must be a non-empty list of {', '.join(map(repr, options))}")
        return [one_of(options)(v, where) for v in value]
    return check


def _did_you_mean(word: str, options) -> str:
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


@dataclass(frozen=True)
class Key:
    check: Check
    default: Any = None
    required: bool = False


def check_table(value, where: Where, schema: dict[str, Key]) -> dict:
    """Validate one table: unknown keys (with did-you-mean), required keys, every value.

    Every problem of the table is reported at once, in one line (a scene with two bad keys
    names both, not the first and then the second on the next run).
    """
    if not isinstance(value, dict):
        raise where.bad(value, "must be a table")
    unknown = [key for key in value if key not in schema]
    if unknown:
        raise joined([where.child(key).error(f"unknown key{_did_you_mean(key, schema)}") for key in unknown],
                     f" (allowed here: {', '.join(schema)})")
    out, problems = {}, []
    for key, spec in schema.items():
        try:
            if key in value:
                out[key] = spec.check(value[key], where.child(key))
            elif spec.required:
                raise where.error(f"missing required key {key!r}")
            else:
                out[key] = spec.default
        except SceneError as exc:
            problems.append(exc)
    if problems:
        raise joined(problems)
    return out


def joined(problems: list, suffix: str = "") -> SceneError:
    """One SceneError of several problems, one line: ``a.toml line 3: x: ...; line 5: y: ...``."""
    if len(problems) == 1:
        return SceneError(f"{problems[0]}{suffix}")
    texts = [str(p) for p in problems]
    source = texts[0].split(":", 1)[0].split(" line ")[0]
    short = [t[len(source) + 1:].lstrip() if t.startswith(source + " ") else t for t in texts]
    line = lambda t: int(t[5:].split(":", 1)[0]) if t.startswith("line ") and t[5:].split(":", 1)[0].isdigit() \
        else 0  # noqa: E731 - in the order they are written
    short.sort(key=line)
    return SceneError(f"{source}: {len(problems)} problems: " + "; ".join(short))


def unknown_keys(raw: dict, where: Where) -> None:
    """Every unknown key and output name of a whole scene, reported together before any value is checked."""
    tables = {("scene",): SCENE_KEYS, ("model",): MODEL_KEYS, ("model", "stiffness"): STIFFNESS_KEYS,
              ("model", "material"): MATERIAL_KEYS, ("slab",): SLAB_KEYS, ("bulk",): BULK_KEYS, ("k",): K_KEYS,
              ("k", "grid"): GRID_KEYS, ("window",): WINDOW_KEYS, ("analysis",): ANALYSIS_KEYS,
              ("solver",): SOLVER_KEYS, ("sweep",): SWEEP_KEYS, ("sweep", "vary"): SWEEP_VARY_KEYS,
              ("box",): BOX_KEYS}
    problems, allowed = [], []  # allowed: the names valid where each problem is (said when there is one)

    def walk(value, path: tuple, w: Where) -> None:
        schema = tables.get(path)
        for i, table in (enumerate(value) if isinstance(value, list) else [(None, value)]):
            if schema is None or not isinstance(table, dict):
                continue
            wt = w if i is None else w.child(i)
            for key, sub in table.items():
                if key not in schema:
                    problems.append(wt.child(key).error(f"unknown key{_did_you_mean(key, schema)}"))
                    allowed.append(schema)
                else:
                    walk(sub, path + (key,), wt.child(key))

    for key, value in raw.items():
        if key not in TOP_KEYS:
            problems.append(where.child(key).error(f"unknown key{_did_you_mean(key, TOP_KEYS)}"))
            allowed.append(TOP_KEYS)
        elif key == "outputs" and isinstance(value, dict):
            for name, options in value.items():
                w = where.child(key).child(name)
                if name not in OUTPUT_KEYS:
                    problems.append(w.error(f"unknown output{_did_you_mean(name, OUTPUT_KEYS)}"))
                    allowed.append(OUTPUT_KEYS)
                elif isinstance(options, dict):
                    for k in options:
                        if k not in OUTPUT_KEYS[name]:
                            problems.append(w.child(k).error(f"unknown key{_did_you_mean(k, OUTPUT_KEYS[name])}"))
                            allowed.append(OUTPUT_KEYS[name])
        else:
            walk(value, (key,), where.child(key))
    if problems:
        raise joined(problems, f" (allowed here: {', '.join(allowed[0])})" if len(problems) == 1 else "")


# ----------------------------------------------------------------------------- the schema
TERMINATIONS = ("free", "wall", "fixed")
CUTS = ("001", "110", "111")  # slabmodes.lattice.cuts.CUTS (tested equal; kept literal so the schema imports nothing)

SCENE_KEYS = {"name": Key(text()), "description": Key(text(), "")}

MODEL_KEYS = {
    "radius_m": Key(real(positive=True), 5e-3),
    "density_kg_m3": Key(real(positive=True), 7.7e3),
    "stiffness": Key(lambda v, w: check_table(v, w, STIFFNESS_KEYS)),
    "material": Key(lambda v, w: check_table(v, w, MATERIAL_KEYS)),
}
STIFFNESS_KEYS = {
    "K_N": Key(real(positive=True), required=True),
    "K_S": Key(real(minimum=0.0), required=True),
    "G_T": Key(real(minimum=0.0), required=True),
    "G_B": Key(real(minimum=0.0), required=True),
}
MATERIAL_KEYS = {
    "young_modulus_pa": Key(real(positive=True), 200e9),
    "poisson_ratio": Key(real(minimum=-0.999999, maximum=0.499999), 0.3),
    "bridge_radius_ratio": Key(real(positive=True), 1.0 / 20.0),
    "bridge_length_ratio": Key(real(positive=True), 1.0 / 50.0),
}
SLAB_KEYS = {
    "layers": Key(integer(minimum=1), required=True),
    "top": Key(one_of(TERMINATIONS), "free"),
    "bottom": Key(one_of(TERMINATIONS), "free"),
    "label": Key(text()),
    # The cut (docs/model.md §5b); every slab of a scene shares it (its k-points are in one surface zone).
    "surface": Key(one_of(CUTS), "001"),
}
BULK_KEYS = {
    "path": Key(text(), "Γ-X-W-K-Γ-L-U-W-L-K|U-X"),
    "points_per_pi_over_a": Key(real(positive=True), 40.0),
}
K_KEYS = {
    "path": Key(text()),
    "n_points": Key(integer(minimum=2)),
    "points_per_pi_over_a": Key(real(positive=True)),
    "points": Key(k_points()),
    "grid": Key(lambda v, w: check_table(v, w, GRID_KEYS)),
}
GRID_KEYS = {
    "n": Key(integer(minimum=1, maximum=501), required=True),
    "extent_pi_over_a": Key(real(positive=True), 2.0),
}
WINDOW_KEYS = {"f_min_khz": Key(real(), required=True), "f_max_khz": Key(real(), required=True)}
ANALYSIS_KEYS = {
    "surface_layers": Key(integer(minimum=1), 4),
    # A mode counts as a surface state in summaries and selections above this weight.
    "surface_threshold": Key(real(minimum=0.0, maximum=1.0), 0.5),
    # Classify every mode as bulk, trivial or topological (projected bulk + Zak phase per k-point).
    "classify": Key(boolean(), False),
}
SOLVER_KEYS = {
    "backend": Key(text(), "auto"),  # (slabmodes.solvers._auto.AUTO_RULE)
    # BLAS/OpenMP threads while solving; 0 means: 1 for small dense problems and under MPI, else no limit.
    "threads": Key(integer(minimum=0), 0),
}

OUTPUT_KEYS = {
    "band_plot": {
        "file": Key(filename((".png", ".pdf", ".svg")), "bands.png"),
        # "auto" (and "class", under its markers): red top / blue bottom; "surface": total surface weight.
        "colour_by": Key(one_of(("auto", "side", "surface", "none", "class")), "auto"),
        "shade_bulk": Key(boolean(), False),
        "ylim_khz": Key(real_pair(ordered=True)),
    },
    "result": {
        "file": Key(filename((".npz", ".h5", ".hdf5")), "bands.npz"),
        "weights": Key(boolean(), True),
    },
    "localization_table": {
        "file": Key(filename((".csv",)), "localization.csv"),
        "min_surface_weight": Key(real(minimum=0.0, maximum=1.0), 0.0),
    },
    "modes": {
        "k": Key(real_pair(), required=True),
        "window_khz": Key(real_pair(ordered=True)),
        "select": Key(one_of(("surface", "all")), "surface"),
        "vtk": Key(boolean(), True),
        "render": Key(boolean(), False),
        "cells": Key(int_pair(1), (6, 6)),
        "folder": Key(filename(("",)), "modes"),
    },
    "spectral_map": {
        "file": Key(filename((".png", ".pdf")), "spectral_map.png"),
        "data": Key(filename((".npz",)), "spectral_map.npz"),
        "termination": Key(one_of(TERMINATIONS), "free"),
        "side": Key(one_of(("top", "bottom")), "top"),
        "window_khz": Key(real_pair(ordered=True)),
        "broadening_khz": Key(real(positive=True), 0.2),
        "n_frequencies": Key(integer(minimum=2, maximum=20000), 400),
    },
    "response": {
        "folder": Key(filename(("",)), "response"),
        "data": Key(filename((".npz",)), "response.npz"),
        "vtk": Key(boolean(), False),
        "log_scale": Key(boolean(), False),
        # A list for every slab, or a table {slab label = [...]} (e.g. the paper's 145 kHz for fixed only).
        "frequencies_khz": Key(frequencies_per_slab(), required=True),
        "columns": Key(integer(minimum=8), 400),
        "k_x_pi_over_a": Key(real(), 1.9),
        "k_y_pi_over_a": Key(real(), 0.0),
        # Layers below the top surface of the driven layer: 2 = the ante-penultimate (the paper's).
        "source_depth_layers": Key(integer(minimum=0), 2),
        "aperture_columns": Key(integer(minimum=1), 40),
        "components": Key(text_list(("fx", "fy", "fz", "mx", "my", "mz")), ["fz"]),
        "margin_columns": Key(integer(minimum=0), 120),
        "margin_loss": Key(real(minimum=0.0), 0.03),
        # "auto": MUMPS through PETSc where installed (about 3x faster here at 96 000 DOF), else scipy.
        "backend": Key(one_of(("auto", "scipy", "petsc")), "auto"),
    },
    "nodal_lines": {
        "file": Key(filename((".json",)), "nodal_rings.json"),
        "table": Key(filename((".txt",)), "nodal_rings.txt"),
        "window_khz": Key(real_pair(ordered=True), (140.0, 160.0)),
        "full_zone": Key(boolean(), True),
        "vtk": Key(boolean(), True),
        "plane_plots": Key(boolean(), True),
        "render": Key(boolean(), False),
    },
    # [sweep] scenes (slabmodes.design): the Sweep result file, its line plot or maps, its JSON records.
    "sweep_result": {"file": Key(filename((".npz", ".h5", ".hdf5")), "sweep.npz")},
    "sweep_plot": {"file": Key(filename((".png", ".pdf", ".svg")), "sweep.png"),
                   "termination": Key(one_of(TERMINATIONS)), "state_index": Key(integer(minimum=0), 0)},
    "sweep_table": {"file": Key(filename((".json",)), "sweep.json")},
}
SWEEP_OUTPUT_NAMES = ("sweep_result", "sweep_plot", "sweep_table")
# [box] scenes (slabmodes.finite): the table of modes with their face/edge/bulk shares, one mode in 3D.
OUTPUT_KEYS["finite_table"] = {"file": Key(filename((".json",)), "finite.json")}
OUTPUT_KEYS["finite_mode"] = {"vtk": Key(filename((".vtu", ".pvtu")), "mode.vtu"), "render": Key(filename((".png",))),
                              "index": Key(integer(minimum=0)),
                              "surface": Key(one_of(("auto", "top", "bottom", "all")), "top"),
                              "depth_layers": Key(integer(minimum=1), 4)}
FINITE_OUTPUT_NAMES = ("finite_table", "finite_mode")
# Slab scenes (slabmodes.transient, written by _transient_scene): the paper's Fig. 2 by its time-domain method.
OUTPUT_KEYS["transient"] = {
    "file": Key(filename((".png", ".pdf")), "transient.png"),
    "data": Key(filename((".npz", ".h5", ".hdf5")), "transient.npz"),
    "columns": Key(integer(minimum=8), 400),
    "duration_ms": Key(real(positive=True), 2.0),
    "profile": Key(one_of(("pulse", "burst")), "pulse"),
    "frequency_khz": Key(real(minimum=0.0), 110.0),
    "bandwidth_khz": Key(real(positive=True), 180.0),
    "cycles": Key(real(positive=True), 5.0),
    # A single line (aperture 1) excites every k_x at once; its phase gradient does not matter then.
    "k_x_pi_over_a": Key(real(minimum=-2.0, maximum=2.0), 0.0),
    "aperture_columns": Key(integer(minimum=1), 1),
    # Layers below the top surface of the driven layer: 2 = the ante-penultimate (the paper's).
    "source_depth_layers": Key(integer(minimum=0), 2),
    "components": Key(text_list(("fx", "fy", "fz", "mx", "my", "mz")), ["fz"]),
    "component": Key(one_of(("ux", "uy", "uz", "wx", "wy", "wz")), "uz"),
    "ylim_khz": Key(real_pair(ordered=True)),
    "margin_columns": Key(integer(minimum=0), 0),
    "margin_loss": Key(real(minimum=0.0), 0.03),
    # The burst of the VTU series: launched at burst_frequency_khz with phase profile burst_k_x_pi_over_a.
    "burst_frequency_khz": Key(real(positive=True)),
    "burst_k_x_pi_over_a": Key(real(minimum=-2.0, maximum=2.0), 1.9),
    "burst_cycles": Key(real(positive=True), 10.0),
    "burst_aperture_columns": Key(integer(minimum=1), 40),
    "burst_duration_ms": Key(real(positive=True), 0.5),
    "snapshots": Key(integer(minimum=2), 12),
    "vtk": Key(boolean(), True),
}

TOP_KEYS = ("scene", "model", "slab", "bulk", "sweep", "box", "k", "window", "analysis", "solver", "outputs")


# ----------------------------------------------------------------------------- [sweep] (slabmodes.design)
SWEEP_VARY_KEYS = {
    "name": Key(text(), required=True),
    "start": Key(real(), required=True),
    "stop": Key(real(), required=True),
    "count": Key(integer(minimum=1), required=True),
    "log": Key(boolean(), False),
}


def _sweep_axes(value, where):
    from ..design import Axis

    tables = value if isinstance(value, list) else [value]
    if not 1 <= len(tables) <= 2:
        raise where.bad(value, "must be one or two [[sweep.vary]] tables")
    from .. import _limits, _validate

    checked = []
    for i, t in enumerate(tables):
        w = where.child(i) if isinstance(value, list) else where
        v = check_table(t, w, SWEEP_VARY_KEYS)
        try:  # the CLI's rules (slabmodes sweep --vary): a reversed range is a typo
            if v["count"] > 1:
                _validate.increasing_range(w.name, v["start"], v["stop"], start_name="start", stop_name="stop")
        except ParameterError as exc:
            raise w.error(str(exc).split(": ", 1)[1]) from None
        checked.append((w, v))
    try:  # before any grid is made: 1e9 points are refused, not allocated
        _limits.sweep_points([(v["name"], v["count"]) for _, v in checked],
                             what=" x ".join(f"count = {v['count']} ({v['name']})" for _, v in checked))
    except ParameterError as exc:
        raise where.error(str(exc)) from None
    axes = []
    for w, v in checked:
        try:
            axes.append(Axis.grid(v["name"], v["start"], v["stop"], v["count"], v["log"]))
        except ParameterError as exc:
            raise w.error(str(exc)) from None
    return tuple(axes)


def _shared(where: Where, rule, *args, **kwargs):
    """A rule of :mod:`slabmodes._validate` (the command line's too), its ParameterError located in the scene."""
    try:
        return rule(*args, **kwargs)
    except ParameterError as exc:
        raise where.error(str(exc)) from None


def _gap_above_band(value, name):
    from .._validate import gap_above_band

    return gap_above_band(value, name=name)


def _sweep_fixed(value, where):
    from ..design import check_value

    if not isinstance(value, dict):
        raise where.bad(value, "must be a table NAME = value")
    out = {}
    for name, x in value.items():
        try:
            out[name] = check_value(name, x)
        except ParameterError as exc:
            raise where.child(name).error(str(exc)) from None
    return out


SWEEP_KEYS = {
    "vary": Key(_sweep_axes, required=True),
    "k_pi_over_a": Key(real_pair(), (1.9, 0.0)),
    "terminations": Key(text_list(TERMINATIONS), ["free"]),
    "outputs": Key(text_list(("gap", "states", "decay", "class", "complete_gap")), ["gap", "states", "decay", "class"]),
    "fixed": Key(_sweep_fixed, {}),
    "gap_above_band": Key(lambda v, w: _shared(w, _gap_above_band, v, name="gap_above_band")),
}


@dataclass(frozen=True)
class SweepSpec:
    """A validated ``[sweep]`` section: a design sweep (slabmodes.design.sweep) of one or two knobs."""

    axes: tuple
    k_pi_over_a: tuple
    terminations: tuple
    outputs: tuple
    fixed: dict
    gap_above_band: int | None


def _sweep(raw, where: Where) -> SweepSpec:
    from ..design import check_names

    s = check_table(raw, where, SWEEP_KEYS)
    names = [a.name for a in s["vary"]]
    both = [n for n in names if n in s["fixed"]]
    if both:
        raise where.child("fixed").child(both[0]).error("is also swept (sweep.vary)")
    try:
        check_names(names + list(s["fixed"]))
    except ParameterError as exc:
        raise where.error(str(exc)) from None
    return SweepSpec(axes=s["vary"], k_pi_over_a=tuple(s["k_pi_over_a"]), terminations=tuple(s["terminations"]),
                     outputs=tuple(s["outputs"]), fixed=s["fixed"], gap_above_band=s["gap_above_band"])


# ----------------------------------------------------------------------------- [box] (slabmodes.finite)
def _int_triple(value, where):
    if not isinstance(value, list) or len(value) != 3:
        raise where.bad(value, "must be [n_x, n_y, n_z] (bead planes, integers >= 1)")
    return tuple(integer(minimum=1)(v, where) for v in value)


def _faces_table(value, where):
    from ..assembly.box import FACES

    if not isinstance(value, dict):
        raise where.bad(value, f"must be a table FACE = termination ({', '.join(FACES)})")
    for face, term in value.items():
        if face not in FACES:
            raise where.child(face).error(f"unknown face{_did_you_mean(face, FACES)} (faces: {', '.join(FACES)})")
        one_of(TERMINATIONS)(term, where.child(face))
    return dict(value)


BOX_KEYS = {"size": Key(_int_triple, required=True), "faces": Key(_faces_table, {}),
            "k_y_pi_over_a": Key(real())}


def _box(raw, where: Where, model):
    from ._box_scene import BoxSpec

    b = check_table(raw, where, BOX_KEYS)
    spec = BoxSpec(b["size"], b["faces"], b["k_y_pi_over_a"])
    try:
        spec.box(model)
    except ParameterError as exc:  # a combination the box rejects (odd n_y when periodic, ...)
        raise where.error(str(exc)) from None
    return spec


# ----------------------------------------------------------------------------- the validated scene
@dataclass(frozen=True)
class SlabSpec:
    """One slab of a scene (a scene may hold several, e.g. three terminations side by side)."""

    layers: int
    top: str
    bottom: str
    label: str
    surface: str = "001"


@dataclass(frozen=True)
class ModeExport:
    """Mode shapes to export at one k∥ (its own k-point, solved with vectors)."""

    k_pi_over_a: tuple
    window_khz: tuple | None
    select: str
    vtk: bool
    render: bool
    cells: tuple
    folder: str


@dataclass(frozen=True)
class Scene:
    """A validated scene: what to simulate and which outputs to write.

    Attributes
    ----------
    name, description, source : str
    model : GranularModel
    slabs : tuple of SlabSpec
        Empty for a bulk scene.
    bulk_path : KPath or None
        The FCC path of a bulk scene.
    k_pi_over_a : ndarray, shape=(n_k, 2)
        The slab k-points; empty for a bulk scene.
    k_path : KPath or None
        Distances and labels when the k-points form a path.
    window_khz : (float, float) or None
    surface_layers : int
    surface_threshold : float
    backend : str
    threads : int
        BLAS threads while solving (0: automatic).
    outputs : dict of str to dict
        Validated options of every output asked for.
    modes : ModeExport or None
    """

    name: str
    description: str
    source: str
    model: Any
    slabs: tuple
    bulk_path: Any
    k_pi_over_a: np.ndarray
    k_path: Any
    window_khz: tuple | None
    surface_layers: int
    surface_threshold: float
    backend: str
    threads: int = 0
    classify: bool = False
    outputs: dict = field(default_factory=dict)
    modes: ModeExport | None = None
    sweep: SweepSpec | None = None
    box: object = None

    @property
    def is_bulk(self) -> bool:
        return self.bulk_path is not None


def _model(raw: dict, where: Where):
    from ..model import Bridge, GranularModel, Material, Stiffness

    m = check_table(raw, where, MODEL_KEYS)
    if m["stiffness"] is not None and m["material"] is not None:
        raise where.error("give either [model.stiffness] or [model.material], not both")
    try:
        if m["stiffness"] is not None:
            s = m["stiffness"]
            return GranularModel(radius=m["radius_m"], density=m["density_kg_m3"],
                                 stiffness=Stiffness(s["K_N"], s["K_S"], s["G_T"], s["G_B"]))
        mat = m["material"] or check_table({}, where.child("material"), MATERIAL_KEYS)
        material = Material(mat["young_modulus_pa"], mat["poisson_ratio"], m["density_kg_m3"])
        return GranularModel.from_material(material, m["radius_m"],
                                           Bridge(mat["bridge_radius_ratio"], mat["bridge_length_ratio"]))
    except ParameterError as exc:  # a combination the model rejects
        raise where.error(str(exc)) from None


def _k_points(raw: dict, where: Where, surface: str = "001", layers: int = 1):
    from ..lattice import KPath, surface_grid, surface_path

    k = check_table(raw, where, K_KEYS)
    given = [name for name in ("path", "points", "grid") if k[name] is not None]
    if len(given) != 1:
        raise where.error(f"give exactly one of path, points, grid; got {', '.join(given) or 'none'}")
    if k["path"] is None and (k["n_points"] is not None or k["points_per_pi_over_a"] is not None):
        key = "n_points" if k["n_points"] is not None else "points_per_pi_over_a"
        raise where.child(key).error("is only allowed with k.path")
    if k["path"] is not None:
        if k["n_points"] is not None and k["points_per_pi_over_a"] is not None:
            raise where.error("give n_points or points_per_pi_over_a, not both")
        from .. import _limits

        try:
            if k["n_points"] is not None:
                n, key = k["n_points"], "n_points"
            else:  # the count a density makes, from the length of the path (a 2-point probe)
                density = k["points_per_pi_over_a"] or 10.0
                n = int(math.ceil(surface_path(k["path"], n_points=2, surface=surface).distance[-1] * density)) + 1
                key = "points_per_pi_over_a"
        except ParameterError as exc:
            raise where.child("path").error(str(exc)) from None
        _shared(where.child(key), _limits.path_points, n, layers, option=f"{key} ({n} k-points)")
        try:
            path = surface_path(k["path"], k["points_per_pi_over_a"] or 10.0,
                                n_points=k["n_points"] if k["points_per_pi_over_a"] is None else None, surface=surface)
        except ParameterError as exc:
            raise where.child("path").error(str(exc)) from None
        return path.k_pi_over_a, path
    if k["points"] is not None:
        pts = k["points"]
        return pts, KPath.from_points(pts) if len(pts) > 1 else None
    from .. import _limits

    n = k["grid"]["n"]
    _shared(where.child("grid").child("n"), _limits.path_points, n * n, layers, option=f"n = {n} ({n * n} k-points)")
    return surface_grid(n, extent_pi_over_a=k["grid"]["extent_pi_over_a"]), None


def _slabs(raw, where: Where) -> tuple:
    tables = raw if isinstance(raw, list) else [raw]
    if not tables:
        raise where.error("needs at least one slab")
    slabs = []
    for i, t in enumerate(tables):
        w = where.child(i) if isinstance(raw, list) else where
        s = check_table(t, w, SLAB_KEYS)
        try:  # the slab itself must fit before its k-points and outputs are sized (slabmodes._memory)
            check_layers_fit(s["layers"])
        except ParameterError as exc:  # kept a ParameterError (a size, as on the command line), located here
            raise ParameterError(str(w.child("layers").error(str(exc)))) from None
        label = s["label"] or (f"top {s['top']}, bottom {s['bottom']}" if len(tables) > 1 else "")
        slabs.append(SlabSpec(s["layers"], s["top"], s["bottom"], label, s["surface"]))
    if len({s.surface for s in slabs}) > 1:
        raise where.error(f"every slab of a scene needs the same surface (one surface zone for the k-points), "
                          f"got {', '.join(s.surface for s in slabs)}")
    labels = [s.label for s in slabs]
    if len(set(labels)) != len(labels):
        raise where.error(f"slab labels must differ, got {labels}")
    from ._names import _slug

    slugs = [_slug(label) for label in labels]
    if len(slabs) > 1 and len(set(slugs)) != len(slugs):  # the file names of per-slab outputs come from these
        raise where.error(f"slab labels must differ in their letters and digits (file names {slugs}), got {labels}")
    return tuple(slabs)


def _outputs(raw, where: Where, scene_kind: str) -> dict:
    from ._stages import missing_dependency

    if not isinstance(raw, dict):
        raise where.bad(raw, "must be a table of outputs")
    out = {}
    for name, options in raw.items():
        w = where.child(name)
        if name not in OUTPUT_KEYS:
            raise w.error(f"unknown output{_did_you_mean(name, OUTPUT_KEYS)} (allowed: {', '.join(OUTPUT_KEYS)})")
        if options is False:
            continue
        if options is True:
            options = {}
        out[name] = check_table(options, w, OUTPUT_KEYS[name])
        why = missing_dependency(name, out[name])
        if why:
            raise w.error(f"cannot be made here: {why}")
    if not out:
        raise where.error(f"asks for no output; allowed: {', '.join(OUTPUT_KEYS)}")
    return out


def parse_scene(text_: str, source: str = "<scene>") -> Scene:
    """Validate a scene written in TOML; raise :class:`SceneError` before any work.

    Parameters
    ----------
    text_ : str
        The TOML text.
    source : str
        Name used in messages (the file path or the built-in scene name).
    """
    from ..lattice import fcc_path
    from ..solvers import BACKENDS

    raw = parse_toml(text_, source)
    where = Where(source, key_lines(text_))
    unknown_keys(raw, where)
    several_tables_wrong(raw, where)
    info = check_table(raw.get("scene", {}), where.child("scene"), SCENE_KEYS)
    name = info["name"] or Path(source).stem
    model = _model(raw.get("model", {}), where.child("model"))
    if sum(key in raw for key in ("slab", "bulk", "sweep", "box")) != 1:
        raise where.error("a scene needs exactly one of [slab] (or [[slab]] tables), [bulk], [sweep] and [box]")
    analysis = check_table(raw.get("analysis", {}), where.child("analysis"), ANALYSIS_KEYS)
    solver = check_table(raw.get("solver", {}), where.child("solver"), SOLVER_KEYS)
    if solver["backend"] not in BACKENDS:
        w = where.child("solver").child("backend")
        raise w.bad(solver["backend"], f"allowed: {', '.join(map(repr, BACKENDS))}"
                    f"{_did_you_mean(solver['backend'], BACKENDS)}")
    window = None
    if "window" in raw:
        wwin = where.child("window")
        win = check_table(raw["window"], wwin, WINDOW_KEYS)
        if not win["f_min_khz"] < win["f_max_khz"]:
            raise wwin.error(f"needs f_min_khz < f_max_khz, got f_min_khz={win['f_min_khz']:g}, "
                             f"f_max_khz={win['f_max_khz']:g}")
        window = (win["f_min_khz"], win["f_max_khz"])
    sweep = box = None
    if "box" in raw:
        if "k" in raw:
            raise where.child("k").error("is not used by a [box] scene (a periodic box takes box.k_y_pi_over_a)")
        if window is None:
            raise where.error("a [box] scene needs a [window] (f_min_khz, f_max_khz)")
        box = _box(raw["box"], where.child("box"), model)
        bulk_path, slabs, k, k_path = None, (), np.zeros((0, 2)), None
        kind = "box"
    elif "sweep" in raw:
        for key in ("model", "k", "window"):
            if key in raw:
                raise where.child(key).error("is not used by a [sweep] scene (fixed knobs go in sweep.fixed, "
                                             "its k∥ is sweep.k_pi_over_a)")
        sweep = _sweep(raw["sweep"], where.child("sweep"))
        bulk_path, slabs, k, k_path = None, (), np.zeros((0, 2)), None
        kind = "sweep"
    elif "bulk" in raw:
        for key in ("k", "window"):
            if key in raw:
                raise where.child(key).error("is not used by a [bulk] scene (its path is bulk.path)")
        b = check_table(raw["bulk"], where.child("bulk"), BULK_KEYS)
        from .. import _limits

        try:  # the count the density makes, from the path's length (a 1-per-pi/a probe), before the path
            n = int(math.ceil(fcc_path(b["path"], 1.0).distance[-1] * b["points_per_pi_over_a"])) + 1
        except ParameterError as exc:
            raise where.child("bulk").child("path").error(str(exc)) from None
        _shared(where.child("bulk").child("points_per_pi_over_a"), _limits.bulk_points, n,
                f"points_per_pi_over_a ({n} k-points)")
        try:
            bulk_path = fcc_path(b["path"], b["points_per_pi_over_a"])
        except ParameterError as exc:
            raise where.child("bulk").child("path").error(str(exc)) from None
        slabs, k, k_path = (), np.zeros((0, 2)), None
        kind = "bulk"
    else:
        bulk_path = None
        slabs = _slabs(raw["slab"], where.child("slab"))
        k, k_path = (_k_points(raw["k"], where.child("k"), slabs[0].surface, max(s.layers for s in slabs))
                     if "k" in raw else (np.zeros((0, 2)), None))
        kind = "slab"
        if slabs[0].surface != "001" and "response" in raw.get("outputs", {}):
            raise where.child("outputs").child("response").error(
                f"the driven response (a ribbon of the slab) is built for the (001) surface only, got surface = "
                f"{slabs[0].surface!r}")
    outputs = _outputs(raw.get("outputs", {}), where.child("outputs"), kind)
    _cross_checks(outputs, where.child("outputs"), kind, k, k_path, slabs)
    _shared_checks(outputs, where, analysis, slabs, sweep, "surface_layers" in raw.get("analysis", {}), len(k))
    if "spectral_map" in outputs and outputs["spectral_map"]["window_khz"] is None:
        if window is None:
            raise where.child("outputs").child("spectral_map").error("needs window_khz (or a scene [window])")
        outputs["spectral_map"]["window_khz"] = window
    modes = None
    if "modes" in outputs:
        o = outputs["modes"]
        if o["window_khz"] is None and window is None:
            raise where.child("outputs").child("modes").error("needs window_khz (or a scene [window])")
        modes = ModeExport(o["k"], o["window_khz"] or window, o["select"], o["vtk"], o["render"], o["cells"],
                           o["folder"])
    return Scene(name=name, description=info["description"], source=source, model=model, slabs=slabs,
                 bulk_path=bulk_path, k_pi_over_a=k, k_path=k_path, window_khz=window,
                 surface_layers=analysis["surface_layers"], surface_threshold=analysis["surface_threshold"],
                 backend=solver["backend"], threads=solver["threads"], classify=analysis["classify"], outputs=outputs, modes=modes, sweep=sweep,
                 box=box)


def _shared_checks(outputs: dict, where: Where, analysis: dict, slabs, sweep, surface_layers_given: bool,
                   n_k: int = 0) -> None:
    """The command line's rules for the same quantities (:mod:`slabmodes._validate`), located in the scene.

    ``surface_layers`` is checked against every slab when the scene gives it, as ``--surface-layers`` is
    (the default 4 stays usable on thin slabs, as on the command line).
    """
    from .. import _validate

    w = where.child("analysis").child("surface_layers")
    for i, spec in enumerate(slabs if surface_layers_given else ()):
        label = f"slab[{i + 1}]" if len(slabs) > 1 else "the slab"
        _shared(w, _validate.surface_layers, analysis["surface_layers"], spec.layers, name="surface_layers",
                slab=label)
    from .. import _limits

    layers = max((s.layers for s in slabs), default=0)
    if "response" in outputs and layers:
        o = outputs["response"]
        _shared(where.child("outputs").child("response").child("columns"), _limits.ribbon, layers, o["columns"],
                f"columns = {o['columns']} on {layers} layers")
    if "spectral_map" in outputs and n_k:
        n_f = outputs["spectral_map"]["n_frequencies"]
        _shared(where.child("outputs").child("spectral_map").child("n_frequencies"), _limits.spectral_path, n_k, n_f,
                f"n_frequencies = {n_f} at {n_k} k-points")
    if "modes" in outputs and layers:
        cells = outputs["modes"]["cells"]
        _shared(where.child("outputs").child("modes").child("cells"), _limits.export_shape, cells, layers,
                option="cells =")
    if sweep is not None and "sweep_plot" in outputs:
        _shared(where.child("outputs").child("sweep_plot").child("termination"), _validate.member_of_list,
                "termination", outputs["sweep_plot"]["termination"], "sweep.terminations", sweep.terminations)


def several_tables_wrong(raw: dict, where: Where) -> None:
    """Bad values in several of the tables that do not depend on each other, reported together.

    One wrong table is left to the checks that follow (their message is the same); with two or more,
    a scene would otherwise be fixed one table per run.
    """
    problems = []
    checks = [(key, lambda key=key, schema=schema: check_table(raw[key], where.child(key), schema))
              for key, schema in (("scene", SCENE_KEYS), ("analysis", ANALYSIS_KEYS), ("solver", SOLVER_KEYS),
                                  ("window", WINDOW_KEYS))]
    checks += [("model", lambda: _model(raw["model"], where.child("model"))),
               ("slab", lambda: _slabs(raw["slab"], where.child("slab")))]
    for key, check in checks:
        if key in raw:
            try:
                check()
            except (SceneError, ParameterError) as exc:  # a ParameterError: a slab too large, located in the scene
                problems.append(exc)
    if len(problems) > 1:
        raise joined(problems)


def _cross_checks(outputs: dict, where: Where, kind: str, k, k_path, slabs=()) -> None:
    path_outputs = [n for n in ("band_plot", "result", "localization_table", "spectral_map") if n in outputs]
    if kind == "slab" and path_outputs and len(k) == 0:
        raise where.child(path_outputs[0]).error("needs k-points: add a [k] table")
    for name in ("band_plot", "spectral_map"):
        if kind == "slab" and name in outputs and k_path is None:
            raise where.child(name).error("needs the k-points to form a path (k.path or several k.points)")
    if kind == "slab" and "response" in outputs:
        o = outputs["response"]
        if isinstance(o["frequencies_khz"], dict):
            labels = [s.label for s in slabs]
            w = where.child("response").child("frequencies_khz")
            for label in o["frequencies_khz"]:
                if label not in labels:
                    raise w.child(label).error(f"no slab has this label{_did_you_mean(label, labels)} "
                                               f"(labels: {', '.join(map(repr, labels))})")
            missing = [lab for lab in labels if lab not in o["frequencies_khz"]]
            if missing:
                raise w.error(f"gives no frequencies for slab {missing[0]!r}")
        for spec in slabs:
            f = o["frequencies_khz"]
            named = [v for v in (f[spec.label] if isinstance(f, dict) else f) if isinstance(v, str)]
            if named and spec.top not in ("free", "fixed"):
                raise where.child("response").child("frequencies_khz").error(
                    f"{named[0]!r} is chosen from the paper's cases, which have a free or fixed top; slab "
                    f"{spec.label or 'slab'!r} has top {spec.top!r}: give the frequency in kHz")
        from .._validate import ribbon_columns  # the rule of slabmodes drive --length/--margin/--aperture too

        _shared(where.child("response").child("columns"), ribbon_columns, o["columns"], o["margin_columns"],
                o["aperture_columns"])
    if kind == "slab" and "nodal_lines" in outputs:
        raise where.child("nodal_lines").error("is only available for [bulk] scenes (the rings are a bulk property)")
    for name in outputs:
        if (name in SWEEP_OUTPUT_NAMES) != (kind == "sweep"):
            raise where.child(name).error("is only available for [sweep] scenes" if name in SWEEP_OUTPUT_NAMES
                                          else f"is not available for [sweep] scenes (they write "
                                               f"{', '.join(SWEEP_OUTPUT_NAMES)})")
    for name in outputs:
        if (name in FINITE_OUTPUT_NAMES) != (kind == "box"):
            raise where.child(name).error("is only available for [box] scenes" if name in FINITE_OUTPUT_NAMES
                                          else f"is not available for [box] scenes (they write "
                                               f"{', '.join(FINITE_OUTPUT_NAMES)})")
    if kind == "bulk":
        for name in outputs:
            if name not in ("band_plot", "result", "nodal_lines"):
                raise where.child(name).error("is only available for slab scenes")

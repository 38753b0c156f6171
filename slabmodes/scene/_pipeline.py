"""Running a validated scene: a lazy pipeline of stages, the cache, MPI, atomic outputs (private).

Stages, each a function of the run's context (:class:`_Run`), timed and with its own progress:

``prepare``  check the output folder (before any work) and finalize the slabs;
``solve``    every (slab, k∥) the outputs read, loaded from the cache or solved
             (with eigenvectors only if an output uses a vector-derived quantity;
             vectors are reduced to surface weights at once and not kept);
``modes``    the mode-export k-point, solved with vectors;
``bulk``     bulk bands of a bulk scene;
``write``    the outputs, into a hidden staging folder renamed into place at the end.

Under ``mpiexec -n P`` (mpi4py, communicator size > 1) the (slab, k∥) tasks
are dealt round-robin to the ranks, each solves or loads its share and rank 0
gathers them and writes; the other ranks return None.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._numeric_range import check_finite
from .._mpi import agree as _agree, world_communicator
from ..errors import OutputError
from ..io._atomic import direct_writes, path_component_problem
from ._cache import KPointCache, ProjectionCache, default_cache_dir, slab_key
from ._output import abort, commit, prepare_output, scene_identity, write_error
from ._progress import Progress
from ._stages import WRITERS, needs

__all__ = ["run_scene", "RunResult", "default_output_dir"]

_USE_DEFAULT = object()


def default_output_dir(scene) -> Path:
    """``./slabmodes-output/<scene name>``; the name must be one folder name (no separator, not ``..``)."""
    problem = path_component_problem(scene.name)
    if problem:
        raise OutputError(f"scene name {scene.name!r} {problem} (it names the folder slabmodes-output/<name>)")
    return Path("slabmodes-output") / scene.name


# ----------------------------------------------------------------------------- MPI
def _world():
    """COMM_WORLD when launched by mpiexec with more than one rank, else None (slabmodes._mpi)."""
    return world_communicator("auto")


# ----------------------------------------------------------------------------- output folder
# Lock, staging, the swap into place and the repair of a killed run's leftovers: ._output.
_prepare_output, _commit, _abort = prepare_output, commit, abort


# ----------------------------------------------------------------------------- solving
def _thread_limit(scene, mpi_size: int):
    """A context that caps BLAS threads while solving.

    Measured here (2 busy cores, 30-layer slab, dense): 21 solves took 2.3 s with
    two OpenBLAS threads and 0.33 s with one; small dense problems and MPI ranks
    (which already use the cores) get one thread unless the scene says otherwise.
    """
    import contextlib

    threads = scene.threads
    if threads == 0:
        largest = max((6 * s.layers for s in scene.slabs), default=0)
        threads = 1 if mpi_size > 1 or (scene.backend == "dense" and largest <= 1200) else None
    if threads is None:
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # optional in effect: only speed depends on it
        return contextlib.nullcontext()
    import scipy.linalg  # noqa: F401  (scipy's own OpenBLAS, imported lazily elsewhere, must exist to be limited)

    return threadpool_limits(limits=threads)


def thresholds_of(scene):
    """The classification thresholds a scene asks for (slabmodes.analysis.Thresholds)."""
    from ..analysis import Thresholds

    return Thresholds(surface_layers=scene.surface_layers, surface_weight=scene.surface_threshold)


def _thresholds_key(th) -> str:
    from dataclasses import asdict

    return json.dumps(asdict(th), sort_keys=True)


def _wants_vectors(weights_layers, keep_vectors: bool, classify) -> bool:
    return weights_layers is not None or keep_vectors or classify is not None


def _solve_many(fslab, k_points, indices, window_khz, backend: str, vectors: bool):
    """Yield ``(index, Modes)`` for the k-points ``indices``, one at a time, in order (solver objects reused)."""
    from ..solvers import iter_solve

    for i, modes, _ in iter_solve(fslab, k_points, window_khz, vectors=vectors, backend=backend, indices=indices):
        yield i, modes


def scene_model(fslab) -> str:
    """The model parameters of a slab, for error messages."""
    return ", ".join(f"{key}={value:g}" for key, value in fslab.description.model.to_dict().items())


def _reduce(fslab, k, modes, weights_layers: int | None, keep_vectors: bool, classify=None) -> dict:
    """Reduce the modes at one k∥ at once to what the outputs read (vectors only if kept).

    ``classify`` is ``(thresholds, projected, zak)`` at this k∥ when the modes are to be
    classified (bulk / trivial / topological / thickness_limited, slabmodes.analysis.classify_modes).
    """
    from ..analysis import classify_modes, separate_surfaces, surface_weights

    inputs = f"k∥ = {list(np.asarray(k, dtype=float))} pi/a, {fslab.description.layers} layers, model {scene_model(fslab)}"
    check_finite("frequencies_hz", modes.frequencies_hz, inputs)  # never cache or write a NaN as an answer
    check_finite("residuals", modes.residuals, inputs)
    rec = {"frequencies_hz": modes.frequencies_hz,
           "certified_count": np.int64(len(modes) if modes.certified_count is None else modes.certified_count)}
    if not _wants_vectors(weights_layers, keep_vectors, classify):
        return rec
    layers = weights_layers or 4
    if classify is not None:
        th, projected, zak = classify
        c = classify_modes(fslab, k, modes.frequencies_hz, modes.vectors, thresholds=th, persistence=False,
                           projected=projected, zak=zak)
        vectors = c.vectors
        top, bottom = c.localization.weight_top, c.localization.weight_bottom
        rec.update(mode_class=np.asarray(c.mode_class, dtype="U17"), side=np.asarray(c.side, dtype="U6"),
                   in_gap=np.asarray(c.in_gap, bool),
                   zak_phase_pi=np.array([np.nan if z is None else float(z) for z in c.zak_phase_pi]),
                   decay_length_layers=np.asarray(c.decay_length_layers, dtype=float),
                   classified=np.array(_thresholds_key(th)))
    else:
        # A symmetric slab pairs a top and a bottom state whose solver vectors are any mixture
        # of the two (docs/model.md §10.4): rotate each degenerate cluster before measuring.
        # The rotated frequencies differ from the solver's only inside a cluster's width.
        _, vectors, _ = separate_surfaces(fslab, modes.frequencies_hz, modes.vectors)
        top, bottom = surface_weights(fslab, vectors, layers)
    rec.update(residuals=modes.residuals, weight_top=top, weight_bottom=bottom, surface_layers=np.int64(layers))
    if keep_vectors:
        rec["vectors"] = vectors
    return rec


@dataclass
class RunResult:
    """What a scene run did and where it put it.

    Attributes
    ----------
    output_dir : Path
    files : list of Path
        Every file written, inside ``output_dir``.
    stage_seconds : dict of str to float
    solved, cached : int
        (slab, k∥) records solved now and loaded from the cache.
    bands : dict of str to Bands
        Per slab label; empty for a bulk scene.
    surface_counts : dict of str to dict
        Per slab label: surface modes by class and side (``"topological top"``, ...) when
        classified, else by side (``top``, ``bottom``, ``both``) above the weight threshold.
    modes_found : dict of str to int
    """

    output_dir: Path
    files: list
    stage_seconds: dict
    solved: int
    cached: int
    bands: dict = field(default_factory=dict)
    surface_counts: dict = field(default_factory=dict)
    modes_found: dict = field(default_factory=dict)
    bulk_frequencies_hz: np.ndarray | None = None
    notes: list = field(default_factory=list)

    def summary(self) -> list[str]:
        """A few readable lines: modes found, surface states, time per stage, where the files are."""
        lines = []
        for label, n in self.modes_found.items():
            if label == "nodal rings":
                lines.append(f"bulk: {n} distinct nodal rings")
                continue
            name = label or "slab"
            c = self.surface_counts.get(label, {})
            surf = ", ".join(f"{v} {k}" for k, v in c.items() if v) or "none"
            how = "by class" if any(" " in key for key in c) else "by side"
            lines.append(f"{name}: {n} modes, surface states {how}: {surf}" if c else f"{name}: {n} modes")
        if self.bulk_frequencies_hz is not None:
            lines.append(f"bulk: {self.bulk_frequencies_hz.shape[0]} k-points x 6 bands")
        lines.extend(self.notes)
        if self.solved or self.cached:
            lines.append(f"k-points: {self.solved} solved, {self.cached} from the cache")
        lines.append("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in self.stage_seconds.items()))
        lines.append(f"outputs in {self.output_dir}:")
        lines.extend(f"  {p.relative_to(self.output_dir)}" for p in self.files)
        return lines


@dataclass
class _Context:
    """What the writers read."""

    scene: object
    bands: dict = field(default_factory=dict)
    sides: dict = field(default_factory=dict)
    mode_records: dict = field(default_factory=dict)
    mode_sets: dict = field(default_factory=dict)
    slabs: dict = field(default_factory=dict)
    spectral: tuple | None = None
    nodal: object = None
    responses: dict = field(default_factory=dict)
    response_summary: list = field(default_factory=list)
    bulk_frequencies_hz: np.ndarray | None = None
    sweep: object = None


def _sides(wt, wb, threshold: float) -> np.ndarray:
    """``top``/``bottom``/``both``/``bulk`` per mode: a surface state has ``threshold`` of its energy in
    its own side's surface layers (the classification's rule), so a bulk standing wave with 0.25 / 0.25
    is bulk.  Degenerate top/bottom pairs were rotated apart in :func:`_reduce`; "both" needs both
    shares above a threshold below 0.5."""
    top, bottom = wt >= threshold, wb >= threshold
    side = np.full(len(wt), "bulk", dtype=object)
    side[top & ~bottom] = "top"
    side[bottom & ~top] = "bottom"
    side[top & bottom] = "both"
    return side


@dataclass
class _Run:
    """One scene run as it goes through the stages: what they share and what each leaves for the next."""

    scene: object
    plan: dict
    comm: object
    rank: int
    size: int
    progress: bool
    cache_root: Path | None
    on_k_point: object = None
    staging: object = None
    slabs: dict = field(default_factory=dict)
    ctx: _Context | None = None
    stage_seconds: dict = field(default_factory=dict)
    caches: dict = field(default_factory=dict)
    records: dict = field(default_factory=dict)
    missing: list = field(default_factory=list)
    projection: dict = field(default_factory=dict)
    solved: int = 0
    cached: int = 0
    counts: dict = field(default_factory=dict)
    found: dict = field(default_factory=dict)
    thresholds: object = None
    full_scene: object = None
    keys: dict = field(default_factory=dict)
    reused: dict = field(default_factory=dict)

    @property
    def weights_layers(self):
        return self.scene.surface_layers if self.plan["weights"] else None

    @property
    def thresholds_key(self):
        return None if self.thresholds is None else _thresholds_key(self.thresholds)

    def bar(self, stage: str, total: int, *, all_ranks_report: bool = False) -> Progress:
        return Progress(stage, total, self.progress and (self.rank == 0 or all_ranks_report))

    def task_k(self, kind: str, i: int) -> np.ndarray:
        scene = self.scene
        return scene.k_pi_over_a[i] if kind == "path" else np.asarray(scene.modes.k_pi_over_a, dtype=float)

    def wanted(self, kind: str) -> tuple:
        """(surface_layers of the weights or None, keep vectors, thresholds key or None)."""
        return ((self.weights_layers, False, self.thresholds_key) if kind == "path"
                else (self.scene.surface_layers, True, None))


def _timed(run: _Run, name: str):
    """A context adding the wall time of a stage to ``run.stage_seconds[name]``."""
    import contextlib

    @contextlib.contextmanager
    def timer():
        t0 = time.perf_counter()
        yield
        run.stage_seconds[name] = run.stage_seconds.get(name, 0.0) + time.perf_counter() - t0

    return timer()


def _stage_prepare(run: _Run, output_dir, overwrite: bool) -> None:
    """Lock and stage the output folder on rank 0 (before any work), then finalize the slabs."""
    from ..assembly import Slab

    scene, error = run.scene, None
    with _timed(run, "prepare"):
        if run.rank == 0:
            try:
                run.staging = _prepare_output(Path(output_dir) if output_dir is not None else default_output_dir(scene),
                                              overwrite, owner=scene_identity(scene))
            except Exception as exc:  # noqa: BLE001 - raised on every rank by _agree
                error = exc
        _agree(run.comm, error)
        run.slabs = {s.label: Slab(s.layers, top=s.top, bottom=s.bottom, model=scene.model, surface=s.surface).finalized()
                     for s in scene.slabs}
        run.ctx = _Context(scene, slabs=run.slabs)
        run.thresholds = thresholds_of(scene) if run.plan["classify"] else None


def _stage_reuse(run: _Run) -> None:
    """Outputs the previous run into this folder made from the same inputs are taken over, not remade
    (:mod:`._reuse`); the stages only they read are then skipped.  Only with a cache (``--no-cache``
    recomputes everything)."""
    from . import _reuse

    run.full_scene = run.scene
    if run.cache_root is None:
        return
    run.keys = _reuse.output_keys(run.scene, run.plan)
    reused = {}
    if run.rank == 0 and run.staging.final.is_dir():
        reused = _reuse.reusable(_reuse.manifest_path(run.cache_root, run.staging.final), run.staging.final,
                                 run.keys)
    if run.comm is not None:
        reused = run.comm.bcast(reused, root=0)
    if not reused:
        return
    run.reused = reused
    full = run.plan
    run.scene = replace(run.scene, outputs={n: o for n, o in run.scene.outputs.items() if n not in reused})
    run.ctx.scene = run.scene
    run.plan = dict(needs(run.scene))
    run.plan["modes"] = run.plan["modes"] and "modes" in run.scene.outputs
    if run.plan["path_solve"]:  # what the remaining outputs hold must not depend on which were reused
        run.plan.update(weights=full["weights"], classify=full["classify"])
    run.thresholds = thresholds_of(run.scene) if run.plan["classify"] else None


def _tasks(run: _Run) -> list:
    """This rank's (kind, k index) tasks; each task is one k∥ for every slab."""
    tasks = []
    if run.plan["path_solve"]:
        tasks += [("path", i) for i in range(len(run.scene.k_pi_over_a))]
    if run.plan["modes"]:
        tasks += [("modes", 0)]
    return tasks[run.rank::run.size]


def _stage_load_cached(run: _Run) -> None:
    """Records the cache holds; the rest go to ``run.missing``."""
    scene = run.scene
    for label, spec in zip(run.slabs, scene.slabs):
        run.caches[("path", label)] = KPointCache(run.cache_root, slab_key(scene.model.to_dict(), spec.layers, spec.top,
                                                                          spec.bottom, scene.window_khz, scene.backend,
                                                                          surface=spec.surface))
        if scene.modes is not None:
            run.caches[("modes", label)] = KPointCache(run.cache_root, slab_key(
                scene.model.to_dict(), spec.layers, spec.top, spec.bottom, scene.modes.window_khz, scene.backend,
                surface=spec.surface))
    for kind, i in _tasks(run):
        layers, keep, classified = run.wanted(kind)
        for label in run.slabs:
            rec = run.caches[(kind, label)].load(run.task_k(kind, i), weights=layers, vectors=keep,
                                                 classified=classified)
            if rec is None:
                run.missing.append((kind, label, i))
            else:
                run.records[(kind, label, i)] = rec
                run.cached += 1


def _stage_projection(run: _Run) -> None:
    """Bulk bands over k_z and Zak phases, once per k∥ shared by every slab, only where modes are
    classified and not cached."""
    if run.thresholds is None:
        return
    from ..analysis import projected_bands, zak_phases

    scene = run.scene
    todo = sorted({i for kind, _, i in run.missing if kind == "path"})
    if not todo:
        return
    store = ProjectionCache(run.cache_root, scene.model.to_dict())
    with _timed(run, "projection"), run.bar("projection", len(todo)) as bar:
        for i in todo:
            k = scene.k_pi_over_a[i]
            pair = store.load(k)
            if pair is None:
                pair = (projected_bands(scene.model, k), zak_phases(scene.model, k))
                try:
                    store.store(k, pair)
                except OSError:
                    store.folder = None
            run.projection[i] = (run.thresholds, *pair)
            bar.advance()


def _stage_solve(run: _Run) -> None:
    """Solve (and reduce, and cache) what the cache did not hold, one batch per (kind, slab)."""
    if not run.missing:
        return
    scene = run.scene
    groups: dict = {}
    for kind, label, i in run.missing:  # one batch per (slab, kind): the solver objects are reused
        groups.setdefault((kind, label), []).append(i)
    with _timed(run, "solve"), _thread_limit(scene, run.size), run.bar("solve", len(run.missing)) as bar:
        for (kind, label), indices in groups.items():
            layers, keep, _ = run.wanted(kind)
            window = scene.window_khz if kind == "path" else scene.modes.window_khz
            k_points = scene.k_pi_over_a if kind == "path" else np.atleast_2d(run.task_k(kind, 0))
            classify = run.thresholds is not None and kind == "path"
            for i, modes in _solve_many(run.slabs[label], k_points, indices, window, scene.backend,
                                        _wants_vectors(layers, keep, run.thresholds if classify else None)):
                rec = _reduce(run.slabs[label], run.task_k(kind, i), modes, layers, keep,
                              classify=run.projection.get(i) if classify else None)
                cache = run.caches[(kind, label)]
                try:
                    cache.store(run.task_k(kind, i), rec)
                except OSError:
                    cache.folder = None  # an unwritable cache only costs the resume
                run.records[(kind, label, i)] = rec
                run.solved += 1
                bar.advance()
                if run.on_k_point is not None and kind == "path":
                    run.on_k_point(label, i)


def _stage_gather(run: _Run) -> bool:
    """Under MPI, rank 0 gathers every rank's records; True on the ranks that stop here."""
    if run.comm is None:
        return False
    gathered = run.comm.gather((run.records, run.solved, run.cached, run.stage_seconds), root=0)
    if run.rank != 0:
        return True
    run.records, run.solved, run.cached = {}, 0, 0
    for r, n_solved, n_cached, seconds in gathered:
        run.records.update(r)
        run.solved += n_solved
        run.cached += n_cached
        for name, value in seconds.items():  # the slowest rank sets the pace
            run.stage_seconds[name] = max(run.stage_seconds.get(name, 0.0), value)
    return False


def bands_from_records(slab, spec, scene, recs: list, *, weights: bool):
    """The :class:`Bands` of one slab from its per-k cached records (in k order), through
    :meth:`Bands.from_records` like every other path solve."""
    from ..solvers import Bands, Modes
    from ..solvers._batch import KRecord
    from ..units import KHZ

    window_hz = None if scene.window_khz is None else tuple(KHZ * x for x in scene.window_khz)
    krecords = [KRecord(index=i, modes=Modes(frequencies_hz=r["frequencies_hz"], vectors=None,
                                             residuals=r["residuals"] if weights else None,
                                             certified_count=int(r["certified_count"]), backend=scene.backend,
                                             k_pi_over_a=np.asarray(k, dtype=float), window_hz=window_hz, info={}),
                        weight_top=r["weight_top"] if weights else None,
                        weight_bottom=r["weight_bottom"] if weights else None)
                for i, (k, r) in enumerate(zip(scene.k_pi_over_a, recs))]
    return Bands.from_records(slab, krecords, surface_layers=scene.surface_layers, path=scene.k_path,
                              window_hz=window_hz, backend=scene.backend)


def _stage_collect(run: _Run) -> None:
    """Per slab: Bands (with the classification, when asked), sides and surface counts; the mode sets."""
    from ..solvers import Modes
    from ..units import KHZ

    scene, ctx, plan = run.scene, run.ctx, run.plan
    if plan["path_solve"]:
        for label, spec in zip(run.slabs, scene.slabs):
            recs = [run.records[("path", label, i)] for i in range(len(scene.k_pi_over_a))]
            b = bands_from_records(run.slabs[label], spec, scene, recs, weights=plan["weights"])
            if plan["classify"]:
                extra = {name: np.concatenate([r[name] for r in recs])
                         for name in ("mode_class", "side", "in_gap", "zak_phase_pi", "decay_length_layers")}
                extra["class"] = extra.pop("mode_class")
                b = replace(b, extra=extra)
                ctx.sides[label] = extra["side"]
                run.counts[label] = {f"{c} {side}": int(np.sum((extra["class"] == c) & (extra["side"] == side)))
                                     for c in ("topological", "trivial") for side in ("top", "bottom")}
            elif plan["weights"]:
                side = _sides(b.weight_top, b.weight_bottom, scene.surface_threshold)
                ctx.sides[label] = side
                run.counts[label] = {s: int(np.sum(side == s)) for s in ("top", "bottom", "both")}
            ctx.bands[label] = b
            run.found[label] = len(b.frequencies_hz)
    if plan["modes"]:
        window_hz = tuple(KHZ * x for x in scene.modes.window_khz)
        for label in run.slabs:
            rec = dict(run.records[("modes", label, 0)])
            total = rec["weight_top"] + rec["weight_bottom"]
            rec["selected"] = (total >= scene.surface_threshold if scene.modes.select == "surface"
                               else np.ones(len(total), bool))
            ctx.mode_records[label] = rec
            ctx.mode_sets[label] = Modes(frequencies_hz=rec["frequencies_hz"], vectors=rec["vectors"],
                                         residuals=rec["residuals"], certified_count=int(rec["certified_count"]),
                                         backend=scene.backend,
                                         k_pi_over_a=np.asarray(scene.modes.k_pi_over_a, dtype=float),
                                         window_hz=window_hz, info={})


def _stage_spectral(run: _Run) -> None:
    """Spectral function of the semi-infinite surface (no slab solve)."""
    if not run.plan["spectral"]:
        return
    from ._stages import spectral_map

    with _timed(run, "spectral"), run.bar("spectral", 1) as bar:
        run.ctx.spectral = spectral_map(run.scene, run.scene.outputs["spectral_map"])
        bar.advance()


def _stage_sweep(run: _Run) -> None:
    """Design sweep ([sweep] scenes: bulk projection and surface poles per design, no slab)."""
    if run.scene.sweep is None:
        return
    from ._sweep_scene import compute_sweep

    ctx = run.ctx
    ctx.sweep, run.stage_seconds["sweep"] = compute_sweep(run.scene.sweep, run.cache_root, run.progress)
    ctx.response_summary.append(
        f"sweep: {len(ctx.sweep.points)} designs, {ctx.sweep.evaluated} computed, {ctx.sweep.loaded} "
        f"from the cache, gap above band {ctx.sweep.bands_below}")


def _stage_response(run: _Run) -> None:
    """Driven response of a ribbon to the phased source (no eigen-solve)."""
    if "response" not in run.scene.outputs:
        return
    from ._stages import driven_responses

    with _timed(run, "response"), run.bar("response", 1) as bar:
        run.ctx.responses = driven_responses(run.scene, run.slabs, run.scene.outputs["response"])
        bar.advance()


def _stage_nodal(run: _Run) -> None:
    """Nodal rings of the bulk (bulk scenes)."""
    if "nodal_lines" not in run.scene.outputs:
        return
    from ..analysis.nodal import find_nodal_rings

    o = run.scene.outputs["nodal_lines"]
    with _timed(run, "nodal"), run.bar("nodal", 1) as bar:
        run.ctx.nodal = find_nodal_rings(run.scene.model, tuple(o["window_khz"]), full_zone=o["full_zone"])
        bar.advance()
    run.found["nodal rings"] = len(run.ctx.nodal.rings)


def _stage_bulk(run: _Run) -> None:
    """Bulk bands of a bulk scene."""
    scene = run.scene
    if not (scene.is_bulk and any(name in scene.outputs for name in ("band_plot", "result"))):
        return
    from ..assembly import bulk_modes

    with _timed(run, "bulk"), run.bar("bulk", 1) as bar:
        run.ctx.bulk_frequencies_hz = bulk_modes(scene.model, scene.bulk_path.k_pi_over_a)
        bar.advance()


def _stage_write(run: _Run) -> list:
    """Every output into the staging folder (taken over from the previous run where unchanged), the
    manifest of their keys, then the swap into place; the files written."""
    from . import _reuse

    staging, per_output = run.staging, {}
    # Written straight into the staging folder, which is swapped in whole (even inside a command's output set).
    with _timed(run, "write"), run.bar("write", len(run.full_scene.outputs)) as bar, direct_writes():
        for name, options in run.full_scene.outputs.items():
            try:
                if name in run.reused:
                    per_output[name] = _reuse.adopt(staging.final, staging.folder, run.reused[name])
                else:
                    per_output[name] = WRITERS[name](run.ctx, options, staging.folder)
            except OSError as exc:  # a full disk: name the output file, not its staging copy
                raise write_error(staging, exc) from exc
            bar.advance()
        _commit(staging, scene_identity(run.full_scene))
        if run.keys:  # after the swap: a manifest never names a folder that did not come into place
            _reuse.write_manifest(_reuse.manifest_path(run.cache_root, staging.final), staging.final,
                                  staging.final, run.keys,
                                  {name: [staging.final / Path(f).relative_to(staging.folder) for f in files]
                                   for name, files in per_output.items()})
    if run.reused:
        names = [name for name in run.full_scene.outputs if name in run.reused]
        run.ctx.response_summary.append(f"unchanged since the last run, not remade: {', '.join(names)}")
    return [staging.final / Path(f).relative_to(staging.folder) for files in per_output.values() for f in files]


#: The stages after the solve, in order; each reads and fills the run's context.
_AFTER_SOLVE = (_stage_collect, _stage_spectral, _stage_sweep, _stage_response, _stage_nodal, _stage_bulk)


def run_scene(scene, output_dir=None, *, overwrite: bool = False, progress: bool = False,
              cache_dir=_USE_DEFAULT, on_k_point=None) -> RunResult | None:
    """Compute exactly what the outputs of ``scene`` need and write them.

    Parameters
    ----------
    scene : Scene
        From :func:`load_scene` (already validated).
    output_dir : path, optional
        Default :func:`default_output_dir`.  Must not exist, be empty or hold
        this scene's own earlier outputs (which are replaced) unless
        ``overwrite``; checked before any work.  Locked while the run writes it:
        a second run into it raises :class:`slabmodes.errors.OutputBusyError`.
    overwrite : bool
        Replace an output folder another scene run wrote (only once the new one is complete).
    progress : bool
        Progress on stderr: a bar per stage on a terminal, one status line per stage otherwise.
    cache_dir : path or None
        Per-k-point cache; default :func:`default_cache_dir`; None disables it.
    on_k_point : callable, optional
        ``on_k_point(slab_label, k_index)`` after each (slab, k∥) is solved and cached.

    Returns
    -------
    RunResult, or None on MPI ranks other than 0.
    """
    comm = _world()
    rank, size = (0, 1) if comm is None else (comm.Get_rank(), comm.Get_size())
    cache_root = default_cache_dir() if cache_dir is _USE_DEFAULT else (None if cache_dir is None else Path(cache_dir))
    run = _Run(scene, needs(scene), comm, rank, size, progress, cache_root, on_k_point)
    try:
        _stage_prepare(run, output_dir, overwrite)
        _stage_reuse(run)
        error = None
        try:
            _stage_load_cached(run)
            _stage_projection(run)
            _stage_solve(run)
        except BaseException as exc:  # noqa: BLE001 - re-raised on every rank by _agree
            error = exc
        _agree(comm, error)
        if _stage_gather(run):
            return None
        for stage in _AFTER_SOLVE:
            stage(run)
        files = _stage_write(run)
    except BaseException:
        if run.staging is not None:
            _abort(run.staging)
        raise
    return RunResult(output_dir=run.staging.final, files=files, stage_seconds=run.stage_seconds, solved=run.solved,
                     cached=run.cached, bands=run.ctx.bands, surface_counts=run.counts, modes_found=run.found,
                     bulk_frequencies_hz=run.ctx.bulk_frequencies_hz, notes=run.ctx.response_summary)

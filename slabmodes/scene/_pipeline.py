"""Running a validated scene: a lazy pipeline of stages, the cache, MPI, atomic outputs (private).

Stages, each timed and with its own progress bar:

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

import importlib
import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._finite import check_finite
from ..solvers._mpienv import agree as _agree, world_communicator
from ._cache import KPointCache, ObjectCache, default_cache_dir, slab_key
from ._output import abort, commit, prepare_output, scene_identity, write_error
from ._progress import Progress
from ._stages import WRITERS, needs

__all__ = ["run_scene", "RunResult", "default_output_dir"]

_USE_DEFAULT = object()


def default_output_dir(scene) -> Path:
    """``./slabmodes-output/<scene name>``."""
    return Path("slabmodes-output") / scene.name


# ----------------------------------------------------------------------------- MPI
def _world():
    """COMM_WORLD when launched by mpiexec with more than one rank, else None (slabmodes.solvers._mpienv)."""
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


def _batch_solver():
    """``iter_solve`` of the solvers (reused solver objects and batched certified counts), or None.

    Looked up at call time, so tests can count solver calls by patching
    ``slabmodes.solvers._interface.solve``, which every path goes through.
    """
    solvers = importlib.import_module("slabmodes.solvers")
    if hasattr(solvers, "iter_solve"):
        return solvers.iter_solve
    try:
        return importlib.import_module("slabmodes.solvers._batch").iter_solve
    except (ImportError, AttributeError):
        return None


def _solve_many(fslab, k_points, indices, window_khz, backend: str, vectors: bool):
    """Yield ``(index, Modes)`` for the k-points ``indices``, one at a time, in order."""
    batch = _batch_solver()
    if batch is not None:
        for i, modes, _ in batch(fslab, k_points, window_khz, vectors=vectors, backend=backend, indices=indices):
            yield i, modes
        return
    solve = importlib.import_module("slabmodes.solvers._interface").solve
    for i in indices:
        yield int(i), solve(fslab, k_points[i], window_khz, vectors=vectors, backend=backend)


def scene_model(fslab) -> str:
    """The model parameters of a slab, for error messages."""
    return ", ".join(f"{key}={value:g}" for key, value in fslab.description.model.to_dict().items())


def _reduce(fslab, k, modes, weights_layers: int | None, keep_vectors: bool, classify=None) -> dict:
    """Reduce the modes at one k∥ at once to what the outputs read (vectors only if kept).

    ``classify`` is ``(thresholds, projected, zak)`` at this k∥ when the modes are to be
    classified (bulk / trivial / topological, slabmodes.analysis.classify_modes).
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
        rec.update(mode_class=np.asarray(c.mode_class, dtype="U11"), side=np.asarray(c.side, dtype="U6"),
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
        Progress bars on stderr (drawn only when stderr is a terminal).
    cache_dir : path or None
        Per-k-point cache; default :func:`default_cache_dir`; None disables it.
    on_k_point : callable, optional
        ``on_k_point(slab_label, k_index)`` after each (slab, k∥) is solved and cached.

    Returns
    -------
    RunResult, or None on MPI ranks other than 0.
    """
    from ..assembly import Slab, bulk_modes
    from ..solvers import Bands, Modes

    comm = _world()
    rank, size = (0, 1) if comm is None else (comm.Get_rank(), comm.Get_size())
    stage_seconds: dict = {}
    plan = needs(scene)
    cache_root = default_cache_dir() if cache_dir is _USE_DEFAULT else (None if cache_dir is None else Path(cache_dir))

    t0 = time.perf_counter()
    staging, error = None, None
    if rank == 0:
        try:
            staging = _prepare_output(Path(output_dir) if output_dir is not None else default_output_dir(scene),
                                      overwrite, owner=scene_identity(scene))
        except Exception as exc:  # noqa: BLE001 - raised on every rank by _agree
            error = exc
    _agree(comm, error)
    try:
        slabs = {s.label: Slab(s.layers, top=s.top, bottom=s.bottom, model=scene.model).finalized()
                 for s in scene.slabs}
        ctx = _Context(scene, slabs=slabs)
        stage_seconds["prepare"] = time.perf_counter() - t0

        # ---- which (slab, k∥) records the outputs read; each task is one k∥ for every slab
        solved = cached = 0
        weights_layers = scene.surface_layers if plan["weights"] else None
        th = thresholds_of(scene) if plan["classify"] else None
        th_key = None if th is None else _thresholds_key(th)
        tasks = []
        if plan["path_solve"]:
            tasks += [("path", i) for i in range(len(scene.k_pi_over_a))]
        if plan["modes"]:
            tasks += [("modes", 0)]
        mine = tasks[rank::size]
        caches = {}
        for label, spec in zip(slabs, scene.slabs):
            caches[("path", label)] = KPointCache(cache_root, slab_key(scene.model.to_dict(), spec.layers, spec.top,
                                                                      spec.bottom, scene.window_khz, scene.backend))
            if scene.modes is not None:
                caches[("modes", label)] = KPointCache(cache_root, slab_key(
                    scene.model.to_dict(), spec.layers, spec.top, spec.bottom, scene.modes.window_khz, scene.backend))

        def task_k(kind, i):
            return scene.k_pi_over_a[i] if kind == "path" else np.asarray(scene.modes.k_pi_over_a, dtype=float)

        def wanted(kind):
            """(surface_layers of the weights or None, keep vectors, thresholds key or None)."""
            return ((weights_layers, False, th_key) if kind == "path" else (scene.surface_layers, True, None))

        records, missing = {}, []
        error = None
        try:
            for kind, i in mine:
                layers, keep, classified = wanted(kind)
                for label in slabs:
                    rec = caches[(kind, label)].load(task_k(kind, i), weights=layers, vectors=keep,
                                                     classified=classified)
                    if rec is None:
                        missing.append((kind, label, i))
                    else:
                        records[(kind, label, i)] = rec
                        cached += 1

            # ---- projection: bulk bands over k_z and Zak phases, once per k∥ shared by every slab,
            # only where modes are classified and not cached
            projection = {}
            if th is not None:
                from ..analysis import projected_bands, zak_phases

                todo = sorted({i for kind, _, i in missing if kind == "path"})
                store = ObjectCache(cache_root, "projected_bands+zak_phases", scene.model.to_dict())
                t0 = time.perf_counter()
                with Progress("projection", len(todo), progress and rank == 0) as bar:
                    for i in todo:
                        k = scene.k_pi_over_a[i]
                        pair = store.load(k)
                        if pair is None:
                            pair = (projected_bands(scene.model, k), zak_phases(scene.model, k))
                            try:
                                store.store(k, pair)
                            except OSError:
                                store.folder = None
                        projection[i] = (th, *pair)
                        bar.advance()
                if todo:
                    stage_seconds["projection"] = time.perf_counter() - t0

            # ---- solve what the cache did not hold
            t0 = time.perf_counter()
            groups: dict = {}
            for kind, label, i in missing:  # one batch per (slab, kind): the solver objects are reused
                groups.setdefault((kind, label), []).append(i)
            with _thread_limit(scene, size), Progress("solve", len(missing), progress and rank == 0) as bar:
                for (kind, label), indices in groups.items():
                    layers, keep, _ = wanted(kind)
                    window = scene.window_khz if kind == "path" else scene.modes.window_khz
                    k_points = scene.k_pi_over_a if kind == "path" else np.atleast_2d(task_k(kind, 0))
                    classify = th is not None and kind == "path"
                    for i, modes in _solve_many(slabs[label], k_points, indices, window, scene.backend,
                                                _wants_vectors(layers, keep, th if classify else None)):
                        rec = _reduce(slabs[label], task_k(kind, i), modes, layers, keep,
                                      classify=projection.get(i) if classify else None)
                        cache = caches[(kind, label)]
                        try:
                            cache.store(task_k(kind, i), rec)
                        except OSError:
                            cache.folder = None  # an unwritable cache only costs the resume
                        records[(kind, label, i)] = rec
                        solved += 1
                        bar.advance()
                        if on_k_point is not None and kind == "path":
                            on_k_point(label, i)
            if missing:
                stage_seconds["solve"] = time.perf_counter() - t0
        except BaseException as exc:  # noqa: BLE001 - re-raised on every rank by _agree
            error = exc
        _agree(comm, error)
        if comm is not None:
            gathered = comm.gather((records, solved, cached, stage_seconds), root=0)
            if rank != 0:
                return None
            records, solved, cached = {}, 0, 0
            for r, n_solved, n_cached, seconds in gathered:
                records.update(r)
                solved += n_solved
                cached += n_cached
                for name, value in seconds.items():  # the slowest rank sets the pace
                    stage_seconds[name] = max(stage_seconds.get(name, 0.0), value)

        # ---- collect per slab
        counts, found = {}, {}
        if plan["path_solve"]:
            for label, spec in zip(slabs, scene.slabs):
                recs = [records[("path", label, i)] for i in range(len(scene.k_pi_over_a))]
                k_index = np.concatenate([np.full(len(r["frequencies_hz"]), i) for i, r in enumerate(recs)]).astype(np.int64)
                w = plan["weights"]
                b = Bands(k_pi_over_a=np.asarray(scene.k_pi_over_a, dtype=float), k_index=k_index,
                          frequencies_hz=np.concatenate([r["frequencies_hz"] for r in recs]),
                          certified_counts=np.array([r["certified_count"] for r in recs], dtype=np.int64),
                          residuals=np.concatenate([r["residuals"] for r in recs]) if w else None,
                          weight_top=np.concatenate([r["weight_top"] for r in recs]) if w else None,
                          weight_bottom=np.concatenate([r["weight_bottom"] for r in recs]) if w else None,
                          layers=spec.layers, top=spec.top, bottom=spec.bottom, model=scene.model.to_dict(),
                          window_hz=None if scene.window_khz is None else tuple(1e3 * x for x in scene.window_khz),
                          backend=scene.backend, surface_layers=scene.surface_layers, path=scene.k_path)
                if plan["classify"]:
                    extra = {name: np.concatenate([r[name] for r in recs])
                             for name in ("mode_class", "side", "in_gap", "zak_phase_pi", "decay_length_layers")}
                    extra["class"] = extra.pop("mode_class")
                    b = replace(b, extra=extra)
                    ctx.sides[label] = extra["side"]
                    counts[label] = {f"{c} {side}": int(np.sum((extra["class"] == c) & (extra["side"] == side)))
                                     for c in ("topological", "trivial") for side in ("top", "bottom")}
                elif w:
                    side = _sides(b.weight_top, b.weight_bottom, scene.surface_threshold)
                    ctx.sides[label] = side
                    counts[label] = {s: int(np.sum(side == s)) for s in ("top", "bottom", "both")}
                ctx.bands[label] = b
                found[label] = len(b.frequencies_hz)
        if plan["modes"]:
            for label in slabs:
                rec = dict(records[("modes", label, 0)])
                total = rec["weight_top"] + rec["weight_bottom"]
                rec["selected"] = (total >= scene.surface_threshold if scene.modes.select == "surface"
                                   else np.ones(len(total), bool))
                ctx.mode_records[label] = rec
                window_hz = tuple(1e3 * x for x in scene.modes.window_khz)
                ctx.mode_sets[label] = Modes(frequencies_hz=rec["frequencies_hz"], vectors=rec["vectors"],
                                             residuals=rec["residuals"], certified_count=int(rec["certified_count"]),
                                             backend=scene.backend,
                                             k_pi_over_a=np.asarray(scene.modes.k_pi_over_a, dtype=float),
                                             window_hz=window_hz, info={})

        # ---- spectral function of the semi-infinite surface (no slab solve)
        if plan["spectral"]:
            from ._stages import spectral_map

            t0 = time.perf_counter()
            with Progress("spectral", 1, progress) as bar:
                ctx.spectral = spectral_map(scene, scene.outputs["spectral_map"])
                bar.advance()
            stage_seconds["spectral"] = time.perf_counter() - t0

        # ---- design sweep ([sweep] scenes: bulk projection and surface poles per design, no slab)
        if scene.sweep is not None:
            from ._sweep_scene import compute_sweep

            ctx.sweep, stage_seconds["sweep"] = compute_sweep(scene.sweep, cache_root, progress)
            ctx.response_summary.append(
                f"sweep: {len(ctx.sweep.points)} designs, {ctx.sweep.evaluated} computed, {ctx.sweep.loaded} "
                f"from the cache, gap above band {ctx.sweep.bands_below}")

        # ---- driven response of a ribbon to the phased source (no eigen-solve)
        if "response" in scene.outputs:
            from ._stages import driven_responses

            t0 = time.perf_counter()
            with Progress("response", 1, progress) as bar:
                ctx.responses = driven_responses(scene, slabs, scene.outputs["response"])
                bar.advance()
            stage_seconds["response"] = time.perf_counter() - t0

        # ---- nodal rings of the bulk (bulk scenes)
        if "nodal_lines" in scene.outputs:
            from ..analysis.nodal import find_nodal_rings

            o = scene.outputs["nodal_lines"]
            t0 = time.perf_counter()
            with Progress("nodal", 1, progress) as bar:
                ctx.nodal = find_nodal_rings(scene.model, tuple(o["window_khz"]), full_zone=o["full_zone"])
                bar.advance()
            stage_seconds["nodal"] = time.perf_counter() - t0
            found["nodal rings"] = len(ctx.nodal.rings)

        # ---- bulk scene
        if scene.is_bulk and any(name in scene.outputs for name in ("band_plot", "result")):
            t0 = time.perf_counter()
            with Progress("bulk", 1, progress) as bar:
                ctx.bulk_frequencies_hz = bulk_modes(scene.model, scene.bulk_path.k_pi_over_a)
                bar.advance()
            stage_seconds["bulk"] = time.perf_counter() - t0

        # ---- write
        t0 = time.perf_counter()
        files = []
        with Progress("write", len(scene.outputs), progress) as bar:
            for name, options in scene.outputs.items():
                try:
                    files += WRITERS[name](ctx, options, staging.folder)
                except OSError as exc:  # a full disk: name the output file, not its staging copy
                    raise write_error(staging, exc) from exc
                bar.advance()
        _commit(staging, scene_identity(scene))
        stage_seconds["write"] = time.perf_counter() - t0
    except BaseException:
        if staging is not None:
            _abort(staging)
        raise
    files = [staging.final / Path(f).relative_to(staging.folder) for f in files]
    return RunResult(output_dir=staging.final, files=files, stage_seconds=stage_seconds, solved=solved,
                     cached=cached, bands=ctx.bands, surface_counts=counts, modes_found=found,
                     bulk_frequencies_hz=ctx.bulk_frequencies_hz, notes=ctx.response_summary)

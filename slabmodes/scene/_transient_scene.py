"""The ``transient`` output of slab scenes: the paper's Fig. 2 by its own method (private).

A ribbon of each scene slab (its layers and terminations, ``columns`` sites along x, periodic
along y at k_y = 0) is driven from rest by a line of beads along y at the ante-penultimate layer
(``source_depth_layers`` below the top) with a broadband pulse (or a burst); the top layer's line
along x is recorded and Fourier-transformed in space and time (slabmodes.transient).  Written: the
result file (kind Transient, ``slabmodes plot`` draws it), the band diagram with the slab's eigen
bands and the projected bulk overlaid, and optionally a tone burst launched with a phase profile
``k_x`` as snapshots (``burst_frequency_khz``): a ParaView series (``vtk``) and a PNG sequence of u_z.  Its keys are ``OUTPUT_KEYS["transient"]`` of :mod:`._schema`.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["TRANSIENT_WRITERS"]

#: Layers below the top drawn in the burst's PNG frames: the surface states of the gap decay within a
#: few layers (docs/model.md §8), so the whole depth of a 60-layer slab would shrink them to a line.
PNG_TOP_LAYERS = 16



def _runs(ctx, options):
    from ..transient import Damping, LineSource, TimeProfile, ribbon_sample, simulate

    from ..errors import SceneError

    scene = ctx.scene
    for spec in scene.slabs:
        if spec.surface != "001":
            raise SceneError(f"{scene.source}: outputs.transient: the ribbon of a slab is built for the (001) surface "
                             f"only, got surface = {spec.surface!r}")
        sample = ribbon_sample(spec.layers, options["columns"], top=spec.top, bottom=spec.bottom, model=scene.model)
        layer = max(spec.layers - 1 - options["source_depth_layers"], 0)
        f = options["frequency_khz"] * 1e3
        profile = (TimeProfile("pulse", f, bandwidth_hz=options["bandwidth_khz"] * 1e3) if options["profile"] == "pulse"
                   else TimeProfile("burst", f, cycles=options["cycles"]))
        source = LineSource(profile, k_x_pi_over_a=options["k_x_pi_over_a"], layer=layer,
                            aperture_columns=options["aperture_columns"], components=tuple(options["components"]))
        damping = None
        if options["margin_columns"]:
            from ..response import AbsorbingMargins

            damping = Damping(margins=AbsorbingMargins(columns=options["margin_columns"], loss=options["margin_loss"]),
                              margin_frequency_hz=max(f, 1.0))
        result = simulate(sample, source, options["duration_ms"] * 1e-3, damping=damping,
                          fft_component=options["component"])
        burst = None
        if options["burst_frequency_khz"] is not None:
            b = LineSource(TimeProfile("burst", options["burst_frequency_khz"] * 1e3, cycles=options["burst_cycles"]),
                           k_x_pi_over_a=options["burst_k_x_pi_over_a"], layer=layer,
                           aperture_columns=options["burst_aperture_columns"], center_column=options["columns"] // 4,
                           components=tuple(options["components"]))
            burst = simulate(sample, b, options["burst_duration_ms"] * 1e-3, snapshots=options["snapshots"],
                             fft_component=options["component"])
        yield spec, sample, result, burst


def write_transient(ctx, options: dict, folder: Path) -> list[Path]:
    from ..io import save_result
    from ..plots import bandplot
    from ..transient import dispersion_figure, write_png_frames, write_series
    from ._names import _slug, per_slab_names

    labels = [s.label for s in ctx.scene.slabs]
    data_names = per_slab_names(options["data"], labels)
    figure_names = per_slab_names(options["file"], labels)
    written = []
    for i, (spec, sample, result, burst) in enumerate(_runs(ctx, options)):
        written.append(save_result(folder / data_names[i], result))
        title = (f"{spec.label + ': ' if spec.label else ''}{spec.layers} layers, top {spec.top}, bottom {spec.bottom}: "
                 f"space-time FFT of {result.dispersion_component} on the top line")
        fig = dispersion_figure(result, ylim_khz=options["ylim_khz"], title=title)
        written.append(bandplot.write(folder / figure_names[i], fig))
        t = result.timing
        ctx.response_summary.append(
            f"{spec.label or 'slab'}: {sample.n_dof} DOF, {result.steps} steps of {result.dt_s * 1e6:.3g} us in "
            f"{t['seconds']:.1f} s ({t['steps_per_s']:.0f} steps/s), energy drift {result.energy_drift:.1e}")
        if burst is not None:
            prefix = f"{_slug(spec.label)}-" if len(labels) > 1 else ""
            if options["vtk"]:
                written.append(write_series(folder / f"{prefix}burst.pvd", burst, sample))
            written += write_png_frames(folder / f"{prefix}burst-png", burst, sample, top_layers=PNG_TOP_LAYERS)
            written.append(save_result(folder / f"{prefix}burst.npz", burst))
    return written


TRANSIENT_WRITERS = {"transient": write_transient}

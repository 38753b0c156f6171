"""The paper's four Fig. 4 cases, with frequencies chosen from this model's slab modes.

free top at the topological frequency (~141 kHz) and at the trivial one (~72 kHz),
fixed top at both.  The frequencies come from :func:`slabmodes.solvers.solve` on
``Slab(N, top=..., bottom=...)`` at ``k∥ = (k_x, 0)``: the mode with the largest
top-surface weight inside the topological window (or the trivial window).  Under a
fixed top no mode of the topological window is a bound surface state (largest top
weight about 0.14 at 145.54 kHz for 40 layers, just above the 145.48 kHz gap edge):
that most surface-weighted continuum mode is driven, and the paper's 145 kHz can be
driven with an explicit frequency.  For the
fixed top at the trivial frequency the paper's 72 kHz is kept (there is no trivial
state to pick), and the strongest top weight found near it is reported.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..assembly import Slab
from ..solvers import solve

__all__ = ["CASES", "CaseChoice", "top_surface_weights", "choose_case_frequency", "paper_cases", "summarize",
           "drive_cases"]

#: name -> (top termination, which state)
CASES = {"free-topological": ("free", "topological"), "free-trivial": ("free", "trivial"),
         "fixed-topological": ("fixed", "topological"), "fixed-trivial": ("fixed", "trivial")}
TOPOLOGICAL_WINDOW_KHZ = (136.0, 150.0)
TRIVIAL_WINDOW_KHZ = (60.0, 80.0)
TRIVIAL_PAPER_KHZ = 72.0
#: The paper's frequency for the fixed termination (docs/model.md §12).
FIXED_PAPER_KHZ = 145.0


@dataclass(frozen=True)
class CaseChoice:
    """A driving frequency picked from slab modes, with the evidence.

    Attributes
    ----------
    name : str
    top : str
    frequency_hz : float
    slab_top_weight : float
        Top-surface weight (energy share in the top ``surface_layers`` layers) of the chosen slab mode;
        for "fixed-trivial" the largest top weight of any slab mode in the trivial window.
    candidates_khz, candidates_top_weight : list of float
        Slab modes in the window with top weight > 0.5.
    reason : str
    """

    name: str
    top: str
    frequency_hz: float
    slab_top_weight: float
    candidates_khz: list
    candidates_top_weight: list
    reason: str


def top_surface_weights(slab, modes, surface_layers: int = 4, cluster_rel_tol: float = 1e-7) -> np.ndarray:
    """Top weights made basis-independent inside near-degenerate clusters (docs/model.md §10.4).

    Top/bottom pairs of a symmetric slab mix arbitrarily; inside each cluster of frequencies closer
    than ``cluster_rel_tol`` the top projector is diagonalised and its eigenvalues are returned.
    """
    q = modes.vectors
    f = modes.frequencies_hz
    top_dofs = slab.dof_layer >= slab.n_layers - surface_layers
    mq = slab.mass_diagonal[:, None] * q
    weights = np.empty(len(f))
    start = 0
    while start < len(f):  # loop over clusters of a few modes, not over beads
        stop = start + 1
        while stop < len(f) and abs(f[stop] - f[start]) <= cluster_rel_tol * abs(f[start]):
            stop += 1
        block = q[top_dofs, start:stop].conj().T @ mq[top_dofs, start:stop]
        norm = (q[:, start:stop].conj() * mq[:, start:stop]).sum(axis=0).real
        block = block / np.sqrt(np.outer(norm, norm))
        weights[start:stop] = np.sort(np.linalg.eigvalsh(0.5 * (block + block.conj().T)))[::-1]
        start = stop
    return weights


def choose_case_frequency(name: str, layers: int = 40, bottom: str = "free", k_x_pi_over_a: float = 1.9,
                          model=None, surface_layers: int = 4) -> CaseChoice:
    """The driving frequency of one of :data:`CASES` from the slab's modes at ``(k_x, 0)``.

    ``bottom`` is the ribbon's bottom termination; it is recorded but the frequency is taken from a
    slab with a bottom different from the top (see the comment in the code).
    """
    from .._validate import choice

    choice("case", name, tuple(CASES))
    top, state = CASES[name]
    kwargs = {} if model is None else {"model": model}
    # The top state's frequency converges like exp(-N/xi) whatever the bottom is, but a bottom equal
    # to the top pairs and mixes the two surfaces' states in thin slabs; pick the frequency on a slab
    # whose bottom is different from its top (fixed under a free top, free under the others).
    choice_bottom = "fixed" if top != "fixed" else "free"
    slab = Slab(layers, top=top, bottom=choice_bottom, **kwargs).finalized()
    window = TOPOLOGICAL_WINDOW_KHZ if state == "topological" else TRIVIAL_WINDOW_KHZ
    modes = solve(slab, (k_x_pi_over_a, 0.0), window, vectors=True)
    weights = top_surface_weights(slab, modes, surface_layers)
    f_khz = modes.frequencies_khz
    surface = weights > 0.5
    cand_f, cand_w = f_khz[surface].tolist(), weights[surface].tolist()
    if state == "topological":
        best = int(np.argmax(weights))
        if not surface.any():
            # No bound top-surface state in the window (the fixed top pushes it into the continuum):
            # drive at the most surface-weighted slab mode, the continuum resonance, and say so.
            return CaseChoice(name, top, float(modes.frequencies_hz[best]), float(weights[best]), cand_f, cand_w,
                              f"no slab mode in {window} kHz has top weight > 0.5 at k_x = {k_x_pi_over_a:g} pi/a; "
                              f"driven at the most top-weighted one ({weights[best]:.3f} at {f_khz[best]:.3f} kHz, "
                              f"a resonance of the bulk continuum; the paper says {FIXED_PAPER_KHZ} kHz)")
        return CaseChoice(name, top, float(modes.frequencies_hz[best]), float(weights[best]), cand_f, cand_w,
                          f"slab mode with the largest top weight in {window} kHz at k_x = {k_x_pi_over_a:g} pi/a")
    if top == "free":
        # The trivial state the paper drives at 72 kHz: the surface mode closest to it.
        if not surface.any():
            best = int(np.argmax(weights))
        else:
            idx = np.flatnonzero(surface)
            best = int(idx[np.argmin(abs(f_khz[idx] - TRIVIAL_PAPER_KHZ))])
        return CaseChoice(name, top, float(modes.frequencies_hz[best]), float(weights[best]), cand_f, cand_w,
                          f"top-surface mode closest to {TRIVIAL_PAPER_KHZ} kHz")
    return CaseChoice(name, top, TRIVIAL_PAPER_KHZ * 1e3, float(weights.max()) if len(weights) else 0.0, cand_f,
                      cand_w, f"the paper's {TRIVIAL_PAPER_KHZ} kHz; largest top weight of a slab mode in {window} "
                          f"kHz is {weights.max():.3f}")


def _what_is_driven(pick: CaseChoice, state: str) -> str:
    """What the driving frequency of a case is, in the words of the summary (a title must not say
    "topological" where no such state exists)."""
    if pick.slab_top_weight > 0.5:
        return f"a {state} surface state"
    if state == "topological":
        return "no surface state here; a resonance of the bulk continuum is driven"
    return "no surface state at this frequency"


def paper_cases(layers: int = 40, bottom: str = "free", k_x_pi_over_a: float = 1.9, model=None,
                names=tuple(CASES)) -> list[CaseChoice]:
    """The :class:`CaseChoice` of each named case (default all four)."""
    return [choose_case_frequency(n, layers, bottom, k_x_pi_over_a, model) for n in names]


def summarize(response, surface_layers: int = 4) -> dict:
    """Numbers of one driven response, JSON-ready: frequency, residual, timings, depth, surface share."""
    from .depth import penetration_depth, source_confinement, surface_fraction

    a = response.ribbon.model.lattice_constant
    depth = penetration_depth(response)
    return {
        "frequency_khz": response.frequency_khz,
        "top": response.ribbon.top, "bottom": response.ribbon.bottom,
        "layers": response.ribbon.n_layers, "columns": response.ribbon.n_columns,
        "k_x_pi_over_a": response.source.k_x_pi_over_a, "k_y_pi_over_a": response.k_y_pi_over_a,
        "source_layer": response.source.driven_layer(response.ribbon),
        "source_components": list(response.source.components),
        "margin_columns": response.margins.columns, "margin_loss": response.margins.loss,
        "relative_residual": response.residual,
        "surface_fraction_top": surface_fraction(response, surface_layers),
        "source_confinement": source_confinement(response),
        "decay_length_a": depth.decay_length_m / a if np.isfinite(depth.decay_length_m) else None,
        "centroid_depth_a": depth.centroid_depth_m / a,
        "n_dof": response.ribbon.n_dof,
        "factor_seconds": response.info.get("factor_seconds"),
        "solve_seconds": response.info.get("solve_seconds"),
        "assembly_seconds": response.info.get("assembly_seconds"),
        "factor_megabytes": response.info.get("factor_megabytes"),
        "peak_rss_megabytes": response.info.get("peak_rss_megabytes"),
        "backend": response.info.get("backend"),
    }


def drive_cases(names=tuple(CASES), *, layers: int = 40, columns: int = 400, bottom: str = "free",
                k_x_pi_over_a: float = 1.9, frequency_hz: float | None = None, source=None, margins=None,
                model=None, backend: str = "scipy", output_dir=None) -> list[dict]:
    """Drive each named case (default: the paper's four) and summarise; optionally write PNG + VTU.

    Parameters
    ----------
    names : sequence of str
        Keys of :data:`CASES`.
    frequency_hz : float, optional
        Override the chosen frequency (for a single case).
    source, margins : PhasedSource, AbsorbingMargins, optional
        Defaults: ``PhasedSource(k_x_pi_over_a)`` and ``AbsorbingMargins()``.
    output_dir : path, optional
        Folder (must exist) for ``<case>_field.png`` and ``<case>.vtu``.

    Returns
    -------
    list of dict
        :func:`summarize` of each case plus the :class:`CaseChoice` evidence.
    """
    import os

    from ._damping import AbsorbingMargins
    from ._ribbon import Ribbon
    from ._source import PhasedSource
    from .driven import drive
    from .output import write_field_png, write_field_vtu

    source = PhasedSource(k_x_pi_over_a=k_x_pi_over_a) if source is None else source
    margins = AbsorbingMargins() if margins is None else margins
    kwargs = {} if model is None else {"model": model}
    results = []
    for name in names:
        pick = choose_case_frequency(name, layers, bottom, source.k_x_pi_over_a, model)
        f = pick.frequency_hz if frequency_hz is None else frequency_hz
        ribbon = Ribbon(layers, columns, top=pick.top, bottom=bottom, **kwargs).finalized()
        response = drive(ribbon, f, source, margins, backend=backend)
        row = {"case": name, **summarize(response), "slab_top_weight": pick.slab_top_weight,
               "slab_surface_modes_khz": pick.candidates_khz, "choice": pick.reason}
        if output_dir is not None:
            write_field_png(response, os.path.join(output_dir, f"{name}_field.png"),
                            title=f"the paper's {name} case: top {pick.top}, {response.frequency_khz:.3f} kHz, "
                                  f"k_x = {source.k_x_pi_over_a:g} π/a\n{_what_is_driven(pick, state=CASES[name][1])}")
            write_field_vtu(response, os.path.join(output_dir, f"{name}.vtu"))
        results.append(row)
    return results

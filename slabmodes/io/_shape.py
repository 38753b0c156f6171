"""A slab mode unfolded over a finite in-plane patch, and the narrow solve that finds it (private).

The slab mode at k∥ gives one complex 6-vector per layer; since the slab's
Bloch phases use actual positions (docs/model.md §5), the bead of layer l
at in-plane position r moves as ``q_l exp(i pi k∥.r)`` (r in units of a, k∥ in
pi/a), and copies one lattice vector R apart differ by ``exp(i pi k∥.R)``.  The
patch is ``n_x x n_y`` conventional square cells of side a along x and y, each
holding two beads per layer (at in-plane offsets 0 and (a/2, a/2)): a
rectangular patch, the view one has of the (001) face.  The other cuts use
rectangular cells of their own (docs/model.md §5b), in the surface frame: (110)
a/√2 x a with one bead per layer, (111) a/√2 x a√(3/2) with two.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .._validate import finite_array, integer, real_number
from ..errors import ParameterError
from ..units import KHZ

__all__ = ["ModeShape", "mode_shape", "select_mode", "check_mode_shape", "SUBLATTICE_A", "PATCH_CELLS_A"]

#: In-plane offsets (units of a) of the two beads of a layer inside one conventional square cell.
SUBLATTICE_A = np.array([[0.0, 0.0], [0.5, 0.5]])

#: Rectangular patch cell of each cut: (side along x, side along y) and the bead offsets in it, units of a.
PATCH_CELLS_A = {
    "001": (np.array([1.0, 1.0]), SUBLATTICE_A),
    "110": (np.array([1 / np.sqrt(2.0), 1.0]), np.array([[0.0, 0.0]])),
    "111": (np.array([1 / np.sqrt(2.0), np.sqrt(1.5)]), np.array([[0.0, 0.0], [0.5 / np.sqrt(2.0), 0.5 * np.sqrt(1.5)]])),
}


@dataclass(frozen=True)
class ModeShape:
    """One slab mode on a finite patch of beads: what the VTK writers and the renderer draw.

    Attributes
    ----------
    positions_m : ndarray, shape=(n_beads, 3), float64
        Rest positions of the beads, metres.
    displacement_m : ndarray, shape=(n_beads, 3), complex128
        Complex displacement amplitude of every bead including its Bloch phase, metres
        (the physical field at phase phi is ``Re(u exp(-i phi))``).
    rotation_rad : ndarray, shape=(n_beads, 3), complex128
        Complex rotation amplitude, radians.
    layer : ndarray, shape=(n_beads,), int32
        Layer index (0 = bottom).
    cell : ndarray, shape=(n_beads, 2), int32
        Conventional cell (i, j) of the bead: its position is shifted by ``(i a, j a, 0)`` for (001),
        by ``(i L_x, j L_y, 0)`` with the cut's :data:`PATCH_CELLS_A` sides otherwise.
    kinetic_energy_share : ndarray, shape=(n_beads,), float64
        Fraction of the patch's kinetic energy carried by the bead (sums to 1).
    frequency_hz : float
    k_pi_over_a : ndarray, shape=(2,)
    layers : int
    top, bottom : str
        Terminations.
    model : dict
        :meth:`GranularModel.to_dict`.
    cells : tuple of int
        ``(n_x, n_y)``.
    amplitude_m : float
        Largest bead amplitude ``max(|u|, r_b |w|)`` over the patch, metres.
    info : dict
        Provenance (mode index, backend, residual, solve window).
    surface : str
        The cut; positions, displacements and rotations are in its surface frame (x, y, normal).
    """

    positions_m: NDArray[np.float64]
    displacement_m: NDArray[np.complex128]
    rotation_rad: NDArray[np.complex128]
    layer: NDArray[np.int32]
    cell: NDArray[np.int32]
    kinetic_energy_share: NDArray[np.float64]
    frequency_hz: float
    k_pi_over_a: NDArray[np.float64]
    layers: int
    top: str
    bottom: str
    model: dict
    cells: tuple
    amplitude_m: float
    info: dict = field(default_factory=dict)
    surface: str = "001"

    @property
    def n_beads(self) -> int:
        return len(self.positions_m)

    @property
    def frequency_khz(self) -> float:
        return self.frequency_hz / KHZ

    def at_phase(self, phase_rad: float = 0.0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Real displacement and rotation at phase ``phi = omega t``, shapes=(n_beads, 3).

        The time dependence is ``exp(-i omega t)``: ``Re(u exp(-i phi))``.
        """
        p = np.exp(-1j * real_number("phase", phase_rad))
        return (self.displacement_m * p).real, (self.rotation_rad * p).real


def check_mode_shape(shape) -> None:
    """Raise ParameterError unless ``shape`` is a :class:`ModeShape` (the check of every mode writer)."""
    if not isinstance(shape, ModeShape):
        raise ParameterError(f"shape must be a ModeShape, got {type(shape).__name__}")


def _patch(n_layers: int, cells: tuple[int, int], surface: str = "001"):
    """Layer, cell and in-plane offset (units of a) of every bead of the patch, vectorised."""
    n_x, n_y = cells
    sides, sublattice = PATCH_CELLS_A[surface]
    layer, i, j, s = np.meshgrid(np.arange(n_layers), np.arange(n_x), np.arange(n_y), np.arange(len(sublattice)),
                                 indexing="ij")
    layer, i, j, s = (x.ravel() for x in (layer, i, j, s))
    offset_a = np.column_stack([i, j]).astype(float) * sides + sublattice[s]
    return layer.astype(np.int32), np.column_stack([i, j]).astype(np.int32), offset_a


def mode_shape(slab, modes, index: int = 0, *, cells=(6, 6), amplitude_m: float | None = None) -> ModeShape:
    """Unfold mode ``index`` of ``modes`` over ``n_x x n_y`` conventional cells.

    Parameters
    ----------
    slab : FinalizedSlab
        The slab the modes were solved for.
    modes : Modes
        With vectors (physical gauge).
    index : int
        Which mode of ``modes``.
    cells : (int, int)
        Conventional square cells (side a) along x and y; ``2 n_x n_y N`` beads in all.
    amplitude_m : float, optional
        Scale so that the largest ``max(|u|, r_b |w|)`` over the beads equals this, metres;
        default 0.4 r_b, so that warping by the displacement at scale 1 is visible
        without beads overlapping.

    Returns
    -------
    ModeShape
    """
    if modes.vectors is None:
        raise ParameterError("the modes were solved without vectors; solve again with vectors=True to export a shape")
    index = integer("mode index", index, minimum=0)
    if index >= len(modes):
        raise ParameterError(f"mode index must be < {len(modes)} (modes found), got {index}")
    n_x, n_y = (integer("cells n_x", cells[0], minimum=1), integer("cells n_y", cells[1], minimum=1))
    r_b = slab.model.radius
    amplitude_m = 0.4 * r_b if amplitude_m is None else real_number("amplitude_m", amplitude_m, positive=True)
    k = np.asarray(modes.k_pi_over_a, dtype=float)
    q = np.asarray(modes.vectors[:, index]).reshape(slab.n_layers, 6)

    surface = getattr(getattr(slab, "surface", None), "name", "001")
    layer, cell, offset_a = _patch(slab.n_layers, (n_x, n_y), surface)
    a = slab.model.lattice_constant
    base = slab.bead_positions()[layer]
    positions = base + np.column_stack([offset_a * a, np.zeros(len(layer))])
    # The slab's Bloch phases use actual positions (docs/model.md §5), so the bead at
    # in-plane position r moves as q_l exp(i pi k.r): r includes the layer's own shift.
    bloch = np.exp(1j * np.pi * (positions[:, :2] / a) @ k)
    u = q[layer, :3] * bloch[:, None]
    w = q[layer, 3:] * bloch[:, None]
    scale = amplitude_m / max(np.max(np.linalg.norm(q[:, :3], axis=1)), r_b * np.max(np.linalg.norm(q[:, 3:], axis=1)),
                              np.finfo(float).tiny)
    m = slab.mass_diagonal[:6]
    energy = (m[None, :] * np.abs(q) ** 2).sum(axis=1)[layer]
    info = {"mode_index": index, "backend": modes.backend}
    if modes.residuals is not None:
        info["residual"] = float(modes.residuals[index])
    if modes.window_hz is not None:
        info["window_hz"] = [float(x) for x in modes.window_hz]
    info.update({key: modes.info[key] for key in ("surface_side", "weight_top", "weight_bottom") if key in modes.info})
    d = slab.description
    return ModeShape(positions_m=positions, displacement_m=scale * u, rotation_rad=scale * w, layer=layer, cell=cell,
                     kinetic_energy_share=energy / energy.sum(), frequency_hz=float(modes.frequencies_hz[index]),
                     k_pi_over_a=k.copy(), layers=slab.n_layers, top=d.top, bottom=d.bottom, model=d.model.to_dict(),
                     cells=(n_x, n_y), amplitude_m=amplitude_m, info=info, surface=surface)


def _bracket_by_inertia(slab, k, index: int, *, sections: int = 64, rtol: float = 1e-9):
    """Frequency (kHz) of mode ``index`` and a tiny window around it, by counting, not solving.

    Sylvester's law of inertia gives the number of eigenvalues below any shift from one
    block LDL^T of the 6x6 layer blocks (O(N), vectorised over shifts); multisection with
    ``sections`` shifts per round narrows a Gershgorin bracket around the index-th
    eigenvalue to ``rtol`` relative.
    """
    from ..solvers._inertia import counts_below, from_layer_blocks
    from ..units import omega2_to_hz

    blocks = from_layer_blocks(slab.layer_blocks(np.asarray(k, dtype=float)[None]))
    bound = 1.01 * float(abs(slab.mass_scaled(k)).sum(axis=1).max()) + 1.0  # Gershgorin
    lo, hi, n_below = -bound, bound, 0
    for _ in range(16):
        shifts = np.linspace(lo, hi, sections + 1)
        count = np.maximum.accumulate(counts_below(blocks, shifts)[0][0])
        j = int(np.clip(np.searchsorted(count, index, side="right") - 1, 0, sections - 1))
        lo, hi, n_below = shifts[j], shifts[j + 1], int(count[j])
        if hi - lo <= rtol * max(abs(lo), abs(hi), 1.0):
            break
    # Pad by 1e-11 ||H||, far above the rounding of computed eigenvalues (~1e-16 ||H||), so the
    # solver's value of the mode (and of a numerically zero mode at k∥ = 0) lies inside the window.
    pad = 1e-11 * bound
    f_lo, f_target, f_hi = omega2_to_hz([lo - pad, 0.5 * (lo + hi), hi + pad]) / KHZ
    return f_target, (f_lo, f_hi), n_below


def select_mode(slab, k_pi_over_a, *, frequency_khz: float | None = None, index: int | None = None,
                half_width_khz: float = 0.5, surface: str | None = None, surface_layers: int = 4,
                degenerate_tolerance: float = 1e-8, backend: str = "auto", **options):
    """Solve only what one exported mode needs: its k∥ and a narrow window around it.

    Give the mode either by ``frequency_khz`` (the mode nearest to it is taken) or by
    ``index`` (0-based, counted upwards from the lowest mode at this k∥).  With an index
    the mode's frequency is bracketed by inertia counts (no eigen-solve, O(N) per count);
    vectors are computed only inside that tiny window.

    Parameters
    ----------
    slab : FinalizedSlab
    k_pi_over_a : array_like, shape=(2,)
    frequency_khz : float, optional
    index : int, optional
    half_width_khz : float
        Half width of the first window around ``frequency_khz``; doubled until a mode is found.
    surface : {"top", "bottom"} or None
        Inside a (near-)degenerate cluster, pick the member localised at this surface.
    surface_layers : int
        Layers that count as a surface for ``surface`` and the reported weights.
    degenerate_tolerance : float
        Relative frequency splitting below which modes form a cluster (default 1e-8).
    backend : str
        Default "auto": a narrow window is where the sparse shift-invert backends win
        (N = 300 at k_x = 1.9 pi/a: ~0.1 s against ~5 s dense, measured here).

    Returns
    -------
    modes : Modes
        The modes of the narrow window.  A slab with equal terminations pairs a top and a
        bottom state whose splitting can be 1e-12 relative, and the solver returns any
        mixture of the two (docs/model.md §10.4); a picture of a mixture shows both
        surfaces moving.  So every (near-)degenerate cluster is rotated onto the
        eigenbasis of the top-half kinetic-energy projector
        (:func:`slabmodes.analysis.separate_surfaces`), top-most first.
    chosen : int
        Index of the selected mode in ``modes``.
    """
    from ..solvers import Modes, solve

    if (frequency_khz is None) == (index is None):
        raise ParameterError("give exactly one of frequency_khz and index to choose a mode")
    if surface not in (None, "top", "bottom"):
        raise ParameterError(f"surface must be one of top, bottom or None; got {surface!r}")
    k = finite_array("k∥", k_pi_over_a, (2,))
    if index is not None:
        index = integer("mode index", index, minimum=0)
        if index >= slab.n_dof:
            raise ParameterError(f"mode index must be < {slab.n_dof} (6N modes), got {index}")
        target, window, n_below = _bracket_by_inertia(slab, k, index)
        modes = solve(slab, k, window, vectors=True, backend=backend, **options)
    else:
        target = real_number("frequency_khz", frequency_khz)
        width = real_number("half_width_khz", half_width_khz, positive=True)
        for _ in range(40):
            modes = solve(slab, k, (target - width, target + width), vectors=True, backend=backend, **options)
            if len(modes):
                break
            width *= 2.0
        else:
            raise ParameterError(f"no mode found near {target:g} kHz at k∥ = {k.tolist()} pi/a")
    if len(modes) == 0:
        raise ParameterError(f"no mode found at k∥ = {k.tolist()} pi/a for index {index}")
    from ..analysis import separate_surfaces, surface_weights

    frequencies_hz, vectors, _ = separate_surfaces(slab, modes.frequencies_hz, modes.vectors,
                                                   real_number("degenerate_tolerance", degenerate_tolerance,
                                                               nonnegative=True))
    weight_top, weight_bottom = surface_weights(slab, vectors, surface_layers)
    f = frequencies_hz / KHZ
    nearest = np.flatnonzero(np.abs(f - target) <= np.min(np.abs(f - target)) + degenerate_tolerance * max(abs(target), 1.0))
    if surface is not None and len(nearest) > 1:
        w = weight_top if surface == "top" else weight_bottom
        chosen = int(nearest[np.argmax(w[nearest])])
    elif index is not None and 0 <= index - n_below < len(f):
        chosen = index - n_below  # inside a degenerate cluster: its position in the (rotated) cluster
    else:
        chosen = int(nearest[0])
    info = dict(modes.info)
    info.update(weight_top=float(weight_top[chosen]), weight_bottom=float(weight_bottom[chosen]))
    modes = Modes(frequencies_hz=frequencies_hz, vectors=vectors, residuals=modes.residuals,
                  certified_count=modes.certified_count, backend=modes.backend, k_pi_over_a=modes.k_pi_over_a,
                  window_hz=modes.window_hz, info=info)
    return modes, chosen

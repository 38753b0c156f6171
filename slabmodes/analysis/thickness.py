"""Thickness control: the thinnest slab whose surface-state frequency meets a target error.

A surface state of a finite slab differs from the state of the semi-infinite
crystal (a pole of the surface Green's function, :mod:`.greens`) because its
tail reaches the other surface.  Inside a projected gap the tail decays like
``exp(-d/xi)`` with depth d (docs/model.md §10.6), so the frequency error
(the shift of a lone state, or the splitting of a top/bottom pair on a
symmetric slab) decays like

    err(N) = A exp(-N / xi_err)

with ``xi_err`` of the order of the amplitude decay length (``xi`` for a split
pair, ``xi / 2`` for a shift, which is second order in the overlap).  Two thin
slabs ``N1 < N2`` calibrate ``A`` and ``xi_err``; the predicted thinnest slab is
the smallest ``N`` with ``A exp(-N/xi_err) <= target``.  An optional check
solves the slab at the predicted ``N`` (and one layer thinner) against the
Green's-function reference and steps until the answer is exact.

Errors are relative frequency errors against the semi-infinite reference:
``max |f_slab - f_inf| / f_inf`` over the slab states that belong to the pole.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, finite_array, integer, k_parallel, real_number
from ..errors import ParameterError
from ..units import KHZ

__all__ = ["ThicknessChoice", "choose_thickness", "surface_state_error", "surface_state_reference",
           "RTOL_FLOOR", "CALIBRATION_FLOOR"]

#: Below this relative error, rounding in the eigen-solvers (about eps * ||H|| in omega^2) dominates.
RTOL_FLOOR = 1e-13

#: Calibration errors below this are too close to rounding for their ratio to measure the decay.
CALIBRATION_FLOOR = 1e-11

#: Consecutive thicknesses whose largest error calibrates an oscillating decay (3: the ABC period of (111)).
ENVELOPE_LAYERS = 3

#: Poles closer than this (relative) are one degenerate level (top and bottom of a symmetric slab).
_SAME_POLE_RTOL = 1e-9


@dataclass(frozen=True)
class ThicknessChoice:
    """The slab thickness chosen for a target surface-state error, with the evidence.

    Attributes
    ----------
    layers : int
        The chosen number of layers (``predicted_layers`` unless the check moved it).
    predicted_layers : int
        Smallest N with ``prefactor * exp(-N / decay_length_layers) <= target_rtol``.
    target_rtol : float
    reference_hz : float
        Semi-infinite surface-state frequency (Green's-function pole) the error is measured against.
    decay_length_layers : float
        ``xi_err`` of the fitted ``err(N) = A exp(-N / xi_err)``, in layers.
    prefactor : float
        ``A`` of the fit.
    calibration_layers : tuple of int
        The two thin slabs ``(N1, N2)``.
    calibration_rtol : tuple of float
        Their measured relative errors.
    measured_rtol : dict
        ``{N: error}`` of every slab solved (calibration, thin-slab scan, check).
    gap_hz : tuple of float
        The projected gap holding the state.
    k_pi_over_a : ndarray, shape=(2,)
    top, bottom : str
    surface : str
        The cut of the slab (``"001"``, ``"110"``, ``"111"``).
    envelope_layers : int
        1, or :data:`ENVELOPE_LAYERS` when the errors oscillate with N and the calibration used their
        envelope (the largest error over that many consecutive thicknesses from N1 and from N2).
    """

    layers: int
    predicted_layers: int
    target_rtol: float
    reference_hz: float
    decay_length_layers: float
    prefactor: float
    calibration_layers: tuple
    calibration_rtol: tuple
    measured_rtol: dict
    gap_hz: tuple
    k_pi_over_a: NDArray[np.float64]
    top: str
    bottom: str
    surface: str = "001"
    envelope_layers: int = 1

    def predicted_rtol(self, layers: int) -> float:
        """The calibrated model ``A exp(-N / xi_err)`` at ``layers``."""
        return float(self.prefactor * math.exp(-layers / self.decay_length_layers))


def surface_state_reference(model, k_pi_over_a: ArrayLike, frequency_hz: float, *, top: str = "free",
                            bottom: str = "free", surface="001") -> tuple[float, NDArray[np.float64], tuple]:
    """The semi-infinite surface state nearest ``frequency_hz`` and every pole of its gap.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
    frequency_hz : float
        Inside a projected gap at k∥.
    top, bottom : {"free", "wall", "fixed"}
    surface : {"001", "110", "111"}
        The cut (default "001").

    Returns
    -------
    reference_hz : float
        The pole nearest ``frequency_hz`` (top or bottom surface).
    poles_hz : ndarray, shape=(n_poles,)
        Every pole of both surfaces in that gap, ascending (a level shared by both surfaces twice).
    gap_hz : (float, float)
    """
    from ..assembly import TERMINATIONS
    from .greens import surface_state_frequencies
    from .projected import projected_bands

    k = k_parallel(k_pi_over_a)
    f0 = real_number("frequency_hz", frequency_hz, positive=True)
    choice("top termination", top, TERMINATIONS)
    choice("bottom termination", bottom, TERMINATIONS)
    gaps = [g for g in projected_bands(model, k, surface=surface).gaps if g.lower_hz < f0 < g.upper_hz]
    if not gaps:
        raise ParameterError(f"frequency_hz={f0!r} ({f0 / KHZ:g} kHz) is not inside a projected bulk gap at k∥={k.tolist()}: "
                             "there is no surface state to converge")
    gap = gaps[0]
    upper = gap.upper_hz if math.isfinite(gap.upper_hz) else 2.0 * max(gap.lower_hz, f0)
    poles = [surface_state_frequencies(model, k, term, side=side, gaps_hz=[(gap.lower_hz, upper)],
                                       surface=surface)[0][2]
             for term, side in ((top, "top"), (bottom, "bottom"))]
    poles_hz = np.sort(np.concatenate(poles))
    if poles_hz.size == 0:
        raise ParameterError(f"no surface state in the gap {gap.lower_hz / KHZ:.4f}-{upper / KHZ:.4f} kHz "
                             f"at k∥={k.tolist()} for terminations top={top!r}, bottom={bottom!r}")
    reference = float(poles_hz[np.argmin(np.abs(poles_hz - f0))])
    return reference, poles_hz, (float(gap.lower_hz), float(upper))


def surface_state_error(model, k_pi_over_a: ArrayLike, layers: int, reference_hz: float, poles_hz: ArrayLike,
                        gap_hz: tuple, *, top: str = "free", bottom: str = "free", backend: str = "auto",
                        surface="001") -> float:
    """Relative error of the slab states belonging to one semi-infinite pole.

    The slab states in the gap are matched to the poles in ascending order when
    their numbers agree (each state moves by far less than the pole spacing);
    otherwise the states nearest the reference are taken, as many as the pole's
    multiplicity.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
    layers : int
    reference_hz : float
        The pole, from :func:`surface_state_reference`.
    poles_hz : array_like, shape=(n_poles,)
        Every pole of the gap (both surfaces).
    gap_hz : (float, float)
    top, bottom : str
    backend : str
        Solver for the slab (``"auto"``: dense for thin slabs).
    surface : {"001", "110", "111"}

    Returns
    -------
    float
        ``max |f - reference| / reference`` (inf when the slab has no state in the gap).
    """
    from ..assembly import Slab
    from ..solvers import solve

    poles = np.sort(np.asarray(poles_hz, dtype=float))
    slab = Slab(integer("layers", layers, minimum=1), top, bottom, model=model, surface=surface).finalized()
    f = solve(slab, k_pi_over_a, (gap_hz[0] / KHZ, gap_hz[1] / KHZ), vectors=False, backend=backend).frequencies_hz
    f = f[f < gap_hz[1]]
    mine = np.abs(poles - reference_hz) <= _SAME_POLE_RTOL * reference_hz
    if len(f) == len(poles):
        states = np.sort(f)[mine]
    else:
        if len(f) == 0:
            return math.inf
        states = f[np.argsort(np.abs(f - reference_hz))[:int(mine.sum())]]
    return float(np.max(np.abs(states - reference_hz)) / reference_hz)


def choose_thickness(model, k_pi_over_a: ArrayLike, frequency_hz: float, target_rtol: float, *,
                     top: str = "free", bottom: str = "free", calibration_layers: tuple = (12, 20),
                     check: bool = False, max_layers: int = 100_000, backend: str = "auto",
                     surface="001") -> ThicknessChoice:
    """The thinnest slab whose surface-state frequency near ``frequency_hz`` is within ``target_rtol``.

    Parameters
    ----------
    model : GranularModel
    k_pi_over_a : array_like, shape=(2,)
        In-plane wavevector, pi/a.
    frequency_hz : float
        Frequency of interest inside a projected gap; the nearest surface state is controlled.
    target_rtol : float
        Target relative error against the semi-infinite crystal, in
        ``[RTOL_FLOOR, 0.1]``.
    top, bottom : {"free", "wall", "fixed"}
        Terminations of the slab.
    calibration_layers : (int, int)
        The two thin slabs ``N1 < N2`` that calibrate ``err(N) = A exp(-N / xi_err)``
        (default (12, 20): thin, yet past the pre-asymptotic decay of the first layers).  If the
        error at N2 is below ``CALIBRATION_FLOOR`` the pair is moved thinner; if the states are not yet resolved at N1 it is moved thicker.
    check : bool
        Solve the slab at the predicted thickness (and thinner ones) and step until the
        chosen N meets the target and N - 1 does not (default False: the prediction only).
        Predictions thinner than N1 are always measured: below the calibration the decay
        is not yet a single exponential, and such slabs are cheap.
    max_layers : int
        Refuse predictions thicker than this.
    backend : str
        Solver for the calibration slabs.
    surface : {"001", "110", "111"}
        The cut of the slab and of the semi-infinite reference (default "001").

    Returns
    -------
    ThicknessChoice

    Raises
    ------
    ParameterError
        Bad input, a frequency outside every projected gap, no surface state there, or a
        target that needs more than ``max_layers`` layers.
    """
    target = real_number("target_rtol", target_rtol, positive=True)
    if not RTOL_FLOOR <= target <= 0.1:
        raise ParameterError(f"target_rtol must be in [{RTOL_FLOOR:g}, 0.1] (below that rounding dominates), "
                             f"got {target!r}")
    try:
        n1, n2 = calibration_layers
    except (TypeError, ValueError):
        raise ParameterError(f"calibration_layers must be a pair (N1, N2), got {calibration_layers!r}") from None
    n1, n2 = integer("calibration N1", n1, minimum=1), integer("calibration N2", n2, minimum=2)
    if not n1 < n2:
        raise ParameterError(f"calibration_layers needs N1 < N2, got {calibration_layers!r}")
    max_layers = integer("max_layers", max_layers, minimum=1)
    k = finite_array("k∥", k_pi_over_a, (2,))
    from ..lattice.cuts import surface_cut

    surface = surface_cut(surface).name
    reference, poles, gap = surface_state_reference(model, k, frequency_hz, top=top, bottom=bottom, surface=surface)

    cache: dict[int, float] = {}

    def error(n: int) -> float:
        if n not in cache:
            cache[n] = surface_state_error(model, k, n, reference, poles, gap, top=top, bottom=bottom,
                                           backend=backend, surface=surface)
        return cache[n]

    # Keep the calibration inside the exponential regime: states resolved at N1 (error well below
    # the gap width) and N2 above rounding (otherwise the ratio measures noise).
    width_rtol = (gap[1] - gap[0]) / reference
    for _ in range(12):
        if error(n1) > 0.1 * width_rtol:
            n1, n2 = n1 + (n2 - n1), n2 + (n2 - n1)
        elif error(n2) < CALIBRATION_FLOOR and n2 - n1 > 1:
            n2 = n1 + (n2 - n1) // 2
        elif error(n2) < CALIBRATION_FLOOR and n1 > 1:
            n1, n2 = n1 - 1, n2 - 1
        else:
            break
    e1, e2 = error(n1), error(n2)
    envelope = 1
    if not (math.isfinite(e1) and e2 > 0 and e1 > e2):
        # The splitting can oscillate with N under an exponential envelope (a complex transfer
        # factor of the slowest channel: at K̄ of the (111) surface the error is 1e3 larger for
        # N = 2 mod 3, the ABC stacking); calibrate the envelope, the largest error over
        # ENVELOPE_LAYERS consecutive thicknesses, so that every N past the prediction meets it.
        envelope = ENVELOPE_LAYERS
        e1 = max(error(n) for n in range(n1, n1 + envelope))
        e2 = max(error(n) for n in range(n2, n2 + envelope))
    if not (math.isfinite(e1) and e2 > 0 and e1 > e2):
        raise ParameterError(f"the surface state near {reference / KHZ:.6f} kHz does not converge exponentially "
                             f"between {n1} and {n2} layers (errors {e1:.3e}, {e2:.3e}); try other "
                             "calibration_layers")
    decay = (n2 - n1) / math.log(e1 / e2)
    prefactor = e2 * math.exp(n2 / decay)
    predicted = max(1, math.ceil(decay * math.log(prefactor / target) - 1e-9))
    if predicted > max_layers:
        raise ParameterError(f"target_rtol={target!r} needs about {predicted} layers (decay length "
                             f"{decay:.3g} layers), more than max_layers={max_layers}")
    chosen = predicted
    if predicted < n1:
        # Thinner than the calibration the decay is not yet exponential (several channels, the
        # termination's own length scale): thin slabs cost milliseconds, so measure them instead.
        chosen = n1
        while chosen > 1 and error(chosen - 1) <= target:
            chosen -= 1
    elif check:
        while error(chosen) > target and chosen < max_layers:
            chosen += 1
        while chosen > 1 and error(chosen - 1) <= target:
            chosen -= 1
    return ThicknessChoice(layers=chosen, predicted_layers=predicted, target_rtol=target, reference_hz=reference,
                           decay_length_layers=decay, prefactor=prefactor, calibration_layers=(n1, n2),
                           calibration_rtol=(e1, e2), measured_rtol=dict(sorted(cache.items())), gap_hz=gap, k_pi_over_a=k,
                           top=top, bottom=bottom, surface=surface, envelope_layers=envelope)

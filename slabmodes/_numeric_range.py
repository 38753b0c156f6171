"""Numbers that stay finite: the range a model's scales must lie in, and checks of results (private).

The solvers work in SI units.  Their norms and residuals square the matrix
entries (``sqrt(sum x**2)``) and multiply stiffness by M-normalised vectors
(entries ``~ 1/sqrt(mass)``), so a scale of 1e200 overflows to ``inf`` and one of
1e-300 underflows to 0: the result would be zeros with NaN residuals that look
like an answer.  Every scale of a model (stiffnesses, the stiffness entries of
rotations ``K_S r^2``, mass, moment of inertia and the squared frequencies
``K/m``, ``G/I``) must therefore lie in ``[SCALE_MIN, SCALE_MAX]``: squared and
summed over a million entries it stays far from both ends of double precision
(1e308 and the subnormals below 2e-308).  Any physical granular crystal lies
inside by dozens of orders of magnitude.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import NonFiniteError

__all__ = ["SCALE_MIN", "SCALE_MAX", "check_scale", "check_model_scales", "check_finite"]

#: Smallest and largest scale a model may have (SI units); the squares, 1e-150 and 1e150, stay normal numbers.
SCALE_MIN, SCALE_MAX = 1e-75, 1e75


def _model_inputs(radius, density, stiffness) -> str:
    k_n, k_s, g_t, g_b = stiffness.as_tuple()
    return (f"radius={radius:g} m, density={density:g} kg/m^3, K_N={k_n:g}, K_S={k_s:g} N/m, "
            f"G_T={g_t:g}, G_B={g_b:g} N m/rad")


def check_scale(name: str, value: float, source: str, inputs: str = "") -> None:
    """Refuse one scale outside ``[SCALE_MIN, SCALE_MAX]`` (:class:`NonFiniteError` naming it and its source)."""
    if not (math.isfinite(value) and SCALE_MIN <= abs(value) <= SCALE_MAX):
        raise NonFiniteError(f"{name} = {value:g} (from {source}) is outside [{SCALE_MIN:g}, {SCALE_MAX:g}], the range "
                             f"in which frequencies and residuals stay finite" + (f" ({inputs})" if inputs else ""))


def check_model_scales(radius: float, density: float, stiffness) -> None:
    """Refuse a model whose scales leave the range the computation stays finite in.

    Raises
    ------
    NonFiniteError
        Naming the scale, its value, the inputs it comes from and the allowed range.
    """
    k_n, k_s, g_t, g_b = stiffness.as_tuple()
    try:
        mass = density * 4.0 / 3.0 * math.pi * radius**3
        inertia = 0.4 * mass * radius**2
        scales = [("radius", radius, "radius"), ("bead mass (kg)", mass, "density and radius"),
                  ("moment of inertia (kg m^2)", inertia, "density and radius"),
                  ("K_N (N/m)", k_n, "K_N"), ("K_S (N/m)", k_s, "K_S"), ("G_T (N m/rad)", g_t, "G_T"),
                  ("G_B (N m/rad)", g_b, "G_B"), ("K_S r^2 (N m/rad)", k_s * radius**2, "K_S and radius"),
                  ("K_N/m (1/s^2)", k_n / mass, "K_N, density and radius"),
                  ("K_S/m (1/s^2)", k_s / mass, "K_S, density and radius"),
                  ("G_T/I (1/s^2)", g_t / inertia, "G_T, density and radius"),
                  ("G_B/I (1/s^2)", g_b / inertia, "G_B, density and radius")]
    except (OverflowError, ZeroDivisionError):
        raise NonFiniteError(f"the model's scales overflow double precision ({_model_inputs(radius, density, stiffness)})"
                             ) from None
    for name, value, source in scales:
        if value == 0.0 and name.startswith(("K_S", "G_T", "G_B")):
            continue  # a missing contact stiffness is exact, not a scale
        check_scale(name, value, source, _model_inputs(radius, density, stiffness))


def check_finite(what: str, values, inputs: str) -> None:
    """Raise :class:`NonFiniteError` if ``values`` holds NaN or infinity, naming ``what`` and the ``inputs``.

    NaN is allowed nowhere: an unset value is ``None``, never NaN, in results that are checked here.
    """
    a = np.asarray(values, dtype=float) if values is not None else None
    if a is None or a.size == 0 or np.all(np.isfinite(a)):
        return
    bad = int(np.count_nonzero(~np.isfinite(a)))
    first = a[~np.isfinite(a)].flat[0]
    raise NonFiniteError(f"{what}: {bad} of {a.size} values are {first!r} ({inputs})")

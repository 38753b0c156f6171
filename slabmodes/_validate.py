"""Boundary checks shared by the public constructors (private)."""
from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import ParameterError


def real_number(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a finite float or raise ParameterError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {x!r}")
    if positive and not x > 0:
        raise ParameterError(f"{name} must be > 0, got {x!r}")
    if nonnegative and not x >= 0:
        raise ParameterError(f"{name} must be >= 0, got {x!r}")
    return x


def integer(name: str, value, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int or raise ParameterError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        else:
            raise ParameterError(f"{name} must be an integer, got {value!r}")
    n = int(value)
    if minimum is not None and n < minimum:
        raise ParameterError(f"{name} must be >= {minimum}, got {n}")
    return n


def choice(name: str, value, allowed) -> str:
    """Return ``value`` if it is one of ``allowed`` or raise ParameterError."""
    if value not in allowed:
        raise ParameterError(f"{name} must be one of {', '.join(map(str, allowed))}; got {value!r}")
    return value


def finite_array(name: str, value, shape_tail: tuple[int, ...]) -> np.ndarray:
    """Float array whose trailing shape is ``shape_tail`` and all entries finite."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be numeric, got {value!r}") from None
    if arr.shape[arr.ndim - len(shape_tail):] != shape_tail or arr.ndim < len(shape_tail):
        raise ParameterError(f"{name} must have trailing shape {shape_tail}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return arr


def k_parallel(value) -> np.ndarray:
    """One in-plane wavevector k∥ = (kx, ky) in pi/a: a finite float array of shape (2,)."""
    k = finite_array("k∥", value, (2,))
    if k.ndim != 1:
        raise ParameterError(f"k∥ must be one point (kx, ky), got shape {k.shape}")
    return k


def window(name: str, value) -> tuple[float, float] | None:
    """A frequency window ``(f_min, f_max)`` with finite edges and f_min < f_max."""
    if value is None:
        return None
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a pair (f_min, f_max), got {value!r}") from None
    lo = real_number(f"{name} f_min", lo)
    hi = real_number(f"{name} f_max", hi)
    if not lo < hi:
        raise ParameterError(f"{name} needs f_min < f_max, got f_min={lo!r}, f_max={hi!r}")
    return lo, hi


# ----------------------------------------------------------------------------- checks shared by the CLI and scenes
# Each takes the names the caller's user sees (``--surface-layers`` on the command line,
# ``analysis.surface_layers`` in a scene), so one rule gives both their messages.

#: Projected gaps a design sweep can follow: above bulk band 1 ... 5 of the six (band 6 has no gap above).
GAP_BANDS = (1, 5)


def surface_layers(value: int, layers: int, *, name: str = "surface_layers", slab: str = "the slab") -> int:
    """``value`` surface layers on each side of a ``layers``-layer slab: the top and bottom regions must stay apart."""
    n = integer(name, value, minimum=1)
    if 2 * n > layers:
        raise ParameterError(f"{name} {n} is more than half of {slab} ({layers} layers): the top and bottom "
                             f"surface regions would overlap (at most {max(layers // 2, 1)})")
    return n


def gap_above_band(value, *, name: str = "gap_above_band") -> int | None:
    """The bulk band (1-5) whose projected gap above a sweep follows, or None (chosen from the data)."""
    if value is None:
        return None
    n = integer(name, value)
    if not GAP_BANDS[0] <= n <= GAP_BANDS[1]:
        raise ParameterError(f"{name} must be a bulk band {GAP_BANDS[0]}-{GAP_BANDS[1]} (the gap above it), got {n}")
    return n


def increasing_range(name: str, start: float, stop: float, *, start_name: str = "START",
                     stop_name: str = "STOP") -> None:
    """A sweep range runs from low to high: a reversed one is a typo (the grid would be walked backwards)."""
    if not start < stop:
        raise ParameterError(f"{name}: {start_name} must be below {stop_name}, got {start_name} {start:g}, "
                             f"{stop_name} {stop:g}" + ("" if start != stop else " (use COUNT 1 for one value)"))


def nonempty_list(name: str, items, allowed) -> tuple:
    """A list option the user gave must name at least one thing."""
    items = tuple(items)
    if not items:
        raise ParameterError(f"{name} is empty; give at least one of {', '.join(allowed)}")
    return items


def member_of_list(name: str, value, list_name: str, items) -> None:
    """``value`` (e.g. the plotted termination) must be one of ``items`` (the computed ones)."""
    if value is not None and value not in items:
        raise ParameterError(f"{name} {value!r} is not among {list_name} ({', '.join(map(str, items))}): it was "
                             "not computed")


def exclusive(first: str, second: str, given_first: bool, given_second: bool, why: str = "") -> None:
    """Two options that contradict each other: refuse both given."""
    if given_first and given_second:
        raise ParameterError(f"{first} and {second} exclude each other" + (f": {why}" if why else ""))


def only_with(option: str, given: bool, needed: str, present: bool, why: str = "") -> None:
    """An option that does nothing unless another is given: refuse it alone."""
    if given and not present:
        raise ParameterError(f"{option} has no effect without {needed}" + (f" ({why})" if why else ""))


def once(option: str, values) -> None:
    """A choice given twice (``--surface top bottom``) would let the last one win silently: refuse it."""
    values = list(values)
    if len(values) > 1:
        raise ParameterError(f"{option} given {len(values)} values ({' '.join(map(str, values))}); give one")


def at_most(name: str, value, what: str, limit) -> None:
    """``value`` may not exceed ``limit`` (``--depth-layers`` beyond the slab's layers draws nothing more)."""
    if value > limit:
        raise ParameterError(f"{name} {value} is more than {what}; give at most {limit}")


def ribbon_columns(columns: int, margin: int, aperture: int, *, names=("columns", "margin_columns",
                                                                      "aperture_columns")) -> None:
    """A driven ribbon holds, between its absorbing margins, the aperture, a guard of half an aperture on
    each side (the near field) and a few columns beyond where the propagating field is measured."""
    needed = 2 * margin + 2 * aperture + 4
    if columns < needed:
        c, m, a = names
        raise ParameterError(f"{c} {columns} is too few for {m} {margin} and {a} {aperture}: must be >= 2 {m} + "
                             f"2 {a} + 4 = {needed} (room to measure the field away from the source, between the "
                             "absorbing margins)")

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

"""Batched golden-section search: many independent 1-D minimisations, one vectorised function call per step."""
from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["GOLDEN", "golden_minimize"]

#: The golden-section ratio: each step keeps this fraction of the bracket.
GOLDEN = 0.5 * (np.sqrt(5.0) - 1.0)


def golden_minimize(f: Callable[[NDArray], NDArray], a: NDArray, b: NDArray, steps: int) -> tuple[NDArray, NDArray]:
    """Minimise every ``f_i`` over its bracket ``[a_i, b_i]`` by ``steps`` golden-section steps.

    Golden section needs no derivative and still converges where the function has a kink (two
    bands touching at a projected band edge), unlike parabolic steps.

    Parameters
    ----------
    f : callable
        ``f(x)`` with ``x`` shape=(m,) returns the m values ``f_i(x_i)``, shape=(m,).
    a, b : ndarray, shape=(m,)
        Brackets; each shrinks by :data:`GOLDEN` per step (0.618^56 ~ 2e-12 of it).
    steps : int

    Returns
    -------
    x, fx : ndarray, shape=(m,)
        The better of the two interior points of each final bracket, and its value.
    """
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    x1, x2 = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    f1, f2 = f(x1), f(x2)
    for _ in range(steps):
        left = f1 < f2  # the minimum is in [a, x2]
        b = np.where(left, x2, b)
        a = np.where(left, a, x1)
        x_new = np.where(left, b - GOLDEN * (b - a), a + GOLDEN * (b - a))
        f_new = f(x_new)
        x1, x2 = np.where(left, x_new, x2), np.where(left, x1, x_new)
        f1, f2 = np.where(left, f_new, f2), np.where(left, f1, f_new)
    return np.where(f1 < f2, x1, x2), np.minimum(f1, f2)

"""The time step: the stability limit of the central-difference scheme from the largest eigenvalue (private).

Central differences (leapfrog) for ``y'' + c y' + H y = g`` are stable for ``dt <= 2 / omega_max``,
``omega_max^2 = lambda_max(H)``; a damping ``c`` that is diagonal (mass-proportional) leaves the limit
unchanged (the Jury conditions of ``(1 + a) z^2 - (2 - omega^2 dt^2) z + (1 - a)`` with ``a = c dt / 2``
reduce to ``omega dt <= 2`` for every ``a >= 0``).

``lambda_max`` is estimated by a few Lanczos steps from a fixed start vector (the largest Ritz value
plus its residual bound ``|beta_m s_m|``: Lanczos approaches the top of the spectrum from below, and
the bound lifts the estimate above the Ritz value), then cut by a safety factor.  Gershgorin's
bound (the largest absolute row sum) is a guaranteed upper bound, reported beside it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import integer, real_number
from ..errors import ParameterError

__all__ = ["StabilityLimit", "stability_limit", "LANCZOS_STEPS", "SAFETY_FACTOR"]

#: Lanczos steps: the extreme Ritz value of a sparse H converges fastest; 30 steps put it within
#: 1e-4 relative of lambda_max on every sample measured (boxes, ribbons, slabs up to 1e6 DOF),
#: far inside the safety margin below.
LANCZOS_STEPS = 30
#: dt = SAFETY_FACTOR * 2 / omega_max: room for an underestimated lambda_max of up to 23 %.
SAFETY_FACTOR = 0.9


@dataclass(frozen=True)
class StabilityLimit:
    """The stability limit of one sample and the time step chosen from it.

    Attributes
    ----------
    lambda_max : float
        Estimate of the largest eigenvalue of H (rad^2/s^2): Ritz value plus residual bound.
    ritz_value : float
        The largest Ritz value alone.
    gershgorin_bound : float
        Guaranteed upper bound of lambda_max (largest absolute row sum of H).
    dt_limit_s : float
        ``2 / sqrt(lambda_max)``.
    dt_s : float
        ``safety_factor * dt_limit_s`` (the default time step).
    safety_factor : float
    lanczos_steps : int
    """

    lambda_max: float
    ritz_value: float
    gershgorin_bound: float
    dt_limit_s: float
    dt_s: float
    safety_factor: float
    lanczos_steps: int

    @property
    def max_frequency_hz(self) -> float:
        return float(np.sqrt(self.lambda_max) / (2 * np.pi))

    def to_dict(self) -> dict:
        return {"lambda_max": self.lambda_max, "ritz_value": self.ritz_value,
                "gershgorin_bound": self.gershgorin_bound, "dt_limit_s": self.dt_limit_s, "dt_s": self.dt_s,
                "safety_factor": self.safety_factor, "lanczos_steps": self.lanczos_steps,
                "max_frequency_hz": self.max_frequency_hz}

    def check(self, dt_s: float) -> float:
        """``dt_s`` if stable, else ParameterError naming the limit."""
        dt_s = real_number("time step dt (s)", dt_s, positive=True)
        if dt_s > self.dt_limit_s:
            raise ParameterError(f"time step dt = {dt_s * 1e6:.6g} us is above the stability limit "
                                 f"2/omega_max = {self.dt_limit_s * 1e6:.6g} us (f_max = "
                                 f"{self.max_frequency_hz / 1e3:.4g} kHz); use dt <= {self.dt_limit_s * 1e6:.6g} us")
        return dt_s


def start_vector(first: int, end: int, n: int) -> np.ndarray:
    """Entries ``[first, end)`` of the fixed Lanczos start vector of length n (the same on any rank layout)."""
    return np.random.default_rng(20261222).standard_normal(n)[first:end]


def lanczos_top(matvec, dot, v0: np.ndarray, steps: int) -> tuple[float, float]:
    """``(largest Ritz value, residual bound)`` after ``steps`` Lanczos steps (no reorthogonalisation:
    the top Ritz value converges before the loss of orthogonality can produce ghosts above it).

    ``matvec`` and ``dot`` act on this rank's part of a vector (``dot`` reduces over ranks).
    """
    alphas, betas = [], []
    v_prev = np.zeros_like(v0)
    v = v0 / np.sqrt(dot(v0, v0))
    beta = 0.0
    for _ in range(steps):
        w = matvec(v)
        alpha = dot(w, v)
        w -= alpha * v + beta * v_prev
        alphas.append(alpha)
        beta = float(np.sqrt(max(dot(w, w), 0.0)))
        betas.append(beta)
        if beta == 0.0:  # invariant subspace: the Ritz values are exact
            break
        v_prev, v = v, w / beta
    t = np.diag(alphas) + np.diag(betas[:-1], 1) + np.diag(betas[:-1], -1)
    theta, s = np.linalg.eigh(t)
    return float(theta[-1]), float(abs(betas[-1] * s[-1, -1]))


def stability_limit(h, *, steps: int = LANCZOS_STEPS, safety_factor: float = SAFETY_FACTOR,
                    matvec=None, dot=None, first_row: int = 0, n_global: int | None = None,
                    allreduce_max=None) -> StabilityLimit:
    """The stability limit of ``y'' + H y = g`` under central differences.

    Parameters
    ----------
    h : scipy sparse, shape=(n_local, n)
        H, or this rank's rows of it (then give ``matvec``, ``dot``, ``first_row``, ``n_global``,
        ``allreduce_max``).
    steps : int
        Lanczos steps (default :data:`LANCZOS_STEPS`).
    safety_factor : float
        In (0, 1] (default :data:`SAFETY_FACTOR`).
    """
    steps = integer("Lanczos steps", steps, minimum=2)
    safety_factor = real_number("safety factor", safety_factor, positive=True)
    if safety_factor > 1:
        raise ParameterError(f"safety factor must be <= 1, got {safety_factor!r}")
    n = h.shape[1] if n_global is None else n_global
    matvec = matvec or (lambda x: h @ x)
    dot = dot or (lambda a, b: float(a @ b))
    v0 = start_vector(first_row, first_row + h.shape[0], n)
    ritz, bound = lanczos_top(matvec, dot, v0, min(steps, n))
    row_sums = np.asarray(abs(h).sum(axis=1)).ravel()
    gersh = float(np.max(row_sums, initial=0.0))
    if allreduce_max is not None:
        gersh = allreduce_max(gersh)
    lam = min(ritz + bound, gersh)
    if not lam > 0:
        raise ParameterError(f"the sample's largest eigenvalue is {lam:g} (rad/s)^2: nothing moves")
    limit = 2.0 / np.sqrt(lam)
    return StabilityLimit(lambda_max=float(lam), ritz_value=ritz, gershgorin_bound=gersh, dt_limit_s=float(limit),
                          dt_s=float(safety_factor * limit), safety_factor=safety_factor, lanczos_steps=steps)


def true_frequency_hz(sampled_hz, dt_s: float):
    """The eigenfrequency whose leapfrog oscillation has frequency ``sampled_hz``: ``sin(pi f_s dt) / (pi dt)``.

    A mode ``omega^2`` of H advances under central differences as ``exp(-i omega_s n dt)`` with
    ``sin(omega_s dt / 2) = omega dt / 2`` exactly: the map is exact for every stable dt, so the
    recorded spectrum is read on the true frequency axis whatever dt (0 <= f_s <= 1/(2 dt)).
    """
    return np.sin(np.pi * np.asarray(sampled_hz, dtype=float) * dt_s) / (np.pi * dt_s)


def sampled_frequency_hz(true_hz, dt_s: float):
    """Inverse of :func:`true_frequency_hz`: the scheme's frequency of an eigenfrequency ``true_hz``.

    Defined for ``true_hz <= 1/(pi dt)`` (the stability limit ``omega dt <= 2``).
    """
    x = np.pi * np.asarray(true_hz, dtype=float) * dt_s
    if np.any(x > 1.0):
        raise ParameterError(f"frequency {np.max(true_hz) / 1e3:.6g} kHz is above what a time step of "
                             f"{dt_s * 1e6:.6g} us resolves (1/(pi dt) = {1e-3 / (np.pi * dt_s):.6g} kHz)")
    return np.arcsin(x) / (np.pi * dt_s)

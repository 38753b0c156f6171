"""Inverse design: the knob values that put a surface state at a target frequency, centre it in its gap,
or maximise the gap, within bounds.

Every evaluation goes through the sweep's :class:`~.sweep.Evaluator` (batched,
cached per design, exact poles of the semi-infinite surface).  The search starts
from a coarse grid over the bounds (one batch), which also brackets the roots:

* one knob, one equation (target frequency, or centring: ``(f - lower)/(upper - lower) = 1/2``):
  Brent's root finder inside the first bracket of the grid whose ends both hold the state;
* one knob, ``maximize_gap``: bounded scalar minimisation around the best grid point;
* two knobs, two equations (target and centring): bounded least squares from the
  best grid point;
* two knobs, one equation: the widest gap with the state on target (SLSQP);
* two knobs, ``maximize_gap``: bounded Nelder-Mead from the best grid point.

The result carries the sensitivity of the state frequency and of the gap edges
to every knob (central differences of relative step 1e-4 on cached
evaluations), and the exact exponent ``d ln f / d ln p`` of knobs that only
rescale the spectrum.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._validate import real_number
from ..errors import ConvergenceError, ParameterError
from ..units import KHZ
from ._params import check_names, check_value, scaling_exponent
from ._sweep import Evaluator

__all__ = ["DesignResult", "design", "locate_transitions"]

#: Grid points per knob of the starting scan (one batch), by number of knobs: brackets the roots of a
#: monotone state in one knob, a start near the answer in two.
SCAN_POINTS = {1: 17, 2: 9}
#: Relative step of the finite-difference sensitivities: far above the 1e-13 accuracy of the poles.
SENSITIVITY_STEP = 1e-4


@dataclass(frozen=True)
class DesignResult:
    """The design found and how sensitive it is.

    Attributes
    ----------
    values : dict
        The varied knobs at the optimum (SI units, fractions for the bridge).
    objective : str
        ``"target"``, ``"centre"``, ``"target+centre"``, ``"maximize_gap"``, ``"target+maximize_gap"``.
    state_frequency_hz : float or None
        The followed surface state at the optimum.
    gap_hz : (float, float) or None
    position_in_gap : float or None
        ``(f - lower) / (upper - lower)``.
    residual_hz : float or None
        ``f - target`` (target objectives).
    sensitivity : dict
        Per knob: ``state_hz_per_unit``, ``gap_lower_hz_per_unit``, ``gap_upper_hz_per_unit``,
        ``log_derivative`` (d ln f / d ln p of the state) and ``exact_log_derivative`` (or None).
    evaluations : int
        Designs evaluated (the scan included).
    termination : str
    state_index : int
    mpi_rank : int
        As :attr:`Sweep.mpi_rank`.
    """

    values: dict
    objective: str
    state_frequency_hz: float | None
    gap_hz: tuple | None
    position_in_gap: float | None
    residual_hz: float | None
    sensitivity: dict = field(default_factory=dict)
    evaluations: int = 0
    termination: str = "free"
    state_index: int = 0
    mpi_rank: int = 0

    def record(self) -> dict:
        """JSON-ready result (kHz)."""
        sens = {name: {key: (None if v is None else (v / KHZ if key.endswith("_per_unit") else v))
                       for key, v in s.items()} for name, s in self.sensitivity.items()}
        sens = {name: {k.replace("_hz_per_unit", "_khz_per_unit"): v for k, v in s.items()} for name, s in sens.items()}
        return {"values": self.values, "objective": self.objective,
                "state_frequency_khz": None if self.state_frequency_hz is None else self.state_frequency_hz / KHZ,
                "gap_khz": None if self.gap_hz is None else [g / KHZ for g in self.gap_hz],
                "position_in_gap": self.position_in_gap,
                "residual_khz": None if self.residual_hz is None else self.residual_hz / KHZ,
                "sensitivity": sens, "evaluations": self.evaluations, "termination": self.termination,
                "state_index": self.state_index}


def design(vary, k_pi_over_a: ArrayLike = (1.9, 0.0), *, target_frequency_hz: float | None = None,
           centre: bool = False, maximize_gap: bool = False, termination: str = "free", state_index: int = 0,
           fixed=None, gap_above_band: int | None = None, cache_dir=None, comm="auto", progress=None,
           xtol: float = 1e-12) -> DesignResult:
    """Find the knob values that meet the objectives within the bounds (module docstring).

    Parameters
    ----------
    vary : sequence of (name, low, high)
        One or two knobs and their bounds.
    k_pi_over_a : array_like, shape=(2,)
    target_frequency_hz : float or None
        Put the followed state here.
    centre : bool
        Put the followed state in the middle of its gap.
    maximize_gap : bool
        Widest gap (with the state on target if a target is given and two knobs vary).
    termination : {"free", "wall", "fixed"}
        Whose surface state is followed.
    state_index : int
        Which state in the gap, from the lowest (0).
    fixed, gap_above_band, cache_dir, comm, progress
        As :class:`~.sweep.Evaluator`.
    xtol : float
        Relative tolerance on the knobs (root finders).

    Returns
    -------
    DesignResult

    Raises
    ------
    ParameterError
        Bad bounds or objectives, or a target the state does not reach inside the bounds
        (the message gives the range it spans).
    """
    vary = [(str(n), check_value(n, lo), check_value(n, hi)) for n, lo, hi in vary]
    if not 1 <= len(vary) <= 2:
        raise ParameterError(f"design varies one or two parameters, got {len(vary)}")
    names = [n for n, _, _ in vary]
    check_names(names + [n for n in (fixed or {}) if n not in names])
    for n, lo, hi in vary:
        if not lo < hi:
            raise ParameterError(f"bounds of {n} need LOW < HIGH, got {lo!r} {hi!r}")
    if target_frequency_hz is not None:
        target_frequency_hz = real_number("target frequency", target_frequency_hz, positive=True)
    equations = (["target"] if target_frequency_hz is not None else []) + (["centre"] if centre else [])
    if not equations and not maximize_gap:
        raise ParameterError("give an objective: a target frequency, centre, or maximize_gap")
    if len(equations) > len(vary):
        raise ParameterError(f"{len(equations)} conditions ({', '.join(equations)}) need as many varied "
                             f"parameters, got {len(vary)}")
    if maximize_gap and len(equations) == len(vary):
        raise ParameterError("maximize_gap needs a free parameter: vary one more knob than conditions")
    outputs = ("gap", "states") if equations else ("gap",)
    ev = Evaluator(k_pi_over_a, (termination,), outputs, fixed=fixed, gap_above_band=gap_above_band,
                   cache_dir=cache_dir, comm=comm, progress=progress)
    count = [0]
    log_axes = [lo > 0 and hi / lo > 20 for _, lo, hi in vary]

    def to_values(u):
        """Unit-cube coordinates to knob values (geometric for bounds spanning decades)."""
        out = {}
        for (n, lo, hi), ui, lg in zip(vary, np.clip(u, 0.0, 1.0), log_axes):
            out[n] = float(lo * (hi / lo) ** ui) if lg else float(lo + (hi - lo) * ui)
        return out

    def evaluate(us):
        count[0] += len(us)
        return ev.evaluate([to_values(u) for u in us])

    def state_of(p):
        f = [s.frequency_hz for s in p.states]
        return f[state_index] if len(f) > state_index else None

    def residuals(p):
        f = state_of(p)
        if f is None or p.gap_hz is None:
            return None
        r = []
        if target_frequency_hz is not None:
            r.append((f - target_frequency_hz) / target_frequency_hz)
        if centre:
            r.append((f - p.gap_hz[0]) / (p.gap_hz[1] - p.gap_hz[0]) - 0.5)
        return np.array(r)

    def width(p):
        return 0.0 if p.gap_hz is None else (p.gap_hz[1] - p.gap_hz[0]) / p.gap_hz[1]

    scan_u = [np.array(u) for u in itertools.product(np.linspace(0, 1, SCAN_POINTS[len(vary)]), repeat=len(vary))]
    scan = evaluate(scan_u)
    objective = "+".join(equations + (["maximize_gap"] if maximize_gap else []))

    if len(vary) == 1 and equations:
        from scipy.optimize import brentq

        r = [residuals(p) for p in scan]
        u_best = None
        for i in range(len(scan) - 1):
            if r[i] is not None and r[i + 1] is not None and (r[i][0] == 0 or r[i][0] * r[i + 1][0] < 0):
                def g(x):
                    res = residuals(evaluate([np.array([x])])[0])
                    if res is None:
                        raise ConvergenceError(f"the followed state left the gap inside a bracket of {names[0]}")
                    return res[0]
                u_best = brentq(g, scan_u[i][0], scan_u[i + 1][0], xtol=xtol, rtol=4 * np.finfo(float).eps)
                break
        if u_best is None:
            reached = [state_of(p) for p in scan if state_of(p) is not None]
            span = (f"the state spans {min(reached) / KHZ:.4f}-{max(reached) / KHZ:.4f} kHz there" if reached
                    else f"there is no {termination} surface state #{state_index} in the gap there")
            what = (f"{target_frequency_hz / KHZ:g} kHz" if equations[0] == "target" else "the gap centre")
            raise ParameterError(f"{what} is not reached for {names[0]} in [{vary[0][1]:g}, {vary[0][2]:g}]: {span}")
        u_opt = np.array([u_best])
    elif len(vary) == 1:
        from scipy.optimize import minimize_scalar

        w = [width(p) for p in scan]
        i = int(np.argmax(w))
        if w[i] <= 0:
            raise ParameterError(f"the gap is closed for every {names[0]} in [{vary[0][1]:g}, {vary[0][2]:g}]")
        lo, hi = scan_u[max(i - 1, 0)][0], scan_u[min(i + 1, len(scan) - 1)][0]
        res = minimize_scalar(lambda x: -width(evaluate([np.array([x])])[0]), bounds=(lo, hi), method="bounded",
                              options={"xatol": xtol})
        # Brent's bounded search stops xatol inside a bracket end; a maximum on the bound is the bound.
        candidates = [res.x, lo, hi]
        widths = [width(p) for p in evaluate([np.array([c]) for c in candidates])]
        u_opt = np.array([candidates[int(np.argmax(widths))]])
    else:
        from scipy.optimize import least_squares, minimize

        ok = [(u, p) for u, p in zip(scan_u, scan) if (residuals(p) is not None if equations else width(p) > 0)]
        if not ok:
            raise ParameterError("no design inside the bounds has the followed state in an open gap")
        bounds2 = [(0.0, 1.0)] * 2
        if len(equations) == 2:
            u0 = min(ok, key=lambda up: float(np.sum(residuals(up[1]) ** 2)))[0]

            def fun(u):
                res = residuals(evaluate([u])[0])
                return np.full(2, 1e3) if res is None else res
            sol = least_squares(fun, u0, bounds=([0, 0], [1, 1]), xtol=xtol, ftol=1e-15, gtol=1e-15,
                                diff_step=1e-7)
            u_opt = sol.x
        elif equations:
            u0 = min(ok, key=lambda up: abs(residuals(up[1])[0]) - 1e-3 * width(up[1]))[0]

            def constraint(u):
                res = residuals(evaluate([u])[0])
                return 1e3 if res is None else res[0]
            sol = minimize(lambda u: -width(evaluate([u])[0]), u0, method="SLSQP", bounds=bounds2,
                           constraints=[{"type": "eq", "fun": constraint}],
                           options={"ftol": 1e-12, "eps": 1e-7, "maxiter": 200})
            u_opt = sol.x
        else:
            u0 = max(ok, key=lambda up: width(up[1]))[0]
            sol = minimize(lambda u: -width(evaluate([u])[0]), u0, method="Nelder-Mead", bounds=bounds2,
                           options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 400})
            u_opt = sol.x
    values = to_values(u_opt)
    best = ev.evaluate([values])[0]
    if equations and residuals(best) is None:
        raise ConvergenceError("the optimiser ended where the followed state is not in the gap")
    f = state_of(best) if "states" in ev.outputs else None
    sens = _sensitivity(ev, values, vary, state_of, fixed or {})
    count[0] += 2 * len(vary)
    return DesignResult(values=values, objective=objective, state_frequency_hz=f, gap_hz=best.gap_hz,
                        position_in_gap=None if f is None or best.gap_hz is None
                        else (f - best.gap_hz[0]) / (best.gap_hz[1] - best.gap_hz[0]),
                        residual_hz=None if target_frequency_hz is None or f is None else f - target_frequency_hz,
                        sensitivity=sens, evaluations=count[0], termination=termination, state_index=state_index,
                        mpi_rank=ev.rank)


def _sensitivity(ev, values: dict, vary, state_of, fixed) -> dict:
    """Central differences (one-sided at a bound) of the state and gap edges per knob."""
    out = {}
    base = ev.evaluate([values])[0]
    for name, lo, hi in vary:
        x = values[name]
        h = SENSITIVITY_STEP * max(abs(x), 1e-300)
        a, b = max(x - h, lo), min(x + h, hi)
        pa, pb = ev.evaluate([{**values, name: a}, {**values, name: b}])
        fa, fb = (state_of(pa), state_of(pb)) if "states" in ev.outputs else (None, None)
        d_state = None if fa is None or fb is None else (fb - fa) / (b - a)
        d_lo = d_hi = None
        if pa.gap_hz is not None and pb.gap_hz is not None:
            d_lo = (pb.gap_hz[0] - pa.gap_hz[0]) / (b - a)
            d_hi = (pb.gap_hz[1] - pa.gap_hz[1]) / (b - a)
        f0 = state_of(base) if "states" in ev.outputs else None
        out[name] = {"state_hz_per_unit": d_state, "gap_lower_hz_per_unit": d_lo, "gap_upper_hz_per_unit": d_hi,
                     "log_derivative": None if d_state is None or not f0 else d_state * x / f0,
                     "exact_log_derivative": scaling_exponent(name, {**fixed, **values})}
    return out


def locate_transitions(sweep, *, cache_dir=None, comm="auto", xtol: float = 1e-10) -> list[dict]:
    """The events of a 1-D sweep (:meth:`Sweep.transitions`) located between their grid values.

    Where the gap opens or closes, Brent's method on the signed band separation (smooth through
    the closing); where a surface state leaves or enters the gap, bisection on the number of states
    of that termination.  Same cached evaluations as the sweep.

    Returns
    -------
    list of dict
        Each event of :meth:`Sweep.transitions` with ``at`` (the knob value, to ``xtol`` relative).
    """
    from scipy.optimize import brentq

    events = sweep.transitions()
    if not events:
        return []
    axis = sweep.axes[0]
    ev = Evaluator(sweep.k_pi_over_a, sweep.terminations, ("gap", "states"), fixed=sweep.fixed,
                   gap_above_band=sweep.bands_below, cache_dir=cache_dir, comm=comm)
    n = sweep.bands_below

    def point(x):
        return ev.evaluate([{axis.name: x}])[0]

    def separation(x):
        p = point(x)
        return p.band_min_hz[n] - (0.0 if n == 0 else p.band_max_hz[n - 1])

    out = []
    for e in events:
        a, b = e["between"]
        if e["event"].startswith("gap"):
            at = brentq(separation, a, b, xtol=xtol * max(abs(a), abs(b)), rtol=4 * np.finfo(float).eps)
            out.append({**e, "at": float(at)})
            continue
        t = e["event"].split(":")[0]
        count = lambda x: sum(s.termination == t for s in point(x).states)  # noqa: E731
        ca, cb = count(a), count(b)
        step = 1 if cb > ca else -1
        # One location per state: where the count first reaches ca + j (states cross one at a time).
        for level in range(ca + step, cb + step, step):
            lo, hi = a, b
            while abs(hi - lo) > xtol * max(abs(lo), abs(hi)):
                m = 0.5 * (lo + hi)
                if (count(m) - level) * step >= 0:
                    hi = m
                else:
                    lo = m
            out.append({**e, "at": float(0.5 * (lo + hi))})
    return out

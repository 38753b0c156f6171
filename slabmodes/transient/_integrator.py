"""Central differences (leapfrog) for ``y'' + c y' + H y = g(t)``, and the discrete energy it conserves (private).

Mass-scaled real-gauge form (``y = M^1/2 U^H q``, ``H = M^-1/2 U^H K U M^-1/2``, docs/model.md §7,
§9), with a diagonal mass-proportional damping ``c`` (per DOF, 1/s):

    (y+ - 2 y + y-) / dt^2 + c (y+ - y-) / (2 dt) + H y = g
    y+ = (A' y - (1 - a) y- + dt^2 g) / (1 + a),   A' = 2 I - dt^2 H,   a = c dt / 2.

One step is one sparse product accumulated into the buffer of ``y-`` (scaled in place first), the
source added on its few DOFs and, where damped, one division: no temporaries of the state size.

Energy.  The scheme conserves exactly (up to rounding) the discrete ("shadow") energy

    E(n+1/2) = 1/2 |v(n+1/2)|^2 + 1/2 y(n+1).H y(n),   v(n+1/2) = (y(n+1) - y(n)) / dt,

and with sources and damping ``E(n+1/2) - E(n-1/2) = (y(n+1) - y(n-1))/2 . (g(n) - c (y(n+1) - y(n-1))/(2 dt))``
(multiply the scheme by ``(y(n+1) - y(n-1))/2``).  It is positive for dt below the stability limit and
tends to the physical energy ``1/2 |y'|^2 + 1/2 y.H y`` as dt -> 0.  The run reports
``energy_drift = max |E(n+1/2) - W(n)| / max E`` with ``W`` the accumulated source work minus the
dissipation: 0 in exact arithmetic, with or without source and damping.  ``H y(n)`` is recovered from
the step itself, ``A' y = (1 + a) y+ + (1 - a) y- - dt^2 g``, so measuring the energy costs no product.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import NonFiniteError

__all__ = ["Integration", "integrate", "ENERGY_SAMPLES"]

#: Energy samples per run (plus the last step): enough to see a drift, at 5 vector passes each.
ENERGY_SAMPLES = 200


@dataclass(frozen=True)
class Integration:
    """What the loop produced on this rank.

    Attributes
    ----------
    recorded : ndarray, shape=(n_samples, n_recorded_local), float64
        ``y`` at the recorded local DOFs (mass-scaled), every ``every`` steps from t = 0.
    snapshots : ndarray, shape=(n_snapshots, n_local), float64
    snapshot_steps : ndarray, shape=(n_snapshots,), int
    energy_steps : ndarray, shape=(n_energy,), int
        Steps n at which ``E(n+1/2)`` was measured.
    energy : ndarray, shape=(n_energy,)
        ``E(n+1/2)`` (J per unit mass scaling: the mass-scaled form's energy is the physical one).
    work : ndarray, shape=(n_energy,)
        Source work minus dissipation up to step n.
    seconds : float
        Wall time of the loop.
    cpu_seconds : float
        CPU time of this process in the loop (on a shared machine: the work, whatever the load).
    """

    recorded: NDArray[np.float64]
    snapshots: NDArray[np.float64]
    snapshot_steps: NDArray[np.int64]
    energy_steps: NDArray[np.int64]
    energy: NDArray[np.float64]
    work: NDArray[np.float64]
    seconds: float
    cpu_seconds: float = float("nan")

    @property
    def energy_drift(self) -> float:
        scale = float(np.max(np.abs(self.energy), initial=0.0))
        if scale == 0:
            return 0.0
        return float(np.max(np.abs(self.energy - self.work)) / scale)


def integrate(op, steps: int, dt_s: float, *, source_dofs: NDArray, source_force: NDArray, profile,
              damping: NDArray | None, record_dofs: NDArray, record_every: int, record_start: int = 0,
              snapshot_steps: NDArray | None = None, energy_every: int | None = None, progress=None) -> Integration:
    """Run ``steps`` steps from rest (``y(0) = y(-dt) = 0``) on this rank's DOFs.

    Parameters
    ----------
    op : SerialOperator or PetscOperator
    source_dofs, source_force : ndarray, shape=(n_src,)
        Local DOF indices and complex mass-scaled force ``F``: ``g(t) = Re(F p(t))``.
    profile : TimeProfile
        ``p(t)`` (complex), applied with the carrier pre-warped for ``dt_s``; zero after its end.
    damping : ndarray, shape=(n_local,), or None
        ``c`` per DOF (1/s).
    record_dofs : ndarray of local indices
    record_every, record_start : int
        Record the steps ``record_start + j record_every`` (step 0 is t = 0).
    snapshot_steps : ndarray of int, optional
        Steps at which the whole local state is kept.
    energy_every : int, optional
        Measure E every this many steps (default: :data:`ENERGY_SAMPLES` times per run, and the last step).
    progress : callable(done_steps), optional
    """
    n = op.n_local
    dt2 = dt_s * dt_s
    buffers = [np.zeros(n), np.zeros(n), np.zeros(n)]  # y(n-1), y(n), spare for energy steps
    op.bind(buffers)
    prev, cur, spare = 0, 1, 2
    t = dt_s * np.arange(steps + 1)
    end_step = int(min(steps, np.ceil(profile.end_time_s(dt_s) / dt_s) + 1)) if steps else 0
    p = profile(t[:end_step + 1], dt_s)
    f_re, f_im = source_force.real.copy(), source_force.imag.copy()
    # g(t) = Re(F p) = Re F Re p - Im F Im p
    src = np.asarray(source_dofs, dtype=np.intp)
    if damping is not None and np.any(damping):
        damped = np.flatnonzero(damping).astype(np.intp)
        a_d = 0.5 * dt_s * damping[damped]
        keep_prev = np.full(n, -1.0)
        keep_prev[damped] = -(1.0 - a_d)
        inv_d = 1.0 / (1.0 + a_d)
        c_d = damping[damped]
    else:
        damped = None
    energy_every = max(1, steps // ENERGY_SAMPLES) if energy_every is None else max(1, int(energy_every))
    n_samples = 0 if record_start > steps else (steps - record_start) // record_every + 1
    rec = np.asarray(record_dofs, dtype=np.intp)
    recorded = np.zeros((n_samples, len(rec)))
    snap_steps = np.zeros(0, np.int64) if snapshot_steps is None else np.asarray(snapshot_steps, dtype=np.int64)
    snapshots = np.zeros((len(snap_steps), n))
    snap_at = {int(s): i for i, s in enumerate(snap_steps)}
    if 0 in snap_at:
        snapshots[snap_at[0]] = 0.0
    e_steps, e_vals, e_work = [], [], []
    work = 0.0
    t0, cpu0 = time.perf_counter(), time.process_time()
    for step in range(steps):
        y_prev, y_cur = buffers[prev], buffers[cur]
        measure = step % energy_every == 0 or step == steps - 1
        forced = step <= end_step and len(src)
        if measure:
            np.copyto(buffers[spare], y_prev)
        if forced:
            g = f_re * p[step].real - f_im * p[step].imag
            prev_src = y_prev[src]
        if damped is not None:
            prev_damped = y_prev[damped]
            np.multiply(y_prev, keep_prev, out=y_prev)
        else:
            np.negative(y_prev, out=y_prev)
        op.multiply_add(cur, prev)  # buffers[prev] = A' y(n) - (1 - a) y(n-1)
        y_next = y_prev
        if forced:
            y_next[src] += dt2 * g
        if damped is not None:
            y_next[damped] *= inv_d
            dy = y_next[damped] - prev_damped
            work -= float(np.sum(c_d * dy * dy)) / (4.0 * dt_s)
        if forced:
            work += 0.5 * float(g @ (y_next[src] - prev_src))
        if measure:
            e_steps.append(step)
            e_vals.append(_energy(op, y_next, y_cur, buffers[spare], dt_s, damped, a_d if damped is not None else None,
                                  src, g if forced else None))
            e_work.append(op.reduce_sum(work))
            if not np.isfinite(e_vals[-1]):
                raise NonFiniteError(f"the state became non-finite at step {step + 1} (t = {(step + 1) * dt_s:.4g} s)")
        done = step + 1 - record_start
        if done >= 0 and done % record_every == 0:
            recorded[done // record_every] = y_next[rec]
        if step + 1 in snap_at:
            snapshots[snap_at[step + 1]] = y_next
        prev, cur = cur, prev
        if progress is not None and (step + 1) % 256 == 0:
            progress(step + 1)
    seconds, cpu_seconds = time.perf_counter() - t0, time.process_time() - cpu0
    return Integration(recorded=recorded, snapshots=snapshots, snapshot_steps=snap_steps,
                       energy_steps=np.array(e_steps, dtype=np.int64), energy=np.array(e_vals),
                       work=np.array(e_work), seconds=seconds,
                       cpu_seconds=cpu_seconds)


def _energy(op, y_next, y_cur, y_prev, dt_s, damped, a_d, src, g) -> float:
    """``E(n+1/2)`` with ``H y(n)`` recovered from the step (module docstring), reduced over ranks."""
    dt2 = dt_s * dt_s
    # dt^2 H y = 2 y - A' y,  A' y = (1 + a) y+ + (1 - a) y- - dt^2 g
    dt2_hy = 2.0 * y_cur - y_next - y_prev
    if damped is not None:
        dt2_hy[damped] -= a_d * (y_next[damped] - y_prev[damped])
    if g is not None:
        dt2_hy[src] += dt2 * g
    v = y_next - y_cur
    local = 0.5 * float(v @ v) / dt2 + 0.5 * float(y_next @ dt2_hy) / dt2
    return op.reduce_sum(local)

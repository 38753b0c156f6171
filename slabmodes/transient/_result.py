"""The result of a transient run, and its record in the result files (kind ``Transient``) (private).

Arrays of the record (units in :data:`UNITS`):

==============================  =========================  ====================================
name                            shape                      meaning
==============================  =========================  ====================================
``time_s``                      (n_t,)                     sample times
``recorded_beads``              (n_rec,)                   bead indices of the sample
``recorded_positions_m``        (n_rec, 3)                 their rest positions
``recorded_field``              (n_t, n_rec, 6)            u (m) and w (rad) in the real gauge's frame
``energy_time_s``               (n_e,)                     times of the energy samples, (n + 1/2) dt
``energy_j``                    (n_e,)                     discrete energy E(n + 1/2)
``work_j``                      (n_e,)                     source work minus dissipation up to n
``dispersion_k_pi_over_a``      (n_k,)                     k_x of the space-time FFT
``dispersion_frequency_hz``     (n_f,)                     eigenfrequency of each bin (true axis)
``dispersion_sampled_frequency_hz`` (n_f,)                 the FFT's uniform axis (scheme frequency)
``dispersion_amplitude``        (n_k, n_f)                 |S(k, f)| of the recorded component
==============================  =========================  ====================================
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ._spectrum import Dispersion

__all__ = ["TransientResult", "record", "check", "build", "UNITS"]

UNITS = {"time_s": "s", "recorded_beads": "1 (bead index of the sample)", "recorded_positions_m": "m",
         "recorded_field": "m for u, rad for w (components in the real gauge's frame)", "energy_time_s": "s",
         "energy_j": "J", "work_j": "J", "dispersion_k_pi_over_a": "pi/a", "dispersion_frequency_hz": "Hz", "dispersion_sampled_frequency_hz": "Hz",
         "dispersion_amplitude": "m (|S|, summed over the tapered samples)"}

COMPONENT_NAMES = ("ux", "uy", "uz", "wx", "wy", "wz")


@dataclass(frozen=True)
class TransientResult:
    """A time-domain run: the recorded field, its energy, its space-time spectrum.

    Attributes
    ----------
    time_s : ndarray, shape=(n_t,)
    recorded_beads : ndarray, shape=(n_rec,), int
    recorded_positions_m : ndarray, shape=(n_rec, 3)
    recorded_field : ndarray, shape=(n_t, n_rec, 6)
        ``(ux, uy, uz, wx, wy, wz)`` of the recorded beads (m, rad), in the real gauge's frame
        (the physical frame for boxes and ribbons at k_y = 0).
    energy_time_s, energy_j, work_j : ndarray, shape=(n_e,)
    dispersion : Dispersion
        Space-time FFT of ``dispersion_component`` along the recorded line.
    dispersion_component : str
    dt_s : float
    steps : int
    energy_drift : float
        ``max |E - W| / max E`` (see :mod:`slabmodes.transient._integrator`).
    sample, source, recording, damping, stability, timing : dict
        JSON-ready descriptions; ``timing`` holds seconds, steps_per_s, ranks, dof, nnz, memory.
    model : dict
    snapshot_time_s : ndarray, shape=(n_snap,)
    snapshots : ndarray, shape=(n_snap, n_beads, 6) or None
        The whole field at a few times (kept in memory for VTU series; not stored in result files).
    """

    time_s: NDArray[np.float64]
    recorded_beads: NDArray[np.int64]
    recorded_positions_m: NDArray[np.float64]
    recorded_field: NDArray[np.float64]
    energy_time_s: NDArray[np.float64]
    energy_j: NDArray[np.float64]
    work_j: NDArray[np.float64]
    dispersion: Dispersion
    dispersion_component: str
    dt_s: float
    steps: int
    energy_drift: float
    sample: dict
    source: dict
    recording: dict
    damping: dict
    stability: dict
    timing: dict
    model: dict
    snapshot_time_s: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    snapshots: NDArray[np.float64] | None = None

    @property
    def steps_per_s(self) -> float:
        return float(self.timing.get("steps_per_s", float("nan")))

    def summary(self) -> dict:
        """The JSON summary of the CLI (``--json``)."""
        d = self.dispersion
        return {"dof": int(self.timing["dof"]), "steps": int(self.steps), "dt_s": self.dt_s,
                "duration_s": self.steps * self.dt_s, "steps_per_s": self.steps_per_s,
                "energy_drift": self.energy_drift, "ranks": int(self.timing.get("ranks", 1)),
                "seconds": self.timing["seconds"], "nnz": int(self.timing["nnz"]),
                "bytes_per_dof": self.timing.get("bytes_per_dof"), "stability": self.stability,
                "recorded_beads": int(len(self.recorded_beads)), "samples": int(len(self.time_s)),
                "dispersion": {"component": self.dispersion_component, "window": d.window, "pad": d.pad,
                               "frequency_bin_hz": d.frequency_bin_hz, "k_bin_pi_over_a": d.k_bin_pi_over_a,
                               "frequency_resolution_hz": d.frequency_resolution_hz,
                               "k_resolution_pi_over_a": d.k_resolution_pi_over_a},
                "sample": self.sample, "source": self.source, "recording": self.recording, "damping": self.damping}


def record(result: TransientResult) -> tuple[dict, dict, dict]:
    """``(arrays, metadata fields, units)`` of a TransientResult (module docstring)."""
    d = result.dispersion
    arrays = {"time_s": result.time_s, "recorded_beads": np.asarray(result.recorded_beads, dtype=np.int64),
              "recorded_positions_m": result.recorded_positions_m, "recorded_field": result.recorded_field,
              "energy_time_s": result.energy_time_s, "energy_j": result.energy_j, "work_j": result.work_j,
              "dispersion_k_pi_over_a": d.k_pi_over_a, "dispersion_frequency_hz": d.frequency_hz,
              "dispersion_sampled_frequency_hz": d.sampled_frequency_hz,
              "dispersion_amplitude": d.amplitude}
    fields = {"model": result.model, "sample": result.sample, "source": result.source, "recording": result.recording,
              "damping": result.damping, "stability": result.stability, "timing": result.timing,
              "dt_s": result.dt_s, "steps": result.steps, "energy_drift": result.energy_drift,
              "energy_definition": "E(n+1/2) = |y(n+1) - y(n)|^2/(2 dt^2) + y(n+1).H y(n)/2 (leapfrog shadow energy, "
                                   "mass-scaled); drift = max|E - W|/max E, W = source work - dissipation",
              "dispersion": {"component": result.dispersion_component, "window": d.window, "pad": d.pad,
                             "frequency_bin_hz": d.frequency_bin_hz, "k_bin_pi_over_a": d.k_bin_pi_over_a,
                             "frequency_resolution_hz": d.frequency_resolution_hz,
                             "k_resolution_pi_over_a": d.k_resolution_pi_over_a},
              "time_dependence": "source f(t) = Re(F p(t)); a harmonic p = exp(-i omega t)"}
    return arrays, fields, dict(UNITS)


def check(c) -> None:
    """Read-time checks of a Transient record (``c``: the result files' checker)."""
    t = c.finite("time_s")
    c.shape("time_s", (None,))
    beads = c.get("recorded_beads")
    c.shape("recorded_beads", (None,))
    if beads.dtype.kind not in "iu" or (beads.size and beads.min() < 0):
        c.fail("recorded_beads must be non-negative integers")
    c.finite("recorded_positions_m")
    c.shape("recorded_positions_m", (len(beads), 3))
    c.finite("recorded_field")
    c.shape("recorded_field", (len(t), len(beads), 6))
    te = c.finite("energy_time_s")
    c.shape("energy_time_s", (None,))
    for name in ("energy_j", "work_j"):
        c.finite(name)
        c.shape(name, (len(te),))
    k = c.finite("dispersion_k_pi_over_a")
    c.shape("dispersion_k_pi_over_a", (None,))
    f = c.finite("dispersion_frequency_hz", minimum=0.0)
    c.shape("dispersion_frequency_hz", (None,))
    c.finite("dispersion_sampled_frequency_hz", minimum=0.0)
    c.shape("dispersion_sampled_frequency_hz", (len(f),))
    c.finite("dispersion_amplitude", minimum=0.0)
    c.shape("dispersion_amplitude", (len(k), len(f)))
    c.count("steps", minimum=0)
    dt = c.meta.get("dt_s")
    if not isinstance(dt, (int, float)) or not dt > 0:
        c.fail(f"dt_s = {dt!r}, expected a number > 0")
    for key in ("sample", "source", "recording", "stability", "timing", "dispersion"):
        if not isinstance(c.meta.get(key), dict):
            c.fail(f"{key} missing from the metadata")


def build(arrays: dict, meta: dict) -> TransientResult:
    """The TransientResult of a checked record."""
    dm = meta["dispersion"]
    disp = Dispersion(k_pi_over_a=arrays["dispersion_k_pi_over_a"], frequency_hz=arrays["dispersion_frequency_hz"],
                      amplitude=arrays["dispersion_amplitude"], frequency_bin_hz=float(dm["frequency_bin_hz"]),
                      k_bin_pi_over_a=float(dm["k_bin_pi_over_a"]),
                      frequency_resolution_hz=float(dm["frequency_resolution_hz"]),
                      k_resolution_pi_over_a=float(dm["k_resolution_pi_over_a"]), window=dm["window"],
                      pad=int(dm["pad"]), sampled_frequency_hz=arrays["dispersion_sampled_frequency_hz"])
    return TransientResult(time_s=arrays["time_s"], recorded_beads=arrays["recorded_beads"],
                           recorded_positions_m=arrays["recorded_positions_m"], recorded_field=arrays["recorded_field"],
                           energy_time_s=arrays["energy_time_s"], energy_j=arrays["energy_j"], work_j=arrays["work_j"],
                           dispersion=disp, dispersion_component=dm["component"], dt_s=float(meta["dt_s"]),
                           steps=int(meta["steps"]), energy_drift=float(meta["energy_drift"]), sample=meta["sample"],
                           source=meta["source"], recording=meta["recording"], damping=meta.get("damping", {}),
                           stability=meta["stability"], timing=meta["timing"], model=meta["model"])

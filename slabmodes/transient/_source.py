"""Sources as the paper's: a line of beads along y at one layer, a phase profile along x, a time profile (private).

The force is ``f(t) = Re(F p(t))`` with a complex spatial profile ``F`` (as
:class:`slabmodes.response.PhasedSource`: ``exp(i k_x (x - x_c))`` over a tapered aperture of
columns, every bead of a driven column's line along y at the driven layer) and a complex time
profile ``p(t)``.  A harmonic ``p = exp(-i omega t)`` gives ``Re(F exp(-i omega t))``, the
package's one time dependence (:mod:`slabmodes.response.driven`), so a source with ``k_x > 0``
launches waves toward +x, and the steady state is ``drive``'s response.

Pre-warping.  Central differences advance a mode of frequency f at the sampled frequency
``f_s = arcsin(pi f dt) / (pi dt)`` (:func:`~slabmodes.transient._stability.sampled_frequency_hz`).  The
carrier (burst, harmonic, pulse centre) is therefore applied at ``f_s``: the discrete steady state of a
harmonic source is then exactly the frequency-domain response at f, and a burst excites the modes at
f, at any stable dt.  Envelopes (burst length in carrier cycles, ramp, Gaussian width) are given in
the sampled time.

Time profiles
-------------
``burst``   ``sin^2(pi t / T) exp(-i omega t)`` for ``0 <= t <= T = cycles / f`` (Hann tone burst);
``harmonic`` ``r(t) exp(-i omega t)`` with ``r = sin^2(pi t / (2 T_r))`` over ``ramp_cycles`` periods, then 1;
``pulse``   ``exp(-(t - t_0)^2 / (2 sigma^2)) exp(-i omega_c (t - t_0))``: a Gaussian whose spectrum
            has full width at half maximum ``bandwidth_hz`` around ``frequency_hz`` (0: baseband),
            ``sigma = sqrt(2 ln 2) / (pi bandwidth)``, ``t_0 = 4 sigma``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._phased_lines import FORCE_COMPONENTS, aperture_columns, aperture_profile, check_aperture_fields, default_layer
from .._validate import choice, real_number
from ..errors import ParameterError

__all__ = ["TimeProfile", "LineSource", "PROFILES", "FORCE_COMPONENTS"]

PROFILES = ("burst", "harmonic", "pulse")
#: A Gaussian pulse starts and ends 4 sigma from its centre: its amplitude there is 3.4e-4.
PULSE_HALF_WIDTH_SIGMAS = 4.0


@dataclass(frozen=True)
class TimeProfile:
    """The complex time dependence ``p(t)`` of a source (module docstring).

    Parameters
    ----------
    kind : {"burst", "harmonic", "pulse"}
    frequency_hz : float
        Carrier (burst, harmonic) or centre (pulse, >= 0) frequency.
    cycles : float
        Burst length in periods (burst; default 5).
    ramp_cycles : float
        Ramp-up length in periods (harmonic; default 10).
    bandwidth_hz : float or None
        Spectral FWHM of the pulse (pulse only; required there).
    """

    kind: str = "burst"
    frequency_hz: float = 141e3
    cycles: float = 5.0
    ramp_cycles: float = 10.0
    bandwidth_hz: float | None = None

    def __post_init__(self):
        choice("time profile", self.kind, PROFILES)
        if self.kind == "pulse":
            object.__setattr__(self, "frequency_hz", real_number("pulse centre frequency (Hz)", self.frequency_hz,
                                                                  nonnegative=True))
            if self.bandwidth_hz is None:
                raise ParameterError("a pulse needs its bandwidth (FWHM of the spectrum, Hz)")
            object.__setattr__(self, "bandwidth_hz", real_number("pulse bandwidth (Hz)", self.bandwidth_hz,
                                                                  positive=True))
        else:
            object.__setattr__(self, "frequency_hz", real_number("frequency (Hz)", self.frequency_hz, positive=True))
        object.__setattr__(self, "cycles", real_number("burst cycles", self.cycles, positive=True))
        object.__setattr__(self, "ramp_cycles", real_number("ramp cycles", self.ramp_cycles, nonnegative=True))

    @property
    def sigma_s(self) -> float:
        return float(np.sqrt(2 * np.log(2)) / (np.pi * self.bandwidth_hz))

    @property
    def end_s(self) -> float:
        """Time after which ``p = 0`` (inf for a harmonic source)."""
        if self.kind == "burst":
            return self.cycles / self.frequency_hz
        if self.kind == "pulse":
            return 2 * PULSE_HALF_WIDTH_SIGMAS * self.sigma_s
        return float("inf")

    def carrier_hz(self, dt_s: float | None) -> float:
        """The carrier applied with time step ``dt_s`` (pre-warped; None: the nominal frequency)."""
        if dt_s is None or self.frequency_hz == 0:
            return self.frequency_hz
        from ._stability import sampled_frequency_hz

        return float(sampled_frequency_hz(self.frequency_hz, dt_s))

    def end_time_s(self, dt_s: float | None = None) -> float:
        """Time after which ``p = 0`` (inf for a harmonic source), with the carrier of ``dt_s``."""
        if self.kind == "burst":
            return self.cycles / self.carrier_hz(dt_s)
        return self.end_s

    def __call__(self, t_s: NDArray, dt_s: float | None = None) -> NDArray[np.complex128]:
        """``p(t)`` at times ``t_s`` (s), complex, same shape; with ``dt_s`` the carrier is pre-warped."""
        t = np.asarray(t_s, dtype=float)
        f = self.carrier_hz(dt_s)
        omega = 2 * np.pi * f
        if self.kind == "burst":
            T = self.cycles / f
            inside = (t >= 0) & (t <= T)
            return np.where(inside, np.sin(np.pi * t / T) ** 2, 0.0) * np.exp(-1j * omega * t)
        if self.kind == "harmonic":
            ramp = self.ramp_cycles / f
            r = np.ones_like(t) if ramp == 0 else np.where(t < ramp, np.sin(0.5 * np.pi * t / ramp) ** 2, 1.0)
            return np.where(t >= 0, r, 0.0) * np.exp(-1j * omega * t)
        s = self.sigma_s
        t0 = PULSE_HALF_WIDTH_SIGMAS * s
        inside = (t >= 0) & (t <= 2 * t0)
        return np.where(inside, np.exp(-0.5 * ((t - t0) / s) ** 2), 0.0) * np.exp(-1j * omega * (t - t0))

    def to_dict(self) -> dict:
        return {"kind": self.kind, "frequency_hz": self.frequency_hz, "cycles": self.cycles,
                "ramp_cycles": self.ramp_cycles, "bandwidth_hz": self.bandwidth_hz}


@dataclass(frozen=True)
class LineSource:
    """Phased lines of beads along y at one layer (the paper's source), with a time profile.

    Parameters
    ----------
    profile : TimeProfile
    k_x_pi_over_a : float
        Phase gradient along x (pi/a), default 1.9 (the paper's); |k_x| <= 2 (the columns are a/2
        apart: larger k_x alias).  A slab sample carries its own k∥: k_x must equal its k_x, and the
        aperture does not apply (one Bloch column).
    layer : int or None
        Driven layer (0 = bottom); None: the ante-penultimate from the top, N - 3 (the paper's).
    aperture_columns : int
        Driven columns (a/2 apart), default 40; 1 is a single line (all k_x at once).
    center_column : int or None
        Aperture centre; None: the middle of the sample.
    components : tuple of str
        Of :data:`FORCE_COMPONENTS` (default ``("fz",)``).
    amplitude : float
        Peak force per bead, N (moments N m), default 1.
    taper : {"hann", "none"}
        Amplitude window over the aperture.
    """

    profile: TimeProfile = TimeProfile()
    k_x_pi_over_a: float = 1.9
    layer: int | None = None
    aperture_columns: int = 40
    center_column: int | None = None
    components: tuple = ("fz",)
    amplitude: float = 1.0
    taper: str = "hann"

    def __post_init__(self):
        if not isinstance(self.profile, TimeProfile):
            raise ParameterError(f"profile must be a TimeProfile, got {self.profile!r}")
        k = real_number("source k_x (pi/a)", self.k_x_pi_over_a)
        if abs(k) > 2:
            raise ParameterError(f"source k_x must lie in [-2, 2] pi/a (columns a/2 apart alias beyond), got {k!r}")
        object.__setattr__(self, "k_x_pi_over_a", k)
        check_aperture_fields(self)

    def driven_layer(self, sample) -> int:
        layer = default_layer(self, sample.n_layers)
        if layer >= sample.n_layers:
            raise ParameterError(f"source layer must be < {sample.n_layers} (the sample's layers 0..{sample.n_layers - 1}"
                                 f"), got {layer}")
        return layer

    def driven_columns(self, sample) -> NDArray[np.int64]:
        if sample.kind == "slab":  # one Bloch column: the aperture does not apply
            return np.zeros(1, dtype=np.int64)
        return aperture_columns(self, sample.n_columns, "sample")

    def spatial_profile(self, sample) -> tuple[NDArray[np.int64], NDArray[np.complex128]]:
        """``(dofs, F)``: the driven DOFs and their complex force in the real gauge, mass-scaled (M^-1/2 U^H f).

        Shapes (n_driven,) each.
        """
        layer = self.driven_layer(sample)
        if sample.kind == "slab":
            k = sample.k_pi_over_a
            if self.k_x_pi_over_a != k[0]:
                raise ParameterError(f"a slab sample carries its own k∥ = ({k[0]:g}, {k[1]:g}) pi/a; source k_x must "
                                     f"be {k[0]:g}, got {self.k_x_pi_over_a:g}")
            beads = np.array([layer])
            profile = np.array([self.amplitude], dtype=complex)
        else:
            columns = self.driven_columns(sample)
            ijl = sample.bead_coordinates()
            in_aperture = (ijl[:, 2] == layer) & (ijl[:, 0] >= columns[0]) & (ijl[:, 0] <= columns[-1])
            beads = np.flatnonzero(in_aperture)
            if len(beads) == 0:
                raise ParameterError(f"no bead of layer {layer} lies in the source columns {columns[0]}..{columns[-1]}")
            profile = aperture_profile(self, columns, ijl[beads, 0])
        comps = np.array([FORCE_COMPONENTS.index(c) for c in self.components])
        dofs = (6 * beads[:, None] + comps[None, :]).ravel()
        # Real gauge, mass-scaled: g = M^-1/2 U^H f (docs/model.md §7).
        scale = np.conj(sample.gauge[comps]) / np.sqrt(sample.bead_mass[comps])
        force = (profile[:, None] * scale[None, :]).ravel()
        return dofs, force

    def to_dict(self) -> dict:
        return {"profile": self.profile.to_dict(), "k_x_pi_over_a": self.k_x_pi_over_a, "layer": self.layer,
                "aperture_columns": self.aperture_columns, "center_column": self.center_column,
                "components": list(self.components), "amplitude": self.amplitude, "taper": self.taper}


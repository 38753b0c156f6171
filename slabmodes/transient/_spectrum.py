"""The space-time Fourier transform of a recorded line: the band diagram the paper's way (private).

For a field ``u(x_i, t_n)`` on beads a/2 apart along x, sampled every ``dt`` (with a taper in time
and in space and zero padding to ``pad`` times the next power of two)

    S(k, f) = | sum_i sum_n w_t(n) w_x(i) u(x_i, t_n) exp(i k x_i - i 2 pi f t_n) | ... evaluated for f >= 0,

with the sign chosen so that a wave ``Re(A exp(i (k x - omega t)))`` (the package's time dependence,
travelling toward +x for k > 0) peaks at ``(+k, +f)``.  k runs over ``[-2, 2)`` pi/a (the columns'
zone), f over ``[0, 1/(2 dt)]``.  A slab sample (one Bloch column) gives the time spectrum alone at its k_x.

Frequency axis.  The recorded oscillation of a mode is at the scheme's sampled frequency ``f_s``;
``frequency_hz`` is the eigenfrequency it belongs to, ``sin(pi f_s dt) / (pi dt)`` with the
integration step dt (exact for central differences,
:func:`~slabmodes.transient._stability.true_frequency_hz`), so the band diagram is read against the
eigen bands without a dt error; ``sampled_frequency_hz`` keeps the FFT's own uniform axis.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import choice, integer
from ..errors import ParameterError

__all__ = ["Dispersion", "space_time_spectrum", "WINDOWS"]

WINDOWS = ("hann", "none")


@dataclass(frozen=True)
class Dispersion:
    """``|S(k, f)|`` of a recorded line.

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(n_k,)
    frequency_hz : ndarray, shape=(n_f,)
        Eigenfrequency of each bin (module docstring), increasing.
    amplitude : ndarray, shape=(n_k, n_f)
        ``|S|`` in the recorded unit times samples (m for displacements).
    frequency_bin_hz, k_bin_pi_over_a : float
        Grid spacing after zero padding.
    frequency_resolution_hz, k_resolution_pi_over_a : float
        ``1/T`` and ``2/(n_x a/2)`` of the unpadded record (the Rayleigh resolution before tapering).
    window : str
    pad : int
    """

    k_pi_over_a: NDArray[np.float64]
    frequency_hz: NDArray[np.float64]
    amplitude: NDArray[np.float64]
    frequency_bin_hz: float
    k_bin_pi_over_a: float
    frequency_resolution_hz: float
    k_resolution_pi_over_a: float
    window: str
    pad: int
    sampled_frequency_hz: NDArray[np.float64] | None = None

    def peak_frequency_hz(self, k_pi_over_a: float, window_hz=None) -> float:
        """Frequency of the largest |S| in the k column nearest ``k_pi_over_a`` (inside ``window_hz``)."""
        column = self.amplitude[int(np.argmin(np.abs(self.k_pi_over_a - k_pi_over_a)))]
        f = self.frequency_hz
        inside = np.ones(len(f), bool) if window_hz is None else (f >= window_hz[0]) & (f <= window_hz[1])
        if not inside.any():
            raise ParameterError(f"no frequency bin inside {window_hz}")
        return float(f[inside][np.argmax(column[inside])])


def _taper(n: int, window: str) -> NDArray:
    if window == "none" or n < 3:
        return np.ones(n)
    return np.hanning(n)


def _padded(n: int, pad: int) -> int:
    return int(pad * 2 ** int(np.ceil(np.log2(max(n, 1)))))


def space_time_spectrum(signal: NDArray, dt_s: float, x_over_a: NDArray | None, *, window: str = "hann",
                        pad: int = 2, k_pi_over_a: float | None = None, scheme_dt_s: float | None = None) -> Dispersion:
    """``|S(k, f)|`` of ``signal`` (shape=(n_t, n_x), real) sampled every ``dt_s`` at ``x_over_a`` (n_x,).

    ``x_over_a`` must be equally spaced by 1/2 (beads a/2 apart); None (a slab: one column) needs
    ``k_pi_over_a``, the column's Bloch k_x.  ``scheme_dt_s``: the integration step, for the true
    frequency axis (None: the sampled axis is returned as it is).
    """
    choice("FFT window", window, WINDOWS)
    pad = integer("zero padding factor", pad, minimum=1)
    u = np.asarray(signal, dtype=float)
    if u.ndim != 2 or u.shape[0] < 2:
        raise ParameterError(f"the record must have shape (n_t >= 2, n_x), got {u.shape}")
    n_t, n_x = u.shape
    u = u * _taper(n_t, window)[:, None]
    n_tp = _padded(n_t, pad)
    spectrum_t = np.fft.rfft(u, n=n_tp, axis=0)  # sum_n u e^{-i 2 pi f t}
    f_sampled = np.fft.rfftfreq(n_tp, dt_s)
    if scheme_dt_s is None:
        f = f_sampled
    else:
        from ._stability import true_frequency_hz

        f = true_frequency_hz(np.minimum(f_sampled, 0.5 / scheme_dt_s), scheme_dt_s)
    if x_over_a is None:
        if n_x != 1 or k_pi_over_a is None:
            raise ParameterError("a record without positions is one Bloch column: give its k_x")
        amp = np.abs(spectrum_t).T
        k = np.array([float(k_pi_over_a)])
        return Dispersion(k_pi_over_a=k, frequency_hz=f, amplitude=amp, frequency_bin_hz=float(f_sampled[1]),
                          k_bin_pi_over_a=0.0, frequency_resolution_hz=1.0 / (n_t * dt_s),
                          k_resolution_pi_over_a=0.0, window=window, pad=pad,
                          sampled_frequency_hz=f_sampled)
    x = np.asarray(x_over_a, dtype=float)
    if x.shape != (n_x,) or (n_x > 1 and not np.allclose(np.diff(x), 0.5)):
        raise ParameterError("the recorded beads must be a/2 apart along x, in order")
    spectrum_t = spectrum_t * _taper(n_x, window)[None, :]
    n_xp = _padded(n_x, pad)
    # sum_i e^{+i k x_i}: an inverse FFT over x (times n), k = 2 pi m / (n_xp a/2) -> 4 m / n_xp in pi/a
    s = np.fft.ifft(spectrum_t, n=n_xp, axis=1) * n_xp
    s = s * np.exp(1j * np.pi * np.fft.fftfreq(n_xp, 0.5) * 2 * x[0])[None, :]  # phase of the first bead's x
    k = np.fft.fftshift(np.fft.fftfreq(n_xp, 0.5)) * 2.0  # cycles per a -> pi/a
    amp = np.abs(np.fft.fftshift(s, axes=1)).T
    return Dispersion(k_pi_over_a=k, frequency_hz=f, amplitude=amp, frequency_bin_hz=float(f_sampled[1]),
                      k_bin_pi_over_a=float(k[1] - k[0]), frequency_resolution_hz=1.0 / (n_t * dt_s),
                      k_resolution_pi_over_a=4.0 / n_x, window=window, pad=pad,
                          sampled_frequency_hz=f_sampled)

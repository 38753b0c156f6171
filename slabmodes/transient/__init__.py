"""The paper's own method in the time domain: phased line sources, transients, the space-time FFT band diagram.

A sample (:func:`box_sample`, :func:`ribbon_sample`, :func:`slab_sample`) is integrated by central
differences from rest under a :class:`LineSource` (a line of beads along y at one layer, phase
profile ``exp(i k_x x)``, a :class:`TimeProfile`: tone burst, harmonic with ramp, Gaussian pulse),
with optional mass-proportional :class:`Damping` (uniform and ``drive``'s absorbing margins).
:func:`simulate` returns a :class:`TransientResult`: the recorded field, the discrete energy the
scheme conserves and its drift, and the space-time FFT of the recorded line (:class:`Dispersion`),
drawn with the slab's eigen bands and the projected bulk by :func:`dispersion_figure`.  Runs are
serial (scipy CSR) or distributed over MPI ranks (PETSc MPIAIJ, each rank its own rows).
"""
from ._sample import TransientSample, box_sample, ribbon_sample, slab_sample, SAMPLE_KINDS
from ._stability import StabilityLimit, stability_limit
from ._source import TimeProfile, LineSource, PROFILES
from ._recording import Recording, RECORD_KINDS
from ._damping import Damping
from ._spectrum import Dispersion, space_time_spectrum
from ._result import TransientResult
from ._run import simulate
from ._figure import dispersion_figure
from ._snapshots import write_series, write_png_frames

__all__ = ["TransientSample", "box_sample", "ribbon_sample", "slab_sample", "SAMPLE_KINDS", "StabilityLimit",
           "stability_limit", "TimeProfile", "LineSource", "PROFILES", "Recording", "RECORD_KINDS", "Damping",
           "Dispersion", "space_time_spectrum", "TransientResult", "simulate", "dispersion_figure", "write_series",
           "write_png_frames"]

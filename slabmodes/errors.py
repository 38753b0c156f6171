"""Every exception slabmodes raises lives here.

They subclass built-ins so that callers can catch ``ValueError`` for bad input
and ``RuntimeError`` for numerical failures.  The library never prints or
exits: only :mod:`slabmodes.cli` turns these into a one-line message and exit
code 2.
"""
from __future__ import annotations

__all__ = [
    "SlabmodesError",
    "ParameterError",
    "BackendUnavailableError",
    "ConvergenceError",
    "CertificationError",
    "SceneError",
    "OutputError",
    "OutputBusyError",
    "MPIRankError",
    "NonFiniteError",
    "SlabmodesWarning",
    "CacheWarning",
]


class SlabmodesError(Exception):
    """Base class of every error raised by slabmodes."""


class ParameterError(SlabmodesError, ValueError):
    """An input value is out of its allowed range or of the wrong type.

    The message names the field, the bad value and what is allowed.
    """


class BackendUnavailableError(SlabmodesError, ImportError):
    """A solver backend was requested whose dependency is not installed."""


class ConvergenceError(SlabmodesError, RuntimeError):
    """An iterative eigensolver stopped before all wanted pairs converged.

    Attributes
    ----------
    partial : object
        The converged part of the result (a :class:`slabmodes.solvers.Modes`).
    """

    def __init__(self, message: str, partial=None):
        super().__init__(message)
        self.partial = partial


class CertificationError(SlabmodesError, RuntimeError):
    """A solve returned a number of modes different from the inertia count.

    Attributes
    ----------
    found : int
        Modes the eigensolver returned inside the window.
    expected : int
        Modes the window holds by Sylvester's law of inertia.
    partial : object
        What was found.
    """

    def __init__(self, message: str, found: int, expected: int, partial=None):
        super().__init__(message)
        self.found = found
        self.expected = expected
        self.partial = partial


class SceneError(SlabmodesError, ValueError):
    """A scene file is invalid (unknown key, wrong type, out-of-range value)."""


class OutputError(SlabmodesError, OSError):
    """An output cannot be written (unwritable folder, existing output)."""


class OutputBusyError(OutputError):
    """Another slabmodes process is writing the same output (it holds the output's lock)."""


class MPIRankError(SlabmodesError, RuntimeError):
    """Some rank of an MPI job failed; raised on every rank, so none waits in a collective.

    Attributes
    ----------
    rank : int
        The (first) rank that failed.
    silent : bool
        True on every rank but 0: a command line reports the failure once, from rank 0.
    """

    def __init__(self, message: str, rank: int, silent: bool = False):
        super().__init__(message)
        self.rank = rank
        self.silent = silent


class NonFiniteError(SlabmodesError, ValueError):
    """A computation produced a non-finite or out-of-range number; the message names the input behind it."""


class SlabmodesWarning(UserWarning):
    """Base class of the warnings slabmodes issues (the command line prints them as one line)."""


class CacheWarning(SlabmodesWarning):
    """A cache record was unreadable (and discarded) or the cache folder cannot be written."""

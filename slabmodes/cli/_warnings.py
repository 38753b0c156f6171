"""slabmodes' own warnings as one line on stderr: ``slabmodes: warning: ...`` (other warnings unchanged).

Under ``mpiexec`` each rank warns about what it met itself (its share of the
cache records), so the line names the rank.
"""
from __future__ import annotations

import sys
import warnings

from ..errors import SlabmodesWarning
from .._mpi import launched_ranks, launcher_rank

__all__ = ["one_line_warnings"]


def one_line_warnings() -> None:
    """Print :class:`SlabmodesWarning` as one line, without the source line Python adds."""
    default = warnings.showwarning
    ranks = launched_ranks()
    where = f" (MPI rank {launcher_rank()})" if ranks is not None and ranks != 1 else ""

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, SlabmodesWarning):
            (file or sys.stderr).write(f"slabmodes: warning: {message}{where}\n")
        else:
            default(message, category, filename, lineno, file, line)

    if getattr(warnings.showwarning, "_slabmodes", False):
        return
    show._slabmodes = True
    warnings.showwarning = show

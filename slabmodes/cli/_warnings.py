"""slabmodes' own warnings as one line on stderr: ``slabmodes: warning: ...`` (other warnings unchanged)."""
from __future__ import annotations

import sys
import warnings

from ..errors import SlabmodesWarning

__all__ = ["one_line_warnings"]


def one_line_warnings() -> None:
    """Print :class:`SlabmodesWarning` as one line, without the source line Python adds."""
    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, SlabmodesWarning):
            (file or sys.stderr).write(f"slabmodes: warning: {message}\n")
        else:
            default(message, category, filename, lineno, file, line)

    if getattr(warnings.showwarning, "_slabmodes", False):
        return
    show._slabmodes = True
    warnings.showwarning = show

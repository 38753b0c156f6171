"""The aperture of phased lines shared by the driven and transient sources (private).

:class:`slabmodes.response.PhasedSource` and :class:`slabmodes.transient.LineSource` drive the
beads of one layer over a tapered aperture of columns with ``amplitude * window * exp(i k_x (x - x_c))``
(``x_c`` the aperture centre, columns a/2 apart); the checks of those fields and the profile live here once.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._validate import choice, integer, real_number
from .errors import ParameterError

#: Driven components, in DOF order: forces (N) on u, moments (N m) on w.
FORCE_COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")
TAPERS = ("hann", "none")


def check_aperture_fields(source) -> None:
    """Check and normalise a frozen source's ``layer`` .. ``taper`` fields in place (``k_x`` excluded)."""
    if source.layer is not None:
        object.__setattr__(source, "layer", integer("source layer", source.layer, minimum=0))
    object.__setattr__(source, "aperture_columns", integer("source aperture", source.aperture_columns, minimum=1))
    if source.center_column is not None:
        object.__setattr__(source, "center_column",
                           integer("source centre column", source.center_column, minimum=0))
    comps = (source.components,) if isinstance(source.components, str) else tuple(source.components)
    if not comps:
        raise ParameterError("source components must name at least one of " + ", ".join(FORCE_COMPONENTS))
    for c in comps:
        choice("source component", c, FORCE_COMPONENTS)
    object.__setattr__(source, "components", comps)
    object.__setattr__(source, "amplitude", real_number("source amplitude", source.amplitude))
    choice("source taper", source.taper, TAPERS)


def default_layer(source, n_layers: int) -> int:
    """The layer ``source`` drives in a body of ``n_layers``: its ``layer``, or when None the ante-penultimate
    from the top, N - 3 (the paper's; 0 in a body of three layers or fewer).  The caller checks the bound."""
    return max(n_layers - 3, 0) if source.layer is None else source.layer


def aperture_columns(source, n_columns: int, owner: str) -> NDArray[np.int64]:
    """Columns of ``source``'s aperture in a body of ``n_columns`` columns, shape=(aperture_columns,).

    ``owner`` names the body in the error ("ribbon", "sample").
    """
    centre = n_columns // 2 if source.center_column is None else source.center_column
    columns = centre - source.aperture_columns // 2 + np.arange(source.aperture_columns)
    if columns[0] < 0 or columns[-1] >= n_columns:
        raise ParameterError(f"source aperture (columns {columns[0]}..{columns[-1]}) must lie inside the "
                             f"{owner}'s columns 0..{n_columns - 1}")
    return columns


def aperture_profile(source, columns: NDArray[np.int64], bead_columns: NDArray[np.int64]) -> NDArray[np.complex128]:
    """Complex force ``amplitude * window * exp(i pi k_x (x - x_c)/a)`` of beads in ``bead_columns``.

    ``columns`` is the aperture (:func:`aperture_columns`); ``bead_columns`` the column of each
    driven bead, shape=(n_beads,); returns shape=(n_beads,).
    """
    n = len(columns)
    if source.taper == "hann" and n > 1:
        # Hann window over the aperture: it suppresses the side lobes of the source's k_x spectrum.
        window = np.sin(np.pi * (bead_columns - columns[0] + 0.5) / n) ** 2
    else:
        window = np.ones(len(bead_columns))
    # Phase measured from the aperture centre, so that moving the aperture moves the field with it.
    x_over_a = 0.5 * (bead_columns - 0.5 * (columns[0] + columns[-1]))
    return source.amplitude * window * np.exp(1j * np.pi * source.k_x_pi_over_a * x_over_a)

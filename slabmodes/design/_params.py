"""The design knobs a sweep can turn, their units, their checks, and the model each set of values describes.

Two ways to describe the beads' contacts, never mixed in one design:

* **material + bridge** (the default, the paper's): Young's modulus, Poisson's
  ratio, density, bead radius and the solid bridge's radius and length as
  fractions of the bead radius; the four stiffnesses follow from
  :meth:`slabmodes.model.Stiffness.from_bridge`;
* **stiffnesses directly**: ``kn``, ``ks``, ``gt``, ``gb`` in SI units (those not
  given keep the paper's values), with density and bead radius.

``stiffness_scale`` multiplies all four stiffnesses in either description (a
uniform scaling, whose effect on every frequency is exactly ``sqrt(s)``).

Why most knobs are cheap (the reduction a sweep uses): with the rotations
measured as ``r_b w`` the energy is ``K_N`` times a function of the three ratios
``K_S/K_N``, ``G_T/(K_N r_b^2)``, ``G_B/(K_N r_b^2)``, and the kinetic energy is
``m_b`` times a fixed form (``I_b = (2/5) m_b r_b^2``), while k∥ is measured in
pi/a.  So every frequency is ``sqrt(K_N/m_b)`` times a function of those three
ratios only.  With solid bridges the ratios are ``1/(2+2 nu)``,
``rho_s^2/(4+4 nu)`` and ``rho_s^2/4`` (``rho_s = r_s/r_b``): Young's modulus,
density, bead radius and bridge length only rescale the spectrum
(``f ~ sqrt(E/rho) rho_s / (r_b sqrt(lambda_s))``), and the shape of the
spectrum (where the surface state sits inside the gap) depends on Poisson's
ratio and the bridge radius alone.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["PARAMETERS", "Parameter", "DIRECT_STIFFNESS", "MATERIAL_ONLY", "check_value", "check_names",
           "model_of", "default_values", "reduced_form", "scaling_exponent"]


@dataclass(frozen=True)
class Parameter:
    """One sweepable design knob.

    Attributes
    ----------
    name : str
        As written on the command line and in scenes.
    unit : str
    default : float or None
        The paper's value (None for a stiffness: it follows from the bridge unless set).
    description : str
    """

    name: str
    unit: str
    default: float | None
    description: str


PARAMETERS = {p.name: p for p in (
    Parameter("bridge_radius", "1 (r_s / r_b)", 1.0 / 20.0, "solid bridge radius as a fraction of the bead radius"),
    Parameter("bridge_length", "1 (h_s / r_b)", 1.0 / 50.0, "solid bridge length as a fraction of the bead radius"),
    Parameter("youngs_modulus", "Pa", 200e9, "Young's modulus of the bead and bridge material"),
    Parameter("poisson_ratio", "1", 0.3, "Poisson's ratio of the material, in (-1, 0.5)"),
    Parameter("density", "kg/m^3", 7.7e3, "bead density"),
    Parameter("bead_radius", "m", 5e-3, "bead radius r_b (the bridge scales with it)"),
    Parameter("kn", "N/m", None, "normal contact stiffness K_N"),
    Parameter("ks", "N/m", None, "shear contact stiffness K_S"),
    Parameter("gt", "N m/rad", None, "torsion contact stiffness G_T"),
    Parameter("gb", "N m/rad", None, "bending contact stiffness G_B"),
    Parameter("stiffness_scale", "1", 1.0, "common factor of all four stiffnesses"),
)}

#: Knobs that give a stiffness directly.
DIRECT_STIFFNESS = ("kn", "ks", "gt", "gb")
#: Knobs that only make sense through the bridge formulas.
MATERIAL_ONLY = ("bridge_radius", "bridge_length", "youngs_modulus", "poisson_ratio")


def default_values() -> dict:
    """``{name: paper value}`` of every knob that has one."""
    return {name: p.default for name, p in PARAMETERS.items() if p.default is not None}


def check_value(name: str, value) -> float:
    """``value`` as a float valid for knob ``name``, or a ParameterError naming both.

    Every knob must be a finite number > 0, except ``poisson_ratio``, which must lie in (-1, 0.5).
    """
    if name not in PARAMETERS:
        import difflib

        close = difflib.get_close_matches(str(name), list(PARAMETERS), n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ParameterError(f"unknown design parameter {name!r}{hint} (known: {', '.join(PARAMETERS)})")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(x):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    if name == "poisson_ratio":
        if not -1.0 < x < 0.5:
            raise ParameterError(f"poisson_ratio must lie in (-1, 0.5), got {x!r}")
    elif not x > 0:
        raise ParameterError(f"{name} must be > 0, got {x!r}")
    return x


def check_names(names) -> tuple[str, ...]:
    """The knob names of one design (varied and fixed), checked to be known and not to mix descriptions."""
    names = tuple(names)
    for n in names:
        if n not in PARAMETERS:
            check_value(n, 1.0)  # raises with the did-you-mean
    direct = [n for n in names if n in DIRECT_STIFFNESS]
    material = [n for n in names if n in MATERIAL_ONLY]
    if direct and material:
        raise ParameterError(f"give the stiffnesses directly ({', '.join(direct)}) or through the material and "
                             f"bridge ({', '.join(material)}), not both")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(f"design parameter {dup[0]!r} is given twice")
    return names


def model_of(values: dict):
    """The :class:`GranularModel` of one design point.

    Parameters
    ----------
    values : dict
        ``{knob: value}``; knobs not given take the paper's values.

    Returns
    -------
    GranularModel
    """
    from ..model import Bridge, GranularModel, Material, Stiffness

    check_names(values)
    v = default_values()
    v.update({name: check_value(name, x) for name, x in values.items()})
    material = Material(v["youngs_modulus"], v["poisson_ratio"], v["density"])
    s = Stiffness.from_bridge(material, v["bead_radius"], Bridge(v["bridge_radius"], v["bridge_length"]))
    k = dict(zip(DIRECT_STIFFNESS, s.as_tuple()))
    k.update({name: v[name] for name in DIRECT_STIFFNESS if name in values})
    scale = v["stiffness_scale"]
    return GranularModel(radius=v["bead_radius"], density=v["density"],
                         stiffness=Stiffness(*(scale * k[n] for n in DIRECT_STIFFNESS)))


#: Significant digits kept in the stiffness ratios: designs equal to that precision share one
#: evaluation (a Young's-modulus sweep has one ratio triple to rounding), at a relative frequency
#: change below 1e-12, under the accuracy of the surface-state roots.
RATIO_DIGITS = 12


def reduced_form(model) -> tuple[tuple[float, float, float], float]:
    """``((K_S/K_N, G_T/(K_N r_b^2), G_B/(K_N r_b^2)), sqrt(K_N/m_b))`` of a model (module docstring).

    Every frequency of the model is the second number (rad/s) times a function of the
    three ratios (rounded to :data:`RATIO_DIGITS` significant digits).
    """
    k_n, k_s, g_t, g_b = model.stiffness.as_tuple()
    r2 = model.radius ** 2
    ratios = tuple(float(f"{x:.{RATIO_DIGITS - 1}e}") for x in (k_s / k_n, g_t / (k_n * r2), g_b / (k_n * r2)))
    return ratios, math.sqrt(k_n / model.mass)


def scaling_exponent(name: str, values: dict) -> float | None:
    """Exact ``d ln f / d ln p`` of every frequency for a knob that only rescales the spectrum, else None.

    Material + bridge: ``f ~ sqrt(E / rho) / (r_b sqrt(h_s/r_b))``; directly given stiffnesses:
    ``stiffness_scale`` (1/2) and density (-1/2) only.
    """
    direct = any(n in DIRECT_STIFFNESS for n in values)
    exact = {"stiffness_scale": 0.5, "density": -0.5}
    if not direct:
        exact.update(youngs_modulus=0.5, bead_radius=-1.0, bridge_length=-0.5)
    return exact.get(name)


def grid_values(name: str, start, stop, count, log: bool = False) -> np.ndarray:
    """``count`` values of knob ``name`` from ``start`` to ``stop`` (linear or geometric), all checked."""
    start, stop = check_value(name, start), check_value(name, stop)
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ParameterError(f"COUNT of {name} must be an integer >= 1, got {count!r}")
    if log:
        if not (start > 0 and stop > 0):
            raise ParameterError(f"a log grid of {name} needs values > 0, got {start!r} .. {stop!r}")
        values = np.geomspace(start, stop, int(count))
    else:
        values = np.linspace(start, stop, int(count))
    for x in values:
        check_value(name, x)
    return values

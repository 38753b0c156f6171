"""Bead material, solid bridge and the four contact stiffnesses (docs/model.md §3)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .._numeric_range import check_model_scales, check_scale
from .._validate import real_number

__all__ = ["Material", "Bridge", "Stiffness", "GranularModel", "paper_model"]


@dataclass(frozen=True)
class Material:
    """Elastic bead material.

    Parameters
    ----------
    young_modulus : float
        Young's modulus E in Pa (default 200 GPa, stainless steel).
    poisson_ratio : float
        Poisson's ratio, in (-1, 0.5) (default 0.3).
    density : float
        Mass density in kg/m^3 (default 7.7e3).
    """

    young_modulus: float = 200e9
    poisson_ratio: float = 0.3
    density: float = 7.7e3

    def __post_init__(self):
        object.__setattr__(self, "young_modulus", real_number("young_modulus", self.young_modulus, positive=True))
        nu = real_number("poisson_ratio", self.poisson_ratio)
        if not -1.0 < nu < 0.5:
            raise _err(f"poisson_ratio must lie in (-1, 0.5), got {nu!r}")
        object.__setattr__(self, "poisson_ratio", nu)
        object.__setattr__(self, "density", real_number("density", self.density, positive=True))


@dataclass(frozen=True)
class Bridge:
    """Solid bridge between two beads, sizes relative to the bead radius.

    The paper uses ``r_s = r_b/20`` and ``h_s = r_b/50``.
    """

    radius_ratio: float = 1.0 / 20.0
    length_ratio: float = 1.0 / 50.0

    def __post_init__(self):
        object.__setattr__(self, "radius_ratio", real_number("bridge radius_ratio", self.radius_ratio, positive=True))
        object.__setattr__(self, "length_ratio", real_number("bridge length_ratio", self.length_ratio, positive=True))


@dataclass(frozen=True)
class Stiffness:
    """The four linear contact stiffnesses (docs/model.md §2).

    Parameters
    ----------
    normal : float
        K_N in N/m (stretching), > 0.
    shear : float
        K_S in N/m (sliding), >= 0.
    torsion : float
        G_T in N m/rad (twisting), >= 0.
    bending : float
        G_B in N m/rad (rolling), >= 0.
    """

    normal: float
    shear: float
    torsion: float
    bending: float

    def __post_init__(self):
        object.__setattr__(self, "normal", real_number("K_N (normal stiffness)", self.normal, positive=True))
        object.__setattr__(self, "shear", real_number("K_S (shear stiffness)", self.shear, nonnegative=True))
        object.__setattr__(self, "torsion", real_number("G_T (torsion stiffness)", self.torsion, nonnegative=True))
        object.__setattr__(self, "bending", real_number("G_B (bending stiffness)", self.bending, nonnegative=True))

    @classmethod
    def from_bridge(cls, material: Material, bead_radius: float, bridge: Bridge = Bridge()) -> "Stiffness":
        """Stiffnesses of a cylindrical solid bridge (Brendel et al. 2011, the paper's Methods).

        ``K_N = pi E r_s^2 / h_s``, ``K_S = K_N / (2 + 2 nu)``,
        ``G_T = K_S r_s^2 / 2``, ``G_B = K_N r_s^2 / 4``.
        """
        r_b = real_number("radius", bead_radius, positive=True)
        r_s = bridge.radius_ratio * r_b
        h_s = bridge.length_ratio * r_b
        k_n = math.pi * material.young_modulus * r_s**2 / h_s
        k_s = k_n / (2.0 + 2.0 * material.poisson_ratio)
        return cls(normal=k_n, shear=k_s, torsion=k_s * r_s**2 / 2.0, bending=k_n * r_s**2 / 4.0)

    def as_tuple(self) -> tuple[float, float, float, float]:
        """``(K_N, K_S, G_T, G_B)`` in SI units."""
        return (self.normal, self.shear, self.torsion, self.bending)


def _err(msg):
    from ..errors import ParameterError

    return ParameterError(msg)


@dataclass(frozen=True)
class GranularModel:
    """Monodisperse FCC packing of spherical beads with linear contacts.

    Parameters
    ----------
    radius : float
        Bead radius r_b in m (default 5 mm).
    density : float
        Bead density in kg/m^3 (default 7.7e3).
    stiffness : Stiffness
        Contact stiffnesses; default: the paper's steel beads with solid
        bridges (K_N = 3.9e8 N/m, K_S = 1.5e8 N/m, G_T = 4.7, G_B = 6.1 N m/rad).
    """

    radius: float = 5e-3
    density: float = 7.7e3
    stiffness: Stiffness = field(default=None)  # filled from the paper's bridge when None

    def __post_init__(self):
        object.__setattr__(self, "radius", real_number("radius", self.radius, positive=True))
        object.__setattr__(self, "density", real_number("density", self.density, positive=True))
        check_scale("radius", self.radius, "radius")  # before the bridge squares it
        if self.stiffness is None:
            object.__setattr__(self, "stiffness", Stiffness.from_bridge(Material(), self.radius))
        elif not isinstance(self.stiffness, Stiffness):
            raise _err(f"stiffness must be a Stiffness, got {self.stiffness!r}")
        # Scales beyond about 1e+-75 overflow or underflow inside the solvers (slabmodes._numeric_range).
        check_model_scales(self.radius, self.density, self.stiffness)

    @classmethod
    def from_material(cls, material: Material = Material(), radius: float = 5e-3, bridge: Bridge = Bridge()) -> "GranularModel":
        """Model of beads of ``material`` joined by solid bridges."""
        return cls(radius=radius, density=material.density, stiffness=Stiffness.from_bridge(material, radius, bridge))

    @property
    def mass(self) -> float:
        """Bead mass ``rho (4/3) pi r_b^3`` in kg."""
        return self.density * 4.0 / 3.0 * math.pi * self.radius**3

    @property
    def inertia(self) -> float:
        """Moment of inertia ``(2/5) m_b r_b^2`` in kg m^2."""
        return 0.4 * self.mass * self.radius**2

    @property
    def lattice_constant(self) -> float:
        """Conventional cubic lattice constant ``a = 2 sqrt(2) r_b`` in m."""
        return 2.0 * math.sqrt(2.0) * self.radius

    @property
    def rotational_gamma_hz(self) -> float:
        """Exact frequency of the triply degenerate rotational mode at Gamma, Hz.

        ``omega^2 = 16 K_S r_b^2 / I_b`` (docs/model.md §4).
        """
        return math.sqrt(16.0 * self.stiffness.shear * self.radius**2 / self.inertia) / (2.0 * math.pi)

    def to_dict(self) -> dict:
        """Parameters as a flat JSON-friendly dict in SI units."""
        k_n, k_s, g_t, g_b = self.stiffness.as_tuple()
        return {"radius_m": self.radius, "density_kg_m3": self.density, "K_N_N_per_m": k_n,
                "K_S_N_per_m": k_s, "G_T_Nm_per_rad": g_t, "G_B_Nm_per_rad": g_b}

    @classmethod
    def from_dict(cls, d: dict) -> "GranularModel":
        """Inverse of :meth:`to_dict`."""
        return cls(radius=d["radius_m"], density=d["density_kg_m3"],
                   stiffness=Stiffness(d["K_N_N_per_m"], d["K_S_N_per_m"], d["G_T_Nm_per_rad"], d["G_B_Nm_per_rad"]))


def paper_model() -> GranularModel:
    """The paper's parameters: 5 mm stainless-steel beads with solid bridges."""
    return GranularModel()

"""Surface physics: where modes live, how deep they reach, which are topological."""
from .localization import layer_energy, surface_weights

__all__ = ["layer_energy", "surface_weights"]

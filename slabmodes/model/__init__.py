"""What is simulated: bead material, contact stiffnesses, the contact law."""
from .materials import Bridge, GranularModel, Material, Stiffness, paper_model
from .contact import contact_element, contact_operators

__all__ = [
    "Material",
    "Bridge",
    "Stiffness",
    "GranularModel",
    "paper_model",
    "contact_element",
    "contact_operators",
]

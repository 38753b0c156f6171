"""slabmodes: vibration eigenmodes of finite slabs of FCC granular metamaterials."""
__version__ = "0.1.0"

"""Built-in scenes (package data): ``slabmodes run --list`` names them, ``slabmodes run NAME`` runs one."""

__all__: list[str] = []  # package data (TOML files), no Python names

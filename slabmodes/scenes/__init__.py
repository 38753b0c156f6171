"""Built-in scenes (package data): ``slabmodes run --list`` names them, ``slabmodes run NAME`` runs one."""

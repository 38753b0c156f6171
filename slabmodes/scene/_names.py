"""File names of a scene's per-slab products (a leaf: the stages and the schema both name files)."""
from __future__ import annotations

import re
from pathlib import Path

__all__ = ["_slug", "per_slab_names"]


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", label).strip("-").lower() or "slab"


def per_slab_names(file: str, labels: list[str]) -> list[str]:
    """``bands.npz`` for one slab; ``bands-<label>.npz`` for each of several."""
    if len(labels) == 1:
        return [file]
    p = Path(file)
    return [str(p.with_name(f"{p.stem}-{_slug(lab)}{p.suffix}")) for lab in labels]

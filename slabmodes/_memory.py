"""Memory estimates made before allocating, so a too-large problem is refused with its numbers (private)."""
from __future__ import annotations

import os

from .errors import ParameterError

__all__ = ["BYTES_PER_LAYER", "available_bytes", "check_layers_fit"]

#: Peak resident memory per slab layer of a certified window solve: 0.5 GB at 1e5 layers for the
#: gap window 138.5-145.4 kHz (benchmarks/bench_solvers.py, README); the finalized slab alone takes
#: 1.8 kB per layer.  Windows holding many modes need more (their vectors: 48 N bytes per mode).
BYTES_PER_LAYER = 5.5e3


def available_bytes() -> float:
    """Memory the system can give now: MemAvailable of /proc/meminfo, else the physical memory."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def check_layers_fit(layers: int, what: str = "slab") -> None:
    """Refuse a slab whose estimated solve memory exceeds what the machine has, naming both numbers."""
    need, have = BYTES_PER_LAYER * float(layers), available_bytes()
    if need > have:
        raise ParameterError(f"a {layers:g}-layer {what} needs about {need / 1e9:.3g} GB "
                             f"({BYTES_PER_LAYER / 1e3:g} kB per layer) but {have / 1e9:.3g} GB are available")

"""Remake the README's pictures (meshes/example/) from the current code.

* ``fig2-surface-states.png``: the band plot of the built-in scene ``fig2-surface-states`` (the
  paper's Fig. 2: a 60-layer free slab along Γ̄–X̄, the gap zoomed beside it);
* ``surface-state-141kHz.png``: that scene's render of the top member of the 140.956 kHz pair at
  k∥ = (1.9, 0) π/a (its first exported mode);
* ``surface-state-k1.9-141kHz.vtu``: ``slabmodes export`` of the same state on a 12-layer slab
  over 4 × 4 cells (the command in meshes/example/README.md).

The scene runs into a temporary folder, so every picture is drawn by today's code (its k-point
solves may come from the cache, keyed by the package sources: 2-10 minutes on a loaded 2-core
machine without one).

Run: .venv/bin/python examples/make_readme_images.py [--dest meshes/example]
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from slabmodes.cli import main as slabmodes

REPO = Path(__file__).resolve().parents[1]
#: The scene's file -> the README's name for it.
PICTURES = {"surface-states.png": "fig2-surface-states.png", "modes/mode-00-140.956kHz.png": "surface-state-141kHz.png"}
#: The example mode shape for ParaView (meshes/example/README.md says how it was made).
EXPORT = ["export", "--layers", "12", "--k", "1.9", "0", "--frequency", "141", "--surface", "top", "--cells", "4", "4",
          "--format", "vtu", "--name", "surface-state-k1.9-141kHz", "--overwrite", "--quiet"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dest", type=Path, default=REPO / "meshes" / "example", help="folder of the pictures")
    args = parser.parse_args(argv)
    args.dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "fig2"
        code = slabmodes(["run", "fig2-surface-states", "--output", str(out), "--quiet"])
        if code:
            return code
        for made, name in PICTURES.items():
            if not (out / made).is_file():
                print(f"the scene made no {made}: its outputs changed, update PICTURES", file=sys.stderr)
                return 1
            shutil.copyfile(out / made, args.dest / name)
            print(f"wrote {args.dest / name}")
    return slabmodes(EXPORT + ["--output", str(args.dest)])


if __name__ == "__main__":
    sys.exit(main())

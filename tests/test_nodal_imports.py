"""The nodal package's import graph: no circle, imports only point down, one public door.

Read from the source with ``ast`` (function-local imports included), so a
circle hidden inside a function is found as well.  Library code outside
``slabmodes/analysis/nodal/`` may import only the package itself, and only
names of its ``__all__``.  Tests may also reach the private kernels directly
(``_core``, ``_sheets``, ``_grid``, ``_symmetry``) to test them as units.
"""
import ast
import graphlib
from pathlib import Path

import pytest

import slabmodes
from slabmodes.analysis import nodal

ROOT = Path(slabmodes.__file__).parent
PACKAGE = "slabmodes.analysis.nodal"
#: Lower layers first; a module may import only modules of lower layers.
LAYERS = [["_symmetry"], ["_types", "_core", "_grid"], ["_sheets", "_copies", "_segments"],
          ["planes", "offplane", "face", "census", "junctions", "chains", "topology"], ["__init__"]]
LAYER = {name: depth for depth, names in enumerate(LAYERS) for name in names}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(source: str, module: str, is_package: bool) -> list[tuple[str, list[str]]]:
    """Every import of a module's source: ``(absolute module, names imported from it)``."""
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            names = [alias.name for alias in node.names]
            out.append((target, names))
            if target == PACKAGE:  # ``from . import _core`` imports the submodule _core
                out += [(f"{target}.{name}", []) for name in names if name in LAYER]
    return out


def _package_graph(sources: dict[str, str]) -> dict[str, set[str]]:
    """``module short name -> short names of the package modules it imports``."""
    graph = {}
    for short, source in sources.items():
        module = PACKAGE if short == "__init__" else f"{PACKAGE}.{short}"
        deps = set()
        for target, _ in _imports(source, module, short == "__init__"):
            if target.startswith(PACKAGE + "."):
                deps.add(target[len(PACKAGE) + 1:].split(".")[0])
        graph[short] = deps - {short}
    return graph


def _layer_violations(graph: dict[str, set[str]]) -> list[str]:
    return [f"{a} imports {b}" for a, deps in graph.items() for b in deps if LAYER[b] >= LAYER[a]]


def _private_reaches(source: str, module: str, is_package: bool) -> list[str]:
    """Imports of the nodal package other than ``from slabmodes.analysis.nodal import <public name>``."""
    bad = []
    for target, names in _imports(source, module, is_package):
        if target.startswith(PACKAGE + "."):
            bad.append(target)
        elif target == PACKAGE:
            bad += [f"{PACKAGE}.{name}" for name in names if name not in nodal.__all__]
    return bad


def _package_sources() -> dict[str, str]:
    folder = ROOT / "analysis" / "nodal"
    return {p.stem: p.read_text(encoding="utf-8") for p in sorted(folder.glob("*.py"))}


def test_every_module_of_the_package_has_a_layer():
    assert set(_package_sources()) == set(LAYER)


def test_package_imports_have_no_circle_and_point_down():
    graph = _package_graph(_package_sources())
    list(graphlib.TopologicalSorter(graph).static_order())  # raises CycleError on a circle
    assert _layer_violations(graph) == []
    assert graph["chains"] >= {"_core", "_copies", "_grid"} and graph["_grid"] == set()  # the graph was read


def test_package_imports_nothing_above_analysis():
    for short, source in _package_sources().items():
        module = PACKAGE if short == "__init__" else f"{PACKAGE}.{short}"
        targets = {t for t, _ in _imports(source, module, short == "__init__")}
        assert not {t for t in targets if t.startswith(("slabmodes.io", "slabmodes.cli", "slabmodes.scene"))}, short


def test_library_reaches_the_package_only_through_its_init():
    folder = ROOT / "analysis" / "nodal"
    checked = 0
    for path in sorted(ROOT.rglob("*.py")):
        if folder in path.parents:
            continue
        source = path.read_text(encoding="utf-8")
        if "nodal" not in source:
            continue
        checked += 1
        assert _private_reaches(source, _module_name(path), path.name == "__init__.py") == [], path
    assert checked >= 4  # analysis/__init__, cli/nodal, io/nodal_plots, scene: the callers were read


def test_checks_are_not_vacuous():
    """A circle, an upward import and a private reach are each caught."""
    circular = {"_symmetry": "from ._types import NodalRing\n", "_types": "from ._symmetry import point_group\n"}
    graph = _package_graph(circular)
    with pytest.raises(graphlib.CycleError):
        list(graphlib.TopologicalSorter(graph).static_order())
    assert _layer_violations(_package_graph({"_core": "def f():\n    from .chains import ring_contacts\n",
                                             "chains": ""})) == ["_core imports chains"]
    assert _private_reaches("from ..analysis.nodal._core import dynamical\n", "slabmodes.io.x", False) == \
        [f"{PACKAGE}._core"]
    assert _private_reaches("from ..analysis.nodal import _core\n", "slabmodes.io.x", False) != []
    assert _private_reaches("from ..analysis.nodal import find_nodal_rings\n", "slabmodes.io.x", False) == []


def test_init_exports_only_what_exists():
    assert all(hasattr(nodal, name) for name in nodal.__all__)
    assert not [name for name in nodal.__all__ if name.startswith("_")]

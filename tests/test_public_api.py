import doctest
import importlib
import pkgutil

import pytest

import slabmodes

#: Every public subpackage and top-level module of slabmodes (found, not listed: a new one is covered).
PUBLIC = sorted(m.name for m in pkgutil.iter_modules(slabmodes.__path__) if not m.name.startswith("_"))


def test_star_import_exports_exactly_all():
    ns = {}
    exec("from slabmodes import *", ns)
    exported = {k for k in ns if k != "__builtins__"}
    assert exported == set(slabmodes.__all__)
    for name in slabmodes.__all__:
        assert hasattr(slabmodes, name), name


def test_every_subpackage_is_covered():
    assert {"design", "finite", "model", "lattice", "assembly", "solvers", "analysis", "io", "scene"} <= set(PUBLIC)


@pytest.mark.parametrize("sub", PUBLIC)
def test_subpackage_declares_all_and_star_import_exports_exactly_it(sub):
    mod = importlib.import_module(f"slabmodes.{sub}")
    assert isinstance(getattr(mod, "__all__", None), (list, tuple)), f"slabmodes.{sub} has no __all__"
    for name in mod.__all__:
        assert hasattr(mod, name), f"slabmodes.{sub}.{name}"
    ns = {}
    exec(f"from slabmodes.{sub} import *", ns)
    assert {k for k in ns if k != "__builtins__"} == set(mod.__all__)


def test_package_docstring_example_runs():
    failures, _ = doctest.testmod(slabmodes, verbose=False)
    assert failures == 0


def test_solve_function_and_solvers_subpackage_do_not_shadow_each_other():
    import slabmodes.solvers as solvers

    assert callable(slabmodes.solve) and slabmodes.solve is solvers.solve
    assert importlib.import_module("slabmodes.solvers").solve_path is slabmodes.solve_path

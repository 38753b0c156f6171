import doctest
import importlib

import slabmodes


def test_star_import_exports_exactly_all():
    ns = {}
    exec("from slabmodes import *", ns)
    exported = {k for k in ns if k != "__builtins__"}
    assert exported == set(slabmodes.__all__)
    for name in slabmodes.__all__:
        assert hasattr(slabmodes, name), name


def test_subpackage_all_names_exist():
    for sub in ("model", "lattice", "assembly", "solvers", "analysis", "io", "scene", "response", "units", "errors"):
        mod = importlib.import_module(f"slabmodes.{sub}")
        for name in getattr(mod, "__all__", []):
            assert hasattr(mod, name), f"slabmodes.{sub}.{name}"


def test_package_docstring_example_runs():
    failures, _ = doctest.testmod(slabmodes, verbose=False)
    assert failures == 0


def test_solve_function_and_solvers_subpackage_do_not_shadow_each_other():
    import slabmodes.solvers as solvers

    assert callable(slabmodes.solve) and slabmodes.solve is solvers.solve
    assert importlib.import_module("slabmodes.solvers").solve_path is slabmodes.solve_path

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
    for sub in ("model", "lattice", "assembly", "solve", "analysis", "units", "errors"):
        mod = importlib.import_module(f"slabmodes.{sub}")
        for name in getattr(mod, "__all__", []):
            assert hasattr(mod, name), f"slabmodes.{sub}.{name}"


def test_package_docstring_example_runs():
    failures, _ = doctest.testmod(slabmodes, verbose=False)
    assert failures == 0

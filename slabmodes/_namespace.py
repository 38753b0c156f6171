"""Lazy package namespaces (PEP 562): a package's public names imported from their modules on first use (private).

A package keeps ``_EXPORTS = {public name: module of the package}`` and writes::

    def __getattr__(name):
        return lazy_attribute(__name__, __path__, _EXPORTS, globals(), name)

so that importing the package imports none of its modules; the first use of a name imports the one
module that defines it.
"""
from __future__ import annotations

import importlib

__all__ = ["lazy_attribute", "lazy_dir"]


def lazy_attribute(package: str, path, exports: dict, namespace: dict, name: str):
    """``package.name``: imported from its module in ``exports`` and kept in ``namespace`` (looked up once),
    or a submodule (``path``: the package's ``__path__``) not imported yet; AttributeError otherwise."""
    module = exports.get(name)
    if module is None:
        import pkgutil

        if name in {info.name for info in pkgutil.iter_modules(path)}:  # a submodule not imported yet
            return importlib.import_module(f".{name}", package)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", package), name)
    namespace[name] = value  # looked up once
    return value


def lazy_dir(namespace: dict, public) -> list[str]:
    """``dir()`` of a lazy package: what it holds now and every public name."""
    return sorted(set(namespace) | set(public))

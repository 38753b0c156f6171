"""meshio's ``write_read`` (tests/helpers.py there): write a copy of the input, check that writing left the
input unchanged, read it back."""
from __future__ import annotations

import copy
import dataclasses

import numpy as np


def assert_equal_objects(a, b, where="object") -> None:
    """Deep equality of results: dataclasses field by field, arrays bit for bit (dtype kind and shape too)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape and a.dtype.kind == b.dtype.kind, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            assert_equal_objects(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), where
        for key in a:
            assert_equal_objects(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_equal_objects(x, y, f"{where}[{i}]")
    elif hasattr(a, "__dict__") and not callable(a) and type(a).__module__.startswith("slabmodes"):
        assert type(a) is type(b), where
        assert_equal_objects(vars(a), vars(b), where)
    else:
        assert a == b, where


def write_read(write, read, obj, path, **write_options):
    """``write(path, obj, **write_options)`` on a deep copy, assert ``obj`` unchanged by it, return ``read(path)``."""
    original = copy.deepcopy(obj)
    written = write(path, obj, **write_options)
    assert_equal_objects(obj, original, "input after writing")
    return read(written if written is not None else path)

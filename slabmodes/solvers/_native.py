"""The compiled banded kernels of the sector engine (``_ckernels.c``), loaded through ctypes.

The C file is built once, when the package is installed (``setup.py``: an optional setuptools
extension, put in this folder), and only loaded here: nothing is compiled at run time, and the
library is taken from the package's own folder, never from a cache another user could write.
Without it (no C compiler at install time) :func:`kernels` returns None and the sector engine
solves each symmetry sector by LAPACK (:mod:`._layered`).

A shared library loads in about a millisecond, and its ctypes calls release the GIL (the
sectors of a thick slab run side by side on two cores).
"""
from __future__ import annotations

import ctypes
import functools
import importlib.machinery
from pathlib import Path

import numpy as np

__all__ = ["kernels", "library", "library_path", "address_call"]

_P, _i64, _f64 = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double


def library_path() -> Path | None:
    """Where the installed build of ``_ckernels.c`` is (next to this module), or None."""
    here = Path(__file__).parent
    return next((here / f"_ckernels{suffix}" for suffix in importlib.machinery.EXTENSION_SUFFIXES
                 if (here / f"_ckernels{suffix}").is_file()), None)


@functools.lru_cache(maxsize=None)
def library() -> ctypes.CDLL | None:
    """The loaded C library, or None when the package was installed without it."""
    path = library_path()
    if path is None:
        return None
    try:
        lib = ctypes.CDLL(str(path))  # CDLL calls release the GIL: sectors run on both cores
    except OSError:
        return None
    # every array is passed as a raw address (``ndarray.ctypes.data``, checked by _dp/_ip first): a
    # microsecond less per argument than ``data_as`` casts, on calls made thousands of times a path
    for name, restype, argtypes in (
            ("sm_ldl", _i64, [_P, _i64, _i64, _f64, _P, _P, _P]),
            ("sm_ldl_solve", None, [_P, _i64, _i64, _P]),
            ("sm_matvec", None, [_P, _i64, _i64, _P, _P]),
            ("sm_vectors_for", _i64, [_P, _i64, _i64, _P, _i64, _f64, _f64, _f64, _i64, _P, _P, _i64, _P, _P, _P]),
            ("sm_window_pairs", _i64, [_P, _i64, _i64, _f64, _f64, _i64, _i64, _f64, _f64, _f64, _i64, _i64,
                                       _P, _P, _P, _i64, _P, _P, _P, _P])):
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    return lib


def _dp(a: np.ndarray, writable: bool = False) -> int:
    """The address of a C-contiguous float64 array (ValueError otherwise)."""
    if a.dtype != np.float64 or not a.flags.c_contiguous or (writable and not a.flags.writeable):
        raise ValueError("kernel arrays must be C-contiguous float64" + (" and writable" if writable else ""))
    return a.ctypes.data


def _ip(a: np.ndarray) -> int:
    if a.dtype != np.int64 or not a.flags.c_contiguous:
        raise ValueError("kernel counters must be C-contiguous int64")
    return a.ctypes.data


class _CKernels:
    """The kernels of ``_ckernels.c`` with numpy arguments (checked: C-contiguous float64 / int64).

    ``ldl`` / ``count_below`` return ``(negative pivots, smallest |pivot| / scale, growth)``;
    ``window_pairs`` ``(status, found)`` with status :attr:`OK` or :attr:`FAILED`.
    """

    OK, FAILED = 0, 1

    def __init__(self, lib: ctypes.CDLL):
        self._lib = lib

    def ldl(self, ab, kd, sigma, work):
        if ab.shape != work.shape:
            raise ValueError("ldl needs a work array of the band's shape")
        out = np.empty(2)  # (smallest |pivot| / scale, growth): per call, sectors run on two threads
        neg = self._lib.sm_ldl(_dp(ab), ab.shape[1], int(kd), float(sigma), _dp(work, True), out.ctypes.data,
                               out.ctypes.data + 8)
        return int(neg), float(out[0]), float(out[1])

    count_below = ldl

    def ldl_solve(self, work, kd, x):
        self._lib.sm_ldl_solve(_dp(work), work.shape[1], int(kd), _dp(x, True))

    def matvec(self, ab, kd, x, y):
        self._lib.sm_matvec(_dp(ab), ab.shape[1], int(kd), _dp(x), _dp(y, True))

    def vectors_for(self, ab, kd, lam, cluster_gap, norm, rtol, seed, V, HV, res, work, calls):
        lam = np.ascontiguousarray(lam, dtype=float)
        return int(self._lib.sm_vectors_for(_dp(ab), ab.shape[1], int(kd), _dp(lam), lam.shape[0],
                                            float(cluster_gap), float(norm), float(rtol), int(seed),
                                            _dp(V, True), _dp(HV, True), V.shape[1], _dp(res, True),
                                            _dp(work, True), _ip(calls)))

    def window_pairs(self, ab, kd, lo, hi, c_lo, c_hi, norm, rtol, cluster_rtol, seed, max_modes,
                     lam_out, V, HV, res, work, calls):
        found = np.zeros(1, np.int64)
        status = self._lib.sm_window_pairs(_dp(ab), ab.shape[1], int(kd), float(lo), float(hi), int(c_lo),
                                           int(c_hi), float(norm), float(rtol), float(cluster_rtol), int(seed),
                                           int(max_modes), _dp(lam_out, True), _dp(V, True), _dp(HV, True),
                                           V.shape[1], _dp(res, True), _dp(work, True), _ip(calls),
                                           found.ctypes.data)
        return int(status), int(found[0])


@functools.lru_cache(maxsize=None)
def kernels() -> _CKernels | None:
    """The compiled kernels, or None (the package was installed without a C compiler)."""
    lib = library()
    return None if lib is None else _CKernels(lib)


def address_call(K, name: str, argtypes, restype=None):
    """A fresh ctypes function ``name`` of the C build behind ``K`` taking raw addresses (``c_void_p``)
    where ``argtypes`` say so, or None without the compiled kernels.

    For callers that pass the same arrays many times (a PCSHELL apply per Krylov step): an integer
    address costs about a microsecond less per argument than :func:`_dp`'s checks and casts.  The
    callers own the checks (C-contiguous float64, the right shapes) once, when they make the arrays.
    """
    if not isinstance(K, _CKernels):
        return None
    fn = getattr(ctypes.CDLL(K._lib._name), name)
    fn.argtypes = list(argtypes)
    fn.restype = restype
    return fn

"""The C build of the banded kernels (``_ckernels.c``), loaded through ctypes; numba's is the fallback.

:mod:`._kernels` (numba) and ``_ckernels.c`` are the same algorithms with the same
arithmetic order.  A process that solves one window pays about 0.4 s to import numba
and load its cached machine code, more than the solve itself at 1e5 layers; a shared
library loads in a millisecond.  So the C build is used whenever a C compiler is
there: it is compiled once per source version into ``__pycache__`` (or the user's
cache directory when the package is read-only), by ``scripts/setup.sh`` on
installation or on first use, written to a temporary name and renamed, so ranks or
processes starting together never load a half-written file.

:func:`kernels` returns an object with the functions of :mod:`._kernels` (same
signatures, same return values), or None when neither build is available.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["kernels", "library", "CFLAGS", "address_call"]

_SOURCE = Path(__file__).with_name("_ckernels.c")
#: No FMA contraction, no fast-math: the C results equal numba's to the last bit.
CFLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-std=c99")

_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int64)
_i64, _f64 = ctypes.c_int64, ctypes.c_double


def _compiler() -> str | None:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _candidates(tag: str) -> list[Path]:
    name = f"_ckernels-{tag}.so"
    home = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return [Path(__file__).with_name("__pycache__") / name, home / "slabmodes" / name]


def _build(target: Path, cc: str) -> bool:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=target.stem + ".", suffix=".tmp", dir=target.parent)
        os.close(fd)
    except OSError:
        return False
    try:
        done = subprocess.run([cc, *CFLAGS, "-o", tmp, str(_SOURCE), "-lm"], capture_output=True, timeout=120)
        if done.returncode != 0:
            return False
        os.chmod(tmp, 0o755)
        os.replace(tmp, target)
        return True
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@functools.lru_cache(maxsize=None)
def library() -> ctypes.CDLL | None:
    """The loaded C library (compiled first if needed), or None without a compiler.

    ``SLABMODES_KERNELS=numba`` skips it (to compare the two builds).
    """
    if os.environ.get("SLABMODES_KERNELS", "").lower() == "numba" or not _SOURCE.exists():
        return None
    source = _SOURCE.read_bytes()
    tag = hashlib.sha256(source + " ".join(CFLAGS).encode() + sys.platform.encode()
                         + os.uname().machine.encode()).hexdigest()[:16]
    paths = _candidates(tag)
    found = next((p for p in paths if p.exists()), None)
    if found is None:
        cc = _compiler()
        if cc is None:
            return None
        found = next((p for p in paths if _build(p, cc)), None)
        if found is None:
            return None
    try:
        lib = ctypes.CDLL(str(found))  # CDLL calls release the GIL: sectors run on both cores
    except OSError:
        return None
    lib.sm_ldl.restype = _i64
    lib.sm_ldl.argtypes = [_D, _i64, _i64, _f64, _D, _D, _D]
    lib.sm_ldl_solve.restype = None
    lib.sm_ldl_solve.argtypes = [_D, _i64, _i64, _D]
    lib.sm_matvec.restype = None
    lib.sm_matvec.argtypes = [_D, _i64, _i64, _D, _D]
    lib.sm_vectors_for.restype = _i64
    lib.sm_vectors_for.argtypes = [_D, _i64, _i64, _D, _i64, _f64, _f64, _f64, _i64, _D, _D, _i64, _D, _D, _I]
    lib.sm_window_pairs.restype = _i64
    lib.sm_window_pairs.argtypes = [_D, _i64, _i64, _f64, _f64, _i64, _i64, _f64, _f64, _f64, _i64, _i64,
                                    _D, _D, _D, _i64, _D, _D, _I, _I]
    return lib


def _dp(a: np.ndarray, writable: bool = False):
    if a.dtype != np.float64 or not a.flags.c_contiguous or (writable and not a.flags.writeable):
        raise ValueError("kernel arrays must be C-contiguous float64" + (" and writable" if writable else ""))
    return a.ctypes.data_as(_D)


def _ip(a: np.ndarray):
    if a.dtype != np.int64 or not a.flags.c_contiguous:
        raise ValueError("kernel counters must be C-contiguous int64")
    return a.ctypes.data_as(_I)


class _CKernels:
    """The functions of :mod:`._kernels`, backed by the C library."""

    OK, FAILED = 0, 1

    def __init__(self, lib: ctypes.CDLL):
        self._lib = lib

    def ldl(self, ab, kd, sigma, work):
        smallest, growth = _f64(), _f64()
        neg = self._lib.sm_ldl(_dp(ab), ab.shape[1], int(kd), float(sigma), _dp(work, True),
                               ctypes.byref(smallest), ctypes.byref(growth))
        return int(neg), smallest.value, growth.value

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
        found = _i64()
        status = self._lib.sm_window_pairs(_dp(ab), ab.shape[1], int(kd), float(lo), float(hi), int(c_lo),
                                           int(c_hi), float(norm), float(rtol), float(cluster_rtol), int(seed),
                                           int(max_modes), _dp(lam_out, True), _dp(V, True), _dp(HV, True),
                                           V.shape[1], _dp(res, True), _dp(work, True), _ip(calls),
                                           ctypes.byref(found))
        return int(status), int(found.value)


@functools.lru_cache(maxsize=None)
def kernels():
    """The C kernels if they build here, else numba's (:mod:`._kernels`), else None."""
    lib = library()
    if lib is not None:
        return _CKernels(lib)
    try:
        from ._kernels import kernels as numba_kernels
    except ImportError:
        return None
    return numba_kernels()


def address_call(K, name: str, argtypes, restype=None):
    """A fresh ctypes function ``name`` of the C build behind ``K`` taking raw addresses (``c_void_p``)
    where ``argtypes`` say so, or None when ``K`` is not the C build.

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

"""MUMPS called directly (ctypes, serial): analysis and factorization with a given ordering (private).

PETSc 3.18 gives MUMPS no ordering of its own (``PCFactorSetMatOrderingType`` is ignored for
MUMPS: measured, INFOG(7) stays MUMPS's choice) and refuses ``ICNTL(7) = 1``, and the Debian MUMPS
has neither METIS nor SCOTCH built in.  A METIS nested-dissection ordering therefore reaches MUMPS
only as ``perm_in`` with ``ICNTL(7) = 1`` through MUMPS's own C interface: this module, used to
measure orderings against each other (``benchmarks/bench_finite.py``).  The structure below is
``DMUMPS_STRUC_C`` of MUMPS 5.5 (``dmumps_c.h``, 32-bit ``MUMPS_INT``); the library's version
string is checked before anything else is read.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import functools
import time

import numpy as np

__all__ = ["analyse", "MUMPS_VERSION", "available"]

MUMPS_VERSION = "5.5"
_INT, _INT8, _REAL = ctypes.c_int, ctypes.c_int64, ctypes.c_double
_P_INT, _P_REAL = ctypes.POINTER(_INT), ctypes.POINTER(_REAL)
#: ``USE_COMM_WORLD`` of the MUMPS examples: the Fortran handle of MPI_COMM_WORLD.
_COMM_WORLD = -987654


class _Struc(ctypes.Structure):
    _fields_ = [("sym", _INT), ("par", _INT), ("job", _INT), ("comm_fortran", _INT),
                ("icntl", _INT * 60), ("keep", _INT * 500), ("cntl", _REAL * 15), ("dkeep", _REAL * 230),
                ("keep8", _INT8 * 150), ("n", _INT), ("nblk", _INT), ("nz_alloc", _INT),
                ("nz", _INT), ("nnz", _INT8), ("irn", _P_INT), ("jcn", _P_INT), ("a", _P_REAL),
                ("nz_loc", _INT), ("nnz_loc", _INT8), ("irn_loc", _P_INT), ("jcn_loc", _P_INT), ("a_loc", _P_REAL),
                ("nelt", _INT), ("eltptr", _P_INT), ("eltvar", _P_INT), ("a_elt", _P_REAL),
                ("blkptr", _P_INT), ("blkvar", _P_INT), ("perm_in", _P_INT), ("sym_perm", _P_INT),
                ("uns_perm", _P_INT), ("colsca", _P_REAL), ("rowsca", _P_REAL),
                ("colsca_from_mumps", _INT), ("rowsca_from_mumps", _INT),
                ("rhs", _P_REAL), ("redrhs", _P_REAL), ("rhs_sparse", _P_REAL), ("sol_loc", _P_REAL),
                ("rhs_loc", _P_REAL), ("irhs_sparse", _P_INT), ("irhs_ptr", _P_INT), ("isol_loc", _P_INT),
                ("irhs_loc", _P_INT), ("nrhs", _INT), ("lrhs", _INT), ("lredrhs", _INT), ("nz_rhs", _INT),
                ("lsol_loc", _INT), ("nloc_rhs", _INT), ("lrhs_loc", _INT), ("schur_mloc", _INT),
                ("schur_nloc", _INT), ("schur_lld", _INT), ("mblock", _INT), ("nblock", _INT), ("nprow", _INT),
                ("npcol", _INT), ("info", _INT * 80), ("infog", _INT * 80), ("rinfo", _REAL * 40),
                ("rinfog", _REAL * 40), ("deficiency", _INT), ("pivnul_list", _P_INT), ("mapping", _P_INT),
                ("size_schur", _INT), ("listvar_schur", _P_INT), ("schur", _P_REAL), ("instance_number", _INT),
                ("wk_user", _P_REAL), ("version_number", ctypes.c_char * 32), ("ooc_tmpdir", ctypes.c_char * 256),
                ("ooc_prefix", ctypes.c_char * 64), ("write_problem", ctypes.c_char * 256), ("lwk_user", _INT),
                ("save_dir", ctypes.c_char * 256), ("save_prefix", ctypes.c_char * 256),
                ("metis_options", _INT * 40)]


def _count(value: int) -> int:
    """A MUMPS count that may overflow 32 bits: a negative INFOG value is minus the count in millions."""
    return int(value) if value >= 0 else -int(value) * 1_000_000


def _initialised(lib, comm_fortran: int) -> _Struc:
    """A MUMPS instance (job -1: symmetric, the host working) on ``comm_fortran``, its version checked."""
    s = _Struc()
    s.sym, s.par, s.job, s.comm_fortran = 2, 1, -1, comm_fortran
    lib.dmumps_c(ctypes.byref(s))
    version = s.version_number.decode(errors="replace").strip("\x00 ")
    if not version.startswith(MUMPS_VERSION):
        s.job = -2
        lib.dmumps_c(ctypes.byref(s))
        raise RuntimeError(f"this interface is MUMPS {MUMPS_VERSION}'s structure; the library is {version!r}")
    return s


def _perm_in(order) -> np.ndarray:
    """MUMPS's ``perm_in`` of an elimination order (0-based, ``order[k]`` eliminated k-th): the 1-based
    position of each variable, int32."""
    order = np.asarray(order, dtype=np.int64)
    perm = np.empty(len(order), dtype=np.int32)
    perm[order] = np.arange(1, len(order) + 1, dtype=np.int32)
    return perm


def _failure(s: _Struc, phase: str) -> RuntimeError:
    """The error of a MUMPS phase that returned INFOG(1) < 0."""
    return RuntimeError(f"MUMPS {phase} failed: INFOG(1) = {s.infog[0]}, INFOG(2) = {s.infog[1]}")


def _timed_phase(lib, s: _Struc, job: int, phase: str) -> float:
    """Run MUMPS job ``job`` on ``s``; its wall seconds, or the phase's error when INFOG(1) < 0."""
    s.job = job
    t0 = time.perf_counter()
    lib.dmumps_c(ctypes.byref(s))
    seconds = time.perf_counter() - t0
    if s.infog[0] < 0:
        raise _failure(s, phase)
    return seconds


@functools.lru_cache(maxsize=1)
def _library():
    """The loaded libdmumps, once per process (``find_library`` runs ``ldconfig`` in a subprocess)."""
    name = ctypes.util.find_library("dmumps") or "libdmumps.so"
    for candidate in (name, "libdmumps-5.5.so"):
        try:
            return ctypes.CDLL(candidate)
        except OSError:
            continue
    return None


def available() -> bool:
    """Whether a MUMPS 5.5 ``dmumps_c`` can be loaded."""
    return _library() is not None


def analyse(H, sigma: float, *, ordering: int = 4, perm=None, factor: bool = False) -> dict:
    """MUMPS analysis (and optionally factorization) of the LDL^T of ``H - sigma I`` on one process.

    Parameters
    ----------
    H : scipy.sparse matrix, shape=(n, n)
        Symmetric.
    sigma : float
    ordering : int
        ICNTL(7): 0 AMD, 2 AMF, 4 PORD, 6 QAMD; 1 with ``perm``.
    perm : ndarray of int, shape=(n,), optional
        The elimination order (0-based: ``perm[k]`` is eliminated k-th), given as ``perm_in``.
    factor : bool
        Also factor (measured time, effective flops and entries).

    Returns
    -------
    dict
        ``estimated_flops`` (RINFOG(1)), ``estimated_entries`` (INFOG(20)), ``estimated_mb``
        (INFOG(17)), ``analysis_seconds``, ``ordering_used`` (INFOG(7)); with ``factor``:
        ``factor_seconds``, ``flops`` (RINFOG(3)), ``entries`` (INFOG(29)), ``negative`` (INFOG(12)).
    """
    from mpi4py import MPI  # noqa: F401 - MPI_Init before MUMPS

    lib = _library()
    if lib is None:
        raise RuntimeError("libdmumps (MUMPS 5.5) not found")
    import scipy.sparse as sp

    lower = sp.tril(sp.csr_matrix(H) - sigma * sp.identity(H.shape[0], format="csr")).tocoo()
    irn = np.ascontiguousarray(lower.row + 1, dtype=np.int32)
    jcn = np.ascontiguousarray(lower.col + 1, dtype=np.int32)
    a = np.ascontiguousarray(lower.data, dtype=np.float64)
    s = _initialised(lib, _COMM_WORLD)
    for k, v in ((1, -1), (2, -1), (3, -1), (4, 0), (7, ordering), (13, 1), (14, 40)):
        s.icntl[k - 1] = v
    s.n, s.nnz = H.shape[0], len(a)
    s.irn, s.jcn, s.a = irn.ctypes.data_as(_P_INT), jcn.ctypes.data_as(_P_INT), a.ctypes.data_as(_P_REAL)
    keep_perm = None
    if ordering == 1:
        keep_perm = _perm_in(perm)
        s.perm_in = keep_perm.ctypes.data_as(_P_INT)
    out = {}
    try:
        out["analysis_seconds"] = _timed_phase(lib, s, 1, "analysis")
        out.update(estimated_flops=float(s.rinfog[0]), estimated_entries=_count(s.infog[19]),
                   estimated_mb=int(s.infog[16]), ordering_used=int(s.infog[6]))
        if factor:
            out["factor_seconds"] = _timed_phase(lib, s, 2, "factorization")
            out.update(flops=float(s.rinfog[2]), entries=_count(s.infog[28]), negative=int(s.infog[11]))
    finally:
        s.job = -2
        lib.dmumps_c(ctypes.byref(s))
    return out


class DirectFactor:
    """Serial MUMPS LDL^T of ``H - sigma I`` with a given elimination order, refactored per shift.

    The same protocol as :class:`._mumps.ShiftedFactor` (``factor``, ``solve``, ``costs``,
    ``destroy``): the analysis with ``perm_in`` runs once, every shift is a numerical
    factorization (job 2) of the same structure; inertia is INFOG(12) (negative pivots) with
    INFOG(28) null pivots (ICNTL(24) = 1); block solves are job 3 with a dense centralised
    right-hand side (ICNTL(20) = 0), all columns at once.

    Parameters
    ----------
    H : scipy.sparse matrix, shape=(n, n)
        Symmetric.
    order : ndarray of int, shape=(n,)
        Elimination order (0-based).
    """

    def __init__(self, H, order):
        from mpi4py import MPI

        import scipy.sparse as sp

        from ._mumps import FactorCost

        self._cost_type = FactorCost
        self.lib = _library()
        if self.lib is None:
            raise RuntimeError("libdmumps (MUMPS 5.5) not found")
        lower = sp.tril(sp.csr_matrix(H)).tocoo()
        n = H.shape[0]
        self.n = self.n_local = n
        self._irn = np.ascontiguousarray(lower.row + 1, dtype=np.int32)
        self._jcn = np.ascontiguousarray(lower.col + 1, dtype=np.int32)
        self._values = np.ascontiguousarray(lower.data, dtype=np.float64)
        self._diagonal = np.flatnonzero(lower.row == lower.col)
        if len(self._diagonal) != n:
            raise ValueError("DirectFactor needs every diagonal entry of H stored")
        self._a = self._values.copy()
        self._perm = _perm_in(order)
        s = self.s = _initialised(self.lib, MPI.COMM_SELF.py2f())
        for k, v in ((1, -1), (2, -1), (3, -1), (4, 0), (7, 1), (14, 40), (24, 1)):
            s.icntl[k - 1] = v
        s.n, s.nnz = n, len(self._a)
        s.irn, s.jcn = self._irn.ctypes.data_as(_P_INT), self._jcn.ctypes.data_as(_P_INT)
        s.a = self._a.ctypes.data_as(_P_REAL)
        s.perm_in = self._perm.ctypes.data_as(_P_INT)
        self.sigma = None
        self.costs = []
        self.analysed = False

    def _call(self):
        self.lib.dmumps_c(ctypes.byref(self.s))
        return int(self.s.infog[0])

    def analyse(self) -> int:
        """MUMPS's analysis (ordering given, symbolic factorization), once; returns its estimate of the
        factorization's memory in bytes (INFOG(17): in core, all processes, with ICNTL(14)'s margin)."""
        if not self.analysed:
            s = self.s
            s.job = 1
            if self._call() < 0:
                raise _failure(s, "analysis")
            self.analysed = True
        return int(self.s.infog[16]) * 10**6

    def _factor_at(self, sigma: float) -> tuple[int, int]:
        s = self.s
        self._a[:] = self._values
        self._a[self._diagonal] -= sigma
        t0 = time.perf_counter()
        first = not self.analysed
        if first:
            self.analyse()
        s.job = 2
        status = self._call()
        self.costs.append(self._cost_type(time.perf_counter() - t0, float(s.rinfog[2]), _count(s.infog[28]),
                                          int(s.infog[21]), first))
        if status < 0:
            self.sigma = None
            return 0, -1
        self.sigma = float(sigma)
        return int(s.infog[11]), int(s.infog[27])

    def factor(self, sigma: float, scale: float) -> tuple[float, int]:
        """As :meth:`._mumps.ShiftedFactor.factor`."""
        from ._mumps import factor_moving_shift

        return factor_moving_shift(self._factor_at, sigma, scale)

    def solve(self, X: np.ndarray) -> np.ndarray:
        """``(H - sigma I)^-1 X``, shape=(n, r), one MUMPS solve of all columns."""
        if self.sigma is None:
            raise RuntimeError("DirectFactor.solve before a successful factor()")
        s = self.s
        rhs = np.array(X, dtype=np.float64, order="F", copy=True)
        s.icntl[19] = 0  # ICNTL(20) = 0: dense right-hand sides on the host
        s.nrhs, s.lrhs = rhs.shape[1], rhs.shape[0]
        s.rhs = rhs.ctypes.data_as(_P_REAL)
        s.job = 3
        if self._call() < 0:
            raise _failure(s, "solve")
        return rhs

    def destroy(self) -> None:
        if getattr(self, "s", None) is not None:
            self.s.job = -2
            self._call()
            self.s = None

"""SLEPc as the per-sector solver of the sector engine (the slepc backend on layered matrices, no MUMPS).

The sector engine (:func:`._layered.layered_window`) splits a slab matrix into its exact symmetry
sectors, certifies the window by their Sylvester counts, tries the surface pieces of thick
sectors, falls back to LAPACK and scatters the vectors back; it asks a per-sector solver for the
pairs of each band matrix it hands over.  :class:`SlepcPairs` is that solver for the slepc
backend:

* the sector is a ``MATPYTHON`` band operator; every shift-and-invert solve is a PCSHELL
  applying the compiled unpivoted LDL^T of the engine (:mod:`._native`), refactored lazily when
  the ST's shift changes (``ST_MATMODE_SHELL``: the ST never copies or shifts the matrix).
  Sectors up to :data:`COMPILED_SHELL_MAX_ORDER` use a compiled PCSHELL apply
  (``sm_shell_apply``), larger ones a ``PCPYTHON`` whose kernel calls release the GIL, so that
  two sectors run side by side (slepc4py holds the GIL in EPSSolve);
* the window is cut by Sylvester counts into slices of one eigenvalue each (clusters within
  :data:`CLUSTER_RTOL` stay together), each halved :data:`NARROWING_STEPS` more times;
* a one-eigenvalue slice: SLEPc's power method twice, ``EPSPOWER`` with a constant shift at the
  slice centre (inverse iteration to :data:`INVERSE_TOL`, from a fixed random start), then
  ``EPSPOWER`` with ``EPS_POWER_SHIFT_RAYLEIGH`` (Rayleigh-quotient iteration, cubic: two or
  three factorizations) from its vector.  A random start gives the wanted eigenvector a weight
  of 1/n, so RQI straight from it drifts to bulk modes outside the slice: the inverse iteration
  is what keeps it inside.  Accepted only on the slice's count and the residual;
* a cluster, or a slice RQI failed: one Krylov-Schur shift-invert solve (``nev`` = its count,
  target at its centre), again at a moved target;
* sectors too small for SLEPc to pay (:func:`_too_small`), or whose window holds much of them
  (:func:`_too_full`), go to the engine's compiled kernels.

With ``-eps_*`` or ``-st_*`` entries in PETSc's options database every slice of up to
``max_slice_modes`` modes is a Krylov-Schur solve configured from it (``setFromOptions``), small
sectors included where a Krylov basis fits; without them no EPS reads the database and each keeps
its set-up.

Every pair is accepted only on its residual ``||A v - lambda v|| <= bar ||A||_1`` in its sector
(eigenvalues: the vectors' Rayleigh quotients); a sector SLEPc cannot finish goes to the
engine's LAPACK fallback, and a window the engine cannot certify is declined (the slepc backend
then solves the whole matrix with MUMPS).
"""
from __future__ import annotations

import atexit
import contextlib
import ctypes
import threading
import weakref

import numpy as np
from numpy.typing import NDArray

from .._blas import blas_threads
from ._inertia import BlockTridiagonal
from ._layered import BANDED_COUNT_GROWTH_MAX, _sector_counts, band_matmul
from ._window import edge_tolerance, moved_shift, reconcile

__all__ = ["METHOD", "SLEPC_LAPACK_MAX_ORDER", "SectorEPS", "SlepcPairs", "one_blas_thread",
           "options_present", "usable"]

#: What ``info["method"]`` says of a window solved here (followed by what ran: RQI / Krylov-Schur / LAPACK).
METHOD = "SLEPc on symmetry sectors"
#: ... and of a window whose every sector was left to the compiled kernels (:func:`_too_small`).
SMALL_ENGINE_METHOD = ("symmetry sectors + the sector engine's compiled kernels (every sector too small or too "
                       "full for SLEPc to pay)")
#: Smallest Krylov basis asked for (SLEPc's ncv); more is ``2 nev + 1``.
NCV_MIN = 8
#: A sector whose window holds more than this share of its order goes to the compiled kernels (Krylov
#: needs ncv < n).
DENSE_SHARE = 0.4
#: Sectors up to this order go to the compiled kernels: LAPACK's windowed band solver takes under 60 us
#: there and the kernels less, against one EPSSolve's fixed cost (about 0.3 ms: set-up, factorization, a
#: Krylov basis of 8), measured at N = 30 (order 45); at order 150 (N = 100) SLEPc wins.
SLEPC_LAPACK_MAX_ORDER = 64
#: ... and sectors up to SMALL_SECTOR_ORDER whose window holds at least this share of them (above it
#: SLEPc's per-eigenvalue iterations cost less than the kernels' bisection over a full window).
EVD_SHARE = 0.2
SMALL_SECTOR_ORDER = 200
#: Halvings (by Sylvester counts) of an interval holding one eigenvalue before its shift-invert solve
#: (one LDL^T count each, saving about one Krylov-Schur restart of ncv solves) ...
NARROWING_STEPS = 2
#: ... in sectors of at least this order (below it a count's call overhead costs more than it saves).
NARROWING_MIN_ORDER = 0
#: Slices narrower than this (relative) are not cut further: their eigenvalues are one cluster.
CLUSTER_RTOL = 1e-10
#: Sector and surface-piece shapes whose PETSc objects a solver keeps (16: every sector and piece of two
#: slab thicknesses).
MAX_CACHED = 16
#: Sectors up to this order apply the compiled LDL^T through a compiled PCSHELL (``sm_shell_apply``: no
#: Python call per Krylov step); larger ones through the PCPYTHON apply, whose kernel calls release the
#: GIL, so that two sectors' solves run side by side (slepc4py holds the GIL inside EPSSolve).
COMPILED_SHELL_MAX_ORDER = 4000
#: Seed of the fixed random start vector of the inverse iterations (results are reproducible run to run).
START_SEED = 20261215
#: Inverse iteration (SLEPc's power method at the slice centre) stops at this relative residual of the
#: inverted operator's pair: deep enough inside the Rayleigh-quotient iteration's basin of the slice's
#: eigenvalue (a random start gives it a weight of 1/n, so RQI straight from it lands on bulk modes
#: outside the slice) ...
INVERSE_TOL = 1e-3
#: ... or after this many steps (then the slice goes to Krylov-Schur).
INVERSE_MAX_IT = 40
#: Steps of the Rayleigh-quotient iteration (it converges cubically: two or three).
RQI_MAX_IT = 20

def usable(blocks) -> bool:
    """Whether ``blocks`` is one real unpadded layered matrix (the sectors' input)."""
    return (isinstance(blocks, BlockTridiagonal) and blocks.n_batch == 1 and not blocks.padding
            and not np.iscomplexobj(blocks.diagonal) and not np.iscomplexobj(blocks.upper))


_VP, _I64, _F64 = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double


class _Factor(ctypes.Structure):
    """``sm_factor_t`` of ``_ckernels.c``: one sector's LDL^T work array and the shift it holds."""

    _fields_ = [("ab", _VP), ("work", _VP), ("n", _I64), ("kd", _I64), ("sigma", _F64), ("factored", _I64),
                ("bad", _I64), ("factorizations", _I64), ("applies", _I64)]


class _CShell(ctypes.Structure):
    """``sm_shell_t`` of ``_ckernels.c``: the context of one compiled PCSHELL."""

    _fields_ = [("f", ctypes.POINTER(_Factor)), ("st", _VP), ("get_shift", _VP), ("get_read", _VP),
                ("restore_read", _VP), ("get", _VP), ("restore", _VP)]


class _LazyLDL:
    """The compiled unpivoted LDL^T of one sector at the last shift a solve asked for.

    Refactored only when the shift changes (SLEPc's Rayleigh-quotient iteration moves it at every
    step and restores the first one when it converges: that restore costs nothing here).
    ``bad`` records a factorization with multipliers above 1e8 (its solves are not to be trusted).
    The state lives in a ``sm_factor_t`` shared with the compiled PCSHELL apply (``sm_shell_apply``),
    so the Python and the compiled applies see the same factorization.  The kernels are called with
    raw addresses of arrays checked once here.
    """

    def __init__(self, K, kd: int):
        from ._native import address_call

        self.K, self.kd = K, kd
        self.ab = self.work = None
        self.state = _Factor(kd=kd)
        self._solve = address_call(K, "sm_ldl_solve", (_VP, _I64, _I64, _VP))
        self._ldl = address_call(K, "sm_ldl", (_VP, _I64, _I64, _F64, _VP, _VP, _VP), _I64)
        self._smallest, self._growth = _F64(), _F64()
        self._out = (ctypes.addressof(self._smallest), ctypes.addressof(self._growth))

    bad = property(lambda self: bool(self.state.bad), lambda self, v: setattr(self.state, "bad", int(v)))
    factorizations = property(lambda self: self.state.factorizations,
                              lambda self, v: setattr(self.state, "factorizations", v))
    applies = property(lambda self: self.state.applies, lambda self, v: setattr(self.state, "applies", v))

    def load(self, ab: NDArray) -> None:
        self.ab = np.ascontiguousarray(ab, dtype=float)
        if self.work is None or self.work.shape != ab.shape:
            self.work = np.empty_like(self.ab)
        st = self.state
        st.ab, st.work, st.n, st.factored, st.bad = self.ab.ctypes.data, self.work.ctypes.data, self.ab.shape[1], 0, 0

    def solve_address(self, sigma: float, x: int) -> None:
        """``x <- (A - sigma I)^-1 x`` in place, x the address of the sector's order of float64."""
        st = self.state
        if not st.factored or sigma != st.sigma:
            self._ldl(st.ab, st.n, self.kd, sigma, st.work, *self._out)
            st.sigma, st.factored = sigma, 1
            st.factorizations += 1
            if not (self._growth.value <= 1e8 and self._smallest.value > 0.0):
                st.bad = 1
        st.applies += 1
        self._solve(st.work, st.n, self.kd, x)


def _compiled_shell(K, PETSc, SLEPc):
    """``(set_apply, set_context, apply address, accessor addresses)`` for compiled PCSHELLs, or None
    (PETSc's entry points not found: then the PCPYTHON apply is used)."""
    global _COMPILED_SHELL
    if _COMPILED_SHELL is None:
        _COMPILED_SHELL = False
        try:
            from ._native import _CKernels

            if isinstance(K, _CKernels):
                lib = K._lib
                petsc, slepc = ctypes.CDLL(PETSc.__file__), ctypes.CDLL(SLEPc.__file__)  # (their libraries' symbols)

                def address(library, name):
                    return ctypes.cast(getattr(library, name), _VP).value

                set_apply, set_context = petsc.PCShellSetApply, petsc.PCShellSetContext
                for fn in (set_apply, set_context):
                    fn.argtypes, fn.restype = [_VP, _VP], ctypes.c_int
                lib.sm_shell_set_get_context.argtypes, lib.sm_shell_set_get_context.restype = [_VP], None
                lib.sm_shell_set_get_context(address(petsc, "PCShellGetContext"))
                accessors = (address(slepc, "STGetShift"), address(petsc, "VecGetArrayRead"),
                             address(petsc, "VecRestoreArrayRead"), address(petsc, "VecGetArray"),
                             address(petsc, "VecRestoreArray"))
                _COMPILED_SHELL = (set_apply, set_context, address(lib, "sm_shell_apply"), accessors)
        except (ImportError, OSError, AttributeError):
            _COMPILED_SHELL = False
    return _COMPILED_SHELL or None


_COMPILED_SHELL = None


class _ShellPC:
    """``PCPYTHON`` context of one ST: applies ``(A - sigma I)^-1`` at the ST's current shift."""

    def __init__(self, ldl: _LazyLDL, st):
        self.ldl, self.st = ldl, st

    def apply(self, pc, x, y) -> None:
        x.copy(y)
        # (a PETSc vector of the sector's order: C-contiguous float64)
        self.ldl.solve_address(self.st.getShift(), y.getArray().ctypes.data)


class _BandOperator:
    """``MATPYTHON`` context: ``y = A x`` by the compiled band product (the shell route's sector matrix)."""

    def __init__(self, ldl: _LazyLDL):
        self.ldl = ldl

    def mult(self, mat, x, y) -> None:
        self.ldl.K.matvec(self.ldl.ab, self.ldl.kd, np.ascontiguousarray(x.getArray(readonly=True)), y.getArray())


class SectorEPS:
    """The PETSc matrix and SLEPc solvers of one sector shape, refilled at every k∥.

    Parameters
    ----------
    PETSc, SLEPc : modules
    n, kd : int
        Order and half-bandwidth of the sector.
    K : kernels object
        The sector matrix is a ``MATPYTHON`` band operator (their band product) and every
        shift-invert solve a PCSHELL applying their LDL^T, refactored lazily at the ST's shift.
    """

    def __init__(self, PETSc, SLEPc, n: int, kd: int, K):
        self.PETSc, self.SLEPc = PETSc, SLEPc
        self.n, self.kd = n, kd
        self.ldl = _LazyLDL(K, kd)
        self.A = self.x = self.start = None
        self._eps = None
        self._ks_key = None  # (nev, ncv, tol, max_it) the Krylov-Schur EPS is set up with
        self._ks_from_options = False  # configured from the options database: rebuilt before a plain solve
        self._power = None  # (inverse iteration, Rayleigh-quotient iteration) EPS pair
        self._power_st = None
        self._c_shells = []  # contexts of the compiled PCSHELLs
        _live(self)

    def load(self, ab: NDArray) -> None:
        """Refill the matrix with the sector ``ab`` (lower band storage)."""
        PETSc = self.PETSc
        self.ldl.load(ab)
        if self.A is None:
            self.A = PETSc.Mat().createPython((self.n, self.n), comm=PETSc.COMM_SELF)
            self.A.setPythonContext(_BandOperator(self.ldl))
            self.A.setUp()
            self.x = self.A.createVecRight()
            self.start = self.A.createVecRight()
            self.start.setArray(np.random.default_rng(START_SEED).uniform(-1.0, 1.0, self.n))

    def _shell_st(self, eps) -> None:
        """Shift-and-invert by the lazy compiled LDL^T (ST_MATMODE_SHELL: the ST never copies or shifts A)."""
        SLEPc = self.SLEPc
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        st.setMatMode(SLEPc.ST.MatMode.SHELL)
        ksp = st.getKSP()
        ksp.setType(self.PETSc.KSP.Type.PREONLY)
        pc = ksp.getPC()
        compiled = _compiled_shell(self.ldl.K, self.PETSc, SLEPc) if self.n <= COMPILED_SHELL_MAX_ORDER else None
        if compiled is None:
            pc.setType(self.PETSc.PC.Type.PYTHON)
            pc.setPythonContext(_ShellPC(self.ldl, st))
            return
        set_apply, set_context, apply, accessors = compiled
        pc.setType(self.PETSc.PC.Type.SHELL)
        ctx = _CShell(ctypes.pointer(self.ldl.state), st.handle, *accessors)
        self._c_shells.append(ctx)  # (alive as long as the EPS objects using it)
        if set_context(pc.handle, ctypes.addressof(ctx)) or set_apply(pc.handle, apply):
            raise self.PETSc.Error(1)

    def shift_invert(self, target: float, nev: int, tol: float, max_it: int, info: dict, from_options: bool = True):
        """Krylov-Schur shift-invert at ``target`` for the ``nev`` nearest eigenpairs; returns ``(w, V)``.

        ``from_options``: apply PETSc's options database (``-eps_*``, ``-st_*`` win over the settings here).
        Set up once per (nev, ncv, tol) and moved by its shift only.
        """
        SLEPc = self.SLEPc
        key = (nev, min(max(2 * nev + 1, NCV_MIN), self.n), tol, max_it)
        if self._eps is not None and (from_options or self._ks_from_options):
            self._eps.destroy()  # options of this (or the last) solve: a fresh object, configured again
            self._eps = None
        if self._eps is None:
            eps = self._eps = SLEPc.EPS().create(comm=self.PETSc.COMM_SELF)
            eps.setOperators(self.A)
            eps.setProblemType(SLEPc.EPS.ProblemType.HEP)
            eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
            eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
            self._shell_st(eps)
            self._ks_key = None
        eps = self._eps
        eps.setTarget(target)
        if key != self._ks_key or from_options:
            eps.setDimensions(nev=key[0], ncv=key[1])
            eps.setTolerances(tol, max_it)
            if from_options:
                eps.setFromOptions()
            eps.setUp()
            self._ks_key, self._ks_from_options = key, from_options
        eps.getST().setShift(target)
        self.ldl.bad = False
        eps.solve()
        info["iterations"] = info.get("iterations", 0) + eps.getIterationNumber()
        if self.ldl.bad:
            return np.zeros(0), np.zeros((self.n, 0))
        return self._converged(eps)

    def _power_pair(self, tol: float):
        """SLEPc's power method twice: inverse iteration at a fixed shift, then RQI."""
        SLEPc = self.SLEPc
        if self._power is not None and self._power[2] == tol:
            return self._power[:2]
        if self._power is not None:
            for eps in self._power[:2]:
                eps.destroy()
        pair = []
        for shift_type, (eps_tol, its) in ((SLEPc.EPS.PowerShiftType.CONSTANT, (INVERSE_TOL, INVERSE_MAX_IT)),
                                           (SLEPc.EPS.PowerShiftType.RAYLEIGH, (tol, RQI_MAX_IT))):
            eps = SLEPc.EPS().create(comm=self.PETSc.COMM_SELF)
            eps.setOperators(self.A)
            eps.setProblemType(SLEPc.EPS.ProblemType.HEP)
            eps.setType(SLEPc.EPS.Type.POWER)
            eps.setPowerShiftType(shift_type)
            eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
            eps.setDimensions(nev=1)
            eps.setTolerances(eps_tol, its)
            self._shell_st(eps)
            eps.setTarget(0.0)
            eps.setUp()
            pair.append(eps)
        self._power = (*pair, tol)
        self._power_st = tuple(eps.getST() for eps in pair)
        return pair

    def rayleigh(self, target: float, tol: float, info: dict):
        """The eigenpair of a one-eigenvalue slice centred on ``target``: SLEPc's inverse iteration there
        (to a loose tolerance, from a fixed random start), then SLEPc's Rayleigh-quotient iteration from
        its vector (cubic convergence; one compiled LDL^T per step).  Returns ``(w, V)`` (at most one pair).
        """
        inverse, rqi = self._power_pair(tol)
        st_inverse, st_rqi = self._power_st
        self.ldl.state.bad = 0
        st_inverse.setShift(target)
        inverse.setInitialSpace([self.start])
        inverse.solve()
        its = inverse.getIterationNumber()
        if inverse.getConverged() < 1 or self.ldl.state.bad:
            info["iterations"] = info.get("iterations", 0) + its
            return np.zeros(0), np.zeros((self.n, 0))
        inverse.getEigenpair(0, self.x)
        st_rqi.setShift(target)  # its first step reuses the factorization at the target
        rqi.setInitialSpace([self.x])
        rqi.solve()
        info["iterations"] = info.get("iterations", 0) + its + rqi.getIterationNumber()
        info["rqi_solves"] = info.get("rqi_solves", 0) + 1
        if rqi.getConverged() < 1:
            return np.zeros(0), np.zeros((self.n, 0))
        lam = rqi.getEigenpair(0, self.x).real
        return np.array([lam]), self.x.getArray().copy()[:, None]

    def _converged(self, eps):
        w, cols = [], []
        for i in range(eps.getConverged()):
            w.append(float(np.real(eps.getEigenpair(i, self.x))))
            cols.append(self.x.getArray().copy())
        return np.array(w), (np.column_stack(cols) if cols else np.zeros((self.n, 0)))

    def destroy(self) -> None:
        for obj in (self._eps, *(self._power[:2] if self._power else ()), self.x, self.start, self.A):
            if obj is not None:
                obj.destroy()
        self._eps = self._power = self._power_st = self.x = self.start = self.A = None


#: Every SectorEPS alive: destroyed before PETSc finalizes (a PCPYTHON context outliving it crashes the exit).
_LIVE: "weakref.WeakSet[SectorEPS]" = weakref.WeakSet()


def _live(cache: SectorEPS) -> None:
    if not _LIVE and not getattr(_live, "registered", False):
        atexit.register(_destroy_all)  # after PETSc's own exit hook, so it runs before it
        _live.registered = True
    _LIVE.add(cache)


def _destroy_all() -> None:
    for cache in list(_LIVE):
        cache.destroy()


def _checked(ab, kd, norm, w, V, lo, hi, count, bar, K=None):
    """The pairs in (lo, hi] with their products and relative residuals ``||A v - lam v|| / (||A||_1 ||v||)``,
    or None unless exactly ``count`` with residuals <= bar.

    The eigenvalues returned are the Rayleigh quotients of the vectors.  ``K`` (kernels): one pair is
    checked with the compiled band product.
    """
    if count == 1 and len(w) == 1 and K is not None:
        tol = edge_tolerance(lo, hi)
        if lo + tol < w[0] <= hi - tol:
            v = np.ascontiguousarray(V[:, 0])
            hv = np.empty_like(v)
            K.matvec(ab, kd, v, hv)
            vv = float(v @ v)
            if not (np.isfinite(vv) and vv > 0.0):  # (a breakdown of the iteration)
                return None
            rho = float(v @ hv) / vv
            r = float(np.linalg.norm(hv - rho * v)) / (norm * np.sqrt(vv))
            if not (r <= bar and lo < rho <= hi):
                return None
            return np.array([rho]), v[:, None], hv[:, None], np.array([r])
    w, V = reconcile(w, V, lo, hi, count)
    if len(w) != count:
        return None
    HV = band_matmul(ab, kd, V)
    # the Rayleigh quotients (SLEPc's RQI reports its last shift, one step behind the vector)
    w = np.einsum("ij,ij->j", V, HV) / np.einsum("ij,ij->j", V, V)
    res = np.linalg.norm(HV - V * w[None, :], axis=0) / (norm * np.linalg.norm(V, axis=0))
    if not np.all(res <= bar):
        return None
    order = np.argsort(w, kind="stable")
    return w[order], V[:, order], HV[:, order], res[order]


def _too_full(n: int, count: int) -> bool:
    """Whether ``count`` window modes leave a sector (or piece) of order ``n`` no room for a Krylov basis."""
    return 2 * count + 1 >= n or count > DENSE_SHARE * n


def _too_small(n: int, count: int) -> bool:
    """Whether a sector of order ``n`` with ``count`` window modes is too small for SLEPc's set-up to pay."""
    return n <= SLEPC_LAPACK_MAX_ORDER or (n <= SMALL_SECTOR_ORDER and count >= EVD_SHARE * n)


def _count_below(K, sec, x: float, work) -> int | None:
    """Eigenvalues of the sector below ``x`` (Sylvester), or None when ``x`` sits on one of them."""
    neg, smallest, growth = K.count_below(sec.ab, sec.kd, x, work)
    if sec.blocks is None:  # a surface piece (:class:`._layered.SurfacePiece`): its LDL^T count or nothing
        ok = growth <= BANDED_COUNT_GROWTH_MAX and smallest > 1e-13 * max(abs(x), sec.scale)
        return int(neg) if ok else None
    if growth > BANDED_COUNT_GROWTH_MAX or smallest <= 1e-13 * max(abs(x), float(sec.blocks.scale[0])):
        c = _sector_counts(K, sec, x, x)
        return None if c is None else c[0]
    return int(neg)


def _slices(K, sec, lo, hi, c_lo, c_hi, most, shrink):
    """Cut (lo, hi] into intervals of at most ``most`` eigenvalues by Sylvester counts: ``[(a, b, count)]``.

    Cuts go where the counts interpolate the ``most``-th eigenvalue (halving when that does not
    split), so a window of m modes takes about m / most counts.  An interval holding one
    eigenvalue is then halved ``shrink`` times: a target at its centre is much nearer that
    eigenvalue than any other, and Krylov-Schur converges in a few steps.  None when a count fails.
    """
    work = np.empty_like(sec.ab)
    if c_hi - c_lo == 1:
        return [(*_narrowed(K, sec, lo, hi, c_lo, work, shrink), 1)]
    todo, out = [(lo, hi, c_lo, c_hi)], []
    while todo:
        a, b, ca, cb = todo.pop()
        if cb == ca:
            continue
        if cb - ca <= most or b - a <= CLUSTER_RTOL * max(abs(a), abs(b)):  # (a cluster: one slice)
            if cb - ca == 1:
                a, b = _narrowed(K, sec, a, b, ca, work, shrink)
            out.append((a, b, cb - ca))
            continue
        for frac in (most / (cb - ca), 0.5, 0.381966):
            cut = a + frac * (b - a)
            c = _count_below(K, sec, cut, work)
            if c is not None and ca <= c <= cb:
                break
        else:
            return None
        todo += [(cut, b, c, cb), (a, cut, ca, c)]
    return sorted(out)


def _narrowed(K, sec, a, b, below, work, steps):
    """The half of (a, b] holding its one eigenvalue (``below`` eigenvalues under a), ``steps`` times."""
    for _ in range(steps):
        mid = 0.5 * (a + b)
        c = _count_below(K, sec, mid, work)
        if c is None:
            break
        if c > below:
            b = mid
        else:
            a = mid
    return a, b


def _shift_invert_window(cache, sec, norm, lo, hi, count, target, tol, max_it, bar, info, plain=False):
    """The ``count`` pairs of (lo, hi]: SLEPc's inverse + Rayleigh-quotient iteration for one eigenvalue
    (``plain``: shell route, no options in the database), else one Krylov-Schur shift-invert solve,
    a moved target on failure."""
    PETSc = cache.PETSc
    width = hi - lo
    centred = abs(target - 0.5 * (lo + hi)) <= 1e-12 * width
    if plain and count == 1 and centred:
        try:
            found = _checked(sec.ab, sec.kd, norm, *cache.rayleigh(target, tol, info), lo, hi, count, bar,
                             cache.ldl.K)
        except PETSc.Error as exc:
            info.setdefault("petsc_errors", []).append(f"RQI {target}: {exc}")
            found = None
        if found is not None:
            return found
        info["rqi_to_krylov_schur"] = info.get("rqi_to_krylov_schur", 0) + 1
    # off-centre targets: the count nearest eigenvalues need not all be in the window
    nev = count if centred else min(2 * count + 2, (sec.n - 1) // 2)
    t = target
    for attempt in range(2):
        try:
            found = _checked(sec.ab, sec.kd, norm, *cache.shift_invert(t, nev, tol, max_it, info, not plain),
                             lo, hi, count, bar)
        except PETSc.Error as exc:  # a singular shift (target on an eigenvalue, to rounding)
            info.setdefault("petsc_errors", []).append(f"{t}: {exc}")
            found = None
        if found is not None:
            return found
        t = moved_shift(target, attempt, width)
        info["target_moves"] = info.get("target_moves", 0) + 1
    return None


def _joined(parts, count):
    """The slices' pairs as one set, or None when they are not orthonormal (a cut inside a cluster)."""
    w = np.concatenate([p[0] for p in parts])
    V = np.hstack([p[1] for p in parts])
    if len(w) != count or np.abs(V.T @ V - np.eye(count)).max() > 1e-8:
        return None
    return w, V, np.hstack([p[2] for p in parts]), np.concatenate([p[3] for p in parts])


class SlepcPairs:
    """SLEPc as the sector engine's per-sector solver (the protocol of :class:`._layered.CompiledPairs`).

    :func:`._layered.layered_window` counts the sectors, tries the surface pieces of thick ones,
    falls back to LAPACK, orthogonalises and scatters; this object solves each sector or piece it
    is handed: the compiled kernels where a Krylov basis does not fit (:func:`_too_full`) or, without
    ``-eps_*``/``-st_*`` options, where SLEPc cannot pay (:func:`_too_small`), else SLEPc
    (one-eigenvalue slices by inverse iteration + RQI, clusters and option-configured solves by
    Krylov-Schur).

    Parameters
    ----------
    caches : dict
        ``{(key, n, kd): SectorEPS}`` kept by the caller across k∥ (filled here, :data:`MAX_CACHED`).
    K : kernels object
    target : float or None
        The caller's shift-invert target (None: each slice's centre).
    """

    def __init__(self, caches: dict, PETSc, SLEPc, K, *, target, tol, max_it, max_slice_modes, residual_rtol):
        from ._layered import CompiledPairs

        self.caches, self.PETSc, self.SLEPc = caches, PETSc, SLEPc
        self.K = K
        self.compiled = CompiledPairs(self.K)
        self.target, self.tol, self.max_it, self.max_slice_modes = target, tol, max_it, max_slice_modes
        self.bar = residual_rtol
        self.plain = not options_present(PETSc)  # none: every EPS keeps its set-up, one-eigenvalue slices to RQI
        self.parallel = True
        self.fallback = self.plain  # (LAPACK would ignore the database's options: decline instead, MUMPS honours them)
        self._lock = threading.Lock()
        self._used = set()

    def context(self):
        # BLAS limited to one thread only on the Krylov-Schur routes (their bases of a few dozen vectors): the
        # RQI route makes no BLAS call worth a thread, and switching OpenBLAS's threads off and on again cost
        # ~4 ms in most solves at N = 300 (its workers spin on the other core after every switch)
        return one_blas_thread() if not self.plain else contextlib.nullcontext()

    def _cache(self, key, band) -> SectorEPS:
        full = (key, band.n, band.kd)
        with self._lock:  # (two sectors may ask at once; an entry in use by this window is never evicted)
            self._used.add(full)
            if full not in self.caches:
                for old in [k for k in self.caches if k not in self._used][:max(len(self.caches) + 1 - MAX_CACHED, 0)]:
                    self.caches.pop(old).destroy()
                self.caches[full] = SectorEPS(self.PETSc, self.SLEPc, band.n, band.kd, self.K)
            return self.caches[full]

    def pairs(self, band, lo, hi, c_lo, c_hi, norm, stats, key):
        count = c_hi - c_lo
        if _too_full(band.n, count) or (self.plain and _too_small(band.n, count)):  # (options: SLEPc where it fits)
            found = self.compiled.pairs(band, lo, hi, c_lo, c_hi, norm, stats, key)
            if found is not None:
                stats["compiled_sectors"] = stats.get("compiled_sectors", 0) + (key[1] is None)
            return found
        cache = self._cache(key, band)
        ldl = cache.ldl
        before = (ldl.factorizations, ldl.applies)
        try:
            found = _sector_pairs(cache, self.K, band, lo, hi, c_lo, c_hi, norm, self, stats)
        finally:
            stats["ldl_factorizations"] = stats.get("ldl_factorizations", 0) + ldl.factorizations - before[0]
            stats["ldl_solves"] = stats.get("ldl_solves", 0) + ldl.applies - before[1]
        if found is None:
            return None
        w, V, HV, res = found
        return w, V, HV, res * norm  # (the protocol's residuals: of the unit vectors, not relative)

    def describe(self, info: dict, busy: int) -> str:
        """``info["method"]``: which solvers ran on how many slices / sectors."""
        if busy and info.get("compiled_sectors", 0) >= busy:
            return SMALL_ENGINE_METHOD
        rqi = info.get("rqi_solves", 0)
        ran = []
        if rqi:
            ran.append(f"EPSPOWER inverse iteration then RQI (Rayleigh shifts) on {rqi} one-eigenvalue slice(s)")
        if info.get("slices", 0) - rqi > 0 or info.get("krylov_schur_solves", 0):
            ran.append("Krylov-Schur shift-invert")
        if info.get("compiled_sectors", 0):
            ran.append(f"the sector engine's compiled kernels on {info['compiled_sectors']} small sector(s)")
        if info.get("lapack_sectors", 0):
            ran.append(f"LAPACK on {info['lapack_sectors']} sector(s)")
        if info.get("localized_sectors", 0):
            ran.append(f"{info['localized_sectors']} sector(s) solved on their first layers (surface pieces)")
        return f"{METHOD}: {', '.join(ran) or 'nothing to solve'} (compiled LDL^T PCSHELL, no MUMPS)"


def _sector_pairs(cache: SectorEPS, K, sec, lo, hi, c_lo, c_hi, norm, how: SlepcPairs, info):
    """Every pair of one sector or piece in (lo, hi] (``c_hi - c_lo`` of them) by SLEPc, or None.

    The RQI route (no options in the database): one slice per eigenvalue (see the module
    docstring).  Otherwise up to ``max_slice_modes`` modes: one Krylov-Schur shift-invert solve at
    the target; more: slices of at most that many modes cut by Sylvester counts, one solve at the
    centre of each.
    """
    count = c_hi - c_lo
    plain, tol, max_it, max_slice_modes, bar = how.plain, how.tol, how.max_it, how.max_slice_modes, how.bar
    shift_given = how.target is not None
    target = 0.5 * (lo + hi) if how.target is None else how.target
    cache.load(sec.ab)
    if shift_given:  # the caller's target: one solve when it can hold the window
        if count <= max_slice_modes:
            found = _shift_invert_window(cache, sec, norm, lo, hi, count, target, tol, max_it, bar, info, plain)
            if found is not None:
                return found
    else:
        narrowing = NARROWING_STEPS if sec.n >= NARROWING_MIN_ORDER else 0
        # the RQI route isolates every eigenvalue (clusters stay together); Krylov-Schur takes up to max_slice_modes
        most = 1 if plain else max_slice_modes
        slices = _slices(K, sec, lo, hi, c_lo, c_hi, most, narrowing)
        if slices is not None:
            info["slices"] = info.get("slices", 0) + len(slices)
            parts = [_shift_invert_window(cache, sec, norm, a, b, m, 0.5 * (a + b), tol, max_it, bar, info, plain)
                     for a, b, m in slices]
            if all(p is not None for p in parts):
                found = parts[0] if len(parts) == 1 else _joined(parts, count)
                if found is not None:
                    return found
    return None  # (the engine's LAPACK fallback, or the whole matrix by MUMPS, which slices the spectrum)


def options_present(PETSc) -> bool:
    """Whether PETSc's options database holds ``-eps_*`` or ``-st_*`` entries (then every solve reads them)."""
    return any(key.startswith(("eps_", "st_")) for key in PETSc.Options().getAll())


def one_blas_thread():
    """Context limiting BLAS (numpy's, scipy's and PETSc's OpenBLAS) to one thread: the sectors' dense work
    is tiny (Krylov bases of a few dozen vectors), and two threads on a shared 2-core machine mostly wait
    for each other (measured: a 300-DOF sector's solves 5x slower).  :func:`slabmodes._blas.blas_threads`
    looks the libraries up again once PETSc is loaded, so its BLAS is among those controlled."""
    return blas_threads(1)



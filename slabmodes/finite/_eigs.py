"""Every eigenpair of a distributed H in a window: MUMPS inertia count, SLEPc shift-invert or slicing (private).

* Count: ``#{lambda < sigma}`` is the number of negative pivots of the MUMPS LDL^T
  (Cholesky of a symmetric indefinite matrix) factorization of ``H - sigma I``
  (Sylvester), read with ``MatGetInertia`` of the factor at both window edges.
  A parallel factor needs ``ICNTL(13) = 1`` (no ScaLAPACK root) for its inertia to
  be available; ``ICNTL(24) = 1`` detects null pivots, and an edge whose factor
  has one (the edge sits on an eigenvalue) is moved by a relative 1e-12 and counted again.
* First: spectrum slicing (``EPS_ALL`` on the window), where SLEPc itself factors with
  MUMPS at the interval ends (and inside if needed) and counts with their inertia; the
  window's count is the difference of the end inertias (two factorizations in all for
  a narrow window: the count is free).
* Fall-back (slicing failed or disagrees with its count): the edges counted by
  :func:`inertia_counts`, then Krylov-Schur shift-invert at the window centre asking
  for exactly ``count`` pairs (the ``count`` eigenvalues nearest the centre of
  ``(lo, hi]`` are the window's).

Vectors stay distributed: each rank keeps the rows it owns.
"""
from __future__ import annotations

import time

import numpy as np

from ..errors import CertificationError, ConvergenceError
from ..solvers._slepc import mumps_shift_invert
from ._petsc import petsc_modules

__all__ = ["window_eigenpairs", "inertia_counts", "EigenWindow"]

#: Fall-back shift-invert solves only windows holding at most this many modes.
MAX_SHIFT_INVERT = 40
#: EPS tolerance: relative, on the eigenvalues of the shift-inverted operator.
EPS_TOL = 1e-12
#: Relative move of a window edge that sits on an eigenvalue (a null pivot in the factor).
EDGE_MOVE = 1e-12
#: Ritz values this close (relative to the window scale) to an edge are decided by the count.
EDGE_RTOL = 1e-10


#: MUMPS controls of every factorization here (each overridable in the options database under its
#: prefix): ICNTL(13) = 1 keeps the root front off ScaLAPACK so that a parallel factor has an
#: inertia; ICNTL(24) = 1 detects null pivots; ICNTL(14) = 40 % more workspace than estimated;
#: ICNTL(7) = 4 orders with PORD: the Debian MUMPS here has no METIS/SCOTCH, and its automatic
#: choice (AMF) fills a 3D box ~10x more (16 x 16 x 12 planes: 17.1 against 1.6 Gflop, 9.2 against
#: 3.3 M factor entries).  With METIS, ICNTL(7) = 5 is better still (docs/finite.md).
MUMPS_CONTROLS = (("mat_mumps_icntl_13", 1), ("mat_mumps_icntl_24", 1), ("mat_mumps_icntl_14", 40),
                  ("mat_mumps_icntl_7", 4))


def _mumps_options(opts, prefix: str) -> None:
    for key, value in MUMPS_CONTROLS:
        if not opts.hasName(f"{prefix}{key}"):
            opts.setValue(f"-{prefix}{key}", value)


def _factor_ksp(PETSc, comm, prefix: str):
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setType(PETSc.KSP.Type.PREONLY)
    pc = ksp.getPC()
    pc.setType(PETSc.PC.Type.CHOLESKY)
    pc.setFactorSolverType("mumps")
    _mumps_options(PETSc.Options(), prefix)
    ksp.setFromOptions()
    return ksp


def inertia_counts(A, edges, comm=None) -> tuple[np.ndarray, np.ndarray]:
    """``#{lambda < edge}`` of a (distributed) symmetric PETSc matrix by MUMPS LDL^T inertia.

    Parameters
    ----------
    A : petsc4py.PETSc.Mat
    edges : array_like, shape=(m,)
        Shifts (omega^2).

    Returns
    -------
    counts : ndarray, shape=(m,), int
    edges_used : ndarray, shape=(m,)
        The shifts actually factored (moved off eigenvalues where a null pivot appeared).
    """
    PETSc, _ = petsc_modules()
    comm = comm if comm is not None else A.getComm()
    ksp = _factor_ksp(PETSc, comm, "slabmodes_finite_inertia_")
    shifted = A.duplicate(copy=True)
    out, used = [], []
    try:
        for edge in np.atleast_1d(np.asarray(edges, dtype=float)):
            e = float(edge)
            for attempt in range(8):
                A.copy(shifted, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
                shifted.shift(-e)
                ksp.setOperators(shifted)
                ksp.setUp()
                nneg, nzero, _ = ksp.getPC().getFactorMatrix().getInertia()
                if nzero == 0:
                    break
                e += EDGE_MOVE * 10 ** attempt * max(abs(e), 1.0)
            out.append(int(nneg))
            used.append(e)
    finally:
        ksp.destroy()
        shifted.destroy()
    return np.array(out, dtype=np.int64), np.array(used)


class EigenWindow:
    """The pairs of one window: eigenvalues (omega^2), local vector rows, count, method, timings."""

    def __init__(self, omega2, local_vectors, count, info):
        self.omega2 = omega2
        self.local_vectors = local_vectors
        self.count = count
        self.info = info


def _eps(PETSc, SLEPc, A, comm, *, nev=None, target=None, interval=None, tol=EPS_TOL, max_it=1000):
    eps = SLEPc.EPS().create(comm=comm)
    eps.setOperators(A)
    eps.setProblemType(SLEPc.EPS.ProblemType.HEP)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    opts = PETSc.Options()
    if interval is not None:
        # Slicing builds its inner solvers from the options database: MUMPS with inertia there.
        prefix = "slabmodes_finite_slice_"
        eps.setOptionsPrefix(prefix)
        for key, value in (("st_type", "sinvert"), ("st_ksp_type", "preonly"), ("st_pc_type", "cholesky"),
                           ("st_pc_factor_mat_solver_type", "mumps")):
            if not opts.hasName(f"{prefix}{key}"):
                opts.setValue(f"-{prefix}{key}", value)
        _mumps_options(opts, prefix + "st_")
        eps.setInterval(*interval)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.ALL)
    else:
        prefix = "slabmodes_finite_sinvert_"
        eps.setOptionsPrefix(prefix)
        mumps_shift_invert(PETSc, SLEPc, eps)
        _mumps_options(opts, prefix + "st_")
        eps.setTarget(target)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
        eps.setDimensions(nev=nev, ncv=max(2 * nev + 1, nev + 16))
    eps.setTolerances(tol, max_it)
    eps.setFromOptions()
    return eps


def _collect(eps, A, lo, hi):
    """Converged pairs with lambda in the window widened by the edge tolerance; local rows of the vectors."""
    tol = EDGE_RTOL * max(abs(lo), abs(hi), hi - lo)
    w, cols = [], []
    x = A.createVecRight()
    for i in range(eps.getConverged()):
        lam = float(np.real(eps.getEigenpair(i, x)))
        if lo - tol < lam <= hi + tol:
            w.append(lam)
            cols.append(x.getArray().copy())
    x.destroy()
    n_local = A.getLocalSize()[0]
    y = np.column_stack(cols) if cols else np.zeros((n_local, 0))
    return np.array(w), y, tol


def _reconcile(w, y, lo, hi, count, tol):
    """Keep pairs in ``(lo, hi]``; Ritz values within ``tol`` of an edge are decided by the count."""
    sure = (w > lo + tol) & (w <= hi - tol)
    keep = sure.copy()
    missing = count - int(sure.sum())
    for near in (np.abs(w - hi) <= tol, (np.abs(w - lo) <= tol) & ~(np.abs(w - hi) <= tol)):
        idx = np.flatnonzero(near & ~keep)
        take = idx[:max(min(missing, len(idx)), 0)]
        keep[take] = True
        missing -= len(take)
    order = np.argsort(w[keep])
    return w[keep][order], y[:, keep][:, order]


def window_eigenpairs(A, window_omega2, *, comm=None, max_shift_invert: int = MAX_SHIFT_INVERT,
                      tol: float = EPS_TOL, max_it: int = 1000) -> EigenWindow:
    """Every eigenpair of the distributed symmetric ``A`` with ``lo < lambda <= hi``.

    Collective over ``comm`` (default: the matrix's).  First spectrum slicing on the window
    itself: SLEPc factors ``A - sigma I`` with MUMPS at both ends (and inside when the interval
    needs more shifts) and the count is the difference of those factors' inertias, so the count
    costs no factorization of its own.  If slicing fails or returns a different number of pairs,
    the edges are counted again by :func:`inertia_counts` (moved off eigenvalues) and a
    shift-invert solve at the window centre (``count <= max_shift_invert``) is tried.

    Returns
    -------
    EigenWindow
        ``omega2`` shape=(m,), ``local_vectors`` shape=(n_local, m) (this rank's rows,
        orthonormal columns over all ranks), ``count``, ``info``.

    Raises
    ------
    ConvergenceError
        Fewer pairs than the count converged; ``partial`` is the EigenWindow found.
    CertificationError
        More pairs than the count (the inertia and SLEPc disagree).
    """
    PETSc, SLEPc = petsc_modules()
    comm = comm if comm is not None else A.getComm()
    lo, hi = map(float, window_omega2)
    info = {"ranks": comm.getSize(), "factorization": "MUMPS LDL^T (Cholesky, symmetric indefinite)"}
    n_local = A.getLocalSize()[0]
    t0 = time.perf_counter()
    best, count = None, None

    def run(method, **kwargs):
        eps = _eps(PETSc, SLEPc, A, comm, tol=tol, max_it=max_it, **kwargs)
        try:
            eps.solve()
            w, y, etol = _collect(eps, A, lo, hi)
            record = {"method": method, "iterations": eps.getIterationNumber()}
            if "interval" in kwargs:
                shifts, inertias = eps.getKrylovSchurInertias()
                record.update(shifts=[float(x) for x in shifts], inertias=[int(x) for x in inertias])
        except PETSc.Error as exc:
            info.setdefault("petsc_errors", []).append(f"{method}: {exc}")
            return None
        finally:
            eps.destroy()
        return w, y, etol, record

    found = run("Krylov-Schur spectrum slicing", interval=(lo, hi))
    if found is not None:
        w, y, etol, record = found
        shifts, inertias = record["shifts"], record["inertias"]
        if len(shifts) >= 2 and shifts[0] == lo and shifts[-1] == hi:
            count = int(inertias[-1] - inertias[0])
            info["inertia"] = "MUMPS LDL^T inertia of the slicing's factors at both edges"
        w, y = _reconcile(w, y, lo, hi, count if count is not None else len(w), etol)
        record["found"] = len(w)
        info.setdefault("attempts", []).append(record)
        best = (w, y, record["method"])
    if count is None or best is None or len(best[0]) != count:
        t1 = time.perf_counter()
        (c_lo, c_hi), (lo, hi) = inertia_counts(A, [lo, hi], comm)
        count = int(c_hi - c_lo)
        info.update(inertia="MUMPS LDL^T inertia at both edges", inertia_seconds=time.perf_counter() - t1)
        if count == 0:
            best = (np.zeros(0), np.zeros((n_local, 0)), "inertia count (empty window)")
        elif count <= max_shift_invert:
            found = run("Krylov-Schur shift-invert", nev=count, target=0.5 * (lo + hi))
            if found is not None:
                w, y, etol, record = found
                w, y = _reconcile(w, y, lo, hi, count, etol)
                record["found"] = len(w)
                info.setdefault("attempts", []).append(record)
                if best is None or abs(len(w) - count) < abs(len(best[0]) - count):
                    best = (w, y, record["method"])
    info.update(window_omega2=(lo, hi), eigensolve_seconds=time.perf_counter() - t0)
    if best is None:
        raise ConvergenceError(f"finite solver: every SLEPc solve failed ({info.get('petsc_errors')})",
                               partial=EigenWindow(np.zeros(0), np.zeros((n_local, 0)), count, info))
    w, y, info["method"] = best
    result = EigenWindow(w, y, count, info)
    if len(w) < count:
        raise ConvergenceError(f"finite solver: {len(w)} of the {count} modes of the window converged",
                               partial=result)
    if len(w) > count:
        raise CertificationError(f"finite solver found {len(w)} modes in the window, MUMPS inertia says {count}",
                                 found=len(w), expected=count, partial=result)
    return result

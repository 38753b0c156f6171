"""The ``slepc`` backend: Krylov-Schur shift-invert (or spectrum slicing) with MUMPS, certified by MUMPS inertia.

* Narrow windows: ``EPSKRYLOVSCHUR``, ``EPS_HEP``, ``STSINVERT`` with the target at
  the window centre, ``KSPPREONLY`` + ``PCCHOLESKY`` factored by MUMPS; ``nev`` is
  the inertia count of the window (asking for more drags Krylov into the bulk
  continuum).
* Wide windows (more than ``max_slice_modes`` modes), or when shift-invert misses
  copies of a degenerate pair: spectrum slicing, an EPS interval with
  ``EPS_ALL``, where SLEPc itself counts with MUMPS inertia.
* Counts: ``MatGetInertia`` of the MUMPS Cholesky (LDL^T) factor of
  ``H - sigma I`` at both edges.
* Everything is overridable from PETSc's options database (``PETSC_OPTIONS`` or
  :func:`petsc_options`): ``eps_*``, ``st_*`` for the eigensolver, and
  ``slabmodes_inertia_*`` for the inertia factorization.

PETSc is imported lazily: slabmodes imports without it, and asking for this
backend without it raises :class:`BackendUnavailableError` saying how to install.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import BackendUnavailableError, CertificationError, ConvergenceError

__all__ = ["petsc_modules", "slepc_window", "SlepcWindowSolver", "mumps_inertia_counts", "available"]

INSTALL_HINT = ("the slepc backend needs petsc4py and slepc4py built with real scalars and MUMPS; on Debian run "
                "`sh scripts/setup.sh` (it installs python3-petsc4py-real python3-slepc4py-real and selects the "
                "real PETSc build), or use backend='scipy'")


def petsc_modules():
    """``(PETSc, SLEPc)``, initialised; raises BackendUnavailableError when absent or complex-valued."""
    try:
        import petsc4py
        import slepc4py

        petsc4py.init()
        slepc4py.init()
        from petsc4py import PETSc
        from slepc4py import SLEPc
    except ImportError as exc:
        raise BackendUnavailableError(f"{INSTALL_HINT} ({exc})") from None
    if np.dtype(PETSc.ScalarType) != np.float64:
        raise BackendUnavailableError(f"PETSc is built with {np.dtype(PETSc.ScalarType)} scalars; {INSTALL_HINT}")
    return PETSc, SLEPc


def available() -> bool:
    """Whether the slepc backend can run here."""
    try:
        petsc_modules()
    except BackendUnavailableError:
        return False
    return True


def petsc_options(**options) -> None:
    """Set PETSc options (``eps_tol=1e-12`` -> ``-eps_tol 1e-12``) in the global database."""
    PETSc, _ = petsc_modules()
    db = PETSc.Options()
    for key, value in options.items():
        db[key] = value


class _Matrices:
    """PETSc AIJ matrix for one CSR pattern, refilled in place at every k∥."""

    def __init__(self, PETSc, H: sp.csr_matrix, comm):
        self.PETSc = PETSc
        self.n = H.shape[0]
        self.indptr = H.indptr.astype(PETSc.IntType)
        self.indices = H.indices.astype(PETSc.IntType)
        self.A = PETSc.Mat().createAIJ(size=H.shape, csr=(self.indptr, self.indices, H.data), comm=comm)
        self.A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        self.A.assemble()
        self.shifted = self.A.duplicate(copy=True)

    @classmethod
    def from_petsc(cls, PETSc, A):
        """Wrap an assembled (possibly distributed) PETSc matrix."""
        self = cls.__new__(cls)
        self.PETSc = PETSc
        self.n = A.getSize()[0]
        self.indptr = self.indices = None
        self.A = A
        self.shifted = A.duplicate(copy=True)
        return self

    def matches(self, H) -> bool:
        if self.indptr is None:
            return False
        return (H.shape[0] == self.n and len(H.indices) == len(self.indices)
                and np.array_equal(H.indptr, self.indptr) and np.array_equal(H.indices, self.indices))

    def set(self, H) -> None:
        self.A.setValuesCSR(self.indptr, self.indices, H.data)
        self.A.assemble()


class SlepcWindowSolver:
    """Reusable SLEPc objects (matrix, inertia KSP, EPS) for many matrices of one pattern.

    Parameters
    ----------
    tol : float
        EPS tolerance (default 1e-13, relative, on the eigenvalues of the inverted operator).
    max_it : int
    max_slice_modes : int
        Windows holding more modes go to spectrum slicing.
    """

    def __init__(self, *, tol: float = 1e-13, max_it: int = 1000, max_slice_modes: int = 24, comm=None):
        self.PETSc, self.SLEPc = petsc_modules()
        self.comm = comm if comm is not None else self.PETSc.COMM_SELF
        self.tol = float(tol)
        self.max_it = int(max_it)
        self.max_slice_modes = int(max_slice_modes)
        self._mats = None
        self._inertia_ksp = None

    def _matrices(self, H):
        if self._mats is None or not self._mats.matches(H):
            self._mats = _Matrices(self.PETSc, H, self.comm)
            self._inertia_ksp = None
        else:
            self._mats.set(H)
        return self._mats

    # ------------------------------------------------------------------ inertia
    def counts(self, mats, edges) -> tuple[np.ndarray, np.ndarray]:
        """``#{lambda <= edge}`` from MUMPS LDL^T inertia, moving edges with a zero pivot."""
        PETSc = self.PETSc
        if self._inertia_ksp is None:
            ksp = PETSc.KSP().create(comm=self.comm)
            ksp.setOptionsPrefix("slabmodes_inertia_")
            ksp.setType(PETSc.KSP.Type.PREONLY)
            pc = ksp.getPC()
            pc.setType(PETSc.PC.Type.CHOLESKY)
            pc.setFactorSolverType("mumps")
            opts = PETSc.Options()
            # Inertia of a parallel MUMPS factor needs ICNTL(13) = 1 (no ScaLAPACK root); null pivot detection.
            opts.setValue("-slabmodes_inertia_mat_mumps_icntl_13", 1)
            opts.setValue("-slabmodes_inertia_mat_mumps_icntl_24", 1)
            ksp.setFromOptions()
            self._inertia_ksp = ksp
        ksp = self._inertia_ksp
        out, used = [], []
        for edge in np.atleast_1d(edges):
            e = float(edge)
            for attempt in range(8):
                mats.A.copy(mats.shifted, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
                mats.shifted.shift(-e)
                ksp.setOperators(mats.shifted)
                ksp.setUp()
                nneg, nzero, _ = ksp.getPC().getFactorMatrix().getInertia()
                if nzero == 0:
                    break
                e += 1e-12 * (10 ** attempt) * max(abs(e), 1.0)
            out.append(int(nneg))
            used.append(e)
        return np.array(out), np.array(used)

    # ------------------------------------------------------------------ eigensolves
    def _eps(self, mats, *, nev=None, target=None, interval=None):
        PETSc, SLEPc = self.PETSc, self.SLEPc
        eps = SLEPc.EPS().create(comm=self.comm)
        eps.setOperators(mats.A)
        eps.setProblemType(SLEPc.EPS.ProblemType.HEP)
        eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        ksp = st.getKSP()
        ksp.setType(PETSc.KSP.Type.PREONLY)
        pc = ksp.getPC()
        pc.setType(PETSc.PC.Type.CHOLESKY)
        pc.setFactorSolverType("mumps")
        if interval is not None:
            # Slicing builds inner solvers from the options database: give them MUMPS there.
            eps.setOptionsPrefix("slabmodes_slice_")
            opts = PETSc.Options()
            for key, value in (("st_type", "sinvert"), ("st_ksp_type", "preonly"), ("st_pc_type", "cholesky"),
                               ("st_pc_factor_mat_solver_type", "mumps"), ("mat_mumps_icntl_13", 1)):
                if not opts.hasName(f"slabmodes_slice_{key}"):
                    opts.setValue(f"-slabmodes_slice_{key}", value)
            opts.setValue("-mat_mumps_icntl_13", 1)
            eps.setInterval(*interval)
            eps.setWhichEigenpairs(SLEPc.EPS.Which.ALL)
        else:
            eps.setTarget(target)
            eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
            eps.setDimensions(nev=nev, ncv=max(2 * nev + 1, min(20, mats.n - 1)))
        eps.setTolerances(self.tol, self.max_it)
        eps.setFromOptions()
        return eps

    def _pairs(self, eps, mats, lo, hi, count, vectors):
        from ._scipy import edge_tolerance, reconcile

        tol = edge_tolerance(lo, hi)
        n_conv = eps.getConverged()
        w, cols = [], []
        xr = mats.A.createVecRight()
        for i in range(n_conv):
            lam = eps.getEigenpair(i, xr)
            lam = float(np.real(lam))
            if lo - tol < lam <= hi + tol:
                w.append(lam)
                cols.append(_gather(self.PETSc, xr) if vectors else np.zeros(0))
        w = np.array(w)
        y = np.column_stack(cols) if (cols and vectors) else np.zeros((mats.n, len(w) if vectors else 0))
        w, y = reconcile(w, y if vectors else None, lo, hi, count)
        return w, (y if vectors else np.zeros((mats.n, 0)))

    def solve(self, H, window_omega2, vectors: bool, *, count=None, shift=None, **_ignored):
        """Every eigenpair in the window (see :func:`slepc_window`)."""
        H = sp.csr_matrix(H, dtype=float)
        if window_omega2 is None:
            from ._dense import dense_window

            w, y, c = dense_window(H, None, vectors)[:3]
            return w, y, c, {"method": "dense (whole spectrum requested)"}
        return self.solve_petsc(self._matrices(H), window_omega2, vectors, count=count, shift=shift, H=H)

    def solve_petsc(self, mats, window_omega2, vectors: bool, *, count=None, shift=None, H=None):
        """Eigenpairs in the window of a wrapped PETSc matrix (``H`` for dense fall-backs and Rayleigh-Ritz)."""
        info = {"factorization": "MUMPS Cholesky (LDL^T) via PETSc", "ranks": self.comm.getSize()}
        lo, hi = map(float, window_omega2)
        if count is None:
            (c_lo, c_hi), (lo, hi) = self.counts(mats, [lo, hi])
            count = int(c_hi - c_lo)
            info["inertia"] = "MUMPS LDL^T inertia"
        n = mats.n
        if count == 0:
            return np.zeros(0), (np.zeros((n, 0)) if vectors else None), 0, info
        if H is not None and count + 2 >= n // 2:
            from ._dense import dense_window

            w, y, _ = dense_window(H, (lo, hi), vectors)[:3]
            info["method"] = "dense (window holds most of the spectrum)"
            return w, y, count, info
        w = np.zeros(0)
        if count <= self.max_slice_modes:
            target = 0.5 * (lo + hi) if shift is None else float(shift)
            eps = self._eps(mats, nev=count, target=target)
            eps.solve()
            info.update(method="Krylov-Schur shift-invert", target=target, iterations=eps.getIterationNumber())
            w, y = self._pairs(eps, mats, lo, hi, count, vectors)
            eps.destroy()
        if len(w) != count:
            # Spectrum slicing counts with inertia itself: picks up missed copies of degenerate pairs.
            # Widened a little: SLEPc's own inertia at an edge sitting on an eigenvalue is ambiguous.
            widen = 1e-9 * (hi - lo)
            eps = self._eps(mats, interval=(lo - widen, hi + widen))
            eps.solve()
            info.update(method="Krylov-Schur spectrum slicing", iterations=eps.getIterationNumber())
            w, y = self._pairs(eps, mats, lo, hi, count, vectors)
            eps.destroy()
        if len(w) != count:
            cls = ConvergenceError if len(w) < count else CertificationError
            message = f"slepc backend found {len(w)} modes in the window, inertia says {count}"
            partial = (w, y if vectors else None, count, info)
            if cls is ConvergenceError:
                raise ConvergenceError(message, partial=partial)
            raise CertificationError(message, found=len(w), expected=count, partial=partial)
        if vectors and len(w) and H is not None:
            # Orthonormalise inside clusters (degenerate pairs), then Rayleigh-Ritz.
            q = np.linalg.qr(y)[0]
            w, c = np.linalg.eigh(q.T @ (H @ q))
            y = q @ c
        return w, (y if vectors else None), count, info


def _gather(PETSc, vec) -> np.ndarray:
    """A PETSc vector as a full numpy array on every rank."""
    if vec.getComm().getSize() == 1:
        return vec.getArray().copy()
    scatter, full = PETSc.Scatter.toAll(vec)
    scatter.scatter(vec, full, addv=PETSc.InsertMode.INSERT_VALUES, mode=PETSc.ScatterMode.FORWARD)
    out = full.getArray().copy()
    scatter.destroy()
    full.destroy()
    return out


def mumps_inertia_counts(H, edges) -> np.ndarray:
    """``#{lambda < edge}`` of any real symmetric sparse ``H`` by MUMPS LDL^T inertia."""
    solver = SlepcWindowSolver()
    counts, _ = solver.counts(solver._matrices(sp.csr_matrix(H, dtype=float)), edges)
    return counts


def slepc_window(H, window_omega2, vectors: bool, *, solver: SlepcWindowSolver | None = None, count=None,
                 shift=None, blocks=None, **options):
    """Backend ``"slepc"``: see :class:`SlepcWindowSolver` for ``options``.

    Returns
    -------
    omega2 : ndarray, shape=(m,)
    y : ndarray, shape=(n, m) or None
    count : int
        Certified by MUMPS inertia.
    info : dict
    """
    solver = solver if solver is not None else SlepcWindowSolver(**options)
    return solver.solve(H, window_omega2, vectors, count=count, shift=shift)

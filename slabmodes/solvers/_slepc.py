"""The ``slepc`` backend: SLEPc Krylov-Schur shift-invert (or spectrum slicing), certified by inertia.

* Slab (layered) matrices, the default: the sector engine (:mod:`._layered`: exact symmetry
  sectors, their Sylvester counts as the certificate, surface pieces of thick slabs) with SLEPc as
  its per-sector solver (:class:`._slepc_sectors.SlepcPairs`: inverse iteration then
  Rayleigh-quotient iteration per count-isolated eigenvalue, Krylov-Schur for clusters, the
  compiled banded LDL^T as a PCSHELL, no MUMPS); the whole spectrum is LAPACK on each sector.  ``sectors=False``,
  complex or distributed matrices, and any window that route declines take the MUMPS path below.
* Matrices of at most :data:`SLEPC_DENSE_MAX_DOF` rows (slabs of up to 20 layers) on one rank: dense
  LAPACK, as ``auto`` solves them (no SLEPc set-up pays there).
* Narrow windows: ``EPSKRYLOVSCHUR``, ``EPS_HEP``, ``STSINVERT`` with the target at
  the window centre, ``KSPPREONLY`` + ``PCCHOLESKY`` factored by MUMPS; ``nev`` is
  the inertia count of the window (asking for more drags Krylov into the bulk
  continuum).
* Wide windows (more than ``max_slice_modes`` modes), or when shift-invert misses
  copies of a degenerate pair: spectrum slicing, an EPS interval with
  ``EPS_ALL``, where SLEPc itself counts with MUMPS inertia.
* Counts: the exact block LDL^T inertia of :mod:`._inertia` for block-tridiagonal
  matrices (every slab); ``MatGetInertia`` of the MUMPS Cholesky (LDL^T) factor of
  ``H - sigma I`` at both edges only for other matrices and the distributed solver
  (MUMPS null-pivot handling miscounts edges sitting on eigenvalues).
* Every returned pair has ``||H y - omega^2 y|| <= max(RESIDUAL_RTOL, 10 tol) ||H||_inf ||y||``: a
  target on an eigenvalue (singular shifted matrix) is moved and the solve repeated,
  then spectrum slicing is tried; otherwise :class:`ConvergenceError` carries the good pairs.
* Everything is overridable from PETSc's options database (``PETSC_OPTIONS`` or
  :func:`petsc_options`): ``eps_*``, ``st_*`` for the eigensolver, and
  ``slabmodes_inertia_*`` for the inertia factorization.

PETSc is imported lazily: slabmodes imports without it, and asking for this
backend without it raises :class:`BackendUnavailableError` saying how to install.
"""
from __future__ import annotations

import numpy as np

from .._lazy import scipy_sparse as sp
from .._validate import integer, real_number
from ..errors import BackendUnavailableError, CertificationError, ConvergenceError, ParameterError
from . import _inertia
from ._dense import dense_window
from ._layered import layered_result, layered_spectrum
from .._mpi import local_mpi_defaults
from ._plan import SLEPC_DENSE_MAX_DOF, route
from ._slepc_sectors import SlepcPairs, options_present, usable
from ._window import WindowResult, edge_tolerance, moved_shift, reconcile

__all__ = ["petsc_modules", "slepc_window", "slepc_blocks", "SlepcWindowSolver", "mumps_inertia_counts", "available"]

#: Largest accepted ``||H y - omega^2 y|| / (||H||_inf ||y||)`` of a returned pair.  Converged pairs after
#: Rayleigh-Ritz sit near 1e-15; a singular shift gives 1e-8..1e-6 (the mass-weighted residual of
#: :func:`slabmodes.solvers.residuals` is then larger still, so the margin must be generous).
RESIDUAL_RTOL = 1e-12
#: Shift-invert targets tried (besides the first) before falling back to spectrum slicing.
MAX_TARGET_MOVES = 3
#: SLEPc's default number of eigenpairs kept per slicing shift.
SLICE_DEFAULT_NEV = 40
#: Spectrum-slicing intervals tried, as the window widened on both sides by these fractions of its width.
SLICE_WIDENINGS = (0.0137, 0.0529)

# Matrices up to SLEPC_DENSE_MAX_DOF (_plan) go to dense LAPACK: there the whole problem costs less than
# one SLEPc set-up (N = 10: the sector route 1.1 ms against the dense solve's 0.45 ms).
#: What ``info["method"]`` says of those.
SMALL_DENSE_METHOD = f"dense LAPACK (at most {SLEPC_DENSE_MAX_DOF} DOF: too small for SLEPc to pay)"


INSTALL_HINT = ("the slepc backend needs petsc4py and slepc4py built with real scalars and MUMPS; on Debian run "
                "`sh scripts/setup.sh` (it installs python3-petsc4py-real python3-slepc4py-real and selects the "
                "real PETSc build), or use backend='scipy'")


def petsc_modules(install_hint: str = INSTALL_HINT):
    """``(PETSc, SLEPc)``, initialised; raises BackendUnavailableError (with ``install_hint``) when absent
    or built with complex scalars."""
    INSTALL_HINT = install_hint  # noqa: N806 - the message of this call
    local_mpi_defaults()  # before petsc4py.init() calls MPI_Init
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


def mumps_shift_invert(PETSc, SLEPc, eps) -> None:
    """Shift-and-invert of ``eps`` with one MUMPS Cholesky (LDL^T) factorization per shift."""
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    ksp = st.getKSP()
    ksp.setType(PETSc.KSP.Type.PREONLY)
    pc = ksp.getPC()
    pc.setType(PETSc.PC.Type.CHOLESKY)
    pc.setFactorSolverType("mumps")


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
        Windows (on the sector route: sectors) holding more modes go to spectrum slicing.
    sectors : bool
        Solve slab matrices by the sector engine with SLEPc per sector, shift-and-invert by a
        PCSHELL applying the compiled LDL^T (default); False: the whole matrix with MUMPS.
    """
    def __init__(self, *, tol: float = 1e-13, max_it: int = 1000, max_slice_modes: int = 24, sectors: bool = True,
                 comm=None):
        _checked_options(tol=tol, max_it=max_it, max_slice_modes=max_slice_modes)
        self.sectors = bool(sectors)
        self.PETSc, self.SLEPc = petsc_modules()
        self.comm = comm if comm is not None else self.PETSc.COMM_SELF
        self.tol = float(tol)
        # A looser EPS tolerance asked for on purpose loosens the residual bar with it (the pairs of
        # tol = 1e-4 have residuals ~1e-6: rejecting them sent every solve through all the retries).
        self.residual_rtol = max(RESIDUAL_RTOL, 10.0 * self.tol)
        self.max_it = int(max_it)
        self.max_slice_modes = int(max_slice_modes)
        self._mats = None
        self._inertia_ksp = None
        self._sector_cache = {}
        self._declined = None  # (blocks, window) the sector route declined last: not offered twice
        self.declined = None  # why it declined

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
    def _eps(self, mats, *, nev=None, target=None, interval=None, count=None):
        PETSc, SLEPc = self.PETSc, self.SLEPc
        eps = SLEPc.EPS().create(comm=self.comm)
        eps.setOperators(mats.A)
        eps.setProblemType(SLEPc.EPS.ProblemType.HEP)
        eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
        mumps_shift_invert(PETSc, SLEPc, eps)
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
            if count is not None and count > SLICE_DEFAULT_NEV:
                # SLEPc's slicing keeps nev (default 40) eigenpairs per shift: a cluster of more nearly
                # equal eigenvalues than that inside one sub-interval crashed SLEPc 3.18 (SEGV in
                # EPSSolve with ~300 eigenvalues within 1e-8 relative).  Give every shift room for all.
                eps.setKrylovSchurDimensions(nev=count + 8, ncv=PETSc.DECIDE, mpd=count + 8)
        else:
            eps.setTarget(target)
            eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
            eps.setDimensions(nev=nev, ncv=max(2 * nev + 1, min(20, mats.n - 1)))
        eps.setTolerances(self.tol, self.max_it)
        eps.setFromOptions()
        return eps

    def _pairs(self, eps, mats, lo, hi, count):
        """Converged pairs in the window (vectors always gathered: they are checked), reconciled with ``count``."""

        tol = edge_tolerance(lo, hi)
        w, cols = [], []
        xr = mats.A.createVecRight()
        for i in range(eps.getConverged()):
            lam = float(np.real(eps.getEigenpair(i, xr)))
            if lo - tol < lam <= hi + tol:
                w.append(lam)
                cols.append(_gather(self.PETSc, xr))
        xr.destroy()
        w = np.array(w)
        y = np.column_stack(cols) if cols else np.zeros((mats.n, 0))
        return reconcile(w, y, lo, hi, count)

    def _residuals(self, mats, H, w, y) -> np.ndarray:
        """``||H y - w y|| / (||H||_inf ||y||)`` of every pair (collective over the matrix's ranks)."""
        if len(w) == 0:
            return np.zeros(0)
        if H is not None:
            norm_h = max(float(abs(H).sum(axis=1).max()), 1e-300)
            return np.linalg.norm(H @ y - y * w[None, :], axis=0) / (norm_h * np.linalg.norm(y, axis=0))
        PETSc = self.PETSc
        A = mats.A
        x, r = A.createVecs()
        first, end = x.getOwnershipRange()
        norm_h = max(A.norm(PETSc.NormType.INFINITY), 1e-300)
        out = np.zeros(len(w))
        for j in range(len(w)):
            x.setArray(y[first:end, j])
            A.mult(x, r)
            r.axpy(-w[j], x)
            out[j] = r.norm() / (norm_h * np.linalg.norm(y[:, j]))
        x.destroy()
        r.destroy()
        return out

    def _refine(self, H, w, y):
        """Orthonormalise inside clusters (degenerate pairs), then Rayleigh-Ritz (needs the scipy matrix)."""
        if H is None or len(w) == 0:
            return w, y
        q = np.linalg.qr(y)[0]
        w, c = np.linalg.eigh(q.T @ (H @ q))
        return w, q @ c

    def _run(self, mats, H, lo, hi, count, info, *, target=None, widen=0.0):
        """One EPS solve: shift-invert at ``target``, or (None) slicing of the window widened by ``widen``.

        Returns ``(omega2, y, relative_residuals)``, or None when PETSc raised.
        """
        PETSc = self.PETSc
        if target is None:
            eps = self._eps(mats, interval=(lo - widen, hi + widen), count=count)
        else:
            eps = self._eps(mats, nev=count, target=target)
        try:
            eps.solve()
            w, y = self._pairs(eps, mats, lo, hi, count)
        except PETSc.Error as exc:
            # MUMPS failing on a (numerically) singular shifted matrix, or slicing giving up.
            info.setdefault("petsc_errors", []).append(f"{'slicing' if target is None else target}: {exc}")
            return None
        finally:
            info["iterations"] = info.get("iterations", 0) + eps.getIterationNumber()
            eps.destroy()
        w, y = self._refine(H, w, y)
        return w, y, self._residuals(mats, H, w, y)

    def solve(self, H, window_omega2, vectors: bool, *, count=None, shift=None, blocks=None, **_ignored):
        """Every eigenpair in the window (see :func:`slepc_window`).

        Counts come from the block LDL^T inertia of :mod:`._inertia` when ``H`` is block
        tridiagonal (every slab matrix: exact, and no MUMPS null-pivot heuristics), from
        MUMPS inertia otherwise.  Matrices of at most :data:`SLEPC_DENSE_MAX_DOF` rows on one rank
        are dense LAPACK (:func:`small_dense`).
        """
        if route("slepc", H.shape[0], window=window_omega2 is not None, layered=blocks is not None,
                 ranks=self.comm.getSize()) == "dense":
            return small_dense(H, window_omega2, vectors)  # (refuses -eps_*/-st_* options it cannot honour)
        if self._sector_route(blocks):
            if window_omega2 is None:
                info = {"method": "LAPACK on each symmetry sector (whole spectrum requested)"}
                w, y, hy, _ = layered_spectrum(blocks, vectors, info)
                return WindowResult(w, y, len(w), hy, info)
            found = self.solve_blocks(blocks, window_omega2, vectors, count=count, shift=shift)
            if found is not None:
                return found
            declined = {"sector_route_declined": self.declined}
        else:
            declined = {}
        H = sp.csr_matrix(H, dtype=float)
        if window_omega2 is None:
            whole = dense_window(H, None, vectors)
            return WindowResult(whole.omega2, whole.vectors, whole.certified_count, None,
                                {"method": "dense (whole spectrum requested)"})
        mats = self._matrices(H)
        inertia = None
        if count is None:
            blocks = blocks if blocks is not None else _inertia.from_sparse(H)
            if blocks is not None:
                c, used = _inertia.window_counts(blocks, np.asarray(window_omega2, dtype=float)[None, :])
                count, window_omega2 = int(c[0, 1] - c[0, 0]), tuple(used[0])
                inertia = f"block LDL^T inertia ({blocks.block_size}x{blocks.block_size} blocks)"
        result = self.solve_petsc(mats, window_omega2, vectors, count=count, shift=shift, H=H)
        if inertia or declined:
            result = WindowResult(result.omega2, result.vectors, result.certified_count, None,
                                  {**result.stats, **({"inertia": inertia} if inertia else {}), **declined})
        return result

    def _sector_route(self, blocks) -> bool:
        return self.sectors and usable(blocks) and self.comm.getSize() == 1

    def solve_blocks(self, blocks, window_omega2, vectors: bool, *, count=None, shift=None, residual_weights=None):
        """The window of a layered matrix by the sector engine with SLEPc per sector (:class:`SlepcPairs`).

        Returns a :class:`WindowResult` (``h_times_y`` or physical residuals included), or None when
        that route declines (a count disagrees, a sector fails, no compiled kernels): the caller then
        solves the whole matrix with MUMPS.
        """
        from ._native import kernels

        window = tuple(map(float, window_omega2))
        if not self._sector_route(blocks) or (self._declined is not None and self._declined[0] is blocks
                                              and self._declined[1] == window):
            return None
        info = {"factorization": "compiled (PCSHELL) banded LDL^T per symmetry sector", "ranks": 1,
                "window_omega2": window}
        K = kernels()
        result = None
        if K is None:
            info["sector_route_declined"] = "no compiled band kernels"
        else:
            pairs = SlepcPairs(self._sector_cache, self.PETSc, self.SLEPc, K, target=shift, tol=self.tol,
                               max_it=self.max_it, max_slice_modes=self.max_slice_modes,
                               residual_rtol=self.residual_rtol)
            try:
                result = layered_result(blocks, *window, count, vectors, info, residual_weights, sector_solver=pairs)
            except self.PETSc.Error as exc:  # an option the sector matrices cannot take (e.g. -st_pc_type lu)
                info["sector_route_declined"] = f"PETSc: {exc}"
            if result is None:
                info.setdefault("sector_route_declined", str(info.get("sector_count_mismatch", "declined")))
        if result is None:
            self._declined = (blocks, window)
            self.declined = info["sector_route_declined"]
        return result

    def solve_petsc(self, mats, window_omega2, vectors: bool, *, count=None, shift=None, H=None):
        """Eigenpairs in the window of a wrapped PETSc matrix (``H`` for dense fall-backs and Rayleigh-Ritz).

        Every returned pair has a relative residual ``<= max(RESIDUAL_RTOL, 10 tol)``: a solve whose
        pairs are worse (a target on an eigenvalue makes the shifted matrix singular)
        is repeated at moved targets, then by spectrum slicing; if that still fails,
        :class:`ConvergenceError` carries the good pairs as its ``partial``.
        """
        info = {"factorization": "MUMPS Cholesky (LDL^T) via PETSc", "ranks": self.comm.getSize()}
        lo, hi = map(float, window_omega2)
        if count is None:
            (c_lo, c_hi), (lo, hi) = self.counts(mats, [lo, hi])
            count = int(c_hi - c_lo)
            info["inertia"] = "MUMPS LDL^T inertia"
        info["window_omega2"] = (lo, hi)
        n = mats.n
        if count < 0 or count > n:
            raise CertificationError(f"slepc backend: inertia count {count} of the window is impossible for an "
                                     f"{n} x {n} matrix", found=0, expected=count,
                                     partial=WindowResult.empty(n, vectors, 0, info))
        if count == 0:
            return WindowResult.empty(n, vectors, 0, info)
        if H is not None and count + 2 >= n // 2:
            refuse_database_options(f": the window holds {count} of the {n} eigenvalues, which the slepc backend "
                                    "solves by dense LAPACK (narrow the window to run SLEPc)")
            dense = dense_window(H, (lo - 1e-9 * (hi - lo), hi + 1e-9 * (hi - lo)), True)
            w, y = reconcile(dense.omega2, dense.vectors, lo, hi, count)
            info["method"] = "dense (window holds most of the spectrum)"
            return self._checked(w, y, self._residuals(mats, H, w, y), count, vectors, info)
        width = hi - lo
        centre = 0.5 * (lo + hi) if shift is None else float(shift)
        found = None
        if count <= self.max_slice_modes:
            target = centre
            for attempt in range(MAX_TARGET_MOVES + 1):
                found = self._run(mats, H, lo, hi, count, info, target=target)
                info.update(method="Krylov-Schur shift-invert", target=target, target_moves=attempt)
                if found is not None and np.all(found[2] <= self.residual_rtol):
                    if len(found[0]) == count:
                        return self._checked(*found, count, vectors, info)
                    break  # accurate but incomplete (missed copies of a degenerate pair): slicing below
                # Singular or near-singular factorization (target on an eigenvalue, to rounding):
                # move by a small irrational fraction of the width and solve again.
                target = moved_shift(centre, attempt, width)
        # Spectrum slicing counts with inertia itself: picks up missed copies of degenerate pairs.  The
        # interval is widened: slicing shifts at its ends, and an end on an eigenvalue (a window edge
        # put there on purpose) is a singular shift with poor pairs (relative residuals ~1e-9).
        for fraction in SLICE_WIDENINGS:
            sliced = self._run(mats, H, lo, hi, count, info, target=None, widen=fraction * width)
            if sliced is None:
                continue
            bar = self.residual_rtol
            if found is None or _quality(sliced, count, bar) >= _quality(found, count, bar):
                found = sliced
                info.update(method="Krylov-Schur spectrum slicing", slice_widening=fraction)
            if len(found[0]) == count and np.all(found[2] <= self.residual_rtol):
                break
        if found is None:
            raise ConvergenceError(f"slepc backend: every solve failed ({info.get('petsc_errors')})",
                                   partial=WindowResult.empty(n, vectors, count, info))
        return self._checked(*found, count, vectors, info)

    def _checked(self, w, y, res, count, vectors, info):
        """The final pairs, or ConvergenceError/CertificationError carrying the good ones."""
        good = res <= self.residual_rtol
        info["max_relative_residual"] = float(res.max()) if len(res) else 0.0
        if not good.all():
            w, y = w[good], y[:, good]
            raise ConvergenceError(f"slepc backend: {int((~good).sum())} of the pairs found have relative residual "
                                   f"above {self.residual_rtol:g} (worst {res.max():.1e}); {len(w)} of {count} modes "
                                   "in the window converged", partial=WindowResult(w, y if vectors else None, count, None, info))
        if len(w) != count:
            message = f"slepc backend found {len(w)} modes in the window, inertia says {count}"
            partial = WindowResult(w, y if vectors else None, count, None, info)
            if len(w) < count:
                raise ConvergenceError(message, partial=partial)
            raise CertificationError(message, found=len(w), expected=count, partial=partial)
        return WindowResult(w, y if vectors else None, count, None, info)


def _quality(found, count, bar: float) -> tuple[int, int]:
    """Orders two attempts: more good pairs (residual <= bar), then fewer surplus pairs."""
    w, _, res = found
    return int(np.sum(res <= bar)), -abs(len(w) - count)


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


#: The solvers slepc_blocks made, by their options (reused by later solve() calls of this process).
_PROCESS_SOLVERS: dict = {}


def slepc_blocks(blocks, window_omega2, vectors: bool, options: dict, residual_weights=None):
    """The slepc backend's sector route straight from the layer blocks (no sparse matrix), or None.

    ``options`` are :func:`slepc_window`'s; a solver made here is put into ``options["solver"]``, so
    a declined window goes to MUMPS next without being offered to the sectors again.
    ``residual_weights``: see :func:`._layered.layered_window`.
    """
    if window_omega2 is None or not usable(blocks) or route("slepc", blocks.n, window=True, layered=True) == "dense":
        return None  # (small: the caller's matrix goes to small_dense through slepc_window)
    check_options_database()
    solver = options.get("solver")
    if solver is None:
        try:  # cheap once imported (petsc_modules() costs 0.2 ms); without PETSc, say how to install
            import petsc4py  # noqa: F401
        except ImportError:
            petsc_modules()
        rest = {k: v for k, v in options.items() if k not in ("blocks", "count", "shift", "solver")}
        # one solver per option set for the process: its sector matrices, factorization patterns and EPS
        # objects are refilled by the next solve() instead of built again (15 ms per sector at 1e5 layers)
        try:
            key = tuple(sorted(rest.items()))
            solver = _PROCESS_SOLVERS.get(key)
        except TypeError:  # an unhashable option value: a solver of its own
            key, solver = None, None
        if solver is None:
            solver = SlepcWindowSolver(**rest)
            if key is not None:
                _PROCESS_SOLVERS[key] = solver
        options["solver"] = solver
    return solver.solve_blocks(blocks, window_omega2, vectors, count=options.get("count"), shift=options.get("shift"),
                               residual_weights=residual_weights)


def slepc_window(H, window_omega2, vectors: bool, *, solver: SlepcWindowSolver | None = None, count=None,
                 shift=None, blocks=None, **options):
    """Backend ``"slepc"``: see :class:`SlepcWindowSolver` for ``options``.

    Returns
    -------
    WindowResult
        Certified by block LDL^T inertia (slab matrices) or MUMPS inertia.
    """
    check_options_database()
    if solver is None and options.get("comm") is None and sp.issparse(H) \
            and route("slepc", H.shape[0], window=window_omega2 is not None, layered=blocks is not None) == "dense":
        _checked_options(**options)  # (a misspelt value is still an error)
        return small_dense(H, window_omega2, vectors)
    solver = solver if solver is not None else SlepcWindowSolver(**options)
    return solver.solve(H, window_omega2, vectors, count=count, shift=shift, blocks=blocks)


def check_options_database() -> None:
    """Refuse an ``-eps_*`` / ``-st_*`` entry of PETSc's options database that SLEPc rejects (a misspelt
    type, a bad value) with ParameterError and PETSc's own message, before any solver object reads it
    (an EPS configured by the sector route and then failing ``setFromOptions`` crashes when destroyed).
    """
    PETSc, SLEPc = petsc_modules()
    if not options_present(PETSc):
        return
    probe = SLEPc.EPS().create(comm=PETSc.COMM_SELF)
    try:
        probe.setFromOptions()
        probe.getST().setFromOptions()
    except PETSc.Error as exc:
        lines = [line.split("]", 1)[-1].strip() for line in str(exc).splitlines()]
        reason = next((line for line in reversed(lines) if line), f"error code {exc.ierr}")
        raise ParameterError(f"PETSc options database ({', '.join(_option_entries(PETSc))}): {reason}") from None
    finally:
        probe.destroy()


def _option_entries(PETSc) -> list[str]:
    """``-eps_type bogus``-style strings of the database's SLEPc entries."""
    return [f"-{key} {value}".strip() for key, value in sorted(PETSc.Options().getAll().items())
            if key.startswith(("eps_", "st_"))]


def refuse_database_options(why: str) -> None:
    """ParameterError naming the ``-eps_*`` / ``-st_*`` entries of PETSc's options database, if there are any,
    for a solve that cannot honour them (``why`` follows "cannot be honoured")."""
    PETSc, _ = petsc_modules()
    if options_present(PETSc):
        raise ParameterError(f"PETSc options database ({', '.join(_option_entries(PETSc))}) cannot be honoured{why}")


def small_dense(H, window_omega2, vectors: bool) -> WindowResult:
    """A small matrix's window by dense LAPACK, as ``auto`` solves it (every eigenvalue computed: the
    count is exact).  ``-eps_*`` / ``-st_*`` entries of PETSc's options database cannot be honoured
    there: ParameterError naming them."""
    refuse_database_options(f" for a {H.shape[0]}-DOF matrix: the slepc backend solves matrices of at most "
                            f"{SLEPC_DENSE_MAX_DOF} DOF by dense LAPACK (a thicker slab runs SLEPc)")
    result = dense_window(H, tuple(map(float, window_omega2)), vectors)
    return WindowResult(result.omega2, result.vectors, result.certified_count, result.h_times_y,
                        {**result.stats, "method": SMALL_DENSE_METHOD})


def _checked_options(*, tol=1e-13, max_it=1000, max_slice_modes=24, sectors=True, comm=None) -> None:
    """The checks of :class:`SlepcWindowSolver`'s options that need no PETSc (bad values raise ParameterError)."""
    real_number("tol", tol, positive=True)
    integer("max_it", max_it, minimum=1)
    integer("max_slice_modes", max_slice_modes, minimum=1)

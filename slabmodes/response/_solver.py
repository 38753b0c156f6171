"""Sparse direct solves of ``(K - omega^2 M (1 + i s)) q = f``, one factorization per frequency (private).

Time dependence ``exp(-i omega t)`` (as mode export): a damping C enters as ``- i omega C``.

Two backends, same interface (:class:`ForcedSolver`):

``"scipy"``
    SuperLU in complex arithmetic (``scipy.sparse.linalg.splu``, COLAMD ordering)
    at every frequency.  SuperLU exposes no reusable symbolic factorization:
    feeding the first frequency's ``perm_c`` back with natural ordering was
    measured 19x slower with 2.5x the fill (96 000 DOF: 153 s vs 8 s), because the
    supernode/etree postorder is lost; the COLAMD ordering itself is cheap.
``"petsc"``
    MUMPS through PETSc.  Debian's PETSc is the real-scalar build, so the complex
    system ``(A + iB)(x + iy) = g + ih`` is passed in real 2x2 block form.  When K
    is real (``k_y = 0``) A and B are symmetric and the form
    ``[[A, B], [B, -A]] [x; -y] = [g; h]`` is symmetric too: MUMPS then does an
    LDL^T (half the factor).  Otherwise ``[[A, -B], [B, A]] [x; y] = [g; h]`` with LU.
    Real and imaginary parts are interleaved per DOF to keep the blocks local.
    One PETSc matrix is kept for the whole sweep, so MUMPS reuses its analysis
    (ordering and symbolic factorization) at every new frequency.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl
from numpy.typing import NDArray

from .._validate import choice
from ..errors import BackendUnavailableError

__all__ = ["ForcedSolver", "SOLVER_BACKENDS", "petsc_available"]

SOLVER_BACKENDS = ("scipy", "petsc")


def petsc_available() -> bool:
    """True when petsc4py with MUMPS can be imported."""
    try:
        from petsc4py import PETSc  # noqa: F401
    except ImportError:
        return False
    return True


class ForcedSolver:
    """Factorize and solve the forced problem of one ribbon at a sequence of frequencies.

    Parameters
    ----------
    stiffness : sparse, shape=(n, n)
        K in SI units (real symmetric or complex Hermitian).
    mass_diagonal : ndarray, shape=(n,)
    loss : ndarray, shape=(n,)
        Loss factor ``s`` of every DOF (0 outside absorbing margins).
    backend : {"scipy", "petsc"}
    """

    def __init__(self, stiffness, mass_diagonal: NDArray, loss: NDArray, backend: str = "scipy"):
        choice("solver backend", backend, SOLVER_BACKENDS)
        if backend == "petsc" and not petsc_available():
            raise BackendUnavailableError("backend 'petsc' needs petsc4py (Debian python3-petsc4py-real)")
        self.backend = backend
        self.stiffness = sp.csr_matrix(stiffness)
        self.n = self.stiffness.shape[0]
        self.mass = np.asarray(mass_diagonal, dtype=float)
        self.loss = np.asarray(loss, dtype=float)
        self.real_stiffness = not np.iscomplexobj(self.stiffness.data) or not np.any(self.stiffness.data.imag)
        self._petsc = None
        if backend == "petsc":
            self._setup_petsc_pattern()

    # ------------------------------------------------------------------ system
    def system_matrix(self, frequency_hz: float) -> sp.csr_matrix:
        """``K - omega^2 M (1 + i s)``, complex CSR, shape=(n, n)."""
        omega2 = (2 * np.pi * frequency_hz) ** 2
        return (self.stiffness - sp.diags(omega2 * self.mass * (1 + 1j * self.loss))).tocsr()

    def solve(self, frequency_hz: float, force: NDArray) -> tuple[NDArray[np.complex128], dict]:
        """The response ``q`` (shape=(n,) complex) to ``force`` and timing/memory details.

        Returns
        -------
        q : ndarray, shape=(n,), complex128
        info : dict
            ``factor_seconds``, ``solve_seconds``, ``factor_megabytes`` (size of the factors),
            ``backend``, ``reused_analysis`` (bool).
        """
        f = np.asarray(force, dtype=complex)
        if self.backend == "scipy":
            return self._solve_scipy(frequency_hz, f)
        return self._solve_petsc(frequency_hz, f)

    # ------------------------------------------------------------------ scipy
    def _solve_scipy(self, frequency_hz, f):
        a = self.system_matrix(frequency_hz).tocsc()
        t0 = time.perf_counter()
        lu = spl.splu(a, permc_spec="COLAMD")
        t1 = time.perf_counter()
        q = lu.solve(f)
        t2 = time.perf_counter()
        return q, {"backend": "scipy", "factor_seconds": t1 - t0, "solve_seconds": t2 - t1,
                   "factor_megabytes": (lu.L.nnz + lu.U.nnz) * 16 / 1e6, "reused_analysis": False}

    # ------------------------------------------------------------------ PETSc / MUMPS
    def _block_matrix(self, frequency_hz) -> sp.csr_matrix:
        omega2 = (2 * np.pi * frequency_hz) ** 2
        k = self.stiffness
        a = (k.real - sp.diags(omega2 * self.mass)).tocsr()
        b = sp.diags(-omega2 * self.mass * self.loss) + (k.imag if np.iscomplexobj(k.data) else 0 * k)
        if self.real_stiffness:
            big = sp.bmat([[a, b], [b, -a]])
        else:
            big = sp.bmat([[a, -b], [b, a]])
        big = big.tocsr()
        # Interleave (real, imaginary) of each DOF: unknown 2 j + r.
        n = self.n
        order = np.empty(2 * n, dtype=np.int64)
        order[0::2] = np.arange(n)
        order[1::2] = n + np.arange(n)
        big = big[order][:, order].tocsr()
        big.sort_indices()
        return big

    def _setup_petsc_pattern(self):
        from petsc4py import PETSc

        # Pattern from a matrix whose loss and mass terms are all nonzero, so it never changes.
        big = self._block_matrix(1.0)
        mat = PETSc.Mat().createAIJ(size=big.shape, csr=(big.indptr.astype(PETSc.IntType),
                                                         big.indices.astype(PETSc.IntType), big.data))
        if self.real_stiffness:
            mat.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        ksp = PETSc.KSP().create(comm=PETSc.COMM_SELF)
        ksp.setOperators(mat)
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("cholesky" if self.real_stiffness else "lu")
        pc.setFactorSolverType("mumps")
        self._petsc = {"mat": mat, "ksp": ksp, "pattern": (big.indptr.copy(), big.indices.copy()),
                       "factored": False}

    def _solve_petsc(self, frequency_hz, f):
        from petsc4py import PETSc

        st = self._petsc
        big = self._block_matrix(frequency_hz)
        indptr, indices = st["pattern"]
        # The loss diagonal can vanish (no margins): keep the stored pattern by construction.
        if not (np.array_equal(big.indptr, indptr) and np.array_equal(big.indices, indices)):
            big = (big + 0.0 * sp.csr_matrix((np.ones(len(indices)), indices, indptr), shape=big.shape)).tocsr()
            big.sort_indices()
        mat = st["mat"]
        mat.zeroEntries()
        mat.setValuesCSR(indptr.astype(PETSc.IntType), indices.astype(PETSc.IntType), big.data)
        mat.assemble()
        ksp = st["ksp"]
        reused = st["factored"]
        t0 = time.perf_counter()
        ksp.setOperators(mat)
        ksp.setUp()
        t1 = time.perf_counter()
        rhs = np.empty(2 * self.n)
        rhs[0::2], rhs[1::2] = f.real, f.imag
        b = PETSc.Vec().createWithArray(rhs, comm=PETSc.COMM_SELF)
        x = b.duplicate()
        ksp.solve(b, x)
        t2 = time.perf_counter()
        sol = x.getArray().copy()
        second = -sol[1::2] if self.real_stiffness else sol[1::2]
        q = sol[0::2] + 1j * second
        factor = ksp.getPC().getFactorMatrix()
        st["factored"] = True
        return q, {"backend": "petsc", "factor_seconds": t1 - t0, "solve_seconds": t2 - t1,
                   "factor_megabytes": float(factor.getMumpsInfog(22)), "reused_analysis": reused}

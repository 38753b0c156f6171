"""MUMPS LDL^T factorizations of ``H - sigma I`` for one box matrix: inertia, block solves, cost (private).

One :class:`ShiftedFactor` owns one PETSc KSP (``PREONLY`` + ``PCCHOLESKY`` by MUMPS, symmetric
indefinite LDL^T) and one shifted copy of the matrix.  Every :meth:`ShiftedFactor.factor` after the
first refactors the same nonzero pattern, so MUMPS's analysis (ordering and symbolic
factorization, a third of the first factorization's time on a 20 736-DOF box) runs once per
matrix, whatever the number of shifts.

* Inertia: ``#{lambda < sigma}`` is the number of negative pivots of the factor (Sylvester),
  read with ``MatGetInertia``; a parallel factor has one only with ``ICNTL(13) = 1`` (no
  ScaLAPACK root).  ``ICNTL(24) = 1`` reports null pivots: a shift on an eigenvalue (to
  working precision) is moved by :func:`slabmodes.solvers._window.moved_shift`, the slab
  solver's one rule.
* Block solves: ``MatMatSolve`` with the right-hand sides as one (distributed) dense matrix: MUMPS
  reads the factor once for the whole block (8 right-hand sides: 8.6 ms each against 47 ms for
  one at a time on the 20 736-DOF box).
* Cost: ``RINFOG(1)`` (flops of the elimination), ``INFOG(29)`` (factor entries), ``INFOG(22)``
  (MB of memory, all ranks) of the last factorization, and its wall time.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..solvers._window import SingularShiftError, moved_shift
from ._petsc import petsc_modules

__all__ = ["MUMPS_CONTROLS", "ShiftedFactor", "FactorCost", "MAX_SHIFT_MOVES"]

#: MUMPS controls of every factorization (each overridable in the options database under the
#: factor's prefix): ICNTL(13) = 1 keeps the root front off ScaLAPACK so that a parallel factor has
#: an inertia; ICNTL(24) = 1 detects null pivots; ICNTL(14) = 40 % more workspace than estimated;
#: ICNTL(7) = 4 orders with PORD, the best ordering this MUMPS computes itself (it is built without METIS
#: and SCOTCH; AMD/QAMD fill a 24 x 24 x 12 box 3.3x more flops, AMF 11x: BENCHMARKS.md, "Finite
#: samples").  METIS reaches MUMPS only through its C interface (:mod:`._mumps_direct`, one rank).
MUMPS_CONTROLS = (("mat_mumps_icntl_13", 1), ("mat_mumps_icntl_24", 1), ("mat_mumps_icntl_14", 40),
                  ("mat_mumps_icntl_7", 4))
#: Shifts tried after the first when the shifted matrix is singular (null pivots, or MUMPS fails).
MAX_SHIFT_MOVES = 8


def factor_moving_shift(factor_at, sigma: float, scale: float) -> tuple[float, int]:
    """Factor at ``sigma`` with ``factor_at`` or, where that is singular, at the nearest moved shift.

    ``factor_at(s)`` returns ``(negative, zero)`` pivots (zero = -1: MUMPS failed); both MUMPS
    factors (:class:`ShiftedFactor`, :class:`._mumps_direct.DirectFactor`) move their shifts by this
    one rule.  Returns ``(shift, #{lambda < shift})``; raises SingularShiftError after
    :data:`MAX_SHIFT_MOVES` moves.
    """
    s = float(sigma)
    for attempt in range(MAX_SHIFT_MOVES + 1):
        nneg, nzero = factor_at(s)
        if nzero == 0:
            return s, nneg
        s = moved_shift(float(sigma), attempt, scale)
    raise SingularShiftError(f"the box matrix minus {sigma:.9g} (rad/s)^2 stayed singular after "
                              f"{MAX_SHIFT_MOVES} moves of the shift by multiples of {scale:.3g}")


@dataclass(frozen=True)
class FactorCost:
    """What one MUMPS factorization cost: ``seconds`` (wall), ``flops`` (RINFOG(1)), ``entries``
    (INFOG(29), factor entries), ``memory_mb`` (INFOG(22), all ranks), ``analysis`` (whether it ran
    MUMPS's analysis phase too)."""

    seconds: float
    flops: float
    entries: int
    memory_mb: int
    analysis: bool


class ShiftedFactor:
    """The MUMPS LDL^T factor of ``A - sigma I`` for one shift at a time (collective over ``A``'s ranks).

    Parameters
    ----------
    A : petsc4py.PETSc.Mat
        Symmetric (SEQAIJ or MPIAIJ), assembled.
    prefix : str
        Options prefix of the KSP (MUMPS controls under ``{prefix}mat_mumps_*``).
    """

    def __init__(self, A, prefix: str = "slabmodes_box_"):
        PETSc, _ = petsc_modules()
        self.PETSc = PETSc
        self.A = A
        self.comm = A.getComm()
        opts = PETSc.Options()
        for key, value in MUMPS_CONTROLS:
            if not opts.hasName(f"{prefix}{key}"):
                opts.setValue(f"-{prefix}{key}", value)
        ksp = PETSc.KSP().create(comm=self.comm)
        ksp.setOptionsPrefix(prefix)
        ksp.setType(PETSc.KSP.Type.PREONLY)
        pc = ksp.getPC()
        pc.setType(PETSc.PC.Type.CHOLESKY)
        pc.setFactorSolverType("mumps")
        ksp.setFromOptions()
        self.ksp = ksp
        self.shifted = A.duplicate(copy=True)
        self.sigma = None
        self.costs: list[FactorCost] = []
        self.n_local, self.n = A.getLocalSize()[0], A.getSize()[0]

    # ------------------------------------------------------------------ factorizations
    def _factor_at(self, sigma: float) -> tuple[int, int]:
        """Factor at ``sigma``; ``(negative, zero)`` pivots, zero = -1 when MUMPS failed (singular)."""
        PETSc = self.PETSc
        self.A.copy(self.shifted, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        self.shifted.shift(-sigma)
        first = not self.costs
        t0 = time.perf_counter()
        self.ksp.setOperators(self.shifted)
        try:
            self.ksp.setUp()
        except PETSc.Error:
            self.sigma = None
            return 0, -1
        F = self.ksp.getPC().getFactorMatrix()
        entries = int(F.getMumpsInfog(29))  # negative: minus the count in millions (32-bit overflow)
        self.costs.append(FactorCost(time.perf_counter() - t0, float(F.getMumpsRinfog(1)),
                                     entries if entries >= 0 else -entries * 1_000_000,
                                     int(F.getMumpsInfog(22)), first))
        if F.getMumpsInfog(1) < 0:
            self.sigma = None
            return 0, -1
        self.sigma = float(sigma)
        nneg, nzero, _ = F.getInertia()
        return int(nneg), int(nzero)

    def factor(self, sigma: float, scale: float) -> tuple[float, int]:
        """Factor ``A - s I`` at ``s = sigma`` or, where that is singular, the nearest moved shift.

        Parameters
        ----------
        sigma : float
        scale : float
            The move's scale (:func:`~slabmodes.solvers._window.moved_shift`): the edge tolerance
            for a window edge (the moved edge stays inside the band where rounding decides), the
            window width for a shift-invert pole.

        Returns
        -------
        shift : float
            The shift factored.
        below : int
            ``#{lambda < shift}`` (negative pivots).

        Raises
        ------
        SingularShiftError
            Every moved shift was singular too.
        """
        return factor_moving_shift(self._factor_at, sigma, scale)

    # ------------------------------------------------------------------ solves
    def solve(self, X: np.ndarray) -> np.ndarray:
        """``(A - sigma I)^-1 X`` for this rank's rows ``X`` (shape=(n_local, r)), one MUMPS block solve."""
        PETSc = self.PETSc
        if self.sigma is None:
            raise RuntimeError("ShiftedFactor.solve before a successful factor()")
        r = X.shape[1]
        B = PETSc.Mat().createDense(((self.n_local, self.n), (None, r)), array=np.asfortranarray(X, dtype=float),
                                    comm=self.comm)
        B.assemble()
        Y = PETSc.Mat().createDense(((self.n_local, self.n), (None, r)), comm=self.comm)
        Y.setUp()
        Y.assemble()
        try:
            self.ksp.getPC().getFactorMatrix().matSolve(B, Y)
            out = np.array(Y.getDenseArray(), order="F", copy=True)
        finally:
            B.destroy()
            Y.destroy()
        return out

    def destroy(self) -> None:
        self.ksp.destroy()
        self.shifted.destroy()

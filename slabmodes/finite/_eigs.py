"""Every eigenpair of a distributed H in a window: two inertias at the edges, one shift-invert factor inside (private).

For a window ``(lo, hi]`` of a (distributed) symmetric PETSc matrix:

1. **Count.**  MUMPS LDL^T of ``H - lo I`` and ``H - hi I`` (one KSP, so MUMPS's analysis runs
   once); the window holds ``n(hi) - n(lo)`` eigenvalues, ``n`` the negative pivots (Sylvester).
   An edge on an eigenvalue (null pivot) is moved inside the slab solver's edge band
   (:func:`~slabmodes.solvers._window.moved_shift` by :func:`~slabmodes.solvers._window.edge_tolerance`):
   an eigenvalue that close to an edge may fall either side by rounding anyway.
2. **Slices.**  A window holding many modes is cut into slices at interior edges (each counted
   the same way) when that is cheaper: a slice costs one more factorization, and saves the
   orthogonalisation of a basis that grows with its modes (:func:`slice_count`, from the measured
   factorization's flops).
3. **Pairs.**  One more factorization at the centre of each slice; block Lanczos on it
   (:mod:`._lanczos`) until the slice's ``count`` pairs have residual ``<= RESIDUAL_RTOL``
   ``||H||_inf``; the centre's inertia splits the count and checks it.  If the Lanczos run
   falls short, it is repeated once with a block of ``count + 8`` columns (the cluster guard the
   slab solver gives SLEPc: any multiplicity up to the count is then resolved).
4. **Edges.**  The pairs are reconciled with the count by the slab solver's rule
   (:func:`~slabmodes.solvers._window.reconcile`).

Vectors stay distributed: each rank keeps the rows it owns.  The result is a
:class:`~slabmodes.solvers._window.WindowResult` (``vectors``: this rank's rows), and so is
the ``partial`` of every error raised here.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .._validate import choice
from ..errors import CertificationError, ConvergenceError, ParameterError
from ..solvers._window import SingularShiftError, WindowResult, edge_tolerance, moved_shift, reconcile
from ._lanczos import DEFAULT_BLOCK, block_lanczos
from ._mumps import ShiftedFactor
from ._petsc import petsc_modules

__all__ = ["window_eigenpairs", "inertia_counts", "slice_count", "RESIDUAL_RTOL", "CLUSTER_GUARD", "ORDERINGS"]

#: Largest accepted ``||H y - omega^2 y|| / (||H||_inf ||y||)`` (the slab solver's bar).
RESIDUAL_RTOL = 1e-12
#: The retry's block is ``count + CLUSTER_GUARD`` columns (the slab solver's nev = mpd = count + 8).
CLUSTER_GUARD = 8
#: Seed of the starting blocks (the same global vectors on any number of ranks).
START_SEED = 20261222
#: Orthogonalisation flops of a slice of k modes, per DOF and k^2: classical Gram-Schmidt twice
#: over a basis of BASIS_PER_MODE k columns grown a block at a time (4 m^2 per row, m ~ 7.6 k measured).
ORTH_FLOPS_PER_DOF_MODE2 = 4 * 7.6 ** 2


def slice_count(count: int, n_dof: int, factor_flops: float, max_slices: int = 64) -> int:
    """Slices of a window of ``count`` modes that minimise factorizations plus orthogonalisation.

    ``S`` slices cost ``2 S - 1`` factorizations more than the two edges (a centre each, and the
    interior edges) and ``S`` orthogonalisations of ``count / S`` modes; both are measured in
    flops (``factor_flops``: MUMPS's RINFOG(1) of one factorization of this matrix), so the
    optimum does not depend on the machine.
    """
    best, best_cost = 1, math.inf
    for s in range(1, max(1, min(max_slices, count)) + 1):
        cost = (2 * s - 1) * factor_flops + s * ORTH_FLOPS_PER_DOF_MODE2 * n_dof * (count / s) ** 2
        if cost < best_cost:
            best, best_cost = s, cost
    return best


class _Products:
    """``H Y`` for blocks of this rank's rows (one PETSc MatMatMult)."""

    def __init__(self, PETSc, A):
        self.PETSc, self.A = PETSc, A
        self.n_local, self.n = A.getLocalSize()[0], A.getSize()[0]

    def __call__(self, Y):
        PETSc = self.PETSc
        B = PETSc.Mat().createDense(((self.n_local, self.n), (None, Y.shape[1])),
                                    array=np.asfortranarray(Y, dtype=float), comm=self.A.getComm())
        B.assemble()
        C = self.A.matMult(B)
        try:
            return np.array(C.getDenseArray(), order="F", copy=True)
        finally:
            B.destroy()
            C.destroy()


def inertia_counts(A, edges, scale: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``#{lambda < edge}`` of a (distributed) symmetric PETSc matrix by MUMPS LDL^T inertia.

    Parameters
    ----------
    A : petsc4py.PETSc.Mat
    edges : array_like, shape=(m,)
        Shifts (omega^2).
    scale : float, optional
        Move of a singular edge (default: the edge tolerance of the span of ``edges``).

    Returns
    -------
    counts : ndarray, shape=(m,), int
    edges_used : ndarray, shape=(m,)
        The shifts actually factored (moved off eigenvalues where a null pivot appeared).
    """
    edges = np.atleast_1d(np.asarray(edges, dtype=float))
    scale = edge_tolerance(edges.min(), edges.max()) if scale is None else float(scale)
    factor = ShiftedFactor(A, "slabmodes_box_inertia_")
    try:
        done = [factor.factor(e, scale) for e in edges]
    finally:
        factor.destroy()
    return np.array([c for _, c in done], dtype=np.int64), np.array([s for s, _ in done])


#: Bytes per row of the Lanczos basis per column, and columns per mode (the basis grows to ~10 per mode).
BASIS_BYTES_PER_ENTRY = 8


def check_factor_fits(factor_bytes: float, n_local: int, block: int, modes: int = 0) -> None:
    """Refuse a factorization whose MUMPS estimate (plus the Lanczos basis) exceeds the memory available.

    Raises
    ------
    ParameterError
        Naming MUMPS's estimate, the basis and the memory available.
    """
    from .._memory import available_bytes
    from ._lanczos import BASIS_PER_MODE

    basis = BASIS_BYTES_PER_ENTRY * n_local * (BASIS_PER_MODE * max(modes, 1) + 8 * block)
    have = available_bytes()
    if factor_bytes + basis > have:
        raise ParameterError(f"the factorization of this box needs about {factor_bytes / 1e9:.3g} GB (MUMPS analysis "
                             f"estimate, in core) plus {basis / 1e9:.3g} GB of Lanczos basis, but "
                             f"{have / 1e9:.3g} GB are available")


def _start_block(n: int, first_row: int, n_local: int, columns: int, seed: int) -> np.ndarray:
    """This rank's rows of a seeded global random block (the same vectors on any number of ranks)."""
    return np.asfortranarray(np.random.default_rng(seed).standard_normal((n, columns))[first_row:first_row + n_local])


#: Orderings of the factorizations: ``metis`` (serial only: METIS nested dissection through MUMPS's own
#: interface, :mod:`._mumps_direct`), ``pord`` (MUMPS's PORD through PETSc; every run on several ranks),
#: ``auto`` (metis where it can run, else pord).
ORDERINGS = ("auto", "metis", "pord")


def _factor(A, rows, ordering: str, groups=None):
    """The factorization object of a window: METIS through MUMPS directly, or PORD through PETSc."""
    from ._ordering import metis_available

    serial = A.getComm().getSize() == 1
    if ordering == "metis" and not (serial and rows is not None):
        raise ParameterError("ordering='metis' runs on one rank with the matrix's rows given (MUMPS through "
                             "PETSc takes no user ordering)")
    if ordering == "metis" or (ordering == "auto" and serial and rows is not None and metis_available()):
        from ._mumps_direct import DirectFactor, available
        from ._ordering import nested_dissection

        if available():
            return DirectFactor(rows, nested_dissection(rows, groups)), "MUMPS LDL^T (symmetric indefinite), METIS nested dissection"
        if ordering == "metis":
            raise ParameterError("ordering='metis' needs libdmumps 5.5 (MUMPS's C interface)")
    return ShiftedFactor(A), "MUMPS LDL^T (Cholesky, symmetric indefinite) through PETSc, PORD"


def auto_block(count: int) -> int:
    """Columns per block solve for a slice of ``count`` modes: about half the count, 3 to DEFAULT_BLOCK.

    Block Krylov needs a roughly fixed number of steps (12-15 here) whatever the block, so small slices
    pay for columns they do not need: the 4-7-mode sectors of the 20 736-DOF box took 57-60
    right-hand sides each with 3 columns against 112-120 with 8 (the whole box's 22 modes: 8 best).
    At least 3 columns resolve the exactly degenerate pairs of a symmetric box solved unsplit.
    """
    return int(min(DEFAULT_BLOCK, max(3, -(-int(count) // 2))))


def window_eigenpairs(A, window_omega2, *, first_row: int = 0, block: int | None = None,
                      rtol: float = RESIDUAL_RTOL, max_slice_modes: int | None = None, rows=None,
                      groups=None, ordering: str = "auto") -> WindowResult:
    """Every eigenpair of the distributed symmetric ``A`` with ``lo < lambda <= hi`` (collective).

    Parameters
    ----------
    A : petsc4py.PETSc.Mat
    window_omega2 : (float, float)
    first_row : int
        Global index of this rank's first row (the starting vectors are global).
    block : int, optional
        Columns per block solve (default :func:`auto_block` of each slice's count).
    rtol : float
        Residual bar, relative to ``||H||_inf``.
    max_slice_modes : int, optional
        At most this many modes per slice (default: chosen by :func:`slice_count`).
    rows : scipy.sparse matrix, optional
        The whole matrix as scipy CSR (one rank): lets ``ordering`` use METIS.
    groups : ndarray of int, shape=(n,), optional
        Rows METIS keeps together (see :func:`._ordering.nested_dissection`).
    ordering : {"auto", "metis", "pord"}
        See :data:`ORDERINGS`.

    Returns
    -------
    WindowResult
        ``omega2`` shape=(m,) ascending, ``vectors`` shape=(n_local, m) (this rank's rows,
        orthonormal over all ranks), ``certified_count``, ``residuals`` (relative to ``||H||_inf``),
        ``stats`` (factorizations with their flops and seconds, right-hand sides, slices).

    Raises
    ------
    ConvergenceError
        Fewer pairs than the count met the residual bar; ``partial`` is the WindowResult of the good ones.
    CertificationError
        More pairs than the count (cannot happen with orthonormal pairs; kept as the contract).
    """
    PETSc, _ = petsc_modules()
    comm = A.getComm()
    mpi = comm.tompi4py() if comm.getSize() > 1 else None

    def allreduce(a):
        return mpi.allreduce(a) if mpi is not None else a

    lo, hi = map(float, window_omega2)
    n_local, n = A.getLocalSize()[0], A.getSize()[0]
    tol = edge_tolerance(lo, hi)
    t0 = time.perf_counter()
    choice("ordering", ordering, ORDERINGS)
    factor, factorization = _factor(A, rows, ordering, groups)
    if hasattr(factor, "analyse"):
        try:
            check_factor_fits(factor.analyse(), n_local, block or DEFAULT_BLOCK)
        except ParameterError:
            factor.destroy()
            raise
    stats = {"ranks": comm.getSize(), "factorization": factorization,
             "method": "MUMPS inertia at the edges + block Lanczos on one shift-invert factor per slice"}
    products = _Products(PETSc, A)
    norm_h = max(float(A.norm(PETSc.NormType.INFINITY)), 1e-300)
    try:
        try:
            (lo_used, n_lo), (hi_used, n_hi) = factor.factor(lo, tol), factor.factor(hi, tol)
        except SingularShiftError as exc:
            raise ConvergenceError(f"finite solver: {exc}", partial=WindowResult.empty(n_local, True, 0, stats)) from None
        count = n_hi - n_lo
        stats.update(window_omega2=(lo_used, hi_used), inertia="MUMPS LDL^T inertia at both edges")
        if count < 0 or count > n:
            raise CertificationError(f"finite solver: inertia count {count} of the window is impossible for an "
                                     f"{n} x {n} matrix", found=0, expected=count,
                                     partial=WindowResult.empty(n_local, True, 0, stats))
        if count == 0:
            return _result([], count, factor, stats, t0, n_local, rhs=0, slices=[])
        flops = factor.costs[-1].flops
        slices = slice_count(count, n, flops)
        if max_slice_modes is not None:
            slices = max(slices, math.ceil(count / max(1, int(max_slice_modes))))
        edges, below = [lo_used], [n_lo]
        for i in range(1, slices):
            e, c = factor.factor(lo + (hi - lo) * i / slices, tol)
            edges.append(e)
            below.append(c)
        edges.append(hi_used)
        below.append(n_hi)
        found, rhs, record = [], 0, []
        for a, b, na, nb in zip(edges[:-1], edges[1:], below[:-1], below[1:]):
            k = nb - na
            if k == 0:
                continue
            try:
                centre, n_c = factor.factor(0.5 * (a + b), b - a)
            except SingularShiftError as exc:
                raise ConvergenceError(f"finite solver: {exc}", partial=_partial(found, count, n_local, stats)) from None
            pairs = None
            first = block if block is not None else auto_block(k)
            for attempt, columns in enumerate((first, k + CLUSTER_GUARD)):
                start = _start_block(n, first_row, n_local, columns, START_SEED + len(record))
                if attempt:
                    # The retry: a block of count + 8 columns (the cluster guard), started from the best
                    # Ritz vectors so far, at a moved centre: pairs that stalled just above the bar had their
                    # solve error magnified by an eigenvalue close to the first centre.
                    start[:, :pairs.vectors.shape[1]] = pairs.vectors
                    try:
                        centre, n_c = factor.factor(moved_shift(0.5 * (a + b), 0, b - a), b - a)
                    except SingularShiftError as exc:
                        raise ConvergenceError(f"finite solver: {exc}",
                                               partial=_partial(found, count, n_local, stats)) from None
                pairs = block_lanczos(factor.solve, products, centre, a, b, k, start, allreduce=allreduce,
                                      norm_h=norm_h, rtol=rtol, block=columns, edge_tol=tol)
                rhs += pairs.rhs
                record.append({"slice_omega2": (a, b), "count": k, "centre": centre, "below_centre": n_c - na,
                               "block": columns, "rhs": pairs.rhs, "basis": pairs.basis, "restarts": pairs.restarts,
                               "converged": pairs.converged})
                if pairs.converged:
                    break
            w, index = reconcile(pairs.omega2, np.arange(len(pairs.omega2))[None, :], a, b, k)
            y, res = pairs.vectors[:, index[0]], pairs.residuals[index[0]]
            found.append((w, y, res))
            good = int(np.sum(res <= rtol))
            if good < k or not pairs.converged:
                stats["slices"] = record
                raise ConvergenceError(f"finite solver: {good} of the {k} modes in {a:.6g}-{b:.6g} (rad/s)^2 met the "
                                       f"residual bar {rtol:g}", partial=_partial(found, count, n_local, stats))
            # The centre's inertia splits the slice's count: the pairs below it must number exactly that
            # (a pair within the edge tolerance of the centre may fall either side by rounding).
            below_c, near_c = int(np.sum(w < centre - tol)), int(np.sum(np.abs(w - centre) <= tol))
            if not below_c <= n_c - na <= below_c + near_c:
                stats["slices"] = record
                raise CertificationError(f"finite solver: {below_c} pairs below the centre {centre:.9g}, its "
                                         f"inertia says {n_c - na}", found=len(w), expected=k,
                                         partial=_partial(found, count, n_local, stats))
        return _result(found, count, factor, stats, t0, n_local, rhs=rhs, slices=record)
    finally:
        factor.destroy()


def _stack(found, n_local):
    if not found:
        return np.zeros(0), np.zeros((n_local, 0)), np.zeros(0)
    w = np.concatenate([f[0] for f in found])
    y = np.hstack([f[1] for f in found])
    res = np.concatenate([f[2] for f in found])
    order = np.argsort(w, kind="stable")
    return w[order], y[:, order], res[order]


def _partial(found, count, n_local, stats) -> WindowResult:
    w, y, res = _stack(found, n_local)
    return WindowResult(w, y, count, None, stats, res)


def _result(found, count, factor, stats, t0, n_local, *, rhs, slices) -> WindowResult:
    w, y, res = _stack(found, n_local)
    costs = factor.costs
    stats = {**stats, "slices": slices, "rhs": rhs, "factorizations": len(costs),
             "factor_seconds": [c.seconds for c in costs], "factor_flops": [c.flops for c in costs],
             "factor_entries": costs[0].entries if costs else 0,
             "factor_memory_mb": max((c.memory_mb for c in costs), default=0),
             "eigensolve_seconds": time.perf_counter() - t0}
    if len(w) != count:
        raise ConvergenceError(f"finite solver: {len(w)} of the {count} modes of the window converged",
                               partial=WindowResult(w, y, count, None, stats, res))
    return WindowResult(w, y, count, None, stats, res)

"""The ``scipy`` backend: certified windows by inertia; the sector engine, inverse iteration or ARPACK.

Data flow of :meth:`WindowSolver.solve`: a slab matrix (layer blocks known) goes to the
sector engine (:mod:`._layered`: mirror sectors x layer-reversal fold, compiled Sturm
bisection + Rayleigh-quotient iteration, certified by the sector counts) -> if it declines:
count the window (block inertia) -> dense LAPACK up to ``DENSE_FALLBACK_MAX_DOF`` (:mod:`._plan`) -> split
into mirror sectors if the blocks decouple components (:mod:`._sectors`) -> few modes in a
large matrix: inertia multisection + block inverse iteration on the typed cyclic
reduction (:mod:`._inverse`) -> otherwise (or if that gives up) spectrum slices, each by
ARPACK on the banded LU (:mod:`._factorizations`).

Why this shape (benchmarks/bench_solvers.py and shared/MEASUREMENTS.md):

* ``H`` is block tridiagonal with 6x6 layer blocks (half-bandwidth 11).  LAPACK's
  banded LU (``dgbtrf``/``dgbtrs``) factors it several times faster than
  ``splu`` (SuperLU) with any ordering, and ``eigsh``'s default factorization
  is slower still, so the factorization is passed to ``eigsh`` as ``OPinv``.
  ``splu`` with a chosen ordering stays available (``factorization=``) for
  matrices that are not narrow-banded.
* LU with pivoting gives no inertia, so the window count comes from the block
  LDL^T of :mod:`._inertia` (milliseconds even at 1e5 layers).
* The number of modes asked from ARPACK is that count: with the shift at the
  centre of the window the in-window eigenvalues are exactly the count nearest
  ones, and asking for more would drag Krylov into the bulk continuum.
* Wide windows are sliced (spectrum slicing) by inertia bisection so that no
  slice holds more than ``max_slice_modes`` modes.
* Exactly degenerate pairs (identical terminations) can hide a copy from a
  single-vector Krylov method; found vectors are deflated and the solve is
  repeated until the certified count is reached, and a slice that still fails
  is bisected.

Complex Hermitian ``H`` (the (111) slab; any slab in its physical gauge) takes the
same chain minus the two real-only stages, the compiled sector engine and the
mirror-sector split: block LDL^H inertia (complex pivots), complex cyclic reduction
for inverse iteration, ``zgbtrf`` banded LU, and ARPACK, which scipy runs as
``znaupd`` (Arnoldi) for a complex operator; the Ritz values of a Hermitian
operator are real to rounding (``stats["arpack_max_imag"]``: their largest imaginary part
relative to their size; the final Rayleigh-Ritz is Hermitian, so the values returned are
real) and every projection uses conjugate transposes.
"""
from __future__ import annotations

import copy

import numpy as np

from .._lazy import scipy_linalg as sl
from .._lazy import scipy_sparse as sp
from .._lazy import scipy_sparse_linalg as spla
from .._blas import blas_threads
from ..errors import CertificationError, ConvergenceError, ParameterError
from . import _inertia
from ._cyclic import adjoint
from ._dense import dense_window
from ._factorizations import FACTORIZATIONS, make_factorization
from ._inverse import inverse_iteration_window
from ._layered import layered_result, layered_spectrum
from ._plan import (DENSE_FALLBACK_MAX_DOF, DENSE_INERTIA_MAX_DOF, DENSE_SLICE_MAX_DOF, INVERSE_MAX_MODES,
                    INVERSE_MIN_DOF)
from ._sectors import SectorSplit, decoupled_components
from ._window import SingularShiftError, WindowResult, edge_tolerance, moved_shift, reconcile

__all__ = ["scipy_window", "WindowSolver", "certified_counts", "METHODS"]



#: Eigen-methods of :class:`WindowSolver`.
METHODS = ("auto", "layered", "inverse", "arpack")

def as_hermitian_csr(H) -> sp.csr_matrix:
    """``H`` as CSR: float64 when real, complex128 when complex (Hermitian)."""
    data = H.data if sp.issparse(H) else np.asarray(H)
    return sp.csr_matrix(H, dtype=complex if np.iscomplexobj(data) else float)


def certified_counts(H, edges, blocks=None) -> tuple[np.ndarray, np.ndarray, str]:
    """``#{lambda <= edge}`` of ``H`` at every edge, by inertia.

    Parameters
    ----------
    H : sparse, shape=(n, n), real symmetric or complex Hermitian
    edges : array_like, shape=(n_edge,)
    blocks : BlockTridiagonal, optional
        One-matrix block structure of ``H`` (from the slab's layer blocks);
        found from the sparsity pattern when absent.

    Returns
    -------
    counts : ndarray, shape=(n_edge,), int
    edges_used : ndarray, shape=(n_edge,)
        Edges after moving any that sat on an eigenvalue.
    method : str
        How the count was obtained.
    """
    edges = np.atleast_1d(np.asarray(edges, dtype=float))
    if blocks is None:
        blocks = _inertia.from_sparse(H)
    complex_h = np.iscomplexobj(H.data if sp.issparse(H) else H)
    if blocks is None and complex_h and H.shape[0] > DENSE_INERTIA_MAX_DOF:
        # MUMPS here is real-only: any band, however wide, is counted by block LDL^H.
        blocks = _inertia.from_sparse(H, block_size=_half_bandwidth(H))
    if blocks is not None:
        counts, used = _inertia.window_counts(blocks, edges[None, :])
        kind = "LDL^H" if blocks.is_complex else "LDL^T"
        return counts[0], used[0], f"block {kind} inertia ({blocks.block_size}x{blocks.block_size} blocks)"
    n = H.shape[0]
    if n <= DENSE_INERTIA_MAX_DOF:
        # No narrow band: LDL^T with Bunch-Kaufman pivoting (dense) gives the inertia.
        A = H.toarray() if sp.issparse(H) else np.asarray(H, dtype=complex if complex_h else float)
        counts = []
        for e in edges:
            _, d, _ = sl.ldl(A - e * np.eye(n), lower=True)
            counts.append(int((np.linalg.eigvalsh(d) < 0).sum()))
        return np.array(counts), edges, "dense LDL^T inertia (matrix not narrow-banded)"
    from ._slepc import mumps_inertia_counts  # raises BackendUnavailableError without PETSc

    return mumps_inertia_counts(H, edges), edges, "MUMPS LDL^T inertia (matrix not narrow-banded)"


def _half_bandwidth(H) -> int:
    """``max |i - j|`` over the nonzeros (at least 1)."""
    coo = sp.coo_matrix(H)
    return max(int(np.abs(coo.row - coo.col).max()) if coo.nnz else 1, 1)


class WindowSolver:
    """Reusable solver state for many matrices of one sparsity pattern (a batch over k∥).

    Parameters
    ----------
    factorization : {"band", "natural", "colamd", "mmd_at_plus_a"}
        Factorization passed to ``eigsh`` as ``OPinv`` (default LAPACK banded LU).
    max_slice_modes : int
        Wider windows are split by inertia bisection into slices holding at most this many modes.
    tol : float
        ARPACK tolerance (0: machine precision).
    maxiter : int or None
        ARPACK restarts.
    ncv_min, ncv_factor : int
        Lanczos basis size ``max(ncv_factor * k + 1, ncv_min)`` for ``k`` wanted modes.
    max_depth : int
        Bisections of a slice that will not converge before giving up (ConvergenceError).
    method : {"auto", "layered", "inverse", "arpack"}
        ``"layered"``: symmetry sectors (mirror components, layer-reversal fold) of the
        slab's block structure, each solved by compiled Sturm bisection and safeguarded
        Rayleigh-quotient iteration (:mod:`._layered`; LAPACK per sector where the package was
        installed without its compiled kernels).
        ``"inverse"``: inertia multisection + shifted block inverse iteration on the
        typed cyclic reduction (:mod:`._inverse`; needs the slab's block structure,
        falls back to ARPACK if a cluster does not converge).  ``"arpack"``: Lanczos
        with deflation on the banded LU.  ``"auto"`` (default): ``"layered"``
        whenever the block structure is known, else ``"inverse"``
        for windows of at most ``inverse_max_modes`` modes when the block structure is
        known, else ``"arpack"``.
    inverse_max_modes : int
        Largest window count that ``"auto"`` gives to inverse iteration.
    split_sectors : bool
        Solve the symmetry sectors separately when the block tables decouple groups of
        components (mirror lines of the surface zone, :mod:`._sectors`); the sector
        counts must add up to the whole matrix's count, or the matrix is solved whole.
    inverse_min_dof : int
        Smallest order that ``"auto"`` gives to inverse iteration (below it ARPACK on
        the banded LU is faster: measured crossover near N = 1000 layers, see
        benchmarks/bench_solvers.py --crossover).
    residual_tol
        Residual bar of inverse iteration (relative to the largest row sum of ``|H|``).
    """

    def __init__(self, *, factorization: str = "band", max_slice_modes: int = 32, tol: float = 0.0,
                 maxiter: int | None = None, ncv_min: int = 20, ncv_factor: int = 2, max_depth: int = 12,
                 method: str = "auto", residual_tol: float = 1e-13, inverse_max_modes: int = INVERSE_MAX_MODES, inverse_min_dof: int = INVERSE_MIN_DOF,
                 split_sectors: bool = True):
        if factorization not in FACTORIZATIONS:
            raise ParameterError(f"factorization must be one of {', '.join(FACTORIZATIONS)}; got {factorization!r}")
        self.factorization = factorization
        self.max_slice_modes = int(max_slice_modes)
        if self.max_slice_modes < 1:
            raise ParameterError(f"max_slice_modes must be >= 1, got {max_slice_modes!r}")
        self.tol = float(tol)
        self.maxiter = maxiter
        self.ncv_min = int(ncv_min)
        self.ncv_factor = int(ncv_factor)
        if method not in METHODS:
            raise ParameterError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
        self.method = method
        self.inverse_max_modes = int(inverse_max_modes)
        self.inverse_min_dof = int(inverse_min_dof)
        self.split_sectors = bool(split_sectors)
        self._split = None
        self._sector_solvers = []
        self.residual_tol = float(residual_tol)
        self.max_depth = int(max_depth)
        self._factor = None

    # ------------------------------------------------------------------ pieces
    def _factorization_for(self, H):
        if self._factor is None or not self._factor.matches(H):
            self._factor = make_factorization(H, self.factorization)
        return self._factor

    def _factor_at(self, H, sigma: float, lo: float, hi: float, info: dict) -> float:
        """Factor at ``sigma``, moving it inside ``(lo, hi)`` while the factorization is singular."""
        fac = self._factorization_for(H)
        width = hi - lo
        for attempt in range(8):
            try:
                fac.factor(H, sigma)
                info["factorizations"] += 1
                return sigma
            except SingularShiftError:
                # An eigenvalue sits on the shift: move by a small fraction of the width.
                info["shift_moves"] += 1
                sigma = moved_shift(sigma, attempt, width)
        raise ConvergenceError(f"shifted matrix singular at every trial shift near {sigma!r}")

    def _dense_slice(self, H, lo, hi, vectors):
        A = H.toarray()
        w, v = sl.eigh(A, subset_by_value=(lo, hi), check_finite=False)
        return w, v

    def _arpack_slice(self, H, lo, hi, want, vectors, info, sigma=None, tol_lo=0.0, tol_hi=0.0):
        """Eigenpairs in ``(lo, hi]`` (``want`` of them by inertia) by shift-invert Lanczos with deflation.

        Returns (omega2, y) with fewer than ``want`` columns if it could not get them all.
        """
        n = H.shape[0]
        if n <= DENSE_SLICE_MAX_DOF or want + 2 >= n // 2:
            info["dense_slices"] += 1
            return self._dense_slice(H, lo, hi, vectors)
        centre = 0.5 * (lo + hi) if sigma is None else sigma
        centre = self._factor_at(H, centre, lo, hi, info)
        info["shifts"].append(centre)
        fac = self._factor
        rng = np.random.default_rng(n)  # deterministic start: identical results in serial and MPI runs
        dtype = H.dtype  # float64, or complex128: scipy's eigsh then runs znaupd (Arnoldi)
        basis = np.zeros((n, 0), dtype=dtype)  # every vector found so far, in or out of the window: deflated
        found_w, found_v = [], []
        for _round in range(4):
            k = want - sum(len(w) for w in found_w)
            if k <= 0:
                break
            ncv = min(n - basis.shape[1] - 1, max(self.ncv_factor * k + 1, self.ncv_min))
            if k >= ncv:
                break
            if basis.shape[1]:
                Q = basis

                def apply(x, Q=Q, Qh=adjoint(Q)):
                    x = x - Q @ (Qh @ x)
                    y = fac.solve(x)
                    return y - Q @ (Qh @ y)
            else:
                apply = fac.solve
            op = spla.LinearOperator((n, n), matvec=apply, dtype=dtype)
            v0 = rng.standard_normal(n).astype(dtype)
            if basis.shape[1]:
                v0 -= basis @ (adjoint(basis) @ v0)
            # (eigsh hands a complex operator to eigs, znaupd, and drops the imaginary parts unseen:
            # call eigs directly then, to record how far from real the Ritz values of H are)
            arpack = spla.eigsh if dtype.kind != "c" else spla.eigs
            try:
                theta, v = arpack(op, k=k, sigma=centre, OPinv=op, which="LM", ncv=ncv, tol=self.tol,
                                  maxiter=self.maxiter, v0=v0)
            except spla.ArpackNoConvergence as exc:
                info["arpack_no_convergence"] += 1
                theta, v = exc.eigenvalues, exc.eigenvectors
            except spla.ArpackError:
                info["arpack_errors"] += 1
                break
            info["arpack_calls"] += 1
            if len(theta) == 0:
                break
            # eigsh/eigs already map theta back: these are eigenvalues of H (deflated ones never appear).
            if np.iscomplexobj(theta):  # Hermitian H: real to rounding (the final Rayleigh-Ritz is exact)
                scale = max(float(np.abs(theta).max(initial=0.0)), 1e-300)
                info["arpack_max_imag"] = max(info.get("arpack_max_imag", 0.0),
                                              float(np.abs(np.imag(theta)).max(initial=0.0)) / scale)
                theta = np.real(theta)
            w = np.asarray(theta, dtype=float)
            v = np.asarray(v, dtype=dtype)
            keep = np.isfinite(w)
            w, v = w[keep], v[:, keep]
            basis = np.linalg.qr(np.hstack([basis, v]))[0] if basis.shape[1] else np.linalg.qr(v)[0]
            inside = (w > lo - tol_lo) & (w <= hi + tol_hi)
            found_w.append(w[inside])
            found_v.append(v[:, inside])
            if not inside.any() and len(w):
                break  # the nearest remaining eigenvalues are outside: leave it to bisection
        if not found_w:
            return np.zeros(0), np.zeros((n, 0), dtype=dtype)
        w = np.concatenate(found_w)
        v = np.hstack(found_v)
        if len(w):
            # Rayleigh-Ritz on the slice's vectors: orthonormal, and accurate inside degenerate pairs.
            q = np.linalg.qr(v)[0]
            w, c = np.linalg.eigh(adjoint(q) @ (H @ q))
            v = q @ c
            inside = (w > lo - tol_lo) & (w <= hi + tol_hi)
            w, v = w[inside], v[:, inside]
        return w, v

    def _slices(self, lo, hi, count, H, blocks, info):
        """Split ``(lo, hi]`` into slices of at most ``max_slice_modes`` modes (spectrum slicing).

        Counts at a grid of interior points come from one vectorised inertia call;
        adjacent grid cells are merged greedily, and a cell still holding too many
        modes is refined the same way.
        """
        pending = [(lo, hi, count)]
        done = []
        while pending:
            a, b, m = pending.pop()
            if m <= self.max_slice_modes or not b - a > 1e-9 * max(abs(a), abs(b)):
                done.append((a, b, m))
                continue
            n_cells = int(np.ceil(2.0 * m / self.max_slice_modes)) + 1
            grid = np.linspace(a, b, n_cells + 1)[1:-1]
            c, used, _ = certified_counts(H, np.concatenate([[a], grid]), blocks)
            info["inertia_evaluations"] += len(grid) + 1
            points = np.concatenate([[a], used[1:], [b]])
            cumulative = np.concatenate([c - c[0], [m]])
            start = 0
            for j in range(1, len(points)):
                last = j == len(points) - 1
                if last or cumulative[j + 1] - cumulative[start] > self.max_slice_modes:
                    cell = (points[start], points[j], int(cumulative[j] - cumulative[start]))
                    # Only a single grid cell can exceed the limit: refine it.
                    (done if cell[2] <= self.max_slice_modes else pending).append(cell)
                    start = j
        return sorted(d for d in done if d[2] > 0)

    def _solve_slice(self, H, a, b, m, vectors, blocks, info, depth, sigma=None):
        if m == 0:
            return np.zeros(0), np.zeros((H.shape[0], 0), dtype=H.dtype)
        tol_lo = edge_tolerance(*self._window) if a == self._window[0] else 0.0
        tol_hi = edge_tolerance(*self._window) if b == self._window[1] else 0.0
        w, v = self._arpack_slice(H, a, b, m, vectors, info, sigma=sigma, tol_lo=tol_lo, tol_hi=tol_hi)
        if len(w) >= m:
            return w, v
        if depth >= self.max_depth or not b - a > 1e-9 * max(abs(a), abs(b)):
            raise ConvergenceError(f"found {len(w)} of the {m} modes in omega^2 slice ({a:.6e}, {b:.6e}]",
                                   partial=WindowResult(w, v, m))
        info["bisections"] += 1
        mid = 0.5 * (a + b)
        (c_a, c_mid), used, _ = certified_counts(H, [a, mid], blocks)
        info["inertia_evaluations"] += 2
        left = int(c_mid - c_a)
        parts = []
        try:
            for sa, sb, sm in ((a, used[1], left), (used[1], b, m - left)):
                parts.append(self._solve_slice(H, sa, sb, sm, vectors, blocks, info, depth + 1))
        except ConvergenceError as exc:
            parts.append((exc.partial.omega2, exc.partial.vectors))
            w = np.concatenate([p[0] for p in parts])
            raise ConvergenceError(str(exc), partial=WindowResult(w, np.hstack([p[1] for p in parts]), m)) from None
        return np.concatenate([p[0] for p in parts]), np.hstack([p[1] for p in parts])

    def _solve_sectors(self, H, window, vectors, blocks, count, info):
        """Each symmetry sector on its own solver; None when there is one sector or the counts disagree."""

        groups = decoupled_components(blocks)
        if groups is None:
            return None
        if self._split is None or not self._split.matches(H, groups):
            self._split = SectorSplit(H, blocks.block_size, groups)
            self._sector_solvers = []
            for _ in groups:
                sub = copy.copy(self)
                sub.split_sectors, sub._factor, sub._split, sub._sector_solvers = False, None, None, []
                self._sector_solvers.append(sub)
        split = self._split
        sector_blocks = split.blocks(blocks)
        sector_counts = [None] * len(groups)
        if len({bs.block_size for bs in sector_blocks}) == 1:
            # Equal-size sectors share the block pattern: count them all in one vectorised reduction.
            stacked = _inertia.BlockTridiagonal(
                np.concatenate([bs.diagonal for bs in sector_blocks]), blocks.diagonal_type,
                np.concatenate([bs.upper for bs in sector_blocks]), blocks.link_type, 0,
                np.concatenate([bs.scale for bs in sector_blocks]))
            c, used = _inertia.window_counts(stacked, np.asarray(window, dtype=float)[None, :])
            info["inertia_evaluations"] += 2
            if np.all(used == np.asarray(window)[None, :]):
                sector_counts = [int(x) for x in c[:, 1] - c[:, 0]]
        parts = [solver.solve(Hs, window, vectors, blocks=bs, count=cs)
                 for solver, Hs, bs, cs in zip(self._sector_solvers, split.matrices(H), sector_blocks, sector_counts)]
        counts = [p.certified_count for p in parts]
        if sum(counts) != count:
            info["sector_count_mismatch"] = counts
            return None
        info["sectors"] = [len(g) for g in groups]
        info["sector_counts"] = counts
        info["method"] = "; ".join(sorted({p.stats["method"] for p in parts if p.stats.get("method")}))
        for key in ("inverse_fallbacks", "inertia_evaluations", "factorizations", "arpack_calls"):
            total = sum(p.stats.get(key, 0) for p in parts)
            if total:
                info[key] = info.get(key, 0) + total
        w = np.concatenate([p.omega2 for p in parts])
        y = split.scatter([p.vectors for p in parts]) if vectors else None
        products = [p.h_times_y for p in parts]
        hy = split.scatter(products) if vectors and all(h is not None for h in products) else None
        return WindowResult(w, y, count, hy, info)

    def _refuse_what_cannot_run(self, H, window_omega2, blocks) -> None:
        """A ``method`` this matrix cannot take is a ParameterError naming it, never another route."""
        if window_omega2 is None:
            return  # (the whole spectrum: dense LAPACK, on each sector where there are sectors)
        one = blocks is not None and blocks.n_batch == 1 and not blocks.padding
        if self.method == "layered" and not (one and not blocks.is_complex):
            why = ("this matrix is complex Hermitian" if (blocks is not None and blocks.is_complex)
                   or np.iscomplexobj(H.data) else "its layer blocks are not known (solve a slab, not a bare matrix)")
            raise ParameterError(f"method='layered' (the sector engine) takes real layered matrices only: {why}")
        if self.method == "inverse" and not one:
            raise ParameterError("method='inverse' (inverse iteration on the cyclic reduction) needs the layer "
                                 "blocks of one slab matrix: solve a slab, not a bare matrix")

    def _use_layered(self, blocks) -> bool:
        """Whether the sector engine takes this window (one unpadded real layered matrix).

        The engine is real-only: complex Hermitian blocks never go there.
        """
        if self.method not in ("auto", "layered") or blocks is None or blocks.n_batch != 1 or blocks.padding:
            return False
        return not blocks.is_complex

    def _use_inverse(self, blocks, count: int) -> bool:
        """Whether this window goes to inverse iteration (needs one unpadded block-tridiagonal matrix)."""
        if self.method not in ("auto", "inverse") or blocks is None or blocks.n_batch != 1 or blocks.padding:
            return False
        if blocks.n <= DENSE_SLICE_MAX_DOF:
            return False  # LAPACK on the dense matrix is cheaper
        return self.method == "inverse" or (count <= self.inverse_max_modes and blocks.n >= self.inverse_min_dof)

    # ------------------------------------------------------------------ entry point
    def solve(self, H, window_omega2, vectors: bool, *, blocks=None, count=None, shift=None):
        """Every eigenpair of ``H`` in the window, certified.

        Parameters
        ----------
        H : csr_matrix, shape=(n, n)
            Real symmetric (float64) or complex Hermitian (complex128).
        window_omega2 : (float, float) or None
        vectors : bool
        blocks : BlockTridiagonal, optional
            Layer structure of ``H`` for the inertia count (found from the pattern if absent).
        count : int, optional
            Certified count if already known (batched inertia over k∥).
        shift : float, optional
            Shift-invert target of the Lanczos path in omega^2 (default: window centre); off-centre
            shifts work but are slower.  Inverse iteration places its own shifts (one per cluster,
            moved to the Rayleigh quotients) and ignores it.

        Returns
        -------
        WindowResult
        """
        H = as_hermitian_csr(H)
        self._refuse_what_cannot_run(H, window_omega2, blocks)
        info = {"factorization": FACTORIZATIONS[self.factorization], "shifts": [], "factorizations": 0,
                "shift_moves": 0, "arpack_calls": 0, "arpack_no_convergence": 0, "arpack_errors": 0,
                "bisections": 0, "dense_slices": 0, "inertia_evaluations": 0}
        if window_omega2 is None and self._use_layered(blocks):
            # The whole spectrum of a layered matrix: dense LAPACK on each symmetry sector.
            w, y, hy = layered_spectrum(blocks, vectors, info)
            info["method"] = "symmetry sectors + dense LAPACK on each (whole spectrum)"
            return WindowResult(w, y, len(w), hy, info)
        if window_omega2 is None:
            # The whole spectrum: nothing for a sparse method to gain.
            whole = dense_window(H, None, vectors)
            info["method"] = "dense (whole spectrum requested)"
            return WindowResult(whole.omega2, whole.vectors, whole.certified_count, None, info)
        lo, hi = map(float, window_omega2)
        layered_declined = False
        if count is None and self._use_layered(blocks):
            # the symmetry sectors certify the window themselves (their Sylvester counts add up)
            result = layered_result(blocks, lo, hi, None, vectors, info)
            if result is not None:
                return result
            layered_declined = True  # an edge on a sector eigenvalue: it would decline again below
        if count is None:
            (c_lo, c_hi), used, method = certified_counts(H, [lo, hi], blocks)
            info["inertia_evaluations"] += 2
            info["inertia"] = method
            count = int(c_hi - c_lo)
            lo, hi = used
        info["window_omega2"] = (lo, hi)
        n = H.shape[0]
        if count == 0:
            info["method"] = "inertia count (the window holds no eigenvalue)"
            return WindowResult.empty(n, vectors, 0, info)
        self._window = (lo, hi)
        if self._use_layered(blocks):
            result = None if layered_declined else layered_result(blocks, lo, hi, count, vectors, info)
            if result is not None:
                return result
            info["layered_fallbacks"] = info.get("layered_fallbacks", 0) + 1
            if n <= DENSE_FALLBACK_MAX_DOF:
                # The sectors disagreed with the count (an edge within rounding of a cluster): the
                # reference solve of a matrix this small settles it, reconciled with the count.
                dense = dense_window(H, (lo, hi), vectors)
                w, v = reconcile(dense.omega2, dense.vectors, lo, hi, count)
                if len(w) == count:
                    info["method"] = "dense LAPACK (the symmetry sectors disagreed with the certified count)"
                    return WindowResult(w, v, count, None, info)
        if self.split_sectors and blocks is not None and not (blocks.is_complex or np.iscomplexobj(H.data)):
            # (the mirror sectors are those of the real gauge)
            split = self._solve_sectors(H, (lo, hi), vectors, blocks, count, info)
            if split is not None:
                return split
        if self._use_inverse(blocks, count):
            tol_edge = edge_tolerance(lo, hi)
            try:
                found = inverse_iteration_window(H, blocks, lo, hi, count, tol_lo=tol_edge, tol_hi=tol_edge,
                                                 residual_tol=self.residual_tol, info=info)
                info["method"] = "inertia multisection + block inverse iteration (cyclic reduction)"
                w, v = reconcile(found.omega2, found.vectors, lo, hi, count)
                if len(w) == count:
                    hy = found.h_times_y if (vectors and len(w) == len(found)) else None
                    return WindowResult(w, v if vectors else None, count, hy, info)
            except ConvergenceError:
                pass
            info["inverse_fallbacks"] = info.get("inverse_fallbacks", 0) + 1
        info["method"] = "shift-invert Lanczos (ARPACK) on banded LU"
        if np.iscomplexobj(H.data):
            info["method"] = info["method"].replace("Lanczos (ARPACK)", "Arnoldi (ARPACK znaupd)") + " (complex)"
        slices = self._slices(lo, hi, count, H, blocks, info)
        info["slices"] = len(slices)
        ws, vs = [], []
        try:
            for a, b, m in slices:
                sigma = shift if (shift is not None and len(slices) == 1) else None
                w, v = self._solve_slice(H, a, b, m, vectors, blocks, info, 0, sigma=sigma)
                ws.append(w)
                vs.append(v)
        except ConvergenceError as exc:
            w = np.concatenate(ws + [exc.partial.omega2])
            v = np.hstack(vs + [exc.partial.vectors])
            raise ConvergenceError(f"{exc}; {len(w)} of {count} modes in the window converged",
                                   partial=WindowResult(w, v if vectors else None, count, None, info)) from None
        if info["dense_slices"] and not info["arpack_calls"]:
            info["method"] = "dense LAPACK on the slices (small matrix)"
        w, v = reconcile(np.concatenate(ws), np.hstack(vs), lo, hi, count)
        if len(w) != count:
            raise CertificationError(f"scipy backend found {len(w)} modes in the window, inertia says {count}",
                                     found=len(w), expected=count,
                                     partial=WindowResult(w, v if vectors else None, count, None, info))
        return WindowResult(w, v if vectors else None, count, None, info)


def scipy_window(H, window_omega2, vectors: bool, *, solver: WindowSolver | None = None, blocks=None,
                 count: int | None = None, shift: float | None = None, blas_threads_limit: int | None = 1,
                 **options):
    """Backend ``"scipy"``: see :class:`WindowSolver` for ``options``.

    Returns
    -------
    WindowResult
    """
    solver = solver if solver is not None else WindowSolver(**options)
    with blas_threads(blas_threads_limit):
        return solver.solve(H, window_omega2, vectors, blocks=blocks, count=count, shift=shift)

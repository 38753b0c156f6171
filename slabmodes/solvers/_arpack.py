"""The ARPACK strategy: certified windows of a sparse Hermitian matrix by inertia and shift-invert Krylov.

One job: every eigenpair of a sparse ``H`` in ``(lo, hi]``, certified by an inertia count.

* The count is the block LDL^T / LDL^H inertia of :mod:`._inertia` (:func:`certified_counts`;
  milliseconds even at 1e5 layers), or a dense Bunch-Kaufman LDL^T (MUMPS above
  ``DENSE_INERTIA_MAX_DOF``) for matrices that are not narrow-banded.
* ``H`` of a slab is block tridiagonal with 6x6 layer blocks (half-bandwidth 11): LAPACK's banded
  LU (``dgbtrf``/``dgbtrs``; ``zgbtrf`` for complex Hermitian ``H``) factors it several times faster
  than ``splu`` with any ordering, and is handed to ARPACK as ``OPinv``
  (:mod:`._factorizations`; ``splu`` with a chosen ordering stays available).
* The number of modes asked from ARPACK is the count: with the shift at the centre of the window
  the in-window eigenvalues are exactly the count nearest ones.  Wide windows are sliced by inertia
  bisection (no slice holds more than ``max_slice_modes``).  Exactly degenerate pairs can hide a
  copy from a single-vector Krylov method: found vectors are deflated and the solve repeated until
  the count is reached, and a slice that still fails is bisected.
* Complex Hermitian ``H`` (the (111) slab) runs ``znaupd`` (Arnoldi) through scipy's ``eigs``; the
  Ritz values of a Hermitian operator are real to rounding (``stats["arpack_max_imag"]``), and the
  final Rayleigh-Ritz is Hermitian.
* Optional first stage (``inverse_first``, chosen by :func:`._plan.route`): inertia multisection and
  block inverse iteration on the typed cyclic reduction (:mod:`._inverse`), for few modes in a long
  slab; a cluster that does not converge hands the window to ARPACK (``stats["inverse_fallbacks"]``).
"""
from __future__ import annotations

import numpy as np

from .._lazy import scipy_sparse as sp
from .._lazy import scipy_sparse_linalg as spla
from ..errors import CertificationError, ConvergenceError
from . import _inertia
from ._cyclic import adjoint
from ._dense import dense_window
from ._factorizations import FACTORIZATIONS, make_factorization
from ._inverse import inverse_iteration_window
from ._plan import DENSE_INERTIA_MAX_DOF, DENSE_SLICE_MAX_DOF
from ._window import SingularShiftError, WindowResult, edge_tolerance, moved_shift, reconcile

__all__ = ["as_hermitian_csr", "certified_counts", "ArpackWindow"]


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
        return _inertia.pivoted_counts_below(A, edges), edges, "dense LDL^T inertia (matrix not narrow-banded)"
    from ._slepc import mumps_inertia_counts  # raises BackendUnavailableError without PETSc

    return mumps_inertia_counts(H, edges), edges, "MUMPS LDL^T inertia (matrix not narrow-banded)"


def _half_bandwidth(H) -> int:
    """``max |i - j|`` over the nonzeros (at least 1)."""
    coo = sp.coo_matrix(H)
    return max(int(np.abs(coo.row - coo.col).max()) if coo.nnz else 1, 1)


class ArpackWindow:
    """Reusable state of the ARPACK strategy (the factorization of one sparsity pattern, refilled per k∥).

    Parameters: as :class:`._scipy.WindowSolver` (``factorization``, ``max_slice_modes``, ``tol``,
    ``maxiter``, ``ncv_min``, ``ncv_factor``, ``max_depth``, ``residual_tol``).
    """

    def __init__(self, factorization: str, max_slice_modes: int, tol: float, maxiter, ncv_min: int,
                 ncv_factor: int, max_depth: int, residual_tol: float):
        self.factorization = factorization
        self.max_slice_modes = max_slice_modes
        self.tol, self.maxiter, self.ncv_min, self.ncv_factor = tol, maxiter, ncv_min, ncv_factor
        self.max_depth, self.residual_tol = max_depth, residual_tol
        self._factor = None

    def new_stats(self) -> dict:
        """The statistics this strategy keeps (zeroed)."""
        return {"factorization": FACTORIZATIONS[self.factorization], "shifts": [], "factorizations": 0,
                "shift_moves": 0, "arpack_calls": 0, "arpack_no_convergence": 0, "arpack_errors": 0,
                "bisections": 0, "dense_slices": 0, "inertia_evaluations": 0}

    def solve(self, H, lo: float, hi: float, count: int, vectors: bool, blocks, info: dict, *,
              shift: float | None = None, inverse_first: bool = False) -> WindowResult:
        """The ``count`` eigenpairs of ``H`` in ``(lo, hi]`` (the window's certified count).

        ``inverse_first``: try inverse iteration on the cyclic reduction of ``blocks`` first.
        ``shift``: the Lanczos target of a one-slice window (default its centre).
        """
        for key, value in self.new_stats().items():
            info.setdefault(key, value)
        if inverse_first:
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
        self._window = (lo, hi)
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

    def _arpack_slice(self, H, lo, hi, want, vectors, info, sigma=None, tol_lo=0.0, tol_hi=0.0):
        """Eigenpairs in ``(lo, hi]`` (``want`` of them by inertia) by shift-invert Lanczos with deflation.

        Returns (omega2, y) with fewer than ``want`` columns if it could not get them all.
        """
        n = H.shape[0]
        if n <= DENSE_SLICE_MAX_DOF or want + 2 >= n // 2:
            info["dense_slices"] += 1  # (ARPACK needs k < n - 1; LAPACK is cheaper on a small matrix anyway)
            dense = dense_window(H, (lo, hi), True)
            return dense.omega2, dense.vectors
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


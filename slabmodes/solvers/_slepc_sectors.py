"""The slepc backend on layered matrices: SLEPc's Krylov-Schur on each symmetry sector, no MUMPS.

A slab matrix splits exactly into symmetry sectors (mirror components x layer-reversal
fold, :func:`._layered.sectors_of`), each a real symmetric band matrix of half-bandwidth
``2 b - 1`` (on Γ̄–X̄ at N = 200: four of order 300).  Each sector with modes in the
window is solved by SLEPc itself:

* the sector is a PETSc ``SEQSBAIJ`` matrix (upper profile of the band, pattern built once
  per sector shape and refilled at every k∥);
* ``EPSKRYLOVSCHUR``, ``EPS_HEP``, ``STSINVERT`` (``ST_MATMODE_INPLACE``: no copy of the
  matrix), ``KSPPREONLY`` + ``PCCHOLESKY`` with PETSc's own factorization in natural order:
  for a band matrix that is an O(n) banded LDL^T, with no ordering or symbolic analysis
  beyond the first k∥ (MUMPS spends 20x longer factorizing the same band);
* sectors of at most :data:`LAPACK_MAX_ORDER` DOF (slabs of up to about 40 layers), or whose
  window holds most of them, go to LAPACK's windowed band solver (``dsbevx``) instead;
* the sector's window is cut into slices of at most ``max_slice_modes`` eigenvalues by
  Sylvester counts, and a slice holding one eigenvalue is halved :data:`NARROWING_STEPS`
  times; each slice is one Krylov-Schur shift-invert solve (one factorization), ``nev`` =
  its count, target at its centre (the count nearest eigenvalues of an interval's centre
  are exactly the interval's);
* a slice whose pairs are incomplete or poor is solved again at a moved target; a sector
  still failing goes to SLEPc's own spectrum slicing of the (slightly widened) window,
  which counts with the same factorization's inertia.

Alternatively (``factorization="shell"``) the shift-invert solves are a ``PCPYTHON`` that
applies the compiled unpivoted LDL^T of :mod:`._kernels` (one Python call per Krylov step).

Certification is the sector engine's: Sylvester counts of every sector at both edges
(:func:`._layered._sector_counts`), whose sum must equal the whole matrix's certified count
(with none given, the sum is the certificate).  Every pair is accepted only on its residual
``||A v - lambda v|| <= bar ||A||_1`` in its sector, and ``H @ y`` comes from the sector products.
Anything this route cannot finish makes it decline (None), and the caller solves the whole
matrix with MUMPS instead.  PETSc's options database is honoured (``-eps_*``, ``-st_*``).
"""
from __future__ import annotations

import atexit
import weakref

import numpy as np
from numpy.typing import NDArray

from ._inertia import BlockTridiagonal, window_counts
from ._layered import COUNT_GROWTH_MAX, _norm1, _orthogonalized, _sector_counts, sectors_of
from ._window import WindowResult, edge_tolerance, moved_shift, reconcile

__all__ = ["FACTORIZATIONS", "METHOD", "LAPACK_MAX_ORDER", "SectorEPS", "band_matmul", "one_blas_thread",
           "sectors_window", "usable"]

#: ``factorization`` option values: PETSc's own banded Cholesky (LDL^T), or a PCSHELL applying the compiled LDL^T.
FACTORIZATIONS = ("petsc", "shell")
#: What ``info["method"]`` says of a window solved here.
METHOD = "SLEPc Krylov-Schur shift-invert on symmetry sectors (PETSc banded LDL^T, no MUMPS)"
#: ... and of a window whose every sector was small enough for LAPACK.
LAPACK_METHOD = "LAPACK windowed band solver (dsbevx) on symmetry sectors (too small for SLEPc to pay)"
#: Smallest Krylov basis asked for (SLEPc's ncv); more is ``2 nev + 1``.
NCV_MIN = 8
#: A sector whose window holds more than this share of its order goes to LAPACK (Krylov needs ncv < n).
DENSE_SHARE = 0.4
#: Sectors up to this order go to LAPACK's windowed band solver: it takes under 60 us there, less than
#: one EPSSolve's fixed cost (about 0.3 ms: set-up, factorization, a Krylov basis of 8), measured at
#: N = 30 (order 45); at order 150 (N = 100) LAPACK takes 0.55 ms and SLEPc wins.
LAPACK_MAX_ORDER = 64
#: Halvings (by Sylvester counts) of an interval holding one eigenvalue before its shift-invert solve
#: (one LDL^T count each, saving about one Krylov-Schur restart of ncv solves) ...
NARROWING_STEPS = 4
#: ... in sectors of at least this order (below it a count's call overhead costs more than it saves).
NARROWING_MIN_ORDER = 2000
#: Slices narrower than this (relative) are not cut further: their eigenvalues are one cluster.
CLUSTER_RTOL = 1e-10
#: Sector shapes whose PETSc objects a solver keeps (8: every sector of two slab thicknesses).
MAX_CACHED = 8
#: Spectrum-slicing intervals tried, the window widened on both sides by these fractions of its width.
SLICE_WIDENINGS = (0.0137, 0.0529)


def usable(blocks) -> bool:
    """Whether ``blocks`` is one real unpadded layered matrix (the sectors' input)."""
    return (isinstance(blocks, BlockTridiagonal) and blocks.n_batch == 1 and not blocks.padding
            and not np.iscomplexobj(blocks.diagonal) and not np.iscomplexobj(blocks.upper))


def _kernels():
    """The compiled band kernels (C build if present, else numba), or None."""
    try:
        from ._native import kernels
    except ImportError:  # an older tree: numba only
        try:
            from ._kernels import kernels
        except ImportError:
            return None
    return kernels()


def _upper_profile(n: int, kd: int, int_type):
    """CSR pattern of the upper triangle inside the block profile, and where its values sit in ``ab.T``.

    Row ``j`` keeps columns ``j .. j + kd - j mod b`` (the block-tridiagonal profile: LDL^T fills
    nothing outside it).  Returns ``(indptr, indices, take)`` with ``data = ab.T.ravel()[take]``.
    """
    b = (kd + 1) // 2
    j = np.arange(n)
    d = np.arange(kd + 1)
    mask = ((j[:, None] + d[None, :]) < n) & (d[None, :] <= (kd - j % b)[:, None])
    indptr = np.concatenate([[0], np.cumsum(mask.sum(axis=1))]).astype(int_type)
    indices = (j[:, None] + d[None, :])[mask].astype(int_type)
    return indptr, indices, np.flatnonzero(mask.ravel())


def band_matmul(ab: NDArray, kd: int, V: NDArray) -> NDArray:
    """``A @ V`` for a symmetric band matrix in lower band storage, V shape=(n, m)."""
    n = ab.shape[1]
    out = ab[0][:, None] * V
    for d in range(1, min(kd, n - 1) + 1):
        a = ab[d, :n - d][:, None]
        out[d:] += a * V[:n - d]
        out[:n - d] += a * V[d:]
    return out


class _ShellLDL:
    """``PCPYTHON`` context: applies ``(A - sigma I)^-1`` by the compiled unpivoted LDL^T."""

    def __init__(self, K, kd: int):
        self.K, self.kd = K, kd
        self.work = None
        self.applies = 0

    def factor(self, ab: NDArray, sigma: float) -> bool:
        if self.work is None or self.work.shape != ab.shape:
            self.work = np.empty_like(ab)
        _, smallest, growth = self.K.ldl(ab, self.kd, sigma, self.work)
        return bool(growth <= 1e8 and smallest > 0.0)

    def apply(self, pc, x, y) -> None:
        self.applies += 1
        out = y.getArray()
        out[:] = x.getArray(readonly=True)
        self.K.ldl_solve(self.work, self.kd, out)


class SectorEPS:
    """The PETSc matrix and SLEPc solver of one sector shape, refilled at every k∥.

    Parameters
    ----------
    PETSc, SLEPc : modules
    n, kd : int
        Order and half-bandwidth of the sector.
    factorization : {"petsc", "shell"}
    K : kernels object
        For ``"shell"``.
    """

    def __init__(self, PETSc, SLEPc, n: int, kd: int, factorization: str = "petsc", K=None):
        self.PETSc, self.SLEPc = PETSc, SLEPc
        self.n, self.kd = n, kd
        self.indptr, self.indices, self.take = _upper_profile(n, kd, PETSc.IntType)
        self.A = None
        self.x = None
        self._eps = None
        self.shell = _ShellLDL(K, kd) if factorization == "shell" else None
        _live(self)

    def load(self, ab: NDArray) -> None:
        """Refill the matrix with the sector ``ab`` (lower band storage)."""
        PETSc = self.PETSc
        data = np.ascontiguousarray(ab.T).ravel()[self.take]
        if self.A is None:
            self.A = PETSc.Mat().createSBAIJ(size=(self.n, self.n), bsize=1, csr=(self.indptr, self.indices, data),
                                             comm=PETSc.COMM_SELF)
            self.x = self.A.createVecRight()
        else:
            self.A.setValuesCSR(self.indptr, self.indices, data)
        self.A.assemble()
        self.ab = ab

    def _native_cholesky(self, st) -> None:
        ksp = st.getKSP()
        ksp.setType(self.PETSc.KSP.Type.PREONLY)
        pc = ksp.getPC()
        pc.setType(self.PETSc.PC.Type.CHOLESKY)
        pc.setFactorSolverType("petsc")
        pc.setFactorOrdering(self.PETSc.Mat.OrderingType.NATURAL)

    def _shift_invert_eps(self):
        """The reused EPS, set up as this route needs it (again at every solve: an options-database
        setting of an earlier solve must not stick to the cached object)."""
        SLEPc = self.SLEPc
        if self._eps is None:
            self._eps = SLEPc.EPS().create(comm=self.PETSc.COMM_SELF)
        eps = self._eps
        eps.setProblemType(SLEPc.EPS.ProblemType.HEP)
        eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        st.setMatMode(SLEPc.ST.MatMode.INPLACE)
        if self.shell is None:
            self._native_cholesky(st)
        else:
            ksp = st.getKSP()
            ksp.setType(self.PETSc.KSP.Type.PREONLY)
            pc = ksp.getPC()
            if pc.getType() != self.PETSc.PC.Type.PYTHON:
                pc.setType(self.PETSc.PC.Type.PYTHON)
                pc.setPythonContext(self.shell)
        return eps

    def shift_invert(self, target: float, nev: int, tol: float, max_it: int, info: dict):
        """Krylov-Schur shift-invert at ``target`` for the ``nev`` nearest eigenpairs; returns ``(w, V)``."""
        eps = self._shift_invert_eps()
        eps.setOperators(self.A)
        eps.setTarget(target)
        eps.setWhichEigenpairs(self.SLEPc.EPS.Which.TARGET_MAGNITUDE)
        eps.setDimensions(nev=nev, ncv=min(max(2 * nev + 1, NCV_MIN), self.n))
        eps.setTolerances(tol, max_it)
        eps.setFromOptions()  # -eps_* / -st_* of the options database win over the above
        eps.setUp()
        if self.shell is not None and not self.shell.factor(self.ab, eps.getST().getShift()):
            return np.zeros(0), np.zeros((self.n, 0))
        eps.solve()
        info["iterations"] = info.get("iterations", 0) + eps.getIterationNumber()
        return self._converged(eps)

    def slice(self, lo: float, hi: float, count: int, tol: float, max_it: int, info: dict):
        """Every eigenpair in ``[lo, hi]`` by SLEPc's spectrum slicing (PETSc Cholesky inertia)."""
        SLEPc = self.SLEPc
        eps = SLEPc.EPS().create(comm=self.PETSc.COMM_SELF)
        try:
            eps.setOperators(self.A)
            eps.setProblemType(SLEPc.EPS.ProblemType.HEP)
            eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
            st = eps.getST()
            st.setType(SLEPc.ST.Type.SINVERT)
            self._native_cholesky(st)
            eps.setInterval(lo, hi)
            eps.setWhichEigenpairs(SLEPc.EPS.Which.ALL)
            # room for the whole window at every shift (a cluster larger than nev crashed 3.18)
            nev = min(count + 8, self.n)
            eps.setKrylovSchurDimensions(nev=nev, ncv=self.PETSc.DECIDE, mpd=nev)
            eps.setTolerances(tol, max_it)
            eps.setFromOptions()
            eps.solve()
            info["iterations"] = info.get("iterations", 0) + eps.getIterationNumber()
            return self._converged(eps)
        finally:
            eps.destroy()

    def _converged(self, eps):
        w, cols = [], []
        for i in range(eps.getConverged()):
            w.append(float(np.real(eps.getEigenpair(i, self.x))))
            cols.append(self.x.getArray().copy())
        return np.array(w), (np.column_stack(cols) if cols else np.zeros((self.n, 0)))

    def destroy(self) -> None:
        for obj in (self._eps, self.x, self.A):
            if obj is not None:
                obj.destroy()
        self._eps = self.x = self.A = None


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


def _checked(ab, kd, norm, w, V, lo, hi, count, bar):
    """The pairs in (lo, hi] with their products, or None unless exactly ``count`` with residuals <= bar."""
    w, V = reconcile(w, V, lo, hi, count)
    if len(w) != count:
        return None
    HV = band_matmul(ab, kd, V)
    res = np.linalg.norm(HV - V * w[None, :], axis=0) / (norm * np.linalg.norm(V, axis=0))
    if not np.all(res <= bar):
        return None
    order = np.argsort(w, kind="stable")
    return w[order], V[:, order], HV[:, order], float(res.max(initial=0.0))


def _lapack_sector(sec, lo, hi, norm, count, bar):
    """A sector whose window holds most of it: LAPACK's windowed band solver (dsbevx)."""
    import scipy.linalg as sl

    tol = edge_tolerance(lo, hi)
    w, V = sl.eig_banded(sec.ab, lower=True, select="v", select_range=(lo - tol, hi + tol), check_finite=False)
    return _checked(sec.ab, sec.kd, norm, w, V, lo, hi, count, bar)


def _count_below(K, sec, x: float, work) -> int | None:
    """Eigenvalues of the sector below ``x`` (Sylvester), or None when ``x`` sits on one of them."""
    neg, smallest, growth = K.count_below(sec.ab, sec.kd, x, work)
    if growth > COUNT_GROWTH_MAX or smallest <= 1e-13 * max(abs(x), float(sec.blocks.scale[0])):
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


def _shift_invert_window(cache, sec, norm, lo, hi, count, target, tol, max_it, bar, info):
    """One Krylov-Schur shift-invert solve of (lo, hi] (``count`` modes), a moved target on failure."""
    PETSc = cache.PETSc
    width = hi - lo
    centred = abs(target - 0.5 * (lo + hi)) <= 1e-12 * width
    # off-centre targets: the count nearest eigenvalues need not all be in the window
    nev = count if centred else min(2 * count + 2, (sec.n - 1) // 2)
    t = target
    for attempt in range(2):
        try:
            found = _checked(sec.ab, sec.kd, norm, *cache.shift_invert(t, nev, tol, max_it, info), lo, hi, count, bar)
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
    return w, V, np.hstack([p[2] for p in parts]), max(p[3] for p in parts)


def _solve_sector(cache: SectorEPS, K, sec, lo, hi, c_lo, c_hi, target, shift_given, tol, max_it, max_slice_modes,
                  bar, info):
    """Every pair of one sector in (lo, hi] (``c_hi - c_lo`` of them), or None.

    Up to ``max_slice_modes`` modes: one shift-invert solve at ``target``.  More: slices of at most
    that many modes cut by Sylvester counts, one shift-invert solve at the centre of each (one
    factorization per slice).  Last resort: SLEPc's own spectrum slicing of the widened window.
    """
    PETSc = cache.PETSc
    count = c_hi - c_lo
    norm = _norm1(sec.ab, sec.kd)
    if 2 * count + 1 >= sec.n or count > DENSE_SHARE * sec.n or sec.n <= LAPACK_MAX_ORDER:
        info["lapack_sectors"] = info.get("lapack_sectors", 0) + 1
        return _lapack_sector(sec, lo, hi, norm, count, bar)
    cache.load(sec.ab)
    width = hi - lo
    if shift_given:  # the caller's target: one solve when it can hold the window
        if count <= max_slice_modes:
            found = _shift_invert_window(cache, sec, norm, lo, hi, count, target, tol, max_it, bar, info)
            if found is not None:
                return found
    else:
        narrowing = NARROWING_STEPS if sec.n >= NARROWING_MIN_ORDER else 0
        slices = _slices(K, sec, lo, hi, c_lo, c_hi, max_slice_modes, narrowing)
        if slices is not None:
            info["slices"] = info.get("slices", 0) + len(slices)
            parts = [_shift_invert_window(cache, sec, norm, a, b, m, 0.5 * (a + b), tol, max_it, bar, info)
                     for a, b, m in slices]
            if all(p is not None for p in parts):
                found = parts[0] if len(parts) == 1 else _joined(parts, count)
                if found is not None:
                    return found
    for fraction in SLICE_WIDENINGS:
        info["sliced_sectors"] = info.get("sliced_sectors", 0) + 1
        widen = fraction * width
        try:
            found = _checked(sec.ab, sec.kd, norm, *cache.slice(lo - widen, hi + widen, count, tol, max_it, info),
                             lo, hi, count, bar)
        except PETSc.Error as exc:
            info.setdefault("petsc_errors", []).append(f"slicing: {exc}")
            found = None
        if found is not None:
            return found
    return None


def _counts(K, secs, blocks, lo, hi, count):
    """Sector counts at (lo, hi), with the edges moved off eigenvalues as the whole count moves them.

    Returns ``(counts, lo, hi, count)`` or None.
    """
    counts = [_sector_counts(K, s, lo, hi) for s in secs]
    if all(c is not None for c in counts):
        return counts, lo, hi, count
    # an edge sits on a sector eigenvalue: the block inertia of the whole matrix moves it off
    c, used = window_counts(blocks, np.array([[lo, hi]]))
    lo2, hi2 = map(float, used[0])
    counts = [_sector_counts(K, s, lo2, hi2) for s in secs]
    if any(x is None for x in counts):
        return None
    return counts, lo2, hi2, int(c[0, 1] - c[0, 0]) if count is None or (lo2, hi2) != (lo, hi) else count


def one_blas_thread():
    """Context limiting BLAS (numpy's and PETSc's OpenBLAS) to one thread: the sectors' dense work is
    tiny (Krylov bases of a few dozen vectors), and two threads on a shared 2-core machine mostly wait
    for each other (measured: a 300-DOF sector's solves 5x slower).  Made after PETSc is loaded, so its
    BLAS is among the libraries controlled."""
    global _CONTROLLER
    if _CONTROLLER is None:
        import threadpoolctl

        _CONTROLLER = threadpoolctl.ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")


_CONTROLLER = None


def sectors_window(caches: dict, PETSc, SLEPc, blocks: BlockTridiagonal, lo: float, hi: float, count: int | None,
                   vectors: bool, *, shift: float | None, tol: float, max_it: int, max_slice_modes: int,
                   residual_rtol: float, factorization: str, info: dict) -> WindowResult | None:
    """Every eigenpair of the layered matrix in (lo, hi], sector by sector with SLEPc, or None (declined).

    Parameters
    ----------
    caches : dict
        ``{(sector index, n, kd): SectorEPS}`` kept by the caller across k∥ (filled here).
    blocks : BlockTridiagonal
        One real unpadded matrix (:func:`usable`).
    count : int or None
        Certified count of the whole window (checked against the sector counts), or None.
    info : dict
        Becomes the result's stats (``method``, ``symmetry_sectors``, counts, iterations).

    Returns
    -------
    WindowResult or None
        ``h_times_y`` from the sector products; None when a count disagrees or a sector fails.
    """
    K = _kernels()
    if K is None:
        info["sector_route_declined"] = "no compiled band kernels"
        return None
    secs = sectors_of(blocks)
    got = _counts(K, secs, blocks, lo, hi, count)
    if got is None:
        info["sector_route_declined"] = "a window edge sits on a sector eigenvalue"
        return None
    counts, lo, hi, count = got
    total = sum(b - a for a, b in counts)
    if count is None:
        count = total
        info["inertia"] = "LDL^T inertia of the symmetry sectors"
    if total != count:
        info["sector_route_declined"] = f"sector counts add up to {total}, the window holds {count}"
        return None
    info["window_omega2"] = (lo, hi)
    target = 0.5 * (lo + hi) if shift is None else float(shift)
    parts, worst = [], 0.0
    for i, (sec, (a, b)) in enumerate(zip(secs, counts)):
        m = b - a
        if m == 0:
            parts.append((np.zeros(0), np.zeros((sec.n, 0)), np.zeros((sec.n, 0)), 0))
            continue
        key = (i, sec.n, sec.kd)
        if key not in caches:
            while len(caches) >= MAX_CACHED:  # the oldest shape goes (its PETSc objects with it)
                caches.pop(next(iter(caches))).destroy()
            caches[key] = SectorEPS(PETSc, SLEPc, sec.n, sec.kd, factorization, K)
        found = _solve_sector(caches[key], K, sec, lo, hi, a, b, target, shift is not None, tol, max_it,
                              max_slice_modes, residual_rtol, info)
        if found is None:
            info["sector_route_declined"] = f"{sec.name}: no complete set of accurate pairs"
            return None
        w, V, HV, r = found
        worst = max(worst, r)
        parts.append(_orthogonalized(w, V, HV, m))
    info["method"] = METHOD if info.get("lapack_sectors", 0) < sum(p[3] > 0 for p in parts) else LAPACK_METHOD
    info["symmetry_sectors"] = [s.name for s in secs]
    info["symmetry_sector_counts"] = [int(p[3]) for p in parts]
    info["max_sector_residual"] = worst
    n = blocks.n
    w = np.concatenate([p[0] for p in parts])
    y = np.zeros((n, count))
    hy = np.zeros((n, count))
    col = 0
    for (lam, V, HV, m), sec in zip(parts, secs):
        if m:
            sec.scatter(V, y[:, col:col + m])
            sec.scatter(HV, hy[:, col:col + m])
        col += m
    order = np.argsort(w, kind="stable")
    return WindowResult(w[order], y[:, order] if vectors else None, count, hy[:, order] if vectors else None, info)

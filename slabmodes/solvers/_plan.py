"""The route table of the solvers: every size threshold a route decision uses, named once, and the
decisions themselves (a leaf module: imports nothing of the package).

Given the matrix kind (layered real, layered complex, general sparse), its order, the window and the
backend, :func:`route` names the one strategy that solves it; :func:`solve` and the batches ask it
(through :mod:`._interface`), so a rule is written here and nowhere else.

Strategies (``route`` answers):

``"dense"``
    LAPACK's windowed ``eigh`` on the whole matrix (the reference, :mod:`._dense`).
``"engine"``
    The sector engine (:mod:`._layered`): mirror x layer-reversal sectors, compiled Sturm counts and
    Rayleigh-quotient iteration, surface pieces for thick slabs; LAPACK per sector without the
    compiled kernels; the whole spectrum by dense LAPACK on each sector.  Real layered matrices only.
``"arpack"`` / ``"inverse"``
    The ARPACK strategy (:mod:`._arpack`): block-inertia count, spectrum slices, shift-invert
    ARPACK on the banded LU with deflation; ``"inverse"`` first tries inertia multisection + block
    inverse iteration on the cyclic reduction (:mod:`._inverse`).
``"count"``
    The answer depends on the window's count, not given: count it (block inertia) and ask again.
``"slepc-engine"`` / ``"slepc"``
    The slepc backend's sector route (SLEPc per symmetry sector on the compiled LDL^T) or its MUMPS
    route (general and distributed matrices; PETSc's options database honoured).

The scipy chain asks with the matrix in hand (``method``, ``count``, ``engine_declined``): the engine
for a real layered matrix; once the engine declined (an edge within rounding of a sector
eigenvalue), dense LAPACK up to :data:`DENSE_FALLBACK_MAX_DOF`, else ARPACK on the whole matrix;
complex (111) windows and general matrices: ``"inverse"`` for few modes in a long slab, else
``"arpack"``.
"""
from __future__ import annotations

__all__ = ["DENSE_MAX_DOF", "DENSE_SHARE", "DENSE_WIDE_MAX_DOF", "SLEPC_DENSE_MAX_DOF", "DENSE_FALLBACK_MAX_DOF",
           "DENSE_SLICE_MAX_DOF", "DENSE_INERTIA_MAX_DOF", "SECTOR_LAPACK_MAX_ORDER", "INVERSE_MIN_DOF",
           "INVERSE_MAX_MODES", "dense_at_most", "route", "ROUTES"]

#: ``auto``: dense LAPACK up to this order whatever the window: below it LAPACK's windowed ``eigh``
#: beats any set-up (benchmarks/bench_solvers.py --auto: at 40 layers dense 0.33 ms against the
#: engine's 0.4 ms; slepc at 10 layers 0.35-0.39 ms against dense's 0.33 ms).
DENSE_MAX_DOF = 240
#: ``auto``: windows holding more than this share of the spectrum of a matrix of at most
#: :data:`DENSE_WIDE_MAX_DOF` go to dense LAPACK (the count is then most of the work).
DENSE_SHARE = 0.4
#: ``auto``: windows of matrices up to this order are counted first (block inertia), for the
#: :data:`DENSE_SHARE` rule; above it a real layered matrix goes to the sector engine uncounted, straight
#: from its block tables (no sparse matrix: 44 ms to build at 1e5 layers), as ``scipy`` sends it at any order.
DENSE_WIDE_MAX_DOF = 600
#: ``slepc``: matrices of at most this order on one rank by dense LAPACK (SLEPc's set-up costs more
#: than the solve: 20 layers, BENCHMARKS.md "slepc against the fastest").
SLEPC_DENSE_MAX_DOF = 120
#: scipy chain: the largest matrix it solves densely when the sector engine declined (an edge within
#: rounding of a sector eigenvalue; 0.3 GB, ~20 s); above, ARPACK on the whole matrix.
DENSE_FALLBACK_MAX_DOF = 6000
#: scipy chain: a slice of at most this order is solved by dense LAPACK rather than ARPACK (which also
#: needs k < n - 1).
DENSE_SLICE_MAX_DOF = 120
#: Largest order counted by a dense Bunch-Kaufman LDL^T when no narrow band is found or when block
#: cyclic reduction grew (4,000 DOF: 0.13 GB, about a second).
DENSE_INERTIA_MAX_DOF = 4000
#: Sector engine: the largest sector LAPACK takes when the compiled kernels fail or are absent
#: (``dsbevx`` builds an n x n transformation: 0.13 GB at 4,000).
SECTOR_LAPACK_MAX_ORDER = 4000
#: scipy chain: inverse iteration on the cyclic reduction from this order (ARPACK on the banded LU is
#: faster below: crossover near N = 1000 layers, benchmarks/bench_solvers.py --crossover) ...
INVERSE_MIN_DOF = 6000
#: ... for windows of at most this many modes.
INVERSE_MAX_MODES = 16

#: What :func:`route` can answer.
ROUTES = ("dense", "engine", "arpack", "inverse", "count", "slepc-engine", "slepc")

#: Backends that hand a slab of at most this order to dense LAPACK whatever the window: their block
#: tables are not built (60 us of a 0.4 ms solve at 10 layers).
_DENSE_AT_MOST = {"auto": DENSE_MAX_DOF, "slepc": SLEPC_DENSE_MAX_DOF}


def dense_at_most(backend: str) -> int:
    """Order up to which ``backend`` solves a slab by dense LAPACK whatever the window (0: never)."""
    return _DENSE_AT_MOST.get(backend, 0)


def route(backend: str, n: int, *, window: bool, layered: bool, complex_: bool = False,
          count: int | None = None, ranks: int = 1, method: str = "auto", engine_declined: bool = False,
          inverse_min_dof: int = INVERSE_MIN_DOF, inverse_max_modes: int = INVERSE_MAX_MODES) -> str:
    """The strategy that solves an ``n x n`` problem (one of :data:`ROUTES`).

    Parameters
    ----------
    backend : {"dense", "scipy", "slepc", "auto"}
    window : bool
        A window was given (False: the whole spectrum).
    layered : bool
        The matrix's layer blocks are known (a slab; the scipy chain: one unpadded matrix's).
    complex_ : bool
        Complex Hermitian (the engine is real-only).
    count : int, optional
        The window's certified count, when known (``auto``'s wide-window rule, the inverse rule).
    ranks : int
        MPI ranks of the matrix (slepc only).
    method : {"auto", "layered", "inverse", "arpack"}
        The scipy chain's ``method`` option (:class:`._scipy.WindowSolver`).
    engine_declined : bool
        The sector engine declined this window.
    inverse_min_dof, inverse_max_modes : int
        The inverse rule's bounds (:class:`._scipy.WindowSolver` options; default the named thresholds).
    """
    if backend == "dense":
        return "dense"
    if backend == "slepc":
        if ranks == 1 and window and n <= SLEPC_DENSE_MAX_DOF:
            return "dense"
        return "slepc-engine" if window and layered and not complex_ and ranks == 1 else "slepc"
    engine = layered and not complex_ and method in ("auto", "layered")
    if backend == "auto" and method == "auto":  # (a method asked for is the chain's: honoured, or refused)
        if n <= DENSE_MAX_DOF or not (window or engine):
            return "dense"
        if window and n <= DENSE_WIDE_MAX_DOF:
            if count is None:
                return "count"
            if count > DENSE_SHARE * n:
                return "dense"
    # the scipy chain (backend "scipy", and "auto" past its dense rules)
    if engine and not engine_declined:
        return "engine"
    if not window:
        return "dense"
    if engine_declined and n <= DENSE_FALLBACK_MAX_DOF:
        return "dense"
    if method in ("auto", "inverse") and layered and n > DENSE_SLICE_MAX_DOF:
        if method == "inverse":
            return "inverse"
        if n >= inverse_min_dof:
            if count is None:
                return "count"
            if count <= inverse_max_modes:
                return "inverse"
    return "arpack"

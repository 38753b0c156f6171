"""Search grids, the one grid-minimum stencil, point sets and polylines (private).

Every search of the finder starts from a grid: contours of a sector
difference on a mirror plane, local minima of a band gap on a slice or in the
irreducible wedge.  The grids and the minimum test live here, once.
"""
from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

#: Grids are shifted by this fraction of their spacing: an irrational-looking offset keeps grid nodes
#: off the high-symmetry lines and planes (where symmetry-enforced double zeros live), and makes no
#: node land on a rational point of the zone.
GRID_OFFSET = 0.1234567
#: Guard of a division whose numerator is then zero too (a zero-length segment).
_TINY = 1e-300


def offset_grid(extent: float, spacing: float) -> NDArray:
    """Grid nodes on ``[-extent, extent]`` with about ``spacing`` between them, shifted by ``GRID_OFFSET``, shape=(n,)."""
    n = int(np.ceil(2 * extent / spacing)) + 1
    return np.linspace(-extent, extent, n) + GRID_OFFSET * spacing


def wedge_grid(spacing: float, upper: float) -> NDArray:
    """Nodes from one cell below 0 to one cell above ``upper``, shifted by ``GRID_OFFSET``, shape=(n,)."""
    return np.arange(-spacing, upper + 2 * spacing, spacing) + GRID_OFFSET * spacing


def local_minima(values: NDArray) -> NDArray:
    """Interior grid points not above any of their ``3**d - 1`` neighbours (the grid-minimum stencil).

    Parameters
    ----------
    values : ndarray, shape=(n_1, ..., n_d)
        A sampled function on a d-dimensional grid (``inf`` where it is not sampled).

    Returns
    -------
    ndarray of bool, same shape
        False on the grid's boundary (a minimum there cannot be told from a slope).
    """
    inner = tuple(slice(1, n - 1) for n in values.shape)
    centre = values[inner]
    is_min = np.ones_like(centre, dtype=bool)
    for offset in itertools.product((-1, 0, 1), repeat=values.ndim):
        if any(offset):
            shifted = tuple(slice(1 + o, n - 1 + o) for o, n in zip(offset, values.shape))
            is_min &= centre <= values[shifted]
    out = np.zeros(values.shape, dtype=bool)
    out[inner] = is_min
    return out


class PointSet:
    """A growing set of k points with nearest-distance queries.

    Big point sets (ring images) go into a KD-tree; the many small ones added
    while seeds are tried (48 images of one point) are kept in a short list
    searched by brute force and merged into the tree only when it grows long,
    so that most queries do not rebuild the tree.
    """

    #: Point sets larger than this go straight into the tree (ring images: 48 x hundreds of points).
    BIG = 1000

    def __init__(self, merge_at: int = 20000):
        self._tree_points = np.zeros((0, 3))
        self._pending: list[NDArray] = []
        self._n_pending = 0
        self._tree = None
        self._merge_at = merge_at

    def add(self, points: NDArray) -> None:
        points = np.atleast_2d(points)
        if len(points) > self.BIG:
            self._tree_points = np.concatenate([self._tree_points, points])
            self._tree = None
        else:
            self._pending.append(points)
            self._n_pending += len(points)
            if self._n_pending > self._merge_at:
                self._tree_points = np.concatenate([self._tree_points, *self._pending])
                self._pending, self._n_pending, self._tree = [], 0, None

    def distance(self, k: NDArray) -> float | NDArray:
        """Distance from one point (3,) or many (n, 3) to the set (inf if empty)."""
        from scipy.spatial import cKDTree

        single = np.ndim(k) == 1
        k = np.atleast_2d(k)
        best = np.full(len(k), np.inf)
        if len(self._tree_points):
            if self._tree is None:
                self._tree = cKDTree(self._tree_points)
            best = self._tree.query(k)[0]
        if self._pending:
            pending = np.concatenate(self._pending)
            best = np.minimum(best, np.sqrt(((k[:, None, :] - pending[None]) ** 2).sum(axis=2)).min(axis=1))
        return float(best[0]) if single else best


def distance_to_polyline(points: NDArray, curve: NDArray, closed: bool) -> NDArray:
    """Distance of each point (m, 3) to a polyline (n, 3), shape=(m,)."""
    a = curve
    b = np.roll(curve, -1, axis=0) if closed else curve[1:]
    a = a if closed else curve[:-1]
    if not len(a):
        return np.linalg.norm(points - curve[0], axis=1)
    d = b - a
    t = np.einsum("mni,ni->mn", points[:, None, :] - a[None], d) / np.maximum(np.einsum("ni,ni->n", d, d), _TINY)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * d[None]
    return np.linalg.norm(points[:, None, :] - foot, axis=2).min(axis=1)


def _segments_near(k: NDArray, wraps: bool, centre: int, reach: int) -> tuple[NDArray, NDArray]:
    """Start and end points of the ``reach`` segments on each side of vertex ``centre``."""
    n = len(k)
    idx = np.arange(centre - reach, centre + reach)
    if wraps:
        idx = idx % n
    else:
        idx = idx[(idx >= 0) & (idx + 1 < n)]
    return k[idx], k[(idx + 1) % n]


def closest_approach(a: NDArray, a_wraps: bool, i: int, b: NDArray, b_wraps: bool, j: int,
                     reach: int = 3) -> NDArray:
    """Midpoint of the closest approach of two polylines near their vertices i and j, shape=(3,).

    Segment-to-segment closest points over the ``reach`` segments on each side
    (``*_wraps``: the polyline closes onto its first point): a far better start
    for a contact refinement than the midpoint of two vertices (which can be
    half a trace step off).
    """
    p0, p1 = _segments_near(a, a_wraps, i, reach)
    q0, q1 = _segments_near(b, b_wraps, j, reach)
    if not len(p0) or not len(q0):
        return 0.5 * (a[i] + b[j])
    u, v = p1 - p0, q1 - q0  # (m, 3), (l, 3)
    w0 = p0[:, None, :] - q0[None, :, :]
    uu, vv = np.einsum("mi,mi->m", u, u)[:, None], np.einsum("li,li->l", v, v)[None, :]
    uv = u @ v.T
    wu, wv = np.einsum("mli,mi->ml", w0, u), np.einsum("mli,li->ml", w0, v)
    den = uu * vv - uv**2
    s = np.clip(np.where(den > _TINY, (uv * wv - vv * wu) / np.where(den > _TINY, den, 1.0), 0.0), 0.0, 1.0)
    t = np.clip((wv + s * uv) / np.maximum(vv, _TINY), 0.0, 1.0)
    s = np.clip((t * uv - wu) / np.maximum(uu, _TINY), 0.0, 1.0)  # re-project after clipping t
    pa = p0[:, None, :] + s[..., None] * u[:, None, :]
    pb = q0[None, :, :] + t[..., None] * v[None, :, :]
    d = np.linalg.norm(pa - pb, axis=2)
    m, l = np.unravel_index(np.argmin(d), d.shape)
    return 0.5 * (pa[m, l] + pb[m, l])

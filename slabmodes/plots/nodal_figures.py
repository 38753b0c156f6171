"""The paper's Fig. 1d, one family at a time: nodal rings, chain points with the paper's symbols, the Hopf link.

The paper (Merkel & Christensen, Fig. 1d and its text) marks the crossing points of
the band diagram with orange symbols: a **square** on Γ–X, where the (001) and
(110) mirror-plane rings join into a chain; a **triangle** where the two families
join again (the paper writes "Γ–Z"; the only other line shared by a (001) and a
(110) mirror plane is Γ–K, Σ, and that is where the finder's (001) and (110) rings
touch); **diamonds** on L–U and **hexagons** on L–K, where the (110) rings meet the
rings around L.  Here each of these points is a refined ring crossing of that line
(:attr:`NodalReport.line_crossings`, degenerate to 1e-15).

* :func:`family_figure` — one figure per family (``"001"``, ``"110"``, ``"L"``):
  a 3D view in the zone and a 2D view (the mirror plane itself, or for the rings
  around L the view down [111] onto the hexagonal zone face), rings coloured by
  frequency, chain points with their symbols and a legend naming them.
* :func:`hopf_figure` — a linked pair of rings (:attr:`NodalReport.links`) on its
  own, from two directions, with its Gauss linking number.
* :func:`write_fig1d` — all of them, plus the nodal sheets
  (:func:`slabmodes.plots.sheet_plots.sheets_figure`), as PNG files.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from typing import NamedTuple

from numpy.typing import NDArray

from ..errors import ParameterError

__all__ = ["CHAIN_SYMBOLS", "FAMILIES", "SymbolPoint", "family_rings", "symbol_points", "family_figure", "hopf_figure",
           "write_fig1d", "FIG1D_FILES"]

#: High-symmetry line -> (matplotlib marker, the paper's name for the symbol).
CHAIN_SYMBOLS = {"Γ–X (Δ)": ("s", "square"), "Γ–K (Σ)": ("^", "triangle"), "L–U": ("D", "diamond"),
                 "L–K": ("h", "hexagon")}
#: Family key -> (title, ring planes that belong to it).
FAMILIES = {"001": ("rings in the (001) mirror planes", ("(001)",)),
            "110": ("rings in the (110) mirror planes", ("(110)",)),
            "L": ("rings around L (off-plane PT ring and (111)-face section)", ("off-plane", "(111) face"))}
#: The files :func:`write_fig1d` writes, in order.
FIG1D_FILES = ("fig1d_001.png", "fig1d_110.png", "fig1d_L.png", "fig1d_hopf.png", "nodal_sheets.png")
#: The paper's orange.
SYMBOL_COLOUR = (1.0, 0.55, 0.0)
#: Rings of another family drawn for context.
THIN_GREY = "0.6"
#: The L point the rings around L are drawn at (pi/a), and how far from it (pi/a) the
#: (110) rings and the symbols are drawn in that figure: the hexagonal face reaches 1.41 pi/a.
_L0 = np.array([1.0, 1.0, 1.0])
_L_REACH = 1.0
#: Two symbol points closer than this (pi/a, or kHz) are one point.
_SAME_POINT = 1e-3
#: Reciprocal-lattice vectors up to this length (pi/a) move a folded crossing back onto its ring.
_G_REACH = 6.0
#: Consecutive points farther apart than this (pi/a) after folding lie on opposite zone faces.
_JUMP = 0.5


def family_rings(report, family: str) -> list[int]:
    """Indices into ``report.rings`` of the rings of one family (``"001"``, ``"110"``, ``"L"``)."""
    if family not in FAMILIES:
        raise ParameterError(f"family must be one of {', '.join(FAMILIES)}; got {family!r}")
    planes = FAMILIES[family][1]
    return [i for i, r in enumerate(report.rings) if r.plane in planes]


class SymbolPoint(NamedTuple):
    """A ring crossing of one of the paper's four lines.

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(3,)
    frequency_khz : float
    line : str
        A key of :data:`CHAIN_SYMBOLS`.
    ring : int
        Index into ``report.rings`` of the ring that crosses the line there.
    linked : bool
        Another ring meets it there (a chain link: a refined ring contact in that O_h class, or a
        crossing of another ring at the same point class and frequency); drawn filled, else open.
    """

    k_pi_over_a: NDArray
    frequency_khz: float
    line: str
    ring: int
    linked: bool


def _canonical(k: NDArray) -> NDArray:
    """A point's O_h class: its folded |components| sorted, shape=(3,)."""
    from ..analysis.nodal import fold_to_zone

    return np.sort(np.abs(fold_to_zone(np.asarray(k, dtype=float)[None])[0]))


def symbol_points(report, rings=None) -> list[SymbolPoint]:
    """The ring crossings of the paper's four lines, each on the copy of its ring the report holds.

    Parameters
    ----------
    rings : iterable of int or None
        Only crossings of these rings (None: all rings).
    """
    crossings = [c for c in report.line_crossings if c.line in CHAIN_SYMBOLS]
    classes = [_canonical(c.k_pi_over_a) for c in crossings]
    contacts = [(c.line, _canonical(c.k_pi_over_a), set(c.rings)) for c in report.ring_contacts
                if c.line in CHAIN_SYMBOLS]
    keep = None if rings is None else set(rings)
    out = []
    for c, cls in zip(crossings, classes):
        ring = int(c.rings[0])
        if keep is not None and ring not in keep:
            continue
        linked = any(line == c.line and ring in pair and np.linalg.norm(other - cls) < _SAME_POINT
                     for line, other, pair in contacts)
        linked |= any(o.line == c.line and int(o.rings[0]) != ring and np.linalg.norm(oc - cls) < _SAME_POINT
                      and abs(o.frequency_khz - c.frequency_khz) < _SAME_POINT for o, oc in zip(crossings, classes))
        k = _onto_ring(np.asarray(c.k_pi_over_a, dtype=float), report.rings[ring])
        if any(o.ring == ring and np.linalg.norm(o.k_pi_over_a - k) < _SAME_POINT for o in out):
            continue  # one point of the ring met as an L–U and as an L–K crossing (they agree modulo G)
        # named by the first-zone segment the finder refined it on
        out.append(SymbolPoint(k, float(c.frequency_khz), c.line, ring, bool(linked)))
    return out


def _l_line(q: NDArray, l_point: NDArray) -> str | None:
    """``"L–U"`` or ``"L–K"``: the line through q from ``l_point``, an L point of the first zone.

    The two lines lie in the hexagonal faces, and a face is a translate of the opposite one, so
    modulo G every point of one is a point of the other: the name is taken from the L point the
    picture shows next to q, on the first zone's face there.
    """
    from ..analysis.nodal import point_group
    from ..lattice import FCC_POINTS_PI_OVER_A

    direction = q - l_point
    if np.linalg.norm(direction) < _SAME_POINT:
        return None
    best, name = 0.0, None
    for label, end in (("L–U", "U"), ("L–K", "K")):
        ends = FCC_POINTS_PI_OVER_A[end] @ point_group().transpose(0, 2, 1)
        mids = ends[np.isclose((ends - l_point) @ l_point, 0.0, atol=1e-9)
                    & (np.linalg.norm(ends - l_point, axis=1) < 1.5)]
        cosine = (mids - l_point) @ direction / (np.linalg.norm(mids - l_point, axis=1) * np.linalg.norm(direction))
        if cosine.size and cosine.max() > best:
            best, name = float(cosine.max()), label
    return name if best > 1.0 - 1e-6 else None


def _onto_ring(k: NDArray, ring) -> NDArray:
    """``k + G`` for the reciprocal-lattice vector G that puts a (folded) crossing onto the drawn ring."""
    from ..analysis.nodal import lattice_translations

    candidates = k[None] + lattice_translations(_G_REACH)
    d = np.linalg.norm(candidates[:, None, :] - ring.k_pi_over_a[None], axis=2).min(axis=1)
    return candidates[int(np.argmin(d))]


def _runs(k: NDArray, f: NDArray, closed: bool) -> list[tuple[NDArray, NDArray]]:
    """A curve cut into runs where consecutive points jump by more than ``_JUMP`` (closed: wrapped)."""
    if closed:
        k, f = np.vstack([k, k[:1]]), np.append(f, f[0])
    cuts = np.flatnonzero(np.linalg.norm(np.diff(k, axis=0), axis=1) > _JUMP) + 1
    return [(a, b) for a, b in zip(np.split(k, cuts), np.split(f, cuts)) if len(a) > 1]


def _segments(curves) -> tuple[NDArray, NDArray]:
    """Line segments (m, 2, d) and their mean frequencies (m,) of ``[(k (n, d), f (n,)), ...]``."""
    seg = [np.stack([k[:-1], k[1:]], axis=1) for k, _ in curves]
    val = [0.5 * (f[:-1] + f[1:]) for _, f in curves]
    return np.concatenate(seg), np.concatenate(val)


def _add_rings(ax, curves, norm, cmap, linewidths: float, *, three_d: bool = False) -> None:
    """Draw ``[(k (n, d), f (n,)), ...]`` on ``ax`` as segments coloured by frequency (nothing without curves)."""
    if not curves:
        return
    if three_d:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection as Collection
    else:
        from matplotlib.collections import LineCollection as Collection
    seg, val = _segments(curves)
    art = Collection(seg, cmap=cmap, norm=norm, linewidths=linewidths)
    art.set_array(val)
    (ax.add_collection3d if three_d else ax.add_collection)(art)


def _colour_limits(curves, symbols, window_khz=None) -> tuple[float, float]:
    """The colour range: the data's, inside ``window_khz`` when given (parts of a ring outside the
    search window, which the finder follows to its end, take the end colours; the colour bar says so)."""
    values = [f for _, f in curves] + [np.array([p.frequency_khz for p in symbols])]
    values = np.concatenate([v for v in values if len(v)])
    lo, hi = float(values.min()), float(values.max())
    if window_khz is not None:
        lo, hi = max(lo, window_khz[0]), min(hi, window_khz[1])
        if hi <= lo:
            lo, hi = window_khz
    return (lo - 0.5, hi + 0.5) if hi - lo < 1.0 else (lo, hi)


def _extend(curves, norm) -> str:
    """Which ends of the colour bar get an arrow: where ring parts lie outside its range."""
    values = np.concatenate([f for _, f in curves]) if curves else np.zeros(0)
    below, above = bool(np.any(values < norm.vmin)), bool(np.any(values > norm.vmax))
    return {(False, False): "neither", (True, False): "min", (False, True): "max", (True, True): "both"}[(below, above)]


#: Half-width (pi/a) of the zoomed view beside a mirror plane, and how close (pi/a) a ring must come
#: to its centre to count as one of the rings the zoom separates.
_ZOOM_HALF, _ZOOM_NEAR = 0.16, 0.12


def _zoom_centre(report, plane, indices, points):
    """The chain point of the plane where the most distinct rings come close together, (u, v), or None."""
    best, most = None, 1
    uvs = {i: plane.to_uv(report.rings[i].k_pi_over_a) for i in indices}
    for p in points:
        if abs(p.k_pi_over_a @ plane.normal) > 1e-6:
            continue
        c = plane.to_uv(p.k_pi_over_a[None])[0]
        near = sum(bool(np.any(np.linalg.norm(uv - c, axis=1) < _ZOOM_NEAR)) for uv in uvs.values())
        if near > most:
            best, most = c, near
    return best


def _zoom_panel(fig, position, report, plane_name, indices, norm, cmap, points, centre):
    """The plane panel around ``centre`` (u, v), where rings a line width apart on the full plane separate."""
    from ..analysis.nodal import MIRROR_PLANES

    plane = MIRROR_PLANES[plane_name]
    ax = fig.add_subplot(position)
    _add_rings(ax, [(plane.to_uv(k), f) for k, f in _ring_curves(report, indices)], norm, cmap, 2.2)
    in_plane = [p for p in points if abs(p.k_pi_over_a @ plane.normal) < 1e-6]
    box = lambda uv: np.all(np.abs(uv - centre) < 0.95 * _ZOOM_HALF, axis=1)  # noqa: E731
    labels = [(i, uv[box(uv)]) for i in indices for uv in [plane.to_uv(report.rings[i].k_pi_over_a)] if box(uv).any()]
    avoid = [plane.to_uv(p.k_pi_over_a[None])[0] for p in in_plane]
    _label_rings(ax, labels, min_separation=0.2 * _ZOOM_HALF, avoid=avoid)
    _draw_symbols(ax, in_plane, plane.to_uv, size=110.0)
    ax.set_aspect("equal")
    ax.set_xlim(centre[0] - _ZOOM_HALF, centre[0] + _ZOOM_HALF)
    ax.set_ylim(centre[1] - _ZOOM_HALF, centre[1] + _ZOOM_HALF)
    ax.set_xlabel("k · e1 (π/a)", fontsize=9)
    ax.set_ylabel("k · e2 (π/a)", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.set_title(f"zoomed at ({centre[0]:.2f}, {centre[1]:.2f}): rings that coincide\n"
                 f"at the left's scale, apart (labels: ring index)", fontsize=9)
    return ax, (centre, _ZOOM_HALF)


def _ring_curves(report, indices, *, about=None, reach=None):
    """Runs of the rings as ``(k, f)``; with ``about``: points folded next to it and within ``reach``."""
    curves = []
    for i in indices:
        ring = report.rings[i]
        closed = ring.closed and not np.any(ring.winding)
        if about is None:
            curves += _runs(ring.k_pi_over_a, ring.frequency_khz, closed)
            continue
        from ..analysis.nodal import fold_to_zone, ring_copies

        for copy in ring_copies(ring):
            k = fold_to_zone(copy.k_pi_over_a - about) + about
            near = np.linalg.norm(k - about, axis=1) <= reach
            if not near.any():
                continue
            for kk, ff in _runs(np.where(near[:, None], k, np.nan), copy.frequency_khz, closed):
                for piece_k, piece_f in _finite_pieces(kk, ff):
                    curves.append((piece_k, piece_f))
    return curves


def _finite_pieces(k: NDArray, f: NDArray):
    """Runs of rows of k without NaN (points outside the reach are NaN)."""
    good = np.all(np.isfinite(k), axis=1)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(int), [0]])))
    return [(k[a:b], f[a:b]) for a, b in zip(edges[::2], edges[1::2]) if b - a > 1]


def _symbols_near(points, about, reach) -> list[SymbolPoint]:
    """Every O_h image of the symbol points folded next to ``about`` and within ``reach``, deduplicated.

    Folding can move an image of an L–U point onto an L–K line (the two agree modulo G), so those
    images are named again from ``about``, an L point of the first zone (:func:`_l_line`).
    """
    from ..analysis.nodal import fold_to_zone, point_group

    out = []
    for p in points:
        images = fold_to_zone(p.k_pi_over_a @ point_group().transpose(0, 2, 1) - about) + about
        for q in images[np.linalg.norm(images - about, axis=1) <= reach]:
            line = _l_line(q, about) if p.line in ("L–U", "L–K") else p.line
            if line and not any(line == o.line and np.linalg.norm(q - o.k_pi_over_a) < _SAME_POINT for o in out):
                out.append(p._replace(k_pi_over_a=q, line=line))
    return out


def _draw_symbols(ax, points, project, *, size: float = 60.0) -> list:
    """Scatter the points with their symbols (``project``: k (n, 3) -> coordinates); legend handles.

    Chain links (another ring meets there) are filled orange, plain ring crossings open.
    """
    from matplotlib.lines import Line2D

    handles = []
    for line, (marker, name) in CHAIN_SYMBOLS.items():
        for linked in (True, False):
            mine = [p for p in points if p.line == line and p.linked == linked]
            if not mine:
                continue
            xy = project(np.array([p.k_pi_over_a for p in mine]))
            face = SYMBOL_COLOUR if linked else "none"
            extra = {"depthshade": False} if xy.shape[1] == 3 else {}
            ax.scatter(*xy.T, marker=marker, s=size if linked else 0.8 * size, facecolors=face,
                       edgecolors="k" if linked else SYMBOL_COLOUR, linewidths=0.7 if linked else 1.4, zorder=5,
                       **extra)
            freqs = ", ".join(f"{f:.2f}" for f in sorted({round(p.frequency_khz, 2) for p in mine}))
            rings = ", ".join(map(str, sorted({p.ring for p in mine})))
            what = f"{name}, chain link on {line}" if linked else f"open {name}, ring crossing of {line}"
            handles.append(Line2D([], [], ls="", marker=marker, ms=7, mfc=face, mew=0.7 if linked else 1.4,
                                  mec="k" if linked else SYMBOL_COLOUR,
                                  label=f"{what}: {freqs} kHz (ring {rings})"))
    return handles


def _zone_edges(about=None, reach=None) -> list[NDArray]:
    """Edges of the zone (pi/a), or only those with both ends within ``reach`` of ``about``."""
    from ..analysis.nodal import zone_wireframe

    edges = zone_wireframe()
    if about is None:
        return edges
    return [e for e in edges if np.all(np.linalg.norm(e - about, axis=1) <= reach)]


def _axes_3d(fig, position, curves, norm, cmap, edges, points, *, lw: float = 1.8, thin=(), view=(24, -58)):
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    ax = fig.add_subplot(position, projection="3d")
    for e in edges:
        ax.plot(*e.T, color="0.55", lw=0.7)
    if thin:  # context only: grey, under the family's rings
        ax.add_collection3d(Line3DCollection(_segments(thin)[0], colors=THIN_GREY, linewidths=0.8))
    _add_rings(ax, curves, norm, cmap, lw, three_d=True)
    handles = _draw_symbols(ax, points, lambda k: k)
    every = np.concatenate([np.concatenate(edges)] + [k for k, _ in curves] + [k for k, _ in thin])
    lo, hi = every.min(axis=0), every.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo).max() + 0.05
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(*view)
    for setter, name in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), ("x", "y", "z")):
        setter(f"$k_{name}$ (π/a)", fontsize=8, labelpad=1)
    ax.tick_params(labelsize=7, pad=0)
    return ax, handles


def _plane_zone_section(plane) -> np.ndarray:
    """Boundary of the zone cross-section of a plane through Γ in (u, v), shape=(n, 2)."""
    from ..analysis.nodal import in_zone

    phi = np.linspace(0, 2 * np.pi, 721)
    r = np.linspace(0, 3.5, 3501)
    boundary = []
    for p in phi:
        d = np.cos(p) * plane.e1 + np.sin(p) * plane.e2
        inside = in_zone(r[:, None] * d[None])
        boundary.append(r[np.flatnonzero(inside)[-1]] * np.array([np.cos(p), np.sin(p)]))
    return np.array(boundary)


def _label_rings(ax, labels, min_separation: float = 0.22, avoid=()) -> list:
    """Ring indices at a point of each ring, moved along the ring until no two labels overlap.

    Concentric rings share a centre, so the mean of the points (the old label position) put
    their labels on top of each other; a point on the curve itself, the first one far enough
    (``min_separation`` pi/a) from every label already placed and from every point of ``avoid``
    (high-symmetry points, chain symbols; (u, v) pairs), keeps them apart.  Returns the annotations.
    """
    placed, texts = [], []
    occupied = [np.asarray(q, dtype=float) for q in avoid]
    for index, uv in labels:
        order = np.argsort(-uv[:, 0] - 0.3 * uv[:, 1])  # start on the right-hand side of the ring
        spot = uv[order[0]]
        for i in order:
            if all(np.linalg.norm(uv[i] - q) >= min_separation for q in placed + occupied):
                spot = uv[i]
                break
        placed.append(spot)
        texts.append(ax.annotate(str(index), spot, textcoords="offset points", xytext=(3, 3), fontsize=8,
                                 ha="left", color="0.1", zorder=6))
    return texts


def _plane_panel(fig, position, report, plane_name, indices, norm, cmap, points):
    """The mirror plane in its own (u, v) coordinates: zone section, rings, points, symbols."""
    from ..analysis.nodal import MIRROR_PLANES
    from ..lattice import FCC_POINTS_PI_OVER_A

    plane = MIRROR_PLANES[plane_name]
    ax = fig.add_subplot(position)
    section = _plane_zone_section(plane)
    ax.plot(*np.vstack([section, section[:1]]).T, color="0.55", lw=0.8)
    _add_rings(ax, [(plane.to_uv(k), f) for k, f in _ring_curves(report, indices)], norm, cmap, 1.8)
    named = [(name, plane.to_uv(k[None])[0]) for name, k in FCC_POINTS_PI_OVER_A.items()
             if abs(k @ plane.normal) < 1e-9]
    for name, (u, v) in named:
        ax.plot(u, v, "k.", ms=4)
        ax.annotate(name, (u, v), textcoords="offset points", xytext=(-9, -10), fontsize=9)
    in_plane = [p for p in points if abs(p.k_pi_over_a @ plane.normal) < 1e-6]
    avoid = [uv for _, uv in named] + [plane.to_uv(p.k_pi_over_a[None])[0] for p in in_plane]
    _label_rings(ax, [(i, plane.to_uv(report.rings[i].k_pi_over_a)) for i in indices], avoid=avoid)
    handles = _draw_symbols(ax, in_plane, plane.to_uv)
    ax.set_aspect("equal")
    ax.set_xlim(-3.2, 3.2)
    ax.set_ylim(-3.2, 3.2)
    ax.set_xlabel("k · e1 (π/a), e1 = " + _vec(plane.e1), fontsize=9)
    ax.set_ylabel("k · e2 (π/a), e2 = " + _vec(plane.e2), fontsize=9)
    ax.set_title(f"in the plane {plane.equation} (labels: ring index)", fontsize=9)
    return ax, handles


#: The view down [111] onto the hexagonal face at L: in-plane directions.
_E111 = np.array([[1.0, -1.0, 0.0], [1.0, 1.0, -2.0]]) / np.array([[np.sqrt(2.0)], [np.sqrt(6.0)]])


def _l_panel(fig, position, curves, thin, norm, cmap, points):
    """The rings around L seen down [111]: coordinates in the face plane, relative to L."""
    from matplotlib.collections import LineCollection

    from ..lattice import FCC_POINTS_PI_OVER_A

    ax = fig.add_subplot(position)
    project = lambda k: (np.atleast_2d(k) - _L0) @ _E111.T  # noqa: E731
    for e in _zone_edges(_L0, 1.5):
        ax.plot(*project(e).T, color="0.55", lw=0.8)
    if thin:
        ax.add_collection(LineCollection(_segments([(project(k), f) for k, f in thin])[0], colors=THIN_GREY,
                                         linewidths=0.8))
    _add_rings(ax, [(project(k), f) for k, f in curves], norm, cmap, 1.8)
    from ..analysis.nodal import point_group

    for name in ("U", "K", "W"):  # the corners and edge midpoints of the hexagon around L (not folded:
        # U and K are one point modulo G, and folding would put both names on every midpoint)
        images = FCC_POINTS_PI_OVER_A[name] @ point_group().transpose(0, 2, 1)
        on_face = images[np.isclose((images - _L0) @ _L0, 0.0, atol=1e-9)
                         & (np.linalg.norm(images - _L0, axis=1) <= 1.5)]
        for q in np.unique(np.round(on_face, 9), axis=0):
            u, v = project(q)[0]
            if name != "W":
                ax.plot([0, u], [0, v], color="0.75", lw=0.6, ls="--", zorder=0)
            ax.annotate(name, (u, v), textcoords="offset points", xytext=(3, 3), fontsize=8)
    ax.plot(0, 0, "k.", ms=4)
    ax.annotate("L", (0, 0), textcoords="offset points", xytext=(3, 3), fontsize=9)
    handles = _draw_symbols(ax, points, project)
    ax.set_aspect("equal")
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_xlabel("k · (1, −1, 0)/√2 from L (π/a)", fontsize=9)
    ax.set_ylabel("k · (1, 1, −2)/√6 from L (π/a)", fontsize=9)
    ax.set_title("seen down [111] onto the zone face at L = (1, 1, 1) π/a; dashed: L–U, L–K;\n"
                 "grey: (110)-plane rings near L (their planes contain [111]: seen edge-on)", fontsize=9)
    return ax, handles


def family_figure(report, family: str, *, figsize=(13.0, 6.0), cmap: str = "viridis"):
    """One family of rings (``"001"``, ``"110"`` or ``"L"``) as the paper draws Fig. 1d.

    Parameters
    ----------
    report : NodalReport
    family : str
    figsize : (float, float)
        Inches; the figure is drawn at 100 dpi.

    Returns
    -------
    matplotlib.figure.Figure
        A 3D view in the zone (left) and a 2D view (middle), for a mirror plane a zoomed view
        (right, dashed box in the middle) at the chain point where most rings come close, one
        colour bar (kHz; limited to the search window, arrows where a ring leaves it), a legend of
        the chain-point symbols under the panels.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    indices = family_rings(report, family)
    if not indices:
        raise ParameterError(f"the report holds no ring of the family {family!r}")
    fig = Figure(figsize=figsize, dpi=100)
    FigureCanvasAgg(fig)
    if family == "L":
        curves = _ring_curves(report, indices, about=_L0, reach=_L_REACH)
        thin = _ring_curves(report, family_rings(report, "110"), about=_L0, reach=_L_REACH)
        points = _symbols_near(symbol_points(report), _L0, _L_REACH)
        edges = _zone_edges(_L0, 1.5)
    else:
        curves, thin = _ring_curves(report, indices), []
        points = symbol_points(report, indices)
        edges = _zone_edges()
    norm = Normalize(*_colour_limits(curves, points, report.window_khz))
    plane_name = {"001": "(001)", "110": "(110)"}.get(family)
    centre = None
    if plane_name is not None:
        from ..analysis.nodal import MIRROR_PLANES

        centre = _zoom_centre(report, MIRROR_PLANES[plane_name], indices, points)
    if centre is not None and figsize == (13.0, 6.0):
        fig.set_size_inches(18.5, 6.0)
    grid = (131, 132, 133) if centre is not None else (121, 122, None)
    ax3, handles = _axes_3d(fig, grid[0], curves, norm, cmap, edges, points, thin=thin,
                            view=(12, -30) if family == "L" else (24, -58))
    if family == "L":
        ax2, _ = _l_panel(fig, grid[1], curves, thin, norm, cmap, points)
    else:
        ax2, _ = _plane_panel(fig, grid[1], report, plane_name, indices, norm, cmap, points)
    if centre is not None:
        from matplotlib.patches import Rectangle

        _zoom_panel(fig, grid[2], report, plane_name, indices, norm, cmap, points, centre)
        ax2.add_patch(Rectangle(centre - _ZOOM_HALF, 2 * _ZOOM_HALF, 2 * _ZOOM_HALF, fill=False, ec="k", lw=0.8,
                                ls="--", zorder=7))
    from matplotlib.cm import ScalarMappable

    bottom = 0.1 + 0.05 * -(-len(handles) // 2) if handles else 0.08  # room for the legend's rows
    fig.subplots_adjust(left=0.02, right=0.9 if centre is not None else 0.87, bottom=bottom, top=0.86, wspace=0.2)
    extend = _extend(curves, norm)
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), extend=extend,
                       cax=fig.add_axes((0.915 if centre is not None else 0.9, bottom + 0.05, 0.01, 0.6)))
    bar.set_label("frequency (kHz)")
    lo, hi = report.window_khz
    beyond = "" if extend == "neither" else " (colour-bar arrow: ring parts beyond it)"
    fig.suptitle(f"Fig. 1d, {FAMILIES[family][0]}: rings {', '.join(map(str, indices))}, window {lo:g}–{hi:g} kHz"
                 f"{beyond}", fontsize=11)
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    return fig


def _linked_copy(report, link: dict) -> NDArray:
    """The copy of the second ring of a link whose centre the report names, points (n, 3)."""
    from ..analysis.nodal import ring_copies
    from ..analysis.nodal import lattice_translations

    target = np.asarray(link["copy_centre_pi_over_a"])
    best, where = np.inf, None
    for copy in ring_copies(report.rings[link["rings"][1]]):
        for G in lattice_translations(6.0):
            d = np.linalg.norm(copy.centre + G - target)
            if d < best:
                best, where = d, copy.k_pi_over_a + G
    return where


def _plane_frame(k: NDArray) -> tuple[NDArray, NDArray]:
    """Centre (3,) and the orthonormal rows (3, 3) of a curve's best-fit plane, the normal last."""
    centre = k.mean(axis=0)
    return centre, np.linalg.svd(k - centre, full_matrices=False)[2]


def hopf_figure(report, link_index: int = 0, *, figsize=(12.0, 5.6)):
    """A Hopf link of :attr:`NodalReport.links` on its own.

    Left: both rings in 3D.  Right: a knot diagram, seen along a direction oblique to both
    rings' planes, with a gap where a ring passes behind the other: a Hopf link crosses
    the other ring's picture twice, once over and once under.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    if not 0 <= link_index < len(report.links):
        raise ParameterError(f"link_index must be in [0, {len(report.links)}) (the report's links); got {link_index}")
    link = report.links[link_index]
    ia, ib = link["rings"]
    a, b = report.rings[ia], report.rings[ib]
    ka, kb = a.k_pi_over_a, _linked_copy(report, link)
    colours = ("tab:blue", "tab:red")
    labels = (f"ring {ia}: {a.plane}, bands {_pairs(a)}, {_range(a)}",
              f"ring {ib} (the linked copy): {b.plane}, bands {_pairs(b)}, {_range(b)}")
    fig = Figure(figsize=figsize, dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for k, colour in zip((ka, kb), colours):
        ax.plot(*np.vstack([k, k[:1]]).T, color=colour, lw=2.2)
    every = np.concatenate([ka, kb])
    centre, half = 0.5 * (every.min(axis=0) + every.max(axis=0)), 0.5 * np.ptp(every, axis=0).max() + 0.1
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(20, -60)
    for setter, name in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), ("x", "y", "z")):
        setter(f"$k_{name}$ (π/a)", fontsize=8, labelpad=1)
    ax.tick_params(labelsize=7, pad=0)
    ax.set_title("in the zone (k in π/a)", fontsize=9)

    # Knot diagram: seen along a direction oblique to both rings' planes, every segment drawn back to
    # front over a white halo, so that each crossing of the picture shows which ring passes over.
    _, frame_a = _plane_frame(ka)
    _, frame_b = _plane_frame(kb)
    view = frame_a[2] + np.sign(frame_a[2] @ frame_b[2] or 1.0) * frame_b[2]
    view /= np.linalg.norm(view)
    e1 = np.cross(view, frame_b[0])
    e1 /= np.linalg.norm(e1)
    basis = np.array([e1, np.cross(view, e1), view])
    ax2 = fig.add_subplot(1, 2, 2)
    _knot_diagram(ax2, [np.vstack([k, k[:1]]) @ basis.T for k in (ka, kb)], colours)
    ax2.set_aspect("equal")
    ax2.set_xlabel(f"k · {_vec(basis[0])} (π/a)", fontsize=9)
    ax2.set_ylabel(f"k · {_vec(basis[1])} (π/a)", fontsize=9)
    ax2.set_title(f"seen along {_vec(view)}; a gap marks the ring behind:\n"
                  "over and under alternate, the rings are linked", fontsize=9)
    fig.legend(handles=[Line2D([], [], color=col, lw=2.2, label=lab) for col, lab in zip(colours, labels)],
               loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"Fig. 1d, the Hopf link: Gauss linking number {link['linking_number']:+.3f}, "
                 f"closest approach {link['min_distance_pi_over_a']:.3f} π/a (the rings do not touch)", fontsize=10)
    fig.subplots_adjust(left=0.03, right=0.97, bottom=0.14, top=0.86, wspace=0.18)
    return fig


def _picture_crossings(a: NDArray, b: NDArray) -> list[tuple[int, int, NDArray]]:
    """Where two projected closed polylines (n, 2), (m, 2) cross: (segment of a, segment of b, point)."""
    pa, da = a[:-1], np.diff(a, axis=0)
    pb, db = b[:-1], np.diff(b, axis=0)
    cross = lambda u, v: u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]  # noqa: E731
    denom = cross(da[:, None], db[None])
    w = pb[None] - pa[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t, s = cross(w, db[None]) / denom, cross(w, da[:, None]) / denom
    i, j = np.nonzero((t >= 0) & (t < 1) & (s >= 0) & (s < 1))
    return [(int(p), int(q), pa[p] + t[p, q] * da[p]) for p, q in zip(i, j)]


def _knot_diagram(ax, curves, colours) -> int:
    """Draw projected closed curves ((n, 3): x, y, depth towards the viewer) as a knot diagram.

    At every crossing of the two pictures the curve behind gets a white gap and the one in
    front is drawn again over it.  Returns how many crossings the front ring ``curves[0]`` wins.
    """
    for k, c in zip(curves, colours):
        ax.plot(k[:, 0], k[:, 1], color=c, lw=2.2, zorder=2)
    a, b = curves
    over = 0
    for i, j, point in _picture_crossings(a[:, :2], b[:, :2]):
        a_front = 0.5 * (a[i, 2] + a[i + 1, 2]) > 0.5 * (b[j, 2] + b[j + 1, 2])
        front, at, colour = (a, i, colours[0]) if a_front else (b, j, colours[1])
        over += int(a_front)
        ax.plot(*point, "o", ms=11, color="white", zorder=3)
        piece = front[max(at - 2, 0):at + 4]
        ax.plot(piece[:, 0], piece[:, 1], color=colour, lw=2.2, zorder=4)
    return over


def _pairs(ring) -> str:
    return ", ".join(f"{p}–{q}" for p, q in ring.band_pairs)


def _range(ring) -> str:
    lo, hi = ring.frequency_range_khz
    return f"{lo:.2f}–{hi:.2f} kHz"


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in v) + ")"


def write_fig1d(folder, report, model=None, *, overwrite: bool = True, sheet_grid: int = 48,
                render: bool = True) -> list[Path]:
    """Write :data:`FIG1D_FILES` into ``folder``: the three families, the Hopf link, the nodal sheets.

    A family without rings, or a report without a link, is skipped (its file is not written).  The
    sheets are the iso-surfaces of :func:`slabmodes.plots.sheet_plots.write_sheets_render` (pyvista), or,
    without pyvista or with ``render=False``, the sampled sheet points of
    :func:`~slabmodes.plots.sheet_plots.sheets_figure` (matplotlib).

    Returns
    -------
    list of Path
        The files written.
    """
    from ..errors import BackendUnavailableError
    from . import bandplot
    from .sheet_plots import sheets_figure, write_sheets_render

    folder = Path(folder)
    written = []
    for family, name in zip(FAMILIES, FIG1D_FILES):
        if family_rings(report, family):
            written.append(bandplot.write(folder / name, family_figure(report, family), dpi=100, overwrite=overwrite))
    if report.links:
        written.append(bandplot.write(folder / FIG1D_FILES[3], hopf_figure(report), dpi=100, overwrite=overwrite))
    try:
        if not render:
            raise BackendUnavailableError("no 3D render asked for")
        written.append(write_sheets_render(folder / FIG1D_FILES[4], model, n=sheet_grid, overwrite=overwrite))
    except BackendUnavailableError:
        written.append(bandplot.write(folder / FIG1D_FILES[4], sheets_figure(model, n=sheet_grid), dpi=100,
                                      overwrite=overwrite))
    return written

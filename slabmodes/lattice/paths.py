"""Piecewise-linear paths through named k-points, and arbitrary user paths."""
from __future__ import annotations

import unicodedata
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import finite_array, integer, real_number
from ..errors import ParameterError

__all__ = ["KPath", "path_through", "named_point"]

_ASCII = {"G": "Γ", "Gamma": "Γ", "GAMMA": "Γ"}


@dataclass(frozen=True)
class KPath:
    """Sampled k-points along a path.

    Attributes
    ----------
    k_pi_over_a : ndarray, shape=(n_k, dim)
        The k-points, pi/a.
    distance : ndarray, shape=(n_k,)
        Cumulative path length in pi/a (jumps do not add length).
    tick_distance : ndarray, shape=(n_ticks,)
        Path length at each labelled node.
    tick_labels : tuple of str
        Labels of the nodes (``"U|K"`` where the path jumps).
    """

    k_pi_over_a: NDArray[np.float64]
    distance: NDArray[np.float64]
    tick_distance: NDArray[np.float64]
    tick_labels: tuple

    def __len__(self) -> int:
        return len(self.k_pi_over_a)

    @classmethod
    def from_points(cls, k_pi_over_a) -> "KPath":
        """A path through arbitrary user points (no interpolation), shape=(n_k, dim)."""
        k = finite_array("k-points", k_pi_over_a, (np.shape(k_pi_over_a)[-1],) if np.ndim(k_pi_over_a) else (1,))
        if k.ndim != 2 or len(k) == 0:
            raise ParameterError(f"k-points must have shape (n_k, dim) with n_k >= 1, got shape {k.shape}")
        d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(k, axis=0), axis=1))])
        return cls(k, d, np.array([d[0], d[-1]]), ("", ""))


def named_point(name: str, points: dict) -> tuple[str, NDArray]:
    """``(canonical name, point)`` of ``name`` in ``points``; ASCII (``G``, ``K``) and unbarred names accepted.

    Raises
    ------
    ParameterError
        ``name`` is none of ``points`` (the message names the allowed ones).
    """
    if isinstance(name, str):
        # NFC: "Y" + combining macron is the precomposed "Ȳ" (U+0232) that the tables hold
        canonical = {unicodedata.normalize("NFC", key): key for key in points}
        for candidate in (name, _ASCII.get(name, name), _ASCII.get(name, name) + "\u0304", name + "\u0304"):
            key = canonical.get(unicodedata.normalize("NFC", candidate))
            if key is not None:
                return key, points[key]
    raise ParameterError(f"unknown k-point {name!r}; allowed: {', '.join(points)}")



def path_through(spec: str, points: dict, density: float = 40.0, *, n_points: int | None = None) -> KPath:
    """Sample the path ``spec`` ("A-B-C|D-E") through ``points``.

    Parameters
    ----------
    spec : str
        Point names joined by ``-``; ``|`` starts a new segment without a line.
    points : dict of str to ndarray
        Named points in pi/a.
    density : float
        Samples per unit path length (pi/a), at least two per leg.
    n_points : int, optional
        Total number of samples instead of a density.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ParameterError(f"path must be a string like 'Γ-X-W', got {spec!r}")
    density = real_number("points per pi/a", density, positive=True)
    pieces = [[named_point(n.strip(), points) for n in part.split("-")] for part in spec.split("|")]
    legs = [(a, b) for piece in pieces for a, b in zip(piece[:-1], piece[1:])]
    if not legs:
        raise ParameterError(f"path {spec!r} needs at least two points")
    lengths = np.array([np.linalg.norm(b[1] - a[1]) for a, b in legs])
    total = lengths.sum()
    if n_points is not None:
        n_points = integer("n_points", n_points, minimum=len(legs) + 1)
        per_leg = np.maximum(1, np.round(lengths / max(total, 1e-300) * (n_points - 1)).astype(int))
        per_leg[-1] = max(1, n_points - 1 - per_leg[:-1].sum())
    else:
        per_leg = np.maximum(2, np.ceil(lengths * density).astype(int))
    ks, dist, ticks, labels = [], [], [], []
    s = 0.0
    leg = 0
    for p, piece in enumerate(pieces):
        for j, (name, k0) in enumerate(piece):
            if j == len(piece) - 1:
                if p == len(pieces) - 1:
                    ks.append(k0)
                    dist.append(s)
                    ticks.append(s)
                    labels.append(name)
                else:
                    ks.append(k0)
                    dist.append(s)
                    ticks.append(s)
                    labels.append(name + "|" + pieces[p + 1][0][0])
                continue
            if j > 0 or p == 0:
                ticks.append(s)
                labels.append(name)
            k1 = piece[j + 1][1]
            m = per_leg[leg]
            t = np.arange(m) / m
            ks.extend(k0 + t[:, None] * (k1 - k0))
            dist.extend(s + t * lengths[leg])
            s += lengths[leg]
            leg += 1
    return KPath(np.array(ks), np.array(dist), np.array(ticks), tuple(labels))

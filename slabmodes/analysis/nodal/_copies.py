"""The O_h copies of a ring with centre in the first zone (private)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ._symmetry import in_zone, nearest_translation, point_group
from ._types import NodalRing

#: A copy's centre must be in the closed zone to 1e-6 pi/a (rings around X sit on its boundary).
_CENTRE_IN_ZONE_TOL = 1e-6
#: Every 4th point of a candidate copy is compared with a kept one: enough to tell two rings with
#: one centre apart (they differ over a whole arc), four times cheaper.
_SUBSAMPLE = 4


def ring_copies(ring: NodalRing, *, tol: float = 0.03) -> list[NodalRing]:
    """All O_h images of a ring, each translated so that its centre lies in the first zone, duplicates removed.

    Rings centred on the zone boundary (e.g. around X) keep one copy per
    inequivalent centre.  Each copy records ``copy_of = (R, shift)``, ``copy = R k + shift``.

    Parameters
    ----------
    tol : float
        Centres closer than this (pi/a) are one centre, and point sets within 3 tol one ring:
        about one trace step, far below the distance between distinct copies (0.2 pi/a or more).
    """
    copies, centres = [], []
    for R in point_group():
        image = ring.transformed(R)
        shift = nearest_translation(image.centre)
        image = image.transformed(np.eye(3), -shift)
        c = image.centre
        if not in_zone(c[None], _CENTRE_IN_ZONE_TOL)[0]:
            continue
        # another image with the same centre and the same point set is the same ring
        same = False
        for other, oc in zip(copies, centres):
            if np.linalg.norm(oc - c) < tol:
                d = np.min(np.linalg.norm(other.k_pi_over_a[:, None] - image.k_pi_over_a[None, ::_SUBSAMPLE], axis=2),
                           axis=0)
                if np.max(d) < 3 * tol:
                    same = True
                    break
            # a boundary-centred ring and its image across the zone are one ring
            elif np.linalg.norm(nearest_translation(oc - c) - (oc - c)) < tol:
                same = True
                break
        if not same:
            copies.append(replace(image, copy_of=(R, -shift)))
            centres.append(c)
    return copies

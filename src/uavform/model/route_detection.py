"""The restricted-space flag along a curved route: obstacles measured ahead *along the path*
and aside *from the path* (docs/model.md, "Obstacle shapes", with the slab bent to the route).

Contract: pure functions, SI units. :func:`route_sides` maps each part's core corners onto the
route (:meth:`~uavform.model.route.RoutePath.project`: arc length ahead of the leader, signed
offset to the left of the path) and applies the same clip as the straight rule
(:func:`~uavform.model.shapes.core_sides`). On a straight route the route coordinates are the
leader frame's, so the rule is eq. 4 (point cores) and its extension (other shapes).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.model.route import RoutePath
from uavform.model.shapes import core_sides

__all__ = ["route_sides"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

_CORNERS = ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0))


def route_sides(
    path: RoutePath, progress: float, leader: Array, parts: tuple[Array, Array, Array, Array],
    reach: float, lateral: float,
) -> tuple[Mask, Mask]:  # fmt: skip
    """Whether each part is valid for the flag on the left and on the right of the route.

    ``path`` the leader's route; ``progress`` σ_l m, the arc length the leader has flown;
    ``leader`` m ``(3,)`` its position; ``parts = (center, radius, half, axis)`` with
    ``center`` m ``(P, 3)``, ``radius`` m ``(P,)``, ``half = (a, w, h)`` m ``(P, 3)`` and
    ``axis`` ``(P, 2)`` (a sphere: ``half = (0, 0, ρ)``, ``radius = ρ``); ``reach`` ``R_det``
    and ``lateral`` ``W_det`` m. Returns ``(left, right)`` bool ``(P,)``.
    """
    center, radius, half, axis = parts
    ux, uy = axis[:, 0], axis[:, 1]
    vs, vq = [], []
    for sa, sw in _CORNERS:
        x = center[:, 0] + sa * half[:, 0] * ux - sw * half[:, 1] * uy
        y = center[:, 1] + sa * half[:, 0] * uy + sw * half[:, 1] * ux
        sigma, q = path.project(np.stack([x, y, center[:, 2]], axis=-1))
        vs.append(sigma - progress)
        vq.append(q)
    h = center[:, 2] - leader[2]
    n = len(radius)
    return core_sides(
        vs, vq, h, (radius, half[:, 2]), np.full(n, float(reach)), np.full(n, float(lateral))
    )

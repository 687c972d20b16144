"""The restricted-space flag along a curved route: obstacles measured ahead *along the path*
and aside *from the path* (docs/model.md, "Routes").

Contract: pure functions, batch axis first, SI units. :func:`route_sides` maps each part's
core corners onto its member's route (:meth:`~uavform.model.routes.Routes.project`: arc length
ahead of the leader, signed offset to the left of the path), measures the part's height from
the path's altitude there, and applies the same clip as the straight rule
(:func:`~uavform.model.shapes.core_sides`). Points are projected onto the stretch of the route
from ``R_det`` behind the leader to ``2 R_det`` ahead, so that a loop's other laps do not
stand in for the lap at hand. On a straight level route the route coordinates
are the leader frame's, so the rule is eq. 4 (point cores) and its extension (other shapes).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.model.routes import Routes
from uavform.model.shapes import core_sides

__all__ = ["route_sides"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

_CORNERS = ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0))


def route_sides(
    routes: Routes, progress: Array, parts: tuple[Array, Array, Array, Array], reach: Array,
    lateral: Array, point_cores: bool = False,
) -> tuple[Mask, Mask]:  # fmt: skip
    """Whether each part is valid for the flag on the left and on the right of its route.

    ``routes`` the ``B`` members' routes; ``progress`` σ_l m ``(B,)``, the arc length each
    leader has flown; ``parts = (center, radius, half, axis)`` with ``center`` m ``(B, X, 3)``,
    ``radius`` m ``(B, X)``, ``half = (a, w, h)`` m ``(B, X, 3)`` and ``axis`` ``(B, X, 2)`` (a
    sphere: ``half = (0, 0, ρ)``, ``radius = ρ``); ``reach`` ``R_det`` and ``lateral``
    ``W_det`` m ``(B,)``; ``point_cores``: every core is a point (``a = w = 0``), so only the
    centres are projected. Returns ``(left, right)`` bool ``(B, X)``.
    """
    center, radius, half, axis = parts
    x = center.shape[1]
    if point_cores:
        points = center
    else:
        ux, uy = axis[..., 0], axis[..., 1]
        corners = []
        for sa, sw in _CORNERS:
            cx = center[..., 0] + sa * half[..., 0] * ux - sw * half[..., 1] * uy
            cy = center[..., 1] + sa * half[..., 0] * uy + sw * half[..., 1] * ux
            corners.append(np.stack([cx, cy, center[..., 2]], axis=-1))
        points = np.concatenate([center, *corners], axis=1)  # (B, 5X, 3)
    window = (progress - reach, progress + 2.0 * reach)  # the stretch at hand, not a later lap
    sigma, q = routes.project(points, window)
    ahead = sigma - progress[:, None]
    if point_cores:
        vs, vq = [ahead] * 4, [q] * 4
    else:
        vs = [ahead[:, (k + 1) * x : (k + 2) * x] for k in range(4)]
        vq = [q[:, (k + 1) * x : (k + 2) * x] for k in range(4)]
    h = center[..., 2] - routes.position(sigma[:, :x])[..., 2]
    return core_sides(vs, vq, h, (radius, half[..., 2]), reach[:, None], lateral[:, None])

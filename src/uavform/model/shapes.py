"""Obstacle parts as pure geometry: signed distance and outward normal, the detection window
of extended shapes, and the far side along a direction (docs/model.md, "Obstacle shapes").

Contract: pure functions on broadcastable arrays (any leading axes), SI units. A *part* is a
sphere (centre ``c``, radius ``ρ``) or a vertical *prism*: a horizontal core rectangle (centre
``c``, long direction ``u = (cos ψ, sin ψ)``, half length ``a`` along ``u``, half width ``w``
across it) rounded by ``r`` and extruded over ``c_z ± h``. A cylinder is a point core
(``a = w = 0``) rounded by its radius; a wall segment a line core (``w = 0``) rounded by half
the thickness; a box a rectangle not rounded (``r = 0``). Arrays of parts: ``radius``
``(…,)``, ``half = (a, w, h)`` ``(…, 3)``, ``axis = u`` ``(…, 2)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "core_sides",
    "far_side",
    "prism_surface",
    "sphere_surface",
    "window_sides",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


def _sign(x: Array) -> Array:
    """``+1`` where ``x ≥ 0``, else ``−1`` (a side for points exactly on a plane)."""
    return np.where(x >= 0.0, 1.0, -1.0)


def sphere_surface(rel: Array, radius: Array, fallback: Array) -> tuple[Array, Array]:
    """``d = ‖p − c‖ − ρ`` m and ``n = (p − c)/‖p − c‖`` (eqs. 9–10) for ``rel = p − c`` m
    ``(…, 3)`` and ``radius`` ρ m ``(…)``; ``fallback`` ``(…, 3)`` unit where ``p = c``.
    Returns ``(…)`` and ``(…, 3)``."""
    dist = np.sqrt(np.einsum("...i,...i->...", rel, rel))
    at_centre = dist == 0.0
    normal = rel / np.where(at_centre, 1.0, dist)[..., None]
    normal = np.where(at_centre[..., None], fallback, normal)
    return dist - radius, normal


def _core_horizontal(
    lx: Array, ly: Array, half: Array, radius: Array
) -> tuple[Array, Array, Array]:
    """Signed distance to the rounded core rectangle in its own frame, and its gradient there:
    ``lx, ly`` m ``(…)``; returns ``d₂`` m and ``(g_x, g_y)`` unit ``(…)``."""
    qx, qy = np.abs(lx) - half[..., 0], np.abs(ly) - half[..., 1]
    ox, oy = np.maximum(qx, 0.0), np.maximum(qy, 0.0)
    out = np.hypot(ox, oy)
    beyond = out > 0.0
    scale = np.where(beyond, out, 1.0)
    x_face = qx >= qy  # inside the core: the nearer face is the one with the larger q
    gx = np.where(beyond, ox / scale, np.where(x_face, 1.0, 0.0)) * _sign(lx)
    gy = np.where(beyond, oy / scale, np.where(x_face, 0.0, 1.0)) * _sign(ly)
    d2 = out + np.minimum(np.maximum(qx, qy), 0.0) - radius
    return d2, gx, gy


def prism_surface(rel: Array, radius: Array, half: Array, axis: Array) -> tuple[Array, Array]:
    """Signed distance (m, negative inside) and outward unit normal of prism parts.

    ``rel = p − c`` m ``(…, 3)``; ``radius`` r m ``(…)``; ``half`` ``(a, w, h)`` m ``(…, 3)``;
    ``axis`` u ``(…, 2)``. With ``d₂`` the horizontal distance to the rounded core and
    ``d_z = |z − c_z| − h``: ``d = ‖(max(d₂, 0), max(d_z, 0))‖ + min(max(d₂, d_z), 0)``,
    exact outside; the normal is its gradient (inside: that of the nearer face). Returns
    ``(…)`` and ``(…, 3)``.
    """
    ux, uy = axis[..., 0], axis[..., 1]
    lx = rel[..., 0] * ux + rel[..., 1] * uy
    ly = rel[..., 1] * ux - rel[..., 0] * uy
    d2, gx, gy = _core_horizontal(lx, ly, half, radius)
    dz = np.abs(rel[..., 2]) - half[..., 2]
    o2, oz = np.maximum(d2, 0.0), np.maximum(dz, 0.0)
    out = np.hypot(o2, oz)
    beyond = out > 0.0
    scale = np.where(beyond, out, 1.0)
    side = d2 >= dz  # inside: the wall (side) face is nearer than a cap
    w_side = np.where(beyond, o2 / scale, np.where(side, 1.0, 0.0))
    w_cap = np.where(beyond, oz / scale, np.where(side, 0.0, 1.0)) * _sign(rel[..., 2])
    normal = np.stack([w_side * (gx * ux - gy * uy), w_side * (gx * uy + gy * ux), w_cap], axis=-1)
    return out + np.minimum(np.maximum(d2, dz), 0.0), normal


def far_side(direction: Array, radius: Array, half: Array, axis: Array, sphere: Mask) -> Array:
    """How far each part reaches beyond its centre along a unit ``direction`` ``(…, 3)``
    (its support function), m ``(…)``: ``ρ`` for a sphere, ``a|u·e| + w|u⊥·e| + r‖e_h‖ +
    h|e_z|`` for a prism (``e`` the direction, ``e_h`` its horizontal part)."""
    ex, ey, ez = direction[..., 0], direction[..., 1], direction[..., 2]
    ux, uy = axis[..., 0], axis[..., 1]
    prism = (
        half[..., 0] * np.abs(ex * ux + ey * uy)
        + half[..., 1] * np.abs(ey * ux - ex * uy)
        + radius * np.hypot(ex, ey)
        + half[..., 2] * np.abs(ez)
    )
    return np.asarray(np.where(sphere, radius, prism))


def window_sides(
    s: Array, q: Array, h: Array, parts: tuple[Array, Array, Array], frame: tuple[Array, Array],
    reach: Array, lateral: Array,
) -> tuple[Mask, Mask]:  # fmt: skip
    """Whether each part is valid for the restricted-space flag on the left and on the right.

    ``s``, ``q``, ``h`` m ``(…)``: the part centre's forward, left and up coordinates in the
    leader frame; ``parts = (radius, half, axis)`` as in the module docstring; ``frame =
    (d_f, d_r)`` ``(…, 3)``, the leader's forward and left directions; ``reach`` ``R_det`` and
    ``lateral`` ``W_det`` m ``(…)``. The core's cross-section is clipped to the slab
    ``0 < s ≤ R_det`` (a vertex counts when strictly ahead, an edge where it crosses a slab
    face), giving the left coordinates ``[q_lo, q_hi]`` it covers there. The part is valid when
    that is not empty and, rounded by ``r``, reaches within ``W_det`` of the route
    (``q_lo − r ≤ W_det`` and ``q_hi + r ≥ −W_det``), and the leader's altitude
    is strictly inside it (``|h| < h_part``); it is on the left when valid with ``q_hi > 0``,
    on the right with ``q_lo < 0``. For a point core (sphere, cylinder) this is eq. 4 exactly.
    Returns ``(left, right)`` bool ``(…)``.
    """
    radius, half, axis = parts
    d_f, d_r = frame
    ux, uy = axis[..., 0], axis[..., 1]
    u_s, u_q = ux * d_f[..., 0] + uy * d_f[..., 1], ux * d_r[..., 0] + uy * d_r[..., 1]
    v_s, v_q = ux * d_f[..., 1] - uy * d_f[..., 0], ux * d_r[..., 1] - uy * d_r[..., 0]
    a, w = half[..., 0], half[..., 1]
    corners = [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)]
    vs = [s + sa * a * u_s + sw * w * v_s for sa, sw in corners]
    vq = [q + sa * a * u_q + sw * w * v_q for sa, sw in corners]
    return core_sides(vs, vq, h, (radius, half[..., 2]), reach, lateral)


def core_sides(
    vs: list[Array], vq: list[Array], h: Array, rounding: tuple[Array, Array], reach: Array,
    lateral: Array,
) -> tuple[Mask, Mask]:  # fmt: skip
    """The clip of :func:`window_sides` for a core given by its four corners in route
    coordinates: ``vs``, ``vq`` four arrays m ``(…)`` each (forward and left of the leader,
    in order round the core); ``h`` m ``(…)`` the part centre above the leader;
    ``rounding = (r, h_part)`` m; ``reach`` ``R_det``, ``lateral`` ``W_det`` m. Returns
    ``(left, right)`` bool ``(…)``."""
    radius, height = rounding
    lo, hi = np.full(np.shape(vs[0]), np.inf), np.full(np.shape(vs[0]), -np.inf)
    for k in range(4):
        inside = (vs[k] > 0.0) & (vs[k] <= reach)
        lo, hi = (
            np.where(inside, np.minimum(lo, vq[k]), lo),
            np.where(inside, np.maximum(hi, vq[k]), hi),
        )
        s0, s1, q0, q1 = vs[k], vs[(k + 1) % 4], vq[k], vq[(k + 1) % 4]
        for bound in (np.zeros_like(reach), reach):
            cross = (s0 - bound) * (s1 - bound) < 0.0
            frac = (bound - s0) / np.where(cross, s1 - s0, 1.0)
            qc = q0 + frac * (q1 - q0)
            lo, hi = (
                np.where(cross, np.minimum(lo, qc), lo),
                np.where(cross, np.maximum(hi, qc), hi),
            )
    valid = (lo <= hi) & (lo - radius <= lateral) & (hi + radius >= -lateral) & (np.abs(h) < height)
    return np.asarray(valid & (hi > 0.0)), np.asarray(valid & (lo < 0.0))

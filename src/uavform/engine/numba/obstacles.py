"""Obstacles of every shape in the compiled backend: each part's signed distance, normal and
detection window, an obstacle's nearest part, and the obstacle term over all obstacles.

Contract: numba-compiled functions on member ``b`` of an :class:`Obstacles` record (the parts
of :class:`~uavform.config.obstacle_batch.ObstacleParams` with their centres at this sample).
They reproduce :mod:`uavform.model.shapes` and :class:`uavform.world.shapes.Shapes`
operation for operation, in numpy's order (docs/model.md, "Obstacle shapes"): a sphere part
is eqs. 9–10 exactly as before shapes existed, so that the paper's world gives the numbers it
always gave; an obstacle is the union of its parts — its distance the least of its parts',
its normal that part's (the first on a tie, like ``argmin``) — and pushes once (eq. 13), the
obstacles summed in index order. A part's centre at time ``t`` is ``c(0) + v t``
(:func:`place`). Nothing here compiles at import.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from uavform.engine.numba.terms import Local, dot3, jit, nearer, obstacle_push, repulsion, sq3

__all__ = [
    "FIELDS",
    "Obstacles",
    "core_sides",
    "obstacle_nearest",
    "obstacle_sides",
    "obstacles_all_pairs",
    "part_push",
    "part_sides",
    "place",
    "prism_surface",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]
Vec = tuple[float, float, float]


#: The fields of a part, in order along the last axis of :attr:`Obstacles.part`: its centre
#: (m, at the sample's time), radius ρ or rounding r (m), half sizes ``a, w, h`` (m), axis
#: ``(cos ψ, sin ψ)``, kind (``0.0`` sphere, ``1.0`` prism, ``−1.0`` padding, as
#: :data:`~uavform.config.obstacles.SPHERE` and ``PRISM``) and its obstacle's velocity (m/s).
FIELDS = ("cx", "cy", "cz", "radius", "a", "w", "h", "ux", "uy", "kind", "vx", "vy", "vz")
_R, _A, _W, _H, _UX, _UY, _KIND, _V = 3, 4, 5, 6, 7, 8, 9, 10
_SPHERE = 0.0


class Obstacles(NamedTuple):
    """The obstacle parts of a batch at one sample (``B`` members, ``M`` slots of ``S`` parts,
    as in :class:`~uavform.config.obstacle_batch.ObstacleParams`), packed in one array: a
    kernel's record costs a reference-count call per array each time it is passed on."""

    part: Array  # (B, M, S, len(FIELDS)), see FIELDS
    mask: Mask  # (B, M) real obstacles


@jit(inline=True)
def _sign(x: float) -> float:
    """``+1`` where ``x ≥ 0``, else ``−1``."""
    return 1.0 if x >= 0.0 else -1.0


@jit(inline=True)
def _hypot(x: float, y: float) -> float:
    """``hypot(x, y)``: ``|x|`` where ``y = ±0`` and ``|y|`` where ``x = ±0`` — what the C
    library's ``hypot`` (and numpy's) returns there exactly (C99 Annex F: ``hypot(x, ±0) =
    |x|``), without its cost (tens of nanoseconds) in the common case of a point beside a
    face or within a part's height."""
    if y == 0.0:
        return abs(x)
    if x == 0.0:
        return abs(y)
    return math.hypot(x, y)


@jit(inline=True)
def prism_surface(
    r0: float, r1: float, r2: float, radius: float, a: float, w: float, hz: float,
    ux: float, uy: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """:func:`uavform.model.shapes.prism_surface` of one part, in its order of operations:
    ``rel = p − c = (r0, r1, r2)`` m, rounding ``radius`` m, half sizes ``a, w, hz`` m and
    axis ``(ux, uy)``. Returns the signed distance (m) and the outward unit normal."""
    lx = r0 * ux + r1 * uy
    ly = r1 * ux - r0 * uy
    qx, qy = abs(lx) - a, abs(ly) - w
    ox, oy = max(qx, 0.0), max(qy, 0.0)
    out = _hypot(ox, oy)
    if out > 0.0:
        gx, gy = ox / out, oy / out
    elif qx >= qy:  # inside the core: the nearer face is the one with the larger q
        gx, gy = 1.0, 0.0
    else:
        gx, gy = 0.0, 1.0
    gx, gy = gx * _sign(lx), gy * _sign(ly)
    d2 = out + min(max(qx, qy), 0.0) - radius
    dz = abs(r2) - hz
    o2, oz = max(d2, 0.0), max(dz, 0.0)
    out = _hypot(o2, oz)
    if out > 0.0:
        w_side, w_cap = o2 / out, oz / out
    elif d2 >= dz:  # inside: the side face is nearer than a cap
        w_side, w_cap = 1.0, 0.0
    else:
        w_side, w_cap = 0.0, 1.0
    n0 = w_side * (gx * ux - gy * uy)
    n1 = w_side * (gx * uy + gy * ux)
    return out + min(max(d2, dz), 0.0), n0, n1, w_cap * _sign(r2)


@jit(inline=True)
def _edge(
    s0: float, q0: float, s1: float, q1: float, reach: float, lo: float, hi: float
) -> tuple[float, float]:
    """One step of :func:`uavform.model.shapes.window_sides`' clipping: vertex ``(s0, q0)``
    when strictly ahead within ``reach``, and the edge to ``(s1, q1)`` where it crosses
    ``s = 0`` or ``s = reach``, widen ``[lo, hi]`` (m)."""
    if s0 > 0.0 and s0 <= reach:
        lo, hi = min(lo, q0), max(hi, q0)
    if (s0 - 0.0) * (s1 - 0.0) < 0.0:
        qc = q0 + (0.0 - s0) / (s1 - s0) * (q1 - q0)
        lo, hi = min(lo, qc), max(hi, qc)
    if (s0 - reach) * (s1 - reach) < 0.0:
        qc = q0 + (reach - s0) / (s1 - s0) * (q1 - q0)
        lo, hi = min(lo, qc), max(hi, qc)
    return lo, hi


@jit(inline=True)
def part_sides(
    s: float, q: float, h: float, b: int, j: int, k: int, pt: Array, frame: Array,
    reach: float, lateral: float,
) -> tuple[bool, bool]:  # fmt: skip
    """Whether part ``k`` of obstacle ``j`` of member ``b`` is valid for the flag on the left
    and on the right: :func:`uavform.model.shapes.window_sides` for the part centre's leader
    coordinates ``s, q, h`` m, the leader frame ``frame`` ``(B, 3, 3)`` (rows ``d_f, d_r,
    d_u``), ``reach`` ``R_det`` and ``lateral`` ``W_det ≥ 0`` m.

    A point core (``a = w = 0``: a sphere or a cylinder) takes eq. 4 as written (``0 < s ≤
    R_det``, ``|q| − r ≤ W_det``, ``|h| < h``): its four vertices are the centre and no edge
    crosses a slab face, so ``window_sides`` computes exactly this (``|q| − r`` rounds as
    ``−(q + r)`` for ``q < 0``, and the other bound holds for any ``r ≥ 0``).
    """
    radius, a, w, hz = pt[b, j, k, _R], pt[b, j, k, _A], pt[b, j, k, _W], pt[b, j, k, _H]
    if a == 0.0 and w == 0.0:
        valid = s > 0.0 and s <= reach and abs(q) - radius <= lateral and abs(h) < hz
        return valid and q > 0.0, valid and q < 0.0
    ux, uy = pt[b, j, k, _UX], pt[b, j, k, _UY]
    f0, f1, r0, r1 = frame[b, 0, 0], frame[b, 0, 1], frame[b, 1, 0], frame[b, 1, 1]
    u_s, u_q = ux * f0 + uy * f1, ux * r0 + uy * r1
    v_s, v_q = ux * f1 - uy * f0, ux * r1 - uy * r0
    # the corners (+a, +w), (+a, −w), (−a, −w), (−a, +w): ``s + (±a) u_s + (±w) v_s``
    sa, sw, qa, qw = a * u_s, w * v_s, a * u_q, w * v_q
    s_0, s_1, s_2, s_3 = (s + sa) + sw, (s + sa) - sw, (s - sa) - sw, (s - sa) + sw
    q_0, q_1, q_2, q_3 = (q + qa) + qw, (q + qa) - qw, (q - qa) - qw, (q - qa) + qw
    return core_sides(s_0, q_0, s_1, q_1, s_2, q_2, s_3, q_3, h, radius, hz, reach, lateral)


@jit(inline=True)
def core_sides(
    s0: float, q0: float, s1: float, q1: float, s2: float, q2: float, s3: float, q3: float,
    h: float, radius: float, hz: float, reach: float, lateral: float,
) -> tuple[bool, bool]:  # fmt: skip
    """:func:`uavform.model.shapes.core_sides` of one part: its core's corners ``(s_k, q_k)``
    m in order round the core (ahead of the leader, to its left), its centre's height ``h``
    m above the leader (or the path), rounding ``radius`` and half height ``hz`` m,
    ``reach`` ``R_det`` and ``lateral`` ``W_det`` m. Returns ``(left, right)``."""
    lo, hi = np.inf, -np.inf
    lo, hi = _edge(s0, q0, s1, q1, reach, lo, hi)
    lo, hi = _edge(s1, q1, s2, q2, reach, lo, hi)
    lo, hi = _edge(s2, q2, s3, q3, reach, lo, hi)
    lo, hi = _edge(s3, q3, s0, q0, reach, lo, hi)
    valid = lo <= hi and lo - radius <= lateral and hi + radius >= -lateral and abs(h) < hz
    return valid and hi > 0.0, valid and lo < 0.0


@jit(inline=True)
def obstacle_sides(
    b: int, x0: float, x1: float, x2: float, ob: Obstacles, frame: Array, reach: float,
    lateral: float,
) -> tuple[bool, bool]:  # fmt: skip
    """``b_L``, ``b_R`` of eq. 5 for member ``b`` with its leader at ``x`` m: some part of some
    obstacle valid on the left, on the right (:func:`part_sides`); stops once both hold."""
    f0, f1, f2 = frame[b, 0, 0], frame[b, 0, 1], frame[b, 0, 2]
    r0, r1, r2 = frame[b, 1, 0], frame[b, 1, 1], frame[b, 1, 2]
    u0, u1, u2 = frame[b, 2, 0], frame[b, 2, 1], frame[b, 2, 2]
    pt = ob.part
    left = right = False
    for j in range(pt.shape[1]):
        for k in range(pt.shape[2]):
            if pt[b, j, k, _KIND] < 0.0:
                continue
            c0, c1, c2 = pt[b, j, k, 0] - x0, pt[b, j, k, 1] - x1, pt[b, j, k, 2] - x2
            s = dot3(c0, c1, c2, f0, f1, f2)
            q = dot3(c0, c1, c2, r0, r1, r2)
            h = dot3(c0, c1, c2, u0, u1, u2)
            on_left, on_right = part_sides(s, q, h, b, j, k, pt, frame, reach, lateral)
            left = left or on_left
            right = right or on_right
        if left and right:
            break
    return left, right


@jit(inline=True)
def place(b: int, t: float, start: Array, part: Array) -> None:
    """Member ``b``'s part centres at time ``t`` s into ``part``: ``c(0) + v t`` m from the
    parts at ``t = 0`` ``start`` (both ``(B, M, S, len(FIELDS))``), as
    :meth:`~uavform.config.obstacle_batch.ObstacleParams.centers_at` forms them."""
    for j in range(start.shape[1]):
        for k in range(start.shape[2]):
            for a in range(3):
                part[b, j, k, a] = start[b, j, k, a] + start[b, j, k, _V + a] * t


@jit(inline=True)
def obstacle_nearest(
    x0: float, x1: float, x2: float, b: int, j: int, pt: Array, c: Local, clear: float
) -> tuple[float, int, float, float, float, float]:
    """Obstacle ``j`` of member ``b`` (parts ``pt``) seen from ``x`` m: the distance (m) of
    its nearest part among those closer than ``d_obs`` m (``inf`` when none is), that part
    (``−1``: none), the clearance ``clear`` m lowered to every part's distance, and that
    part's push (eq. 13, m/s², as :func:`part_push` computes it; zero without one).

    A sphere part that is surely not within ``d_obs`` is not measured twice (see
    :func:`~uavform.engine.numba.terms.nearer`): it can neither push nor be the nearest part
    of an obstacle that pushes."""
    d_obs = c.d_obs
    best, nearest = np.inf, -1
    g0 = g1 = g2 = 0.0
    for k in range(pt.shape[2]):
        kind = pt[b, j, k, _KIND]
        if kind < 0.0:
            continue
        d0, d1, d2 = x0 - pt[b, j, k, 0], x1 - pt[b, j, k, 1], x2 - pt[b, j, k, 2]
        rho = pt[b, j, k, _R]
        if kind == _SPHERE:
            clear = nearer(clear, sq3(d0, d1, d2), rho)
            s = dot3(d0, d1, d2, d0, d1, d2)
            if s > (d_obs + rho) * (d_obs + rho) * (1.0 + 1e-12):
                continue  # sqrt(s) - rho >= d_obs for sure
            dist = math.sqrt(s)
            d = dist - rho
            if d < best and d < d_obs:
                best, nearest = d, k
                g0, g1, g2 = obstacle_push(d0, d1, d2, dist, rho, c)
        else:
            d, n0, n1, n2 = prism_surface(
                d0, d1, d2, rho, pt[b, j, k, _A], pt[b, j, k, _W], pt[b, j, k, _H],
                pt[b, j, k, _UX], pt[b, j, k, _UY],
            )  # fmt: skip
            clear = min(clear, d)
            if d < best and d < d_obs:
                best, nearest = d, k
                mag = repulsion(c.k_obs, d if d > c.d_min else c.d_min, d_obs)
                g0, g1, g2 = mag * n0, mag * n1, mag * n2
    return best, nearest, clear, g0, g1, g2


@jit(inline=True)
def part_push(x0: float, x1: float, x2: float, b: int, j: int, k: int, pt: Array,
              c: Local) -> Vec:  # fmt: skip
    """The obstacle term (eq. 13, m/s²) of part ``k`` of obstacle ``j`` on a UAV at ``x`` m,
    the part within ``d_obs`` (:func:`obstacle_nearest`): ``repulsion(d_reg) n`` with
    ``d_reg = max(d, d_min)``; a sphere through
    :func:`~uavform.engine.numba.terms.obstacle_push` (eqs. 9–10)."""
    d0, d1, d2 = x0 - pt[b, j, k, 0], x1 - pt[b, j, k, 1], x2 - pt[b, j, k, 2]
    rho = pt[b, j, k, _R]
    if pt[b, j, k, _KIND] == _SPHERE:
        return obstacle_push(d0, d1, d2, math.sqrt(dot3(d0, d1, d2, d0, d1, d2)), rho, c)
    d, n0, n1, n2 = prism_surface(
        d0, d1, d2, rho, pt[b, j, k, _A], pt[b, j, k, _W], pt[b, j, k, _H],
        pt[b, j, k, _UX], pt[b, j, k, _UY],
    )  # fmt: skip
    mag = repulsion(c.k_obs, d if d > c.d_min else c.d_min, c.d_obs)
    return mag * n0, mag * n1, mag * n2


@jit(inline=True)
def obstacles_all_pairs(
    x0: float, x1: float, x2: float, b: int, ob: Obstacles, c: Local
) -> tuple[float, float, float, float]:
    """Obstacle term (m/s², 3 components) and clearance (the least part distance, m; ``inf``
    without obstacles) of one UAV at ``x`` m over every real obstacle of member ``b``, in
    index order. The batch arrays are indexed in place: a slice per UAV would cost two atomic
    reference counts."""
    f0 = f1 = f2 = 0.0
    clear = np.inf
    pt, mask = ob.part, ob.mask
    for j in range(pt.shape[1]):
        if not mask[b, j]:
            continue
        best, _, clear, g0, g1, g2 = obstacle_nearest(x0, x1, x2, b, j, pt, c, clear)
        if best < c.d_obs:
            f0 += g0
            f1 += g1
            f2 += g2
    return f0, f1, f2, clear

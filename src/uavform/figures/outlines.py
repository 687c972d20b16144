"""Obstacle geometry for drawing: horizontal footprints and outlines, 3-D faces, extents.

Contract: pure numpy on the *parts* of an obstacle (:class:`uavform.config.obstacles.Part`,
docs/model.md, "Obstacle shapes"), no matplotlib, SI units. A part's horizontal footprint is
a rounded rectangle (core half length ``a`` along ``u = (cos ψ, sin ψ)``, half width ``w``,
rounded by ``r``): a sphere's is its widest circle (``a = w = 0``, ``r = ρ``), a cylinder's
its circle, a box's its rotated rectangle, a wall segment's a capsule. An obstacle's footprint
is the union of its parts' (a wall: the union of its capsules); :func:`outline_pieces` gives
the boundary of that union. :func:`part_faces` gives the polygons of a part's surface in 3-D.
Every function takes a ``shift`` (m, the displacement ``v t`` of a moving obstacle).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from uavform.config.obstacles import SPHERE, Part
from uavform.model.shapes import far_side

if TYPE_CHECKING:
    from uavform.config.obstacles import Obstacle
    from uavform.config.scenario import Scenario

__all__ = [
    "core_reach",
    "footprint",
    "horizontal_distance",
    "is_moving",
    "obstacles_extent",
    "outline_pieces",
    "part_edges",
    "part_faces",
    "parts_extent",
    "route_span",
    "shift_at",
]

Array = NDArray[np.float64]
#: A displacement, m: ``(2,)`` or ``(3,)`` (a list or an array).
Shift = Sequence[float] | NDArray[np.float64]
Region = Callable[[NDArray[np.float64]], NDArray[np.bool_]]

#: Samples per quarter circle of a rounded corner (a full circle has four times as many).
ARC = 8


def _flat(part: Part, grow: float) -> tuple[float, float, float, float, float]:
    """``(a, w, r, u_x, u_y)`` of a part's horizontal footprint grown by ``grow`` m."""
    if part.kind == SPHERE:
        return 0.0, 0.0, part.radius + grow, 1.0, 0.0
    return part.half[0], part.half[1], part.radius + grow, part.axis[0], part.axis[1]


def footprint(part: Part, grow: float = 0.0, shift: Shift = (0.0, 0.0), arc: int = ARC) -> Array:
    """The horizontal footprint of ``part``, grown by ``grow`` m and moved by ``shift`` m
    ``(2,)`` or ``(3,)``, as a counter-clockwise polygon ``(P, 2)`` m (open: the last vertex
    is not repeated). A rectangle (``r = 0``) gives its 4 corners; a rounded one ``arc + 1``
    points per corner arc (coincident points dropped, so a circle has ``4 arc``)."""
    a, w, r, ux, uy = _flat(part, grow)
    local: list[tuple[float, float]] = []
    for q, (sx, sy) in enumerate(((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))):
        if r == 0.0:
            local.append((sx * a, sy * w))
            continue
        for theta in np.linspace(q * np.pi / 2, (q + 1) * np.pi / 2, arc + 1):
            local.append((sx * a + r * np.cos(theta), sy * w + r * np.sin(theta)))
    pts = np.array(local)
    keep = np.linalg.norm(pts - np.roll(pts, 1, axis=0), axis=1) > 1e-12 * max(a + w + r, 1.0)
    pts = pts[keep] if keep.any() else pts[:1]
    c = np.asarray(part.center[:2]) + np.asarray(shift, dtype=np.float64)[:2]
    world = np.stack([pts[:, 0] * ux - pts[:, 1] * uy, pts[:, 0] * uy + pts[:, 1] * ux], axis=1)
    return np.asarray(world + c)


def horizontal_distance(
    points: Array, part: Part, grow: float = 0.0, shift: Shift = (0.0, 0.0)
) -> Array:
    """Signed distance (m, negative inside) of horizontal ``points`` m ``(N, 2)`` to the
    footprint of ``part`` grown by ``grow`` and moved by ``shift`` (see :func:`footprint`),
    ``(N,)``: ``‖max(q, 0)‖ + min(max(q_x, q_y), 0) − r`` with ``q = |local| − (a, w)``."""
    a, w, r, ux, uy = _flat(part, grow)
    rel = points - (np.asarray(part.center[:2]) + np.asarray(shift, dtype=np.float64)[:2])
    qx = np.abs(rel[:, 0] * ux + rel[:, 1] * uy) - a
    qy = np.abs(rel[:, 1] * ux - rel[:, 0] * uy) - w
    out = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    return np.asarray(out + np.minimum(np.maximum(qx, qy), 0.0) - r)


def outline_pieces(
    parts: Sequence[Part], grow: float = 0.0, shift: Shift = (0.0, 0.0), arc: int = ARC
) -> list[Array]:
    """The boundary of the union of the parts' footprints (grown by ``grow`` m, moved by
    ``shift`` m), as polylines ``(P_k, 2)`` m: the stretches of each footprint's polygon not
    inside another part (nor on an earlier part's boundary, so a shared arc is drawn once).
    Where a stretch enters another footprint it is cut at the crossing, found by bisection to
    1e-9 of the edge. One part gives its closed polygon (the first vertex repeated at the end)."""
    out: list[Array] = []
    for k, part in enumerate(parts):
        poly = footprint(part, grow, shift, arc)
        if len(parts) == 1:
            out.append(np.vstack([poly, poly[:1]]))
            continue

        def inside(pts: Array, k: int = k) -> NDArray[np.bool_]:
            tol = 1e-9 * max(1.0, float(np.abs(pts).max()))
            hidden = np.zeros(len(pts), dtype=bool)
            for n, other in enumerate(parts):
                if n != k:  # on an earlier part's boundary too: a shared arc is drawn once
                    d = horizontal_distance(pts, other, grow, shift)
                    hidden |= d < (tol if n < k else -tol)
            return hidden

        out.extend(_outside_runs(poly, inside))
    return out


def _outside_runs(poly: Array, inside: Region) -> list[Array]:
    """The runs of the closed polygon ``poly`` ``(P, 2)`` outside the region ``inside(pts)``
    (a callable, ``(N, 2) → (N,)`` bool), each cut where it crosses into the region."""
    n = len(poly)
    hidden = inside(poly)
    if hidden.all():
        return []
    if not hidden.any():
        return [np.vstack([poly, poly[:1]])]
    start = int(np.flatnonzero(hidden)[0])  # walk the loop from a hidden vertex
    order = (start + np.arange(n + 1)) % n
    runs: list[Array] = []
    current: list[Array] = []
    for a, b in itertools.pairwise(order):
        pa, pb, ha, hb = poly[a], poly[b], bool(hidden[a]), bool(hidden[b])
        if ha and not hb:
            current = [_crossing(pb, pa, inside), pb]
        elif not ha and not hb:
            current.append(pb)
        elif not ha and hb:
            current.append(_crossing(pa, pb, inside))
            runs.append(np.array(current))
            current = []
    return runs


def _crossing(outside: Array, hidden: Array, inside: Region) -> Array:
    """The point on the segment from ``outside`` to ``hidden`` where it enters the region."""
    lo, hi = 0.0, 1.0
    for _ in range(32):
        mid = (lo + hi) / 2
        if inside((outside + mid * (hidden - outside))[None])[0]:
            hi = mid
        else:
            lo = mid
    return np.asarray(outside + lo * (hidden - outside))


def part_faces(part: Part, resolution: int = 24, shift: Shift = (0.0, 0.0, 0.0)) -> list[Array]:
    """The surface of ``part`` moved by ``shift`` m ``(3,)`` as polygons ``(k, 3)`` m.

    A sphere: ``resolution`` meridians × ``resolution // 2`` bands of quadrilaterals (those
    at the poles degenerate into triangles). A prism: its footprint (``resolution / 4``
    samples per corner arc) as the bottom and top caps at ``c_z ∓ h``, and one
    quadrilateral per footprint edge between them.
    """
    c = np.asarray(part.center) + np.asarray(shift, dtype=np.float64)
    if part.kind == SPHERE:
        u = np.linspace(0.0, 2.0 * np.pi, resolution + 1)
        v = np.linspace(0.0, np.pi, resolution // 2 + 1)
        grid = c + part.radius * np.stack(
            [np.outer(np.sin(v), np.cos(u)), np.outer(np.sin(v), np.sin(u)),
             np.outer(np.cos(v), np.ones_like(u))], axis=-1,
        )  # fmt: skip
        return [
            np.array([grid[i, j], grid[i, j + 1], grid[i + 1, j + 1], grid[i + 1, j]])
            for i in range(len(v) - 1)
            for j in range(len(u) - 1)
        ]
    ring = footprint(part, 0.0, np.asarray(shift, dtype=np.float64)[:2], max(1, resolution // 4))
    h = part.half[2]
    low = np.column_stack([ring, np.full(len(ring), c[2] - h)])
    high = np.column_stack([ring, np.full(len(ring), c[2] + h)])
    sides = [
        np.array([low[k], low[(k + 1) % len(ring)], high[(k + 1) % len(ring)], high[k]])
        for k in range(len(ring))
    ]
    return [low[::-1], high, *sides]


def part_edges(part: Part, resolution: int = 24, shift: Shift = (0.0, 0.0, 0.0)) -> list[Array]:
    """The feature lines of ``part`` moved by ``shift`` m, as polylines ``(k, 3)`` m, which
    let a translucent solid read as one: a prism's bottom and top rims (closed) and, when its
    corners are sharp (a box, ``r = 0``), its vertical edges. A sphere has none."""
    if part.kind == SPHERE:
        return []
    faces = part_faces(part, resolution, shift)
    low, high = faces[0][::-1], faces[1]
    rims = [np.vstack([low, low[:1]]), np.vstack([high, high[:1]])]
    if part.radius > 0.0:
        return rims
    return rims + [np.stack([a, b]) for a, b in zip(low, high, strict=True)]


def parts_extent(parts: Sequence[Part], shift: Shift = (0.0, 0.0, 0.0)) -> tuple[Array, Array]:
    """Lower and upper corners m ``(3,)`` of the axis-aligned box around ``parts`` moved by
    ``shift`` m: per axis, each part's centre ∓ its reach along that axis
    (:func:`uavform.model.shapes.far_side`)."""
    c, reach = _reach(parts, np.eye(3))
    s = np.asarray(shift, dtype=np.float64)
    return (c - reach).min(axis=0) + s, (c + reach).max(axis=0) + s


def _reach(parts: Sequence[Part], directions: Array) -> tuple[Array, Array]:
    """Part centres m ``(P, 3)`` and each part's reach along each unit direction ``(D, 3)``
    (its support function), m ``(P, D)``."""
    c = np.array([p.center for p in parts], dtype=np.float64).reshape(-1, 3)
    radius = np.array([p.radius for p in parts])[:, None]
    half = np.array([p.half for p in parts]).reshape(-1, 1, 3)
    axis = np.array([p.axis for p in parts]).reshape(-1, 1, 2)
    sphere = np.array([p.kind == SPHERE for p in parts])[:, None]
    reach = far_side(directions[None], radius, half, axis, sphere)
    return c, np.asarray(reach)


def route_span(parts: Sequence[Part], origin: Array, direction: Array) -> tuple[float, float]:
    """``(s_lo, s_hi)`` m: the part of the route, ``s`` m from ``origin`` ``(3,)`` along the
    unit ``direction`` ``(3,)``, that the parts cover (their centres ∓ their reach)."""
    c, reach = _reach(parts, np.asarray(direction, dtype=np.float64)[None])
    s = (c - origin) @ direction
    return float((s - reach[:, 0]).min()), float((s + reach[:, 0]).max())


def core_reach(parts: Sequence[Part], origin: Array, direction: Array) -> float:
    """The nearest point of the parts' *cores* along the route, m from ``origin`` ``(3,)``
    along the unit horizontal ``direction`` ``(3,)``: ``min(s_c − a|u·e| − w|u⊥·e|)``. The
    detection window (docs/model.md, "Obstacle shapes") sees a part once its core is within
    ``R_det`` ahead; a sphere's core is its centre."""
    e = np.asarray(direction, dtype=np.float64)
    c = np.array([p.center for p in parts], dtype=np.float64).reshape(-1, 3)
    # a core is its part without the rounding and the height (a sphere's: its centre)
    half = np.array([(*p.half[:2], 0.0) if p.kind != SPHERE else (0.0, 0.0, 0.0) for p in parts])
    flat = np.zeros(len(parts))
    core = far_side(e[None], flat, half.reshape(-1, 3), np.array([p.axis for p in parts]), flat > 0)
    return float(((c - origin) @ e - core).min(initial=np.inf))


def is_moving(obstacle: Obstacle) -> bool:
    """Whether ``obstacle`` has a non-zero ``velocity``."""
    return any(v != 0.0 for v in obstacle.velocity)


def shift_at(obstacle: Obstacle, t: float) -> Array:
    """How far ``obstacle`` has moved at time ``t`` s: ``v t`` m ``(3,)``."""
    return np.asarray(obstacle.velocity, dtype=np.float64) * t


def obstacles_extent(scenario: Scenario, times: Sequence[float]) -> tuple[Array, Array] | None:
    """Lower and upper corners m ``(3,)`` of the box around every obstacle at each of
    ``times`` s (``None`` without obstacles)."""
    boxes = [
        parts_extent(ob.parts(), shift_at(ob, t))
        for ob in scenario.obstacles
        for t in (times if is_moving(ob) else times[:1])
    ]
    if not boxes:
        return None
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

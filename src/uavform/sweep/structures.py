"""Structures for sweeps: walls with a gap, a city grid of boxes, a canyon of walls, and
obstacles crossing the route (docs/sweeps.md, "Obstacle fields").

Contract: each function draws one layout of its field (:mod:`uavform.sweep.fields`) for one
scenario from an explicit :class:`numpy.random.Generator`, in the leader frame ``(forward,
left, up)`` of the scenario's :class:`~uavform.sweep.placing.Placer` (along its route, when it
has one), and returns validated obstacles (docs/scenario.md, "[[obstacles]]"): walls and boxes
stand on ``z = 0``. A structure is drawn whole, again and again, until no part of it comes
closer than ``margin`` to a UAV start (and, for a canyon, to the leader's route than
``route_clearance``); after :data:`~uavform.sweep.placing.MAX_TRIES` draws it raises
:class:`~uavform.sweep.placing.GeneratorError`. Along a route, a canyon's walls bend with the
route's turns, and an urban grid leaves out the buildings that the route's turns bring closer
to it than half the street (docs/sweeps.md, "Along a route").
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from uavform.config.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    Obstacle,
    SphereObstacle,
    WallObstacle,
)
from uavform.sweep.fields import Canyon, Crossing, Gap, Urban
from uavform.sweep.placing import MAX_TRIES, GeneratorError, Placer

__all__ = ["canyon", "crossing", "gap_walls", "segment_distance", "urban"]

Point = tuple[float, float]


def _draw(pair: tuple[float, float], rng: np.random.Generator) -> float:
    return float(rng.uniform(*pair))


def _integer(pair: tuple[int, int], rng: np.random.Generator) -> int:
    return int(rng.integers(pair[0], pair[1] + 1))


def _refused(field: Gap | Urban | Canyon, what: str, hint: str) -> GeneratorError:
    return GeneratorError(f"cannot place the {field.generator} {what} in {MAX_TRIES} tries: {hint}")


def gap_walls(field: Gap, place: Placer, rng: np.random.Generator) -> list[Obstacle]:
    """``count`` gates spread along the forward span of ``region``, each two straight walls
    across the route: their inner ends (round, of radius ``thickness / 2``) leave a free
    ``width`` m around a lateral centre drawn from ``region``, and each wall's centre line is
    ``span`` m long outwards from its end's centre. Every gate draws its own forward
    position, width, centre, thickness, span and height. Returns ``2 · count`` walls."""
    (f0, l0), (f1, l1) = field.region
    thickness, span, height = field.walls
    n = _integer(field.count, rng)
    slot = (f1 - f0) / max(n, 1)
    for _ in range(MAX_TRIES):
        out: list[Obstacle] = []
        for k in range(n):
            forward = f0 + (k + rng.uniform()) * slot
            width, centre = _draw(field.width, rng), float(rng.uniform(l0, l1))
            t, s, top = _draw(thickness, rng), _draw(span, rng), _draw(height, rng)
            for side in (1.0, -1.0):
                inner = centre + side * (width + t) / 2
                ends = (place.ground(forward, inner), place.ground(forward, inner + side * s))
                out.append(
                    WallObstacle(shape="wall", points=ends, thickness=t, bottom=0.0, top=top)
                )
        if all(place.clears(o) for o in out):
            return out
    raise _refused(field, "clear of the UAV starts", "move it forward or lower margin")


def urban(field: Urban, place: Placer, rng: np.random.Generator) -> list[Obstacle]:
    """A grid of box buildings along the route's street (see :class:`Urban`): ``blocks``
    columns × ``rows`` rows on each side, yawed with the route. Draws per layout: columns,
    rows, street width, first façade, offset; then each column's extent along the route and
    each row's across it; then each building's height. Returns the boxes column by column,
    left side before right, nearest row first — along a route, without those that come
    closer to it than ``street / 2 − |offset|`` (see :func:`_in_the_street`)."""
    along, across = (field.block, field.depth)[:: 1 if field.orientation == "along" else -1]
    for _ in range(MAX_TRIES):
        n_cols, n_rows = _integer(field.blocks, rng), _integer(field.rows, rng)
        street, front = _draw(field.street, rng), _draw(field.start, rng)
        centre = _draw(field.offset, rng)
        lengths = [_draw(along, rng) for _ in range(n_cols)]
        depths = [_draw(across, rng) for _ in range(n_rows)]
        out: list[Obstacle] = []
        forward = front
        for length in lengths:
            yaw = place.yaw_at(forward + length / 2)
            for side in (1.0, -1.0):
                face = centre + side * street / 2
                for depth in depths:
                    top = _draw(field.height, rng)
                    x, y = place.ground(forward + length / 2, face + side * depth / 2)
                    size = (length, depth, top)
                    out.append(BoxObstacle(shape="box", center=(x, y, top / 2), size=size, yaw=yaw))
                    face += side * (depth + street)
            forward += length + street
        if place.path is not None:
            half = street / 2 - abs(centre)
            out = [b for b in out if not _in_the_street(b, place, half, forward)]
        if all(place.clears(o) for o in out):
            return out
    raise _refused(field, "clear of the UAV starts", "move it forward or lower margin")


def _in_the_street(box: Obstacle, place: Placer, half: float, reach: float) -> bool:
    """Whether ``box`` comes closer than ``half`` m to the route (up to ``reach`` m along
    it): on a straight route no building does; at a turn, those of one leg that would stand
    on the inside of the turn or in the next leg's street do."""
    return half > 0.0 and place.route_distance(box, reach) < half * (1.0 - 1e-9)


def _centre_line(field: Canyon, rng: np.random.Generator) -> tuple[list[Point], list[float]]:
    """The canyon's centre line in the leader frame: its points m and its segments' headings
    rad (from forward towards left)."""
    length, n = _draw(field.length, rng), _integer(field.bends, rng)
    points = [(_draw(field.start, rng), _draw(field.offset, rng))]
    headings = [0.0]
    for _ in range(n):
        sign = 1.0 if rng.integers(2) else -1.0
        headings.append(headings[-1] + sign * math.radians(_draw(field.bend, rng)))
    seg = length / (n + 1)
    for psi in headings:
        f, left = points[-1]
        points.append((f + seg * math.cos(psi), left + seg * math.sin(psi)))
    return points, headings


def _offset(points: list[Point], headings: list[float], d: float) -> list[Point]:
    """The polyline at signed distance ``d`` m to the left of ``points``: each segment parallel
    to its own at exactly ``|d|``, joints on the miter ``(n₁ + n₂) / (1 + n₁·n₂)``."""
    normals = [(-math.sin(psi), math.cos(psi)) for psi in headings]
    out = []
    for k, (f, left) in enumerate(points):
        n1, n2 = normals[max(k - 1, 0)], normals[min(k, len(normals) - 1)]
        scale = d / (1.0 + n1[0] * n2[0] + n1[1] * n2[1])
        out.append((f + scale * (n1[0] + n2[0]), left + scale * (n1[1] + n2[1])))
    return out


def _point_segment(p: Point, a: Point, b: Point) -> float:
    ax, ay, bx, by = b[0] - a[0], b[1] - a[1], p[0] - a[0], p[1] - a[1]
    t = min(max((ax * bx + ay * by) / (ax * ax + ay * ay), 0.0), 1.0)
    return math.hypot(bx - t * ax, by - t * ay)


def segment_distance(p0: Point, p1: Point, q0: Point, q1: Point) -> float:
    """Least distance m between the plane segments ``p0 p1`` and ``q0 q1`` (points m, each
    segment of non-zero length): 0 when they cross."""

    def turn(a: Point, b: Point, c: Point) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    if turn(p0, p1, q0) * turn(p0, p1, q1) < 0 and turn(q0, q1, p0) * turn(q0, q1, p1) < 0:
        return 0.0
    return min(
        _point_segment(p0, q0, q1), _point_segment(p1, q0, q1),
        _point_segment(q0, p0, p1), _point_segment(q1, p0, p1),
    )  # fmt: skip


def _route_clear(
    field: Canyon, walls: list[list[Point]], thickness: float, width: float,
    made: list[Obstacle], place: Placer,
) -> bool:  # fmt: skip
    """Whether the leader's route (``left = 0``, from the entrance to the canyon's farthest
    point ahead) runs inside the canyon, ``route_clearance`` m from both walls' surfaces
    (along a route: measured from the walls ``made`` in the world)."""
    entrance = (walls[0][0][1] + walls[1][0][1]) / 2
    if abs(entrance) + field.route_clearance > width / 2:
        return False
    reach = max(f for wall in walls for f, _ in wall)
    if place.path is not None:
        gaps = [place.route_distance(wall, reach) for wall in made]
        return all(g > 0.0 and g >= field.route_clearance for g in gaps)
    route = ((walls[0][0][0], 0.0), (reach, 0.0))
    return all(
        segment_distance(*route, a, b) - thickness / 2 > 0.0
        and segment_distance(*route, a, b) - thickness / 2 >= field.route_clearance
        for wall in walls
        for a, b in itertools.pairwise(wall)
    )


def canyon(field: Canyon, place: Placer, rng: np.random.Generator) -> list[Obstacle]:
    """Two walls, left then right, along a bending centre line (see :class:`Canyon`), each
    at ``(width + thickness) / 2`` from it so that the free width between their surfaces is
    ``width`` along every segment. Draws per layout: width, thickness, height, then the
    centre line (length, bends, entrance, offset, each turn's side and angle). Along a
    route, the walls bend with it (:meth:`Placer.polyline`) and the route's clearance is
    measured in the world."""
    for _ in range(MAX_TRIES):
        width, t = _draw(field.width, rng), _draw(field.thickness, rng)
        top = _draw(field.height, rng)
        centre, headings = _centre_line(field, rng)
        walls = [_offset(centre, headings, side * (width + t) / 2) for side in (1.0, -1.0)]
        out: list[Obstacle] = []
        for wall in walls:
            points = place.polyline(wall)
            if points is None:
                break
            out.append(WallObstacle(shape="wall", points=points, thickness=t, bottom=0.0, top=top))
        if (
            len(out) == len(walls)
            and _route_clear(field, walls, t, width, out, place)
            and all(place.clears(o) for o in out)
        ):
            return out
    raise _refused(
        field,
        "with the leader's route inside it and clear of the UAV starts",
        "widen it, lower bend or route_clearance, or move it forward",
    )


def crossing(field: Crossing, place: Placer, rng: np.random.Generator) -> list[Obstacle]:
    """``count`` obstacles moving at right angles to the route (see :class:`Crossing`). Each
    draws its side (with ``side = "both"``), speed ``v``, radius, crossing point ``s`` and
    ``ahead`` distance ``a``, then its height (``up`` for a sphere, ``height`` for a
    cylinder): it crosses at ``t_c = (s − a) / leader.speed_ref``, so it starts ``v t_c`` to
    that side of the route and moves towards it at ``v``."""
    out: list[Obstacle] = []
    n = _integer(field.count, rng)
    for j in range(n):
        for _ in range(MAX_TRIES):
            if field.side == "both":
                side = 1.0 if rng.integers(2) else -1.0
            else:
                side = 1.0 if field.side == "left" else -1.0
            v, r = _draw(field.speed, rng), _draw(field.radius, rng)
            s, a = _draw(field.distance, rng), _draw(field.ahead, rng)
            lateral = side * v * (s - a) / place.speed
            vx, vy, vz = (float(c) + 0.0 for c in place.along(0.0, -side * v, at=s))
            ob: Obstacle
            if field.shape == "sphere":
                c = place.world(s, lateral, _draw(field.up, rng))
                ob = SphereObstacle(
                    center=(float(c[0]), float(c[1]), float(c[2])), radius=r, velocity=(vx, vy, vz)
                )
            else:
                h = _draw(field.heights, rng)
                x, y = place.ground(s, lateral)
                ob = CylinderObstacle(
                    shape="cylinder", center=(x, y, h / 2), radius=r, height=h,
                    velocity=(vx, vy, vz),
                )  # fmt: skip
            if place.clears(ob):
                out.append(ob)
                break
        else:
            raise GeneratorError(
                f"cannot place crossing obstacle {j + 1} of {n} clear of the UAV starts in "
                f"{MAX_TRIES} tries: cross farther ahead or lower margin"
            )
    return out

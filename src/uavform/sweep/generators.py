"""Random obstacle fields for sweeps: ``forest``, ``corridor``, ``gap``, ``urban``, ``canyon``
and ``crossing`` (docs/sweeps.md, "Obstacle fields").

Contract: an obstacle field is a frozen, validated model of :mod:`uavform.sweep.fields` (the
``[obstacles]`` table of a sweep file, told apart by its ``generator`` key).
:func:`generate_obstacles` draws one layout for one scenario from an explicit
:class:`numpy.random.Generator`; positions are drawn in the leader frame ``(forward, left,
up)`` relative to ``leader.start`` and mapped to the world with the scenario's heading
(:class:`~uavform.sweep.placing.Placer`). No obstacle is ever placed with its surface closer
than ``margin`` (m) to a UAV's start; a layout that cannot be drawn so raises
:class:`GeneratorError`. The sphere fields draw exactly what they drew before other shapes
existed (same draws from the same stream, in the same order); the structures of walls, boxes
and moving obstacles are drawn in :mod:`uavform.sweep.structures`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from uavform.config.obstacles import CylinderObstacle, Obstacle, SphereObstacle
from uavform.config.scenario import Scenario
from uavform.sweep.fields import Canyon, Corridor, Crossing, Forest, Gap, ObstacleField, Urban
from uavform.sweep.placing import MAX_TRIES, GeneratorError, Placer
from uavform.sweep.structures import canyon, crossing, gap_walls, urban

__all__ = [
    "GENERATORS",
    "Canyon",
    "Corridor",
    "Crossing",
    "Forest",
    "Gap",
    "GeneratorError",
    "ObstacleField",
    "Urban",
    "generate_obstacles",
]

Array = NDArray[np.float64]

#: The ``generator`` names, in the order the docs list them.
GENERATORS = ("forest", "corridor", "gap", "urban", "canyon", "crossing")


def _count(field: Forest | Corridor | Gap, rng: np.random.Generator) -> int:
    lo, hi = field.count
    return int(rng.integers(lo, hi + 1))


def _forest(field: Forest, place: Placer, rng: np.random.Generator) -> list[tuple[Array, float]]:
    (f0, l0), (f1, l1) = field.region
    out: list[tuple[Array, float]] = []
    n = _count(field, rng)
    for j in range(n):
        for _ in range(MAX_TRIES):
            r = float(rng.uniform(*field.radius))
            c = place.world(rng.uniform(f0, f1), rng.uniform(l0, l1), rng.uniform(*field.up))
            apart = field.min_gap is None or all(
                np.linalg.norm(c - ck) - r - rk >= field.min_gap for ck, rk in out
            )
            if apart and place.clear(c, r):
                out.append((c, r))
                break
        else:
            raise GeneratorError(
                f"cannot place sphere {j + 1} of {n} in {MAX_TRIES} tries: the region is too "
                "small for count, radius and min_gap, or too close to the UAV starts (margin)"
            )
    return out


def _structure(
    field: Corridor | Gap,
    place: Placer,
    rng: np.random.Generator,
    build: Callable[[int, float, float], list[tuple[Array, float]]],
) -> list[tuple[Array, float]]:
    """Draw ``build(n, width, centre_left)`` until every sphere clears the UAV starts."""
    (_, l0), (_, l1) = field.region
    n = _count(field, rng)
    for _ in range(MAX_TRIES):
        spheres = build(n, float(rng.uniform(*field.width)), float(rng.uniform(l0, l1)))
        if all(place.clear(c, r) for c, r in spheres):
            return spheres
    raise GeneratorError(
        f"cannot place the {field.generator} clear of the UAV starts in {MAX_TRIES} tries: "
        "move region forward or lower margin"
    )


def _cylinders(field: Forest, place: Placer, rng: np.random.Generator) -> list[Obstacle]:
    """``count`` cylinders standing on ``z = 0``; ``min_gap`` between their sides."""
    (f0, l0), (f1, l1) = field.region
    out: list[CylinderObstacle] = []
    n = _count(field, rng)
    for j in range(n):
        for _ in range(MAX_TRIES):
            r = float(rng.uniform(*field.radius))
            x, y = place.ground(rng.uniform(f0, f1), rng.uniform(l0, l1))
            h = float(rng.uniform(*field.heights))
            pole = CylinderObstacle(shape="cylinder", center=(x, y, h / 2), radius=r, height=h)
            apart = field.min_gap is None or all(
                np.hypot(x - o.center[0], y - o.center[1]) - r - o.radius >= field.min_gap
                for o in out
            )
            if apart and place.clears(pole):
                out.append(pole)
                break
        else:
            raise GeneratorError(
                f"cannot place cylinder {j + 1} of {n} in {MAX_TRIES} tries: the region is too "
                "small for count, radius and min_gap, or too close to the UAV starts (margin)"
            )
    return list(out)


def _corridor(
    field: Corridor, place: Placer, rng: np.random.Generator
) -> list[tuple[Array, float]]:
    (f0, _), (f1, _) = field.region

    def build(n: int, width: float, centre: float) -> list[tuple[Array, float]]:
        out = []
        for side, m in ((1.0, (n + 1) // 2), (-1.0, n // 2)):
            slot = (f1 - f0) / max(m, 1)
            for k in range(m):
                r = float(rng.uniform(*field.radius))
                forward = f0 + (k + rng.uniform()) * slot
                left = centre + side * (width / 2 + r)
                out.append((place.world(forward, left, rng.uniform(*field.up)), r))
        return out

    return _structure(field, place, rng, build)


def _gap(field: Gap, place: Placer, rng: np.random.Generator) -> list[tuple[Array, float]]:
    (f0, l0), (f1, l1) = field.region

    def build(n: int, width: float, centre: float) -> list[tuple[Array, float]]:
        out = []
        slot = (f1 - f0) / max(n, 1)
        for k in range(n):
            forward = f0 + (k + rng.uniform()) * slot
            if k > 0:  # every gate draws its own width and position
                width, centre = float(rng.uniform(*field.width)), float(rng.uniform(l0, l1))
            for side in (1.0, -1.0):
                r = float(rng.uniform(*field.radius))
                left = centre + side * (width / 2 + r)
                out.append((place.world(forward, left, rng.uniform(*field.up)), r))
        return out

    return _structure(field, place, rng, build)


def _spheres(spheres: list[tuple[Array, float]]) -> list[Obstacle]:
    return [
        SphereObstacle(center=(float(c[0]), float(c[1]), float(c[2])), radius=r) for c, r in spheres
    ]


def generate_obstacles(
    field: ObstacleField, scenario: Scenario, rng: np.random.Generator
) -> list[Obstacle]:
    """One random layout of ``field`` for ``scenario`` (its start, heading, offsets and, for
    ``crossing``, its ``leader.speed_ref``).

    Returns the obstacles in drawing order (spheres: centre m, radius m; see
    :mod:`uavform.sweep.structures` for the others). Raises :class:`GeneratorError` when
    ``MAX_TRIES`` draws cannot satisfy the field's rules.
    """
    place = Placer(field.margin, scenario)
    if isinstance(field, Forest):
        if field.shape == "cylinder":
            return _cylinders(field, place, rng)
        return _spheres(_forest(field, place, rng))
    if isinstance(field, Corridor):
        return _spheres(_corridor(field, place, rng))
    if isinstance(field, Gap):
        if field.shape == "wall":
            return gap_walls(field, place, rng)
        return _spheres(_gap(field, place, rng))
    if isinstance(field, Urban):
        return urban(field, place, rng)
    if isinstance(field, Canyon):
        return canyon(field, place, rng)
    return crossing(field, place, rng)

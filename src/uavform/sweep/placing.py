"""Where generated obstacles go: the leader frame of one scenario, or its route, and the
start-clearance test.

Contract: :class:`Placer` maps leader-frame coordinates ``(forward, left, up)`` m, relative
to ``leader.start``, to the world, and tells whether an obstacle keeps ``margin`` m between
its surface and every UAV's start (``Scenario.start_positions()``). A scenario with a
``[leader] route`` is mapped along its path instead (docs/sweeps.md, "Along a route"):
``forward`` is the arc length σ along the path, ``left`` the distance to the left of it (in
the level frame there, docs/model.md "Routes") and ``up`` the height above the path, so every
field follows the route's turns. Generators draw, the placer only places and tests.
:class:`GeneratorError` is raised by a generator whose rules cannot be met in
:data:`MAX_TRIES` draws.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from uavform.config.obstacles import Obstacle, start_clearance
from uavform.config.scenario import Scenario

__all__ = ["MAX_TRIES", "SAG", "GeneratorError", "Placer"]

Array = NDArray[np.float64]
Point = tuple[float, float]

#: Draws tried for one obstacle (forest, crossing) or one whole structure before giving up.
MAX_TRIES = 1000

#: Along a route, the farthest a wall's straight segment may sag from the curve it stands for
#: on a turn, m (its points are spaced so that a chord stays this close to its arc).
SAG = 0.25

#: Spacing of the points of a route sampled for the distance of an obstacle to it, m.
_ROUTE_STEP = 0.5


class GeneratorError(ValueError):
    """An obstacle layout that cannot be drawn under the field's rules."""


class Placer:
    """Leader-frame (or route-frame) → world mapping and the start-clearance test of one
    scenario.

    ``margin`` m: the least surface distance to a UAV start that :meth:`clear` and
    :meth:`clears` accept. ``path`` is the scenario's route path (``None``: straight on
    along the heading).
    """

    def __init__(self, margin: float, scenario: Scenario) -> None:
        d_f, d_r, d_u = (np.asarray(v) for v in scenario.leader_frame())
        self.frame = np.stack((d_f, d_r, d_u))
        self.start = np.asarray(scenario.leader.start, dtype=np.float64)
        self.starts = np.asarray(scenario.start_positions(), dtype=np.float64)
        self.margin = margin
        self.speed = scenario.leader.speed_ref
        #: The route's direction, degrees from x towards y (a box's yaw along the route).
        self.yaw = math.degrees(math.atan2(d_f[1], d_f[0]))
        self.path = scenario.leader.path

    def _frame_at(self, forward: float) -> Array:
        """The rows ``(d_f, d_r, d_u)`` ``(3, 3)`` of the frame at ``forward`` m."""
        if self.path is None:
            return self.frame
        return np.stack(self.path.frame(np.array(forward)))

    def world(self, forward: float, left: float, up: float) -> Array:
        """The world point m ``(3,)`` at leader-frame ``(forward, left, up)`` m (along a
        route: ``up`` above the path's point at arc length ``forward``)."""
        if self.path is None:
            return np.asarray(self.start + np.array([forward, left, up]) @ self.frame)
        base = self.path.position(np.array(forward))
        return np.asarray(base + np.array([0.0, left, up]) @ self._frame_at(forward))

    def ground(self, forward: float, left: float) -> tuple[float, float]:
        """The world ``(x, y)`` m below leader-frame ``(forward, left)`` m."""
        x, y, _ = self.world(forward, left, 0.0)
        return float(x), float(y)

    def along(self, forward: float, left: float, at: float = 0.0) -> Array:
        """The world vector m ``(3,)`` of a leader-frame displacement ``(forward, left)``
        (along a route: in the frame at arc length ``at`` m)."""
        return np.asarray(np.array([forward, left, 0.0]) @ self._frame_at(at))

    def yaw_at(self, forward: float) -> float:
        """The route's direction at ``forward`` m, degrees from x towards y."""
        if self.path is None:
            return self.yaw
        d_f = self.path.frame(np.array(forward))[0]
        return math.degrees(math.atan2(d_f[1], d_f[0]))

    def polyline(self, points: Sequence[Point]) -> tuple[Point, ...] | None:
        """The world ``(x, y)`` m of a polyline given by leader-frame ``(forward, left)`` m
        points. Along a route, each segment is cut where the route's pieces begin and, on a
        turn, into chords that stay within :data:`SAG` of the curve it stands for (a wall at
        a constant ``left`` becomes an arc parallel to the route's). ``None`` when a point on
        a turn lies on the turn's inner side at or beyond its radius, where the route frame
        folds over and the polyline would cross itself."""
        if self.path is None:
            return tuple(self.ground(f, left) for f, left in points)
        fs, ls = [points[0][0]], [points[0][1]]
        for (f0, l0), (f1, l1) in itertools.pairwise(points):
            for t in self._cuts(f0, f1, max(abs(l0), abs(l1)))[1:]:
                fs.append(f0 + t * (f1 - f0))
                ls.append(l0 + t * (l1 - l0))
        sigma, lateral = np.array(fs), np.array(ls)
        tangent = self.path.tangent(sigma)
        flat = np.hypot(tangent[:, 0], tangent[:, 1])
        if np.any(lateral * self.path.turn_rate(sigma) >= flat * (1 - 1e-9)):
            return None
        _, d_r, _ = self.path.frame(sigma)
        xy = self.path.position(sigma)[:, :2] + lateral[:, None] * d_r[:, :2]
        return tuple((float(x), float(y)) for x, y in xy)

    def _cuts(self, f0: float, f1: float, lateral: float) -> list[float]:
        """Fractions ``0 … 1`` of the segment from ``f0`` to ``f1`` m where it is cut: at the
        boundaries of the route's pieces and on every turn every ``2 acos(1 − SAG / ρ)`` of
        its angle, ``ρ = r + lateral`` the farthest the segment is from the turn's centre."""
        assert self.path is not None
        if f1 == f0:
            return [0.0, 1.0]
        lo, hi = min(f0, f1), max(f0, f1)
        starts = self.path.start
        ends = np.append(starts[1:], np.inf)
        cuts = {lo, hi}
        for s0, s1, r in zip(starts, ends, self.path.radius, strict=True):
            a, b = max(s0, lo), min(s1, hi)
            if b <= a:
                continue
            cuts.update((a, b))
            if r > 0.0:
                step = 2.0 * math.acos(max(1.0 - SAG / (r + lateral), -1.0)) * r  # m of σ
                n = math.ceil((b - a) / step)
                cuts.update(a + (b - a) * k / n for k in range(1, n))
        return sorted((c - f0) / (f1 - f0) for c in cuts)

    def route_distance(self, obstacle: Obstacle, reach: float) -> float:
        """The least distance m from ``obstacle``'s surface (at ``t = 0``) to the route,
        sampled every 0.5 m from its start to ``max(reach, route length)`` m along it
        (``inf`` without a route)."""
        if self.path is None:
            return math.inf
        end = max(reach, self.path.length)
        sigma = np.linspace(0.0, end, max(2, math.ceil(end / _ROUTE_STEP) + 1))
        return float(start_clearance(self.path.position(sigma), obstacle.parts()).min())

    def clear(self, center: Array, radius: float) -> bool:
        """Whether a sphere (centre m ``(3,)``, radius m) keeps ``margin`` from every start."""
        surface = np.linalg.norm(self.starts - center, axis=1) - radius
        return bool(surface.min() >= self.margin)

    def clears(self, obstacle: Obstacle) -> bool:
        """Whether ``obstacle`` (any shape, at ``t = 0``) keeps ``margin`` from every start."""
        return bool(start_clearance(self.starts, obstacle.parts()).min() >= self.margin)

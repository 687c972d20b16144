"""Where generated obstacles go: the leader frame of one scenario and its start-clearance test.

Contract: :class:`Placer` maps leader-frame coordinates ``(forward, left, up)`` m, relative
to ``leader.start``, to the world, and tells whether an obstacle keeps ``margin`` m between
its surface and every UAV's start (``Scenario.start_positions()``). Generators draw, the
placer only places and tests. :class:`GeneratorError` is raised by a generator whose rules
cannot be met in :data:`MAX_TRIES` draws.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from uavform.config.obstacles import Obstacle, start_clearance
from uavform.config.scenario import Scenario

__all__ = ["MAX_TRIES", "GeneratorError", "Placer"]

Array = NDArray[np.float64]

#: Draws tried for one obstacle (forest, crossing) or one whole structure before giving up.
MAX_TRIES = 1000


class GeneratorError(ValueError):
    """An obstacle layout that cannot be drawn under the field's rules."""


class Placer:
    """Leader-frame → world mapping and the start-clearance test of one scenario.

    ``margin`` m: the least surface distance to a UAV start that :meth:`clear` and
    :meth:`clears` accept.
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

    def world(self, forward: float, left: float, up: float) -> Array:
        """The world point m ``(3,)`` at leader-frame ``(forward, left, up)`` m."""
        return np.asarray(self.start + np.array([forward, left, up]) @ self.frame)

    def ground(self, forward: float, left: float) -> tuple[float, float]:
        """The world ``(x, y)`` m below leader-frame ``(forward, left)`` m."""
        x, y, _ = self.world(forward, left, 0.0)
        return float(x), float(y)

    def along(self, forward: float, left: float) -> Array:
        """The world vector m ``(3,)`` of a leader-frame displacement ``(forward, left)``."""
        return np.asarray(np.array([forward, left, 0.0]) @ self.frame)

    def clear(self, center: Array, radius: float) -> bool:
        """Whether a sphere (centre m ``(3,)``, radius m) keeps ``margin`` from every start."""
        surface = np.linalg.norm(self.starts - center, axis=1) - radius
        return bool(surface.min() >= self.margin)

    def clears(self, obstacle: Obstacle) -> bool:
        """Whether ``obstacle`` (any shape, at ``t = 0``) keeps ``margin`` from every start."""
        return bool(start_clearance(self.starts, obstacle.parts()).min() >= self.margin)

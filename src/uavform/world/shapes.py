"""Obstacles of any shape — spheres, cylinders, boxes, walls — at rest or moving at constant
velocity: the general :class:`World` of the scenario files.

Contract: :class:`Shapes` answers the :class:`World` queries from a batch's
:class:`~uavform.config.obstacle_batch.ObstacleParams` (docs/model.md, "Obstacle shapes").
Each obstacle is the union of its parts: its signed distance is the smallest of its parts' and
its normal that part's, so a wall's joints push once, not twice. Part centres move as
``c(t) = c(0) + v t``. :func:`builtin_world` picks :class:`~uavform.world.spheres.Spheres` for
the paper's world (every obstacle a sphere at rest), so its numbers stay what they were.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.obstacle_batch import ObstacleParams
from uavform.config.obstacles import SPHERE
from uavform.config.scenario import Scenario
from uavform.model.route_detection import route_sides
from uavform.model.routes import Course
from uavform.model.shapes import far_side, prism_surface, sphere_surface, window_sides
from uavform.world.contract import Frame, World
from uavform.world.spheres import Spheres

__all__ = ["Shapes", "builtin_world"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


def builtin_world(params: BatchParams) -> World:
    """The world of a batch's ``[[obstacles]]``: :class:`Spheres` when every obstacle is a
    sphere at rest (the paper's world), :class:`Shapes` otherwise."""
    if params.obstacles.static_spheres:
        return Spheres.from_params(params)
    return Shapes(params.obstacles)


class Shapes(World):
    """Obstacles of every shape for ``B`` members (``M`` slots of ``S`` parts; see
    :class:`~uavform.config.obstacle_batch.ObstacleParams`)."""

    def __init__(self, obstacles: ObstacleParams) -> None:
        self.obstacles = obstacles
        self._mask = obstacles.mask
        self._parts = obstacles.part_mask
        self._sphere = obstacles.kind == SPHERE
        # which formulas the parts need: a world of one kind computes only that one
        self._kinds = (bool(self._sphere.any()), bool((self._parts & ~self._sphere).any()))

    @classmethod
    def of_scenario(cls, scenario: Scenario) -> Shapes:
        """One scenario's obstacles as a batch of one."""
        return cls(ObstacleParams.from_lists([scenario.obstacles]))

    @property
    def mask(self) -> Mask:
        """``(B, M)``: which slots hold a real obstacle."""
        return self._mask

    def _part_surface(self, points: Array, t: Array, fallback: Array) -> tuple[Array, Array]:
        """Every part's signed distance m ``(B, N, M, S)`` (``+inf`` for padding parts) and
        normal ``(B, N, M, S, 3)``."""
        ob = self.obstacles
        rel = points[:, :, None, None, :] - ob.centers_at(t)[:, None]
        spheres, prisms = self._kinds
        if spheres:
            distance, normal = sphere_surface(
                rel, ob.radius[:, None], fallback[:, None, None, None, :]
            )
        if prisms or not spheres:
            dp, np_ = prism_surface(rel, ob.radius[:, None], ob.half[:, None], ob.axis[:, None])
            if spheres:
                sphere = self._sphere[:, None]
                distance = np.where(sphere, distance, dp)
                normal = np.where(sphere[..., None], normal, np_)
            else:
                distance, normal = dp, np_
        return np.where(self._parts[:, None], distance, np.inf), normal

    def surface(self, points: Array, t: Array, fallback: Array) -> tuple[Array, Array]:
        """Each obstacle's signed distance m ``(B, N, M)`` (its nearest part's; padding slots
        ``+inf``) and outward normal ``(B, N, M, 3)``. Shapes as in :meth:`World.surface`."""
        distance, normal = self._part_surface(points, t, fallback)
        if distance.shape[3] == 1:
            return distance[..., 0], normal[..., 0, :]
        nearest = np.argmin(distance, axis=3)[..., None]
        d = np.take_along_axis(distance, nearest, axis=3)[..., 0]
        n = np.take_along_axis(normal, nearest[..., None], axis=3)[..., 0, :]
        return d, n

    def clearance(self, points: Array, t: Array) -> Array:
        """The smallest signed distance over every part, m ``(B, N)`` (``+inf`` without
        obstacles)."""
        if not self.slots:
            return np.full(points.shape[:2], np.inf)
        fallback = np.zeros((points.shape[0], 3))
        fallback[:, 0] = 1.0
        distance, _ = self._part_surface(points, t, fallback)
        return np.asarray(distance.min(axis=(2, 3)))

    def detection(
        self, leader: Array, t: Array, frame: Frame, reach: Array, lateral: Array
    ) -> tuple[Mask, Mask]:
        """The extended eq. 4 (:func:`uavform.model.shapes.window_sides`): an obstacle is valid
        on a side when one of its parts is. Returns ``left``, ``right`` ``(B, M)``."""
        ob = self.obstacles
        d_f, d_r, d_u = frame
        rel = ob.centers_at(t) - leader[:, None, None, :]
        s = np.einsum("bmki,bi->bmk", rel, d_f)
        q = np.einsum("bmki,bi->bmk", rel, d_r)
        h = np.einsum("bmki,bi->bmk", rel, d_u)
        left, right = window_sides(
            s, q, h, (ob.radius, ob.half, ob.axis), (d_f[:, None, None], d_r[:, None, None]),
            reach[:, None, None], lateral[:, None, None],
        )  # fmt: skip
        real = self._parts
        return np.any(left & real, axis=2), np.any(right & real, axis=2)

    def route_detection(
        self, leader: Array, t: Array, course: Course, reach: Array, lateral: Array
    ) -> tuple[Mask, Mask]:
        """:meth:`detection` along the routes (:func:`~uavform.model.route_detection.route_sides`)
        for the members that fly one; ``left``, ``right`` ``(B, M)``."""
        left, right = self.detection(leader, t, course.frame, reach, lateral)
        routes = course.routes
        if routes is None or not self.slots:
            return left, right
        ob = self.obstacles
        b, m, k = ob.radius.shape
        flat = (ob.centers_at(t).reshape(b, m * k, 3), ob.radius.reshape(b, m * k),
                ob.half.reshape(b, m * k, 3), ob.axis.reshape(b, m * k, 2))  # fmt: skip
        on_left, on_right = route_sides(routes, course.progress, flat, reach, lateral)
        real = self._parts
        on_left = np.any(on_left.reshape(b, m, k) & real, axis=2)
        on_right = np.any(on_right.reshape(b, m, k) & real, axis=2)
        on = routes.on[:, None]
        return np.where(on, on_left, left), np.where(on, on_right, right)

    def behind(self, points: Array, t: Array, direction: Array, margin: Array) -> Mask:
        """Not yet past any part's far side plus ``margin`` along ``direction``:
        ``(p − c)·e ≤ reach(e) + margin`` for some part, ``(B, N, M)``."""
        ob = self.obstacles
        rel = points[:, :, None, None, :] - ob.centers_at(t)[:, None]
        along = np.einsum("bnmki,bi->bnmk", rel, direction)
        extent = far_side(direction[:, None, None], ob.radius, ob.half, ob.axis, self._sphere)
        limit = (extent + margin[:, None, None])[:, None]
        return np.asarray(np.any((along <= limit) & self._parts[:, None], axis=3))

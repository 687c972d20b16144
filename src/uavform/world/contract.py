"""The contract of a world: the obstacles a batch of formations flies among.

Contract: a :class:`World` answers geometric queries for ``B`` scenarios at once (batch axis
first) about ``M`` obstacle slots per member (``mask`` ``(B, M)`` marks the real ones; a
padding slot is never near, never valid and never in contact). Every query takes the time
``t`` ``(B,)`` s, so that moving obstacles answer with their position at ``t``. SI units.

The controllers see obstacles only through these queries (docs/model.md, "World"):

- :meth:`World.surface`: signed distance from points to each obstacle's surface (m, negative
  inside) and the outward unit normal there — what an artificial potential field needs;
- :meth:`World.clearance`: the smallest signed distance over the real obstacles, per point;
- :meth:`World.detection`: which obstacles are *valid* for the restricted-space flag in the
  leader's detection window on the left of the route, and which on the right;
- :meth:`World.route_detection`: the same along a curved route (a default is given);
- :meth:`World.behind`: whether points have not yet passed each obstacle's far side along a
  direction (formation-aware detection holds the flag until the formation is through).

A new obstacle shape implements these four methods; nothing in the controllers changes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from uavform.model.routes import Course

__all__ = ["Frame", "World"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

#: The leader frame of every member, ``(d_f, d_r, d_u)``, each ``(B, 3)``: forward, left, up.
Frame = tuple[Array, Array, Array]


class World(ABC):
    """Obstacles of ``B`` scenarios, ``M`` slots each (see the module docstring)."""

    @property
    @abstractmethod
    def mask(self) -> Mask:
        """``(B, M)`` bool: which obstacle slots hold a real obstacle."""

    @property
    def slots(self) -> int:
        """``M``, the number of obstacle slots per member."""
        return int(self.mask.shape[1])

    @abstractmethod
    def surface(self, points: Array, t: Array, fallback: Array) -> tuple[Array, Array]:
        """Signed surface distance and outward unit normal of every obstacle.

        ``points`` m ``(B, N, 3)``; ``t`` s ``(B,)``; ``fallback`` ``(B, 3)``: the unit
        normal to use where a point's normal is undefined (at a sphere's centre, say).
        Returns ``distance`` m ``(B, N, M)`` (negative inside) and ``normal`` ``(B, N, M, 3)``.
        Padding slots may hold any finite values: callers mask them with :attr:`mask`.
        """

    @abstractmethod
    def clearance(self, points: Array, t: Array) -> Array:
        """The smallest signed surface distance over the real obstacles, m, ``(B, N)``;
        ``+inf`` where a member has none. ``points`` m ``(B, N, 3)``; ``t`` s ``(B,)``."""

    @abstractmethod
    def detection(
        self, leader: Array, t: Array, frame: Frame, reach: Array, lateral: Array
    ) -> tuple[Mask, Mask]:
        """The obstacles *valid* for the restricted-space flag on each side of the route.

        ``leader`` m ``(B, 3)``; ``t`` s ``(B,)``; ``frame`` the leader frame; ``reach``
        (``R_det``) and ``lateral`` (``W_det``) m ``(B,)``. Returns ``left`` and ``right``
        ``(B, M)`` bool: valid and on the left (right) of the route (for spheres, eq. 4
        with ``q_j > 0``, ``q_j < 0``). An extended obstacle may be on both sides.
        """

    def route_detection(
        self, leader: Array, t: Array, course: Course, reach: Array, lateral: Array
    ) -> tuple[Mask, Mask]:
        """:meth:`detection` along the members' routes: ``R_det`` ahead *along the path* and
        ``W_det`` aside *from the path* (docs/model.md, "Routes"), for the members with
        ``course.routes.on``; the others as :meth:`detection`. ``course`` the leader's place
        on its route. The built-in worlds give the rule exactly; this default looks straight
        ahead along the tangent at the leader (the rule on a straight leg, not before a
        turn). Returns ``left``, ``right`` ``(B, M)``."""
        return self.detection(leader, t, course.frame, reach, lateral)

    @abstractmethod
    def behind(self, points: Array, t: Array, direction: Array, margin: Array) -> Mask:
        """Whether each point has not yet passed each obstacle's far side plus ``margin``
        along ``direction``. ``points`` m ``(B, N, 3)``; ``t`` s ``(B,)``; ``direction``
        unit ``(B, 3)``; ``margin`` m ``(B,)``. Returns ``(B, N, M)`` bool."""

"""A route through waypoints as an arc-length-parametrised path: straight legs joined by
circular arcs of a given turn radius.

Contract: :class:`RoutePath` is built once from waypoints ``(K, 3)`` m and a turn radius m;
it is a sequence of *pieces* — lines and arcs — each with its arc-length start ``σ₀``, so
that :meth:`RoutePath.position` and :meth:`RoutePath.tangent` of an arc length ``σ`` (m) are
closed forms. At every inner waypoint the two legs are joined by the arc of radius ``r`` in
their plane that is tangent to both (it starts and ends ``r tan(θ/2)`` from the waypoint,
``θ`` the turning angle); collinear legs need none. Past the last waypoint the path goes on
straight along the last leg. The leader frame is level: ``d_f`` is the horizontal direction
of the tangent, ``d_u`` vertical, ``d_r = d_u × d_f``. Pure numpy, SI units, no state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from uavform.model.routes import Routes

__all__ = ["RouteError", "RoutePath"]

Array = NDArray[np.float64]

#: Legs shorter than this, or turns sharper than ``π − this`` rad, are refused (m, rad).
_TINY = 1e-9


class RouteError(ValueError):
    """Waypoints and turn radius that do not make a route: ``field`` names the value."""

    def __init__(self, field: str, rule: str) -> None:
        super().__init__(f"{field}: {rule}")
        self.field, self.rule = field, rule


@dataclass(frozen=True)
class RoutePath:
    """Pieces of a route, ``P`` of them, in order: ``start`` σ₀ m ``(P,)``; ``origin`` m
    ``(P, 3)`` (a line's first point, an arc's centre); ``axis`` ``(P, 3)`` (a line's unit
    direction; an arc's unit vector from its centre to its first point); ``across`` ``(P, 3)``
    (an arc's unit tangent at its first point; zero for a line); ``radius`` m ``(P,)`` (0 for
    a line); ``length`` m, the arc length up to the last waypoint."""

    start: Array
    origin: Array
    axis: Array
    across: Array
    radius: Array
    length: float

    @classmethod
    def through(cls, waypoints: Array, turn_radius: float) -> RoutePath:
        """The route through ``waypoints`` ``(K, 3)`` m (``K ≥ 2``, the first is the start)
        with corners rounded by ``turn_radius`` m (> 0). Raises :class:`RouteError` naming
        the waypoint or leg that cannot be flown (a repeated or vertical leg, a U-turn, arcs
        that do not fit on their legs)."""
        pts = np.asarray(waypoints, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise RouteError("route", "must have at least 2 waypoints [x, y, z]")
        legs = np.diff(pts, axis=0)
        lengths = np.linalg.norm(legs, axis=1)
        for i, (leg, n) in enumerate(zip(legs, lengths, strict=True)):
            if n < _TINY:
                raise RouteError(f"route.{i + 1}", f"must differ from waypoint {i}")
            if math.hypot(leg[0], leg[1]) < _TINY:
                raise RouteError(f"route.{i + 1}", f"leg {i}→{i + 1} must not be vertical")
        units = legs / lengths[:, None]
        cut = np.zeros(len(pts))  # how far before (and after) each waypoint its arc starts
        turns = np.zeros(len(pts))
        for i in range(1, len(pts) - 1):
            cos = float(np.clip(units[i - 1] @ units[i], -1.0, 1.0))
            theta = math.acos(cos)
            if theta > math.pi - 1e-6:
                raise RouteError(f"route.{i}", "must not turn back on the leg before it")
            turns[i] = theta
            cut[i] = turn_radius * math.tan(theta / 2)
        for i, n in enumerate(lengths):
            if cut[i] + cut[i + 1] > n * (1 + 1e-12):
                raise RouteError(
                    f"route.{i + 1}",
                    f"leg {i}→{i + 1} ({n:g} m) is too short for its turns of radius "
                    f"{turn_radius:g} m (they need {cut[i] + cut[i + 1]:.4g} m)",
                )
        return cls._assemble(pts, units, lengths, cut, turns, turn_radius)

    @classmethod
    def _assemble(
        cls, pts: Array, units: Array, lengths: Array, cut: Array, turns: Array, r: float
    ) -> RoutePath:
        """The pieces: each leg's straight part, then the arc at its end waypoint."""
        start, origin, axis, across, radius = [], [], [], [], []
        sigma = 0.0
        for i in range(len(units)):
            a = pts[i] + cut[i] * units[i]
            straight = lengths[i] - cut[i] - cut[i + 1]
            if straight < 1e-12 * lengths[i]:  # the arcs meet: no line between them (rounding)
                straight = 0.0
            start.append(sigma)
            origin.append(a)
            axis.append(units[i])
            across.append(np.zeros(3))
            radius.append(0.0)
            sigma += straight
            if i + 1 < len(units) and turns[i + 1] > 0.0:
                u0, u1 = units[i], units[i + 1]
                first = pts[i + 1] - cut[i + 1] * u0
                inward = u1 - (u1 @ u0) * u0  # towards the centre, in the legs' plane
                inward /= np.linalg.norm(inward)
                centre = first + r * inward
                start.append(sigma)
                origin.append(centre)
                axis.append(-inward)
                across.append(u0)
                radius.append(r)
                sigma += r * turns[i + 1]
        return cls(
            np.array(start), np.array(origin), np.array(axis), np.array(across),
            np.array(radius), sigma,
        )  # fmt: skip

    @cached_property
    def batch(self) -> Routes:
        """This route as a batch of one (where it is evaluated)."""
        return Routes.stack([self])

    def position(self, sigma: Array) -> Array:
        """The point at arc length ``sigma`` m ``(…)`` → m ``(…, 3)``; beyond the last
        waypoint, straight on along the last leg (before the start: back along the first)."""
        return np.asarray(self.batch.position(np.asarray(sigma, dtype=np.float64)[None])[0])

    def tangent(self, sigma: Array) -> Array:
        """The unit tangent at arc length ``sigma`` m ``(…)`` → ``(…, 3)``."""
        return np.asarray(self.batch.tangent(np.asarray(sigma, dtype=np.float64)[None])[0])

    def frame(self, sigma: Array) -> tuple[Array, Array, Array]:
        """The level leader frame ``(d_f, d_r, d_u)`` at arc length ``sigma`` m ``(…)``, each
        ``(…, 3)``: ``d_f`` the tangent's horizontal direction, ``d_u = (0, 0, 1)``,
        ``d_r = d_u × d_f`` (to the left)."""
        d_f, d_r, d_u = self.batch.frame(np.asarray(sigma, dtype=np.float64)[None])
        return d_f[0], d_r[0], d_u[0]

    def turn_rate(self, sigma: Array) -> Array:
        """``dψ/dσ`` 1/m ``(…)``: the heading's turn per metre, positive to the left (``±1/r``
        on a level arc, 0 on a line)."""
        return np.asarray(self.batch.turn_rate(np.asarray(sigma, dtype=np.float64)[None])[0])

    def curvature(self, sigma: Array) -> Array:
        """``1/r`` on an arc, 0 on a line, 1/m ``(…)``."""
        sigma = np.asarray(sigma, dtype=np.float64)
        k, _ = self.batch._piece(sigma.reshape(1, -1))
        r = self.radius[k[0]].reshape(sigma.shape)
        return np.asarray(np.where(r > 0.0, 1.0 / np.where(r > 0.0, r, 1.0), 0.0))

    def project(self, points: Array) -> tuple[Array, Array]:
        """The nearest point of the path to each of ``points`` m ``(…, 3)``, in the
        horizontal plane: its arc length ``σ`` m and the signed offset ``q`` m from the path
        there (positive to the left), ``(…)`` each (see :meth:`Routes.project`)."""
        pts = np.asarray(points, dtype=np.float64)
        sigma, q = self.batch.project(pts.reshape(1, -1, 3))
        return sigma.reshape(pts.shape[:-1]), q.reshape(pts.shape[:-1])

"""An independent reference for level routes in tests: the rounded polyline through waypoints,
from the closed forms of docs/scenario.md "[leader]" (each inner waypoint's corner replaced
by the arc of radius ``r`` tangent to both legs, starting ``r tan(θ/2)`` before it), written
here from the waypoints alone — it does not use :mod:`uavform.model.route`.

Horizontal geometry only (m); every function takes ``(x, y)`` points ``(N, 2)``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Line:
    a: Array  # (2,) m
    b: Array  # (2,) m


@dataclass(frozen=True)
class Arc:
    centre: Array  # (2,) m
    radius: float  # m
    start: float  # rad, angle of the first point about the centre
    sweep: float  # rad, signed (+ counter-clockwise: a left turn)


def headings(waypoints: Array) -> Array:
    """Each leg's horizontal heading, rad ``(K − 1,)``."""
    d = np.diff(np.asarray(waypoints, dtype=np.float64)[:, :2], axis=0)
    return np.arctan2(d[:, 1], d[:, 0])


def turns(waypoints: Array) -> Array:
    """Signed horizontal turn at each inner waypoint, rad ``(K − 2,)`` (+ left), in (−π, π)."""
    h = headings(waypoints)
    return np.asarray((np.diff(h) + math.pi) % (2 * math.pi) - math.pi)


def pieces(waypoints: Array, radius: float, beyond: float = 0.0) -> list[Line | Arc]:
    """The level path through ``waypoints`` ``(K, ≥2)`` m with corners of ``radius`` m, as
    lines and arcs in order; the last line goes on ``beyond`` m past the last waypoint."""
    w = np.asarray(waypoints, dtype=np.float64)[:, :2]
    units = [(b - a) / np.linalg.norm(b - a) for a, b in itertools.pairwise(w)]
    out: list[Line | Arc] = []
    here = w[0]
    for i, theta in enumerate(turns(w), start=1):
        u0, u1 = units[i - 1], units[i]
        cut = radius * math.tan(abs(theta) / 2)
        first, last = w[i] - cut * u0, w[i] + cut * u1
        out.append(Line(here, first))
        side = math.copysign(1.0, theta)
        normal = side * np.array([-u0[1], u0[0]])  # towards the centre
        centre = first + radius * normal
        start = math.atan2(*(first - centre)[::-1])
        out.append(Arc(centre, radius, start, theta))
        here = last
    out.append(Line(here, w[-1] + beyond * units[-1]))
    return out


def length(parts: list[Line | Arc]) -> float:
    """Arc length of ``parts``, m."""
    return sum(
        float(np.linalg.norm(p.b - p.a)) if isinstance(p, Line) else p.radius * abs(p.sweep)
        for p in parts
    )


def distance(points: Array, parts: list[Line | Arc]) -> Array:
    """Least horizontal distance m ``(N,)`` from ``points`` ``(N, 2)`` to the path ``parts``."""
    return nearest(points, parts)[0]


def nearest(points: Array, parts: list[Line | Arc]) -> tuple[Array, Array]:
    """For ``points`` ``(N, 2)``: the least horizontal distance m to the path ``parts`` and
    the arc length m along the path of the nearest point, ``(N,)`` each."""
    p = np.asarray(points, dtype=np.float64)[:, :2]
    best = np.full(len(p), np.inf)
    where = np.zeros(len(p))
    before = 0.0
    for part in parts:
        if isinstance(part, Line):
            ab = part.b - part.a
            n2 = float(ab @ ab)
            t = np.clip((p - part.a) @ ab / n2, 0.0, 1.0) if n2 > 0 else np.zeros(len(p))
            d = np.linalg.norm(p - (part.a + t[:, None] * ab), axis=1)
            sigma = before + t * math.sqrt(n2)
            before += math.sqrt(n2)
        else:
            rel = p - part.centre
            angle = np.arctan2(rel[:, 1], rel[:, 0])
            into = ((angle - part.start) * math.copysign(1.0, part.sweep)) % (2 * math.pi)
            on = into <= abs(part.sweep)
            ends = [
                part.centre + part.radius * np.array([math.cos(a), math.sin(a)])
                for a in (part.start, part.start + part.sweep)
            ]
            gaps = [np.linalg.norm(p - e, axis=1) for e in ends]
            d = np.where(on, np.abs(np.linalg.norm(rel, axis=1) - part.radius), np.minimum(*gaps))
            span = part.radius * abs(part.sweep)
            at_end = np.where(gaps[0] <= gaps[1], 0.0, span)
            sigma = before + np.where(on, part.radius * into, at_end)
            before += span
        closer = d < best
        best, where = np.where(closer, d, best), np.where(closer, sigma, where)
    return best, where

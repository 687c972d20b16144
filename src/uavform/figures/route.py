"""The leader's route as the outputs draw it: its path as a polyline, and its waypoints.

Contract: :func:`route_polyline` samples the scenario's route path (docs/model.md, "Routes")
from its start to :func:`route_end` — the last waypoint, or as far as the leader flew past it
on the straight run-out — and returns the vertices ``(n, 3)`` m; ``None`` for a scenario
without a route, so that callers draw nothing then. Every vertex lies on the path: straight
pieces by their ends (or every ``step`` m), arcs every :data:`ARC_STEP` rad at most.
:func:`draw_route` draws the polyline and the waypoints into a 2-D (x–y) or 3-D Axes and
returns its artists. The same polyline feeds the replay page (:mod:`uavform.replay.data`).
matplotlib is imported by :func:`draw_route` only. SI units.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from uavform.config.scenario import Scenario
    from uavform.model.route import RoutePath

__all__ = [
    "ARC_STEP",
    "ROUTE_COLOR",
    "ROUTE_LABEL",
    "WAYPOINT_LABEL",
    "draw_route",
    "flown_length",
    "legend_items",
    "route_end",
    "route_polyline",
    "waypoints",
]

Array = NDArray[np.float64]

#: Largest turn between two vertices on an arc, rad (2°: the chord strays at most
#: ``r (1 − cos 1°) ≈ 1.5·10⁻⁴ r`` from the arc, 9 mm on a 60 m turn).
ARC_STEP = math.radians(2.0)
#: Colour of the route and its waypoints in every figure and the replay page.
ROUTE_COLOR = "#b8860b"
#: Legend texts.
ROUTE_LABEL = "route"
WAYPOINT_LABEL = "route waypoint"
# Above the flight paths (zorder 3), which hide it where the leader flies; dashed, so they show.
_LINE: dict[str, Any] = {"color": ROUTE_COLOR, "ls": (0, (4, 3))}
_MARKS: dict[str, Any] = {"color": ROUTE_COLOR, "ls": "none", "marker": "D", "ms": 5,
                          "mfc": "white", "mec": ROUTE_COLOR, "mew": 1.2}  # fmt: skip


def flown_length(leader_position: Array) -> float:
    """How far the leader flew, m: the summed distance between its recorded positions
    ``(K+1, 3)`` m. On a route the leader stays on its path, so this is its arc length
    flown, short on the arcs by ``Δσ³ / (24 r²)`` per recorded step ``Δσ`` (measured: 0.12 mm
    in all for 25 m/s recorded every 0.01 s through a 30 m quarter turn). Unlike projecting the
    last position onto the path, it cannot mistake one lap of a closed route for another."""
    lp = np.asarray(leader_position, dtype=np.float64)
    if len(lp) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(lp, axis=0), axis=1).sum())


def route_end(path: RoutePath, leader_position: Array) -> float:
    """The arc length m up to which the route is drawn: its last waypoint
    (``path.length``), or, when the leader ``(K+1, 3)`` m flew on past it along the last
    leg, as far as it flew (:func:`flown_length`)."""
    return max(float(path.length), flown_length(leader_position))


def _sigmas(path: RoutePath, end: float, step: float | None) -> Array:
    """Arc lengths m ``(n,)`` from 0 to ``end``, increasing: each piece's start, the arcs'
    inner points every :data:`ARC_STEP` rad, straight stretches every ``step`` m (when given),
    and ``end``."""
    starts = np.append(np.asarray(path.start, dtype=np.float64), np.inf)
    out = []
    for p, r in enumerate(np.asarray(path.radius, dtype=np.float64)):
        a, b = float(starts[p]), min(float(starts[p + 1]), end)
        if a >= end:
            break
        if r > 0.0:
            n = max(1, math.ceil((b - a) / r / ARC_STEP - 1e-9))
        elif step is not None:
            n = max(1, math.ceil((b - a) / step - 1e-9))
        else:
            n = 1
        out.append(np.linspace(a, b, n + 1)[:-1])
    out.append(np.array([end]))
    return np.concatenate(out)


def route_polyline(
    scenario: Scenario, leader_position: Array, *, step: float | None = None
) -> Array | None:
    """The route of ``scenario`` as vertices ``(n, 3)`` m on its path, from the first
    waypoint to :func:`route_end` (the leader's recorded positions ``(K+1, 3)`` m tell how
    far it flew); ``None`` without a route. ``step`` m: the longest straight stretch between
    two vertices (``None``: a straight piece by its two ends)."""
    path = scenario.leader.path
    if path is None:
        return None
    sigma = _sigmas(path, route_end(path, leader_position), step)
    return np.asarray(path.position(sigma), dtype=np.float64)


def waypoints(scenario: Scenario) -> Array | None:
    """The route's waypoints ``(K, 3)`` m, the first the start; ``None`` without a route."""
    route = scenario.leader.route
    return None if route is None else np.array(route, dtype=np.float64)


def draw_route(
    ax: Any,
    scenario: Scenario,
    leader_position: Array,
    *,
    dims: int = 2,
    lw: float = 1.3,
    label: bool = True,
    step: float | None = None,
) -> list[Any]:
    """The route of ``scenario`` on ``ax`` — x–y when ``dims = 2``, a 3-D Axes when ``3`` —
    as a thin dashed line (``lw`` points) over the flight paths (the leader's and the front
    UAV's lie on it) and hollow diamonds at the waypoints; legend entries when ``label``.
    ``leader_position`` ``(K+1, 3)`` m: the leader's recorded positions, and ``step`` m the
    longest straight stretch between vertices (see :func:`route_polyline`). Returns the
    artists made: the line and the markers, or nothing without a route."""
    line = route_polyline(scenario, leader_position, step=step)
    points = waypoints(scenario)
    if line is None or points is None:
        return []
    names = (ROUTE_LABEL, WAYPOINT_LABEL) if label else (None, None)
    xyz = slice(0, 3 if dims == 3 else 2)
    out = ax.plot(*line[:, xyz].T, lw=lw, label=names[0], zorder=3.5, **_LINE)
    out += ax.plot(*points[:, xyz].T, label=names[1], zorder=4, **_MARKS)
    return list(out)


def legend_items() -> list[tuple[str, dict[str, Any]]]:
    """The route's legend entries as ``(label, style)`` pairs, for
    :func:`uavform.figures.style.proxy_handles`."""
    return [(ROUTE_LABEL, {**_LINE, "lw": 1.3}), (WAYPOINT_LABEL, dict(_MARKS))]

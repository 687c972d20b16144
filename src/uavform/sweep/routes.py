"""The ``[route]`` table of a sweep file: random routes for the virtual leader (docs/sweeps.md,
"Random routes (`[route]`)").

Contract: :class:`RouteField` is the frozen, validated table; :func:`draw_route` draws one
route for one scenario from an explicit :class:`numpy.random.Generator`: waypoints ``(K, 3)``
m from ``leader.start``, the first leg along ``leader.heading``, then ``turns`` turns, each by
a horizontal angle drawn from ``angle`` (degrees) to a side, each leg's horizontal length
drawn from ``segment`` (m) and its height change from ``climb`` (m). The number of turns and
the turn radius are drawn once per route; a route whose legs cannot hold the arcs of its
turns (docs/scenario.md, "[leader]") is drawn again, up to
:data:`~uavform.sweep.placing.MAX_TRIES` times, after which
:class:`~uavform.sweep.placing.GeneratorError` says what to change.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from uavform.config.scenario import Scenario
from uavform.model.route import RouteError, RoutePath
from uavform.sweep.fields import CountRange, PositiveRange, Range
from uavform.sweep.placing import MAX_TRIES, GeneratorError

__all__ = ["DrawnRoute", "RouteField", "draw_route"]

Array = NDArray[np.float64]

_CONFIG = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)


def _turn_angles(pair: tuple[float, float]) -> tuple[float, float]:
    if not 0.0 < pair[0] <= pair[1] < 180.0:
        raise ValueError(f"must be [min, max] with 0 < min <= max < 180 degrees (got {list(pair)})")
    return pair


#: ``[min, max]`` of a turn's angle, degrees: a turn turns (``> 0``) and never back (``< 180``).
TurnAngles = Annotated[tuple[float, float], AfterValidator(_turn_angles)]


class RouteField(BaseModel):
    """The ``[route]`` table: ``turns`` turns of the horizontal heading, each by ``angle``
    degrees to ``side``, joined by legs ``segment`` m long (horizontally) that climb by
    ``climb`` m each, the corners rounded by ``turn_radius`` m (``None``: the run's
    ``leader.turn_radius``)."""

    model_config = _CONFIG

    turns: CountRange = Field((2, 4), description="turns of the route, [min, max]")
    angle: TurnAngles = Field((30.0, 90.0), description="each turn's horizontal angle, degrees")
    side: Literal["both", "left", "right", "alternate"] = Field(
        "both", description="turn side: drawn per turn, always one, or alternating"
    )
    segment: PositiveRange = Field((150.0, 300.0), description="each leg's horizontal length, m")
    turn_radius: PositiveRange | None = Field(
        None, description="corner radius, m, drawn per route (None: the run's)"
    )
    climb: Range = Field((0.0, 0.0), description="each leg's height change, m")

    @model_validator(mode="before")
    @classmethod
    def _lists_to_tuples(cls, data: Any) -> Any:
        # TOML arrays arrive as lists; strict mode only takes tuples for fixed-length fields.
        if not isinstance(data, dict):
            return data
        return {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}

    @model_validator(mode="after")
    def _legs_can_hold_turns(self) -> RouteField:
        """Refuse a level route whose longest leg is too short for its gentlest turns."""
        if self.turn_radius is None or self.turns[1] == 0 or self.climb != (0.0, 0.0):
            return self
        ends = 1 if self.turns[1] == 1 else 2  # an inner leg has a turn at both ends
        need = ends * self.turn_radius[0] * math.tan(math.radians(self.angle[0]) / 2)
        if need > self.segment[1]:
            raise ValueError(
                f"segment: max {self.segment[1]:g} m is too short for turns of {self.angle[0]:g}° "
                f"and radius {self.turn_radius[0]:g} m (a leg needs {need:.4g} m for the arcs at "
                "its ends): lengthen segment, or lower angle or turn_radius"
            )
        return self


class DrawnRoute(BaseModel):
    """One drawn route: ``waypoints`` m (``[x, y, z]`` each, the first the start), the
    ``turn_radius`` m and its arc length ``length`` m to the last waypoint."""

    model_config = ConfigDict(frozen=True)

    waypoints: list[list[float]]
    turn_radius: float
    length: float

    @property
    def turns(self) -> int:
        """The number of turns (inner waypoints)."""
        return len(self.waypoints) - 2


def _sides(field: RouteField, n: int, rng: np.random.Generator) -> list[float]:
    """``+1`` (left) or ``−1`` (right) for each of ``n`` turns."""
    if field.side == "left":
        return [1.0] * n
    if field.side == "right":
        return [-1.0] * n
    if field.side == "alternate":
        first = 1.0 if rng.integers(2) else -1.0
        return [first * (-1.0) ** k for k in range(n)]
    return [1.0 if rng.integers(2) else -1.0 for _ in range(n)]


def _waypoints(
    start: Array, heading: float, turns: list[float], legs: list[float], climbs: list[float]
) -> Array:
    """Waypoints m ``(len(legs) + 1, 3)`` from ``start`` m ``(3,)``: leg ``i`` of horizontal
    length ``legs[i]`` m and height change ``climbs[i]`` m at heading ``heading`` rad plus the
    signed turns ``turns[:i]`` rad."""
    points = [start]
    psi = heading
    for i, (length, dz) in enumerate(zip(legs, climbs, strict=True)):
        if i > 0:
            psi += turns[i - 1]
        step = np.array([length * math.cos(psi), length * math.sin(psi), dz])
        points.append(points[-1] + step)
    return np.array(points)


def draw_route(field: RouteField, scenario: Scenario, rng: np.random.Generator) -> DrawnRoute:
    """One random route of ``field`` from ``scenario``'s ``leader.start`` along its
    ``leader.heading``.

    Draws, in order: the turn radius (when ``field`` gives one) and the number of turns ``n``
    once; then per try each turn's side (with ``side = "both"``, or the first one with
    ``"alternate"``) and angle, then each of the ``n + 1`` legs' length and climb. Raises
    :class:`GeneratorError` when ``MAX_TRIES`` tries give no route whose legs hold its arcs.
    """
    radius = (
        float(rng.uniform(*field.turn_radius))
        if field.turn_radius is not None
        else scenario.leader.turn_radius
    )
    n = int(rng.integers(field.turns[0], field.turns[1] + 1))
    start = np.asarray(scenario.leader.start, dtype=np.float64)
    hx, hy, _ = scenario.leader.heading
    heading = math.atan2(hy, hx)
    for _ in range(MAX_TRIES):
        sides = _sides(field, n, rng)
        turns = [s * math.radians(float(rng.uniform(*field.angle))) for s in sides]
        legs, climbs = [], []
        for _leg in range(n + 1):
            legs.append(float(rng.uniform(*field.segment)))
            climbs.append(float(rng.uniform(*field.climb)))
        points = _waypoints(start, heading, turns, legs, climbs)
        try:
            path = RoutePath.through(points, radius)
        except RouteError:
            continue
        return DrawnRoute(
            waypoints=[[float(c) for c in p] for p in points],
            turn_radius=radius,
            length=path.length,
        )
    raise GeneratorError(
        f"cannot draw a route of {n} turns of radius {radius:g} m in {MAX_TRIES} tries: its "
        f"legs ({field.segment[0]:g}-{field.segment[1]:g} m) are too short for the arcs of "
        f"its turns (a turn by θ takes r·tan(θ/2) of each leg): lengthen segment, or lower "
        "angle or turn_radius"
    )

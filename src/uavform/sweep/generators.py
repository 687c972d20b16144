"""Random obstacle fields for sweeps: ``forest``, ``corridor`` and ``gap``.

Contract: an obstacle field is a frozen, validated model (the ``[obstacles]`` table of a sweep
file, told apart by its ``generator`` key). :func:`generate_obstacles` draws one layout for one
scenario from an explicit :class:`numpy.random.Generator`; positions are drawn in the leader
frame ``(forward, left, up)`` relative to ``leader.start`` and mapped to the world with the
scenario's heading. No sphere is ever placed with its surface closer than ``margin`` (m) to a
UAV's start; a layout that cannot be drawn so raises :class:`GeneratorError`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

from uavform.config.obstacles import Obstacle, SphereObstacle
from uavform.config.scenario import Scenario

__all__ = [
    "Corridor",
    "Forest",
    "Gap",
    "GeneratorError",
    "ObstacleField",
    "generate_obstacles",
]

Array = NDArray[np.float64]

#: Draws tried for one sphere (forest) or one whole structure (corridor, gap) before giving up.
MAX_TRIES = 1000

_CONFIG = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)


class GeneratorError(ValueError):
    """An obstacle layout that cannot be drawn under the field's rules."""


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def _ordered(pair: tuple[float, float], what: str) -> tuple[float, float]:
    if pair[0] > pair[1]:
        raise ValueError(f"must be [{what}] with min <= max (got {list(pair)})")
    return pair


class _Field(BaseModel):
    """Keys shared by every generator (ranges are ``[min, max]``, drawn uniformly)."""

    model_config = _CONFIG

    count: tuple[int, int] = Field((5, 15), description="number drawn from [min, max]")
    radius: tuple[float, float] = Field((3.0, 8.0), description="sphere radius range, m")
    region: tuple[tuple[float, float], tuple[float, float]] = Field(
        ((80.0, -60.0), (600.0, 60.0)),
        description="[[forward_min, left_min], [forward_max, left_max]], m, leader frame",
    )
    up: tuple[float, float] = Field((0.0, 0.0), description="centre height above start, m")
    margin: float = Field(5.0, ge=0, description="least surface distance to a UAV start, m")
    keep_base: bool = Field(False, description="add to the base obstacles instead of replacing")

    @field_validator("count", "radius", "region", "up", mode="before")
    @classmethod
    def _lists_to_tuples(cls, value: Any) -> Any:
        return _tuples(value)

    @field_validator("count")
    @classmethod
    def _count(cls, count: tuple[int, int]) -> tuple[int, int]:
        if count[0] < 0:
            raise ValueError(f"must be >= 0 (got {list(count)})")
        return _ordered(count, "min, max")  # type: ignore[return-value]

    @field_validator("radius")
    @classmethod
    def _radius(cls, radius: tuple[float, float]) -> tuple[float, float]:
        if radius[0] <= 0:
            raise ValueError(f"must be > 0 (got {list(radius)})")
        return _ordered(radius, "min, max")

    @field_validator("up")
    @classmethod
    def _up(cls, up: tuple[float, float]) -> tuple[float, float]:
        return _ordered(up, "min, max")

    @field_validator("region")
    @classmethod
    def _region(
        cls, region: tuple[tuple[float, float], tuple[float, float]]
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        (f0, l0), (f1, l1) = region
        if f0 > f1 or l0 > l1:
            raise ValueError(
                "must be [[forward_min, left_min], [forward_max, left_max]] with min <= max "
                f"(got {[list(p) for p in region]})"
            )
        return region


class Forest(_Field):
    """``count`` spheres, centres uniform in ``region``; ``min_gap`` (m) keeps them apart."""

    generator: Literal["forest"]
    min_gap: float | None = Field(None, ge=0, description="least surface gap, m (None: any)")


class _Walled(_Field):
    generator: str
    width: tuple[float, float] = Field((15.0, 30.0), description="free width, m")

    @field_validator("width", mode="before")
    @classmethod
    def _width_tuple(cls, value: Any) -> Any:
        return _tuples(value)

    @field_validator("width")
    @classmethod
    def _width(cls, width: tuple[float, float]) -> tuple[float, float]:
        if width[0] <= 0:
            raise ValueError(f"must be > 0 (got {list(width)})")
        return _ordered(width, "min, max")


class Corridor(_Walled):
    """Two walls of ``count`` spheres in all (half each side) along the forward span of
    ``region``, ``width`` apart surface to surface, about a centre line drawn from its
    lateral span."""

    generator: Literal["corridor"]
    count: tuple[int, int] = Field((10, 20), description="spheres in both walls")


class Gap(_Walled):
    """``count`` gates, each two spheres whose surfaces leave a gap of ``width`` around a
    lateral position drawn from ``region``: the paper's narrow passage, generalised."""

    generator: Literal["gap"]
    count: tuple[int, int] = Field((1, 1), description="gates, spread along the route")


#: The ``[obstacles]`` table of a sweep file, told apart by ``generator``.
ObstacleField = Annotated[Forest | Corridor | Gap, Field(discriminator="generator")]


class _Placer:
    """Leader-frame → world mapping and the start-clearance test of one scenario."""

    def __init__(self, field: _Field, scenario: Scenario) -> None:
        d_f, d_r, d_u = (np.asarray(v) for v in scenario.leader_frame())
        self.frame = np.stack((d_f, d_r, d_u))
        self.start = np.asarray(scenario.leader.start, dtype=np.float64)
        self.starts = np.asarray(scenario.start_positions(), dtype=np.float64)
        self.margin = field.margin

    def world(self, forward: float, left: float, up: float) -> Array:
        return np.asarray(self.start + np.array([forward, left, up]) @ self.frame)

    def clear(self, center: Array, radius: float) -> bool:
        surface = np.linalg.norm(self.starts - center, axis=1) - radius
        return bool(surface.min() >= self.margin)


def _count(field: _Field, rng: np.random.Generator) -> int:
    lo, hi = field.count
    return int(rng.integers(lo, hi + 1))


def _forest(field: Forest, place: _Placer, rng: np.random.Generator) -> list[tuple[Array, float]]:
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
    field: _Walled,
    place: _Placer,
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


def _corridor(
    field: Corridor, place: _Placer, rng: np.random.Generator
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


def _gap(field: Gap, place: _Placer, rng: np.random.Generator) -> list[tuple[Array, float]]:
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


def generate_obstacles(
    field: Forest | Corridor | Gap, scenario: Scenario, rng: np.random.Generator
) -> list[Obstacle]:
    """One random layout of ``field`` for ``scenario`` (its start, heading and offsets).

    Returns the spheres (centre m, radius m) in drawing order. Raises :class:`GeneratorError`
    when ``MAX_TRIES`` draws cannot satisfy the field's rules.
    """
    place = _Placer(field, scenario)
    if isinstance(field, Forest):
        spheres = _forest(field, place, rng)
    elif isinstance(field, Corridor):
        spheres = _corridor(field, place, rng)
    else:
        spheres = _gap(field, place, rng)
    return [
        SphereObstacle(center=(float(c[0]), float(c[1]), float(c[2])), radius=r) for c, r in spheres
    ]

"""What counts as a successful run, and the Wilson interval of a success rate.

Contract: :func:`judge` reads a run's metrics (docs/outputs.md) and the bounds of its scenario and
returns one boolean per criterion of :data:`CRITERIA`; the progress bar and ``sweep-report``
use the same function, so they never disagree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from uavform.config.scenario import Scenario

__all__ = ["CRITERIA", "SPEED_RTOL", "Bounds", "bounds_of", "judge", "wilson"]

#: Criterion key → what it means, in report order; ``all`` is every other one together.
CRITERIA: dict[str, str] = {
    "no_contact": "no obstacle contact (clearance > 0 at every sample)",
    "separation": "minimum inter-UAV distance above d_col",
    "speed": "every speed inside [v_min, v_max]",
    "all": "all three together",
}

#: Relative tolerance on the speed bounds (the clamp lands on them up to rounding).
SPEED_RTOL = 1e-9

#: ``(d_col m, v_min m/s, v_max m/s)`` of a scenario.
Bounds = tuple[float, float, float]


def bounds_of(scenario: Scenario) -> Bounds:
    """The bounds the criteria compare with: ``d_col`` (m), ``v_min``, ``v_max`` (m/s)."""
    c = scenario.control
    return c.d_col, c.speed_min, c.speed_max


def judge(metrics: Mapping[str, Any], bounds: Bounds) -> dict[str, bool]:
    """Each criterion of :data:`CRITERIA` for one run.

    ``min_separation`` is ``None`` for a single UAV (no pairs: the criterion holds);
    ``obstacle_contacts`` counts UAV-samples with clearance ≤ 0.
    """
    d_col, v_min, v_max = bounds
    sep = metrics.get("min_separation")
    out = {
        "no_contact": int(metrics["obstacle_contacts"]) == 0,
        "separation": sep is None or float(sep) > d_col,
        "speed": float(metrics["speed_min"]) >= v_min * (1 - SPEED_RTOL)
        and float(metrics["speed_max"]) <= v_max * (1 + SPEED_RTOL),
    }
    out["all"] = all(out.values())
    return out


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (default 95 %); ``(0, 1)`` for n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact where rounding would not be
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi

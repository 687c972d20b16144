"""The measures of a vehicle with an attitude: how far it tilted and how hard it pushed.

Contract: :func:`vehicle_metrics` reads a run's recorded attitude and thrust (every sample
``k = 0 … K``) and gives :data:`VEHICLE_METRICS` (docs/outputs.md); a point-mass run has none
(absent from ``metrics.json``). Nothing here simulates.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["SATURATED", "VEHICLE_METRICS", "vehicle_metrics"]

Array = NDArray[np.float64]

#: The keys a run of a vehicle with an attitude adds to ``metrics.json``, with name and unit.
VEHICLE_METRICS: dict[str, tuple[str, str]] = {
    "max_tilt": ("Largest tilt of any UAV from the vertical", "deg"),
    "max_thrust": ("Largest collective thrust per unit mass", "m/s²"),
    "thrust_saturated_fraction": ("Share of UAV-samples at full thrust", "fraction"),
}

#: A UAV-sample counts as at full thrust from this share of ``thrust_max`` on.
SATURATED = 0.999


def vehicle_metrics(tilt: Array, thrust: Array, thrust_max: float) -> dict[str, float]:
    """:data:`VEHICLE_METRICS` from the tilt rad and thrust m/s² ``(K+1, N)`` of every sample,
    against the airframe's ``thrust_max`` m/s² per unit mass."""
    return {
        "max_tilt": math.degrees(float(np.max(tilt))),
        "max_thrust": float(np.max(thrust)),
        "thrust_saturated_fraction": float(np.mean(thrust >= SATURATED * thrust_max)),
    }

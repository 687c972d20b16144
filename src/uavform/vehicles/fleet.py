"""The built-in vehicle of a batch: each member flies the model its ``[vehicle]`` names.

Contract: :func:`builtin_vehicle` gives the :class:`~uavform.vehicles.PointMass` (behind the
actuator lag when the batch is disturbed) when every member flies the point mass, so that
such a batch runs docs/model.md exactly; otherwise a :class:`Fleet`, which steps each model
on its own members and takes every member's state from its own model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.vehicle_batch import MULTIROTOR, POINT_MASS, THRUST_LIMITED
from uavform.vehicles.contract import Attitude, Vehicle, VehicleStep
from uavform.vehicles.point_mass import LaggedPointMass, PointMass
from uavform.vehicles.thrust_limited import ThrustLimited

__all__ = ["Fleet", "builtin_vehicle"]

Array = NDArray[np.float64]


def builtin_vehicle(params: BatchParams) -> Vehicle:
    """The vehicle the members of ``params`` name (see the module docstring)."""
    point = PointMass() if params.disturbances is None else LaggedPointMass()
    if params.vehicles is None:
        return point
    return Fleet(point)


@dataclass(frozen=True)
class FleetStep(VehicleStep):
    """A :class:`VehicleStep` with each model's own step (``None`` where no member flies it)."""

    parts: dict[int, VehicleStep] = None  # type: ignore[assignment]


class Fleet(Vehicle):
    """The point mass, the thrust-limited model and the multirotor, each on the members that
    fly it (``point``: the point mass to use, lagged or not)."""

    name = "fleet"

    def __init__(self, point: PointMass) -> None:
        self.models: dict[int, Vehicle] = {POINT_MASS: point}
        self.kind = np.zeros(0, dtype=np.int64)

    def reset(self, params: BatchParams) -> None:
        """One model per kind the members fly, each reset on the whole batch."""
        super().reset(params)
        V = params.vehicles
        if V is None:
            raise ValueError("a fleet needs a [vehicle] section")
        self.kind = V.kind
        models = {POINT_MASS: self.models[POINT_MASS]}
        if V.thrust_limited.any():
            models[THRUST_LIMITED] = ThrustLimited()
        if V.multirotor.any():
            from uavform.vehicles.multirotor import Multirotor  # needs RotorPy

            models[MULTIROTOR] = Multirotor()
        self.models = models
        for model in models.values():
            model.reset(params)

    def begin(self, p: Array, v: Array) -> None:
        """Every model starts from sample 0's state."""
        for model in self.models.values():
            model.begin(p, v)

    def _pick(self, arrays: dict[int, Array]) -> Array:
        """Each member's row from its own model's array (``(B, …)``)."""
        out = arrays[POINT_MASS].copy()
        for code, a in arrays.items():
            rows = self.kind == code
            out[rows] = a[rows]
        return out

    def step(self, p: Array, v: Array, u: Array, a_ext: Array | None, dt: Array) -> VehicleStep:
        """Each model's step; every member's state from its own."""
        parts = {code: m.step(p, v, u, a_ext, dt) for code, m in self.models.items()}
        return FleetStep(
            position=self._pick({c: s.position for c, s in parts.items()}),
            velocity=self._pick({c: s.velocity for c, s in parts.items()}),
            applied=self._pick({c: s.applied for c, s in parts.items()}),
            parts=parts,
        )

    def commit(self, step: VehicleStep) -> None:
        """Every model commits its own part of ``step``."""
        if not isinstance(step, FleetStep):
            raise TypeError("commit takes the step this vehicle made")
        for code, model in self.models.items():
            model.commit(step.parts[code])

    def attitude(self) -> Attitude:
        """Each member's attitude from its own model (``NaN`` for a point mass)."""
        B, N = self.params.batch, self.params.count
        angles, thrust = np.full((B, N, 3), np.nan), np.full((B, N), np.nan)
        for code, model in self.models.items():
            att = model.attitude()
            if att is None:
                continue
            rows = self.kind == code
            angles[rows], thrust[rows] = att.angles[rows], att.thrust[rows]
        return Attitude(angles=angles, thrust=thrust)

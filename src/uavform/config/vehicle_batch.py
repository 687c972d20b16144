"""The ``[vehicle]`` of a batch of scenarios as arrays, batch axis first.

Contract: :meth:`VehicleParams.from_scenarios` returns ``None`` when every member flies the
point mass (the batch runs docs/model.md exactly); otherwise one ``(B,)`` array per number of
:class:`~uavform.config.vehicle_options.ResolvedVehicle`, a point-mass member holding the
*off* values (no limit, no lag, no drag). Nothing here computes physics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.scenario import Scenario
from uavform.config.vehicle_options import VEHICLE_CODES, ResolvedVehicle
from uavform.model.airframe import Airframe

__all__ = ["VehicleParams"]

Array = NDArray[np.float64]

#: :attr:`VehicleParams.kind` codes.
POINT_MASS, THRUST_LIMITED, MULTIROTOR = (VEHICLE_CODES[k] for k in VEHICLE_CODES)


@dataclass(frozen=True)
class VehicleParams:
    """Per-member vehicle numbers (docs/vehicles.md), each ``(B,)``.

    ``kind``: 0 point mass, 1 thrust-limited, 2 multirotor (:data:`VEHICLE_CODES`);
    ``thrust_max`` m/s² per unit mass, ``tilt_max`` rad, ``tau_thrust`` and ``tau_attitude``
    s, ``drag_linear`` 1/s, ``drag_quadratic`` 1/m, ``accel_limit`` m/s² (a point-mass
    member: ``inf``, ``π/2``, 0, 0, 0, 0, ``inf``); ``substeps`` the multirotor's inner
    steps per sample; ``airframes`` each member's airframe (``None`` for a point mass);
    ``seed`` the members' ``simulation.seed`` (the multirotor's random streams).
    """

    kind: NDArray[np.int64]
    thrust_max: Array
    tilt_max: Array
    tau_thrust: Array
    tau_attitude: Array
    drag_linear: Array
    drag_quadratic: Array
    accel_limit: Array
    substeps: NDArray[np.int64]
    airframes: tuple[Airframe | None, ...]
    seed: NDArray[np.int64]

    @property
    def thrust_limited(self) -> NDArray[np.bool_]:
        """``(B,)`` the members flying the thrust-limited model."""
        out: NDArray[np.bool_] = self.kind == THRUST_LIMITED
        return out

    @property
    def multirotor(self) -> NDArray[np.bool_]:
        """``(B,)`` the members flying RotorPy multirotors."""
        out: NDArray[np.bool_] = self.kind == MULTIROTOR
        return out

    @classmethod
    def from_scenarios(
        cls, scenarios: Sequence[Scenario], always: bool = False
    ) -> VehicleParams | None:
        """Stack the members' ``[vehicle]`` sections (``None``: all point masses, unless
        ``always``)."""
        if not always and all(s.vehicle.point_mass for s in scenarios):
            return None
        resolved: list[ResolvedVehicle | None] = [
            None if s.vehicle.point_mass else s.vehicle.resolved(s.simulation.dt) for s in scenarios
        ]

        def col(name: str, off: float) -> Array:
            return np.array([off if r is None else getattr(r, name) for r in resolved])

        return cls(
            kind=np.array([VEHICLE_CODES[s.vehicle.model] for s in scenarios], dtype=np.int64),
            thrust_max=col("thrust_max", np.inf),
            tilt_max=col("tilt_max", np.pi / 2),
            tau_thrust=col("tau_thrust", 0.0),
            tau_attitude=col("tau_attitude", 0.0),
            drag_linear=col("drag_linear", 0.0),
            drag_quadratic=col("drag_quadratic", 0.0),
            accel_limit=col("accel_limit", np.inf),
            substeps=np.array([1 if r is None else r.substeps for r in resolved], dtype=np.int64),
            airframes=tuple(None if r is None else r.airframe for r in resolved),
            seed=np.array([s.simulation.seed for s in scenarios], dtype=np.int64),
        )

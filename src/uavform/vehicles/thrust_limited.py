"""The thrust-limited vehicle: bounded thrust and tilt, lagged thrust and attitude, drag.

Contract (docs/vehicles.md, "Thrust-limited model"): per sample, from the commanded
acceleration ``u``: the reference ``a_ref`` (speed-governed, saturated at ``accel_limit``;
:func:`~uavform.model.thrust.acceleration_reference`), the thrust command ``f_c`` within
``thrust_max`` and ``tilt_max`` (:func:`~uavform.model.thrust.thrust_command`), the specific
thrust ``f(k)`` lagged toward it (``τ_T``, ``τ_R``; :func:`~uavform.model.thrust.lag_thrust`),
then ``a = f(k) − g e_z − d_1 v − d_2 ‖v‖ v + a_ext``, ``v' = v + a Δt``, ``p' = p + v' Δt``.
``applied`` is ``f(k) − g e_z``. It starts trimmed: ``f(−1)`` the thrust that holds sample 0's
velocity against drag. Yaw stays at the heading's (a multirotor need not turn to fly sideways).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.vehicle_batch import VehicleParams
from uavform.model.airframe import GRAVITY
from uavform.model.thrust import (
    acceleration_reference,
    body_angles,
    drag_accel,
    lag_factor,
    lag_thrust,
    thrust_command,
)
from uavform.vehicles.contract import Attitude, Vehicle, VehicleStep

__all__ = ["AirframeVehicle", "ThrustLimited", "ThrustStep", "heading_yaw"]

Array = NDArray[np.float64]

_UP = np.array([0.0, 0.0, GRAVITY])


def heading_yaw(params: BatchParams) -> Array:
    """The yaw of each member's heading ``d_f``, rad ``(B,)``."""
    return np.arctan2(params.d_f[:, 1], params.d_f[:, 0])


@dataclass(frozen=True)
class ThrustStep(VehicleStep):
    """A :class:`VehicleStep` that carries the specific thrust ``force`` m/s² ``(B, N, 3)``
    of the step, the thrust state once committed."""

    force: Array = None  # type: ignore[assignment]


class AirframeVehicle(Vehicle):
    """A vehicle whose numbers come from the batch's ``[vehicle]`` sections."""

    @property
    def numbers(self) -> VehicleParams:
        """The batch's vehicle numbers (``ValueError`` when no member has a ``[vehicle]``)."""
        V = self.params.vehicles
        if V is None:
            raise ValueError(f"the {self.name} vehicle needs a [vehicle] section")
        return V


class ThrustLimited(AirframeVehicle):
    """The thrust-limited model with the numbers of each member's ``[vehicle]`` section (see
    the module docstring); members that fly another model are computed too, with their
    point-mass *off* values, and ignored by the caller."""

    name = "thrust-limited"

    def __init__(self) -> None:
        self.force = np.zeros((0, 0, 3))
        self.yaw = np.zeros(0)

    def reset(self, params: BatchParams) -> None:
        """The lag factors per member; level hover thrust until :meth:`begin`."""
        super().reset(params)
        V = self.numbers
        self.alpha_thrust = lag_factor(V.tau_thrust, params.dt)
        self.alpha_tilt = lag_factor(V.tau_attitude, params.dt)
        self.yaw = heading_yaw(params)
        self.force = np.broadcast_to(_UP, (params.batch, params.count, 3)).copy()

    def begin(self, p: Array, v: Array) -> None:
        """Trim: ``f(−1)`` holds the velocity ``v`` m/s ``(B, N, 3)`` against drag (within
        the bounds)."""
        V = self.numbers
        hold = -drag_accel(v, V.drag_linear, V.drag_quadratic)
        self.force = thrust_command(hold, V.thrust_max, V.tilt_max)

    def step(self, p: Array, v: Array, u: Array, a_ext: Array | None, dt: Array) -> VehicleStep:
        """``(p, v)`` at ``k + 1`` (see the module docstring); ``applied`` ``f(k) − g e_z``."""
        P, V = self.params, self.numbers
        a_ref = acceleration_reference(v, u, dt, (P.v_min, P.v_max), P.d_f, V.accel_limit)
        command = thrust_command(a_ref, V.thrust_max, V.tilt_max)
        force = lag_thrust(self.force, command, self.alpha_thrust, self.alpha_tilt)
        applied = force - _UP
        a = applied + drag_accel(v, V.drag_linear, V.drag_quadratic)
        if a_ext is not None:
            a = a + a_ext
        step = dt[:, None, None]
        v_next = v + a * step
        return ThrustStep(position=p + v_next * step, velocity=v_next, applied=applied,
                          force=force)  # fmt: skip

    def commit(self, step: VehicleStep) -> None:
        """``f(k)`` becomes the thrust state."""
        if not isinstance(step, ThrustStep):
            raise TypeError("commit takes the step this vehicle made")
        self.force = step.force

    def attitude(self) -> Attitude:
        """Roll and pitch of the thrust's direction at the heading's yaw; the thrust's
        magnitude."""
        thrust = np.linalg.norm(self.force, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            direction = np.where(thrust[..., None] > 0, self.force / thrust[..., None],
                                 [0.0, 0.0, 1.0])  # fmt: skip
        roll, pitch = body_angles(direction, self.yaw)
        yaw = np.broadcast_to(self.yaw[:, None], roll.shape)
        return Attitude(angles=np.stack([roll, pitch, yaw], axis=-1), thrust=thrust)

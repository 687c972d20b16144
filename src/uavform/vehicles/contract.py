"""The contract of a vehicle model: how a commanded acceleration moves a UAV.

Contract: a :class:`Vehicle` advances the true state of ``B`` members of ``N`` UAVs (batch
axis first; SI units) by one sample: from position ``p`` m and velocity ``v`` m/s
``(B, N, 3)`` at sample ``k``, the commanded acceleration ``u`` m/s² ``(B, N, 3)``, an
external acceleration ``a_ext`` m/s² ``(B, N, 3)`` (wind drag; ``None`` when there is none)
and the step ``Δt`` s ``(B,)``, to the state at ``k + 1``. It also returns the acceleration it
actually applied (after its own actuator dynamics), which the engine records.

:meth:`Vehicle.reset` is called once per batch before sample 0, then :meth:`Vehicle.begin`
with the state of sample 0; state a model carries (an actuator's output, a rotor speed) lives
on the instance. :meth:`Vehicle.step` does not
change that state — the engine may call it more than once in a sample (to try a command) —
and :meth:`Vehicle.commit` moves it on, once, with the step the engine keeps. Failures are
applied by the engine afterwards, for any vehicle: a failed UAV coasts (``hold``) or stays
put (``remove``). A vehicle with an attitude reports it for the current sample
(:meth:`Vehicle.attitude`: after :meth:`begin` sample 0's, after :meth:`commit` the next
one's), which the engine records.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.model.thrust import tilt_angle

__all__ = ["Attitude", "Vehicle", "VehicleStep"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class VehicleStep:
    """The state at ``k + 1``: ``position`` m, ``velocity`` m/s ``(B, N, 3)``; and
    ``applied`` m/s² ``(B, N, 3)``, the acceleration the actuators delivered over the step."""

    position: Array
    velocity: Array
    applied: Array


@dataclass(frozen=True)
class Attitude:
    """The attitude of every UAV at one sample: ``angles`` rad ``(B, N, 3)`` roll, pitch,
    yaw (Z-Y-X Euler angles of the body in the world frame), ``thrust`` m/s² ``(B, N)`` the
    collective thrust per unit mass. ``NaN`` for a member whose vehicle has none."""

    angles: Array
    thrust: Array

    @property
    def tilt(self) -> Array:
        """The angle between the body's thrust axis and the vertical, rad ``(B, N)``:
        ``acos(cos φ cos θ)``."""
        return tilt_angle(self.angles)


class Vehicle(ABC):
    """A vehicle model for a batch (see the module docstring)."""

    #: Shown in reports and provenance.
    name: ClassVar[str] = "vehicle"

    params: BatchParams

    def reset(self, params: BatchParams) -> None:
        """Begin a batch: called once, before sample 0. Stores ``params``."""
        self.params = params

    def begin(self, p: Array, v: Array) -> None:
        """The state of sample 0, ``p`` m and ``v`` m/s ``(B, N, 3)``, called once after
        :meth:`reset` (default: nothing to start)."""
        return None

    def attitude(self) -> Attitude | None:
        """The UAVs' attitude at the current sample (default ``None``: a point without
        one)."""
        return None

    @abstractmethod
    def step(self, p: Array, v: Array, u: Array, a_ext: Array | None, dt: Array) -> VehicleStep:
        """The state one sample on (see the module docstring for shapes and units); leaves
        the vehicle's own state as it is."""

    def commit(self, step: VehicleStep) -> None:
        """Move the vehicle's own state on to that of ``step`` (default: it has none)."""
        return None

"""The paper's vehicle: a double integrator with speed bounds, and its first-order-lag variant.

Contract: :class:`PointMass` is eq. 14 of docs/model.md — ``w = v + (u + a_ext) Δt``,
``v' = w · clip(‖w‖, v_min, v_max)/‖w‖`` (``v_min d_f`` where ``w = 0``), ``p' = p + v' Δt``
— with the bounds of each member's ``[control]`` section. :class:`LaggedPointMass` puts a
first-order actuator between command and double integrator: the applied acceleration follows
``a(k) = α u(k) + (1 − α) a(k−1)``, ``α = 1 − exp(−Δt/τ_a)`` (exact for a command held over
the step; docs/model.md, "Actuator lag"), ``a(−1) = 0``; ``τ_a = 0`` means no lag (``α = 1``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.model.geometry import clip_speed
from uavform.vehicles.contract import Vehicle, VehicleStep

__all__ = ["LaggedPointMass", "PointMass"]

Array = NDArray[np.float64]


class PointMass(Vehicle):
    """Double integrator with the speed bounds of eq. 14 (the paper's UAV)."""

    name = "point-mass"

    def step(self, p: Array, v: Array, u: Array, a_ext: Array | None, dt: Array) -> VehicleStep:
        """``(p, v)`` at ``k + 1`` from ``u`` (and ``a_ext``) held over ``Δt``."""
        P = self.params
        a = u if a_ext is None else u + a_ext
        step = dt[:, None, None]
        v_next = clip_speed(v + a * step, P.v_min, P.v_max, P.d_f)
        return VehicleStep(position=p + v_next * step, velocity=v_next, applied=u)


class LaggedPointMass(PointMass):
    """:class:`PointMass` behind a first-order actuator of time constant ``lag`` s ``(B,)``
    (``None``: each member's ``[disturbances.actuator] lag``)."""

    name = "lagged-point-mass"

    def __init__(self, lag: Array | None = None) -> None:
        self.lag = lag
        self.alpha = np.zeros(0)
        self.accel = np.zeros(0)

    def reset(self, params: BatchParams) -> None:
        """``α`` per member, ``a(−1) = 0``."""
        super().reset(params)
        lag = self.lag
        if lag is None:
            D = params.disturbances
            lag = np.zeros(params.batch) if D is None else D.lag
        safe = np.where(lag > 0.0, lag, 1.0)
        with np.errstate(over="ignore"):  # τ_a ≪ Δt: Δt/τ_a → inf, α → 1 (no lag)
            self.alpha = np.where(lag > 0.0, -np.expm1(-params.dt / safe), 1.0)
        self.accel = np.zeros((params.batch, params.count, 3))

    def step(self, p: Array, v: Array, u: Array, a_ext: Array | None, dt: Array) -> VehicleStep:
        """``(p, v)`` at ``k + 1``: the lagged acceleration ``a(k)`` (plus ``a_ext``) held
        over ``Δt``; ``applied`` is ``a(k)``."""
        alpha = self.alpha[:, None, None]
        applied = alpha * u + (1.0 - alpha) * self.accel
        out = super().step(p, v, applied, a_ext, dt)
        return VehicleStep(position=out.position, velocity=out.velocity, applied=applied)

    def commit(self, step: VehicleStep) -> None:
        """``a(k)`` becomes the actuator's state."""
        self.accel = step.applied

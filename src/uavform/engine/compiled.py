"""The compiled per-sample model: the built-in controller, vehicles and world on numba.

Contract: :class:`CompiledModel` is a :class:`~uavform.engine.model.SampleModel` over the
compiled kernels of :mod:`uavform.engine.numba.step`, for batches on the plain model (no
``[controller]`` option, no ``[disturbances]``) whose members fly the point mass or the
thrust-limited vehicle (it carries the latter's thrust state and reports its attitude). It gives
the reference model's numbers (to within 1e-12 of each quantity's scale) at the compiled speed,
one sample at a time, for callers that step the batch from outside. Importing it raises
``ImportError`` when numba is missing.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.engine.model import ModelSample, measure_sample
from uavform.engine.numba import step as kernels
from uavform.engine.state import initial_state
from uavform.model.forces import tracking_term
from uavform.results.accumulator import SampleMeasures, UavReducer
from uavform.results.provenance import PAPER_CONTROLLER
from uavform.vehicles.contract import Attitude

if TYPE_CHECKING:
    from uavform.config.scenario import Scenario
    from uavform.disturbances.layer import DisturbanceLayer

__all__ = ["CompiledModel"]

Array = NDArray[np.float64]


class CompiledModel:
    """The plain model of ``params`` on the compiled kernels (see the module docstring)."""

    backend = "numba"
    controller_name = PAPER_CONTROLLER
    controller_source: str | None = None
    dist: DisturbanceLayer | None = None

    def __init__(self, params: BatchParams) -> None:
        if not params.plain:
            raise ValueError("the compiled model runs the plain model only")
        if params.vehicles is not None and params.vehicles.multirotor.any():
            raise ValueError("the compiled model does not fly the multirotor")
        self.P = params
        self.reducer = UavReducer(params.dt, params.uav_mask)
        self.offsets = params.v_shape
        self.progress = np.zeros(params.batch)
        self.force = np.zeros((0, 0, 3))

    def reset(self, scenarios: Sequence[Scenario]) -> None:
        """Start from ``O(−1) = O_V``, every leader at its route's start, every
        thrust-limited UAV trimmed at its initial velocity."""
        self.offsets = self.P.v_shape
        self.progress = np.zeros(self.P.batch)
        self.force = kernels.trim(self.P, initial_state(self.P)[1])

    def sample(self, k: int, p: Array, v: Array, p_l: Array) -> ModelSample:
        """Sample ``k`` from the true state ``p`` m, ``v`` m/s ``(B, N, 3)``, ``p_l`` m
        ``(B, 3)`` and the leaders' arc lengths along their routes (the model's own state, as
        in :class:`~uavform.engine.model.ReferenceModel`); advances the offsets to O(k)."""
        P = self.P
        s = kernels.sample(P, p, v, p_l, self.offsets, k=k, progress=self.progress)
        self.offsets = s.offset_leader
        return ModelSample(s, None, None, None, None, P.uav_mask, P.uav_mask)

    def measures(self, p: Array, v: Array, p_l: Array, m: ModelSample) -> SampleMeasures:
        """The metrics' reductions of sample ``m``, with eq. 8's tracking term on the true
        state as the command formed it (on a route, toward each slot's own velocity; computed
        here, so that a caller stepping without measures never pays it)."""
        P, s = self.P, m.sample
        lead = s.leader_velocity
        if s.slot_velocity is not None:
            lead = lead[:, None, :] + (s.slot_velocity - lead[:, None, :])
        track = tracking_term(p, v, p_l[:, None, :] + s.offset, lead, P.kp, P.kv)
        return measure_sample(P, self.reducer, (p, v, p_l), s, track, m.present)

    def with_command(self, p: Array, v: Array, m: ModelSample, command: Array) -> ModelSample:
        """Sample ``m`` with ``command`` m/s² ``(B, N, 3)`` in place of the controller's."""
        u = np.ascontiguousarray(command, dtype=np.float64)
        if u.shape != m.sample.command.shape:
            raise ValueError(f"`command` must have shape {m.sample.command.shape} (got {u.shape})")
        return dataclasses.replace(m, sample=dataclasses.replace(m.sample, command=u))

    def attitude(self) -> Attitude | None:
        """The UAVs' attitude at the current sample: roll, pitch, yaw rad ``(B, N, 3)`` and
        thrust m/s² ``(B, N)`` of the thrust-limited members (``NaN`` for point masses);
        ``None`` when every member flies the point mass."""
        att = kernels.attitude(self.P, self.force)
        return None if att is None else Attitude(angles=att[0], thrust=att[1])

    def advance(self, p: Array, v: Array, p_l: Array, m: ModelSample) -> tuple[Array, Array, Array]:
        """The state at ``k + 1`` (eq. 14, or the thrust-limited step) under the sample's
        command; the leaders' arc lengths and the thrust state move with them."""
        s = m.sample
        out = kernels.advance_state(self.P, p, v, p_l, s.command, s.leader_velocity,
                                    self.progress, self.force)  # fmt: skip
        self.progress, self.force = out.sigma, out.force
        return out.p, out.v, out.p_l

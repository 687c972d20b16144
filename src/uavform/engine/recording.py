"""What the engine keeps of a batch while it runs, and its split into one Run per scenario.

Contract: :class:`Recording` holds the recorded samples of ``B`` members (time first:
``(S, B, N, 3)`` and ``(S, B)``), the measures of every sample, the controller's recorded
diagnostics, and the disturbance layer's extra arrays; :func:`runs_from_recording` cuts it
into :class:`~uavform.results.run.Run` records (contiguous copies, each member's own UAVs and
samples only).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.scenario import Scenario
from uavform.disturbances.layer import DisturbanceLayer
from uavform.model.thrust import tilt_angle
from uavform.results.accumulator import MetricsAccumulator
from uavform.results.fault import Fault
from uavform.results.provenance import PAPER_CONTROLLER, run_provenance
from uavform.results.run import Run
from uavform.results.vehicle_measures import vehicle_metrics

__all__ = ["Recording", "recorded_steps", "runs_from_recording"]

Array = NDArray[np.float64]

#: The per-sample arrays of every recording: name → shape after ``(S, B)``.
UAV_FIELDS = ("position", "velocity", "command", "offset")


def recorded_steps(params: BatchParams, every: int, record: bool) -> NDArray[np.int64]:
    """The samples a batch records: every ``every``-th and each member's last, ``(S,)``."""
    if not record:
        return np.zeros(0, dtype=np.int64)
    ks = np.arange(0, params.steps + 1, every, dtype=np.int64)
    return np.union1d(ks, params.steps_each)


@dataclass
class Recording:
    """The recorded samples of a batch, time first.

    ``steps`` ``(S,)``: the sample indices ``k`` recorded. UAV arrays ``(S, B, N, 3)``, leader
    arrays ``(S, B, 3)``, ``mode`` (χ) and ``centre_error`` (m) ``(S, B)``. Units SI. ``every``
    is the recording stride; ``metrics`` holds the measures of every sample; ``diagnostics``
    the controller's named diagnostics ``(S, B, …)``; ``disturbance`` the disturbance layer
    of a disturbed batch (else ``None``); ``backend`` the backend that ran (``numpy`` or
    ``numba``) and ``controller`` the controller's name; ``faults`` the members a non-finite
    number stopped (member index → :class:`~uavform.results.fault.Fault`; their samples end
    before it); ``progress`` ``(S, B)`` m: each leader's arc length along its route (``None``
    when no member flies one); ``attitude`` ``(S, B, N, 3)``
    rad roll, pitch, yaw and ``thrust`` ``(S, B, N)`` m/s² per unit mass, when a member's
    vehicle has them (``None`` when every member flies the point mass; ``NaN`` for one that
    does).
    """

    steps: NDArray[np.int64]
    every: int
    position: Array
    velocity: Array
    command: Array
    offset: Array
    leader_position: Array
    leader_velocity: Array
    mode: NDArray[np.bool_]
    centre_error: Array
    metrics: MetricsAccumulator
    disturbance: DisturbanceLayer | None = None
    diagnostics: dict[str, NDArray[Any]] = field(default_factory=dict)
    backend: str = "numpy"
    controller: str = PAPER_CONTROLLER
    controller_source: str | None = None
    progress: Array | None = None
    attitude: Array | None = None
    thrust: Array | None = None
    faults: dict[int, Fault] = field(default_factory=dict)

    @classmethod
    def empty(cls, params: BatchParams, steps: NDArray[np.int64], every: int) -> Recording:
        """Room for ``len(steps)`` samples of ``params``'s batch."""
        S, B, N = len(steps), params.batch, params.count
        return cls(
            steps=steps,
            every=every,
            position=np.empty((S, B, N, 3)),
            velocity=np.empty((S, B, N, 3)),
            command=np.empty((S, B, N, 3)),
            offset=np.empty((S, B, N, 3)),
            leader_position=np.empty((S, B, 3)),
            leader_velocity=np.empty((S, B, 3)),
            mode=np.empty((S, B), dtype=bool),
            centre_error=np.empty((S, B)),
            metrics=MetricsAccumulator(
                params.dt, params.steps_each, params.uav_mask, params.routes
            ),
            progress=None if params.routes is None else np.empty((S, B)),
            attitude=None if params.vehicles is None else np.full((S, B, N, 3), np.nan),
            thrust=None if params.vehicles is None else np.full((S, B, N), np.nan),
        )

    def keep_diagnostics(self, slot: int, diagnostics: Mapping[str, NDArray[Any]]) -> None:
        """Store named diagnostics at recording slot ``slot``: each ``(B,)``, ``(B, N)`` or
        ``(B, N, 3)`` (anything else raises ``ValueError`` naming it)."""
        b, n = self.position.shape[1:3]
        for name, value in diagnostics.items():
            value = np.asarray(value)
            if value.shape not in ((b,), (b, n), (b, n, 3)):
                raise ValueError(
                    f"diagnostic {name!r} must have shape ({b},), ({b}, {n}) or ({b}, {n}, 3) "
                    f"(got {value.shape})"
                )
            if name not in self.diagnostics:
                self.diagnostics[name] = np.zeros((len(self.steps), *value.shape), value.dtype)
            self.diagnostics[name][slot] = value


def runs_from_recording(rec: Recording, scenarios: Sequence[Scenario]) -> list[Run]:
    """Split a batch recording into one :class:`Run` per scenario (contiguous copies), each
    with its provenance (see :func:`uavform.results.provenance.run_provenance`)."""
    provenance = run_provenance(rec.backend, rec.controller, rec.controller_source)
    out = []
    for b, sc in enumerate(scenarios):
        n, fault = sc.formation.count, rec.faults.get(b)
        kb = sc.steps if fault is None else fault.sample - 1  # the last sample flown
        take = np.flatnonzero(
            (rec.steps <= kb) & ((rec.steps % rec.every == 0) | (rec.steps == kb))
        )
        steps = rec.steps[take]

        def pick(a: NDArray[Any], uav: bool = False) -> NDArray[Any]:
            picked = a[take, b, :n] if uav else a[take, b]  # noqa: B023 - used at once
            return np.ascontiguousarray(picked)

        dist = rec.disturbance if sc.disturbances is not None and sc.disturbances.active else None
        if kb < 0:  # stopped before its first sample: no measures
            summary: dict[str, Any] = {"steps": 0, "dt": sc.simulation.dt, "duration": 0.0}
        else:
            summary = rec.metrics.result(b)
            summary["duration"] = sc.simulation.duration if fault is None else kb * sc.simulation.dt
            if dist is not None:
                summary.update(dist.metrics.result(b))
        if fault is not None:
            summary["fault"] = fault.as_dict()
        diagnostics = {name: pick(a, a.ndim > 2) for name, a in rec.diagnostics.items()}
        point = sc.vehicle.point_mass
        attitude = None if point else rec.attitude
        thrust = None if point else rec.thrust
        if attitude is not None and thrust is not None and kb >= 0 and len(take) == kb + 1:
            # every sample recorded: the vehicle's measures (docs/outputs.md)
            angles, force = attitude[take, b, :n], thrust[take, b, :n]
            limit = sc.vehicle.resolved(sc.simulation.dt).thrust_max
            summary.update(vehicle_metrics(tilt_angle(angles), force, limit))
        out.append(
            Run(
                scenario=sc,
                t=steps.astype(np.float64) * sc.simulation.dt,
                position=pick(rec.position, True),
                velocity=pick(rec.velocity, True),
                command=pick(rec.command, True),
                offset=pick(rec.offset, True),
                leader_position=pick(rec.leader_position),
                leader_velocity=pick(rec.leader_velocity),
                mode=pick(rec.mode),
                centre_error=pick(rec.centre_error),
                step=steps,
                summary=summary,
                disturbance=None if dist is None else dist.rec.pick(take, b, n),
                diagnostics=diagnostics,
                provenance=dict(provenance),
                progress=None
                if rec.progress is None or sc.leader.route is None
                else pick(rec.progress),
                attitude=None if attitude is None else pick(attitude, True),
                thrust=None if thrust is None else pick(thrust, True),
            )
        )
    return out

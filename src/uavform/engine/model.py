"""One sample of the model on the numpy reference path, for any controller and vehicle.

Contract: :class:`ReferenceModel` composes, for a batch, the world, the controller, the
disturbance layer (or exact sensing) and the vehicle into the sample step of docs/model.md
("The sample step"): :meth:`~ReferenceModel.sample` computes everything of sample ``k`` from
the true state — reference, observations, command, the vehicle's step to ``k + 1`` — and
:meth:`~ReferenceModel.advance` commits that step. The built-in paper controller, point mass
and spheres give the paper's model exactly; a disturbed run is the same model fed non-ideal
observations and actuation, not a second copy of it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.controllers.contract import (
    Controller,
    FormationState,
    Observation,
    Reference,
    Setup,
    checked_accel,
)
from uavform.disturbances.layer import DisturbanceLayer
from uavform.engine.course import advance_leader, course_at
from uavform.engine.sample import Sample
from uavform.engine.state import initial_state
from uavform.model.forces import exact_views, tracking_term
from uavform.model.geometry import min_pair_distance
from uavform.model.routes import Course
from uavform.results.accumulator import SampleMeasures, UavReducer, close_pairs
from uavform.results.route_measures import centre_on_route
from uavform.vehicles.contract import Attitude, Vehicle, VehicleStep
from uavform.world.contract import World

if TYPE_CHECKING:
    from uavform.config.scenario import Scenario

__all__ = ["ModelSample", "ReferenceModel", "SampleModel", "exact_observation", "measure_sample"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


def exact_observation(
    k: int, t: Array, p: Array, v: Array, p_l: Array, v_l: Array, mask: Mask, world: World
) -> Observation:
    """Every UAV sees the true state: ``p`` m, ``v`` m/s ``(B, N, 3)``, leader ``p_l`` m,
    ``v_l`` m/s ``(B, 3)``; ``mask`` ``(B, N)`` the real UAVs (all active). The views are
    read-only broadcasts (no copies)."""
    b, n = p.shape[:2]
    seen, pairs = exact_views(p, mask)
    return Observation(
        k=k,
        t=t,
        position=p,
        velocity=v,
        neighbour_position=seen,
        neighbour_velocity=np.broadcast_to(v[:, None, :, :], (b, n, n, 3)),
        neighbour_mask=pairs,
        leader_position=np.broadcast_to(p_l[:, None, :], (b, n, 3)),
        leader_velocity=np.broadcast_to(v_l[:, None, :], (b, n, 3)),
        active=mask,
        world=world,
        exact=True,
    )


@dataclass(frozen=True)
class ModelSample:
    """Sample ``k`` on the reference path: the engine's :class:`Sample`, the observation and
    the reference it came from, the vehicle's step to ``k + 1``, the tracking term the stall
    measure reads ``(B, N, 3)`` m/s² (``None`` from the compiled model, which computes it when
    it measures), the masks ``active`` and ``present`` ``(B, N)``, the controller's other
    diagnostics, what the disturbance layer records (``applied`` and
    ``wind`` m/s² ``(B, N, 3)``, ``seen_separation`` m ``(B,)``; ``None`` when undisturbed),
    and the leader's course at the sample."""

    sample: Sample
    obs: Observation | None
    ref: Reference | None
    step: VehicleStep | None
    tracking: Array | None
    active: Mask
    present: Mask
    diagnostics: dict[str, NDArray[Any]] = field(default_factory=dict)
    applied: Array | None = None
    wind: Array | None = None
    seen_separation: Array | None = None
    course: Course | None = None


class SampleModel(Protocol):
    """What a :class:`~uavform.engine.stepper.Stepper` needs of a model of the sample step."""

    backend: str
    controller_name: str
    controller_source: str | None
    dist: DisturbanceLayer | None

    def reset(self, scenarios: Sequence[Scenario]) -> None:
        """Prepare sample 0."""

    def sample(self, k: int, p: Array, v: Array, p_l: Array) -> ModelSample:
        """Sample ``k`` from the true state (see :meth:`ReferenceModel.sample`)."""

    def measures(self, p: Array, v: Array, p_l: Array, m: ModelSample) -> SampleMeasures:
        """The metrics' reductions of sample ``m``."""

    def with_command(self, p: Array, v: Array, m: ModelSample, command: Array) -> ModelSample:
        """Sample ``m`` flown with ``command`` m/s² ``(B, N, 3)`` instead of the controller's."""

    def advance(self, p: Array, v: Array, p_l: Array, m: ModelSample) -> tuple[Array, Array, Array]:
        """The state at ``k + 1``."""

    def attitude(self) -> Attitude | None:
        """The UAVs' attitude at the current sample (``None``: the vehicle has none)."""


def measure_sample(
    P: BatchParams,
    reducer: UavReducer,
    state: tuple[Array, Array, Array],
    s: Sample,
    tracking: Array,
    present: Mask,
    keep: Mask | None = None,
) -> SampleMeasures:
    """The metrics' reductions of sample ``s`` (``T = 1``) at the true ``state`` =
    ``(p, v, p_l)`` (m, m/s ``(B, N, 3)``; m ``(B, 3)``): ``tracking`` m/s² ``(B, N, 3)``
    is the controller's tracking term (the stall measure); only ``present`` UAVs ``(B, N)``
    make pairs; where ``keep`` ``(B, N)`` is false (a failed UAV) the tracking errors count
    as 0. On routes, the formation centre of the UAVs that fly is placed on the route."""
    p, v, p_l = state
    desired = p_l[:, None, :] + s.offset
    close = np.zeros(P.batch, dtype=np.int64)
    near = np.flatnonzero(s.min_separation < P.d_col)  # pairs counted only where one is close
    if near.size:
        close[near] = close_pairs(p[near], P.d_col[near], present[near])
    pos_err = np.linalg.norm(p - desired, axis=-1)
    lead = s.leader_velocity[:, None, :] if s.slot_velocity is None else s.slot_velocity
    vel_err = np.linalg.norm(v - lead, axis=-1)
    if keep is not None:
        pos_err, vel_err = np.where(keep, pos_err, 0.0), np.where(keep, vel_err, 0.0)
    measures = reducer.reduce(
        np.linalg.norm(s.command, axis=-1)[None],
        np.linalg.norm(tracking, axis=-1)[None],
        np.linalg.norm(v, axis=-1)[None],
        pos_err[None],
        vel_err[None],
        s.clearance[None],
        s.min_separation[None],
        close[None],
        s.mode[None],
    )
    if P.routes is None:
        return measures
    assert s.progress is not None  # the engine sets it on routes
    flying = present if keep is None else present & keep
    count = np.maximum(flying.sum(axis=1), 1)[:, None]
    centre = np.where(flying[..., None], p, 0.0).sum(axis=1) / count
    sigma, cross = centre_on_route(P.routes, centre, s.progress, P.det_range)
    return dataclasses.replace(measures, cross_track=cross[None], centre_progress=sigma[None])


class ReferenceModel:
    """The sample step of a batch ``params`` with ``controller`` and ``vehicle`` in
    ``world``; ``recorded`` samples are kept by the disturbance layer, if any."""

    def __init__(
        self,
        params: BatchParams,
        world: World,
        controller: Controller,
        vehicle: Vehicle,
        recorded: int,
    ) -> None:
        self.P, self.world = params, world
        self.controller, self.vehicle = controller, vehicle
        self.dist = (
            None if params.disturbances is None else DisturbanceLayer(params, world, recorded)
        )
        self.reducer = UavReducer(params.dt, params.uav_mask)
        self.backend = "numpy"
        self.controller_name = str(getattr(controller, "label", controller.name))
        core = controller
        while isinstance(getattr(core, "inner", None), Controller):  # a filter's wrapped one
            core = core.inner  # type: ignore[attr-defined]
        self.controller_source = core.source_sha256

    def reset(self, scenarios: Sequence[Scenario]) -> None:
        """Reset the controller, the vehicle and the disturbances (their random streams
        start again from the scenarios' seeds) for sample 0."""
        self.controller.reset(Setup(scenarios=tuple(scenarios), params=self.P, world=self.world))
        self.progress = np.zeros(self.P.batch)  # σ_l: every leader at its route's start
        self.vehicle.reset(self.P)
        p, v, _ = initial_state(self.P)
        self.vehicle.begin(p, v)
        if self.dist is not None:
            self.dist = DisturbanceLayer(self.P, self.world, self.dist.rec.failed.shape[0])

    def sample(self, k: int, p: Array, v: Array, p_l: Array) -> ModelSample:
        """Everything of sample ``k`` from the true state ``p`` m, ``v`` m/s ``(B, N, 3)``
        and ``p_l`` m ``(B, 3)`` (docs/model.md, "The sample step"); the leaders' arc lengths
        along their routes are the model's own state (:meth:`advance` moves them)."""
        P, world, dist = self.P, self.world, self.dist
        t = k * P.dt
        if dist is None:
            active = present = P.uav_mask
        else:
            active, present = dist.begin(k)
        course = course_at(P, self.progress)
        ref = self.controller.reference(FormationState(k, t, p, v, p_l, active, course))
        v_l = ref.leader_velocity
        slot = ref.slot_velocity
        if dist is None:
            obs = exact_observation(k, t, p, v, p_l, v_l, P.uav_mask, world)
        else:
            obs = dist.observe(k, t, p, v, p_l, v_l, (active, present))
        cmd = self.controller.command(obs, ref)
        diagnostics = dict(cmd.diagnostics)
        tracking = diagnostics.pop("tracking", None)
        if tracking is None:
            desired = p_l[:, None, :] + ref.offset
            tracking = tracking_term(p, v, desired, v_l if slot is None else slot, P.kp, P.kv)
        u = checked_accel(self.controller.name, cmd.accel, p.shape)
        clearance = world.clearance(p, t)
        applied = wind = seen = None
        if dist is None:
            step = self.vehicle.step(p, v, u, None, P.dt)
        else:
            live = active[..., None]
            u, tracking = np.where(live, u, 0.0), np.where(live, tracking, 0.0)
            wind = dist.wind_accel(v, active)
            step = self.vehicle.step(p, v, u, wind, P.dt)
            applied = np.where(live, step.applied, 0.0)
            clearance = np.where(active, clearance, np.inf)
            seen = dist.seen_separation(obs)
        sample = Sample(
            mode=ref.mode,
            offset_leader=ref.offset_leader,
            offset=ref.offset,
            centre_error=ref.centre_error,
            leader_velocity=v_l,
            command=np.asarray(u),
            min_separation=min_pair_distance(p, present),
            clearance=np.asarray(clearance),
            slot_velocity=slot,
            progress=course.progress if P.routes is not None else None,
        )
        return ModelSample(
            sample, obs, ref, step, np.asarray(tracking), active, present, diagnostics,
            applied, wind, seen, course,
        )  # fmt: skip

    def with_command(self, p: Array, v: Array, m: ModelSample, command: Array) -> ModelSample:
        """Sample ``m`` with ``command`` m/s² ``(B, N, 3)`` in place of the controller's (a
        failed UAV still gets none): the command recorded and measured, and the vehicle's step
        from it. ``p`` m, ``v`` m/s ``(B, N, 3)``: the state of sample ``m``."""
        u = np.asarray(command, dtype=np.float64)
        if u.shape != m.sample.command.shape:
            raise ValueError(f"`command` must have shape {m.sample.command.shape} (got {u.shape})")
        applied = None
        if self.dist is not None:
            u = np.where(m.active[..., None], u, 0.0)
        step = self.vehicle.step(p, v, u, m.wind, self.P.dt)
        if self.dist is not None:
            applied = np.where(m.active[..., None], step.applied, 0.0)
        sample = dataclasses.replace(m.sample, command=u)
        return dataclasses.replace(m, sample=sample, step=step, applied=applied)

    def measures(self, p: Array, v: Array, p_l: Array, m: ModelSample) -> SampleMeasures:
        """The metrics' reductions of sample ``m`` (see :func:`measure_sample`); the
        disturbance layer's measures too."""
        assert m.tracking is not None  # sample() made it
        keep = None
        if self.dist is not None and m.obs is not None:
            assert m.applied is not None and m.wind is not None and m.seen_separation is not None
            self.dist.measure(p, p_l, m.sample.command, m.obs, m.applied, m.wind,
                              m.seen_separation)  # fmt: skip
            keep = ~self.dist.failed
        return measure_sample(self.P, self.reducer, (p, v, p_l), m.sample, m.tracking,
                              m.present, keep)  # fmt: skip

    def attitude(self) -> Attitude | None:
        """The vehicle's attitude at the current sample (see :meth:`Vehicle.attitude`)."""
        return self.vehicle.attitude()

    def advance(self, p: Array, v: Array, p_l: Array, m: ModelSample) -> tuple[Array, Array, Array]:
        """Commit sample ``m``'s step: ``(p, v, p_l)`` at ``k + 1``."""
        step = m.step
        assert step is not None  # sample() made it
        self.vehicle.commit(step)
        if self.dist is None:
            p_next, v_next = step.position, step.velocity
        else:
            p_next, v_next = self.dist.finish(p, v, step)
        assert m.course is not None  # sample() made it
        p_l_next, self.progress = advance_leader(self.P, p_l, m.sample.leader_velocity, m.course)
        return p_next, v_next, p_l_next

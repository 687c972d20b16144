"""Scenarios turned into the batched arrays the kernels read.

Contract: :class:`BatchParams` holds every number of the model for ``B`` scenarios. Members
may differ in everything: UAV counts are padded to ``N`` (``uav_mask`` marks the real UAVs),
obstacle lists to ``M`` with radius-0 slots (``mask``), and step counts ``K_b`` to
``K = max K_b`` (``steps_each``). Nothing here computes physics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.controller_batch import VariantParams
from uavform.config.disturbance_batch import DisturbanceParams
from uavform.config.obstacle_batch import ObstacleParams
from uavform.config.scenario import Scenario
from uavform.config.vehicle_batch import VehicleParams
from uavform.model.geometry import leader_frame
from uavform.model.route import RoutePath
from uavform.model.routes import Routes

__all__ = ["BatchParams"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BatchParams:
    """Per-scenario model constants, each with the batch axis ``B`` first.

    Vectors: ``start``, ``d_f``, ``d_r``, ``d_u`` ``(B, 3)``; offsets ``v_shape``,
    ``single_file`` ``(B, N, 3)`` m in the leader frame (padding UAVs: zero offsets);
    ``uav_mask`` ``(B, N)``; ``obstacles`` the members' obstacle parts (any shape, see
    :class:`~uavform.config.obstacle_batch.ObstacleParams`), and their bounding spheres at
    ``t = 0``, ``centers`` ``(B, M, 3)`` m and ``radii`` ``(B, M)`` m (a sphere's own centre
    and radius), with ``mask`` ``(B, M)``; every scalar gain or distance ``(B,)``; ``steps`` is
    ``K = max K_b``
    and ``steps_each`` ``(B,)`` the members' own ``K_b``. ``variant`` holds the
    ``[controller]`` options (``None``: all off). ``disturbances``: the members'
    ``[disturbances]`` (``None`` when no member has one, see :attr:`undisturbed`).
    ``routes``: the members' ``[leader] route`` paths (``None`` when no member has one;
    ``routes.on`` marks those that do), and ``slot_velocity`` ``(B,)``: the members whose
    followers track their slot's rigid-body velocity on the route (``control.follower_velocity
    = "slot"``; ``None`` without routes). ``vehicles``: the members' ``[vehicle]`` (``None``
    when every member flies the point mass).
    """

    dt: Array
    steps: int
    steps_each: NDArray[np.int64]
    uav_mask: NDArray[np.bool_]
    start: Array
    d_f: Array
    d_r: Array
    d_u: Array
    v_ref: Array
    lambda_s: Array
    e_th: Array
    e_scale: Array
    v_shape: Array
    single_file: Array
    smoothing: Array
    det_range: Array
    det_lateral: Array
    kp: Array
    kv: Array
    k_obs: Array
    d_obs: Array
    d_min: Array
    k_col: Array
    d_col: Array
    v_min: Array
    v_max: Array
    centers: Array
    radii: Array
    mask: NDArray[np.bool_]
    obstacles: ObstacleParams
    variant: VariantParams | None = None
    disturbances: DisturbanceParams | None = None
    routes: Routes | None = None
    slot_velocity: NDArray[np.bool_] | None = None
    vehicles: VehicleParams | None = None

    @property
    def controller_plain(self) -> bool:
        """True when no member turns a ``[controller]`` option on: the plain model (docs/model.md),
        which every
        backend computes; otherwise only the numpy path does."""
        return self.variant is None or self.variant.plain

    @property
    def undisturbed(self) -> bool:
        """True when every disturbance option of every member is off: the plain model
        (docs/model.md), which
        any backend may run; otherwise only the numpy path can (see
        :mod:`uavform.disturbances.disturbed`)."""
        return self.disturbances is None

    @property
    def plain(self) -> bool:
        """True when every member runs the plain model of docs/model.md (no variant, no
        disturbance): the model the compiled backends implement. Anything else runs on the numpy
        path."""
        return self.controller_plain and self.undisturbed

    @property
    def straight(self) -> bool:
        """True when no member flies a route: every leader flies straight along its heading."""
        return self.routes is None

    @property
    def batch(self) -> int:
        """``B``, the number of scenarios."""
        return int(self.dt.shape[0])

    @property
    def count(self) -> int:
        """``N``, the number of follower UAVs."""
        return int(self.v_shape.shape[1])

    @classmethod
    def from_scenarios(
        cls, scenarios: Sequence[Scenario], obstacles: ObstacleParams | None = None
    ) -> BatchParams:
        """Stack ``scenarios`` into padded, masked arrays (see the class docstring).

        ``obstacles``: their obstacles already stacked (:meth:`ObstacleParams.stack` of rows
        kept from earlier batches, which saves the per-obstacle work when members are swapped
        one at a time); ``None``: built from the scenarios.
        """
        if not scenarios:
            raise ValueError("`scenarios` must not be empty")
        b_count = len(scenarios)
        n = max(s.formation.count for s in scenarios)
        uav_mask = np.zeros((b_count, n), dtype=bool)
        v_shape = np.zeros((b_count, n, 3))
        single_file = np.zeros((b_count, n, 3))
        for b, s in enumerate(scenarios):
            c = s.formation.count
            uav_mask[b, :c] = True
            v_shape[b, :c] = s.formation.v_shape
            single_file[b, :c] = s.formation.single_file
        steps_each = np.array([s.steps for s in scenarios], dtype=np.int64)

        def col(get: object) -> Array:
            return np.array([get(s) for s in scenarios], dtype=np.float64)  # type: ignore[operator]

        heading = col(lambda s: s.leader.heading)
        d_f, d_r, d_u = leader_frame(heading)
        if obstacles is None:
            obstacles = ObstacleParams.from_lists([s.obstacles for s in scenarios])
        elif obstacles.kind.shape[0] != b_count:
            raise ValueError(f"`obstacles` holds {obstacles.kind.shape[0]} members, not {b_count}")
        routes, slot = _routes(scenarios)
        centers, radii = obstacles.bounds()
        return cls(
            dt=col(lambda s: s.simulation.dt),
            steps=int(steps_each.max()),
            steps_each=steps_each,
            uav_mask=uav_mask,
            start=col(lambda s: s.leader.start),
            d_f=d_f,
            d_r=d_r,
            d_u=d_u,
            v_ref=col(lambda s: s.leader.speed_ref),
            lambda_s=col(lambda s: s.leader.lambda_s),
            e_th=col(lambda s: s.leader.error_threshold),
            e_scale=col(lambda s: s.leader.error_scale),
            v_shape=v_shape,
            single_file=single_file,
            smoothing=col(lambda s: s.formation.smoothing),
            det_range=col(lambda s: s.detection.range),
            det_lateral=col(lambda s: s.detection.lateral),
            kp=col(lambda s: s.control.kp),
            kv=col(lambda s: s.control.kv),
            k_obs=col(lambda s: s.control.k_obs),
            d_obs=col(lambda s: s.control.d_obs),
            d_min=col(lambda s: s.control.d_min),
            k_col=col(lambda s: s.control.k_col),
            d_col=col(lambda s: s.control.d_col),
            v_min=col(lambda s: s.control.speed_min),
            v_max=col(lambda s: s.control.speed_max),
            centers=centers,
            radii=radii,
            mask=obstacles.mask,
            obstacles=obstacles,
            variant=VariantParams.from_scenarios(scenarios),
            disturbances=DisturbanceParams.from_scenarios(scenarios),
            vehicles=VehicleParams.from_scenarios(scenarios),
            routes=routes,
            slot_velocity=slot,
        )


def _routes(scenarios: Sequence[Scenario]) -> tuple[Routes | None, NDArray[np.bool_] | None]:
    """The members' routes as a batch (a member without one: the line of its heading, not
    flown as a route), and which follow their slot's velocity; ``None`` when none has one."""
    if all(s.leader.route is None for s in scenarios):
        return None, None
    paths = []
    for s in scenarios:
        lead = s.leader
        if lead.path is None:
            start = np.array(lead.start)
            paths.append(RoutePath.through(np.array([start, start + np.array(lead.heading)]), 1.0))
        else:
            paths.append(lead.path)
    on = [s.leader.route is not None for s in scenarios]
    slot = np.array([o and s.control.follower_velocity == "slot"
                     for o, s in zip(on, scenarios, strict=True)])  # fmt: skip
    return Routes.stack(paths, on), slot

"""Scenarios turned into the batched arrays the kernels read.

Contract: :class:`BatchParams` holds every number of the model for ``B`` scenarios. Members
may differ in everything: UAV counts are padded to ``N`` (``uav_mask`` marks the real UAVs),
obstacle lists to ``M`` with radius-0 slots (``mask``), and step counts ``K_b`` to
``K = max K_b`` (``steps_each``). Nothing here computes physics.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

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

    def take(self, members: NDArray[np.int64]) -> BatchParams:
        """The batch of members ``members`` alone (copies of their rows, the shapes and
        ``steps`` of this batch)."""
        out: BatchParams = _take(self, members)
        return out

    def fits(self, rows: BatchParams) -> str | None:
        """Why ``rows`` (:meth:`from_scenarios` with ``like=self``) cannot replace rows of
        this batch in place (:meth:`put_rows`), or ``None`` when they can: the same arrays,
        shapes and dtypes but for the batch axis, the same optional parts, every member's
        ``K_b`` within ``steps``, and writable arrays."""
        if rows.steps > self.steps:
            return f"a member of {rows.steps} steps in a batch of {self.steps}"
        return _misfit(self, rows, "params")

    def put_rows(self, members: NDArray[np.int64], rows: BatchParams) -> None:
        """Members ``members`` of this batch become the members of ``rows``, in place (after
        :meth:`fits` said they can): every array's rows are overwritten, so whatever holds
        them sees the new members; ``steps`` stays, an upper bound of every ``K_b``. The rows
        are then what a batch made of the new scenarios would hold, padded as this one is."""
        _put(self, rows, np.asarray(members, dtype=np.int64))

    @classmethod
    def from_scenarios(
        cls, scenarios: Sequence[Scenario], obstacles: ObstacleParams | None = None,
        like: BatchParams | None = None,
    ) -> BatchParams:  # fmt: skip
        """Stack ``scenarios`` into padded, masked arrays (see the class docstring).

        ``obstacles``: their obstacles already stacked (:meth:`ObstacleParams.stack` of rows
        kept from earlier batches, which saves the per-obstacle work when members are swapped
        one at a time); ``None``: built from the scenarios. ``like``: a batch whose rows
        these are to become (:meth:`put_rows`): padded to its UAV and route-piece counts
        (pad ``obstacles`` to its with :meth:`ObstacleParams.stack`), with routes and
        vehicles wherever it has them.
        """
        if not scenarios:
            raise ValueError("`scenarios` must not be empty")
        b_count = len(scenarios)
        n = max(0 if like is None else like.count, *(s.formation.count for s in scenarios))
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
        routes, slot = _routes(scenarios, None if like is None else like.routes)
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
            vehicles=VehicleParams.from_scenarios(
                scenarios, like is not None and like.vehicles is not None
            ),
            routes=routes,
            slot_velocity=slot,
        )


def _routes(
    scenarios: Sequence[Scenario], like: Routes | None = None
) -> tuple[Routes | None, NDArray[np.bool_] | None]:
    """The members' routes as a batch (a member without one: the line of its heading, not
    flown as a route), and which follow their slot's velocity; ``None`` when none has one
    (and ``like``, routes whose batch these rows join, is ``None``; else padded to its
    pieces)."""
    if like is None and all(s.leader.route is None for s in scenarios):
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
    return Routes.stack(paths, on, 0 if like is None else like.start.shape[1]), slot


def _take(obj: Any, members: NDArray[np.int64]) -> Any:
    """``obj`` (a batch dataclass, an array, a per-member tuple) at ``members``."""
    if isinstance(obj, np.ndarray):
        return obj[members]
    if isinstance(obj, tuple):
        return tuple(obj[i] for i in members.tolist())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        values = {f.name: _take(getattr(obj, f.name), members) for f in dataclasses.fields(obj)
                  if f.name != "steps"}  # fmt: skip
        return dataclasses.replace(obj, **values)
    return obj


def _misfit(dst: Any, src: Any, name: str) -> str | None:
    """Why ``src``'s rows cannot overwrite rows of ``dst`` (see :meth:`BatchParams.fits`)."""
    if dst is None or src is None:
        return None if dst is None and src is None else f"{name}: present in one batch only"
    if isinstance(dst, np.ndarray):
        if not isinstance(src, np.ndarray) or src.shape[1:] != dst.shape[1:]:
            return f"{name}: shape {getattr(src, 'shape', None)} against {dst.shape}"
        if src.dtype != dst.dtype or not dst.flags.writeable:
            return f"{name}: {src.dtype} against {dst.dtype}, or read-only"
        return None
    if isinstance(dst, tuple):  # per-member objects (airframes): kept when all the same
        same = all(x == dst[0] for x in (*dst, *src)) if dst else not src
        return None if same else f"{name}: per-member objects that differ"
    if dataclasses.is_dataclass(dst) and not isinstance(dst, type):
        for f in dataclasses.fields(dst):
            if f.name == "steps":
                continue
            why = _misfit(getattr(dst, f.name), getattr(src, f.name), f"{name}.{f.name}")
            if why is not None:
                return why
        return None
    return None if dst == src else f"{name}: {src!r} against {dst!r}"


def _put(dst: Any, src: Any, members: NDArray[np.int64]) -> None:
    """``src``'s rows into ``dst``'s rows ``members``, in place (see :func:`_misfit`)."""
    if isinstance(dst, np.ndarray):
        dst[members] = src
    elif dataclasses.is_dataclass(dst) and not isinstance(dst, type):
        for f in dataclasses.fields(dst):
            if f.name != "steps":
                _put(getattr(dst, f.name), getattr(src, f.name), members)

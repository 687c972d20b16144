"""Disturbances and faults between the world and the controller, and between the controller
and the vehicle, for any controller and any vehicle.

Contract: :class:`DisturbanceLayer` is created once per batch whose members have
``[disturbances]`` and holds every state carried from sample to sample (perception buffers,
gusts, the random generators, the extra recording and measures). The engine calls it at fixed
points of each sample ``k`` (docs/model.md, "Disturbances"):

1. :meth:`~DisturbanceLayer.begin`: which UAVs have failed (``active``: real and flying;
   ``present``: still in the formation — a ``remove``-failed UAV is not);
2. :meth:`~DisturbanceLayer.observe`: each UAV's view — its own noisy state and its delayed,
   lossy, noisy view of the leader and of the others (:mod:`~uavform.disturbances.perception`);
   obstacles are exact. The reference (flag, offsets, leader speed) is computed before, from
   the true state (the virtual leader is computed, not sensed);
3. the controller's command is zeroed for a failed UAV; :meth:`~DisturbanceLayer.wind_accel`
   gives the drag ``c_d (w − v)`` of the wind (constant plus Gauss–Markov gusts), which the
   vehicle adds to its applied acceleration;
4. :meth:`~DisturbanceLayer.finish`: after the vehicle's step, a failed UAV keeps its velocity
   (``hold``) or stays where it is (``remove``); then the gusts advance.

Random numbers: per member, ``SeedSequence(simulation.seed).spawn(3)`` gives the ``noise``,
``link`` and ``wind`` streams, each drawn in a fixed order, for the member's own UAVs only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.disturbance_batch import DisturbanceParams
from uavform.controllers.contract import Observation
from uavform.disturbances.perception import Perception
from uavform.disturbances.record import DisturbanceMetrics, DisturbanceRecording
from uavform.vehicles.contract import VehicleStep
from uavform.world.contract import World

__all__ = ["DisturbanceLayer"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


def _worst(err: Array, mask: Mask) -> Array:
    """Per member, the largest ``err`` where ``mask``, else 0: ``(B, …)`` → ``(B,)``."""
    return np.asarray(np.where(mask, err, 0.0).reshape(len(err), -1).max(axis=1))


class DisturbanceLayer:
    """The disturbance state of a batch ``P`` (which must have ``P.disturbances``), recording
    ``recorded`` samples. See the module docstring for the model."""

    def __init__(self, P: BatchParams, world: World, recorded: int) -> None:
        if P.disturbances is None:
            raise ValueError("`P` has no disturbances: run the plain model")
        D: DisturbanceParams = P.disturbances
        self.P, self.D, self.world = P, D, world
        b, n = P.batch, P.count
        self.counts = P.uav_mask.sum(axis=1).astype(np.int64)
        streams = [
            [np.random.default_rng(c) for c in np.random.SeedSequence(int(s)).spawn(3)]
            for s in D.seed
        ]
        self.wind_rngs = [s[2] for s in streams]
        self.perception = Perception(
            D, self.counts, n, [s[0] for s in streams], [s[1] for s in streams]
        )
        self.phi = np.exp(-P.dt / D.gust_time)
        self.gust_step = D.gust * np.sqrt(-np.expm1(-2.0 * P.dt / D.gust_time))
        self.gust = np.zeros((b, n, 3))
        for i in np.flatnonzero(D.has_wind):  # stationary from the start: g(0) ~ N(0, σ_g²)
            c = int(self.counts[i])
            self.gust[i, :c] = self.wind_rngs[i].standard_normal((c, 3)) * D.gust[i]
        self.rec = DisturbanceRecording(recorded, b, n)
        self.metrics = DisturbanceMetrics(P.steps_each, P.dt, D.fail_uav, D.fail_step)
        self.off_diag = ~np.eye(n, dtype=bool)
        self.failed = np.zeros((b, n), dtype=bool)
        self.removed = np.zeros((b, n), dtype=bool)

    def begin(self, k: int) -> tuple[Mask, Mask]:
        """The failures at sample ``k``: returns ``active`` (real, not failed) and ``present``
        (real, not removed), each ``(B, N)``."""
        D = self.D
        hit = np.arange(self.P.count)[None, :] == D.fail_uav[:, None]
        self.failed = np.asarray(hit & (k >= D.fail_step)[:, None])
        self.removed = self.failed & D.fail_remove[:, None]
        return self.P.uav_mask & ~self.failed, self.P.uav_mask & ~self.removed

    def observe(
        self, k: int, t: Array, p: Array, v: Array, p_l: Array, v_l: Array, masks: tuple[Mask, Mask]
    ) -> Observation:
        """Each UAV's view at sample ``k`` of the true state ``p`` m, ``v`` m/s ``(B, N, 3)``
        and of the leader ``p_l`` m, ``v_l`` m/s ``(B, 3)``; ``masks`` = (active, present)."""
        active, present = masks
        n = self.P.count
        view = self.perception.observe(k, p, v, p_l, v_l)
        return Observation(
            k=k,
            t=t,
            position=view.own_position,
            velocity=view.own_velocity,
            neighbour_position=view.seen_position[:, :, :n],
            neighbour_velocity=view.seen_velocity[:, :, :n],
            neighbour_mask=self.P.uav_mask[:, :, None] & present[:, None, :] & self.off_diag,
            leader_position=view.seen_position[:, :, n],
            leader_velocity=view.seen_velocity[:, :, n],
            active=active,
            world=self.world,
            exact=False,
        )

    def wind_accel(self, v: Array, active: Mask) -> Array:
        """The wind's drag acceleration ``c_d (w − v)`` m/s² ``(B, N, 3)`` on the active UAVs."""
        D = self.D
        wind = D.wind[:, None, :] + self.gust
        return np.asarray(np.where(active[..., None], D.drag[:, None, None] * (wind - v), 0.0))

    def _pairs(self, active: Mask) -> Mask:
        """The (observer, source) pairs the perceived measures count, ``(B, N, N)``: an
        active observer, another UAV still present."""
        present = self.P.uav_mask & ~self.removed
        return np.asarray(active[:, :, None] & present[:, None, :] & self.off_diag)

    def seen_separation(self, obs: Observation) -> Array:
        """The minimum separation as the controllers saw it at ``obs``, m ``(B,)`` (``NaN``:
        no pair): over the active observers and the sources still present."""
        pairs = self._pairs(obs.active)
        d_seen = np.linalg.norm(obs.position[:, :, None, :] - obs.neighbour_position, axis=-1)
        sep = np.where(pairs, d_seen, np.inf).min(axis=(1, 2))
        return np.asarray(np.where(np.isinf(sep), np.nan, sep))

    def measure(
        self,
        p: Array,
        p_l: Array,
        u: Array,
        obs: Observation,
        applied: Array,
        wind: Array,
        seen_separation: Array,
    ) -> None:
        """Feed the perceived-versus-true measures of sample ``obs.k`` to :attr:`metrics`.
        ``p`` m, ``u`` and ``applied`` (the vehicle's, zero for failed UAVs) and ``wind``
        m/s² ``(B, N, 3)``; ``p_l`` m ``(B, 3)``; ``seen_separation`` m ``(B,)``."""
        active, seen = obs.active, obs.neighbour_position
        pairs = self._pairs(active)
        clear = np.where(active, self.world.clearance(obs.position, obs.t), np.inf).min(axis=1)
        lead_err = np.linalg.norm(obs.leader_position - p_l[:, None, :], axis=-1)
        values = {
            "max_perception_error": _worst(np.linalg.norm(obs.position - p, axis=-1), active),
            "max_neighbour_perception_error": _worst(
                np.linalg.norm(seen - p[:, None, :, :], axis=-1), pairs
            ),
            "max_leader_perception_error": _worst(lead_err, active),
            "peak_wind_accel": _worst(np.linalg.norm(wind, axis=-1), active),
            "max_lag_error": _worst(np.linalg.norm(applied - u, axis=-1), active),
        }
        self.metrics.update(obs.k, values, seen_separation, clear)

    def record(
        self, slot: int, obs: Observation, applied: Array, wind: Array, seen_separation: Array
    ) -> None:
        """Store the current sample's disturbance arrays at recording slot ``slot``."""
        r = self.rec
        r.perceived_position[slot] = obs.position
        r.perceived_velocity[slot] = obs.velocity
        r.wind_accel[slot], r.applied_accel[slot] = wind, applied
        r.failed[slot], r.perceived_separation[slot] = self.failed, seen_separation

    def finish(self, p: Array, v: Array, step: VehicleStep) -> tuple[Array, Array]:
        """The state at ``k + 1`` after the vehicle's ``step`` from ``p`` m, ``v`` m/s: a
        failed UAV keeps its velocity, a removed one its position; then the gusts advance."""
        v_next = np.where(self.failed[..., None], v, step.velocity)
        p_held = np.where(
            self.failed[..., None], p + v_next * self.P.dt[:, None, None], step.position
        )
        p_next = np.where(self.removed[..., None], p, p_held)
        for i in np.flatnonzero(self.D.has_wind):
            c = int(self.counts[i])
            xi = self.wind_rngs[i].standard_normal((c, 3))
            self.gust[i, :c] = self.phi[i] * self.gust[i, :c] + self.gust_step[i] * xi
        return np.asarray(p_next), np.asarray(v_next)

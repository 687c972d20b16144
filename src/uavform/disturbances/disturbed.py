"""SPEC §1 with disturbances and faults: the numpy path :func:`uavform.engine.loop.run_batch` takes
when a member has a ``[disturbances]`` table.

Contract: :class:`Disturbed` is created once per batch and holds every state carried from one
sample to the next (perception buffers, gusts, the lagged acceleration, the random generators,
the extra recording and measures). The engine calls it at fixed points: :meth:`~Disturbed.sample`
(steps 1–4), :meth:`~Disturbed.mask_measures`, :meth:`~Disturbed.record` and
:meth:`~Disturbed.advance` (step 5). The model (see ``docs/robustness.md``):

- the restricted-space flag, the offsets and the leader speed use the leader's own, exact state
  (the virtual leader is computed, not sensed); the centre error ``e_c`` uses the true positions
  of the UAVs still in the formation;
- UAV ``i``'s command uses its own noisy state and its delayed, lossy, noisy view of the leader
  (``p_l``, ``v_l``) and of the other UAVs (:mod:`uavform.disturbances.perception`); obstacles are
  exact;
- the command passes through the actuator lag, then the wind's drag ``c_d (w − v)`` is added;
  the speed bounds of eq. 14 still apply to the result;
- a failed UAV gets no command; ``hold`` keeps its velocity, ``remove`` freezes and vanishes.

Random numbers: per member, ``SeedSequence(simulation.seed).spawn(3)`` gives the ``noise``,
``link`` and ``wind`` streams, each drawn in a fixed order, for the member's own UAVs only.
With every value zero the numbers are those of :mod:`uavform.engine.step_numpy` bit for bit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.disturbance_batch import DisturbanceParams
from uavform.disturbances.perception import Perception, View
from uavform.disturbances.record import DisturbanceMetrics, DisturbanceRecording
from uavform.engine.step_numpy import Sample
from uavform.model.forces import obstacle_clearance, obstacle_term
from uavform.model.formation import restricted_space, smooth_offsets, target_offsets
from uavform.model.geometry import clip_speed, min_pair_distance, offsets_to_world
from uavform.model.leader import centre_error, leader_speed
from uavform.model.perceived_terms import perceived_collision_term
from uavform.results.metrics import SampleMeasures, UavReducer, close_pairs

if TYPE_CHECKING:
    from uavform.controllers.variant_hooks import VariantHooks

__all__ = ["Disturbed"]

Array = NDArray[np.float64]


def _clearance(p: Array, P: BatchParams) -> Array:
    """Obstacle clearance ``min_j d_ij`` per UAV, m, ``(B, N)``; ``+inf`` without obstacles."""
    if not P.centers.shape[1]:
        return np.full(p.shape[:2], np.inf)
    d = obstacle_clearance(p, P.centers, P.radii)
    return np.asarray(np.where(P.mask[:, None, :], d, np.inf).min(axis=-1))


class Disturbed:
    """The disturbance state of a batch ``P`` (which must have ``P.disturbances``), recording
    ``recorded`` samples. See the module docstring for the model."""

    def __init__(self, P: BatchParams, recorded: int) -> None:
        if P.disturbances is None:
            raise ValueError("`P` has no disturbances: run the plain SPEC §1 path")
        D: DisturbanceParams = P.disturbances
        self.P, self.D = P, D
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
        lag = np.where(D.lag > 0.0, D.lag, 1.0)
        with np.errstate(over="ignore"):  # τ_a ≪ Δt: Δt/τ_a → inf, α → 1 (no lag)
            self.alpha = np.where(D.lag > 0.0, -np.expm1(-P.dt / lag), 1.0)  # exact, ZOH input
        self.accel = np.zeros((b, n, 3))  # the applied acceleration a(k−1); a(−1) = 0
        self.rec = DisturbanceRecording(recorded, b, n)
        self.metrics = DisturbanceMetrics(P.steps_each, P.dt, D.fail_uav, D.fail_step)
        self.off_diag = ~np.eye(n, dtype=bool)
        # set by sample(), read by the calls that follow it in the same sample
        self.view: View | None = None
        self.failed = np.zeros((b, n), dtype=bool)
        self.removed = np.zeros((b, n), dtype=bool)
        self.applied = np.zeros((b, n, 3))
        self.tracking = np.zeros((b, n, 3))
        self.wind_accel = np.zeros((b, n, 3))
        self.seen_separation = np.full(b, np.nan)

    def failed_at(self, k: int) -> NDArray[np.bool_]:
        """Which UAVs have failed by sample ``k``, ``(B, N)``."""
        D = self.D
        hit = np.arange(self.P.count)[None, :] == D.fail_uav[:, None]
        return np.asarray(hit & (k >= D.fail_step)[:, None])

    def sample(
        self,
        k: int,
        p: Array,
        v: Array,
        p_l: Array,
        o_prev: Array,
        hooks: VariantHooks | None = None,
    ) -> Sample:
        """Steps 1–4 of SPEC §1 at sample ``k`` with the disturbances; arguments and result
        as :func:`uavform.engine.step_numpy.sample` (``p`` m, ``v`` m/s ``(B, N, 3)``, ``p_l``
        ``(B, 3)``, ``o_prev`` ``(B, N, 3)``); ``command`` is zero for a failed UAV.
        ``hooks``: the ``[controller]`` variants — the flag from the true positions, the
        command from each UAV's own measured state."""
        P, D, n = self.P, self.D, self.P.count
        self.failed = self.failed_at(k)
        self.removed = self.failed & D.fail_remove[:, None]
        active = P.uav_mask & ~self.failed
        present = P.uav_mask & ~self.removed
        chi = restricted_space(p_l, P.centers, P.radii, P.d_f, P.d_r, P.d_u, P.det_range,
                               P.det_lateral)  # fmt: skip
        if hooks is not None:  # [controller] variants: formation-aware flag, switching mode
            chi = hooks.flag(p, p_l, chi)
        o_tar = target_offsets(chi, P.v_shape, P.single_file)
        o_leader = smooth_offsets(o_prev, o_tar, P.smoothing)
        o = offsets_to_world(o_leader, P.d_f, P.d_r, P.d_u)
        with np.errstate(invalid="ignore", divide="ignore"):  # no UAV left: e_c is 0
            e_c = np.where(active.any(axis=1), centre_error(p, p_l, o, active), 0.0)
        v_l = leader_speed(e_c, P.v_ref, P.lambda_s, P.e_th, P.e_scale)[:, None] * P.d_f
        view = self.perception.observe(k, p, v, p_l, v_l)
        own_p, own_v = view.own_position, view.own_velocity
        desired = view.seen_position[:, :, n] + o  # p̂_l as UAV i sees it, plus o_i
        track = P.kp[:, None, None] * (desired - own_p) + P.kv[:, None, None] * (
            view.seen_velocity[:, :, n] - own_v
        )
        pairs = P.uav_mask[:, :, None] & present[:, None, :]
        seen = view.seen_position[:, :, :n]
        f_obs = obstacle_term(own_p, P.centers, P.radii, P.k_obs, P.d_obs, P.d_min, P.d_r, P.mask)
        f_col = perceived_collision_term(own_p, seen, P.k_col, P.d_col, P.d_min, P.d_r, pairs)
        # [controller] variants (hooks): escape term, CBF-QP filter, acceleration limit
        u = (
            track + f_obs + f_col
            if hooks is None
            else hooks.command(own_p, own_v, track, f_obs, f_col)
        )
        u = np.where(active[..., None], u, 0.0)
        self.tracking = np.where(active[..., None], track, 0.0)
        a = self.alpha[:, None, None] * u + (1.0 - self.alpha[:, None, None]) * self.accel
        self.applied = np.where(active[..., None], a, 0.0)
        wind = D.wind[:, None, :] + self.gust
        self.wind_accel = np.where(active[..., None], D.drag[:, None, None] * (wind - v), 0.0)
        self.view = view
        self._measure(k, p, p_l, u, view, active, present)
        return Sample(
            mode=chi,
            offset_leader=o_leader,
            offset=o,
            centre_error=e_c,
            leader_velocity=v_l,
            command=u,
            min_separation=min_pair_distance(p, present),
            clearance=np.where(active, _clearance(p, P), np.inf),
        )

    def _measure(
        self,
        k: int,
        p: Array,
        p_l: Array,
        u: Array,
        view: View,
        active: NDArray[np.bool_],
        present: NDArray[np.bool_],
    ) -> None:
        """Feed the perceived-versus-true measures of sample ``k`` to :attr:`metrics`."""
        n = self.P.count
        seen = view.seen_position[:, :, :n]
        pairs = active[:, :, None] & present[:, None, :] & self.off_diag
        d_seen = np.linalg.norm(view.own_position[:, :, None, :] - seen, axis=-1)
        sep = np.where(pairs, d_seen, np.inf).min(axis=(1, 2))
        self.seen_separation = np.where(np.isinf(sep), np.nan, sep)
        clear = np.where(active, _clearance(view.own_position, self.P), np.inf).min(axis=1)

        def worst(err: Array, mask: NDArray[np.bool_]) -> Array:
            return np.asarray(np.where(mask, err, 0.0).reshape(len(err), -1).max(axis=1))

        lead_err = np.linalg.norm(view.seen_position[:, :, n] - p_l[:, None, :], axis=-1)
        values = {
            "max_perception_error": worst(np.linalg.norm(view.own_position - p, axis=-1), active),
            "max_neighbour_perception_error": worst(
                np.linalg.norm(seen - p[:, None, :, :], axis=-1), pairs
            ),
            "max_leader_perception_error": worst(lead_err, active),
            "peak_wind_accel": worst(np.linalg.norm(self.wind_accel, axis=-1), active),
            "max_lag_error": worst(np.linalg.norm(self.applied - u, axis=-1), active),
        }
        self.metrics.update(k, values, self.seen_separation, clear)

    def measures(
        self, reducer: UavReducer, p: Array, v: Array, desired: Array, s: Sample
    ) -> SampleMeasures:
        """The metrics' reductions of the current sample (``T = 1``), as the engine's plain
        path makes them, but: the tracking term is the one the controllers computed (from
        what they saw), a failed UAV's tracking errors are 0 (it tracks nothing, so it is no
        stall either) and a removed UAV is in no pair. ``p`` m, ``v`` m/s, ``desired`` m:
        ``(B, N, 3)``."""
        P = self.P
        keep = ~self.failed
        present = P.uav_mask & ~self.removed
        close = np.zeros(P.batch, dtype=np.int64)
        near = np.flatnonzero(s.min_separation < P.d_col)
        if near.size:
            close[near] = close_pairs(p[near], P.d_col[near], present[near])
        pos_err = np.linalg.norm(p - desired, axis=-1)
        vel_err = np.linalg.norm(v - s.leader_velocity[:, None, :], axis=-1)
        return reducer.reduce(
            np.linalg.norm(s.command, axis=-1)[None],
            np.linalg.norm(self.tracking, axis=-1)[None],
            np.linalg.norm(v, axis=-1)[None],
            np.where(keep, pos_err, 0.0)[None],
            np.where(keep, vel_err, 0.0)[None],
            s.clearance[None],
            s.min_separation[None],
            close[None],
            s.mode[None],
        )

    def record(self, slot: int) -> None:
        """Store the current sample's disturbance arrays at recording slot ``slot``."""
        assert self.view is not None  # sample() ran first
        r = self.rec
        r.perceived_position[slot] = self.view.own_position
        r.perceived_velocity[slot] = self.view.own_velocity
        r.wind_accel[slot], r.applied_accel[slot] = self.wind_accel, self.applied
        r.failed[slot], r.perceived_separation[slot] = self.failed, self.seen_separation

    def advance(self, p: Array, v: Array, p_l: Array, s: Sample) -> tuple[Array, Array, Array]:
        """Step 5 with lag, wind and failures: returns ``(p, v, p_l)`` at sample ``k+1``."""
        P = self.P
        dt = P.dt[:, None, None]
        v_next = clip_speed(v + (self.applied + self.wind_accel) * dt, P.v_min, P.v_max, P.d_f)
        v_next = np.where(self.failed[..., None], v, v_next)  # a failed UAV keeps its velocity
        p_next = np.where(self.removed[..., None], p, p + v_next * dt)  # a removed one stays put
        self.accel = self.applied
        for i in np.flatnonzero(self.D.has_wind):
            c = int(self.counts[i])
            xi = self.wind_rngs[i].standard_normal((c, 3))
            self.gust[i, :c] = self.phi[i] * self.gust[i, :c] + self.gust_step[i] * xi
        return p_next, v_next, p_l + s.leader_velocity * P.dt[:, None]

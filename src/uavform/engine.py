"""The sample-by-sample loop of SPEC §1 over a batch of scenarios, and its recording.

Contract: :func:`run_batch` advances ``B`` scenarios together, composing the pure terms of
:mod:`uavform.formation`, :mod:`uavform.leader` and :mod:`uavform.forces` in the order SPEC §1
fixes; :func:`simulate` is a batch of one. One run is a batch of one: there is no second copy
of the physics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.forces import collision_term, obstacle_term, tracking_term
from uavform.formation import restricted_space, smooth_offsets, target_offsets
from uavform.geometry import clip_speed, offsets_to_world
from uavform.leader import centre_error, leader_speed
from uavform.params import BatchParams
from uavform.run import Run
from uavform.scenario import Scenario

__all__ = ["Recording", "run_batch", "simulate"]

Array = NDArray[np.float64]

#: Called as ``progress(done, total)`` every few hundred samples.
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Recording:
    """Every sample of a batch, time first: ``(K+1, B, N, 3)`` for UAV arrays, ``(K+1, B, 3)``
    for the leader, ``(K+1, B)`` for ``mode`` (χ) and ``centre_error`` (m). Units SI."""

    position: Array
    velocity: Array
    command: Array
    offset: Array
    leader_position: Array
    leader_velocity: Array
    mode: NDArray[np.bool_]
    centre_error: Array


def run_batch(params: BatchParams, progress: Progress | None = None) -> Recording:
    """Run SPEC §1 for every scenario in ``params`` and record every sample ``k = 0 … K``."""
    P = params
    K, B, N = P.steps, P.batch, P.count
    rec = Recording(
        position=np.empty((K + 1, B, N, 3)),
        velocity=np.empty((K + 1, B, N, 3)),
        command=np.empty((K + 1, B, N, 3)),
        offset=np.empty((K + 1, B, N, 3)),
        leader_position=np.empty((K + 1, B, 3)),
        leader_velocity=np.empty((K + 1, B, 3)),
        mode=np.empty((K + 1, B), dtype=bool),
        centre_error=np.empty((K + 1, B)),
    )
    p_l = P.start.copy()
    p = p_l[:, None, :] + offsets_to_world(P.v_shape, P.d_f, P.d_r, P.d_u)
    v = np.broadcast_to(P.v_ref[:, None, None] * P.d_f[:, None, :], (B, N, 3)).copy()
    o_prev = P.v_shape
    dt = P.dt[:, None, None]
    for k in range(K + 1):
        chi = restricted_space(
            p_l, P.centers, P.radii, P.d_f, P.d_r, P.d_u, P.det_range, P.det_lateral
        )
        o_leader = smooth_offsets(
            o_prev, target_offsets(chi, P.v_shape, P.single_file), P.smoothing
        )
        o = offsets_to_world(o_leader, P.d_f, P.d_r, P.d_u)
        desired = p_l[:, None, :] + o
        e_c = centre_error(p, p_l, o)
        v_l = leader_speed(e_c, P.v_ref, P.lambda_s, P.e_th, P.e_scale)[:, None] * P.d_f
        u = (
            tracking_term(p, v, desired, v_l, P.kp, P.kv)
            + obstacle_term(p, P.centers, P.radii, P.k_obs, P.d_obs, P.d_min, P.d_r, P.mask)
            + collision_term(p, P.k_col, P.d_col, P.d_min, P.d_r)
        )
        rec.position[k], rec.velocity[k], rec.command[k], rec.offset[k] = p, v, u, o
        rec.leader_position[k], rec.leader_velocity[k] = p_l, v_l
        rec.mode[k], rec.centre_error[k] = chi, e_c
        if k < K:
            v = clip_speed(v + u * dt, P.v_min, P.v_max, P.d_f)
            p = p + v * dt
            p_l = p_l + v_l * P.dt[:, None]
        o_prev = o_leader
        if progress is not None and (k % 250 == 0 or k == K):
            progress(k + 1, K + 1)
    return rec


def runs_from_recording(rec: Recording, scenarios: list[Scenario]) -> list[Run]:
    """Split a batch recording into one :class:`Run` per scenario (contiguous copies)."""
    out = []
    for b, sc in enumerate(scenarios):
        out.append(
            Run(
                scenario=sc,
                t=np.arange(sc.steps + 1, dtype=np.float64) * sc.simulation.dt,
                position=np.ascontiguousarray(rec.position[:, b]),
                velocity=np.ascontiguousarray(rec.velocity[:, b]),
                command=np.ascontiguousarray(rec.command[:, b]),
                offset=np.ascontiguousarray(rec.offset[:, b]),
                leader_position=np.ascontiguousarray(rec.leader_position[:, b]),
                leader_velocity=np.ascontiguousarray(rec.leader_velocity[:, b]),
                mode=np.ascontiguousarray(rec.mode[:, b]),
                centre_error=np.ascontiguousarray(rec.centre_error[:, b]),
            )
        )
    return out


def simulate(scenario: Scenario, progress: Progress | None = None) -> Run:
    """Simulate one scenario (a batch of one) and return its :class:`~uavform.run.Run`.

    ``progress``, when given, is called as ``progress(samples_done, samples_total)``.
    """
    rec = run_batch(BatchParams.from_scenarios([scenario]), progress)
    return runs_from_recording(rec, [scenario])[0]

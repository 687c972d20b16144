"""One sample of SPEC §1 for a batch, composed from the pure numpy terms.

Contract: :func:`sample` computes steps 1–4 of SPEC §1 at sample ``k`` from the state
(positions, velocities, leader position, previous offsets) and :func:`advance` applies step 5.
Both take the batch axis first and honour the masks of :class:`~uavform.config.batch.BatchParams`.
This is the reference path; a compiled backend must give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.model.forces import collision_term, obstacle_clearance, obstacle_term, tracking_term
from uavform.model.formation import restricted_space, smooth_offsets, target_offsets
from uavform.model.geometry import clip_speed, min_pair_distance, offsets_to_world
from uavform.model.leader import centre_error, leader_speed

if TYPE_CHECKING:
    from uavform.controllers.variant_hooks import VariantHooks

__all__ = ["Sample", "advance", "sample"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Sample:
    """What sample ``k`` computes, batch first (SI units).

    ``mode`` χ ``(B,)``; ``offset_leader`` O(k) in the leader frame and ``offset`` in the world
    frame ``(B, N, 3)`` m; ``centre_error`` ``(B,)`` m; ``leader_velocity`` ``(B, 3)`` m/s;
    ``command`` u ``(B, N, 3)`` m/s²; and two measures of the state: ``min_separation``
    ``(B,)`` m (``NaN`` for fewer than two UAVs) and ``clearance`` ``(B, N)`` m (``+inf``
    without obstacles).
    """

    mode: NDArray[np.bool_]
    offset_leader: Array
    offset: Array
    centre_error: Array
    leader_velocity: Array
    command: Array
    min_separation: Array
    clearance: Array


def sample(
    P: BatchParams,
    p: Array,
    v: Array,
    p_l: Array,
    o_prev: Array,
    hooks: VariantHooks | None = None,
) -> Sample:
    """Steps 1–4 of SPEC §1 at one sample.

    ``p`` m, ``v`` m/s: ``(B, N, 3)``; ``p_l`` m ``(B, 3)``; ``o_prev`` = O(k−1), m, leader
    frame, ``(B, N, 3)``. ``hooks``: the ``[controller]`` variants (``None``: SPEC §1 as it
    is). Returns the :class:`Sample`.
    """
    chi = restricted_space(p_l, P.centers, P.radii, P.d_f, P.d_r, P.d_u, P.det_range, P.det_lateral)
    if hooks is not None:  # [controller] variants: formation-aware flag, switching mode
        chi = hooks.flag(p, p_l, chi)
    o_leader = smooth_offsets(o_prev, target_offsets(chi, P.v_shape, P.single_file), P.smoothing)
    o = offsets_to_world(o_leader, P.d_f, P.d_r, P.d_u)
    desired = p_l[:, None, :] + o
    e_c = centre_error(p, p_l, o, P.uav_mask)
    v_l = leader_speed(e_c, P.v_ref, P.lambda_s, P.e_th, P.e_scale)[:, None] * P.d_f
    track = tracking_term(p, v, desired, v_l, P.kp, P.kv)
    f_obs = obstacle_term(p, P.centers, P.radii, P.k_obs, P.d_obs, P.d_min, P.d_r, P.mask)
    f_col = collision_term(p, P.k_col, P.d_col, P.d_min, P.d_r, P.uav_mask)
    # [controller] variants (hooks): escape term, CBF-QP filter, acceleration limit
    u = track + f_obs + f_col if hooks is None else hooks.command(p, v, track, f_obs, f_col)
    if P.centers.shape[1]:
        d = obstacle_clearance(p, P.centers, P.radii)
        clearance = np.where(P.mask[:, None, :], d, np.inf).min(axis=-1)
    else:
        clearance = np.full(p.shape[:2], np.inf)
    return Sample(
        mode=chi,
        offset_leader=o_leader,
        offset=o,
        centre_error=e_c,
        leader_velocity=v_l,
        command=u,
        min_separation=min_pair_distance(p, P.uav_mask),
        clearance=clearance,
    )


def advance(
    P: BatchParams, p: Array, v: Array, p_l: Array, s: Sample
) -> tuple[Array, Array, Array]:
    """Step 5 of SPEC §1: the speed-bounded update to sample ``k+1``; returns ``(p, v, p_l)``."""
    dt = P.dt[:, None, None]
    v_next = clip_speed(v + s.command * dt, P.v_min, P.v_max, P.d_f)
    return p + v_next * dt, v_next, p_l + s.leader_velocity * P.dt[:, None]

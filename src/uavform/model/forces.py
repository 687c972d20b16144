"""The three terms of the command (eqs. 8–13) and the obstacle potential they derive from.

Contract: pure functions on batched arrays — positions ``(B, N, 3)`` in, accelerations
``(B, N, 3)`` (m/s²) out; gains and distances per batch member, shape ``(B,)``; no state.
Degenerate directions follow docs/model.md: a UAV at an obstacle centre is pushed along ``d_r``;
two coincident UAVs ``i < m`` are pushed along ``+d_r`` and ``−d_r`` with ``d_im = d_min``.
A repulsion magnitude is capped at :data:`MAX_REPULSION` so that it stays finite.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MAX_REPULSION",
    "collision_term",
    "exact_views",
    "obstacle_potential",
    "obstacle_term",
    "tracking_term",
]

Array = NDArray[np.float64]

#: Ceiling on a repulsion magnitude, m/s². Far above anything a flyable scenario reaches (the
#: paper peaks near 10³), it only stops ``1/d³`` overflowing to ``inf`` (then ``NaN`` in the
#: speed clip) when two UAVs are a hair apart or ``d_min`` is absurdly small.
MAX_REPULSION = 1e100


def _repulsion(gain: Array, d: Array, reach: Array) -> Array:
    """``gain (1/d − 1/reach) / d²``, capped at :data:`MAX_REPULSION`; ``d > 0``."""
    with np.errstate(over="ignore"):
        mag = gain * (1.0 / d - 1.0 / reach) / d**2
    return np.minimum(mag, MAX_REPULSION)


def tracking_term(
    positions: Array, velocities: Array, desired: Array, leader_vel: Array, kp: Array, kv: Array
) -> Array:
    """``F_track = K_p (p_i^d − p_i) + K_v (v_l − v_i)`` (eq. 8).

    ``positions, desired``: m, ``(B, N, 3)``; ``velocities``: m/s, ``(B, N, 3)``;
    ``leader_vel``: m/s, ``(B, 3)``, or ``(B, N, 3)`` when each UAV holds its own view of the
    leader; ``kp`` 1/s², ``kv`` 1/s: ``(B,)``. Returns m/s², ``(B, N, 3)``.
    """
    lead = leader_vel[:, None, :] if leader_vel.ndim == 2 else leader_vel
    return kp[:, None, None] * (desired - positions) + kv[:, None, None] * (lead - velocities)


def obstacle_term(
    distance: Array,
    normal: Array,
    k_obs: Array,
    d_obs: Array,
    d_min: Array,
    mask: NDArray[np.bool_] | None = None,
) -> Array:
    """Regularised APF obstacle repulsion (eqs. 9–10, 13) from the world's surface geometry.

    Each obstacle with ``d_ij < d_obs`` adds ``K_obs (1/d_reg − 1/d_obs) / d_reg² · n_ij`` with
    ``d_reg = max(d_ij, d_min)``. ``distance`` ``d_ij`` m ``(B, N, M)`` and ``normal``
    ``n_ij`` ``(B, N, M, 3)`` as :meth:`uavform.world.contract.World.surface` gives them;
    ``k_obs`` m⁴/s², ``d_obs`` m, ``d_min`` m: ``(B,)``; ``mask`` ``(B, M)`` marks real
    obstacles (``None``: all). Returns m/s², ``(B, N, 3)``.
    """
    d_reg = np.maximum(distance, d_min[:, None, None])
    mag = _repulsion(k_obs[:, None, None], d_reg, d_obs[:, None, None])
    active = distance < d_obs[:, None, None]
    if mask is not None:
        active &= mask[:, None, :]
    mag = np.where(active, mag, 0.0)
    return np.asarray(np.einsum("bnm,bnmi->bni", mag, normal))


def obstacle_potential(
    distance: Array, k_obs: Array, d_obs: Array, mask: NDArray[np.bool_] | None = None
) -> Array:
    """Obstacle potential ``U = Σ_j K_obs/2 (1/d_ij − 1/d_obs)²`` over ``d_ij < d_obs``, m²/s².

    Defined where every ``d_ij > 0``; :func:`obstacle_term` is ``−∇U`` wherever
    ``d_ij ≥ d_min`` (for a sphere, whose ``∇d_ij`` is ``n_ij``). ``distance`` m
    ``(B, N, M)``; ``k_obs`` m⁴/s², ``d_obs`` m ``(B,)``; ``mask`` ``(B, M)``. Returns
    ``(B, N)``.
    """
    near = distance < d_obs[:, None, None]
    if mask is not None:
        near &= mask[:, None, :]
    inv = np.where(near, 1.0 / distance - 1.0 / d_obs[:, None, None], 0.0)
    return np.asarray(0.5 * k_obs[:, None] * np.sum(inv**2, axis=-1))


def exact_views(
    positions: Array, uav_mask: NDArray[np.bool_] | None = None
) -> tuple[Array, NDArray[np.bool_]]:
    """Every UAV's exact view of the others: ``seen`` ``(B, N, N, 3)`` m (a read-only
    broadcast of ``positions`` ``(B, N, 3)``, no copy) and the pairs that count ``(B, N, N)``
    (two different UAVs, both real; ``uav_mask`` ``(B, N)``, ``None``: all)."""
    b, n = positions.shape[:2]
    seen = np.broadcast_to(positions[:, None, :, :], (b, n, n, 3))
    others = ~np.eye(n, dtype=bool)[None]
    if uav_mask is None:
        return seen, np.broadcast_to(others, (b, n, n)).copy()
    return seen, np.asarray(uav_mask[:, :, None] & uav_mask[:, None, :] & others)


def collision_term(
    own: Array,
    seen: Array,
    k_col: Array,
    d_col: Array,
    d_min: Array,
    d_r: Array,
    pair_mask: NDArray[np.bool_],
) -> Array:
    """Inter-UAV repulsion (eqs. 11–12), each UAV pushed from where it sees the others.

    ``own`` ``(B, N, 3)`` m: each UAV's own position; ``seen`` ``(B, N, N, 3)`` m:
    ``[b, i, m]`` where UAV ``i`` holds UAV ``m`` to be (:func:`exact_views` when exact);
    ``k_col`` m⁴/s², ``d_col`` m, ``d_min`` m: ``(B,)``; ``d_r`` ``(B, 3)``; ``pair_mask``
    ``(B, N, N)`` marks the pairs (observer, source) that count. Each counted ``m ≠ i`` with
    ``d_im < d_col`` adds ``K_col (1/d_im − 1/d_col) / d_im² · n_im``; coincident UAVs are
    pushed along ``±d_r`` with ``d_im = d_min`` (docs/model.md). Returns m/s², ``(B, N, 3)``; with
    exact views the forces are equal and opposite pairwise and sum to zero.
    """
    n = own.shape[1]
    diff = own[:, :, None, :] - seen
    dist = np.sqrt(np.einsum("bnmi,bnmi->bnm", diff, diff))
    off_diag = ~np.eye(n, dtype=bool)
    coincident = (dist == 0.0) & off_diag
    sign = np.where(np.arange(n)[:, None] < np.arange(n)[None, :], 1.0, -1.0)
    normal = diff / np.where(dist == 0.0, 1.0, dist)[..., None]
    normal = np.where(coincident[..., None], sign[None, :, :, None] * d_r[:, None, None, :], normal)
    d_eff = np.where(coincident, d_min[:, None, None], dist)
    d_safe = np.where(d_eff == 0.0, 1.0, d_eff)
    mag = _repulsion(k_col[:, None, None], d_safe, d_col[:, None, None])
    active = (dist < d_col[:, None, None]) & off_diag & pair_mask
    mag = np.where(active, mag, 0.0)
    return np.asarray(np.einsum("bnm,bnmi->bni", mag, normal))

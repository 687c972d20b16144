"""The three terms of the command (eqs. 8–13) and the obstacle potential they derive from.

Contract: pure functions on batched arrays — positions ``(B, N, 3)`` in, accelerations
``(B, N, 3)`` (m/s²) out; gains and distances per batch member, shape ``(B,)``; no state.
Degenerate directions follow SPEC §1: a UAV at an obstacle centre is pushed along ``d_r``;
two coincident UAVs ``i < m`` are pushed along ``+d_r`` and ``−d_r`` with ``d_im = d_min``.
A repulsion magnitude is capped at :data:`MAX_REPULSION` so that it stays finite.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MAX_REPULSION",
    "collision_term",
    "obstacle_clearance",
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
    ``leader_vel``: m/s, ``(B, 3)``; ``kp`` 1/s², ``kv`` 1/s: ``(B,)``. Returns m/s², ``(B, N, 3)``.
    """
    return kp[:, None, None] * (desired - positions) + kv[:, None, None] * (
        leader_vel[:, None, :] - velocities
    )


def _surface_geometry(
    positions: Array, centers: Array, radii: Array, d_r: Array
) -> tuple[Array, Array]:
    """Surface distances ``d_ij`` ``(B, N, M)`` m and outward unit normals ``(B, N, M, 3)``."""
    diff = positions[:, :, None, :] - centers[:, None, :, :]
    dist = np.sqrt(np.einsum("bnmi,bnmi->bnm", diff, diff))
    at_centre = dist == 0.0
    normal = diff / np.where(at_centre, 1.0, dist)[..., None]
    normal = np.where(at_centre[..., None], d_r[:, None, None, :], normal)
    return dist - radii[:, None, :], normal


def obstacle_term(
    positions: Array,
    centers: Array,
    radii: Array,
    k_obs: Array,
    d_obs: Array,
    d_min: Array,
    d_r: Array,
    mask: NDArray[np.bool_] | None = None,
) -> Array:
    """Regularised APF obstacle repulsion (eqs. 9–10, 13).

    Each obstacle with ``d_ij < d_obs`` adds ``K_obs (1/d_reg − 1/d_obs) / d_reg² · n_ij`` with
    ``d_reg = max(d_ij, d_min)``. ``positions`` m ``(B, N, 3)``; ``centers`` m ``(B, M, 3)``;
    ``radii`` m ``(B, M)``; ``k_obs`` m⁴/s², ``d_obs`` m, ``d_min`` m: ``(B,)``; ``d_r``
    ``(B, 3)``; ``mask`` ``(B, M)`` marks real obstacles (``None``: all). Returns m/s²,
    ``(B, N, 3)``.
    """
    d, normal = _surface_geometry(positions, centers, radii, d_r)
    d_reg = np.maximum(d, d_min[:, None, None])
    mag = _repulsion(k_obs[:, None, None], d_reg, d_obs[:, None, None])
    active = d < d_obs[:, None, None]
    if mask is not None:
        active &= mask[:, None, :]
    mag = np.where(active, mag, 0.0)
    return np.asarray(np.einsum("bnm,bnmi->bni", mag, normal))


def obstacle_potential(
    positions: Array, centers: Array, radii: Array, k_obs: Array, d_obs: Array
) -> Array:
    """Obstacle potential ``U = Σ_j K_obs/2 (1/d_ij − 1/d_obs)²`` over ``d_ij < d_obs``, m²/s².

    Defined where every ``d_ij > 0``; ``obstacle_term`` is ``−∇U`` wherever ``d_ij ≥ d_min``.
    Shapes as in :func:`obstacle_term`. Returns ``(B, N)``.
    """
    diff = positions[:, :, None, :] - centers[:, None, :, :]
    d = np.linalg.norm(diff, axis=-1) - radii[:, None, :]
    inv = np.where(d < d_obs[:, None, None], 1.0 / d - 1.0 / d_obs[:, None, None], 0.0)
    return np.asarray(0.5 * k_obs[:, None] * np.sum(inv**2, axis=-1))


def obstacle_clearance(positions: Array, centers: Array, radii: Array) -> Array:
    """Surface distances ``d_ij = ‖p_i − c_j‖ − ρ_j``, m. Shapes ``(…, N, 3)``, ``(…, M, 3)``,
    ``(…, M)`` → ``(…, N, M)``."""
    diff = positions[..., :, None, :] - centers[..., None, :, :]
    return np.asarray(np.linalg.norm(diff, axis=-1) - radii[..., None, :])


def collision_term(
    positions: Array,
    k_col: Array,
    d_col: Array,
    d_min: Array,
    d_r: Array,
    uav_mask: NDArray[np.bool_] | None = None,
) -> Array:
    """Inter-UAV repulsion (eqs. 11–12).

    Each other UAV ``m`` with ``d_im < d_col`` adds ``K_col (1/d_im − 1/d_col) / d_im² · n_im``.
    ``positions`` m ``(B, N, 3)``; ``k_col`` m⁴/s², ``d_col`` m, ``d_min`` m: ``(B,)``;
    ``d_r`` ``(B, 3)``; ``uav_mask`` ``(B, N)`` marks real UAVs (``None``: all). Returns m/s²,
    ``(B, N, 3)``. Equal and opposite pairwise, so the forces sum to zero over the group.
    """
    n = positions.shape[1]
    diff = positions[:, :, None, :] - positions[:, None, :, :]
    dist = np.sqrt(np.einsum("bnmi,bnmi->bnm", diff, diff))
    off_diag = ~np.eye(n, dtype=bool)
    coincident = (dist == 0.0) & off_diag
    sign = np.where(np.arange(n)[:, None] < np.arange(n)[None, :], 1.0, -1.0)
    normal = diff / np.where(dist == 0.0, 1.0, dist)[..., None]
    normal = np.where(coincident[..., None], sign[None, :, :, None] * d_r[:, None, None, :], normal)
    d_eff = np.where(coincident, d_min[:, None, None], dist)
    d_safe = np.where(d_eff == 0.0, 1.0, d_eff)
    mag = _repulsion(k_col[:, None, None], d_safe, d_col[:, None, None])
    active = (dist < d_col[:, None, None]) & off_diag
    if uav_mask is not None:
        active &= uav_mask[:, :, None] & uav_mask[:, None, :]
    mag = np.where(active, mag, 0.0)
    return np.asarray(np.einsum("bnm,bnmi->bni", mag, normal))

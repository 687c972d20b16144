"""The virtual leader's adaptive speed (eqs. 1–3).

Contract: pure functions on batched arrays (leading axis ``B``); SI units; no state.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["centre_error", "leader_speed"]

Array = NDArray[np.float64]


def centre_error(
    positions: Array, leader_pos: Array, offsets: Array, uav_mask: NDArray[np.bool_] | None = None
) -> Array:
    """Formation-centre error ``e_c = ‖p_c − p_c^d‖`` (eq. 2).

    ``p_c = mean_i p_i`` and ``p_c^d = p_l + mean_i o_i``, means over the real UAVs.
    ``positions`` and world-frame ``offsets``: m, shape ``(B, N, 3)``; ``leader_pos``: m,
    ``(B, 3)``; ``uav_mask`` ``(B, N)`` marks real UAVs (``None``: all). Returns m, ``(B,)``.
    """
    if uav_mask is None:
        count = np.full(positions.shape[:1], positions.shape[1], dtype=np.float64)
        p_sum, o_sum = positions.sum(axis=1), offsets.sum(axis=1)
    else:
        count = uav_mask.sum(axis=1).astype(np.float64)
        m = uav_mask[..., None]
        p_sum = np.where(m, positions, 0.0).sum(axis=1)
        o_sum = np.where(m, offsets, 0.0).sum(axis=1)
    diff = p_sum / count[:, None] - (leader_pos + o_sum / count[:, None])
    return np.asarray(np.sqrt(np.einsum("bi,bi->b", diff, diff)))


def leader_speed(
    e_c: Array, v_ref: Array, lambda_s: Array, threshold: Array, scale: Array
) -> Array:
    """Leader speed ``v_l^s = v_ref exp(−λ_s max(0, e_c − E_th) / L)`` (eq. 3).

    ``e_c`` m, ``v_ref`` m/s, ``lambda_s`` 1, ``threshold`` (E_th) m, ``scale`` (L) m: all
    shape ``(B,)``. Returns m/s, shape ``(B,)``.
    """
    return np.asarray(v_ref * np.exp(-lambda_s * np.maximum(0.0, e_c - threshold) / scale))

"""Frames and vector helpers shared by the controller terms.

Contract: pure functions on arrays with any leading axes ``(…, 3)``; SI units; no state.
The leader frame is ``d_f`` (forward, horizontal), ``d_u = (0, 0, 1)`` (up) and
``d_r = d_u × d_f`` (lateral, pointing **left**); offsets are ``(forward, left, up)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["clip_speed", "leader_frame", "min_pair_distance", "offsets_to_world"]

Array = NDArray[np.float64]


def leader_frame(heading: Array) -> tuple[Array, Array, Array]:
    """Unit vectors ``(d_f, d_r, d_u)`` of the leader frame.

    ``heading``: horizontal forward direction, shape ``(…, 3)``, unit length (the scenario
    normalises it). Returns three arrays of shape ``(…, 3)``.
    """
    d_f = np.asarray(heading, dtype=np.float64)
    d_u = np.zeros_like(d_f)
    d_u[..., 2] = 1.0
    d_r = np.cross(d_u, d_f)
    return d_f, d_r, d_u


def offsets_to_world(offsets: Array, d_f: Array, d_r: Array, d_u: Array) -> Array:
    """Map leader-frame offsets to the world frame: ``o = o_f d_f + o_l d_r + o_u d_u``.

    ``offsets``: m, shape ``(…, N, 3)``; ``d_f, d_r, d_u``: shape ``(…, 3)`` (broadcast over N).
    Returns world-frame offsets, m, shape ``(…, N, 3)``.
    """
    o = np.asarray(offsets, dtype=np.float64)
    return (
        o[..., 0:1] * d_f[..., None, :]
        + o[..., 1:2] * d_r[..., None, :]
        + o[..., 2:3] * d_u[..., None, :]
    )


def clip_speed(w: Array, v_min: Array, v_max: Array, d_f: Array) -> Array:
    """Scale each velocity so that its norm lies in ``[v_min, v_max]`` (eq. 14).

    ``w``: m/s, shape ``(B, N, 3)``; ``v_min, v_max``: m/s, shape ``(B,)``; ``d_f``: ``(B, 3)``.
    A zero ``w`` becomes ``v_min d_f``. Returns m/s, shape ``(B, N, 3)``.
    """
    speed = np.sqrt(np.einsum("...i,...i->...", w, w))
    zero = speed == 0.0
    safe = np.where(zero, 1.0, speed)
    target = np.clip(speed, v_min[:, None], v_max[:, None])
    scaled = w * (target / safe)[..., None]
    fallback = v_min[:, None, None] * d_f[:, None, :]
    return np.where(zero[..., None], fallback, scaled)


def min_pair_distance(positions: Array, mask: NDArray[np.bool_] | None = None) -> Array:
    """Smallest distance between two UAVs, ``min_{i<m} ‖p_i − p_m‖``, m.

    ``positions``: m, ``(…, N, 3)``; ``mask`` ``(…, N)`` marks real UAVs (``None``: all).
    Returns ``(…)``; ``NaN`` where fewer than two UAVs are real.
    """
    n = positions.shape[-2]
    lead = positions.shape[:-2]
    if n < 2:
        return np.full(lead, np.nan)
    iu = np.triu_indices(n, k=1)
    diff = positions[..., iu[0], :] - positions[..., iu[1], :]
    d = np.sqrt(np.einsum("...i,...i->...", diff, diff))
    if mask is not None:
        d = np.where(mask[..., iu[0]] & mask[..., iu[1]], d, np.inf)
    out = d.min(axis=-1)
    return np.where(np.isinf(out), np.nan, out)

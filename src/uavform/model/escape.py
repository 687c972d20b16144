"""Two command variants beyond the paper: the APF escape term and the acceleration limit.

Contract: pure functions on batched arrays — ``(B, N, 3)`` in, ``(B, N, 3)`` out, m/s²; gains
and bounds per batch member ``(B,)``; no state. Formulas in docs/model.md ("Escape term",
"Acceleration limit").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["COLLINEAR_TOL", "escape_term", "limit_accel"]

Array = NDArray[np.float64]

#: ``‖t‖ / ‖F_track‖`` below which tracking and repulsion count as collinear (head-on): the
#: escape direction then turns the repulsion about the vertical instead.
COLLINEAR_TOL = 1e-6


def _dot(a: Array, b: Array) -> Array:
    return np.asarray(np.einsum("...i,...i->...", a, b))


def escape_term(track: Array, repulsion: Array, gain: Array, d_r: Array, d_u: Array) -> Array:
    """Tangential escape ``F_esc = k_esc ‖F_rep‖ max(0, −cos θ) ê`` where repulsion opposes
    tracking.

    ``θ`` is the angle between ``F_track`` and ``F_rep``; ``ê`` is the unit part of
    ``F_track`` perpendicular to ``F_rep`` (the side on which the goal lies, so the UAV slides
    round the obstacle rather than into it), or — when the two are collinear, the head-on case
    — ``d_u × F̂_rep`` (turned about the vertical; ``d_r`` if ``F_rep`` is vertical). Zero where
    either term is zero or ``cos θ ≥ 0``. ``track``, ``repulsion``: m/s², ``(B, N, 3)``;
    ``gain`` (k_esc, 1) ``(B,)``; ``d_r``, ``d_u`` ``(B, 3)``. Returns m/s², ``(B, N, 3)``.
    """
    rep_norm = np.sqrt(_dot(repulsion, repulsion))
    track_norm = np.sqrt(_dot(track, track))
    live = (rep_norm > 0.0) & (track_norm > 0.0)
    n = repulsion / np.where(live, rep_norm, 1.0)[..., None]
    cos = np.where(live, _dot(track, n) / np.where(live, track_norm, 1.0), 0.0)
    tangent = track - _dot(track, n)[..., None] * n
    t_norm = np.sqrt(_dot(tangent, tangent))
    collinear = t_norm <= COLLINEAR_TOL * track_norm
    turned = np.cross(np.broadcast_to(d_u[:, None, :], n.shape), n)
    turned_norm = np.sqrt(_dot(turned, turned))
    vertical = turned_norm <= COLLINEAR_TOL
    turned = np.where(
        vertical[..., None],
        np.broadcast_to(d_r[:, None, :], n.shape),
        turned / np.where(vertical, 1.0, turned_norm)[..., None],
    )
    e = np.where(
        collinear[..., None], turned, tangent / np.where(collinear, 1.0, t_norm)[..., None]
    )
    mag = gain[:, None] * rep_norm * np.maximum(0.0, -cos)
    return np.asarray(np.where(live[..., None], mag[..., None] * e, 0.0))


def limit_accel(command: Array, accel_max: Array) -> Array:
    """Scale each command down to ``‖u_i‖ ≤ accel_max`` (direction kept); ``inf`` = no limit.

    ``command`` m/s² ``(B, N, 3)``; ``accel_max`` m/s² ``(B,)``. Returns m/s², ``(B, N, 3)``.
    """
    norm = np.sqrt(_dot(command, command))
    bound = accel_max[:, None]
    over = norm > bound
    scale = np.where(over, bound / np.where(over, norm, 1.0), 1.0)
    return np.asarray(command * scale[..., None])

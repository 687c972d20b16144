"""The terms of the airframe vehicles: the acceleration reference, the thrust command and its lag.

Contract (docs/vehicles.md, "The acceleration reference" and "Thrust-limited model"), numpy,
batch first, SI units:

- :func:`acceleration_reference`: the speed-governed, saturated acceleration an airframe is
  asked for, ``a_ref = sat((clip_speed(v + u Δt) − v)/Δt, a_lim)`` — the acceleration that
  gives the point mass's next velocity (eq. 14), held to ``‖a_ref‖ ≤ a_lim``.
- :func:`thrust_command`: the specific-thrust vector ``f = a_ref + g e_z`` limited to
  ``0 ≤ f_z ≤ T_max`` and ``‖f_xy‖ ≤ min(f_z tan θ_max, √(T_max² − f_z²))`` (altitude first).
- :func:`lag_thrust`: first-order lags, exact for a command held over the step, on the
  thrust's magnitude (``τ_T``) and on its direction (``τ_R``, renormalised).
- :func:`drag_accel`: ``−d_1 v − d_2 ‖v‖ v``.
- :func:`body_angles`: roll and pitch of a thrust direction at a yaw.

Both bounds hold after the lag: the magnitude and the direction move along a convex
combination of values inside their (convex) bounds.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.model.airframe import GRAVITY
from uavform.model.geometry import clip_speed

__all__ = [
    "acceleration_reference",
    "body_angles",
    "drag_accel",
    "lag_factor",
    "lag_thrust",
    "thrust_command",
    "tilt_angle",
]

Array = NDArray[np.float64]


def lag_factor(tau: Array, dt: Array) -> Array:
    """``α = 1 − exp(−Δt/τ)`` ``(B,)`` for time constants ``tau`` s and steps ``dt`` s
    ``(B,)``; ``τ = 0`` gives 1 (no lag)."""
    safe = np.where(tau > 0.0, tau, 1.0)
    with np.errstate(over="ignore"):
        return np.where(tau > 0.0, -np.expm1(-dt / safe), 1.0)


def acceleration_reference(
    v: Array, u: Array, dt: Array, bounds: tuple[Array, Array], d_f: Array, limit: Array
) -> Array:
    """``a_ref`` m/s² ``(B, N, 3)`` from velocity ``v`` m/s and command ``u`` m/s²
    ``(B, N, 3)``, steps ``dt`` s, speed ``bounds`` ``(v_min, v_max)`` m/s, headings ``d_f``
    ``(B, 3)`` and limits ``limit`` m/s² ``(B,)`` (see the module docstring)."""
    step = dt[:, None, None]
    v_next = clip_speed(v + u * step, bounds[0], bounds[1], d_f)
    a = (v_next - v) / step
    norm = np.linalg.norm(a, axis=-1, keepdims=True)
    lim = limit[:, None, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(norm > lim, lim / norm, 1.0)
    return a * scale


def thrust_command(a_ref: Array, thrust_max: Array, tilt_max: Array) -> Array:
    """The specific-thrust vector m/s² ``(B, N, 3)`` for ``a_ref`` m/s² ``(B, N, 3)``
    within ``thrust_max`` m/s² and ``tilt_max`` rad ``(B,)`` (see the module docstring)."""
    t_max = thrust_max[:, None]
    f_z = np.clip(a_ref[..., 2] + GRAVITY, 0.0, t_max)
    with np.errstate(invalid="ignore"):  # inf − inf where T_max is unbounded
        room = np.sqrt(np.maximum(t_max**2 - f_z**2, 0.0))
    room = np.where(np.isinf(t_max), np.inf, room)
    h_max = np.minimum(f_z * np.tan(tilt_max)[:, None], room)
    h = a_ref[..., :2]
    h_norm = np.linalg.norm(h, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(h_norm > h_max, h_max / h_norm, 1.0)
    return np.concatenate([h * scale[..., None], f_z[..., None]], axis=-1)


def lag_thrust(force: Array, command: Array, alpha_thrust: Array, alpha_tilt: Array) -> Array:
    """The specific thrust m/s² ``(B, N, 3)`` one step on from ``force`` toward ``command``
    (both ``(B, N, 3)``): magnitude by ``alpha_thrust``, direction by ``alpha_tilt`` ``(B,)``
    (see :func:`lag_factor`); a zero command keeps the direction."""
    mag, mag_cmd = np.linalg.norm(force, axis=-1), np.linalg.norm(command, axis=-1)
    a_t, a_r = alpha_thrust[:, None], alpha_tilt[:, None, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        b = np.where(mag[..., None] > 0, force / mag[..., None], [0.0, 0.0, 1.0])
        b_cmd = np.where(mag_cmd[..., None] > 0, command / mag_cmd[..., None], b)
    d = b + a_r * (b_cmd - b)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    along = np.maximum(np.einsum("...i,...i->...", command, d), 0.0)  # the command on d
    out: Array = (mag + a_t * (along - mag))[..., None] * d
    return out


def drag_accel(v: Array, linear: Array, quadratic: Array) -> Array:
    """``−d_1 v − d_2 ‖v‖ v`` m/s² ``(B, N, 3)`` at velocity ``v`` m/s ``(B, N, 3)``, with
    ``linear`` 1/s and ``quadratic`` 1/m ``(B,)``."""
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    out: Array = -(linear[:, None, None] + quadratic[:, None, None] * speed) * v
    return out


def body_angles(direction: Array, yaw: Array) -> tuple[Array, Array]:
    """Roll and pitch rad ``(B, N)`` of a body whose thrust axis is the unit ``direction``
    ``(B, N, 3)``, at ``yaw`` rad ``(B,)`` (Z-Y-X Euler angles: ``b_3 = R_z(ψ) R_y(θ)
    R_x(φ) e_z``)."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    x = c * direction[..., 0] + s * direction[..., 1]  # b_3 in the yawed frame
    y = -s * direction[..., 0] + c * direction[..., 1]
    roll = np.arcsin(np.clip(-y, -1.0, 1.0))
    pitch = np.arctan2(x, direction[..., 2])
    return roll, pitch


def tilt_angle(angles: Array) -> Array:
    """The thrust axis's angle from the vertical, rad ``(…)``, of Z-Y-X Euler ``angles`` rad
    ``(…, 3)`` (roll, pitch, yaw): ``acos(cos φ cos θ)``."""
    c = np.cos(angles[..., 0]) * np.cos(angles[..., 1])
    tilt: Array = np.arccos(np.clip(c, -1.0, 1.0))
    return tilt

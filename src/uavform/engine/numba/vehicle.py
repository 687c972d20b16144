"""The vehicle step of one UAV, compiled: the point mass's speed clip and the thrust-limited model.

Contract (docs/model.md, "The sample step", part 4, and "Every sample, in this order", step 5):
per UAV and sample, scalars in, scalars out, SI units, in the rounding order of the numpy
functions of :mod:`uavform.model.thrust` and :mod:`uavform.model.geometry` (sums as
:func:`~uavform.engine.numba.terms.dot3` and :func:`~uavform.engine.numba.terms.sq3` say).

- :func:`speed_clip`: eq. 14's ``w · clip(‖w‖, v_min, v_max) / ‖w‖`` (``v_min d_f`` where
  ``w = 0``), the point mass's next velocity, which the thrust-limited model aims at (the
  point mass itself keeps its own loop in :func:`~uavform.engine.numba.command.update_task`).
- :func:`thrust_uav`: the thrust-limited model's step — the reference ``a_ref = sat((v* −
  v)/Δt, a_lim)`` with ``v*`` the point mass's next velocity, the thrust command within
  ``thrust_max`` and ``tilt_max`` (:func:`thrust_command`), the specific thrust ``f(k)``
  lagged toward it (:func:`lag`), then ``a = f(k) − g e_z − (d_1 + d_2 ‖v‖) v``,
  ``v' = v + a Δt``, ``p' = p + v' Δt``.
- :func:`trim_uav`: ``f(−1)``, the thrust command that holds a velocity against drag
  (:func:`trim` for a batch).
- :func:`attitude_uav`: roll, pitch and magnitude of a specific thrust at a heading's yaw
  (:func:`attitudes` for a batch).

A member's vehicle numbers come in its row of the packed member record
(:data:`~uavform.engine.numba.records.MEMBER`: ``kind``, ``thrust_max``, ``tan_tilt``,
``alpha_thrust``, ``alpha_tilt``, ``drag_linear``, ``drag_quadratic``, ``accel_limit``, ``yaw``,
``cos_yaw``, ``sin_yaw``), computed once in Python with numpy (``tan``, the lag factors, the
heading's yaw), so that only the C library's ``asin`` and ``atan2`` of the attitude may differ
from numpy's in the last bit.
"""

from __future__ import annotations

import math
from typing import Any

from uavform.config.vehicle_batch import POINT_MASS, THRUST_LIMITED
from uavform.engine.numba.terms import dot3, jit, sq3
from uavform.model.airframe import GRAVITY

__all__ = [
    "POINT_MASS",
    "THRUST_LIMITED",
    "attitude_uav",
    "attitudes",
    "lag",
    "speed_clip",
    "thrust_command",
    "thrust_uav",
    "trim",
    "trim_uav",
]

Vec = tuple[float, float, float]


@jit(inline=True)
def speed_clip(w: Vec, v_min: float, v_max: float, d: Vec) -> Vec:
    """``w`` m/s scaled to a speed in ``[v_min, v_max]`` m/s (eq. 14; ``NaN`` stays ``NaN``),
    ``v_min d`` where ``w = 0`` (``d`` the unit heading ``d_f``)."""
    w0, w1, w2 = w
    speed = math.sqrt(dot3(w0, w1, w2, w0, w1, w2))
    if speed == 0.0:
        return v_min * d[0], v_min * d[1], v_min * d[2]
    target = speed  # NaN stays NaN
    if target < v_min:
        target = v_min
    if target > v_max:
        target = v_max
    ratio = target / speed
    return w0 * ratio, w1 * ratio, w2 * ratio


@jit(inline=True)
def _nan_min(a: float, b: float) -> float:
    """``np.minimum``: ``NaN`` wins."""
    if a != a or b != b:
        return a + b
    return a if a < b else b


@jit(inline=True)
def thrust_command(a: Vec, thrust_max: float, tan_tilt: float) -> Vec:
    """The specific-thrust command m/s² for the acceleration ``a`` m/s²:
    ``f_z = clip(a_z + g, 0, thrust_max)``, the horizontal part scaled to at most
    ``min(f_z tan(tilt_max), √(thrust_max² − f_z²))`` (``∞`` for an unbounded ``thrust_max``);
    ``tan_tilt`` is ``tan(tilt_max)``."""
    a0, a1, a2 = a
    f_z = a2 + GRAVITY
    if f_z < 0.0:  # np.clip: NaN stays NaN
        f_z = 0.0
    if f_z > thrust_max:
        f_z = thrust_max
    if math.isinf(thrust_max):
        room = math.inf
    else:
        spare = thrust_max * thrust_max - f_z * f_z
        if spare < 0.0:
            spare = 0.0
        room = math.sqrt(spare)
    h_max = _nan_min(f_z * tan_tilt, room)
    h_norm = math.sqrt(a0 * a0 + a1 * a1)
    scale = h_max / h_norm if h_norm > h_max else 1.0
    return a0 * scale, a1 * scale, f_z


@jit(inline=True)
def lag(force: Vec, command: Vec, alpha_thrust: float, alpha_tilt: float) -> Vec:
    """The specific thrust m/s² one step on from ``force`` toward ``command`` (m/s²): the
    direction by ``alpha_tilt`` and renormalised (a zero command keeps the direction; a zero
    ``force`` points up), the magnitude by ``alpha_thrust`` toward the command projected on the
    new direction (``max(c·d, 0)``, as :func:`uavform.model.thrust.lag_thrust`)."""
    f0, f1, f2 = force
    c0, c1, c2 = command
    mag = math.sqrt(sq3(f0, f1, f2))
    mag_cmd = math.sqrt(sq3(c0, c1, c2))
    if mag > 0.0:
        b0, b1, b2 = f0 / mag, f1 / mag, f2 / mag
    else:
        b0, b1, b2 = 0.0, 0.0, 1.0
    if mag_cmd > 0.0:
        e0, e1, e2 = c0 / mag_cmd, c1 / mag_cmd, c2 / mag_cmd
    else:
        e0, e1, e2 = b0, b1, b2
    d0 = b0 + alpha_tilt * (e0 - b0)
    d1 = b1 + alpha_tilt * (e1 - b1)
    d2 = b2 + alpha_tilt * (e2 - b2)
    norm = math.sqrt(sq3(d0, d1, d2))
    d0, d1, d2 = d0 / norm, d1 / norm, d2 / norm
    along = dot3(c0, c1, c2, d0, d1, d2)  # the command on the new axis
    if along < 0.0:  # np.maximum: NaN stays NaN
        along = 0.0
    thrust = mag + alpha_thrust * (along - mag)
    return thrust * d0, thrust * d1, thrust * d2


@jit(inline=True)
def _drag_factor(v: Vec, mb: Any) -> float:
    """``−(d_1 + d_2 ‖v‖)`` 1/s at velocity ``v`` m/s (the drag is this times ``v``)."""
    factor: float = -(mb.drag_linear + mb.drag_quadratic * math.sqrt(sq3(v[0], v[1], v[2])))
    return factor


@jit(inline=True)
def thrust_uav(p: Vec, v: Vec, u: Vec, force: Vec, mb: Any, d: Vec) -> tuple[Vec, Vec, Vec]:
    """One thrust-limited step of a UAV at ``p`` m, ``v`` m/s under the command ``u`` m/s²
    with the thrust state ``force`` = ``f(k−1)`` m/s²: ``(p', v', f(k))`` (see the module
    docstring). ``mb``: the member's row of the member record; ``d``: its heading ``d_f``."""
    dt = mb.dt
    v0, v1, v2 = v
    w = (v0 + u[0] * dt, v1 + u[1] * dt, v2 + u[2] * dt)
    n0, n1, n2 = speed_clip(w, mb.v_min, mb.v_max, d)
    a0, a1, a2 = (n0 - v0) / dt, (n1 - v1) / dt, (n2 - v2) / dt
    norm = math.sqrt(sq3(a0, a1, a2))
    lim = mb.accel_limit
    scale = lim / norm if norm > lim else 1.0
    a_ref = (a0 * scale, a1 * scale, a2 * scale)
    command = thrust_command(a_ref, mb.thrust_max, mb.tan_tilt)
    f0, f1, f2 = lag(force, command, mb.alpha_thrust, mb.alpha_tilt)
    drag = _drag_factor(v, mb)
    x0 = v0 + ((f0 - 0.0) + drag * v0) * dt
    x1 = v1 + ((f1 - 0.0) + drag * v1) * dt
    x2 = v2 + ((f2 - GRAVITY) + drag * v2) * dt
    p_next = (p[0] + x0 * dt, p[1] + x1 * dt, p[2] + x2 * dt)
    return p_next, (x0, x1, x2), (f0, f1, f2)


@jit(inline=True)
def trim_uav(v: Vec, mb: Any) -> Vec:
    """``f(−1)`` m/s²: the thrust command (within the bounds) that holds the velocity ``v``
    m/s against drag."""
    drag = _drag_factor(v, mb)
    hold = (-(drag * v[0]), -(drag * v[1]), -(drag * v[2]))
    return thrust_command(hold, mb.thrust_max, mb.tan_tilt)


@jit(inline=True)
def attitude_uav(force: Vec, mb: Any) -> Vec:
    """Roll and pitch rad of a body whose thrust axis is along the specific thrust ``force``
    m/s² (up where it is zero), at the member's heading yaw (Z-Y-X Euler angles), and the
    thrust's magnitude m/s²."""
    f0, f1, f2 = force
    thrust = math.sqrt(sq3(f0, f1, f2))
    if thrust > 0.0:
        d0, d1, d2 = f0 / thrust, f1 / thrust, f2 / thrust
    else:
        d0, d1, d2 = 0.0, 0.0, 1.0
    c, s = mb.cos_yaw, mb.sin_yaw
    x = c * d0 + s * d1
    y = -s * d0 + c * d1
    sin_roll = -y
    if sin_roll < -1.0:
        sin_roll = -1.0
    if sin_roll > 1.0:
        sin_roll = 1.0
    return math.asin(sin_roll), math.atan2(x, d2), thrust


@jit()
def trim(member: Any, v: Any, force: Any) -> None:
    """``f(−1)`` (:func:`trim_uav`) into ``force`` m/s² ``(B, N, 3)`` for every UAV of the
    thrust-limited members at their velocities ``v`` m/s ``(B, N, 3)`` (``member``: the
    batch's :data:`~uavform.engine.numba.records.MEMBER` rows); other members' rows are
    left as they are."""
    for b in range(force.shape[0]):
        mb = member[b]
        if mb.kind != THRUST_LIMITED:
            continue
        for i in range(force.shape[1]):
            f = trim_uav((v[b, i, 0], v[b, i, 1], v[b, i, 2]), mb)
            force[b, i, 0], force[b, i, 1], force[b, i, 2] = f


@jit()
def attitudes(member: Any, force: Any, angles: Any, thrust: Any) -> None:
    """The attitude (:func:`attitude_uav`) of every UAV of the thrust-limited members under
    the specific thrust ``force`` m/s² ``(B, N, 3)``: roll, pitch, yaw rad into ``angles``
    ``(B, N, 3)`` and the magnitude m/s² into ``thrust`` ``(B, N)``; other members' rows are
    left as they are (``member`` as for :func:`trim`)."""
    for b in range(force.shape[0]):
        mb = member[b]
        if mb.kind != THRUST_LIMITED:
            continue
        for i in range(force.shape[1]):
            roll, pitch, t = attitude_uav((force[b, i, 0], force[b, i, 1], force[b, i, 2]), mb)
            angles[b, i, 0], angles[b, i, 1], angles[b, i, 2] = roll, pitch, mb.yaw
            thrust[b, i] = t

"""The initial state of docs/model.md ("State"), for every backend.

Contract: :func:`initial_state` gives ``p_i(0) = p_l(0) + o_i^V``, ``v_i(0) = v_ref d_f`` and
``p_l(0) = leader.start`` for a batch, batch first, SI units, as fresh C-ordered arrays; a
member on a route starts at its first waypoint with each UAV at its slot's desired velocity
(``v_ref t̂(0)``, plus ``ω × o_i`` when the route begins on an arc and the followers track their
slots; docs/model.md, "Routes"). Every backend starts from it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.engine.course import course_at
from uavform.model.geometry import offsets_to_world
from uavform.model.routes import slot_velocity

__all__ = ["initial_state"]

Array = NDArray[np.float64]


def initial_state(P: BatchParams) -> tuple[Array, Array, Array]:
    """``(p, v, p_l)`` at sample 0: ``(B, N, 3)`` m, ``(B, N, 3)`` m/s, ``(B, 3)`` m."""
    B, N = P.batch, P.count
    p_l = np.array(P.start, dtype=np.float64, order="C")
    o = offsets_to_world(P.v_shape, P.d_f, P.d_r, P.d_u)
    p = p_l[:, None, :] + o
    v = np.broadcast_to(P.v_ref[:, None, None] * P.d_f[:, None, :], (B, N, 3))
    if P.routes is not None:
        course = course_at(P, np.zeros(B))
        lead = P.v_ref[:, None] * course.tangent
        slot = slot_velocity(course, P.slot_velocity, P.v_ref, lead, o)
        on = P.routes.on[:, None, None]
        v = np.where(on, lead[:, None, :] if slot is None else slot, v)
    # C-ordered copies: a broadcast view copies into odd strides, which numba types as layout
    # "A" (slower indexing, and another compilation of every kernel)
    return np.array(p, dtype=np.float64, order="C"), np.array(v, dtype=np.float64, order="C"), p_l

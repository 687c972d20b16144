"""The virtual leader along its route, sample by sample, for every backend's reference.

Contract: :func:`course_at` gives the :class:`~uavform.model.routes.Course` of a batch at the
arc lengths its leaders have flown; :func:`advance_leader` moves the leaders to the next
sample (docs/model.md, "Routes"): a member without a route as ``p_l + v_l Δt`` (eq. 1), one
with a route by ``σ_l ← σ_l + (v_l · t̂) Δt`` and ``p_l = path(σ_l)``, so that it stays on its
path whatever ``v_l`` the controller gives. SI units, batch first.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.model.routes import Course

__all__ = ["advance_leader", "course_at"]

Array = NDArray[np.float64]


def course_at(P: BatchParams, sigma: Array) -> Course:
    """The course of every member at arc lengths ``sigma`` m ``(B,)``: its route's frame,
    tangent and turn rate where it flies one, its heading's (no turn) where not."""
    straight = Course.straight(P.d_f, P.d_r, P.d_u)
    routes = P.routes
    if routes is None:
        return Course(straight.frame, straight.tangent, sigma, straight.turn_rate)
    c = routes.course(sigma)
    on = routes.on[:, None]
    frame = tuple(np.where(on, a, b) for a, b in zip(c.frame, straight.frame, strict=True))
    return Course(
        frame,  # type: ignore[arg-type]
        np.where(on, c.tangent, P.d_f),
        sigma,
        np.where(routes.on, c.turn_rate, 0.0),
        routes,
    )


def advance_leader(P: BatchParams, p_l: Array, v_l: Array, course: Course) -> tuple[Array, Array]:
    """The leaders at the next sample: ``(p_l, σ_l)``, m ``(B, 3)`` and m ``(B,)``, from
    their positions ``p_l`` m ``(B, 3)``, the reference's ``v_l`` m/s ``(B, 3)`` and the
    course of this sample."""
    straight = p_l + v_l * P.dt[:, None]
    routes = P.routes
    if routes is None:
        return straight, course.progress
    along = np.einsum("bi,bi->b", v_l, course.tangent)
    sigma = np.where(routes.on, course.progress + along * P.dt, 0.0)
    return np.where(routes.on[:, None], routes.position(sigma), straight), sigma

"""One sample of the plain model, as a pure function of the state: the per-sample reference.

Contract: :func:`sample` computes steps 1–4 of docs/model.md ("The sample step") for the built-in
controller, point mass and world from the state — positions, velocities, leader position
and the previous offsets O(k−1) — and :func:`advance` applies step 5. They compose
:class:`~uavform.controllers.PaperController` and :class:`~uavform.vehicles.PointMass`
(no second copy of the model); a compiled backend must give the same numbers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.controllers.paper import PaperController
from uavform.engine.course import advance_leader, course_at
from uavform.engine.model import ReferenceModel
from uavform.engine.sample import Sample
from uavform.vehicles.point_mass import PointMass
from uavform.world.shapes import builtin_world

__all__ = ["Sample", "advance", "sample"]

Array = NDArray[np.float64]


def sample(
    P: BatchParams, p: Array, v: Array, p_l: Array, o_prev: Array, k: int = 0,
    progress: Array | None = None,
) -> Sample:  # fmt: skip
    """Steps 1–4 at sample ``k`` (time ``k Δt``: where moving obstacles are) of the plain
    model with ``O(k−1) = o_prev``, each leader at arc length ``progress`` m ``(B,)`` along
    its route (``None``: at its start).

    ``p`` m, ``v`` m/s: ``(B, N, 3)``; ``p_l`` m ``(B, 3)``; ``o_prev`` m, leader frame,
    ``(B, N, 3)``. Returns the :class:`Sample`.
    """
    from uavform.vehicles.point_mass import PointMass

    controller = PaperController()
    model = ReferenceModel(P, builtin_world(P), controller, PointMass(), 0)
    model.reset(())
    controller.offsets = o_prev
    if progress is not None:
        model.progress = np.asarray(progress, dtype=np.float64)
    return model.sample(k, p, v, p_l).sample


def advance(
    P: BatchParams, p: Array, v: Array, p_l: Array, s: Sample
) -> tuple[Array, Array, Array]:
    """Step 5: the speed-bounded update to sample ``k+1`` (a leader on a route along it, from
    ``s.progress``); returns ``(p, v, p_l)``."""
    vehicle = PointMass()
    vehicle.reset(P)
    step = vehicle.step(p, v, s.command, None, P.dt)
    progress = np.zeros(P.batch) if s.progress is None else s.progress
    p_l_next, _ = advance_leader(P, p_l, s.leader_velocity, course_at(P, progress))
    return step.position, step.velocity, p_l_next

"""The paper's controller: the reference implementation of :class:`~uavform.Controller`.

Contract: :class:`PaperController` computes the model as written in docs/model.md — the
reference (steps 1–3: restricted-space flag, smoothed offsets, adaptive leader speed) from
the true state, and the command (step 4: tracking, regularised APF, inter-UAV repulsion) from
what each UAV observes. Its options are the scenarios' ``[controller]`` sections, per batch
member, each off by default so that a member without them gets the paper's model exactly:
``switching`` (``fixed-v``, ``single-file``), ``detection = "formation-aware"``,
``escape_gain`` (docs/model.md, "Controller variants"). Where a member's
``safety_filter = "cbf"``, the command is the tracking term alone: the repulsion is replaced by
the constraints of :class:`~uavform.controllers.filters.CbfFilter`, which wraps this
controller (see :func:`~uavform.controllers.builtin.builtin_controller`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.controller_options import SWITCHING_CODES
from uavform.controllers.contract import (
    Command,
    Controller,
    FormationState,
    Observation,
    Reference,
    Setup,
    active_centre_error,
)
from uavform.controllers.formation_aware import FormationAwareFlag
from uavform.model.escape import escape_term
from uavform.model.forces import collision_term, obstacle_term, tracking_term
from uavform.model.formation import restricted_space, smooth_offsets, target_offsets
from uavform.model.geometry import offsets_to_world
from uavform.model.leader import leader_speed
from uavform.model.routes import Course, slot_velocity

__all__ = ["PaperController"]

Array = NDArray[np.float64]


class PaperController(Controller):
    """Virtual leader with restricted-space recognition, V-shape / single-file switching,
    regularised APF and inter-UAV repulsion (docs/model.md, "The sample step" and "Every
    sample, in this order")."""

    name = "paper"

    offsets: Array
    detection: FormationAwareFlag | None
    #: The course of the sample whose reference was computed last (its command uses it).
    course: Course

    def reset(self, setup: Setup) -> None:
        """Start from ``O(−1) = O_V`` with no detection state carried."""
        super().reset(setup)
        P = setup.params
        self.offsets = P.v_shape
        self.course = Course.straight(*setup.frame)
        V = P.variant
        aware = V is not None and bool(V.formation_aware.any())
        self.detection = FormationAwareFlag(P, setup.world) if aware else None

    def reference(self, state: FormationState) -> Reference:
        """Steps 1–3: χ(k) (eqs. 4–5 and the detection options), O(k) (eqs. 6–7), ``e_c``
        and ``v_l`` (eqs. 1–3) along the course (and, on a route, the slots' velocities).
        Advances the offsets to O(k)."""
        P, world = self.setup.params, self.setup.world
        course = self.course = state.course_in(self.setup)
        if course.curved:
            left, right = world.route_detection(
                state.leader_position, state.t, course, P.det_range, P.det_lateral
            )
        else:
            left, right = world.detection(
                state.leader_position, state.t, course.frame, P.det_range, P.det_lateral
            )
        chi = restricted_space(left, right)
        if self.detection is not None:
            chi = self.detection.update(state.position, state.t, left | right, chi,
                                        course.frame[0])  # fmt: skip
        V = P.variant
        if V is not None and V.switching.any():
            chi = np.where(V.switching == SWITCHING_CODES["fixed-v"], False, chi)
            chi = np.where(V.switching == SWITCHING_CODES["single-file"], True, chi)
        o_leader = smooth_offsets(
            self.offsets, target_offsets(chi, P.v_shape, P.single_file), P.smoothing
        )
        o = offsets_to_world(o_leader, *course.frame)
        e_c = active_centre_error(state, o)
        v_s = leader_speed(e_c, P.v_ref, P.lambda_s, P.e_th, P.e_scale)
        v_l = v_s[:, None] * course.tangent
        self.offsets = o_leader
        return Reference(
            mode=np.asarray(chi),
            offset_leader=o_leader,
            offset=o,
            leader_velocity=v_l,
            centre_error=e_c,
            slot_velocity=slot_velocity(course, P.slot_velocity, v_s, v_l, o),
        )

    def command(self, obs: Observation, ref: Reference) -> Command:
        """Step 4: ``u_i = F_track + F_obs + F_col`` (eqs. 8–13) from each UAV's view, plus
        the escape term where it is on; the tracking term alone where the CBF filter is on.
        Reports ``tracking`` ``(B, N, 3)`` m/s²."""
        P, world = self.setup.params, self.setup.world
        _d_f, d_r, d_u = self.course.frame
        desired = obs.leader_position + ref.offset
        lead = obs.leader_velocity
        if ref.slot_velocity is not None:  # each slot's own motion, on the UAV's view of v_l
            lead = lead + (ref.slot_velocity - ref.leader_velocity[:, None, :])
        track = tracking_term(obs.position, obs.velocity, desired, lead, P.kp, P.kv)
        distance, normal = world.surface(obs.position, obs.t, d_r)
        f_obs = obstacle_term(distance, normal, P.k_obs, P.d_obs, P.d_min, world.mask)
        f_col = collision_term(
            obs.position, obs.neighbour_position, P.k_col, P.d_col, P.d_min, d_r,
            obs.neighbour_mask,
        )  # fmt: skip
        u = track + f_obs + f_col
        V = P.variant
        if V is not None and V.escape_gain.any():
            u = u + escape_term(track, f_obs, V.escape_gain, d_r, d_u)
        if V is not None and V.cbf.any():
            u = np.where(V.cbf[:, None, None], track, u)
        return Command(accel=np.asarray(u), diagnostics={"tracking": track})

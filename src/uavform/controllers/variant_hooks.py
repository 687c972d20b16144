"""The controller variants of the ``[controller]`` section, applied at two fixed points of a
sample: the flag (step 1 of SPEC §1) and the command (step 4).

Contract: :class:`VariantHooks` is created by :func:`uavform.engine.loop.run_batch` for a batch in
which some member turns an option on, holds all state carried from sample to sample, and is
called by :func:`uavform.engine.step_numpy.sample` once per sample: :meth:`VariantHooks.flag` after
the leader's flag, :meth:`VariantHooks.command` with the three terms of the command. A member
whose options are all off gets exactly SPEC §1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.controller_options import SWITCHING_CODES
from uavform.controllers.cbf import CbfStats, cbf_filter
from uavform.controllers.formation_aware import FormationAwareFlag
from uavform.model.escape import escape_term, limit_accel

__all__ = ["VariantHooks"]

Array = NDArray[np.float64]


class VariantHooks:
    """The state and the two calls of the controller variants for one batch ``P``."""

    def __init__(self, params: BatchParams) -> None:
        if params.variant is None:
            raise ValueError("`params` has no [controller] options")
        self.params = params
        self.variant = params.variant
        self.detection = FormationAwareFlag(params) if self.variant.formation_aware.any() else None
        b = params.batch
        self.cbf_stats = CbfStats(np.zeros(b, dtype=np.int64), np.zeros(b, dtype=np.int64))

    def flag(
        self, positions: Array, leader_pos: Array, leader_flag: NDArray[np.bool_]
    ) -> NDArray[np.bool_]:
        """χ(k) to use, from the leader's flag of SPEC §1 ``(B,)``: formation-aware hold, then
        the switching mode. ``positions`` m ``(B, N, 3)``; ``leader_pos`` m ``(B, 3)``."""
        chi = leader_flag
        if self.detection is not None:
            chi = self.detection.update(positions, leader_pos, chi)
        sw = self.variant.switching
        chi = np.where(sw == SWITCHING_CODES["fixed-v"], False, chi)
        return np.asarray(np.where(sw == SWITCHING_CODES["single-file"], True, chi))

    def command(
        self, positions: Array, velocities: Array, track: Array, obstacle: Array, collision: Array
    ) -> Array:
        """``u_i(k)`` from the terms of SPEC §1 (m/s², ``(B, N, 3)``): APF sum plus escape, or
        the CBF-QP filter of the tracking term; then the acceleration limit.
        ``positions`` m, ``velocities`` m/s: ``(B, N, 3)``. Returns m/s², ``(B, N, 3)``."""
        V, P = self.variant, self.params
        u = track + obstacle + collision
        if V.escape_gain.any():
            u = u + escape_term(track, obstacle, V.escape_gain, P.d_r, P.d_u)
        if V.cbf.any():
            filtered = cbf_filter(P, positions, velocities, track, self.cbf_stats)
            u = np.where(V.cbf[:, None, None], filtered, u)
        if np.isfinite(V.accel_max).any():
            u = limit_accel(u, V.accel_max)
        return np.asarray(u)

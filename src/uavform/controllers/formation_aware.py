"""Formation-aware restricted-space detection: the flag is held until the whole formation has
passed the obstacles that raised it, with a hold time against chattering.

Contract: :class:`FormationAwareFlag` carries the state from sample to sample for a batch
(axis ``B`` first); :meth:`FormationAwareFlag.update` takes the leader's flag of SPEC §1 at
sample ``k`` and returns the flag to use. Members with ``detection = "leader"`` get the
leader's flag back unchanged. The rule (docs/model.md, "Formation-aware detection"):

* an obstacle is *flagged* when it is valid (eq. 4) at a sample where the leader's flag is on;
* a UAV is *inside* while ``(p_i − c_j)·d_f ≤ ρ_j + release_margin`` for a flagged ``j``
  (it has not yet passed the obstacle's far side plus the margin);
* the flag is on while the leader's flag is on or any UAV is inside; once neither holds it
  stays on for ``hold_time`` s more, then turns off and the flagged set is cleared.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.model.formation import detection_window

__all__ = ["FormationAwareFlag", "formation_inside"]

Array = NDArray[np.float64]


def formation_inside(
    positions: Array,
    centers: Array,
    radii: Array,
    flagged: NDArray[np.bool_],
    d_f: Array,
    margin: Array,
    uav_mask: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """Whether any real UAV has not yet passed a flagged obstacle's far side plus ``margin``.

    ``positions`` m ``(B, N, 3)``; ``centers`` m ``(B, M, 3)``; ``radii`` m ``(B, M)``;
    ``flagged`` ``(B, M)``; ``d_f`` ``(B, 3)``; ``margin`` m ``(B,)``; ``uav_mask`` ``(B, N)``.
    Returns ``(B,)`` bool.
    """
    along = np.einsum("bnmi,bi->bnm", positions[:, :, None, :] - centers[:, None, :, :], d_f)
    behind = along <= (radii + margin[:, None])[:, None, :]
    return np.asarray((behind & flagged[:, None, :] & uav_mask[:, :, None]).any(axis=(1, 2)))


class FormationAwareFlag:
    """The state of formation-aware detection for a batch (see the module docstring).

    ``flagged`` ``(B, M)``: obstacles that raised the current window; ``on`` ``(B,)``: the
    flag at the previous sample; ``release_step`` ``(B,)``: the sample at which the release
    condition began to hold (``-1``: it does not hold); ``k`` the next sample's index.
    """

    def __init__(self, params: BatchParams) -> None:
        assert params.variant is not None
        b, m = params.radii.shape
        self.params = params
        self.enabled = params.variant.formation_aware
        self.flagged = np.zeros((b, m), dtype=bool)
        self.on = np.zeros(b, dtype=bool)
        self.release_step = np.full(b, -1, dtype=np.int64)
        self.k = 0  # the sample the next update is for

    def update(
        self, positions: Array, leader_pos: Array, leader_flag: NDArray[np.bool_]
    ) -> NDArray[np.bool_]:
        """The flag at the next sample ``k`` (called once per sample, ``k = 0, 1, …``).

        ``positions`` m ``(B, N, 3)``, ``leader_pos`` m ``(B, 3)``, ``leader_flag`` (SPEC χ)
        ``(B,)``. Returns ``(B,)`` bool.
        """
        P = self.params
        k, self.k = self.k, self.k + 1
        assert P.variant is not None
        valid, _ = detection_window(
            leader_pos, P.centers, P.radii, P.d_f, P.d_r, P.d_u, P.det_range, P.det_lateral
        )
        self.flagged |= valid & P.mask & leader_flag[:, None]
        inside = formation_inside(
            positions, P.centers, P.radii, self.flagged, P.d_f, P.variant.release_margin,
            P.uav_mask,
        )  # fmt: skip
        holding = self.on & ~leader_flag & ~inside
        self.release_step = np.where(
            holding, np.where(self.release_step < 0, k, self.release_step), -1
        )
        waited = (k - self.release_step) * P.dt >= P.variant.hold_time - 1e-12
        on = leader_flag | (self.on & ~(holding & waited))
        self.flagged &= on[:, None]  # a window that closed forgets its obstacles
        self.release_step = np.where(on, self.release_step, -1)
        self.on = np.where(self.enabled, on, leader_flag)
        return np.asarray(self.on)

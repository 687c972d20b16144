"""Formation-aware restricted-space detection: the flag is held until the whole formation has
passed the obstacles that raised it, with a hold time against chattering.

Contract: :class:`FormationAwareFlag` carries the state from sample to sample for a batch
(axis ``B`` first); :meth:`FormationAwareFlag.update` takes the leader's flag of docs/model.md at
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
from uavform.world.contract import World

__all__ = ["FormationAwareFlag"]

Array = NDArray[np.float64]


class FormationAwareFlag:
    """The state of formation-aware detection for a batch (see the module docstring).

    ``flagged`` ``(B, M)``: obstacles that raised the current window; ``on`` ``(B,)``: the
    flag at the previous sample; ``release_step`` ``(B,)``: the sample at which the release
    condition began to hold (``-1``: it does not hold); ``k`` the next sample's index.
    """

    def __init__(self, params: BatchParams, world: World) -> None:
        assert params.variant is not None
        b, m = world.mask.shape
        self.params, self.world = params, world
        self.enabled = params.variant.formation_aware
        self.flagged = np.zeros((b, m), dtype=bool)
        self.on = np.zeros(b, dtype=bool)
        self.release_step = np.full(b, -1, dtype=np.int64)
        self.k = 0  # the sample the next update is for

    def update(
        self, positions: Array, t: Array, valid: NDArray[np.bool_], leader_flag: NDArray[np.bool_],
        forward: Array | None = None,
    ) -> NDArray[np.bool_]:  # fmt: skip
        """The flag at the next sample ``k`` (called once per sample, ``k = 0, 1, …``).

        ``positions`` m ``(B, N, 3)``; ``t`` s ``(B,)``; ``valid`` ``(B, M)``: the obstacles
        valid in the leader's window (eq. 4); ``leader_flag`` (χ of docs/model.md) ``(B,)``;
        ``forward`` ``(B, 3)`` the leader's ``d_f`` at this sample (``None``: the heading's).
        Returns ``(B,)`` bool.
        """
        P = self.params
        k, self.k = self.k, self.k + 1
        assert P.variant is not None
        self.flagged |= valid & self.world.mask & leader_flag[:, None]
        d_f = P.d_f if forward is None else forward
        behind = self.world.behind(positions, t, d_f, P.variant.release_margin)
        inside = (behind & self.flagged[:, None, :] & P.uav_mask[:, :, None]).any(axis=(1, 2))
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

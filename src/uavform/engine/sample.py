"""What one sample of the engine computes, for every backend.

Contract: :class:`Sample` holds the per-sample results of docs/model.md ("Every sample, in
this order") for a batch, batch first, SI units: the reference, the command and two measures
of the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Sample"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Sample:
    """What sample ``k`` computes, batch first (SI units).

    ``mode`` χ ``(B,)``; ``offset_leader`` O(k) in the leader frame and ``offset`` in the world
    frame ``(B, N, 3)`` m; ``centre_error`` ``(B,)`` m; ``leader_velocity`` ``(B, 3)`` m/s;
    ``command`` u ``(B, N, 3)`` m/s²; and two measures of the state: ``min_separation``
    ``(B,)`` m (``NaN`` for fewer than two UAVs) and ``clearance`` ``(B, N)`` m (``+inf``
    without obstacles); on routes, ``slot_velocity`` ``(B, N, 3)`` m/s (each UAV's desired
    velocity, ``None``: ``v_l``) and ``progress`` ``σ_l`` m ``(B,)`` (``None`` without
    routes).
    """

    mode: NDArray[np.bool_]
    offset_leader: Array
    offset: Array
    centre_error: Array
    leader_velocity: Array
    command: Array
    min_separation: Array
    clearance: Array
    slot_velocity: Array | None = None
    progress: Array | None = None

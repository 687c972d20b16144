"""The initial state of docs/model.md ("State"), for every backend.

Contract: :func:`initial_state` gives ``p_i(0) = p_l(0) + o_i^V``, ``v_i(0) = v_ref d_f`` and
``p_l(0) = leader.start`` for a batch, batch first, SI units, as fresh arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.model.geometry import offsets_to_world

__all__ = ["initial_state"]

Array = NDArray[np.float64]


def initial_state(P: BatchParams) -> tuple[Array, Array, Array]:
    """``(p, v, p_l)`` at sample 0: ``(B, N, 3)`` m, ``(B, N, 3)`` m/s, ``(B, 3)`` m."""
    B, N = P.batch, P.count
    p_l = P.start.copy()
    p = p_l[:, None, :] + offsets_to_world(P.v_shape, P.d_f, P.d_r, P.d_u)
    v = np.broadcast_to(P.v_ref[:, None, None] * P.d_f[:, None, :], (B, N, 3)).copy()
    return np.asarray(p), v, p_l

"""The inter-UAV term (eqs. 11–12) when every UAV sees the others through its own view.

Contract: a pure function on batched arrays with an observer axis — UAV ``i`` is pushed away
from where *it believes* each other UAV ``m`` is. With every view exact it gives exactly
:func:`uavform.model.forces.collision_term` (same operations, same order). Degenerate directions as
in SPEC §1; magnitudes capped at :data:`~uavform.model.forces.MAX_REPULSION`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.model.forces import MAX_REPULSION

__all__ = ["perceived_collision_term"]

Array = NDArray[np.float64]


def perceived_collision_term(
    own: Array,
    seen: Array,
    k_col: Array,
    d_col: Array,
    d_min: Array,
    d_r: Array,
    pair_mask: NDArray[np.bool_],
) -> Array:
    """Inter-UAV repulsion from perceived positions.

    ``own`` ``(B, N, 3)`` m: each UAV's view of its own position; ``seen`` ``(B, N, N, 3)`` m:
    ``[b, i, m]`` UAV ``i``'s view of UAV ``m``; ``k_col`` m⁴/s², ``d_col`` m, ``d_min`` m:
    ``(B,)``; ``d_r`` ``(B, 3)``; ``pair_mask`` ``(B, N, N)`` marks the pairs (observer,
    source) that count. Each counted ``m`` with ``d_im < d_col`` adds
    ``K_col (1/d_im − 1/d_col) / d_im² · n_im``. Returns m/s², ``(B, N, 3)``.
    """
    n = own.shape[1]
    diff = own[:, :, None, :] - seen
    dist = np.sqrt(np.einsum("bnmi,bnmi->bnm", diff, diff))
    off_diag = ~np.eye(n, dtype=bool)
    coincident = (dist == 0.0) & off_diag
    sign = np.where(np.arange(n)[:, None] < np.arange(n)[None, :], 1.0, -1.0)
    normal = diff / np.where(dist == 0.0, 1.0, dist)[..., None]
    normal = np.where(coincident[..., None], sign[None, :, :, None] * d_r[:, None, None, :], normal)
    d_eff = np.where(coincident, d_min[:, None, None], dist)
    d_safe = np.where(d_eff == 0.0, 1.0, d_eff)
    with np.errstate(over="ignore"):
        mag = k_col[:, None, None] * (1.0 / d_safe - 1.0 / d_col[:, None, None]) / d_safe**2
    mag = np.minimum(mag, MAX_REPULSION)
    active = (dist < d_col[:, None, None]) & off_diag & pair_mask
    mag = np.where(active, mag, 0.0)
    return np.asarray(np.einsum("bnm,bnmi->bni", mag, normal))

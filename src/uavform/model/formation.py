"""Formation references: offset generators, the restricted-space flag (eqs. 4–5) and offset
smoothing (eqs. 6–7).

Contract: pure functions; the kernels take batched arrays (leading axis ``B``); SI units;
no state.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "block_offsets",
    "restricted_space",
    "smooth_offsets",
    "target_offsets",
    "v_offsets",
]

Array = NDArray[np.float64]


def restricted_space(left: NDArray[np.bool_], right: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The restricted-space flag ``χ(k) = b_L ∧ b_R`` (eq. 5).

    ``left``, ``right`` ``(B, M)``: the obstacles valid in the leader's detection window (eq.
    4) on the left and on the right of the route, as
    :meth:`uavform.world.contract.World.detection` gives them. ``b_L`` (``b_R``) is true when
    a valid obstacle lies on the left (right). Returns ``(B,)`` bool.
    """
    return np.asarray(np.any(left, axis=1) & np.any(right, axis=1))


def target_offsets(flag: NDArray[np.bool_], v_shape: Array, single_file: Array) -> Array:
    """``O_tar = O_L if χ else O_V`` (eq. 6). Offsets ``(B, N, 3)`` m; ``flag`` ``(B,)``."""
    return np.where(flag[:, None, None], single_file, v_shape)


def smooth_offsets(previous: Array, target: Array, smoothing: Array) -> Array:
    """``O(k) = (1 − λ_f) O(k−1) + λ_f O_tar`` (eq. 7).

    ``previous, target``: m, shape ``(B, N, 3)``; ``smoothing`` (λ_f): shape ``(B,)``.
    Returns m, shape ``(B, N, 3)``.
    """
    lam = smoothing[:, None, None]
    return (1.0 - lam) * previous + lam * target


# -- offset generators (leader frame: forward, left, up; m) -------------------------------------
def v_offsets(count: int, back: float, aside: float) -> list[tuple[float, float, float]]:
    """A V: the apex at the leader, then pairs ``r·back`` behind and ``r·aside`` to each side.

    UAV ``2r−1`` is on the left (``+aside``), UAV ``2r`` on the right, rank ``r = 1, 2, …``.
    With ``back = aside = 15`` m and 5 UAVs this is the paper's ``O_V``. Returns ``count``
    offsets, m.
    """
    out = [(0.0, 0.0, 0.0)]
    for i in range(1, count):
        rank = (i + 1) // 2
        side = 1.0 if i % 2 else -1.0
        out.append((0.0 - rank * back, side * rank * aside, 0.0))
    return out[:count]


def block_offsets(
    count: int, columns: int, back: float, aside: float
) -> list[tuple[float, float, float]]:
    """Rows of ``columns`` UAVs, ``back`` apart along the route and ``aside`` across it.

    Row ``r`` is ``r·back`` behind the leader and centred on the route; the last row holds the
    remainder. ``columns = 1`` gives a single file. Returns ``count`` offsets, m.
    """
    out = []
    for i in range(count):
        row, col = divmod(i, columns)
        in_row = min(columns, count - row * columns)
        out.append((0.0 - row * back, (col - (in_row - 1) / 2) * aside, 0.0))
    return out

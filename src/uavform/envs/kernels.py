"""The observation and the pair terms of the learning environments, compiled.

Contract: :func:`features` fills one feature row per UAV (the table of
:mod:`uavform.envs.observation`) and, per member, the sums the reward's terms are made of
(:data:`SUMS`: the close pairs' overlap ``Σ_{i<m} max(0, 1 − d_im / d_col)`` among the UAVs
present, the tracking, clearance and effort sums of :mod:`uavform.envs.reward` over the UAVs
that fly, how many fly and whether one touches an obstacle), in one pass over every member and
UAV (batch first, SI units in).
The obstacles' signed distances and normals come in from :meth:`uavform.World.surface`, so any
world works. Nothing compiles at import; the kernel compiles on first use and is cached on
disk.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["SUMS", "features"]

Array = NDArray[np.float64]

#: The columns of the per-member sums, over the UAVs that fly.
SUMS = ("overlap", "tracking", "clearance", "effort", "count", "contact")


@numba.njit(cache=True, inline="always")
def _clip(x: float) -> float:
    return min(1.0, max(-1.0, x))


@numba.njit(cache=True)
def _nearest(d: Array, count: int, picked: NDArray[np.int64]) -> int:
    """The indices of the ``count`` smallest finite entries of ``d``, nearest first (the
    lower index on a tie), into ``picked``; returns how many there are."""
    n = 0
    for c in range(count):
        best, at = np.inf, -1
        for j in range(d.shape[0]):
            taken = False
            for q in range(n):
                if picked[q] == j:
                    taken = True
            if not taken and d[j] < best:
                best, at = d[j], j
        if at < 0:
            break
        picked[c] = at
        n += 1
    return n


@numba.njit(cache=True)
def _obstacle_columns(
    row: NDArray[np.float32], R: Array, dist: Array, normal: Array, count: int, reach: float,
    picked: NDArray[np.int64],
) -> int:  # fmt: skip
    """Columns 6 … of one UAV's ``row``: its ``count`` nearest obstacles' distances
    ``(M,)`` m over ``reach`` and normals ``(M, 3)`` in the frame ``R``; returns the next
    column."""
    col = 6
    got = _nearest(dist, count, picked)
    for q in range(count):
        if q < got:
            j = picked[q]
            row[col] = _clip(dist[j] / reach)
            for c in range(3):
                s = 0.0
                for a in range(3):
                    s += R[c, a] * normal[j, a]
                row[col + 1 + c] = _clip(s)
        else:
            row[col] = 1.0
            row[col + 1 : col + 4] = 0.0
        col += 4
    return col


@numba.njit(cache=True)
def _neighbour_columns(
    row: NDArray[np.float32], col: int, R: Array, uav: tuple[Array, int, NDArray[np.bool_]],
    count: int, reach: float, scratch: tuple[NDArray[np.int64], Array],
) -> int:  # fmt: skip
    """Columns ``col`` … of UAV ``i``'s ``row``: its ``count`` nearest neighbours among the
    ``present`` ones, from positions ``p`` m ``(N, 3)`` (``uav = (p, i, present)``), in the
    frame ``R``; ``scratch``: room for the picks and the ``N`` distances; returns the next
    column."""
    p, i, present = uav
    picked, gaps = scratch
    N = p.shape[0]
    for m in range(N):
        gaps[m] = np.inf
        if m != i and present[m]:
            d2 = 0.0
            for a in range(3):
                x = p[m, a] - p[i, a]
                d2 += x * x
            gaps[m] = math.sqrt(d2)
    got = _nearest(gaps, count, picked)
    for q in range(count):
        if q < got:
            m = picked[q]
            for c in range(3):
                s = 0.0
                for a in range(3):
                    s += R[c, a] * (p[m, a] - p[i, a])
                row[col + c] = _clip(s / reach)
            row[col + 3] = _clip(gaps[m] / reach)
        else:
            row[col : col + 3] = 0.0
            row[col + 3] = 1.0
        col += 4
    return col


@numba.njit(cache=True)
def features(
    state: tuple[Array, Array, Array, Array, Array, Array],
    frame: Array,
    surface: tuple[Array, Array, Array],
    masks: tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]],
    scales: tuple[Array, Array, float, float, float],
    counts: tuple[int, int],
    out: NDArray[np.float32],
    sums: Array,
) -> None:
    """Fill ``out`` ``(B, N, F)`` with every UAV's features and ``sums`` ``(B, len(SUMS))``.

    ``state``: ``p`` m, ``v`` m/s ``(B, N, 3)``, ``p_l`` m ``(B, 3)``, the world-frame offsets
    ``o`` m, the slots' desired velocities m/s and the command flown m/s² ``(B, N, 3)``;
    ``frame`` ``(B, 3, 3)``: rows ``d_f``, ``d_r``, ``d_u``; ``surface``: the obstacles'
    signed distances m ``(B, N, M)`` (``+inf`` for padding), unit normals ``(B, N, M, 3)``
    and each UAV's clearance m ``(B, N)``; ``masks``: the UAVs that fly and the UAVs present
    (a failed UAV that holds its course is present, not flying) ``(B, N)``, and the mode χ
    ``(B,)``; a UAV sees the present ones as neighbours; ``scales``: ``v_max`` m/s ``(B,)``,
    ``d_col`` m ``(B,)``, ``reach`` m, the clearance margin m and the action scale m/s²;
    ``counts``: the obstacles and neighbours each UAV sees.
    """
    p, v, p_l, offset, slot, command = state
    dist, normal, clearance = surface
    active, present, mode = masks
    v_max, d_col, reach, margin, accel = scales
    n_obs, n_nb = counts
    B, N = p.shape[0], p.shape[1]
    picked = np.empty(max(n_obs, n_nb, 1), dtype=np.int64)
    gaps = np.empty(N)
    for b in range(B):
        R = frame[b]
        total = 0.0
        track = near = effort = 0.0
        count = 0
        touch = False
        for i in range(N):
            row = out[b, i]
            if present[b, i]:
                for m in range(i + 1, N):
                    if present[b, m]:
                        d2 = 0.0
                        for a in range(3):
                            x = p[b, m, a] - p[b, i, a]
                            d2 += x * x
                        total += max(0.0, 1.0 - math.sqrt(d2) / d_col[b])
            if not active[b, i]:
                row[:] = 0.0
                continue
            err2 = u2 = 0.0
            for a in range(3):
                x = p[b, i, a] - (p_l[b, a] + offset[b, i, a])
                err2 += x * x
                u2 += command[b, i, a] * command[b, i, a]
            track += min(math.sqrt(err2) / reach, 1.0)
            near += min(max(0.0, 1.0 - clearance[b, i] / margin), 2.0)
            effort += math.sqrt(u2) / accel
            count += 1
            touch = touch or clearance[b, i] <= 0.0
            for c in range(3):
                e = 0.0
                w = 0.0
                for a in range(3):
                    e += R[c, a] * (p[b, i, a] - p_l[b, a] - offset[b, i, a])
                    w += R[c, a] * (v[b, i, a] - slot[b, i, a])
                row[c] = _clip(e / reach)
                row[3 + c] = _clip(w / v_max[b])
            col = _obstacle_columns(row, R, dist[b, i], normal[b, i], n_obs, reach, picked)
            col = _neighbour_columns(row, col, R, (p[b], i, present[b]), n_nb, reach,
                                     (picked, gaps))  # fmt: skip
            row[col] = 1.0 if mode[b] else 0.0
        sums[b, 0], sums[b, 1], sums[b, 2], sums[b, 3] = total, track, near, effort
        sums[b, 4], sums[b, 5] = count, 1.0 if touch else 0.0

"""Neighbour search among UAVs for the compiled backend: a uniform grid rebuilt every sample.

Contract: numba-compiled functions on one batch member. The grid finds candidates only; each
is then tested with the reference's own distance formula and the terms are summed in slot
order (the candidates are sorted first), so the grid gives the all-pairs numbers exactly.

UAVs move, so the grid is rebuilt every sample in O(N): cells of edge ``reach`` (slightly
enlarged, so that rounding in ``floor(p / h)`` cannot hide a pair closer than ``reach``),
stored densely when the swarm is compact and hashed into ``2N``–``4N`` buckets when it is
sparse, filled by a stable counting sort; a query visits the 27 cells around a UAV.
:func:`exact_min_sep` turns the closest pair the grid saw into the exact minimum separation,
re-gridding at a coarser reach when the grid saw no pair within its reach.

No array is reassigned inside a loop, and the per-UAV query is inlined into its caller:
numba would otherwise pay an atomic reference count on every iteration or call. The margin
(1e-6 of a cell) holds while coordinates stay below ~1e9 cells.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from uavform.engine.numba.terms import Local, dot3, jit, pair_push

__all__ = ["Grid", "exact_min_sep", "grid_build", "grid_collisions", "grid_min_pass"]

Array = NDArray[np.float64]
Index = NDArray[np.int64]
Vec = tuple[float, float, float]


class Grid(NamedTuple):
    """A member's UAVs by cell (see :func:`grid_build`)."""

    inv_h: float  # 1/m, inverse cell edge
    tmask: int  # bucket mask of a hashed grid, −1 for a dense one
    start: Index  # (T+1,) first grid position of each cell or bucket
    items: Index  # (n,) UAV slots by cell or bucket
    icell: Index  # (n, 3) their cells
    ipos: Array  # (n, 3) m, their positions
    box: Index  # (6,) x0, y0, z0, nx, ny, nz of the cells' box (nx = 0: hashed)


GRID_MARGIN = 1e-6
#: A grid is stored densely when its cells' bounding box has at most this many cells per UAV.
DENSE_CELLS = 8.0


@jit()
def _bucket(cx: int, cy: int, cz: int, tmask: int) -> int:
    """Hash bucket of cell ``(cx, cy, cz)`` under bucket mask ``tmask``."""
    return ((cx * 73856093) ^ (cy * 19349663) ^ (cz * 83492791)) & tmask


@jit()
def _sort_pairs(a: Index, n: int) -> None:
    """Sort the ``n`` pairs ``(a[2t], a[2t+1])`` by their first entry, in place."""
    if n > 32:
        order = np.argsort(a[0 : 2 * n : 2], kind="mergesort")
        pairs = a[: 2 * n].copy()
        for t in range(n):
            a[2 * t], a[2 * t + 1] = pairs[2 * order[t]], pairs[2 * order[t] + 1]
        return
    for k in range(1, n):
        x, y = a[2 * k], a[2 * k + 1]
        t = k - 1
        while t >= 0 and a[2 * t] > x:
            a[2 * t + 2], a[2 * t + 3] = a[2 * t], a[2 * t + 1]
            t -= 1
        a[2 * t + 2], a[2 * t + 3] = x, y


@jit()
def grid_build(p_b: Array, slots: Index, reach: float) -> Grid:
    """Grid over the UAVs ``slots`` of a member (positions ``p_b`` ``(N, 3)`` m, finite) such
    that every pair closer than ``reach`` (m) lies in neighbouring cells.

    Dense (one slot per cell of the cells' bounding box, so that the three cells of a column
    are contiguous) when that box has at most ``8n + 64`` cells, else hashed into ``2n``–``4n``
    buckets. Either way a stable counting sort, so a cell lists its UAVs in ascending order.
    """
    n = slots.size
    inv_h = 1.0 / (reach * (1.0 + GRID_MARGIN))
    cell = np.empty((n, 3), dtype=np.int64)
    box = np.zeros(6, dtype=np.int64)  # x0, y0, z0, nx, ny, nz (nx = 0: hashed)
    for k in range(n):
        i = slots[k]
        for a in range(3):
            c = math.floor(p_b[i, a] * inv_h)
            cell[k, a] = c
            if k == 0 or c < box[a]:
                box[a] = c
            if k == 0 or c > box[3 + a]:
                box[3 + a] = c
    cells = 1.0
    for a in range(3):
        box[3 + a] = box[3 + a] - box[a] + 1
        cells *= float(box[3 + a])
    if n > 0 and cells <= DENSE_CELLS * n + 64.0:
        size = box[3] * box[4] * box[5]
        tmask = -1
    else:
        box[3] = 0
        size = 16
        while size < 2 * n:
            size *= 2
        tmask = size - 1
    key = np.empty(n, dtype=np.int64)
    start = np.zeros(size + 1, dtype=np.int64)
    for k in range(n):
        cx, cy, cz = cell[k, 0], cell[k, 1], cell[k, 2]
        if tmask < 0:
            key[k] = ((cx - box[0]) * box[4] + (cy - box[1])) * box[5] + (cz - box[2])
        else:
            key[k] = _bucket(cx, cy, cz, tmask)
        start[key[k] + 1] += 1
    for t in range(size):
        start[t + 1] += start[t]
    fill = start[:size].copy()
    items = np.empty(n, dtype=np.int64)
    icell = np.empty((n, 3), dtype=np.int64)
    ipos = np.empty((n, 3))
    for k in range(n):
        q = fill[key[k]]
        fill[key[k]] += 1
        i = slots[k]
        items[q] = i
        icell[q, 0], icell[q, 1], icell[q, 2] = cell[k, 0], cell[k, 1], cell[k, 2]
        ipos[q, 0], ipos[q, 1], ipos[q, 2] = p_b[i, 0], p_b[i, 1], p_b[i, 2]
    return Grid(inv_h, tmask, start, items, icell, ipos, box)


@jit()
def _run(grid: Grid, a: int, c: int, cz: int, k: int) -> tuple[int, int]:
    """Run ``k`` of column ``(a, c)`` around cell row ``cz``: the grid positions ``lo … hi−1``
    of the UAVs there. Dense grids have one run (the three cells), hashed ones three (one
    bucket each, which may also hold UAVs of other cells)."""
    tmask, start, box = grid.tmask, grid.start, grid.box
    if tmask >= 0:
        bk = _bucket(a, c, cz - 1 + k, tmask)
        return start[bk], start[bk + 1]
    if k > 0 or a < box[0] or a >= box[0] + box[3] or c < box[1] or c >= box[1] + box[4]:
        return 0, 0
    base = ((a - box[0]) * box[4] + (c - box[1])) * box[5]
    z_lo, z_hi = max(cz - 1 - box[2], 0), min(cz + 1 - box[2], box[5] - 1)
    if z_lo > z_hi:
        return 0, 0
    return start[base + z_lo], start[base + z_hi + 1]


@jit()
def _grid_gather(
    i: int, x0: float, x1: float, x2: float, grid: Grid, d_col: float, buf: Index
) -> tuple[int, float]:
    """UAVs closer than ``d_col`` to UAV ``i`` at ``x``: ``(slot, grid position)`` pairs into
    ``buf`` while it has room. Returns their count and the smallest squared distance (m²) to
    any UAV in the 27 cells around ``i`` (``inf`` if none)."""
    inv_h, tmask, items, icell, ipos = grid.inv_h, grid.tmask, grid.items, grid.icell, grid.ipos
    cx, cy, cz = math.floor(x0 * inv_h), math.floor(x1 * inv_h), math.floor(x2 * inv_h)
    loose = d_col * d_col * (1.0 + 1e-12)  # beyond this, sqrt(s) >= d_col for sure
    room = buf.size // 2
    runs = 3 if tmask >= 0 else 1
    seen = np.inf
    cnt = 0
    for a in range(cx - 1, cx + 2):
        for c in range(cy - 1, cy + 2):
            for k in range(runs):
                lo, hi = _run(grid, a, c, cz, k)
                for q in range(lo, hi):
                    if runs == 3 and (
                        icell[q, 0] != a or icell[q, 1] != c or icell[q, 2] != cz - 1 + k
                    ):
                        continue  # another cell in the same bucket
                    m = items[q]
                    if m == i:
                        continue
                    d0, d1, d2 = x0 - ipos[q, 0], x1 - ipos[q, 1], x2 - ipos[q, 2]
                    s = dot3(d0, d1, d2, d0, d1, d2)
                    seen = min(seen, s)
                    if s <= loose and math.sqrt(s) < d_col:
                        if cnt < room:
                            buf[2 * cnt], buf[2 * cnt + 1] = m, q
                        cnt += 1
    return cnt, seen


@jit()
def _grid_sum(
    i: int,
    x0: float,
    x1: float,
    x2: float,
    ipos: Array,
    buf: Index,
    cnt: int,
    c: Local,
) -> Vec:
    """The inter-UAV term from the ``cnt`` gathered neighbours, summed in slot order."""
    if cnt > 1:
        _sort_pairs(buf, cnt)
    f0 = f1 = f2 = 0.0
    for t in range(cnt):
        m, q = buf[2 * t], buf[2 * t + 1]
        d0, d1, d2 = x0 - ipos[q, 0], x1 - ipos[q, 1], x2 - ipos[q, 2]
        dist = math.sqrt(dot3(d0, d1, d2, d0, d1, d2))
        g0, g1, g2 = pair_push(i, m, d0, d1, d2, dist, c)
        f0 += g0
        f1 += g1
        f2 += g2
    return f0, f1, f2


@jit()
def grid_collisions(
    i: int,
    x0: float,
    x1: float,
    x2: float,
    grid: Grid,
    c: Local,
    buf: Index,
) -> tuple[float, float, float, float, int]:
    """Inter-UAV term (m/s²) on real UAV ``i`` at ``x`` (m) from a grid of reach ≥ ``d_col``,
    the smallest squared distance (m²) to any UAV in the 27 cells around ``i`` (``inf`` if
    none) and how many UAVs are closer than ``d_col``. Gains and ``d_r`` come in ``c``.
    ``buf`` is scratch; a crowd that overflows it gets a larger one of its own.

    Inlined into the caller's loop, and no array is reassigned there: numba would otherwise
    pay atomic reference counts on every call or iteration.
    """
    cnt, seen = _grid_gather(i, x0, x1, x2, grid, c.d_col, buf)
    if 2 * cnt > buf.size:
        big = np.empty(2 * cnt, dtype=np.int64)
        cnt, seen = _grid_gather(i, x0, x1, x2, grid, c.d_col, big)
        f0, f1, f2 = _grid_sum(i, x0, x1, x2, grid.ipos, big, cnt, c)
    else:
        f0, f1, f2 = _grid_sum(i, x0, x1, x2, grid.ipos, buf, cnt, c)
    return f0, f1, f2, seen, cnt


@jit()
def grid_min_pass(p_b: Array, grid: Grid, slots: Index, lo: int, hi: int) -> float:
    """Smallest squared distance (m²) between UAVs ``slots[lo:hi]`` and any UAV in their 27
    neighbouring cells (``inf`` if none)."""
    inv_h, tmask, items, icell, ipos = grid.inv_h, grid.tmask, grid.items, grid.icell, grid.ipos
    runs = 3 if tmask >= 0 else 1
    best = np.inf
    for t in range(lo, hi):
        i = slots[t]
        x0, x1, x2 = p_b[i, 0], p_b[i, 1], p_b[i, 2]
        cx, cy, cz = math.floor(x0 * inv_h), math.floor(x1 * inv_h), math.floor(x2 * inv_h)
        for a in range(cx - 1, cx + 2):
            for c in range(cy - 1, cy + 2):
                for k in range(runs):
                    q_lo, q_hi = _run(grid, a, c, cz, k)
                    for q in range(q_lo, q_hi):
                        if runs == 3 and (
                            icell[q, 0] != a or icell[q, 1] != c or icell[q, 2] != cz - 1 + k
                        ):
                            continue  # another cell in the same bucket
                        if items[q] != i:
                            d0, d1, d2 = x0 - ipos[q, 0], x1 - ipos[q, 1], x2 - ipos[q, 2]
                            best = min(best, dot3(d0, d1, d2, d0, d1, d2))
    return best


@jit()
def exact_min_sep(p_b: Array, slots: Index, reach: float, seen: float) -> float:
    """Exact ``min_{i<m} ‖p_i − p_m‖`` (m) over the real UAVs ``slots`` (finite positions).

    ``seen`` is the smallest squared distance a grid of edge ``reach`` saw. If it is below
    ``reach``² it is the minimum (the grid sees every closer pair); else the minimum lies in
    ``[reach, √seen]`` and one grid of edge ``√seen`` finds it; if the grid saw nothing, the
    edge grows fourfold until it does. ``NaN`` for fewer than two UAVs.
    """
    n = slots.size
    if n < 2:
        return np.nan
    first = n - n  # 0, but not a constant: a constant argument would be a compilation of its own
    while True:
        if seen < np.inf:
            d = math.sqrt(seen)
            if d < reach:
                return d
            grid = grid_build(p_b, slots, d * (1.0 + 1e-9))
            return math.sqrt(min(seen, grid_min_pass(p_b, grid, slots, first, n)))
        reach *= 4.0
        seen = grid_min_pass(p_b, grid_build(p_b, slots, reach), slots, first, n)

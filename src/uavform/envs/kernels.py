"""The observation and the pair terms of the learning environments, compiled.

Contract: :func:`features` fills one feature row per UAV (the table of
:mod:`uavform.envs.observation`) and, per member, the sums the reward's terms are made of
(:data:`SUMS`: the close pairs' overlap ``Σ_{i<m} max(0, 1 − d_im / d_col)`` among the UAVs
present, the tracking, clearance and effort sums of :mod:`uavform.envs.reward` over the UAVs
that fly, how many fly and whether one touches an obstacle), in one pass over every member and
UAV (batch first, SI units in).

The obstacles' signed distances and normals come one of two ways, picked at run time (one
compilation serves both):

- from the obstacle parts of a built-in world (:class:`Parts`: the packed parts of
  :func:`uavform.engine.numba.records.pack_parts`), computed here as
  :meth:`uavform.world.Spheres.surface` and :meth:`uavform.world.Shapes.surface` compute them,
  operation for operation (a part's centre ``c(0) + v t``, its distance and normal as
  :mod:`uavform.model.shapes` forms them, an obstacle the least of its parts, the first on a
  tie): the same numbers, bit for bit; only the normals of the obstacles a UAV observes are
  formed;
- or from any world's :meth:`uavform.World.surface`, passed in as arrays.

The kernel is uncounted (``jit(counted=False)``): it allocates nothing, its scratch comes in.
The step's other kernels are in :mod:`uavform.envs.step_kernels`. Nothing compiles at import.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from uavform.engine.numba.obstacles import FIELDS, prism_surface
from uavform.engine.numba.terms import dot3, jit

__all__ = [
    "SUMS",
    "Parts",
    "Scratch",
    "features",
    "fill",
    "fill_range",
    "no_parts",
    "scratch",
    "surfaces",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]

#: The UAVs' state as :func:`fill` takes it: ``p``, ``v``, ``p_l``, ``o``, the slots' own
#: velocities (or none), the leader's velocity and the command flown.
State = tuple[Array, Array, Array, Array, Array, Array, Array]

#: The columns of the per-member sums, over the UAVs that fly.
SUMS = ("overlap", "tracking", "clearance", "effort", "count", "contact")

_R, _A, _W, _H, _UX, _UY, _KIND, _V = 3, 4, 5, 6, 7, 8, 9, 10
_SPHERE = 0.0


class Parts(NamedTuple):
    """A built-in world's obstacles for the kernel: ``part`` the packed parts at ``t = 0``
    ``(B, M, S, len(FIELDS))``, ``mask`` ``(B, M)`` the real obstacles, ``times`` s ``(B,)``
    each member's time, and ``placed``: whether part centres are ``c(0) + v t``
    (:class:`~uavform.world.Shapes`) or ``c(0)`` as they are
    (:class:`~uavform.world.Spheres`, every obstacle a sphere at rest)."""

    part: Array
    mask: Mask
    times: Array
    placed: bool


class Scratch(NamedTuple):
    """The kernel's room: picks ``(max(obstacles, neighbours, 1),)``, one UAV's distances
    ``(N,)`` and every pair's ``(N, N)``, each obstacle's distance ``(M,)`` and nearest part
    ``(M,)``."""

    picked: Index
    gaps: Array
    pairs: Array
    dist: Array
    part: Index


def no_parts() -> Parts:
    """The :class:`Parts` that say "the distances come in as arrays"."""
    return Parts(np.zeros((0, 0, 1, len(FIELDS))), np.zeros((0, 0), dtype=np.bool_),
                 np.zeros(0), False)  # fmt: skip


def scratch(N: int, M: int, counts: tuple[int, int]) -> Scratch:
    """Room for :func:`fill` with ``N`` UAVs, ``M`` obstacle slots and ``counts``."""
    n = max(counts[0], counts[1], 1)
    return Scratch(np.zeros(n, dtype=np.int64), np.zeros(max(N, 1)), np.zeros((N, N)),
                   np.zeros(max(M, 1)), np.zeros(max(M, 1), dtype=np.int64))  # fmt: skip


@jit(inline=True)
def _clip(x: float) -> float:
    return min(1.0, max(-1.0, x))


@jit(inline=True)
def _nearest(d: Array, size: int, count: int, picked: Index) -> int:
    """The indices of the ``count`` smallest finite entries of ``d[:size]``, nearest first
    (the lower index on a tie), into ``picked``; returns how many there are. One or two
    (the default observation) in one pass, the nearest two kept in hand."""
    if count == 0:
        return 0
    if count <= 2:
        b0, b1, j0, j1 = np.inf, np.inf, -1, -1
        for j in range(size):
            x = d[j]
            if x < b1:  # not NaN, not +inf, and nearer than the second
                if x < b0:
                    b1, j1, b0, j0 = b0, j0, x, j
                else:
                    b1, j1 = x, j
        picked[0] = j0
        if count == 2:
            picked[1] = j1
        return min(count, (1 if j0 >= 0 else 0) + (1 if j1 >= 0 else 0))
    n = 0
    for c in range(count):
        best, at = np.inf, -1
        for j in range(size):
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


@jit(inline=True)
def _centre(
    b: int, j: int, k: int, pt: Array, t: float, placed: bool
) -> tuple[float, float, float]:
    """Part ``k`` of obstacle ``j`` of member ``b``: its centre m at ``t`` s (``c(0) + v t``
    as :meth:`~uavform.config.obstacle_batch.ObstacleParams.centers_at` forms it, or ``c(0)``
    when not ``placed``)."""
    if not placed:
        return pt[b, j, k, 0], pt[b, j, k, 1], pt[b, j, k, 2]
    return (pt[b, j, k, 0] + pt[b, j, k, _V] * t, pt[b, j, k, 1] + pt[b, j, k, _V + 1] * t,
            pt[b, j, k, 2] + pt[b, j, k, _V + 2] * t)  # fmt: skip


@jit(inline=True)
def _part_distance(
    x0: float, x1: float, x2: float, b: int, j: int, k: int, pt: Array, t: float, placed: bool
) -> float:
    """The signed distance m of part ``k`` of obstacle ``j`` from ``x`` m (``+inf`` for a
    padding part): :func:`~uavform.model.shapes.sphere_surface` (``sqrt`` of einsum's sum,
    minus ρ) or :func:`~uavform.model.shapes.prism_surface`."""
    kind = pt[b, j, k, _KIND]
    if kind < 0.0:
        return np.inf
    c0, c1, c2 = _centre(b, j, k, pt, t, placed)
    r0, r1, r2 = x0 - c0, x1 - c1, x2 - c2
    if kind == _SPHERE:
        return float(math.sqrt(dot3(r0, r1, r2, r0, r1, r2)) - pt[b, j, k, _R])
    d, _, _, _ = prism_surface(
        r0, r1, r2, pt[b, j, k, _R], pt[b, j, k, _A], pt[b, j, k, _W], pt[b, j, k, _H],
        pt[b, j, k, _UX], pt[b, j, k, _UY],
    )  # fmt: skip
    return d


@jit(inline=True)
def _part_normal(
    x0: float, x1: float, x2: float, b: int, j: int, k: int, pt: Array, t: float, placed: bool,
    fallback: tuple[float, float, float],
) -> tuple[float, float, float]:  # fmt: skip
    """The outward unit normal of that part at ``x``: ``(p − c) / ‖p − c‖`` for a sphere
    (``fallback`` at its centre), the prism's gradient for a prism."""
    c0, c1, c2 = _centre(b, j, k, pt, t, placed)
    r0, r1, r2 = x0 - c0, x1 - c1, x2 - c2
    if pt[b, j, k, _KIND] == _SPHERE:
        dist = math.sqrt(dot3(r0, r1, r2, r0, r1, r2))
        if dist == 0.0:
            return fallback
        return r0 / dist, r1 / dist, r2 / dist
    _, n0, n1, n2 = prism_surface(
        r0, r1, r2, pt[b, j, k, _R], pt[b, j, k, _A], pt[b, j, k, _W], pt[b, j, k, _H],
        pt[b, j, k, _UX], pt[b, j, k, _UY],
    )  # fmt: skip
    return n0, n1, n2


@jit(inline=True)
def _obstacle(
    x0: float, x1: float, x2: float, b: int, j: int, world: Parts, t: float
) -> tuple[float, int]:
    """Obstacle ``j`` of member ``b`` seen from ``x`` m at ``t`` s: its signed distance m,
    the least of its parts' (``+inf`` for a padding slot), and that part (the first of the
    least, as ``argmin``; ``−1`` for a padding slot)."""
    pt, mask, _, placed = world
    best, at = np.inf, -1
    if mask[b, j]:
        for k in range(pt.shape[2]):
            d = _part_distance(x0, x1, x2, b, j, k, pt, t, placed)
            if at < 0 or d < best:
                best, at = d, k
    return best, at


@jit(counted=False)
def surfaces(points: Array, world: Parts, fallback: Array, dist: Array, normal: Array) -> None:
    """What :meth:`uavform.World.surface` gives for a built-in world, computed as the
    features compute it: every obstacle's signed distance m ``(B, N, M)`` (``+inf`` for a
    padding slot) and outward normal ``(B, N, M, 3)`` (zeros for a padding slot) into
    ``dist`` and ``normal``, for ``points`` m ``(B, N, 3)`` and the unit ``fallback``
    ``(B, 3)`` at a sphere's centre."""
    pt, times = world.part, world.times
    for b in range(points.shape[0]):
        fb = (fallback[b, 0], fallback[b, 1], fallback[b, 2])
        for i in range(points.shape[1]):
            x0, x1, x2 = points[b, i, 0], points[b, i, 1], points[b, i, 2]
            for j in range(pt.shape[1]):
                d, k = _obstacle(x0, x1, x2, b, j, world, times[b])
                dist[b, i, j] = d
                n = (0.0, 0.0, 0.0)
                if k >= 0:
                    n = _part_normal(x0, x1, x2, b, j, k, pt, times[b], world.placed, fb)
                normal[b, i, j, 0], normal[b, i, j, 1], normal[b, i, j, 2] = n


@jit(inline=True)
def _obstacle_columns(
    out: NDArray[np.float32], b: int, i: int, frame: Array,
    surface: tuple[Array, Array, Array], world: Parts, x: tuple[float, float, float],
    count: int, reach: float, room: Scratch,
) -> int:  # fmt: skip
    """Columns 6 … of UAV ``i``'s row: its ``count`` nearest obstacles' distances m over
    ``reach`` and normals in the frame ``frame[b]`` (the UAV at ``x`` m); returns the next
    column."""
    dist, normal, _ = surface
    pt, _, times, placed = world
    od, op, picked = room.dist, room.part, room.picked
    x0, x1, x2 = x
    from_parts = pt.shape[0] > 0
    if from_parts:
        M, t = pt.shape[1], times[b]
        for j in range(M):
            od[j], op[j] = _obstacle(x0, x1, x2, b, j, world, t)
    else:
        M = dist.shape[2]
        for j in range(M):
            od[j] = dist[b, i, j]
    got = _nearest(od, M, count, picked)
    col = 6
    for q in range(count):
        if q < got:
            j = picked[q]
            out[b, i, col] = _clip(od[j] / reach)
            if from_parts:
                fb = (frame[b, 0, 0], frame[b, 0, 1], frame[b, 0, 2])
                n0, n1, n2 = _part_normal(x0, x1, x2, b, j, op[j], pt, times[b], placed, fb)
            else:
                n0, n1, n2 = normal[b, i, j, 0], normal[b, i, j, 1], normal[b, i, j, 2]
            for c in range(3):
                s = 0.0
                s += frame[b, c, 0] * n0
                s += frame[b, c, 1] * n1
                s += frame[b, c, 2] * n2
                out[b, i, col + 1 + c] = _clip(s)
        else:
            out[b, i, col] = 1.0
            for c in range(3):
                out[b, i, col + 1 + c] = 0.0
        col += 4
    return col


@jit(inline=True)
def _neighbour_columns(
    out: NDArray[np.float32], b: int, i: int, col: int, frame: Array, p: Array, present: Mask,
    count: int, reach: float, room: Scratch,
) -> int:  # fmt: skip
    """Columns ``col`` … of UAV ``i``'s row: its ``count`` nearest neighbours among the
    ``present`` ones, from positions ``p`` m ``(B, N, 3)`` and their distances
    ``room.pairs`` m ``(N, N)``, in the frame ``frame[b]``; returns the next column."""
    picked, gaps, pairs = room.picked, room.gaps, room.pairs
    N = p.shape[1]
    for m in range(N):
        gaps[m] = pairs[i, m] if m != i and present[b, m] else np.inf
    got = _nearest(gaps, N, count, picked)
    for q in range(count):
        if q < got:
            m = picked[q]
            for c in range(3):
                s = 0.0
                for a in range(3):
                    s += frame[b, c, a] * (p[b, m, a] - p[b, i, a])
                out[b, i, col + c] = _clip(s / reach)
            out[b, i, col + 3] = _clip(gaps[m] / reach)
        else:
            for c in range(3):
                out[b, i, col + c] = 0.0
            out[b, i, col + 3] = 1.0
        col += 4
    return col


@jit(inline=True)
def _pairs(b: int, p: Array, pairs: Array) -> None:
    """Every UAV distance of member ``b``, m, into ``pairs`` ``(N, N)``: ``‖p_m − p_i‖``
    summed in index order, once per pair (the square of ``p_i − p_m`` is that of
    ``p_m − p_i``, bit for bit)."""
    N = p.shape[1]
    for i in range(N):
        for m in range(i + 1, N):
            d2 = 0.0
            for a in range(3):
                x = p[b, m, a] - p[b, i, a]
                d2 += x * x
            d = math.sqrt(d2)
            pairs[i, m] = d
            pairs[m, i] = d


@jit(counted=False)
def fill_range(
    lo: int, hi: int, state: State, frame: Array, surface: tuple[Array, Array, Array],
    world: Parts, masks: tuple[Mask, Mask, Mask], scales: tuple[Array, Array, float, float, float],
    counts: tuple[int, int], out: NDArray[np.float32], sums: Array, room: Scratch,
) -> None:  # fmt: skip
    """:func:`fill` for members ``lo … hi − 1``."""
    p, v, p_l, offset, slot, lead, command = state
    clearance = surface[2]
    active, present, mode = masks
    v_max, d_col, reach, margin, accel = scales
    n_obs, n_nb = counts
    N, F = p.shape[1], out.shape[2]
    own_slot = slot.shape[0] > 0
    for b in range(lo, hi):
        total = 0.0
        track = near = effort = 0.0
        count = 0
        touch = False
        _pairs(b, p, room.pairs)
        for i in range(N):
            if present[b, i]:
                for m in range(i + 1, N):
                    if present[b, m]:
                        total += max(0.0, 1.0 - room.pairs[i, m] / d_col[b])
            if not active[b, i]:
                for c in range(F):
                    out[b, i, c] = 0.0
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
                    e += frame[b, c, a] * (p[b, i, a] - p_l[b, a] - offset[b, i, a])
                    w += frame[b, c, a] * (v[b, i, a] - (slot[b, i, a] if own_slot else lead[b, a]))
                out[b, i, c] = _clip(e / reach)
                out[b, i, 3 + c] = _clip(w / v_max[b])
            x = (p[b, i, 0], p[b, i, 1], p[b, i, 2])
            col = _obstacle_columns(out, b, i, frame, surface, world, x, n_obs, reach, room)
            col = _neighbour_columns(out, b, i, col, frame, p, present, n_nb, reach, room)
            out[b, i, col] = 1.0 if mode[b] else 0.0
        sums[b, 0], sums[b, 1], sums[b, 2], sums[b, 3] = total, track, near, effort
        sums[b, 4], sums[b, 5] = count, 1.0 if touch else 0.0


@jit(counted=False)
def fill(
    state: State,
    frame: Array,
    surface: tuple[Array, Array, Array],
    world: Parts,
    masks: tuple[Mask, Mask, Mask],
    scales: tuple[Array, Array, float, float, float],
    counts: tuple[int, int],
    out: NDArray[np.float32],
    sums: Array,
    room: Scratch,
) -> None:
    """Fill ``out`` ``(B, N, F)`` with every UAV's features and ``sums`` ``(B, len(SUMS))``.

    ``state``: ``p`` m, ``v`` m/s ``(B, N, 3)``, ``p_l`` m ``(B, 3)``, the world-frame offsets
    ``o`` m ``(B, N, 3)``, the slots' desired velocities m/s ``(B, N, 3)`` (empty
    ``(0, 0, 3)``: each slot's is the leader's), the leader's velocity m/s ``(B, 3)`` and the
    command flown m/s² ``(B, N, 3)``; ``frame`` ``(B, 3, 3)``: rows ``d_f``, ``d_r``, ``d_u``
    (``d_f`` is also the normal at a sphere's centre); ``surface``: the obstacles' signed
    distances m ``(B, N, M)`` (``+inf`` for padding), unit normals ``(B, N, M, 3)`` — both
    unused (and may be empty) when ``world`` holds parts — and each UAV's clearance m
    ``(B, N)``; ``world``: a built-in world's parts (:class:`Parts`; :func:`no_parts`: the
    distances are in ``surface``); ``masks``: the UAVs that fly and the UAVs present (a
    failed UAV that holds its course is present, not flying) ``(B, N)``, and the mode χ
    ``(B,)``; a UAV sees the present ones as neighbours; ``scales``: ``v_max`` m/s ``(B,)``,
    ``d_col`` m ``(B,)``, ``reach`` m, the clearance margin m and the action scale m/s²;
    ``counts``: the obstacles and neighbours each UAV sees; ``room``: :func:`scratch`.
    """
    fill_range(0, out.shape[0], state, frame, surface, world, masks, scales, counts, out, sums,
             room)  # fmt: skip


def features(
    state: tuple[Array, Array, Array, Array, Array, Array],
    frame: Array,
    surface: tuple[Array, Array, Array],
    masks: tuple[Mask, Mask, Mask],
    scales: tuple[Array, Array, float, float, float],
    counts: tuple[int, int],
    out: NDArray[np.float32],
    sums: Array,
    world: Parts | None = None,
) -> None:
    """:func:`fill` with its scratch made here: ``state`` ``(p, v, p_l, o, slot, u)`` with
    every slot's desired velocity ``(B, N, 3)``; ``world``: ``None`` for the distances in
    ``surface``; the other arguments as there, every array C-ordered of its dtype."""
    parts = no_parts() if world is None else world
    M = parts.part.shape[1] if world is not None else surface[0].shape[2]
    room = scratch(state[0].shape[1], M, counts)
    p, v, p_l, offset, slot, command = state
    full = (p, v, p_l, offset, slot, np.zeros((p.shape[0], 3)), command)
    fill(full, frame, surface, parts, masks, scales, counts, out, sums, room)

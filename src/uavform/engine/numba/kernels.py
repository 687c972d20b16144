"""The compiled phases of a sample for the ``numba`` backend (see :mod:`uavform.engine.numba.step`).

Contract: numba-compiled drivers over the batch-first arrays of one sample. Phase 1
(:func:`references_serial`, :func:`references_parallel`) writes the flag, offsets and centre
error; phase 2 (:func:`commands_serial`, :func:`commands_by_member`, :func:`commands_by_uav`)
the command, clearance and minimum separation; :func:`advance_serial` and
:func:`advance_parallel` step 5. The ``_parallel`` / ``by_`` variants split members or one
member's UAVs across threads; members share nothing, so every split gives the same numbers.
Small members run a flat all-pairs loop (:func:`_members_all_pairs`), large ones the grid of
:mod:`uavform.engine.numba.neighbours` and the tree of :mod:`uavform.engine.numba.obstacle_tree`.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.engine.numba.neighbours import (
    Grid,
    exact_min_sep,
    grid_build,
    grid_collisions,
    grid_min_pass,
)
from uavform.engine.numba.obstacle_tree import STACK, Tree, tree_obstacles
from uavform.engine.numba.terms import (
    S_DCOL,
    S_DMIN,
    S_DOBS,
    S_DT,
    S_KCOL,
    S_KOBS,
    S_KP,
    S_KV,
    clip_update,
    collisions_all_pairs,
    dot3,
    jit,
    min_sep_all_pairs,
    nearer,
    obstacle_push,
    obstacles_all_pairs,
    pair_push,
    references,
    sq3,
)

__all__ = [
    "CHUNK",
    "MEMBER_CHUNKS",
    "advance_parallel",
    "advance_serial",
    "commands_by_member",
    "commands_by_uav",
    "commands_serial",
    "pairs_by_member",
    "pairs_serial",
    "references_parallel",
    "references_serial",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]

#: UAVs per task when one member's UAVs are split across threads.
CHUNK = 256
#: Tasks a batch's members are split into across threads.
MEMBER_CHUNKS = 64

#: Scratch of one thread: obstacle hits, UAV neighbours, tree stack and bounds.
Buffers = tuple[Index, Index, Index, Array]


@jit()
def references_serial(
    p: Array, p_l: Array, o_prev: Array, sc: Array, frame: Array, v_shape: Array,
    single_file: Array, uav_mask: Mask, centers: Array, radii: Array,
    chi: Mask, o_leader: Array, o_world: Array, e_c: Array,
) -> None:  # fmt: skip
    references(0, p.shape[0], p, p_l, o_prev, sc, frame, v_shape, single_file, uav_mask,
               centers, radii, chi, o_leader, o_world, e_c)  # fmt: skip


@jit(parallel=True)
def references_parallel(
    p: Array, p_l: Array, o_prev: Array, sc: Array, frame: Array, v_shape: Array,
    single_file: Array, uav_mask: Mask, centers: Array, radii: Array,
    chi: Mask, o_leader: Array, o_world: Array, e_c: Array,
) -> None:  # fmt: skip
    n_b = p.shape[0]
    n_chunks = min(n_b, MEMBER_CHUNKS)
    for c in numba.prange(n_chunks):
        references(c * n_b // n_chunks, (c + 1) * n_b // n_chunks, p, p_l, o_prev, sc, frame,
                   v_shape, single_file, uav_mask, centers, radii, chi, o_leader, o_world,
                   e_c)  # fmt: skip


@jit()
def _buffers() -> Buffers:
    return (np.empty(16, dtype=np.int64), np.empty(32, dtype=np.int64),
            np.empty(STACK, dtype=np.int64), np.empty(STACK))  # fmt: skip


@jit()
def _nan_flags(p_b: Array, mask_b: Mask) -> tuple[bool, bool]:
    """Whether any slot, and any real UAV, of a member has a ``NaN`` coordinate."""
    any_slot = False
    any_real = False
    for i in range(p_b.shape[0]):
        if p_b[i, 0] != p_b[i, 0] or p_b[i, 1] != p_b[i, 1] or p_b[i, 2] != p_b[i, 2]:
            any_slot = True
            any_real = any_real or mask_b[i]
    return any_slot, any_real


@jit()
def _member_commands(
    b: int, lo: int, hi: int, p: Array, v: Array, p_l: Array, o: Array, v_l: Array,
    sc: Array, frame: Array, uav_mask: Mask, centers: Array, radii: Array, mask: Mask,
    slots: Index, grid: Grid, use_grid: bool, tree: Tree, use_tree: bool, m_real: int,
    rho_max: float, nan_any: bool, u: Array, clear: Array, bufs: Buffers,
) -> float:  # fmt: skip
    """Step 4 and the clearance for slots ``lo … hi−1`` of member ``b``, into ``u`` and
    ``clear``. Returns the smallest squared distance (m²) from one of these real UAVs to
    another that the search saw (every other one on the all-pairs path); ``bufs`` is scratch.

    ``NaN`` positions spread as in the reference, whose sums multiply a zero magnitude by
    a ``NaN`` direction: one ``NaN`` UAV makes every inter-UAV term ``NaN``, and its own
    obstacle term and clearance ``NaN``.
    """
    p_b, centers_b, radii_b, mask_b = p[b], centers[b], radii[b], mask[b]
    kp, kv = sc[b, S_KP], sc[b, S_KV]
    k_obs, d_obs, d_min = sc[b, S_KOBS], sc[b, S_DOBS], sc[b, S_DMIN]
    k_col, d_col = sc[b, S_KCOL], sc[b, S_DCOL]
    r0, r1, r2 = frame[b, 1, 0], frame[b, 1, 1], frame[b, 1, 2]
    l0, l1, l2 = p_l[b, 0], p_l[b, 1], p_l[b, 2]
    w0, w1, w2 = v_l[b, 0], v_l[b, 1], v_l[b, 2]
    obuf, nbuf, stack, bound = bufs
    seen = np.inf
    for i in range(lo, hi):
        x0, x1, x2 = p_b[i, 0], p_b[i, 1], p_b[i, 2]
        t0 = kp * ((l0 + o[b, i, 0]) - x0) + kv * (w0 - v[b, i, 0])
        t1 = kp * ((l1 + o[b, i, 1]) - x1) + kv * (w1 - v[b, i, 1])
        t2 = kp * ((l2 + o[b, i, 2]) - x2) + kv * (w2 - v[b, i, 2])
        if radii_b.size == 0:
            f0, f1, f2, cl = 0.0, 0.0, 0.0, np.inf
        elif x0 != x0 or x1 != x1 or x2 != x2:
            f0, f1, f2 = np.nan, np.nan, np.nan
            cl = np.nan if m_real > 0 else np.inf
        elif use_tree:
            f0, f1, f2, cl = tree_obstacles(
                x0, x1, x2, b, tree, centers_b, radii_b, rho_max, k_obs, d_obs, d_min,
                r0, r1, r2, obuf, stack, bound,
            )  # fmt: skip
        else:
            f0, f1, f2, cl = obstacles_all_pairs(
                x0, x1, x2, centers_b, radii_b, mask_b, k_obs, d_obs, d_min, r0, r1, r2
            )
        if nan_any:
            g0, g1, g2 = np.nan, np.nan, np.nan
        elif not uav_mask[b, i]:
            g0, g1, g2 = 0.0, 0.0, 0.0
        elif use_grid:
            g0, g1, g2, s = grid_collisions(
                i, x0, x1, x2, grid, k_col, d_col, d_min, r0, r1, r2, nbuf
            )
            seen = min(seen, s)
        else:
            g0, g1, g2, s = collisions_all_pairs(i, p_b, slots, k_col, d_col, d_min, r0, r1, r2)
            seen = min(seen, s)
        u[b, i, 0] = (t0 + f0) + g0
        u[b, i, 1] = (t1 + f1) + g1
        u[b, i, 2] = (t2 + f2) + g2
        clear[b, i] = cl
    return seen


@jit()
def _grid_reach(hint: float, d_col: float) -> float:
    """The grid's reach (m): at least ``d_col`` for the inter-UAV term; up to ``4 d_col`` when
    the last minimum separation ``hint`` says that a grid of ``d_col`` would see no pair (then
    the exact minimum needs a second grid, see
    :func:`uavform.engine.numba.neighbours.exact_min_sep`)."""
    if not hint > d_col:  # also NaN
        return d_col
    return min(hint, 4.0 * d_col)


@jit()
def _members(
    members: Index, t_lo: int, t_hi: int, p: Array, v: Array, p_l: Array, o: Array,
    v_l: Array, sc: Array, frame: Array, uav_mask: Mask, centers: Array, radii: Array,
    mask: Mask, slots_flat: Index, slots_off: Index, no_grid: Grid, tree: Tree,
    m_real: Index, rho_max: Array, reach: Array, use_grid: Mask, use_tree: Mask,
    u: Array, clear: Array, min_sep: Array,
) -> None:  # fmt: skip
    """Step 4, clearance and minimum separation of members ``members[t_lo:t_hi]``."""
    bufs = _buffers()
    for t in range(t_lo, t_hi):
        b = members[t]
        p_b = p[b]
        d_col = sc[b, S_DCOL]
        slots = slots_flat[slots_off[b] : slots_off[b + 1]]
        nan_any, nan_real = _nan_flags(p_b, uav_mask[b])
        grid_on = use_grid[b] and not nan_any
        edge = _grid_reach(reach[b], d_col)
        grid = grid_build(p_b, slots, edge) if grid_on else no_grid
        seen = _member_commands(
            b, 0, p_b.shape[0], p, v, p_l, o, v_l, sc, frame, uav_mask, centers, radii, mask,
            slots, grid, grid_on, tree, use_tree[b], m_real[b], rho_max[b], nan_any, u,
            clear, bufs,
        )  # fmt: skip
        if slots.size < 2 or nan_real:
            min_sep[b] = np.nan
        elif use_grid[b]:
            min_sep[b] = exact_min_sep(p_b, slots, edge if grid_on else d_col, seen)
            reach[b] = min_sep[b] * 1.1
        elif nan_any:  # the inter-UAV terms were skipped: NaN whatever the distances
            min_sep[b] = min_sep_all_pairs(p_b, slots)
        else:
            min_sep[b] = math.sqrt(seen)


@jit()
def _members_all_pairs(
    members: Index, t_lo: int, t_hi: int, p: Array, v: Array, p_l: Array, o: Array,
    v_l: Array, sc: Array, frame: Array, uav_mask: Mask, centers: Array, radii: Array,
    mask: Mask, m_real: Index, u: Array, clear: Array, min_sep: Array,
) -> None:  # fmt: skip
    """:func:`_members` for members without grid or tree, written flat (full arrays indexed
    in place, only scalar helpers called), since small members are many and cheap."""
    n, m_slots = p.shape[1], radii.shape[1]
    for t in range(t_lo, t_hi):
        b = members[t]
        kp, kv = sc[b, S_KP], sc[b, S_KV]
        k_obs, d_obs, d_min = sc[b, S_KOBS], sc[b, S_DOBS], sc[b, S_DMIN]
        k_col, d_col = sc[b, S_KCOL], sc[b, S_DCOL]
        loose = d_col * d_col * (1.0 + 1e-12)  # beyond this, sqrt(s) >= d_col for sure
        r0, r1, r2 = frame[b, 1, 0], frame[b, 1, 1], frame[b, 1, 2]
        l0, l1, l2 = p_l[b, 0], p_l[b, 1], p_l[b, 2]
        w0, w1, w2 = v_l[b, 0], v_l[b, 1], v_l[b, 2]
        nan_any = nan_real = False
        n_real = 0
        for i in range(n):
            if p[b, i, 0] != p[b, i, 0] or p[b, i, 1] != p[b, i, 1] or p[b, i, 2] != p[b, i, 2]:
                nan_any = True
                nan_real = nan_real or uav_mask[b, i]
            n_real += uav_mask[b, i]
        seen = np.inf
        for i in range(n):
            x0, x1, x2 = p[b, i, 0], p[b, i, 1], p[b, i, 2]
            t0 = kp * ((l0 + o[b, i, 0]) - x0) + kv * (w0 - v[b, i, 0])
            t1 = kp * ((l1 + o[b, i, 1]) - x1) + kv * (w1 - v[b, i, 1])
            t2 = kp * ((l2 + o[b, i, 2]) - x2) + kv * (w2 - v[b, i, 2])
            f0 = f1 = f2 = 0.0
            cl = np.inf
            if m_slots > 0 and (x0 != x0 or x1 != x1 or x2 != x2):
                f0 = f1 = f2 = np.nan
                cl = np.nan if m_real[b] > 0 else np.inf
            else:
                for j in range(m_slots):
                    if not mask[b, j]:
                        continue
                    d0, d1, d2 = x0 - centers[b, j, 0], x1 - centers[b, j, 1], x2 - centers[b, j, 2]
                    rho = radii[b, j]
                    cl = nearer(cl, sq3(d0, d1, d2), rho)
                    s = dot3(d0, d1, d2, d0, d1, d2)
                    if s > (d_obs + rho) * (d_obs + rho) * (1.0 + 1e-12):
                        continue  # sqrt(s) - rho >= d_obs for sure
                    dist = math.sqrt(s)
                    if dist - rho < d_obs:
                        g0, g1, g2 = obstacle_push(d0, d1, d2, dist, rho, k_obs, d_obs, d_min,
                                                   r0, r1, r2)  # fmt: skip
                        f0 += g0
                        f1 += g1
                        f2 += g2
            c0 = c1 = c2 = 0.0
            if nan_any:
                c0 = c1 = c2 = np.nan
            elif uav_mask[b, i]:
                for m in range(n):
                    if m == i or not uav_mask[b, m]:
                        continue
                    d0, d1, d2 = x0 - p[b, m, 0], x1 - p[b, m, 1], x2 - p[b, m, 2]
                    s = dot3(d0, d1, d2, d0, d1, d2)
                    seen = min(seen, s)
                    if s > loose:
                        continue
                    dist = math.sqrt(s)
                    if dist < d_col:
                        g0, g1, g2 = pair_push(i, m, d0, d1, d2, dist, k_col, d_col, d_min,
                                               r0, r1, r2)  # fmt: skip
                        c0 += g0
                        c1 += g1
                        c2 += g2
            u[b, i, 0] = (t0 + f0) + c0
            u[b, i, 1] = (t1 + f1) + c1
            u[b, i, 2] = (t2 + f2) + c2
            clear[b, i] = cl
        if n_real < 2 or nan_real:
            min_sep[b] = np.nan
        elif nan_any:  # the inter-UAV terms were skipped (NaN in a padding slot)
            for i in range(n):
                for m in range(i + 1, n):
                    if uav_mask[b, i] and uav_mask[b, m]:
                        d0, d1, d2 = (
                            p[b, i, 0] - p[b, m, 0],
                            p[b, i, 1] - p[b, m, 1],
                            p[b, i, 2] - p[b, m, 2],
                        )
                        seen = min(seen, dot3(d0, d1, d2, d0, d1, d2))
            min_sep[b] = math.sqrt(seen)
        else:
            min_sep[b] = math.sqrt(seen)


@jit()
def pairs_serial(
    members: Index, p: Array, v: Array, p_l: Array, o: Array, v_l: Array, sc: Array,
    frame: Array, uav_mask: Mask, centers: Array, radii: Array, mask: Mask, m_real: Index,
    u: Array, clear: Array, min_sep: Array,
) -> None:  # fmt: skip
    """Phase 2 for ``members`` that all use all pairs (so the searches are never compiled)."""
    _members_all_pairs(members, 0, members.size, p, v, p_l, o, v_l, sc, frame, uav_mask,
                       centers, radii, mask, m_real, u, clear, min_sep)  # fmt: skip


@jit(parallel=True)
def pairs_by_member(
    members: Index, p: Array, v: Array, p_l: Array, o: Array, v_l: Array, sc: Array,
    frame: Array, uav_mask: Mask, centers: Array, radii: Array, mask: Mask, m_real: Index,
    u: Array, clear: Array, min_sep: Array,
) -> None:  # fmt: skip
    """:func:`pairs_serial` with the members split into chunks across threads."""
    n = members.size
    n_chunks = min(n, MEMBER_CHUNKS)
    for c in numba.prange(n_chunks):
        _members_all_pairs(members, c * n // n_chunks, (c + 1) * n // n_chunks, p, v, p_l, o,
                           v_l, sc, frame, uav_mask, centers, radii, mask, m_real, u, clear,
                           min_sep)  # fmt: skip


@jit()
def commands_serial(
    members: Index, pairs: Mask, p: Array, v: Array, p_l: Array, o: Array, v_l: Array,
    sc: Array, frame: Array, uav_mask: Mask, centers: Array, radii: Array, mask: Mask,
    slots_flat: Index, slots_off: Index, no_grid: Grid, tree: Tree, m_real: Index,
    rho_max: Array, reach: Array, use_grid: Mask, use_tree: Mask, u: Array, clear: Array,
    min_sep: Array,
) -> None:  # fmt: skip
    """Phase 2 for ``members``; ``pairs`` (same length) marks those on the all-pairs path."""
    _commands_range(members, pairs, 0, members.size, p, v, p_l, o, v_l, sc, frame, uav_mask,
                    centers, radii, mask, slots_flat, slots_off, no_grid, tree, m_real,
                    rho_max, reach, use_grid, use_tree, u, clear, min_sep)  # fmt: skip


@jit(parallel=True)
def commands_by_member(
    members: Index, pairs: Mask, p: Array, v: Array, p_l: Array, o: Array, v_l: Array,
    sc: Array, frame: Array, uav_mask: Mask, centers: Array, radii: Array, mask: Mask,
    slots_flat: Index, slots_off: Index, no_grid: Grid, tree: Tree, m_real: Index,
    rho_max: Array, reach: Array, use_grid: Mask, use_tree: Mask, u: Array, clear: Array,
    min_sep: Array,
) -> None:  # fmt: skip
    """:func:`commands_serial` with the members split into chunks across threads."""
    n = members.size
    n_chunks = min(n, MEMBER_CHUNKS)
    for c in numba.prange(n_chunks):
        _commands_range(members, pairs, c * n // n_chunks, (c + 1) * n // n_chunks, p, v, p_l,
                        o, v_l, sc, frame, uav_mask, centers, radii, mask, slots_flat,
                        slots_off, no_grid, tree, m_real, rho_max, reach, use_grid, use_tree, u,
                        clear, min_sep)  # fmt: skip


@jit()
def _commands_range(
    members: Index, pairs: Mask, t_lo: int, t_hi: int, p: Array, v: Array, p_l: Array,
    o: Array, v_l: Array, sc: Array, frame: Array, uav_mask: Mask, centers: Array,
    radii: Array, mask: Mask, slots_flat: Index, slots_off: Index, no_grid: Grid, tree: Tree,
    m_real: Index, rho_max: Array, reach: Array, use_grid: Mask, use_tree: Mask, u: Array,
    clear: Array, min_sep: Array,
) -> None:  # fmt: skip
    """Runs of consecutive all-pairs members go to the flat kernel, the others one by one."""
    t = t_lo
    while t < t_hi:
        e = t + 1
        while e < t_hi and pairs[e] == pairs[t]:
            e += 1
        if pairs[t]:
            _members_all_pairs(members, t, e, p, v, p_l, o, v_l, sc, frame, uav_mask, centers,
                               radii, mask, m_real, u, clear, min_sep)  # fmt: skip
        else:
            _members(members, t, e, p, v, p_l, o, v_l, sc, frame, uav_mask, centers, radii,
                     mask, slots_flat, slots_off, no_grid, tree, m_real, rho_max, reach, use_grid,
                     use_tree, u, clear, min_sep)  # fmt: skip
        t = e


@jit(parallel=True)
def _grid_min_threaded(p_b: Array, grid: Grid, slots: Index) -> float:
    n = slots.size
    n_chunks = (n + CHUNK - 1) // CHUNK
    part = np.empty(n_chunks)
    for c in numba.prange(n_chunks):
        part[c] = grid_min_pass(p_b, grid, slots, c * CHUNK, min(n, (c + 1) * CHUNK))
    return float(part.min())


@jit()
def _exact_min_sep_threaded(p_b: Array, slots: Index, reach: float, seen: float) -> float:
    """:func:`uavform.engine.numba.neighbours.exact_min_sep` with its grid passes split across
    threads."""
    while True:
        if seen < np.inf:
            d = math.sqrt(seen)
            if d < reach:
                return d
            grid = grid_build(p_b, slots, d * (1.0 + 1e-9))
            return math.sqrt(min(seen, _grid_min_threaded(p_b, grid, slots)))
        reach *= 4.0
        seen = _grid_min_threaded(p_b, grid_build(p_b, slots, reach), slots)


@jit(parallel=True)
def commands_by_uav(
    b: int, p: Array, v: Array, p_l: Array, o: Array, v_l: Array, sc: Array, frame: Array,
    uav_mask: Mask, centers: Array, radii: Array, mask: Mask, slots_flat: Index,
    slots_off: Index, no_grid: Grid, tree: Tree, m_real: Index, rho_max: Array,
    reach: Array, use_tree: Mask, u: Array, clear: Array, min_sep: Array,
) -> None:  # fmt: skip
    """One large member on the grid, its UAVs split into chunks across threads."""
    p_b = p[b]
    n = p_b.shape[0]
    slots = slots_flat[slots_off[b] : slots_off[b + 1]]
    nan_any, nan_real = _nan_flags(p_b, uav_mask[b])
    edge = _grid_reach(reach[b], sc[b, S_DCOL])
    grid = no_grid if nan_any else grid_build(p_b, slots, edge)
    n_chunks = (n + CHUNK - 1) // CHUNK
    part = np.empty(n_chunks)
    for c in numba.prange(n_chunks):
        part[c] = _member_commands(
            b, c * CHUNK, min(n, (c + 1) * CHUNK), p, v, p_l, o, v_l, sc, frame, uav_mask,
            centers, radii, mask, slots, grid, not nan_any, tree, use_tree[b], m_real[b],
            rho_max[b], nan_any, u, clear, _buffers(),
        )  # fmt: skip
    if slots.size < 2 or nan_real:
        min_sep[b] = np.nan
    else:
        reach_seen = sc[b, S_DCOL] if nan_any else edge
        min_sep[b] = _exact_min_sep_threaded(p_b, slots, reach_seen, part.min())
        reach[b] = min_sep[b] * 1.1


@jit()
def advance_serial(
    p: Array, v: Array, u: Array, p_l: Array, v_l: Array, sc: Array, frame: Array,
    p_out: Array, v_out: Array, pl_out: Array,
) -> None:  # fmt: skip
    clip_update(0, p.shape[0], 0, p.shape[1], p, v, u, sc, frame, p_out, v_out)
    for b in range(p.shape[0]):
        for c in range(3):
            pl_out[b, c] = p_l[b, c] + v_l[b, c] * sc[b, S_DT]


@jit(parallel=True)
def advance_parallel(
    p: Array, v: Array, u: Array, p_l: Array, v_l: Array, sc: Array, frame: Array,
    p_out: Array, v_out: Array, pl_out: Array,
) -> None:  # fmt: skip
    n_b, n = p.shape[0], p.shape[1]
    if n_b >= MEMBER_CHUNKS:
        for c in numba.prange(MEMBER_CHUNKS):
            lo, hi = c * n_b // MEMBER_CHUNKS, (c + 1) * n_b // MEMBER_CHUNKS
            clip_update(lo, hi, 0, n, p, v, u, sc, frame, p_out, v_out)
    else:
        per = (n + CHUNK - 1) // CHUNK
        for c in numba.prange(n_b * per):
            b, k = c // per, c % per
            clip_update(b, b + 1, k * CHUNK, min(n, (k + 1) * CHUNK), p, v, u, sc, frame,
                        p_out, v_out)  # fmt: skip
    for b in range(n_b):
        for c in range(3):
            pl_out[b, c] = p_l[b, c] + v_l[b, c] * sc[b, S_DT]

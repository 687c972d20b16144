"""docs/model.md for one batch member at one sample, compiled: the one per-UAV command.

Contract: numba-compiled functions on member ``b`` of the records of
:mod:`uavform.engine.numba.records`. :func:`references` computes steps 1–3 up to the leader
speed (flag, offsets, centre error), :func:`leader_velocity` the leader speed, and
:func:`uav_command` step 4 for one UAV: tracking plus the obstacle term and clearance (over
all the member's obstacles, or their tree) plus the inter-UAV term (over all pairs, or the
member's grid), the searches chosen by parameter. :func:`command_task` runs it over
one task of :data:`~uavform.engine.numba.records.TASK_UAVS` UAVs, :func:`min_separation`
finishes the sample's minimum separation and :func:`update_task` applies step 5 with each
member's vehicle (the point mass, or the thrust-limited model of
:mod:`uavform.engine.numba.vehicle`). Every
caller — the whole-run loop of :mod:`uavform.engine.numba.loop` and the per-sample entry
points of :mod:`uavform.engine.numba.step` — goes through these, so the model is written
once. Arrays are indexed in place: each new array reference would cost numba an atomic
reference-count update in the hot loops.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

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
from uavform.engine.numba.obstacles import (
    Obstacles,
    obstacle_sides,
    obstacles_all_pairs,
    place,
)
from uavform.engine.numba.records import TASK_UAVS, Model, State, Work
from uavform.engine.numba.route import route_advance, route_course, route_sides
from uavform.engine.numba.terms import (
    Local,
    collisions_all_pairs,
    dot3,
    jit,
    lead_velocity,
    min_sep_all_pairs,
)
from uavform.engine.numba.vehicle import THRUST_LIMITED, thrust_uav

__all__ = [
    "Scratch",
    "advance_leader",
    "command_task",
    "course",
    "leader_velocity",
    "local",
    "member_grid",
    "min_separation",
    "nan_flags",
    "obstacles",
    "references",
    "scratch",
    "thrust_task",
    "uav_command",
    "update_task",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]


class Scratch(NamedTuple):
    """Scratch of one thread: obstacle hits, UAV neighbours, tree stack and bounds."""

    hits: Index
    near: Index
    stack: Index
    bound: Array


@jit()
def scratch() -> Scratch:
    """Fresh :class:`Scratch` (a crowd that overflows it gets a larger one of its own)."""
    return Scratch(
        np.empty(16, dtype=np.int64),
        np.empty(32, dtype=np.int64),
        np.empty(STACK, dtype=np.int64),
        np.empty(STACK),
    )


@jit(inline=True)
def obstacles(md: Model, wk: Work) -> Obstacles:
    """The batch's obstacle parts at this sample (``wk.part``)."""
    return Obstacles(wk.part, md.mask)


@jit(inline=True)
def course(b: int, md: Model, st: State, wk: Work) -> None:
    """The course of member ``b`` at this sample (docs/model.md, "Routes"): on its route, at
    the arc length ``st.sigma[b]`` flown, the level frame of the path's tangent into
    ``wk.frame[b]``, the tangent into ``wk.tangent[b]`` and the turn rate (1/m) into
    ``wk.rate[b]``, as :func:`uavform.engine.course.course_at` (a call of its own). A member
    without a route keeps the heading's frame, ``d_f`` and no turn, which
    :func:`~uavform.engine.numba.records.make_work` put there."""
    mb = md.member[b]
    if mb.route_on:
        route_course(b, st.sigma[b], md.route, mb.pieces, wk.frame, wk.tangent, wk.rate)


@jit(inline=True)
def references(b: int, t: float, md: Model, st: State, wk: Work) -> None:
    """Steps 1–3 of docs/model.md up to the leader speed for member ``b`` at time ``t`` s:
    places its moving obstacles (``wk.part``), finds its course (:func:`course`) and writes
    ``wk.chi`` (along the route for a member on one), ``wk.o_leader`` (O(k),
    leader frame, m), ``wk.offset`` (world frame, m), ``wk.e_c`` (m)."""
    frame = wk.frame
    p, p_l, o_prev, uav_mask = st.p, st.p_l, st.o_prev, md.uav_mask
    v_shape, single_file, o_leader, o_world = md.v_shape, md.single_file, wk.o_leader, wk.offset
    mb = md.member[b]
    if mb.moving:
        place(b, t, md.part, wk.part)
    course(b, md, st, wk)
    f0, f1, f2 = frame[b, 0, 0], frame[b, 0, 1], frame[b, 0, 2]
    r0, r1, r2 = frame[b, 1, 0], frame[b, 1, 1], frame[b, 1, 2]
    u0, u1, u2 = frame[b, 2, 0], frame[b, 2, 1], frame[b, 2, 2]
    x0, x1, x2 = p_l[b, 0], p_l[b, 1], p_l[b, 2]
    if mb.route_on:
        left, right = route_sides(b, obstacles(md, wk), md.route, mb.pieces, st.sigma[b],
                                  mb.r_det, mb.w_det)  # fmt: skip
    else:
        left, right = obstacle_sides(b, x0, x1, x2, obstacles(md, wk), frame, mb.r_det,
                                     mb.w_det)  # fmt: skip
    flag = left and right
    wk.chi[b] = flag
    lam = mb.smoothing
    keep = 1.0 - lam
    count = 0
    ps0 = ps1 = ps2 = os0 = os1 = os2 = 0.0
    for i in range(v_shape.shape[1]):
        if flag:
            g0, g1, g2 = single_file[b, i, 0], single_file[b, i, 1], single_file[b, i, 2]
        else:
            g0, g1, g2 = v_shape[b, i, 0], v_shape[b, i, 1], v_shape[b, i, 2]
        a = keep * o_prev[b, i, 0] + lam * g0
        c = keep * o_prev[b, i, 1] + lam * g1
        e = keep * o_prev[b, i, 2] + lam * g2
        o_leader[b, i, 0], o_leader[b, i, 1], o_leader[b, i, 2] = a, c, e
        w0 = (a * f0 + c * r0) + e * u0
        w1 = (a * f1 + c * r1) + e * u1
        w2 = (a * f2 + c * r2) + e * u2
        o_world[b, i, 0], o_world[b, i, 1], o_world[b, i, 2] = w0, w1, w2
        if uav_mask[b, i]:
            count += 1
            ps0, ps1, ps2 = ps0 + p[b, i, 0], ps1 + p[b, i, 1], ps2 + p[b, i, 2]
            os0, os1, os2 = os0 + w0, os1 + w1, os2 + w2
    n = float(count)
    d0 = ps0 / n - (x0 + os0 / n)
    d1 = ps1 / n - (x1 + os1 / n)
    d2 = ps2 / n - (x2 + os2 / n)
    wk.e_c[b] = math.sqrt(dot3(d0, d1, d2, d0, d1, d2))


@jit(inline=True)
def leader_velocity(b: int, md: Model, wk: Work) -> None:
    """Step 3's leader velocity ``v_l`` (m/s) of member ``b`` from ``wk.e_c``, with the C
    library's ``exp`` (see :mod:`uavform.engine.numba.terms`), along ``wk.tangent`` (``d_f``
    off a route), with ``wk.omega`` (rad/s) the rate at which the slots turn where the
    followers track them (0 off a route)."""
    mb = md.member[b]
    excess = wk.e_c[b] - mb.e_th
    if excess < 0.0:  # np.maximum(0, x): NaN stays NaN
        excess = 0.0
    speed = mb.v_ref * math.exp(-mb.lambda_s * excess / mb.e_scale)
    for a in range(3):
        wk.v_l[b, a] = speed * wk.tangent[b, a]
    wk.omega[b] = speed * wk.rate[b] if mb.slot else 0.0


@jit(inline=True)
def local(b: int, md: Model, st: State, wk: Work) -> Local:
    """Member ``b``'s gains, ``d_r`` and leader state at this sample, packed by value."""
    mb, p_l, v_l = md.member[b], st.p_l, wk.v_l
    fr = wk.frame
    om = wk.omega[b]
    return Local(
        mb.kp,
        mb.kv,
        mb.k_obs,
        mb.d_obs,
        mb.d_min,
        mb.k_col,
        mb.d_col,
        fr[b, 1, 0],
        fr[b, 1, 1],
        fr[b, 1, 2],
        p_l[b, 0],
        p_l[b, 1],
        p_l[b, 2],
        v_l[b, 0],
        v_l[b, 1],
        v_l[b, 2],
        om,
    )


@jit(inline=True)
def nan_flags(b: int, md: Model, st: State) -> tuple[bool, bool]:
    """Whether any slot, and any real UAV, of member ``b`` has a ``NaN`` coordinate."""
    p, uav_mask = st.p, md.uav_mask
    # not the literal False: a callee that takes the flags would be compiled for a literal
    # type too, while numba's type inference is still refining them
    any_slot = any_real = p.shape[0] < 0
    for i in range(p.shape[1]):
        if p[b, i, 0] != p[b, i, 0] or p[b, i, 1] != p[b, i, 1] or p[b, i, 2] != p[b, i, 2]:
            any_slot = True
            any_real = any_real or uav_mask[b, i]
    return any_slot, any_real


@jit(inline=True)
def uav_command(
    b: int,
    i: int,
    c: Local,
    mb: Any,
    p: Array,
    v: Array,
    o: Array,
    ob: Obstacles,
    uav_mask: Mask,
    grid: Grid | None,
    tree: Tree | None,
    slots: Index,
    bufs: Scratch,
    nan_any: bool,
) -> tuple[float, float, float, float, float, int]:
    """Step 4 of docs/model.md for UAV ``i`` of member ``b``: the command ``u_i`` (m/s², 3
    components), the clearance ``min_j d_ij`` (m), the smallest squared distance (m²) to
    another real UAV that the search saw (every other one without a grid) and how many real
    UAVs are closer than ``d_col``. ``mb``: the member's row of ``Model.member``; the arrays
    are the batch's (``State.p``, ``State.v``, ``Work.offset``), taken out of their records by
    the caller once per task, not per UAV (each take costs numba a reference-count call);
    ``ob`` the batch's obstacles at this sample (:func:`obstacles`); ``slots``: the member's
    real UAVs; ``nan_any``: some slot of the member is ``NaN``.

    The searches: ``grid`` the member's grid of this sample, or ``None`` for all pairs (numba
    compiles one version for each and drops the branch not taken: the grid's is compiled in
    :func:`~uavform.engine.numba.tasks.grid_commands` only); ``tree`` the batch's obstacle
    trees, searched (a call of its own) where the member's ``use_tree`` says so, else every
    obstacle is taken; ``None`` where no member of the batch searches (then neither search
    is compiled).

    ``NaN`` positions spread as in the reference, whose sums multiply a zero magnitude by a
    ``NaN`` direction: one ``NaN`` UAV makes every inter-UAV term ``NaN``, and its own
    obstacle term and clearance ``NaN``.
    """
    x0, x1, x2 = p[b, i, 0], p[b, i, 1], p[b, i, 2]
    w0, w1 = lead_velocity(c.w0, c.w1, c.om, o[b, i, 0], o[b, i, 1])
    t0 = c.kp * ((c.l0 + o[b, i, 0]) - x0) + c.kv * (w0 - v[b, i, 0])
    t1 = c.kp * ((c.l1 + o[b, i, 1]) - x1) + c.kv * (w1 - v[b, i, 1])
    t2 = c.kp * ((c.l2 + o[b, i, 2]) - x2) + c.kv * (c.w2 - v[b, i, 2])
    if ob.part.shape[1] == 0:
        f0, f1, f2, cl = 0.0, 0.0, 0.0, np.inf
    elif x0 != x0 or x1 != x1 or x2 != x2:
        f0, f1, f2 = np.nan, np.nan, np.nan
        cl = np.nan if mb.m_real > 0 else np.inf
    elif tree is None or not mb.use_tree:
        f0, f1, f2, cl = obstacles_all_pairs(x0, x1, x2, b, ob, c)
    else:
        f0, f1, f2, cl = tree_obstacles(
            x0, x1, x2, b, tree, ob, mb.rho_max, c, bufs.hits, bufs.stack, bufs.bound
        )
    seen, close = np.inf, 0
    if nan_any:
        g0, g1, g2 = np.nan, np.nan, np.nan
    elif not uav_mask[b, i]:
        g0, g1, g2 = 0.0, 0.0, 0.0
    elif grid is None:
        g0, g1, g2, seen, close = collisions_all_pairs(i, b, p, slots, c)
    else:
        g0, g1, g2, seen, close = grid_collisions(i, x0, x1, x2, grid, c, bufs.near)
    return (t0 + f0) + g0, (t1 + f1) + g1, (t2 + f2) + g2, cl, seen, close


@jit(inline=True)
def command_task(
    b: int,
    t: int,
    c: Local,
    md: Model,
    st: State,
    wk: Work,
    grid: Grid | None,
    tree: Tree | None,
    slots: Index,
    bufs: Scratch,
    nan_any: bool,
) -> None:
    """:func:`uav_command` for the UAVs of task ``t`` of member ``b`` (slots ``t·TASK_UAVS …``)
    into ``wk.u`` and ``wk.clear``; the task's smallest squared distance and close count
    into ``wk.parts[b, t]``."""
    u, clear, p, v, o, mb = wk.u, wk.clear, st.p, st.v, wk.offset, md.member[b]
    ob, uav_mask = obstacles(md, wk), md.uav_mask
    seen, close = np.inf, 0
    for i in range(t * TASK_UAVS, min(u.shape[1], (t + 1) * TASK_UAVS)):
        u0, u1, u2, cl, s, n = uav_command(
            b, i, c, mb, p, v, o, ob, uav_mask, grid, tree, slots, bufs, nan_any
        )
        u[b, i, 0], u[b, i, 1], u[b, i, 2] = u0, u1, u2
        clear[b, i] = cl
        seen = min(seen, s)
        close += n
    part = wk.parts[b, t]
    part.seen, part.close = seen, close


@jit()
def _grid_reach(hint: float, d_col: float) -> float:
    """The grid's reach (m): at least ``d_col`` for the inter-UAV term; up to ``4 d_col`` when
    the last minimum separation ``hint`` says that a grid of ``d_col`` would see no pair (then
    the exact minimum needs a second grid, see
    :func:`uavform.engine.numba.neighbours.exact_min_sep`)."""
    if not hint > d_col:  # also NaN
        return d_col
    return min(hint, 4.0 * d_col)


@jit(inline=True)
def member_grid(
    b: int, md: Model, st: State, wk: Work, slots: Index, empty: Grid, nan_any: bool
) -> Grid:
    """Member ``b``'s grid of this sample when its positions are finite (not ``nan_any``),
    else ``empty``."""
    mb = md.member[b]
    if nan_any:
        return empty
    return grid_build(st.p[b], slots, _grid_reach(wk.reach[b], mb.d_col))


@jit(parallel=True)
def _grid_min_threaded(p_b: Array, grid: Grid, slots: Index) -> float:
    """``grid_min_pass`` over all ``slots``, tasks of ``TASK_UAVS`` across threads (m²)."""
    n = slots.size
    n_chunks = (n + TASK_UAVS - 1) // TASK_UAVS
    part = np.empty(n_chunks)
    for c in numba.prange(n_chunks):
        lo = int(np.int64(c)) * TASK_UAVS  # int64, as the serial caller's (one compilation)
        part[c] = grid_min_pass(p_b, grid, slots, lo, min(n, lo + TASK_UAVS))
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


@jit(inline=True)
def min_separation(
    b: int,
    md: Model,
    st: State,
    wk: Work,
    slots: Index,
    grid: Grid | None,
    nans: tuple[bool, bool],
    threads: int | None,
) -> None:
    """``wk.min_sep[b]``, the exact ``min_{i<m} ‖p_i − p_m‖`` (m) of member ``b`` from what
    its command tasks saw (``NaN`` for fewer than two real UAVs or a ``NaN`` one); a member on
    a grid (``grid`` not ``None``) also updates its reach hint, and finds the exact minimum
    with grid passes across threads unless ``threads`` is ``None``. ``nans``: whether any
    slot, and any real UAV, of the member is ``NaN`` (:func:`nan_flags`)."""
    nan_any, nan_real = nans
    seen = np.inf
    for t in range(wk.parts.shape[1]):
        seen = min(seen, wk.parts[b, t].seen)
    mb = md.member[b]
    if slots.size < 2 or nan_real:
        wk.min_sep[b] = np.nan
    elif grid is not None:
        reach = mb.d_col if nan_any else _grid_reach(wk.reach[b], mb.d_col)
        if threads is None:
            wk.min_sep[b] = exact_min_sep(st.p[b], slots, reach, seen)
        else:
            wk.min_sep[b] = _exact_min_sep_threaded(st.p[b], slots, reach, seen)
        wk.reach[b] = wk.min_sep[b] * 1.1
    elif nan_any:  # the inter-UAV terms were skipped: NaN whatever the distances
        wk.min_sep[b] = min_sep_all_pairs(st.p[b], slots)
    else:
        wk.min_sep[b] = math.sqrt(seen)


@jit(inline=True)
def update_task(b: int, t: int, md: Model, st: State, u: Array, out: State) -> None:
    """Step 5 of docs/model.md for the UAVs of task ``t`` of member ``b`` under ``u``
    ``(B, N, 3)`` m/s², into ``out.p``, ``out.v`` (which may be ``st``'s), by the member's
    vehicle ``kind``: the point mass's ``w = v + u Δt``, speed clipped to ``[v_min, v_max]``
    (``v_min d_f`` where ``w = 0``), then ``p + v Δt``; or the thrust-limited model
    (:func:`~uavform.engine.numba.vehicle.thrust_uav`), its thrust state from ``st.force``
    into ``out.force``."""
    mb = md.member[b]
    if mb.kind == THRUST_LIMITED:
        thrust_task(b, t, md, st, u, out)  # a call of its own: the point mass's loop stays lean
        return
    p, v, p_out, v_out, frame = st.p, st.v, out.p, out.v, md.frame
    dt, vmin, vmax = mb.dt, mb.v_min, mb.v_max
    for i in range(t * TASK_UAVS, min(p.shape[1], (t + 1) * TASK_UAVS)):
        w0 = v[b, i, 0] + u[b, i, 0] * dt
        w1 = v[b, i, 1] + u[b, i, 1] * dt
        w2 = v[b, i, 2] + u[b, i, 2] * dt
        speed = math.sqrt(dot3(w0, w1, w2, w0, w1, w2))
        if speed == 0.0:
            w0, w1, w2 = vmin * frame[b, 0, 0], vmin * frame[b, 0, 1], vmin * frame[b, 0, 2]
        else:
            target = speed  # NaN stays NaN
            if target < vmin:
                target = vmin
            if target > vmax:
                target = vmax
            ratio = target / speed
            w0, w1, w2 = w0 * ratio, w1 * ratio, w2 * ratio
        v_out[b, i, 0], v_out[b, i, 1], v_out[b, i, 2] = w0, w1, w2
        p_out[b, i, 0] = p[b, i, 0] + w0 * dt
        p_out[b, i, 1] = p[b, i, 1] + w1 * dt
        p_out[b, i, 2] = p[b, i, 2] + w2 * dt


@jit(counted=False)
def thrust_task(b: int, t: int, md: Model, st: State, u: Array, out: State) -> None:
    """:func:`update_task` for a thrust-limited member ``b``: every UAV of task ``t``
    (:func:`~uavform.engine.numba.vehicle.thrust_uav`) from ``st`` into ``out``."""
    p, v, f, p_out, v_out, f_out, frame = st.p, st.v, st.force, out.p, out.v, out.force, md.frame
    mb = md.member[b]
    d = (frame[b, 0, 0], frame[b, 0, 1], frame[b, 0, 2])
    for i in range(t * TASK_UAVS, min(p.shape[1], (t + 1) * TASK_UAVS)):
        x, w, g = thrust_uav(
            (p[b, i, 0], p[b, i, 1], p[b, i, 2]),
            (v[b, i, 0], v[b, i, 1], v[b, i, 2]),
            (u[b, i, 0], u[b, i, 1], u[b, i, 2]),
            (f[b, i, 0], f[b, i, 1], f[b, i, 2]),
            mb,
            d,
        )
        p_out[b, i, 0], p_out[b, i, 1], p_out[b, i, 2] = x
        v_out[b, i, 0], v_out[b, i, 1], v_out[b, i, 2] = w
        f_out[b, i, 0], f_out[b, i, 1], f_out[b, i, 2] = g


@jit(inline=True)
def advance_leader(b: int, md: Model, st: State, v_l: Array, out: State) -> None:
    """Step 5 for the leader of member ``b`` under ``v_l`` ``(B, 3)`` m/s, from ``st`` into
    ``out`` (which may be ``st``), as :func:`uavform.engine.course.advance_leader`: on its
    route ``σ_l ← σ_l + (v_l · t̂) Δt`` (``t̂`` the tangent at ``σ_l``) and ``p_l`` the path's
    point there, so that it stays on its path; else ``p_l + v_l Δt`` (eq. 1)."""
    mb = md.member[b]
    dt = mb.dt
    if not mb.route_on:
        for a in range(3):
            out.p_l[b, a] = st.p_l[b, a] + v_l[b, a] * dt
        out.sigma[b] = st.sigma[b]
        return
    sigma, x0, x1, x2 = route_advance(b, st.sigma[b], v_l[b, 0], v_l[b, 1], v_l[b, 2], dt,
                                      md.route, mb.pieces)  # fmt: skip
    out.sigma[b] = sigma
    out.p_l[b, 0], out.p_l[b, 1], out.p_l[b, 2] = x0, x1, x2

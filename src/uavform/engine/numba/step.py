"""One sample of docs/model.md for a batch, compiled (the ``numba`` backend's per-sample interface).

Contract: the interface and the numbers of :mod:`uavform.engine.reference` — :func:`sample`
computes steps 1–4 and returns the same :class:`~uavform.engine.sample.Sample`,
:func:`advance` applies step 5 — with the batch axis first and the masks of
:class:`~uavform.config.batch.BatchParams` honoured, for an external driver that steps a batch
itself (a learning environment: reset, then ``advance_with`` its own commands). The work is
the whole-run loop's (:mod:`uavform.engine.numba.loop`): the same member phases and the one
per-UAV command of :mod:`uavform.engine.numba.command`. One thing differs: a sample here is
two compiled phases around numpy's ``exp`` (:func:`uavform.model.leader.leader_speed`), so
that a straight one equals the reference bit for bit (the tests hold it to 1e-12), where the
whole-run loop takes the C library's ``exp``; on a route the projections take the C
library's ``atan2`` (see :mod:`uavform.engine.numba.route`). A leader on a route is where its
arc length ``progress`` says (:func:`sample`, :func:`advance_state`), which the caller
carries from sample to sample (``Sample.progress``, ``State.sigma``); so is a thrust-limited
member's thrust state (``State.force``, from :func:`trim` at the start; :func:`attitude` reads
it), which only :func:`advance_state` takes.

Importing this module compiles nothing (the kernels compile on first use and are cached on
disk); it raises ``ImportError`` when numba is missing, which the engine's ``"auto"`` uses.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Any, TypeVar

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.engine.numba.command import (
    Scratch,
    advance_leader,
    references,
    scratch,
    update_task,
)
from uavform.engine.numba.loop import Choice, groups
from uavform.engine.numba.notice import noticed
from uavform.engine.numba.obstacle_tree import Tree
from uavform.engine.numba.records import (
    ALL_PAIRS_OBSTACLES,
    ALL_PAIRS_UAVS,
    TASK_UAVS,
    Model,
    Prepared,
    Search,
    State,
    Work,
    make_work,
    prepared,
    start_force,
)
from uavform.engine.numba.tasks import member_commands
from uavform.engine.numba.terms import jit
from uavform.engine.numba.vehicle import THRUST_LIMITED, attitudes
from uavform.engine.sample import Sample
from uavform.model.leader import leader_speed
from uavform.model.routes import Course, slot_velocity

__all__ = [
    "ALL_PAIRS_OBSTACLES",
    "ALL_PAIRS_UAVS",
    "Sample",
    "Search",
    "advance",
    "advance_state",
    "advance_with",
    "attitude",
    "sample",
    "trim",
]

Array = NDArray[np.float64]
Index = NDArray[np.int64]
_R = TypeVar("_R")

#: UAV × interactions per sample (see :func:`_work`) above which members are spread over threads.
PARALLEL_WORK = 20_000


@jit(counted=False)
def _references(members: Index, times: Array, md: Model, st: State, wk: Work) -> None:
    """Steps 1–3 (up to the leader speed) of ``members`` at ``times`` s ``(B,)`` into ``wk``,
    one after the other."""
    for t in range(members.size):
        references(members[t], times[members[t]], md, st, wk)


@jit(parallel=True)
def _references_threaded(members: Index, times: Array, md: Model, st: State, wk: Work) -> None:
    """Steps 1–3 of ``members``, spread over numba's threads."""
    for t in numba.prange(members.size):
        _member_references(members[t], times[members[t]], md, st, wk)


@jit(counted=False)
def _member_references(b: int, t: float, md: Model, st: State, wk: Work) -> None:
    """:func:`~uavform.engine.numba.command.references` as a call of its own (a ``prange``
    body must not have it inlined, see :mod:`uavform.engine.numba.tasks`)."""
    references(b, t, md, st, wk)


@jit()
def _commands(
    members: Index, md: Model, st: State, wk: Work, tree: Tree | None, threads: int | None
) -> None:
    """Step 4 of ``members`` (tree and threads as for
    :func:`uavform.engine.numba.loop.member_steps`)."""
    bufs = scratch()
    for t in range(members.size):
        _member_commands(members[t], md, st, wk, tree, threads, bufs)


@jit(parallel=True)
def _commands_threaded(
    members: Index, md: Model, st: State, wk: Work, tree: Tree | None, none: None
) -> None:
    """Step 4 of ``members``, spread over numba's threads (``none`` is ``None``)."""
    for t in numba.prange(members.size):
        _member_commands(members[t], md, st, wk, tree, none, scratch())


@jit(counted=False)
def _member_commands(
    b: int, md: Model, st: State, wk: Work, tree: Tree | None, threads: int | None, bufs: Scratch
) -> None:
    """Step 4 of member ``b`` with scratch ``bufs``."""
    member_commands(b, md, st, wk, tree, bufs, threads)


@jit(counted=False)
def _advance(md: Model, st: State, u: Array, v_l: Array, out: State) -> None:
    """Step 5 of every member under command ``u`` ``(B, N, 3)`` m/s² and leader velocity
    ``v_l`` ``(B, 3)`` m/s, from ``st`` into ``out`` (a leader on a route along it)."""
    for b in range(st.p.shape[0]):
        for t in range(-(-st.p.shape[1] // TASK_UAVS)):
            update_task(b, t, md, st, u, out)
        advance_leader(b, md, st, v_l, out)


def _f64(a: Array) -> Array:
    """``a`` as a C-ordered float64 array (a copy only where needed)."""
    return np.ascontiguousarray(a, dtype=np.float64)


def _wide(members: Index, md: Model, st: State, wk: Work, tree: Tree | None, _: None) -> None:
    """:func:`_commands` with the member's UAV tasks across threads."""
    _commands(members, md, st, wk, tree, numba.get_num_threads())


class _Plan:
    """How one prepared ``BatchParams`` is stepped: its member groups (see
    :func:`uavform.engine.numba.loop.groups`) and their kernels, serial or threaded (timed by
    :class:`~uavform.engine.numba.loop.Choice` where both may serve)."""

    def __init__(self, prep: Prepared) -> None:
        """Groups the members of ``prep`` and picks their kernels."""
        md = prep.model
        threads = numba.get_num_threads() > 1
        spread = threads and md.uav_mask.shape[0] > 1 and _work(md) >= PARALLEL_WORK
        self.references: Callable[..., None] = (
            Choice(_references, _references_threaded) if spread else _references
        )
        self.tree = prep.searches
        self.runs: list[tuple[Callable[..., None], Index]] = []
        for members, wide in groups(md):
            if wide:
                run: Callable[..., None] = Choice(_commands, _wide)
            elif spread and members.size > 1:
                run = Choice(_commands, _commands_threaded)
            else:
                run = _commands
            self.runs.append((run, members))
        #: Calls left that may compile a kernel (a thread choice probes both kernels first).
        self.fresh = 2 * Choice.PROBE + 2

    def call(self, fn: Callable[..., _R], *args: Any) -> _R:
        """``fn(*args)``; while calls may still compile, as
        :func:`~uavform.engine.numba.notice.noticed` makes it."""
        if self.fresh <= 0:
            return fn(*args)
        self.fresh -= 1
        return noticed(fn, *args)


def _work(md: Model) -> int:
    """UAV × interactions of a sample: all pairs or a grid neighbourhood (~30), all obstacles
    or a tree's few (~20)."""
    m = md.member
    inter = np.where(m["use_grid"], 30, m["n_real"]) + np.where(m["use_tree"], 20, m["m_real"])
    return int((inter * md.uav_mask.shape[1]).sum())


_PLANS: dict[int, tuple[Prepared, _Plan]] = {}


def _plan(P: BatchParams, prep: Prepared) -> _Plan:
    """The :class:`_Plan` of ``prep``, the packing of ``P`` (made once, then cached while
    ``P`` lives, as :func:`~uavform.engine.numba.records.prepared` caches ``prep``)."""
    hit = _PLANS.get(id(P))
    if hit is None or hit[0] is not prep:
        hit = (prep, _Plan(prep))
        if id(P) not in _PLANS:
            weakref.finalize(P, _PLANS.pop, id(P), None)
        _PLANS[id(P)] = hit
    return hit[1]


def sample(
    P: BatchParams, p: Array, v: Array, p_l: Array, o_prev: Array, *, search: Search = "auto",
    k: int | Index = 0, progress: Array | None = None,
) -> Sample:  # fmt: skip
    """Steps 1–4 of docs/model.md at sample ``k`` (time ``k Δt``, where moving obstacles
    are; ``k`` an int, or one per member ``(B,)`` when members keep their own clocks, as a
    learning environment's do), each leader at arc length ``progress`` m ``(B,)`` along its
    route (``None``: at its start); as :func:`uavform.engine.reference.sample`.

    ``p`` m, ``v`` m/s: ``(B, N, 3)``; ``p_l`` m ``(B, 3)``; ``o_prev`` = O(k−1), m, leader
    frame, ``(B, N, 3)``. ``search`` picks the neighbour search: ``"auto"`` (all pairs up to
    :data:`ALL_PAIRS_UAVS` UAVs and :data:`ALL_PAIRS_OBSTACLES` obstacles per member, the
    grid and tree above), ``"all-pairs"`` or ``"index"`` (grid and tree whenever there is
    something to search); every choice gives the same numbers. The obstacle tree holds a
    moving obstacle over ``k = 0 … K`` only: another ``k`` raises ``ValueError`` when a
    member searches one.
    """
    prep = prepared(P, search)
    plan, md = _plan(P, prep), prep.model
    ks = np.asarray(k, dtype=np.int64)
    outside = bool(np.any((ks < 0) | (ks > P.steps)))
    if outside and bool(np.any(md.member["moving"] & md.member["use_tree"])):
        raise ValueError(f"`k` must be within 0 … {P.steps} for moving obstacles (got {k})")
    sigma = np.zeros(P.batch) if progress is None else _f64(progress).copy()
    st = State(_f64(p), _f64(v), _f64(p_l), _f64(o_prev), sigma, np.zeros((0, 0, 3)))
    wk = make_work(P, prep.reach, md)
    times = ks * P.dt  # as the reference forms t

    def phases() -> Array | None:
        """Steps 1–4 (numpy runs between the kernels); the slots' velocity on routes."""
        plan.references(np.arange(P.batch, dtype=np.int64), _f64(times), md, st, wk)
        speed = leader_speed(wk.e_c, P.v_ref, P.lambda_s, P.e_th, P.e_scale)
        wk.v_l[:] = speed[:, None] * wk.tangent
        slot = None
        if P.routes is not None:  # the slots' rigid-body velocity, where the followers track it
            assert P.slot_velocity is not None  # set with the routes
            wk.omega[:] = np.where(P.slot_velocity, speed * wk.rate, 0.0)
            frame = (wk.frame[:, 0], wk.frame[:, 1], wk.frame[:, 2])
            course = Course(frame, wk.tangent, sigma, wk.rate, P.routes)
            slot = slot_velocity(course, P.slot_velocity, speed, wk.v_l, wk.offset)
        for run, members in plan.runs:
            run(members, md, st, wk, plan.tree, None)
        return slot

    slot = plan.call(phases)  # it may compile
    return Sample(
        mode=wk.chi,
        offset_leader=wk.o_leader,
        offset=wk.offset,
        centre_error=wk.e_c,
        leader_velocity=wk.v_l,
        command=wk.u,
        min_separation=wk.min_sep,
        clearance=wk.clear,
        slot_velocity=slot,
        progress=None if P.routes is None else sigma,
    )


def advance_state(
    P: BatchParams, p: Array, v: Array, p_l: Array, command: Array, leader_velocity: Array,
    progress: Array | None = None, force: Array | None = None,
) -> State:  # fmt: skip
    """Step 5 of docs/model.md under any command: ``command`` ``(B, N, 3)`` m/s² (a driver's
    own, or :attr:`Sample.command`), ``leader_velocity`` ``(B, 3)`` m/s
    (``Sample.leader_velocity``), state ``p`` m, ``v`` m/s ``(B, N, 3)``, ``p_l`` m ``(B, 3)``
    and ``progress`` σ_l m ``(B,)`` (``Sample.progress``; ``None``: every leader at its
    route's start), each member on its own vehicle: a thrust-limited one from the specific
    thrust ``force`` ``f(k−1)`` m/s² ``(B, N, 3)`` (the last step's ``State.force``;
    ``None``: :func:`trim` at ``v``). Returns the new state (``p``, ``v``, ``p_l``,
    ``sigma``, ``force`` ``f(k)``, empty ``(0, 0, 3)`` when no member flies the
    thrust-limited model; ``o_prev`` empty); the inputs are not changed."""
    prep = prepared(P)
    md = prep.model
    sigma = np.zeros(P.batch) if progress is None else _f64(progress)
    if not _thrust_limited(md):
        f = np.zeros((0, 0, 3))
    else:
        f = start_force(P, md.member, v) if force is None else _f64(force)
    st = State(_f64(p), _f64(v), _f64(p_l), np.zeros((0, 0, 3)), sigma, f)
    out = State(np.empty_like(st.p), np.empty_like(st.v), np.empty_like(st.p_l), st.o_prev,
                np.empty_like(sigma), np.empty_like(f))  # fmt: skip
    _plan(P, prep).call(_advance, md, st, _f64(command), _f64(leader_velocity), out)
    return out


def _thrust_limited(md: Model) -> bool:
    """Whether some member of ``md`` flies the thrust-limited model."""
    return bool(np.any(md.member["kind"] == THRUST_LIMITED))


def trim(P: BatchParams, v: Array) -> Array:
    """``f(−1)`` m/s² ``(B, N, 3)``: the specific thrust that holds each thrust-limited
    UAV's velocity ``v`` m/s ``(B, N, 3)`` against drag, where the run starts (zero rows for
    the other members; ``(0, 0, 3)`` when no member flies that model)."""
    return start_force(P, prepared(P).model.member, v)


def attitude(P: BatchParams, force: Array) -> tuple[Array, Array] | None:
    """The attitude under the specific thrust ``force`` m/s² ``(B, N, 3)`` (``State.force``):
    roll, pitch and the heading's yaw rad ``(B, N, 3)`` and the thrust's magnitude m/s²
    ``(B, N)``, as the numpy thrust-limited vehicle gives them (``NaN`` for the members of
    another model); ``None`` without a ``[vehicle]`` section."""
    if P.vehicles is None:
        return None
    md = prepared(P).model
    angles, thrust = np.full((P.batch, P.count, 3), np.nan), np.full((P.batch, P.count), np.nan)
    if _thrust_limited(md):
        attitudes(md.member, _f64(force), angles, thrust)
    return angles, thrust


def advance_with(
    P: BatchParams, p: Array, v: Array, p_l: Array, command: Array, leader_velocity: Array,
    progress: Array | None = None,
) -> tuple[Array, Array, Array]:  # fmt: skip
    """The new ``(p, v, p_l)`` of :func:`advance_state` (same arguments; a thrust-limited
    member steps from the trim at ``v``, having no thrust state here)."""
    out = advance_state(P, p, v, p_l, command, leader_velocity, progress)
    return out.p, out.v, out.p_l


def advance(
    P: BatchParams, p: Array, v: Array, p_l: Array, s: Sample
) -> tuple[Array, Array, Array]:
    """Step 5 of docs/model.md: the speed-bounded update to sample ``k+1`` under ``s.command``
    (a leader on a route along it, from ``s.progress``); returns ``(p, v, p_l)`` (see
    :func:`advance_with` for a command of one's own)."""
    return advance_with(P, p, v, p_l, s.command, s.leader_velocity, s.progress)

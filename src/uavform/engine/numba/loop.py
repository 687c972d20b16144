"""The whole run of docs/model.md as one compiled time loop per member (the ``numba`` backend).

Contract: :func:`run_compiled` gives what :func:`uavform.engine.loop.run_batch` gives — the
recorded samples and the measures of every sample — for every plain ``BatchParams``, straight or
on routes, its members flying the point mass or the thrust-limited vehicle (not the multirotor,
which runs on numpy). The time loop is :func:`member_steps`: for each sample of one member, the
references (on a route, its course and the flag along it), the leader speed, the member's grid
(if it uses one), the commands (:func:`member_commands`), the measures (a route's too), the
recording (a thrust-limited member's attitude too) and the update (each member's vehicle; the
leader along its route), all compiled; Python sees the batch only between chunks of samples
(progress callback, the choice of threads). A member's UAV loops run in tasks of
:data:`~uavform.engine.numba.records.TASK_UAVS` UAVs, one after the other or (more than
:data:`UAV_PARALLEL` UAVs) across threads; small members are spread over threads whole. Members
share nothing, so every split gives the same numbers. The C library's ``exp`` (and ``atan2``)
differ from numpy's in the last bit for a few per cent of arguments: a run equals the
reference within rounding (the tests: 1e-12 of each quantity's scale), not bit for bit.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.engine.numba.command import (
    Scratch,
    advance_leader,
    command_task,
    leader_velocity,
    local,
    member_grid,
    min_separation,
    nan_flags,
    references,
    scratch,
    update_task,
)
from uavform.engine.numba.measures import fold, measure_task, record, route_fold
from uavform.engine.numba.neighbours import Grid
from uavform.engine.numba.obstacle_tree import Tree
from uavform.engine.numba.records import (
    TOTALS,
    Measures,
    Model,
    Recorder,
    State,
    Work,
    lend,
    lend_run,
    lend_searches,
    make_work,
    prepared,
    start_state,
)
from uavform.engine.numba.terms import Local, jit
from uavform.results.accumulator import MetricsAccumulator
from uavform.results.route_measures import RouteMeasures

__all__ = [
    "CHUNK",
    "Choice",
    "empty_grid",
    "groups",
    "member_commands",
    "member_steps",
    "run_compiled",
]

Array = NDArray[np.float64]
Index = NDArray[np.int64]

#: Samples per compiled call at most: between two calls the progress callback runs.
CHUNK = 500
#: UAV-samples per compiled call at least, so that a swarm reports progress now and then.
CHUNK_WORK = 2_000_000
#: Batches of fewer members run on one thread: a parallel region waits for every thread, and a
#: descheduled one costs a scheduler slice (~10 ms) per call on a shared machine.
PARALLEL_MEMBERS = 8
#: A member with more real UAVs than this (on the grid) may have its UAVs split across threads.
UAV_PARALLEL = 1024


# numba compiles a callee once per argument type (a constant has its own), so no jitted call
# passes a constant and ``prange`` indices are made int64. Code is chosen by type: ``grid``,
# ``tree``, ``route`` (pieces | None: straight), ``thrust`` (``State.force`` | None: point masses)
# and ``threads`` (int | None); numba drops the branches an ``is None`` rules out. A ``prange``
# body calls only functions numba does not inline (its parallel pass got them wrong): these.
@jit()
def _command_task(
    b: int, t: int, c: Local, md: Model, st: State, wk: Work, grid: Grid | None,
    tree: Tree | None, slots: Index, bufs: Scratch, nan_any: bool,
) -> None:  # fmt: skip
    """``command_task`` as a call of its own."""
    command_task(b, t, c, md, st, wk, grid, tree, slots, bufs, nan_any)


@jit()
def _measure_task(
    b: int, t: int, md: Model, st: State, wk: Work, ms: Measures, route: Array | None
) -> None:
    """``measure_task`` as a call of its own."""
    measure_task(b, t, md, st, wk, ms, route)


@jit()
def _update_task(b: int, t: int, md: Model, st: State, wk: Work, thrust: Array | None) -> None:
    """``update_task`` (in place) as a call of its own."""
    update_task(b, t, md, st, wk.u, st, thrust)


@jit(inline=True)
def _command_tasks(
    b: int,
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
    """Every command task of member ``b``, in order, with scratch ``bufs``."""
    for t in range(wk.parts.shape[1]):
        command_task(b, t, c, md, st, wk, grid, tree, slots, bufs, nan_any)


@jit(parallel=True)
def _command_tasks_threaded(
    b: int,
    c: Local,
    md: Model,
    st: State,
    wk: Work,
    grid: Grid | None,
    tree: Tree | None,
    slots: Index,
    nan_any: bool,
) -> None:
    """Every command task of member ``b``, spread over numba's threads."""
    for t in numba.prange(wk.parts.shape[1]):
        _command_task(b, int(np.int64(t)), c, md, st, wk, grid, tree, slots, scratch(), nan_any)


@jit(inline=True)
def _measure_tasks(
    b: int, md: Model, st: State, wk: Work, ms: Measures, route: Array | None
) -> None:
    """Every measure task of member ``b``, in order."""
    for t in range(wk.parts.shape[1]):
        measure_task(b, t, md, st, wk, ms, route)


@jit(parallel=True)
def _measure_tasks_threaded(
    b: int, md: Model, st: State, wk: Work, ms: Measures, route: Array | None
) -> None:
    """Every measure task of member ``b``, spread over numba's threads."""
    for t in numba.prange(wk.parts.shape[1]):
        _measure_task(b, int(np.int64(t)), md, st, wk, ms, route)


@jit(inline=True)
def _update_tasks(b: int, md: Model, st: State, wk: Work, thrust: Array | None) -> None:
    """Step 5 of member ``b``'s UAVs, in place, task by task (``thrust`` as for
    :func:`~uavform.engine.numba.command.update_task`)."""
    for t in range(wk.parts.shape[1]):
        update_task(b, t, md, st, wk.u, st, thrust)


@jit(parallel=True)
def _update_tasks_threaded(b: int, md: Model, st: State, wk: Work, thrust: Array | None) -> None:
    """Step 5 of member ``b``'s UAVs, in place, tasks spread over numba's threads."""
    for t in numba.prange(wk.parts.shape[1]):
        _update_task(b, int(np.int64(t)), md, st, wk, thrust)


@jit(inline=True)
def member_commands(
    b: int,
    md: Model,
    st: State,
    wk: Work,
    grid: Grid | None,
    tree: Tree | None,
    bufs: Scratch,
    threads: int | None,
    route: Array | None,
) -> None:
    """Step 4 of docs/model.md for member ``b`` (leader velocity already in ``wk.v_l``): its grid
    of this sample (when ``grid`` is not ``None``; ``grid`` is the empty one), every UAV's
    command and clearance (:func:`~uavform.engine.numba.command.uav_command`) and the
    minimum separation. ``bufs``: scratch of this thread; ``route`` as for
    :func:`~uavform.engine.numba.command.course`."""
    slots = md.slots[md.slots_off[b] : md.slots_off[b + 1]]
    c = local(b, md, st, wk, route)
    nans = nan_flags(b, md, st)
    nan_any = nans[0]
    if grid is None:
        _command_tasks(b, c, md, st, wk, grid, tree, slots, bufs, nan_any)
    else:
        now = member_grid(b, md, st, wk, slots, grid, nan_any)
        view, _ = lend_searches(now, None)  # ``now`` lives on to min_separation, below
        if threads is None:
            _command_tasks(b, c, md, st, wk, view, tree, slots, bufs, nan_any)
        else:
            _command_tasks_threaded(b, c, md, st, wk, view, tree, slots, nan_any)
        grid = now
    min_separation(b, md, st, wk, slots, grid, nans, threads)


@jit()
def member_steps(
    b: int,
    k_lo: int,
    k_hi: int,
    md: Model,
    st: State,
    wk: Work,
    ms: Measures,
    rec: Recorder,
    grid: Grid | None,
    tree: Tree | None,
    route: Array | None,
    thrust: Array | None,
    threads: int | None,
) -> None:
    """The time loop: samples ``k_lo … k_hi−1`` (those up to ``K_b``) of member ``b``, the
    steps 1–5 of docs/model.md, the measures and the recording (searches, route, thrust and
    threads as above)."""
    mb = md.member[b]
    bufs = scratch()
    o_prev, o_leader = st.o_prev, wk.o_leader
    for k in range(k_lo, min(k_hi, mb.steps + 1)):
        references(b, k * mb.dt, md, st, wk, route)  # t as the reference forms it
        leader_velocity(b, md, wk, route)
        member_commands(b, md, st, wk, grid, tree, bufs, threads, route)
        if threads is None:
            _measure_tasks(b, md, st, wk, ms, route)
        else:
            _measure_tasks_threaded(b, md, st, wk, ms, route)
        fold(b, k, md, st, wk, ms)
        if route is not None and mb.route_on:
            route_fold(b, k, md, st, ms, route)
        record(b, k, md, st, wk, rec, route, thrust)
        if k < mb.steps:
            if threads is None:
                _update_tasks(b, md, st, wk, thrust)
            else:
                _update_tasks_threaded(b, md, st, wk, thrust)
            advance_leader(b, md, st, wk.v_l, st, route)
        for i in range(o_prev.shape[1]):
            for a in range(3):
                o_prev[b, i, a] = o_leader[b, i, a]


@jit()
def _lent_steps(
    b: int, k_lo: int, k_hi: int, md: Model, st: State, wk: Work, ms: Measures,
    rec: Recorder, grid: Grid | None, tree: Tree | None, route: Array | None,
    thrust: Array | None, threads: int | None,
) -> None:  # fmt: skip
    """:func:`member_steps` on borrowed views of the records (see
    :func:`~uavform.engine.numba.terms.borrowed`). Made here, in a call of its own: numba's
    parallel loops cannot take them, and the search, route and thrust arguments must reach
    ``member_steps`` as arguments for their ``is None`` branches to be dropped."""
    md, st, wk = lend(md, st, wk)
    ms, rec = lend_run(ms, rec)
    grid, tree = lend_searches(grid, tree)
    pieces = None if route is None else md.route  # the borrowed view
    force = None if thrust is None else st.force
    member_steps(b, k_lo, k_hi, md, st, wk, ms, rec, grid, tree, pieces, force, threads)


@jit()
def _run_members(
    members: Index,
    k_lo: int,
    k_hi: int,
    md: Model,
    st: State,
    wk: Work,
    ms: Measures,
    rec: Recorder,
    grid: Grid | None,
    tree: Tree | None,
    route: Array | None,
    thrust: Array | None,
    threads: int | None,
) -> None:
    """:func:`member_steps` for ``members``, one after the other."""
    for t in range(members.size):
        _lent_steps(members[t], k_lo, k_hi, md, st, wk, ms, rec, grid, tree, route, thrust,
                    threads)  # fmt: skip


@jit(parallel=True)
def _run_members_threaded(
    members: Index,
    k_lo: int,
    k_hi: int,
    md: Model,
    st: State,
    wk: Work,
    ms: Measures,
    rec: Recorder,
    grid: Grid | None,
    tree: Tree | None,
    route: Array | None,
    thrust: Array | None,
    none: None,
) -> None:
    """:func:`member_steps` for ``members``, spread over numba's threads (each member's own
    tasks on its thread: ``none`` is ``None``)."""
    for t in numba.prange(members.size):
        _lent_steps(members[t], k_lo, k_hi, md, st, wk, ms, rec, grid, tree, route, thrust,
                    none)  # fmt: skip


def empty_grid() -> Grid:
    """The grid argument of members that use none."""
    i2 = np.zeros(2, np.int64)
    return Grid(
        0.0,
        0,
        i2,
        np.zeros(1, np.int64),
        np.zeros((1, 3), np.int64),
        np.zeros((1, 3)),
        np.zeros(6, np.int64),
    )


class Choice:
    """The faster of a serial and a threaded kernel, chosen by timing both now and then.

    Both give the same numbers, but which is faster depends on the work and on how busy the
    machine is: on a shared machine a thread waiting for a core stalls the whole parallel
    region (for a scheduler slice, milliseconds). So the first ``2 × PROBE`` calls of every
    ``REPROBE`` alternate between them, and the one of least mean time serves the rest.
    """

    PROBE = 5
    REPROBE = 2000

    def __init__(self, serial: Callable[..., None], threaded: Callable[..., None]) -> None:
        """Serve calls with ``serial`` or ``threaded`` (same arguments, same numbers)."""
        self.kernels = (serial, threaded)
        self.spent = [0.0, 0.0]
        self.calls = 0
        self.chosen = 0

    @property
    def probing(self) -> bool:
        """Whether the next call is one of the timed ones."""
        return self.calls % self.REPROBE < 2 * self.PROBE

    def __call__(self, *args: Any) -> None:
        """Run one of the two kernels on ``args`` (timing it while probing)."""
        k = self.calls % self.REPROBE
        self.calls += 1
        if k >= 2 * self.PROBE:
            self.kernels[self.chosen](*args)
            return
        which = k % 2
        t = time.perf_counter()
        self.kernels[which](*args)
        self.spent[which] += time.perf_counter() - t
        if k == 2 * self.PROBE - 1:
            self.chosen = 0 if self.spent[0] <= self.spent[1] else 1
            self.spent = [0.0, 0.0]


def _measures(P: BatchParams) -> Measures:
    """Totals before the first sample (the identities of their reductions)."""
    tot = np.zeros(P.batch, dtype=TOTALS)
    for name in ("accel_max", "speed_max", "pos_max", "vel_max"):
        tot[name] = -np.inf
    for name in ("speed_min", "clear_min", "sep_min"):
        tot[name] = np.inf
    for name in ("sep_first", "sep_last", "pos_final", "final"):
        tot[name] = np.nan
    tot["cross_max"] = -np.inf
    tot["pos_last_above"] = tot["vel_last_above"] = tot["reached"] = -1
    K1 = P.steps + 1
    return Measures(
        tot,
        np.zeros((P.batch, P.count), dtype=np.int64),
        np.zeros((K1, P.batch), dtype=np.bool_),
        np.zeros((K1, P.batch)),
    )


#: A group of members served by one code: ``(members, grid, tree, route, wide)``.
Group = tuple[Index, Grid | None, Tree | None, Array | None, bool]


def groups(md: Model, tree: Tree | None) -> list[Group]:
    """The members of ``md`` by the code that serves them: ``(members, grid, tree, route,
    wide)`` with the search and route arguments of :func:`member_steps`; a *wide* group is
    one member of more than :data:`UAV_PARALLEL` UAVs on a grid, whose UAV tasks may be split
    across threads."""
    m = md.member
    threads = numba.get_num_threads() > 1
    wide = m["use_grid"] & (m["n_real"] > UAV_PARALLEL) & threads
    out: list[Group] = []
    for b in np.flatnonzero(wide):
        out.append((np.array([b], dtype=np.int64), empty_grid(),
                    tree if m["use_tree"][b] else None, md.route if m["route_on"][b] else None,
                    True))  # fmt: skip
    for on_grid, on_tree, on_route in itertools.product((False, True), repeat=3):
        sel = ~wide & (m["use_grid"] == on_grid) & (m["use_tree"] == on_tree)
        sel &= m["route_on"] == on_route
        if sel.any():
            out.append((np.flatnonzero(sel).astype(np.int64), empty_grid() if on_grid else None,
                        tree if on_tree else None, md.route if on_route else None,
                        False))  # fmt: skip
    return out


def run_compiled(
    P: BatchParams,
    slot: Index,
    record: dict[str, NDArray[np.generic]],
    progress: Callable[[int, int], None] | None = None,
) -> MetricsAccumulator:
    """Run every member of ``P`` (the plain model of docs/model.md) to its ``K_b`` with the
    compiled loop.

    ``slot`` ``(K+1,)``: the row of the recording that sample ``k`` goes to, ``−1`` for none;
    ``record`` holds the recording arrays of :class:`uavform.engine.loop.Recording` (filled in
    place; rows of samples past a member's ``K_b`` are left as they are; ``progress`` σ_l
    ``(S, B)``, or ``(0, 0)`` when no member flies a route; ``attitude`` ``(S, B, N, 3)`` and
    ``thrust`` ``(S, B, N)``, written for the thrust-limited members only, or ``(0, 0, 0, 3)``
    and ``(0, 0, 0)`` without a ``[vehicle]`` section). ``progress``, when given, is
    called as ``progress(done, total)`` after every chunk of samples (at most :data:`CHUNK`).
    Returns the measures of every sample (the route measures too, on routes).
    """
    prep = prepared(P)
    md = prep.model
    st, wk, ms = start_state(P, md.member), make_work(P, prep.reach, md), _measures(P)
    arrays: dict[str, Any] = {f: record[f] for f in Recorder._fields[1:]}
    rec = Recorder(np.ascontiguousarray(slot, dtype=np.int64), **arrays)
    threads = numba.get_num_threads() > 1
    thrust = st.force if st.force.shape[0] > 0 else None  # members on the thrust-limited model
    runs: list[tuple[Callable[..., None], tuple[Any, ...]]] = []
    for members, grid, tree, route, wide in groups(md, prep.tree):
        if wide:
            run: Callable[..., None] = Choice(_run_members, _run_members_wide)
        elif threads and members.size >= PARALLEL_MEMBERS:
            run = _run_members_threaded
        else:
            run = _run_members
        runs.append((run, (members, grid, tree, route)))
    K1 = P.steps + 1
    chunk = int(min(CHUNK, max(1, CHUNK_WORK // max(1, P.batch * P.count))))
    k_lo = 0
    while k_lo < K1:  # probing a thread choice takes single samples
        probing = any(isinstance(r, Choice) and r.probing for r, _ in runs)
        k_hi = min(K1, k_lo + (1 if probing else chunk))
        for run, (members, grid, tree, route) in runs:
            run(members, k_lo, k_hi, md, st, wk, ms, rec, grid, tree, route, thrust, None)
        k_lo = k_hi
        if progress is not None:
            progress(k_hi, K1)
    on_route = None
    if P.routes is not None:
        totals = {name: ms.totals[name] for name in RouteMeasures.TOTALS}
        on_route = RouteMeasures.from_totals(P.routes, P.dt, P.steps_each, totals)
    return MetricsAccumulator.from_totals(
        P.dt, P.steps_each, P.uav_mask, ms.totals, ms.mode, ms.pos_err_max, on_route
    )


def _run_members_wide(
    members: Index,
    k_lo: int,
    k_hi: int,
    md: Model,
    st: State,
    wk: Work,
    ms: Measures,
    rec: Recorder,
    grid: Grid | None,
    tree: Tree | None,
    route: Array | None,
    thrust: Array | None,
    _: None,
) -> None:
    """:func:`_run_members` with the member's UAV tasks across threads."""
    threads = numba.get_num_threads()
    _run_members(members, k_lo, k_hi, md, st, wk, ms, rec, grid, tree, route, thrust, threads)

"""A member's UAV loops at one sample, task by task, serial or across threads, and its commands.

Contract: numba-compiled functions on member ``b`` of the records of
:mod:`uavform.engine.numba.records`. A member's UAVs are taken in tasks of
:data:`~uavform.engine.numba.records.TASK_UAVS`; the ``…_tasks`` functions run every task of
one phase (the commands of :func:`~uavform.engine.numba.command.command_task`, the measures of
:func:`~uavform.engine.numba.measures.measure_task`, the update of
:func:`~uavform.engine.numba.command.update_task`) one after the other, the
``…_tasks_threaded`` ones across numba's threads (for one member of many UAVs). Partial
results are kept per task and combined in task order, so every split gives the same numbers.
:func:`member_commands` is step 4 of docs/model.md for one member: all pairs inline, or the
member's grid (:func:`grid_commands`, a call of its own that builds the grid and frees it).

Every function here except the grid's and the threaded ones is compiled uncounted (see
:func:`~uavform.engine.numba.terms.jit`): it allocates nothing and indexes only what its
caller owns. A ``prange`` body calls only functions numba does not inline (its parallel pass
got inlined ones wrong), and every ``prange`` index is made int64 (numba compiles a callee
once per argument type).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.engine.numba.command import (
    Scratch,
    command_task,
    local,
    member_grid,
    min_separation,
    nan_flags,
    scratch,
    update_task,
)
from uavform.engine.numba.measures import measure_task
from uavform.engine.numba.neighbours import Grid
from uavform.engine.numba.obstacle_tree import Tree
from uavform.engine.numba.records import Measures, Model, State, Work
from uavform.engine.numba.terms import Local, jit

__all__ = [
    "empty_grid",
    "grid_commands",
    "measure_tasks",
    "measure_tasks_threaded",
    "member_commands",
    "update_tasks",
    "update_tasks_threaded",
]

Index = NDArray[np.int64]


@jit()
def empty_grid() -> Grid:
    """A grid of no UAVs: the grid of a sample whose positions are not finite."""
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


@jit(counted=False)
def _command_task(
    b: int, t: int, c: Local, md: Model, st: State, wk: Work, grid: Grid, tree: Tree,
    slots: Index, bufs: Scratch, nan_any: bool,
) -> None:  # fmt: skip
    """``command_task`` on a grid as a call of its own (the body of a ``prange``)."""
    command_task(b, t, c, md, st, wk, grid, tree, slots, bufs, nan_any)


@jit(counted=False)
def _measure_task(b: int, t: int, md: Model, st: State, wk: Work, ms: Measures) -> None:
    """``measure_task`` as a call of its own."""
    measure_task(b, t, md, st, wk, ms)


@jit(counted=False)
def _update_task(b: int, t: int, md: Model, st: State, wk: Work) -> None:
    """``update_task`` (in place) as a call of its own."""
    update_task(b, t, md, st, wk.u, st)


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
    """Every command task of member ``b``, in order, with scratch ``bufs`` (``grid``: the
    member's grid, or ``None`` for all pairs)."""
    for t in range(wk.parts.shape[1]):
        command_task(b, t, c, md, st, wk, grid, tree, slots, bufs, nan_any)


@jit(parallel=True)
def _command_tasks_threaded(
    b: int,
    c: Local,
    md: Model,
    st: State,
    wk: Work,
    grid: Grid,
    tree: Tree,
    slots: Index,
    nan_any: bool,
) -> None:
    """Every command task of member ``b`` on its grid, spread over numba's threads."""
    for t in numba.prange(wk.parts.shape[1]):
        _command_task(b, int(np.int64(t)), c, md, st, wk, grid, tree, slots, scratch(), nan_any)


@jit(inline=True)
def measure_tasks(b: int, md: Model, st: State, wk: Work, ms: Measures) -> None:
    """Every measure task of member ``b``, in order."""
    for t in range(wk.parts.shape[1]):
        measure_task(b, t, md, st, wk, ms)


@jit(parallel=True)
def measure_tasks_threaded(b: int, md: Model, st: State, wk: Work, ms: Measures) -> None:
    """Every measure task of member ``b``, spread over numba's threads."""
    for t in numba.prange(wk.parts.shape[1]):
        _measure_task(b, int(np.int64(t)), md, st, wk, ms)


@jit(inline=True)
def update_tasks(b: int, md: Model, st: State, wk: Work) -> None:
    """Step 5 of member ``b``'s UAVs, in place, task by task."""
    for t in range(wk.parts.shape[1]):
        update_task(b, t, md, st, wk.u, st)


@jit(parallel=True)
def update_tasks_threaded(b: int, md: Model, st: State, wk: Work) -> None:
    """Step 5 of member ``b``'s UAVs, in place, tasks spread over numba's threads."""
    for t in numba.prange(wk.parts.shape[1]):
        _update_task(b, int(np.int64(t)), md, st, wk)


@jit()
def grid_commands(
    b: int,
    c: Local,
    md: Model,
    st: State,
    wk: Work,
    tree: Tree,
    slots: Index,
    nans: tuple[bool, bool],
    threads: int | None,
) -> None:
    """Step 4 of member ``b`` on its grid of this sample (built here, when its positions
    are finite, and freed on return): every UAV's command and clearance, task by task
    (across threads unless ``threads`` is ``None``), and the exact minimum separation.
    ``nans`` as for :func:`~uavform.engine.numba.command.min_separation`."""
    nan_any = nans[0]
    grid = member_grid(b, md, st, wk, slots, empty_grid(), nan_any)
    if threads is None:  # tasks of many UAVs: a call each costs nothing, and compiles once
        bufs = scratch()
        for t in range(wk.parts.shape[1]):
            _command_task(b, t, c, md, st, wk, grid, tree, slots, bufs, nan_any)
    else:
        _command_tasks_threaded(b, c, md, st, wk, grid, tree, slots, nan_any)
    min_separation(b, md, st, wk, slots, grid, nans, threads)


@jit(inline=True)
def member_commands(
    b: int,
    md: Model,
    st: State,
    wk: Work,
    tree: Tree | None,
    bufs: Scratch,
    threads: int | None,
) -> None:
    """Step 4 of docs/model.md for member ``b`` (leader velocity already in ``wk.v_l``): every
    UAV's command and clearance (:func:`~uavform.engine.numba.command.uav_command`) and the
    minimum separation, over all pairs or (``use_grid``) on the member's grid
    (:func:`grid_commands`; its UAV tasks across threads unless ``threads`` is ``None``).
    ``tree``: the batch's obstacle trees, ``None`` where no member searches a grid or a tree
    (then no search is compiled: a batch of small members compiles about half as much).
    ``bufs``: scratch of this thread."""
    slots = md.slots[md.slots_off[b] : md.slots_off[b + 1]]
    c = local(b, md, st, wk)
    nans = nan_flags(b, md, st)
    if tree is not None and md.member[b].use_grid:
        grid_commands(b, c, md, st, wk, tree, slots, nans, threads)
    else:
        _command_tasks(b, c, md, st, wk, None, tree, slots, bufs, nans[0])
        min_separation(b, md, st, wk, slots, None, nans, threads)

"""The learning environments' feature kernel across threads, and the choice of it.

Contract: :func:`fill_threaded` is :func:`uavform.envs.kernels.fill` with the members in one
run per numba thread (members share nothing: the same numbers); :func:`filler` picks the
kernel for a batch — the serial one, or the faster of both, timed
(:class:`~uavform.engine.numba.loop.Choice`), where numba has threads and the batch is large.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.engine.numba.loop import Choice
from uavform.engine.numba.terms import jit
from uavform.envs.kernels import Parts, Scratch, State, fill, fill_range

__all__ = ["PARALLEL_UAVS", "fill_threaded", "filler"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


@jit()
def _room_like(room: Scratch) -> Scratch:
    """Fresh room of ``room``'s sizes (for one thread)."""
    return Scratch(np.empty_like(room.picked), np.empty_like(room.gaps),
                   np.empty_like(room.pairs), np.empty_like(room.dist),
                   np.empty_like(room.part))  # fmt: skip


@jit(parallel=True)
def _fill_runs(
    runs: int,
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
    """:func:`fill` with the members in ``runs`` runs across numba's threads, each with its
    own room of ``room``'s sizes."""
    B = out.shape[0]
    for t in numba.prange(runs):
        lo, hi = int(np.int64(t * B // runs)), int(np.int64((t + 1) * B // runs))
        fill_range(lo, hi, state, frame, surface, world, masks, scales, counts, out, sums,
                 _room_like(room))  # fmt: skip


def fill_threaded(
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
    """:func:`fill` with the members in one run per numba thread; members share nothing, so
    the numbers are the same."""
    runs = max(1, min(numba.get_num_threads(), out.shape[0]))
    _fill_runs(runs, state, frame, surface, world, masks, scales, counts, out, sums, room)


#: UAVs per batch (members × UAVs) from which :func:`filler` may spread members over threads.
PARALLEL_UAVS = 2048


def filler(members: int, uavs: int) -> Callable[..., None]:
    """The kernel that fills a batch of ``members`` of ``uavs`` UAVs: :func:`fill`, or the
    faster of it and :func:`fill_threaded` (timed, see
    :class:`~uavform.engine.numba.loop.Choice`) where numba has threads and the batch has at
    least :data:`PARALLEL_UAVS` UAVs."""
    if numba.get_num_threads() > 1 and members > 1 and members * uavs >= PARALLEL_UAVS:
        return Choice(fill, fill_threaded)
    return fill

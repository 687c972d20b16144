"""One sample of docs/model.md for a batch, as compiled numba kernels (the ``numba`` backend).

Contract: the interface and the numbers of :mod:`uavform.engine.reference` — :func:`sample`
computes
steps 1–4 and returns the same :class:`~uavform.engine.sample.Sample`, :func:`advance` applies
step 5 — with the batch axis first and the masks of :class:`~uavform.config.batch.BatchParams`
honoured. Fused scalar loops (:mod:`uavform.engine.numba.terms`) replace the reference's
``(B, N, M, 3)`` and ``(B, N, N, 3)`` temporaries and reproduce its rounding, so a run gives
the reference's numbers bit for bit (the tests hold them to 1e-12).

A sample is two compiled phases around numpy's ``exp``: the flag, offsets and centre error;
then :func:`uavform.model.leader.leader_speed` (numpy, so that ``exp`` rounds as in the reference);
then the command with clearance and minimum separation (:mod:`uavform.engine.numba.kernels`).
Members with more than :data:`ALL_PAIRS_UAVS` UAVs find their neighbours in a grid rebuilt
every sample (:mod:`uavform.engine.numba.neighbours`), and members with more than
:data:`ALL_PAIRS_OBSTACLES` obstacles query a tree built once per ``BatchParams``
(:mod:`uavform.engine.numba.obstacle_tree`), so a sample costs O(N + M) per member rather than
O(N² + N·M). Threads may split the members of a large batch, or the UAVs of a large member;
whether they do is measured, not assumed (:class:`_Choice`): on a busy machine a parallel
region can wait a scheduler slice for its second core.

Importing this module compiles nothing (the kernels compile on first use and are cached on
disk); it raises ``ImportError`` when numba is missing, which the engine's ``"auto"`` uses.
numba's disk cache notices edits of a function's own file only, not of the jitted functions
it calls in other files; so that an edit of :mod:`uavform.engine.numba.terms` (say) cannot leave a
cached caller running the old code, import drops this package's cached kernels whenever the
kernel sources change (:func:`_drop_stale_caches`).
"""

from __future__ import annotations

import hashlib
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.engine.numba.kernels import (
    advance_parallel,
    advance_serial,
    commands_by_member,
    commands_by_uav,
    commands_serial,
    pairs_by_member,
    pairs_serial,
    references_parallel,
    references_serial,
)
from uavform.engine.numba.neighbours import Grid
from uavform.engine.numba.obstacle_tree import Tree, obstacle_tree
from uavform.engine.numba.terms import N_SCALARS
from uavform.engine.sample import Sample
from uavform.model.leader import leader_speed

__all__ = ["ALL_PAIRS_OBSTACLES", "ALL_PAIRS_UAVS", "Sample", "Search", "advance", "sample"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]

#: How neighbours are found: ``"auto"`` by size, or forced (for tests and benchmarks).
Search = Literal["auto", "all-pairs", "index"]

#: Members with more real UAVs than this use the hash grid; with fewer, all pairs.
ALL_PAIRS_UAVS = 32
#: Members with more real obstacles than this use the obstacle tree; with fewer, all of them.
ALL_PAIRS_OBSTACLES = 32
#: A member with more real UAVs than this (on the grid) has its UAVs split across threads.
UAV_PARALLEL = 1024
#: Work (UAV × interactions, see :func:`sample`) per sample above which threads pay off.
PARALLEL_WORK = 20_000
#: Batch size × (UAVs + obstacles) above which the flag and offsets are split across threads.
PARALLEL_REFERENCES = 4096
#: Batch size × UAVs above which the update is split across threads.
PARALLEL_ADVANCE = 8192


#: The modules whose jitted functions call one another across files.
_KERNEL_MODULES = ("terms", "neighbours", "obstacle_tree", "kernels", "step", "loop")


def _drop_stale_caches() -> None:
    """Delete the in-tree numba cache files of :data:`_KERNEL_MODULES` when their sources
    changed since the last import (a stamp in ``__pycache__`` holds their hash)."""
    here = Path(__file__).parent
    digest = hashlib.sha256(
        b"".join((here / f"{m}.py").read_bytes() for m in _KERNEL_MODULES)
    ).hexdigest()
    cache = here / "__pycache__"
    stamp = cache / "uavform-kernels.stamp"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for m in _KERNEL_MODULES:
            for f in cache.glob(f"{m}.*.nb[ic]"):
                f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba caches elsewhere, and a reinstall is whole
        pass


_drop_stale_caches()


# -- per-BatchParams preparation (cached) -------------------------------------------------------
@dataclass(frozen=True)
class _Prepared:
    """The arrays the kernels read, packed once per :class:`BatchParams`."""

    sc: Array  # (B, N_SCALARS), columns S_* of uavform.engine.numba.terms
    frame: Array  # (B, 3, 3): rows d_f, d_r, d_u
    v_shape: Array
    single_file: Array
    uav_mask: Mask
    centers: Array
    radii: Array
    mask: Mask
    n_real: Index  # (B,) real UAVs
    m_real: Index  # (B,) real obstacles
    rho_max: Array  # (B,) m, largest real radius (0 without obstacles)
    tree: Tree
    slots_flat: Index  # real UAV slots of every member, member b at slots_off[b] …
    slots_off: Index  # (B+1,)
    no_grid: Grid  # the grid argument of members that do not use one
    reach: Array  # (B,) m, grid reach hints, updated every sample (speed only, never numbers)
    plans: dict[tuple[str, bool], _Plan] = field(default_factory=dict)


_PREPARED: dict[int, tuple[weakref.ref[BatchParams], _Prepared]] = {}


def pack(P: BatchParams) -> Array:
    """The per-member scalars of ``P`` as ``(B, N_SCALARS)``, columns ``S_*``."""
    cols = (P.dt, P.v_ref, P.smoothing, P.det_range, P.det_lateral, P.kp, P.kv, P.k_obs,
            P.d_obs, P.d_min, P.k_col, P.d_col, P.v_min, P.v_max)  # fmt: skip
    sc = np.ascontiguousarray(np.stack(cols, axis=1), dtype=np.float64)
    assert sc.shape[1] == N_SCALARS
    return sc


def _prepare(P: BatchParams) -> _Prepared:
    key = id(P)
    hit = _PREPARED.get(key)
    if hit is not None and hit[0]() is P:
        return hit[1]
    mask = np.ascontiguousarray(P.mask, dtype=np.bool_)
    radii = np.ascontiguousarray(P.radii, dtype=np.float64)
    centers = np.ascontiguousarray(P.centers, dtype=np.float64)
    m_real = mask.sum(axis=1).astype(np.int64)
    prep = _Prepared(
        sc=pack(P),
        frame=np.ascontiguousarray(np.stack((P.d_f, P.d_r, P.d_u), axis=1), dtype=np.float64),
        v_shape=np.ascontiguousarray(P.v_shape, dtype=np.float64),
        single_file=np.ascontiguousarray(P.single_file, dtype=np.float64),
        uav_mask=np.ascontiguousarray(P.uav_mask, dtype=np.bool_),
        centers=centers,
        radii=radii,
        mask=mask,
        n_real=P.uav_mask.sum(axis=1).astype(np.int64),
        m_real=m_real,
        rho_max=np.where(mask, radii, 0.0).max(axis=1, initial=0.0),
        tree=obstacle_tree(centers, radii, mask) if m_real.max(initial=0) > 0 else _no_tree(P),
        slots_flat=np.flatnonzero(P.uav_mask.ravel()).astype(np.int64) % P.count,
        slots_off=np.concatenate(([0], np.cumsum(P.uav_mask.sum(axis=1)))).astype(np.int64),
        no_grid=(
            0.0,
            0,
            np.zeros(2, np.int64),
            np.zeros(1, np.int64),
            np.zeros((1, 3), np.int64),
            np.zeros((1, 3)),
            np.zeros(6, np.int64),
        ),
        reach=np.ascontiguousarray(P.d_col, dtype=np.float64).copy(),
    )
    _PREPARED[key] = (weakref.ref(P), prep)
    weakref.finalize(P, _PREPARED.pop, key, None)
    return prep


def _no_tree(P: BatchParams) -> Tree:
    i0 = np.zeros(0, dtype=np.int64)
    box = np.zeros((0, 3))
    return np.zeros(P.batch + 1, dtype=np.int64), box, box, i0, i0, i0, i0


def _f64(a: Array) -> Array:
    return np.ascontiguousarray(a, dtype=np.float64)


def _threads() -> int:
    return int(numba.get_num_threads())


class _Choice:
    """The faster of a serial and a threaded kernel, chosen by timing both now and then.

    Both give the same numbers, but which is faster depends on the work and on how busy the
    machine is: on a shared machine a thread waiting for a core stalls the whole parallel
    region (for a scheduler slice, milliseconds). So the first ``2 × PROBE`` calls of every
    ``REPROBE`` alternate between them, and the one of least mean time serves the rest.
    """

    PROBE = 5
    REPROBE = 2000

    def __init__(self, serial: Callable[..., None], threaded: Callable[..., None]) -> None:
        self.kernels = (serial, threaded)
        self.spent = [0.0, 0.0]
        self.calls = 0
        self.chosen = 0

    def __call__(self, *args: Any) -> None:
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


def _serial_or_threaded(
    serial: Callable[..., None], threaded: Callable[..., None], use_threads: bool
) -> Callable[..., None]:
    return _Choice(serial, threaded) if use_threads else serial


@dataclass(frozen=True)
class _Plan:
    """Which kernels serve a ``BatchParams`` for one ``search`` choice and thread count."""

    references: Callable[..., None]  # compiled phase 1: serial or over members
    commands: Callable[..., None]  # compiled phase 2 for ``rest``: serial or over members
    use_grid: Mask  # (B,)
    use_tree: Mask  # (B,)
    by_uav: list[Callable[..., None]]  # phase 2 of each large member (one thread or all)
    rest: Index  # the other members
    pairs: Mask  # (len(rest),): those of ``rest`` with neither grid nor tree
    advance: Callable[..., None]  # compiled step 5


def _rest_commands(all_pairs: bool, use_threads: bool) -> Callable[..., None]:
    """Phase 2 of the members not split by UAV. When all of them use all pairs, the kernels
    that hold the searches are not called, so small scenarios never compile them."""
    if not all_pairs:
        return _serial_or_threaded(commands_serial, commands_by_member, use_threads)
    flat = _serial_or_threaded(pairs_serial, pairs_by_member, use_threads)

    def run(members: Index, pairs: Mask, *args: Any) -> None:
        (p, v, p_l, o, v_l, sc, frame, uav_mask, centers, radii, mask, _, _, _, _, m_real,
         _, _, _, _, u, clear, min_sep) = args  # fmt: skip
        flat(members, p, v, p_l, o, v_l, sc, frame, uav_mask, centers, radii, mask, m_real, u,
             clear, min_sep)  # fmt: skip

    return run


def _large_member(b: int) -> Callable[..., None]:
    """Phase 2 of one large member: its UAVs split across threads, or all on this one."""
    one, not_all_pairs = np.array([b], dtype=np.int64), np.zeros(1, dtype=np.bool_)

    def threaded(*args: Any) -> None:  # the same arguments, less ``use_grid``
        commands_by_uav(b, *(args[:-5] + args[-4:]))

    def serial(*args: Any) -> None:
        commands_serial(one, not_all_pairs, *args)

    return _Choice(serial, threaded)


def _plan(prep: _Prepared, search: Search) -> _Plan:
    threads = _threads() > 1
    hit = prep.plans.get((search, threads))
    if hit is not None:
        return hit
    B, N, M = prep.v_shape.shape[0], prep.v_shape.shape[1], prep.radii.shape[1]
    if search == "auto":
        use_grid = prep.n_real > ALL_PAIRS_UAVS
        use_tree = prep.m_real > ALL_PAIRS_OBSTACLES
    elif search == "index":
        use_grid, use_tree = prep.n_real >= 2, prep.m_real >= 1
    elif search == "all-pairs":
        use_grid = use_tree = np.zeros(B, dtype=np.bool_)
    else:
        raise ValueError(f"`search` must be auto, all-pairs or index (got {search!r})")
    by_uav = use_grid & (prep.n_real > UAV_PARALLEL) if threads else np.zeros(B, np.bool_)
    rest = np.flatnonzero(~by_uav).astype(np.int64)
    # interactions per UAV: all pairs or a grid neighbourhood, all obstacles or a few
    inter = np.where(use_grid, 30, prep.n_real) + np.where(use_tree, 20, prep.m_real)
    work = int((inter[rest] * N).sum())
    use_grid = np.ascontiguousarray(use_grid, dtype=np.bool_)
    use_tree = np.ascontiguousarray(use_tree, dtype=np.bool_)
    pairs = np.ascontiguousarray(~(use_grid | use_tree)[rest], dtype=np.bool_)
    plan = _Plan(
        references=_serial_or_threaded(references_serial, references_parallel,
                                       threads and B > 1 and B * (N + M) >= PARALLEL_REFERENCES),
        commands=_rest_commands(bool(pairs.all()), threads and rest.size > 1
                                and work >= PARALLEL_WORK),
        use_grid=use_grid,
        use_tree=use_tree,
        by_uav=[_large_member(int(b)) for b in np.flatnonzero(by_uav)],
        rest=rest,
        pairs=pairs,
        advance=_serial_or_threaded(advance_serial, advance_parallel,
                                    threads and B * N >= PARALLEL_ADVANCE),
    )  # fmt: skip
    prep.plans[(search, threads)] = plan
    return plan


# -- the backend interface ----------------------------------------------------------------------
def sample(
    P: BatchParams, p: Array, v: Array, p_l: Array, o_prev: Array, *, search: Search = "auto"
) -> Sample:
    """Steps 1–4 of docs/model.md at one sample; as :func:`uavform.engine.reference.sample`.

    ``p`` m, ``v`` m/s: ``(B, N, 3)``; ``p_l`` m ``(B, 3)``; ``o_prev`` = O(k−1), m, leader
    frame, ``(B, N, 3)``. ``search`` picks the neighbour search: ``"auto"`` (all pairs up to
    :data:`ALL_PAIRS_UAVS` UAVs and :data:`ALL_PAIRS_OBSTACLES` obstacles per member, the
    grid and tree above), ``"all-pairs"`` or ``"index"`` (grid and tree whenever there is
    something to search); every choice gives the same numbers.
    """
    prep = _prepare(P)
    p, v, p_l, o_prev = _f64(p), _f64(v), _f64(p_l), _f64(o_prev)
    B, N = p.shape[0], p.shape[1]
    plan = _plan(prep, search)
    chi = np.empty(B, dtype=np.bool_)
    o_leader = np.empty((B, N, 3))
    o = np.empty((B, N, 3))
    e_c = np.empty(B)
    plan.references(p, p_l, o_prev, prep.sc, prep.frame, prep.v_shape, prep.single_file,
                    prep.uav_mask, prep.centers, prep.radii, chi, o_leader, o, e_c)  # fmt: skip
    v_l = leader_speed(e_c, P.v_ref, P.lambda_s, P.e_th, P.e_scale)[:, None] * P.d_f
    u = np.empty((B, N, 3))
    clear = np.empty((B, N))
    min_sep = np.empty(B)
    args = (p, v, p_l, o, v_l, prep.sc, prep.frame, prep.uav_mask, prep.centers, prep.radii,
            prep.mask, prep.slots_flat, prep.slots_off, prep.no_grid, prep.tree, prep.m_real,
            prep.rho_max, prep.reach)  # fmt: skip
    for run in plan.by_uav:
        run(*args, plan.use_grid, plan.use_tree, u, clear, min_sep)
    if plan.rest.size:
        plan.commands(plan.rest, plan.pairs, *args, plan.use_grid, plan.use_tree, u, clear,
                      min_sep)  # fmt: skip
    return Sample(
        mode=chi,
        offset_leader=o_leader,
        offset=o,
        centre_error=e_c,
        leader_velocity=v_l,
        command=u,
        min_separation=min_sep,
        clearance=clear,
    )


def advance(
    P: BatchParams, p: Array, v: Array, p_l: Array, s: Sample
) -> tuple[Array, Array, Array]:
    """Step 5 of docs/model.md: the speed-bounded update to sample ``k+1``; returns ``(p, v,
    p_l)``."""
    prep = _prepare(P)
    p, v, p_l = _f64(p), _f64(v), _f64(p_l)
    p_out, v_out, pl_out = np.empty_like(p), np.empty_like(v), np.empty_like(p_l)
    _plan(prep, "auto").advance(p, v, _f64(s.command), p_l, _f64(s.leader_velocity), prep.sc,
                                prep.frame, p_out, v_out, pl_out)  # fmt: skip
    return p_out, v_out, pl_out

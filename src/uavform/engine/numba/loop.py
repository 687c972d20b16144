"""The whole run of docs/model.md as one compiled loop per member (the fast path of ``numba``).

Contract: :func:`run_fused` gives what :func:`uavform.engine.loop.run_batch` gives — the recorded
samples and the measures of every sample — for batches whose members all use all pairs
(at most :data:`~uavform.engine.numba.step.ALL_PAIRS_UAVS` UAVs and
:data:`~uavform.engine.numba.step.ALL_PAIRS_OBSTACLES` obstacles). The time loop, the metric
reductions and the recording run inside :func:`_chunk`, a numba kernel that takes the members
in parallel (``prange``); Python sees the batch only between chunks of samples, for the
progress callback. Nothing of ``(B, N, …)`` is made per sample.

The terms are the compiled backend's (:mod:`uavform.engine.numba.terms`,
:mod:`uavform.engine.numba.kernels`), which follow numpy's rounding; one thing differs: the leader
speed's ``exp`` is the C library's, which differs from numpy's in the last bit for a few per
cent of its arguments. A fused run therefore equals the reference to within rounding
(the tests hold it to 1e-9 relative over whole runs), not bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.engine.numba.kernels import _members_all_pairs
from uavform.engine.numba.step import ALL_PAIRS_OBSTACLES, ALL_PAIRS_UAVS, pack
from uavform.engine.numba.terms import (
    S_DCOL,
    S_DT,
    S_KP,
    S_KV,
    S_VREF,
    clip_update,
    dot3,
    jit,
    references,
    sq3,
)
from uavform.model.geometry import offsets_to_world
from uavform.results.accumulator import SETTLE_TOL, MetricsAccumulator, stall_samples

__all__ = ["CHUNK", "FusedTotals", "fits", "run_fused"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]

#: Samples per compiled call: between two calls the progress callback runs.
CHUNK = 500
#: Batches of fewer members run on one thread: a parallel region waits at its end for every
#: thread, and on a shared machine a descheduled one costs a scheduler slice (~10 ms) per call.
PARALLEL_MEMBERS = 8

# columns of the float totals ``tot_f`` (B, 12)
F_ACC_SUM, F_ACC_MAX, F_SPD_MIN, F_SPD_MAX, F_POS_MAX, F_VEL_MAX = 0, 1, 2, 3, 4, 5
F_CLR_MIN, F_SEP_FIRST, F_SEP_MIN, F_SEP_LAST, F_POS_FINAL = 6, 7, 8, 9, 10
N_F = 11
# columns of the integer totals ``tot_i`` (B, 5)
I_CONTACTS, I_VIOL, I_STALLS, I_POS_LAST, I_VEL_LAST = 0, 1, 2, 3, 4
N_I = 5


def _inlined(func: Any) -> Any:
    """The compiled backend's kernel ``func`` again, inlined into its caller in numba's IR:
    the hot loop then passes no arrays through calls. The same Python source, so the same
    numbers; not cached on its own (it lives on in the cached callers)."""
    return numba.njit(inline="always", error_model="numpy")(func.py_func)


_references = _inlined(references)
_commands = _inlined(_members_all_pairs)
_clip_update = _inlined(clip_update)


def fits(P: BatchParams) -> bool:
    """Whether every member of ``P`` is small enough for the all-pairs fused kernel."""
    n_real = P.uav_mask.sum(axis=1)
    m_real = P.mask.sum(axis=1)
    return bool((n_real <= ALL_PAIRS_UAVS).all() and (m_real <= ALL_PAIRS_OBSTACLES).all())


@jit()
def _nan_max(best: float, x: float) -> float:
    """``np.maximum``: ``NaN`` wins."""
    return x if (x > best or x != x) else best


@jit()
def _nan_min(best: float, x: float) -> float:
    """``np.minimum``: ``NaN`` wins."""
    return x if (x < best or x != x) else best


@jit(inline=True)
def _measure(
    b: int, k: int, p: Array, v: Array, p_l: Array, o: Array, v_l: Array, u: Array,
    clear: Array, min_sep: Array, chi: Mask, sc: Array, uav_mask: Mask, run_len: Index,
    need: int, tot_f: Array, tot_i: Index, mode_series: Mask, pos_series: Array,
) -> None:  # fmt: skip
    """The measures of sample ``k`` of member ``b`` into its totals (see
    :class:`uavform.results.accumulator.MetricsAccumulator`, whose per-sample semantics this
    follows)."""
    kp, kv, d_col = sc[b, S_KP], sc[b, S_KV], sc[b, S_DCOL]
    l0, l1, l2 = p_l[b, 0], p_l[b, 1], p_l[b, 2]
    w0, w1, w2 = v_l[b, 0], v_l[b, 1], v_l[b, 2]
    a_sum = 0.0
    a_max = s_max = e_max = ve_max = -np.inf
    s_min = c_min = np.inf
    contacts = starts = 0
    for i in range(p.shape[1]):
        if not uav_mask[b, i]:
            continue
        x0, x1, x2 = p[b, i, 0], p[b, i, 1], p[b, i, 2]
        q0, q1, q2 = x0 - (l0 + o[b, i, 0]), x1 - (l1 + o[b, i, 1]), x2 - (l2 + o[b, i, 2])
        t0 = kp * -q0 + kv * (w0 - v[b, i, 0])
        t1 = kp * -q1 + kv * (w1 - v[b, i, 1])
        t2 = kp * -q2 + kv * (w2 - v[b, i, 2])
        accel = math.sqrt(sq3(u[b, i, 0], u[b, i, 1], u[b, i, 2]))
        track = math.sqrt(sq3(t0, t1, t2))
        speed = math.sqrt(sq3(v[b, i, 0], v[b, i, 1], v[b, i, 2]))
        err = math.sqrt(sq3(q0, q1, q2))
        verr = math.sqrt(sq3(v[b, i, 0] - w0, v[b, i, 1] - w1, v[b, i, 2] - w2))
        a_sum += accel
        a_max = _nan_max(a_max, accel)
        s_min = _nan_min(s_min, speed)
        s_max = _nan_max(s_max, speed)
        e_max = _nan_max(e_max, err)
        ve_max = _nan_max(ve_max, verr)
        c_min = _nan_min(c_min, clear[b, i])
        if clear[b, i] <= 0.0:
            contacts += 1
        if err >= SETTLE_TOL and accel <= 0.1 * track:
            run_len[b, i] += 1
            if run_len[b, i] == need:
                starts += 1
        else:
            run_len[b, i] = 0
    sep = min_sep[b]
    violations = 0
    if sep < d_col:  # count the close pairs only where there is one
        n = p.shape[1]
        for i in range(n):
            for m in range(i + 1, n):
                if uav_mask[b, i] and uav_mask[b, m]:
                    d0, d1, d2 = (
                        p[b, i, 0] - p[b, m, 0],
                        p[b, i, 1] - p[b, m, 1],
                        p[b, i, 2] - p[b, m, 2],
                    )
                    if math.sqrt(dot3(d0, d1, d2, d0, d1, d2)) < d_col:
                        violations += 1
    tot_f[b, F_ACC_SUM] += a_sum
    tot_f[b, F_ACC_MAX] = _nan_max(tot_f[b, F_ACC_MAX], a_max)
    tot_f[b, F_SPD_MIN] = _nan_min(tot_f[b, F_SPD_MIN], s_min)
    tot_f[b, F_SPD_MAX] = _nan_max(tot_f[b, F_SPD_MAX], s_max)
    tot_f[b, F_POS_MAX] = _nan_max(tot_f[b, F_POS_MAX], e_max)
    tot_f[b, F_VEL_MAX] = _nan_max(tot_f[b, F_VEL_MAX], ve_max)
    tot_f[b, F_CLR_MIN] = _nan_min(tot_f[b, F_CLR_MIN], c_min)
    if k == 0:
        tot_f[b, F_SEP_FIRST] = sep
    if sep < tot_f[b, F_SEP_MIN]:  # np.fmin: NaN never wins
        tot_f[b, F_SEP_MIN] = sep
    tot_f[b, F_SEP_LAST] = sep
    tot_f[b, F_POS_FINAL] = e_max
    tot_i[b, I_CONTACTS] += contacts
    tot_i[b, I_VIOL] += violations
    tot_i[b, I_STALLS] += starts
    if e_max >= SETTLE_TOL:
        tot_i[b, I_POS_LAST] = k
    if ve_max >= SETTLE_TOL:
        tot_i[b, I_VEL_LAST] = k
    mode_series[k, b] = chi[b]
    pos_series[k, b] = e_max


@jit()
def _member(
    b: int, k_lo: int, k_hi: int, steps_each: Index, slot: Index, p: Array, v: Array,
    p_l: Array, o_prev: Array, o_leader: Array, o_world: Array, chi: Mask, e_c: Array,
    v_l: Array, u: Array, clear: Array, min_sep: Array, sc: Array, frame: Array,
    v_shape: Array, single_file: Array, uav_mask: Mask, centers: Array, radii: Array,
    mask: Mask, m_real: Index, lam: Array, e_th: Array, e_scale: Array, run_len: Index,
    need: Index, tot_f: Array, tot_i: Index, mode_series: Mask, pos_series: Array,
    r_p: Array, r_v: Array, r_u: Array, r_o: Array, r_pl: Array, r_vl: Array, r_mode: Mask,
    r_ec: Array,
) -> None:  # fmt: skip
    """Samples ``k_lo … k_hi−1`` (those up to ``K_b``) of member ``b``: docs/model.md steps 1–5
    as :mod:`uavform.engine.numba.step` computes them, the measures, and the recording."""
    one = np.full(1, b, dtype=np.int64)
    d0, d1, d2 = frame[b, 0, 0], frame[b, 0, 1], frame[b, 0, 2]
    dt = sc[b, S_DT]
    n = p.shape[1]
    for k in range(k_lo, min(k_hi, steps_each[b] + 1)):
        _references(b, b + 1, p, p_l, o_prev, sc, frame, v_shape, single_file, uav_mask,
                   centers, radii, chi, o_leader, o_world, e_c)  # fmt: skip
        excess = e_c[b] - e_th[b]
        if excess < 0.0:  # np.maximum(0, x): NaN stays NaN
            excess = 0.0
        speed = sc[b, S_VREF] * math.exp(-lam[b] * excess / e_scale[b])
        v_l[b, 0], v_l[b, 1], v_l[b, 2] = speed * d0, speed * d1, speed * d2
        _commands(one, 0, 1, p, v, p_l, o_world, v_l, sc, frame, uav_mask, centers,
                           radii, mask, m_real, u, clear, min_sep)  # fmt: skip
        _measure(b, k, p, v, p_l, o_world, v_l, u, clear, min_sep, chi, sc, uav_mask, run_len,
                 need[b], tot_f, tot_i, mode_series, pos_series)  # fmt: skip
        s = slot[k]
        if s >= 0:
            for i in range(n):
                for c in range(3):
                    r_p[s, b, i, c] = p[b, i, c]
                    r_v[s, b, i, c] = v[b, i, c]
                    r_u[s, b, i, c] = u[b, i, c]
                    r_o[s, b, i, c] = o_world[b, i, c]
            for c in range(3):
                r_pl[s, b, c] = p_l[b, c]
                r_vl[s, b, c] = v_l[b, c]
            r_mode[s, b] = chi[b]
            r_ec[s, b] = e_c[b]
        if k < steps_each[b]:
            _clip_update(b, b + 1, 0, n, p, v, u, sc, frame, p, v)
            for c in range(3):
                p_l[b, c] = p_l[b, c] + v_l[b, c] * dt
        for i in range(n):
            for c in range(3):
                o_prev[b, i, c] = o_leader[b, i, c]


@jit(parallel=True)
def _chunk(
    k_lo: int, k_hi: int, steps_each: Index, slot: Index, p: Array, v: Array, p_l: Array,
    o_prev: Array, o_leader: Array, o_world: Array, chi: Mask, e_c: Array, v_l: Array,
    u: Array, clear: Array, min_sep: Array, sc: Array, frame: Array, v_shape: Array,
    single_file: Array, uav_mask: Mask, centers: Array, radii: Array, mask: Mask,
    m_real: Index, lam: Array, e_th: Array, e_scale: Array, run_len: Index, need: Index,
    tot_f: Array, tot_i: Index, mode_series: Mask, pos_series: Array, r_p: Array,
    r_v: Array, r_u: Array, r_o: Array, r_pl: Array, r_vl: Array, r_mode: Mask, r_ec: Array,
) -> None:  # fmt: skip
    """:func:`_member` for every member, the members spread over numba's threads."""
    for b in numba.prange(p.shape[0]):
        _member(b, k_lo, k_hi, steps_each, slot, p, v, p_l, o_prev, o_leader, o_world, chi,
                e_c, v_l, u, clear, min_sep, sc, frame, v_shape, single_file, uav_mask,
                centers, radii, mask, m_real, lam, e_th, e_scale, run_len, need, tot_f,
                tot_i, mode_series, pos_series, r_p, r_v, r_u, r_o, r_pl, r_vl, r_mode,
                r_ec)  # fmt: skip


@jit()
def _chunk_serial(
    k_lo: int, k_hi: int, steps_each: Index, slot: Index, p: Array, v: Array, p_l: Array,
    o_prev: Array, o_leader: Array, o_world: Array, chi: Mask, e_c: Array, v_l: Array,
    u: Array, clear: Array, min_sep: Array, sc: Array, frame: Array, v_shape: Array,
    single_file: Array, uav_mask: Mask, centers: Array, radii: Array, mask: Mask,
    m_real: Index, lam: Array, e_th: Array, e_scale: Array, run_len: Index, need: Index,
    tot_f: Array, tot_i: Index, mode_series: Mask, pos_series: Array, r_p: Array,
    r_v: Array, r_u: Array, r_o: Array, r_pl: Array, r_vl: Array, r_mode: Mask, r_ec: Array,
) -> None:  # fmt: skip
    """:func:`_member` for every member, one after the other (small batches)."""
    for b in range(p.shape[0]):
        _member(b, k_lo, k_hi, steps_each, slot, p, v, p_l, o_prev, o_leader, o_world, chi,
                e_c, v_l, u, clear, min_sep, sc, frame, v_shape, single_file, uav_mask,
                centers, radii, mask, m_real, lam, e_th, e_scale, run_len, need, tot_f,
                tot_i, mode_series, pos_series, r_p, r_v, r_u, r_o, r_pl, r_vl, r_mode,
                r_ec)  # fmt: skip


@dataclass(frozen=True)
class FusedTotals:
    """What the kernel hands back for the measures: ``tot_f`` ``(B, N_F)``, ``tot_i``
    ``(B, N_I)`` (columns ``F_*``, ``I_*``), and the per-sample χ and worst position error
    (m) ``(K+1, B)`` that windows, switches and recoveries are read from."""

    tot_f: Array
    tot_i: Index
    mode: Mask
    pos_err_max: Array


def _accumulator(P: BatchParams, t: FusedTotals) -> MetricsAccumulator:
    """A :class:`MetricsAccumulator` holding the totals of a whole fused run."""
    acc = MetricsAccumulator(P.dt, P.steps_each, P.uav_mask)
    f, i = t.tot_f, t.tot_i
    acc.accel_sum = f[:, F_ACC_SUM].copy()
    acc.accel_max = f[:, F_ACC_MAX].copy()
    acc.speed_min, acc.speed_max = f[:, F_SPD_MIN].copy(), f[:, F_SPD_MAX].copy()
    acc.pos_max, acc.vel_max = f[:, F_POS_MAX].copy(), f[:, F_VEL_MAX].copy()
    acc.clear_min = f[:, F_CLR_MIN].copy()
    acc.sep = {"first": f[:, F_SEP_FIRST].copy(), "min": f[:, F_SEP_MIN].copy(),
               "last": f[:, F_SEP_LAST].copy()}  # fmt: skip
    acc.pos_final = f[:, F_POS_FINAL].copy()
    acc.contacts, acc.violations = i[:, I_CONTACTS].copy(), i[:, I_VIOL].copy()
    acc.stalls = i[:, I_STALLS].copy()
    acc.pos_last_above, acc.vel_last_above = i[:, I_POS_LAST].copy(), i[:, I_VEL_LAST].copy()
    k = np.arange(P.steps + 1)
    live = k[:, None] <= P.steps_each[None, :]
    acc.modes(k, t.mode & live, live, t.pos_err_max < SETTLE_TOL)
    return acc


def run_fused(
    P: BatchParams,
    slot: Index,
    record: dict[str, NDArray[np.generic]],
    progress: Callable[[int, int], None] | None = None,
) -> MetricsAccumulator:
    """Run every member of ``P`` to its ``K_b`` with the fused kernel.

    ``slot`` ``(K+1,)``: the row of the recording that sample ``k`` goes to, ``−1`` for none;
    ``record`` holds the recording arrays of :class:`uavform.engine.loop.Recording` (filled in
    place; rows of samples past a member's ``K_b`` are left as they are). ``progress``, when
    given, is called as ``progress(done, total)`` after every :data:`CHUNK` samples.
    Returns the measures of every sample.
    """
    B, N, K = P.batch, P.count, P.steps
    f64 = np.float64
    sc = pack(P)
    frame = np.ascontiguousarray(np.stack((P.d_f, P.d_r, P.d_u), axis=1), dtype=f64)
    p = np.array(P.start[:, None, :] + offsets_to_world(P.v_shape, P.d_f, P.d_r, P.d_u), dtype=f64)
    v = np.array(np.broadcast_to(P.v_ref[:, None, None] * P.d_f[:, None, :], (B, N, 3)), dtype=f64)
    p_l = np.ascontiguousarray(P.start, dtype=f64).copy()
    o_prev = np.ascontiguousarray(P.v_shape, dtype=f64).copy()
    tot_f = np.empty((B, N_F))
    tot_f[:, [F_ACC_SUM]] = 0.0
    tot_f[:, [F_ACC_MAX, F_SPD_MAX, F_POS_MAX, F_VEL_MAX]] = -np.inf
    tot_f[:, [F_SPD_MIN, F_CLR_MIN, F_SEP_MIN]] = np.inf
    tot_f[:, [F_SEP_FIRST, F_SEP_LAST, F_POS_FINAL]] = np.nan
    tot_i = np.zeros((B, N_I), dtype=np.int64)
    tot_i[:, [I_POS_LAST, I_VEL_LAST]] = -1
    totals = FusedTotals(tot_f, tot_i, np.zeros((K + 1, B), dtype=np.bool_), np.empty((K + 1, B)))
    args: tuple[Any, ...] = (
        P.steps_each.astype(np.int64), slot.astype(np.int64), p, v, p_l, o_prev,
        np.empty((B, N, 3)), np.empty((B, N, 3)), np.zeros(B, dtype=np.bool_), np.empty(B),
        np.empty((B, 3)), np.empty((B, N, 3)), np.empty((B, N)), np.empty(B), sc, frame,
        np.ascontiguousarray(P.v_shape, dtype=f64), np.ascontiguousarray(P.single_file, dtype=f64),
        np.ascontiguousarray(P.uav_mask), np.ascontiguousarray(P.centers, dtype=f64),
        np.ascontiguousarray(P.radii, dtype=f64), np.ascontiguousarray(P.mask),
        P.mask.sum(axis=1).astype(np.int64), P.lambda_s.astype(f64), P.e_th.astype(f64),
        P.e_scale.astype(f64), np.zeros((B, N), dtype=np.int64), stall_samples(P.dt),
        tot_f, tot_i, totals.mode, totals.pos_err_max,
        record["position"], record["velocity"], record["command"], record["offset"],
        record["leader_position"], record["leader_velocity"], record["mode"],
        record["centre_error"],
    )  # fmt: skip
    kernel = _chunk if B >= PARALLEL_MEMBERS and numba.get_num_threads() > 1 else _chunk_serial
    for k_lo in range(0, K + 1, CHUNK):
        k_hi = min(K + 1, k_lo + CHUNK)
        kernel(k_lo, k_hi, *args)
        if progress is not None:
            progress(k_hi, K + 1)
    return _accumulator(P, totals)

"""The step's bookkeeping in the learning environments, compiled: the reward's sums in numpy's
order, the endings and outcome of every member, and the command a policy's action makes.

Contract: :func:`settle` turns one step's per-member sums (:data:`uavform.envs.kernels.SUMS`)
and flags into the rewards, terms, endings and outcomes of :mod:`uavform.envs.reward` and
:mod:`uavform.envs.task`, adding as numpy adds (pairwise, in blocks) so that the numbers are
those of the numpy definitions bit for bit; :func:`settle_room` makes its scratch;
:func:`command` forms the command ``(B, N, 3)`` m/s² from a policy's action. Uncounted
kernels (``jit(counted=False)``): they allocate nothing. Nothing compiles at import.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from uavform.engine.numba.terms import jit

__all__ = ["command", "settle", "settle_room"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]


@jit(inline=True)
def _block_sum(a: Array, lo: int, n: int) -> float:
    """numpy's pairwise sum of ``a[lo : lo + n]`` for ``n ≤ 128`` (its ``PW_BLOCKSIZE``): in
    index order below 8 entries, else in eight running sums, combined as a tree, and the
    rest in order."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return float(res)


@jit(inline=True)
def _pairwise(a: Array, n: int, stack: Index, partial: Array) -> float:
    """numpy's pairwise sum of ``a[:n]`` (``np.add.reduce`` along a contiguous axis, without
    the ``0.0 +`` it starts from): blocks of up to 128 entries (:func:`_block_sum`), each
    longer run the sum of its halves (cut at a multiple of 8) — numpy's recursion, walked
    with ``stack`` ``(3, 64)`` (start, length, stage) and ``partial`` ``(64,)`` for room."""
    if n <= 128:
        return _block_sum(a, 0, n)
    top, done = 0, 0
    stack[0, 0], stack[1, 0], stack[2, 0] = 0, n, 0
    while top >= 0:
        lo, size, stage = stack[0, top], stack[1, top], stack[2, top]
        if size <= 128:
            partial[done] = _block_sum(a, lo, size)
            done += 1
            top -= 1
            continue
        half = size // 2
        half -= half % 8
        if stage == 2:  # both halves summed: their sum replaces them
            partial[done - 2] = partial[done - 2] + partial[done - 1]
            done -= 1
            top -= 1
            continue
        stack[2, top] = stage + 1
        top += 1
        if stage == 0:
            stack[0, top], stack[1, top], stack[2, top] = lo, half, 0
        else:
            stack[0, top], stack[1, top], stack[2, top] = lo + half, size - half, 0
    return float(partial[0])


def settle_room(N: int) -> tuple[Array, Index, Array]:
    """Room for :func:`settle` with ``N`` UAVs."""
    return np.zeros(max(N, 1)), np.zeros((3, 64), dtype=np.int64), np.zeros(64)


@jit(counted=False)
def settle(
    moved: tuple[Array, Array, Mask, Mask, Array],
    sums: Array,
    ends: tuple[Array, Array, Index, Index, Array, Array],
    weights: Array,
    restart: Mask,
    terms: Array,
    reward: Array,
    flags: Mask,
    outcome: tuple[Array, Index, Mask, Array],
    room: tuple[Array, Index, Array],
) -> None:
    """A step's reward terms, reward, ending flags and outcome bookkeeping, for every member:
    :func:`uavform.envs.reward.reward_terms`, :func:`~uavform.envs.reward.failed`,
    :meth:`Weights.total <uavform.envs.reward.Weights.total>` and the
    :class:`~uavform.envs.reward.Outcome` updates of
    :meth:`uavform.envs.task.FormationTask.step`, operation for operation as numpy forms them
    (its sums in its pairwise order), so the numbers are theirs bit for bit.

    ``moved``: the positions m before and after the step ``(B, N, 3)``, the UAVs that flew at
    the start and at the end ``(B, N)``, the course tangent at the start ``(B, 3)``;
    ``sums`` ``(B, len(SUMS))`` of the sample reached (:func:`fill`); ``ends``: its minimum
    separation m (``NaN``: fewer than two UAVs), the separation floor m, the sample index and
    each member's last ``(B,)``, ``v_ref`` m/s and ``Δt`` s ``(B,)``; ``weights`` ``(6,)`` in
    the order of :data:`~uavform.envs.reward.TERMS`; ``restart`` ``(B,)``: the members that
    started over instead of stepping (their terms, reward and flags are 0 and their outcome
    starts anew). Out: ``terms`` ``(6, B)``, ``reward`` ``(B,)``, ``flags`` ``(4, B)``
    (terminated, truncated, contact, collapse) and, in place, ``outcome``'s return, length,
    contact and least separation ``(B,)``; ``room``: :func:`settle_room`.
    """
    before, after, fly0, active, tangent = moved
    min_sep, floor, k, last, v_ref, dt = ends
    ret, length, touched, closest = outcome
    along, stack, partial = room
    B, N = after.shape[0], after.shape[1]
    for b in range(B):
        n = max(sums[b, 4], 1.0)
        flew = 0
        for i in range(N):
            s = 0.0
            for a in range(3):
                s += (after[b, i, a] - before[b, i, a]) * tangent[b, a]
            both = fly0[b, i] and active[b, i]
            along[i] = s if both else 0.0
            flew += 1 if both else 0
        advance = (0.0 + _pairwise(along, N, stack, partial)) / max(flew, 1)
        contact = sums[b, 5] > 0.0
        sep = np.inf if math.isnan(min_sep[b]) else min_sep[b]
        ended = contact or sep < floor[b]
        terms[0, b] = advance / (v_ref[b] * dt[b])
        terms[1, b] = -sums[b, 1] / n
        terms[2, b] = -sums[b, 0] / n
        terms[3, b] = -sums[b, 2] / n
        terms[4, b] = -sums[b, 3] / n
        terms[5, b] = -1.0 if ended else -0.0
        total = 0.0
        for t in range(6):
            total = total + weights[t] * terms[t, b]
        if restart[b]:
            ret[b], length[b] = 0.0, 0
            touched[b], closest[b] = contact, sep
            reward[b] = 0.0
            for t in range(6):
                terms[t, b] = 0.0
            for f in range(4):
                flags[f, b] = False
            continue
        touched[b] = touched[b] or contact
        closest[b] = min(closest[b], sep)
        ret[b] += total
        length[b] += 1
        reward[b] = total
        flags[0, b] = ended
        flags[1, b] = k[b] >= last[b] and not ended
        flags[2, b] = contact
        flags[3, b] = ended and not contact


@jit(counted=False)
def command(
    action: Array, base: Array, active: Mask, ignored: Mask, scale: float, residual: bool,
    out: Array,
) -> bool:  # fmt: skip
    """The command m/s² ``(B, N, 3)`` into ``out`` of ``action`` ``(B, N, 3)``:
    ``scale · clip(action, −1, 1)``, added to ``base`` (the controller's) when ``residual``,
    0 for a UAV that does not fly, as :meth:`uavform.envs.task.FormationTask.command` forms
    it; the members ``ignored`` ``(B,)`` (starting over) count as action 0. Returns whether
    every action counted was finite (else ``out`` is not to be used)."""
    B, N = action.shape[0], action.shape[1]
    finite = True
    for b in range(B):
        for i in range(N):
            for a in range(3):
                x = 0.0 if ignored[b] else action[b, i, a]
                finite = finite and math.isfinite(x)
                u = scale * min(max(x, -1.0), 1.0)
                if residual:
                    u = base[b, i, a] + u
                out[b, i, a] = u if active[b, i] else 0.0
    return finite

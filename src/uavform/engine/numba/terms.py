"""Scalar building blocks of docs/model.md for the compiled backend, in numpy's rounding order.

Contract: numba-compiled functions on scalars and on single batch members ``b`` of the
batch-first arrays of :mod:`uavform.engine.reference`. They reproduce the reference terms of
:mod:`uavform.model.formation`, :mod:`uavform.model.leader`, :mod:`uavform.model.forces` and
:mod:`uavform.model.geometry` bit for bit, so that a compiled run is the reference run:

- every sum is taken in the order numpy takes it: ``einsum`` over a length-3 axis adds
  ``x0 y0 + x2 y2`` first, then ``x1 y1`` (:func:`dot3`); ``linalg.norm`` and ``sum`` add in
  index order (:func:`sq3`); the sums over obstacles and over other UAVs run in index order;
- no product is fused into an FMA (numba does not contract without ``fastmath``);
- ``exp`` is *not* taken here: numba's ``exp`` (the C library's) and numpy's SIMD ``exp``
  differ in the last bit for a few per cent of arguments, so the leader speed is left to
  :func:`uavform.model.leader.leader_speed` between the two compiled phases of a sample.

The rounding orders were measured on numpy 2.4; another numpy may differ in the last bit.
Gains and distances of member ``b`` come packed in ``sc`` ``(B, N_SCALARS)`` (columns ``S_*``)
and the leader frame in ``frame`` ``(B, 3, 3)`` (rows ``d_f, d_r, d_u``). Nothing is compiled
at import; ``cache=True`` keeps the machine code on disk.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.model.forces import MAX_REPULSION

__all__ = [
    "N_SCALARS",
    "clip_update",
    "collisions_all_pairs",
    "dot3",
    "jit",
    "min_sep_all_pairs",
    "nearer",
    "obstacle_push",
    "obstacles_all_pairs",
    "pair_push",
    "references",
    "repulsion",
    "sq3",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]
Vec = tuple[float, float, float]

_F = TypeVar("_F", bound=Callable[..., Any])


def jit(*, parallel: bool = False, inline: bool = False) -> Callable[[_F], _F]:
    """``numba.njit`` with disk caching and numpy's error model (``1/0 = inf``, no raise).

    Compiles lazily on the first call; typed as the identity so mypy keeps the signature.
    ``inline`` inlines the function into its callers in numba's IR, which spares the
    per-call cost of passing many arrays in hot loops.
    """
    return cast(
        Callable[[_F], _F],
        numba.njit(
            cache=True,
            parallel=parallel,
            error_model="numpy",
            inline="always" if inline else "never",
        ),
    )


# columns of the packed per-member scalars ``sc`` (see :func:`uavform.engine.numba.step.pack`)
S_DT, S_VREF, S_SMOOTH, S_RDET, S_WDET, S_KP, S_KV = 0, 1, 2, 3, 4, 5, 6
S_KOBS, S_DOBS, S_DMIN, S_KCOL, S_DCOL, S_VMIN, S_VMAX = 7, 8, 9, 10, 11, 12, 13
N_SCALARS = 14


@jit()
def dot3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """``einsum('…i,…i->…')`` over a length-3 axis, in numpy's order ``(a0b0 + a2b2) + a1b1``."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@jit()
def sq3(x0: float, x1: float, x2: float) -> float:
    """``add.reduce(x * x)`` over a length-3 axis (what ``linalg.norm`` sums), in index order."""
    return (x0 * x0 + x1 * x1) + x2 * x2


@jit()
def repulsion(gain: float, d: float, reach: float) -> float:
    """``gain (1/d − 1/reach) / d²`` capped at ``MAX_REPULSION`` (``NaN`` stays ``NaN``)."""
    mag = gain * (1.0 / d - 1.0 / reach) / (d * d)
    if mag > MAX_REPULSION:
        mag = MAX_REPULSION
    return mag


@jit()
def nearer(clear: float, s: float, rho: float) -> float:
    """``min(clear, sqrt(s) − rho)`` for a finite ``clear`` or ``inf``, skipping the ``sqrt``
    where it cannot win: ``sqrt(s) ≥ clear + rho`` for sure (by a relative margin) means
    ``sqrt(s) − rho ≥ clear`` after rounding too, and so does ``clear + rho ≤ 0``."""
    if clear < np.inf:
        reach = clear + rho
        if reach <= 0.0 or s > reach * reach * (1.0 + 1e-12):
            return clear
    return min(clear, math.sqrt(s) - rho)


@jit()
def references(
    lo: int,
    hi: int,
    p: Array,
    p_l: Array,
    o_prev: Array,
    sc: Array,
    frame: Array,
    v_shape: Array,
    single_file: Array,
    uav_mask: Mask,
    centers: Array,
    radii: Array,
    chi: Mask,
    o_leader: Array,
    o_world: Array,
    e_c: Array,
) -> None:
    """Steps 1–3 of docs/model.md up to the leader speed for members ``lo … hi−1``: writes ``chi``,
    ``o_leader`` (O(k), leader frame), ``o_world`` (world frame, m) and ``e_c`` (m).

    Arrays are indexed in place, never aliased or sliced in the loop: each new array
    reference costs numba an atomic reference-count update.
    """
    for b in range(lo, hi):
        f0, f1, f2 = frame[b, 0, 0], frame[b, 0, 1], frame[b, 0, 2]
        r0, r1, r2 = frame[b, 1, 0], frame[b, 1, 1], frame[b, 1, 2]
        u0, u1, u2 = frame[b, 2, 0], frame[b, 2, 1], frame[b, 2, 2]
        x0, x1, x2 = p_l[b, 0], p_l[b, 1], p_l[b, 2]
        r_det, w_det = sc[b, S_RDET], sc[b, S_WDET]
        left = False
        right = False
        for j in range(radii.shape[1]):
            c0, c1, c2 = centers[b, j, 0] - x0, centers[b, j, 1] - x1, centers[b, j, 2] - x2
            s = dot3(c0, c1, c2, f0, f1, f2)
            q = dot3(c0, c1, c2, r0, r1, r2)
            h = dot3(c0, c1, c2, u0, u1, u2)
            rho = radii[b, j]
            if s > 0.0 and s <= r_det and abs(q) - rho <= w_det and abs(h) < rho:
                left = left or q > 0.0
                right = right or q < 0.0
        flag = left and right
        chi[b] = flag
        lam = sc[b, S_SMOOTH]
        keep = 1.0 - lam
        count = 0
        ps0 = ps1 = ps2 = 0.0
        os0 = os1 = os2 = 0.0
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
                ps0 += p[b, i, 0]
                ps1 += p[b, i, 1]
                ps2 += p[b, i, 2]
                os0 += w0
                os1 += w1
                os2 += w2
        n = float(count)
        d0 = ps0 / n - (x0 + os0 / n)
        d1 = ps1 / n - (x1 + os1 / n)
        d2 = ps2 / n - (x2 + os2 / n)
        e_c[b] = math.sqrt(dot3(d0, d1, d2, d0, d1, d2))


@jit()
def obstacle_push(
    d0: float,
    d1: float,
    d2: float,
    dist: float,
    rho: float,
    k_obs: float,
    d_obs: float,
    d_min: float,
    r0: float,
    r1: float,
    r2: float,
) -> Vec:
    """One obstacle's term (eqs. 9–10, 13) for ``p − c = (d0, d1, d2)`` with ``‖p − c‖ = dist``
    (einsum order); the caller has checked ``dist − rho < d_obs``. A UAV at the centre is
    pushed along ``d_r = (r0, r1, r2)``."""
    d = dist - rho
    d_reg = d if d > d_min else d_min
    mag = repulsion(k_obs, d_reg, d_obs)
    if dist == 0.0:
        return mag * r0, mag * r1, mag * r2
    return mag * (d0 / dist), mag * (d1 / dist), mag * (d2 / dist)


@jit()
def pair_push(
    i: int,
    m: int,
    d0: float,
    d1: float,
    d2: float,
    dist: float,
    k_col: float,
    d_col: float,
    d_min: float,
    r0: float,
    r1: float,
    r2: float,
) -> Vec:
    """UAV ``m``'s term on UAV ``i`` (eqs. 11–12) for ``p_i − p_m = (d0, d1, d2)``,
    ``‖p_i − p_m‖ = dist < d_col``; coincident UAVs use ``±d_r`` and ``d_min``."""
    if dist == 0.0:
        sgn = 1.0 if i < m else -1.0
        d_eff = d_min
        n0, n1, n2 = sgn * r0, sgn * r1, sgn * r2
    else:
        d_eff = dist
        n0, n1, n2 = d0 / dist, d1 / dist, d2 / dist
    mag = repulsion(k_col, 1.0 if d_eff == 0.0 else d_eff, d_col)
    return mag * n0, mag * n1, mag * n2


@jit()
def obstacles_all_pairs(
    x0: float,
    x1: float,
    x2: float,
    centers_b: Array,
    radii_b: Array,
    mask_b: Mask,
    k_obs: float,
    d_obs: float,
    d_min: float,
    r0: float,
    r1: float,
    r2: float,
) -> tuple[float, float, float, float]:
    """Obstacle term (m/s², 3 components) and clearance ``min_j d_ij`` (m, ``inf`` without
    obstacles) of one UAV at ``x`` over every real obstacle of its member, in index order."""
    f0 = f1 = f2 = 0.0
    clear = np.inf
    for j in range(radii_b.size):
        if not mask_b[j]:
            continue
        d0, d1, d2 = x0 - centers_b[j, 0], x1 - centers_b[j, 1], x2 - centers_b[j, 2]
        rho = radii_b[j]
        clear = nearer(clear, sq3(d0, d1, d2), rho)
        s = dot3(d0, d1, d2, d0, d1, d2)
        if s > (d_obs + rho) * (d_obs + rho) * (1.0 + 1e-12):
            continue  # sqrt(s) - rho >= d_obs for sure
        dist = math.sqrt(s)
        if dist - rho < d_obs:
            g0, g1, g2 = obstacle_push(d0, d1, d2, dist, rho, k_obs, d_obs, d_min, r0, r1, r2)
            f0 += g0
            f1 += g1
            f2 += g2
    return f0, f1, f2, clear


@jit()
def collisions_all_pairs(
    i: int,
    p_b: Array,
    slots: Index,
    k_col: float,
    d_col: float,
    d_min: float,
    r0: float,
    r1: float,
    r2: float,
) -> tuple[float, float, float, float]:
    """Inter-UAV term (m/s²) on real UAV ``i`` from every other real UAV ``slots``, in index
    order, and the smallest squared distance (m²) to them; ``p_b`` ``(N, 3)`` m."""
    f0 = f1 = f2 = 0.0
    seen = np.inf
    loose = d_col * d_col * (1.0 + 1e-12)  # beyond this, sqrt(s) >= d_col for sure
    x0, x1, x2 = p_b[i, 0], p_b[i, 1], p_b[i, 2]
    for t in range(slots.size):
        m = slots[t]
        if m == i:
            continue
        d0, d1, d2 = x0 - p_b[m, 0], x1 - p_b[m, 1], x2 - p_b[m, 2]
        s = dot3(d0, d1, d2, d0, d1, d2)
        seen = min(seen, s)
        if s > loose:
            continue
        dist = math.sqrt(s)
        if dist < d_col:
            g0, g1, g2 = pair_push(i, m, d0, d1, d2, dist, k_col, d_col, d_min, r0, r1, r2)
            f0 += g0
            f1 += g1
            f2 += g2
    return f0, f1, f2, seen


@jit()
def min_sep_all_pairs(p_b: Array, slots: Index) -> float:
    """``min_{i<m} ‖p_i − p_m‖`` over the real UAVs ``slots`` (m; ``NaN`` for fewer than two).

    The minimum of the squared distances is taken first: ``sqrt`` is monotone and correctly
    rounded, so this equals the minimum of the rounded distances.
    """
    best = np.inf
    for a in range(slots.size):
        i = slots[a]
        for c in range(a + 1, slots.size):
            m = slots[c]
            d0, d1, d2 = p_b[i, 0] - p_b[m, 0], p_b[i, 1] - p_b[m, 1], p_b[i, 2] - p_b[m, 2]
            s = dot3(d0, d1, d2, d0, d1, d2)
            if s < best or s != s:
                best = s
    return np.nan if best == np.inf else math.sqrt(best)


@jit()
def clip_update(
    b_lo: int,
    b_hi: int,
    i_lo: int,
    i_hi: int,
    p: Array,
    v: Array,
    u: Array,
    sc: Array,
    frame: Array,
    p_out: Array,
    v_out: Array,
) -> None:
    """Step 5 of docs/model.md for UAVs ``i_lo … i_hi−1`` of members ``b_lo … b_hi−1``:
    ``w = v + u Δt``, speed clipped to ``[v_min, v_max]`` (``v_min d_f`` where ``w = 0``),
    then ``p + v Δt``."""
    for b in range(b_lo, b_hi):
        dt, vmin, vmax = sc[b, S_DT], sc[b, S_VMIN], sc[b, S_VMAX]
        for i in range(i_lo, i_hi):
            w0 = v[b, i, 0] + u[b, i, 0] * dt
            w1 = v[b, i, 1] + u[b, i, 1] * dt
            w2 = v[b, i, 2] + u[b, i, 2] * dt
            speed = math.sqrt(dot3(w0, w1, w2, w0, w1, w2))
            if speed == 0.0:
                w0, w1, w2 = vmin * frame[b, 0, 0], vmin * frame[b, 0, 1], vmin * frame[b, 0, 2]
            else:
                target = speed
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

"""Scalar building blocks of docs/model.md for the compiled backend, in numpy's rounding order.

Contract: numba-compiled functions on scalars and on single batch members ``b`` of the
batch-first arrays of :mod:`uavform.engine.reference`. They reproduce the reference terms of
:mod:`uavform.model.formation`, :mod:`uavform.model.leader`, :mod:`uavform.model.forces` and
:mod:`uavform.model.geometry` bit for bit, so that a compiled run is the reference run:

- every sum is taken in the order numpy takes it: ``einsum`` over a length-3 axis adds
  ``x0 y0 + x2 y2`` first, then ``x1 y1`` (:func:`dot3`); ``linalg.norm`` and ``sum`` add in
  index order (:func:`sq3`); the sums over obstacles and over other UAVs run in index order;
- no product is fused into an FMA (numba does not contract without ``fastmath``);
- numba's ``exp`` (the C library's) and numpy's SIMD ``exp`` differ in the last bit for a few
  per cent of arguments: the compiled whole-run loop takes the C library's (a run then equals
  the reference to rounding, not bit for bit); :func:`uavform.engine.numba.step.sample` leaves
  the leader speed to numpy between its two compiled phases and is bit for bit.

The rounding orders were measured on numpy 2.4; another numpy may differ in the last bit.
The gains of one member at one sample, its ``d_r`` and its leader's state come packed in a
:class:`Local`. Nothing is compiled at import; ``cache=True`` keeps the machine code on disk.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple, TypeVar, cast

import numba
import numpy as np
from numpy.typing import NDArray

from uavform.model.forces import MAX_REPULSION

__all__ = [
    "Local",
    "collisions_all_pairs",
    "dot3",
    "jit",
    "lead_velocity",
    "min_sep_all_pairs",
    "nearer",
    "obstacle_push",
    "pair_push",
    "repulsion",
    "slot_velocity",
    "sq3",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]
Vec = tuple[float, float, float]

_F = TypeVar("_F", bound=Callable[..., Any])


def jit(
    *, parallel: bool = False, inline: bool = False, counted: bool = True
) -> Callable[[_F], _F]:
    """``numba.njit`` with disk caching and numpy's error model (``1/0 = inf``, no raise).

    Compiles lazily on the first call; typed as the identity so mypy keeps the signature.
    ``inline`` inlines the function into its callers in numba's IR, which spares the
    per-call cost of passing many arrays in hot loops.

    ``counted=False`` compiles without numba's reference counting (its runtime, NRT): the
    function then allocates nothing and only indexes arrays its caller owns, and no array it
    takes out of a record or passes on costs a call. Every hot kernel is compiled so: a
    counted kernel made hundreds of calls per member and sample to ``NRT_incref`` and
    ``NRT_decref``, each spilling the live floating-point registers (about half a small
    member's time). A counted function — one that allocates, such as a grid build or scratch
    — is called from an uncounted one as any other, and frees what it made before it returns.
    """
    options: dict[str, Any] = {
        "cache": True,
        "parallel": parallel,
        "error_model": "numpy",
        "inline": "always" if inline else "never",
        "_nrt": counted,  # numba's own option, not in its stubs
    }
    return cast(Callable[[_F], _F], numba.njit(**options))


class Local(NamedTuple):
    """One member's constants at one sample, passed by value into the per-UAV terms."""

    kp: float  # 1/s²
    kv: float  # 1/s
    k_obs: float  # m³/s²
    d_obs: float  # m
    d_min: float  # m
    k_col: float  # m³/s²
    d_col: float  # m
    r0: float  # d_r, the lateral unit vector (left)
    r1: float
    r2: float
    l0: float  # p_l(k), m
    l1: float
    l2: float
    w0: float  # v_l(k), m/s
    w1: float
    w2: float
    om: float  # ω, rad/s: the slots turn about d_u with the frame (0: they move with v_l)


@jit(inline=True)
def dot3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """``einsum('…i,…i->…')`` over a length-3 axis, in numpy's order ``(a0b0 + a2b2) + a1b1``."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@jit(inline=True)
def sq3(x0: float, x1: float, x2: float) -> float:
    """``add.reduce(x * x)`` over a length-3 axis (what ``linalg.norm`` sums), in index order."""
    return (x0 * x0 + x1 * x1) + x2 * x2


@jit(inline=True)
def slot_velocity(w0: float, w1: float, om: float, o0: float, o1: float) -> tuple[float, float]:
    """The horizontal components (m/s) of a slot's rigid-body velocity ``v_l + ω × o`` for
    ``v_l = (w0, w1, ·)`` m/s, ``ω = om d_u`` rad/s and the slot's world offset ``o = (o0, o1,
    ·)`` m, as :func:`uavform.model.routes.slot_velocity` forms them (its vertical component is
    ``v_l``'s)."""
    return w0 + -om * o1, w1 + om * o0


@jit(inline=True)
def lead_velocity(w0: float, w1: float, om: float, o0: float, o1: float) -> tuple[float, float]:
    """The horizontal components (m/s) of the velocity a follower tracks (eq. 8's ``v_l``):
    ``v_l`` where its slot moves with the leader (``om = 0``), else ``v_l`` plus the slot's own
    motion, ``v_l + ((v_l + ω × o) − v_l)``, as the paper controller adds it (arguments as for
    :func:`slot_velocity`)."""
    if om == 0.0:
        return w0, w1
    s0, s1 = slot_velocity(w0, w1, om, o0, o1)
    return w0 + (s0 - w0), w1 + (s1 - w1)


@jit(inline=True)
def repulsion(gain: float, d: float, reach: float) -> float:
    """``gain (1/d − 1/reach) / d²`` capped at ``MAX_REPULSION`` (``NaN`` stays ``NaN``)."""
    mag = gain * (1.0 / d - 1.0 / reach) / (d * d)
    if mag > MAX_REPULSION:
        mag = MAX_REPULSION
    return mag


@jit(inline=True)
def nearer(clear: float, s: float, rho: float) -> float:
    """``min(clear, sqrt(s) − rho)`` for a finite ``clear`` or ``inf``, skipping the ``sqrt``
    where it cannot win: ``sqrt(s) ≥ clear + rho`` for sure (by a relative margin) means
    ``sqrt(s) − rho ≥ clear`` after rounding too, and so does ``clear + rho ≤ 0``."""
    if clear < np.inf:
        reach = clear + rho
        if reach <= 0.0 or s > reach * reach * (1.0 + 1e-12):
            return clear
    return min(clear, math.sqrt(s) - rho)


@jit(inline=True)
def obstacle_push(
    d0: float,
    d1: float,
    d2: float,
    dist: float,
    rho: float,
    c: Local,
) -> Vec:
    """One obstacle's term (eqs. 9–10, 13, m/s²) for ``p − c = (d0, d1, d2)`` m with
    ``‖p − c‖ = dist`` (einsum order) and radius ``rho`` m; the caller has checked
    ``dist − rho < d_obs``. A UAV at the centre is pushed along ``d_r``."""
    d = dist - rho
    d_reg = d if d > c.d_min else c.d_min
    mag = repulsion(c.k_obs, d_reg, c.d_obs)
    if dist == 0.0:
        return mag * c.r0, mag * c.r1, mag * c.r2
    return mag * (d0 / dist), mag * (d1 / dist), mag * (d2 / dist)


@jit(inline=True)
def pair_push(
    i: int,
    m: int,
    d0: float,
    d1: float,
    d2: float,
    dist: float,
    c: Local,
) -> Vec:
    """UAV ``m``'s term on UAV ``i`` (eqs. 11–12, m/s²) for ``p_i − p_m = (d0, d1, d2)`` m,
    ``‖p_i − p_m‖ = dist < d_col``; coincident UAVs use ``±d_r`` and ``d_min``."""
    if dist == 0.0:
        sgn = 1.0 if i < m else -1.0
        d_eff = c.d_min
        n0, n1, n2 = sgn * c.r0, sgn * c.r1, sgn * c.r2
    else:
        d_eff = dist
        n0, n1, n2 = d0 / dist, d1 / dist, d2 / dist
    mag = repulsion(c.k_col, 1.0 if d_eff == 0.0 else d_eff, c.d_col)
    return mag * n0, mag * n1, mag * n2


@jit(inline=True)
def collisions_all_pairs(
    i: int,
    b: int,
    p: Array,
    slots: Index,
    c: Local,
) -> tuple[float, float, float, float, int]:
    """Inter-UAV term (m/s²) on real UAV ``i`` of member ``b`` from every other real UAV
    ``slots``, in index order, the smallest squared distance (m²) to them and how many are
    closer than ``d_col``; ``p`` ``(B, N, 3)`` m, indexed in place."""
    f0 = f1 = f2 = 0.0
    seen = np.inf
    close = 0
    d_col = c.d_col
    loose = d_col * d_col * (1.0 + 1e-12)  # beyond this, sqrt(s) >= d_col for sure
    x0, x1, x2 = p[b, i, 0], p[b, i, 1], p[b, i, 2]
    for t in range(slots.size):
        m = slots[t]
        if m == i:
            continue
        d0, d1, d2 = x0 - p[b, m, 0], x1 - p[b, m, 1], x2 - p[b, m, 2]
        s = dot3(d0, d1, d2, d0, d1, d2)
        seen = min(seen, s)
        if s > loose:
            continue
        dist = math.sqrt(s)
        if dist < d_col:
            g0, g1, g2 = pair_push(i, m, d0, d1, d2, dist, c)
            f0 += g0
            f1 += g1
            f2 += g2
            close += 1
    return f0, f1, f2, seen, close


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

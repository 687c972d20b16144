"""The obstacle index of the compiled backend: a bounding-volume tree over obstacles'
bounding spheres.

Contract: numba-compiled functions. The trees are built once per ``BatchParams``
(:func:`obstacle_tree`, one median-split tree over the boxes of the given spheres per
member); each sphere must hold its obstacle at every sample the tree serves — the caller
gives a moving obstacle the sphere that holds its whole sweep (see
:func:`uavform.engine.numba.records.prepared`). :func:`tree_obstacles` returns a UAV's
obstacle term — every obstacle with a part at ``d < d_obs``, its nearest part measured with
the reference's formulas (:mod:`uavform.engine.numba.obstacles`) and summed in index order —
and its exact clearance (the least part distance) by branch and bound: a box is never farther
than the obstacles inside it, so a node farther than ``max(d_obs, best so far)`` (plus a
margin of 1e-9, relative) holds neither an active obstacle nor a better clearance. The query
is inlined into its caller and reassigns no array in a loop (numba would pay reference counts
there).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from uavform.engine.numba.obstacles import Obstacles, obstacle_nearest, part_push
from uavform.engine.numba.terms import Local, jit

__all__ = ["LEAF_SIZE", "STACK", "Tree", "empty_tree", "obstacle_tree", "tree_obstacles"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.int64]
Vec = tuple[float, float, float]


class Tree(NamedTuple):
    """Every member's obstacle tree; member ``b`` owns nodes ``node_off[b] …`` (its root
    first). A query needs scratch stacks of :data:`STACK` entries (depth + 2 of a median
    split suffices)."""

    node_off: Index  # (B+1,)
    lo: Array  # (K, 3) m, node boxes
    hi: Array  # (K, 3) m
    child: Index  # (K,) left child (the right one follows it), −1 for a leaf
    start: Index  # (K,) a leaf's first entry in ``items``
    counts: Index  # (K,) and its number of obstacles
    items: Index  # (I,) obstacle indices


def empty_tree() -> Tree:
    """The tree argument of a batch in which no member searches a tree (never queried)."""
    one = np.zeros(1, dtype=np.int64)
    return Tree(np.zeros(2, dtype=np.int64), np.zeros((1, 3)), np.zeros((1, 3)), one, one, one,
                one)  # fmt: skip


TREE_MARGIN = 1e-9
#: Obstacles per leaf.
LEAF_SIZE = 4
#: Scratch stack length of a tree query: a median-split tree over 2**120 obstacles fits.
STACK = 128


@jit()
def _sort_prefix(a: Index, n: int) -> None:
    """Sort ``a[:n]`` in place (insertion sort for the usual handful, else numpy's)."""
    if n > 32:
        a[:n] = np.sort(a[:n])
        return
    for k in range(1, n):
        x = a[k]
        t = k - 1
        while t >= 0 and a[t] > x:
            a[t + 1] = a[t]
            t -= 1
        a[t + 1] = x


@jit()
def obstacle_tree(centers: Array, radii: Array, mask: Mask) -> Tree:
    """Bounding-volume trees over the real obstacles of every member (see :data:`Tree`).

    ``centers`` ``(B, M, 3)`` m, ``radii`` ``(B, M)`` m, ``mask`` ``(B, M)``.
    """
    n_b, m_slots = radii.shape
    node_off = np.zeros(n_b + 1, dtype=np.int64)
    item_off = np.zeros(n_b + 1, dtype=np.int64)
    for b in range(n_b):
        m = 0
        for j in range(m_slots):
            if mask[b, j]:
                m += 1
        node_off[b + 1] = node_off[b] + (2 * m - 1 if m > 0 else 0)
        item_off[b + 1] = item_off[b] + m
    n_nodes = node_off[n_b]
    lo = np.zeros((n_nodes, 3))
    hi = np.zeros((n_nodes, 3))
    child = np.full(n_nodes, -1, dtype=np.int64)
    start = np.zeros(n_nodes, dtype=np.int64)
    count = np.zeros(n_nodes, dtype=np.int64)
    items = np.empty(item_off[n_b], dtype=np.int64)
    for b in range(n_b):
        base, first = node_off[b], item_off[b]
        m = item_off[b + 1] - first
        if m == 0:
            continue
        k = first
        for j in range(m_slots):
            if mask[b, j]:
                items[k] = j
                k += 1
        stack = np.empty((2 * m, 3), dtype=np.int64)  # (node, first item, end item)
        stack[0, 0], stack[0, 1], stack[0, 2] = base, first, first + m
        sp, free = 1, base + 1
        while sp > 0:
            sp -= 1
            node, s, e = stack[sp, 0], stack[sp, 1], stack[sp, 2]
            start[node], count[node] = s, e - s
            cmin = np.full(3, np.inf)
            cmax = np.full(3, -np.inf)
            lo[node, :] = np.inf
            hi[node, :] = -np.inf
            for q in range(s, e):
                j = items[q]
                rho = radii[b, j]
                for a in range(3):
                    c = centers[b, j, a]
                    lo[node, a] = min(lo[node, a], c - rho)
                    hi[node, a] = max(hi[node, a], c + rho)
                    cmin[a] = min(cmin[a], c)
                    cmax[a] = max(cmax[a], c)
            if e - s <= LEAF_SIZE:
                continue
            axis = int(np.argmax(cmax - cmin))
            sub = items[s:e].copy()
            order = np.argsort(centers[b, sub, axis], kind="mergesort")
            items[s:e] = sub[order]
            mid = (s + e) // 2
            child[node] = free
            stack[sp, 0], stack[sp, 1], stack[sp, 2] = free, s, mid
            stack[sp + 1, 0], stack[sp + 1, 1], stack[sp + 1, 2] = free + 1, mid, e
            sp += 2
            free += 2
    return Tree(node_off, lo, hi, child, start, count, items)


@jit()
def _box_distance2(x0: float, x1: float, x2: float, lo: Array, hi: Array, node: int) -> float:
    """Squared distance (m²) from ``x`` to a node's box (0 inside)."""
    g0: float = max(lo[node, 0] - x0, 0.0, x0 - hi[node, 0])
    g1: float = max(lo[node, 1] - x1, 0.0, x1 - hi[node, 1])
    g2: float = max(lo[node, 2] - x2, 0.0, x2 - hi[node, 2])
    return g0 * g0 + g1 * g1 + g2 * g2


@jit()
def _tree_gather(
    x0: float,
    x1: float,
    x2: float,
    b: int,
    tree: Tree,
    ob: Obstacles,
    rho_max: float,
    c: Local,
    buf: Index,
    stack: Index,
    bound: Array,
) -> tuple[int, float]:
    """The obstacles with a part closer than ``d_obs`` into ``buf`` while it has room, each
    as ``j S + k`` (``k`` its nearest part, ``S`` the part slots); returns their count and
    the clearance (m). ``stack``, ``bound`` are scratch of at least the tree's depth + 2."""
    d_obs = c.d_obs
    node_off, lo, hi, child = tree.node_off, tree.lo, tree.hi, tree.child
    start, count, items = tree.start, tree.counts, tree.items
    pt = ob.part
    parts = pt.shape[2]
    margin = TREE_MARGIN * (1.0 + d_obs + 2.0 * (abs(x0) + abs(x1) + abs(x2) + rho_max))
    stack[0], bound[0] = node_off[b], 0.0
    sp = 1
    clear = np.inf
    cnt = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        reach = max(clear, d_obs) * (1.0 + TREE_MARGIN) + margin
        if bound[sp] > reach * reach:  # squared box distance
            continue
        left = child[node]
        if left < 0:
            for q in range(start[node], start[node] + count[node]):
                j = items[q]
                best, k, clear, _, _, _ = obstacle_nearest(x0, x1, x2, b, j, pt, c, clear)
                if best < d_obs:
                    if cnt < buf.size:
                        buf[cnt] = j * parts + k
                    cnt += 1
            continue
        bl = _box_distance2(x0, x1, x2, lo, hi, left)
        br = _box_distance2(x0, x1, x2, lo, hi, left + 1)
        near, far, bn, bf = (left, left + 1, bl, br) if bl <= br else (left + 1, left, br, bl)
        stack[sp], bound[sp] = far, bf
        stack[sp + 1], bound[sp + 1] = near, bn
        sp += 2
    return cnt, clear


@jit()
def _tree_sum(
    x0: float, x1: float, x2: float, b: int, ob: Obstacles, buf: Index, cnt: int, c: Local
) -> Vec:
    """The obstacle term from the ``cnt`` gathered obstacles, summed in index order."""
    _sort_prefix(buf, cnt)
    pt = ob.part
    parts = pt.shape[2]
    f0 = f1 = f2 = 0.0
    for t in range(cnt):
        j, k = buf[t] // parts, buf[t] % parts
        g0, g1, g2 = part_push(x0, x1, x2, b, j, k, pt, c)
        f0 += g0
        f1 += g1
        f2 += g2
    return f0, f1, f2


@jit()
def tree_obstacles(
    x0: float,
    x1: float,
    x2: float,
    b: int,
    tree: Tree,
    ob: Obstacles,
    rho_max: float,
    c: Local,
    buf: Index,
    stack: Index,
    bound: Array,
) -> tuple[float, float, float, float]:
    """Obstacle term (m/s²) and clearance (m) of a UAV at finite ``x`` from member ``b``'s tree
    (which must hold at least one obstacle); ``ob`` the batch's obstacles at this sample,
    indexed in place, ``rho_max`` m the largest radius of a bounding sphere the tree holds;
    gains and ``d_r`` in ``c``. ``buf``, ``stack``, ``bound`` are scratch.

    The search visits every node whose box lies within ``max(d_obs, best clearance so far)``
    (plus a margin), nearer child first: all obstacles with a part within ``d_obs`` and the
    part of least clearance are met; the active ones are summed in index order.
    """
    cnt, clear = _tree_gather(x0, x1, x2, b, tree, ob, rho_max, c, buf, stack, bound)
    if cnt > buf.size:
        big = np.empty(cnt, dtype=np.int64)
        cnt, clear = _tree_gather(x0, x1, x2, b, tree, ob, rho_max, c, big, stack, bound)
        f0, f1, f2 = _tree_sum(x0, x1, x2, b, ob, big, cnt, c)
    else:
        f0, f1, f2 = _tree_sum(x0, x1, x2, b, ob, buf, cnt, c)
    return f0, f1, f2, clear

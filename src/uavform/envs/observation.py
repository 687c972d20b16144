"""What each UAV observes in the learning environments: features in the leader frame.

Contract: :func:`observe` turns the batched episodes' current sample into one feature vector
per UAV, ``(B, N, F)`` float32, every entry in ``[-1, 1]`` (docs/learning.md, "Observation").
In the leader frame ``(d_f, d_r, d_u)`` of the sample (forward, left, up), for UAV ``i``:

======================  ====  =========================================================
feature                 size  value
======================  ====  =========================================================
slot error              3     ``(p_i − p_l − o_i) / reach``
velocity error          3     ``(v_i − v_i^d) / v_max`` (``v_i^d`` the slot's velocity)
each nearest obstacle   4     signed distance ``/ reach``, outward unit normal (3)
each nearest neighbour  4     relative position ``(p_m − p_i) / reach`` (3), distance
                              ``/ reach``
restricted space        1     χ (1: single file, 0: V-shape)
======================  ====  =========================================================

Every entry is clipped to ``[-1, 1]``. Obstacles and neighbours are sorted nearest first (the
lower index on a tie); a missing one (fewer in the world, padding) reads distance 1 and zeros.
A UAV that does not fly (a padding slot, a failed UAV) reads all zeros; a failed UAV that holds
its course is still there, and the others see it as a neighbour. The rows are filled by
the compiled :func:`uavform.envs.kernels.features`, which also sums the close pairs' overlap
for the reward's separation term.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.envs import kernels
from uavform.envs.episodes import Episodes

__all__ = ["Features", "observe"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Features:
    """What a UAV sees: its ``obstacles`` nearest obstacles and ``neighbours`` nearest
    UAVs, distances scaled by ``reach`` m (and clipped there)."""

    obstacles: int = 2
    neighbours: int = 2
    reach: float = 50.0

    def __post_init__(self) -> None:
        if self.obstacles < 0 or self.neighbours < 0:
            raise ValueError(
                f"`obstacles` and `neighbours` must be >= 0 (got {self.obstacles}, "
                f"{self.neighbours})"
            )
        if not np.isfinite(self.reach) or self.reach <= 0:
            raise ValueError(f"`reach` must be a positive number of metres (got {self.reach})")

    @property
    def size(self) -> int:
        """``F``, the features per UAV."""
        return 6 + 4 * self.obstacles + 4 * self.neighbours + 1


def _f64(a: Array) -> Array:
    return np.ascontiguousarray(a, dtype=np.float64)


def observe(
    ep: Episodes, feats: Features, command: Array, scales: tuple[float, float],
    run: Callable[..., None] = kernels.fill,
) -> tuple[NDArray[np.float32], Array]:  # fmt: skip
    """Every UAV's features at the episodes' current sample, ``(B, N, F)`` float32 in
    ``[-1, 1]`` (see the module docstring), and each member's sums for the reward
    ``(B, len(SUMS))`` (:data:`uavform.envs.kernels.SUMS`) with ``command`` m/s² ``(B, N, 3)``
    the command flown into the sample and ``scales`` the clearance margin m and the action
    scale m/s²; ``run``: :func:`uavform.envs.kernels.fill` or a kernel of its arguments
    (:func:`~uavform.envs.feature_threads.filler`).

    A built-in world's obstacle features are computed in the compiled kernel from its parts
    (:meth:`Episodes.parts`); a world of one's own answers through its ``surface`` query."""
    s, P = ep.sample, ep.params
    B, N = ep.p.shape[:2]
    frame = ep.frame()
    rows = np.stack(frame, axis=1)  # (B, 3, 3): rows d_f, d_r, d_u
    slot = _NO_SLOT if s.slot_velocity is None else _f64(s.slot_velocity)
    world = ep.world
    parts = ep.parts() if feats.obstacles > 0 else None
    if parts is not None:
        dist, normal = _empty(B, N)
        part, mask, placed = parts
        given = kernels.Parts(part, mask, _f64(ep.k * P.dt), placed)
        M = part.shape[1]
    elif feats.obstacles > 0 and world.slots > 0:
        dist, normal = world.surface(ep.p, ep.k * P.dt, frame[0])
        dist = _f64(np.where(world.mask[:, None, :], dist, np.inf))
        normal = _f64(normal)
        given, M = _NO_PARTS, dist.shape[2]
    else:
        (dist, normal), given, M = _empty(B, N), _NO_PARTS, 0
    out = np.empty((B, N, feats.size), dtype=np.float32)
    sums = np.empty((B, len(kernels.SUMS)))
    state = (_f64(ep.p), _f64(ep.v), _f64(ep.p_l), _f64(s.offset), slot,
             _f64(s.leader_velocity), _f64(command))  # fmt: skip
    counts = (feats.obstacles, feats.neighbours)
    run(
        state, _f64(rows), (dist, normal, _f64(s.clearance)), given,
        (np.ascontiguousarray(ep.active), np.ascontiguousarray(ep.present),
         np.ascontiguousarray(s.mode)),
        (_f64(P.v_max), _f64(P.d_col), float(feats.reach), *scales),
        counts, out, sums, _room(N, M, counts),
    )  # fmt: skip
    return out, sums


#: The slots' velocities when each is the leader's (``Sample.slot_velocity`` is ``None``).
_NO_SLOT = np.zeros((0, 0, 3))
_NO_PARTS = kernels.no_parts()


def _empty(B: int, N: int) -> tuple[Array, Array]:
    """No obstacle distances and normals for ``B`` members of ``N`` UAVs."""
    return np.zeros((B, N, 0)), np.zeros((B, N, 0, 3))


@functools.lru_cache(maxsize=8)
def _room(N: int, M: int, counts: tuple[int, int]) -> kernels.Scratch:
    """The kernel's scratch (one per size: kernels only write it while they run, and
    threaded ones make their own)."""
    return kernels.scratch(N, M, counts)

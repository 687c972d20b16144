"""The obstacles of a batch of scenarios as padded arrays of parts.

Contract: :class:`ObstacleParams` holds, for ``B`` members, ``M`` obstacle slots of up to
``S`` parts each (docs/model.md, "Obstacle shapes"): a sphere, cylinder or box is one part, a
wall one part per segment. Padding obstacles and padding parts are masked. Positions are at
``t = 0``; every part of an obstacle moves at the obstacle's ``velocity``. Nothing here
computes distances.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from uavform.config.obstacles import SHAPES, SPHERE, Obstacle

__all__ = ["ObstacleParams"]

Array = NDArray[np.float64]
_T = TypeVar("_T", bound=np.generic)


@dataclass(frozen=True)
class ObstacleParams:
    """Obstacle parts of ``B`` members: ``kind`` ``(B, M, S)`` int (``0`` sphere, ``1``
    prism, ``-1`` padding); ``center`` m ``(B, M, S, 3)`` at ``t = 0``; ``radius`` m
    ``(B, M, S)`` (a sphere's ρ, a prism's rounding ``r``); ``half`` ``(a, w, h)`` m
    ``(B, M, S, 3)``; ``axis`` ``(cos ψ, sin ψ)`` ``(B, M, S, 2)``; ``velocity`` m/s
    ``(B, M, 3)``; ``shape`` ``(B, M)`` int, the index in :data:`SHAPES` (``-1`` padding)."""

    kind: NDArray[np.int64]
    center: Array
    radius: Array
    half: Array
    axis: Array
    velocity: Array
    shape: NDArray[np.int64]

    @classmethod
    def from_lists(cls, members: Sequence[Sequence[Obstacle]]) -> ObstacleParams:
        """Pad each member's obstacles (one list per member) into the arrays."""
        b = len(members)
        m = max((len(obs) for obs in members), default=0)
        parts = [[o.parts() for o in obs] for obs in members]
        s = max((len(p) for member in parts for p in member), default=1)
        out = cls.padding(b, m, s)
        kind, center, radius, half, axis = out.kind, out.center, out.radius, out.half, out.axis
        velocity, shape = out.velocity, out.shape
        for i, obs in enumerate(members):
            for j, ob in enumerate(obs):
                velocity[i, j] = ob.velocity
                shape[i, j] = SHAPES.index(ob.shape)
                for k, part in enumerate(parts[i][j]):
                    kind[i, j, k] = part.kind
                    center[i, j, k], radius[i, j, k] = part.center, part.radius
                    half[i, j, k], axis[i, j, k] = part.half, part.axis
        return out

    @classmethod
    def padding(cls, b: int, m: int, s: int) -> ObstacleParams:
        """``b`` members of ``m`` obstacle slots of ``s`` parts, every one padding (kind and
        shape ``-1``, zeros, the axis ``(1, 0)``), to be filled in."""
        axis = np.zeros((b, m, s, 2))
        axis[..., 0] = 1.0
        return cls(np.full((b, m, s), -1, dtype=np.int64), np.zeros((b, m, s, 3)),
                   np.zeros((b, m, s)), np.zeros((b, m, s, 3)), axis, np.zeros((b, m, 3)),
                   np.full((b, m), -1, dtype=np.int64))  # fmt: skip

    @classmethod
    def stack(
        cls, rows: Sequence[ObstacleParams], size: tuple[int, int] = (0, 1)
    ) -> ObstacleParams:
        """The members of ``rows`` (each a batch of its own) as one batch, padded to the
        largest obstacle and part counts — or to ``size`` ``(M, S)``, whichever is more —
        exactly as :meth:`from_lists` pads."""
        if not rows:
            raise ValueError("`rows` must not be empty")
        b = sum(r.kind.shape[0] for r in rows)
        m = max(size[0], *(r.kind.shape[1] for r in rows))
        s = max(size[1], *(r.kind.shape[2] for r in rows))
        out = cls.padding(b, m, s)
        i = 0
        for r in rows:
            n, rm, rs = r.kind.shape
            at = slice(i, i + n)
            out.kind[at, :rm, :rs], out.center[at, :rm, :rs] = r.kind, r.center
            out.radius[at, :rm, :rs], out.half[at, :rm, :rs] = r.radius, r.half
            out.axis[at, :rm, :rs], out.velocity[at, :rm] = r.axis, r.velocity
            out.shape[at, :rm] = r.shape
            i += n
        return out

    @classmethod
    def spheres(cls, centers: Array, radii: Array, mask: NDArray[np.bool_]) -> ObstacleParams:
        """Spheres at rest from centres m ``(B, M, 3)``, radii m ``(B, M)`` and ``mask``
        ``(B, M)`` (one part each)."""
        b, m = radii.shape
        kind = np.where(mask, SPHERE, -1)[..., None].astype(np.int64)
        half = np.zeros((b, m, 1, 3))
        half[..., 0, 2] = radii
        axis = np.zeros((b, m, 1, 2))
        axis[..., 0] = 1.0
        shape = np.where(mask, SHAPES.index("sphere"), -1).astype(np.int64)
        return cls(kind, centers[:, :, None, :].copy(), radii[..., None].copy(), half, axis,
                   np.zeros((b, m, 3)), shape)  # fmt: skip

    def repeat(self, count: int) -> ObstacleParams:
        """A batch of ``count`` copies of member 0 (read-only broadcasts, no copy)."""

        def rows(a: NDArray[_T]) -> NDArray[_T]:
            return np.broadcast_to(a[:1], (count, *a.shape[1:]))

        return ObstacleParams(
            rows(self.kind), rows(self.center), rows(self.radius), rows(self.half),
            rows(self.axis), rows(self.velocity), rows(self.shape),
        )  # fmt: skip

    @property
    def mask(self) -> NDArray[np.bool_]:
        """``(B, M)``: which obstacle slots are real."""
        return np.asarray(self.shape >= 0)

    @property
    def part_mask(self) -> NDArray[np.bool_]:
        """``(B, M, S)``: which part slots are real."""
        return np.asarray(self.kind >= 0)

    @property
    def static_spheres(self) -> bool:
        """True when every real obstacle is a sphere at rest: the paper's world, which
        :class:`uavform.world.Spheres` computes exactly as it always has."""
        real = self.mask  # a sphere is one part, so its shape says it all
        return bool(
            np.all(self.shape[real] == SHAPES.index("sphere"))
            and np.all(self.velocity[real] == 0.0)
        )

    def centers_at(self, t: Array) -> Array:
        """Part centres at times ``t`` s ``(B,)``: ``c(t) = c(0) + v t`` m ``(B, M, S, 3)``."""
        return self.center + (self.velocity * t[:, None, None])[:, :, None, :]

    def bounds(self) -> tuple[Array, Array]:
        """Bounding spheres of the obstacles at ``t = 0``: centres m ``(B, M, 3)`` and radii m
        ``(B, M)`` (a sphere's own; padding: zeros)."""
        real = self.part_mask
        count = np.maximum(real.sum(axis=2), 1)[..., None]
        mid = np.where(real[..., None], self.center, 0.0).sum(axis=2) / count
        reach = np.linalg.norm(self.center - mid[:, :, None, :], axis=-1) + np.where(
            self.kind == SPHERE,
            self.radius,
            np.hypot(
                np.hypot(self.half[..., 0], self.half[..., 1]) + self.radius, self.half[..., 2]
            ),
        )
        sphere = self.shape == SHAPES.index("sphere")
        mid = np.where(sphere[..., None], self.center[:, :, 0, :], mid)
        radii = np.where(
            sphere, self.radius[:, :, 0], np.where(real, reach, 0.0).max(axis=2, initial=0.0)
        )
        return mid, np.where(self.mask, radii, 0.0)

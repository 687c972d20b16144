"""What each UAV's controller sees: delayed, lossy, noisy views of the others and the leader.

Contract: a :class:`Perception` is created once per batch and called once per sample with the
true state. It keeps a ring buffer of past true states (the delay, ``round(τ/Δt)`` samples),
the last received message of every (observer, source) pair (the loss), and draws the noise.
Sources are the ``N`` UAVs and, at index ``N``, the leader. Each member ``b`` draws from its
own generators, for its own ``n_b`` UAVs only, in a fixed order — own-state noise, then
message noise (``noise`` stream), then one loss draw per message (``link`` stream) — so a
member gets the same numbers alone and inside any batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.disturbance_batch import DisturbanceParams

__all__ = ["Perception", "View"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class View:
    """One sample's perceived state, SI units.

    ``own_position`` m, ``own_velocity`` m/s: ``(B, N, 3)``, each UAV's view of itself;
    ``seen_position`` m, ``seen_velocity`` m/s: ``(B, N, N+1, 3)``, ``[b, i, m]`` what UAV
    ``i`` holds of UAV ``m`` (of the leader at ``m = N``).
    """

    own_position: Array
    own_velocity: Array
    seen_position: Array
    seen_velocity: Array


class Perception:
    """The perception state of a batch (see the module docstring).

    ``D``: the batch's options; ``counts`` ``(B,)`` the members' UAV counts ``n_b``; ``n`` the
    padded UAV count ``N``; ``noise_rngs``, ``link_rngs``: one generator per member.
    """

    def __init__(
        self,
        D: DisturbanceParams,
        counts: NDArray[np.int64],
        n: int,
        noise_rngs: list[np.random.Generator],
        link_rngs: list[np.random.Generator],
    ) -> None:
        b = len(counts)
        self.D, self.counts, self.n = D, counts, n
        self.noise_rngs, self.link_rngs = noise_rngs, link_rngs
        self.length = D.max_delay + 1
        self.buffer = np.zeros((self.length, b, n + 1, 6))  # past true (p, v) of every source
        self.held = np.zeros((b, n, n + 1, 6))  # last received message, observer × source
        scale = np.concatenate((np.repeat(D.sigma_p[:, None], 3, 1),
                                np.repeat(D.sigma_v[:, None], 3, 1)), axis=1)  # fmt: skip
        self.scale = scale  # (B, 6): σ per component of a (position, velocity) message

    def _noise(self) -> tuple[Array, Array]:
        """Standard-normal own-state noise ``(B, N, 6)`` and message noise ``(B, N, N+1, 6)``,
        scaled by σ; zero for members without noise."""
        b, n = len(self.counts), self.n
        own = np.zeros((b, n, 6))
        msg = np.zeros((b, n, n + 1, 6))
        for i in np.flatnonzero(self.D.has_noise):
            c, rng = int(self.counts[i]), self.noise_rngs[i]
            own[i, :c] = rng.standard_normal((c, 6)) * self.scale[i]
            draw = rng.standard_normal((c, c + 1, 6)) * self.scale[i]
            msg[i, :c, :c] = draw[:, :c]
            msg[i, :c, n] = draw[:, c]
        return own, msg

    def _lost(self, k: int) -> NDArray[np.bool_]:
        """Which messages are lost at sample ``k``, ``(B, N, N+1)``; none at ``k = 0``."""
        b, n = len(self.counts), self.n
        lost = np.zeros((b, n, n + 1), dtype=bool)
        for i in np.flatnonzero(self.D.has_link):
            c = int(self.counts[i])
            u = self.link_rngs[i].random((c, c + 1))
            if k > 0:
                lost[i, :c, :c] = u[:, :c] < self.D.loss[i]
                lost[i, :c, n] = u[:, c] < self.D.loss[i]
        return lost

    def observe(self, k: int, p: Array, v: Array, p_l: Array, v_l: Array) -> View:
        """Push the true state of sample ``k`` and return what the controllers see.

        ``p`` m, ``v`` m/s: ``(B, N, 3)``; ``p_l`` m, ``v_l`` m/s: ``(B, 3)``.
        """
        b = len(self.counts)
        state = np.concatenate(
            (np.concatenate((p, p_l[:, None]), axis=1), np.concatenate((v, v_l[:, None]), axis=1)),
            axis=2,
        )  # (B, N+1, 6)
        self.buffer[k % self.length] = state
        slot = np.maximum(k - self.D.delay_steps, 0) % self.length
        delayed = self.buffer[slot, np.arange(b)]  # (B, N+1, 6)
        own_noise, msg_noise = self._noise()
        lost = self._lost(k)
        message = delayed[:, None, :, :] + msg_noise
        self.held = np.where(lost[..., None], self.held, message)
        own = state[:, : self.n] + own_noise
        return View(
            own_position=own[..., :3],
            own_velocity=own[..., 3:],
            seen_position=self.held[..., :3],
            seen_velocity=self.held[..., 3:],
        )

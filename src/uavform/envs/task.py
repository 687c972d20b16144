"""The formation task over a batch of episodes: actions in, observations and rewards out.

Contract: a :class:`FormationTask` runs ``B`` members of one :class:`~uavform.envs.config.EnvConfig`
(each with its own random stream for the scenario draws). :meth:`~FormationTask.reset` starts
every member (each from its own seed); :meth:`~FormationTask.step` applies one action per
member ``(B, N, 3)`` in ``[-1, 1]`` and returns what Gymnasium's ``step`` returns, batched:
observations ``(B, N, F)``, rewards, terminations and truncations ``(B,)`` and a dict of
per-member infos. ``restart`` names the members to start over instead of stepping (their
action is ignored; they return their first observation, reward 0, neither flag), which is
Gymnasium's next-step autoreset. Both the single and the vector environment are this class,
so a vector environment of ``B`` members gives what ``B`` single ones give.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray

from uavform.config.scenario import Scenario
from uavform.envs.config import EnvConfig
from uavform.envs.episodes import Episodes, episodes_for
from uavform.envs.observation import observe
from uavform.envs.reward import TERMS, Outcome, failed, reward_terms

__all__ = ["FormationTask", "Step"]

Array = NDArray[np.float64]
Index = NDArray[np.int64]
Mask = NDArray[np.bool_]

#: ``(observations, rewards, terminated, truncated, infos)``, batched.
Step = tuple[NDArray[np.float32], Array, Mask, Mask, dict[str, Any]]


class FormationTask:
    """``num`` members of the task ``config`` (see the module docstring)."""

    def __init__(self, config: EnvConfig, num: int) -> None:
        if num < 1:
            raise ValueError(f"`num_envs` must be >= 1 (got {num})")
        self.config, self.num = config, num
        self.rngs = [seeding.np_random()[0] for _ in range(num)]
        self.parts = config.copy_parts()
        self.episodes: Episodes | None = None

    def _scenario(self, b: int) -> Scenario:
        """Member ``b``'s next scenario: a draw from its stream, or the configured one."""
        draws, n = self.config.draws, self.config.count
        if draws is None:
            return self.config.scenario
        sc = draws.draw(self.rngs[b])
        if sc.formation.count != n:
            raise ValueError(
                f"every episode must fly {n} UAVs, the spaces' size (a draw of "
                f"{draws.path} has {sc.formation.count})"
            )
        return sc

    def _floor(self) -> Array:
        """The separation below which an episode fails, m ``(B,)``."""
        floor = self.config.separation_floor
        ep = self._ep
        return ep.params.d_col / 4.0 if floor is None else np.full(self.num, floor)

    @property
    def _ep(self) -> Episodes:
        if self.episodes is None:
            raise RuntimeError("call reset() before step()")
        return self.episodes

    def reset(self, seeds: list[int | None]) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Every member from sample 0, member ``b``'s stream seeded with ``seeds[b]``
        (``None``: it goes on); returns the observations and infos."""
        for b, seed in enumerate(seeds):
            if seed is not None:
                self.rngs[b] = seeding.np_random(seed)[0]
        scenarios = [self._scenario(b) for b in range(self.num)]
        ep = self.episodes
        if ep is None:
            self.episodes = ep = episodes_for(scenarios, self.parts, self.config.backend)
        else:
            everyone = np.arange(self.num, dtype=np.int64)
            ep.restart(everyone, None if self.config.draws is None else scenarios)
        obs, sums = observe(ep, self.config.features, np.zeros_like(ep.p), self._scales)
        self.outcome = Outcome.start(sums[:, 8] > 0, ep.sample.min_separation)
        self._mark(sums)
        return obs, self._infos(np.zeros(self.num, dtype=bool))

    @property
    def _scales(self) -> tuple[float, float]:
        """The clearance margin m and the action scale m/s²."""
        return self.config.clearance_margin, self.config.action_scale

    def _mark(self, sums: Array) -> None:
        """Keep the formation centre (from the sample's ``sums``) and the course tangent
        where the next step starts."""
        self._centre = sums[:, 4:7].copy()
        self._tangent = self._ep.frame()[0]

    def command(self, action: NDArray[Any]) -> Array:
        """The command m/s² ``(B, N, 3)`` of ``action`` ``(B, N, 3)`` (clipped to
        ``[-1, 1]``; 0 for a UAV that does not fly)."""
        ep, cfg = self._ep, self.config
        a = np.asarray(action, dtype=np.float64)
        if a.shape != ep.p.shape:
            raise ValueError(
                f"the action must have shape {ep.p.shape[1:]} per member (got {a.shape})"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError("the action must be finite")
        u = cfg.action_scale * np.clip(a, -1.0, 1.0)
        if cfg.action_mode == "residual":
            u = ep.sample.command + u
        return np.where(ep.active[..., None], u, 0.0)

    def step(self, action: NDArray[Any], restart: Index | None = None) -> Step:
        """One step of every member, the members ``restart`` started over instead (see the
        module docstring)."""
        ep, cfg = self._ep, self.config
        u = self.command(action)
        rows = np.zeros(0, dtype=np.int64) if restart is None else np.asarray(restart, np.int64)
        new = None
        if cfg.draws is not None and rows.size:
            new = [self._scenario(int(b)) for b in rows]
        ep.step(u, rows, new)
        s, P = ep.sample, ep.params
        obs, sums = observe(ep, cfg.features, u, self._scales)
        contact = sums[:, 8] > 0
        terminated = failed(contact, s.min_separation, self._floor())
        collapse = terminated & ~contact
        truncated = (ep.k >= P.steps_each) & ~terminated
        terms = reward_terms(P, sums, (self._centre, self._tangent), terminated)
        reward = cfg.weights.total(terms)
        stepped = np.setdiff1d(np.arange(self.num), rows)
        out = self.outcome
        out.see(stepped, contact, s.min_separation)
        out.ret[stepped] += reward[stepped]
        out.length[stepped] += 1
        if rows.size:
            out.reset(rows, contact, s.min_separation)
            reward[rows] = 0.0
            terminated[rows] = truncated[rows] = False
            for name in TERMS:
                terms[name][rows] = 0.0
        self._mark(sums)
        infos = self._infos(terminated | truncated, terms, terminated, (contact, collapse))
        return obs, reward, terminated, truncated, infos

    def _infos(
        self,
        ended: Mask,
        terms: dict[str, Array] | None = None,
        terminated: Mask | None = None,
        why: tuple[Mask, Mask] | None = None,
    ) -> dict[str, Any]:
        """The per-member infos (docs/learning.md, "Infos"): the sample index, the reward
        terms and, for members whose episode ended, its ``outcome``."""
        ep = self._ep
        infos: dict[str, Any] = {"k": ep.k.copy()}
        if terms is not None:
            infos["terms"] = {name: terms[name].copy() for name in TERMS}
        if why is not None:
            infos["contact"], infos["collapse"] = why[0].copy(), why[1].copy()
        if ended.any():
            assert terminated is not None
            out = self.outcome
            infos["outcome"] = {
                "success": out.success(ep.params.d_col, terminated),
                "contact": out.contact.copy(),
                "min_separation": out.min_separation.copy(),
                "return": out.ret.copy(),
                "length": out.length.copy(),
            }
            infos["_outcome"] = ended.copy()
        return infos

"""The VMAS side of the benchmark: our ``paper`` workload as a VMAS scenario, timed or flown.

Runs in an interpreter where ``vmas`` and ``torch`` import (a venv of its own: see
benchmarks/README.md, "VMAS side by side"); it imports nothing of uavform. The parent
(``benchmarks/_vmas_compare.py``) writes the workload's numbers as JSON (``--spec``), taken from
the loaded scenario, and reads one JSON line back::

    python _vmas.py time --spec spec.json --threads 1 --sizes 1,64,1024 --samples 200 --repeats 3
    python _vmas.py fly  --spec spec.json --steps 3200 --dtype float64 --out positions.npy

The scenario (:class:`FormationScenario`, written for this benchmark) is the paper's model in
two dimensions (docs/model.md, "Every sample, in this order"), and the learning environment's
observation, reward and ending (docs/learning.md) on top of it:

- 5 agents, point masses of mass 1 (``Holonomic`` dynamics: the force is the acceleration),
  VMAS's semi-implicit Euler with one substep and ``dt`` of the scenario: ``v += f dt``, the
  speed clamped to ``max_speed = v_max``, ``p += v dt`` — step 5 of the model. VMAS has no
  minimum speed: where ``‖v + u dt‖ < v_min``, :meth:`~FormationScenario.process_action`
  adds the force that brings the new velocity onto ``v_min`` along the same direction (never
  active on ``paper``: its slowest UAV flies 16.6 m/s). World drag, linear and angular friction
  are 0, gravity 0, no world bounds; agents and landmarks do not collide (``collide=False``),
  so VMAS adds no contact force: the law below is the only force.
- The obstacles are VMAS landmarks (spheres of the scenario's radii, not movable), read back
  from the world at every step.
- The virtual leader, its frame (``heading``), the restricted-space flag (eqs. 4–5), the offset
  smoothing (eqs. 6–7) and the leader speed (eqs. 1–3) are the scenario's own tensors, updated
  in ``post_step`` for the sample just reached; the command (eqs. 8–13: tracking, obstacle APF
  repulsion, inter-UAV repulsion) is computed for all agents at once in ``process_action`` of
  the first agent, plus the action as a residual (``u_range`` 1, ``u_multiplier`` = the
  environment's action scale, as ``action_mode="residual"``).
- Observation per agent (17 features, the 2-D version of our 23): slot error and velocity
  error in the leader frame, the 2 nearest obstacles (distance, normal) and the 2 nearest UAVs
  (relative position, distance), the flag; all scaled and clipped to [-1, 1] as ours. Reward
  (shared by the agents): progress, tracking, separation, clearance, effort and failure
  terms with our default weights. ``done``: contact or a separation below the floor (VMAS adds
  the truncation at ``max_steps``). Computed once per step for all agents, then sliced.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
import vmas
from vmas.simulator.core import Agent, Landmark, Sphere, World
from vmas.simulator.scenario import BaseScenario

Tensor = torch.Tensor


def _clip(x: Tensor) -> Tensor:
    return x.clamp(-1.0, 1.0)


class FormationScenario(BaseScenario):
    """The paper's formation flight in 2-D (see the module docstring); ``make_env`` passes
    ``spec`` (the workload's numbers) and ``dtype`` (``"float32"``, VMAS's own, or
    ``"float64"``) through to :meth:`make_world`."""

    def make_world(self, batch_dim: int, device: torch.device, **kwargs: Any) -> World:
        spec = kwargs["spec"]
        self.spec = spec
        self.dtype = getattr(torch, kwargs.get("dtype", "float32"))
        self.n = int(spec["count"])

        def t(x: Any) -> Tensor:
            return torch.tensor(x, dtype=self.dtype, device=device)

        world = World(batch_dim, device, dt=spec["dt"], substeps=1, drag=0.0,
                      linear_friction=0.0, angular_friction=0.0)  # fmt: skip
        for i in range(self.n):
            world.add_agent(
                Agent(name=f"uav_{i}", shape=Sphere(radius=0.5), movable=True,
                      rotatable=False, collide=False, mass=1.0, max_speed=spec["v_max"],
                      u_range=1.0, u_multiplier=spec["action_scale"])
            )  # fmt: skip
        for j, (_, _, r) in enumerate(spec["obstacles"]):
            world.add_landmark(
                Landmark(name=f"obstacle_{j}", shape=Sphere(radius=r), movable=False,
                         collide=False)
            )  # fmt: skip
        self.d_f = t(spec["heading"])
        self.d_r = torch.stack([-self.d_f[1], self.d_f[0]])  # d_u × d_f: left
        self.frame = torch.stack([self.d_f, self.d_r])  # rows: forward, left
        self.start = t(spec["start"])
        self.o_v, self.o_l = t(spec["v_shape"]), t(spec["single_file"])  # (N, 2) leader frame
        self.centres0 = t([[x, y] for x, y, _ in spec["obstacles"]])
        self.radius = t([r for _, _, r in spec["obstacles"]])
        i = torch.arange(self.n, device=device)
        self.eye = i[:, None] == i[None, :]
        self.lower = i[:, None] < i[None, :]  # i < m: a coincident pair pushes i along +d_r
        B = batch_dim
        self.p_l = torch.zeros(B, 2, dtype=self.dtype, device=device)
        self.offset = torch.zeros(B, self.n, 2, dtype=self.dtype, device=device)
        self.mode = torch.zeros(B, dtype=torch.bool, device=device)
        self.ret = torch.zeros(B, dtype=self.dtype, device=device)
        self.length = torch.zeros(B, dtype=torch.long, device=device)
        self.min_sep = torch.full((B,), float("inf"), dtype=self.dtype, device=device)
        self._measured = self._counting = False
        self._geom: dict[str, Tensor] | None = None
        return world

    # -- state ---------------------------------------------------------------------------
    def _geometry(self) -> dict[str, Tensor]:
        """The positions and velocities ``(B, N, 2)``, the obstacles' centres ``(B, M, 2)``,
        every UAV's offsets to them (``ox``, ``oy``), distances to their centres and surfaces
        ``(B, N, M)``, and the UAV pairs' offsets ``p_i − p_m`` (``px``, ``py``) and distances
        ``(B, N, N)`` (``+inf`` for ``i = m``), once per sample: the command and the
        observation share them."""
        g = self._geom
        if g is not None:
            return g
        a = self.world.agents
        p = torch.stack([x.state.pos for x in a], 1)
        c = torch.stack([lm.state.pos for lm in self.world.landmarks], 1)
        x, y = p[..., 0], p[..., 1]
        ox, oy = x[..., None] - c[:, None, :, 0], y[..., None] - c[:, None, :, 1]
        dist = (ox * ox + oy * oy).sqrt()
        px, py = x[..., None] - x[:, None, :], y[..., None] - y[:, None, :]
        gap = (px * px + py * py).sqrt().masked_fill(self.eye, float("inf"))
        g = {"p": p, "v": torch.stack([x.state.vel for x in a], 1), "c": c, "ox": ox, "oy": oy,
             "dist": dist, "d": dist - self.radius, "px": px, "py": py, "gap": gap}  # fmt: skip
        self._geom = g
        return g

    def reset_world_at(self, env_index: int | None = None) -> None:
        s, B = self.spec, self.world.batch_dim
        rows = slice(None) if env_index is None else env_index
        for j, lm in enumerate(self.world.landmarks):
            lm.set_pos(self.centres0[j], batch_index=env_index)
        o_world = self.o_v[:, :1] * self.d_f + self.o_v[:, 1:] * self.d_r  # (N, 2)
        v0 = s["v_ref"] * self.d_f
        for i, agent in enumerate(self.world.agents):
            p0 = self.start + o_world[i]
            if env_index is None:  # whole tensors, so that they have the scenario's dtype
                agent.set_pos(p0.expand(B, 2).clone(), batch_index=None)
                agent.set_vel(v0.expand(B, 2).clone(), batch_index=None)
            else:
                agent.set_pos(p0, batch_index=env_index)
                agent.set_vel(v0, batch_index=env_index)
        self._geom = None
        self.p_l[rows] = self.start
        self.offset[rows] = self.o_v  # O(-1) = O_V
        self.ret[rows], self.length[rows] = 0.0, 0
        self.min_sep[rows] = float("inf")
        if env_index is None:
            self.command = torch.zeros(B, self.n, 2, dtype=self.dtype, device=self.world.device)
        else:
            self.command[rows] = 0.0
        self._reference(None if env_index is None else env_index)
        self.before = self._geometry()["p"]
        self._measured, self._counting = False, False

    def _reference(self, rows: int | None) -> None:
        """Steps 1–3 of the model at the sample just reached: the flag, O(k), v_l(k)."""
        s, g = self.spec, self._geometry()
        r = g["c"] - self.p_l[:, None, :]  # (B, M, 2)
        fwd, left = r @ self.d_f, r @ self.d_r
        valid = (fwd > 0) & (fwd <= s["det_range"]) & (left.abs() - self.radius <= s["det_lateral"])
        mode = (valid & (left > 0)).any(1) & (valid & (left < 0)).any(1)
        lam = s["smoothing"]
        offset = (1.0 - lam) * self.offset + lam * torch.where(mode[:, None, None], self.o_l,
                                                               self.o_v)  # fmt: skip
        if rows is None:
            self.mode, self.offset = mode, offset
        else:
            self.mode[rows], self.offset[rows] = mode[rows], offset[rows]
        self.o_world = self.offset @ self.frame  # (B, N, 2): o_f d_f + o_l d_r
        e = g["p"].mean(1) - self.p_l - self.o_world.mean(1)
        e_c = (e * e).sum(-1).sqrt()
        speed = s["v_ref"] * torch.exp(-s["lambda_s"] * (e_c - s["e_th"]).clamp(min=0.0)
                                       / s["e_scale"])  # fmt: skip
        self.v_l = speed[:, None] * self.d_f  # (B, 2)

    # -- action: the paper's command ------------------------------------------------------
    def process_action(self, agent: Agent) -> None:
        agents = self.world.agents
        i = 0 if agent is agents[0] else agents.index(agent)
        if i == 0:
            self.force = self._forces()
        agent.action.u = self.force[:, i]

    def _normals(self, g: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """The outward unit normals from the obstacles ``(B, N, M)`` each (``d_r`` at a
        centre)."""
        dist = g["dist"]
        if bool((dist == 0).any()):
            at = dist == 0
            one = torch.where(at, 1.0, dist)
            return (torch.where(at, self.d_r[0], g["ox"] / one),
                    torch.where(at, self.d_r[1], g["oy"] / one))  # fmt: skip
        return g["ox"] / dist, g["oy"] / dist

    def _forces(self) -> Tensor:
        """Step 4 for every agent (tracking + obstacle and inter-UAV repulsion) plus the
        residual action, then the force VMAS integrates (with the v_min lift)."""
        s, g = self.spec, self._geometry()
        p, v = g["p"], g["v"]
        track = s["kp"] * (self.p_l[:, None] + self.o_world - p) + s["kv"] * (self.v_l[:, None] - v)
        d = g["d"]
        d_reg = d.clamp(min=s["d_min"])
        mag = s["k_obs"] * (1.0 / d_reg - 1.0 / s["d_obs"]) / (d_reg * d_reg) * (d < s["d_obs"])
        nx, ny = self._normals(g)
        f_obs = torch.stack([(mag * nx).sum(-1), (mag * ny).sum(-1)], -1)
        gap, px, py = g["gap"], g["px"], g["py"]
        if bool((gap == 0).any()):  # coincident UAVs: i < m along +d_r, d_im = d_min
            at = gap == 0
            side = torch.where(self.lower, 1.0, -1.0).to(self.dtype)
            px = torch.where(at, side * self.d_r[0], px)
            py = torch.where(at, side * self.d_r[1], py)
            gap, unit = torch.where(at, s["d_min"], gap), torch.where(at, 1.0, gap)
        else:
            unit = gap
        mag = s["k_col"] * (1.0 / gap - 1.0 / s["d_col"]) / (gap * gap) * (gap < s["d_col"])
        c = mag / unit
        f_col = torch.stack([(c * px).sum(-1), (c * py).sum(-1)], -1)
        residual = torch.stack([a.action.u for a in self.world.agents], 1).to(self.dtype)
        u = track + f_obs + f_col + residual
        self.command = u
        dt = self.world.dt
        w = v + u * dt
        speed = (w * w).sum(-1, keepdim=True).sqrt()
        slow = speed < s["v_min"]
        if not bool(slow.any()):
            return u
        lifted = torch.where(speed == 0, s["v_min"] * self.d_f,
                             w * s["v_min"] / torch.where(speed == 0, 1.0, speed))  # fmt: skip
        return torch.where(slow, (lifted - v) / dt, u)

    def post_step(self) -> None:
        self._geom = None  # the world moved
        self.p_l = self.p_l + self.v_l * self.world.dt  # the leader moves with v_l(k)
        self._reference(None)  # sample k + 1
        self._measured, self._counting = False, True

    # -- observation, reward, done ---------------------------------------------------------
    def _measure(self) -> None:
        """Every agent's features and the member's reward terms at the sample reached."""
        if self._measured:
            return
        s, g = self.spec, self._geometry()
        reach, F = s["reach"], self.frame.T
        p, v, d, gap = g["p"], g["v"], g["d"], g["gap"]
        B, N = p.shape[:2]
        err = p - self.p_l[:, None] - self.o_world
        cols = [err @ F / reach, (v - self.v_l[:, None]) @ F / s["v_max"]]
        nx, ny = self._normals(g)
        k_o = min(s["n_obstacles"], d.shape[-1])
        d_near, j = torch.topk(d, k_o, dim=-1, largest=False)
        n_near = torch.stack([nx.gather(2, j), ny.gather(2, j)], -1) @ F  # (B, N, k, 2)
        k_n = min(s["n_neighbours"], N - 1)
        g_near, m = torch.topk(gap, k_n, dim=-1, largest=False)
        r_near = torch.stack([-g["px"].gather(2, m), -g["py"].gather(2, m)], -1) @ F  # p_m − p_i
        cols += [torch.cat([d_near[..., None] / reach, n_near], -1).flatten(2),
                 torch.cat([r_near / reach, g_near[..., None] / reach], -1).flatten(2),
                 self.mode[:, None, None].expand(B, N, 1).to(self.dtype)]  # fmt: skip
        self.features = _clip(torch.cat(cols, -1)).to(torch.float32)  # (B, N, 17)
        clearance = d.amin(-1)
        overlap = (1.0 - gap / s["d_col"]).clamp(min=0.0).sum((1, 2)) / 2
        tracking = ((err * err).sum(-1).sqrt() / reach).clamp(max=1.0).sum(1)
        near = (1.0 - clearance / s["clearance_margin"]).clamp(0.0, 2.0).sum(1)
        u = self.command
        effort = (u * u).sum(-1).sqrt().sum(1) / s["action_scale"]
        contact = (clearance <= 0).any(1)
        min_sep = gap.flatten(1).amin(1)
        terminated = contact | (min_sep < s["separation_floor"])
        progress = ((p - self.before) @ self.d_f).mean(1) / (s["v_ref"] * self.world.dt)
        terms = {"progress": progress, "tracking": -tracking / N, "separation": -overlap / N,
                 "clearance": -near / N, "effort": -effort / N,
                 "failure": -terminated.to(self.dtype)}  # fmt: skip
        wt = s["weights"]
        self.reward_value = sum(wt[k] * x for k, x in terms.items())
        self.terms, self.contact, self.terminated = terms, contact, terminated
        if self._counting:  # a step, not a reset: the episode's return and length
            self.ret = self.ret + self.reward_value
            self.length = self.length + 1
        self.min_sep = torch.minimum(self.min_sep, min_sep)
        self.before = p
        self._measured = True

    def observation(self, agent: Agent) -> Tensor:
        self._measure()
        return self.features[:, self.world.agents.index(agent)]

    def reward(self, agent: Agent) -> Tensor:
        self._measure()
        return self.reward_value

    def done(self) -> Tensor:
        self._measure()
        return self.terminated

    def info(self, agent: Agent) -> dict[str, Tensor]:
        """The member's terms once (on the first agent), as our infos hold them once per
        member; nothing for the others (VMAS clones every agent's dict)."""
        if agent is not self.world.agents[0]:
            return {}
        self._measure()
        return {**self.terms, "contact": self.contact}


# -- the runs ------------------------------------------------------------------------------------
def make(spec: dict[str, Any], num_envs: int, dtype: str = "float32") -> Any:
    return vmas.make_env(FormationScenario(), num_envs=num_envs, device="cpu",
                         continuous_actions=True, max_steps=int(spec["steps"]),
                         terminated_truncated=True, spec=spec, dtype=dtype)  # fmt: skip


def _best(go: Callable[[], None], repeats: int, budget: float = 20.0) -> float:
    """The best wall time of up to ``repeats`` calls of ``go`` (fewer once ``budget`` s is
    spent: a loaded machine can make one take half a minute)."""
    best, spent = float("inf"), 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        go()
        t = time.perf_counter() - t0
        best, spent = min(best, t), spent + t
        if spent > budget:
            break
    return best


def time_steps(spec: dict[str, Any], sizes: list[int], samples: int, repeats: int) -> list[dict]:
    """Env-steps/s of ``env.step`` at each size: ``reset`` + ``samples - 1`` steps of zero
    actions, best of ``repeats``, after a warm-up — as ``benchmarks/_envs.py`` times ours.
    :func:`main` runs it under ``torch.inference_mode()`` (no autograd bookkeeping, as a
    rollout would run; 10–15 % faster here than without)."""
    out = []
    n = int(spec["count"])
    for size in sizes:
        env = make(spec, size)
        zero = [torch.zeros(size, 2) for _ in range(n)]
        env.reset()
        for _ in range(3):
            env.step(zero)

        def episode(env: Any = env, zero: list[Tensor] = zero) -> None:
            env.reset()
            for _ in range(samples - 1):
                env.step(zero)

        t = _best(episode, repeats)
        reset = _best(env.reset, 5)
        out.append({"size": size, "rate": size * (samples - 1) / t, "seconds": t,
                    "reset_s": reset, "steps": samples - 1,
                    "load1": os.getloadavg()[0]})  # fmt: skip
    return out


def fly(spec: dict[str, Any], steps: int, dtype: str, path: str) -> dict[str, Any]:
    """One member from the start, ``steps`` steps of zero actions; positions ``(steps + 1, N,
    2)`` to ``path`` (``.npy``, float64)."""
    env = make(spec, 1, dtype)
    sc = env.scenario
    n = int(spec["count"])
    zero = [torch.zeros(1, 2) for _ in range(n)]

    def where() -> np.ndarray:
        return torch.stack([a.state.pos[0] for a in env.world.agents]).double().numpy().copy()

    env.reset()
    track = [where()]
    single = int(sc.mode[0])
    ended = None
    for k in range(steps):
        _, _, term, _, _ = env.step(zero)
        track.append(where())
        single += int(sc.mode[0])
        if ended is None and bool(term[0]):
            ended = k + 1
    np.save(path, np.array(track))
    dt = str(env.world.agents[0].state.pos.dtype)
    return {"steps": steps, "dtype": dt, "single_file_samples": single, "terminated_at": ended}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("time", "fly"))
    ap.add_argument("--spec", required=True, help="the workload, JSON (from _vmas_compare.py)")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--sizes", default="1,64,1024")
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=3200)
    ap.add_argument("--dtype", default="float32", choices=("float32", "float64"))
    ap.add_argument("--out", help="fly: where the positions go (.npy)")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    with open(a.spec) as f:
        spec = json.load(f)
    head = {"torch": torch.__version__, "vmas": vmas.__version__, "threads": a.threads,
            "torch_threads": torch.get_num_threads(), "cuda_build": torch.version.cuda,
            "python": sys.version.split()[0]}  # fmt: skip
    if a.mode == "time":
        sizes = [int(x) for x in a.sizes.split(",")]
        with torch.inference_mode():
            head["rates"] = time_steps(spec, sizes, a.samples, a.repeats)
    else:
        head.update(fly(spec, a.steps, a.dtype, a.out))
    print(json.dumps(head))
    return 0


if __name__ == "__main__":
    sys.exit(main())

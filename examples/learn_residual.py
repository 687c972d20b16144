"""Learn a residual on top of the paper's controller with the cross-entropy method.

The policy is linear in a feature map of each UAV's observation and shared by every UAV:
``a_i = clip(W φ(x_i) + c, -1, 1)``, scaled by ``action_scale`` (60 m/s² here) and added to
the paper controller's command. ``φ(x)`` is the observation itself (23 features: slot and
velocity error, the two nearest poles, the two nearest UAVs, the restricted-space flag;
docs/learning.md) and, for each of the two nearest UAVs, its unit direction weighted by how
close it is, ``max(0, 1 − d / r) · (p_m − p_i) / d`` for ``r`` = 15 m and 30 m: a linear policy
cannot make "only when close" out of the raw distances, and this is the one nonlinearity it
is given. The cross-entropy method keeps a Gaussian over ``(W, c)``; each generation draws
``--population`` policies, flies each on the same ``--episodes`` random forests
(``examples/learn-forest.toml``), every member in one vector environment, scores each by its
success rate (mean return breaks ties) and refits the Gaussian to the best ``--elite``.

Then the paper's controller (residual 0) and the learned policy fly the same ``--test``
held-out forests; the success rates (no contact, every separation above d_col) are printed
with their 95 % Wilson intervals and written to ``--out`` as JSON::

    python examples/learn_residual.py                      # about a minute on 2 cores
    python examples/learn_residual.py --generations 2 --population 4 --elite 2 --episodes 4 --test 8

Needs only numpy and the ``learn`` extra (``pip install 'uavform[learn]'``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from uavform.envs import FormationVectorEnv
from uavform.sweep.criteria import wilson

SWEEP = Path(__file__).with_name("learn-forest.toml")
#: The reward's weights here: separation counts ten times its default, since success asks
#: for every separation above d_col (docs/learning.md, "Reward").
WEIGHTS = {"separation": 20.0}
#: m/s² per unit of action: the paper's own command reaches far more than this near a pole.
ACTION_SCALE = 60.0
#: The observation's distance scale (the environment's default ``reach``), m.
REACH = 50.0
#: Where the nearest UAVs' closeness-weighted directions start, m.
RANGES = (15.0, 30.0)


def feature_map(obs: np.ndarray) -> np.ndarray:
    """``φ(x)`` ``(B, N, 23 + 12)`` of observations ``(B, N, 23)``: the observation, then
    for each of the two nearest UAVs and each range of :data:`RANGES` its unit direction
    weighted by ``max(0, 1 − d / r)`` (zero for a missing neighbour)."""
    extra = []
    for j in range(2):
        rel = obs[..., 14 + 4 * j : 17 + 4 * j] * REACH
        d = obs[..., 17 + 4 * j] * REACH
        unit = rel / np.maximum(d, 1e-9)[..., None]
        for r in RANGES:
            extra.append(np.clip(1.0 - d / r, 0.0, None)[..., None] * unit)
    return np.concatenate([obs, *extra], axis=-1)


def act(theta: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Actions ``(B, N, 3)`` of the policies ``theta`` ``(B, 3, D + 1)`` (one per member) on
    observations ``(B, N, F)`` (``D`` the size of :func:`feature_map`)."""
    w, c = theta[..., :-1], theta[..., -1]
    phi = feature_map(obs)
    return np.clip(np.einsum("bkf,bnf->bnk", w, phi) + c[:, None, :], -1.0, 1.0)


def evaluate(vec: FormationVectorEnv, theta: np.ndarray, seeds: list[int]) -> dict[str, np.ndarray]:
    """Each member's first episode under its policy ``theta[b]``, member ``b`` on the forest
    of ``seeds[b]``: its return, whether it succeeded, and each reward term's mean over the
    episode's steps, ``(B,)`` each."""
    B = vec.num_envs
    obs, _ = vec.reset(seed=seeds)
    ret, success = np.zeros(B), np.zeros(B, dtype=bool)
    sums: dict[str, np.ndarray] = {}
    steps = np.zeros(B)
    open_ = np.ones(B, dtype=bool)
    while open_.any():
        obs, reward, term, trunc, infos = vec.step(act(theta, obs).astype(np.float32))
        ret += np.where(open_, reward, 0.0)
        steps += open_
        for name, value in infos["terms"].items():
            sums[name] = sums.get(name, np.zeros(B)) + np.where(open_, value, 0.0)
        ended = open_ & (term | trunc)
        if ended.any():
            success[ended] = infos["outcome"]["success"][ended]
            open_ &= ~ended
    terms = {name: total / np.maximum(steps, 1) for name, total in sums.items()}
    return {"return": ret, "success": success, **terms}


def train(args: argparse.Namespace, vec: FormationVectorEnv, size: int) -> np.ndarray:
    """The cross-entropy method over ``(W, c)``; returns the final mean."""
    rng = np.random.default_rng(args.seed)
    mean, std = np.zeros(size), np.full(size, args.init_std)
    P, E = args.population, args.episodes
    for gen in range(args.generations):
        t0 = time.perf_counter()
        pop = mean + std * rng.standard_normal((P, size))
        pop[0] = mean  # the current mean is always judged too
        theta = np.repeat(pop, E, axis=0).reshape(P * E, 3, -1)
        seeds = [args.seed * 1_000_000 + gen * 1000 + e for _ in range(P) for e in range(E)]
        out = evaluate(vec, theta, seeds)
        rate = out["success"].reshape(P, E).mean(axis=1)
        ret = out["return"].reshape(P, E).mean(axis=1)
        score = rate + 1e-6 * ret  # the success rate first; the return breaks ties
        elite = pop[np.argsort(score)[-args.elite :]]
        mean = elite.mean(axis=0)
        std = elite.std(axis=0) + args.noise
        print(
            f"generation {gen + 1:2d}/{args.generations}: best success {rate.max():.2f}, "
            f"the mean policy's {rate[0]:.2f} (return {ret[0]:7.1f}), "
            f"{time.perf_counter() - t0:5.1f} s",
            flush=True,
        )
    return mean


def test(args: argparse.Namespace, size: int, theta: np.ndarray) -> dict[str, object]:
    """The paper's controller and the policy ``theta`` on the same held-out forests."""
    n = args.test
    vec = FormationVectorEnv(2 * n, sweep=SWEEP, weights=WEIGHTS, action_scale=ACTION_SCALE)
    both = np.concatenate([np.zeros((n, size)), np.repeat(theta[None], n, axis=0)])
    seeds = [10**9 + i for i in range(n)] * 2
    out = evaluate(vec, both.reshape(2 * n, 3, -1), seeds)
    result: dict[str, object] = {}
    for name, rows in (("paper", slice(0, n)), ("learned", slice(n, 2 * n))):
        k = int(out["success"][rows].sum())
        lo, hi = wilson(k, n)
        terms = {t: float(out[t][rows].mean()) for t in ("progress", "tracking", "separation",
                                                          "clearance", "effort")}  # fmt: skip
        result[name] = {"successes": k, "episodes": n, "rate": k / n, "wilson95": [lo, hi],
                        "mean_return": float(out["return"][rows].mean()),
                        "mean_terms_per_step": terms}  # fmt: skip
        print(f"{name:8s}: success {k}/{n} = {k / n:.3f}  95 % Wilson [{lo:.3f}, {hi:.3f}]  "
              f"mean return {out['return'][rows].mean():7.1f}; per step: "
              + ", ".join(f"{t} {v:+.3f}" for t, v in terms.items()))  # fmt: skip
    both_ok = out["success"][:n] & out["success"][n:]
    paper, learned = out["success"][:n], out["success"][n:]
    result["paired"] = {"both": int(both_ok.sum()), "only_paper": int((paper & ~learned).sum()),
                        "only_learned": int((~paper & learned).sum())}  # fmt: skip
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=12)
    parser.add_argument("--population", type=int, default=24)
    parser.add_argument("--elite", type=int, default=6)
    parser.add_argument("--episodes", type=int, default=16, help="forests per policy")
    parser.add_argument("--test", type=int, default=200, help="held-out forests")
    parser.add_argument("--init-std", type=float, default=0.3)
    parser.add_argument("--noise", type=float, default=0.02, help="added to the std each fit")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/learn_residual.json"))
    args = parser.parse_args()
    if not 1 <= args.elite <= args.population:
        parser.error("--elite must be between 1 and --population")
    t0 = time.perf_counter()
    vec = FormationVectorEnv(
        args.population * args.episodes, sweep=SWEEP, weights=WEIGHTS, action_scale=ACTION_SCALE
    )
    f = vec.single_observation_space.shape[1]
    size = 3 * (feature_map(np.zeros((1, 1, f))).shape[-1] + 1)
    theta = train(args, vec, size)
    result = test(args, size, theta)
    result.update(policy=theta.tolist(), seconds=time.perf_counter() - t0, args=vars(args))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    print(f"wrote {args.out} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()

"""The learning environment's speed beside the engine's own, at 1, 64 and 1,024 members.

For each size ``B``: the vector environment (``FormationVectorEnv``, zero residual, so the
paper's controller flies) stepped ``samples`` times after a warm-up, in environment steps
(one member, one sample) and agent steps (one UAV, one sample) per second; then, in the same
run, the engine on the same ``B`` members — the whole-run compiled loop (``simulate_batch``,
metrics only) and the stepper one sample a call (``make_stepper``, no measures) — in agent
steps per second. The ratio says what the environment's observations, rewards and Python
layer cost.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

import uavform

#: The vector sizes measured.
SIZES = (1, 64, 1024)


@dataclass(frozen=True)
class EnvRate:
    """One measurement: ``rate`` per second of ``what`` at ``size`` members (``unit``)."""

    what: str
    size: int
    rate: float
    unit: str
    note: str


def _best(go: Callable[[], None], repeats: int) -> float:
    """The best wall time of ``repeats`` calls of ``go``."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        go()
        best = min(best, time.perf_counter() - t0)
    return best


def env_rates(quick: bool) -> Iterator[EnvRate]:
    """Time the vector environment and the engine at every size of :data:`SIZES`."""
    from uavform.envs import FormationVectorEnv

    samples = 50 if quick else 200
    repeats = 1 if quick else 3
    sc = uavform.load_scenario("paper", {"simulation.duration": samples * 0.01})
    n = sc.formation.count
    for size in SIZES:
        vec = FormationVectorEnv(size, sc)
        zero = np.zeros((size, n, 3), dtype=np.float32)
        vec.reset(seed=0)
        for _ in range(3):  # warm: the kernels, and the serial/threaded choice
            vec.step(zero)

        def episode(vec: FormationVectorEnv = vec, zero: np.ndarray = zero) -> None:
            vec.reset(seed=0)
            for _ in range(samples - 1):
                vec.step(zero)

        t = _best(episode, repeats)
        steps = size * (samples - 1)
        note = f"{steps * n / t:,.0f} agent-steps/s; {t:.3g} s for {samples - 1} steps"
        yield EnvRate("vector env", size, steps / t, "env-steps/s", note)
        members = [sc] * size

        def whole(members: list[uavform.Scenario] = members) -> None:
            uavform.simulate_batch(members, metrics_only=True, backend="numba")

        whole()
        t = _best(whole, repeats)
        agent = size * n * (sc.steps + 1)
        yield EnvRate("engine, whole-run loop", size, agent / t, "agent-steps/s",
                      f"{t:.3g} s for {sc.steps + 1} samples")  # fmt: skip
        stepper = uavform.make_stepper(members, backend="numba", measure=False)

        def stepped(stepper: uavform.Stepper = stepper) -> None:
            stepper.reset()
            for _ in range(samples - 1):
                stepper.step()

        stepped()
        t = _best(stepped, repeats)
        agent = size * n * (samples - 1)
        yield EnvRate("engine, stepper", size, agent / t, "agent-steps/s",
                      f"{t:.3g} s for {samples - 1} steps, no measures")  # fmt: skip

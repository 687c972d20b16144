"""The ``[disturbances]`` of a batch of scenarios as arrays, batch axis first.

Contract: :meth:`DisturbanceParams.from_scenarios` returns ``None`` when no member has a
disturbance (the batch runs the plain model (docs/model.md)); otherwise one array per option, shape
``(B,)`` or
``(B, 3)``, with an option that a member leaves out set to its *off* value (zero noise, no
wind or drag, no delay or loss, no lag, no failure) and flagged in ``has_*`` so that a member
draws random numbers only for what it uses. Nothing here computes physics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.scenario import Scenario

__all__ = ["DisturbanceParams"]

Array = NDArray[np.float64]


def _fail_step(t_f: float, dt: float) -> int:
    """The first sample index ``k`` with ``k Δt ≥ t_f`` (up to rounding of the division)."""
    return max(0, math.ceil(t_f / dt - 1e-9))


@dataclass(frozen=True)
class DisturbanceParams:
    """Per-member disturbance options.

    ``seed`` ``(B,)`` the members' ``simulation.seed``; ``has_noise``, ``has_wind``,
    ``has_link`` ``(B,)`` which random streams a member draws from; noise ``sigma_p`` m,
    ``sigma_v`` m/s; wind ``wind`` ``(B, 3)`` m/s, ``gust`` σ_g m/s, ``gust_time`` T_g s,
    ``drag`` c_d 1/s; link ``delay_steps`` (samples) and ``loss`` (probability); actuator
    ``lag`` τ_a s; failure ``fail_uav`` (−1: none), ``fail_step`` (first failed sample ``k``)
    and ``fail_remove`` (True: ``remove`` mode, False: ``hold``). Shapes ``(B,)`` unless given.
    """

    seed: NDArray[np.int64]
    has_noise: NDArray[np.bool_]
    has_wind: NDArray[np.bool_]
    has_link: NDArray[np.bool_]
    sigma_p: Array
    sigma_v: Array
    wind: Array
    gust: Array
    gust_time: Array
    drag: Array
    delay_steps: NDArray[np.int64]
    loss: Array
    lag: Array
    fail_uav: NDArray[np.int64]
    fail_step: NDArray[np.int64]
    fail_remove: NDArray[np.bool_]

    @property
    def max_delay(self) -> int:
        """The largest delay of the batch, in samples."""
        return int(self.delay_steps.max())

    @classmethod
    def from_scenarios(cls, scenarios: Sequence[Scenario]) -> DisturbanceParams | None:
        """The batched options of ``scenarios``; ``None`` when none has a disturbance."""
        dists = [s.disturbances for s in scenarios]
        if not any(d is not None and d.active for d in dists):
            return None
        b = len(scenarios)
        out = {
            "seed": np.array([s.simulation.seed for s in scenarios], dtype=np.int64),
            "has_noise": np.zeros(b, dtype=bool),
            "has_wind": np.zeros(b, dtype=bool),
            "has_link": np.zeros(b, dtype=bool),
            "sigma_p": np.zeros(b),
            "sigma_v": np.zeros(b),
            "wind": np.zeros((b, 3)),
            "gust": np.zeros(b),
            "gust_time": np.ones(b),
            "drag": np.zeros(b),
            "delay_steps": np.zeros(b, dtype=np.int64),
            "loss": np.zeros(b),
            "lag": np.zeros(b),
            "fail_uav": np.full(b, -1, dtype=np.int64),
            "fail_step": np.zeros(b, dtype=np.int64),
            "fail_remove": np.zeros(b, dtype=bool),
        }
        for i, (sc, d) in enumerate(zip(scenarios, dists, strict=True)):
            if d is None:
                continue
            if d.noise is not None:
                out["has_noise"][i] = True
                out["sigma_p"][i], out["sigma_v"][i] = d.noise.position, d.noise.velocity
            if d.wind is not None:
                out["has_wind"][i] = True
                out["wind"][i] = d.wind.velocity
                out["gust"][i], out["gust_time"][i] = d.wind.gust, d.wind.gust_time
                out["drag"][i] = d.wind.drag
            if d.link is not None:
                out["has_link"][i] = True
                out["delay_steps"][i] = round(d.link.delay / sc.simulation.dt)
                out["loss"][i] = d.link.loss
            if d.actuator is not None:
                out["lag"][i] = d.actuator.lag
            if d.failure is not None:
                out["fail_uav"][i] = d.failure.uav
                out["fail_step"][i] = _fail_step(d.failure.time, sc.simulation.dt)
                out["fail_remove"][i] = d.failure.mode == "remove"
        return cls(**out)

"""The vehicle models' speed on ``paper``: UAV-seconds simulated per wall second.

Each model flies ``paper`` (five UAVs) with ``--set vehicle.model=…``; the multirotor flies a
shorter stretch (it steps RotorPy in Python, UAV by UAV), which the rate allows for.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

import uavform

#: (model, simulated seconds in full runs, in quick runs)
MODELS = (("point-mass", 32.0, 4.0), ("thrust-limited", 32.0, 4.0), ("multirotor", 4.0, 1.0))


@dataclass(frozen=True)
class VehicleRate:
    """One measurement: ``rate`` UAV-seconds per wall second of ``model`` on ``backend``
    (``None`` and ``why`` when it could not run)."""

    model: str
    backend: str
    rate: float | None
    wall: float
    simulated: float
    why: str = ""


def vehicle_rates(backends: list[str], quick: bool) -> Iterator[VehicleRate]:
    """Time ``uavform.simulate`` of ``paper`` for every model on every backend (best of two;
    the first call also warms the compiled cache). The backend reported is the one that ran
    (``Run.provenance``): a model the compiled backend lacks runs on numpy."""
    for model, full, short in MODELS:
        duration = short if quick else full
        try:
            sc = uavform.load_scenario(
                "paper", {"vehicle.model": model, "simulation.duration": duration}
            )
        except uavform.ScenarioError as exc:  # the multirotor without RotorPy
            yield VehicleRate(model, "-", None, 0.0, duration, str(exc).splitlines()[0])
            continue
        for backend in backends:
            run = uavform.simulate(sc, backend=backend, metrics_only=True)  # type: ignore[arg-type]
            best = float("inf")
            for _ in range(1 if model == "multirotor" else 2):
                t0 = time.perf_counter()
                uavform.simulate(sc, backend=backend, metrics_only=True)  # type: ignore[arg-type]
                best = min(best, time.perf_counter() - t0)
            ran = (run.provenance or {}).get("backend", backend)
            uav_seconds = sc.formation.count * duration
            yield VehicleRate(model, f"{ran} (asked {backend})" if ran != backend else ran,
                              uav_seconds / best, best, duration)  # fmt: skip

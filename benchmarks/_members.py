"""The benchmark's batch members, built with the public API only (so that an older tree can
build the very same members; see ``benchmarks/versus.py``)."""

from __future__ import annotations

import numpy as np

import uavform
from uavform import Scenario

#: The sixth obstacle added to paper's five for the batch runs (the paper scenario's layout
#: before calibration placed one there).
SIXTH_OBSTACLE = {"center": [420.0, 10.0, 20.0], "radius": 6.0}


def batch_members(count: int, duration: float) -> list[Scenario]:
    """``count`` paper variants with six obstacles each, centres shifted by U(±3 m) and radii
    scaled by U(0.9, 1.1) (member 0 unchanged; seeded with ``SeedSequence(4).spawn``), each
    flying ``duration`` s."""
    base = uavform.load_scenario("paper", {"simulation.duration": duration}).to_dict()
    base["obstacles"].append(SIXTH_OBSTACLE)
    out = []
    for b, seed in enumerate(np.random.SeedSequence(4).spawn(count)):
        rng = np.random.default_rng(seed)
        data = dict(base)
        data["obstacles"] = [
            {
                "center": [
                    ob["center"][0] + (rng.uniform(-3.0, 3.0) if b else 0.0),
                    ob["center"][1] + (rng.uniform(-3.0, 3.0) if b else 0.0),
                    ob["center"][2],
                ],
                "radius": ob["radius"] * (rng.uniform(0.9, 1.1) if b else 1.0),
            }
            for ob in base["obstacles"]
        ]
        out.append(Scenario.model_validate(data))
    return out

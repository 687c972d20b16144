"""Short scenarios for the learning-environment tests."""

from __future__ import annotations

from uavform import Scenario, load_scenario


def short(name: str = "paper", seconds: float = 3.0, **overrides: object) -> Scenario:
    """Built-in scenario ``name`` cut to ``seconds`` (with any other ``--set`` overrides)."""
    return load_scenario(name, {"simulation.duration": seconds, **overrides})

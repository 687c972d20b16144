"""A controller's name: the one its class sets, else its class's name (not a generic word)."""

from __future__ import annotations

import numpy as np

import uavform
from uavform.controllers import Command, PaperController


class Unnamed(uavform.Controller):
    def command(self, obs, ref):  # type: ignore[no-untyped-def]
        return Command(accel=np.zeros_like(obs.position))


class Named(Unnamed):
    name = "named"


class UnderNamed(Named):
    pass


def test_a_class_without_a_name_is_called_by_its_class_name() -> None:
    assert Unnamed.name == "Unnamed" and Unnamed().name == "Unnamed"
    assert Named.name == "named" and UnderNamed.name == "named"  # inherited from a user's base
    assert PaperController.name == "paper"
    sc = uavform.load_scenario("paper").with_overrides({"simulation.duration": 0.2})
    run = uavform.simulate(sc, controller=Unnamed(), backend="numpy")
    assert run.provenance is not None and run.provenance["controller"] == "Unnamed"

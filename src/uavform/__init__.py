"""uavform: multi-UAV formation flight in constrained spaces.

A virtual-leader formation controller that recognises restricted space, switches smoothly
between a V-shape and a single file, avoids obstacles with a regularised artificial potential
field, keeps UAVs apart and bounds speed (docs/model.md). Importing the package does no work.

The three interfaces that carry your own work — :class:`Controller`, :class:`Vehicle` and
:class:`World` — are documented in ``docs/extending.md``; the paper's system is the reference
implementation of each (:class:`uavform.controllers.PaperController`,
:class:`uavform.vehicles.PointMass`, :class:`uavform.world.Spheres`).
"""

from uavform.compare.variants import VARIANTS, compare_scenario
from uavform.config.batch import BatchParams
from uavform.config.controller_options import ControllerOptions
from uavform.config.scenario import (
    Scenario,
    ScenarioError,
    builtin_scenarios,
    dump_scenario,
    load_scenario,
)
from uavform.controllers.contract import Controller
from uavform.engine.loop import make_stepper, simulate, simulate_batch
from uavform.engine.stepper import Stepper
from uavform.output.folder import write_run_folder
from uavform.results.load import load_run
from uavform.results.run import Run, RunFolderError
from uavform.vehicles.contract import Vehicle
from uavform.world.contract import World

__version__ = "0.1.0"

__all__ = [
    "VARIANTS",
    "BatchParams",
    "Controller",
    "ControllerOptions",
    "Run",
    "RunFolderError",
    "Scenario",
    "ScenarioError",
    "Stepper",
    "Vehicle",
    "World",
    "__version__",
    "builtin_scenarios",
    "compare_scenario",
    "dump_scenario",
    "load_run",
    "load_scenario",
    "make_stepper",
    "simulate",
    "simulate_batch",
    "write_run_folder",
]

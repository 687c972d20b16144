"""uavform: multi-UAV formation flight in constrained spaces.

A virtual-leader formation controller that recognises restricted space, switches smoothly
between a V-shape and a single file, avoids obstacles with a regularised artificial potential
field, keeps UAVs apart and bounds speed (SPEC §1). Importing the package does no work.
"""

from uavform.compare import VARIANTS, compare_scenario
from uavform.controller_options import ControllerOptions
from uavform.engine import simulate, simulate_batch
from uavform.run import Run, RunFolderError, load_run
from uavform.scenario import (
    Scenario,
    ScenarioError,
    builtin_scenarios,
    dump_scenario,
    load_scenario,
)

__version__ = "0.1.0"

__all__ = [
    "VARIANTS",
    "ControllerOptions",
    "Run",
    "RunFolderError",
    "Scenario",
    "ScenarioError",
    "__version__",
    "builtin_scenarios",
    "compare_scenario",
    "dump_scenario",
    "load_run",
    "load_scenario",
    "simulate",
    "simulate_batch",
]

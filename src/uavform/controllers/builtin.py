"""The built-in controller of a batch: the paper's, with the wrappers its scenarios ask for.

Contract: :func:`builtin_controller` reads the ``[controller]`` sections of a batch and
returns :class:`~uavform.controllers.PaperController`, wrapped in
:class:`~uavform.controllers.filters.CbfFilter` when a member turns the safety filter on and
in :class:`~uavform.controllers.filters.CommandLimit` when a member sets ``accel_max`` (the
limit applies last, to the filtered command).
"""

from __future__ import annotations

import numpy as np

from uavform.config.batch import BatchParams
from uavform.controllers.contract import Controller
from uavform.controllers.filters import CbfFilter, CommandLimit
from uavform.controllers.paper import PaperController

__all__ = ["builtin_controller"]


def builtin_controller(params: BatchParams) -> Controller:
    """The controller that a batch's scenarios describe (see the module docstring)."""
    controller: Controller = PaperController()
    V = params.variant
    if V is not None and V.cbf.any():
        controller = CbfFilter(controller)
    if V is not None and np.isfinite(V.accel_max).any():
        controller = CommandLimit(controller)
    return controller

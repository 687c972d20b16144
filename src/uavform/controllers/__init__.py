"""Formation controllers: the :class:`Controller` contract, the paper's controller and the
wrappers that post-process any controller's command.

Write your own by subclassing :class:`Controller` (see ``docs/extending.md``) and pass it to
:func:`uavform.simulate` or name it on the command line with ``--controller FILE.py:NAME``.
"""

from uavform.controllers.contract import (
    Command,
    Controller,
    FormationState,
    Observation,
    Reference,
    Setup,
    active_centre_error,
)
from uavform.controllers.filters import CbfFilter, CommandLimit
from uavform.controllers.loader import ControllerLoadError, ControllerSpec
from uavform.controllers.paper import PaperController


def load_controller(text: str) -> Controller:
    """A new controller from ``FILE.py:NAME``, as ``--controller`` loads it (see
    :class:`~uavform.controllers.loader.ControllerSpec`; a bad one raises
    :class:`ControllerLoadError`)."""
    return ControllerSpec.parse(text).make()


__all__ = [
    "CbfFilter",
    "Command",
    "CommandLimit",
    "Controller",
    "ControllerLoadError",
    "ControllerSpec",
    "FormationState",
    "Observation",
    "PaperController",
    "Reference",
    "Setup",
    "active_centre_error",
    "load_controller",
]

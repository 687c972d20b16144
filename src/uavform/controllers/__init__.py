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
)
from uavform.controllers.filters import CbfFilter, CommandLimit
from uavform.controllers.paper import PaperController

__all__ = [
    "CbfFilter",
    "Command",
    "CommandLimit",
    "Controller",
    "FormationState",
    "Observation",
    "PaperController",
    "Reference",
    "Setup",
]

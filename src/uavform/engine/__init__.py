"""The time loop over a batch of scenarios: the numpy reference and the compiled backend.

:func:`simulate` and :func:`simulate_batch` run whole scenarios; :func:`make_stepper` gives
a :class:`Stepper` that a caller advances one sample at a time.
"""

from uavform.engine.loop import make_stepper, simulate, simulate_batch
from uavform.engine.stepper import Stepper

__all__ = ["Stepper", "make_stepper", "simulate", "simulate_batch"]

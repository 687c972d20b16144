"""Wrappers that post-process any controller's command: a CBF-QP safety filter and a command
limit.

Contract: a wrapper is itself a :class:`~uavform.Controller`. It passes ``reset`` and
``reference`` to the controller it wraps and changes only the command, member by member:

- :class:`CbfFilter`: the command closest to the wrapped one that keeps every obstacle and
  pair barrier (docs/model.md, "CBF-QP safety filter"), for the members whose
  ``[controller] safety_filter = "cbf"`` (the others pass through). Sphere worlds only.
  Reports ``cbf_solved`` and ``cbf_failed`` ``(B,)``: whether the QP was solved, or could not
  be (the wrapped command was then kept), at this sample.
- :class:`CommandLimit`: each ``u_i`` scaled down to ``‖u_i‖ ≤ accel_max``, direction kept
  (``[controller] accel_max`` per member, or one bound for all).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.controllers.cbf import CbfStats, cbf_filter
from uavform.controllers.contract import (
    Command,
    Controller,
    FormationState,
    Observation,
    Reference,
    Setup,
)
from uavform.model.escape import limit_accel
from uavform.world.spheres import Spheres

__all__ = ["CbfFilter", "CommandLimit"]

Array = NDArray[np.float64]


class _Wrapper(Controller):
    """A controller that delegates to ``inner`` and transforms its command."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner

    @property
    def label(self) -> str:
        """``wrapper(inner)``, for reports."""
        return f"{self.name}({getattr(self.inner, 'label', self.inner.name)})"

    def reset(self, setup: Setup) -> None:
        """Reset the wrapped controller too."""
        super().reset(setup)
        self.inner.reset(setup)

    def reference(self, state: FormationState) -> Reference:
        """The wrapped controller's reference."""
        return self.inner.reference(state)


class CbfFilter(_Wrapper):
    """CBF-QP safety filter around ``inner`` (see the module docstring); needs OSQP."""

    name = "cbf"

    stats: CbfStats

    def reset(self, setup: Setup) -> None:
        """Check the world and the filter's options; zero the solver counters."""
        if not isinstance(setup.world, Spheres):
            raise TypeError("CbfFilter: the CBF barriers are written for sphere worlds only")
        if setup.params.variant is None:
            raise ValueError("CbfFilter: the batch has no [controller] options")
        super().reset(setup)
        b = setup.params.batch
        self.stats = CbfStats(np.zeros(b, dtype=np.int64), np.zeros(b, dtype=np.int64))

    def command(self, obs: Observation, ref: Reference) -> Command:
        """The wrapped command, filtered where the member's filter is on."""
        cmd = self.inner.command(obs, ref)
        solved, failed = self.stats.solved.copy(), self.stats.failed.copy()
        u = cbf_filter(self.setup.params, obs.position, obs.velocity, cmd.accel, self.stats)
        diagnostics = dict(cmd.diagnostics)
        diagnostics["cbf_solved"] = self.stats.solved > solved
        diagnostics["cbf_failed"] = self.stats.failed > failed
        return Command(accel=u, diagnostics=diagnostics)


class CommandLimit(_Wrapper):
    """``‖u_i‖ ≤ accel_max`` m/s² around ``inner``: ``accel_max`` for every member, or
    ``None`` to take each member's ``[controller] accel_max`` (unset: no limit)."""

    name = "limit"

    def __init__(self, inner: Controller, accel_max: float | None = None) -> None:
        super().__init__(inner)
        if accel_max is not None and not accel_max > 0.0:
            raise ValueError(f"`accel_max` must be > 0 m/s² (got {accel_max})")
        self.accel_max = accel_max
        self.bound = np.zeros(0)

    def reset(self, setup: Setup) -> None:
        """Take the bound of every member ``(B,)`` m/s² (``inf``: none)."""
        super().reset(setup)
        P = setup.params
        if self.accel_max is not None:
            self.bound = np.full(P.batch, self.accel_max)
        elif P.variant is not None:
            self.bound = P.variant.accel_max
        else:
            self.bound = np.full(P.batch, np.inf)

    def command(self, obs: Observation, ref: Reference) -> Command:
        """The wrapped command, limited."""
        cmd = self.inner.command(obs, ref)
        return Command(accel=limit_accel(cmd.accel, self.bound), diagnostics=cmd.diagnostics)

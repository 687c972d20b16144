"""The time loop of docs/model.md over a batch, one sample at a time.

Contract: a :class:`Stepper` holds the true state of ``B`` members (``p``, ``v``
``(B, N, 3)``, ``p_l`` ``(B, 3)``, SI units) and advances it sample by sample,
``k = 0 … K`` (``K = max K_b``; a member's measures stop at its own ``K_b``). Each
:meth:`~Stepper.step` computes sample ``k`` (reference, observation, command, vehicle step),
feeds the measures, records it when asked, and advances to ``k + 1`` — with the controller's
command, or with one the caller passes (an outside controller or a learning agent in the
loop). :meth:`~Stepper.peek` computes sample ``k`` without advancing, so that a caller can
read the reference and observations before choosing its command.

Two models serve it: the numpy reference (:class:`~uavform.engine.model.ReferenceModel`, any
controller, vehicle, world and disturbance) and, for the built-in controller on the plain
model, the compiled per-sample kernels (:class:`~uavform.engine.compiled.CompiledModel`),
which give the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.scenario import Scenario
from uavform.engine.model import ModelSample, SampleModel
from uavform.engine.recording import Recording, recorded_steps, runs_from_recording
from uavform.engine.state import initial_state
from uavform.results.fault import WORLD_CODE, Fault, first_faults
from uavform.results.run import Run

__all__ = ["Progress", "Stepper"]

Array = NDArray[np.float64]

#: Called as ``progress(done, total)`` every few hundred samples.
Progress = Callable[[int, int], None]


class Stepper:
    """One batch, stepped from outside (see the module docstring).

    ``model``: a reference or compiled model of the batch ``params`` of ``scenarios``;
    ``every``: record every ``every``-th sample and each member's last (``record`` false:
    none); ``measure``: feed the measures of every sample (``Run.metrics()``; false saves
    their cost when only the state matters, as in a learning loop).
    """

    #: Sample ``k`` once :meth:`peek` computed it, until :meth:`step` uses it.
    _pending: ModelSample | None

    def __init__(
        self,
        scenarios: Sequence[Scenario],
        params: BatchParams,
        model: SampleModel,
        *,
        every: int = 1,
        record: bool = True,
        measure: bool = True,
    ) -> None:
        if every < 1:
            raise ValueError(f"`every` must be >= 1 (got {every})")
        self.scenarios, self.params, self.model = tuple(scenarios), params, model
        self.every, self.measure = every, measure
        self._steps = recorded_steps(params, every, record)
        self.slots = {int(k): i for i, k in enumerate(self._steps)}
        self.reset()

    def reset(self) -> None:
        """Back to sample 0: the initial state, the controller's and vehicle's reset, random
        streams from the scenarios' seeds again, and an empty recording."""
        model = self.model
        model.reset(self.scenarios)
        self.recording = Recording.empty(self.params, self._steps, self.every)
        self.recording.disturbance = model.dist
        self.recording.backend = model.backend
        self.recording.controller = model.controller_name
        self.recording.controller_source = model.controller_source
        self.k = 0
        self.p, self.v, self.p_l = initial_state(self.params)
        self._pending = None
        #: The members a fault stopped (:mod:`uavform.results.fault`), and their last state
        self.stopped = np.zeros(self.params.batch, dtype=bool)
        self._held = (self.p, self.v, self.p_l)
        self._last = self._held

    @property
    def steps(self) -> int:
        """``K``, the last sample of the batch."""
        return self.params.steps

    @property
    def done(self) -> bool:
        """True once sample ``K`` has been stepped, or every member still flying has stopped
        at a fault."""
        if self.k > self.params.steps:
            return True
        return bool(self.stopped[self.k <= self.params.steps_each].all())

    @property
    def faults(self) -> dict[int, Fault]:
        """The members stopped by a non-finite number, by member index (see
        :mod:`uavform.results.fault`)."""
        return self.recording.faults

    def peek(self) -> ModelSample:
        """Sample ``k``, computed once (from the state at ``k``) and not yet stepped."""
        if self.done:
            if self.k <= self.params.steps:
                raise RuntimeError(f"every member stopped at a fault: {self.faults}")
            raise RuntimeError(f"the batch ended at sample {self.params.steps}")
        if self._pending is None:
            if self.stopped.any():
                self._hold()
            self._pending = self.model.sample(self.k, self.p, self.v, self.p_l)
        return self._pending

    def _hold(self) -> None:
        """Keep the stopped members at their last finite state, so that nothing non-finite
        reaches the controller or the vehicle again."""
        stopped, (p, v, p_l) = self.stopped, self._held
        self.p = np.where(stopped[:, None, None], p, self.p)
        self.v = np.where(stopped[:, None, None], v, self.v)
        self.p_l = np.where(stopped[:, None], p_l, self.p_l)

    def _guard(self, m: ModelSample) -> None:
        """Stop every member whose sample ``k`` holds a non-finite number where it was
        produced: the state (vehicle, leader), the reference and command (controller), the
        clearance (world). Its measures and recording end at ``k − 1``."""
        P, k, s = self.params, self.k, m.sample
        checks = ((0, self.p), (1, self.v), (2, self.p_l), (3, s.leader_velocity),
                  (4, s.offset), (5, s.command), (WORLD_CODE, s.clearance))  # fmt: skip
        flying = ~self.stopped & (k <= P.steps_each)
        found = first_faults(k, P.dt, checks, P.uav_mask, flying)
        if not found:
            return
        rec = self.recording
        for b, fault in found.items():
            rec.faults[b] = fault
            rec.metrics.stop(b, k - 1)
            if rec.disturbance is not None:
                rec.disturbance.metrics.stop(b, k - 1)
        self.stopped[list(found)] = True
        # the state each stopped member holds from now on: its last finite one
        p, v, p_l = self._held
        last_p, last_v, last_pl = self._last
        new = np.zeros(P.batch, dtype=bool)
        new[list(found)] = True
        self._held = (
            np.where(new[:, None, None], last_p, p),
            np.where(new[:, None, None], last_v, v),
            np.where(new[:, None], last_pl, p_l),
        )

    def step(self, command: Array | None = None) -> ModelSample:
        """Measure and record sample ``k``, then advance to ``k + 1`` (not past ``K``) with
        ``command`` m/s² ``(B, N, 3)``, or the controller's when ``None`` (the command given is
        the one recorded and measured; a failed UAV still gets none). Returns sample ``k``."""
        m = self.peek()
        if command is not None:
            m = self.model.with_command(self.p, self.v, m, command)
        self._guard(m)
        k, rec = self.k, self.recording
        if self.measure:
            rec.metrics.update(k, self.model.measures(self.p, self.v, self.p_l, m))
        i = self.slots.get(k)
        if i is not None:
            self._record(i, m)
        if k < self.params.steps:
            self._last = (self.p, self.v, self.p_l)
            self.p, self.v, self.p_l = self.model.advance(self.p, self.v, self.p_l, m)
        self._pending = None
        self.k = k + 1
        return m

    def _record(self, i: int, m: ModelSample) -> None:
        rec, s = self.recording, m.sample
        rec.position[i], rec.velocity[i] = self.p, self.v
        rec.command[i], rec.offset[i] = s.command, s.offset
        rec.leader_position[i], rec.leader_velocity[i] = self.p_l, s.leader_velocity
        rec.mode[i], rec.centre_error[i] = s.mode, s.centre_error
        if rec.progress is not None:
            rec.progress[i] = s.progress
        if rec.attitude is not None and rec.thrust is not None:
            att = self.model.attitude()
            if att is not None:
                rec.attitude[i], rec.thrust[i] = att.angles, att.thrust
        if m.diagnostics:
            rec.keep_diagnostics(i, m.diagnostics)
        dist = rec.disturbance
        if dist is not None and m.obs is not None:
            assert m.applied is not None and m.wind is not None and m.seen_separation is not None
            dist.record(i, m.obs, m.applied, m.wind, m.seen_separation)

    def runs(self) -> list[Run]:
        """What has been recorded so far, one :class:`~uavform.results.run.Run` per scenario
        (its measures over the samples stepped)."""
        return runs_from_recording(self.recording, self.scenarios)

    def run(self, progress: Progress | None = None) -> Recording:
        """Step to the end; ``progress(done, total)`` every 250 samples and at the end."""
        K = self.params.steps
        # a number that overflows is caught by the guard, where it arises: no warning too
        with np.errstate(over="ignore", invalid="ignore"):
            while not self.done:
                self.step()
                if progress is not None and ((self.k - 1) % 250 == 0 or self.k == K + 1):
                    progress(self.k, K + 1)
        if progress is not None and self.k <= K:  # every member stopped at a fault
            progress(K + 1, K + 1)
        return self.recording

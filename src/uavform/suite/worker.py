"""What a worker does with a batch of suite runs: draw, simulate, judge, and diagnose the
failures.

Contract: :func:`suite_work` is the suite's :data:`~uavform.sweep.engines.Work` — every engine
(this process, local processes, Dask) runs it on the same batches, so results do not depend on
where they ran. A batch's ids are task keys ``family/level/sample`` and its context a
:class:`SuiteContext`: the worker draws each task (:func:`~uavform.suite.plan.draw_task`),
applies the entrant's overrides (a task they refuse is ``n/a``), simulates the batch with the
entrant's controller, judges each run with :func:`~uavform.suite.forensics.assess` and returns
one :class:`~uavform.sweep.store.Outcome` per member with its assessment, scenario TOML and
drawn parameters. :func:`scenario_work` does the same for batches of given scenario TOML
(context: the :class:`~uavform.suite.forensics.Limits`; the worst-case search). The measures
come from every sample whatever is recorded; on the compiled path the batch records every
:data:`RESOLUTION` s only, and the runs that fail are simulated again with every sample, so that
each cause is told from exact samples. A batch that raises is run member by member, so one bad
run is ``failed`` and the others ``done``.
"""

from __future__ import annotations

import time
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from uavform.config.batch import BatchParams
from uavform.config.scenario import Scenario, dump_scenario
from uavform.controllers.loader import ControllerSpec
from uavform.engine.loop import compiled_batch
from uavform.results.run import Run
from uavform.suite.definition import Family
from uavform.suite.forensics import Limits, assess
from uavform.suite.plan import Entrant, draw_task, level_base
from uavform.sweep.engines import Batch, failed_outcome, fly_grouped, one_thread
from uavform.sweep.spec import SweepBase
from uavform.sweep.store import Outcome

__all__ = ["RESOLUTION", "SuiteContext", "scenario_work", "simulate_assessed", "suite_work"]

#: Time between recorded samples on the compiled path, s (``time_to_pass`` of a successful
#: run is known to it).
RESOLUTION = 0.05


@dataclass(frozen=True)
class SuiteContext:
    """What a worker needs beside a batch's task keys: the ``family`` (its levels' sweeps),
    the criteria's ``limits`` and the ``entrant`` (its overrides; its controller travels
    with the batch)."""

    family: Family
    limits: Limits
    entrant: Entrant


def _simulate(
    scenarios: Sequence[Scenario], backend: str, controller: ControllerSpec | None, every: int
) -> list[Run]:
    return fly_grouped(scenarios, controller, backend=backend, record_every=every)


def simulate_assessed(
    scenarios: Sequence[Scenario],
    limits: Limits,
    backend: str = "auto",
    controller: ControllerSpec | None = None,
) -> list[tuple[Run, dict[str, object] | None]]:
    """Simulate ``scenarios`` (one batch) and assess each run: ``(run, assessment as
    JSON)`` each, in order. A failed run's assessment and run come from every sample; a run
    a non-finite number stopped (``run.fault``) is not assessed (``None``)."""
    params = BatchParams.from_scenarios(list(scenarios))
    compiled = compiled_batch(backend, params, controller is not None)
    dt = min(sc.simulation.dt for sc in scenarios)
    every = max(1, round(RESOLUTION / dt)) if compiled else 1
    runs = _simulate(scenarios, backend, controller, every)
    judged = [None if run.fault is not None else assess(run, limits) for run in runs]
    again = [i for i, a in enumerate(judged) if a is not None and not a.success and every > 1]
    if again:
        exact = _simulate([scenarios[i] for i in again], backend, controller, 1)
        for i, run in zip(again, exact, strict=True):
            runs[i], judged[i] = run, None if run.fault is not None else assess(run, limits)
    return [(run, None if a is None else a.to_json()) for run, a in zip(runs, judged, strict=True)]


def _outcomes(
    run_ids: Sequence[str],
    scenarios: Sequence[Scenario],
    limits: Limits,
    backend: str,
    controller: ControllerSpec | None,
) -> list[Outcome]:
    t0 = time.perf_counter()
    results = simulate_assessed(scenarios, limits, backend, controller)
    wall = (time.perf_counter() - t0) / len(results)
    out = []
    for i, (run, assessment) in zip(run_ids, results, strict=True):
        fault = run.fault
        if fault is not None:  # no result: failed, with the cause (the board counts it)
            out.append(Outcome(i, "failed", None, fault.text(), wall, run.provenance))
        else:
            out.append(Outcome(i, "done", run.metrics(), None, wall, run.provenance, assessment))
    return out


def _simulated(
    ids: Sequence[str],
    scenarios: Sequence[Scenario],
    limits: Limits,
    backend: str,
    controller: ControllerSpec | None,
) -> dict[str, Outcome]:
    """Outcomes of ``scenarios``; when the batch raises, each member alone (so one bad run
    is ``failed`` and the others ``done``)."""
    if not ids:
        return {}
    try:
        return {o.run_id: o for o in _outcomes(ids, scenarios, limits, backend, controller)}
    except Exception as batch_exc:
        if len(ids) == 1:
            return {ids[0]: failed_outcome(ids[0], batch_exc)}
        out = {}
        for run_id, sc in zip(ids, scenarios, strict=True):
            try:
                out[run_id] = _outcomes([run_id], [sc], limits, backend, controller)[0]
            except Exception as exc:
                out[run_id] = failed_outcome(run_id, exc)
        return out


def suite_work(
    batch: Batch, backend: str, controller: ControllerSpec | None, single_thread: bool
) -> list[Outcome]:
    """Draw, simulate and assess one batch of suite tasks (ids ``family/level/sample``,
    ``batch.context`` a :class:`SuiteContext`); one outcome per member, in order."""
    if single_thread:
        one_thread()
    ctx: SuiteContext = batch.context
    drawn: dict[str, tuple[dict[str, Any], str]] = {}
    outcomes: dict[str, Outcome] = {}
    ids: list[str] = []
    scenarios: list[Scenario] = []
    bases: dict[int, SweepBase] = {}  # a level's sweep is read once per batch, not per task
    for key in batch.run_ids:
        _, level_text, sample = key.split("/")
        level = int(level_text)
        try:
            if level not in bases:
                bases[level] = level_base(ctx.family, level)
            params, scenario, toml = draw_task(ctx.family, level, int(sample), bases[level])
            flown, why = ctx.entrant.fly(scenario)
        except Exception as exc:
            outcomes[key] = failed_outcome(key, exc)
            continue
        if flown is None:
            outcomes[key] = Outcome(key, "n/a", None, why, 0.0, params=params)
            continue
        drawn[key] = (params, toml if flown is scenario else dump_scenario(flown))
        ids.append(key)
        scenarios.append(flown)
    outcomes.update(_simulated(ids, scenarios, ctx.limits, backend, controller))
    return [
        replace(outcomes[k], scenario=drawn[k][1], params=drawn[k][0])
        if k in drawn
        else outcomes[k]
        for k in batch.run_ids
    ]


def scenario_work(
    batch: Batch, backend: str, controller: ControllerSpec | None, single_thread: bool
) -> list[Outcome]:
    """Simulate and assess one batch of given scenario TOML (``batch.context``: their
    :class:`~uavform.suite.forensics.Limits`); one outcome per member, in order."""
    if single_thread:
        one_thread()
    outcomes: dict[str, Outcome] = {}
    ids: list[str] = []
    scenarios: list[Scenario] = []
    for run_id, text in zip(batch.run_ids, batch.tomls, strict=True):
        try:
            scenarios.append(Scenario.model_validate(tomllib.loads(text)))
            ids.append(run_id)
        except Exception as exc:
            outcomes[run_id] = failed_outcome(run_id, exc)
    outcomes.update(_simulated(ids, scenarios, batch.context, backend, controller))
    return [outcomes[i] for i in batch.run_ids]

"""Drive the suite: for every entrant, skip what is settled, feed the rest to an engine, commit
each batch as it lands.

Contract: :func:`run_suite` is the only writer of the results database. An entrant's tasks go in
batches that are fixed slices of ``batch_size`` consecutive samples of one level (minus those
settled): a batch never mixes levels, so each task runs on its level's path (compiled or numpy)
on every engine, every resume and every tier; the workers draw the tasks
(:mod:`uavform.suite.worker`). Each finished batch is written in one transaction before the next
result is looked at: a kill loses only the batches in flight, and a rerun repeats nothing that
was written.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

from uavform.suite.definition import Definition, Family
from uavform.suite.forensics import Limits
from uavform.suite.plan import Entrant, check_levels, task_keys
from uavform.suite.store import Row, SuiteStore
from uavform.suite.worker import SuiteContext, suite_work
from uavform.sweep.engines import Batch, Engine
from uavform.sweep.spec import run_id

__all__ = ["DEFAULT_BATCH_SIZE", "SuiteTally", "limits_of", "run_suite"]

#: Runs simulated together by one worker call.
DEFAULT_BATCH_SIZE = 64


@dataclass
class SuiteTally:
    """Counts of one entrant's invocation, updated as batches land (read by the progress
    bar): ``total`` tasks, ``skipped`` (settled before), ``na`` (not applicable), ``done``,
    ``failed`` (raised) and ``success``."""

    entrant: str
    total: int
    skipped: int
    na: int = 0
    done: int = 0
    failed: int = 0
    success: int = 0

    @property
    def finished(self) -> int:
        """Tasks with a row: skipped plus written now."""
        return self.skipped + self.na + self.done + self.failed


def limits_of(definition: Definition, family: Family) -> Limits:
    """The criteria's limits of ``family``'s runs."""
    return Limits(
        goal=family.goal,
        chatter_max=definition.chatter_max,
        deadlock_window=definition.deadlock_window,
        deadlock_fraction=definition.deadlock_fraction,
    )


def _batches(
    definition: Definition,
    keys: Sequence[tuple[str, int, int]],
    entrant: Entrant,
    batch_size: int,
) -> list[Batch]:
    """Fixed slices of the task ``keys`` to run: samples ``[j·batch_size, (j+1)·batch_size)``
    of one level each. A batch never mixes levels, so every task runs on the path its level
    takes (compiled or numpy) whatever the tier, the resume or the engine."""
    slices: dict[tuple[str, int, int], list[str]] = {}
    for family, level, sample in keys:
        slices.setdefault((family, level, sample // batch_size), []).append(
            f"{family}/{level}/{sample}"
        )
    contexts = {
        name: SuiteContext(
            definition.families[name], limits_of(definition, definition.families[name]), entrant
        )
        for name in {k[0] for k in keys}
    }
    return [
        Batch(i, tuple(members), ("",) * len(members), context=contexts[family])
        for i, ((family, _, _), members) in enumerate(slices.items())
    ]


def run_suite(
    definition: Definition,
    tier: str,
    entrants: Sequence[Entrant],
    store: SuiteStore,
    engine: Engine,
    *,
    families: Sequence[str] | None = None,
    only: Collection[tuple[str, int, int]] | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
    backend: str = "auto",
    progress: Callable[[SuiteTally], None] | None = None,
) -> list[SuiteTally]:
    """Fly every task of ``tier`` (of ``families``; ``None``: all; and of those, only the
    ``(family, level, sample)`` in ``only``, when given) not yet settled in ``store`` with
    every entrant, on ``engine``; one :class:`SuiteTally` per entrant.
    ``progress(tally)`` is called at each entrant's start and after every batch written.
    Raises :class:`~uavform.config.scenario.ScenarioError` for a level whose sweep is
    invalid, before anything runs."""
    check_levels(definition, families)
    keys = task_keys(definition, tier, families)
    if only is not None:
        keys = [k for k in keys if k in only]
    store.set_meta("last_tier", tier)
    for entrant in entrants:  # every name checked before any entrant flies
        store.register(entrant)
    tallies = []
    for entrant in entrants:
        tallies.append(_fly(definition, tier, keys, entrant, store, engine, batch_size,
                            backend, progress))  # fmt: skip
    return tallies


def _fly(
    definition: Definition,
    tier: str,
    keys: Sequence[tuple[str, int, int]],
    entrant: Entrant,
    store: SuiteStore,
    engine: Engine,
    batch_size: int,
    backend: str,
    progress: Callable[[SuiteTally], None] | None,
) -> SuiteTally:
    t0 = time.perf_counter()
    settled = store.settled(entrant.name)
    todo = [k for k in keys if k not in settled]
    tally = SuiteTally(entrant.name, len(keys), len(keys) - len(todo))
    session = store.start_session(tier, entrant.name, engine.name, getattr(engine, "workers", None))
    if progress is not None:
        progress(tally)
    try:
        batches = _batches(definition, todo, entrant, batch_size)
        for _, outcomes in engine.run(batches, backend, entrant.controller, work=suite_work):
            rows = []
            for o in outcomes:
                family, level, sample = o.run_id.split("/")
                rows.append(Row(entrant.name, family, int(level), int(sample),
                                "" if o.scenario is None else run_id(o.scenario), o.status,
                                o.params or {}, o.scenario, o.metrics, o.assessment, o.error,
                                o.wall_time_s, o.provenance))  # fmt: skip
                if o.status == "done":
                    tally.done += 1
                    tally.success += bool(o.assessment and o.assessment.get("success"))
                elif o.status == "n/a":
                    tally.na += 1
                else:
                    tally.failed += 1
            store.record(rows)
            if progress is not None:
                progress(tally)
    finally:
        store.finish_session(session, tally.done, tally.failed, time.perf_counter() - t0)
    return tally

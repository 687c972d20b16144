"""Drive the suite: for every entrant, skip what is settled, feed the rest to an engine, commit
each batch as it lands.

Contract: :func:`run_suite` is the only writer of the results database. An entrant's tasks
that it cannot fly are written ``n/a`` first; the rest go in batches that are fixed slices of
``batch_size`` consecutive tasks of one family (minus those settled), so the same tier gives
the same batches on every engine and every resume. Each finished batch is written in one
transaction before the next result is looked at: a kill loses only the batches in flight,
and a rerun repeats nothing that was written.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from uavform.suite.definition import Definition, Family
from uavform.suite.forensics import Limits
from uavform.suite.plan import Entrant, Task, scenario_text
from uavform.suite.store import Row, SuiteStore
from uavform.suite.worker import suite_work
from uavform.sweep.engines import Batch, Engine
from uavform.sweep.spec import run_id

__all__ = ["DEFAULT_BATCH_SIZE", "SuiteTally", "limits_of", "run_suite"]

#: Runs simulated together by one worker call.
DEFAULT_BATCH_SIZE = 32


@dataclass
class SuiteTally:
    """Counts of one entrant's invocation, updated as batches land (read by the progress
    bar): ``total`` tasks, ``skipped`` (settled before), ``na`` (not applicable, written
    now), ``done``, ``failed`` (raised) and ``success``."""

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
    definition: Definition, tier: str, tasks: Sequence[tuple[Task, str]], batch_size: int
) -> list[Batch]:
    """Fixed slices of ``batch_size`` consecutive tasks of each family in ``tier`` (task
    order: level, then sample), of the ``(task, toml)`` pairs to run."""
    samples = definition.samples(tier)
    slices: dict[tuple[str, int], list[tuple[Task, str]]] = {}
    for task, toml in tasks:
        position = task.level * samples + task.sample
        slices.setdefault((task.family, position // batch_size), []).append((task, toml))
    out: list[Batch] = []
    for (family, _), members in slices.items():
        out.append(
            Batch(
                len(out),
                tuple(t.key for t, _ in members),
                tuple(toml for _, toml in members),
                context=limits_of(definition, definition.families[family]),
            )
        )
    return out


def run_suite(
    definition: Definition,
    tier: str,
    tasks: Sequence[Task],
    entrants: Sequence[Entrant],
    store: SuiteStore,
    engine: Engine,
    *,
    batch_size: int = DEFAULT_BATCH_SIZE,
    backend: str = "auto",
    progress: Callable[[SuiteTally], None] | None = None,
) -> list[SuiteTally]:
    """Fly every task of ``tasks`` not yet settled in ``store`` with every entrant, on
    ``engine``; one :class:`SuiteTally` per entrant. ``progress(tally)`` is called at each
    entrant's start and after every batch written."""
    store.set_meta("last_tier", tier)
    tallies = []
    for entrant in entrants:
        store.register(entrant)
        tallies.append(_fly(definition, tier, tasks, entrant, store, engine, batch_size,
                            backend, progress))  # fmt: skip
    return tallies


def _fly(
    definition: Definition,
    tier: str,
    tasks: Sequence[Task],
    entrant: Entrant,
    store: SuiteStore,
    engine: Engine,
    batch_size: int,
    backend: str,
    progress: Callable[[SuiteTally], None] | None,
) -> SuiteTally:
    t0 = time.perf_counter()
    settled = store.settled(entrant.name)
    todo = [t for t in tasks if (t.family, t.level, t.sample) not in settled]
    tally = SuiteTally(entrant.name, len(tasks), len(tasks) - len(todo))
    by_key: dict[str, tuple[Task, str]] = {}
    na_rows = []
    for task in todo:
        scenario, why = entrant.fly(task)
        if scenario is None:
            na_rows.append(Row(entrant.name, task.family, task.level, task.sample, "",
                               "n/a", task.params, None, error=why))  # fmt: skip
            continue
        toml = scenario_text(scenario)
        by_key[task.key] = (task, toml)
    store.record(na_rows)
    tally.na = len(na_rows)
    session = store.start_session(tier, entrant.name, engine.name, getattr(engine, "workers", None))
    if progress is not None:
        progress(tally)
    try:
        batches = _batches(definition, tier, list(by_key.values()), batch_size)
        for _, outcomes in engine.run(batches, backend, entrant.controller, work=suite_work):
            rows = []
            for o in outcomes:
                task, toml = by_key[o.run_id]
                rows.append(Row(entrant.name, task.family, task.level, task.sample,
                                run_id(toml), o.status, task.params, toml, o.metrics,
                                o.assessment, o.error, o.wall_time_s, o.provenance))  # fmt: skip
                if o.status == "done":
                    tally.done += 1
                    tally.success += bool(o.assessment and o.assessment.get("success"))
                else:
                    tally.failed += 1
            store.record(rows)
            if progress is not None:
                progress(tally)
    finally:
        store.finish_session(session, tally.done, tally.failed, time.perf_counter() - t0)
    return tally

"""Drive a sweep: skip what is done, feed the rest to an engine, commit each batch as it lands.

Contract: :func:`run_sweep` is the only writer of the database. Batches are fixed slices of
the run order (``batch_size`` consecutive runs, minus those already ``done``), so the same
file gives the same batches on every engine and every resume. Each finished batch is written
in one transaction before the next result is looked at; a kill loses only batches in flight.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavform.controllers.loader import ControllerSpec, identity_of
from uavform.sweep.criteria import bounds_of, judge
from uavform.sweep.engines import Batch, Engine
from uavform.sweep.spec import RunSpec, SweepPlan
from uavform.sweep.store import SweepStore

__all__ = ["DEFAULT_BATCH_SIZE", "SweepResult", "Tally", "make_batches", "open_store", "run_sweep"]

#: Runs simulated together by one worker call.
DEFAULT_BATCH_SIZE = 32


@dataclass
class Tally:
    """Counts of one invocation, updated as batches land (read by the progress bar)."""

    total: int
    skipped: int
    done: int = 0
    failed: int = 0
    success: int = 0

    @property
    def finished(self) -> int:
        """Runs with a row: skipped (already done) plus written now."""
        return self.skipped + self.done + self.failed

    @property
    def success_rate(self) -> float | None:
        """Share of this invocation's ``done`` runs meeting every criterion."""
        return self.success / self.done if self.done else None


@dataclass(frozen=True)
class SweepResult:
    """The end of one invocation: its :class:`Tally` and wall time (s)."""

    tally: Tally
    wall_time_s: float

    @property
    def runs_per_s(self) -> float:
        """Runs written per second, from the first submission (engine start-up excluded)."""
        n = self.tally.done + self.tally.failed
        return n / self.wall_time_s if self.wall_time_s > 0 else 0.0


def make_batches(
    plan: SweepPlan, skip: set[str], batch_size: int, first: int | None = None
) -> list[Batch]:
    """Slices of ``batch_size`` consecutive runs among the plan's first ``first`` (``None``:
    all), without the run ids in ``skip``."""
    runs = plan.runs if first is None else plan.runs[:first]
    batches = []
    for start in range(0, len(runs), batch_size):
        members = [r for r in runs[start : start + batch_size] if r.run_id not in skip]
        if members:
            batches.append(
                Batch(
                    start // batch_size,
                    tuple(r.run_id for r in members),
                    tuple(r.toml for r in members),
                )
            )
    return batches


def open_store(
    plan: SweepPlan,
    db: Path,
    *,
    must_exist: bool = False,
    controller: ControllerSpec | None = None,
) -> SweepStore:
    """Open (or create) the database of ``plan`` flown by ``controller`` (``None``: the
    built-in one) at ``db``; a database of another sweep or of another controller (or another
    version of its file) raises :class:`~uavform.sweep.store.StoreError`."""
    from uavform import __version__

    return SweepStore.open(
        db,
        {
            "name": plan.name,
            "file": str(plan.path),
            "file_text": plan.text,
            "seed": plan.file.seed,
            "runs": len(plan.runs),
            "fingerprint": plan.fingerprint,
            "version": __version__,
            "grid": plan.file.grid,
            "entrant": identity_of(controller),
        },
        must_exist=must_exist,
    )


def _row(spec: RunSpec) -> dict[str, Any]:
    return {
        "run_index": spec.index,
        "grid_point": spec.grid_point,
        "sample": spec.sample,
        "params": spec.params,
        "scenario": spec.toml,
    }


def run_sweep(
    plan: SweepPlan,
    store: SweepStore,
    engine: Engine,
    *,
    batch_size: int = DEFAULT_BATCH_SIZE,
    backend: str = "auto",
    progress: Callable[[Tally], None] | None = None,
    controller: ControllerSpec | None = None,
    first: int | None = None,
) -> SweepResult:
    """Run every run of ``plan`` (of its first ``first`` runs; ``None``: all) not yet
    ``done`` in ``store`` on ``engine``, with ``controller`` (``None``: the built-in one),
    which must be the one whose runs ``store`` holds (else
    :class:`~uavform.sweep.store.StoreError`).

    ``progress(tally)`` is called once at the start and after every batch written.
    """
    store.check_entrant(identity_of(controller))
    t0 = time.perf_counter()
    done_before = store.done_ids()
    runs = plan.runs if first is None else plan.runs[:first]
    by_id = {r.run_id: r for r in runs}
    tally = Tally(total=len(runs), skipped=len(done_before & by_id.keys()))
    batches = make_batches(plan, done_before, batch_size, first)
    session = store.start_session(
        engine.name, getattr(engine, "workers", None), batch_size, backend
    )
    if progress is not None:
        progress(tally)
    try:
        for _, outcomes in engine.run(batches, backend, controller):
            store.record((o, _row(by_id[o.run_id])) for o in outcomes)
            for o in outcomes:
                if o.status == "done" and o.metrics is not None:
                    tally.done += 1
                    tally.success += judge(o.metrics, bounds_of(by_id[o.run_id].scenario))["all"]
                else:
                    tally.failed += 1
            if progress is not None:
                progress(tally)
    finally:
        wall = time.perf_counter() - t0
        store.finish_session(session, tally.done, tally.failed, wall)
    return SweepResult(tally, wall)

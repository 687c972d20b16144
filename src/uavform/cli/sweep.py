"""The ``sweep`` and ``sweep-report`` commands, thin over the sweep package.

Contract: bad input (sweep file, base scenario, options, database) raises
:class:`~uavform.config.scenario.ScenarioError` with ``error: …`` lines, which the CLI prints before
exiting with status 2. Progress is drawn on a terminal (stderr) only; the closing summary
is printed either way.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import click
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from uavform.cli.options import check_params, controller_option, parse_controllers
from uavform.config.memory import RunTooLargeError
from uavform.config.scenario import ScenarioError
from uavform.controllers.loader import ControllerSpec
from uavform.sweep.engines import DaskEngine, Engine, InlineEngine, LocalEngine
from uavform.sweep.runner import DEFAULT_BATCH_SIZE, Tally, make_batches, open_store, run_sweep
from uavform.sweep.spec import SweepPlan, load_sweep
from uavform.sweep.store import StoreError

__all__ = ["make_engine", "sweep", "sweep_report"]


@contextmanager
def _progress(name: str) -> Iterator[Callable[[Tally], None] | None]:
    """A bar with runs done, failed, rate, ETA and running success rate, on a terminal."""
    console = Console(stderr=True, highlight=False)
    if not console.is_terminal:
        yield None
        return
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("failed {task.fields[failed]}"),
        TextColumn("{task.fields[rate]}"),
        TextColumn("success {task.fields[success]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
    ) as bar:
        task = None
        started = 0.0

        def update(t: Tally) -> None:
            nonlocal task, started
            now = bar.get_time()
            if task is None:
                started = now
                task = bar.add_task(name, total=t.total, completed=t.skipped, failed=0,
                                    rate="", success="–")  # fmt: skip
            n = t.done + t.failed
            rate = n / (now - started) if now > started else 0.0
            sr = t.success_rate
            bar.update(task, completed=t.finished, failed=t.failed,
                       rate=f"{rate:.1f} runs/s" if n else "",
                       success="–" if sr is None else f"{100 * sr:.1f} %")  # fmt: skip

        yield update


def make_engine(kind: str, workers: int, address: str | None) -> Engine:
    """The engine of ``--engine`` (``inline``, ``local`` or ``dask``) with ``workers``
    processes or the Dask scheduler at ``address``; an unreachable scheduler is bad input."""
    if kind == "inline":
        return InlineEngine()
    if kind == "local":
        return LocalEngine(workers)
    try:
        return DaskEngine(address, workers)
    except (OSError, TimeoutError) as exc:
        raise ScenarioError([f"error: --address: cannot reach {address}: {exc}"]) from None


def _plan_summary(plan: SweepPlan, pending: int, batches: int, first: int | None) -> str:
    points = len(plan.grid_points)
    only = "" if first is None or first >= len(plan.runs) else f" (--runs: the first {first})"
    return (
        f"{plan.name}: {len(plan.runs)} runs ({points} grid point{'s' * (points != 1)} × "
        f"{plan.file.samples} sample{'s' * (plan.file.samples != 1)}), {pending} to run{only} "
        f"in {batches} batches"
    )


@click.command("sweep")
@click.argument("sweep_file", type=click.Path(path_type=Path))
@click.option("--db", type=click.Path(path_type=Path),
              help="Results database (default: SWEEP_FILE with the suffix .sqlite).")  # fmt: skip
@click.option("--engine", type=click.Choice(["local", "dask", "inline"]), default="local",
              show_default=True,
              help="local: worker processes on this machine; dask: a dask.distributed "
              "cluster (--address, or a LocalCluster on loopback); inline: this process, "
              "one batch at a time (for debugging).")  # fmt: skip
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes (local, or the LocalCluster of dask) [default: the "
              "number of cores].")  # fmt: skip
@click.option("--address", metavar="tcp://HOST:PORT",
              help="Scheduler of a running Dask cluster (with --engine dask).")  # fmt: skip
@click.option("--resume", is_flag=True,
              help="Continue the sweep in an existing --db (refused if there is none). "
              "Rerunning without it does the same when the database exists: runs already "
              "done are skipped, failed ones are tried again.")  # fmt: skip
@click.option("--batch-size", type=click.IntRange(min=1), default=DEFAULT_BATCH_SIZE,
              show_default=True, help="Runs simulated together by one worker call.")  # fmt: skip
@click.option("--backend", type=click.Choice(["auto", "numpy", "numba"]), default="auto",
              show_default=True, help="Compute kernels of simulate_batch.")  # fmt: skip
@click.option("--dry-run", is_flag=True,
              help="Validate and expand the sweep, say what would run, run nothing.")  # fmt: skip
@click.option("--runs", "first", type=click.IntRange(min=1), default=None, metavar="N",
              help="Only the first N runs of the sweep, in its order (a trial: the "
              "database keeps the whole plan; without --runs, the rest run).")  # fmt: skip
@controller_option(
    extra=" Its runs go to their own database (default: SWEEP_FILE with the suffix "
    ".NAME.sqlite), so that controllers are never mixed in one."
)
def sweep(
    sweep_file: Path,
    db: Path | None,
    engine: str,
    workers: int | None,
    address: str | None,
    resume: bool,
    batch_size: int,
    backend: str,
    dry_run: bool,
    first: int | None,
    controller: str | None,
) -> None:
    """Run the study defined in SWEEP_FILE (grid × random samples of a base scenario) and
    store one row per run in an SQLite database; stop it at any time and rerun to resume."""
    if address is not None and engine != "dask":
        raise ScenarioError(["error: --address: needs --engine dask"])
    plan = load_sweep(sweep_file)
    spec = None if controller is None else parse_controllers([controller])[0]
    check_params([spec], (r.scenario for r in plan.runs), str(sweep_file))
    suffix = ".sqlite" if spec is None else f".{spec.attribute}.sqlite"
    db = db if db is not None else sweep_file.with_suffix(suffix)
    done = _done_in(plan, db, must_exist=resume, controller=spec)
    wanted = plan.runs if first is None else plan.runs[:first]
    pending = sum(r.run_id not in done for r in wanted)
    if dry_run:
        batches = make_batches(plan, done, batch_size, first)
        click.echo(_plan_summary(plan, pending, len(batches), first))
        return
    if pending == 0:
        which = "all" if len(wanted) == len(plan.runs) else f"the first {len(wanted)} of"
        click.echo(f"{plan.name}: {which} {len(plan.runs)} runs already done in {db}")
        return
    _check_memory(plan, done, sweep_file, backend, first)
    n_workers = workers or os.cpu_count() or 1
    # the engine first: a cluster that cannot be reached leaves no database behind
    with make_engine(engine, n_workers, address) as eng:
        try:
            store = open_store(plan, db, controller=spec)
        except StoreError as exc:
            raise ScenarioError([f"error: --db: {exc}"]) from None
        with store:
            try:
                with _progress(plan.name) as bar:
                    result = run_sweep(plan, store, eng, batch_size=batch_size,
                                       backend=backend, progress=bar,
                                       controller=spec, first=first)  # fmt: skip
            except KeyboardInterrupt:
                counts = store.counts()
                click.echo(
                    f"interrupted: {counts.get('done', 0)} runs done and "
                    f"{counts.get('failed', 0)} failed are saved in {db}; run the same command "
                    "again to resume",
                    err=True,
                )
                raise click.Abort() from None
            counts = store.counts()
    t = result.tally
    rate = f"{result.runs_per_s:.2f} runs/s ({eng.name}, {eng.workers} workers)"
    sr = "–" if t.success_rate is None else f"{100 * t.success_rate:.1f} %"
    click.echo(
        f"{plan.name}: {t.done} done, {t.failed} failed, {t.skipped} already done; {rate}; "
        f"all criteria met in {sr} of the runs done now"
    )
    click.echo(
        f"{db}: {counts.get('done', 0)} done, {counts.get('failed', 0)} failed of "
        f"{len(plan.runs)}; report: uavform sweep-report {db}"
    )
    if t.failed:
        click.echo(
            f"{t.failed} runs failed: their error is in the database (see sweep-report); "
            "rerunning the sweep tries them again"
        )


def _check_memory(
    plan: SweepPlan, done: set[str], sweep_file: Path, backend: str, first: int | None
) -> None:
    """Refuse the sweep before it starts when a run to do (of the first ``first``) would not
    fit in memory even alone (a batch too large as a whole runs its members one by one
    instead)."""
    from uavform.engine.loop import check_memory  # the engine: only when a sweep runs

    for run in plan.runs if first is None else plan.runs[:first]:
        if run.run_id in done:
            continue
        try:
            check_memory([run.scenario], metrics_only=True, backend=backend)  # type: ignore[arg-type]
        except RunTooLargeError as exc:
            raise ScenarioError(
                [f"error: {sweep_file}: run {run.index} ({run.run_id}): {exc.message()}"]
            ) from None


def _done_in(
    plan: SweepPlan, db: Path, *, must_exist: bool, controller: ControllerSpec | None
) -> set[str]:
    """Run ids already done in ``db``, checking that it belongs to ``plan`` flown by
    ``controller``; creates nothing."""
    if not db.exists() and not must_exist:
        return set()
    try:
        with open_store(plan, db, must_exist=True, controller=controller) as store:
            return store.done_ids() & {r.run_id for r in plan.runs}
    except StoreError as exc:
        raise ScenarioError([f"error: --db: {exc}"]) from None


@click.command("sweep-report")
@click.argument("db", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path),
              help="Report folder (default: DB's name with -report, next to it).")  # fmt: skip
@click.option("--worst", type=click.IntRange(min=0), default=10, show_default=True,
              help="Worst runs listed, each with the command that reruns it.")  # fmt: skip
@click.option("--no-export", is_flag=True, help="Skip runs.parquet and runs.csv.")
def sweep_report(db: Path, out: Path | None, worst: int, no_export: bool) -> None:
    """Write the report of the sweep database DB: success rates with Wilson 95 % intervals
    per grid point, distributions, worst runs, and the table as Parquet and CSV."""
    from uavform.output.folder import output_path_problem
    from uavform.sweep.report import ReportFolderError, write_report

    folder = out if out is not None else db.with_name(f"{db.stem}-report")
    problem = output_path_problem(folder)
    if problem is not None:
        raise ScenarioError([f"error: --out: {problem}"])
    try:
        rep = write_report(db, folder, worst=worst, export=not no_export)
    except StoreError as exc:
        raise ScenarioError([f"error: DB: {exc}"]) from None
    except ReportFolderError as exc:
        raise ScenarioError([f"error: --out: {exc}"]) from None
    except OSError as exc:
        raise ScenarioError([f"error: --out: {folder}: {exc.strerror or exc}"]) from None
    click.echo(f"wrote {rep.markdown} ({len(rep.figures)} figures)")

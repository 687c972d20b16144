"""The ``suite`` and ``suite-report`` commands, thin over the suite package.

Contract: bad input (tier, family, variant, controller, folder) raises
:class:`~uavform.config.scenario.ScenarioError` with ``error: …`` lines, which the CLI prints
before exiting with status 2. A results folder holds ``results.sqlite`` and what is drawn from
it; a folder that holds anything else is never written into. Progress is drawn on a terminal
(stderr) only; the closing summary is printed either way.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import click
from rich.console import Console

from uavform.cli.options import parse_controllers
from uavform.cli.sweep import make_engine
from uavform.config.scenario import ScenarioError
from uavform.controllers.loader import ControllerSpec
from uavform.suite.definition import TIERS, Definition, load_definition
from uavform.suite.runner import DEFAULT_BATCH_SIZE
from uavform.sweep.store import StoreError

if TYPE_CHECKING:
    from uavform.suite.plan import Entrant
    from uavform.suite.runner import SuiteTally

__all__ = ["suite", "suite_report"]

#: What a suite folder may hold besides hidden temporary files.
_ENTRIES = frozenset(
    {"results.sqlite", "results.sqlite-wal", "results.sqlite-shm", "leaderboard.md",
     "leaderboard.json", "figures", "failures", "search"}
)  # fmt: skip


def _check_folder(out: Path) -> None:
    from uavform.output.folder import output_path_problem

    problem = output_path_problem(out)
    if problem is not None:
        raise ScenarioError([f"error: --out: {problem}"])
    if out.exists() and not out.is_dir():
        raise ScenarioError([f"error: --out: {out}: is not a folder"])
    if out.is_dir():
        other = sorted(
            p.name for p in out.iterdir() if p.name not in _ENTRIES and not p.name.startswith(".")
        )
        if other:
            raise ScenarioError(
                [f"error: --out: {out}: holds {', '.join(other[:3])}, not a uavform suite folder"]
            )


def _families(definition: Definition, names: tuple[str, ...]) -> list[str] | None:
    bad = [n for n in names if n not in definition.families]
    if bad:
        known = ", ".join(definition.families)
        raise ScenarioError(
            [f"error: --family: unknown family {n!r} (known: {known})" for n in bad]
        )
    return list(dict.fromkeys(names)) or None


def _say(console: Console, text: str) -> None:
    if console.is_terminal:
        console.print(text, highlight=False)


@click.command("suite")
@click.option("--tier", type=click.Choice(TIERS), default="standard", show_default=True,
              help="smoke: 4 runs per level (about half a minute); standard: 200 (minutes); full: "
              "2,000 (for a cluster).")  # fmt: skip
@click.option("--variants", default=None, metavar="A,B,…",
              help="Built-in controller variants to fly (see `uavform compare --help`) "
              "[default: paper, unless --controller is given].")  # fmt: skip
@click.option("--controller", "controllers", multiple=True, metavar="FILE.py:NAME",
              help="Fly your own controller (repeatable): NAME is a uavform.Controller subclass "
              "or factory in FILE.py (docs/extending.md); it runs on the numpy path.")  # fmt: skip
@click.option("--family", "families", multiple=True,
              help="Only this family (repeatable) [default: every family].")  # fmt: skip
@click.option("--out", type=click.Path(path_type=Path), default=Path("runs/suite"),
              show_default=True, help="Results folder; rerun to resume, add entrants, or "
              "grow the tier.")  # fmt: skip
@click.option("--engine", type=click.Choice(["local", "dask", "inline"]), default="local",
              show_default=True, help="Where batches run (as for `uavform sweep`).")  # fmt: skip
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes [default: the number of cores].")  # fmt: skip
@click.option("--address", metavar="tcp://HOST:PORT", help="A running Dask scheduler.")
@click.option("--batch-size", type=click.IntRange(min=1), default=DEFAULT_BATCH_SIZE,
              show_default=True,
              help="Runs simulated together by one worker call.")  # fmt: skip
@click.option("--backend", type=click.Choice(["auto", "numpy", "numba"]), default="auto",
              show_default=True, help="Compute kernels.")  # fmt: skip
@click.option("--search", "search_family", default=None, metavar="FAMILY",
              help="Look for where FAMILY fails (cross-entropy method) and draw each "
              "entrant's safety envelope, instead of running the tier.")  # fmt: skip
@click.option("--first", type=click.IntRange(min=1), default=None, metavar="N",
              help="Fly only the first N runs of every level of the tier (a controller too "
              "slow for the whole tier; the board shows each cell's number of runs).")  # fmt: skip
@click.option("--no-failures", is_flag=True, help="Skip failures/ (no replays are simulated).")
def suite(
    tier: str,
    variants: str | None,
    controllers: tuple[str, ...],
    families: tuple[str, ...],
    out: Path,
    engine: str,
    workers: int | None,
    address: str | None,
    batch_size: int,
    backend: str,
    search_family: str | None,
    first: int | None,
    no_failures: bool,
) -> None:
    """Fly the benchmark suite (docs/suite.md) and write the leaderboard, figures and the
    worst run of every cause of failure into --out."""
    from uavform.suite.plan import entrants_from, task_keys
    from uavform.suite.report import write_board
    from uavform.suite.runner import run_suite
    from uavform.suite.store import DB_NAME, SuiteStore

    if address is not None and engine != "dask":
        raise ScenarioError(["error: --address: needs --engine dask"])
    definition = load_definition()
    chosen = _families(definition, families)
    specs = parse_controllers(controllers)
    entrants = entrants_from(variants, specs)
    _check_folder(out)
    console = Console(stderr=True, highlight=False)
    if search_family is not None:
        _search(definition, search_family, entrants, out, engine, workers, address, backend)
        return
    t0 = time.perf_counter()
    n_workers = workers or os.cpu_count() or 1
    with make_engine(engine, n_workers, address) as eng:
        out.mkdir(parents=True, exist_ok=True)
        try:
            store = SuiteStore.open(out / DB_NAME, definition)
        except StoreError as exc:
            raise ScenarioError([f"error: --out: {exc}"]) from None
        with store:
            try:
                only = None
                if first is not None:
                    only = {k for k in task_keys(definition, tier, chosen) if k[2] < first}
                tallies = run_suite(definition, tier, entrants, store, eng, families=chosen,
                                    only=only, batch_size=batch_size, backend=backend,
                                    progress=_progress(console))  # fmt: skip
            except StoreError as exc:
                raise ScenarioError([f"error: --out: {exc}"]) from None
            except KeyboardInterrupt:
                click.echo(f"interrupted: every batch written is saved in {out / DB_NAME}; "
                           "run the same command again to resume", err=True)  # fmt: skip
                raise click.Abort() from None
    for t in tallies:
        click.echo(
            f"{t.entrant}: {t.done} done now, {t.skipped} already done, {t.na} not "
            f"applicable, {t.failed} raised; success {t.success} of {t.done} done now"
        )
    _say(console, "drawing the board …")
    board = write_board(out, definition, tier, {e.name: e.controller for e in entrants
                                                if e.controller is not None},
                        failures=not no_failures)  # fmt: skip
    click.echo(
        f"wrote {board.markdown}, {board.json}, {len(board.figures)} figures, "
        f"{len(board.failures)} failure cases in {time.perf_counter() - t0:.1f} s"
    )


def _progress(console: Console) -> Callable[[SuiteTally], None] | None:
    """A one-line progress report per batch, on a terminal only."""
    if not console.is_terminal:
        return None

    def show(t: SuiteTally) -> None:
        console.print(f"\r{t.entrant}: {t.finished}/{t.total} (success {t.success} of "
                      f"{t.done})", end="", highlight=False)  # fmt: skip
        if t.finished == t.total:
            console.print("")

    return show


def _search(
    definition: Definition,
    family: str,
    entrants: list[Entrant],
    out: Path,
    engine: str,
    workers: int | None,
    address: str | None,
    backend: str,
) -> None:
    from uavform.suite.search import write_search

    if family not in definition.families or definition.families[family].search is None:
        have = [n for n, f in definition.families.items() if f.search is not None]
        raise ScenarioError([f"error: --search: {family!r} is not a family with a search "
                             f"(one of {', '.join(have)})"])  # fmt: skip
    with make_engine(engine, workers or os.cpu_count() or 1, address) as eng:
        result = write_search(definition, family, entrants, out, eng, backend)
    click.echo(f"wrote {result}")


@click.command("suite-report")
@click.argument("folder", type=click.Path(path_type=Path))
@click.option("--tier", type=click.Choice(TIERS), default=None,
              help="The tier to draw [default: the one last run].")  # fmt: skip
@click.option("--merge", "merges", multiple=True, type=click.Path(path_type=Path),
              help="Another suite folder (or its results.sqlite) whose results join this "
              "board (repeatable).")  # fmt: skip
@click.option(
    "--controller",
    "controllers",
    multiple=True,
    metavar="FILE.py:NAME",
    help="A user controller of the board, so that its worst runs get a replay.",
)
@click.option("--no-failures", is_flag=True, help="Skip failures/.")
def suite_report(
    folder: Path,
    tier: str | None,
    merges: tuple[Path, ...],
    controllers: tuple[str, ...],
    no_failures: bool,
) -> None:
    """Redraw the leaderboard, figures and failures of the suite folder FOLDER from its
    results, merging in other folders' results first."""
    from uavform.compare.variants import user_variant
    from uavform.suite.report import merge_results, write_board
    from uavform.suite.store import DB_NAME, read_suite

    definition = load_definition()
    try:
        meta = read_suite(folder / DB_NAME)
        if meta.get("version") != definition.version:
            raise StoreError(
                f"{folder / DB_NAME}: holds suite version {meta.get('version')}, not "
                f"{definition.version}"
            )
        for other in merges:
            n = merge_results(folder, other)
            click.echo(f"merged {n} results from {other}")
        flown = {e["controller"]: e["name"] for e in meta["entrants"] if e["controller"]}
        specs: dict[str, ControllerSpec] = {}
        for spec in parse_controllers(controllers):
            name = flown.get(f"{spec.path}:{spec.attribute}", user_variant(spec).name)
            specs[name] = spec
        board = write_board(folder, definition, tier or meta.get("last_tier", "standard"), specs,
                            failures=not no_failures)  # fmt: skip
    except StoreError as exc:
        raise ScenarioError([f"error: FOLDER: {exc}"]) from None
    click.echo(f"wrote {board.markdown}, {board.json}, {len(board.figures)} figures, "
               f"{len(board.failures)} failure cases")  # fmt: skip

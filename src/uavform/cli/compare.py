"""The ``compare`` command, thin over :mod:`uavform.compare.variants` and
:mod:`uavform.compare.sweep`.

Contract: bad input (scenario, ``--set``, ``--variants``, sweep file, output folder) raises
:class:`~uavform.config.scenario.ScenarioError` with ``error: …`` lines, which the CLI prints before
exiting with status 2. Progress is drawn on a terminal (stderr) only.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from uavform.cli.options import (
    check_params,
    controller_option,
    parse_controllers,
    parse_plugins,
    plugin_option,
)
from uavform.compare.folder import check_compare_folder, write_compare_folder
from uavform.compare.variants import (
    VARIANTS,
    CompareFolderError,
    Variant,
    compare_scenario,
    comparison_data,
    parse_variants,
    resolve_variant,
    user_variant,
    variant_problem,
)
from uavform.config.scenario import Scenario, ScenarioError, load_scenario, parse_override
from uavform.controllers.loader import WorldSpec
from uavform.output.folder import output_path_problem
from uavform.sweep.engines import Engine, InlineEngine, LocalEngine
from uavform.sweep.runner import Tally
from uavform.sweep.spec import SweepPlan
from uavform.sweep.store import StoreError

__all__ = ["compare"]


@contextmanager
def _bar() -> Iterator[Callable[[str, int, int], None] | None]:
    console = Console(stderr=True, highlight=False)
    if not console.is_terminal:
        yield None
        return
    with Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TimeElapsedColumn(), console=console, transient=True,
    ) as bar:  # fmt: skip
        tasks: dict[str, Any] = {}

        def update(label: str, done: int, total: int) -> None:
            if label not in tasks:
                tasks[label] = bar.add_task(label, total=total)
            bar.update(tasks[label], completed=done, total=total)

        yield update


def _engine(kind: str, workers: int) -> Engine:
    return InlineEngine() if kind == "inline" else LocalEngine(workers)


@click.command("compare")
@click.argument("scenario", default="paper")
@click.option(
    "--variants",
    "variants_text",
    metavar="A,B,…",
    help=f"Variants to run, comma-separated (default: all: {', '.join(VARIANTS)}).",
)
@click.option("--sweep", "sweep_file", type=click.Path(path_type=Path),
              help="Also run the variants over this sweep file's runs, with SCENARIO as their "
              "base scenario instead of the file's `base`.")  # fmt: skip
@click.option("--runs", type=click.IntRange(min=1), default=None,
              help="With --sweep: only the first N runs of the sweep.")  # fmt: skip
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    help="Comparison folder (default: runs/compare-<scenario name>).",
)
@click.option(
    "--set",
    "sets",
    multiple=True,
    metavar="SECTION.KEY=VALUE",
    help="Override a field of SCENARIO before the variants apply theirs. Repeatable.",
)
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
@click.option(
    "--engine",
    type=click.Choice(["local", "inline"]),
    default="local",
    show_default=True,
    help="With --sweep: local worker processes, or this process (inline).",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="With --sweep: worker processes [default: the number of cores].",
)
@click.option("--batch-size", type=click.IntRange(min=1), default=8, show_default=True,
              help="With --sweep: runs simulated together by one worker call.")  # fmt: skip
@controller_option(multiple=True, extra=" Each one is one more column beside the variants.")
@plugin_option("vehicle")
@plugin_option("world")
def compare(
    scenario: str,
    variants_text: str | None,
    sweep_file: Path | None,
    runs: int | None,
    out: Path | None,
    sets: tuple[str, ...],
    no_figures: bool,
    engine: str,
    workers: int | None,
    batch_size: int,
    controllers: tuple[str, ...],
    vehicle: str | None,
    world: str | None,
) -> None:
    """Run controller variants side by side on SCENARIO (default: paper) — and, with
    --sweep, over a sweep's scenarios — and write comparison.json, comparison.md and overlay
    figures into one folder."""
    names: list[str | Variant] = list(parse_variants(variants_text))
    specs = parse_controllers(controllers)
    for spec in specs:
        taken = [n if isinstance(n, str) else n.name for n in names]
        names.append(user_variant(spec, taken))
    vehicle_spec, world_spec = parse_plugins(vehicle, world)
    if sweep_file is not None and (vehicle or world):
        raise ScenarioError([f"error: --{'vehicle' if vehicle else 'world'}: flies the one "
                             "scenario; with --sweep, a sweep's runs fly their own vehicle and "
                             "obstacles (leave out one or the other)"])  # fmt: skip
    sc = load_scenario(scenario, dict(parse_override(s) for s in sets))
    names = _applicable(sc, names, explicit=variants_text is not None, world=world_spec)
    if runs is not None and sweep_file is None:
        raise ScenarioError(["error: --runs: needs --sweep"])
    check_params(specs or [None], [sc])  # without a controller of one's own: none taken
    plan = None if sweep_file is None else _sweep_plan(sweep_file, sc, names, runs)
    if plan is not None:
        check_params(specs, (r.scenario for r in plan.runs), str(sweep_file))
    folder = out if out is not None else Path("runs") / f"compare-{sc.name}"
    problem = output_path_problem(folder)
    if problem is not None:
        raise ScenarioError([f"error: --out: {problem}"])
    try:
        check_compare_folder(folder)
    except CompareFolderError as exc:
        raise ScenarioError([f"error: --out: {exc}"]) from None
    with _bar() as bar:
        results = compare_scenario(sc, names, bar, vehicle=vehicle_spec, world=world_spec)
    sweep_summary = None
    if plan is not None:
        from uavform.compare.sweep import run_variant_sweeps

        folder.mkdir(parents=True, exist_ok=True)
        with _bar() as bar, _engine(engine, workers or os.cpu_count() or 1) as eng:

            def tally(name: str, t: Tally) -> None:
                if bar is not None:
                    bar(f"sweep {name}", t.finished, t.total)

            try:
                sweep_summary = run_variant_sweeps(
                    plan, names, folder, eng, limit=runs, batch_size=batch_size, progress=tally
                )
            except StoreError as exc:  # a database of another sweep (or --runs) in the folder
                raise ScenarioError(
                    [f"error: --out: {exc} (a comparison folder holds one sweep: choose --out)"]
                ) from None
    data = comparison_data(sc, results, sweep_summary)
    sweep_figure = None
    if sweep_summary is not None:
        from uavform.compare.sweep import plot_success_rates

        def sweep_figure(figures: Path) -> None:
            from uavform.compare.figures import save_png

            save_png(plot_success_rates(sweep_summary), figures / "success_rates.png")

    write_compare_folder(folder, data, results, figures=not no_figures, sweep_figure=sweep_figure)
    _summary(data)
    click.echo(f"wrote {folder}/ (table: {folder / 'comparison.md'})")


def _applicable(
    sc: Scenario, names: list[str | Variant], explicit: bool, world: WorldSpec | None = None
) -> list[str | Variant]:
    """The variants that can run on ``sc`` (in ``world``, when given): one named with
    --variants that cannot is an error; of the default list, those that cannot are left out
    with a note."""
    kept: list[str | Variant] = []
    for entry in names:
        problem = variant_problem(sc, entry)
        variant = resolve_variant(entry)
        if (
            problem is None
            and world is not None
            and "controller.safety_filter" in variant.overrides
        ):
            problem = "its filter reads the scenario's spheres, not a world of your own (--world)"
        name = entry if isinstance(entry, str) else entry.name
        if problem is None:
            kept.append(entry)
        elif explicit:
            raise ScenarioError([f"error: --variants: {name} cannot run on {sc.name}: {problem}"])
        else:
            click.echo(f"note: {name} left out: {problem}", err=True)
    return kept


def _summary(data: dict[str, Any]) -> None:
    lines = []
    for v in data["variants"]:
        m = v["metrics"]
        lines.append(
            f"{v['name']:>16}: contacts {m['obstacle_contacts']}, clearance "
            f"{_num(m['min_obstacle_clearance'])} m, separation {_num(m['min_separation'])} m, "
            f"peak ‖u‖ {m['peak_control_accel']:.1f} m/s², {m['mode_switches']} switches"
        )
    sweep = data.get("sweep")
    if sweep is not None:
        for v in sweep["variants"]:
            s = v["success"]["all"]
            lo, hi = s["wilson95"]
            rate = "–" if s["rate"] is None else f"{100 * s['rate']:.1f} %"
            lines.append(f"{v['name']:>16}: all criteria in {rate} of {v['done']} runs "
                         f"[{100 * lo:.1f}, {100 * hi:.1f}]")  # fmt: skip
    click.echo("\n".join(lines))


def _num(x: float | None) -> str:
    return "–" if x is None else f"{x:.2f}"


def _sweep_plan(
    sweep_file: Path, sc: Scenario, names: list[str | Variant], runs: int | None
) -> SweepPlan:
    """The sweep of ``--sweep`` on ``sc``, checked to take every variant's runs before
    anything runs."""
    from uavform.compare.sweep import variant_plan
    from uavform.sweep.spec import load_sweep

    plan = load_sweep(sweep_file, base_override=sc)
    for entry in names:
        try:
            variant_plan(plan, entry, runs)
        except ScenarioError as exc:
            name = entry if isinstance(entry, str) else entry.name
            raise ScenarioError(
                [f"error: {sweep_file}: variant {name}: {line.removeprefix('error: ')}"
                 for line in exc.lines]
            ) from None  # fmt: skip
    return plan

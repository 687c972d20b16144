"""The command line (the README), thin over the library.

Exit status: 0 done; 2 bad input (usage, scenario, ``--set``, output folder) with ``error: …``
lines on stderr and no traceback; 1 an unexpected failure. Progress is shown on a terminal.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from uavform.cli.compare import compare
from uavform.cli.first_run import pick_backend
from uavform.cli.options import controller_option, parse_controllers, parse_plugins, plugin_option
from uavform.cli.suite import suite, suite_report
from uavform.cli.sweep import sweep, sweep_report
from uavform.config.memory import RunTooLargeError
from uavform.config.scenario import (
    Scenario,
    ScenarioError,
    builtin_scenarios,
    dump_scenario,
    load_scenario,
    parse_override,
)
from uavform.controllers.contract import CommandError
from uavform.controllers.loader import ControllerLoadError, made_for
from uavform.engine.loop import simulate
from uavform.figures.workers import FigureWorkers
from uavform.output.folder import (
    check_output_folder,
    output_path_problem,
    rewrite_outputs,
    write_run_folder,
)
from uavform.replay import REPLAY_FILE, ReplayError, write_replay
from uavform.results.load import load_run
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.results.route_measures import ROUTE_METRICS
from uavform.results.run import Run, RunFolderError
from uavform.results.vehicle_measures import VEHICLE_METRICS
from uavform.results.verdict import verdict
from uavform.sweep.engines import EngineStartError

__all__ = ["app", "main"]

#: ``uavform animate`` choices, those of :mod:`uavform.figures.animate` (which loads matplotlib, so
#: it is imported only when the command runs; a test holds the two equal).
ANIMATION_FORMATS = ("gif", "mp4")
ANIMATION_VIEWS = ("top", "3d")

#: Metrics shown in the terminal summary after a run.
_SUMMARY = (
    "mean_control_accel",
    "speed_min",
    "speed_max",
    "initial_min_separation",
    "min_separation",
    "min_obstacle_clearance",
    "single_file_fraction",
    "single_file_windows",
)


class _InputError(Exception):
    """Bad user input: the lines are printed as they are and the exit status is 2."""

    def __init__(self, lines: list[str]):
        super().__init__("\n".join(lines))
        self.lines = lines


def _stderr() -> Console:
    return Console(stderr=True, highlight=False)


@contextmanager
def _progress(label: str) -> Iterator[Callable[[int, int], None] | None]:
    """A progress bar on a terminal (stderr), nothing otherwise."""
    console = _stderr()
    if not console.is_terminal:
        yield None
        return
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


def _check_out(path: Path) -> None:
    """Refuse (exit 2) an output file that could not be created, before any work is done."""
    problem = output_path_problem(path)
    if problem is not None:
        raise _InputError([f"error: --out: {problem}"])


def _load(scenario: str, sets: Sequence[str]) -> Scenario:
    try:
        overrides = dict(parse_override(s) for s in sets)
        return load_scenario(scenario, overrides)
    except ScenarioError as exc:
        raise _InputError(exc.lines) from None


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}"
    if isinstance(value, list):
        return ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in value) or "none"
    return "–" if value is None else str(value)


_SET_HELP = (
    "Override one scenario field, e.g. --set control.kp=6 or --set leader.start=[0,0,30]. "
    "VALUE is TOML (a bare word is a string); validated like the file. Repeatable."
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="uavform", prog_name="uavform")
def app() -> None:
    """uavform: multi-UAV formation flight in constrained spaces.

    Simulates the paper's virtual-leader controller (V-shape / single-file switching,
    APF obstacle avoidance, inter-UAV repulsion, speed bounds) and writes a run folder
    with the trajectory, metrics, a report and figures.
    """


@app.command()
@click.argument("scenario", default="paper")
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    help="Run folder to write (default: runs/<scenario name>). An existing folder is only "
    "replaced when it is a uavform run.",
)
@click.option("--set", "sets", multiple=True, metavar="SECTION.KEY=VALUE", help=_SET_HELP)
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures (faster).")
@click.option("--no-replay", is_flag=True, help="Skip replay.html, the interactive replay page.")
@click.option(
    "--record-every",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    metavar="M",
    help="Record every M-th sample (and the last) in trajectory.parquet; metrics still use "
    "every sample. For large swarms.",
)
@click.option(
    "--metrics-only",
    is_flag=True,
    help="Record no trajectory (an empty trajectory.parquet, no figures); metrics.json and "
    "report.md still come from every sample.",
)
@click.option(
    "--backend",
    type=click.Choice(["auto", "numpy", "numba"]),
    default="auto",
    show_default=True,
    help="Compute engine: numpy (the reference) or numba (compiled, the same numbers to 1e-12). "
    "auto: numba when it is installed, except a first small run while numba's kernels are not "
    "compiled yet: it flies on numpy while they compile in the background. Scenarios with "
    "[controller] variants or [disturbances], and --controller, run on numpy whatever is "
    "chosen (only it implements them).",
)
@controller_option()
@plugin_option("vehicle")
@plugin_option("world")
def run(
    scenario: str,
    out: Path | None,
    sets: tuple[str, ...],
    no_figures: bool,
    no_replay: bool,
    record_every: int,
    metrics_only: bool,
    backend: str,
    controller: str | None,
    vehicle: str | None,
    world: str | None,
) -> None:
    """Simulate SCENARIO (a built-in name or a TOML path; default: paper) and write its run
    folder: scenario.toml, trajectory.parquet, metrics.json, report.md, figures/, replay.html."""
    sc = _load(scenario, sets)
    spec = None if controller is None else parse_controllers([controller])[0]
    vehicle_spec, world_spec = parse_plugins(vehicle, world)
    folder = out if out is not None else Path("runs") / sc.name
    try:
        check_output_folder(folder)
    except RunFolderError as exc:
        raise _InputError([f"error: --out: {exc}"]) from None
    figures = not (no_figures or metrics_only)
    custom = spec is not None or vehicle_spec is not None or world_spec is not None
    engine = pick_backend(sc, backend, custom=custom)
    # the figure workers load matplotlib while this process simulates
    with FigureWorkers(None if figures else 1) as workers:
        with _progress(f"simulating {sc.name}") as bar:
            try:
                result = simulate(
                    sc,
                    progress=bar,
                    controller=made_for(spec, sc.controller.params),
                    vehicle=None if vehicle_spec is None else vehicle_spec.make(),
                    world=None if world_spec is None else world_spec.make(),
                    record_every=record_every,
                    metrics_only=metrics_only,
                    backend=engine,  # type: ignore[arg-type]
                )
            except RunTooLargeError as exc:
                raise _InputError(
                    [f"error: {exc.message(('--record-every M', '--metrics-only'))}"]
                ) from None
        with _progress("writing run folder and figures") as bar:
            try:
                write_run_folder(
                    result,
                    folder,
                    figures=figures,
                    replay=not (no_replay or metrics_only),
                    progress=bar,
                    workers=workers,
                )
            except OSError as exc:  # e.g. a full disk, or a folder that refuses new files
                raise _InputError([f"error: --out: {folder}: {exc.strerror or exc}"]) from None
    fault = result.fault
    if fault is not None:  # the folder holds what flew; the run is not a result
        report = folder / "report.md"
        whose = "" if spec is None or fault.source != "controller" else f" ({spec.label})"
        raise _InputError(
            [
                f"error: {sc.name}: {fault.text()}{whose}",
                f"wrote what flew to {folder}/ (report: {report})",
            ]
        )
    _print_summary(result.metrics(), sc, folder)


def _print_summary(metrics: dict[str, Any], sc: Scenario, folder: Path) -> None:
    """The run's summary table, its verdict and where its folder is."""
    table = Table(title=f"{sc.name}: {sc.steps + 1} samples × {sc.formation.count} UAVs")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for key in _SUMMARY:
        name, unit = METRIC_DESCRIPTIONS[key]
        table.add_row(name, _fmt(metrics[key]), unit)
    for key, (name, unit) in {**ROUTE_METRICS, **VEHICLE_METRICS}.items():  # if it has them
        if key in metrics:
            table.add_row(name, _fmt(metrics[key]), unit)
    console = Console(highlight=False)
    console.print(table)
    judged = verdict(metrics, sc)
    style = "green" if judged.ok else "bold red"
    console.print(f"[{style}]{'✓' if judged.ok else '✗'} {judged.text()}[/{style}]")
    page = f", replay: {folder / REPLAY_FILE}" if (folder / REPLAY_FILE).is_file() else ""
    console.print(f"wrote {folder}/ (report: {folder / 'report.md'}{page})")


@app.command()
def scenarios() -> None:
    """List the built-in scenarios with their descriptions."""
    table = Table(title="built-in scenarios (use the name with `uavform run NAME`)")
    table.add_column("name")
    table.add_column("description")
    for name, description in builtin_scenarios().items():
        table.add_row(name, description)
    Console(highlight=False).print(table)


@app.command()
@click.argument("scenario")
@click.option("--set", "sets", multiple=True, metavar="SECTION.KEY=VALUE", help=_SET_HELP)
def show(scenario: str, sets: tuple[str, ...]) -> None:
    """Print SCENARIO fully resolved (every default written out; the optional sections only when
    set) as TOML."""
    click.echo(dump_scenario(_load(scenario, sets)), nl=False)


@app.command()
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--no-figures", is_flag=True, help="Rewrite report.md and metrics.json only.")
def report(run_dir: Path, no_figures: bool) -> None:
    """Draw the figures and report.md of RUN_DIR again, from its saved trajectory."""
    try:
        with _progress("drawing figures") as bar:
            redrawn = rewrite_outputs(run_dir, figures=not no_figures, progress=bar)
    except RunFolderError as exc:
        raise _InputError(
            [
                line if line.startswith("error:") else f"error: {line}"
                for line in str(exc).splitlines()
            ]
        ) from None
    drew = not no_figures and len(redrawn.t) > 0
    click.echo(f"rewrote {run_dir}/report.md" + (" and figures/" if drew else ""))


def _saved_run(run_dir: Path) -> Run:
    try:
        return load_run(run_dir)
    except RunFolderError as exc:
        raise _InputError(
            [
                line if line.startswith("error:") else f"error: {line}"
                for line in str(exc).splitlines()
            ]
        ) from None


@app.command()
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option(
    "--out",
    type=click.Path(path_type=Path, dir_okay=False),
    help=f"Page to write (default: RUN_DIR/{REPLAY_FILE}).",
)
def replay(run_dir: Path, out: Path | None) -> None:
    """Write the interactive replay page of RUN_DIR again (one offline HTML file)."""
    target = out if out is not None else run_dir / REPLAY_FILE
    run = _saved_run(run_dir)
    _check_out(target)
    try:
        path = write_replay(run, target)
    except (ReplayError, ValueError) as exc:
        raise _InputError([f"error: {run_dir}: {exc}"]) from None
    except OSError as exc:
        raise _InputError([f"error: --out: {target}: {exc.strerror or exc}"]) from None
    click.echo(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")


@app.command()
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(ANIMATION_FORMATS),
    help="gif (Pillow) or mp4 (needs ffmpeg: the [video] extra). Default: from --out, else gif.",
)
@click.option("--view", type=click.Choice(ANIMATION_VIEWS), default="top", show_default=True)
@click.option("--fps", type=click.IntRange(1, 60), default=12, show_default=True)
@click.option(
    "--speed",
    type=click.FloatRange(min=0, min_open=True, max=1000),
    default=2.0,
    show_default=True,
    help="Simulated seconds per second of animation.",
)
@click.option(
    "--follow/--whole",
    default=True,
    show_default=True,
    help="A window that moves with the leader, or the whole run at once.",
)
@click.option("--dpi", type=click.IntRange(30, 300), default=100, show_default=True)
@click.option(
    "--out",
    type=click.Path(path_type=Path, dir_okay=False),
    help="File to write (default: RUN_DIR/animation_<view>.<format>).",
)
def animate(
    run_dir: Path,
    fmt: str | None,
    view: str,
    fps: int,
    speed: float,
    follow: bool,
    dpi: int,
    out: Path | None,
) -> None:
    """Animate RUN_DIR as a GIF or MP4 (matplotlib), for slides and papers."""
    if out is not None:
        suffix = out.suffix.lower().lstrip(".")
        fmt = fmt or (suffix if suffix in ANIMATION_FORMATS else None)
        if fmt is None or suffix != fmt:
            want = f".{fmt}" if fmt else " or ".join(f".{f}" for f in ANIMATION_FORMATS)
            raise click.BadParameter(f"{str(out)!r} must end in {want}", param_hint="'--out'")
    fmt = fmt or "gif"
    from uavform.figures.animate import (  # matplotlib: only when used
        AnimationError,
        write_animation,
    )

    run = _saved_run(run_dir)
    path = out if out is not None else run_dir / f"animation_{view}.{fmt}"
    _check_out(path)
    try:
        with _progress(f"animating {run.scenario.name}") as bar:
            write_animation(
                run, path, fmt=fmt, view=view, fps=fps, speed=speed,  # type: ignore[arg-type]
                follow=follow, dpi=dpi, progress=bar,
            )  # fmt: skip
    except AnimationError as exc:
        raise _InputError([f"error: {exc}"]) from None
    except OSError as exc:
        raise _InputError([f"error: --out: {path}: {exc.strerror or exc}"]) from None
    click.echo(f"wrote {path}")


app.add_command(sweep)  # the sweep commands live in their package, uavform.cli.sweep
app.add_command(sweep_report)
app.add_command(compare)  # uavform.cli.compare
app.add_command(suite)  # uavform.cli.suite
app.add_command(suite_report)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        app.main(args, prog_name="uavform", standalone_mode=False)
    except (_InputError, ScenarioError) as exc:
        for line in exc.lines:
            print(line, file=sys.stderr)
        return 2
    except ControllerLoadError as exc:
        print(exc, file=sys.stderr)
        return 2
    except EngineStartError as exc:  # e.g. a script without a __main__ guard
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except CommandError as exc:  # a plug-in controller's answer the engine cannot fly
        print(f"error: --controller: {exc}", file=sys.stderr)
        return 2
    except RunTooLargeError as exc:  # a run that cannot fit in memory (compare, an inline sweep)
        print(f"error: {exc.message()}", file=sys.stderr)
        return 2
    except click.exceptions.UsageError as exc:
        print(f"error: {exc.format_message()}", file=sys.stderr)
        if exc.ctx is not None:
            print(exc.ctx.get_usage(), file=sys.stderr)
            print(f"Try '{exc.ctx.command_path} --help' for help.", file=sys.stderr)
        return 2
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except click.exceptions.Abort:
        print("error: aborted", file=sys.stderr)
        return 1
    except click.ClickException as exc:
        print(f"error: {exc.format_message()}", file=sys.stderr)
        return exc.exit_code
    except Exception as exc:  # any other failure is a bug: say so, with the traceback
        traceback.print_exc(file=sys.stderr)
        print(f"error: unexpected failure: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    return 0

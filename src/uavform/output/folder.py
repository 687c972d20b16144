"""The run folder of docs/outputs.md, written complete or not at all.

Contract: :func:`write_run_folder` writes every file into a temporary sibling and renames it
into place, so a crash leaves either the old folder or the new one, never a half-written run.
An existing folder is replaced only when it is a uavform run (or empty).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from uavform.config.scenario import dump_scenario
from uavform.figures.workers import FigureWorkers
from uavform.replay import REPLAY_FILE, write_replay
from uavform.results.load import load_run
from uavform.results.report import render_report
from uavform.results.run import Run, RunFolderError

__all__ = [
    "RUN_FILES",
    "check_output_folder",
    "is_run_folder",
    "output_path_problem",
    "rewrite_outputs",
    "write_run_folder",
]

#: The files whose presence marks a folder as a uavform run.
RUN_FILES = ("scenario.toml", "trajectory.parquet", "metrics.json")

Progress = Callable[[int, int], None]


def is_run_folder(path: Path) -> bool:
    """True when ``path`` is a folder holding the files of a uavform run."""
    return path.is_dir() and all((path / f).is_file() for f in RUN_FILES)


def output_path_problem(path: Path) -> str | None:
    """Why a file or folder could not be created at ``path``, or ``None``: the nearest
    existing ancestor of ``path`` must be a folder this process may write in."""
    ancestor = Path(path).absolute().parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        return f"{path}: {ancestor} is not a folder"
    if not os.access(ancestor, os.W_OK | os.X_OK):
        return f"{path}: {ancestor} is not writable"
    return None


def check_output_folder(path: Path) -> None:
    """Raise :class:`RunFolderError` unless a run may be written at ``path``.

    Allowed: a path that does not exist (under a writable folder), an empty folder, or an
    existing uavform run.
    """
    problem = output_path_problem(path)
    if problem is not None:
        raise RunFolderError(problem)
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"{path}: exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not is_run_folder(path):
        raise RunFolderError(
            f"{path}: exists and is not a uavform run; refusing to replace it (choose --out)"
        )


def _write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def _write_derived(
    run: Run,
    folder: Path,
    figures: bool,
    progress: Progress | None,
    replay: bool = False,
    workers: FigureWorkers | None = None,
) -> None:
    """metrics.json, report.md, figures/ and replay.html: everything computed from the run.

    ``workers`` draw the figures (default: a pool made here, see :class:`FigureWorkers`)
    while this process writes the page and the report."""
    figures = figures and len(run.t) > 0  # a metrics-only run has no samples to draw
    metrics = run.metrics()
    provenance = {} if run.provenance is None else {"provenance": run.provenance}
    _write_json(folder / "metrics.json", {**metrics, **provenance})
    with contextlib.ExitStack() as stack:
        # the workers (which hold matplotlib for the colours) draw and write the page while
        # this process writes the report
        pool = workers if workers is not None else stack.enter_context(FigureWorkers())
        pending = pool.start(run, folder / "figures") if figures else None
        page = None
        if replay and len(run.t) > 0:
            page = pool.call(write_replay, run, folder / REPLAY_FILE, metrics)
        (folder / "report.md").write_text(
            render_report(run, metrics, figures=figures), encoding="utf-8"
        )
        if page is not None:
            page()
        if pending is not None:
            pending.wait(progress)


def _swap_into_place(tmp: Path, path: Path) -> None:
    if path.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
        os.replace(path, old / path.name)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)


def write_run_folder(
    run: Run,
    path: str | Path,
    *,
    figures: bool = True,
    replay: bool = True,
    progress: Progress | None = None,
    workers: FigureWorkers | None = None,
) -> Path:
    """Write the complete run folder (docs/outputs.md) for ``run`` at ``path``, atomically.

    ``figures`` draws ``figures/``; ``replay`` writes ``replay.html`` (both need recorded
    samples). ``progress(done, total)`` is called as figures are drawn, by ``workers`` when
    given (start them before simulating: they load matplotlib meanwhile). Returns ``path``. Raises
    :class:`RunFolderError` (and writes nothing) when ``path`` may not be replaced.
    """
    path = Path(path)
    check_output_folder(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
    try:
        (tmp / "scenario.toml").write_text(dump_scenario(run.scenario), encoding="utf-8")
        pq.write_table(run.to_table(), tmp / "trajectory.parquet")
        _write_derived(run, tmp, figures, progress, replay, workers)
        _swap_into_place(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path


def rewrite_outputs(path: Path, *, figures: bool = True, progress: Progress | None = None) -> Run:
    """Redraw ``metrics.json``, ``report.md`` and ``figures/`` of the saved run at ``path``.

    The recorded files are read, not recomputed; the new outputs replace the old ones only
    once all of them are written. Raises :class:`RunFolderError` when ``path`` is no run.
    """
    run = load_run(path)
    figures = figures and len(run.t) > 0
    tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=path))
    try:
        _write_derived(run, tmp, figures, progress)
        for name in ("metrics.json", "report.md"):
            os.replace(tmp / name, path / name)
        if figures:
            _swap_into_place(tmp / "figures", path / "figures")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return run

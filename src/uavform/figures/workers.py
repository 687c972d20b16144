"""Worker processes that draw a run's figures, started before the run exists.

Contract: :class:`FigureWorkers` forks up to two processes that import matplotlib and
:mod:`uavform.figures.plots` while the caller is still simulating; :meth:`FigureWorkers.draw` then
hands them the finished run, one figure per task, and returns the written paths. This module
imports no matplotlib itself, so a caller that draws only through the workers never pays for
that import on its own critical path. Where ``fork`` is unavailable (or one core only), the
figures are drawn in the calling process. The PNG files are byte for byte those that
:func:`save_figures` writes.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from types import TracebackType
from typing import Any, TypeVar

from uavform.results.report import FIGURE_CAPTIONS
from uavform.results.run import Run

T = TypeVar("T")

__all__ = [
    "FigureWorkers",
    "PendingFigures",
    "figure_stems",
    "figure_worker_count",
    "save_figures",
]


def figure_stems(run: Run) -> list[str]:
    """The figures drawn for ``run``: those of docs/outputs.md
    (:data:`uavform.figures.plots.FIGURES`, whose
    captions :data:`~uavform.results.report.FIGURE_CAPTIONS` lists in the same order), then
    ``disturbances`` when ``run`` has a disturbance trace and ``vehicle`` when it has an
    attitude (a ``[vehicle]`` other than the point mass)."""
    extra = [
        *(["disturbances"] if run.disturbance is not None else []),
        *(["vehicle"] if run.attitude is not None and run.thrust is not None else []),
    ]
    return [*FIGURE_CAPTIONS, *extra]


def figure_worker_count(requested: int | None = None) -> int:
    """Processes to draw with: ``requested`` (at least 1), else one per core up to 2 where
    ``fork`` exists (a forked worker starts at once; elsewhere starting one costs more than
    the figures it would draw), else 1 (draw in this process)."""
    if requested is not None:
        return max(1, requested)
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return min(2, os.cpu_count() or 1)


def _warm() -> None:
    """Worker start-up: load matplotlib and the figure code before any task arrives."""
    import uavform.figures.plots  # noqa: F401


def _draw_one(run: Run, stem: str, path: Path) -> Path:
    from uavform.figures.plots import save_figure

    return save_figure(run, stem, path)


class FigureWorkers:
    """A pool of figure-drawing processes (a context manager; ``workers`` as in
    :func:`figure_worker_count`). Create it early, :meth:`draw` later, leave it to stop them."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = figure_worker_count(workers)
        self._pool: ProcessPoolExecutor | None = None
        if self.workers > 1:
            ctx = multiprocessing.get_context("fork")
            self._pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_warm)
            self._pool.submit(os.getpid)  # a fork pool starts every worker at its first task

    def __enter__(self) -> FigureWorkers:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers (waits for running tasks; pending ones are cancelled)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def call(self, fn: Callable[..., T], *args: Any) -> Callable[[], T]:
        """Run ``fn(*args)`` in a worker (here, at once, without workers); the returned
        function waits for and returns its result. ``fn`` must be importable by name."""
        if self._pool is None:
            result = fn(*args)
            return lambda: result
        return self._pool.submit(fn, *args).result

    def start(self, run: Run, folder: Path) -> PendingFigures:
        """Begin drawing every figure of ``run`` as ``folder/<stem>.png`` (folder created);
        :meth:`PendingFigures.wait` finishes. With no workers, nothing is drawn until then."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        stems = figure_stems(run)
        paths = [folder / f"{stem}.png" for stem in stems]
        if self._pool is None:
            return PendingFigures(paths, [], run, stems)
        jobs = [self._pool.submit(_draw_one, run, stem, path)
                for stem, path in zip(stems, paths, strict=True)]  # fmt: skip
        return PendingFigures(paths, jobs, run, stems)

    def draw(
        self, run: Run, folder: Path, progress: Callable[[int, int], None] | None = None
    ) -> list[Path]:
        """Write every figure of ``run`` as ``folder/<stem>.png`` (folder created); returns
        the paths in :func:`figure_stems` order. ``progress(done, total)`` is called after
        each figure. A figure that fails raises here."""
        return self.start(run, folder).wait(progress)


class PendingFigures:
    """Figures being drawn (see :meth:`FigureWorkers.start`)."""

    def __init__(
        self, paths: list[Path], jobs: list[Future[Path]], run: Run, stems: list[str]
    ) -> None:
        self.paths, self._jobs, self._run, self._stems = paths, jobs, run, stems

    def wait(self, progress: Callable[[int, int], None] | None = None) -> list[Path]:
        """Finish (drawing here when there are no workers); ``progress(done, total)`` after
        each figure. Returns the paths in :func:`figure_stems` order; a failed figure raises."""
        total = len(self.paths)
        if not self._jobs:
            for n, (stem, path) in enumerate(zip(self._stems, self.paths, strict=True), 1):
                _draw_one(self._run, stem, path)
                if progress is not None:
                    progress(n, total)
            return self.paths
        for n, job in enumerate(as_completed(self._jobs), start=1):
            job.result()
            if progress is not None:
                progress(n, total)
        return self.paths


def save_figures(
    run: Run,
    folder: Path,
    progress: Callable[[int, int], None] | None = None,
    *,
    workers: int | None = None,
) -> list[Path]:
    """Write every figure of ``run`` (:func:`~uavform.figures.workers.figure_stems`) as
    ``folder/<stem>.png`` (folder created).

    ``workers`` processes draw them (default: up to 2 where ``fork`` exists, see
    :class:`uavform.figures.workers.FigureWorkers`; 1 draws here). ``progress``, when given,
    is called as ``progress(done, total)`` after each figure. Returns the written paths, in
    :func:`~uavform.figures.workers.figure_stems` order. A figure that fails raises here.
    """
    with FigureWorkers(workers) as pool:
        return pool.draw(run, folder, progress)

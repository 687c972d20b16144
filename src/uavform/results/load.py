"""Reading a run folder back: the exact recorded arrays, the scenario and the measures.

Contract: :func:`load_run` reads ``scenario.toml``, ``trajectory.parquet`` and
``metrics.json`` of a run folder into a :class:`~uavform.results.run.Run`; the measures are
recomputed from the samples when ``metrics.json`` is missing or unreadable.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from uavform.config.scenario import ScenarioError, load_scenario
from uavform.results.metrics import compute_metrics
from uavform.results.run import Run, RunFolderError

__all__ = ["load_run"]


def load_run(folder: str | Path) -> Run:
    """Read a run folder written by :func:`uavform.output.folder.write_run_folder`: the exact
    recorded arrays and scenario.

    Raises :class:`RunFolderError` when ``folder`` is not a readable uavform run.
    """
    folder = Path(folder)
    scen, traj = folder / "scenario.toml", folder / "trajectory.parquet"
    if not (scen.is_file() and traj.is_file()):
        raise RunFolderError(
            f"{folder}: not a uavform run (needs scenario.toml and trajectory.parquet)"
        )
    try:
        scenario = load_scenario(scen)
    except ScenarioError as exc:
        raise RunFolderError(str(exc)) from None
    try:
        table = pq.read_table(traj)
    except (OSError, pa.ArrowException) as exc:
        raise RunFolderError(f"{traj}: cannot read: {exc}") from None
    metrics_file = folder / "metrics.json"
    try:
        summary = json.loads(metrics_file.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = None  # metrics.json is derived: recompute it from the samples
    provenance = None
    if isinstance(summary, dict):  # what produced the run, kept apart from the measures
        found = summary.pop("provenance", None)
        provenance = found if isinstance(found, dict) else None
    run = Run.from_table(table, scenario, summary, provenance)
    if summary is None:
        run = dataclasses.replace(run, summary=compute_metrics(run))
    return run

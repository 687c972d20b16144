"""Every engine gives the same table: this process, local worker processes, a Dask cluster."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import pytest

from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.sweep.engines import DaskEngine, Engine, InlineEngine, LocalEngine
from uavform.sweep.runner import open_store, run_sweep
from uavform.sweep.spec import SweepPlan, load_sweep
from uavform.sweep.store import read_runs

STUDY = """
    base = "paper"
    samples = 4
    seed = 21
    [set]
    "simulation.duration" = 2.0
    [grid]
    "control.k_obs" = [1000.0, 3000.0]
    [obstacles]
    generator = "gap"
    count = [1, 2]
    width = [10.0, 20.0]
    region = [[30.0, -5.0], [60.0, 5.0]]
"""


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> SweepPlan:
    path = tmp_path_factory.mktemp("engines") / "study.toml"
    path.write_text(textwrap.dedent(STUDY), encoding="utf-8")
    return load_sweep(path)


def _table(plan: SweepPlan, db: Path, engine: Engine) -> dict[str, dict[str, Any]]:
    with engine, open_store(plan, db) as store:
        result = run_sweep(plan, store, engine, batch_size=3, backend="numpy")
    assert (result.tally.done, result.tally.failed) == (8, 0)
    rows = read_runs(db)
    assert len(rows) == len(plan.runs)
    return {r["run_id"]: {k: r[k] for k in (*METRIC_DESCRIPTIONS, "scenario")} for r in rows}


@pytest.fixture(scope="module")
def inline(plan: SweepPlan) -> dict[str, dict[str, Any]]:
    return _table(plan, plan.path.with_name("inline.sqlite"), InlineEngine())


def test_local_processes_match_this_process(plan: SweepPlan, inline: Any) -> None:
    assert _table(plan, plan.path.with_name("local.sqlite"), LocalEngine(2)) == inline


def test_dask_local_cluster_matches_this_process(plan: SweepPlan, inline: Any) -> None:
    engine = DaskEngine(None, 2)
    assert engine.workers == 2 and engine.address.startswith("tcp://127.0.0.1:")
    assert _table(plan, plan.path.with_name("dask.sqlite"), engine) == inline

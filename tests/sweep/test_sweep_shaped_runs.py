"""Each example sweep of a generator beyond spheres runs: on local worker processes (every
generator) and on a Dask cluster (one), shortened to two 3 s runs; the runs stored are the
scenarios planned, with the generator's shapes."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

import pytest

from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.sweep.engines import DaskEngine, Engine, LocalEngine
from uavform.sweep.runner import open_store, run_sweep
from uavform.sweep.spec import SweepPlan, load_sweep
from uavform.sweep.store import read_runs

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: Example file → the shapes its generator makes.
SHAPED = {
    "sweep-urban.toml": {"box"},
    "sweep-canyon.toml": {"wall"},
    "sweep-gap-walls.toml": {"wall"},
    "sweep-crossing.toml": {"sphere"},
    "sweep-poles.toml": {"cylinder"},
    "sweep-routes.toml": {"cylinder"},
}


def _short(name: str, tmp_path: Path) -> SweepPlan:
    text = (EXAMPLES / name).read_text(encoding="utf-8")
    text = re.sub(r"(?m)^samples = \d+", "samples = 2", text)
    text = re.sub(r'(?m)^"simulation.duration" = [\d.]+', '"simulation.duration" = 3.0', text)
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    plan = load_sweep(path)
    assert len(plan.runs) == 2
    return plan


def _table(plan: SweepPlan, db: Path, engine: Engine) -> dict[str, dict[str, Any]]:
    with engine, open_store(plan, db) as store:
        result = run_sweep(plan, store, engine, batch_size=1, backend="auto")
    assert (result.tally.done, result.tally.failed) == (2, 0)
    rows = read_runs(db)
    assert {r["run_id"] for r in rows} == {r.run_id for r in plan.runs}
    assert {r["scenario"] for r in rows} == {r.toml for r in plan.runs}
    return {r["run_id"]: {k: r[k] for k in (*METRIC_DESCRIPTIONS, "backend")} for r in rows}


@pytest.mark.parametrize("name", SHAPED, ids=[n.removesuffix(".toml") for n in SHAPED])
def test_example_sweep_runs_on_local_workers(name: str, tmp_path: Path) -> None:
    plan = _short(name, tmp_path)
    for run in plan.runs:
        shapes = {o.get("shape", "sphere") for o in tomllib.loads(run.toml)["obstacles"]}
        assert shapes == SHAPED[name]
    _table(plan, tmp_path / "local.sqlite", LocalEngine(2))
    for row in read_runs(tmp_path / "local.sqlite"):  # the count recorded is the count made
        made = len(tomllib.loads(row["scenario"])["obstacles"])
        assert row["params"]["obstacles.count"] == made > 0


def test_canyon_sweep_on_dask_matches_local(tmp_path: Path) -> None:
    plan = _short("sweep-canyon.toml", tmp_path)
    local = _table(plan, tmp_path / "local.sqlite", LocalEngine(2))
    assert _table(plan, tmp_path / "dask.sqlite", DaskEngine(None, 2)) == local

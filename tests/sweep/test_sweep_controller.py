"""A user's controller through a sweep: this process, local workers and a Dask cluster give
the same rows, each row names the controller, and the file need not exist on the workers."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavform.cli.main import main
from uavform.controllers import ControllerSpec
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.sweep.engines import DaskEngine, Engine, InlineEngine, LocalEngine
from uavform.sweep.runner import open_store, run_sweep
from uavform.sweep.spec import SweepPlan, load_sweep
from uavform.sweep.store import read_runs

STUDY = """
    base = "paper"
    samples = 3
    seed = 5
    [set]
    "simulation.duration" = 1.5
    [obstacles]
    generator = "forest"
    count = [2, 4]
    radius = [3.0, 6.0]
    region = [[40.0, -30.0], [120.0, 30.0]]
"""

CONTROLLER = '''
import numpy as np
import uavform
from uavform.controllers import Command


class Damped(uavform.Controller):
    """Tracks its slot, half as stiff as the paper's gains say."""

    name = "damped"

    def command(self, obs, ref):
        P = self.setup.params
        desired = obs.leader_position + ref.offset
        u = 0.5 * P.kp[:, None, None] * (desired - obs.position) + P.kv[:, None, None] * (
            obs.leader_velocity - obs.velocity
        )
        return Command(accel=u)
'''


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> tuple[SweepPlan, ControllerSpec]:
    folder = tmp_path_factory.mktemp("user-sweep")
    (folder / "study.toml").write_text(textwrap.dedent(STUDY), encoding="utf-8")
    (folder / "damped.py").write_text(CONTROLLER, encoding="utf-8")
    spec = ControllerSpec.parse(f"{folder / 'damped.py'}:Damped")
    (folder / "damped.py").unlink()  # the spec carries the source: workers need no file
    return load_sweep(folder / "study.toml"), spec


def _rows(plan: SweepPlan, spec: ControllerSpec, db: Path, engine: Engine) -> dict[str, Any]:
    with engine, open_store(plan, db) as store:
        result = run_sweep(plan, store, engine, batch_size=2, backend="numpy", controller=spec)
    assert (result.tally.done, result.tally.failed) == (3, 0)
    rows = read_runs(db)
    assert {r["controller"] for r in rows} == {"damped"}
    return {r["run_id"]: {k: r[k] for k in METRIC_DESCRIPTIONS} for r in rows}


def test_every_engine_flies_the_users_controller_alike(setup: Any) -> None:
    plan, spec = setup
    here = _rows(plan, spec, plan.path.with_name("inline.sqlite"), InlineEngine())
    local = _rows(plan, spec, plan.path.with_name("local.sqlite"), LocalEngine(2))
    dask = _rows(plan, spec, plan.path.with_name("dask.sqlite"), DaskEngine(None, 2))
    assert here == local == dask
    paper = plan.path.with_name("paper.sqlite")
    with InlineEngine() as engine, open_store(plan, paper) as store:
        run_sweep(plan, store, engine, batch_size=2, backend="numpy")
    theirs = {r["run_id"]: r["mean_control_accel"] for r in read_runs(paper)}
    ours = {k: v["mean_control_accel"] for k, v in here.items()}
    assert not np.allclose(sorted(theirs.values()), sorted(ours.values()))


def test_the_sweep_command_gives_the_controller_its_own_database(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("study.toml").write_text(textwrap.dedent(STUDY), encoding="utf-8")
    Path("damped.py").write_text(CONTROLLER, encoding="utf-8")
    args = ["sweep", "study.toml", "--engine", "inline", "--controller", "damped.py:Damped"]
    assert main(args) == 0
    assert Path("study.Damped.sqlite").is_file() and not Path("study.sqlite").exists()
    assert main(["sweep", "study.toml", "--controller", "nowhere.py:Damped"]) == 2

"""A user's controller through a sweep: this process, local workers and a Dask cluster give
the same rows, each row names the controller, and the file need not exist on the workers; a
database holds one controller's runs (another, or another version of its file, is refused),
and its report names it and reruns its runs with it."""

from __future__ import annotations

import json
import re
import shlex
import shutil
import sqlite3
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
from uavform.sweep.store import StoreError, read_runs, read_sweep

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


def _files_in(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``folder`` as the working folder, with ``study.toml`` and ``damped.py`` in it."""
    monkeypatch.chdir(folder)
    Path("study.toml").write_text(textwrap.dedent(STUDY), encoding="utf-8")
    Path("damped.py").write_text(CONTROLLER, encoding="utf-8")


def _rows(plan: SweepPlan, spec: ControllerSpec, db: Path, engine: Engine) -> dict[str, Any]:
    with engine, open_store(plan, db, controller=spec) as store:
        result = run_sweep(plan, store, engine, batch_size=2, backend="numpy", controller=spec)
    assert (result.tally.done, result.tally.failed) == (3, 0)
    rows = read_runs(db)
    assert {r["controller"] for r in rows} == {"damped"}
    assert {r["controller_source"] for r in rows} == {spec.source_sha256}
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
    _files_in(tmp_path, monkeypatch)
    args = ["sweep", "study.toml", "--engine", "inline", "--controller", "damped.py:Damped"]
    assert main(args) == 0
    assert Path("study.Damped.sqlite").is_file() and not Path("study.sqlite").exists()
    assert main(["sweep", "study.toml", "--controller", "nowhere.py:Damped"]) == 2


def _error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    return err[-1] if err else ""


def test_a_database_holds_one_controllers_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _files_in(tmp_path, monkeypatch)
    base = ["sweep", "study.toml", "--engine", "inline", "--db", "x.sqlite"]
    mine = [*base, "--controller", "damped.py:Damped"]
    assert main(mine) == 0
    before = read_runs("x.sqlite")
    capsys.readouterr()
    # the built-in controller into the same database: refused, before any run
    assert main(base) == 2
    line = _error_line(capsys)
    assert line.startswith("error: --db: x.sqlite: holds the runs of Damped of damped.py")
    assert "this command flies the built-in controller" in line
    # the same name, other code: refused too
    Path("damped.py").write_text(CONTROLLER.replace("0.5 *", "0.6 *"), encoding="utf-8")
    assert main(mine) == 2
    assert "holds the runs of Damped of damped.py (source sha256" in _error_line(capsys)
    assert read_runs("x.sqlite") == before  # nothing written by the refused commands
    # the file as it was: a resume, and the Python API refuses a mix as well
    Path("damped.py").write_text(CONTROLLER, encoding="utf-8")
    assert main(mine) == 0
    assert "already done" in capsys.readouterr().out
    plan = load_sweep(Path("study.toml"))
    with pytest.raises(StoreError, match="holds the runs of Damped"):
        open_store(plan, Path("x.sqlite"))
    spec = ControllerSpec.parse("damped.py:Damped")
    with (
        InlineEngine() as engine,
        open_store(plan, Path("x.sqlite"), controller=spec) as store,
        pytest.raises(StoreError, match="not of the built-in controller"),
    ):
        run_sweep(plan, store, engine, backend="numpy")  # the store's controller left out
    # and the other way round: a database of the built-in controller refuses a user's
    assert main([*base[:-1], "paper.sqlite"]) == 0
    assert main([*base[:-1], "paper.sqlite", "--controller", "damped.py:Damped"]) == 2
    assert "holds the runs of the built-in controller" in _error_line(capsys)


def test_a_database_made_before_identities_were_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _files_in(tmp_path, monkeypatch)
    base = ["sweep", "study.toml", "--engine", "inline", "--backend", "numpy", "--runs", "2"]
    assert main([*base, "--db", "old.sqlite"]) == 0
    assert main([*base, "--db", "theirs.sqlite", "--controller", "damped.py:Damped"]) == 0
    for db in ("old.sqlite", "theirs.sqlite"):  # as an earlier uavform wrote them
        with sqlite3.connect(db) as conn:
            conn.execute("ALTER TABLE sweep DROP COLUMN entrant")
    capsys.readouterr()
    # built-in runs (their provenance says so): the built-in controller resumes them
    assert main(["sweep", "study.toml", "--engine", "inline", "--db", "old.sqlite"]) == 0
    assert read_sweep("old.sqlite")["entrant"]["controller"] == "paper"
    # a user's runs whose source was never kept: no controller may add to them
    assert main(["sweep", "study.toml", "--db", "theirs.sqlite", "--controller",
                 "damped.py:Damped"]) == 2  # fmt: skip
    assert "recorded before" not in (line := _error_line(capsys))
    assert "holds the runs of damped of a file not recorded" in line


def test_the_report_names_the_controller_and_its_reruns_fly_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _files_in(tmp_path, monkeypatch)
    sweep_args = ["sweep", "study.toml", "--engine", "inline", "--controller", "damped.py:Damped"]
    assert main(sweep_args) == 0
    assert main(["sweep-report", "study.Damped.sqlite", "--worst", "1", "--no-export"]) == 0
    report = Path("study.Damped-report/report.md").read_text(encoding="utf-8")
    assert "Flown by `Damped` of `damped.py` (source sha256" in report
    rerun = re.search(
        r"`(uavform run scenarios/\S+ --controller damped.py:Damped --out \S+)`", report
    )
    assert rerun is not None
    monkeypatch.chdir("study.Damped-report")
    shutil.copy(tmp_path / "damped.py", "damped.py")
    words = shlex.split(rerun.group(1))
    assert main([*words[1:], "--no-figures", "--no-replay"]) == 0
    metrics = json.loads((Path(words[-1]) / "metrics.json").read_text(encoding="utf-8"))
    row = {r["run_id"]: r for r in read_runs(tmp_path / "study.Damped.sqlite")}[
        Path(words[-1]).name
    ]
    assert metrics["provenance"]["controller"] == "damped"
    assert metrics["provenance"]["controller_source"] == row["controller_source"] is not None
    for key in ("min_separation", "min_obstacle_clearance", "mean_control_accel", "stalls"):
        assert metrics[key] == row[key], key

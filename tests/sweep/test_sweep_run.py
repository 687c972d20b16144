"""Running a sweep into its database: rows, failures, resume, the report and the commands."""

from __future__ import annotations

import json
import sqlite3
import textwrap
from pathlib import Path
from typing import Any

import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

import uavform
import uavform.sweep.engines as engines
from uavform import ScenarioError, load_scenario, simulate
from uavform.cli.main import main
from uavform.cli.sweep import sweep as sweep_command
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.results.provenance import PAPER_CONTROLLER, PROVENANCE_KEYS, source_revision
from uavform.sweep.criteria import judge, wilson
from uavform.sweep.engines import MAX_ATTEMPTS, Batch, InlineEngine
from uavform.sweep.report import write_report
from uavform.sweep.runner import make_batches, open_store, run_sweep
from uavform.sweep.spec import SweepPlan, load_sweep
from uavform.sweep.store import StoreError, read_runs, read_sweep

STUDY = """
    base = "paper"
    samples = 3
    seed = 5
    [set]
    "simulation.duration" = 2.0
    [grid]
    "control.kp" = [5.0, 7.5]
    [random]
    "leader.speed_ref" = { uniform = [22.0, 28.0] }
    [obstacles]
    generator = "forest"
    count = [2, 5]
    radius = [3.0, 6.0]
    region = [[30.0, -30.0], [80.0, 30.0]]
"""


@pytest.fixture()
def plan(tmp_path: Path) -> SweepPlan:
    path = tmp_path / "study.toml"
    path.write_text(textwrap.dedent(STUDY), encoding="utf-8")
    return load_sweep(path)


def _run(plan: SweepPlan, db: Path, engine: engines.Engine | None = None, batch: int = 4) -> Any:
    with open_store(plan, db) as store:
        return run_sweep(plan, store, engine or InlineEngine(), batch_size=batch, backend="numpy")


def _metrics(db: Path) -> dict[str, dict[str, Any]]:
    return {r["run_id"]: {k: r[k] for k in METRIC_DESCRIPTIONS} for r in read_runs(db)}


def test_every_run_gets_a_row_with_every_metric(plan: SweepPlan, tmp_path: Path) -> None:
    db = tmp_path / "r.sqlite"
    result = _run(plan, db)
    assert (result.tally.done, result.tally.failed, result.tally.skipped) == (6, 0, 0)
    rows = read_runs(db)
    assert [r["run_id"] for r in rows] == [r.run_id for r in plan.runs]
    for row, spec in zip(rows, plan.runs, strict=True):
        assert row["status"] == "done" and row["error"] is None and row["wall_time_s"] > 0
        assert (row["grid_point"], row["sample"]) == (spec.grid_point, spec.sample)
        assert row["params"] == spec.params and row["scenario"] == spec.toml
        alone = simulate(spec.scenario, metrics_only=True, backend="numpy").metrics()
        assert {k: row[k] for k in METRIC_DESCRIPTIONS} == alone
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        cols = {r[1]: r[2] for r in conn.execute("PRAGMA table_info(runs)")}
        assert cols["single_file_windows"] == "TEXT" and cols["min_separation"] == "REAL"
        raw = conn.execute("SELECT single_file_windows FROM runs").fetchone()[0]
        assert isinstance(json.loads(raw), list)
    sweep = read_sweep(db)
    assert sweep["runs"] == 6 and sweep["seed"] == 5 and sweep["file_text"] == plan.text
    assert sweep["fingerprint"] == plan.fingerprint and sweep["version"]
    assert sweep["sessions"][0]["done"] == 6 and sweep["sessions"][0]["runs_per_s"] > 0


def test_the_same_file_twice_gives_the_same_table(plan: SweepPlan, tmp_path: Path) -> None:
    _run(plan, tmp_path / "a.sqlite", batch=4)
    again = load_sweep(plan.path)
    _run(again, tmp_path / "b.sqlite", batch=1)  # other batches, same numbers
    assert _metrics(tmp_path / "a.sqlite") == _metrics(tmp_path / "b.sqlite")


def test_rerunning_skips_done_runs(plan: SweepPlan, tmp_path: Path) -> None:
    db = tmp_path / "r.sqlite"
    _run(plan, db)
    first = _metrics(db)
    again = _run(plan, db)
    assert (again.tally.skipped, again.tally.done) == (6, 0)
    assert _metrics(db) == first
    assert make_batches(plan, {r.run_id for r in plan.runs[:5]}, 4)[0].run_ids == (
        plan.runs[5].run_id,
    )


def test_a_database_of_another_sweep_is_refused(plan: SweepPlan, tmp_path: Path) -> None:
    db = tmp_path / "r.sqlite"
    _run(plan, db)
    other = plan.path.with_name("other.toml")
    other.write_text(plan.text.replace("seed = 5", "seed = 6"), encoding="utf-8")
    with pytest.raises(StoreError, match="holds another sweep"):
        open_store(load_sweep(other), db)
    not_db = tmp_path / "x.sqlite"
    not_db.write_text("hello", encoding="utf-8")
    with pytest.raises(StoreError, match="not a uavform sweep"):
        open_store(plan, not_db)
    with pytest.raises(StoreError, match="no such database"):
        open_store(plan, tmp_path / "none.sqlite", must_exist=True)


def test_a_failing_run_is_recorded_and_the_rest_go_on(
    plan: SweepPlan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = engines.simulate_batch

    def fragile(scenarios: Any, **kw: Any) -> Any:
        if any(sc.control.kp == 7.5 and sc.leader.speed_ref > 25.0 for sc in scenarios):
            raise FloatingPointError("injected: the engine rejects this scenario")
        return real(scenarios, **kw)

    monkeypatch.setattr(engines, "simulate_batch", fragile)
    bad = {r.run_id for r in plan.runs if r.grid_point == 1 and r.scenario.leader.speed_ref > 25}
    assert 0 < len(bad) < 3
    db = tmp_path / "r.sqlite"
    result = _run(plan, db, batch=6)  # one batch: it raises, then runs member by member
    assert (result.tally.done, result.tally.failed) == (6 - len(bad), len(bad))
    rows = {r["run_id"]: r for r in read_runs(db)}
    for run_id, row in rows.items():
        if run_id in bad:
            assert row["status"] == "failed" and "injected" in row["error"]
            assert row["min_separation"] is None
        else:
            assert row["status"] == "done" and row["error"] is None
    monkeypatch.setattr(engines, "simulate_batch", real)
    again = _run(plan, db)  # failed runs are tried again
    assert (again.tally.skipped, again.tally.done) == (6 - len(bad), len(bad))
    assert {r["status"] for r in read_runs(db)} == {"done"}


def test_rows_record_what_computed_them(plan: SweepPlan, tmp_path: Path) -> None:
    db = tmp_path / "r.sqlite"
    _run(plan, db)
    for row in read_runs(db):
        assert row["uavform_version"] == uavform.__version__
        assert row["source_revision"] == source_revision()
        assert row["backend"] == "numpy"  # what _run asks for, and a plain scenario gets
        assert row["controller"] == PAPER_CONTROLLER


def test_a_database_without_provenance_columns_opens_and_resumes(
    plan: SweepPlan, tmp_path: Path
) -> None:
    db = tmp_path / "r.sqlite"
    _run(plan, db)
    first = _metrics(db)
    with sqlite3.connect(db) as conn:  # as a database made before the columns existed
        conn.execute("DELETE FROM runs WHERE run_index >= 4")
        for key in PROVENANCE_KEYS:
            conn.execute(f'ALTER TABLE runs DROP COLUMN "{key}"')
    again = _run(plan, db)
    assert (again.tally.skipped, again.tally.done) == (4, 2)
    assert _metrics(db) == first
    rows = read_runs(db)
    assert [r["backend"] for r in rows] == [None] * 4 + ["numpy"] * 2


class _Flaky(InlineEngine):
    """Loses every multi-run batch once (as if its worker died) and run ``doomed`` always."""

    def __init__(self, doomed: str) -> None:
        self.doomed, self.lost = doomed, 0

    def _result(self, future: Any) -> list[Any]:
        outcomes = super()._result(future)
        if len(outcomes) > 1 or outcomes[0].run_id == self.doomed:
            self.lost += 1
            raise ConnectionResetError("worker lost")
        return outcomes


def test_a_batch_lost_with_its_worker_is_split_and_retried(plan: SweepPlan) -> None:
    doomed = plan.runs[2].run_id
    engine = _Flaky(doomed)
    batches = make_batches(plan, set(), 3)
    got = {o.run_id: o for _, outs in engine.run(batches, "numpy") for o in outs}
    assert set(got) == {r.run_id for r in plan.runs}
    assert got[doomed].status == "failed" and "lost with its worker" in (got[doomed].error or "")
    assert all(o.status == "done" for i, o in got.items() if i != doomed)
    assert engine.lost == len(batches) + MAX_ATTEMPTS - 1
    assert Batch(0, ("a",), ("",)).attempt == 1


def test_wilson_interval_matches_reference_values() -> None:
    lo, hi = wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert wilson(0, 10)[0] == 0.0 and wilson(0, 10)[1] == pytest.approx(0.2775, abs=1e-4)
    assert wilson(10, 10)[1] == 1.0 and wilson(0, 0) == (0.0, 1.0)


def test_criteria() -> None:
    ok = {"obstacle_contacts": 0, "min_separation": 9.0, "speed_min": 10.0, "speed_max": 40.0}
    five = (8.0, 10.0, 40.0, 5)
    assert judge(ok, five) == dict.fromkeys(("no_contact", "separation", "speed", "all"), True)
    assert not judge({**ok, "speed_max": 40.001}, five)["speed"]
    assert judge({**ok, "speed_max": 40.0 * (1 + 1e-12)}, five)["speed"]
    assert not judge({**ok, "min_separation": 8.0}, five)["all"]
    assert not judge({**ok, "obstacle_contacts": 3}, five)["no_contact"]
    # a single UAV has no pairs: no separation holds; for five UAVs it is a missing measure
    assert judge({**ok, "min_separation": None}, (8.0, 10.0, 40.0, 1))["separation"]
    assert not judge({**ok, "min_separation": None}, five)["separation"]


@pytest.mark.parametrize("key", ["obstacle_contacts", "min_separation", "speed_min", "speed_max"])
@pytest.mark.parametrize("value", [None, float("nan"), float("inf"), "x"])
def test_a_missing_or_non_finite_measure_fails_its_criterion(key: str, value: object) -> None:
    ok = {"obstacle_contacts": 0, "min_separation": 9.0, "speed_min": 10.0, "speed_max": 40.0}
    judged = judge({**ok, key: value}, (8.0, 10.0, 40.0, 5))
    assert not judged["all"]
    assert sum(not judged[c] for c in ("no_contact", "separation", "speed")) == 1
    del ok[key]
    assert not judge(ok, (8.0, 10.0, 40.0, 5))["all"]


def test_report_has_rates_figures_worst_runs_and_exports(plan: SweepPlan, tmp_path: Path) -> None:
    db = tmp_path / "r.sqlite"
    _run(plan, db)
    rep = write_report(db, tmp_path / "rep", worst=2)
    md = rep.markdown.read_text(encoding="utf-8")
    assert md.startswith("# Sweep `study`")
    for g, kp in enumerate(("5", "7.5")):
        assert f"| {g} | {kp} | 3 | 0 |" in md
    assert "| **all** |" in md and "% [" in md
    assert sorted(p.name for p in rep.figures) == sorted(
        ["success_rates.png", "min_separation.png", "min_obstacle_clearance.png",
         "mean_control_accel.png"]
    )  # fmt: skip
    assert all(p.stat().st_size > 1000 for p in rep.figures)
    table = pq.read_table(rep.folder / "runs.parquet")
    assert table.num_rows == 6 and "control.kp" in table.column_names
    assert "ok_all" in table.column_names and "scenario" in table.column_names
    csv = pacsv.read_csv(rep.folder / "runs.csv")
    assert csv.num_rows == 6 and "scenario" not in csv.column_names
    # the worst runs' commands rerun them as single runs with the same metrics
    scenarios = sorted((rep.folder / "scenarios").glob("*.toml"))
    assert 1 <= len(scenarios) <= 4 and f"uavform run scenarios/{scenarios[0].name}" in md
    rows = {r["run_id"]: r for r in read_runs(db)}
    row = rows[scenarios[0].stem]
    again = simulate(load_scenario(scenarios[0]), metrics_only=True, backend="numpy").metrics()
    assert again["min_separation"] == row["min_separation"]
    # written again in place; a folder that is not a report is never replaced
    write_report(db, tmp_path / "rep", worst=1, export=False)
    assert not (tmp_path / "rep" / "runs.csv").exists()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep", encoding="utf-8")
    with pytest.raises(ValueError, match="not a sweep report"):
        write_report(db, tmp_path / "mine")


def test_commands_in_process(
    plan: SweepPlan, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = str(plan.path)
    assert main(["sweep", file, "--dry-run"]) == 0
    assert "6 runs (2 grid points × 3 samples), 6 to run in 1 batches" in capsys.readouterr().out
    args = ["sweep", file, "--engine", "inline", "--backend", "numpy"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "6 done, 0 failed, 0 already done" in out and "sweep-report" in out
    db = plan.path.with_suffix(".sqlite")
    assert len(read_runs(db)) == 6
    assert main([*args, "--resume"]) == 0
    assert "all 6 runs already done" in capsys.readouterr().out
    assert main(["sweep-report", str(db)]) == 0
    assert (tmp_path / "study-report" / "report.md").is_file()


def test_runs_flies_the_first_n_and_the_plain_command_the_rest(
    plan: SweepPlan, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = str(plan.path)
    args = ["sweep", file, "--engine", "inline", "--backend", "numpy", "--batch-size", "2"]
    assert main([*args, "--runs", "3", "--dry-run"]) == 0
    assert "3 to run (--runs: the first 3) in 2 batches" in capsys.readouterr().out
    assert main([*args, "--runs", "3"]) == 0
    assert "3 done, 0 failed, 0 already done" in capsys.readouterr().out
    db = plan.path.with_suffix(".sqlite")
    assert [r["run_id"] for r in read_runs(db)] == [r.run_id for r in plan.runs[:3]]
    assert read_sweep(db)["runs"] == 6  # the database holds the whole plan
    assert main([*args, "--runs", "3"]) == 0
    assert "the first 3 of 6 runs already done" in capsys.readouterr().out
    assert main([*args, "--runs", "100"]) == 0  # more than the sweep has: all of it
    assert "3 done, 0 failed, 3 already done" in capsys.readouterr().out
    assert [r["run_id"] for r in read_runs(db)] == [r.run_id for r in plan.runs]
    assert make_batches(plan, set(), 2, first=3)[-1].run_ids == (plan.runs[2].run_id,)


@pytest.mark.parametrize(
    "args, line",
    [
        (["--address", "tcp://127.0.0.1:1"], "error: --address: needs --engine dask"),
        (
            ["--resume", "--db", "none.sqlite"],
            "error: --db: none.sqlite: no such database to resume",
        ),
    ],
    ids=["address-without-dask", "resume-without-db"],
)
def test_bad_options_raise_error_lines(
    plan: SweepPlan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[str], line: str
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as info:
        sweep_command.main([str(plan.path), *args], standalone_mode=False)
    assert info.value.lines == [line]


def test_a_bad_sweep_file_exits_2_with_error_lines(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('samples = 0\n[grid]\n"control.kp" = [-1.0]\n', encoding="utf-8")
    assert main(["sweep", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.splitlines() == [f"error: {bad}: samples: must be >= 1 (got 0)"]
    assert not bad.with_suffix(".sqlite").exists()

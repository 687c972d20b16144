"""``uavform suite`` and ``uavform suite-report`` driven in-process (and once as a process killed
mid-way): the folder they write, the failure cases rerun with ``uavform run``, the merge of
two folders, bad input, and the worst-case search.

The built-in traffic family on the smoke tier (40 runs, compiled) keeps each run of the
command to seconds once numba's cache is warm.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavform import load_scenario
from uavform.cli.main import main
from uavform.suite.board import board_data
from uavform.suite.definition import load_definition
from uavform.suite.plan import entrants_from, task_keys
from uavform.suite.runner import run_suite
from uavform.suite.search import ELITE, ITERATIONS, POPULATION, margin
from uavform.suite.store import DB_NAME, SuiteStore, read_results, read_suite
from uavform.sweep.engines import InlineEngine

SMOKE = ["suite", "--tier", "smoke", "--family", "traffic"]
RUNS = 40  # traffic: 10 levels × 4 draws


def _no_traceback(err: str) -> None:
    assert "Traceback" not in err
    assert all(line.startswith(("error:", "Usage:", "Try ")) for line in err.splitlines() if line)


def _tasks(db: Path, entrant: str = "paper") -> dict[str, tuple[str, str]]:
    """task key → (metrics, assessment) as canonical JSON."""
    return {
        f"{r['family']}/{r['level']}/{r['sample']}": (
            json.dumps(r["metrics"], sort_keys=True),
            json.dumps(r["assessment"], sort_keys=True),
        )
        for r in read_results(db, entrant)
    }


@pytest.fixture(scope="module")
def board_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``uavform suite --tier smoke --family traffic --out DIR`` (local processes); read only."""
    out = tmp_path_factory.mktemp("cli") / "suite"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main([*SMOKE, "--out", str(out)]) == 0
    assert not [w for w in caught if "legend" in str(w.message)]  # no empty legend drawn
    return out


# -- the folder ----------------------------------------------------------------------------------
def test_suite_writes_the_board(board_dir: Path) -> None:
    for name in ("results.sqlite", "leaderboard.md", "leaderboard.json", "failures/README.md"):
        assert (board_dir / name).is_file(), name
    for name in ("curve-traffic.png", "causes.png"):
        assert (board_dir / "figures" / name).stat().st_size > 1000, name
    # the families not flown (--family traffic) get no empty curve
    assert sorted(p.name for p in (board_dir / "figures").iterdir()) == [
        "causes.png",
        "curve-traffic.png",
    ]
    board = json.loads((board_dir / "leaderboard.json").read_text(encoding="utf-8"))
    assert [e["name"] for e in board["entrants"]] == ["paper"] and board["tier"] == "smoke"
    (overall,) = board["overall"]
    assert overall["n"] == RUNS and overall["na"] == overall["failed"] == 0
    rows = read_results(board_dir / DB_NAME)
    assert len(rows) == RUNS and overall["success"] == sum(r["success"] for r in rows)
    assert "# Leaderboard: uavform-constrained" in (board_dir / "leaderboard.md").read_text()
    # one case per (entrant, cause) among the failed runs, each with its three files
    causes = {c for r in rows if not r["success"] for c in r["assessment"]["causes"]}
    assert causes, "the smoke traffic tier has failures"
    cases = sorted(p.parent for p in (board_dir / "failures").glob("*/*/forensics.json"))
    assert [f"{p.parent.name}/{p.name}" for p in cases] == [f"paper/{c}" for c in sorted(causes)]
    assert [f"{c['entrant']}/{c['cause']}" for c in board["failures"]] == [
        f"paper/{c}" for c in sorted(causes)
    ]
    readme = (board_dir / "failures" / "README.md").read_text(encoding="utf-8")
    for case in cases:
        for name in ("scenario.toml", "forensics.json", "replay.html"):
            assert (case / name).stat().st_size > 0, (case, name)
        facts = json.loads((case / "forensics.json").read_text(encoding="utf-8"))
        assert facts["cause"] == case.name and case.name in facts["causes"]
        assert f"uavform run {case / 'scenario.toml'}" in readme
        # the case is the run of largest severity for its cause
        worst = max(
            (r for r in rows if case.name in r["assessment"]["causes"]),
            key=lambda r: r["assessment"]["severity"][case.name],
        )
        assert facts["task"] == f"{worst['family']}/{worst['level']}/{worst['sample']}"
        assert (case / "scenario.toml").read_text(encoding="utf-8") == worst["scenario"]


def test_failure_cases_rerun_with_uavform_run(board_dir: Path, tmp_path: Path) -> None:
    rows = {
        f"{r['family']}/{r['level']}/{r['sample']}": r for r in read_results(board_dir / DB_NAME)
    }
    cases = sorted((board_dir / "failures").glob("*/*/scenario.toml"))
    assert cases
    for i, scenario in enumerate(cases):
        out = tmp_path / f"run-{i}"
        assert main(["run", str(scenario), "--out", str(out), "--no-figures"]) == 0
        facts = json.loads((scenario.parent / "forensics.json").read_text(encoding="utf-8"))
        stored = rows[facts["task"]]["metrics"]
        got = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
        for key in ("min_separation", "min_obstacle_clearance"):
            assert got[key] == stored[key], key
        # and every other measure too: the same run, exactly
        assert {k: got.get(k) for k in stored} == stored


def test_suite_report_redraws_the_same_board(board_dir: Path, tmp_path: Path) -> None:
    copy = Path(shutil.copytree(board_dir, tmp_path / "copy"))
    # the copy's failures/README.md names the original's paths: compare the board's numbers
    before = json.loads((copy / "leaderboard.json").read_text(encoding="utf-8"))
    (copy / "leaderboard.md").unlink()
    shutil.rmtree(copy / "figures")
    shutil.rmtree(copy / "failures")
    assert main(["suite-report", str(copy)]) == 0
    after = json.loads((copy / "leaderboard.json").read_text(encoding="utf-8"))
    for key in ("cells", "totals", "overall", "entrants", "version", "tier"):
        assert after[key] == before[key], key
    assert [(c["entrant"], c["cause"], c["task"]) for c in after["failures"]] == [
        (c["entrant"], c["cause"], c["task"]) for c in before["failures"]
    ]
    assert (copy / "leaderboard.md").is_file() and (copy / "failures" / "README.md").is_file()
    assert (copy / "figures" / "curve-traffic.png").is_file()


def test_merge_puts_two_entrants_on_one_board(board_dir: Path, tmp_path: Path) -> None:
    mine = Path(shutil.copytree(board_dir, tmp_path / "mine"))
    # another folder of the same suite version with another entrant: abrupt (it runs compiled,
    # fixed-v does not), two levels of traffic to keep it short (`uavform suite --variants
    # abrupt` writes the same database)
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    definition = load_definition()
    only = [k for k in task_keys(definition, "smoke", ["traffic"]) if k[1] in (0, 9)]
    with SuiteStore.open(theirs / DB_NAME, definition) as store, InlineEngine() as engine:
        run_suite(definition, "smoke", entrants_from("abrupt", []), store, engine, only=only)
    assert main(["suite-report", str(mine), "--merge", str(theirs), "--no-failures"]) == 0
    board = json.loads((mine / "leaderboard.json").read_text(encoding="utf-8"))
    assert [e["name"] for e in board["entrants"]] == ["paper", "abrupt"]
    other = board_data(
        definition,
        "smoke",
        read_results(theirs / DB_NAME),
        read_suite(theirs / DB_NAME)["entrants"],
    )
    cells = {(c["entrant"], c["family"], c["level"]): c for c in board["cells"]}
    for cell in other["cells"]:
        assert cells[(cell["entrant"], cell["family"], cell["level"])] == cell
    assert [cells[("abrupt", "traffic", i)]["n"] for i in range(10)] == [4] + [0] * 8 + [4]
    assert _tasks(mine / DB_NAME, "abrupt") == _tasks(theirs / DB_NAME, "abrupt")
    assert _tasks(mine / DB_NAME, "paper") == _tasks(board_dir / DB_NAME, "paper")
    text = (mine / "leaderboard.md").read_text(encoding="utf-8")
    assert "| level | paper | abrupt |" in text and "| abrupt |" in text
    # merging again changes nothing
    assert main(["suite-report", str(mine), "--merge", str(theirs), "--no-failures"]) == 0
    again = json.loads((mine / "leaderboard.json").read_text(encoding="utf-8"))
    assert again["cells"] == board["cells"]


# -- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--family", "nowhere"], "--family: unknown family 'nowhere'"),
        (["--variants", "nobody"], "--variants: unknown variant 'nobody'"),
        (["--search", "nowhere"], "--search: 'nowhere' is not a family with a search"),
        (["--address", "tcp://127.0.0.1:1"], "--address: needs --engine dask"),
        (["--tier", "huge"], "'huge' is not one of"),
    ],
    ids=["family", "variant", "search", "address", "tier"],
)
def test_bad_input_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    out = tmp_path / "out"
    assert main(["suite", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert any(line.startswith("error:") and needle in line for line in err.splitlines()), err
    assert not out.exists()


def test_a_folder_of_other_files_is_never_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n", encoding="utf-8")
    assert main([*SMOKE, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "error: --out:" in err and "notes.txt" in err and "not a uavform suite folder" in err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    # a file where the folder should be
    assert main([*SMOKE, "--out", str(out / "notes.txt")]) == 2
    assert "error: --out:" in capsys.readouterr().err


def test_a_folder_of_another_suite_version_is_refused(
    tiny_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tiny = load_definition(tiny_folder)
    out = tmp_path / "tiny"
    out.mkdir()
    with SuiteStore.open(out / DB_NAME, tiny) as store, InlineEngine() as engine:
        only = [k for k in task_keys(tiny, "smoke", ["traffic"]) if k[1] == 0]
        run_suite(tiny, "smoke", entrants_from("paper", []), store, engine, only=only)
    before = read_results(out / DB_NAME)
    assert main([*SMOKE, "--out", str(out), "--engine", "inline"]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert f"holds results of suite version {tiny.version}" in err and err.startswith(
        "error: --out:"
    )
    assert main(["suite-report", str(out)]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert err.startswith("error: FOLDER:") and "suite version" in err
    assert read_results(out / DB_NAME) == before
    assert main(["suite-report", str(tmp_path / "nothing")]) == 2
    assert "no such suite database" in capsys.readouterr().err


# -- kill -9 and resume --------------------------------------------------------------------------
def _rows(db: Path) -> int:
    try:
        with contextlib.closing(sqlite3.connect(db, timeout=5.0)) as conn:
            return int(conn.execute("SELECT count(*) FROM runs").fetchone()[0])
    except sqlite3.OperationalError:  # not created yet
        return 0


def test_sigkill_then_rerun_gives_the_uninterrupted_results(
    board_dir: Path, tmp_path: Path
) -> None:
    out = tmp_path / "killed"
    args = [*SMOKE, "--out", str(out), "--batch-size", "4", "--engine", "inline"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavform", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 300.0
        while _rows(out / DB_NAME) < 1:
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < deadline, "the suite wrote nothing in time"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.closing(sqlite3.connect(out / DB_NAME)) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    at_kill = read_results(out / DB_NAME)
    assert 1 <= len(at_kill) < RUNS, "the kill must land partway"
    assert len(at_kill) % 4 == 0  # whole batches only
    assert main([*args, "--no-failures"]) == 0
    rows = {f"{r['family']}/{r['level']}/{r['sample']}": r for r in read_results(out / DB_NAME)}
    for r in at_kill:  # untouched by the rerun
        assert rows[f"{r['family']}/{r['level']}/{r['sample']}"] == r
    # the killed and rerun folder holds what the uninterrupted run (local processes) holds
    assert _tasks(out / DB_NAME) == _tasks(board_dir / DB_NAME)
    assert len(rows) == RUNS


# -- worst-case search ---------------------------------------------------------------------------
def test_search_finds_where_traffic_fails(tmp_path: Path) -> None:
    out = tmp_path / "search"
    assert main(["suite", "--search", "traffic", "--out", str(out)]) == 0
    folder = out / "search" / "traffic"
    for name in ("search.json", "envelope.png", "worst-paper.toml"):
        assert (folder / name).is_file(), name
    data = json.loads((folder / "search.json").read_text(encoding="utf-8"))
    assert data["parameters"] == ["obstacles.speed", "obstacles.ahead"]
    envelope = data["envelope"]["paper"]
    rates = np.array(envelope["rate"], dtype=float)
    assert rates.shape == (6, 6) and envelope["runs"] == 6 * 6 * 3
    assert np.all((rates >= 0) & (rates <= 1)), rates
    assert {3 * r for r in rates.ravel()} <= {0.0, 1.0, 2.0, 3.0}  # 3 runs per cell
    assert rates.min() < 0.5 < rates.max(), "the envelope crosses the boundary"

    samples = data["samples"]["paper"]
    assert len(samples) == ITERATIONS * POPULATION
    lo = {k: v[0] for k, v in data["ranges"].items()}
    hi = {k: v[1] for k, v in data["ranges"].items()}
    assert all(lo[k] <= s["x"][k] <= hi[k] for s in samples for k in lo)
    by_it = [[s["margin"] for s in samples if s["iteration"] == it] for it in range(ITERATIONS)]
    means = [float(np.mean(m)) for m in by_it]
    # the cross-entropy method homes in on the failures: every later round's mean margin is
    # below the first's, and failures are more frequent in the last round than in the first
    assert all(m < means[0] for m in means[1:]), means
    fails = [
        sum(not s["success"] for s in samples if s["iteration"] == it) for it in range(ITERATIONS)
    ]
    assert fails[-1] > fails[0], fails
    assert int(ELITE * POPULATION) >= 2

    # the worst run found is the one of lowest margin, and `uavform run` repeats it
    worst = data["worst"]["paper"]
    assert worst["margin"] == min(s["margin"] for s in samples) and not worst["success"]
    run = tmp_path / "worst"
    assert main(["run", str(folder / "worst-paper.toml"), "--out", str(run), "--no-figures"]) == 0
    metrics: dict[str, Any] = json.loads((run / "metrics.json").read_text(encoding="utf-8"))
    d_col = load_scenario(folder / "worst-paper.toml").control.d_col
    assert margin(metrics, {"success": False}, d_col) == pytest.approx(worst["margin"], abs=1e-9)


def test_first_flies_the_first_runs_of_every_level(board_dir: Path, tmp_path: Path) -> None:
    """--first 1 flies task 0 of each level and no other; its runs are the full tier's first
    runs (the same metrics as in the folder that flew the whole smoke tier), and the board
    shows one run per cell."""
    out = tmp_path / "first"
    assert main([*SMOKE, "--out", str(out), "--first", "1", "--no-failures"]) == 0
    rows = read_results(out / DB_NAME)
    assert sorted((r["level"], r["sample"]) for r in rows) == [(lv, 0) for lv in range(10)]
    whole = {(r["level"], r["sample"]): r for r in read_results(board_dir / DB_NAME)}
    for r in rows:
        assert r["metrics"] == whole[(r["level"], r["sample"])]["metrics"]
    board = json.loads((out / "leaderboard.json").read_text(encoding="utf-8"))
    assert {c["n"] for c in board["cells"] if c["family"] == "traffic"} == {1}

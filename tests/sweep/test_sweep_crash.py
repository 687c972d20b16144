"""kill -9 in the middle of a sweep: the database stays whole, and a resume loses nothing."""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from uavform.cli.main import main
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.sweep.engines import InlineEngine
from uavform.sweep.runner import open_store, run_sweep
from uavform.sweep.spec import load_sweep
from uavform.sweep.store import read_runs

STUDY = """
    base = "paper"
    samples = 40
    seed = 99
    [set]
    "simulation.duration" = 2.5
    [random]
    "control.kp" = { uniform = [4.0, 6.0] }
    [obstacles]
    generator = "forest"
    count = [2, 6]
    radius = [3.0, 6.0]
    region = [[40.0, -40.0], [120.0, 40.0]]
"""

ARGS = ["--workers", "2", "--batch-size", "2", "--backend", "numpy"]


def _rows(db: Path) -> int:
    try:
        with contextlib.closing(sqlite3.connect(db, timeout=5.0)) as conn:
            return int(conn.execute("SELECT count(*) FROM runs").fetchone()[0])
    except sqlite3.OperationalError:  # not created yet
        return 0


def test_sigkill_then_resume_gives_the_uninterrupted_table(tmp_path: Path) -> None:
    sweep_file = tmp_path / "crash.toml"
    sweep_file.write_text(textwrap.dedent(STUDY), encoding="utf-8")
    db = tmp_path / "crash.sqlite"
    code = "import sys; from uavform.cli.main import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "sweep", str(sweep_file), "--db", str(db), *ARGS],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group, so leftovers can be cleaned up
    )
    try:
        deadline = time.monotonic() + 120.0
        while _rows(db) < 4:
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < deadline, "the sweep wrote nothing in time"
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)  # the submitting process, mid-sweep
        proc.wait(timeout=30)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # any worker still alive
    with contextlib.closing(sqlite3.connect(db)) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        at_kill = int(conn.execute("SELECT count(*) FROM runs").fetchone()[0])
    assert 4 <= at_kill < 40, "the kill must land partway"
    assert at_kill % 2 == 0  # whole batches only: never half of one

    assert main(["sweep", str(sweep_file), "--db", str(db), "--resume", *ARGS]) == 0
    rows = read_runs(db)
    plan = load_sweep(sweep_file)
    assert sorted(r["run_id"] for r in rows) == sorted(r.run_id for r in plan.runs)
    assert {r["status"] for r in rows} == {"done"}

    reference = tmp_path / "reference.sqlite"
    with open_store(plan, reference) as store:
        run_sweep(plan, store, InlineEngine(), batch_size=2, backend="numpy")
    want = {r["run_id"]: {k: r[k] for k in METRIC_DESCRIPTIONS} for r in read_runs(reference)}
    got = {r["run_id"]: {k: r[k] for k in METRIC_DESCRIPTIONS} for r in rows}
    assert got == want

"""Sweeping ``[disturbances]``: grid and random keys expand into runs, the database keeps the
perceived-vs-true measures, and a robustness curve counts what the criteria judge."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from uavform import ScenarioError
from uavform.disturbances.record import DISTURBANCE_METRICS
from uavform.sweep.criteria import bounds_of, judge, wilson
from uavform.sweep.curves import curve_figure, curve_table, success_curve
from uavform.sweep.engines import InlineEngine
from uavform.sweep.runner import open_store, run_sweep
from uavform.sweep.spec import load_sweep
from uavform.sweep.store import read_runs

STUDY = """
    base = "paper"
    samples = 3
    seed = 2
    [set]
    "simulation.duration" = 1.5
    "simulation.dt" = 0.02
    "disturbances.link.loss" = 0.2
    [grid]
    "disturbances.noise.position" = [0.0, 9.0]
    "disturbances.wind.velocity" = [[0.0, 0.0, 0.0], [0.0, 6.0, 8.0]]
    [random]
    "disturbances.actuator.lag" = { uniform = [0.0, 0.2] }
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_disturbance_keys_can_be_gridded_and_drawn(tmp_path: Path) -> None:
    plan = load_sweep(_write(tmp_path, STUDY))
    assert len(plan.runs) == 2 * 2 * 3
    for spec in plan.runs:
        d = spec.scenario.disturbances
        assert d is not None and d.noise is not None and d.wind is not None
        assert d.link is not None and d.link.loss == 0.2
        assert d.noise.position == spec.params["disturbances.noise.position"]
        assert list(d.wind.velocity) == spec.params["disturbances.wind.velocity"]
        assert d.actuator is not None and 0.0 <= d.actuator.lag <= 0.2
    seeds = {spec.scenario.simulation.seed for spec in plan.runs}
    assert len(seeds) == len(plan.runs)  # each run draws its own noise


def test_a_bad_disturbance_draw_refuses_the_sweep(tmp_path: Path) -> None:
    bad = STUDY.replace("uniform = [0.0, 0.2]", "uniform = [-1.0, -0.5]")
    with pytest.raises(ScenarioError, match=r"disturbances\.actuator\.lag.*must be >= 0"):
        load_sweep(_write(tmp_path, bad))


def test_the_database_keeps_the_disturbance_measures_and_the_curve_counts_them(
    tmp_path: Path,
) -> None:
    plan = load_sweep(_write(tmp_path, STUDY))
    db = tmp_path / "study.sqlite"
    with open_store(plan, db) as store:
        run_sweep(plan, store, InlineEngine(), batch_size=5, backend="numpy")
    rows = read_runs(db)
    assert all(r["status"] == "done" for r in rows)
    for row in rows:
        for key in DISTURBANCE_METRICS:
            assert key in row
        assert row["max_leader_perception_error"] >= 0.0
    noisy = [r for r in rows if r["params"]["disturbances.noise.position"] == 9.0]
    assert all(r["max_perception_error"] > 0.0 for r in noisy)

    points = success_curve(db, "disturbances.noise.position")
    assert [p.level for p in points] == [0.0, 9.0] and [p.runs for p in points] == [6, 6]
    bounds = bounds_of(plan.runs[0].scenario)
    for p in points:
        level = [r for r in rows if r["params"]["disturbances.noise.position"] == p.level]
        wins = sum(judge(r, bounds)["all"] for r in level)
        assert p.successes["all"] == wins
        assert p.intervals["all"] == wilson(wins, len(level))
    wind = success_curve(db, "disturbances.wind.velocity")
    assert [p.level for p in wind] == [0.0, 10.0]  # a vector level counts by its norm
    fig = curve_figure(points, xlabel="σ_p (m)", title="t")
    assert len(fig.axes) == 1
    table = curve_table(points, "σ_p (m)")
    assert table.count("\n") == 2 + len(points)
    with pytest.raises(ValueError, match="no done run"):
        success_curve(db, "control.kp")
    assert np.isfinite([p.rate("all") for p in points]).all()

"""examples/learn_residual.py runs end to end, and the environment's success is the sweeps'
criteria on the engine's own runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from gymnasium.utils import seeding

from uavform import simulate_batch
from uavform.envs import EpisodeDraws, FormationVectorEnv
from uavform.sweep.criteria import bounds_of, judge, wilson

ROOT = Path(__file__).resolve().parents[2]
SWEEP = ROOT / "examples" / "learn-forest.toml"


def test_the_example_trains_and_reports_both_rates_with_their_intervals(tmp_path: Path) -> None:
    out = tmp_path / "learn.json"
    args = ["--generations", "1", "--population", "2", "--elite", "1", "--episodes", "2",
            "--test", "4", "--out", str(out)]  # fmt: skip
    subprocess.run([sys.executable, str(ROOT / "examples" / "learn_residual.py"), *args],
                   check=True, capture_output=True, text=True, timeout=900)  # fmt: skip
    result = json.loads(out.read_text())
    for name in ("paper", "learned"):
        row = result[name]
        assert row["episodes"] == 4
        assert row["wilson95"] == list(wilson(row["successes"], 4))
    assert np.array(result["policy"]).shape == (3 * 36,)


def test_a_zero_residual_succeeds_exactly_where_the_sweep_criteria_pass() -> None:
    n = 8
    seeds = [10**9 + i for i in range(n)]
    vec = FormationVectorEnv(n, sweep=SWEEP)
    vec.reset(seed=seeds)
    success = np.zeros(n, dtype=bool)
    open_ = np.ones(n, dtype=bool)
    while open_.any():
        _, _, term, trunc, infos = vec.step(np.zeros((n, 5, 3), np.float32))
        ended = open_ & (term | trunc)
        if ended.any():
            success[ended] = infos["outcome"]["success"][ended]
            open_ &= ~ended
    draws = EpisodeDraws(SWEEP)
    scenarios = [draws.draw(seeding.np_random(s)[0]) for s in seeds]
    runs = simulate_batch(scenarios, metrics_only=True)
    judged = [judge(r.metrics(), bounds_of(sc)) for r, sc in zip(runs, scenarios, strict=True)]
    expected = [j["no_contact"] and j["separation"] for j in judged]
    assert success.tolist() == expected
    assert 0 < sum(expected) < n  # the forests are hard enough to tell
